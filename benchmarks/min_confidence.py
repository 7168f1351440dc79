"""Low-confidence 2D joints repaired before lifting (``estimator.min_confidence``), measured on a
finished demo run's estimators without retraining.

    python benchmarks/min_confidence.py ARTIFACTS [--thresholds 0 0.3 0.5 0.7 0.8 0.85]

For each threshold, every round's estimator (``round_K/estimator.pt``) lifts the unlabeled 2D
(scored against the clips' hidden 3D: validation, which the default was chosen on) and the test
split's 2D, as ``estimate_rK`` / ``evaluate_rK`` do with the default profile but that one
setting. Also prints, for the unlabeled 2D, the share of joints below each threshold and their
mean pixel error against the exact projections (``joints_2d_exact``, evaluation data). The last
printed line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "disable")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("artifacts", type=Path)
    parser.add_argument("--thresholds", type=float, nargs="+", default=[0.0, 0.3, 0.5, 0.7, 0.8, 0.85])
    args = parser.parse_args()
    import numpy as np
    import torch

    from posetriplet.config import load_config
    from posetriplet.estimator.jobs import estimate_files
    from posetriplet.evaluation import against_hidden, evaluate_motion
    from posetriplet.store import read_store

    torch.set_num_threads(1)
    data = args.artifacts / "data"
    models = sorted(args.artifacts.glob("round_*/estimator.pt"), key=lambda p: int(p.parent.name.split("_")[1]))
    for path in [data / "train_2d.zarr", data / "train_3d_hidden.zarr", data / "test.zarr"]:
        if not path.exists():
            sys.exit(f"{path}: missing; run `make demo` first")
    if not models:
        sys.exit(f"{args.artifacts}: no round_K/estimator.pt; run `make demo` first")
    unlabeled, hidden, test = (read_store(data / n) for n in ("train_2d.zarr", "train_3d_hidden.zarr", "test.zarr"))
    confidence = unlabeled.frames["confidence"]
    error = np.linalg.norm(unlabeled.frames["joints_2d"] - hidden.frames["joints_2d_exact"], axis=-1)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for threshold in args.thresholds:
            config = load_config("default", {"estimator": {"min_confidence": threshold}})
            below = confidence < threshold
            row = {"min_confidence": threshold, "share_below": float(below.mean()),
                   "error_px_below": float(error[below].mean()) if below.any() else None,
                   "error_px_rest": float(error[~below].mean()), "rounds": []}
            for model in models:
                est = estimate_files(model, data / "train_2d.zarr", Path(tmp) / "v.zarr", config, progress=False)
                val = against_hidden(est.frames["joints_3d_camera"].astype(np.float64), est, hidden)
                test_est = estimate_files(model, data / "test.zarr", Path(tmp) / "t.zarr", config, progress=False)
                score = evaluate_motion(test_est, test)["overall"]
                row["rounds"].append({"model": str(model.relative_to(args.artifacts)),
                                      "validation_p1": round(val["mpjpe"], 2), "validation_p2": round(val["pa_mpjpe"], 2),
                                      "test_p1": round(score["mpjpe"], 2), "test_p2": round(score["pa_mpjpe"], 2),
                                      "repaired_joints": est.attrs.get("low_confidence_repaired", 0)})
            print(json.dumps(row), flush=True)
            rows.append(row)
    print(json.dumps({"artifacts": str(args.artifacts), "results": rows}))


if __name__ == "__main__":
    main()
