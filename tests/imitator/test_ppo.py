"""PPO machinery on a tiny batched environment: learning, checkpoints, warm start."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from posetriplet.config import to_dict
from posetriplet.errors import InputError
from posetriplet.imitator.checkpoint import load_checkpoint
from posetriplet.imitator.ppo import (MIN_STD, BudgetConfig, CollectorConfig, NetworkConfig, OptimConfig, PPOConfig,
                                      build_actor_critic, train_ppo, training_env)

from .point_mass import OFFSET, PaddedPointMassEnv, PointMassEnv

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
    data = rng.normal(3.0, [0.5, 2.0, 10.0, 1e-4], size=(1000, 4))
    model = build_actor_critic(4, 2, NetworkConfig(hidden=(8,)))
    x = torch.tensor(data[:3], dtype=torch.float32)
    assert torch.equal(model.normalize(x), x)  # identity before any statistics
    for chunk in np.array_split(data, 7):
        model.update_normalization(torch.tensor(chunk, dtype=torch.float32))
    model.update_normalization(torch.tensor([[np.nan, 0.0, 0.0, 0.0]]))  # non-finite rows are skipped
    assert model.observations_seen == 1000
    mean, std = data.mean(0), np.maximum(data.std(0), MIN_STD)  # a constant feature is not blown up
    np.testing.assert_allclose(model.observation_norm.loc.numpy(), mean, rtol=1e-5)
    np.testing.assert_allclose(model.observation_norm.scale.numpy(), std, rtol=1e-4)
    np.testing.assert_allclose(model.normalize(torch.tensor(data[:5], dtype=torch.float32)).numpy(),
                               (data[:5] - mean) / std, rtol=1e-4, atol=1e-4)


def test_training_env_reports_episode_returns_and_lengths():
    env = training_env(PointMassEnv(4, seed=0, max_steps=5))
    roll = env.rollout(12, lambda td: td.set("action", torch.zeros(4, 2)), break_when_any_done=False)
    nxt = roll["next"]
    assert nxt["step_count"][:, 4].squeeze(-1).tolist() == [5] * 4 and nxt["done"][:, 4].all()
    np.testing.assert_allclose(nxt["episode_reward"][:, 4, 0], nxt["reward"][:, :5, 0].sum(1), rtol=1e-6)
    assert nxt["step_count"][:, 5].squeeze(-1).tolist() == [1] * 4  # a new episode counts from 1


def test_checkpoint_round_trip(trained):
    result, path = trained
    ckpt = load_checkpoint(path)
    original, loaded = result.model.state_dict(), ckpt.model.state_dict()
    assert original.keys() == loaded.keys()
    for key in original:
        assert torch.equal(original[key].cpu(), loaded[key]), key
    # the normalisation statistics saw every frame, and are stored on their own too
    assert ckpt.model.observations_seen == 10_240 and int(ckpt.model.normalizer.count) == 10_240
    assert abs(float(ckpt.model.normalizer.mean[-1]) - OFFSET) < 1.0
    assert abs(float(ckpt.model.observation_norm.loc[-1]) - OFFSET) < 1.0
    raw = torch.load(path, weights_only=False)["obs_norm"]
    assert torch.equal(raw["loc"], ckpt.model.observation_norm.loc)
    assert torch.equal(raw["scale"], ckpt.model.observation_norm.scale)
    assert torch.equal(raw["mean"], ckpt.model.normalizer.mean) and int(raw["count"]) == 10_240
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
    assert ckpt.model.observations_seen == result.model.observations_seen  # frozen


def test_warm_start_continues_the_statistics(trained):
    result, path = trained
    before = result.model.observations_seen
    config = dataclasses.replace(frozen(CONFIG, 1024), optim=dataclasses.replace(
        CONFIG.optim, actor_lr=0.0, critic_lr=0.0, update_normalizer=True))
    warm = train_ppo(make_env, config, seed=1, init=path, progress=False)
    assert warm.model.observations_seen == before + 1024
    assert abs(float(warm.model.observation_norm.loc[-1]) - OFFSET) < 1.0


def test_version_1_checkpoint_acts_as_it_did(tmp_path):
    # Written by the hand-written-normaliser trainer (version 1) with its actions on 4 observations.
    from pathlib import Path
    data = Path(__file__).parent / "data"
    expected = torch.load(data / "ppo_v1_expected.pt", weights_only=False)
    ckpt = load_checkpoint(data / "ppo_v1.pt")
    # (to the difference between its sample std and RunningValueNorm's population std, 1/(2n))
    assert torch.allclose(ckpt.model.act(expected["obs"]), expected["act"], atol=1e-4)
    assert ckpt.model.observations_seen == int(expected["count"])
    np.testing.assert_allclose(ckpt.model.normalizer.mean, expected["mean"].float(), rtol=1e-6)
    config = PPOConfig(collector=CollectorConfig(num_envs=8, steps_per_env=16),
                       optim=OptimConfig(minibatch_size=64, epochs=1), budget=BudgetConfig(total_frames=128))
    warm = train_ppo(make_env, config, seed=0, init=data / "ppo_v1.pt", progress=False,
                     checkpoint_path=tmp_path / "v2.pt")
    assert warm.model.observations_seen == int(expected["count"]) + 128
    assert load_checkpoint(tmp_path / "v2.pt").frames == ckpt.frames + 128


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


def test_update_threads_apply_to_the_update_only(monkeypatch):
    import posetriplet.imitator.ppo as ppo_module

    seen = {"collection": set(), "update": set()}
    step = PointMassEnv._step

    def counting_step(self, td):
        seen["collection"].add(torch.get_num_threads())
        return step(self, td)

    build = ppo_module._loss_module

    def counting_loss_module(model, loss):
        ppo, gae = build(model, loss)
        forward = ppo.forward

        def counted(td):
            seen["update"].add(torch.get_num_threads())
            return forward(td)
        ppo.forward = counted
        return ppo, gae

    monkeypatch.setattr(PointMassEnv, "_step", counting_step)
    monkeypatch.setattr(ppo_module, "_loss_module", counting_loss_module)
    before = torch.get_num_threads()
    config = dataclasses.replace(CONFIG, budget=BudgetConfig(total_frames=1536), torch_threads=1, update_threads=2)
    train_ppo(make_env, config, seed=0, progress=False)
    assert seen == {"collection": {1}, "update": {2}}
    assert torch.get_num_threads() == before


def _pull(make, path, field, penalty):
    """``penalty`` of the policy warm-started from ``path`` and trained 2,048 more frames with the
    loss term ``field`` at 0 and at 30 (on observations of ``make``), and the two runs."""
    from posetriplet.imitator.ppo import LossConfig

    obs = make(256, 5).reset()["observation"]
    runs = {}
    for coeff in (0.0, 30.0):
        config = dataclasses.replace(CONFIG, budget=BudgetConfig(total_frames=2048), loss=LossConfig(**{field: coeff}))
        runs[coeff] = train_ppo(make, config, seed=0, init=path, progress=False)
    with torch.no_grad():
        plain, pulled = (float(penalty(runs[c].model, obs)) for c in (0.0, 30.0))
    return plain, pulled, runs


def test_the_residual_wrench_term_pulls_the_policys_mean_wrench_towards_zero(trained):
    from posetriplet.imitator.ppo import LossConfig, residual_wrench_penalty

    # The point mass's two action dimensions fall inside the last NUM_ROOT_ACTIONS (the wrench), so the term
    # weighs the whole action here: steering to the target and the pull towards zero compete.
    _, path = trained
    plain, pulled, runs = _pull(make_env, path, "residual_wrench_coeff", residual_wrench_penalty)
    assert pulled < 0.7 * plain, (plain, pulled)
    new = 2048 // (16 * 32)  # the batches of this run (the history continues the checkpoint's)
    assert all(h["loss_residual_wrench"] > 0 for h in runs[30.0].history[-new:])
    assert "loss_residual_wrench" not in runs[0.0].history[-1]
    with pytest.raises(InputError, match="residual_wrench_coeff"):
        LossConfig(residual_wrench_coeff=-1.0)


def test_the_residual_terms_read_the_losss_own_actor_forward(monkeypatch, trained):
    from posetriplet.imitator import ppo as ppo_module
    from posetriplet.imitator.ppo import LossConfig

    # The terms' gradient comes from the policy means the PPO loss already computed: the actor
    # runs once per minibatch, and each term equals a second forward's (the fallback) on them.
    _, path = trained
    seen = {"hooked": [], "recomputed": 0}
    wrench_of = ppo_module.wrench_penalty_of
    mean_action = ppo_module._mean_action

    def recorded(loc):
        value = wrench_of(loc)
        seen["hooked"].append(float(value.detach()))
        return value

    def recomputed(model, observation):
        seen["recomputed"] += 1
        return mean_action(model, observation)

    monkeypatch.setattr(ppo_module, "wrench_penalty_of", recorded)
    monkeypatch.setattr(ppo_module, "_mean_action", recomputed)
    config = dataclasses.replace(CONFIG, budget=BudgetConfig(total_frames=1024),
                                 loss=LossConfig(residual_wrench_coeff=1.0, residual_joint_coeff=1.0))
    result = train_ppo(make_env, config, seed=0, init=path, progress=False)
    assert seen["hooked"] and seen["recomputed"] == 0
    assert not result.model.actor_net._forward_hooks  # removed after the update
    means = ppo_module._ActorMeans(result.model)
    obs = make_env(64, 3).reset()["observation"]
    result.model.act(obs)
    loc = means.take()
    means.remove()
    assert loc is not None and means.take() is None
    assert torch.allclose(wrench_of(loc), ppo_module.residual_wrench_penalty(result.model, obs))


def test_the_joint_and_wrench_terms_weigh_their_own_action_dimensions():
    from posetriplet.imitator.ppo import joint_penalty_of, wrench_penalty_of
    from posetriplet.imitator.task import NUM_ROOT_ACTIONS

    joints, wrench = torch.full((4, 29), 0.5), torch.full((4, NUM_ROOT_ACTIONS), -2.0)
    wrench[:, 0] = 0.0
    loc = torch.cat([joints, wrench], -1)
    assert float(joint_penalty_of(loc)) == pytest.approx(0.25)
    assert float(wrench_penalty_of(loc)) == pytest.approx(4.0 * (NUM_ROOT_ACTIONS - 1) / NUM_ROOT_ACTIONS)
    # An action of the wrench alone (the point mass's two dimensions) has no joints to pull.
    assert float(joint_penalty_of(torch.ones(3, 2))) == 0.0


def test_the_residual_joint_term_pulls_the_policys_mean_joints_towards_zero(tmp_path):
    from posetriplet.imitator.ppo import LossConfig, residual_joint_penalty

    # The padded point mass steers with its two "joints"; its six "wrench" dimensions do nothing.
    def padded(num_envs, seed):
        return PaddedPointMassEnv(num_envs, seed)

    path = tmp_path / "policy.pt"
    train_ppo(padded, CONFIG, seed=0, checkpoint_path=path, progress=False, run_config=RUN_CONFIG)
    plain, pulled, runs = _pull(padded, path, "residual_joint_coeff", residual_joint_penalty)
    assert pulled < 0.7 * plain, (plain, pulled)
    new = 2048 // (16 * 32)
    assert all(h["loss_residual_joint"] > 0 for h in runs[30.0].history[-new:])
    assert "loss_residual_joint" not in runs[0.0].history[-1]
    with pytest.raises(InputError, match="residual_joint_coeff"):
        LossConfig(residual_joint_coeff=-1.0)


def test_weight_averaging_returns_the_mean_of_the_last_batches_weights(tmp_path):
    # Averaging does not change the training itself: the runs stopped after 5-8 batches are the
    # averaged run's own last four weights, and it returns (and saves) their mean.
    def run(batches, share=0.0, path=None):
        config = dataclasses.replace(CONFIG, budget=BudgetConfig(total_frames=batches * 16 * 32),
                                     optim=dataclasses.replace(CONFIG.optim, weight_averaging=share))
        return train_ppo(make_env, config, seed=0, progress=False, checkpoint_path=path)

    lasts = [run(n).model for n in (5, 6, 7, 8)]
    averaged = run(8, 0.5, tmp_path / "policy.pt")
    assert [h.get("averaged_batches") for h in averaged.history] == [None] * 4 + [1, 2, 3, 4]
    for name, value in averaged.model.named_parameters():
        expected = torch.stack([dict(m.named_parameters())[name] for m in lasts]).mean(0)
        torch.testing.assert_close(value, expected, rtol=1e-5, atol=1e-6)
        assert not torch.equal(value, dict(lasts[-1].named_parameters())[name])
    # The observation statistics are the last run's, and the checkpoint holds the averaged weights.
    assert torch.equal(averaged.model.observation_norm.loc, lasts[-1].observation_norm.loc)
    saved = load_checkpoint(tmp_path / "policy.pt").model
    for name, value in saved.named_parameters():
        assert torch.equal(value, dict(averaged.model.named_parameters())[name])
    with pytest.raises(InputError, match="weight_averaging"):
        OptimConfig(weight_averaging=1.0)
