import numpy as np
import pytest

from posetriplet import skeleton
from posetriplet.camera import CameraSamplerConfig
from posetriplet.formats.demo import load_demo_mocap
from posetriplet.projector.heuristic import (
    ProjectedWindowSampler, augment_bone_lengths, bone_factors, sample_cameras, scale_bones)


@pytest.fixture(scope="module")
def demo():
    return load_demo_mocap()


def test_vectorised_cameras_are_valid_and_in_range(demo):
    cfg = CameraSamplerConfig()
    rng = np.random.default_rng(0)
    windows = np.stack([demo.frames["joints_3d"][i:i + 27] for i in range(0, 1000, 10)]).astype(np.float64)
    rotation, translation, intrinsics = sample_cameras(cfg, rng, windows)
    assert np.isfinite(rotation).all() and np.isfinite(translation).all()
    np.testing.assert_allclose(rotation @ rotation.transpose(0, 2, 1), np.broadcast_to(np.eye(3), rotation.shape),
                               atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(rotation), 1.0, atol=1e-9)
    cam = np.einsum("bij,btkj->btki", rotation, windows) + translation[:, None, None]
    assert cam[..., 2].min() >= cfg.min_depth
    centre = -np.einsum("bji,bj->bi", rotation, translation)  # camera centres in the world
    assert cfg.height[0] <= centre[:, 2].min() and centre[:, 2].max() <= cfg.height[1]
    horizontal = np.linalg.norm(centre[:, :2] - windows[:, :, 0, :2].mean(axis=1), axis=1)
    assert cfg.distance[0] - 1e-9 <= horizontal.min() and horizontal.max() <= cfg.distance[1] + 1e-9
    assert (cfg.focal[0] <= intrinsics[:, 0]).all() and (intrinsics[:, 0] <= cfg.focal[1]).all()
    # The optical axis points at the subject: the window's root projects near the image centre.
    root = cam[:, 13, 0]
    assert np.abs(root[:, :2] / root[:, 2:]).max() < 0.35


def test_window_sampler_pairs_are_projections_and_seeded(demo):
    sampler = ProjectedWindowSampler.from_motion(demo, 27, seed=3)
    slopes, points = sampler.sample(64)
    assert slopes.shape == (64, 27, 17, 2) and points.shape == (64, 17, 3)
    np.testing.assert_allclose(slopes[:, 13], points[..., :2] / points[..., 2:], rtol=1e-5)
    again = ProjectedWindowSampler.from_motion(demo, 27, seed=3).sample(64)
    np.testing.assert_array_equal(again[0], slopes)
    # Root-relative targets keep the mocap's bone lengths (a rigid camera transform).
    np.testing.assert_allclose(skeleton.bone_lengths(points), skeleton.bone_lengths(
        demo.frames["joints_3d"][sampler.rng.integers(0, 1, 1)]).repeat(64, 0), atol=0.05)


def test_bone_length_augmentation(demo):
    rng = np.random.default_rng(0)
    factors = bone_factors(rng, 50, 0.1, 0.05)
    child = [c for _, c in skeleton.BONES]
    mirror = [child.index(skeleton.FLIP_PERMUTATION[c]) for c in child]
    np.testing.assert_allclose(factors, factors[:, mirror])
    assert factors.min() >= 0.9 * 0.95 - 1e-9 and factors.max() <= 1.1 * 1.05 + 1e-9
    joints = demo.frames["joints_3d"][None, :40].astype(np.float64)
    scaled = scale_bones(joints, np.full((1, 16), 1.2))
    np.testing.assert_allclose(skeleton.bone_lengths(scaled), 1.2 * skeleton.bone_lengths(joints), rtol=1e-9)
    np.testing.assert_array_equal(scaled[..., 0, :], joints[..., 0, :])
    assert augment_bone_lengths(joints, rng, 0.0, 0.0) is joints
    augmented = augment_bone_lengths(joints, rng, 0.1, 0.05)
    feet = list(skeleton.FEET)
    np.testing.assert_allclose(augmented[..., feet, 2].min(), joints[..., feet, 2].min(), atol=1e-9)


def test_projected_windows_draw_every_group_equally_often():
    # Two groups of sequences, 1,000 and 100 frames (e.g. round 0's and round 1's pair
    # stores): with group frame counts, half the windows come from the small one.
    joints = np.zeros((1100, 17, 3), np.float32)
    joints[:, :, 2] = np.linspace(0.0, 1.7, 17)
    joints[:, :, 0] = np.arange(1100)[:, None] * 1e-3
    lengths = [600, 400, 100]
    uniform = ProjectedWindowSampler(joints, lengths, 9, seed=0)
    grouped = ProjectedWindowSampler(joints, lengths, 9, seed=0, group_frames=[1000, 100])

    def small_share(sampler):
        centres = sampler._draw_centres(sampler.rng, sampler.offsets[-1], sampler.group_edges, 4000)
        return float((centres >= 1000).mean())

    assert abs(small_share(uniform) - 100 / 1100) < 0.03
    assert abs(small_share(grouped) - 0.5) < 0.03
    slopes, targets = grouped.sample(8)
    assert slopes.shape == (8, 9, 17, 2) and targets.shape == (8, 17, 3)
    with pytest.raises(ValueError, match="do not partition"):
        ProjectedWindowSampler(joints, lengths, 9, group_frames=[1000, 99])
