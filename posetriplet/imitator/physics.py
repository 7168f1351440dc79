"""Physics backends of the batched imitation environment.

:class:`~.batched_env.BatchedImitationEnv` runs the same :class:`~.task.ImitationTask`
(controls, observations, rewards, terminations) over either backend; only the stepping
differs. A backend holds ``num_envs`` simulations of one humanoid model and offers:

- ``qpos`` ``(N, nq)``, ``qvel`` ``(N, nv)``, ``site_xpos`` ``(N, nsite, 3)``: float64 numpy
  arrays of the current state (current after every :meth:`set_state` and :meth:`step`; the
  same array objects for the backend's whole life);
- ``set_state(ids, qpos, qvel, ctrl)``: reset simulations ``ids`` to the model defaults, then
  put them in this state (with these controls, no applied force) and compute their kinematics;
- ``step(ctrl, body, wrench, nstep) -> failed``: set every simulation's controls ``(N, nu)``
  and the wrench ``(N, 6)`` (force, torque, world frame) applied at ``body``, advance by
  ``nstep`` physics steps, compute the kinematics of the new state, and return a ``(N,)``
  bool array of the simulations that the engine itself saw fail (the task adds its own
  checks: non-finite state, absurd speeds);
- ``kinematics()``: the live arrays ``subtree_com``, ``xipos``, ``xpos``, ``geom_xpos``,
  ``geom_xmat``, ``cdof`` (each ``(N, ...)``) of the current state, which every
  :meth:`set_state` and :meth:`step` computes, or ``None`` where the backend cannot give
  them cheaply (the no-learning controller then computes them per simulation);
- ``name`` (``"mujoco"`` or ``"warp"``), ``num_envs``.

Both are built on :func:`with_root_damping` of the humanoid's model (the controller's implicit
yaw damping, when it has it).

Backends: :class:`MujocoBatchPhysics` here (``mujoco.batch.Batch``; its state arrays are the
live simulation rows, so a write to ``qpos``/``qvel`` reaches the simulation) and
:class:`~.warp_driver.WarpPhysics` (MuJoCo Warp; its state arrays are host copies of the
Warp arrays, which it also exposes as torch views). :func:`make_physics` picks one from
``config.env.physics``.
"""

from __future__ import annotations

import copy
import importlib.util

import mujoco
import mujoco.batch
import numpy as np
from torchrl._utils import timeit

from ..errors import InputError
from .task_config import PHYSICS_BACKENDS

KINEMATICS = ("subtree_com", "xipos", "xpos", "geom_xpos", "geom_xmat", "cdof")


class MujocoBatchPhysics:
    """``num_envs`` C MuJoCo simulations in one ``mujoco.batch.Batch`` on ``nthread`` threads."""

    name = "mujoco"

    def __init__(self, model: mujoco.MjModel, num_envs: int, nthread: int = 2):
        self.num_envs = num_envs
        self.batch = b = mujoco.batch.Batch(model, num_envs, nthread=nthread)
        self.qpos, self.qvel = b.bind("qpos"), b.bind("qvel")
        self.ctrl, self.xfrc_applied = b.bind("ctrl"), b.bind("xfrc_applied")
        self.site_xpos = b.bind("site_xpos")
        self.warning = b.warning
        # The position stage after every step and reset already holds what the controller's
        # leg support needs; reading it saves a kinematics pass per simulation per step.
        self._kinematics = {name: b.bind(name) for name in KINEMATICS}

    def kinematics(self) -> dict:
        """The live kinematics arrays of the current state (module docstring)."""
        return self._kinematics

    def set_state(self, ids: np.ndarray, qpos: np.ndarray, qvel: np.ndarray, ctrl: np.ndarray):
        self.batch.reset(ids, stage=mujoco.mjtStage.mjSTAGE_POS.value)
        self.qpos[ids] = qpos
        self.qvel[ids] = qvel
        self.ctrl[ids] = ctrl
        self.xfrc_applied[ids] = 0.0
        self.batch.forward(ids)

    def step(self, ctrl: np.ndarray, body: int, wrench: np.ndarray, nstep: int) -> np.ndarray:
        self.ctrl[:] = ctrl
        self.xfrc_applied[:, body] = wrench
        warnings_before = self.warning[:, :, 1].sum(-1)
        failed = np.zeros(self.num_envs, dtype=bool)
        try:
            with timeit("env/physics"):
                self.batch.step(nstep=nstep, stage=mujoco.mjtStage.mjSTAGE_POS.value)
        except mujoco.batch.SimulationError as e:
            failed[np.asarray(e.ids, dtype=np.int64)] = True
        failed |= self.warning[:, :, 1].sum(-1) > warnings_before
        return failed


def with_root_damping(model: mujoco.MjModel, damping: float) -> mujoco.MjModel:
    """``model`` itself, or with ``damping`` > 0 a copy whose root (free joint) rotational
    degrees of freedom are damped by ``damping`` N m s/rad (``imitator.controller.root_damping``):
    MuJoCo's implicit integrators apply it at every physics step, where a damping torque held
    for a control step goes unstable."""
    if damping <= 0:
        return model
    if model.njnt == 0 or model.jnt_type[0] != mujoco.mjtJoint.mjJNT_FREE:
        raise InputError("imitator.controller.implicit_yaw_damping", "the model's first joint is not a free root joint")
    if model.opt.integrator not in (mujoco.mjtIntegrator.mjINT_IMPLICITFAST, mujoco.mjtIntegrator.mjINT_IMPLICIT,
                                    mujoco.mjtIntegrator.mjINT_EULER):
        raise InputError("imitator.controller.implicit_yaw_damping",
                         "root damping is integrated implicitly only by the euler, implicit and implicitfast integrators")
    damped = copy.copy(model)
    damped.dof_damping[model.jnt_dofadr[0] + 3:model.jnt_dofadr[0] + 6] += damping
    return damped


def warp_available() -> bool:
    """MuJoCo Warp (and Warp) are installed."""
    return all(importlib.util.find_spec(m) is not None for m in ("mujoco_warp", "warp"))


def resolve_physics(name: str, source: str = "config.imitator.env") -> str:
    """``mujoco`` or ``warp`` for ``env.physics`` ``name`` (``auto``: warp with CUDA and MuJoCo Warp)."""
    if name not in PHYSICS_BACKENDS:
        raise InputError(source, f"physics {name!r} is not one of {', '.join(PHYSICS_BACKENDS)}")
    if name == "auto":
        import torch

        return "warp" if torch.cuda.is_available() and warp_available() else "mujoco"
    return name


def make_physics(name: str, model: mujoco.MjModel, num_envs: int, num_threads: int = 2):
    """The backend ``name`` (``env.physics``: ``mujoco``, ``warp`` or ``auto``) for ``model``."""
    resolved = resolve_physics(name)
    if resolved == "mujoco":
        return MujocoBatchPhysics(model, num_envs, nthread=num_threads)
    from .warp_driver import WarpPhysics

    return WarpPhysics(model, num_envs)
