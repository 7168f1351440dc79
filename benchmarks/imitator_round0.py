"""Round-0 trajectory following: random root paths, no reference pose.

Trains a policy in round-0 mode (each episode a new seeded random root path in the ground
plane; the reward asks the root to follow it upright) for ``--minutes`` of wall-clock time on
this machine, with the profile's PPO settings (including behaviour cloning of the no-learning
controller when ``ppo.pretrain.frames`` is set), then rolls out ``--paths`` new paths with the
deterministic policy, each until it ends or the humanoid falls. For contrast the same paths are
followed by the no-learning controller (which pushes the root along the path with its
wrench) and by doing nothing (zero action: PD holding the
standing pose).

Reported: mean horizontal distance of the root to its target path (m), falls per simulated
minute, mean residual root force (N and body weights), share of paths without a fall.

    python benchmarks/imitator_round0.py [--minutes 10] [--paths 32] [--profile default]

Prints one JSON object as the last line.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "disable")

import torch  # noqa: E402

from posetriplet.config import load_config, to_dict  # noqa: E402
from posetriplet.imitator.batched_env import BatchedImitationEnv  # noqa: E402
from posetriplet.imitator.imitate import baseline_controller, make_humanoid  # noqa: E402
from posetriplet.imitator.ppo import train_ppo  # noqa: E402
from posetriplet.imitator.rollout import policy_of, rollout_round0  # noqa: E402


def measure(rollout) -> dict:
    s = rollout.summary
    return {"path_distance_m": s["path_distance"], "falls_per_minute": s["falls_per_minute"],
            "falls": s["falls"], "paths": s["paths"], "no_fall_share": 1.0 - s["falls"] / s["paths"],
            "simulated_seconds": s["simulated_frames"] / 30.0, "residual_force": s["residual_force"],
            "residual_force_body_weights": s["residual_force_body_weights"]}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--profile", default="default")
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--paths", type=int, default=32)
    parser.add_argument("--out", default="artifacts/benchmarks/imitator_round0")
    args = parser.parse_args()
    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    load_before = os.getloadavg()
    config = load_config(args.profile, {"ppo": {"budget": {"max_minutes": args.minutes, "total_frames": 10 ** 9}}})
    humanoid = make_humanoid(config)
    sim = config.imitator
    eval_seed = 1000  # paths never seen in training (training envs are seeded from config.seed)

    def follow(policy=None, make_policy=None):
        return rollout_round0(policy, sim, humanoid=humanoid, num_sequences=args.paths, seed=eval_seed,
                              min_frames=config.imitate.round0_min_frames,
                              fall_trim=config.imitate.round0_fall_trim, progress=False,
                              make_policy=make_policy)

    zero = follow(lambda td: torch.zeros(td.shape[0], humanoid.num_hinges + 6))
    baseline = follow(make_policy=baseline_controller)

    def make_env(n, seed):
        return BatchedImitationEnv(None, sim, n, seed=seed, humanoid=humanoid, mode="train")

    training = train_ppo(make_env, config.ppo, seed=config.seed, checkpoint_path=out_dir / "policy.pt",
                         run_config=to_dict(config), controller=baseline_controller,
                         log=lambda r: print(f"batch {r['batch']:4d} frames {r['frames']:8d} reward "
                                             f"{r['reward']:.3f} ep_len {r['episode_length']:.0f} "
                                             f"fps {r['fps']:.0f}", flush=True))
    learned = follow(policy_of(training.model.eval()))
    result = {
        "machine": {"cpus": os.cpu_count(), "load_before": load_before, "load_after": os.getloadavg()},
        "budget_minutes": args.minutes, "paths": args.paths, "path_seconds": sim.trajectory.seconds,
        "training": {"ppo_frames": training.frames, "seconds": training.timing["total"],
                     "ppo_frames_per_second": training.timing["frames_per_second"],
                     "pretrain": training.pretrain,
                     "reward_first_last": [training.history[0]["reward"], training.history[-1]["reward"]]},
        "learned": measure(learned), "baseline": measure(baseline), "zero_action": measure(zero),
    }
    print(f"learned: distance {result['learned']['path_distance_m']:.3f} m, "
          f"{result['learned']['falls_per_minute']:.2f} falls/min, "
          f"force {result['learned']['residual_force_body_weights']:.2f} bw; zero action: "
          f"{result['zero_action']['path_distance_m']:.3f} m, {result['zero_action']['falls_per_minute']:.2f} falls/min")
    (out_dir / "result.json").write_text(json.dumps(result, indent=2))
    print(json.dumps(result))


if __name__ == "__main__":
    main()
