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
