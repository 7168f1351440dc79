"""How much the no-learning controller carries the body: residual force against tracking, no learning.

On the demo mocap's clips (30 Hz, the humanoid fitted to them; ``--clips``, default all), the
no-learning controller (:class:`posetriplet.imitator.baseline.BaselinePolicy`) plays each clip once
under fail-safe resets for every combination of its gravity feed-forward (``--gravity-fractions``,
body weights) and the residual force cap (``--caps``: ``imitator.env.root_force_scale``, body
weights per axis). Reported: tracking P1 (mm), zero-termination share and terminations (the
training rule), falls (the paper's rule), mean residual force (body weights) and its vertical
and horizontal parts.

    python benchmarks/imitator_force.py [--gravity-fractions 0.9 0.6 0.3 0] [--caps 1.5 0.5 0.25] [--kp-scales 1]

Prints one JSON object as the last line.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os

os.environ.setdefault("MUJOCO_GL", "disable")

import numpy as np  # noqa: E402
import torch  # noqa: E402

from posetriplet.humanoid import Humanoid  # noqa: E402
from posetriplet.humanoid.retarget import reference_from_joints  # noqa: E402
from posetriplet.imitator.baseline import BaselinePolicy  # noqa: E402
from posetriplet.imitator.rollout import count_falls, rollout_references  # noqa: E402
from posetriplet.imitator.task import ImitatorConfig  # noqa: E402
from posetriplet.imitator.task_config import ControllerConfig  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default="data/deepmimic_h36m17.npz")
    parser.add_argument("--clips", nargs="*", default=None)
    parser.add_argument("--gravity-fractions", nargs="*", type=float, default=[0.9, 0.6, 0.3, 0.0])
    parser.add_argument("--caps", nargs="*", type=float, default=[1.5, 0.5, 0.25])
    parser.add_argument("--kp-scales", nargs="*", type=float, default=[1.0])
    parser.add_argument("--leg-support", nargs="*", type=float, default=[0.0],
                        help="share of the root force the controller carries through the supporting legs")
    parser.add_argument("--controller", default="{}", help="JSON of further imitator.controller (ControllerConfig) fields")
    parser.add_argument("--humanoid", default="{}", help="JSON of further imitator.humanoid (HumanoidConfig) fields, "
                                                          "e.g. '{\"damping_ratio\": 0.2}'")
    parser.add_argument("--env", default="{}", help="JSON of further imitator.env (EnvConfig) fields, "
                                                     "e.g. '{\"start_on_floor\": 0.03}'")
    args = parser.parse_args()
    humanoid_fields = json.loads(args.humanoid)
    torch.set_num_threads(1)
    data = np.load(args.data)
    every = {str(c): (data[c].astype(np.float64), float(f)) for c, f in zip(data["clip_names"], data["fps"])}
    names = args.clips or list(every)
    out = {"clips": names, "runs": []}
    for legs, kp, cap, fraction in [(s, k, c, f) for s in args.leg_support for k in args.kp_scales
                                    for c in args.caps for f in args.gravity_fractions]:
        base = ImitatorConfig()
        config = dataclasses.replace(base, env=dataclasses.replace(base.env, root_force_scale=cap,
                                                                   **json.loads(args.env)),
                                     humanoid=dataclasses.replace(base.humanoid, kp_scale=kp,
                                                                  **humanoid_fields))
        humanoid = Humanoid.from_motion([j for j, _ in every.values()], config.humanoid)
        refs = [reference_from_joints(*every[c], humanoid, base.env.control_fps, c) for c in names]
        weight = humanoid.total_mass * humanoid.gravity
        controller = ControllerConfig(gravity_fraction=fraction, leg_support=legs,
                                    **json.loads(args.controller))
        # (the environment's too: its physics applies the controller's implicit yaw damping)
        config = dataclasses.replace(config, controller=controller)
        kw = dict(humanoid=humanoid, num_envs=len(refs), progress=False,
                  make_policy=lambda env: BaselinePolicy(env.task, controller))
        rolled = rollout_references(None, refs, config, **kw)
        falls = count_falls(None, refs, config, **kw)
        s = rolled.summary
        force = rolled.motion.frames["residual_wrench"][:, :3] / weight
        torque = rolled.motion.frames["residual_wrench"][:, 3:] / weight
        run = {"leg_support": legs, "kp_scale": kp, "humanoid": humanoid_fields, "env": json.loads(args.env), "cap_bw": cap, "gravity_fraction": fraction,
               "tracking_mpjpe_mm": 1000 * s["tracking_mpjpe"],
               "tracking_p1_root_relative_mm": 1000 * s["tracking_mpjpe_root_relative"],
               "zero_termination_share": s["zero_termination_share"],
               "terminations": s["terminations"], "falls": falls["falls"],
               "residual_force_bw": s["residual_force_body_weights"],
               "vertical_bw": float(np.abs(force[:, 2]).mean()),
               "horizontal_bw": float(np.linalg.norm(force[:, :2], axis=-1).mean()),
               "residual_torque_bw_m": float(np.linalg.norm(torque, axis=-1).mean()),
               "jitter_ratio": s["jitter"] / s["reference_jitter"],
               "foot_skating_ratio": s["foot_skating"] / s["reference_foot_skating"]}
        out["runs"].append(run)
        print(f"legs {legs:g}  kp x{kp:g}  cap {cap:4.2f} bw  gravity {fraction:3.1f} bw: world {run['tracking_mpjpe_mm']:6.1f} mm  "
              f"P1 {run['tracking_p1_root_relative_mm']:5.1f} mm  "
              f"zero-term {run['zero_termination_share']:.2f} ({run['terminations']})  falls {run['falls']:2d}  "
              f"force {run['residual_force_bw']:.2f} bw (up {run['vertical_bw']:.2f}, horizontal "
              f"{run['horizontal_bw']:.2f})  torque {run['residual_torque_bw_m']:.3f} bw m  "
              f"jitter x{run['jitter_ratio']:.2f}  skating x{run['foot_skating_ratio']:.2f}", flush=True)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
