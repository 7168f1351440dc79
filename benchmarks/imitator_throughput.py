"""Throughput of the imitator's training loop against the physics limit.

In one run, on the demo mocap (``data/deepmimic_h36m17.npz``):

- ``limit``: raw ``mujoco.rollout`` physics steps/s of the project's humanoid on
  ``--threads`` threads (``--envs`` simulations from reference states, PD targets held),
  divided by the substeps per control step: the most control steps/s the machine allows;
- ``batched``: frames/s of the full collection loop, TorchRL ``Collector`` over
  :class:`BatchedImitationEnv` (observations, rewards, resets) with a 2x512 MLP
  Gaussian (TanhNormal) policy;
- ``ratio = batched / limit`` (goal: at least 0.5);
- ``dm_control``: the same loop over the dm_control driver (``DMControlWrapper``, one
  environment), for contrast.

Each rate is the median over ``--repeats`` interleaved measurements (the machine is
shared: compare the numbers of one run, not across runs).

    python benchmarks/imitator_throughput.py [--envs 64] [--threads 2] [--repeats 3]

Prints one JSON object as the last line.
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("MUJOCO_GL", "disable")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from mujoco import rollout  # noqa: E402
from tensordict.nn import NormalParamExtractor, TensorDictModule  # noqa: E402
from torch import nn  # noqa: E402
from torchrl.collectors import Collector  # noqa: E402
from torchrl.envs import DMControlWrapper  # noqa: E402
from torchrl.modules import ProbabilisticActor, TanhNormal  # noqa: E402

from posetriplet.humanoid import Humanoid  # noqa: E402
from posetriplet.humanoid.retarget import reference_from_joints  # noqa: E402
from posetriplet.imitator.batched_env import BatchedImitationEnv  # noqa: E402
from posetriplet.imitator.dmc_env import make_dmc_env  # noqa: E402
from posetriplet.imitator.task import ImitatorConfig  # noqa: E402


def make_policy(obs_dim: int, act_dim: int) -> ProbabilisticActor:
    net = nn.Sequential(nn.Linear(obs_dim, 512), nn.Tanh(), nn.Linear(512, 512), nn.Tanh(),
                        nn.Linear(512, 2 * act_dim), NormalParamExtractor())
    module = TensorDictModule(net, in_keys=["observation"], out_keys=["loc", "scale"])
    return ProbabilisticActor(module, in_keys=["loc", "scale"], distribution_class=TanhNormal,
                              distribution_kwargs={"low": -1.0, "high": 1.0}, return_log_prob=True)


def demo_references(sim, path: str = "data/deepmimic_h36m17.npz"):
    """The humanoid fitted to the demo clips (clean mocap comes with its subject) and the clips
    retargeted to it at the control rate: the references the imitator benchmarks train on."""
    from posetriplet.formats.demo import load_demo_mocap
    from posetriplet.humanoid.retarget import references_from_motion_set

    demo = load_demo_mocap(path, fps=sim.env.control_fps)
    humanoid = Humanoid.from_motion(demo.split("joints_3d"), sim.humanoid)
    return humanoid, references_from_motion_set(demo, humanoid, sim.env.control_fps)


def physics_limit(humanoid, refs, config, envs: int, threads: int, seconds: float) -> float:
    """Raw mujoco.rollout control steps/s (physics steps/s / substeps), of the model the
    environments simulate (with the controller's root damping, when it has it)."""
    from posetriplet.imitator.physics import with_root_damping

    m = with_root_damping(humanoid.model, config.controller.root_damping)
    datas = [mujoco.MjData(m) for _ in range(threads)]
    d = mujoco.MjData(m)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    states, controls = [], []
    for k in range(envs):
        r = refs[k % len(refs)]
        t = (7 * k) % (len(r) - 1)
        d.qpos[:], d.qvel[:] = r.qpos[t], r.qvel[t]
        state = np.empty(mujoco.mj_stateSize(m, spec))
        mujoco.mj_getState(m, d, state, spec)
        states.append(state)
        controls.append(r.qpos[t + 1, 7:])
    nstep = config.env.substeps * 30  # one second of control
    control = np.repeat(np.array(controls)[:, None, :], nstep, axis=1)
    init = np.array(states)
    rollout.rollout(m, datas, init, control, nstep=nstep, persistent_pool=True)  # warm-up
    n, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        rollout.rollout(m, datas, init, control, nstep=nstep, persistent_pool=True)
        n += envs * nstep
    return n / (time.perf_counter() - start) / config.env.substeps


def collect_rate(env, policy, frames_per_batch: int, batches: int) -> float:
    """Frames/s of a TorchRL Collector, the first batch (warm-up) excluded."""
    collector = Collector(env, policy, frames_per_batch=frames_per_batch,
                          total_frames=frames_per_batch * (batches + 1))
    times = []
    t = time.perf_counter()
    for _ in collector:
        now = time.perf_counter()
        times.append(now - t)
        t = now
    collector.shutdown()
    return frames_per_batch / float(np.median(times[1:]))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default="data/deepmimic_h36m17.npz")
    parser.add_argument("--envs", type=int, default=64)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--steps-per-env", type=int, default=32)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    torch.manual_seed(0)
    # One intra-op thread: with more, its spinning OpenMP workers fight the MuJoCo pool
    # for the same cores (measured: linear layers 10x slower, the loop 3x slower).
    torch.set_num_threads(1)
    config = ImitatorConfig()
    config = type(config)(**{**config.__dict__, "env": type(config.env)(
        **{**config.env.__dict__, "num_threads": args.threads})})
    data = np.load(args.data)
    # Clean mocap comes with its subject: the humanoid fitted to the clips.
    humanoid = Humanoid.from_motion([data[c].astype(np.float64) for c in data["clip_names"]], config.humanoid)
    refs = [reference_from_joints(data[c], float(f), humanoid, config.env.control_fps, str(c))
            for c, f in zip(data["clip_names"], data["fps"])]
    env = BatchedImitationEnv(refs, config, args.envs, seed=0, humanoid=humanoid)
    policy = make_policy(env.observation_size, env.action_size)
    dm_env = DMControlWrapper(make_dmc_env(refs, config, seed=0, humanoid=humanoid))
    rates = {"limit": [], "batched": [], "dm_control": []}
    for _ in range(args.repeats):
        rates["limit"].append(physics_limit(humanoid, refs, config, args.envs, args.threads, 3.0))
        rates["batched"].append(collect_rate(env, policy, args.envs * args.steps_per_env, 3))
        rates["dm_control"].append(collect_rate(dm_env, policy, 256, 2))
        print({k: round(v[-1]) for k, v in rates.items()})
    med = {k: float(np.median(v)) for k, v in rates.items()}
    out = {
        "envs": args.envs, "threads": args.threads, "substeps": config.env.substeps,
        "timestep": config.humanoid.timestep, "observation_size": env.observation_size,
        "limit_control_steps_per_s": round(med["limit"]),
        "batched_frames_per_s": round(med["batched"]),
        "dm_control_frames_per_s": round(med["dm_control"]),
        "ratio": round(med["batched"] / med["limit"], 3),
        "batched_over_dm_control": round(med["batched"] / med["dm_control"], 1),
        "diverged": int(env.num_diverged),
        "load_average": os.getloadavg()[0],
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
