"""What round 1 learns from: the imitated estimates (the pipeline), the estimates themselves
(no imitator), or both, retrained on a finished demo run's stores.

    python benchmarks/round1_sources.py ARTIFACTS OUT_DIR [--variants imitated,estimates,both]
        [--train '{"seed": 1}'] [--project '{"seed": 1}']   (settings for every variant: the
        estimator's training; the projection of the estimates, e.g. a run's own project.seed)

- ``imitated``: rounds 0 and 1's pairs, as ``train_r1`` trains (the round-1 pairs project the
  imitated motion);
- ``estimates``: round 0's pairs and a projection of P0's estimates of the unlabeled 2D
  (``round_1/estimated.zarr``) by the profile's projector, in place of the imitated motion's —
  the loop without the imitator in round 1;
- ``both``: all three pair stores, each drawn equally often (``train.balance_stores``).

Each variant is trained as ``train_r1`` trains (warm-started from the run's P0, the real 2D's
self-supervised terms), two at a time, and scored as ``benchmarks/input_noise.py`` scores
(validation: the unlabeled clips' hidden 3D, which a choice is made on; and the test split).
No 3D of the unlabeled clips reaches training: the projected estimates are the estimator's own.
The last printed line is one JSON object.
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

VARIANTS = ("imitated", "estimates", "both")


def estimate_pairs(artifacts: Path, out: Path, project: dict | None = None) -> Path:
    """Round 1's estimates projected as ``project_r1`` projects the imitated motion (written once)."""
    from posetriplet.config import load_config
    from posetriplet.projector.project import project_files

    path = out / "estimate_pairs.zarr"
    if not path.exists():
        project_files(artifacts / "round_1" / "estimated.zarr", artifacts / "data" / "train_2d.zarr", path,
                      load_config("default", {"project": project or {}}), round=1,
                      info_out=out / "estimate_pairs.json", progress=False)
    return path


def pair_stores(artifacts: Path, out: Path, variant: str) -> list[Path]:
    round_0, imitated = artifacts / "round_0" / "pairs.zarr", artifacts / "round_1" / "pairs.zarr"
    estimates = out / "estimate_pairs.zarr"
    return {"imitated": [round_0, imitated], "estimates": [round_0, estimates],
            "both": [round_0, imitated, estimates]}[variant]


def run(job) -> dict:
    artifacts, out, variant, train = job
    import torch
    from input_noise import retrain_and_score

    from posetriplet.config import load_config

    # One torch thread per process, two processes at a time (the profile's two threads each
    # spin-wait against each other on two cores).
    torch.set_num_threads(1)
    tag = "".join(f"_{k}{v}" for k, v in sorted(train.items()))
    return retrain_and_score(pair_stores(artifacts, out, variant), out / f"r1_{variant}{tag}.pt",
                             load_config("default", {"train": {"num_threads": 1, **train}}),
                             artifacts, 1, {"variant": variant, "train": train})


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("artifacts", type=Path)
    parser.add_argument("out", type=Path)
    parser.add_argument("--variants", default=",".join(VARIANTS))
    parser.add_argument("--train", default="{}", help="JSON of train settings for every variant, e.g. '{\"seed\": 1}'")
    parser.add_argument("--project", default="{}", help="JSON of project settings for the estimates' pairs")
    args = parser.parse_args()
    train, project = train_settings(args.train), train_settings(args.project, "--project", "project")
    variants = [v for v in args.variants.split(",") if v]
    unknown = sorted(set(variants) - set(VARIANTS))
    if unknown:
        sys.exit(f"unknown variants {unknown}; known: {', '.join(VARIANTS)}")
    artifacts, out = args.artifacts.resolve(), args.out.resolve()
    for needed in ("round_0/pairs.zarr", "round_0/estimator.pt", "round_1/pairs.zarr", "round_1/estimated.zarr",
                   "data/train_2d.zarr", "data/train_3d_hidden.zarr", "data/test.zarr"):
        if not (artifacts / needed).exists():
            sys.exit(f"{artifacts / needed}: missing; run `make demo` first (rounds 0 and 1)")
    out.mkdir(parents=True, exist_ok=True)
    estimate_pairs(artifacts, out, project)  # written once, before the workers read it
    # spawn, not fork: the projection above ran torch's thread pool, which a forked worker
    # inherits locked (the workers then hang at 0 CPU).
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as pool:
        results = list(pool.map(run, [(artifacts, out, v, train) for v in variants]))
    print(json.dumps({"artifacts": str(artifacts), "results": results}))


if __name__ == "__main__":
    main()
