"""Data-parallel estimator training under torchrun (gloo on the CPU)."""

import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from posetriplet.errors import InputError
from posetriplet.estimator.distributed import Ranks, ranks_from_environment

RUN = Path(__file__).with_name("ddp_tiny_run.py")


def test_each_rank_takes_its_own_slice_of_the_global_batch():
    assert Ranks(0, 2).shard(64, "batch") == slice(0, 32)
    assert Ranks(1, 2).shard(64, "batch") == slice(32, 64)
    assert Ranks().shard(63, "batch") == slice(0, 63)
    with pytest.raises(InputError, match="train.batch_size 63 does not split evenly across 2 processes"):
        Ranks(1, 2).shard(63, "train.batch_size")


def test_one_process_without_torchrun(monkeypatch):
    monkeypatch.delenv("WORLD_SIZE", raising=False)
    assert not ranks_from_environment().distributed
    monkeypatch.setenv("WORLD_SIZE", "2")
    monkeypatch.setenv("RANK", "1")
    monkeypatch.setenv("LOCAL_RANK", "1")
    assert ranks_from_environment() == Ranks(1, 2, 1)


def _run(out: Path, processes: int) -> None:
    env = {k: v for k, v in os.environ.items() if k not in ("WORLD_SIZE", "RANK", "LOCAL_RANK")}
    env["CUDA_VISIBLE_DEVICES"] = ""
    launcher = [sys.executable, "-m", "torch.distributed.run", "--standalone", f"--nproc_per_node={processes}"] \
        if processes > 1 else [sys.executable]
    done = subprocess.run([*launcher, str(RUN), str(out)], env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]


def test_torchrun_matches_one_process_and_keeps_identical_replicas(tmp_path):
    _run(tmp_path / "one", 1)
    _run(tmp_path / "two", 2)
    one = torch.load(tmp_path / "one" / "rank0.pt")
    rank0 = torch.load(tmp_path / "two" / "rank0.pt")
    rank1 = torch.load(tmp_path / "two" / "rank1.pt")
    # Every rank applied the same averaged gradient: the weights are the same to the bit
    # (batch-norm running statistics are per rank; rank 0's are the ones written).
    for name, value in rank0["state"].items():
        if "running" not in name and "num_batches" not in name:
            torch.testing.assert_close(value, rank1["state"][name], rtol=0, atol=0, msg=name)
    assert rank0["losses"] == rank1["losses"]  # logged as the mean over the ranks
    # The same run as one process up to per-rank batch-norm statistics and dropout masks:
    # the stated tolerance is 10 % on each logged loss (measured: at most 6 %, early in the
    # run) and 5 % on held-out P1 (measured: 3 %).
    losses_one, losses_two = one["losses"], rank0["losses"]
    assert len(losses_one) == len(losses_two)
    for a, b in zip(losses_one, losses_two):
        assert abs(a - b) <= 0.10 * a, (losses_one, losses_two)
    p1_one = float((tmp_path / "one" / "p1.txt").read_text())
    p1_two = float((tmp_path / "two" / "p1.txt").read_text())
    assert abs(p1_one - p1_two) <= 0.05 * p1_one, (p1_one, p1_two)
    assert losses_two[-1] < 0.5 * losses_two[0]  # and it trained
