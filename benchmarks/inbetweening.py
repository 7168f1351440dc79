"""In-betweening on held-out demo clips: the hallucinator's model against three baselines.

    python benchmarks/inbetweening.py [--profile default] [--set model.kind=rmib ...]
                                      [--steps N] [--out model.pt] [--quiet]

Trains the in-betweening model (the profile's ``hallucinate`` section, ``posetriplet
train-inbetween``'s library call) on the demo mocap at 30 fps minus the held-out clips
(walk, run, jump, kick, punch, walker_turn_left0: never trained on), then scores it on
every window of the held-out clips with 10 context frames, a gap of 5, 15 or 30 frames and
one target frame (clips too short for a gap are left out of it; the output lists which
clips and how many windows each gap has), against linear interpolation, zero velocity and
a cubic Hermite curve that starts with the context's velocity. Over the gap frames, mm:
joint position error on global positions (``gap_mm``), the same after root alignment
(``pose_mm``), the root's error (``root_mm``), bone-length error (``bone_error_mm``), and
NPSS of the positions (``npss``).

Then generation as the ``hallucinate`` stage does it (key frames of different training
clips, the profile's ``generate`` settings): frames/s, bone-length drift, foot skating,
ground penetration and floating beside the training clips' own, the nearest-neighbour
distance of generated 30-frame windows to the training windows (beside that of the
held-out clips' windows: how far real unseen motion is), and diversity: the mean pairwise
distance of 8 in-betweens of the same held-out key frames with different noise. Speed:
training time, generation frames/s, in-betweening frames/s on a batch of 512 gaps of 30
frames, and the latency of one such gap alone.

``--set KEY=VALUE`` overrides one field of the ``hallucinate`` section (e.g.
``model.kind=rmib``, ``train.adversarial_weight=0.1``; VALUE is YAML). Training time is
wall time on this machine under its load (printed beside it). The last line printed is
one JSON object.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

GAPS = (5, 15, 30)
CONTEXT = 10
DIVERSITY_SAMPLES = 8
WINDOW = 30


def overrides_of(pairs: list[str], steps: int | None) -> dict:
    import yaml

    section: dict = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep:
            raise SystemExit(f"--set takes KEY=VALUE, got {pair!r}")
        node = section
        *parents, leaf = key.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = yaml.safe_load(value)
    if steps is not None:
        section.setdefault("train", {})["steps"] = steps
    return {"hallucinate": section}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--profile", default="default")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a field of the hallucinate section (repeatable)")
    p.add_argument("--steps", type=int, help="override hallucinate.train.steps")
    p.add_argument("--out", type=Path, help="also save the checkpoint here")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    args = p.parse_args()

    import numpy as np
    import torch

    from posetriplet.config import load_config, to_dict
    from posetriplet.formats.demo import DEMO_TEST_CLIPS, load_demo_mocap, split_demo
    from posetriplet.hallucinator.checkpoint import save_checkpoint
    from posetriplet.hallucinator.evaluation import (METHODS, baseline, canonical_windows, diversity, evaluate,
                                                      motion_quality, nearest_neighbour_mm, scores, windows_of)
    from posetriplet.hallucinator.generate import hallucinate
    from posetriplet.hallucinator.jobs import train_model
    from posetriplet.hallucinator.train import default_device

    config = load_config(args.profile, overrides_of(args.set, args.steps))
    hc = config.hallucinate
    torch.set_num_threads(max(1, hc.train.num_threads))
    motion = load_demo_mocap(fps=hc.train.fps)
    train, test = split_demo(motion, DEMO_TEST_CLIPS)
    device = default_device()

    load_before = os.getloadavg()
    start = time.perf_counter()
    result, clips, summary = train_model(train, hc, device=device, progress=not args.quiet)
    train_wall = time.perf_counter() - start
    model = result.model
    if args.out is not None:
        save_checkpoint(args.out, model, hc, hc.train.fps, discriminators=result.discriminators,
                        history=result.history, extra={"benchmark": "inbetweening"})

    test_seqs = test.split("joints_3d")
    scored = evaluate(model, test_seqs, GAPS, CONTEXT, names=test.names)

    def table(metric):
        return {g: {m: e[m][metric] for m in METHODS if m in e} for g, e in scored.items()}

    # The model's starting point (an untrained model): its base interpolation with bone
    # lengths blended between the ends; what the learning adds is the difference.
    base_mm = {}
    for gap in GAPS:
        win, _ = windows_of(test_seqs, CONTEXT, gap)
        if len(win):
            pred = baseline(f"{hc.model.base}_bones", win[:, :CONTEXT], win[:, CONTEXT + gap], gap)
            base_mm[str(gap)] = scores(pred, win[:, CONTEXT:CONTEXT + gap], win[:, CONTEXT - 1])
    # The share of the learned pose residual applied (model.pose_residual) is an inference
    # setting: the same weights scored with each share.
    sweep = {}
    if hc.model.pose_residual > 0:
        trained_config = model.config
        for share in (0.0, 0.25, 0.5, 0.75, 1.0):
            model.config = dataclasses.replace(trained_config, pose_residual=share)
            sweep[str(share)] = {g: {k: e["model"][k] for k in ("mpjpe", "pose", "root")}
                                 for g, e in evaluate(model, test_seqs, GAPS, CONTEXT).items() if "model" in e}
        model.config = trained_config

    spread = {}
    for gap in (15, 30):
        win, _ = windows_of(test_seqs, CONTEXT, gap)
        if len(win):
            spread[str(gap)] = diversity(model, win[:, :CONTEXT], win[:, CONTEXT + gap], gap,
                                         DIVERSITY_SAMPLES, 1.0, seed=0)

    # In-betweening throughput on a full batch (512 windows, gap 30): one pass of the
    # transformer against 30 recurrent steps.
    from posetriplet.hallucinator.inference import inbetween

    win, _ = windows_of(test_seqs, CONTEXT, 30)
    batch = np.resize(win, (512,) + win.shape[1:])
    inbetween(model, batch[:8, :CONTEXT], batch[:8, CONTEXT + 30], 30)  # warm-up
    start = time.perf_counter()
    inbetween(model, batch[:, :CONTEXT], batch[:, CONTEXT + 30], 30)
    throughput = 512 * 30 / (time.perf_counter() - start)
    # Latency of one gap alone (what `posetriplet inbetween` does per gap): median of 20.
    latencies = []
    for i in range(20):
        start = time.perf_counter()
        inbetween(model, win[i % len(win)][None, :CONTEXT], win[i % len(win)][None, CONTEXT + 30], 30)
        latencies.append(time.perf_counter() - start)
    latency_ms = 1000 * float(np.median(latencies))

    start = time.perf_counter()
    generated = hallucinate(model, clips, hc, hc.train.fps)
    gen_seconds = time.perf_counter() - start
    gen_seqs = generated.split("joints_3d")
    train_windows = canonical_windows([c.joints for c in clips], WINDOW, 1)
    out = {
        "benchmark": "inbetweening",
        "profile": args.profile,
        "overrides": args.set,
        "gap_mm": table("mpjpe"),
        "pose_mm": table("pose"),
        "root_mm": table("root"),
        "bone_error_mm": table("bone"),
        "npss": table("npss"),
        "base_mm": {g: v["mpjpe"] for g, v in base_mm.items()},
        "base": f"{hc.model.base} + bone lengths",
        "pose_residual_sweep": sweep,
        "windows": {g: e["windows"] for g, e in scored.items()},
        "clips_per_gap": {g: e["sequences"] for g, e in scored.items()},
        "context_frames": CONTEXT,
        "fps": hc.train.fps,
        "model": {**to_dict(hc.model), "parameters": int(sum(q.numel() for q in model.parameters()))},
        "train": to_dict(hc.train),
        "train_clips": sorted({c.source for c in clips}),
        "test_clips": sorted(set(test.sources)),
        "train_frames": int(sum(len(c.joints) for c in clips)),
        "train_steps": result.steps,
        "train_seconds": result.seconds,
        "train_wall_seconds": train_wall,
        "inbetween_frames_per_second": throughput,
        "inbetween_latency_ms": latency_ms,
        "diversity_mm": spread,
        "diversity_samples": DIVERSITY_SAMPLES,
        "generation": {
            **{k: getattr(hc.generate, k) for k in ("num_sequences", "sequence_frames", "key_interval", "noise")},
            "seconds": gen_seconds,
            "frames_per_second": generated.num_frames / max(gen_seconds, 1e-9),
            "quality": motion_quality(gen_seqs, hc.train.fps),
            "training_clips_quality": motion_quality([c.joints for c in clips], hc.train.fps),
            "nearest_training_window_mm": nearest_neighbour_mm(
                canonical_windows(gen_seqs, WINDOW, WINDOW // 2), train_windows),
            "held_out_nearest_training_window_mm": nearest_neighbour_mm(
                canonical_windows(test_seqs, WINDOW, 1), train_windows),
            "window_frames": WINDOW,
        },
        "device": str(device),
        "threads": torch.get_num_threads(),
        "load_average_before": load_before,
        "load_average_after": os.getloadavg(),
        "cpu_count": os.cpu_count(),
        "beats_lerp": {g: bool(scored[g]["model"]["mpjpe"] < scored[g]["lerp"]["mpjpe"])
                       for g in ("15", "30") if "model" in scored[g]},
    }
    if not args.quiet:
        for g, e in out["gap_mm"].items():
            print(f"gap {g:>2}: " + ", ".join(f"{m} {v:.1f}" for m, v in e.items()) + " mm", file=sys.stderr)
    print(json.dumps(out, default=lambda x: x.item() if isinstance(x, np.generic) else str(x)))


if __name__ == "__main__":
    main()
