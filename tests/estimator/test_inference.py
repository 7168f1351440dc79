import dataclasses

import numpy as np
import pytest
import torch

from posetriplet.errors import InputError
from posetriplet.estimator.data import flip_keypoints, flip_points, flip_root
from posetriplet.estimator.inference import check_keypoints, estimate, pad_edges, predict

from .test_model import random_model


def slopes(T, seed=0):
    rng = np.random.default_rng(seed)
    return (rng.normal(scale=0.1, size=(T, 17, 2))).astype(np.float32)


def test_flip_twice_is_identity():
    x = slopes(5)
    np.testing.assert_array_equal(flip_keypoints(flip_keypoints(x)), x)
    p = np.random.default_rng(1).normal(size=(5, 17, 3)).astype(np.float32)
    np.testing.assert_array_equal(flip_points(flip_points(p)), p)
    t = torch.from_numpy(p)
    torch.testing.assert_close(flip_points(flip_points(t)), t)
    assert not np.allclose(flip_points(p), p)
    np.testing.assert_array_equal(flip_root(p[:, 0])[:, 0], -p[:, 0, 0])


def test_flipping_3d_then_projecting_equals_flipping_the_projection():
    rng = np.random.default_rng(2)
    points = rng.normal(scale=0.5, size=(6, 17, 3)) + [0.3, 0.1, 5.0]
    project = lambda p: p[..., :2] / p[..., 2:]  # noqa: E731
    np.testing.assert_allclose(project(flip_points(points)), flip_keypoints(project(points)), atol=1e-12)


def test_test_time_flip_makes_the_estimate_mirror_equivariant():
    model = random_model((3, 3))
    x = slopes(20)
    pose, root = predict(model, x, test_flip=True)
    pose_f, root_f = predict(model, flip_keypoints(x), test_flip=True)
    np.testing.assert_allclose(pose_f, flip_points(pose), atol=1e-5)
    np.testing.assert_allclose(root_f, flip_root(root), atol=1e-5)
    # Without the averaging a random network is not equivariant (the check above is not vacuous).
    plain, _ = predict(model, x, test_flip=False)
    plain_f, _ = predict(model, flip_keypoints(x), test_flip=False)
    assert np.abs(plain_f - flip_points(plain)).max() > 1e-3


@pytest.mark.parametrize("T", [1, 5, 26, 27, 60])
def test_every_length_gets_one_estimate_per_frame_by_edge_padding(T):
    model = random_model((3, 3, 3))
    model.config = dataclasses.replace(model.config, smoothing=0.0)
    x = slopes(T)
    out = estimate(model, x, test_flip=False)
    assert out.shape == (T, 17, 3) and np.isfinite(out).all()
    padded = pad_edges(x, 13)
    assert len(padded) == T + 26
    np.testing.assert_array_equal(padded[:13], np.repeat(x[:1], 13, 0))
    with torch.no_grad():
        pose, root = model(torch.from_numpy(padded)[None])
    np.testing.assert_allclose(out, (pose + root[..., None, :])[0].numpy(), atol=1e-5)


def test_estimates_are_smoothed_in_time_by_the_configured_gaussian():
    from scipy.ndimage import gaussian_filter1d

    model = random_model((3, 3, 3))
    x = slopes(40)
    model.config = dataclasses.replace(model.config, smoothing=0.0)
    raw = estimate(model, x, test_flip=False)
    model.config = dataclasses.replace(model.config, smoothing=1.0)
    smooth = estimate(model, x, test_flip=False)
    np.testing.assert_allclose(smooth, gaussian_filter1d(raw, 1.0, axis=0, mode="nearest"), atol=1e-5)
    jerk = lambda a: np.abs(np.diff(a, 3, axis=0)).mean()  # noqa: E731
    assert jerk(smooth) < 0.5 * jerk(raw)


def test_chunked_inference_equals_one_pass():
    model = random_model((3, 3, 3))
    x = slopes(100)
    np.testing.assert_allclose(estimate(model, x, chunk_frames=7), estimate(model, x, chunk_frames=1000), atol=1e-5)


def test_bad_keypoints_raise_input_error():
    with pytest.raises(InputError, match="in.npz: sequence 'a': expected keypoints of shape"):
        check_keypoints(np.zeros((10, 16, 2)), "in.npz", "a")
    x = slopes(10)
    x[3, 4, 0] = np.nan
    with pytest.raises(InputError, match="NaN"):
        check_keypoints(x, "in.npz", "a")
    with pytest.raises(InputError, match="zero-length"):
        check_keypoints(np.zeros((0, 17, 2)), "in.npz")


def test_low_confidence_joints_are_repaired_before_lifting():
    from posetriplet.camera import CameraSampler
    from posetriplet.estimator.jobs import estimate_motion
    from posetriplet.formats.demo import load_demo_mocap
    from posetriplet.views import view_motion

    clips = load_demo_mocap()
    seen = view_motion(clips.select([clips.index("walk")]), CameraSampler(seed=2), 1, keep_3d=False)
    clean_2d = seen.frames["joints_2d"].copy()
    noisy = seen.frames["joints_2d"].copy()
    noisy[10:13, 4] += 150.0  # three frames of a knee locked onto something else
    seen.frames["joints_2d"] = noisy
    seen.frames["confidence"] = np.ones(noisy.shape[:2], np.float32)
    seen.frames["confidence"][10:13, 4] = 0.1
    model = random_model((3, 3, 3))
    model.config = dataclasses.replace(model.config, smoothing=0.0, min_confidence=0.0)
    raw = estimate_motion(model, seen, progress=False)
    model.config = dataclasses.replace(model.config, min_confidence=0.5)
    repaired = estimate_motion(model, seen, progress=False)
    seen.frames["joints_2d"] = clean_2d
    model.config = dataclasses.replace(model.config, min_confidence=0.0)
    clean = estimate_motion(model, seen, progress=False)
    off = lambda m: np.abs(m.frames["joints_3d_camera"] - clean.frames["joints_3d_camera"]).max()  # noqa: E731
    assert repaired.attrs["low_confidence_repaired"] == 3 and raw.attrs["low_confidence_repaired"] == 0
    assert off(repaired) < 0.2 * off(raw)
    np.testing.assert_array_equal(repaired.frames["joints_2d"], noisy)  # the store keeps what was detected


def test_the_world_motion_gets_the_estimates_own_proportions_when_asked():
    from posetriplet import skeleton
    from posetriplet.camera import CameraSampler
    from posetriplet.errors import InputError
    from posetriplet.estimator.config import WorldConfig
    from posetriplet.estimator.jobs import estimate_motion
    from posetriplet.formats.demo import load_demo_mocap
    from posetriplet.humanoid.model import DEFAULT_BONE_LENGTHS
    from posetriplet.views import view_motion

    clips = load_demo_mocap()
    seen = view_motion(clips.select([clips.index("walk"), clips.index("kick")]), CameraSampler(seed=2), 1,
                       keep_3d=False)
    model = random_model((3, 3, 3))
    default = np.asarray(DEFAULT_BONE_LENGTHS)
    humanoid = estimate_motion(model, seen, WorldConfig(), default, progress=False)
    fitted = estimate_motion(model, seen, WorldConfig(body="estimated"), default, progress=False)
    np.testing.assert_array_equal(fitted.frames["joints_3d_camera"], humanoid.frames["joints_3d_camera"])
    own = skeleton.mean_bone_lengths(fitted.frames["joints_3d_camera"])
    assert np.abs(own - default).max() > 0.01  # a random net's proportions are not the humanoid's
    # recorded unrounded: the body the imitator rebuilds from it is the very one
    assert humanoid.attrs["body"] == {"bone_lengths": default.tolist(), "from": "humanoid"}
    assert fitted.attrs["body"]["from"] == "estimates"
    np.testing.assert_array_equal(fitted.attrs["body"]["bone_lengths"], own)
    # Every frame of every sequence is rebuilt with the one fitted body.
    np.testing.assert_allclose(skeleton.bone_lengths(fitted.frames["joints_3d"]),
                               np.broadcast_to(own, (fitted.num_frames, 16)), atol=1e-5)
    np.testing.assert_allclose(skeleton.bone_lengths(humanoid.frames["joints_3d"]),
                               np.broadcast_to(default, (humanoid.num_frames, 16)), atol=1e-5)
    with pytest.raises(InputError, match="unknown body"):
        WorldConfig(body="measured")
