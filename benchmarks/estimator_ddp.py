"""Estimator training data-parallel under torchrun against one process, side by side.

    python benchmarks/estimator_ddp.py [--steps 600] [--repeats 1] [--processes 2] [--profile default]

Runs ``benchmarks/estimator_oracle.py`` (the supervised oracle on the demo data: default
estimator, fresh heuristic camera per window, the test split's detector-noisy 2D) with the
same seed and global batch as one process and as ``--processes`` processes under
``python -m torch.distributed.run --standalone`` (gloo on CPU), alternating, ``--repeats``
times each. Reports each run's wall time and test P1/P2, the median speed-up
(one-process training seconds / data-parallel training seconds) and the accuracy
difference. On this 2-core machine the speed-up is bounded by 2 and by whatever else is
running (the load averages are recorded). The last line printed is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ORACLE = ROOT / "benchmarks" / "estimator_oracle.py"


def run(processes: int, steps: int, profile: str) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("WORLD_SIZE", "RANK", "LOCAL_RANK")}
    launcher = [sys.executable] if processes == 1 else \
        [sys.executable, "-m", "torch.distributed.run", "--standalone", f"--nproc_per_node={processes}"]
    cmd = [*launcher, str(ORACLE), "--profile", profile, "--steps", str(steps), "--max-minutes", "0", "--quiet"]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
    result = json.loads(done.stdout.strip().splitlines()[-1])
    keep = ("processes", "steps_run", "train_seconds", "wall_seconds", "mpjpe_mm", "pa_mpjpe_mm",
            "load_average_before", "load_average_after")
    return {k: result[k] for k in keep}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=600)
    p.add_argument("--repeats", type=int, default=1)
    p.add_argument("--processes", type=int, default=2)
    p.add_argument("--profile", default="default")
    args = p.parse_args()
    runs: dict[int, list[dict]] = {1: [], args.processes: []}
    for _ in range(args.repeats):
        for n in (1, args.processes):
            runs[n].append(run(n, args.steps, args.profile))
            print(json.dumps(runs[n][-1]), flush=True)
    one, many = runs[1], runs[args.processes]
    med = lambda rs, k: statistics.median(r[k] for r in rs)  # noqa: E731
    out = {
        "benchmark": "estimator_ddp",
        "profile": args.profile,
        "steps": args.steps,
        "processes": args.processes,
        "one_process": one,
        "data_parallel": many,
        "speedup_median": med(one, "train_seconds") / med(many, "train_seconds"),
        "p1_mm": {"one_process": med(one, "mpjpe_mm"), "data_parallel": med(many, "mpjpe_mm")},
        "p2_mm": {"one_process": med(one, "pa_mpjpe_mm"), "data_parallel": med(many, "pa_mpjpe_mm")},
        "cpu_count": os.cpu_count(),
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
