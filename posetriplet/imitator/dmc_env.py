"""The imitation task as a single dm_control ``control.Environment``.

For debugging, rendering (``env.physics.render``) and ``torchrl.envs.DMControlWrapper``;
the training loop uses :mod:`.batched_env`. Both call the same
:class:`~.task.ImitationTask` on the same arrays (with a batch of one here) and draw
episode starts from ``numpy.random.default_rng(seed)`` in the same order, so with the
same seed and actions they agree step for step (``tests/imitator/test_drivers.py``).

::

    env = make_dmc_env(references, config, seed=0, mode="train")   # dm_env API
    torchrl_env = DMControlWrapper(env)                               # TorchRL API

Observation: ``{"observation": float32 (D,)}``; action ``(A,)`` in [-1, 1]; reward a
float; an episode ends with discount 0 on termination and discount 1 (truncation) at
the clip's end or after ``env.max_episode_steps``. In ``mode="rollout"`` terminations
re-initialise from the reference (fail-safe) and are counted in ``task.terminations``.
The task's ``state`` (``sequence``, ``frame``, ``joints``, ``terms``) is public.
Physics warnings do not raise here: a diverging step resets the state from the
reference, terminates the episode (train) and is counted in ``task.num_diverged``.
"""

from __future__ import annotations

import collections

import numpy as np
from dm_control import mujoco as dm_mujoco
from dm_control.rl import control
from dm_control.suite import base
from dm_env import specs

from .. import skeleton
from ..humanoid.model import Humanoid
from ..humanoid.retarget import ReferenceMotion
from .batched_env import MODES, make_bank
from .task import ImitationTask, ImitatorConfig
from .trajectories import path_reference, random_root_path


class ImitationDMTask(base.Task):
    """dm_control ``Task`` wrapper of :class:`ImitationTask` for one environment."""

    def __init__(self, references, config: ImitatorConfig, seed: int = 0, mode: str = "train",
                 humanoid: Humanoid | None = None):
        if mode not in MODES:
            raise ValueError(f"unknown mode {mode!r}; modes: {', '.join(MODES)}")
        super().__init__(random=seed)
        self.config, self.mode = config, mode
        self.humanoid = humanoid if humanoid is not None else Humanoid(None, config.humanoid)
        self.bank, self.round0 = make_bank(references, self.humanoid, config, 1, mode)
        self.task = ImitationTask(self.humanoid, config, self.bank, self.round0)
        self.rng = np.random.default_rng(seed)
        self.seq = np.zeros(1, dtype=np.int64)
        self.frame = np.zeros(1, dtype=np.int64)
        self.steps = 0
        self.prev_joints = np.zeros((1, skeleton.NUM_JOINTS, 3))
        self.terminations = np.zeros(len(self.bank), dtype=np.int64)
        self.num_diverged = 0
        self._queue = 0
        self._action = np.zeros((1, self.task.action_size))
        self._result = None
        self.controller = None
        if config.env.base_controller:
            from .baseline import BaselinePolicy

            self.controller = BaselinePolicy(self.task)

    # dm_control (and DMControlWrapper.set_seed) seeds a task by assigning a RandomState to
    # ``_random``; derive the task's Generator from it.
    def __setattr__(self, name, value):
        if name == "_random" and hasattr(self, "rng"):
            self.rng = np.random.default_rng(value.randint(2 ** 31))
        super().__setattr__(name, value)

    # -- helpers ----------------------------------------------------------------------
    def _state(self, physics):
        d = physics.data
        return (d.qpos[None].copy(), d.qvel[None].copy(),
                d.site_xpos[self.humanoid.site_ids][None].copy())

    def _init_from_reference(self, physics, noise: bool):
        qpos, qvel, previous = self.task.start_state(self.seq, self.frame, self.rng if noise else None)
        mj = physics.model.ptr, physics.data.ptr
        import mujoco

        mujoco.mj_resetData(*mj)
        physics.data.qpos[:] = qpos[0]
        physics.data.qvel[:] = qvel[0]
        physics.data.ctrl[:] = qpos[0, 7:]
        physics.data.xfrc_applied[:] = 0.0
        mujoco.mj_forward(*mj)
        self.prev_joints = previous

    # -- dm_control Task API -------------------------------------------------------------
    def action_spec(self, physics):
        n = self.task.action_size
        return specs.BoundedArray((n,), np.float64, -np.ones(n), np.ones(n), name="action")

    def observation_spec(self, physics):
        return collections.OrderedDict(
            observation=specs.Array((self.task.observation_size,), np.float32, name="observation"))

    def initialize_episode(self, physics):
        if self.round0:
            path = random_root_path(self.rng, self.config.trajectory, self.config.env.control_fps,
                                    num_frames=int(self.bank.seq_length[0]))
            self.bank.replace(0, path_reference(path, self.humanoid))
            self.seq[:], self.frame[:] = 0, 0
        elif self.mode == "rollout":
            self.seq[:] = self._queue % len(self.bank)
            self._queue += 1
            self.frame[:] = 0
        else:
            self.seq[:], self.frame[:] = self.task.sample_start(self.rng, 1, self.config.env.max_episode_steps)
        self.steps = 0
        self._init_from_reference(physics, noise=self.mode == "train")
        self._result = None

    def before_step(self, action, physics):
        a = np.nan_to_num(np.asarray(action, dtype=np.float64).reshape(1, -1), nan=0.0, posinf=1.0, neginf=-1.0)
        self._policy_action = a  # (reward_terms clips the wrench it penalises)
        if self.controller is not None:  # residual policy learning, as the batched driver
            a = a + self.controller.actions(physics.data.qpos[None].copy(), physics.data.qvel[None].copy(),
                                            self.seq, self.frame)
        a = np.clip(a, -1, 1)
        self._action = a
        qpos = physics.data.qpos[None]
        target, wrench = self.task.control(a, qpos, self.seq, self.frame)
        physics.data.ctrl[:] = target[0]
        physics.data.xfrc_applied[:] = 0.0
        physics.data.xfrc_applied[self.humanoid.pelvis_id] = wrench[0]
        self._warnings_before = int(physics.data.warning.number.sum())

    def after_step(self, physics):
        import mujoco

        # Position-dependent fields at the new state, as the batched driver's
        # ``step(stage=mjSTAGE_POS)``: plain ``mj_step`` leaves them a substep behind.
        mujoco.mj_fwdPosition(physics.model.ptr, physics.data.ptr)
        task = self.task
        self.frame += 1
        self.steps += 1
        qpos, qvel, joints = self._state(physics)
        failed = task.unstable(qpos, qvel, joints, self.prev_joints)
        failed |= int(physics.data.warning.number.sum()) > self._warnings_before
        if failed.any():
            self.num_diverged += 1
            self._init_from_reference(physics, noise=False)
            qpos, qvel, joints = self._state(physics)
        penalised = self._policy_action if self.config.reward.residual_force_of == "policy" else self._action
        terms = task.reward_terms(qpos, qvel, joints, self.prev_joints, penalised, self.seq, self.frame)
        reward = task.reward(terms)
        reward[failed] = 0.0
        terminated = bool((task.terminated(qpos, joints, self.seq, self.frame) | failed)[0])
        last = bool(self.frame[0] >= self.bank.seq_length[self.seq[0]] - 1)
        if self.mode == "rollout":
            if terminated:
                self.terminations[self.seq[0]] += 1
                if not failed[0]:
                    self._init_from_reference(physics, noise=False)
                    qpos, qvel, joints = self._state(physics)
            terminated, truncated = False, last
        else:
            truncated = (last or self.steps >= self.config.env.max_episode_steps) and not terminated
        self.prev_joints = joints
        self._result = dict(reward=float(reward[0]), terms=terms[0], terminated=terminated,
                            truncated=truncated, joints=joints[0])

    def get_observation(self, physics):
        qpos, qvel, joints = self._state(physics)
        obs = self.task.observe(qpos, qvel, joints, self.seq, self.frame)[0].astype(np.float32)
        return collections.OrderedDict(observation=obs)

    def get_reward(self, physics):
        return 0.0 if self._result is None else self._result["reward"]

    def get_termination(self, physics):
        if self._result is None:
            return None
        if self._result["terminated"]:
            return 0.0
        if self._result["truncated"]:
            return 1.0
        return None

    @property
    def state(self) -> dict:
        r = self._result or {}
        return dict(sequence=int(self.seq[0]), frame=int(self.frame[0]), joints=r.get("joints"),
                    terms=r.get("terms"))


class ImitationEnvironment(control.Environment):
    """``control.Environment`` whose physics warnings are handled by the task, not raised."""

    def step(self, action):
        with self._physics.suppress_physics_errors():
            return super().step(action)

    def reset(self):
        with self._physics.suppress_physics_errors():
            return super().reset()


def make_dmc_env(references: list[ReferenceMotion] | None, config: ImitatorConfig, seed: int = 0,
                 mode: str = "train", humanoid: Humanoid | None = None) -> ImitationEnvironment:
    """The imitation task in a dm_control environment (see the module docstring)."""
    task = ImitationDMTask(references, config, seed, mode, humanoid)
    physics = dm_mujoco.Physics.from_xml_string(task.humanoid.xml, task.humanoid.mjcf_model.get_assets())
    damping = config.controller.root_damping
    if damping > 0:  # as physics.with_root_damping does for the batched driver
        from .physics import with_root_damping

        physics.model.dof_damping[:] = with_root_damping(physics.model.ptr, damping).dof_damping
    # legacy_step=False: plain mj_step, as mujoco.batch; the legacy split (mj_step2 first)
    # reuses quantities computed before the new controls were set and drifts from it.
    return ImitationEnvironment(physics, task, time_limit=float("inf"),
                                n_sub_steps=config.env.substeps, legacy_step=False)
