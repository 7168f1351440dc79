"""Tracking error of the no-learning baseline controller on the demo mocap.

Also counts simulation blow-ups under random actions at each rate (the stability
half of choosing the timestep). Plays each clip once in rollout mode (fail-safe resets, terminations counted) with
:class:`posetriplet.imitator.baseline.BaselinePolicy`, at one or more physics
timesteps (the control rate stays 30 Hz; substeps = 1 / (30 * timestep)), and with
PD tracking alone (no root wrench) for contrast, on the humanoid fitted to the demo clips
(``Humanoid.from_motion``). Per clip: global MPJPE (mm) of the simulated joints (on fail-safe
frames: the state that failed, before the reset) against the retargeted reference, the
fail-safe termination count and share of frames,
and the mean residual root force (N and body weights). The next issue's learned policy
must beat these numbers.

    python benchmarks/imitator_baseline.py [--clips walk run dance_a kick] [--timesteps 300 150]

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

from posetriplet.humanoid import Humanoid  # noqa: E402
from posetriplet.humanoid.retarget import reference_from_joints  # noqa: E402
from posetriplet.imitator.baseline import BaselinePolicy  # noqa: E402
from posetriplet.imitator.batched_env import BatchedImitationEnv  # noqa: E402
from posetriplet.imitator.task import ImitatorConfig  # noqa: E402


def evaluate(refs, config, humanoid, policy_kind: str) -> dict:
    """Play every clip once (one env per clip) and measure it."""
    env = BatchedImitationEnv(refs, config, len(refs), seed=0, mode="rollout", humanoid=humanoid)
    baseline = BaselinePolicy(env.task)

    def policy(td):
        baseline(td)
        if policy_kind == "pd_only":
            td["action"][:] = 0.0
        return td

    steps = int(max(len(r) for r in refs)) - 1
    with torch.no_grad():
        roll = env.rollout(steps, policy, break_when_any_done=False)
    nxt = roll["next"]
    active = nxt["info", "active"].numpy()            # (N, steps)
    seq = nxt["info", "sequence"].numpy()
    frame = nxt["info", "frame"].numpy()
    # The state each step reached, before any fail-safe reset (NaN where it diverged).
    reached = nxt["info", "pre_reset_joints"].numpy().astype(np.float64)
    fail = nxt["info", "fail_safe"].numpy()
    ref = env.bank.joints[env.bank.index(seq, frame)]
    err = np.linalg.norm(reached - ref, axis=-1).mean(-1)
    force = np.linalg.norm(roll["action"][..., env.task.num_hinges:env.task.num_hinges + 3].numpy()
                           * env.task.wrench_scale[:3], axis=-1)
    # Frames that began a new (or no) clip are not part of this clip's playback.
    valid = active & (frame > 0)
    weight = humanoid.total_mass * humanoid.gravity
    result = {}
    for i, r in enumerate(refs):
        mine = valid & (seq == i)
        tracked = mine & np.isfinite(err)  # fail-safe frames count with the state that failed
        result[r.name] = {
            "mpjpe_mm": round(1000 * float(err[tracked].mean()), 1) if tracked.any() else None,
            "terminations": int(env.terminations[i]),
            "fail_safe_share": round(float(fail[mine].mean()), 3),
            "diverged": int(env.diverged[i]),
            "frames": int(len(r)),
            "mean_root_force_N": round(float(force[mine].mean()), 1),
            "mean_root_force_bw": round(float(force[mine].mean()) / weight, 3),
        }
    return result


def random_action_divergences(config, humanoid, refs, envs=32, steps=150) -> int:
    """Simulation blow-ups under uniformly random actions (what early PPO sends)."""
    env = BatchedImitationEnv(refs, config, envs, seed=0, mode="train", humanoid=humanoid)
    gen = torch.Generator().manual_seed(0)

    def policy(td):
        td["action"] = torch.rand(td.batch_size + (env.action_size,), generator=gen) * 2 - 1
        return td
    env.rollout(steps, policy, break_when_any_done=False)
    return int(env.num_diverged)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default="data/deepmimic_h36m17.npz")
    parser.add_argument("--clips", nargs="*", default=["walk", "run", "dance_a", "kick", "punch", "jump"])
    parser.add_argument("--timesteps", nargs="*", type=int, default=[150, 300, 60],
                        help="physics rates in Hz (must divide into 30 Hz control)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    data = np.load(args.data)
    fps = dict(zip(data["clip_names"], data["fps"]))
    out = {"clips": args.clips, "runs": {}}
    for rate in args.timesteps:
        base = ImitatorConfig()
        config = dataclasses.replace(
            base, humanoid=dataclasses.replace(base.humanoid, timestep=1.0 / rate),
            env=dataclasses.replace(base.env, substeps=rate // 30, num_threads=1))
        # Clean mocap comes with its subject: the humanoid fitted to the demo clips.
        humanoid = Humanoid.from_motion([data[c].astype(np.float64) for c in data["clip_names"]],
                                        config.humanoid)
        refs = [reference_from_joints(data[c], float(fps[c]), humanoid, 30.0, c) for c in args.clips]
        all_refs = [reference_from_joints(data[c], float(fps[c]), humanoid, 30.0, str(c)) for c in data["clip_names"]]
        out.setdefault("random_action_divergences", {})[f"{rate}Hz"] = d = random_action_divergences(
            config, humanoid, all_refs)
        print(f"{rate} Hz: {d} divergences in 32 envs x 150 steps of random actions (all clips)")
        for kind in ("baseline", "pd_only"):
            if kind == "pd_only" and rate != args.timesteps[0]:
                continue
            start = time.perf_counter()
            res = evaluate(refs, config, humanoid, kind)
            key = f"{kind}@{rate}Hz"
            out["runs"][key] = res
            print(key, f"({time.perf_counter() - start:.1f} s)")
            for clip, r in res.items():
                print(f"  {clip:10s} mpjpe {r['mpjpe_mm']:7.1f} mm  terminations {r['terminations']:3d}  "
                      f"diverged {r['diverged']}  force {r['mean_root_force_N']:7.1f} N "
                      f"({r['mean_root_force_bw']:.2f} bw)")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
