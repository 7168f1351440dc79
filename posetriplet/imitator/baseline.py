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

With ``leg_support`` (``imitator.controller``) the part of the root force that the feet on the
floor can give is carried by the legs instead: it becomes leg joint torques (Jacobian transpose
at the wanted centre of pressure) added to the PD targets, and only the rest stays in the
residual wrench (docs/imitator.md, "Legs that carry the body").

Use it as a policy on either driver's tensordicts::

    policy = BaselinePolicy(env.task)
    rollout = env.rollout(1000, policy, break_when_any_done=False)
"""

from __future__ import annotations

import mujoco
import numpy as np
import torch
from scipy.spatial.transform import Rotation

from .task import ImitationTask, heading_of, quat_to_mat, yaw_matrix
from .task_config import ControllerConfig


class BaselinePolicy:
    """Callable policy: reads ``("info", "qpos"|"qvel"|"sequence"|"frame")``, writes ``action``."""

    def __init__(self, task: ImitationTask, config: ControllerConfig | None = None):
        """``config``: the controller's gains; ``None``: the task's ``imitator.controller``."""
        self.task, self.config = task, config if config is not None else task.config.controller
        # One MjData per simulation, so that the leg support reuses the kinematics of each.
        self._datas: list = []
        self._cache = None
        m = task.humanoid.model
        self._feet = [m.body(f"{side}_foot").id for side in ("l", "r")]
        self._soles = [m.geom(f"{side}_foot_geom").id for side in ("l", "r")]
        # The four corners of each sole, in the foot geom's frame.
        corners = np.array([[x, y, -1] for x in (-1, 1) for y in (-1, 1)], float)
        self._corners = [corners * m.geom_size[g] for g in self._soles]

    def _kinematics(self, qpos):
        if self._cache is None or self._cache[0] is not qpos:
            m, pelvis = self.task.humanoid.model, self.task.humanoid.pelvis_id
            while len(self._datas) < len(qpos):
                self._datas.append(mujoco.MjData(m))
            com, pel = np.empty((len(qpos), 3)), np.empty((len(qpos), 3))
            for n, q in enumerate(qpos):
                d = self._datas[n]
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
        action = np.zeros((len(qpos), task.action_size))
        if c.leg_support > 0:
            hinge_torque, force, torque = self._through_legs(qpos, force, torque)
            action[:, :task.num_hinges] = hinge_torque / (self.task.humanoid.kp * task.env.action_scale)
        # The task applies the wrench in the heading frame, scaled: invert that.
        local = np.concatenate([np.einsum("nij,nj->ni", inv, force),
                                np.einsum("nij,nj->ni", inv, torque)], axis=1)
        action[:, task.num_hinges:] = local / task.wrench_scale
        return np.clip(action, -1.0, 1.0)

    def _through_legs(self, qpos, force, torque):
        """Hand the part of the root force that the supporting feet can give to the legs.

        The floor can push with the wanted force ``F`` without turning the body where the line
        through the centre of mass along ``F`` meets the floor: that is the wanted centre of
        pressure. It is split between the supporting feet (on the segment between them) and
        each foot's share acts at the point of its sole nearest to it. A foot that the floor
        pushes with ``F`` at point ``p`` needs the torques ``-J_p^T F`` at its leg's joints
        (``J_p`` the Jacobian of ``p``). Returns those torques ``(N, hinges)`` and the
        residual force and torque left at the root: the root no longer gets the feet's
        forces, nor their moment ``(p - pelvis) x F``.
        """
        c, h = self.config, self.task.humanoid
        m = h.model
        _, com, pel = self._kinematics(qpos)  # (and each simulation's MjData at its qpos)
        N = len(qpos)
        up = c.leg_support * np.maximum(force[:, 2], 0.0)
        flat = force[:, :2] / np.maximum(force[:, 2:3], 1e-9)
        flat *= np.minimum(1.0, c.friction_share / np.maximum(np.linalg.norm(flat, axis=1), 1e-9))[:, None]
        pressure = com[:, :2] - flat * com[:, 2:3]                        # wanted centre of pressure
        hinge_torque = np.zeros((N, h.num_hinges))
        residual_force, residual_torque = force.copy(), torque.copy()
        jac = np.zeros((3, m.nv))
        for n in range(N):
            if up[n] <= 0:
                continue
            d = self._datas[n]
            points, capacity = np.zeros((2, 3)), np.zeros(2)
            for f, geom in enumerate(self._soles):
                rot = d.geom_xmat[geom].reshape(3, 3)
                centre = d.geom_xpos[geom]
                corners = self._corners[f]
                touching = (centre + corners @ rot.T)[:, 2] < c.contact_height
                if not touching.any():
                    continue
                # A sole flat on the floor can take the whole share; one on its heel or toe
                # (two corners) half of it, on one corner a quarter.
                capacity[f] = touching.mean() if c.partial_contact else 1.0
                if c.support_point == "ankle":
                    points[f] = d.xpos[self._feet[f]]
                else:
                    # The centre of pressure can only be where the sole touches.
                    aim = rot.T @ (np.array([pressure[n, 0], pressure[n, 1], 0.0]) - centre)
                    lo, hi = corners[touching].min(0), corners[touching].max(0)
                    points[f] = centre + rot @ np.clip(aim, lo, hi)
            if not capacity.any():
                continue
            if capacity.all():
                span = points[1, :2] - points[0, :2]
                t = float(np.clip(np.dot(pressure[n] - points[0, :2], span) / max(span @ span, 1e-9), 0, 1))
                share = np.array([1.0 - t, t]) * capacity
            else:
                share = capacity
            total = np.array([flat[n, 0] * up[n], flat[n, 1] * up[n], up[n]])
            for f in np.flatnonzero(share > 0):
                foot_force = share[f] * total
                mujoco.mj_jac(m, d, jac, None, points[f], self._feet[f])
                hinge_torque[n] -= jac[:, 6:].T @ foot_force
                residual_force[n] -= foot_force
                residual_torque[n] -= np.cross(points[f] - pel[n], foot_force)
        return hinge_torque, residual_force, residual_torque

    def __call__(self, tensordict):
        info = tensordict.get("info")
        a = self.actions(info.get("qpos").cpu().numpy(), info.get("qvel").cpu().numpy(),
                         info.get("sequence").cpu().numpy(), info.get("frame").cpu().numpy())
        tensordict.set("action", torch.as_tensor(a, dtype=torch.float32, device=tensordict.device))
        return tensordict
