"""PPO samples/s on the imitation task, updates included, against the raw MuJoCo limit of the same model.

In one run, on the demo mocap's clips (``data/deepmimic_h36m17.npz``, the humanoid fitted to them)
and the profile's PPO settings (batch = ``num_envs * steps_per_env`` frames, ``epochs`` passes of
``minibatch_size``):

- ``limit``: raw ``mujoco.rollout`` physics steps/s of the same humanoid on the profile's
  ``imitator.env.num_threads`` threads and ``num_envs`` simulations, divided by the substeps per
  control step: the most control steps/s this machine allows (``benchmarks/imitator_throughput.py``);
  measured before, between and after the PPO runs (median), as the machine is shared;
- ``ppo``: frames/s of full PPO iterations (collection + GAE + updates, ``train_ppo``), and where
  each iteration's time goes: simulation, split into physics (``mujoco.batch`` stepping), task
  (controls, observations, rewards, terminations, the output tensordict) and TorchRL (the
  collector and the episode return and length transforms), then policy (the actor's forward,
  observation normalisation included, during collection), advantage (GAE) and update (the PPO
  epochs and the observation statistics);
- ``ratio = ppo / limit`` (the goal: at least 0.5);
- ``collect_only``: frames/s of the same collector and policy without any learning.

Medians over the batches after the first (warm-up). Compare the numbers of one run, not across runs.

    python benchmarks/ppo_throughput.py [--profile default] [--batches 8]

Prints one JSON object as the last line.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time

os.environ.setdefault("MUJOCO_GL", "disable")

import numpy as np  # noqa: E402
import torch  # noqa: E402
from imitator_throughput import demo_references, physics_limit  # noqa: E402
from torchrl._utils import timeit  # noqa: E402
from torchrl.collectors import Collector  # noqa: E402

from posetriplet.config import load_config  # noqa: E402
from posetriplet.imitator.batched_env import BatchedImitationEnv  # noqa: E402
from posetriplet.imitator.ppo import (BudgetConfig, PretrainConfig, build_actor_critic, train_ppo,  # noqa: E402
                                      training_env)


def env_seconds() -> dict:
    totals = timeit.todict(percall=False)
    return {k: totals.get(f"env/{k}", 0.0) for k in ("step", "physics")}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default="data/deepmimic_h36m17.npz")
    parser.add_argument("--profile", default="default")
    parser.add_argument("--batches", type=int, default=8)
    parser.add_argument("--limit-seconds", type=float, default=3.0)
    parser.add_argument("--override", default="{}", help="JSON merged into the profile")
    args = parser.parse_args()
    config = load_config(args.profile, json.loads(args.override))
    sim = config.imitator
    humanoid, refs = demo_references(sim, args.data)
    c = config.ppo.collector
    frames_per_batch = c.num_envs * c.steps_per_env
    torch.set_num_threads(config.ppo.torch_threads or torch.get_num_threads())

    def make_env(n, seed):
        return BatchedImitationEnv(refs, sim, n, seed=seed, humanoid=humanoid, mode="train")

    def limit():
        return physics_limit(humanoid, refs, sim, c.num_envs, sim.env.num_threads, args.limit_seconds)

    load_before = os.getloadavg()
    limits = [limit()]
    ppo_config = dataclasses.replace(config.ppo, budget=BudgetConfig(total_frames=args.batches * frames_per_batch),
                                     pretrain=PretrainConfig(frames=0))
    env_before = env_seconds()
    result = train_ppo(make_env, ppo_config, seed=0, progress=False)
    env_spent = {k: v - env_before[k] for k, v in env_seconds().items()}
    limits.append(limit())
    steady = result.history[1:] or result.history
    fps = float(np.median([h["fps"] for h in steady]))
    parts = ("simulation", "policy", "advantage", "update")
    total = {k: sum(h["seconds"][k] for h in result.history) for k in parts}
    wall = sum(total.values())
    # The simulation share split by the environment's own timers (whole run, warm-up included).
    split = {"physics": env_spent["physics"], "task": env_spent["step"] - env_spent["physics"],
             "torchrl": total["simulation"] - env_spent["step"]}
    shares = {k: total[k] / wall for k in parts}
    simulation_split = {k: v / wall for k, v in split.items()}

    # The same collection with no learning at all.
    env = training_env(make_env(c.num_envs, 1))
    model = build_actor_critic(env.observation_spec["observation"].shape[-1], env.action_spec.shape[-1],
                               config.ppo.network)
    collector = Collector(env, model.actor, frames_per_batch=frames_per_batch,
                          total_frames=args.batches * frames_per_batch, auto_register_policy_transforms=False)
    times, last = [], time.perf_counter()
    for _ in collector:
        now = time.perf_counter()
        times.append(now - last)
        last = now
    collector.shutdown()
    collect_fps = float(np.median([frames_per_batch / t for t in times[1:] or times]))
    limits.append(limit())
    limit_fps = float(np.median(limits))

    out = {
        "profile": args.profile, "override": json.loads(args.override), "num_envs": c.num_envs, "threads": sim.env.num_threads,
        "frames_per_batch": frames_per_batch, "epochs": config.ppo.optim.epochs,
        "minibatch_size": config.ppo.optim.minibatch_size, "hidden": list(config.ppo.network.hidden),
        "observation_size": env.observation_spec["observation"].shape[-1], "action_size": humanoid.num_hinges + 6,
        "batches": args.batches,
        "limit_control_steps_per_second": limit_fps, "limits": limits,
        "ppo_frames_per_second": fps,
        "ratio": fps / limit_fps,
        "collect_only_frames_per_second": collect_fps,
        "collect_only_ratio": collect_fps / limit_fps,
        "ppo_vs_collect_only": fps / collect_fps,
        "time_share": shares, "simulation_split_share": simulation_split,
        "seconds_per_batch": {k: total[k] / len(result.history) for k in parts},
        "machine": {"cpus": os.cpu_count(), "load_before": load_before, "load_after": os.getloadavg()},
    }
    print(f"limit {limit_fps:.0f} control steps/s; PPO {fps:.0f} frames/s incl. updates (ratio {out['ratio']:.2f}); "
          f"collection alone {collect_fps:.0f} frames/s ({out['collect_only_ratio']:.2f}); time: "
          + ", ".join(f"{k} {100 * v:.0f}%" for k, v in shares.items())
          + " (simulation = " + ", ".join(f"{k} {100 * v:.0f}%" for k, v in simulation_split.items()) + ")")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
