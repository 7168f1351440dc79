"""Which rounds' pairs a round's estimator trains on, measured by retraining one round of a
finished demo run.

    python benchmarks/round_stores.py ARTIFACTS OUT_DIR --round 2 [--variants all first+current current]
        [--train '{"seed": 1}']   (train settings for every variant: e.g. the estimator's seed)

Round K (>= 2) is retrained as ``train_rK`` trains (warm-started from the run's P(K-1), the real
2D's self-supervised terms, every store drawn equally often) on the pair stores a variant names:

- ``all``: every round's pairs so far and the round's hallucinated pairs (``train_on: all``, the
  default; reproduces the run's own round K);
- ``first+current``: round 0's procedural pairs and round K's own (imitated and hallucinated),
  leaving out the earlier rounds' pairs, which came from worse estimates (``train_on:
  first+current``);
- ``current``: round K's own pairs only (``train_on: current``).

Each model is scored as ``benchmarks/input_noise.py`` scores (validation: the unlabeled clips'
hidden 3D, which a choice is made on; and the test split). Two variants run at a time (spawned
processes of one torch thread each). The last printed line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "disable")
sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

VARIANTS = ("all", "first+current", "current")


def stores(artifacts: Path, round_: int, variant: str) -> list[Path]:
    """The pair stores of a variant, in the order ``pipeline/graph.py`` gives ``train_rK``
    (imitated pairs by round, then hallucinated pairs by round)."""
    rounds = {"all": range(round_ + 1), "first+current": (0, round_), "current": (round_,)}[variant]
    imitated = [artifacts / f"round_{k}" / "pairs.zarr" for k in rounds]
    hallucinated = [artifacts / f"round_{k}" / "pairs_hallucinated.zarr" for k in rounds]
    return imitated + [p for p in hallucinated if p.exists()]


def run(job) -> dict:
    artifacts, out, round_, variant, train = job
    import torch
    from input_noise import retrain_and_score

    from posetriplet.config import load_config

    torch.set_num_threads(1)
    pairs = stores(artifacts, round_, variant)
    tag = "".join(f"_{k}{v}" for k, v in sorted(train.items()))
    return retrain_and_score(pairs, out / f"r{round_}_{variant.replace('+', '_')}{tag}.pt",
                             load_config("default", {"train": train}), artifacts, round_,
                             {"round": round_, "variant": variant, "train": train,
                              "stores": [str(p.relative_to(artifacts)) for p in pairs]})


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("artifacts", type=Path)
    parser.add_argument("out", type=Path)
    parser.add_argument("--round", type=int, default=2)
    parser.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=VARIANTS)
    parser.add_argument("--train", default="{}", help="JSON of train settings for every variant, e.g. '{\"seed\": 1}'")
    args = parser.parse_args()
    try:
        train = json.loads(args.train)
    except json.JSONDecodeError as e:
        sys.exit(f"--train: not JSON ({e})")
    if not isinstance(train, dict):
        sys.exit("--train: must be a JSON object of train settings, e.g. '{\"seed\": 1}'")
    if args.round < 2:
        sys.exit("--round: must be 2 or later (round 1 has only round 0's pairs before it)")
    artifacts, out = args.artifacts.resolve(), args.out.resolve()
    needed = [f"round_{k}/pairs.zarr" for k in range(args.round + 1)]
    needed += [f"round_{args.round - 1}/estimator.pt", "data/train_2d.zarr", "data/train_3d_hidden.zarr",
               "data/test.zarr"]
    for path in needed:
        if not (artifacts / path).exists():
            sys.exit(f"{artifacts / path}: missing; run `make demo` first (through round {args.round})")
    out.mkdir(parents=True, exist_ok=True)
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as pool:
        results = list(pool.map(run, [(artifacts, out, args.round, v, train) for v in args.variants]))
    print(json.dumps({"artifacts": str(artifacts), "results": results}))


if __name__ == "__main__":
    main()
