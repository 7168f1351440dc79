"""The imitation task, defined once and vectorised over a batch of simulations.

Both drivers (:mod:`.batched_env` over ``mujoco.batch.Batch`` and :mod:`.dmc_env` over
one dm_control ``Physics``) call the same :class:`ImitationTask` methods on arrays with a
leading batch axis ``N`` (``N = 1`` for dm_control), so they compute identical numbers.

A simulation state is ``(qpos (N, nq), qvel (N, nv), joints (N, 17, 3))``, ``joints``
being the 17 H36M sites in the world frame. Each env follows a reference clip
``sequence`` and sits at reference frame ``frame`` (the state *is* that frame's
imitation); a control step drives it towards frame ``frame + 1``.

- **Action** (``A = 29 + 6`` in [-1, 1]): PD targets ``q_ref[t+1] + (kv/kp) qd_ref[t+1]
  + action_scale * a[:29]`` (clipped to the joint ranges), and a residual root wrench
  ``a[29:35]`` (force, torque) in the heading frame, in units of ``root_force_scale``
  body weights and ``root_torque_scale`` body-weight metres (residual force control).
- **Observation**: proprioception in the heading frame (root height, root rotation
  without yaw, hinge angles and velocities, root linear/angular velocity, joints
  relative to the root) followed by, for each offset of ``env.window``, the reference
  frame ``t + offset`` seen from the simulated root (its root position and rotation,
  hinge angles, joints relative to its root), plus a flag that says whether the
  reference has a pose (0 in round 0, where pose features are zero).
- **Reward**: the paper's terms, each ``exp(-k d^2)`` with ``k`` in ``reward.scales``,
  summed with ``reward.weights`` normalised to 1 (so perfect tracking with no residual
  force scores exactly 1); round 0 uses ``reward.round0_weights`` (root terms only).
- **Termination** (``termination.rule``): ``deviation`` (default): head height off the
  reference's by more than ``termination.max_head_height_error`` or mean joint error above
  ``termination.max_joint_error``; ``fall``: the paper's fall (head or torso too low for
  the reference, or the body off its feet while the reference is on them; see
  :class:`~.task_config.TerminationConfig`); ``either``. Round 0: head below a fraction of
  standing height, or root off the path. Any sign of a diverging simulation always ends it.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from .. import skeleton
from ..errors import InputError
from ..humanoid.model import Humanoid
from ..humanoid.retarget import ReferenceMotion
from .task_config import (EnvConfig, ImitatorConfig, RewardConfig, RewardScales,  # noqa: F401
                          RewardWeights, Round0Weights, TerminationConfig, TrajectoryConfig)

J = skeleton.NUM_JOINTS
END_EFFECTORS = (*skeleton.FEET, *skeleton.HANDS, skeleton.HEAD)
#: Joints that must not touch the floor while the reference stands (all but the ankles).
NON_FOOT_JOINTS = tuple(j for j in range(J) if j not in skeleton.FEET)
NUM_ROOT_ACTIONS = 6


TERM_NAMES = tuple(f.name for f in dataclasses.fields(RewardWeights))


# --- rotations (numpy, batched) -----------------------------------------------------

def quat_to_mat(q: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` of MuJoCo quaternions ``(..., 4)`` (w, x, y, z)."""
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack([
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
    ], axis=-1).reshape(q.shape[:-1] + (3, 3))


def heading_of(rot: np.ndarray) -> np.ndarray:
    """Yaw ``(...)`` of rotations ``(..., 3, 3)``: the body x axis projected on the floor."""
    return np.arctan2(rot[..., 1, 0], rot[..., 0, 0])


def yaw_matrix(yaw: np.ndarray) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    out = np.zeros(yaw.shape + (3, 3))
    out[..., 0, 0], out[..., 0, 1], out[..., 1, 0], out[..., 1, 1] = c, -s, s, c
    out[..., 2, 2] = 1.0
    return out


def rotation_angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Geodesic angle ``(...)`` between rotations ``a`` and ``b`` ``(..., 3, 3)``."""
    trace = np.einsum("...ij,...ij->...", a, b)
    return np.arccos(np.clip(0.5 * (trace - 1.0), -1.0, 1.0))


def wrap_angle(x: np.ndarray) -> np.ndarray:
    return (x + np.pi) % (2 * np.pi) - np.pi


# --- references ---------------------------------------------------------------------

class ReferenceBank:
    """Reference clips concatenated on the frame axis, with derived per-frame features.

    ``seq_start[s]``/``seq_length[s]`` locate clip ``s``; ``index(seq, frame)`` clamps
    the frame into the clip and returns rows of the arrays ``qpos``, ``qvel``,
    ``joints``, ``rot`` (root rotation), ``joint_vel`` (finite differences of
    ``joints``) and ``has_pose``; :meth:`angular_momentum` and :meth:`foot_spin` are computed on first use.
    """

    def __init__(self, references: list[ReferenceMotion], humanoid: Humanoid, fps: float,
                 source: str = "references"):
        if not references:
            raise InputError(source, "no reference motions")
        for r in references:
            if abs(r.fps - fps) > 1e-6:
                raise InputError(source, f"clip {r.name!r} is at {r.fps:g} fps, the control rate is {fps:g}")
            if r.qpos.shape[1:] != (humanoid.nq,) or r.qvel.shape[1:] != (humanoid.nv,):
                raise InputError(source, f"clip {r.name!r} was retargeted to another humanoid "
                                         f"(qpos {r.qpos.shape[1:]}, expected ({humanoid.nq},))")
            if len(r) < 2:
                raise InputError(source, f"clip {r.name!r} has {len(r)} frame(s); at least 2 are needed")
            for name in ("qpos", "qvel", "joints"):
                if not np.isfinite(getattr(r, name)).all():
                    raise InputError(source, f"clip {r.name!r} has non-finite {name}")
        self.names = [r.name for r in references]
        self.seq_length = np.array([len(r) for r in references], dtype=np.int64)
        self.seq_start = np.concatenate([[0], np.cumsum(self.seq_length)[:-1]]).astype(np.int64)
        self.qpos = np.concatenate([r.qpos for r in references])
        self.qvel = np.concatenate([r.qvel for r in references])
        self.joints = np.concatenate([r.joints for r in references]).astype(np.float64)
        self.rot = quat_to_mat(self.qpos[:, 3:7])
        self.joint_vel = np.concatenate([_finite_velocity(r.joints, fps) for r in references])
        self.has_pose = np.concatenate([np.full(len(r), 0.0 if r.report.get("round0") else 1.0)
                                        for r in references])
        self.fps = fps
        self._model = humanoid.model
        self._pelvis = humanoid.pelvis_id
        self._feet = [humanoid.model.body(f"{side}_foot").id for side in ("l", "r")]
        self._reference_dynamics = None

    def angular_momentum(self) -> np.ndarray:
        """``(frames, 3)``: the whole body's angular momentum about its centre of mass, world
        frame (kg m^2/s), in every row, from the reference's own ``qpos`` and ``qvel`` on the
        humanoid (MuJoCo's ``subtree_angmom`` of the pelvis, the root of every body)."""
        return self._dynamics()[0]

    def foot_spin(self) -> np.ndarray:
        """``(frames, 2)``: the left and right foot's angular velocity about the vertical
        (rad/s, world frame), from the reference's own ``qpos`` and ``qvel``."""
        return self._dynamics()[1]

    def _dynamics(self) -> tuple[np.ndarray, np.ndarray]:
        # Both features come from one forward pass per frame, computed on first use.
        if self._reference_dynamics is None:
            self._reference_dynamics = self._dynamics_of(self.qpos, self.qvel)
        return self._reference_dynamics

    def _dynamics_of(self, qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        m = self._model
        d = mujoco.MjData(m)
        momentum, spin = np.empty((len(qpos), 3)), np.empty((len(qpos), 2))
        velocity = np.empty(6)
        for k, (q, v) in enumerate(zip(qpos, qvel)):
            d.qpos[:], d.qvel[:] = q, v
            mujoco.mj_forward(m, d)
            for f, body in enumerate(self._feet):
                mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, body, velocity, 0)
                spin[k, f] = velocity[2]
            mujoco.mj_subtreeVel(m, d)
            momentum[k] = d.subtree_angmom[self._pelvis]
        return momentum, spin

    def __len__(self) -> int:
        return len(self.names)

    def replace(self, s: int, reference: ReferenceMotion) -> None:
        """Overwrite clip ``s`` with a clip of the same length (round-0 slots)."""
        start, n = self.seq_start[s], self.seq_length[s]
        if len(reference) != n:
            raise ValueError(f"slot {s} holds {n} frames, got {len(reference)}")
        rows = slice(start, start + n)
        self.qpos[rows], self.qvel[rows], self.joints[rows] = reference.qpos, reference.qvel, reference.joints
        self.rot[rows] = quat_to_mat(reference.qpos[:, 3:7])
        self.joint_vel[rows] = _finite_velocity(reference.joints, self.fps)
        self.has_pose[rows] = 0.0 if reference.report.get("round0") else 1.0
        if self._reference_dynamics is not None:  # (round-0 slots change every episode: only this one)
            for cached, fresh in zip(self._reference_dynamics, self._dynamics_of(reference.qpos, reference.qvel)):
                cached[rows] = fresh

    def index(self, seq: np.ndarray, frame: np.ndarray) -> np.ndarray:
        frame = np.clip(frame, 0, self.seq_length[seq] - 1)
        return self.seq_start[seq] + frame


def _finite_velocity(joints: np.ndarray, fps: float) -> np.ndarray:
    v = np.zeros_like(joints, dtype=np.float64)
    if len(joints) > 1:
        v[1:] = np.diff(joints, axis=0) * fps
        v[0] = v[1]
    return v


# --- the task -----------------------------------------------------------------------

class ImitationTask:
    """Observations, controls, rewards and termination for a batch of envs."""

    def __init__(self, humanoid: Humanoid, config: ImitatorConfig, bank: ReferenceBank,
                 round0: bool = False):
        config.validate()
        self.humanoid, self.config, self.bank, self.round0 = humanoid, config, bank, round0
        self.env = config.env
        h = humanoid
        self.num_hinges = h.num_hinges
        self.action_size = h.num_hinges + NUM_ROOT_ACTIONS
        self.window = np.asarray(config.env.window, dtype=np.int64)
        self.lo, self.hi = h.hinge_range[:, 0], h.hinge_range[:, 1]
        self.feedforward = (h.kv / h.kp) if config.env.velocity_feedforward else np.zeros(h.nu)
        weight = h.total_mass * h.gravity
        self.wrench_scale = np.concatenate([np.full(3, config.env.root_force_scale * weight),
                                            np.full(3, config.env.root_torque_scale * weight)])
        # Damping of the root's rotation that the environments' physics applies (the
        # controller's implicit yaw damping): a residual torque too, counted by rollouts.
        self.root_damping = config.controller.root_damping
        w = config.reward.round0_weights if round0 else config.reward.weights
        weights = np.array([getattr(w, n) for n in TERM_NAMES], dtype=np.float64)
        if weights.sum() <= 0 or (weights < 0).any():
            raise InputError("config.imitator.reward", "weights must be non-negative with a positive sum")
        self.weights = weights / weights.sum()
        self.scales = np.array([getattr(config.reward.scales, n) for n in TERM_NAMES])
        self.head_standing = float(h.forward_kinematics(h.standing_qpos())[skeleton.HEAD, 2])
        self._fall_floors()
        self.proprio_size = 1 + 6 + 2 * h.num_hinges + 6 + 3 * J
        self.frame_size = 3 + 6 + h.num_hinges + 3 * J
        self.observation_size = self.proprio_size + len(self.window) * self.frame_size + 1

    # -- initial states ---------------------------------------------------------------
    def reference_state(self, seq, frame, rng: np.random.Generator | None = None):
        """``qpos``, ``qvel`` of the reference at ``frame`` (reference state initialisation)."""
        i = self.bank.index(seq, frame)
        qpos, qvel = self.bank.qpos[i].copy(), self.bank.qvel[i].copy()
        if rng is not None and self.env.init_noise > 0:
            qpos[:, 7:] = np.clip(qpos[:, 7:] + rng.normal(0, self.env.init_noise, qpos[:, 7:].shape),
                                  self.lo, self.hi)
        return qpos, qvel

    def start_state(self, seq, frame, rng: np.random.Generator | None = None):
        """``qpos``, ``qvel`` an episode starts in (or a fail-safe reset resumes in) and the world
        joints one control step before: :meth:`reference_state` and :meth:`previous_joints`,
        moved vertically together onto the floor where ``env.start_on_floor`` asks for it."""
        qpos, qvel = self.reference_state(seq, frame, rng)
        previous = self.previous_joints(seq, frame)
        if self.env.start_on_floor > 0:
            clearance = self.humanoid.floor_clearance(qpos)
            shift = np.where(clearance < self.env.start_on_floor, -clearance, 0.0)
            qpos[:, 2] += shift
            previous[..., 2] += shift[:, None]  # (previous_joints returns a new array)
        return qpos, qvel, previous

    def previous_joints(self, seq, frame):
        """World joints one control step before ``frame`` (for the foot-velocity term)."""
        i = self.bank.index(seq, frame)
        return self.bank.joints[i] - self.bank.joint_vel[i] / self.bank.fps

    # -- control -----------------------------------------------------------------------
    def control(self, action: np.ndarray, qpos: np.ndarray, seq, frame):
        """PD targets ``(N, nu)`` and the root wrench ``(N, 6)`` (world frame) of ``action``."""
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        i = self.bank.index(seq, frame + 1)
        base = self.bank.qpos[i, 7:] + self.feedforward * self.bank.qvel[i, 6:]
        target = np.clip(base + self.env.action_scale * a[:, :self.num_hinges], self.lo, self.hi)
        local = a[:, self.num_hinges:] * self.wrench_scale
        heading = yaw_matrix(heading_of(quat_to_mat(qpos[:, 3:7])))
        wrench = np.concatenate([np.einsum("nij,nj->ni", heading, local[:, :3]),
                                 np.einsum("nij,nj->ni", heading, local[:, 3:])], axis=1)
        return target, wrench

    def passive_root_torque(self, qpos, qvel) -> np.ndarray:
        """``(N, 3)`` torque, heading frame, that the physics' root damping
        (:attr:`root_damping`) applies at the state ``qpos``, ``qvel``: minus the damping
        times the root's angular velocity (zeros without it)."""
        qpos, qvel = np.atleast_2d(qpos), np.atleast_2d(qvel)
        if not self.root_damping:
            return np.zeros((len(qpos), 3))
        rot = quat_to_mat(qpos[:, 3:7])
        inv = np.swapaxes(yaw_matrix(heading_of(rot)), 1, 2)
        return -self.root_damping * np.einsum("nij,njk,nk->ni", inv, rot, qvel[:, 3:6])

    # -- observation -----------------------------------------------------------------------
    def observe(self, qpos, qvel, joints, seq, frame) -> np.ndarray:
        N, W = len(qpos), len(self.window)
        rot = quat_to_mat(qpos[:, 3:7])
        inv = np.swapaxes(yaw_matrix(heading_of(rot)), 1, 2)  # world -> heading frame
        root = qpos[:, 0:3]
        # Vectors of the current state, rotated into the heading frame in one product.
        vectors = np.concatenate([qvel[:, None, 0:3], (rot @ qvel[:, 3:6, None]).transpose(0, 2, 1),
                                  joints - root[:, None]], axis=1) @ np.swapaxes(inv, 1, 2)
        proprio = [qpos[:, 2:3], (inv @ rot)[:, :, :2].reshape(N, 6), qpos[:, 7:],
                   0.1 * qvel[:, 6:], vectors.reshape(N, -1)]
        b = self.bank
        i = b.index(np.repeat(seq, W), (frame[:, None] + self.window[None]).reshape(-1)).reshape(N, W)
        pose = b.has_pose[i][..., None]                                   # (N, W, 1)
        ref_root = b.qpos[i, 0:3]                                         # (N, W, 3)
        ref_vectors = np.concatenate([(ref_root - root[:, None])[:, :, None],
                                      b.joints[i] - ref_root[:, :, None]], axis=2)  # (N, W, 18, 3)
        ref_vectors = ref_vectors @ np.swapaxes(inv, 1, 2)[:, None]
        ref_rot = (inv[:, None] @ b.rot[i])[..., :2].reshape(N, W, 6)
        window = np.concatenate([ref_vectors[:, :, 0], ref_rot, b.qpos[i, 7:] * pose,
                                 ref_vectors[:, :, 1:].reshape(N, W, -1) * pose], axis=2)
        return np.concatenate(proprio + [window.reshape(N, -1), pose[:, 0]], axis=1)

    # -- falls ------------------------------------------------------------------------------
    def _fall_floors(self):
        """Per reference frame: the lowest head and root heights, and the lowest non-ankle
        joint, over the frames within ``termination.fall_window_seconds`` (same clip)."""
        from scipy.ndimage import minimum_filter1d

        b, t = self.bank, self.config.termination
        size = 2 * int(round(t.fall_window_seconds * b.fps)) + 1
        z = b.joints[..., 2]
        series = np.stack([z[:, skeleton.HEAD], z[:, skeleton.ROOT], z[:, list(NON_FOOT_JOINTS)].min(-1)], 1)
        floors = np.empty_like(series)
        for start, n in zip(b.seq_start, b.seq_length):
            rows = slice(start, start + n)
            floors[rows] = minimum_filter1d(series[rows], size, axis=0, mode="nearest")
        self.head_floor, self.root_floor, self.support_floor = floors.T

    def fall_parts(self, joints, seq, frame) -> dict:
        """The three kinds of fall ``(N,)`` bool each: ``head_low``, ``root_low``, ``off_feet``
        (see :class:`~.task_config.TerminationConfig`)."""
        i = self.bank.index(seq, frame)
        t = self.config.termination
        z = joints[..., 2]
        return {
            "head_low": z[:, skeleton.HEAD] < self.head_floor[i] - t.fall_head_margin,
            "root_low": z[:, skeleton.ROOT] < self.root_floor[i] - t.fall_root_margin,
            "off_feet": (z[:, list(NON_FOOT_JOINTS)].min(-1) < t.support_height)
            & (self.support_floor[i] > 2 * t.support_height),
        }

    def fell(self, joints, seq, frame) -> np.ndarray:
        """The paper's fall ``(N,)`` bool: head or torso too low, or off its feet."""
        parts = self.fall_parts(joints, seq, frame)
        return parts["head_low"] | parts["root_low"] | parts["off_feet"]

    # -- reward and termination -----------------------------------------------------------
    def reward_terms(self, qpos, qvel, joints, prev_joints, action, seq, frame) -> np.ndarray:
        """Each term ``(N, K)`` in [0, 1], ``K = len(TERM_NAMES)``, order of ``TERM_NAMES``."""
        b = self.bank
        i = b.index(seq, frame)
        fps = b.fps
        rot, ref_rot = quat_to_mat(qpos[:, 3:7]), b.rot[i]
        root, ref_root = qpos[:, 0:3], b.qpos[i, 0:3]
        ref_joints = b.joints[i]
        inv = np.swapaxes(yaw_matrix(heading_of(rot)), 1, 2)
        ref_inv = np.swapaxes(yaw_matrix(heading_of(ref_rot)), 1, 2)
        ee = list(END_EFFECTORS)
        sim_ee = np.einsum("nij,nkj->nki", inv, joints[:, ee] - root[:, None])
        ref_ee = np.einsum("nij,nkj->nki", ref_inv, ref_joints[:, ee] - ref_root[:, None])
        r_foot, l_foot = skeleton.FEET
        sim_rel = joints[:, l_foot] - joints[:, r_foot]
        ref_rel = ref_joints[:, l_foot] - ref_joints[:, r_foot]
        feet = list(skeleton.FEET)
        foot_vel = (joints[:, feet] - prev_joints[:, feet]) * fps
        ang = np.einsum("nij,nj->ni", rot, qvel[:, 3:6])
        ref_ang = np.einsum("nij,nj->ni", ref_rot, b.qvel[i, 3:6])
        wrench = np.clip(np.asarray(action, dtype=np.float64), -1, 1)[:, self.num_hinges:]
        d2 = np.stack([
            np.sum(wrap_angle(qpos[:, 7:] - b.qpos[i, 7:]) ** 2, -1),
            np.sum((qvel[:, 6:] - b.qvel[i, 6:]) ** 2, -1),
            np.sum((sim_ee - ref_ee) ** 2, axis=(-1, -2)),
            np.sum((sim_rel - ref_rel) ** 2, -1)
            + np.sum((joints[:, feet, 2] - ref_joints[:, feet, 2]) ** 2, -1),
            np.sum((foot_vel - b.joint_vel[i][:, feet]) ** 2, axis=(-1, -2)),
            (root[:, 2] - ref_root[:, 2]) ** 2,
            rotation_angle(rot, ref_rot) ** 2,
            np.sum((qvel[:, 0:3] - b.qvel[i, 0:3]) ** 2, -1),
            np.sum((ang - ref_ang) ** 2, -1),
            np.sum(wrench ** 2, -1),
            np.sum((root[:, :2] - ref_root[:, :2]) ** 2, -1),
        ], axis=1)
        return np.exp(-self.scales * d2)

    def reward(self, terms: np.ndarray) -> np.ndarray:
        return terms @ self.weights

    def terminated(self, qpos, joints, seq, frame) -> np.ndarray:
        """Fall or deviation ``(N,)`` bool (the divergence checks are the driver's)."""
        i = self.bank.index(seq, frame)
        t = self.config.termination
        head = joints[:, skeleton.HEAD, 2]
        if self.round0:
            off_path = np.linalg.norm(qpos[:, :2] - self.bank.qpos[i, :2], axis=-1)
            return (head < t.round0_min_head_fraction * self.head_standing) | \
                (off_path > t.round0_max_root_distance)
        out = np.zeros(len(joints), dtype=bool)
        if t.rule in ("deviation", "either"):
            head_error = np.abs(head - self.bank.joints[i, skeleton.HEAD, 2])
            joint_error = np.mean(np.linalg.norm(joints - self.bank.joints[i], axis=-1), axis=-1)
            out |= (head_error > t.max_head_height_error) | (joint_error > t.max_joint_error)
        if t.rule in ("fall", "either"):
            out |= self.fell(joints, seq, frame)
        return out

    def unstable(self, qpos, qvel, joints, prev_joints) -> np.ndarray:
        """Signs of a diverging simulation ``(N,)``: non-finite state or absurd speeds."""
        finite = np.isfinite(qpos).all(-1) & np.isfinite(qvel).all(-1) & np.isfinite(joints).all((-1, -2))
        with np.errstate(invalid="ignore", over="ignore"):
            speed = np.max(np.linalg.norm(joints - prev_joints, axis=-1), axis=-1) * self.bank.fps
        return ~finite | ~(speed < self.env.max_joint_speed)

    # -- episode starts ----------------------------------------------------------------------
    def sample_start(self, rng: np.random.Generator, n: int, max_steps: int):
        """Random clips (weighted by length) and start frames for reference state init."""
        lengths = self.bank.seq_length
        usable = np.maximum(lengths - 1, 1).astype(np.float64)
        seq = rng.choice(len(lengths), size=n, p=usable / usable.sum())
        frame = np.floor(rng.random(n) * np.maximum(lengths[seq] - 1, 1)).astype(np.int64)
        del max_steps
        return seq.astype(np.int64), frame
