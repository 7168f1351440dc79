"""The imitation task as a batched TorchRL environment over ``mujoco.batch.Batch`` or MuJoCo Warp.

Interface (what the PPO trainer and the rollout stage code against)::

    from posetriplet.imitator.batched_env import BatchedImitationEnv
    env = BatchedImitationEnv(references, config, num_envs=64, seed=0,
                              device="cpu", mode="train")   # or mode="rollout"

- ``references``: ``list[posetriplet.humanoid.retarget.ReferenceMotion]`` (make them
  with :func:`posetriplet.humanoid.retarget.references_from_motion_set`, which
  sanitises, resamples to ``config.env.control_fps`` and retargets a store's
  ``joints_3d``), or ``None`` for round-0 mode (random root trajectories from
  :mod:`posetriplet.imitator.trajectories`, no reference pose).
- ``config``: :class:`posetriplet.imitator.task.ImitatorConfig` (``Config.imitator``).
- ``humanoid``: optional :class:`posetriplet.humanoid.Humanoid`; default: built from
  ``config.humanoid`` (it must be the one the references were retargeted to).
- ``batch_size == [num_envs]``; all tensors on ``device``; deterministic given ``seed``.

Keys of the tensordicts (``N = num_envs``):

====================  ==============  ===================================================
key                   shape, dtype    meaning
====================  ==============  ===================================================
``observation``       (N, D) float32  proprioception in the heading frame + reference
                                      window (``env.observation_size``)
``action``            (N, A) float32  in [-1, 1]: 29 residual PD targets (x
                                      ``action_scale`` rad around the next reference
                                      pose) + 6 residual root wrench (force, torque in
                                      the heading frame, x ``root_force_scale`` body
                                      weights / body-weight metres)
``reward``            (N, 1) float32  weighted sum of the reward terms, in [0, 1]
``done``              (N, 1) bool     ``terminated | truncated``
``terminated``        (N, 1) bool     fell / deviated / diverged (train mode only)
``truncated``         (N, 1) bool     reference clip ended or episode step limit
``("info", "joints")``   (N, 17, 3) f32  simulated H36M joints, world frame, metres
``("info", "qpos")``     (N, nq) f64     simulator configuration
``("info", "qvel")``     (N, nv) f64     simulator velocity
``("info", "sequence")`` (N,) int64      index of the reference clip (-1 in round 0)
``("info", "frame")``    (N,) int64      reference frame this state corresponds to
``("info", "fail_safe")`` (N,) bool      rollout mode: the state was re-initialised
                                      from the reference this step (one termination
                                      counted for the sequence)
``("info", "pre_reset_joints")`` (N, 17, 3) f32  the simulated joints this step reached
                                      *before* any reset: equal to ``joints`` except
                                      on fail-safe frames (there: the state that
                                      failed) and NaN where the simulation diverged
``("info", "diverged")`` (N,) bool       the simulation blew up (NaN, MuJoCo warning,
                                      absurd speed) this step and was reset
``("info", "active")``   (N,) bool       rollout mode: False once the env has no clip
                                      left to play (its data is padding)
``("info", "reward_terms")`` (N, K) f32  each reward term, ``env.reward_term_names``
``("info", "applied_action")`` (N, A) f32  the action the task applied: the policy's,
                                      plus the no-learning controller's with
                                      ``env.base_controller``, clipped to [-1, 1]
====================  ==============  ===================================================

Modes:

- ``"train"``: reference state initialisation (random clip, weighted by length, and
  random start frame), early termination (``terminated``) on a fall or deviation.
- ``"rollout"``: clips are played in order ``0 .. S-1`` from frame 0, one per env at a
  time, each to its last frame (``truncated`` then; the next reset takes the next clip).
  A termination never ends the episode: the env is re-initialised from the reference
  state at the current frame (fail-safe), and ``env.terminations[sequence]`` (the
  paper's termination number) is incremented. ``env.finished`` is True once every
  clip has been played; ``env.terminations`` and ``env.diverged`` are numpy arrays.

Physics (``config.env.physics``, :mod:`.physics`): ``mujoco`` (default: ``mujoco.batch``, C
MuJoCo in float64), ``warp`` (MuJoCo Warp, :mod:`.warp_driver`: float32, on the GPU where torch
sees one) or ``auto`` (warp with CUDA, else mujoco). The task, keys, modes, fail-safe and
divergence handling are the same on both; the backend only steps (``env.physics``: set state,
set controls and the root wrench, step, read ``qpos``/``qvel``/``site_xpos``). On mujoco the
state arrays ``env._qpos``/``env._qvel`` are the live simulation rows; on warp they are host
copies (write through ``env.physics.torch`` instead). A warp simulation has diverged when its
state holds NaN, infinity or a value above 1e10 (it has no warning counters).

Attributes: ``observation_size``, ``action_size``, ``humanoid``, ``reward_term_names``,
``terminations`` (per sequence), ``diverged`` (per sequence, simulation blow-ups),
``num_diverged`` (total), ``task`` (the :class:`~.task.ImitationTask`), ``bank`` (the
references, :class:`~.task.ReferenceBank`), ``seq``/``frame`` (numpy, per env), ``physics``
(the backend; ``physics.name`` is ``"mujoco"`` or ``"warp"``).

A full ``reset()`` (no ``"_reset"`` key) in rollout mode restarts the clip queue and the
counters; a collector's partial resets (``"_reset"`` mask) take the next clip.

Performance: physics runs on ``config.env.num_threads`` threads inside
``mujoco.batch.Batch.step`` (warp: on the Warp device); observations and rewards are a few
dozen numpy calls on the whole batch. Run the policy with ``torch.set_num_threads(1)``: torch's spinning OpenMP
workers otherwise fight the MuJoCo pool for the same cores (measured on 2 cores: the
2x512 MLP 10x slower and the loop 3x slower). ``benchmarks/imitator_throughput.py``
measures the loop against raw ``mujoco.rollout``.
"""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDict
from torchrl._utils import timeit
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from .. import skeleton
from ..errors import InputError
from ..humanoid.model import Humanoid
from ..humanoid.retarget import ReferenceMotion
from .physics import make_physics, with_root_damping
from .task import TERM_NAMES, ImitationTask, ImitatorConfig, ReferenceBank
from .trajectories import path_reference, random_root_path

MODES = ("train", "rollout")


def make_bank(references, humanoid: Humanoid, config: ImitatorConfig, num_envs: int, mode: str = "rollout"):
    """The reference bank of a driver: the clips, or ``num_envs`` round-0 path slots. In
    ``train`` mode with ``env.mirrored_training`` the clips' left/right mirrors join them."""
    fps = config.env.control_fps
    if references is None:
        rng = np.random.default_rng(0)
        path = random_root_path(rng, config.trajectory, fps)
        slot = path_reference(path, humanoid)
        return ReferenceBank([slot] * num_envs, humanoid, fps), True
    references = list(references)
    if mode == "train" and config.env.mirrored_training:
        from ..humanoid.retarget import mirrored_reference

        references += [mirrored_reference(r, humanoid) for r in references]
    return ReferenceBank(references, humanoid, fps), False


class BatchedImitationEnv(EnvBase):
    """``num_envs`` imitation environments stepped together (see the module docstring)."""

    batch_locked = True

    def __init__(self, references: list[ReferenceMotion] | None, config: ImitatorConfig,
                 num_envs: int, seed: int = 0, device="cpu", mode: str = "train",
                 humanoid: Humanoid | None = None):
        if mode not in MODES:
            raise InputError("BatchedImitationEnv", f"unknown mode {mode!r}; modes: {', '.join(MODES)}")
        if num_envs < 1:
            raise InputError("BatchedImitationEnv", f"num_envs must be positive, got {num_envs}")
        super().__init__(device=device, batch_size=torch.Size([num_envs]))
        config.validate()
        self.config, self.mode, self.num_envs = config, mode, num_envs
        self.humanoid = humanoid if humanoid is not None else Humanoid(None, config.humanoid)
        bank, round0 = make_bank(references, self.humanoid, config, num_envs, mode)
        if round0 and mode == "rollout":
            raise InputError("BatchedImitationEnv", "rollout mode needs reference motions")
        self.bank, self.round0 = bank, round0
        self.task = ImitationTask(self.humanoid, config, bank, round0)
        self.observation_size = self.task.observation_size
        self.action_size = self.task.action_size
        self.reward_term_names = TERM_NAMES
        model = with_root_damping(self.humanoid.model, config.controller.root_damping)
        self.physics = make_physics(config.env.physics, model, num_envs,
                                    config.env.num_threads)
        p = self.physics
        self._qpos, self._qvel, self._sites = p.qpos, p.qvel, p.site_xpos
        N = num_envs
        self.seq = np.zeros(N, dtype=np.int64)
        self.frame = np.zeros(N, dtype=np.int64)
        self.steps = np.zeros(N, dtype=np.int64)
        self.active = np.ones(N, dtype=bool)
        self.prev_joints = np.zeros((N, skeleton.NUM_JOINTS, 3))
        S = len(bank)
        self.terminations = np.zeros(S, dtype=np.int64)
        self.diverged = np.zeros(S, dtype=np.int64)
        self.num_diverged = 0
        self._queue = 0
        self._obs = None
        self._applied = np.zeros((N, self.action_size))
        self.controller = None
        if config.env.base_controller:
            from .baseline import BaselinePolicy

            self.controller = BaselinePolicy(self.task)
        self._make_specs()
        self._set_seed(seed)

    # -- specs ------------------------------------------------------------------------------
    def _make_specs(self):
        N, h, dev = self.num_envs, self.humanoid, self.device
        info = Composite(
            joints=Unbounded((N, skeleton.NUM_JOINTS, 3), dtype=torch.float32, device=dev),
            qpos=Unbounded((N, h.nq), dtype=torch.float64, device=dev),
            qvel=Unbounded((N, h.nv), dtype=torch.float64, device=dev),
            sequence=Unbounded((N,), dtype=torch.int64, device=dev),
            frame=Unbounded((N,), dtype=torch.int64, device=dev),
            fail_safe=Categorical(2, (N,), dtype=torch.bool, device=dev),
            pre_reset_joints=Unbounded((N, skeleton.NUM_JOINTS, 3), dtype=torch.float32, device=dev),
            diverged=Categorical(2, (N,), dtype=torch.bool, device=dev),
            active=Categorical(2, (N,), dtype=torch.bool, device=dev),
            reward_terms=Unbounded((N, len(TERM_NAMES)), dtype=torch.float32, device=dev),
            applied_action=Unbounded((N, self.action_size), dtype=torch.float32, device=dev),
            shape=(N,), device=dev)
        self.observation_spec = Composite(
            observation=Unbounded((N, self.observation_size), dtype=torch.float32, device=dev),
            info=info, shape=(N,), device=dev)
        self.action_spec = Bounded(-1.0, 1.0, (N, self.action_size), dtype=torch.float32, device=dev)
        self.reward_spec = Unbounded((N, 1), dtype=torch.float32, device=dev)
        self.done_spec = Composite(
            done=Categorical(2, (N, 1), dtype=torch.bool, device=dev),
            terminated=Categorical(2, (N, 1), dtype=torch.bool, device=dev),
            truncated=Categorical(2, (N, 1), dtype=torch.bool, device=dev),
            shape=(N,), device=dev)

    def _set_seed(self, seed):
        self.seed_value = 0 if seed is None else int(seed)
        self.rng = np.random.default_rng(self.seed_value)
        return seed

    @property
    def finished(self) -> bool:
        """Rollout mode: every clip has been played to its end."""
        return self._queue >= len(self.bank) and not self.active.any()

    # -- state I/O ----------------------------------------------------------------------------
    def _joints(self) -> np.ndarray:
        return self._sites[:, self.humanoid.site_ids]

    def _init_from_reference(self, ids: np.ndarray, noise: bool):
        """Put envs ``ids`` in the reference state of their current (seq, frame)."""
        if len(ids) == 0:
            return
        qpos, qvel, previous = self.task.start_state(self.seq[ids], self.frame[ids], self.rng if noise else None)
        self.physics.set_state(ids, qpos, qvel, qpos[:, 7:])
        self.prev_joints[ids] = previous

    def _new_episode(self, ids: np.ndarray):
        if self.round0:
            for i in ids:
                path = random_root_path(self.rng, self.config.trajectory, self.config.env.control_fps,
                                        num_frames=int(self.bank.seq_length[i]))
                self.bank.replace(int(i), path_reference(path, self.humanoid))
            self.seq[ids], self.frame[ids] = ids, 0
        elif self.mode == "rollout":
            for i in ids:
                if self._queue < len(self.bank):
                    self.seq[i], self.active[i] = self._queue, True
                    self._queue += 1
                else:
                    self.active[i] = False
            self.frame[ids] = 0
        else:
            self.seq[ids], self.frame[ids] = self.task.sample_start(self.rng, len(ids),
                                                                    self.config.env.max_episode_steps)
        self.steps[ids] = 0
        self._init_from_reference(ids, noise=self.mode == "train")

    # -- EnvBase ----------------------------------------------------------------------------
    def _reset(self, tensordict=None, **kwargs):
        mask = None
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict.get("_reset").reshape(self.num_envs).cpu().numpy().astype(bool)
        if mask is None or mask.all():
            ids = np.arange(self.num_envs)
            if self.mode == "rollout" and mask is None:
                self._queue = 0
                self.terminations[:] = 0
                self.diverged[:] = 0
                self.active[:] = True
        else:
            ids = np.flatnonzero(mask)
        self._new_episode(ids)
        false = np.zeros(self.num_envs, dtype=bool)
        if self._obs is None or len(ids) == self.num_envs:
            self._obs = self.task.observe(self._qpos, self._qvel, self._joints(), self.seq, self.frame)
        else:  # only the reset envs changed
            self._obs[ids] = self.task.observe(self._qpos[ids], self._qvel[ids], self._joints()[ids],
                                               self.seq[ids], self.frame[ids])
        return self._output(self._obs, None, None, false, false, false, false, reset=True)

    def _step(self, tensordict):
        # timeit: where an environment step's time goes (benchmarks/ppo_throughput.py), at the
        # cost of two clock reads a step.
        with timeit("env/step"):
            return self._timed_step(tensordict)

    def _timed_step(self, tensordict):
        action = tensordict.get("action").detach().to("cpu", torch.float64).numpy()
        if not np.isfinite(action).all():
            action = np.nan_to_num(action, nan=0.0, posinf=1.0, neginf=-1.0)
        policy_action = action  # (reward_terms clips the wrench it penalises)
        if self.controller is not None:
            action = action + self.controller.actions(self._qpos, self._qvel, self.seq, self.frame,
                                                      self.physics.kinematics())
        action = np.clip(action, -1.0, 1.0)
        self._applied = action
        task = self.task
        target, wrench = task.control(action, self._qpos, self.seq, self.frame)
        # (the backend times its stepping as "env/physics")
        failed = self.physics.step(target, self.humanoid.pelvis_id, wrench, self.config.env.substeps)
        self.frame += 1
        self.steps += 1
        qpos, qvel, joints = self._qpos, self._qvel, self._joints()
        failed |= task.unstable(qpos, qvel, joints, self.prev_joints)
        # What the simulation reached, before any reset overwrites it: a fail-safe frame's
        # tracking error is measured on this state, not on the reference it is reset to.
        reached = joints.copy()
        reached[failed] = np.nan
        if failed.any():
            ids = np.flatnonzero(failed)
            self.num_diverged += len(ids)
            # Per-clip counts only for envs playing a clip (not rollout-mode padding).
            np.add.at(self.diverged, self.seq[ids[self.active[ids]]], 1)
            # Never let a blown-up state reach an observation or a store.
            self._init_from_reference(ids, noise=False)
            joints = self._joints()
        penalised = policy_action if self.config.reward.residual_force_of == "policy" else action
        terms = task.reward_terms(qpos, qvel, joints, self.prev_joints, penalised, self.seq, self.frame)
        reward = task.reward(terms)
        reward[failed] = 0.0
        terminated = task.terminated(qpos, joints, self.seq, self.frame) | failed
        last = self.frame >= self.bank.seq_length[self.seq] - 1
        fail_safe = np.zeros(self.num_envs, dtype=bool)
        if self.mode == "rollout":
            fail_safe = terminated & self.active
            hit = np.flatnonzero(fail_safe)
            np.add.at(self.terminations, self.seq[hit], 1)
            reset_ids = np.flatnonzero(terminated & ~failed)
            self._init_from_reference(reset_ids, noise=False)
            joints = self._joints()
            terminated = np.zeros(self.num_envs, dtype=bool)
            truncated = last
        else:
            truncated = (last | (self.steps >= self.config.env.max_episode_steps)) & ~terminated
        self.prev_joints = joints.copy()
        self._obs = task.observe(qpos, qvel, joints, self.seq, self.frame)
        return self._output(self._obs, reward, terms, terminated, truncated, failed, fail_safe, reached)

    def _output(self, obs, reward, terms, terminated, truncated, diverged, fail_safe, reached=None,
                reset=False):
        N, dev = self.num_envs, self.device
        def f32(x):  # numpy casts faster than torch.as_tensor(dtype=...)
            return torch.from_numpy(np.asarray(x, dtype=np.float32)).to(dev)
        done = terminated | truncated
        joints = self._joints()
        info = TensorDict({
            "joints": f32(joints),
            "pre_reset_joints": f32(joints if reached is None else reached),
            "qpos": torch.from_numpy(self._qpos.copy()).to(dev),
            "qvel": torch.from_numpy(self._qvel.copy()).to(dev),
            "sequence": torch.as_tensor(np.where(self.round0, -1, self.seq), device=dev),
            "frame": torch.as_tensor(self.frame.copy(), device=dev),
            "fail_safe": torch.as_tensor(fail_safe, device=dev),
            "diverged": torch.as_tensor(diverged, device=dev),
            "active": torch.as_tensor(self.active.copy(), device=dev),
            "reward_terms": f32(terms if terms is not None else np.zeros((N, len(TERM_NAMES)))),
            "applied_action": f32(self._applied if not reset else np.zeros((N, self.action_size))),
        }, batch_size=[N], device=dev)
        out = TensorDict({
            "observation": f32(obs),
            "info": info,
            "done": torch.as_tensor(done.reshape(N, 1), device=dev),
            "terminated": torch.as_tensor(terminated.reshape(N, 1), device=dev),
            "truncated": torch.as_tensor(truncated.reshape(N, 1), device=dev),
        }, batch_size=[N], device=dev)
        if not reset:
            out["reward"] = f32(reward.reshape(N, 1))
        return out
