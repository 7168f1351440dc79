"""What the ``paper`` profile's budgets cost on this machine: measured rates and projected wall time.

    python benchmarks/paper_budget.py [--ppo-batches 2] [--estimator-steps 4]
                                      [--override JSON] [--rounds 4]

Measures, at the ``paper`` profile's sizes, on the demo clips:

- the imitator: frames/s of full PPO iterations (collection + GAE + the 10 epochs of updates of
  the (1024, 512) networks, 256 envs x 196 steps = 50,176 frames a batch, 450 Hz physics),
  median over the batches after the first; ``--override`` (a JSON mapping merged into the
  profile) picks another collector backend, e.g. ``'{"ppo": {"collector": {"backend":
  "process"}}}'``;
- the estimator: training windows/s at width 1024, receptive field 243, batch 1024 (plus the
  real 2D's 256 windows and the self-supervised terms, as the ``train`` stage trains: forward,
  backward, Adam, fresh projected windows), median over the steps after the first.

and projects the wall time of one round's imitation (``ppo.budget.total_frames``) and
training (``train.steps * train.batch_size`` windows), and of ``--rounds`` rounds, at those
rates. The projection leaves out estimation, projection, hallucination and re-imitation
(minutes at these rates) and assumes nothing else runs. The last line is one JSON object.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "disable")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402
import torch  # noqa: E402

from posetriplet.config import load_config  # noqa: E402
from posetriplet.formats.demo import load_demo_mocap  # noqa: E402


def ppo_rate(config, batches: int) -> dict:
    from imitator_throughput import demo_references
    from posetriplet.imitator.batched_env import BatchedImitationEnv
    from posetriplet.imitator.ppo import BudgetConfig, PretrainConfig, train_ppo

    sim = config.imitator
    humanoid, refs = demo_references(sim)
    c = config.ppo.collector
    frames_per_batch = c.num_envs * c.steps_per_env

    def make_env(n, seed):
        return BatchedImitationEnv(refs, sim, n, seed=seed, humanoid=humanoid, mode="train")

    ppo = dataclasses.replace(config.ppo, budget=BudgetConfig(total_frames=batches * frames_per_batch),
                              pretrain=PretrainConfig(frames=0))
    result = train_ppo(make_env, ppo, seed=0, progress=False)
    steady = result.history[1:] or result.history
    return {"frames_per_batch": frames_per_batch, "batches": len(result.history),
            "frames_per_second": float(np.median([h["fps"] for h in steady])),
            "seconds_per_batch": {k: float(np.median([h["seconds"][k] for h in steady]))
                                  for k in steady[0]["seconds"]}}


def estimator_rate(config, steps: int) -> dict:
    """One ``train`` run of ``steps`` steps as the ``train`` stage trains: the pair windows, the
    real 2D's windows beside them (``train.unlabeled_batch_size``) and the self-supervised terms;
    the median step time after the first."""
    from posetriplet.estimator.data import UnlabeledWindowSampler
    from posetriplet.estimator.train import build_model, train
    from posetriplet.formats.demo import demo_views
    from posetriplet.projector.heuristic import ProjectedWindowSampler

    est, tc = config.estimator, config.train
    unlabeled, _, _ = demo_views(config.prepare)
    sampler = ProjectedWindowSampler.from_motion(load_demo_mocap(), est.receptive_field, camera=config.camera,
                                                 seed=[0, 1])
    real = UnlabeledWindowSampler.from_motion(unlabeled, est.receptive_field, seed=[0, 4])
    model = build_model(est, sampler, 0, stats_windows=1024)
    result = train(model, sampler, dataclasses.replace(tc, steps=steps, eval_every=0), progress=False,
                   log_every=1, unlabeled=real)
    ends = [h["seconds"] for h in result.history]
    step_seconds = float(np.median(np.diff(ends))) if len(ends) > 1 else ends[0]
    return {"channels": est.channels, "receptive_field": est.receptive_field, "batch_size": tc.batch_size,
            "unlabeled_batch_size": tc.unlabeled_batch_size, "device": str(next(model.parameters()).device),
            "threads": torch.get_num_threads(), "seconds_per_step": step_seconds,
            "windows_per_second": tc.batch_size / step_seconds}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--ppo-batches", type=int, default=2)
    p.add_argument("--estimator-steps", type=int, default=4)
    p.add_argument("--override", default="{}", help="JSON merged into the paper profile")
    p.add_argument("--rounds", type=int, default=4)
    args = p.parse_args()
    config = load_config("paper", json.loads(args.override))
    load_before = os.getloadavg()
    estimator = estimator_rate(config, args.estimator_steps)
    ppo = ppo_rate(config, args.ppo_batches)
    imitation_h = config.ppo.budget.total_frames / ppo["frames_per_second"] / 3600
    training_h = config.train.steps * config.train.batch_size / estimator["windows_per_second"] / 3600
    out = {
        "benchmark": "paper_budget",
        "override": json.loads(args.override),
        "ppo": ppo, "estimator": estimator,
        "budget": {"ppo_frames_per_round": config.ppo.budget.total_frames,
                   "estimator_windows_per_round": config.train.steps * config.train.batch_size,
                   "rounds": args.rounds},
        "projected_hours": {"imitation_per_round": imitation_h, "estimator_training_per_round": training_h,
                            "all_rounds": args.rounds * (imitation_h + training_h)},
        "machine": {"cpus": os.cpu_count(), "load_before": load_before, "load_after": os.getloadavg(),
                    "cuda": torch.cuda.is_available()},
    }
    print(f"PPO {ppo['frames_per_second']:.0f} frames/s, estimator {estimator['windows_per_second']:.0f} windows/s: "
          f"a round {imitation_h:.1f} h imitation + {training_h:.1f} h training")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
