"""The no-learning controller's cost per environment step, with and without the simulator's kinematics.

In the batched environment the controller (``BaselinePolicy.actions``, the base of the default
profile's residual policy) needs each simulation's kinematics: centre of mass, pelvis, soles,
ankles and the motion dofs of the legs. It can read the arrays ``mujoco.batch`` computed after
the step or reset (``MujocoBatchPhysics.kinematics()``, what the environment passes), or run
``mj_kinematics`` and ``mj_comPos`` on one ``MjData`` per simulation (what it does for a state
the simulator does not hold, and what it did before). Both give the same actions to the bit
(checked here on every timed state, and by ``tests/imitator/test_baseline.py``).

In one run, on the demo clips (the humanoid fitted to them) and the profile's ``num_envs``
simulations: the states of ``--steps`` environment steps under the controller (training mode,
so episodes restart), then ``--repeats`` interleaved timings of ``actions`` on those states, each
way, and of the whole environment step for scale. Medians of the repeats; the ratio is of
medians measured side by side.

    python benchmarks/controller_kinematics.py [--profile default] [--steps 64] [--repeats 9]

Prints one JSON object as the last line.
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("MUJOCO_GL", "disable")

import numpy as np  # noqa: E402
import torch  # noqa: E402
from imitator_throughput import demo_references  # noqa: E402

from posetriplet.config import load_config  # noqa: E402
from posetriplet.imitator.batched_env import BatchedImitationEnv  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default="data/deepmimic_h36m17.npz")
    parser.add_argument("--profile", default="default")
    parser.add_argument("--steps", type=int, default=64)
    parser.add_argument("--repeats", type=int, default=9)
    args = parser.parse_args()
    torch.set_num_threads(1)
    config = load_config(args.profile)
    sim = config.imitator
    if not sim.env.base_controller:
        raise SystemExit(f"profile {args.profile!r}: imitator.env.base_controller is off, no controller to time")
    humanoid, refs = demo_references(sim, args.data)
    n = config.ppo.collector.num_envs
    env = BatchedImitationEnv(refs, sim, n, seed=0, humanoid=humanoid, mode="train")
    controller, physics = env.controller, env.physics
    zero = torch.zeros(n, env.action_size)

    def step(td):
        td["action"] = zero
        out = env.step(td)["next"]
        if out["done"].any():
            out["_reset"] = out["done"]
            out = env.reset(out)
        return out

    # The states to time on: each step's qpos, qvel, clip, frame and the simulator's arrays.
    td, states = env.reset(), []
    for _ in range(args.steps):
        td = step(td)
        live = {k: v.copy() for k, v in physics.kinematics().items()}
        states.append((env._qpos.copy(), env._qvel.copy(), env.seq.copy(), env.frame.copy(), live))
    for qpos, qvel, seq, frame, live in states:
        np.testing.assert_array_equal(controller.actions(qpos, qvel, seq, frame, live),
                                      controller.actions(qpos, qvel, seq, frame))

    def time_actions(with_live: bool) -> float:
        start = time.perf_counter()
        for qpos, qvel, seq, frame, live in states:
            controller.actions(qpos, qvel, seq, frame, live if with_live else None)
        return (time.perf_counter() - start) / len(states)

    def time_steps() -> float:
        nonlocal td
        start = time.perf_counter()
        for _ in range(args.steps):
            td = step(td)
        return (time.perf_counter() - start) / args.steps

    live_s, per_sim_s, step_s = [], [], []
    for r in range(args.repeats):
        order = (True, False) if r % 2 == 0 else (False, True)
        for with_live in order:
            (live_s if with_live else per_sim_s).append(time_actions(with_live))
        step_s.append(time_steps())
    out = {
        "profile": args.profile, "num_envs": n, "steps": args.steps, "repeats": args.repeats,
        "mujoco_threads": sim.env.num_threads,
        "actions_ms_with_simulator_kinematics": 1e3 * float(np.median(live_s)),
        "actions_ms_per_simulation_kinematics": 1e3 * float(np.median(per_sim_s)),
        "speedup": float(np.median(per_sim_s) / np.median(live_s)),
        "paired_ratios": [p / q for p, q in zip(per_sim_s, live_s)],
        "env_step_ms": 1e3 * float(np.median(step_s)),
        "saved_share_of_env_step": float((np.median(per_sim_s) - np.median(live_s)) / np.median(step_s)),
        "machine": {"cpus": os.cpu_count(), "load": os.getloadavg()},
    }
    print(f"controller actions on {n} simulations: {out['actions_ms_with_simulator_kinematics']:.2f} ms with the "
          f"simulator's kinematics, {out['actions_ms_per_simulation_kinematics']:.2f} ms per simulation "
          f"({out['speedup']:.2f}x); an environment step {out['env_step_ms']:.1f} ms "
          f"({100 * out['saved_share_of_env_step']:.0f}% of it saved)")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
