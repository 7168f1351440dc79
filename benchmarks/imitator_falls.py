"""Calibration of the paper's fall rule: falls of a controller that stands and of one that cannot.

On every clip of the demo mocap (30 Hz, the humanoid fitted to it), the no-learning controller
(PD tracking + PD root wrench, :class:`posetriplet.imitator.baseline.BaselinePolicy`) and PD
tracking alone (zero action: nothing holds the body up) play each clip once under fail-safe
resets, with the termination rule ``deviation`` (the training default) and with ``fall`` at each
``--margins`` value (head and root margin, metres) and ``--windows`` half-width (seconds). A good
rule counts (almost) no falls for the first and a fall in (almost) every clip for the second.

    python benchmarks/imitator_falls.py [--margins 0.1 0.2 0.3] [--windows 0.5 1.0]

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
from posetriplet.imitator.rollout import rollout_references  # noqa: E402
from posetriplet.imitator.task import ImitatorConfig  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default="data/deepmimic_h36m17.npz")
    parser.add_argument("--margins", nargs="*", type=float, default=[0.1, 0.2, 0.3])
    parser.add_argument("--windows", nargs="*", type=float, default=[0.5, 1.0])
    args = parser.parse_args()
    torch.set_num_threads(1)
    data = np.load(args.data)
    clips = {str(c): (data[c].astype(np.float64), float(f)) for c, f in zip(data["clip_names"], data["fps"])}
    base = ImitatorConfig()
    humanoid = Humanoid.from_motion([j for j, _ in clips.values()], base.humanoid)
    refs = [reference_from_joints(j, f, humanoid, base.env.control_fps, c) for c, (j, f) in clips.items()]
    controllers = {"baseline": lambda env: BaselinePolicy(env.task),
                   "pd_only": lambda env: (lambda td: torch.zeros(td.shape[0], env.action_size))}
    rules = [("deviation", {})] + [(f"fall margin {m:g} window {w:g}",
                                    {"rule": "fall", "fall_head_margin": m, "fall_root_margin": m,
                                     "fall_window_seconds": w}) for w in args.windows for m in args.margins]
    out = {"clips": len(refs), "frames": int(sum(len(r) for r in refs)), "rules": {}}
    for name, termination in rules:
        config = dataclasses.replace(base, termination=dataclasses.replace(base.termination, **termination))
        row = {}
        for kind, make in controllers.items():
            s = rollout_references(None, refs, config, humanoid=humanoid, num_envs=len(refs), progress=False,
                                   make_policy=make).summary
            row[kind] = {"terminations": s["terminations"], "zero_termination_share": s["zero_termination_share"]}
        out["rules"][name] = row
        print(f"{name:28s} baseline {row['baseline']['terminations']:3d} "
              f"(clips without: {row['baseline']['zero_termination_share']:.2f})   PD only "
              f"{row['pd_only']['terminations']:3d} ({row['pd_only']['zero_termination_share']:.2f})", flush=True)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
