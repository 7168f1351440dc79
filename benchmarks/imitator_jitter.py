"""Where the imitated motion's extra jitter is: per joint and per clip, against the reference.

The no-learning controller of the profile (``--profile``, default ``default``: its
``imitator.controller``, legs carrying the body, residual force capped) plays the held-out clean clips of
``benchmarks/imitator_tracking.py`` once for each ``--humanoid`` variant (JSON of
``imitator.humanoid`` fields, e.g. ``'{"contact_solref": [0.04, 1]}'``; ``{}`` is the default).
Reported per variant: P1 (mm), the summary jitter ratio (frame-weighted mean jerk of the
imitated motion over the reference's, the figure the other benchmarks give), the ratio per
clip and per joint (mean jerk of that joint over the reference's).

    python benchmarks/imitator_jitter.py [--humanoid '{}' '{"arm_armature": 0.5}'] [--plot docs/jitter.png]
        [--policy CKPT]   (a trained policy plays instead of the controller, e.g. the ``policy.pt``
                           that ``benchmarks/imitator_tracking.py`` writes, on the same humanoid)

``--plot`` draws the per-joint and per-clip ratios of every variant as bars beside the
reference's level (1).

Prints one JSON object as the last line.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "disable")

import numpy as np  # noqa: E402
import torch  # noqa: E402

from posetriplet import skeleton  # noqa: E402
from posetriplet.config import load_config  # noqa: E402
from posetriplet.formats.demo import load_demo_mocap  # noqa: E402
from posetriplet.humanoid import Humanoid  # noqa: E402
from posetriplet.humanoid.retarget import references_from_motion_set  # noqa: E402
from posetriplet.imitator.baseline import BaselinePolicy  # noqa: E402
from posetriplet.imitator.rollout import policy_of, rollout_references  # noqa: E402

HELD_OUT = ["walker_turn_right1", "walker_turn_left1", "punch", "run", "dance_b"]


def mean_jerk_per_joint(joints: np.ndarray) -> np.ndarray:
    """``(17,)`` mean jerk magnitude per joint of one ``(T, 17, 3)`` sequence (per frame^3)."""
    d3 = joints[3:] - 3 * joints[2:-1] + 3 * joints[1:-2] - joints[:-3]
    return np.linalg.norm(d3, axis=-1).mean(axis=0)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default="data/deepmimic_h36m17.npz")
    parser.add_argument("--profile", default="default")
    parser.add_argument("--clips", nargs="*", default=HELD_OUT)
    parser.add_argument("--humanoid", nargs="*", default=["{}"])
    parser.add_argument("--override", default="{}", help="JSON merged into the profile for every variant")
    parser.add_argument("--plot", type=Path, default=None, help="PNG of the per-joint and per-clip ratios")
    parser.add_argument("--policy", type=Path, default=None,
                        help="a policy checkpoint to play instead of the controller")
    args = parser.parse_args()
    torch.set_num_threads(1)
    out = {"clips": args.clips, "runs": []}
    for fields_json in args.humanoid:
        fields = json.loads(fields_json)
        overrides = json.loads(args.override)
        imitator = {**overrides.get("imitator", {})}
        imitator["humanoid"] = {**imitator.get("humanoid", {}), **fields}
        sim = load_config(args.profile, {**overrides, "imitator": imitator}).imitator
        demo = load_demo_mocap(args.data, fps=sim.env.control_fps)
        unknown = sorted(set(args.clips) - set(demo.names))
        if unknown:
            raise SystemExit(f"unknown clips {unknown}; the demo has {demo.names}")
        humanoid = Humanoid.from_motion(demo.split("joints_3d"), sim.humanoid)
        clips = demo.select([demo.names.index(n) for n in args.clips])
        refs = references_from_motion_set(clips, humanoid, sim.env.control_fps, source="held-out clips")

        def controller(env):
            # With env.base_controller the environment adds the controller itself: zero action.
            if sim.env.base_controller:
                return lambda td: torch.zeros(td.shape[0], env.action_size)
            return BaselinePolicy(env.task, sim.controller)

        if args.policy is not None:
            from posetriplet.imitator.checkpoint import load_checkpoint

            policy = policy_of(load_checkpoint(args.policy).model.eval())
            rolled = rollout_references(policy, refs, sim, humanoid=humanoid, num_envs=len(refs), progress=False)
        else:
            rolled = rollout_references(None, refs, sim, humanoid=humanoid, num_envs=len(refs), progress=False,
                                        make_policy=controller)
        motion = rolled.motion
        simulated, reference = motion.split("joints_3d"), motion.split("reference_joints_3d")
        frames = np.array([len(s) for s in simulated], dtype=np.float64)
        sim = np.stack([mean_jerk_per_joint(s) for s in simulated])
        ref = np.stack([mean_jerk_per_joint(r) for r in reference])
        per_joint = (sim * frames[:, None]).sum(0) / (ref * frames[:, None]).sum(0)
        run = {"humanoid": fields, "override": overrides, "policy": None if args.policy is None else str(args.policy),
               "tracking_p1_root_relative_mm": 1000 * rolled.summary["tracking_mpjpe_root_relative"],
               "jitter_ratio": rolled.summary["jitter"] / rolled.summary["reference_jitter"],
               "jitter_ratio_per_clip": {n: float(s.mean() / r.mean()) for n, s, r in zip(motion.names, sim, ref)},
               "jitter_ratio_per_joint": {skeleton.JOINT_NAMES[j]: float(per_joint[j]) for j in range(len(per_joint))}}
        out["runs"].append(run)
        print(f"{fields_json}: P1 {run['tracking_p1_root_relative_mm']:.1f} mm, jitter x{run['jitter_ratio']:.2f}; "
              + ", ".join(f"{n} x{v:.2f}" for n, v in run["jitter_ratio_per_clip"].items()), flush=True)
        print("  per joint: " + ", ".join(f"{n} x{v:.2f}" for n, v in run["jitter_ratio_per_joint"].items()), flush=True)
    if args.plot is not None:
        plot(out["runs"], args.plot)
    print(json.dumps(out))


def plot(runs: list[dict], path: Path) -> None:
    """Bars of each variant's jitter ratio per joint (left) and per clip (right)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(12, 4), dpi=100)
    FigureCanvasAgg(fig)
    left, right = fig.subplots(1, 2, gridspec_kw={"width_ratios": [3, 1]})
    width = 0.8 / len(runs)
    for axis, key in ((left, "jitter_ratio_per_joint"), (right, "jitter_ratio_per_clip")):
        names = list(runs[0][key])
        for k, run in enumerate(runs):
            label = json.dumps(run["humanoid"]) if run["humanoid"] else "default"
            axis.bar(np.arange(len(names)) + (k - (len(runs) - 1) / 2) * width, [run[key][n] for n in names],
                     width, label=label)
        axis.axhline(1.0, color="black", linewidth=1)
        axis.set_xticks(np.arange(len(names)))
        axis.set_xticklabels(names, rotation=60, ha="right", fontsize=8)
    left.set_ylabel("mean jerk, imitated / reference")
    left.set_title("per joint (controller, 5 held-out clips)")
    right.set_title("per clip")
    left.legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)


if __name__ == "__main__":
    main()
