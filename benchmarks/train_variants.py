"""Estimator training settings (``train`` section), measured by retraining one round of a finished
demo run with each setting and several estimator seeds.

    python benchmarks/train_variants.py ARTIFACTS OUT_DIR --round 1 --variants '{}' '{"warm_start_averaging": 0}'
        [--seeds 0 1]

Round K is retrained as ``train_rK`` trains, on the pair stores the round graph gives it
(``pipeline/graph.py``): round 0 from scratch on round 0's pairs, round K >= 1 warm-started from
the run's P(K-1) on every round's pairs so far (the hallucinated ones included), with the real
2D's self-supervised terms. Each variant is a JSON object of ``train`` settings merged over the
default profile, run once per seed (``train.seed``); ``{}`` is the default profile itself. Torch
runs one thread per process and two processes at a time, so ``{}`` is the run's own round up to
that thread count's arithmetic.

Each model is scored as ``benchmarks/input_noise.py`` scores: validation (the unlabeled clips'
hidden 3D, which a choice is made on) and the test split. The last printed line is one JSON
object with every row and, per variant, the median over seeds.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import multiprocessing
import os
import statistics
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "disable")
sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from input_noise import train_settings  # noqa: E402
from round_stores import stores as round_stores  # noqa: E402

from pipeline.graph import Layout  # noqa: E402

SCORES = ("validation_p1", "validation_p2", "test_p1", "test_p2")


def stores(artifacts: Path, round_: int) -> list[Path]:
    """The pair stores ``train_rK`` trains on in the default round graph, under ``artifacts``."""
    return round_stores(artifacts, round_, Layout().train_on)


def run(job) -> dict:
    artifacts, out, round_, variant, seed = job
    import torch
    from input_noise import retrain_and_score

    from posetriplet.config import load_config

    torch.set_num_threads(1)
    train = {**variant, "seed": seed, "num_threads": 1}
    tag = hashlib.sha1(json.dumps(train, sort_keys=True).encode()).hexdigest()[:10]
    return retrain_and_score(stores(artifacts, round_), out / f"r{round_}_{tag}.pt",
                             load_config("default", {"train": train}), artifacts, round_,
                             {"round": round_, "variant": variant, "seed": seed})


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("artifacts", type=Path)
    parser.add_argument("out", type=Path)
    parser.add_argument("--round", type=int, default=1)
    parser.add_argument("--variants", nargs="+", default=["{}"], help="JSON objects of train settings")
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1])
    args = parser.parse_args()
    variants = [train_settings(v) for v in args.variants]
    for variant in variants:
        if "seed" in variant or "num_threads" in variant:
            sys.exit("--variants: seed and num_threads are set by the benchmark (--seeds; one thread)")
    artifacts, out = args.artifacts.resolve(), args.out.resolve()
    needed = [f"data/{name}.zarr" for name in ("train_2d", "train_3d_hidden", "test")]
    if args.round:
        needed.append(f"round_{args.round - 1}/estimator.pt")
    for path in [*needed, *(str(p.relative_to(artifacts)) for p in stores(artifacts, args.round))]:
        if not (artifacts / path).exists():
            sys.exit(f"{artifacts / path}: missing; run `make demo` first (through round {args.round})")
    out.mkdir(parents=True, exist_ok=True)
    jobs = [(artifacts, out, args.round, v, s) for v in variants for s in args.seeds]
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as pool:
        results = list(pool.map(run, jobs))
    medians = []
    for variant in variants:
        rows = [r for r in results if r["variant"] == variant]
        medians.append({"variant": variant, **{k: statistics.median(r[k] for r in rows) for k in SCORES}})
    print(json.dumps({"artifacts": str(artifacts), "round": args.round, "results": results, "medians": medians}))


if __name__ == "__main__":
    main()
