"""Pinhole cameras: world <-> camera frames, projection, normalisation, random sampling.

Conventions (used everywhere in the project):

- World frame: metres, **Z up**, the ground is ``z = 0`` where known.
- Camera frame: metres, x right, y down, z forward (OpenCV / VideoPose3D).
- Extrinsics map world to camera: ``X_cam = X_world @ R.T + t``; the camera centre is
  ``-R.T @ t``.
- Intrinsics are ``(fx, fy, cx, cy)`` in pixels; ``image_size`` is ``(width, height)``.
  Lens distortion is not modelled (VideoPose3D's Human3.6M distortion terms are tiny and
  are dropped on import).

All functions broadcast over leading axes, so one call handles a whole sequence or batch.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: Human3.6M-like defaults: 1000x1000 images, about 1145 px focal length.
DEFAULT_IMAGE_SIZE = (1000, 1000)
DEFAULT_FOCAL = 1145.0


@dataclass(frozen=True)
class Camera:
    """One pinhole camera.

    Attributes:
        intrinsics: ``(fx, fy, cx, cy)`` in pixels.
        image_size: ``(width, height)`` in pixels.
        rotation: ``(3, 3)`` world-to-camera rotation ``R``.
        translation: ``(3,)`` world-to-camera translation ``t`` in metres.
    """

    intrinsics: np.ndarray
    image_size: np.ndarray
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    translation: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @property
    def center(self) -> np.ndarray:
        """Camera centre in world coordinates."""
        return -self.rotation.T @ self.translation

    def world_to_camera(self, points: np.ndarray) -> np.ndarray:
        return world_to_camera(points, self.rotation, self.translation)

    def camera_to_world(self, points: np.ndarray) -> np.ndarray:
        return camera_to_world(points, self.rotation, self.translation)

    def project(self, points_world: np.ndarray) -> np.ndarray:
        """World points ``(..., 3)`` -> pixels ``(..., 2)``."""
        return project(self.world_to_camera(points_world), self.intrinsics)


def default_intrinsics(image_size=DEFAULT_IMAGE_SIZE, focal: float | None = None) -> np.ndarray:
    """Intrinsics for an image with unknown calibration.

    The principal point is the image centre; the focal length defaults to
    ``DEFAULT_FOCAL * width / 1000`` (Human3.6M's field of view, about 47 degrees).
    """
    w, h = float(image_size[0]), float(image_size[1])
    f = DEFAULT_FOCAL * w / 1000.0 if focal is None else float(focal)
    return np.array([f, f, w / 2.0, h / 2.0])


def world_to_camera(points: np.ndarray, rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """``X_cam = X_world @ R.T + t``; ``rotation`` ``(..., 3, 3)`` broadcasts over points' leading axes."""
    return np.einsum("...ij,...j->...i", rotation, points) + translation


def camera_to_world(points: np.ndarray, rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """Inverse of :func:`world_to_camera`."""
    return np.einsum("...ji,...j->...i", rotation, points - translation)


def project(points_camera: np.ndarray, intrinsics: np.ndarray) -> np.ndarray:
    """Camera-frame points ``(..., 3)`` -> pixels ``(..., 2)`` by the pinhole model.

    ``intrinsics`` ``(..., 4)`` = ``(fx, fy, cx, cy)`` broadcasts against the points'
    leading axes: ``(4,)`` for one camera, ``(N, 1, 1, 4)`` for N cameras over
    ``(N, T, J, 3)``. Depths are clamped to 1 micrometre so a point behind the camera
    never divides by zero (callers that care check depth first).
    """
    intrinsics = np.asarray(intrinsics)
    z = np.maximum(points_camera[..., 2:3], 1e-6)
    return points_camera[..., :2] / z * intrinsics[..., :2] + intrinsics[..., 2:]


def pixels_to_normalized(pixels: np.ndarray, intrinsics: np.ndarray) -> np.ndarray:
    """Pixels -> normalised image coordinates ``((u - cx) / fx, (v - cy) / fy)``.

    These are the camera-frame ray slopes ``x/z, y/z``: independent of the image size
    and focal length, which is what lets an estimator trained on virtual cameras run on
    any real camera with known (or default) intrinsics.
    """
    intrinsics = np.asarray(intrinsics, dtype=np.float64)
    return (pixels - intrinsics[..., 2:]) / intrinsics[..., :2]


def normalized_to_pixels(points: np.ndarray, intrinsics: np.ndarray) -> np.ndarray:
    """Inverse of :func:`pixels_to_normalized`."""
    intrinsics = np.asarray(intrinsics, dtype=np.float64)
    return points * intrinsics[..., :2] + intrinsics[..., 2:]


def normalize_screen_coordinates(pixels: np.ndarray, width: float, height: float) -> np.ndarray:
    """VideoPose3D's normalisation: map ``[0, w]`` to ``[-1, 1]``, keeping the aspect ratio."""
    return pixels / width * 2.0 - np.array([1.0, height / width])


def image_coordinates(normalized: np.ndarray, width: float, height: float) -> np.ndarray:
    """Inverse of :func:`normalize_screen_coordinates`."""
    return (normalized + np.array([1.0, height / width])) * width / 2.0


def look_at(eye: np.ndarray, target: np.ndarray, roll=0.0) -> tuple[np.ndarray, np.ndarray]:
    """Extrinsics ``(R, t)`` of cameras at ``eye`` looking at ``target`` (world Z up).

    ``eye`` and ``target`` are ``(..., 3)``; ``roll`` (radians, scalar or ``(...)``)
    turns the image about the optical axis. Returns ``R`` ``(..., 3, 3)`` and ``t``
    ``(..., 3)``. A camera looking straight up or down takes world x as its right.
    """
    eye = np.asarray(eye, dtype=np.float64)
    forward = np.asarray(target, dtype=np.float64) - eye
    forward = forward / np.linalg.norm(forward, axis=-1, keepdims=True)
    right = np.cross(forward, np.array([0.0, 0.0, 1.0]))
    norm = np.linalg.norm(right, axis=-1, keepdims=True)
    right = np.where(norm < 1e-6, np.array([1.0, 0.0, 0.0]), right / np.maximum(norm, 1e-12))
    down = np.cross(forward, right)
    rotation = np.stack([right, down, forward], axis=-2)  # rows
    roll = np.broadcast_to(np.asarray(roll, dtype=np.float64), eye.shape[:-1])
    c, s, z, o = np.cos(roll), np.sin(roll), np.zeros_like(roll), np.ones_like(roll)
    turn = np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2)
    rotation = turn @ rotation
    translation = -np.einsum("...ij,...j->...i", rotation, eye)
    return rotation, translation


@dataclass(frozen=True)
class StudioRigConfig:
    """A fixed multi-camera studio rig (default: four cameras placed like Human3.6M's).

    Camera ``k`` sits at ``centers[k]`` (world metres, Z up) and looks at ``target``; the
    subject moves inside the rig. This is what the demo's "real" 2D is seen through: fixed
    calibrated viewpoints, unlike the projector's random cameras.
    """

    centers: tuple[tuple[float, float, float], ...] = (
        (1.84, 4.96, 1.56), (1.76, -5.08, 1.61), (-1.85, 5.22, 1.49), (-1.79, -3.72, 1.57))
    """Camera centres, metres (Human3.6M's four, rounded)."""
    target: tuple[float, float, float] = (0.0, 0.0, 0.9)
    """The point every camera looks at, metres."""
    focal: tuple[float, ...] = (1145.0, 1149.7, 1149.1, 1145.5)
    """Focal length of each camera, pixels."""
    roll_deg: tuple[float, ...] = (0.5, -0.8, 1.2, -0.3)
    """Roll of each camera about its optical axis, degrees."""
    image_size: tuple[int, int] = DEFAULT_IMAGE_SIZE
    """``(width, height)`` of every camera's image."""


def studio_rig(config: StudioRigConfig | None = None) -> list[Camera]:
    """The cameras of a :class:`StudioRigConfig`."""
    config = config or StudioRigConfig()
    n = len(config.centers)
    if not (len(config.focal) == len(config.roll_deg) == n):
        raise ValueError(f"rig has {n} centres, {len(config.focal)} focal lengths, {len(config.roll_deg)} rolls")
    eyes = np.asarray(config.centers, dtype=np.float64)
    rotation, translation = look_at(eyes, np.broadcast_to(np.asarray(config.target, dtype=np.float64), eyes.shape),
                                    np.deg2rad(np.asarray(config.roll_deg, dtype=np.float64)))
    w, h = config.image_size
    return [Camera(np.array([f, f, w / 2.0, h / 2.0]), np.array([w, h], dtype=np.float64), rotation[k], translation[k])
            for k, f in enumerate(config.focal)]


@dataclass(frozen=True)
class CameraSamplerConfig:
    """Ranges of the seeded random camera sampler (defaults: Human3.6M-like cameras).

    Each ``(low, high)`` pair is sampled uniformly.
    """

    distance: tuple[float, float] = (4.0, 6.5)
    """Horizontal distance from the subject's mean root position, metres."""
    height: tuple[float, float] = (0.8, 2.2)
    """Camera height above the ground, metres."""
    target_height: tuple[float, float] = (0.7, 1.1)
    """Height of the point the camera looks at, metres (sets the pitch with ``height``)."""
    pitch_jitter_deg: tuple[float, float] = (-5.0, 5.0)
    """Extra pitch added to the look-at direction, degrees."""
    yaw_deg: tuple[float, float] = (0.0, 360.0)
    """Azimuth of the camera around the subject, degrees."""
    roll_deg: tuple[float, float] = (-3.0, 3.0)
    """Roll about the optical axis, degrees."""
    focal: tuple[float, float] = (1000.0, 1300.0)
    """Focal length in pixels (for ``image_size``)."""
    image_size: tuple[int, int] = DEFAULT_IMAGE_SIZE
    """``(width, height)`` in pixels; the principal point is the image centre."""
    min_depth: float = 1.0
    """Minimum camera-frame depth of any joint; closer samples are redrawn."""


class CameraSampler:
    """Seeded random cameras around a subject.

    >>> sampler = CameraSampler(CameraSamplerConfig(), seed=0)
    >>> camera = sampler.sample(joints_world)   # (T, 17, 3) -> Camera
    """

    def __init__(self, config: CameraSamplerConfig | None = None, seed: int | np.random.Generator = 0):
        self.config = config or CameraSamplerConfig()
        self.rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)

    def sample(self, joints_world: np.ndarray, max_tries: int = 20) -> Camera:
        """A camera that sees every joint of ``joints_world`` ``(T, J, 3)`` in front of it."""
        cfg, rng = self.config, self.rng
        joints_world = np.asarray(joints_world, dtype=np.float64)
        centre = joints_world[:, 0, :2].mean(axis=0)
        for _ in range(max_tries):
            yaw = np.deg2rad(rng.uniform(*cfg.yaw_deg))
            distance = rng.uniform(*cfg.distance)
            eye = np.array([centre[0] + distance * np.cos(yaw), centre[1] + distance * np.sin(yaw),
                            rng.uniform(*cfg.height)])
            target = np.array([centre[0], centre[1], rng.uniform(*cfg.target_height)])
            pitch = np.deg2rad(rng.uniform(*cfg.pitch_jitter_deg))
            target[2] += np.tan(pitch) * distance
            rotation, translation = look_at(eye, target, np.deg2rad(rng.uniform(*cfg.roll_deg)))
            focal = rng.uniform(*cfg.focal)
            camera = Camera(
                intrinsics=np.array([focal, focal, cfg.image_size[0] / 2, cfg.image_size[1] / 2]),
                image_size=np.array(cfg.image_size, dtype=np.float64),
                rotation=rotation,
                translation=translation,
            )
            if camera.world_to_camera(joints_world)[..., 2].min() >= cfg.min_depth:
                return camera
        raise ValueError(
            f"no camera keeps every joint {cfg.min_depth} m in front of it after {max_tries} tries; "
            "the motion travels further than the sampler's distance range")
