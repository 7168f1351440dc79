"""Reference motion in, physically simulated motion out: train (or fine-tune), then roll out.

:func:`imitate` is what the ``imitate`` stage and ``posetriplet imitate`` call:

1. retarget every reference sequence to the humanoid (sanitising bad input, resampling to the
   control rate); with no reference (round 0), the task follows random root paths instead;
2. train the policy with PPO on the batched environment within ``config.ppo.budget``, from
   scratch or warm-started from ``init_policy`` (a budget of 0 frames only rolls out);
3. roll the deterministic policy out over every reference clip with fail-safe resets (or over
   ``config.imitate.round0_sequences`` new random paths in round 0);
4. optionally keep only sequences with zero terminations (``keep_clean_only``).

The result carries the simulated :class:`~posetriplet.store.MotionSet` (with the reference
store's cameras carried over where it had them, and the humanoid it was simulated on in its
attributes, which is what BVH export rebuilds), the trained model, and a JSON-able metrics dict.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..config import Config, to_dict
from ..errors import InputError
from ..store import CAMERA_FIELDS, MotionSet


@dataclass
class ImitationResult:
    motion: MotionSet
    metrics: dict
    model: object
    training: object | None = None
    references: list | None = None
    """The retargeted references (``None`` in round 0)."""
    humanoid: object | None = None


def make_humanoid(config: Config):
    from ..humanoid.model import Humanoid

    return Humanoid(None, config.imitator.humanoid)


def reference_humanoid(reference: MotionSet | None, config: Config):
    """The humanoid ``reference`` is imitated on: built with the bone lengths its store records
    (``attrs["body"]``, written by the ``estimate`` stage; else the rest pose of
    ``attrs["humanoid"]``, written by this stage and carried by ``hallucinate``), so that the
    body has the proportions the motion was made with; without either (round 0, a mocap file)
    the profile's (:func:`make_humanoid`). The physics settings are always the profile's.
    Stores record bodies unrounded (JSON keeps float64 exactly), so a recorded body is
    rebuilt to the bit: the bootstrap store's is the profile's."""
    from ..humanoid.model import Humanoid, rest_pose_from_bone_lengths

    attrs = reference.attrs if reference is not None else {}
    lengths = (attrs.get("body") or {}).get("bone_lengths")
    rest = (attrs.get("humanoid") or {}).get("rest")
    if lengths is not None:
        rest = rest_pose_from_bone_lengths(lengths)
    if rest is None:
        return make_humanoid(config)
    return Humanoid(np.asarray(rest, dtype=np.float64), config.imitator.humanoid)


def humanoid_attrs(humanoid) -> dict:
    """What a store records about the humanoid it was simulated on (rebuilt by :func:`humanoid_from_attrs`)."""
    return {"rest": np.asarray(humanoid.rest, dtype=np.float64).tolist(), "config": to_dict(humanoid.config)}


def humanoid_from_attrs(attrs: dict, source: str = "store"):
    from ..config import from_dict
    from ..humanoid.config import HumanoidConfig
    from ..humanoid.model import Humanoid

    info = (attrs or {}).get("humanoid")
    if not info or "rest" not in info:
        raise InputError(source, "records no simulated humanoid (not an output of the imitate stage)")
    return Humanoid(np.asarray(info["rest"], dtype=np.float64),
                    from_dict(HumanoidConfig, info.get("config") or {}, f"{source}:humanoid"))


def baseline_controller(env):
    """The no-learning controller of the environment's task (what behaviour cloning imitates)."""
    import torch

    from .baseline import BaselinePolicy

    controller = BaselinePolicy(env.task)
    if not getattr(env, "round0", False):
        return controller
    # Round 0 reports sequence -1 (there are no clips), but env i follows path slot i.
    slots = torch.arange(env.num_envs)

    def follow_slots(td):
        info = td["info"].clone()
        info["sequence"] = slots.to(info["sequence"].device)
        td_slots = td.clone(False)
        td_slots["info"] = info
        td["action"] = controller(td_slots)["action"]
        return td

    return follow_slots


def _training_summary(result) -> dict:
    tail = result.history[-max(1, min(5, len(result.history))):]
    finite = lambda key: [h[key] for h in tail if np.isfinite(h[key])]  # noqa: E731
    return {
        "frames": result.frames, "total_frames": result.total_frames, "stopped_by": result.stopped_by,
        "seconds": result.timing["total"], "frames_per_second": result.timing["frames_per_second"],
        "time_split": {k: result.timing[k] for k in ("simulation", "policy", "advantage", "update")},
        "final_reward": float(np.mean([h["reward"] for h in tail])),
        "final_episode_length": float(np.mean(finite("episode_length"))) if finite("episode_length") else None,
        "first_reward": result.history[0]["reward"] if result.history else None,
        "batches": len(result.history),
        "pretrain": result.pretrain,
    }


def _carry_cameras(out: MotionSet, reference: MotionSet) -> MotionSet:
    if not all(k in reference.sequences for k in CAMERA_FIELDS):
        return out
    index = [reference.index(n) for n in out.names]
    for k in CAMERA_FIELDS:
        out.sequences[k] = reference.sequences[k][index]
    out.sources = [reference.sources[i] for i in index]
    return out


def imitate(reference: MotionSet | None, config: Config, *, init_policy: str | Path | None = None,
            policy_out: str | Path | None = None, source: str = "reference", seed: int | None = None,
            keep_clean_only: bool | None = None, device=None, progress: bool = True) -> ImitationResult:
    """Run the imitator on ``reference`` (``None``: round 0). See the module docstring."""
    import torch

    from ..humanoid.retarget import references_from_motion_set
    from .checkpoint import load_checkpoint
    from .collectors import ImitationEnvFactory
    from .ppo import train_ppo
    from .rollout import policy_of, rollout_references, rollout_round0

    seed = config.seed if seed is None else seed
    keep_clean_only = config.imitate.keep_clean_only if keep_clean_only is None else keep_clean_only
    humanoid = reference_humanoid(reference, config)
    sim = config.imitator
    references = None
    if reference is not None:
        references = references_from_motion_set(reference, humanoid, sim.env.control_fps, source=source)

    # Picklable: the process and Ray collector backends build their environments from it.
    make_env = ImitationEnvFactory(references, sim, humanoid)

    if keep_clean_only and config.imitate.reimitate_frames is not None:
        # Re-imitation: the warm policy only adapts to the hallucinated motion.
        budget = dataclasses.replace(config.ppo.budget, total_frames=config.imitate.reimitate_frames)
        config = dataclasses.replace(config, ppo=dataclasses.replace(config.ppo, budget=budget))
    training = None
    if config.ppo.budget.total_frames > 0:
        training = train_ppo(make_env, config.ppo, seed=seed, device=device, init=init_policy,
                             checkpoint_path=policy_out, run_config=to_dict(config), progress=progress,
                             controller=baseline_controller)
        model = training.model
    elif init_policy is not None:
        model = load_checkpoint(init_policy, device or "cpu").model
        if policy_out is not None and Path(policy_out) != Path(init_policy):
            from .checkpoint import save_checkpoint
            ckpt = load_checkpoint(init_policy)
            save_checkpoint(policy_out, ckpt.model, ppo_config=ckpt.ppo, config=to_dict(config),
                            frames=ckpt.frames, history=ckpt.history, extra={"copied_from": str(init_policy)})
    else:
        raise InputError("config.ppo.budget.total_frames", "is 0 and no initial policy was given: nothing to roll out")

    model.eval()
    policy = policy_of(model)
    with torch.no_grad():
        if references is None:
            rolled = rollout_round0(policy, sim, humanoid=humanoid, num_sequences=config.imitate.round0_sequences,
                                    seed=seed, min_frames=config.imitate.round0_min_frames,
                                    fall_trim=config.imitate.round0_fall_trim, progress=progress)
        else:
            rolled = rollout_references(policy, references, sim, humanoid=humanoid,
                                        num_envs=config.imitate.rollout_envs, seed=seed, progress=progress)
    motion = rolled.motion
    rolled_out = len(motion)
    if keep_clean_only:
        # Possibly none: an empty store is an honest outcome (the round then trains on the
        # first imitation alone), and the metrics say so.
        clean = (motion.sequences["terminations"] == 0) & (motion.sequences["diverged"] == 0)
        motion = motion.select(clean)
    if reference is not None:
        motion = _carry_cameras(motion, reference)
    motion.attrs["humanoid"] = humanoid_attrs(humanoid)
    motion.attrs["round0"] = reference is None
    metrics = {
        "mode": "round0" if reference is None else "imitate",
        "rollout": rolled.summary,
        "kept_sequences": len(motion), "rolled_out_sequences": rolled_out,
        "keep_clean_only": bool(keep_clean_only),
        "training": _training_summary(training) if training is not None else None,
        "per_sequence": rolled.per_sequence,
    }
    if keep_clean_only and reference is not None:
        metrics["kept"] = kept_plausibility(reference, motion, rolled.per_sequence)
    if references is not None:
        metrics["retarget"] = {r.name: {k: v for k, v in r.report.items() if isinstance(v, (int, float))}
                               for r in references}
    return ImitationResult(motion=motion, metrics=metrics, model=model, training=training,
                           references=references, humanoid=humanoid)


def kept_plausibility(reference: MotionSet, kept: MotionSet, per_sequence: list[dict]) -> dict:
    """Plausibility of the kept sequences before imitation (the reference) and after (the
    simulation): frame-weighted foot skating (m/s) and jitter (m/s^3), and mean bone-length
    drift (mm). What re-imitation does to hallucinated motion."""
    from .. import metrics

    names = set(kept.names)
    records = [r for r in per_sequence if r["name"] in names]
    out = {"sequences": len(records)}
    if not records:
        return out
    weights = np.array([r["frames"] for r in records], dtype=np.float64)
    for key in ("foot_skating", "jitter"):
        for side, prefix in (("after", ""), ("before", "reference_")):
            values = np.array([r[prefix + key] for r in records], dtype=np.float64)
            ok = np.isfinite(values)
            out[f"{key}_{side}"] = float(np.average(values[ok], weights=weights[ok])) if ok.any() else float("nan")
    out["bone_drift_mm_before"] = 1000 * float(np.mean([
        metrics.bone_length_drift(reference.sequence(reference.index(n))["joints_3d"]) for n in kept.names]))
    out["bone_drift_mm_after"] = 1000 * float(np.mean([
        metrics.bone_length_drift(kept.sequence(i)["joints_3d"]) for i in range(len(kept))]))
    return out


def imitate_files(reference_path: str | Path | None, out: str | Path, config: Config, *,
                  policy_out: str | Path, metrics_out: str | Path | None = None,
                  init_policy: str | Path | None = None, keep_clean_only: bool | None = None,
                  video: str | Path | None = None, stage: str = "imitate", round: int | None = None,
                  progress: bool = True) -> ImitationResult:
    """:func:`imitate` from and to files: the reference motion in (any file
    :func:`posetriplet.formats.load_motion` reads: a store, an npz, a BVH, an AMC); the simulated
    store, the policy checkpoint, the metrics JSON (and optionally a video of the first sequence)
    out, all atomic."""
    import json

    from ..formats import load_motion
    from ..store import atomic_path, make_provenance, write_store

    reference = load_motion(reference_path) if reference_path is not None else None
    result = imitate(reference, config, init_policy=init_policy, policy_out=policy_out,
                     source=str(reference_path or "round 0"), keep_clean_only=keep_clean_only,
                     progress=progress)
    settings = {"ppo": to_dict(config.ppo), "imitator": to_dict(config.imitator),
                "imitate": to_dict(config.imitate), "seed": config.seed,
                "keep_clean_only": result.metrics["keep_clean_only"]}
    inputs = {"reference": reference_path} if reference_path is not None else {}
    if init_policy is not None:
        inputs["init_policy"] = init_policy
    write_store(out, result.motion, make_provenance(stage, settings, inputs, round))
    if video is not None:
        from .render import render_imitation

        first = result.motion.sequence(0)
        ref_qpos = None
        if result.references is not None:
            ref_qpos = next(r.qpos for r in result.references if r.name == first["name"])
        _, kind = render_imitation(video, result.humanoid, first["qpos"], ref_qpos, float(first["fps"]))
        result.metrics["video"] = {"path": str(video), "kind": kind, "sequence": first["name"]}
    if metrics_out is not None:
        with atomic_path(metrics_out) as tmp:
            Path(tmp).write_text(json.dumps(result.metrics, indent=2, default=_json_default) + "\n")
    return result


def _json_default(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    return str(x)
