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
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

os.environ.setdefault("MUJOCO_GL", "disable")
sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
if len(sys.argv) != 4:
    sys.exit(__doc__)
A = Path(sys.argv[1]).resolve()
OUT = Path(sys.argv[2]).resolve()
OUT.mkdir(exist_ok=True, parents=True)

def filtered(quantile):
    from posetriplet.store import read_store, write_store
    path = OUT / f"pairs_q{quantile}.zarr"
    if quantile >= 1.0:
        return A / "round_1" / "pairs.zarr"
    if path.exists():
        return path
    im = read_store(A / "round_1" / "imitated.zarr")
    err = np.asarray(im.sequences["tracking_mpjpe"], dtype=float)
    keep_names = {n for n, e in zip(im.names, err) if e <= np.quantile(err, quantile)}
    pairs = read_store(A / "round_1" / "pairs.zarr")
    idx = [i for i, n in enumerate(pairs.names) if "/".join(n.split("/")[:2]) in keep_names]
    write_store(path, pairs.select(idx))
    print(f"q{quantile}: {len(keep_names)} of {len(im.names)} sequences, {len(idx)} of {len(pairs.names)} pair sequences", flush=True)
    return path

def run(q):
    from input_noise import scores
    from posetriplet.config import load_config
    from posetriplet.estimator.jobs import train_files
    config = load_config("default")
    pairs = [A / "round_0" / "pairs.zarr", filtered(q)]
    model = OUT / f"r1_q{q}.pt"
    t = time.perf_counter()
    train_files(pairs, model, config, init=A / "round_0" / "estimator.pt", unlabeled_path=A / "data" / "train_2d.zarr",
                round=1, progress=False)
    r = {"quantile": q, "seconds": time.perf_counter() - t, **scores(model, A, config)}
    print(json.dumps(r), flush=True)
    return r

if __name__ == "__main__":
    qs = [float(x) for x in sys.argv[3].split(",")]
    for q in qs:
        filtered(q)
    with ProcessPoolExecutor(2) as pool:
        results = list(pool.map(run, qs))
    print(json.dumps({"artifacts": str(A), "results": results}))
