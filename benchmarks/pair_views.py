"""How a round's pairs are seen (``project`` settings: learned-camera share, camera GAN steps,
views per sequence), measured by re-projecting a finished demo run's motion and retraining.

    python benchmarks/pair_views.py ARTIFACTS OUT_DIR --round 1 --variants '{"learned_fraction": 0}' '{"gan_steps": 200}'
        [--train '{"seed": 1}']   (train settings for every variant: e.g. the estimator's seed)
        [--motion data/train_3d_hidden.zarr]   (the motion to project, under ARTIFACTS; default
                                                 round_K/imitated.zarr)

``--motion data/train_3d_hidden.zarr`` projects the unlabeled clips' hidden 3D instead of the
round's imitated estimates: a diagnosis only (what the round would reach were its estimates
perfect), never a way to train a model anything uses.

Each variant is a JSON object of ``project`` settings merged over the default profile. For
round 1, ``project_r1`` is redone on the run's ``round_1/imitated.zarr`` with those settings and
round 1 is retrained as ``train_r1`` trains (round 0's pairs as they were, warm-started from the
run's P0, the real 2D's self-supervised terms); for round 0, ``project_r0`` is redone on
``round_0/imitated.zarr`` and P0 is retrained from scratch as ``train_r0`` trains (round 0's
views per sequence are ``round0_cameras_per_sequence``, e.g. ``'{"round0_cameras_per_sequence": 8}'``).
Two variants
run at a time (spawned processes of one torch thread each). Each model is scored as
``benchmarks/input_noise.py`` scores (validation: the unlabeled clips' hidden 3D, which a choice is
made on; and the test split), and the cameras of its learned and heuristic views are summarised
(mean and spread of height, downward look, distance). Each model trains on one torch thread
(``--train '{"num_threads": 2}'`` for the profile's two), so ``{}`` is the run's own round up to
that thread count's arithmetic. The last printed line is one JSON object.
"""

from __future__ import annotations

import argparse
import hashlib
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


def run(job) -> dict:
    artifacts, out, round_, settings, train, motion = job
    import torch
    from input_noise import retrain_and_score

    from posetriplet.config import load_config
    from posetriplet.projector.project import project_files

    torch.set_num_threads(1)
    # One torch thread per process, two processes at a time: the profile's two threads each would
    # spin-wait against each other on two cores (measured 38 min a model against 6-12).
    config = load_config("default", {"project": settings, "train": {"num_threads": 1, **train}})
    tag = hashlib.sha1(json.dumps([settings, train] + ([motion] if motion else []), sort_keys=True).encode()).hexdigest()[:8]
    pairs = out / f"pairs_r{round_}_{tag}.zarr"
    project_files(artifacts / (motion or f"round_{round_}/imitated.zarr"), artifacts / "data" / "train_2d.zarr", pairs,
                  config, round=round_, info_out=out / f"pairs_r{round_}_{tag}.json", progress=False)
    stores = [artifacts / "round_0" / "pairs.zarr", pairs] if round_ else [pairs]
    return retrain_and_score(stores, out / f"r{round_}_{tag}.pt", config, artifacts, round_,
                             {"round": round_, "project": settings, "train": train, **({"motion": motion} if motion else {}), "views": view_spread(pairs)})


def view_spread(path) -> dict:
    """Mean and spread of the cameras of the learned and of the heuristic views of a pair store:
    height (m), how far the optical axis looks down (degrees), horizontal distance to the
    sequence's mean root (m)."""
    import numpy as np

    from posetriplet.store import read_store

    pairs = read_store(path, fields=["joints_3d"])
    rotation, translation = pairs.sequences["camera_rotation"], pairs.sequences["camera_translation"]
    centre = -np.einsum("nji,nj->ni", rotation, translation)
    down = np.degrees(np.arcsin(np.clip(-rotation[:, 2, 2], -1, 1)))
    starts = np.concatenate([[0], np.cumsum(pairs.lengths)[:-1]])
    root = np.add.reduceat(pairs.frames["joints_3d"][:, 0], starts, axis=0) / np.asarray(pairs.lengths)[:, None]
    distance = np.linalg.norm((centre - root)[:, :2], axis=1)
    learned = np.array(["/gan" in n for n in pairs.names])
    out = {}
    for kind, mask in (("learned", learned), ("heuristic", ~learned)):
        if mask.any():
            out[kind] = {name: [round(float(v[mask].mean()), 3), round(float(v[mask].std()), 3)]
                         for name, v in (("height_m", centre[:, 2]), ("looks_down_deg", down),
                                         ("distance_m", distance))}
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("artifacts", type=Path)
    parser.add_argument("out", type=Path)
    parser.add_argument("--round", type=int, choices=(0, 1), default=1)
    parser.add_argument("--variants", nargs="+", default=["{}"], help="JSON objects of project settings")
    parser.add_argument("--train", default="{}",
                        help="JSON of train settings for every variant, e.g. '{\"seed\": 1}' (the spread of a retraining)")
    parser.add_argument("--motion", help="motion store to project, relative to ARTIFACTS (default round_K/imitated.zarr)")
    args = parser.parse_args()
    try:
        variants = [json.loads(v) for v in args.variants]
    except json.JSONDecodeError as e:
        sys.exit(f"--variants: not JSON ({e})")
    train = train_settings(args.train)
    if not all(isinstance(v, dict) for v in variants):
        sys.exit("--variants: each must be a JSON object of project settings, e.g. '{\"learned_fraction\": 0}'")
    artifacts, out = args.artifacts.resolve(), args.out.resolve()
    needed = [args.motion or f"round_{args.round}/imitated.zarr", "data/train_2d.zarr", "data/train_3d_hidden.zarr", "data/test.zarr"]
    if args.round:
        needed += ["round_0/pairs.zarr", "round_0/estimator.pt"]
    for path in needed:
        if not (artifacts / path).exists():
            sys.exit(f"{artifacts / path}: missing; run `make demo` first (rounds 0 and 1)")
    out.mkdir(parents=True, exist_ok=True)
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as pool:
        results = list(pool.map(run, [(artifacts, out, args.round, v, train, args.motion) for v in variants]))
    print(json.dumps({"artifacts": str(artifacts), "results": results}))


if __name__ == "__main__":
    main()
