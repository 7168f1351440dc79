"""Which rounds' pairs a round's estimator trains on, measured by retraining one round of a
finished demo run.

    python benchmarks/round_stores.py ARTIFACTS OUT_DIR --round 2 [--variants all current first+current]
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

from input_noise import train_settings  # noqa: E402

from pipeline.graph import TRAIN_ON  # noqa: E402


def stores(artifacts: Path, round_: int, variant: str) -> list[Path]:
    """The pair stores ``train_rK`` trains on with ``train_on: variant`` (from the round graph
    itself, ``pipeline/graph.py``), under ``artifacts``."""
    from pipeline import graph, paths

    stage = next(s for s in graph.round_stages(round_, graph.Layout(train_on=variant)) if s.name == f"train_r{round_}")
    return [artifacts / Path(p).relative_to(paths.ARTIFACTS) for p in stage.args["pairs"].split()]


def run(job) -> dict:
    artifacts, out, round_, variant, train = job
    import torch
    from input_noise import retrain_and_score

    from posetriplet.config import load_config

    torch.set_num_threads(1)
    pairs = stores(artifacts, round_, variant)
    tag = "".join(f"_{k}{v}" for k, v in sorted(train.items()))
    # One torch thread per process unless --train says otherwise: the profile's two threads in
    # each of two processes spin-wait against each other on two cores (pair_views.py measured
    # 38 min a model against 6-12).
    return retrain_and_score(pairs, out / f"r{round_}_{variant.replace('+', '_')}{tag}.pt",
                             load_config("default", {"train": {"num_threads": 1, **train}}), artifacts, round_,
                             {"round": round_, "variant": variant, "train": train,
                              "stores": [str(p.relative_to(artifacts)) for p in pairs]})


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("artifacts", type=Path)
    parser.add_argument("out", type=Path)
    parser.add_argument("--round", type=int, default=2)
    parser.add_argument("--variants", nargs="+", default=list(TRAIN_ON), choices=TRAIN_ON)
    parser.add_argument("--train", default="{}", help="JSON of train settings for every variant, e.g. '{\"seed\": 1}'")
    args = parser.parse_args()
    train = train_settings(args.train)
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
