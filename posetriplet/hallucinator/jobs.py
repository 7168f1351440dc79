"""File-to-file entry points of the hallucinator, shared by the CLI and the DVC stage.

- :func:`train_inbetween_files` — any motion file (store, keypoint npz with ``poses_3d``,
  demo mocap, BVH, ...) -> in-betweening checkpoint (+ metrics JSON);
- :func:`inbetween_files` — checkpoint + npz / store with NaN frames -> the same with every
  gap filled;
- :func:`hallucinate_files` — the ``hallucinate`` stage: the round's imitated store ->
  (train, warm-started from the previous round's checkpoint) -> checkpoint + a store of new
  sequences (+ metrics JSON).

Every output is written atomically and carries provenance.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from ..config import Config, to_dict
from ..errors import InputError
from ..store import MotionSet, atomic_path, make_provenance, read_store, write_store
from .checkpoint import load_checkpoint, load_discriminators, save_checkpoint
from .config import HallucinatorConfig
from .data import WindowSampler, clean_clips
from .evaluation import canonical_windows, evaluate, motion_quality, nearest_neighbour_mm
from .train import TrainResult, build, default_device, train

#: Model fields that define the weights; a warm start must match them.
ARCHITECTURE_FIELDS = ("kind", "base", "width", "layers", "heads", "feedforward", "encoder_width",
                       "noise_dim", "max_gap")


def _json(path, payload: dict) -> None:
    if path is None:
        return
    with atomic_path(path) as tmp:
        Path(tmp).write_text(json.dumps(payload, indent=2, default=_json_default) + "\n")


def _json_default(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    return str(x)


def _settings(config: Config) -> dict:
    return {"hallucinate": to_dict(config.hallucinate), "seed": config.seed}


def _sequences_at(motion: MotionSet, fps: float) -> list[np.ndarray]:
    from ..motion import resample

    rates = motion.sequence_fps() if ("fps" in motion.sequences or motion.fps) else np.full(len(motion), fps)
    return [resample(np.asarray(j, dtype=np.float32), float(r), fps) for j, r in zip(motion.split("joints_3d"), rates)]


# --- training ------------------------------------------------------------------------------

def train_model(motion: MotionSet, config: HallucinatorConfig, *, init=None, test: MotionSet | None = None,
                device=None, progress: bool = True, source=None) -> tuple[TrainResult, list, dict]:
    """Train on the clean clips of ``motion``'s ``joints_3d`` (cut at ``fail_safe`` frames),
    from scratch or warm-started from checkpoint ``init``. Returns ``(result, clips, summary)``."""
    t = config.train
    clips = clean_clips(motion, t.fps, t.min_context + t.gap_min + 1, source)
    sampler = WindowSampler(clips, t, seed=[t.seed, 1], source=source)
    device = device or default_device()
    critics = None
    if init is not None:
        ckpt = load_checkpoint(init, device)
        old, new = ckpt.config.model, config.model
        differ = [f for f in ARCHITECTURE_FIELDS if getattr(old, f) != getattr(new, f)]
        if differ:
            shown = ", ".join(f"{f} {getattr(old, f)!r} vs {getattr(new, f)!r}" for f in differ)
            raise InputError(init, f"warm-start checkpoint does not match the configured model ({shown})")
        if abs(ckpt.fps - t.fps) > 1e-6:
            raise InputError(init, f"warm-start checkpoint works at {ckpt.fps} fps, the config at {t.fps}")
        model = ckpt.model
        model.config = new
        critics = load_discriminators(ckpt, config, device)
    else:
        model = build(config, sampler, device)
    test_seqs = _sequences_at(test, t.fps) if test is not None else None

    def check(m):
        scored = evaluate(m, test_seqs, config.eval_gaps, t.context, names=test.names)
        return {f"test_gap{g}_mm": e["model"]["mpjpe"] for g, e in scored.items() if "model" in e}

    result = train(model, sampler, config, critics, progress, evaluate=check if test is not None else None)
    summary = {"steps": result.steps, "seconds": result.seconds, "history": result.history,
               "parameters": int(sum(p.numel() for p in result.model.parameters())),
               "training": {"sequences": len(motion), "clean_clips": len(clips),
                            "clean_frames": int(sum(len(c.joints) for c in clips)),
                            "fail_safe_frames": int(np.asarray(motion.frames["fail_safe"]).astype(bool).sum())
                            if "fail_safe" in motion.frames else 0,
                            "warm_start": str(init) if init is not None else None}}
    if test is not None:
        summary["test"] = evaluate(result.model, test_seqs, config.eval_gaps, t.context, names=test.names)
    return result, clips, summary


def _load_training_motion(path, exclude=()) -> MotionSet:
    from ..formats import load_motion

    motion = load_motion(path)
    if "joints_3d" not in motion.frames:
        raise InputError(path, "no world-frame 3D motion (joints_3d / poses_3d) to train on")
    if exclude:
        unknown = set(exclude) - set(motion.sources)
        if unknown:
            raise InputError(path, f"no clip(s) named {', '.join(sorted(unknown))} to exclude")
        motion = motion.select(np.array([s not in set(exclude) for s in motion.sources]))
        if not len(motion):
            raise InputError(path, "every clip is excluded")
    return motion


def train_inbetween_files(mocap_path, out, config: Config, *, test_path=None, exclude: tuple[str, ...] = (),
                          init=None, metrics_out=None, progress: bool = True) -> dict:
    """:func:`train_model` from a motion file to a checkpoint (and a metrics JSON)."""
    from ..formats import load_motion

    motion = _load_training_motion(mocap_path, exclude)
    test = load_motion(test_path) if test_path is not None else None
    start = time.perf_counter()
    result, _, summary = train_model(motion, config.hallucinate, init=init, test=test, progress=progress,
                                     source=mocap_path)
    summary["wall_seconds"] = time.perf_counter() - start
    inputs = {"mocap": mocap_path, **({"test": test_path} if test_path else {}), **({"init": init} if init else {})}
    save_checkpoint(out, result.model, config.hallucinate, config.hallucinate.train.fps,
                    discriminators=result.discriminators, history=result.history,
                    extra={"provenance": make_provenance("train-inbetween", _settings(config), inputs),
                           "excluded_clips": list(exclude), "test": summary.get("test")})
    _json(metrics_out, summary)
    return summary


# --- filling gaps --------------------------------------------------------------------------

def inbetween_files(model_path, input_path, out, *, noise: float = 0.0, seed: int = 0, progress: bool = False) -> dict:
    """Fill every run of missing (NaN) frames of ``input_path`` (a keypoint npz's world-frame
    poses or a store's ``joints_3d``) with the model; known frames are copied unchanged."""
    import torch

    from .gapfile import read_gappy, write_filled
    from .inference import fill_gaps

    ckpt = load_checkpoint(model_path)
    motion = read_gappy(input_path)
    cfg = ckpt.config
    generator = torch.Generator().manual_seed(seed)
    filled, report = [], {}
    for name, joints, rate in zip(motion.names, motion.joints, motion.fps):
        if abs(rate - ckpt.fps) > 1e-3 * ckpt.fps and len(joints):
            raise InputError(input_path, f"sequence {name!r} is at {rate:g} fps, the model works at "
                                         f"{ckpt.fps:g} fps (resample it first)")
        out_joints, gaps = fill_gaps(ckpt.model, joints, cfg.train.context, cfg.train.gap_max, input_path,
                                     f"sequence {name!r}", noise, generator)
        filled.append(out_joints)
        report[name] = {"frames": int(len(joints)), "gaps": [[a, b - a] for a, b in gaps],
                        "filled_frames": int(sum(b - a for a, b in gaps))}
    provenance = make_provenance("inbetween", {"hallucinate": to_dict(cfg), "noise": noise, "seed": seed},
                                 {"model": model_path, "input": input_path})
    dropped = write_filled(motion, filled, out, provenance)
    return {"sequences": report, "filled_frames": sum(r["filled_frames"] for r in report.values()),
            "dropped_fields": dropped}


# --- the hallucinate stage -----------------------------------------------------------------

def hallucinate_files(motion_path, out, model_out, config: Config, *, init=None, metrics_out=None,
                      test_path=None, round: int | None = None, stage: str = "hallucinate",
                      progress: bool = True) -> dict:
    """Train on the imitated store ``motion_path`` (warm-started from ``init``), write the
    checkpoint ``model_out``, generate ``hallucinate.generate`` sequences into ``out``, and
    write a metrics JSON: training log, test errors at ``eval_gaps`` (with ``test_path``, a
    store or file with world ``joints_3d``), generation speed and plausibility."""
    from ..formats import load_motion
    from .generate import hallucinate

    hc = config.hallucinate
    motion = read_store(motion_path)
    test = load_motion(test_path) if test_path is not None else None
    result, clips, summary = train_model(motion, hc, init=init, test=test, progress=progress, source=motion_path)
    inputs = {"motion": motion_path, **({"init": init} if init else {}), **({"test": test_path} if test_path else {})}
    settings = _settings(config)
    save_checkpoint(model_out, result.model, hc, hc.train.fps, discriminators=result.discriminators, round=round,
                    history=result.history, extra={"provenance": make_provenance(stage, settings, inputs, round),
                                                   "test": summary.get("test")})
    start = time.perf_counter()
    generated = hallucinate(result.model, clips, hc, hc.train.fps, source=motion_path)
    seconds = time.perf_counter() - start
    generated.attrs["hallucinator"] = {"model": str(model_out), "round": round}
    if "humanoid" in motion.attrs:
        # The body the source motion was simulated on, which re-imitation then uses.
        generated.attrs["humanoid"] = motion.attrs["humanoid"]
    write_store(out, generated, make_provenance(stage, settings, inputs, round))
    sequences = generated.split("joints_3d")
    length = min(30, hc.generate.key_interval * 2)
    summary["generation"] = {
        "sequences": len(generated), "frames": generated.num_frames, "seconds": seconds,
        "frames_per_second": generated.num_frames / max(seconds, 1e-9),
        "quality": motion_quality(sequences, hc.train.fps),
        "training_quality": motion_quality([c.joints for c in clips], hc.train.fps),
        "nearest_training_window_mm": nearest_neighbour_mm(
            canonical_windows(sequences, length, length // 2), canonical_windows([c.joints for c in clips], length, 1)),
        "window_frames": length,
    }
    _json(metrics_out, summary)
    return summary


def summary_line(summary: dict) -> str:
    """One line for a stage's or command's log."""
    parts = [f"{summary['steps']} steps in {summary['seconds']:.0f} s"]
    for gap, e in (summary.get("test") or {}).items():
        if "model" in e:
            parts.append(f"gap {gap}: {e['model']['mpjpe']:.0f} mm (lerp {e['lerp']['mpjpe']:.0f})")
    gen = summary.get("generation")
    if gen:
        parts.append(f"generated {gen['sequences']} x {gen['frames'] // max(1, gen['sequences'])} frames "
                     f"at {gen['frames_per_second']:.0f} frames/s")
    return "; ".join(parts)
