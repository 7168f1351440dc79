import numpy as np
import pytest

from posetriplet import skeleton
from posetriplet.camera import Camera, look_at
from posetriplet.estimator.config import WorldConfig
from posetriplet.estimator.world import camera_to_world_motion, estimate_up, has_extrinsics
from posetriplet.formats.demo import load_demo_mocap

FEET = list(skeleton.FEET)


@pytest.fixture(scope="module")
def demo():
    return load_demo_mocap()


def camera_for(joints, yaw_deg=30.0, height=1.6, distance=5.0):
    centre = joints[:, 0, :2].mean(axis=0)
    yaw = np.radians(yaw_deg)
    eye = np.array([centre[0] + distance * np.cos(yaw), centre[1] + distance * np.sin(yaw), height])
    rotation, translation = look_at(eye, np.array([centre[0], centre[1], 0.9]), roll=np.radians(2.0))
    return Camera(np.array([1100.0, 1100.0, 500.0, 500.0]), np.array([1000.0, 1000.0]), rotation, translation)


def test_known_extrinsics_give_back_the_world_motion_on_the_ground(demo):
    joints = demo.sequence("walk")["joints_3d"].astype(np.float64)
    cam = camera_for(joints)
    config = WorldConfig(ankle_height=0.055)
    world, rotation, translation, info = camera_to_world_motion(
        cam.world_to_camera(joints) + [0.0, 0.0, 0.0], cam.rotation, cam.translation, config=config)
    assert info["up"] == "extrinsics"
    shift = info["ground_shift"]
    np.testing.assert_allclose(world, joints + [0, 0, shift], atol=1e-5)
    lowest = world[:, FEET, 2].min(axis=1)
    assert abs(np.quantile(lowest, config.ground_quantile) - 0.055) < 1e-5
    # The returned extrinsics map the returned world motion back onto the camera-frame input.
    np.testing.assert_allclose(world @ rotation.T + translation, cam.world_to_camera(joints), atol=1e-5)


def walking_yaw(joints):
    travel = joints[-1, 0, :2] - joints[0, 0, :2]
    return np.degrees(np.arctan2(travel[1], travel[0]))


def tilt_deg(up, camera):
    true_up = camera.rotation @ np.array([0.0, 0.0, 1.0])
    return np.degrees(np.arccos(np.clip(up @ true_up, -1, 1)))


@pytest.mark.parametrize("clip", ["walk", "walker_0walk_forward", "punch"])
def test_up_and_ground_are_recovered_without_extrinsics(demo, clip):
    joints = demo.sequence(clip)["joints_3d"].astype(np.float64)
    # Camera 5 m away on the line of travel, 1.6 m high: pitched ~8 degrees down, 2 degrees roll.
    cam = camera_for(joints, yaw_deg=walking_yaw(joints))
    x_cam = cam.world_to_camera(joints)
    camera_tilt = tilt_deg(np.array([0.0, -1.0, 0.0]), cam)
    assert camera_tilt > 7.5
    up, method = estimate_up(x_cam)
    assert method == "camera+line"
    assert tilt_deg(up, cam) < 3.0  # measured 1.9-2.1
    world, rotation, translation, info = camera_to_world_motion(x_cam, config=WorldConfig(ankle_height=0.055))
    np.testing.assert_allclose(world[0, 0, :2], 0.0, atol=1e-6)  # first root above the origin
    # Heights above the ground match the mocap's (which has its ground at z = 0).
    assert np.abs(world[..., 2] - joints[..., 2]).mean() < 0.03
    np.testing.assert_allclose(world @ rotation.T + translation, x_cam, atol=1e-5)
    np.testing.assert_allclose(rotation @ rotation.T, np.eye(3), atol=1e-9)


def test_walking_across_the_view_leaves_the_pitch_to_the_level_camera_guess(demo):
    joints = demo.sequence("walk")["joints_3d"].astype(np.float64)
    cam = camera_for(joints, yaw_deg=walking_yaw(joints) + 90.0)
    up, _ = estimate_up(cam.world_to_camera(joints))
    assert tilt_deg(up, cam) <= tilt_deg(np.array([0.0, -1.0, 0.0]), cam) + 0.5


def test_bone_lengths_are_reset_to_the_humanoid(demo):
    joints = demo.sequence("kick")["joints_3d"].astype(np.float64)
    cam = camera_for(joints, yaw_deg=100.0)
    noisy = cam.world_to_camera(joints) * 1.07  # an estimate 7 % too big
    lengths = skeleton.median_bone_lengths(joints)
    world, *_ = camera_to_world_motion(noisy, bone_lengths=lengths)
    np.testing.assert_allclose(skeleton.bone_lengths(world), np.broadcast_to(lengths, (len(world), 16)), atol=1e-5)
    assert np.quantile(world[:, FEET, 2].min(axis=1), 0.1) == pytest.approx(0.055, abs=1e-5)


def test_identity_extrinsics_count_as_unknown():
    assert not has_extrinsics(np.eye(3), np.zeros(3))
    assert not has_extrinsics(None, None)
    assert has_extrinsics(np.eye(3), np.array([0.0, 0.0, 5.0]))


def test_bad_shapes_raise():
    with pytest.raises(ValueError, match="17, 3"):
        camera_to_world_motion(np.zeros((5, 16, 3)))
