"""The supervised oracle on the demo data: train on the training side's 3D, test on the test side's 2D.

    python benchmarks/estimator_oracle.py [--profile default] [--split time|clips] [--steps N]
                                          [--threads N] [--max-minutes M] [--out oracle.pt]

Trains the default estimator (``posetriplet train-supervised``'s library call) on the real
3D motion of the demo's training side, each training window seen by a fresh heuristic random
camera, and evaluates on the test side's (detector-noisy) 2D as the ``prepare`` stage makes
it (``formats.demo.demo_views``, so with the profile's split the numbers match
``artifacts/data/test.zarr`` and the pipeline's ``oracle`` stage): MPJPE (P1, root-relative)
and PA-MPJPE (P2) in millimetres over all test frames, with test-time flip. ``--split clips``
holds out whole clips instead (walk, run, jump, kick, punch, walker_turn_left0).

Reports the wall time of training (on this machine, under whatever load it carries: the
load averages are printed alongside) and the P1/P2 curve of the periodic evaluations.
The last line printed is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from posetriplet.config import load_config  # noqa: E402
from posetriplet.formats.demo import demo_views  # noqa: E402


def world_recovery(model, test, config) -> dict:
    """How well ``estimate`` turns the oracle's camera-frame estimates of the test clips into
    world motion, without the test cameras' extrinsics (up and ground from the motion) and
    with them: angle between recovered and true up, mean height error of the joints."""
    import dataclasses

    import numpy as np

    from posetriplet.estimator.jobs import estimate_motion, humanoid_body

    lengths, ankle = humanoid_body(config)
    out = {}
    for name, use in (("without_extrinsics", False), ("with_extrinsics", True)):
        world_cfg = dataclasses.replace(config.estimator.world, use_extrinsics=use, ankle_height=ankle)
        est = estimate_motion(model, test, world_cfg, lengths, progress=False)
        tilts, heights = {}, {}
        for i, seq_name in enumerate(test.names):
            r_est = est.sequences["camera_rotation"][i]
            r_true = test.sequences["camera_rotation"][i]
            cos = float(np.clip((r_est @ [0, 0, 1.0]) @ (r_true @ [0, 0, 1.0]), -1, 1))
            tilts[seq_name] = float(np.degrees(np.arccos(cos)))
            z_est = est.sequence(i)["joints_3d"][..., 2]
            z_true = test.sequence(i)["joints_3d"][..., 2]
            heights[seq_name] = 1000 * float(np.abs(z_est - z_true).mean())
        out[name] = {"up_error_deg": tilts, "up_error_deg_median": float(np.median(list(tilts.values()))),
                     "height_error_mm": heights,
                     "height_error_mm_mean": float(np.mean(list(heights.values())))}
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--profile", default="default")
    p.add_argument("--split", choices=("time", "clips"), help="override prepare.split")
    p.add_argument("--steps", type=int, help="override train.steps")
    p.add_argument("--threads", type=int, help="override train.num_threads (0 = torch's default)")
    p.add_argument("--max-minutes", type=float, default=15.0, help="stop training after this long (0 = no limit)")
    p.add_argument("--out", type=Path, help="also save the checkpoint here")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    args = p.parse_args()

    train_over = {"max_seconds": 60.0 * args.max_minutes}
    if args.steps is not None:
        train_over["steps"] = args.steps
    if args.threads is not None:
        train_over["num_threads"] = args.threads
    overrides = {"train": train_over}
    if args.split is not None:
        overrides["prepare"] = {"split": args.split}
    config = load_config(args.profile, overrides)

    from posetriplet.estimator.checkpoint import save_checkpoint
    from posetriplet.estimator.jobs import _settings, train_supervised

    _, train, test = demo_views(config.prepare)

    load_before = os.getloadavg()
    start = time.perf_counter()
    result, summary = train_supervised(train, config, test, progress=not args.quiet)
    wall = time.perf_counter() - start
    from posetriplet.estimator.distributed import ranks_from_environment

    ranks = ranks_from_environment()
    if not ranks.is_main:
        return  # under torchrun (benchmarks/estimator_ddp.py) rank 0 evaluates and reports
    if args.out is not None:
        save_checkpoint(args.out, result.model, _settings(config), None, result.history,
                        {"test": summary["test"], "benchmark": "estimator_oracle"})
    test_result = summary["test"]
    world = world_recovery(result.model, test, config)
    curve = [{k: h[k] for k in ("step", "seconds", "mpjpe", "pa_mpjpe") if k in h}
             for h in result.history if "mpjpe" in h]
    out = {
        "benchmark": "estimator_oracle",
        "profile": args.profile,
        "split": config.prepare.split,
        "train_clips": sorted(set(train.sources)),
        "test_clips": sorted(set(test.sources)),
        "train_frames": train.num_frames,
        "test_frames": test.num_frames,
        "channels": config.estimator.channels,
        "receptive_field": config.estimator.receptive_field,
        "steps_run": result.steps,
        "steps_configured": config.train.steps,
        "stopped_by_time_limit": result.steps < config.train.steps,
        "batch_size": config.train.batch_size,
        "threads": config.train.num_threads,
        "processes": ranks.world_size,
        "train_seconds": result.seconds,
        "wall_seconds": wall,
        "windows_per_second": result.steps * config.train.batch_size / result.seconds,
        "mpjpe_mm": test_result["mpjpe"],
        "pa_mpjpe_mm": test_result["pa_mpjpe"],
        "n_mpjpe_mm": test_result["n_mpjpe"],
        "root_error_mm": test_result["root_error"],
        "per_sequence_mm": test_result["per_sequence"],
        "curve": curve,
        "world_recovery": world,
        "load_average_before": load_before,
        "load_average_after": os.getloadavg(),
        "cpu_count": os.cpu_count(),
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
