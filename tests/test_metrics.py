import numpy as np
import pytest
import torch

from posetriplet import metrics


def rotation_z(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


@pytest.fixture
def pose():
    return np.random.default_rng(0).normal(size=(5, 17, 3))


def test_mpjpe_hand_computed():
    target = np.zeros((1, 2, 3))
    predicted = np.array([[[3.0, 4.0, 0.0], [0.0, 0.0, 1.0]]])  # errors 5 and 1
    assert metrics.mpjpe(predicted, target) == pytest.approx(3.0)


def test_pa_mpjpe_removes_similarity(pose):
    moved = 2.5 * pose @ rotation_z(0.7).T + np.array([1.0, -2.0, 0.5])
    assert metrics.mpjpe(moved, pose) > 1.0
    assert metrics.pa_mpjpe(moved, pose) == pytest.approx(0.0, abs=1e-9)


def test_pa_mpjpe_does_not_reflect(pose):
    mirrored = pose * np.array([-1.0, 1.0, 1.0])
    # A reflection is not a similarity transform: some error must remain.
    assert metrics.pa_mpjpe(mirrored, pose) > 0.1


def test_n_mpjpe_removes_scale_only(pose):
    assert metrics.n_mpjpe(3.0 * pose, pose) == pytest.approx(0.0, abs=1e-12)
    assert metrics.n_mpjpe(pose + 1.0, pose) > 0.1


def test_torch_and_numpy_agree(pose):
    other = pose + np.random.default_rng(1).normal(scale=0.1, size=pose.shape)
    for fn in (metrics.mpjpe, metrics.pa_mpjpe, metrics.n_mpjpe, metrics.pck, metrics.auc):
        a = float(fn(other, pose))
        b = float(fn(torch.from_numpy(other), torch.from_numpy(pose)))
        assert a == pytest.approx(b, rel=1e-6), fn.__name__


def test_pck_and_auc_hand_computed():
    target = np.zeros((1, 4, 3))
    predicted = np.zeros((1, 4, 3))
    predicted[0, :, 0] = [0.0, 0.05, 0.1, 0.2]  # errors 0, 50, 100, 200 mm
    assert metrics.pck(predicted, target) == pytest.approx(0.75)
    # PCK at thresholds 0,5,...,150 mm: 1/4 at t<50, 2/4 for 50<=t<100, 3/4 for t>=100.
    expected = np.mean([0.25] * 10 + [0.5] * 10 + [0.75] * 11)
    assert metrics.auc(predicted, target) == pytest.approx(expected)


def test_velocity_and_acceleration_errors():
    t = np.arange(10, dtype=float)
    target = np.zeros((10, 1, 3))
    predicted = np.zeros((10, 1, 3))
    predicted[:, 0, 0] = 0.01 * t  # constant velocity 0.01 m/frame, no acceleration
    assert metrics.velocity_error(predicted, target, fps=30) == pytest.approx(0.3)
    assert metrics.acceleration_error(predicted, target, fps=30) == pytest.approx(0.0)


def test_foot_skating_counts_only_contact_frames():
    joints = np.zeros((3, 17, 3))
    joints[:, :, 2] = 1.0
    feet = list(metrics.skeleton.FEET)
    joints[:, feet, 2] = 0.05  # planted
    joints[:, feet[0], 0] = [0.0, 0.1, 0.2]  # one foot slides 0.1 m per frame
    # contact pairs: 2 frame pairs x 2 feet = 4; speeds 3 m/s, 3 m/s, 0, 0 at 30 fps
    assert metrics.foot_skating(joints, fps=30) == pytest.approx(1.5)
    joints[:, feet, 2] = 0.5  # airborne: no contact at all
    assert metrics.foot_skating(joints, fps=30) == 0.0


def test_ground_penetration_and_floating():
    joints = np.ones((4, 17, 3))
    joints[0, 3, 2] = -0.02
    joints[1, 3, 2] = -0.04
    assert metrics.ground_penetration(joints) == pytest.approx(0.015)
    joints = np.ones((4, 17, 3))
    joints[:2, list(metrics.skeleton.FEET), 2] = 0.05
    assert metrics.floating(joints) == pytest.approx(0.5)


def test_jitter_is_zero_for_quadratic_motion():
    t = np.arange(8, dtype=float)
    joints = np.zeros((8, 17, 3))
    joints[..., 0] = (0.5 * t ** 2)[:, None]
    assert metrics.jitter(joints, fps=30) == pytest.approx(0.0, abs=1e-9)
    joints[..., 0] = (t ** 3 / 6.0)[:, None]  # unit jerk per frame^3
    assert metrics.jitter(joints, fps=2) == pytest.approx(8.0)


def test_shape_mismatch_is_an_error():
    with pytest.raises(ValueError, match="shape"):
        metrics.mpjpe(np.zeros((2, 17, 3)), np.zeros((2, 16, 3)))
