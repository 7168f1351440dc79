"""The no-learning baseline controller: PD tracking plus a PD wrench on the root.

Joint targets are the next reference pose plus ``(kv/kp)`` times the reference velocity
(the env's base target, i.e. a zero joint action). PD alone drifts off every clip
within a fraction of a second, so the root also gets a wrench that pulls it towards
the reference root state: a gravity feed-forward of ``gravity_fraction`` body weights
(with the moment that carries it to the body's centre of mass: without it the body,
held at the pelvis, topples like a broom), the reference acceleration, and a
critically damped PD on position and orientation (in units of the total mass and of
effective inertias); the orientation's feed-forward is either the reference pelvis's angular
acceleration times those inertias or a share of the rate of change of the reference's
whole-body angular momentum (``orientation_feedforward``). The gains were picked by a small grid search on walk, run,
dance_a and kick; stiffer ones go unstable, as the wrench is held for a control step. With
``implicit_yaw_damping`` the physics applies the yaw share of the orientation damping itself, at
every physics step (``task.root_damping``), and the torque gives only the rest of it.
It is expressed as an action of the task (clipped to
[-1, 1]), so the residual-force penalty and every metric apply to it unchanged; the
learned policy must beat it on tracking error and on mean residual force.

With ``leg_support`` (``imitator.controller``) the part of the root force that the feet on the
floor can give is carried by the legs instead: it becomes leg joint torques (Jacobian transpose
at the wanted centre of pressure) added to the PD targets, and only the rest stays in the
residual wrench (docs/imitator.md, "Legs that carry the body"). With ``pivot_friction`` the
root torque also feeds forward the friction moment that a supporting box sole resists a turn
with while the reference turns that foot about the vertical (docs/imitator.md, "Pivoting feet";
off in the default profile).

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
        # One MjData per simulation, for states whose kinematics the simulator does not give.
        self._datas: list = []
        m = task.humanoid.model
        self._feet = [m.body(f"{side}_foot").id for side in ("l", "r")]
        self._soles = [m.geom(f"{side}_foot_geom").id for side in ("l", "r")]
        # The four corners of each sole, in the foot geom's frame.
        corners = np.array([[x, y, -1] for x in (-1, 1) for y in (-1, 1)], float)
        self._corners = np.stack([corners * m.geom_size[g] for g in self._soles])
        # The hinge degrees of freedom (all but the root's six) and, per foot, which of them
        # move it: those of the foot's body and its ancestors (the columns mj_jac fills).
        self._hinge_dofs = np.arange(6, m.nv)
        chain = np.zeros((2, len(self._hinge_dofs)), bool)
        for f, body in enumerate(self._feet):
            ancestors = set()
            while body > 0:
                ancestors.add(body)
                body = m.body_parentid[body]
            chain[f] = [m.jnt_bodyid[m.dof_jntid[dof]] in ancestors for dof in self._hinge_dofs]
        self._chain = chain
        # mj_jac measures a point's offset from the centre of mass of its chain's root body.
        self._roots = [m.body_rootid[body] for body in self._feet]

    def _kinematics(self, qpos, live: dict | None = None):
        """Each simulation's kinematics at ``qpos``: ``(com, pelvis_com, support)``,
        ``support`` the arrays the leg support reads (``None`` without it). ``live``: the
        simulator's own arrays of that state (``MujocoBatchPhysics.kinematics()``), read
        instead of running ``mj_kinematics`` and ``mj_comPos`` on one MjData per simulation
        (the same functions on the same state: the same bits, tested)."""
        pelvis = self.task.humanoid.pelvis_id
        legs = self.config.leg_support > 0
        if live is None:
            com, pel, support = self._kinematics_per_simulation(qpos, legs)
        else:
            com, pel = live["subtree_com"][:, pelvis], live["xipos"][:, pelvis]
            support = None
            if legs:
                support = {"sole_rot": live["geom_xmat"][:, self._soles],
                           "sole_pos": live["geom_xpos"][:, self._soles],
                           "ankle": live["xpos"][:, self._feet],
                           "cdof": live["cdof"][:, self._hinge_dofs],
                           "origin": live["subtree_com"][:, self._roots]}
        if legs:
            support["sole_rot"] = support["sole_rot"].reshape(len(qpos), 2, 3, 3)
        return com, pel, support

    def _kinematics_per_simulation(self, qpos, legs):
        m, pelvis = self.task.humanoid.model, self.task.humanoid.pelvis_id
        while len(self._datas) < len(qpos):
            self._datas.append(mujoco.MjData(m))
        n = len(qpos)
        com, pel = np.empty((n, 3)), np.empty((n, 3))
        support = None
        if legs:
            hinges = self._hinge_dofs
            support = {"sole_rot": np.empty((n, 2, 9)), "sole_pos": np.empty((n, 2, 3)),
                       "ankle": np.empty((n, 2, 3)), "cdof": np.empty((n, len(hinges), 6)),
                       "origin": np.empty((n, 2, 3))}
        for k, q in enumerate(qpos):
            d = self._datas[k]
            d.qpos[:] = q
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            com[k], pel[k] = d.subtree_com[pelvis], d.xipos[pelvis]
            if legs:
                support["sole_rot"][k] = d.geom_xmat[self._soles]
                support["sole_pos"][k] = d.geom_xpos[self._soles]
                support["ankle"][k] = d.xpos[self._feet]
                support["cdof"][k] = d.cdof[hinges]
                support["origin"][k] = d.subtree_com[self._roots]
        return com, pel, support

    def actions(self, qpos: np.ndarray, qvel: np.ndarray, seq: np.ndarray, frame: np.ndarray,
                kinematics: dict | None = None) -> np.ndarray:
        """The controller's action ``(N, A)`` at the state ``qpos``, ``qvel``; ``kinematics``:
        the simulator's own kinematics arrays of that state, if it has them (``_kinematics``)."""
        task, c, bank = self.task, self.config, self.task.bank
        com, pelvis_com, support = self._kinematics(qpos, kinematics)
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
        alpha = wr * wr * error + 2 * wr * (ref_ang - ang)
        if c.orientation_feedforward == "pelvis":
            alpha = alpha + (ref_ang_next - ref_ang) * fps
        inertia = np.array([c.tilt_inertia, c.tilt_inertia, c.yaw_inertia])
        torque = np.einsum("nji,nj->ni", inv, inertia * np.einsum("nij,nj->ni", inv, alpha))
        # The physics already damps the root's rotation by task.root_damping (implicit yaw
        # damping), at every physics step: the torque gives only the rest of the PD's damping.
        torque += task.root_damping * ang
        if c.orientation_feedforward == "angular_momentum":
            # What turns the whole body is the change of its angular momentum, which the
            # pelvis's own acceleration times a fixed inertia underestimates in fast turns
            # (spins, dance: the limbs swing out); the floor gives the rest of it.
            momentum = bank.angular_momentum()
            torque += c.angular_momentum_share * (momentum[j] - momentum[i]) * fps
        # The wrench acts at the pelvis's centre of mass, but gravity acts at the body's:
        # without this moment the supported body topples like a broom held at its foot.
        lever = com - pelvis_com
        lift = np.zeros_like(force)
        lift[:, 2] = c.gravity_fraction * m * g
        torque += np.cross(lever, lift)
        action = np.zeros((len(qpos), task.action_size))
        if c.leg_support > 0:
            spin = bank.foot_spin()[i] if c.pivot_friction > 0 else None
            hinge_torque, force, torque = self._through_legs(force, torque, com, pelvis_com, support, spin)
            action[:, :task.num_hinges] = hinge_torque / (self.task.humanoid.kp * task.env.action_scale)
        # The task applies the wrench in the heading frame, scaled: invert that.
        local = np.concatenate([np.einsum("nij,nj->ni", inv, force),
                                np.einsum("nij,nj->ni", inv, torque)], axis=1)
        action[:, task.num_hinges:] = local / task.wrench_scale
        return np.clip(action, -1.0, 1.0)

    def _through_legs(self, force, torque, com, pel, legs, spin=None):
        """Hand the part of the root force that the supporting feet can give to the legs.

        The floor can push with the wanted force ``F`` without turning the body where the line
        through the centre of mass along ``F`` meets the floor: that is the wanted centre of
        pressure. It is split between the supporting feet (on the segment between them) and
        each foot's share acts at the point of its sole nearest to it. A foot that the floor
        pushes with ``F`` at point ``p`` needs the torques ``-J_p^T F`` at its leg's joints
        (``J_p`` the Jacobian of ``p``). Returns those torques ``(N, hinges)`` and the
        residual force and torque left at the root: the root no longer gets the feet's
        forces, nor their moment ``(p - pelvis) x F``.

        ``spin``: the reference feet's angular velocities about the vertical ``(N, 2)``; with
        it the root torque also supplies ``pivot_friction`` of the friction moment that a
        supporting sole resists a pivot with (module docstring).
        """
        c, h = self.config, self.task.humanoid
        n = len(force)
        up = c.leg_support * np.maximum(force[:, 2], 0.0)
        flat = force[:, :2] / np.maximum(force[:, 2:3], 1e-9)
        flat *= np.minimum(1.0, c.friction_share / np.maximum(np.linalg.norm(flat, axis=1), 1e-9))[:, None]
        pressure = com[:, :2] - flat * com[:, 2:3]                        # wanted centre of pressure
        rot, centre, corners = legs["sole_rot"], legs["sole_pos"], self._corners   # (N, 2, 3, 3), (N, 2, 3), (2, 4, 3)
        touching = (centre[:, :, None] + corners[None] @ np.swapaxes(rot, -1, -2))[..., 2] < c.contact_height
        touches = touching.any(-1) & (up > 0)[:, None]                 # (N, 2): a foot that can push
        # A sole flat on the floor can take the whole share; one on its heel or toe (two
        # corners) half of it, on one corner a quarter.
        capacity = np.where(touches, touching.mean(-1) if c.partial_contact else 1.0, 0.0)
        if c.support_point == "ankle":
            points = legs["ankle"]
        else:
            # The centre of pressure can only be where the sole touches.
            target = np.concatenate([pressure, np.zeros((n, 1))], axis=1)
            aim = (np.swapaxes(rot, -1, -2) @ (target[:, None] - centre)[..., None])[..., 0]
            inside = touching[..., None]
            lo = np.where(inside, corners[None], np.inf).min(-2)
            hi = np.where(inside, corners[None], -np.inf).max(-2)
            local = np.where(touches[..., None], np.clip(aim, lo, hi), 0.0)
            points = centre + (rot @ local[..., None])[..., 0]
        span = points[:, 1, :2] - points[:, 0, :2]
        along = ((pressure - points[:, 0, :2])[:, None] @ span[..., None])[:, 0, 0] / \
            np.maximum((span[:, None] @ span[..., None])[:, 0, 0], 1e-9)
        t = np.clip(along, 0.0, 1.0)
        both = capacity.all(-1)[:, None]
        share = np.where(both, np.stack([1.0 - t, t], axis=1) * capacity, capacity)
        total = np.stack([flat[:, 0] * up, flat[:, 1] * up, up], axis=1)
        hinge_torque = np.zeros((n, h.num_hinges))
        residual_force, residual_torque = force.copy(), torque.copy()
        cdof = legs["cdof"]
        for f in range(2):
            pushing = share[:, f] > 0
            if not pushing.any():
                continue
            foot_force = share[:, f, None] * total
            # The Jacobian as mj_jac builds it from the motion dofs (cdof): each dof's linear
            # motion plus its rotation carried from the chain root's centre of mass to the point.
            offset = points[:, f] - legs["origin"][:, f]
            jac = cdof[..., 3:] + np.cross(cdof[..., :3], offset[:, None])          # (N, hinges, 3)
            jac[:, ~self._chain[f]] = 0.0
            # (as F^T J on a (N, 3, hinges) array: the same sums, to the bit, as mj_jac's J^T F)
            push = (foot_force[:, None] @ np.ascontiguousarray(np.swapaxes(jac, 1, 2)))[:, 0]
            hinge_torque -= np.where(pushing[:, None], push, 0.0)
            residual_force -= np.where(pushing[:, None], foot_force, 0.0)
            residual_torque -= np.where(pushing[:, None], np.cross(points[:, f] - pel, foot_force), 0.0)
        if spin is not None:
            residual_torque[:, 2] += self._pivot_torque(share * up[:, None], touching, spin)
        return hinge_torque, residual_force, residual_torque

    def _pivot_torque(self, normal, touching, spin):
        """The vertical torque ``(N,)`` that overcomes ``pivot_friction`` of the friction moment
        of soles pressed down with ``normal`` ``(N, 2)`` on their ``touching`` corners while the
        reference turns them at ``spin`` rad/s: sliding friction at each touching corner, at its
        distance from the touching corners' centre, in the direction of the turn."""
        c = self.config
        mu = self.task.humanoid.model.geom_friction[self._soles, 0]                     # (2,)
        corners = self._corners[None, :, :, :2]                                          # (1, 2, 4, 2)
        weight = touching / np.maximum(touching.sum(-1, keepdims=True), 1)                # (N, 2, 4)
        centre = (weight[..., None] * corners).sum(-2, keepdims=True)
        radius = (weight * np.linalg.norm(corners - centre, axis=-1)).sum(-1)             # (N, 2)
        turning = np.clip(spin / c.pivot_rate, -1.0, 1.0)
        return c.pivot_friction * (mu * normal * radius * turning).sum(-1)

    def __call__(self, tensordict):
        info = tensordict.get("info")
        a = self.actions(info.get("qpos").cpu().numpy(), info.get("qvel").cpu().numpy(),
                         info.get("sequence").cpu().numpy(), info.get("frame").cpu().numpy())
        tensordict.set("action", torch.as_tensor(a, dtype=torch.float32, device=tensordict.device))
        return tensordict
