"""Whose proportions a round's motion has, and what they cost, on a finished demo run's stores
(evaluation only: it reads the unlabeled clips' hidden 3D, which nothing in the loop sees).

    python benchmarks/body_proportions.py [ARTIFACTS] [--rounds 1 2 3]

For each round >= 1 it prints the 16 bone lengths (``skeleton.BONES`` order, metres) of the
default humanoid, of the round's estimates (the mean over every frame of ``estimated.zarr``'s
camera-frame joints, left/right symmetric: what ``estimator.world.body: estimated`` rebuilds the
world motion with; and their median), of the body the round's imitation simulated (``imitated.zarr``'s humanoid)
and of the hidden 3D; then the **proportion floor**: the hidden 3D itself rebuilt with each body
(bone directions kept, ``skeleton.set_bone_lengths``) and scored against the hidden 3D, P1 / P2
in mm, i.e. the error a body's proportions alone put into motion that is otherwise perfect; and
the round's estimates (camera frame, as estimated; world frame, as rebuilt) and imitated motion
against the hidden 3D (as ``diagnose`` scores them). The last printed line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from posetriplet import metrics, skeleton  # noqa: E402
from posetriplet.evaluation import against_hidden, camera_frame_joints  # noqa: E402
from posetriplet.humanoid.model import DEFAULT_BONE_LENGTHS  # noqa: E402
from posetriplet.store import read_store  # noqa: E402


def floor(truth: np.ndarray, lengths) -> dict:
    """P1 / P2 (mm) of ``truth`` ``(F, 17, 3)`` rebuilt with ``lengths``, against itself."""
    rebuilt = skeleton.set_bone_lengths(truth, np.asarray(lengths, dtype=np.float64))
    p1 = metrics.mpjpe(metrics.root_relative(rebuilt), metrics.root_relative(truth))
    return {"p1": round(1000.0 * float(p1), 1), "p2": round(1000.0 * float(metrics.pa_mpjpe(rebuilt, truth)), 1)}


def scores(joints_camera, motion, hidden) -> dict:
    out = against_hidden(joints_camera, motion, hidden)
    return {"p1": round(out["mpjpe"], 1), "p2": round(out["pa_mpjpe"], 1)}


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("artifacts", nargs="?", default="artifacts")
    p.add_argument("--rounds", type=int, nargs="+", default=[1, 2, 3])
    args = p.parse_args()
    art = Path(args.artifacts)
    hidden = read_store(art / "data" / "train_3d_hidden.zarr")
    results = []
    for r in args.rounds:
        if not (art / f"round_{r}" / "estimated.zarr").exists():
            continue
        estimated = read_store(art / f"round_{r}" / "estimated.zarr")
        imitated = read_store(art / f"round_{r}" / "imitated.zarr")
        truth = np.concatenate([hidden.sequence(n)["joints_3d_camera"] for n in estimated.names]).astype(np.float64)
        bodies = {
            "default": np.asarray(DEFAULT_BONE_LENGTHS, dtype=np.float64),
            "estimates": skeleton.mean_bone_lengths(estimated.frames["joints_3d_camera"]),
            "estimates_median": skeleton.median_bone_lengths(estimated.frames["joints_3d_camera"].astype(np.float64)),
            "imitated": skeleton.bone_lengths(np.asarray(imitated.attrs["humanoid"]["rest"])),
            "hidden": skeleton.mean_bone_lengths(truth),
        }
        row = {"round": r, "bodies": {k: np.round(v, 4).tolist() for k, v in bodies.items()},
               "recorded_body": (estimated.attrs.get("body") or {}).get("from", "none (before attrs.body)"),
               "floor": {k: floor(truth, v) for k, v in bodies.items() if k != "hidden"},
               "estimated_camera": scores(estimated.frames["joints_3d_camera"].astype(np.float64), estimated, hidden),
               "estimated_world": scores(camera_frame_joints(estimated), estimated, hidden),
               "imitated": scores(camera_frame_joints(imitated), imitated, hidden)}
        results.append(row)
        print(f"round {r}: floor P1 / P2 default body {row['floor']['default']['p1']} / {row['floor']['default']['p2']},"
              f" estimates' body {row['floor']['estimates']['p1']} / {row['floor']['estimates']['p2']},"
              f" simulated body {row['floor']['imitated']['p1']} / {row['floor']['imitated']['p2']} mm;"
              f" estimates (camera) {row['estimated_camera']['p1']} / {row['estimated_camera']['p2']},"
              f" (world) {row['estimated_world']['p1']} / {row['estimated_world']['p2']},"
              f" imitated {row['imitated']['p1']} / {row['imitated']['p2']} mm", flush=True)
    print(json.dumps({"artifacts": str(art), "results": results}))


if __name__ == "__main__":
    main()
