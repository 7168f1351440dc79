"""What the loop's design choices do to the estimator, measured side by side.

    python benchmarks/coevolution.py round0 [--steps N]
    python benchmarks/coevolution.py loop [--rounds R] [--steps N]

Both studies leave the imitator out (its effect is in the pipeline's round table) so that
each figure isolates one choice, and both use the pipeline's own data (``prepare``'s
``demo_views``: unlabeled detector-noisy 2D of the training side, the test side with its
3D) and the profile's estimator and training settings otherwise.

- ``round0``: the round-0 estimator P0, trained on the procedural motion prior
  (``bootstrap``) seen by fresh heuristic cameras per window, in four variants: the upright
  families only and supervised terms only; + the self-supervised terms on the real 2D
  (reprojection, bone lengths); + the bend / floor / tumble families; + the novel-view
  realism term.
- ``loop``: rounds of estimate -> train with the estimates (world frame, through the
  ``estimate`` stage's library call) as the next round's 3D: training on every round's data
  (``all``) or the round's own (``current``), trained fresh or warm-started from the
  previous round (``warm``).

Every variant reports test P1 / P2 / root error and the same figures on the unlabeled
clips' hidden 3D (what the estimates the next round learns from are worth). The last
printed line is one JSON object.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from posetriplet.config import load_config  # noqa: E402


def scored(model, motion) -> dict:
    from posetriplet.estimator.inference import evaluate_motion

    return {k: round(v, 1) for k, v in evaluate_motion(model, motion).items()
            if k in ("mpjpe", "pa_mpjpe", "root_error")}


def data(config):
    from posetriplet.formats.demo import demo_views
    from posetriplet.store import MotionSet

    unlabeled, hidden, test = demo_views(config.prepare)
    frames = {"joints_2d": unlabeled.frames["joints_2d"], "joints_3d_camera": hidden.frames["joints_3d_camera"]}
    train_scored = MotionSet(unlabeled.names, unlabeled.lengths, frames, dict(unlabeled.sequences),
                             unlabeled.sources, unlabeled.fps)
    return unlabeled, train_scored, test


def world_only(motion, prefix=""):
    from posetriplet.store import MotionSet

    return MotionSet([prefix + n for n in motion.names], motion.lengths, {"joints_3d": motion.frames["joints_3d"]},
                     {}, motion.sources, motion.fps)


def fit(config, motion, unlabeled, train_config, init=None):
    from posetriplet.estimator.data import UnlabeledWindowSampler
    from posetriplet.estimator.train import build_model, train
    from posetriplet.projector.heuristic import ProjectedWindowSampler

    rf = config.estimator.receptive_field

    def sampler(seed):
        return ProjectedWindowSampler.from_motion(motion, rf, camera=config.camera, seed=seed)

    model = init if init is not None else build_model(config.estimator, sampler([train_config.seed, 1]),
                                                      train_config.seed)
    real = UnlabeledWindowSampler.from_motion(unlabeled, rf, seed=[train_config.seed, 4])
    started = time.perf_counter()
    train(model, sampler([train_config.seed, 2]), train_config, progress=False, unlabeled=real)
    return model, time.perf_counter() - started


def bootstrap(config, families: bool):
    from posetriplet.humanoid.model import Humanoid
    from posetriplet.imitator.bootstrap import bootstrap_motion

    boot = config.bootstrap if families else dataclasses.replace(
        config.bootstrap, bend_probability=0.0, floor_probability=0.0, tumble_probability=0.0)
    humanoid = Humanoid(None, config.imitator.humanoid)
    return world_only(bootstrap_motion(humanoid, boot, config.imitator.trajectory, config.imitator.env.control_fps))


def study_round0(config, steps: int) -> dict:
    unlabeled, train_scored, test = data(config)
    tc = dataclasses.replace(config.train, steps=steps)
    variants = {
        "upright_supervised": (False, dataclasses.replace(tc, unlabeled_batch_size=0)),
        "upright_self_supervised": (False, dataclasses.replace(tc, novel_view_weight=0.0)),
        "families_self_supervised": (True, dataclasses.replace(tc, novel_view_weight=0.0)),
        "families_self_supervised_novel_view": (True, dataclasses.replace(tc, novel_view_weight=0.1)),
    }
    if tc.unlabeled_batch_size == 0:
        raise SystemExit("error: the profile's train.unlabeled_batch_size is 0; the study needs it > 0")
    out = {}
    for name, (families, train_config) in variants.items():
        model, seconds = fit(config, bootstrap(config, families), unlabeled, train_config)
        out[name] = {"test": scored(model, test), "unlabeled_clips": scored(model, train_scored),
                     "seconds": round(seconds)}
        print(json.dumps({name: out[name]}), flush=True)
    return out


def study_loop(config, rounds: int, steps: int) -> dict:
    from posetriplet.estimator.jobs import estimate_motion, humanoid_body
    from posetriplet.store import MotionSet

    unlabeled, train_scored, test = data(config)
    tc = dataclasses.replace(config.train, steps=steps)
    lengths, ankle = humanoid_body(config)
    world_config = dataclasses.replace(config.estimator.world, ankle_height=ankle)
    boot = bootstrap(config, True)
    out = {}
    for name, (mode, warm) in {"all_fresh": ("all", False), "current_fresh": ("current", False),
                               "all_warm": ("all", True)}.items():
        sources, model, rows = [boot], None, []
        for k in range(rounds):
            motion = MotionSet.concatenate(sources) if mode == "all" else sources[-1]
            model, seconds = fit(config, motion, unlabeled, tc, init=model if warm else None)
            rows.append({"round": k, "test": scored(model, test), "unlabeled_clips": scored(model, train_scored),
                         "seconds": round(seconds)})
            print(json.dumps({name: rows[-1]}), flush=True)
            estimates = estimate_motion(model, unlabeled, world_config, lengths, progress=False)
            sources.append(world_only(estimates, prefix=f"r{k}:"))
        out[name] = rows
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("study", choices=("round0", "loop"))
    p.add_argument("--profile", default="default")
    p.add_argument("--steps", type=int, help="estimator steps per training (default: the profile's)")
    p.add_argument("--rounds", type=int, default=3, help="loop study: rounds")
    args = p.parse_args()
    config = load_config(args.profile)
    steps = args.steps or config.train.steps
    load_before = os.getloadavg()
    started = time.perf_counter()
    result = study_round0(config, steps) if args.study == "round0" else study_loop(config, args.rounds, steps)
    print(json.dumps({"benchmark": "coevolution", "study": args.study, "profile": args.profile, "steps": steps,
                      "results": result, "wall_seconds": round(time.perf_counter() - started),
                      "load_average_before": load_before, "load_average_after": os.getloadavg()}))


if __name__ == "__main__":
    main()
