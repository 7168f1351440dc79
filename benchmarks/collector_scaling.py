"""PPO frames/s, updates included, on each collector backend side by side; MuJoCo Warp parity.

In one run, on the demo mocap's clips (``data/deepmimic_h36m17.npz``, the humanoid fitted to them)
and the profile's PPO settings (default: 64 envs x 64 steps = 4,096 frames a batch, 4 epochs of
1,024, 256x256 MLPs, one torch thread), the real trainer (``train_ppo`` with a frame budget of
``--batches`` batches, no cloning) on each ``ppo.collector.backend``:

- ``direct_fps``: one batched environment of ``num_envs`` simulations in the trainer's process,
  MuJoCo on the profile's ``imitator.env.num_threads`` threads;
- ``process_fps``: ``--workers`` worker processes of ``num_envs / workers`` simulations each, one
  MuJoCo thread each (atomic shared-memory weight sync after every update);
- ``ray_fps``: the same with Ray actors on a local Ray instance that each Ray run starts and
  stops (``ray_address: null``; its start is in ``startup_seconds``, not in the rates; no Ray
  runs during the other backends' runs: its daemons take CPU). ``null`` when Ray is not
  installed (``pip install -e '.[ray]'``).

A run's rate is the median of its batches' frames/s after the first (collection + GAE +
updates + weight sync; the first batch carries the workers' start); ``*_fps`` is the median
over ``--repeats`` runs, the backends interleaved in a rotating order (the machine is shared:
compare the ratios of one run; ``*_vs_direct_per_repeat`` are the ratios of the runs made side by
side). ``*_collect_vs_direct``: the same comparison of the collection phase alone (seconds per
batch between two updates, direct's over the backend's). ``startup_seconds``: median wall time of a run minus its
batches' time (building the environments, starting and stopping the workers). Also the
seconds per batch of collection and of update for each backend, and the load average.

``warp_parity_max_error``: ``posetriplet.imitator.warp_driver.parity_max_error(steps=50)`` (the
largest qpos difference after 50 control steps of MuJoCo Warp on the CPU against
``mujoco.batch``), run in a subprocess with ``CUDA_VISIBLE_DEVICES=""``; ``null`` with
``warp_parity_note`` saying why when the module or ``mujoco_warp`` is missing or it fails.

    python benchmarks/collector_scaling.py [--profile default] [--batches 8] [--repeats 3] [--workers 2]

Prints one JSON object as the last line.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import json
import os
import subprocess
import sys
import time

os.environ.setdefault("MUJOCO_GL", "disable")

import numpy as np  # noqa: E402
from imitator_throughput import demo_references  # noqa: E402

from posetriplet.config import load_config  # noqa: E402
from posetriplet.imitator.collectors import ImitationEnvFactory  # noqa: E402
from posetriplet.imitator.ppo import BudgetConfig, PretrainConfig, train_ppo  # noqa: E402

BACKENDS = ("direct", "process", "ray")


def warp_parity() -> tuple[float | None, str]:
    """``parity_max_error(steps=50)`` in a CPU-only subprocess, or ``None`` and why not."""
    if importlib.util.find_spec("posetriplet.imitator.warp_driver") is None:
        return None, "posetriplet.imitator.warp_driver does not exist in this tree"
    if importlib.util.find_spec("mujoco_warp") is None:
        return None, "mujoco_warp is not installed"
    code = ("from posetriplet.imitator.warp_driver import parity_max_error; "
            "print(repr(float(parity_max_error(steps=50))))")
    env = dict(os.environ, CUDA_VISIBLE_DEVICES="")
    try:
        done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=900)
    except subprocess.TimeoutExpired:
        return None, "parity_max_error(steps=50) took over 15 minutes"
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ["no output"])[-1]
        return None, f"parity_max_error(steps=50) failed: {last}"
    return float(done.stdout.strip().splitlines()[-1]), "MuJoCo Warp on the CPU against mujoco.batch, 50 control steps"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default="data/deepmimic_h36m17.npz")
    parser.add_argument("--profile", default="default")
    parser.add_argument("--batches", type=int, default=8)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--no-warp", action="store_true", help="skip the Warp parity (emit null)")
    args = parser.parse_args()
    config = load_config(args.profile)
    sim = config.imitator
    humanoid, refs = demo_references(sim, args.data)
    factory = ImitationEnvFactory(refs, sim, humanoid)
    c = config.ppo.collector
    frames_per_batch = c.num_envs * c.steps_per_env

    load_before = os.getloadavg()
    backends = list(BACKENDS)
    ray_version, ray_note = None, None
    try:
        import ray

        ray_version = ray.__version__
    except ImportError:
        backends.remove("ray")
        ray_note = "ray is not installed (pip install -e '.[ray]')"

    runs = {b: [] for b in backends}
    for repeat in range(args.repeats):
        order = backends[repeat % len(backends):] + backends[:repeat % len(backends)]
        for backend in order:
            collector = dataclasses.replace(c, backend=backend, workers=args.workers)
            ppo = dataclasses.replace(config.ppo, collector=collector, pretrain=PretrainConfig(frames=0),
                                      budget=BudgetConfig(total_frames=args.batches * frames_per_batch))
            started = time.perf_counter()
            result = train_ppo(factory, ppo, seed=repeat, device="cpu", progress=False)
            wall = time.perf_counter() - started
            steady = result.history[1:] or result.history
            batch_seconds = sum(sum(h["seconds"].values()) for h in result.history)
            run = {"fps": float(np.median([h["fps"] for h in steady])),
                   "startup_seconds": wall - batch_seconds,
                   "collect_seconds": float(np.median([h["seconds"]["simulation"] + h["seconds"]["policy"]
                                                       for h in steady])),
                   "update_seconds": float(np.median([h["seconds"]["advantage"] + h["seconds"]["update"]
                                                      for h in steady])),
                   "reward": float(np.mean([h["reward"] for h in result.history])), "load": os.getloadavg()[0]}
            runs[backend].append(run)
            print(f"repeat {repeat} {backend}: {run['fps']:.0f} frames/s (collect {run['collect_seconds']:.2f} s, "
                  f"update {run['update_seconds']:.2f} s a batch; startup {run['startup_seconds']:.1f} s; "
                  f"load {run['load']:.1f})", flush=True)
    def median(backend, key):
        return float(np.median([r[key] for r in runs[backend]])) if backend in runs else None

    out = {
        "profile": args.profile, "num_envs": c.num_envs, "steps_per_env": c.steps_per_env,
        "frames_per_batch": frames_per_batch, "batches_per_run": args.batches, "repeats": args.repeats,
        "workers": args.workers, "envs_per_worker": c.num_envs // args.workers,
        "direct_mujoco_threads": sim.env.num_threads, "worker_mujoco_threads": c.threads_per_worker,
        "epochs": config.ppo.optim.epochs, "minibatch_size": config.ppo.optim.minibatch_size,
        "hidden": list(config.ppo.network.hidden),
        **{f"{b}_fps": median(b, "fps") for b in BACKENDS},
    }
    out["process_vs_direct"] = out["process_fps"] / out["direct_fps"]
    out["ray_vs_direct"] = out["ray_fps"] / out["direct_fps"] if out["ray_fps"] else None
    # The same ratio within each repeat (side by side), then its median: less exposed to the load.
    out["process_vs_direct_per_repeat"] = [p["fps"] / d["fps"] for p, d in zip(runs["process"], runs["direct"])]
    if "ray" in runs:
        out["ray_vs_direct_per_repeat"] = [r["fps"] / d["fps"] for r, d in zip(runs["ray"], runs["direct"])]
    # The collection phase alone (policy included), from the same runs: direct's seconds per
    # batch over the backend's, per repeat, then the median.
    for b in ("process", "ray"):
        if b in runs:
            out[f"{b}_collect_vs_direct"] = float(np.median([d["collect_seconds"] / r["collect_seconds"]
                                                             for r, d in zip(runs[b], runs["direct"])]))
    out.update({
        "startup_seconds": {b: median(b, "startup_seconds") for b in backends},
        "collect_seconds_per_batch": {b: median(b, "collect_seconds") for b in backends},
        "update_seconds_per_batch": {b: median(b, "update_seconds") for b in backends},
        "mean_reward": {b: median(b, "reward") for b in backends},
        "runs": runs,
        "ray_version": ray_version, "ray_note": ray_note,
    })
    if args.no_warp:
        out["warp_parity_max_error"], out["warp_parity_note"] = None, "skipped (--no-warp)"
    else:
        out["warp_parity_max_error"], out["warp_parity_note"] = warp_parity()
    out["machine"] = {"cpus": os.cpu_count(), "load_before": load_before, "load_after": os.getloadavg()}
    print(f"direct {out['direct_fps']:.0f}, process {out['process_fps']:.0f} "
          f"({out['process_vs_direct']:.2f}x), ray "
          + (f"{out['ray_fps']:.0f} ({out['ray_vs_direct']:.2f}x)" if out["ray_fps"] else "n/a")
          + f" frames/s with updates; warp parity {out['warp_parity_max_error']}")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
