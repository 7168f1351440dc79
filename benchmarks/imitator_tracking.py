"""Tracking of real motion: the learned policy against the no-learning baseline, clean and noisy.

On every clip of the demo mocap (retargeted to the humanoid, 30 Hz):

1. the no-learning controller of the task (PD tracking + PD root wrench,
   :class:`posetriplet.imitator.baseline.BaselinePolicy`) plays each clip once with fail-safe resets;
2. a policy is trained with PPO for ``--minutes`` of wall-clock time on this machine (behaviour
   cloning of that controller first, when the profile's ``ppo.pretrain.frames`` is set; the
   cloning counts against the time budget), then plays each clip once, deterministically;
3. a noisy copy of the clips (isotropic Gaussian, ``--noise`` metres per axis, per joint and frame,
   seeded) is imitated the way the loop imitates estimated motion: the policy is warm-started
   from step 2 and fine-tuned on the noisy clips for ``--noisy-minutes``, then plays them; the
   baseline plays them too. The physical plausibility of the noisy input (before) and of the
   simulated motion (after) is measured with :mod:`posetriplet.metrics`.

Reported per controller: the share of clips with zero terminations, tracking MPJPE (simulated vs
reference world joints, mm; fail-safe frames are counted as terminations, not averaged), mean
residual root force (N and body weights); on the noisy clips foot skating (m/s), ground
penetration (mm), floating share and jitter (m/s^3) before vs after. Frame-weighted means.

    python benchmarks/imitator_tracking.py [--minutes 20] [--noisy-minutes 5] [--profile default] [--out DIR]

Prints one JSON object as the last line.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "disable")

import numpy as np  # noqa: E402

from posetriplet.config import load_config, to_dict  # noqa: E402
from posetriplet.formats.demo import load_demo_mocap  # noqa: E402
from posetriplet.humanoid.retarget import references_from_motion_set  # noqa: E402
from posetriplet.imitator.batched_env import BatchedImitationEnv  # noqa: E402
from posetriplet.imitator.imitate import baseline_controller, make_humanoid  # noqa: E402
from posetriplet.imitator.ppo import train_ppo  # noqa: E402
from posetriplet.imitator.rollout import physics_metrics, policy_of, rollout_references  # noqa: E402
from posetriplet.store import MotionSet  # noqa: E402

KEYS = ("zero_termination_share", "terminations", "diverged", "tracking_mpjpe", "residual_force",
        "residual_force_body_weights", "foot_skating", "ground_penetration", "floating", "jitter")


def summary(rollout) -> dict:
    s = rollout.summary
    out = {k: s[k] for k in KEYS}
    out["tracking_mpjpe_mm"] = 1000 * out.pop("tracking_mpjpe")
    out["ground_penetration_mm"] = 1000 * out.pop("ground_penetration")
    return out


def input_physics(motion: MotionSet) -> dict:
    """Frame-weighted physics metrics of a store's ``joints_3d`` (the imitator's input)."""
    fps = motion.sequence_fps()
    per = [physics_metrics(j, float(f)) for j, f in zip(motion.split("joints_3d"), fps)]
    w = motion.lengths.astype(float)
    out = {k: float(np.average([p[k] for p in per], weights=w)) for k in per[0]}
    out["ground_penetration_mm"] = 1000 * out.pop("ground_penetration")
    return out


def noisy_copy(motion: MotionSet, sigma: float, seed: int) -> MotionSet:
    rng = np.random.default_rng(seed)
    joints = motion.frames["joints_3d"].astype(np.float64)
    noisy = joints + rng.normal(0.0, sigma, joints.shape)
    return MotionSet(motion.names, motion.lengths, {"joints_3d": noisy.astype(np.float32)},
                     {"fps": motion.sequence_fps()}, fps=motion.fps)


def per_clip(rollout) -> dict:
    return {r["name"]: {"terminations": r["terminations"], "mpjpe_mm": round(1000 * r["tracking_mpjpe"], 1),
                        "force_bw": round(r["residual_force_body_weights"], 3)} for r in rollout.per_sequence}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default="data/deepmimic_h36m17.npz")
    parser.add_argument("--profile", default="default")
    parser.add_argument("--minutes", type=float, default=20.0, help="wall-clock training budget")
    parser.add_argument("--noisy-minutes", type=float, default=5.0, help="fine-tuning budget on the noisy clips")
    parser.add_argument("--noise", type=float, default=0.02, help="jitter std per axis (m)")
    parser.add_argument("--out", default="artifacts/benchmarks/imitator_tracking")
    args = parser.parse_args()
    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    load_before = os.getloadavg()
    config = load_config(args.profile, {"ppo": {"budget": {"max_minutes": args.minutes,
                                                           "total_frames": 10 ** 9}}})
    humanoid = make_humanoid(config)
    sim = config.imitator
    demo = load_demo_mocap(args.data, fps=sim.env.control_fps)
    references = references_from_motion_set(demo, humanoid, sim.env.control_fps, source=args.data)
    noisy = noisy_copy(demo, args.noise, seed=0)
    noisy_refs = references_from_motion_set(noisy, humanoid, sim.env.control_fps, source="noisy demo")
    envs = config.imitate.rollout_envs

    def play(refs, policy=None, make_policy=None):
        return rollout_references(policy, refs, sim, humanoid=humanoid, num_envs=envs, progress=False,
                                  make_policy=make_policy)

    t = time.perf_counter()
    base_clean = play(references, make_policy=baseline_controller)
    base_noisy = play(noisy_refs, make_policy=baseline_controller)
    baseline_seconds = time.perf_counter() - t

    def env_on(refs):
        return lambda n, seed: BatchedImitationEnv(refs, sim, n, seed=seed, humanoid=humanoid, mode="train")

    def log(r):
        print(f"batch {r['batch']:4d} frames {r['frames']:8d} reward {r['reward']:.3f} "
              f"ep_len {r['episode_length']:.0f} fps {r['fps']:.0f}", flush=True)

    training = train_ppo(env_on(references), config.ppo, seed=config.seed, checkpoint_path=out_dir / "policy.pt",
                         run_config=to_dict(config), controller=baseline_controller, log=log)
    learned_clean = play(references, policy_of(training.model.eval()))
    clean_policy_on_noisy = play(noisy_refs, policy_of(training.model))
    noisy_config = dataclasses.replace(config.ppo, budget=dataclasses.replace(
        config.ppo.budget, max_minutes=args.noisy_minutes))
    finetune = train_ppo(env_on(noisy_refs), noisy_config, seed=config.seed + 1, init=out_dir / "policy.pt",
                         checkpoint_path=out_dir / "policy_noisy.pt", run_config=to_dict(config), log=log)
    learned_noisy = play(noisy_refs, policy_of(finetune.model.eval()))

    result = {
        "machine": {"cpus": os.cpu_count(), "load_before": load_before, "load_after": os.getloadavg()},
        "clips": len(references), "frames": int(sum(len(r) for r in references)),
        "budget_minutes": args.minutes, "noise_m": args.noise,
        "training": {
            "ppo_frames": training.frames, "stopped_by": training.stopped_by,
            "seconds": training.timing["total"], "ppo_frames_per_second": training.timing["frames_per_second"],
            "time_split": {k: training.timing[k] for k in ("simulation", "policy", "advantage", "update")},
            "pretrain": training.pretrain, "batches": len(training.history),
            "reward_first_last": [training.history[0]["reward"], training.history[-1]["reward"]],
        },
        "noisy_finetune": {"ppo_frames": finetune.frames, "seconds": finetune.timing["total"],
                           "reward_first_last": [finetune.history[len(training.history)]["reward"],
                                                 finetune.history[-1]["reward"]]},
        "baseline": {"clean": summary(base_clean), "noisy": summary(base_noisy), "seconds": baseline_seconds},
        "learned": {"clean": summary(learned_clean), "noisy": summary(learned_noisy),
                    "noisy_without_finetune": summary(clean_policy_on_noisy)},
        "noisy_input": input_physics(noisy), "clean_input": input_physics(demo),
        "per_clip": {"baseline": per_clip(base_clean), "learned": per_clip(learned_clean)},
    }
    b, lc = result["baseline"]["clean"], result["learned"]["clean"]
    result["beats_baseline"] = {
        "zero_termination_share": lc["zero_termination_share"] >= b["zero_termination_share"],
        "tracking_mpjpe": lc["tracking_mpjpe_mm"] < b["tracking_mpjpe_mm"],
        "residual_force": lc["residual_force"] < b["residual_force"],
    }
    before, after = result["noisy_input"], result["learned"]["noisy"]
    result["noisy_drops"] = {k: after[k] < before[k] for k in ("foot_skating", "ground_penetration_mm", "jitter")}
    for name, s in (("baseline", b), ("learned", lc)):
        print(f"{name:9s} zero-term {s['zero_termination_share']:.2f}  MPJPE {s['tracking_mpjpe_mm']:.1f} mm  "
              f"force {s['residual_force']:.0f} N ({s['residual_force_body_weights']:.2f} bw)")
    print("noisy before", {k: round(v, 4) for k, v in before.items()})
    print("noisy after ", {k: round(after[k], 4) for k in before})
    (out_dir / "result.json").write_text(json.dumps(result, indent=2))
    print(json.dumps(result))


if __name__ == "__main__":
    main()
