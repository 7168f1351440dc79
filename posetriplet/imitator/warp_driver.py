"""The imitation task's physics on MuJoCo Warp (``imitator.env.physics: warp``).

:class:`WarpPhysics` is the MuJoCo Warp backend of :mod:`.physics`: the same
:class:`~.batched_env.BatchedImitationEnv`, task, rewards and observations as over
``mujoco.batch``, with the stepping done by ``mujoco_warp`` on ``num_envs`` worlds::

    config = dataclasses.replace(config, env=dataclasses.replace(config.env, physics="warp"))
    env = BatchedImitationEnv(references, config, num_envs=4096)

- **Torch views, no copies of the simulation**: ``physics.torch[name]`` for ``qpos``, ``qvel``,
  ``qacc``, ``ctrl``, ``xfrc_applied`` ``(N, nbody, 6)``, ``site_xpos`` ``(N, nsite, 3)``,
  ``overflow`` are ``wp.to_torch`` views of the Warp arrays (same memory, on the Warp device).
  The controls and the root wrench are written through them, the ``nstep`` substeps, the
  kinematics of the new state and the divergence checks run on the device (on CUDA, one
  captured graph per ``nstep``), and nothing of the simulation crosses to the host but what
  the numpy task reads: one host copy of ``qpos``, ``qvel``, ``site_xpos`` and the failure
  mask per control step (the ``qpos``/``qvel``/``site_xpos`` float64 attributes), and the
  controls and wrench going the other way. On the CPU device the views are plain host memory.
- **float32**: MuJoCo Warp computes in single precision (C MuJoCo: double); it matched
  ``mujoco.batch`` to :func:`parity_max_error` (tests/imitator/test_warp_driver.py).
- **Divergence**: MuJoCo Warp has no per-world warning counters and does not reset a world
  that blows up, so a world has failed when its ``qpos``, ``qvel`` or ``qacc`` holds a NaN, an
  infinity or a magnitude above MuJoCo's ``mjMAXVAL`` (1e10), or when its ``overflow`` flags
  (sticky until the world is reset) say that the engine dropped something at any substep:
  constraint rows past ``njmax``, contacts past the buffer shared by all worlds (flagged in
  every world); reaching the solver's iteration limits does not count (C MuJoCo does not
  warn of it either). The state is checked before the step as well as after it: a NaN
  root quaternion comes out of a MuJoCo Warp step as a finite unit quaternion. The buffers
  are sized from the model so that nothing is dropped: at most :func:`max_contacts` contacts
  per world (each geom against the floor) and :func:`max_constraint_rows` (their pyramidal
  rows plus every joint limit).
- **Device**: CUDA when torch sees it (the torch views must live where torch can reach
  them), else the CPU, where CUDA is hidden from Warp (``CUDA_VISIBLE_DEVICES=""``, unless
  already set) and Warp's CUDA-driver warning is dropped. Kernels are compiled on first use
  and cached under Warp's kernel cache (``~/.cache/warp/<version>``, ``WARP_CACHE_PATH`` moves
  it): the first run on a machine compiles, 24.6 s on this project's 2-core machine.

:func:`parity_max_error` steps the same humanoid with the same controls and root forces on
MuJoCo Warp (CPU) and on ``mujoco.batch`` and returns the largest qpos difference;
``benchmarks/warp_physics.py`` measures it and both backends' rates.
"""

from __future__ import annotations

import os
import sys
import tempfile

import mujoco
import numpy as np
import torch
from torchrl._utils import timeit

from ..errors import InputError

#: MuJoCo's ``mjMAXVAL``: a state component above it is a diverged simulation.
MAXVAL = 1e10
#: Largest number of contacts of a geom against a plane, by geom type (MuJoCo Warp's collision
#: functions); other types: 8.
PLANE_CONTACTS = {mujoco.mjtGeom.mjGEOM_SPHERE: 1, mujoco.mjtGeom.mjGEOM_CAPSULE: 2,
                  mujoco.mjtGeom.mjGEOM_ELLIPSOID: 1, mujoco.mjtGeom.mjGEOM_CYLINDER: 4,
                  mujoco.mjtGeom.mjGEOM_BOX: 8}
_CUDA_DRIVER_WARNING = "Could not find or load the NVIDIA CUDA driver"
_INSTALL = "MuJoCo Warp is not installed: pip install 'posetriplet[warp]' (the warp extra)"


def import_warp(source: str = "config.imitator.env.physics"):
    """``(warp, mujoco_warp)``, initialised; a one-line :class:`InputError` without the extra.

    Without CUDA in torch, CUDA is hidden from Warp (``CUDA_VISIBLE_DEVICES=""`` unless
    already set) and its warning that no CUDA driver was found is dropped.
    """
    cpu_only = not torch.cuda.is_available()
    if cpu_only:
        os.environ.setdefault("CUDA_VISIBLE_DEVICES", "")
    try:
        import warp as wp
        import mujoco_warp as mjw
    except ImportError as e:
        raise InputError(source, f"{_INSTALL} ({e})") from None
    if wp.config.log_level < wp.LOG_WARNING:
        wp.config.log_level = wp.LOG_WARNING  # no banner, no line per compiled module
    if cpu_only:
        _init_dropping_cuda_warning(wp)
    else:
        wp.init()
    return wp, mjw


def _init_dropping_cuda_warning(wp):
    """``wp.init()`` with its native stderr captured; every line but the CUDA-driver warning
    is written back."""
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            wp.init()
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        tmp.seek(0)
        text = tmp.read().decode(errors="replace")
    rest = [line for line in text.splitlines() if _CUDA_DRIVER_WARNING not in line]
    if rest:
        sys.stderr.write("\n".join(rest) + "\n")


def max_contacts(model: mujoco.MjModel) -> int:
    """A bound on one world's contacts: each colliding geom against each plane it may touch
    (:data:`PLANE_CONTACTS`), plus 4 for each other pair of geoms of different bodies that may
    collide (none in the project's humanoid: only geom-floor contacts are enabled)."""
    def collide(a, b):
        return bool((model.geom_contype[a] & model.geom_conaffinity[b])
                    or (model.geom_contype[b] & model.geom_conaffinity[a]))

    plane = model.geom_type == mujoco.mjtGeom.mjGEOM_PLANE
    total = 0
    for a in range(model.ngeom):
        for b in range(a + 1, model.ngeom):
            if plane[a] and plane[b] or model.geom_bodyid[a] == model.geom_bodyid[b] or not collide(a, b):
                continue
            if plane[a] or plane[b]:
                other = b if plane[a] else a
                total += PLANE_CONTACTS.get(mujoco.mjtGeom(model.geom_type[other]), 8)
            else:
                total += 4
    return max(int(total), 1)


def max_constraint_rows(model: mujoco.MjModel, contacts: int) -> int:
    """A bound on one world's constraint rows: ``contacts`` contacts of the model's largest
    condim (pyramidal: 2 (condim - 1) rows, elliptic: condim) plus every limit, equality and
    friction-loss row."""
    condim = int(model.geom_condim.max()) if model.ngeom else 1
    per_contact = 1 if condim == 1 else (2 * (condim - 1) if model.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL
                                         else condim)
    limits = int(model.jnt_limited.sum()) + int(model.tendon_limited.sum())
    equality = 6 * model.neq
    friction = int((model.dof_frictionloss > 0).sum()) + int((model.tendon_frictionloss > 0).sum())
    return contacts * per_contact + limits + equality + friction


class WarpPhysics:
    """``num_envs`` MuJoCo Warp worlds of ``model`` (the :mod:`.physics` backend interface)."""

    name = "warp"
    STATE = ("qpos", "qvel", "qacc", "ctrl", "xfrc_applied", "site_xpos", "overflow")

    def __init__(self, model: mujoco.MjModel, num_envs: int, device: str | None = None,
                 nconmax: int | None = None, njmax: int | None = None):
        wp, mjw = import_warp()
        self.wp, self.mjw = wp, mjw
        if device is None:
            device = "cuda:0" if torch.cuda.is_available() else "cpu"
        self.device = wp.get_device(device)
        self.num_envs = N = int(num_envs)
        self.nconmax = int(nconmax or max_contacts(model))
        self.njmax = int(njmax or max_constraint_rows(model, self.nconmax))
        with wp.ScopedDevice(self.device):
            self.model = mjw.put_model(model)
            data = mujoco.MjData(model)
            mujoco.mj_forward(model, data)
            self.data = mjw.put_data(model, data, nworld=N, nconmax=self.nconmax, njmax=self.njmax)
            self._reset_mask = wp.zeros(N, dtype=bool)
        #: Zero-copy torch views of the Warp arrays (on the Warp device).
        self.torch = {name: wp.to_torch(getattr(self.data, name)) for name in self.STATE}
        self._mask = wp.to_torch(self._reset_mask)
        self.torch_device = self.torch["qpos"].device
        self.qpos = np.zeros((N, model.nq))
        self.qvel = np.zeros((N, model.nv))
        self.site_xpos = np.zeros((N, model.nsite, 3))
        flags = mjw.OverflowType
        self._dropped = int(flags.ALL & ~flags.ITERATIONS & ~flags.LS_ITERATIONS)
        self._graphs = {}
        self._pull()

    # -- device <-> host -------------------------------------------------------------------
    def _to_device(self, x) -> torch.Tensor:
        return torch.as_tensor(np.asarray(x), dtype=torch.float32).to(self.torch_device)

    def _torch_done(self):
        """Let Warp see what torch wrote (they use different CUDA streams)."""
        if self.device.is_cuda:
            torch.cuda.current_stream(self.torch_device).synchronize()

    def _warp_done(self):
        if self.device.is_cuda:
            self.wp.synchronize_device(self.device)

    def _pull(self):
        """The host copies of the state (a view on the CPU device: one cast-copy each)."""
        t = self.torch
        np.copyto(self.qpos, t["qpos"].cpu().numpy())
        np.copyto(self.qvel, t["qvel"].cpu().numpy())
        np.copyto(self.site_xpos, t["site_xpos"].cpu().numpy())

    # -- the backend interface -------------------------------------------------------------
    def set_state(self, ids: np.ndarray, qpos: np.ndarray, qvel: np.ndarray, ctrl: np.ndarray):
        ids = np.asarray(ids, dtype=np.int64)
        if len(ids) == 0:
            return
        t = self.torch
        rows = torch.as_tensor(ids, device=self.torch_device)
        self._mask.zero_()
        self._mask[rows] = True
        self._torch_done()
        with self.wp.ScopedDevice(self.device):
            self.mjw.reset_data(self.model, self.data, reset=self._reset_mask)  # also zeroes xfrc
        self._warp_done()
        t["qpos"][rows] = self._to_device(qpos)
        t["qvel"][rows] = self._to_device(qvel)
        t["ctrl"][rows] = self._to_device(ctrl)
        self._torch_done()
        with self.wp.ScopedDevice(self.device):
            self.mjw.kinematics(self.model, self.data)  # the other worlds' are unchanged
        self._warp_done()
        self._pull()

    def step(self, ctrl: np.ndarray, body: int, wrench: np.ndarray, nstep: int) -> np.ndarray:
        t = self.torch
        t["ctrl"].copy_(self._to_device(ctrl))
        t["xfrc_applied"][:, body] = self._to_device(wrench)
        self._torch_done()
        # Checked before the step too: MuJoCo Warp turns a NaN root quaternion into a finite unit
        # one (measured: (0, 0, 0, 1)), so a NaN written into the root rotation is gone after it.
        before = self.failed()
        with timeit("env/physics"):
            self._advance(int(nstep))
            self._warp_done()
        failed = (before | self.failed()).cpu().numpy()
        self._pull()
        return failed

    def kinematics(self) -> None:
        """None: only ``mjw.kinematics`` runs after a step (no ``subtree_com``, no ``cdof``),
        so the controller computes its own."""
        return None

    # -- stepping and checks ---------------------------------------------------------------
    def _substeps(self, nstep: int):
        for _ in range(nstep):
            self.mjw.step(self.model, self.data)
        self.mjw.kinematics(self.model, self.data)  # site_xpos of the new state

    def _advance(self, nstep: int):
        wp = self.wp
        with wp.ScopedDevice(self.device):
            if not self.device.is_cuda:
                self._substeps(nstep)
                return
            graph = self._graphs.get(nstep)
            if graph is None:  # capturing records the launches without running them
                with wp.ScopedCapture(device=self.device) as capture:
                    self._substeps(nstep)
                graph = self._graphs[nstep] = capture.graph
            wp.capture_launch(graph)

    def failed(self) -> torch.Tensor:
        """``(N,)`` bool on the Warp device: NaN, infinite or above ``MAXVAL`` in qpos, qvel or
        qacc, or an overflow flag other than the solver's iteration limits since the reset."""
        t = self.torch
        bad = (t["overflow"] & self._dropped) != 0
        for name in ("qpos", "qvel", "qacc"):
            bad |= ~(t[name].abs() <= MAXVAL).all(-1)  # NaN compares False
        return bad


# --- parity against mujoco.batch -------------------------------------------------------------

def parity_max_error(steps: int = 50, seed: int = 0, num_envs: int = 4, config=None,
                     humanoid=None) -> float:
    """Largest ``|qpos_warp - qpos_mujoco|`` (metres for the root position, radians for the
    hinges, unit quaternion components) after ``steps`` control steps of the same humanoid
    with the same controls and root forces, on MuJoCo Warp (CPU) and on ``mujoco.batch``.

    ``num_envs`` humanoids start upright (feet on the floor, hinges jittered by 0.05 rad) and
    get, each control step, seeded random PD targets (the standing pose +- 0.2 rad) and a
    random wrench at the pelvis through ``xfrc_applied`` (0.8 body weights up plus 0.2 body
    weights of random horizontal force and 0.05 body-weight metres of torque): they sway,
    lift and plant their feet. ``config``: an :class:`~.task_config.ImitatorConfig` (default:
    the defaults, 5 substeps of 1/150 s); ``humanoid``: default built from ``config.humanoid``.
    """
    from ..humanoid.model import Humanoid
    from .physics import MujocoBatchPhysics
    from .task_config import ImitatorConfig

    config = config if config is not None else ImitatorConfig()
    h = humanoid if humanoid is not None else Humanoid(None, config.humanoid)
    rng = np.random.default_rng(seed)
    backends = [MujocoBatchPhysics(h.model, num_envs, nthread=1), WarpPhysics(h.model, num_envs, device="cpu")]
    lo, hi = h.hinge_range[:, 0], h.hinge_range[:, 1]
    qpos = np.repeat(h.standing_qpos()[None], num_envs, axis=0)
    qpos[:, 7:] = np.clip(qpos[:, 7:] + rng.normal(0, 0.05, (num_envs, h.num_hinges)), lo, hi)
    qvel = np.zeros((num_envs, h.nv))
    ids = np.arange(num_envs)
    for b in backends:
        b.set_state(ids, qpos, qvel, qpos[:, 7:])
    weight = h.total_mass * h.gravity
    for step in range(steps):
        ctrl = np.clip(qpos[:, 7:] + rng.uniform(-0.2, 0.2, (num_envs, h.num_hinges)), lo, hi)
        force = np.concatenate([rng.normal(0, 0.2 * weight, (num_envs, 2)), np.full((num_envs, 1), 0.8 * weight)], 1)
        torque = rng.normal(0, 0.05 * weight, (num_envs, 3))
        wrench = np.concatenate([force, torque], 1)
        for b in backends:
            failed = b.step(ctrl, h.pelvis_id, wrench, config.env.substeps)
            if failed.any():
                raise RuntimeError(f"{b.name}: simulation {np.flatnonzero(failed).tolist()} failed at step {step}")
    return float(np.max(np.abs(backends[0].qpos - backends[1].qpos)))
