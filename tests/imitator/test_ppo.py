"""PPO machinery on a tiny batched environment: learning, checkpoints, warm start."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from posetriplet.config import to_dict
from posetriplet.errors import InputError
from posetriplet.imitator.checkpoint import load_checkpoint
from posetriplet.imitator.ppo import (BudgetConfig, CollectorConfig, ObservationNormalizer, OptimConfig,
                                      PPOConfig, train_ppo)

from .point_mass import OFFSET, PointMassEnv

CONFIG = PPOConfig(collector=CollectorConfig(num_envs=16, steps_per_env=32),
                   optim=OptimConfig(minibatch_size=256, epochs=4),
                   budget=BudgetConfig(total_frames=10_240))
RUN_CONFIG = {"imitator": {"anything": 1}, "seed": 0}


def make_env(num_envs, seed):
    return PointMassEnv(num_envs, seed)


def frozen(config: PPOConfig, frames: int) -> PPOConfig:
    """The same config with nothing left to learn: zero learning rates, frozen statistics."""
    return dataclasses.replace(
        config, budget=BudgetConfig(total_frames=frames),
        optim=dataclasses.replace(config.optim, actor_lr=0.0, critic_lr=0.0, update_normalizer=False))


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    path = tmp_path_factory.mktemp("ppo") / "policy.pt"
    result = train_ppo(make_env, CONFIG, seed=0, checkpoint_path=path, progress=False, run_config=RUN_CONFIG)
    return result, path


def test_learns_the_task(trained):
    result, _ = trained
    rewards = [h["reward"] for h in result.history]
    assert np.mean(rewards[-3:]) > rewards[0] + 0.25, rewards
    assert result.frames == 10_240 and result.stopped_by == "frames"
    assert all(result.timing[k] > 0 for k in ("simulation", "policy", "advantage", "update"))
    assert np.isfinite([h["loss_critic"] for h in result.history]).all()


def test_normalizer_matches_numpy():
    rng = np.random.default_rng(0)
    data = rng.normal(3.0, [0.5, 2.0, 10.0], size=(1000, 3))
    norm = ObservationNormalizer(3)
    for chunk in np.array_split(data, 7):
        norm.update(torch.tensor(chunk, dtype=torch.float32))
    np.testing.assert_allclose(norm.mean.numpy(), data.mean(0), rtol=1e-5)
    np.testing.assert_allclose(norm.std.numpy(), data.std(0, ddof=1), rtol=1e-5)
    norm.update(torch.tensor([[np.nan, 0.0, 0.0]]))  # non-finite rows are ignored
    assert int(norm.count) == 1000


def test_checkpoint_round_trip(trained):
    result, path = trained
    ckpt = load_checkpoint(path)
    original, loaded = result.model.state_dict(), ckpt.model.state_dict()
    assert original.keys() == loaded.keys()
    for key in original:
        assert torch.equal(original[key].cpu(), loaded[key]), key
    # the normalisation statistics saw every frame, and are stored on their own too
    assert int(ckpt.model.normalizer.count) == 10_240
    assert abs(float(ckpt.model.normalizer.mean[-1]) - OFFSET) < 1.0
    assert torch.equal(torch.load(path, weights_only=False)["obs_norm"]["mean"], ckpt.model.normalizer.mean)
    assert ckpt.ppo == to_dict(CONFIG) and ckpt.config == RUN_CONFIG
    assert ckpt.frames == 10_240 and len(ckpt.history) == len(result.history)
    obs = make_env(16, 5).reset()["observation"]
    assert torch.equal(result.model.act(obs), ckpt.model.act(obs))


def test_warm_start_continues_the_policy(trained, tmp_path):
    result, path = trained
    # nothing to learn: the warm-started policy must be exactly the checkpoint, and as good
    warm = train_ppo(make_env, frozen(CONFIG, 1024), seed=1, init=path, progress=False,
                     checkpoint_path=tmp_path / "warm.pt")
    for key, value in result.model.state_dict().items():
        assert torch.equal(value, warm.model.state_dict()[key]), key
    cold = train_ppo(make_env, frozen(CONFIG, 1024), seed=1, progress=False)
    assert warm.history[-1]["reward"] > cold.history[-1]["reward"] + 0.25
    ckpt = load_checkpoint(tmp_path / "warm.pt")
    assert ckpt.frames == 10_240 + 1024  # the sample count carries across warm starts
    assert len(ckpt.history) == len(result.history) + 2
    assert ckpt.optimizer is not None


def test_same_seed_same_policy():
    config = dataclasses.replace(CONFIG, budget=BudgetConfig(total_frames=1024))
    a = train_ppo(make_env, config, seed=3, progress=False).model.state_dict()
    b = train_ppo(make_env, config, seed=3, progress=False).model.state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_mismatched_or_foreign_checkpoint(trained, tmp_path):
    _, path = trained
    with pytest.raises(InputError, match="observation/action sizes"):
        train_ppo(lambda n, s: _WiderPointMass(n, s), frozen(CONFIG, 512), init=path, progress=False)
    foreign = tmp_path / "foreign.pt"
    torch.save({"weights": torch.zeros(3)}, foreign)
    with pytest.raises(InputError, match="not a posetriplet policy checkpoint"):
        load_checkpoint(foreign)
    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(b"not a torch file")
    with pytest.raises(InputError, match="not a readable policy checkpoint"):
        load_checkpoint(garbage)
    with pytest.raises(InputError, match="no such policy checkpoint"):
        load_checkpoint(tmp_path / "missing.pt")


class _WiderPointMass(PointMassEnv):
    """The point mass with one more observation feature."""

    def __init__(self, num_envs, seed):
        super().__init__(num_envs, seed)
        from torchrl.data import Composite, Unbounded
        self.observation_spec = Composite(observation=Unbounded((num_envs, 8)), shape=(num_envs,))

    def _obs(self):
        return torch.cat([super()._obs(), torch.zeros(self.num_envs, 1)], -1)


def steer_to_target(td):
    """A hand-written controller of the point mass: push towards the target, damp the speed."""
    obs = td["observation"]
    return (2.0 * (obs[:, 4:6] - obs[:, 0:2]) - 3.0 * obs[:, 2:4]).clamp(-1, 1)


def test_cloning_starts_ppo_at_the_controller():
    from posetriplet.imitator.ppo import PretrainConfig

    config = dataclasses.replace(frozen(CONFIG, 512), pretrain=PretrainConfig(frames=4096, epochs=10,
                                                                             minibatch_size=256))
    cloned = train_ppo(make_env, config, seed=0, progress=False, controller=lambda env: steer_to_target)
    assert cloned.pretrain["frames"] >= 4096 and cloned.pretrain["loss_after"] < 0.2 * cloned.pretrain["loss_before"]
    obs = make_env(64, 9).reset()
    np.testing.assert_allclose(cloned.model.act(obs["observation"]), steer_to_target(obs), atol=0.25)
    cold = train_ppo(make_env, frozen(CONFIG, 512), seed=0, progress=False)
    assert cloned.history[-1]["reward"] > cold.history[-1]["reward"] + 0.2


def test_kl_guard_stops_epochs_early():
    config = dataclasses.replace(CONFIG, budget=BudgetConfig(total_frames=1536),
                                 optim=dataclasses.replace(CONFIG.optim, actor_lr=3e-2, target_kl=1e-4))
    result = train_ppo(make_env, config, seed=0, progress=False)
    full = config.optim.epochs * (16 * 32 // config.optim.minibatch_size)
    assert all(h["gradient_steps"] < full for h in result.history)


def test_cloning_on_warm_start_only_when_asked(trained, tmp_path):
    from posetriplet.imitator.ppo import PretrainConfig

    _, path = trained
    pretrain = PretrainConfig(frames=1024, epochs=2, minibatch_size=256)
    kept = train_ppo(make_env, dataclasses.replace(frozen(CONFIG, 512), pretrain=pretrain), seed=0, init=path,
                     progress=False, controller=lambda env: steer_to_target)
    assert kept.pretrain is None  # a warm-started policy is not overwritten by default
    asked = dataclasses.replace(frozen(CONFIG, 512), pretrain=dataclasses.replace(pretrain, on_warm_start=True))
    cloned = train_ppo(make_env, asked, seed=0, init=path, progress=False, controller=lambda env: steer_to_target)
    assert cloned.pretrain is not None and cloned.pretrain["frames"] >= 1024
