"""How much of the imitation's tracking error is the whole body turned the wrong way.

The no-learning controller of the profile (``--override`` JSON merged into it; its zero action
on the residual environment, or ``--policy CKPT`` playing instead) imitates the demo clips
once. Per clip: P1 (root-relative MPJPE, world axes), P2 (the same after each frame's
Procrustes alignment onto the reference's, ``metrics.pa_mpjpe``: what remains is the pose,
not the way the body faces), and the largest lag of the heading (the hip line's angle in the ground plane)
behind the reference's, in degrees.

    python benchmarks/imitator_heading.py [--clips walk spin ...] [--override JSON] [--policy CKPT]

Prints one JSON object as the last line.
"""

from __future__ import annotations

import argparse
import json
import os

os.environ.setdefault("MUJOCO_GL", "disable")

import numpy as np  # noqa: E402
import torch  # noqa: E402

from posetriplet import metrics, skeleton  # noqa: E402
from posetriplet.config import load_config  # noqa: E402
from posetriplet.formats.demo import load_demo_mocap  # noqa: E402
from posetriplet.humanoid import Humanoid  # noqa: E402
from posetriplet.humanoid.retarget import references_from_motion_set  # noqa: E402
from posetriplet.imitator.rollout import policy_of, rollout_references  # noqa: E402

R_HIP, L_HIP = skeleton.JOINT_NAMES.index("r_hip"), skeleton.JOINT_NAMES.index("l_hip")


def heading(joints: np.ndarray) -> np.ndarray:
    """``(T,)`` unwrapped angle (rad) of the left-minus-right hip line in the ground plane."""
    v = joints[:, L_HIP] - joints[:, R_HIP]
    return np.unwrap(np.arctan2(v[:, 1], v[:, 0]))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default="data/deepmimic_h36m17.npz")
    parser.add_argument("--profile", default="default")
    parser.add_argument("--clips", nargs="*", default=None, help="default: every demo clip")
    parser.add_argument("--override", default="{}", help="JSON merged into the profile")
    parser.add_argument("--policy", default=None, help="a policy checkpoint to play instead of the controller")
    args = parser.parse_args()
    torch.set_num_threads(1)
    sim = load_config(args.profile, json.loads(args.override)).imitator
    demo = load_demo_mocap(args.data, fps=sim.env.control_fps)
    names = args.clips or list(demo.names)
    unknown = sorted(set(names) - set(demo.names))
    if unknown:
        raise SystemExit(f"unknown clips {unknown}; the demo has {demo.names}")
    humanoid = Humanoid.from_motion(demo.split("joints_3d"), sim.humanoid)
    refs = references_from_motion_set(demo.select([demo.names.index(n) for n in names]), humanoid,
                                      sim.env.control_fps, source="demo clips")
    kw = dict(humanoid=humanoid, num_envs=len(refs), progress=False)
    if args.policy:
        from posetriplet.imitator.checkpoint import load_checkpoint

        rolled = rollout_references(policy_of(load_checkpoint(args.policy).model.eval()), refs, sim, **kw)
    elif sim.env.base_controller:
        rolled = rollout_references(None, refs, sim, **kw,
                                    make_policy=lambda env: (lambda td: torch.zeros(td.shape[0], env.action_size)))
    else:
        from posetriplet.imitator.baseline import BaselinePolicy

        rolled = rollout_references(None, refs, sim, **kw, make_policy=lambda env: BaselinePolicy(env.task))
    motion = rolled.motion
    per_clip, frames = {}, []
    for name, simulated, reference in zip(motion.names, motion.split("joints_3d"), motion.split("reference_joints_3d")):
        s, r = metrics.root_relative(simulated), metrics.root_relative(reference)
        lag = np.degrees(np.abs(heading(simulated) - heading(reference)))
        per_clip[name] = {"p1_mm": float(1000 * metrics.mpjpe(s, r)), "p2_mm": float(1000 * metrics.pa_mpjpe(s, r)),
                          "max_heading_lag_deg": float(lag.max()), "frames": len(s)}
        print(f"{name:22s} P1 {per_clip[name]['p1_mm']:6.1f} mm, P2 "
              f"{per_clip[name]['p2_mm']:5.1f} mm, heading up to "
              f"{per_clip[name]['max_heading_lag_deg']:5.1f} deg off", flush=True)
        frames.append(len(s))
    w = np.asarray(frames, dtype=np.float64)
    out = {"override": json.loads(args.override), "policy": args.policy, "per_clip": per_clip,
           "p1_mm": float(np.average([c["p1_mm"] for c in per_clip.values()], weights=w)),
           "p2_mm": float(np.average([c["p2_mm"] for c in per_clip.values()], weights=w))}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
