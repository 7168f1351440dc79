import numpy as np
import pytest
import torch

from posetriplet.camera import CameraSampler, CameraSamplerConfig
from posetriplet.estimator.data import FrameWindows, ray_slopes
from posetriplet.formats.demo import load_demo_mocap
from posetriplet.projector.config import CameraBounds
from posetriplet.projector.learned import (
    CameraGenerator, WindowDiscriminator, generate_cameras, project_slopes, train_camera_gan)
from posetriplet.views import view_motion


@pytest.fixture(scope="module")
def demo():
    return load_demo_mocap()


def windows_of(motion, length=16, count=64, seed=0):
    return FrameWindows(motion.frames["joints_3d"], motion.lengths, length, seed=seed).sample(count)


def check_valid(rotation, translation, windows, min_depth):
    assert np.isfinite(rotation).all() and np.isfinite(translation).all()
    np.testing.assert_allclose(rotation @ rotation.transpose(0, 2, 1),
                               np.broadcast_to(np.eye(3), rotation.shape), atol=1e-5)
    np.testing.assert_allclose(np.linalg.det(rotation), 1.0, atol=1e-5)
    depth = np.einsum("bij,btkj->btki", rotation, windows)[..., 2] + translation[:, None, None, 2]
    assert depth.min() >= min_depth


@pytest.mark.parametrize("saturate", [0.0, 30.0, -30.0])
def test_generated_cameras_are_valid_even_at_the_bounds(demo, saturate):
    torch.manual_seed(0)
    gen = CameraGenerator(16, channels=32, noise_dim=4)
    with torch.no_grad():  # push every output to the edge of its range
        gen.head[-1].bias.fill_(saturate)
    windows = windows_of(demo)
    rotation, translation, valid = generate_cameras(gen, windows, seed=1)
    assert valid.all()
    check_valid(rotation, translation, windows.astype(np.float64), gen.bounds.min_depth)
    # Cameras stay within their height bounds and look at the subject (in front, near the centre).
    centre = -np.einsum("bji,bj->bi", rotation, translation)
    assert (centre[:, 2] >= gen.bounds.height[0] - 1e-4).all() and (centre[:, 2] <= gen.bounds.height[1] + 1e-4).all()


def test_generator_is_differentiable_through_the_projection(demo):
    gen = CameraGenerator(16, channels=32, noise_dim=4)
    joints = torch.as_tensor(windows_of(demo, count=8))
    rotation, translation = gen(joints)
    _, slopes = project_slopes(joints, rotation, translation)
    WindowDiscriminator(32)(slopes).sum().backward()
    grads = [p.grad for p in gen.parameters()]
    assert all(g is not None and torch.isfinite(g).all() for g in grads)
    assert sum(float(g.abs().sum()) for g in grads) > 0


def test_gan_moves_the_cameras_towards_the_real_2d(demo):
    """Real 2D seen from far away (10-11 m): the generator, starting mid-range (8 m), backs off."""
    far = CameraSamplerConfig(distance=(10.0, 11.0))
    real = view_motion(demo, CameraSampler(far, seed=0), 1, keep_3d=False)
    bounds = CameraBounds(distance=(2.5, 14.0))
    motion_windows = FrameWindows(demo.frames["joints_3d"], demo.lengths, 16, seed=1)
    real_windows = FrameWindows(ray_slopes(real), real.lengths, 16, seed=2)
    probe = windows_of(demo, count=256, seed=5)

    def mean_distance(gen):
        rotation, translation, _ = generate_cameras(gen, probe, seed=0)
        centre = -np.einsum("bji,bj->bi", rotation, translation)
        return np.linalg.norm(centre[:, :2] - probe[:, :, 0, :2].mean(axis=1), axis=1).mean()

    torch.manual_seed(0)
    before = mean_distance(CameraGenerator(16, 32, 4, bounds))
    result = train_camera_gan(motion_windows, real_windows, 16, steps=100, batch_size=16, lr=2e-3, channels=32,
                              noise_dim=4, bounds=bounds, seed=0, progress=False, log_every=20)
    after = mean_distance(result.generator)
    assert after > before + 2.0, (before, after)  # measured: 8.0 -> 11.2 m
    assert len(result.history) >= 3 and all(np.isfinite([h["loss_d"], h["loss_g"]]).all() for h in result.history)


def test_mode_seeking_term_keeps_the_generator_using_its_noise(demo):
    """The same windows with different noise: without the term the cameras collapse towards one
    viewpoint per window; with it they keep a spread."""
    real = view_motion(demo, CameraSampler(seed=0), 1, keep_3d=False)
    probe = torch.as_tensor(windows_of(demo, count=128, seed=5), dtype=torch.float32)

    def noise_spread(weight):
        result = train_camera_gan(FrameWindows(demo.frames["joints_3d"], demo.lengths, 16, seed=1),
                                  FrameWindows(ray_slopes(real), real.lengths, 16, seed=2), 16, steps=60,
                                  batch_size=16, lr=2e-3, channels=32, noise_dim=4, seed=0, progress=False,
                                  diversity_weight=weight)
        gen = result.generator
        with torch.no_grad():
            draws = [gen.unit_parameters(gen.parameters_of(probe, torch.randn(len(probe), 4))) for _ in range(2)]
        return float((draws[0] - draws[1]).abs().mean())

    torch.manual_seed(0)
    without, with_term = noise_spread(0.0), noise_spread(0.05)  # measured: 0.016 -> 0.142
    assert with_term > 2 * without, (without, with_term)
