"""Deterministic rollouts of a policy into simulated motion.

:func:`rollout_references` plays every reference clip once, from its first frame to its last,
with the deterministic policy (the clipped Gaussian mean) on the batched environment in
``rollout`` mode: a termination (``termination.rule``: a deviation by default, or a fall)
re-initialises the humanoid from the reference at the current frame (fail-safe) and counts one
termination for the clip; a diverging simulation is reset by the environment and counted apart.
Every frame of every clip is recorded from the simulator: world joints, ``qpos``, ``qvel``, the
residual root wrench the policy applied, and the reward. :func:`count_falls` does the same
under the paper's fall rule and counts the falls (the paper's termination number).

Tracking error (``tracking_mpjpe``, metres): the mean joint distance between the simulation and
the reference over frames 1..T-1, where a fail-safe frame counts with the state that failed
(before the reset; the stored frame is the reference itself), so a clip that fails every step
reports the error it failed with, not about 0. ``fail_safe_share`` is the share of frames 1..T-1
that are fail-safe resets. A clip whose every step diverged has no simulated state to measure:
its error is NaN and it is left out of the store (``untracked``), but its terminations count.

:func:`rollout_round0` is the loop's start, before any reference pose exists: each of
``num_sequences`` humanoids follows one seeded random root path until the path ends or it
falls; a fall ends that sequence (one termination, and its last ``fall_trim`` frames, the
falling itself, are cut).

Both return a :class:`Rollout`: the simulated :class:`~posetriplet.store.MotionSet` (frames
``joints_3d``, ``qpos``, ``qvel``, ``reference_joints_3d``, ``residual_wrench`` (force, torque; N, N m) and ``fail_safe``
(1 where the frame is a fail-safe reset) extras;
sequences ``fps``, ``terminations``, ``fail_safe_share`` and per-sequence physics metrics) plus
summary metrics. A sequence holding any non-finite value is dropped and counted, never written.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import torch

from .. import metrics, skeleton
from ..store import MotionSet

#: A policy reads the environment's tensordict and returns the action (a tensor), or the
#: tensordict with ``"action"`` set (as :class:`~posetriplet.imitator.baseline.BaselinePolicy` does).
Policy = Callable[[object], object]


@dataclass
class Rollout:
    """The simulated motion and what was measured on it."""

    motion: MotionSet
    summary: dict
    per_sequence: list[dict] = field(default_factory=list)
    """One record per stored sequence (same order as ``motion``)."""
    measured: list[dict] = field(default_factory=list)
    """One record per clip measured: the stored ones and the untracked ones (no simulated frame)."""


def policy_of(model) -> Policy:
    """The deterministic policy of an :class:`~posetriplet.imitator.ppo.ActorCritic`."""
    def act(td) -> torch.Tensor:
        return model.act(td["observation"].to(next(model.parameters()).device), deterministic=True).cpu()
    return act


def _act(policy: Policy, td) -> torch.Tensor:
    out = policy(td)
    return out if isinstance(out, torch.Tensor) else out["action"]


def physics_metrics(joints: np.ndarray, fps: float) -> dict:
    """Foot skating (m/s), ground penetration (m), floating share, jitter (m/s^3) of ``(T, 17, 3)``."""
    j = np.asarray(joints, dtype=np.float64)
    return {
        "foot_skating": float(metrics.foot_skating(j, fps)),
        "ground_penetration": float(metrics.ground_penetration(j)),
        "floating": float(metrics.floating(j)),
        "jitter": float(metrics.jitter(j, fps)) if len(j) >= 4 else float("nan"),
    }


def _wrench_of(env, action: np.ndarray, info=None) -> np.ndarray:
    """Residual root force and torque (N, N m), in the heading frame, of the actions the
    environment applied (``("info", "applied_action")``: the policy's, plus the controller's
    with ``env.base_controller``; non-finite ones are zeroed there, and here), plus the torque
    of the physics' own root damping (``task.root_damping``) at the state the step reached
    (``info``'s ``qpos``, ``qvel``)."""
    task = env.task
    action = np.nan_to_num(np.asarray(action, dtype=np.float64), nan=0.0, posinf=1.0, neginf=-1.0)
    wrench = np.clip(action[:, task.num_hinges:], -1.0, 1.0) * task.wrench_scale
    if task.root_damping and info is not None:
        passive = task.passive_root_torque(info["qpos"].numpy(), info["qvel"].numpy())
        wrench[:, 3:] += np.nan_to_num(passive)
    return wrench


def _body_weight(env) -> float:
    return float(env.humanoid.total_mass * env.humanoid.gravity)


def tracking_errors(joints, ref_joints, fail_safe=None, reached=None):
    """Per-frame tracking error inputs of one clip: the simulated joints each frame *reached*
    and the mask of frames that count.

    Frame 0 is the reference state itself and never counts. A fail-safe frame counts with the
    state that failed (``reached``, before the reset to the reference), not with the reference
    copy stored there: averaging reference copies made a clip that failed every step report an
    error of about 0. Frames whose reached state is not finite (a diverged simulation) do not
    count; a clip with no counted frame has a NaN error. Without ``reached``, fail-safe frames
    are left out (the error before each reset is unknown).
    """
    joints = np.asarray(joints, dtype=np.float64)
    fail_safe = np.zeros(len(joints), dtype=bool) if fail_safe is None else np.asarray(fail_safe, dtype=bool)
    state = joints.copy()
    counted = np.ones(len(joints), dtype=bool)
    counted[0] = False
    if reached is None:
        counted &= ~fail_safe
    else:
        state[fail_safe] = np.asarray(reached, dtype=np.float64)[fail_safe]
        counted &= np.isfinite(state).all(axis=(-1, -2))
    return state, counted


def _finish(names, fps, joints, qpos, qvel, ref_joints, wrench, reward, terminations, diverged,
            body_weight, fail_safe=None, extra_frames=None, extra_sequences=None, attrs=None,
            reached=None) -> Rollout:
    if fail_safe is None:
        fail_safe = [np.zeros(len(j), dtype=bool) for j in joints]
    keep, per_sequence, dropped, untracked, evaluated = [], [], [], [], []
    for s, name in enumerate(names):
        arrays = [joints[s], qpos[s], qvel[s], wrench[s], reward[s]]
        if not all(np.isfinite(a).all() for a in arrays):
            dropped.append(name)
            continue
        force = np.linalg.norm(wrench[s][1:, :3], axis=-1)
        torque = np.linalg.norm(wrench[s][1:, 3:], axis=-1)
        state, tracked = tracking_errors(joints[s], ref_joints[s], fail_safe[s],
                                         None if reached is None else reached[s])
        ref = np.asarray(ref_joints[s], dtype=np.float64)
        nan = float("nan")
        fail_share = float(np.asarray(fail_safe[s], dtype=bool)[1:].mean()) if len(joints[s]) > 1 else 0.0
        record = {
            "name": name, "frames": int(len(joints[s])), "terminations": int(terminations[s]),
            "diverged": int(diverged[s]),
            "tracking_mpjpe": float(np.linalg.norm(state[tracked] - ref[tracked], axis=-1).mean())
            if tracked.any() else nan,
            "tracking_mpjpe_root_relative": float(metrics.mpjpe(metrics.root_relative(state[tracked]),
                                                                metrics.root_relative(ref[tracked])))
            if tracked.any() else nan,
            "fail_safe_share": fail_share,
            "residual_force": float(force.mean()) if len(force) else 0.0,
            "residual_force_body_weights": float(force.mean() / body_weight) if len(force) else 0.0,
            # (torque per body weight: metres; the balance moment the root still gets)
            "residual_torque_body_weight_metres": float(torque.mean() / body_weight) if len(torque) else 0.0,
            "reward": float(reward[s][1:].mean()) if len(reward[s]) > 1 else float("nan"),
            **physics_metrics(joints[s], fps),
            **{f"reference_{k}": v for k, v in physics_metrics(ref_joints[s], fps).items()},
        }
        evaluated.append(record)
        if not tracked.any():
            # Not one simulated state to measure (every step diverged): its frames are all
            # reference copies. Counted in the summary (terminations), kept out of the store,
            # which holds no NaN.
            untracked.append(name)
            continue
        keep.append(s)
        per_sequence.append(record)
    if not keep:
        if untracked:
            raise ValueError(f"no rolled-out sequence has a simulated frame ({', '.join(untracked[:5])})")
        if dropped:
            raise FloatingPointError(f"every rolled-out sequence held non-finite values ({', '.join(dropped[:5])})")
        raise ValueError("no rolled-out sequence to keep (in round 0: every humanoid fell before "
                         "min_frames; train longer)")
    sel = lambda arrs: [arrs[s] for s in keep]  # noqa: E731
    frames = {
        "joints_3d": sel(joints), "qpos": sel(qpos), "qvel": sel(qvel),
        "reference_joints_3d": sel(ref_joints), "residual_wrench": sel(wrench),
        "fail_safe": [np.asarray(f, dtype=np.uint8) for f in sel(fail_safe)],
    }
    for k, v in (extra_frames or {}).items():
        frames[k] = sel(v)
    dtypes = {"joints_3d": np.float32, "reference_joints_3d": np.float32, "residual_wrench": np.float32,
              "fail_safe": np.uint8}
    sequences = [{k: np.asarray(v[i], dtype=dtypes.get(k, np.float64)) for k, v in frames.items()}
                 for i in range(len(keep))]
    per_seq = {
        "fps": np.full(len(keep), float(fps)),
        "terminations": np.array([terminations[s] for s in keep], dtype=np.int64),
        "diverged": np.array([diverged[s] for s in keep], dtype=np.int64),
        **{f"{k}": np.array([r[k] for r in per_sequence], dtype=np.float64)
           for k in ("tracking_mpjpe", "residual_force", "foot_skating", "ground_penetration", "jitter",
                     "fail_safe_share")},
    }
    for k, v in (extra_sequences or {}).items():
        per_seq[k] = np.asarray([v[s] for s in keep])
    motion = MotionSet.from_sequences([names[s] for s in keep], sequences, per_sequence=per_seq,
                                      fps=float(fps), attrs=attrs or {})
    total_frames = int(motion.num_frames)
    # Termination counts and frame-weighted means over every clip that was measured, the
    # untracked ones included (leaving out the worst clips would flatter the imitator).
    weights = np.array([r["frames"] for r in evaluated], dtype=np.float64)
    terms = np.array([r["terminations"] for r in evaluated], dtype=np.int64)
    summary = {
        "sequences": len(keep), "frames": total_frames, "dropped_non_finite": dropped,
        "untracked": untracked,
        "zero_termination_share": float(np.mean(terms == 0)),
        "terminations": int(terms.sum()),
        "diverged": int(sum(r["diverged"] for r in evaluated)),
        "falls_per_minute": float(terms.sum() / (weights.sum() / fps / 60.0)),
    }
    for k in ("tracking_mpjpe", "tracking_mpjpe_root_relative", "fail_safe_share", "residual_force",
              "residual_force_body_weights", "residual_torque_body_weight_metres", "reward", "foot_skating", "ground_penetration", "floating",
              "jitter", "reference_foot_skating", "reference_ground_penetration", "reference_floating",
              "reference_jitter"):
        values = np.array([r[k] for r in evaluated], dtype=np.float64)
        ok = np.isfinite(values)
        summary[k] = float(np.average(values[ok], weights=weights[ok])) if ok.any() else float("nan")
    return Rollout(motion, summary, per_sequence, evaluated)


def rollout_references(policy: Policy | None, references, config, *, humanoid, num_envs: int = 32, seed: int = 0,
                       progress: bool = True, make_policy: Callable[[object], Policy] | None = None) -> Rollout:
    """Play every reference clip once with ``policy`` under fail-safe resets (module docstring).

    ``make_policy(env)`` builds the policy from the rollout environment instead (for controllers
    that read the environment's task, like the no-learning baseline).
    """
    from tqdm.auto import tqdm

    from .batched_env import BatchedImitationEnv

    num_envs = max(1, min(num_envs, len(references)))
    env = BatchedImitationEnv(references, config, num_envs, seed=seed, humanoid=humanoid, mode="rollout")
    if make_policy is not None:
        policy = make_policy(env)
    fps = float(config.env.control_fps)
    lengths = [len(r) for r in references]
    J, nq, nv = skeleton.NUM_JOINTS, humanoid.nq, humanoid.nv
    joints = [np.full((n, J, 3), np.nan) for n in lengths]
    qpos = [np.full((n, nq), np.nan) for n in lengths]
    qvel = [np.full((n, nv), np.nan) for n in lengths]
    wrench = [np.zeros((n, 6)) for n in lengths]
    reward = [np.zeros(n) for n in lengths]
    fail_safe = [np.zeros(n, dtype=bool) for n in lengths]
    reached = [np.full((n, J, 3), np.nan) for n in lengths]

    def record(td, mask, action=None, rew=None):
        info = td["info"]
        seq, frame = info["sequence"].numpy(), info["frame"].numpy()
        ids = np.flatnonzero(mask & info["active"].numpy())
        j, q, v = info["joints"].numpy(), info["qpos"].numpy(), info["qvel"].numpy()
        reset, before = info["fail_safe"].numpy(), info["pre_reset_joints"].numpy()
        w = _wrench_of(env, action, info) if action is not None else None
        for i in ids:
            s, f = int(seq[i]), int(frame[i])
            if f >= lengths[s]:
                continue
            joints[s][f], qpos[s][f], qvel[s][f] = j[i], q[i], v[i]
            if w is not None:
                wrench[s][f], reward[s][f], fail_safe[s][f] = w[i], rew[i], reset[i]
                reached[s][f] = before[i]

    started = time.perf_counter()
    bar = tqdm(total=sum(lengths), unit="frame", desc="rollout", disable=not progress, mininterval=1.0)
    td = env.reset()
    record(td, np.ones(num_envs, dtype=bool))
    with torch.no_grad():
        while not env.finished:
            td["action"] = _act(policy, td)
            out, td = env.step_and_maybe_reset(td)
            nxt = out["next"]
            record(nxt, np.ones(num_envs, dtype=bool), nxt["info", "applied_action"].numpy(),
                   nxt["reward"].numpy()[:, 0])
            done = nxt["done"].numpy()[:, 0]
            if done.any():
                record(td, done)
            bar.update(int(nxt["info", "active"].sum()))
    bar.close()
    missing = [references[s].name for s in range(len(references)) if np.isnan(qpos[s]).any()]
    names = [r.name for r in references]
    ref_joints = [np.asarray(r.joints) for r in references]
    result = _finish(names, fps, joints, qpos, qvel, ref_joints, wrench, reward, env.terminations.copy(),
                     env.diverged.copy(), _body_weight(env), fail_safe=fail_safe, reached=reached)
    result.summary["seconds"] = time.perf_counter() - started
    result.summary["incomplete"] = missing
    return result


def rollout_round0(policy: Policy | None, config, *, humanoid, num_sequences: int, seed: int = 0,
                   min_frames: int = 30, fall_trim: int = 15, progress: bool = True,
                   make_policy: Callable[[object], Policy] | None = None) -> Rollout:
    """Follow ``num_sequences`` seeded random root paths once each (module docstring).

    The summary adds ``path_distance`` (mean horizontal distance of the root to its target
    path, m) and ``falls_per_minute`` over all simulated frames (before trimming).
    """
    from tqdm.auto import tqdm

    from .batched_env import BatchedImitationEnv

    env = BatchedImitationEnv(None, config, num_sequences, seed=seed, humanoid=humanoid, mode="train")
    if make_policy is not None:
        policy = make_policy(env)
    fps = float(config.env.control_fps)
    td = env.reset()
    bank = env.bank
    N = num_sequences
    L = int(bank.seq_length.max())
    target_qpos = np.stack([bank.qpos[bank.index(np.full(L, i), np.arange(L))] for i in range(N)])
    target_joints = np.stack([bank.joints[bank.index(np.full(L, i), np.arange(L))] for i in range(N)])
    J = skeleton.NUM_JOINTS
    joints = np.full((N, L, J, 3), np.nan)
    qpos = np.full((N, L, humanoid.nq), np.nan)
    qvel = np.full((N, L, humanoid.nv), np.nan)
    wrench = np.zeros((N, L, 6))
    reward = np.zeros((N, L))
    length = np.zeros(N, dtype=np.int64)
    fell = np.zeros(N, dtype=bool)
    running = np.ones(N, dtype=bool)
    diverged = np.zeros(N, dtype=np.int64)

    def put(td, ids, action=None, rew=None):
        info = td["info"]
        f = info["frame"].numpy()
        for i in ids:
            t = int(f[i])
            joints[i, t], qpos[i, t], qvel[i, t] = info["joints"][i].numpy(), info["qpos"][i].numpy(), \
                info["qvel"][i].numpy()
            if action is not None:
                wrench[i, t], reward[i, t] = action[i], rew[i]
            length[i] = t + 1

    started = time.perf_counter()
    put(td, range(N))
    bar = tqdm(total=N * L, unit="frame", desc="round-0 rollout", disable=not progress, mininterval=1.0)
    with torch.no_grad():
        while running.any():
            td["action"] = _act(policy, td)
            out, td = env.step_and_maybe_reset(td)
            nxt = out["next"]
            ids = np.flatnonzero(running)
            w = _wrench_of(env, nxt["info", "applied_action"].numpy(), nxt["info"])
            put(nxt, ids, w, nxt["reward"].numpy()[:, 0])
            diverged[ids] += nxt["info", "diverged"].numpy()[ids]
            done = nxt["done"].numpy()[:, 0]
            fell |= running & nxt["terminated"].numpy()[:, 0]
            running &= ~done
            bar.update(len(ids))
    bar.close()
    simulated = int(length.sum())
    distance = np.concatenate([np.linalg.norm(qpos[i, :length[i], :2] - target_qpos[i, :length[i], :2], axis=-1)
                               for i in range(N)])
    keep_len = np.where(fell, length - fall_trim, length)
    ok = keep_len >= min_frames
    names = [f"round0_{seed}_{i:04d}" for i in range(N) if ok[i]]
    idx = np.flatnonzero(ok)
    cut = lambda a: [a[i, :keep_len[i]] for i in idx]  # noqa: E731
    result = _finish(names, fps, cut(joints), cut(qpos), cut(qvel), cut(target_joints), cut(wrench), cut(reward),
                     fell[idx].astype(np.int64), diverged[idx], _body_weight(env),
                     extra_frames={"target_root": cut(target_qpos[:, :, :3])})
    result.summary.update({
        "paths": N, "simulated_frames": simulated, "falls": int(fell.sum()),
        "falls_per_minute": float(fell.sum() / (simulated / fps / 60.0)),
        "path_distance": float(distance.mean()),
        "too_short_after_fall": int((~ok).sum()),
        "seconds": time.perf_counter() - started,
    })
    return result


def count_falls(policy: Policy | None, references, config, *, humanoid, num_envs: int = 32, seed: int = 0,
                progress: bool = False, make_policy: Callable[[object], Policy] | None = None) -> dict:
    """Terminations as the paper counts them: falls while imitating ``references``.

    Every clip is played once (as :func:`rollout_references`) with the termination rule set
    to ``fall`` (head or torso too low for the reference, or the body off its feet while the
    reference is on them; :class:`~.task_config.TerminationConfig`), whatever rule the policy
    was trained with; each fall is one termination and a fail-safe reset. On the clean
    ground-truth motion this is the paper's imitator column (928 -> 280 -> 132 over rounds 1-3,
    81 for the oracle): evaluation only, never a training signal.

    Returns ``falls`` (total), ``zero_fall_share`` (clips without a fall), ``falls_per_minute``,
    ``frames``, ``clips``, ``tracking_mpjpe`` (m, as in :func:`rollout_references`) and
    ``per_clip`` (falls by clip name).
    """
    fall = dataclasses.replace(config, termination=dataclasses.replace(config.termination, rule="fall"))
    result = rollout_references(policy, references, fall, humanoid=humanoid, num_envs=num_envs, seed=seed,
                                progress=progress, make_policy=make_policy)
    s = result.summary
    records = result.measured
    return {"falls": s["terminations"], "zero_fall_share": s["zero_termination_share"],
            "falls_per_minute": s["falls_per_minute"], "frames": int(sum(len(r) for r in references)),
            "clips": len(references), "tracking_mpjpe": s["tracking_mpjpe"],
            "per_clip": {r["name"]: r["terminations"] for r in records},
            "untracked": s["untracked"], "dropped_non_finite": s["dropped_non_finite"]}
