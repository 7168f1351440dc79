"""Estimator throughput on this machine: training and inference frames/s, multiply-adds per
frame, inference as a fraction of the measured dense ``torch.mm`` rate, training memory peak.

    python benchmarks/estimator_throughput.py [--threads N] [--repeats 5]

For every model size (the default profile's width 256 / receptive field 27, and width 1024
at receptive fields 27 and 243) the script alternates, ``repeats`` times, a dense matmul
measurement and the model measurements, so that a load spike from other users hits both;
it reports medians. Inference runs the full-sequence (dilated) form on a batch of long
sequences without test-time flip (flip doubles the work: half the frames/s). Training runs
the single-frame (strided) form at the default batch size, forward + backward + Adam, with
and without drawing fresh projected windows (the sampler's cost is part of real training).
Memory peak is measured in a fresh process: its peak resident set (``VmHWM``, reset
before training) during five training steps at the default batch size, and that minus
the resident set before training (model, optimiser state and activations).

The last line printed is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from posetriplet.config import load_config  # noqa: E402
from posetriplet.estimator.config import EstimatorConfig  # noqa: E402
from posetriplet.estimator.model import TemporalModel  # noqa: E402
from posetriplet.formats.demo import load_demo_mocap, split_demo  # noqa: E402
from posetriplet.projector.heuristic import ProjectedWindowSampler  # noqa: E402


def median_time(fn, repeats: int = 3) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def mm_rate(n: int = 2048) -> float:
    """Dense single-precision matmul rate, GFLOP/s."""
    a, b = torch.randn(n, n), torch.randn(n, n)
    a @ b
    return 2 * n ** 3 / median_time(lambda: a @ b) / 1e9


def _proc_status(key: str) -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(key):
            return int(line.split()[1]) * 1024
    return -1


def reset_peak_rss() -> bool:
    try:
        Path("/proc/self/clear_refs").write_text("5")
        return True
    except OSError:
        return False


def measure(config: EstimatorConfig, batch_size: int, sequences: int, frames: int, repeats: int,
            sampler: ProjectedWindowSampler | None, train: bool) -> dict:
    torch.manual_seed(0)
    model = TemporalModel(config)
    rf = model.receptive_field
    x_inf = torch.randn(sequences, frames + rf - 1, 17, 2) * 0.1
    x_win = torch.randn(batch_size, rf, 17, 2) * 0.1
    y_win = torch.randn(batch_size, 17, 3)
    opt = torch.optim.Adam(model.parameters(), amsgrad=True)

    @torch.no_grad()
    def infer():
        model.eval()
        model(x_inf)

    def step(x, y):
        model.train()
        pose, root = model.forward_window(x)
        loss = (pose - y).square().mean() + root.square().mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()

    def sampled_step():
        s, p = sampler.sample(batch_size)
        step(torch.from_numpy(s), torch.from_numpy(p))

    infer()
    if train:
        step(x_win, y_win)
    rows = {"mm": [], "infer": [], "train": [], "train_sampled": []}
    for _ in range(repeats):
        rows["mm"].append(mm_rate())
        rows["infer"].append(sequences * frames / median_time(infer, 1))
        if train:
            rows["train"].append(batch_size / median_time(lambda: step(x_win, y_win), 3))
            if sampler is not None:
                rows["train_sampled"].append(batch_size / median_time(sampled_step, 3))
    med = {k: float(np.median(v)) for k, v in rows.items() if v}
    macs = model.macs_per_frame()
    out = {
        "channels": config.channels, "receptive_field": rf, "parameters": sum(p.numel() for p in model.parameters()),
        "macs_per_frame": macs, "macs_per_training_window": model.macs_per_window(),
        "mm_gflops": med["mm"],
        "inference_frames_per_s": med["infer"],
        "inference_gflops": 2 * macs * med["infer"] / 1e9,
        "inference_fraction_of_mm": 2 * macs * med["infer"] / 1e9 / med["mm"],
        "inference_batch": [sequences, frames],
    }
    if train:
        # forward + backward ~ 3x the forward multiply-adds of the strided form
        out.update({
            "train_batch_size": batch_size,
            "train_frames_per_s": med["train"],
            "train_gflops": 3 * 2 * model.macs_per_window() * med["train"] / 1e9,
            "train_fraction_of_mm": 3 * 2 * model.macs_per_window() * med["train"] / 1e9 / med["mm"],
        })
        if "train_sampled" in med:
            out["train_frames_per_s_with_sampler"] = med["train_sampled"]
    return out


def training_memory(config: EstimatorConfig, batch_size: int, sampler) -> dict:
    torch.manual_seed(0)
    model = TemporalModel(config)
    opt = torch.optim.Adam(model.parameters(), amsgrad=True)
    before = _proc_status("VmRSS")
    if not reset_peak_rss():
        return {"train_memory_peak_bytes": None}
    for _ in range(5):
        s, p = sampler.sample(batch_size)
        pose, root = model.forward_window(torch.from_numpy(s))
        loss = (pose - torch.from_numpy(p)).square().mean() + root.square().mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
    peak = _proc_status("VmHWM")
    return {"train_memory_peak_rss_bytes": peak, "train_memory_increase_bytes": peak - before,
            "rss_before_training_bytes": before}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--threads", type=int, default=0, help="torch CPU threads (0 = torch's default)")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--frames", type=int, default=4096, help="frames per inference sequence")
    p.add_argument("--sequences", type=int, default=8, help="sequences per inference batch")
    p.add_argument("--memory-only", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    config = load_config("default")
    batch = config.train.batch_size
    train_clips, _ = split_demo(load_demo_mocap())
    if args.memory_only:  # a fresh process, so the peak is training's and not an earlier model's
        sampler = ProjectedWindowSampler.from_motion(train_clips, config.estimator.receptive_field, seed=0)
        print(json.dumps(training_memory(config.estimator, batch, sampler)))
        return
    load_before = os.getloadavg()
    start = time.perf_counter()
    results = {}
    sizes = {
        "default": config.estimator,
        "w1024_rf27": EstimatorConfig(channels=1024, filter_widths=(3, 3, 3)),
        "paper_w1024_rf243": load_config("paper").estimator,
    }
    for name, est in sizes.items():
        sampler = ProjectedWindowSampler.from_motion(train_clips, est.receptive_field, seed=0)
        big = name == "paper_w1024_rf243"
        # The RF-243 net at 4096 frames x 8 sequences needs ~1 GB of activations; use fewer.
        results[name] = measure(est, batch, 2 if big else args.sequences, args.frames,
                                max(2, args.repeats // 2) if big else args.repeats, sampler, train=not big)
        print(name, json.dumps({k: round(v, 3) if isinstance(v, float) else v for k, v in results[name].items()}),
              flush=True)
    import subprocess

    memory = subprocess.run([sys.executable, __file__, "--memory-only", "--threads", str(torch.get_num_threads())],
                            capture_output=True, text=True, check=True)
    results["default"].update(json.loads(memory.stdout.strip().splitlines()[-1]))
    out = {
        "benchmark": "estimator_throughput",
        "threads": torch.get_num_threads(),
        "cpu_count": os.cpu_count(),
        "load_average_before": load_before,
        "load_average_after": os.getloadavg(),
        "seconds": time.perf_counter() - start,
        "models": results,
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
