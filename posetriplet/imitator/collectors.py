"""Where PPO's experience is collected: this process, worker processes, or Ray actors.

``ppo.collector.backend`` picks the engine of TorchRL 0.15's :class:`~torchrl.collectors.Collector`
(its ``backend`` argument); nothing here collects by itself:

- ``direct``: one batched environment of ``num_envs`` simulations stepped in the trainer's own
  process (the default, unchanged);
- ``process``: ``workers`` processes (``backend="process"``, synchronous: every batch is
  ``workers x envs_per_worker x steps_per_env`` frames, concatenated along the environment
  dimension), each stepping its own batched environment on ``threads_per_worker`` MuJoCo threads
  and its own copy of the policy; weights reach them through
  :class:`~torchrl.weight_update.SharedMemWeightSyncScheme` with ``atomic=True`` (TorchRL 0.15's
  default, ``atomic=False``, lets a worker read weights half-way through an optimiser step);
- ``ray``: the same with Ray actors (``backend="ray"``, synchronous), on a running Ray cluster
  (``ray_address: auto``) or on a Ray instance started on this machine (``ray_address: null``);
  weights go through TorchRL's default ``RayWeightSyncScheme``.

The observation normaliser is part of the policy: the actor starts with the
:class:`~torchrl.envs.ObservationNorm` whose ``loc``/``scale`` buffers the trainer sets from its
running statistics, so the weight sync (``TensorDict.from_module``: parameters *and* buffers)
carries the statistics to the workers with the weights; no environment-side transform holds
normalisation state (tested in ``tests/imitator/test_collectors.py``).

Environment factories must be picklable for ``process``/``ray`` (:class:`ImitationEnvFactory`
is, for the imitation task). Worker ``i`` builds ``make_env(envs_per_worker, seed_i)`` with
``seed_i`` from :func:`worker_seeds` (deterministic, different per worker) and seeds its torch
generator (the policy's exploration noise) with the same ``seed_i``.
"""

from __future__ import annotations

import dataclasses
import inspect
from typing import Callable

import numpy as np
import torch

from ..errors import InputError
from .ppo_config import CollectorConfig

SOURCE = "config.ppo.collector"


def worker_seeds(seed: int, workers: int) -> list[int]:
    """Environment and torch seeds of the ``workers`` collection workers of a run seeded ``seed``:
    deterministic, distinct per worker, and unrelated to the trainer's own ``seed``."""
    states = np.random.SeedSequence([int(seed), 0xC011EC7]).spawn(workers)
    return [int(s.generate_state(1)[0] & 0x7FFFFFFF) for s in states]


def _accepts_num_threads(make_env: Callable) -> bool:
    try:
        return "num_threads" in inspect.signature(make_env).parameters
    except (TypeError, ValueError):
        return False


class WorkerEnv:
    """One worker's environment constructor (picklable when ``make_env`` is): seeds the worker's
    torch generator, keeps torch on one thread, builds ``make_env(num_envs, seed)`` (with
    ``num_threads`` when ``make_env`` takes it) and adds the episode statistics transforms."""

    def __init__(self, make_env: Callable, num_envs: int, seed: int, num_threads: int | None = None):
        self.make_env, self.num_envs, self.seed, self.num_threads = make_env, num_envs, seed, num_threads

    def __call__(self):
        from .ppo import training_env

        torch.manual_seed(self.seed)  # this worker's exploration noise
        torch.set_num_threads(1)
        kwargs = {}
        if self.num_threads is not None and _accepts_num_threads(self.make_env):
            kwargs["num_threads"] = self.num_threads
        return training_env(self.make_env(self.num_envs, self.seed, **kwargs))


class ImitationEnvFactory:
    """``make_env(num_envs, seed, num_threads=None)`` of the imitation task that pickles small.

    Holds the references, the imitator config and the humanoid; pickling keeps the humanoid's
    rest pose and config only (it is rebuilt, identically, on the other side). ``num_threads``
    overrides ``config.env.num_threads`` (collection workers run on one MuJoCo thread each).
    """

    def __init__(self, references, config, humanoid=None, mode: str = "train"):
        self.references, self.config, self.mode = references, config, mode
        self._humanoid = humanoid
        self._rest = None if humanoid is None else np.asarray(humanoid.rest)
        self._humanoid_config = config.humanoid if humanoid is None else humanoid.config

    @property
    def humanoid(self):
        if self._humanoid is None:
            from ..humanoid.model import Humanoid

            self._humanoid = Humanoid(self._rest, self._humanoid_config)
        return self._humanoid

    def __getstate__(self):
        state = dict(self.__dict__)
        state["_humanoid"] = None
        return state

    def __call__(self, num_envs: int, seed: int, num_threads: int | None = None):
        from .batched_env import BatchedImitationEnv

        config = self.config
        if num_threads is not None and num_threads != config.env.num_threads:
            config = dataclasses.replace(config, env=dataclasses.replace(config.env, num_threads=num_threads))
        return BatchedImitationEnv(self.references, config, num_envs, seed=seed, humanoid=self.humanoid,
                                   mode=self.mode)


def make_collector(make_env: Callable, local_env, policy, config: CollectorConfig, *, seed: int,
                   frames_per_batch: int, total_frames: int, device, **collector_kwargs):
    """The TorchRL collector of ``config.backend`` (see the module docstring).

    ``local_env`` is the trainer's own (transformed) environment: the ``direct`` backend steps
    it; the others build one environment per worker from ``make_env`` instead. The collector of
    a ``process``/``ray`` backend needs ``update_policy_weights_()`` after each update.
    """
    from torchrl.collectors import Collector

    config.validate()
    common = dict(frames_per_batch=frames_per_batch, total_frames=total_frames, **collector_kwargs)
    if config.backend == "direct":
        return Collector(local_env, policy, env_device=local_env.device, policy_device=device,
                         storing_device=device, auto_register_policy_transforms=False, **common)
    if torch.device(device).type != "cpu":
        raise InputError(f"{SOURCE}.backend", f"{config.backend!r} collection runs the policy on the "
                                              f"workers' CPUs; train on the CPU or use backend 'direct'")
    seeds = worker_seeds(seed, config.workers)
    envs = [WorkerEnv(make_env, config.worker_envs, s, config.threads_per_worker) for s in seeds]
    common.update(env_device="cpu", policy_device="cpu", storing_device="cpu")
    if config.backend == "process":
        from torchrl.weight_update import SharedMemWeightSyncScheme

        return Collector(envs, policy, backend="process", sync=True, cat_results=0,
                         auto_register_policy_transforms=False,
                         weight_sync_schemes={"policy": SharedMemWeightSyncScheme(atomic=True)}, **common)
    ray_init = {"address": config.ray_address, "ignore_reinit_error": True, "log_to_driver": False,
                "include_dashboard": False}
    remote = {"num_cpus": config.ray_cpus_per_worker, "num_gpus": None, "memory": 2 * 1024 ** 3}
    return Collector(envs, policy, backend="ray", sync=True,
                     backend_options={"ray_init_config": ray_init, "remote_configs": remote,
                                      "collector_kwargs": {"auto_register_policy_transforms": False}},
                     **common)


def flatten_workers(batch):
    """A batch of ``(workers, envs, time)`` (the Ray backend stacks its workers) as
    ``(workers * envs, time)``, the layout of the other backends."""
    if batch.ndim > 2:
        batch = batch.reshape(-1, batch.shape[-1])
    return batch
