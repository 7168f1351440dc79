"""Detector-like noise on the pairs' 2D (``train.input_jitter`` / ``input_outlier_rate``), measured
on a finished demo run's stores.

    python benchmarks/input_noise.py [--artifacts artifacts] [--processes 2]

For each variant — no noise (the default profile); fitted jitter; fitted jitter + 1% outliers —
it retrains the run's round-0 estimator (``train_r0``: round 0's pairs, from scratch) and its
round-1 estimator (``train_r1``: rounds 0 and 1's pairs, warm-started from the *run's* P0, so
each row changes one thing), with the real 2D's self-supervised terms as in the pipeline. Each
model is scored on the unlabeled clips' hidden 3D (validation: the estimates of the unlabeled
2D, which is what the choice was made on) and on the test split. Variants run in parallel
processes of one torch thread each. The last printed line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "disable")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from posetriplet.errors import InputError  # noqa: E402

VARIANTS = {
    "none": {"input_jitter": 0.0, "input_outlier_rate": 0.0},
    "jitter": {"input_jitter": "fit", "input_outlier_rate": 0.0},
    "jitter+outliers": {"input_jitter": "fit", "input_outlier_rate": 0.01},
}


def scores(model: Path, artifacts: Path, config) -> dict:
    import numpy as np

    from posetriplet.estimator.jobs import estimate_files
    from posetriplet.evaluation import against_hidden, evaluate_motion
    from posetriplet.store import read_store

    data = artifacts / "data"
    with tempfile.TemporaryDirectory() as tmp:
        est = estimate_files(model, data / "train_2d.zarr", Path(tmp) / "v.zarr", config, progress=False)
        val = against_hidden(est.frames["joints_3d_camera"].astype(np.float64), est,
                             read_store(data / "train_3d_hidden.zarr"))
        test_est = estimate_files(model, data / "test.zarr", Path(tmp) / "t.zarr", config, progress=False)
        test = evaluate_motion(test_est, read_store(data / "test.zarr"))["overall"]
    return {"validation_p1": val["mpjpe"], "validation_p2": val["pa_mpjpe"],
            "test_p1": test["mpjpe"], "test_p2": test["pa_mpjpe"]}


def train_settings(text: str, option: str = "--train", section: str = "train") -> dict:
    """A JSON-object option of the retraining benchmarks (``--train`` by default: ``train``
    settings for every variant, e.g. ``'{"seed": 1}'``); exits with a one-line error otherwise."""
    try:
        settings = json.loads(text)
    except json.JSONDecodeError as e:
        sys.exit(f"{option}: not JSON ({e})")
    if not isinstance(settings, dict):
        sys.exit(f"{option}: must be a JSON object of {section} settings, e.g. '{{\"seed\": 1}}'")
    return settings


def retrain_and_score(pairs: list[Path], model: Path, config, artifacts: Path, round_: int, label: dict) -> dict:
    """Train as ``train_r<round_>`` trains on ``pairs`` (round k >= 1: warm-started from the run's
    P(k-1); the real 2D's self-supervised terms), score it (:func:`scores`), print and return the row."""
    from posetriplet.estimator.jobs import train_files

    init = artifacts / f"round_{round_ - 1}" / "estimator.pt" if round_ else None
    start = time.perf_counter()
    train_files(pairs, model, config, init=init, unlabeled_path=artifacts / "data" / "train_2d.zarr",
                round=round_, progress=False)
    result = {**label, "seconds": time.perf_counter() - start, **scores(model, artifacts, config)}
    print(json.dumps(result), flush=True)
    return result


def run(job) -> dict:
    name, round_, artifacts, profile, out = job
    from posetriplet.config import load_config
    from posetriplet.estimator.jobs import train_files

    config = load_config(profile, {"train": VARIANTS[name]})
    pairs = [artifacts / "round_0" / "pairs.zarr"] + ([artifacts / "round_1" / "pairs.zarr"] if round_ else [])
    init = artifacts / "round_0" / "estimator.pt" if round_ else None
    model = Path(out) / f"{name}_r{round_}.pt"
    start = time.perf_counter()
    summary = train_files(pairs, model, config, init=init, unlabeled_path=artifacts / "data" / "train_2d.zarr",
                          round=round_, progress=False)
    result = {"variant": name, "round": round_, "input_jitter": summary["input_jitter"],
              "train_seconds": time.perf_counter() - start, **scores(model, artifacts, config)}
    print(json.dumps(result), flush=True)
    return result


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--artifacts", type=Path, default=Path("artifacts"))
    parser.add_argument("--profile", default="default")
    parser.add_argument("--processes", type=int, default=2)
    parser.add_argument("--variants", default=",".join(VARIANTS))
    args = parser.parse_args()
    for needed in ("round_0/pairs.zarr", "round_1/pairs.zarr", "round_0/estimator.pt", "data/train_2d.zarr"):
        if not (args.artifacts / needed).exists():
            sys.exit(f"{args.artifacts / needed}: missing; run `make demo` first (rounds 0 and 1)")
    names = [v for v in args.variants.split(",") if v]
    unknown = set(names) - set(VARIANTS)
    if unknown:
        sys.exit(f"unknown variant(s) {sorted(unknown)}; known: {', '.join(VARIANTS)}")
    with tempfile.TemporaryDirectory() as out:
        jobs = [(n, r, args.artifacts.resolve(), args.profile, out) for n in names for r in (0, 1)]
        try:
            with ProcessPoolExecutor(args.processes) as pool:
                results = list(pool.map(run, jobs))
        except InputError as error:
            sys.exit(f"error: {error}")
    print(json.dumps({"artifacts": str(args.artifacts), "profile": args.profile, "results": results}))


if __name__ == "__main__":
    main()
