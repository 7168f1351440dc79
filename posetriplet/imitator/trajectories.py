"""Round-0 references: seeded random root paths in the ground plane.

Before the estimator has produced any motion, the imitator cannot imitate poses; the
paper starts its loop by letting the character move along random root trajectories.
A path here has a random initial heading, a speed drawn per path (ramped up from rest
over ``ramp_seconds``), and piecewise-constant curvature that changes every
``segment_seconds`` (random duration around it), integrated at the control rate.

:func:`random_root_path` returns positions ``(L, 2)``, headings ``(L,)`` and their
derivatives; :func:`path_reference` turns one into a :class:`ReferenceMotion` whose
pose is the humanoid standing upright facing along the path (the task does not reward
that pose in round 0: it only rewards following the root).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..humanoid.model import Humanoid
from ..humanoid.retarget import ReferenceMotion
from .task_config import TrajectoryConfig


@dataclass
class RootPath:
    """A root path sampled at ``fps``: ``position (L, 2)``, ``heading (L,)``,
    ``velocity (L, 2)``, ``yaw_rate (L,)``."""

    position: np.ndarray
    heading: np.ndarray
    velocity: np.ndarray
    yaw_rate: np.ndarray
    fps: float


def random_root_path(rng: np.random.Generator, config: TrajectoryConfig, fps: float,
                     start=(0.0, 0.0), num_frames: int | None = None) -> RootPath:
    """One random path starting at ``start`` (x, y) with a random heading."""
    L = int(num_frames if num_frames is not None else round(config.seconds * fps) + 1)
    dt = 1.0 / fps
    speed = rng.uniform(*config.speed_range)
    t = np.arange(L) * dt
    ramp = np.clip(t / max(config.ramp_seconds, 1e-6), 0.0, 1.0) if config.ramp_seconds > 0 \
        else np.ones(L)
    v = speed * ramp
    kappa = np.zeros(L)
    i = 0
    while i < L:
        n = max(1, int(round(rng.exponential(config.segment_seconds) * fps)))
        k = 0.0 if rng.random() < config.straight_probability else \
            rng.uniform(-config.max_curvature, config.max_curvature)
        kappa[i:i + n] = k
        i += n
    yaw_rate = v * kappa
    heading = rng.uniform(-np.pi, np.pi) + np.concatenate([[0.0], np.cumsum(yaw_rate[:-1] * dt)])
    velocity = v[:, None] * np.stack([np.cos(heading), np.sin(heading)], axis=1)
    position = np.asarray(start, dtype=np.float64) + np.concatenate(
        [np.zeros((1, 2)), np.cumsum(velocity[:-1] * dt, axis=0)])
    return RootPath(position, heading, velocity, yaw_rate, float(fps))


def path_reference(path: RootPath, humanoid: Humanoid, name: str = "round0") -> ReferenceMotion:
    """A reference that follows ``path`` standing upright (the pose is not rewarded)."""
    L = len(path.heading)
    qpos = np.tile(humanoid.standing_qpos(), (L, 1))
    qpos[:, 0:2] = path.position
    qpos[:, 3] = np.cos(0.5 * path.heading)
    qpos[:, 6] = np.sin(0.5 * path.heading)
    qvel = np.zeros((L, humanoid.nv))
    qvel[:, 0:2] = path.velocity
    qvel[:, 5] = path.yaw_rate  # local z = world z for an upright root
    joints = _standing_joints(humanoid)
    c, s = np.cos(path.heading), np.sin(path.heading)
    rot = np.zeros((L, 3, 3))
    rot[:, 0, 0], rot[:, 0, 1], rot[:, 1, 0], rot[:, 1, 1], rot[:, 2, 2] = c, -s, s, c, 1.0
    world = np.einsum("lij,kj->lki", rot, joints - joints[0]) + qpos[:, None, 0:3]
    return ReferenceMotion(name, qpos, qvel, world, path.fps, {"round0": True})


def _standing_joints(humanoid: Humanoid) -> np.ndarray:
    return humanoid.forward_kinematics(humanoid.standing_qpos())
