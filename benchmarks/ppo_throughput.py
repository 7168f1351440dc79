"""PPO samples/s on the imitation task, including the updates, and where the time goes.

In one run, on the demo mocap's clips (``data/deepmimic_h36m17.npz``) and the profile's PPO
settings (batch = ``num_envs * steps_per_env`` frames, ``epochs`` passes of ``minibatch_size``):

- ``ppo``: frames/s of full PPO iterations (collection + GAE + updates), and the share of each
  iteration spent in simulation (environment step incl. observation, reward and collector
  bookkeeping), policy (actor forward during collection), advantage (GAE) and update (the
  PPO epochs);
- ``collect_only``: frames/s of the same ``Collector`` and policy without any learning;
- ``update_share``: how much learning costs on top of collecting.

Medians over the batches after the first (warm-up). The machine is shared: compare the
numbers of one run, not across runs.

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
from torchrl.collectors import Collector  # noqa: E402

from posetriplet.config import load_config  # noqa: E402
from posetriplet.formats.demo import load_demo_mocap  # noqa: E402
from posetriplet.humanoid.retarget import references_from_motion_set  # noqa: E402
from posetriplet.imitator.batched_env import BatchedImitationEnv  # noqa: E402
from posetriplet.imitator.imitate import make_humanoid  # noqa: E402
from posetriplet.imitator.ppo import BudgetConfig, PretrainConfig, build_actor_critic, train_ppo  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default="data/deepmimic_h36m17.npz")
    parser.add_argument("--profile", default="default")
    parser.add_argument("--batches", type=int, default=8)
    args = parser.parse_args()
    config = load_config(args.profile)
    humanoid = make_humanoid(config)
    sim = config.imitator
    refs = references_from_motion_set(load_demo_mocap(args.data, fps=sim.env.control_fps), humanoid,
                                      sim.env.control_fps)
    c = config.ppo.collector
    frames_per_batch = c.num_envs * c.steps_per_env

    def make_env(n, seed):
        return BatchedImitationEnv(refs, sim, n, seed=seed, humanoid=humanoid, mode="train")

    load_before = os.getloadavg()
    ppo_config = dataclasses.replace(config.ppo, budget=BudgetConfig(total_frames=args.batches * frames_per_batch),
                                     pretrain=PretrainConfig(frames=0))
    result = train_ppo(make_env, ppo_config, seed=0, progress=False)
    steady = result.history[1:] or result.history
    fps = [h["fps"] for h in steady]
    shares = {k: float(np.median([h["seconds"][k] / sum(h["seconds"].values()) for h in steady]))
              for k in ("simulation", "policy", "advantage", "update")}
    per_batch = {k: float(np.median([h["seconds"][k] for h in steady])) for k in shares}

    # The same collection with no learning at all.
    torch.set_num_threads(config.ppo.torch_threads or torch.get_num_threads())
    env = make_env(c.num_envs, 1)
    model = build_actor_critic(env.observation_size, env.action_size, config.ppo.network)
    collector = Collector(env, model.actor, frames_per_batch=frames_per_batch,
                          total_frames=args.batches * frames_per_batch, auto_register_policy_transforms=False)
    times, last = [], time.perf_counter()
    for _ in collector:
        now = time.perf_counter()
        times.append(now - last)
        last = now
    collector.shutdown()
    collect_fps = float(np.median([frames_per_batch / t for t in times[1:] or times]))

    out = {
        "profile": args.profile, "num_envs": c.num_envs, "frames_per_batch": frames_per_batch,
        "epochs": config.ppo.optim.epochs, "minibatch_size": config.ppo.optim.minibatch_size,
        "hidden": list(config.ppo.network.hidden), "observation_size": env.observation_size,
        "action_size": env.action_size, "batches": args.batches,
        "ppo_frames_per_second": float(np.median(fps)),
        "collect_only_frames_per_second": collect_fps,
        "ppo_vs_collect_only": float(np.median(fps)) / collect_fps,
        "time_share": shares, "seconds_per_batch": per_batch,
        "machine": {"cpus": os.cpu_count(), "load_before": load_before, "load_after": os.getloadavg()},
    }
    print(f"PPO {out['ppo_frames_per_second']:.0f} frames/s incl. updates; collection alone "
          f"{collect_fps:.0f} frames/s; time: " + ", ".join(f"{k} {100 * v:.0f}%" for k, v in shares.items()))
    print(json.dumps(out))


if __name__ == "__main__":
    main()
