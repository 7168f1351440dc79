"""Virtual views of world-frame 3D motion: place cameras, project, keep 2D-3D pairs.

This is the heuristic half of the ``project`` transform and what ``prepare`` uses to
turn the demo mocap into "unlabeled" 2D input.
"""

from __future__ import annotations

import numpy as np

from .camera import Camera, CameraSampler, project
from .store import MotionSet


def view_with_camera(joints_world: np.ndarray, camera: Camera) -> dict[str, np.ndarray]:
    """Frame arrays of one sequence seen by ``camera``: camera-frame 3D, pixels, confidence 1."""
    cam = camera.world_to_camera(joints_world)
    return {
        "joints_3d_camera": cam.astype(np.float32),
        "joints_2d": project(cam, camera.intrinsics).astype(np.float32),
        "confidence": np.ones(joints_world.shape[:2], dtype=np.float32),
    }


def camera_fields(cameras: list[Camera]) -> dict[str, np.ndarray]:
    """Per-sequence ``camera_*`` store arrays of a list of cameras."""
    return {
        "camera_intrinsics": np.stack([c.intrinsics for c in cameras]).astype(np.float64),
        "camera_image_size": np.stack([c.image_size for c in cameras]).astype(np.float64),
        "camera_rotation": np.stack([c.rotation for c in cameras]).astype(np.float64),
        "camera_translation": np.stack([c.translation for c in cameras]).astype(np.float64),
    }


def view_motion(motion: MotionSet, sampler: CameraSampler, views_per_sequence: int = 1,
                keep_3d: bool = True) -> MotionSet:
    """Every sequence of ``motion`` (``joints_3d`` world) seen from ``views_per_sequence``
    random cameras of ``sampler``.

    Names become ``<name>/view<k>`` when there is more than one view. With
    ``keep_3d=False`` only the 2D side (pixels, confidence, cameras) is kept: the
    "unlabeled" input of self-supervised training.
    """
    names, sources, sequences, cameras, fps = [], [], [], [], []
    rates = motion.sequence_fps()
    for i, seq in enumerate(motion):
        for k in range(views_per_sequence):
            camera = sampler.sample(seq["joints_3d"])
            frames = view_with_camera(seq["joints_3d"], camera)
            if keep_3d:
                frames["joints_3d"] = np.asarray(seq["joints_3d"], dtype=np.float32)
            else:
                del frames["joints_3d_camera"]
            names.append(f"{seq['name']}/view{k}" if views_per_sequence > 1 else seq["name"])
            sources.append(seq["source"])
            sequences.append(frames)
            cameras.append(camera)
            fps.append(rates[i])
    per_sequence = {"fps": np.array(fps, dtype=np.float64), **camera_fields(cameras)}
    return MotionSet.from_sequences(names, sequences, per_sequence=per_sequence, sources=sources,
                                    fps=motion.fps, attrs=dict(motion.attrs))


def place_in_rig(joints_world: np.ndarray, rng: np.random.Generator, max_offset: float) -> np.ndarray:
    """``joints_world`` ``(T, J, 3)`` turned by a random yaw about its mean root and moved so
    that the mean root sits within ``max_offset`` metres of the rig's centre (the origin)."""
    j = np.asarray(joints_world, dtype=np.float64)
    centre = j[:, 0, :2].mean(axis=0)
    yaw = rng.uniform(-np.pi, np.pi)
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.array([[c, -s], [s, c]])
    out = j.copy()
    out[..., :2] = (j[..., :2] - centre) @ rot.T
    radius, angle = max_offset * np.sqrt(rng.random()), rng.uniform(0, 2 * np.pi)
    out[..., :2] += radius * np.array([np.cos(angle), np.sin(angle)])
    return out


def view_motion_in_rig(motion: MotionSet, cameras: list[Camera], rng: np.random.Generator, *,
                       max_offset: float = 0.5, detector=None, min_depth: float = 0.5
                       ) -> tuple[MotionSet, MotionSet]:
    """Every sequence of ``motion`` placed in a fixed rig (:func:`place_in_rig`) and seen by
    each of its ``cameras``, names ``<name>/cam<k>``.

    Returns ``(observed, truth)``: ``observed`` holds what a detector reports — ``joints_2d``
    (through :func:`posetriplet.detector.detect` with ``detector``, a
    :class:`~posetriplet.detector.DetectorNoiseConfig`; exact when ``None``), ``confidence``,
    ``fps``, ``camera_intrinsics``, ``camera_image_size`` — and nothing else; ``truth`` holds,
    for the same names, the world and camera-frame 3D, the exact 2D and the full cameras
    (evaluation only).
    """
    from .detector import DetectorNoiseConfig, detect

    detector = detector or DetectorNoiseConfig(enabled=False)
    names, sources, seen, hidden, fps, used = [], [], [], [], [], []
    rates = motion.sequence_fps()
    for i, seq in enumerate(motion):
        world = place_in_rig(seq["joints_3d"], rng, max_offset)
        for k, camera in enumerate(cameras):
            frames = view_with_camera(world, camera)
            depth = frames["joints_3d_camera"][..., 2].min()
            if depth < min_depth:
                raise ValueError(f"{seq['name']}: a joint comes {depth:.2f} m close to rig camera {k}; "
                                 "lower the placement offset")
            noisy, confidence = detect(frames["joints_2d"], detector, rng)
            names.append(f"{seq['name']}/cam{k}")
            sources.append(seq["source"])
            seen.append({"joints_2d": noisy, "confidence": confidence})
            hidden.append({"joints_3d": world.astype(np.float32), "joints_3d_camera": frames["joints_3d_camera"],
                           "joints_2d_exact": frames["joints_2d"]})
            fps.append(rates[i])
            used.append(camera)
    fields = camera_fields(used)
    rates_out = np.array(fps, dtype=np.float64)
    observed = MotionSet.from_sequences(
        names, seen, sources=sources, fps=motion.fps, attrs=dict(motion.attrs),
        per_sequence={"fps": rates_out, "camera_intrinsics": fields["camera_intrinsics"],
                      "camera_image_size": fields["camera_image_size"]})
    truth = MotionSet.from_sequences(names, hidden, sources=sources, fps=motion.fps, attrs=dict(motion.attrs),
                                     per_sequence={"fps": rates_out, **fields})
    return observed, truth
