"""Collector backends (``ppo.collector.backend``): config errors, picklable factories, weight sync
after an update reaching the workers, and the same training run on every backend."""

from __future__ import annotations

import copy
import dataclasses
import pickle

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from posetriplet.config import load_config
from posetriplet.errors import InputError
from posetriplet.imitator.collectors import ImitationEnvFactory, flatten_workers, make_collector, worker_seeds
from posetriplet.imitator.ppo import (BudgetConfig, CollectorConfig, NetworkConfig, build_actor_critic, train_ppo,
                                      training_env)


@pytest.mark.parametrize("changes, field, words", [
    ({"backend": "gpu"}, "backend", "unknown backend 'gpu'; known: direct, process, ray"),
    ({"backend": "process", "workers": 0}, "workers", "must be at least 1"),
    ({"backend": "ray", "num_envs": 7, "workers": 2}, "num_envs", "cannot be split evenly over 2 workers"),
    ({"backend": "process", "envs_per_worker": -1}, "envs_per_worker", "must be 0"),
    ({"backend": "process", "threads_per_worker": 0}, "threads_per_worker", "at least 1"),
])
def test_bad_config_is_a_one_line_error(changes, field, words):
    config = dataclasses.replace(CollectorConfig(), **changes)
    with pytest.raises(InputError) as error:
        config.validate()
    message = str(error.value)
    assert "\n" not in message and message.startswith(f"config.ppo.collector.{field}: ") and words in message
    # train_ppo refuses it before building anything.
    ppo = dataclasses.replace(load_config("smoke").ppo, collector=config)
    with pytest.raises(InputError, match=field):
        train_ppo(lambda n, s: pytest.fail("built an environment"), ppo, progress=False)


def test_ray_backend_without_ray_says_how_to_install(monkeypatch):
    import posetriplet.imitator.ppo_config as ppo_config

    real = ppo_config.importlib.util.find_spec
    monkeypatch.setattr(ppo_config.importlib.util, "find_spec", lambda name, *a: None if name == "ray" else real(name, *a))
    with pytest.raises(InputError, match=r"^config.ppo.collector.backend: 'ray' needs Ray: pip install 'posetriplet\[ray\]'$"):
        CollectorConfig(backend="ray").validate()


def test_split_of_the_batch():
    assert CollectorConfig(num_envs=64, backend="process", workers=2).worker_envs == 32
    assert CollectorConfig(num_envs=64, backend="process", workers=2, envs_per_worker=8).worker_envs == 8
    CollectorConfig(num_envs=7, workers=2).validate()  # direct ignores the workers


def test_worker_seeds_are_deterministic_and_distinct():
    assert worker_seeds(0, 4) == worker_seeds(0, 4)
    assert len(set(worker_seeds(0, 4) + worker_seeds(1, 4))) == 8
    assert worker_seeds(0, 2) == worker_seeds(0, 4)[:2]


def test_factory_pickles_small_and_builds_the_same_env(refs, config, humanoid):
    factory = ImitationEnvFactory(refs, config, humanoid)
    data = pickle.dumps(factory)
    assert len(data) < 200_000  # the humanoid is rebuilt, not pickled with its MJCF
    copied = pickle.loads(data)
    one_thread = copied(2, 3, num_threads=1)
    assert one_thread.config.env.num_threads == 1 and factory(2, 3).config is config
    assert torch.equal(factory(2, 3).reset()["observation"], one_thread.reset()["observation"])


# --- weight sync -----------------------------------------------------------------------------

def _loc(model, observation):
    """The Gaussian mean the actor computes for ``observation`` (normaliser included)."""
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        return model.actor(TensorDict(observation=observation, batch_size=observation.shape[:-1]))["loc"]


def check_weight_sync(backend, refs, config, humanoid):
    """Workers act with the trainer's weights and normaliser at the start and after an update."""
    factory = ImitationEnvFactory(refs, config, humanoid)
    local = training_env(factory(4, 0))
    model = build_actor_critic(local.observation_spec["observation"].shape[-1], local.action_spec.shape[-1],
                               NetworkConfig(hidden=(16,)))
    collectors = CollectorConfig(num_envs=4, steps_per_env=4, backend=backend, workers=2)
    collector = make_collector(factory, local, model.actor, collectors, seed=0, frames_per_batch=16,
                               total_frames=32, device="cpu", exploration_type=ExplorationType.RANDOM)
    try:
        collector.update_policy_weights_()
        batches = iter(collector)
        first = flatten_workers(next(batches))
        assert first.shape == (4, 4)
        torch.testing.assert_close(first["loc"], _loc(model, first["observation"]), rtol=0, atol=1e-5)
        before = copy.deepcopy(model)
        with torch.no_grad():  # an "update": new weights and new observation statistics
            for p in model.actor_net.parameters():
                p.add_(0.3 * torch.randn_like(p))
        model.update_normalization(first["observation"].reshape(-1, first["observation"].shape[-1]))
        assert not torch.equal(model.observation_norm.loc, before.observation_norm.loc)
        collector.update_policy_weights_()
        second = flatten_workers(next(batches))
        observation = second["observation"]
        torch.testing.assert_close(second["loc"], _loc(model, observation), rtol=0, atol=1e-5)
        assert (second["loc"] - _loc(before, observation)).abs().max() > 1e-2
        # Each worker its own seed: different clips and start frames, different exploration noise.
        halves = second["observation"][:2], second["observation"][2:]
        assert not torch.equal(*halves)
    finally:
        collector.shutdown()


def test_weight_sync_reaches_process_workers(refs, config, humanoid):
    check_weight_sync("process", refs, config, humanoid)


@pytest.fixture(scope="module")
def local_ray(tmp_path_factory):
    """One local Ray instance for this module's tests (Ray writes an auth token under the home
    folder: a temporary one here)."""
    ray = pytest.importorskip("ray")
    home = tmp_path_factory.mktemp("home")
    patch = pytest.MonkeyPatch()
    patch.setenv("HOME", str(home))
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()
    patch.undo()


def test_weight_sync_reaches_ray_workers(local_ray, refs, config, humanoid):
    check_weight_sync("ray", refs, config, humanoid)


# --- the same training on every backend ------------------------------------------------------

def test_every_backend_trains_the_same_task_alike(local_ray, refs, humanoid):
    """The smoke profile's imitation task, 6 batches of 128 frames after cloning: ``process`` and
    ``ray`` (the same worker seeds) give the same reward curve; ``direct`` (one environment, other
    seeds) one whose mean is within 3 standard errors (from the batches' spread) of theirs."""
    from posetriplet.imitator.imitate import baseline_controller

    # (the plain environment, so that the controller is cloned first, as this test's title says)
    smoke = load_config("smoke", {"imitator": {"env": {"base_controller": False, "root_force_scale": 1.5},
                                               "controller": {"leg_support": 0.0, "implicit_yaw_damping": False}}})
    factory = ImitationEnvFactory(refs, smoke.imitator, humanoid)
    ppo = dataclasses.replace(smoke.ppo, budget=BudgetConfig(total_frames=6 * 128))

    def curve(backend):
        config = dataclasses.replace(ppo, collector=dataclasses.replace(ppo.collector, backend=backend, workers=2))
        result = train_ppo(factory, config, seed=0, progress=False, controller=baseline_controller)
        assert result.frames == 6 * 128 and result.pretrain is not None
        return np.array([h["reward"] for h in result.history])

    direct, process, ray = curve("direct"), curve("process"), curve("ray")
    np.testing.assert_allclose(ray, process, atol=1e-5)
    standard_error = np.sqrt(direct.var(ddof=1) / len(direct) + process.var(ddof=1) / len(process))
    assert abs(process.mean() - direct.mean()) <= 3 * standard_error, (direct, process)
