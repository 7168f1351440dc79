"""PPO earns its keep: on clips it never trained on, the policy it learns on top of the
no-learning controller tracks better than the controller, at no more force and with no more
terminations (the default profile's imitator, on a small budget)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from posetriplet.config import load_config
from posetriplet.humanoid.retarget import reference_from_joints
from posetriplet.imitator.batched_env import BatchedImitationEnv
from posetriplet.imitator.ppo import train_ppo
from posetriplet.imitator.rollout import policy_of, rollout_references

HELD_OUT = ("walker_turn_right1", "punch", "dance_b")
#: PPO frames of the test: about a minute on the 2-core machine (at 61,440 the policy gained only
#: 0.977x over the controller once the retargeting was made continuous; at 122,880 only 0.996x
#: once the controller fed the body's angular momentum forward; docs/imitator.md).
FRAMES = 245_760


def _references(demo, humanoid, names):
    return [reference_from_joints(*demo[n], humanoid, 30.0, n) for n in names]


def _train(demo, humanoid, actor_lr=None):
    config = load_config("default", {"ppo": {"budget": {"total_frames": FRAMES}}})
    sim, ppo = config.imitator, config.ppo
    assert sim.env.base_controller and sim.controller.leg_support > 0  # what the pipeline uses
    if actor_lr is not None:
        ppo = dataclasses.replace(ppo, optim=dataclasses.replace(ppo.optim, actor_lr=actor_lr, critic_lr=actor_lr,
                                                                 update_normalizer=False))
    train = _references(demo, humanoid, [n for n in demo if n not in HELD_OUT])
    result = train_ppo(lambda n, s: BatchedImitationEnv(train, sim, n, seed=s, humanoid=humanoid, mode="train"),
                       ppo, seed=0, progress=False)
    return sim, result.model.eval()


def _play(policy, sim, refs, humanoid):
    return rollout_references(policy, refs, sim, humanoid=humanoid, num_envs=len(refs), progress=False).summary


@pytest.fixture(scope="module")
def trained(demo, humanoid):
    return _train(demo, humanoid)


def test_ppo_beats_the_controller_on_clips_it_never_saw(trained, demo, humanoid):
    sim, model = trained
    held = _references(demo, humanoid, HELD_OUT)
    # A zero action on the residual environment is the controller itself.
    zero = lambda td: torch.zeros(td.shape[0], humanoid.num_hinges + 6)  # noqa: E731
    controller, learned = _play(zero, sim, held, humanoid), _play(policy_of(model), sim, held, humanoid)
    assert learned["tracking_mpjpe_root_relative"] < 0.97 * controller["tracking_mpjpe_root_relative"]
    assert learned["terminations"] <= controller["terminations"]
    assert learned["residual_force_body_weights"] <= controller["residual_force_body_weights"]
    assert np.isfinite(learned["tracking_mpjpe"])
