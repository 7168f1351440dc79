"""The no-learning baseline controller: PD tracking plus a PD wrench on the root.

Joint targets are the next reference pose plus ``(kv/kp)`` times the reference velocity
(the env's base target, i.e. a zero joint action). PD alone drifts off every clip
within a fraction of a second, so the root also gets a wrench that pulls it towards
the reference root state: a gravity feed-forward of ``gravity_fraction`` body weights
(with the moment that carries it to the body's centre of mass: without it the body,
held at the pelvis, topples like a broom), the reference acceleration, and a
critically damped PD on position and orientation (in units of the total mass and of
effective inertias). The gains were picked by a small grid search on walk, run,
dance_a and kick; stiffer ones go unstable, as the wrench is held for a control step.
It is expressed as an action of the task (clipped to
[-1, 1]), so the residual-force penalty and every metric apply to it unchanged; the
learned policy must beat it on tracking error and on mean residual force.

Use it as a policy on either driver's tensordicts::

    policy = BaselinePolicy(env.task)
    rollout = env.rollout(1000, policy, break_when_any_done=False)
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import torch
from scipy.spatial.transform import Rotation

from .task import ImitationTask, heading_of, quat_to_mat, yaw_matrix


@dataclass(frozen=True)
class BaselineConfig:
    """Gains of the root wrench of the baseline controller."""

    gravity_fraction: float = 0.9
    """Upward feed-forward force, in body weights."""
    position_frequency: float = 1.0
    """Natural frequency (Hz) of the root position PD (critically damped)."""
    orientation_frequency: float = 2.0
    """Natural frequency (Hz) of the root orientation PD (critically damped)."""
    tilt_inertia: float = 4.0
    """Effective inertia (kg m^2) against which roll and pitch are controlled."""
    yaw_inertia: float = 0.5
    """Effective inertia (kg m^2) against which yaw is controlled (the pelvis turns the
    legs and trunk only through the servos, so it is much smaller)."""


class BaselinePolicy:
    """Callable policy: reads ``("info", "qpos"|"qvel"|"sequence"|"frame")``, writes ``action``."""

    def __init__(self, task: ImitationTask, config: BaselineConfig = BaselineConfig()):
        self.task, self.config = task, config
        self._data = mujoco.MjData(task.humanoid.model)
        self._cache = None

    def _kinematics(self, qpos):
        if self._cache is None or self._cache[0] is not qpos:
            m, d, pelvis = self.task.humanoid.model, self._data, self.task.humanoid.pelvis_id
            com, pel = np.empty((len(qpos), 3)), np.empty((len(qpos), 3))
            for n, q in enumerate(qpos):
                d.qpos[:] = q
                mujoco.mj_kinematics(m, d)
                mujoco.mj_comPos(m, d)
                com[n], pel[n] = d.subtree_com[pelvis], d.xipos[pelvis]
            self._cache = (qpos, com, pel)
        return self._cache

    def _com(self, qpos):
        return self._kinematics(qpos)[1]

    def _pelvis_com(self, qpos):
        return self._kinematics(qpos)[2]

    def actions(self, qpos: np.ndarray, qvel: np.ndarray, seq: np.ndarray, frame: np.ndarray) -> np.ndarray:
        task, c, bank = self.task, self.config, self.task.bank
        h = task.humanoid
        i, j = bank.index(seq, frame), bank.index(seq, frame + 1)
        m, g, fps = h.total_mass, h.gravity, bank.fps
        wp = 2 * np.pi * c.position_frequency
        wr = 2 * np.pi * c.orientation_frequency
        # Track the current reference frame, with the reference acceleration fed forward
        # (aiming at the next frame's position instead would double-count its motion).
        accel = (bank.qvel[j, 0:3] - bank.qvel[i, 0:3]) * fps
        force = m * (accel + wp * wp * (bank.qpos[i, 0:3] - qpos[:, 0:3])
                     + 2 * wp * (bank.qvel[i, 0:3] - qvel[:, 0:3]))
        force[:, 2] += c.gravity_fraction * m * g
        rot = quat_to_mat(qpos[:, 3:7])
        error = Rotation.from_matrix(bank.rot[i] @ np.swapaxes(rot, 1, 2)).as_rotvec()
        ang = np.einsum("nij,nj->ni", rot, qvel[:, 3:6])
        ref_ang = np.einsum("nij,nj->ni", bank.rot[i], bank.qvel[i, 3:6])
        ref_ang_next = np.einsum("nij,nj->ni", bank.rot[j], bank.qvel[j, 3:6])
        inv = np.swapaxes(yaw_matrix(heading_of(rot)), 1, 2)
        alpha = (ref_ang_next - ref_ang) * fps + wr * wr * error + 2 * wr * (ref_ang - ang)
        inertia = np.array([c.tilt_inertia, c.tilt_inertia, c.yaw_inertia])
        torque = np.einsum("nji,nj->ni", inv, inertia * np.einsum("nij,nj->ni", inv, alpha))
        # The wrench acts at the pelvis's centre of mass, but gravity acts at the body's:
        # without this moment the supported body topples like a broom held at its foot.
        lever = self._com(qpos) - self._pelvis_com(qpos)
        lift = np.zeros_like(force)
        lift[:, 2] = c.gravity_fraction * m * g
        torque += np.cross(lever, lift)
        # The task applies the wrench in the heading frame, scaled: invert that.
        local = np.concatenate([np.einsum("nij,nj->ni", inv, force),
                                np.einsum("nij,nj->ni", inv, torque)], axis=1)
        action = np.zeros((len(qpos), task.action_size))
        action[:, task.num_hinges:] = local / task.wrench_scale
        return np.clip(action, -1.0, 1.0)

    def __call__(self, tensordict):
        info = tensordict.get("info")
        a = self.actions(info.get("qpos").cpu().numpy(), info.get("qvel").cpu().numpy(),
                         info.get("sequence").cpu().numpy(), info.get("frame").cpu().numpy())
        tensordict.set("action", torch.as_tensor(a, dtype=torch.float32, device=tensordict.device))
        return tensordict
