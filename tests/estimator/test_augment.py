import numpy as np
import pytest

from posetriplet.errors import InputError
from posetriplet.estimator.augment import InputNoise, fit_input_jitter, median_second_difference, person_heights
from posetriplet.estimator.config import TrainConfig


def smooth_windows(n=2048, frames=27, seed=0):
    """Windows of a smoothly moving 2D body ``(n, frames, 17, 2)`` about 0.25 high (ray slopes)."""
    rng = np.random.default_rng(seed)
    pose = rng.uniform(-0.06, 0.06, (n, 1, 17, 2))
    pose[..., 1] = np.linspace(-0.125, 0.125, 17)[None, None]
    t = np.arange(frames)[None, :, None, None] / 30.0
    phase = rng.uniform(0, 2 * np.pi, (n, 1, 17, 2))
    return (pose + 0.01 * np.sin(2 * np.pi * 1.5 * t + phase)).astype(np.float32)


def jittered(windows, sigma, seed=1):
    rng = np.random.default_rng(seed)
    return windows + rng.standard_normal(windows.shape).astype(np.float32) * sigma * \
        person_heights(windows)[:, None, None, None]


@pytest.mark.parametrize("sigma", [0.004, 0.01, 0.03])
def test_the_fit_recovers_the_jitter_of_the_real_2d(sigma):
    labeled, real = smooth_windows(seed=0), jittered(smooth_windows(seed=1), sigma)
    assert fit_input_jitter(labeled, real) == pytest.approx(sigma, rel=0.1)


def test_the_fit_is_not_fooled_by_outliers_in_the_real_2d():
    real = jittered(smooth_windows(seed=1), 0.01)
    rng = np.random.default_rng(5)
    hit = rng.random(real.shape[:3]) < 0.03
    real = real + hit[..., None] * 0.2 * 0.25 * np.array([1.0, 0.0], np.float32)
    assert fit_input_jitter(smooth_windows(seed=0), real) == pytest.approx(0.01, rel=0.15)


def test_no_jitter_when_the_labeled_2d_is_already_as_rough():
    rough = jittered(smooth_windows(seed=0), 0.02)
    assert fit_input_jitter(rough, jittered(smooth_windows(seed=1), 0.005)) == 0.0


def test_noise_has_the_asked_size_and_is_deterministic():
    clean = smooth_windows(256)
    noise = InputNoise(0.01, 0.0, (0.08, 0.3), seed=3)
    out = noise(clean)
    err = (out - clean) / person_heights(clean)[:, None, None, None]
    assert err.std() == pytest.approx(0.01, rel=0.05)
    np.testing.assert_array_equal(out, InputNoise(0.01, 0.0, (0.08, 0.3), seed=3)(clean))
    # the jittered 2D has the roughness the fit asked for
    assert median_second_difference(out) > 20 * median_second_difference(clean)


def test_outliers_hit_the_asked_share_of_joints_by_the_asked_size():
    clean = smooth_windows(512)
    out = InputNoise(0.0, 0.05, (0.1, 0.2), seed=0)(clean)
    moved = np.linalg.norm(out - clean, axis=-1) / person_heights(clean)[:, None, None]
    hit = moved > 1e-6
    assert hit.mean() == pytest.approx(0.05, abs=0.005)
    assert moved[hit].min() >= 0.1 - 1e-4 and moved[hit].max() <= 0.2 + 1e-4


def test_no_noise_leaves_the_windows_untouched():
    clean = smooth_windows(8)
    assert InputNoise(0.0, 0.0, (0.08, 0.3), seed=0)(clean) is clean


@pytest.mark.parametrize("fields, message", [({"input_jitter": "auto"}, "input_jitter"),
                                             ({"input_jitter": -0.1}, "input_jitter"),
                                             ({"input_outlier_rate": 1.5}, "input_outlier_rate"),
                                             ({"input_outlier_size": (0.3, 0.1)}, "input_outlier_size")])
def test_bad_noise_settings_get_one_line_errors(fields, message):
    with pytest.raises(InputError, match=message):
        TrainConfig(**fields)


def test_training_sizes_the_jitter_on_the_real_2d_only(tmp_path):
    """``input_jitter: fit`` is resolved from the real 2D's roughness (and recorded); without
    real 2D there is nothing to fit it to, and no jitter."""
    import dataclasses

    from posetriplet.config import load_config
    from posetriplet.estimator.jobs import train_pairs
    from posetriplet.store import MotionSet

    n, frames = 4, 60
    t = np.arange(frames) / 30.0
    rng = np.random.default_rng(0)
    base = rng.uniform(-0.3, 0.3, (n, 1, 17, 3)) + np.array([0, 0, 4.0])
    joints = (base + 0.05 * np.sin(2 * np.pi * t)[None, :, None, None]).reshape(-1, 17, 3).astype(np.float32)
    intr = np.tile(np.array([[1000.0, 1000.0, 500.0, 500.0]]), (n, 1))
    pixels = joints[..., :2] / joints[..., 2:] * 1000.0 + 500.0
    lengths = np.full(n, frames)
    names = [f"s{i}" for i in range(n)]
    pairs = MotionSet(names, lengths, {"joints_2d": pixels.astype(np.float32), "joints_3d_camera": joints},
                      {"camera_intrinsics": intr}, names, 30.0)
    noisy = pixels + rng.normal(0, 3.0, pixels.shape)
    real = MotionSet(names, lengths, {"joints_2d": noisy.astype(np.float32)}, {"camera_intrinsics": intr}, names, 30.0)
    config = load_config("smoke")
    config = dataclasses.replace(config, train=dataclasses.replace(config.train, steps=2, input_jitter="fit",
                                                                   unlabeled_batch_size=8, batch_size=16))
    _, fitted = train_pairs(pairs, config, progress=False, unlabeled=real)
    _, without = train_pairs(pairs, config, progress=False)
    assert fitted["input_jitter"] > 0.003 and without["input_jitter"] == 0.0
