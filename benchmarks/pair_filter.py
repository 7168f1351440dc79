"""Round 1 retrained on a finished demo run's stores, its pairs filtered by how well the imitator
tracked each estimated sequence (its own tracking error against the estimate: no 3D is used).

    python benchmarks/pair_filter.py ARTIFACTS OUT_DIR QUANTILES   (e.g. artifacts /tmp/f 1.0,0.75,0.5)

For each quantile q, the round-1 pair store keeps the projections of the imitated sequences whose
``tracking_mpjpe`` is at most the q-quantile (1.0: all, the pipeline's ``train_r1``), and round 1
is retrained as ``train_r1`` does (rounds 0 and 1's pairs, warm-started from the run's P0, the
real 2D's self-supervised terms), two variants at a time. Each model is scored as
``benchmarks/input_noise.py`` scores (validation: the unlabeled clips' hidden 3D; the test split).
The last printed line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

os.environ.setdefault("MUJOCO_GL", "disable")
sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def filtered_pairs(artifacts: Path, out: Path, quantile: float) -> Path:
    """The round-1 pair store restricted to the best-tracked ``quantile`` of imitated sequences."""
    from posetriplet.store import read_store, write_store

    if quantile >= 1.0:
        return artifacts / "round_1" / "pairs.zarr"
    path = out / f"pairs_q{quantile}.zarr"
    if path.exists():
        return path
    imitated = read_store(artifacts / "round_1" / "imitated.zarr")
    error = np.asarray(imitated.sequences["tracking_mpjpe"], dtype=float)
    threshold = np.quantile(error, quantile)
    kept = [name for name, e in zip(imitated.names, error) if e <= threshold]
    pairs = read_store(artifacts / "round_1" / "pairs.zarr")
    # a projected sequence is named after the imitated one it came from: "<imitated>/<view>..."
    index = [i for i, name in enumerate(pairs.names) if any(name.startswith(k + "/") for k in kept)]
    write_store(path, pairs.select(index))
    print(f"q{quantile}: {len(kept)} of {len(imitated.names)} sequences, {len(index)} of "
          f"{len(pairs.names)} pair sequences", flush=True)
    return path


def run(job) -> dict:
    artifacts, out, quantile = job
    from input_noise import retrain_and_score

    from posetriplet.config import load_config

    pairs = [artifacts / "round_0" / "pairs.zarr", filtered_pairs(artifacts, out, quantile)]
    return retrain_and_score(pairs, out / f"r1_q{quantile}.pt", load_config("default"), artifacts, 1,
                             {"quantile": quantile})


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("artifacts", type=Path)
    parser.add_argument("out", type=Path)
    parser.add_argument("quantiles", help="comma-separated, e.g. 1.0,0.75,0.5")
    args = parser.parse_args()
    artifacts, out = args.artifacts.resolve(), args.out.resolve()
    for needed in ("round_0/pairs.zarr", "round_1/pairs.zarr", "round_1/imitated.zarr", "round_0/estimator.pt",
                   "data/train_2d.zarr"):
        if not (artifacts / needed).exists():
            sys.exit(f"{artifacts / needed}: missing; run `make demo` first (rounds 0 and 1)")
    out.mkdir(parents=True, exist_ok=True)
    quantiles = [float(q) for q in args.quantiles.split(",") if q]
    for q in quantiles:  # written once, before the workers read them
        filtered_pairs(artifacts, out, q)
    with ProcessPoolExecutor(2) as pool:
        results = list(pool.map(run, [(artifacts, out, q) for q in quantiles]))
    print(json.dumps({"artifacts": str(artifacts), "results": results}))


if __name__ == "__main__":
    main()
