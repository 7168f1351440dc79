"""MuJoCo Warp (CPU device) against ``mujoco.batch``: parity and rates, side by side.

In one run, on the project's default humanoid (``imitator.env`` defaults: 5 substeps of
1/150 s):

- ``parity_max_error_50`` (and ``_100``): the largest qpos difference (m, rad) after 50 (100)
  control steps of the same seeded PD targets and pelvis forces on both engines
  (:func:`posetriplet.imitator.warp_driver.parity_max_error`, seeds 0 and 1);
- physics rates in world-steps/s (simulations x physics substeps per second) of the backends
  alone (:mod:`posetriplet.imitator.physics`: set controls and root wrench, step, read the
  state back), ``--envs`` worlds: ``mujoco.batch`` on 1 and on ``--threads`` threads, MuJoCo
  Warp on the CPU device (Warp's CPU kernels run on one thread);
- environment rates in frames/s (control steps x envs per second) of
  :class:`~posetriplet.imitator.batched_env.BatchedImitationEnv` on each backend, random
  actions, the demo clips, observations and rewards included;
- ``warp_setup_s``: building the Warp model and data and the first step; with
  ``--cold-cache`` Warp compiles every kernel into an empty temporary cache first (the first
  run on a fresh machine), otherwise its cache is used as it is.

Rates are medians of ``--repeats`` interleaved measurements (the machine is shared: compare
numbers of one run).

    CUDA_VISIBLE_DEVICES="" python benchmarks/warp_physics.py [--envs 64] [--threads 2] \
        [--seconds 3] [--repeats 3] [--cold-cache]

Prints one JSON object as the last line.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time

os.environ.setdefault("MUJOCO_GL", "disable")

import numpy as np  # noqa: E402
import torch  # noqa: E402

if not torch.cuda.is_available():
    os.environ.setdefault("CUDA_VISIBLE_DEVICES", "")

from posetriplet.humanoid import Humanoid  # noqa: E402
from posetriplet.humanoid.retarget import reference_from_joints  # noqa: E402
from posetriplet.imitator.batched_env import BatchedImitationEnv  # noqa: E402
from posetriplet.imitator.physics import MujocoBatchPhysics  # noqa: E402
from posetriplet.imitator.task import ImitatorConfig  # noqa: E402
from posetriplet.imitator.warp_driver import WarpPhysics, import_warp, parity_max_error  # noqa: E402


def controls(h, n, rng):
    lo, hi = h.hinge_range[:, 0], h.hinge_range[:, 1]
    ctrl = np.clip(rng.uniform(-0.2, 0.2, (n, h.num_hinges)), lo, hi)
    weight = h.total_mass * h.gravity
    wrench = np.concatenate([rng.normal(0, 0.2 * weight, (n, 2)), np.full((n, 1), 0.8 * weight),
                             rng.normal(0, 0.05 * weight, (n, 3))], 1)
    return ctrl, wrench


def physics_rate(physics, h, substeps: int, seconds: float) -> float:
    """World-steps/s: a control step (controls + wrench, ``substeps`` steps, state read) at a time,
    from the standing pose, reset every 30 control steps (1 s)."""
    n = physics.num_envs
    rng = np.random.default_rng(0)
    qpos = np.repeat(h.standing_qpos()[None], n, axis=0)
    ids = np.arange(n)
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        if steps % 30 == 0:
            physics.set_state(ids, qpos, np.zeros((n, h.nv)), qpos[:, 7:])
        ctrl, wrench = controls(h, n, rng)
        physics.step(ctrl, h.pelvis_id, wrench, substeps)
        steps += 1
    return steps * n * substeps / (time.perf_counter() - start)


def env_rate(env, seconds: float) -> float:
    """Frames/s of ``env.step`` with random actions (resets where an episode ends)."""
    rng = np.random.default_rng(0)
    td = env.reset()
    n, frames, start = env.num_envs, 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        action = torch.from_numpy((0.3 * rng.uniform(-1, 1, (n, env.action_size))).astype(np.float32))
        out = env.step(td.set("action", action))["next"]
        td = env.reset(out.set("_reset", out["done"].clone())) if out["done"].any() else out
        frames += n
    return frames / (time.perf_counter() - start)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default="data/deepmimic_h36m17.npz")
    parser.add_argument("--envs", type=int, default=64)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--seconds", type=float, default=3.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--cold-cache", action="store_true",
                        help="compile Warp's kernels into an empty temporary cache (first run on a machine)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    if args.cold_cache:  # read when Warp initialises (in import_warp)
        os.environ["WARP_CACHE_PATH"] = tempfile.mkdtemp(prefix="warp-cache-")
    wp, _ = import_warp("benchmarks/warp_physics.py")
    config = ImitatorConfig()
    h = Humanoid(None, config.humanoid)
    substeps = config.env.substeps
    start = time.perf_counter()
    warp = WarpPhysics(h.model, args.envs, device="cpu")
    ctrl, wrench = controls(h, args.envs, np.random.default_rng(0))
    warp.step(ctrl, h.pelvis_id, wrench, substeps)
    qpos = np.repeat(h.standing_qpos()[None], args.envs, axis=0)
    warp.set_state(np.arange(args.envs), qpos, np.zeros((args.envs, h.nv)), qpos[:, 7:])
    setup = time.perf_counter() - start
    parity = {f"parity_max_error_{s}_seed{seed}": parity_max_error(steps=s, seed=seed)
              for s in (50, 100) for seed in (0, 1)}
    backends = {"mujoco_1thread": MujocoBatchPhysics(h.model, args.envs, nthread=1),
                f"mujoco_{args.threads}threads": MujocoBatchPhysics(h.model, args.envs, nthread=args.threads),
                "warp_cpu": warp}
    data = np.load(args.data)
    demo = [(data[c].astype(np.float64), float(f), str(c)) for c, f in zip(data["clip_names"], data["fps"])]
    fitted = Humanoid.from_motion([j for j, _, _ in demo], config.humanoid)
    refs = [reference_from_joints(j, f, fitted, config.env.control_fps, c) for j, f, c in demo]
    envs = {}
    for name in ("mujoco", "warp"):
        c = type(config)(**{**config.__dict__, "env": type(config.env)(
            **{**config.env.__dict__, "physics": name, "num_threads": args.threads})})
        envs[name] = BatchedImitationEnv(refs, c, args.envs, seed=0, humanoid=fitted)
    rates = {k: [] for k in backends} | {f"env_{k}": [] for k in envs}
    for _ in range(args.repeats):
        for name, physics in backends.items():
            rates[name].append(physics_rate(physics, h, substeps, args.seconds))
        for name, env in envs.items():
            rates[f"env_{name}"].append(env_rate(env, args.seconds))
        print({k: round(v[-1]) for k, v in rates.items()})
    med = {k: float(np.median(v)) for k, v in rates.items()}
    out = {
        "envs": args.envs, "threads": args.threads, "substeps": substeps, "timestep": config.humanoid.timestep,
        "warp_version": wp.config.version, "cold_cache": args.cold_cache, "warp_setup_s": round(setup, 2),
        **{k: float(f"{v:.3g}") for k, v in parity.items()},
        **{f"{k}_world_steps_per_s": round(v) for k, v in med.items() if not k.startswith("env_")},
        **{f"{k}_frames_per_s": round(v) for k, v in med.items() if k.startswith("env_")},
        "mujoco_over_warp_1thread": round(med["mujoco_1thread"] / med["warp_cpu"], 1),
        "diverged": {k: int(e.num_diverged) for k, e in envs.items()},
        "load_average": os.getloadavg()[0],
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
