import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from posetriplet import skeleton
from posetriplet.errors import InputError
from posetriplet.humanoid import retarget as retarget_module
from posetriplet.humanoid.retarget import (SanitizeLimits, mpjpe, reference_from_joints,
                                           references_from_motion_set, resample, retarget,
                                           sanitize_joints)
from posetriplet.store import MotionSet


@pytest.mark.parametrize("clip", ["walk", "kick", "cartwheel", "crawl", "backflip"])
def test_retarget_then_fk_reproduces_mocap(humanoid, demo, clip):
    joints = demo[clip][0]
    report = {}
    qpos = retarget(joints, humanoid, report)
    assert qpos.shape == (len(joints), humanoid.nq)
    assert np.all(qpos[:, 7:] >= humanoid.hinge_range[:, 0] - 1e-12)
    assert np.all(qpos[:, 7:] <= humanoid.hinge_range[:, 1] + 1e-12)
    assert mpjpe(humanoid.forward_kinematics(qpos), joints) < 0.005


def test_retarget_is_equivariant_to_rigid_motion(humanoid, demo):
    joints = demo["walk"][0]
    rot = Rotation.from_euler("z", 77, degrees=True).as_matrix()
    moved = joints @ rot.T + np.array([3.0, -2.0, 0.0])
    qpos = retarget(moved, humanoid)
    assert mpjpe(humanoid.forward_kinematics(qpos), moved) < 0.005
    assert np.allclose(qpos[:, 7:], retarget(joints, humanoid)[:, 7:], atol=1e-6)


def test_noisy_input_stays_close(humanoid, demo):
    joints = demo["dance_a"][0]
    noisy = joints + np.random.default_rng(0).normal(0, 0.02, joints.shape)
    fk = humanoid.forward_kinematics(retarget(noisy, humanoid))
    assert np.isfinite(fk).all()
    # No worse than the noise itself (about 32 mm per joint for 20 mm per axis).
    assert mpjpe(fk, joints) < 0.045


def test_impossible_pose_is_clamped(humanoid, demo):
    joints = demo["walk"][0][:10].copy()
    # Bend the right knee forwards by 90 degrees (a knee cannot hyperextend that far).
    knee, ankle = skeleton.JOINT_INDEX["r_knee"], skeleton.JOINT_INDEX["r_ankle"]
    thigh = joints[:, knee] - joints[:, skeleton.JOINT_INDEX["r_hip"]]
    length = np.linalg.norm(joints[:, ankle] - joints[:, knee], axis=-1, keepdims=True)
    forward = np.cross(thigh, [0.0, 1.0, 0.0])
    joints[:, ankle] = joints[:, knee] + length * forward / np.linalg.norm(forward, axis=-1, keepdims=True)
    report = {}
    qpos = retarget(joints, humanoid, report)
    assert report["clamped"] > 0
    i = humanoid.hinge_names.index("r_shin_y")
    assert np.all(qpos[:, 7 + i] >= humanoid.hinge_range[i, 0] - 1e-12)


def _largest_hinge_step(qpos: np.ndarray) -> float:
    return float(np.abs(np.diff(qpos[:, 7:], axis=0)).max())


@pytest.mark.parametrize("clip", ["cartwheel", "punch"])
def test_joint_angles_do_not_swing_where_the_joints_do_not(humanoid, demo, clip):
    # Arms raised through gimbal lock and elbows through straight: the previous solver's
    # shoulder angles turned by half a turn in a frame here (3.24 and 3.16 rad) while the
    # joint positions moved a few centimetres; a servo chasing that flails the arm.
    ref = reference_from_joints(*demo[clip], humanoid, 30.0, clip)
    assert _largest_hinge_step(ref.qpos) < 1.5
    assert ref.report["retarget_mpjpe"] < 0.005


def test_euler_angles_near_gimbal_lock_are_spread_over_frames():
    # A rotation passing 0.02 rad from the yxz order's lock (middle angle pi/2), turning
    # 0.05 rad a frame: its exact angles swing 1.2 rad in one frame.
    t = np.linspace(0.0, 1.0, 31)
    path = Rotation.from_euler("X", np.pi / 2) * Rotation.from_rotvec(
        np.stack([np.full_like(t, 0.02), 1.5 * (t - 0.5), 0.75 * (t - 0.5)], axis=1))
    exact = np.unwrap(path.as_euler("YXZ"), axis=0)
    assert np.abs(np.diff(exact, axis=0)).max() > 1.0
    wide = np.full(3, 8.0)
    angles = retarget_module._euler(path.as_matrix(), "yxz", -wide, wide)
    assert np.abs(np.diff(angles, axis=0)).max() < 0.35
    solved = Rotation.from_euler("YXZ", angles)
    assert np.max((solved.inv() * path).magnitude()) <= retarget_module.EULER_MAX_ERROR


def test_a_straight_limb_keeps_its_twist():
    # A limb bent 5 degrees whose bend axis sits across the parent's lateral axis, tilting to
    # either side of it from frame to frame: the twist must not flip with the tilt.
    frames = 20
    upper = np.tile([1.0, 0.0, 0.0], (frames, 1))
    tilt = np.where(np.arange(frames) % 2 == 0, 0.05, -0.05)
    axis = np.stack([np.zeros(frames), tilt, np.ones(frames)], axis=1)
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    lower = Rotation.from_rotvec(np.deg2rad(5.0) * axis).apply(upper)
    lateral = np.tile([0.0, 1.0, 0.0], (frames, 1))
    frame, angle = retarget_module._limb_frame(upper, lower, lateral, +1.0)
    hinge_axis = frame[:, :, 1]
    assert np.min(np.sum(hinge_axis[1:] * hinge_axis[:-1], axis=1)) > 0.9
    # The lower bone still lies where it was (a flipped twist would mirror it, 0.17 away).
    bent = frame @ Rotation.from_rotvec(np.outer(angle, [0.0, 1.0, 0.0])).as_matrix()
    assert np.abs(bent @ np.array([0.0, 0.0, -1.0]) - lower).max() < 0.03


def test_resample(demo):
    joints, fps = demo["cartwheel"]  # 60 fps
    half = resample(joints, fps, 30.0)
    assert len(half) == (len(joints) - 1) // 2 + 1
    assert np.allclose(half, joints[::2][:len(half)])
    same = resample(joints, 30.0, 30.0)
    assert np.array_equal(same, joints)


def test_sanitize_repairs_nan_frames_and_teleports(humanoid, demo):
    joints = demo["walk"][0].copy()
    joints[5, 3] = np.nan
    joints[6] = np.nan
    joints[20:] += np.array([2.0, 0.0, 0.0])  # a 2 m teleport in one frame
    fixed, report = sanitize_joints(joints, 30.0, humanoid, "clip.npz")
    assert np.isfinite(fixed).all()
    assert report["interpolated_frames"] == 2 and report["teleports"] == 1
    speed = np.linalg.norm(np.diff(fixed[:, 0], axis=0), axis=-1) * 30.0
    assert speed.max() < SanitizeLimits().max_root_speed
    ref = reference_from_joints(joints, 30.0, humanoid, 30.0, "walk")
    assert np.isfinite(ref.qpos).all() and ref.report["teleports"] == 1


def test_sanitize_puts_feet_on_the_floor(humanoid, demo):
    joints = demo["walk"][0] + np.array([0.0, 0.0, 0.5])  # floating
    fixed, report = sanitize_joints(joints, 30.0, humanoid)
    assert report["ground_shift"] == pytest.approx(-0.5, abs=0.02)
    assert abs(fixed[:, list(skeleton.FEET), 2].min() - humanoid.config.ankle_height) < 0.01


@pytest.mark.parametrize("bad, message", [
    (lambda x: x * 1000.0, "millimetres"),
    (lambda x: x * 100.0, "centimetres"),
    (lambda x: x[:, :16], "shape"),
    (lambda x: x[:3], "frames"),
    (lambda x: np.where(np.arange(len(x))[:, None, None] % 2 == 0, np.nan, x), "non-finite"),
    (lambda x: np.zeros_like(x), "non-finite"),
])
def test_bad_input_is_rejected_with_one_line(humanoid, demo, bad, message):
    with pytest.raises(InputError) as e:
        sanitize_joints(bad(demo["walk"][0].copy()), 30.0, humanoid, "clip.npz")
    text = str(e.value)
    assert message in text and text.startswith("clip.npz:") and "\n" not in text


def test_references_from_motion_set(humanoid, demo):
    walk, kick = demo["cartwheel"], demo["kick"]
    motion = MotionSet.from_sequences(
        ["cartwheel", "kick"], [{"joints_3d": walk[0].astype(np.float32)}, {"joints_3d": kick[0].astype(np.float32)}],
        per_sequence={"fps": np.array([walk[1], kick[1]])})
    refs = references_from_motion_set(motion, humanoid, 30.0)
    assert [r.name for r in refs] == ["cartwheel", "kick"]
    assert len(refs[0]) == (len(walk[0]) - 1) // 2 + 1 and len(refs[1]) == len(kick[0])
    for r in refs:
        assert r.fps == 30.0 and r.qvel.shape == (len(r), humanoid.nv) and r.joints.shape == (len(r), 17, 3)
        assert r.report["retarget_mpjpe"] < 0.005
    with pytest.raises(InputError, match="joints_3d"):
        references_from_motion_set(MotionSet.from_sequences(["a"], [{"joints_2d": np.zeros((9, 17, 2), np.float32)}],
                                                            fps=30.0), humanoid)


def test_a_mirrored_clip_turns_the_other_way(humanoid, demo):
    from posetriplet.humanoid.retarget import mirrored_reference

    left = reference_from_joints(*demo["walker_turn_left0"], humanoid, 30.0, "walker_turn_left0")
    right = mirrored_reference(left, humanoid)
    assert right.name == "walker_turn_left0~mirrored" and right.report["mirrored"] and len(right) == len(left)
    expected = left.joints[:, skeleton.FLIP_PERMUTATION].copy()
    expected[..., 1] = -expected[..., 1]
    assert mpjpe(right.joints, expected) < 0.002          # retargeted onto the same humanoid
    lh, rh = skeleton.JOINT_NAMES.index("l_hip"), skeleton.JOINT_NAMES.index("r_hip")

    def turn(joints):  # degrees the hip line turns over the clip
        v = joints[:, lh] - joints[:, rh]
        return np.degrees(np.unwrap(np.arctan2(v[:, 1], v[:, 0]))[[0, -1]] @ [-1, 1])

    assert turn(left.joints) > 20 and turn(right.joints) == pytest.approx(-turn(left.joints), abs=1.0)
    back = mirrored_reference(right, humanoid)
    assert mpjpe(back.joints, left.joints) < 0.002
