"""Pinhole cameras: frames, projection, normalisation, look_at and the seeded sampler."""

import numpy as np
import pytest

from posetriplet import camera as cm


def test_projection_by_hand():
    intr = np.array([1000.0, 900.0, 500.0, 400.0])
    assert cm.project(np.array([0.0, 0.0, 5.0]), intr).tolist() == [500.0, 400.0]
    np.testing.assert_allclose(cm.project(np.array([1.0, -0.5, 5.0]), intr), [700.0, 310.0])
    pts = np.random.default_rng(0).normal(size=(3, 4, 17, 3)) + [0, 0, 6]
    per_cam = np.stack([intr, intr * 1.1, intr * 0.9])[:, None, None, :]
    assert cm.project(pts, per_cam).shape == (3, 4, 17, 2)
    np.testing.assert_allclose(cm.project(pts, per_cam)[1], cm.project(pts[1], intr * 1.1))


def test_world_camera_round_trip_and_centre():
    rng = np.random.default_rng(1)
    rotation, translation = cm.look_at([3.0, -4.0, 1.5], [0.0, 0.0, 1.0])
    pts = rng.normal(size=(10, 17, 3))
    back = cm.camera_to_world(cm.world_to_camera(pts, rotation, translation), rotation, translation)
    np.testing.assert_allclose(back, pts, atol=1e-12)
    cam = cm.Camera(np.array([1000.0, 1000, 500, 500]), np.array([1000.0, 1000]), rotation, translation)
    np.testing.assert_allclose(cam.center, [3.0, -4.0, 1.5])
    np.testing.assert_allclose(cam.world_to_camera(cam.center), 0.0, atol=1e-12)


def test_look_at_conventions():
    eye, target = np.array([0.0, -5.0, 1.0]), np.array([0.0, 0.0, 1.0])
    rotation, translation = cm.look_at(eye, target)
    np.testing.assert_allclose(rotation @ rotation.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(rotation) == pytest.approx(1.0)
    to_cam = lambda p: cm.world_to_camera(np.asarray(p, float), rotation, translation)
    np.testing.assert_allclose(to_cam(target), [0, 0, 5], atol=1e-12)     # straight ahead, 5 m
    assert to_cam(target + [0, 0, 1])[1] < 0                               # world up = image up (y down)
    assert to_cam(target + [1, 0, 0])[0] > 0                               # world +x is right from -y
    rolled, _ = cm.look_at(eye, target, roll=np.pi / 2)
    up = cm.world_to_camera(target + [0, 0, 1.0], rolled, -rolled @ eye)
    assert abs(up[1]) < 1e-9 and abs(up[0]) > 0.5                          # a quarter turn moves up sideways


def test_screen_normalisation():
    w, h = 1000.0, 1002.0
    px = np.array([[0.0, 0.0], [1000.0, 1002.0], [500.0, 501.0]])
    norm = cm.normalize_screen_coordinates(px, w, h)
    np.testing.assert_allclose(norm[:, 0], [-1, 1, 0])
    np.testing.assert_allclose(norm[:, 1], [-h / w, h / w, 0])
    np.testing.assert_allclose(cm.image_coordinates(norm, w, h), px)
    intr = np.array([1100.0, 1000.0, 480.0, 520.0])
    np.testing.assert_allclose(cm.normalized_to_pixels(cm.pixels_to_normalized(px, intr), intr), px)
    cam_pts = np.array([[0.3, -0.2, 4.0]])
    np.testing.assert_allclose(cm.pixels_to_normalized(cm.project(cam_pts, intr), intr), [[0.075, -0.05]])


def test_default_intrinsics():
    np.testing.assert_allclose(cm.default_intrinsics(), [1145, 1145, 500, 500])
    np.testing.assert_allclose(cm.default_intrinsics((1920, 1080)), [1145 * 1.92, 1145 * 1.92, 960, 540])
    np.testing.assert_allclose(cm.default_intrinsics((640, 480), focal=600), [600, 600, 320, 240])


def walking(T=30):
    t = np.arange(T)[:, None, None]
    joints = np.zeros((T, 17, 3))
    joints[..., 2] = np.linspace(0.1, 1.7, 17)
    return joints + t * np.array([0.03, 0.01, 0.0])


def test_sampler_is_deterministic_and_in_range():
    config = cm.CameraSamplerConfig()
    joints = walking()
    a = [cm.CameraSampler(config, seed=7).sample(joints) for _ in range(2)]
    np.testing.assert_array_equal(a[0].rotation, a[1].rotation)
    sampler_a, sampler_b = cm.CameraSampler(config, seed=7), cm.CameraSampler(config, seed=8)
    cams_a = [sampler_a.sample(joints) for _ in range(50)]
    cams_b = [sampler_b.sample(joints) for _ in range(3)]
    assert not np.allclose(cams_a[0].translation, cams_b[0].translation)
    centre = joints[:, 0, :2].mean(axis=0)
    for cam in cams_a:
        depth = cam.world_to_camera(joints)[..., 2]
        assert depth.min() >= config.min_depth
        c = cam.center
        assert config.distance[0] - 1e-9 <= np.linalg.norm(c[:2] - centre) <= config.distance[1] + 1e-9
        assert config.height[0] - 1e-9 <= c[2] <= config.height[1] + 1e-9
        assert config.focal[0] <= cam.intrinsics[0] <= config.focal[1]
        px = cam.project(joints)
        assert (px > -500).all() and (px < 1500).all()                    # the subject is roughly in view
    yaws = [np.arctan2(*(c.center[:2] - centre)[::-1]) for c in cams_a]
    assert np.ptp(yaws) > np.pi                                             # all around the subject


def test_sampler_fails_loudly_when_no_camera_fits():
    around = walking(4)
    around[..., :2] = 0.0
    for t, offset in enumerate([[60, 0], [-60, 0], [0, 60], [0, -60]]):
        around[t, :, :2] += offset          # the subject surrounds every camera position
    with pytest.raises(ValueError, match="no camera keeps every joint"):
        cm.CameraSampler(seed=0).sample(around)
