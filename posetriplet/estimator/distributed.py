"""Estimator training on several processes: ``torchrun`` and ``DistributedDataParallel``.

Launch any command that trains the estimator under ``torchrun`` and it trains data-parallel;
without it (no ``WORLD_SIZE`` in the environment, or 1) nothing changes::

    torchrun --standalone --nproc_per_node=2 stages/train.py --profile default --pairs ... --out ...
    torchrun --standalone --nproc_per_node=2 -m posetriplet train-supervised --mocap ... --out ...

- Process group: ``gloo`` on CPU, ``nccl`` on CUDA (each rank on ``cuda:LOCAL_RANK``),
  initialised from torchrun's environment on first use.
- **Same windows as one process.** Every rank draws the whole global batch from the same seeded
  samplers (``train.batch_size``, ``train.unlabeled_batch_size``, the flips, the novel-view
  turns) and trains on its own contiguous slice of it; DDP averages the gradients. With equal
  slices the averaged gradient of a batch-mean loss is the one-process gradient, so a run
  reproduces the one-process run for the same seed and global batch up to what is per rank:
  batch-norm statistics (of the rank's slice: ``SyncBatchNorm`` does not run on CPU), dropout
  masks (seeded per rank, else all ranks would drop the same units), and the per-slice
  normalisation of the reprojection and bone terms. ``tests/estimator/test_distributed.py``
  states the tolerance this gives.
- Replicas stay identical: DDP broadcasts rank 0's weights and batch-norm buffers, every rank
  applies the same averaged gradient, and only rank 0 evaluates, logs and writes outputs.

The global batches must split evenly across the ranks (a one-line error otherwise).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import torch

from ..errors import InputError


@dataclass(frozen=True)
class Ranks:
    """Where this process stands: ``rank`` of ``world_size`` (1: not distributed)."""

    rank: int = 0
    world_size: int = 1
    local_rank: int = 0

    @property
    def distributed(self) -> bool:
        return self.world_size > 1

    @property
    def is_main(self) -> bool:
        return self.rank == 0

    def shard(self, n: int, what: str) -> slice:
        """This rank's contiguous slice of a global batch of ``n``."""
        if n % self.world_size:
            raise InputError(None, f"{what} {n} does not split evenly across {self.world_size} processes")
        size = n // self.world_size
        return slice(self.rank * size, (self.rank + 1) * size)


def ranks_from_environment() -> Ranks:
    """The ranks torchrun set (``RANK``, ``WORLD_SIZE``, ``LOCAL_RANK``), or one process."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return Ranks()
    return Ranks(int(os.environ.get("RANK", "0")), world, int(os.environ.get("LOCAL_RANK", "0")))


def local_device() -> torch.device:
    """This process's device: its own GPU under torchrun when CUDA is present, else the CPU."""
    if torch.cuda.is_available():
        return torch.device(f"cuda:{ranks_from_environment().local_rank}")
    return torch.device("cpu")


def init_process_group() -> Ranks:
    """Join torchrun's process group (once); returns this process's ranks."""
    ranks = ranks_from_environment()
    if ranks.distributed and not torch.distributed.is_initialized():
        backend = "nccl" if torch.cuda.is_available() else "gloo"
        if torch.cuda.is_available():
            torch.cuda.set_device(ranks.local_rank)
        torch.distributed.init_process_group(backend=backend)
    return ranks


def wrap(module: torch.nn.Module, ranks: Ranks) -> torch.nn.Module:
    """``module`` under DistributedDataParallel when distributed, else unchanged."""
    if not ranks.distributed:
        return module
    import warnings

    # The strided form multiplies by a permuted view of each conv weight, so autograd lays its
    # gradient out transposed; DDP copies it into its bucket (one copy per step) and warns.
    warnings.filterwarnings("ignore", message="Grad strides do not match bucket view strides")
    device = next(module.parameters()).device
    ids = [device.index] if device.type == "cuda" else None
    return torch.nn.parallel.DistributedDataParallel(module, device_ids=ids, gradient_as_bucket_view=True)


def mean_across(values: dict[str, float], ranks: Ranks) -> dict[str, float]:
    """Per-rank scalars averaged over the ranks (for the logged losses)."""
    if not ranks.distributed or not values:
        return values
    keys = sorted(values)
    t = torch.tensor([float(values[k]) for k in keys], dtype=torch.float64)
    torch.distributed.all_reduce(t)
    return {k: float(v) / ranks.world_size for k, v in zip(keys, t)}


def any_across(flag: bool, ranks: Ranks) -> bool:
    """True on every rank when ``flag`` is true on any."""
    if not ranks.distributed:
        return flag
    t = torch.tensor([1.0 if flag else 0.0])
    torch.distributed.all_reduce(t, op=torch.distributed.ReduceOp.MAX)
    return bool(t.item() > 0)


def barrier(ranks: Ranks) -> None:
    if ranks.distributed and torch.distributed.is_initialized():
        torch.distributed.barrier()


class WindowForward(torch.nn.Module):
    """The estimator's single-frame form as ``forward``, which is what DDP hooks into."""

    def __init__(self, model):
        super().__init__()
        self.model = model

    def forward(self, slopes):
        return self.model.forward_window(slopes)
