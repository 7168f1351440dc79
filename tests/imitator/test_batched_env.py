import numpy as np
import pytest
import torch
from torchrl.envs.utils import check_env_specs

from posetriplet.errors import InputError
from posetriplet.imitator.batched_env import BatchedImitationEnv


@pytest.mark.parametrize("mode, with_refs", [("train", True), ("rollout", True), ("train", False)])
def test_check_env_specs(refs, config, humanoid, mode, with_refs):
    env = BatchedImitationEnv(refs if with_refs else None, config, 4, seed=0, mode=mode, humanoid=humanoid)
    check_env_specs(env)
    assert env.observation_spec["observation"].shape == (4, env.observation_size)
    assert env.action_spec.shape == (4, 35)


def constant(value):
    def policy(td):
        td["action"] = torch.full(td.batch_size + (35,), value)
        return td
    return policy


def test_deterministic_given_seed(refs, config, humanoid):
    def run(seed):
        env = BatchedImitationEnv(refs, config, 3, seed=seed, humanoid=humanoid)
        return env.rollout(20, constant(0.1), break_when_any_done=False)
    a, b, c = run(5), run(5), run(6)
    assert torch.equal(a["next", "observation"], b["next", "observation"])
    assert not torch.equal(a["info", "frame"][:, 0], c["info", "frame"][:, 0]) or \
        not torch.equal(a["info", "sequence"][:, 0], c["info", "sequence"][:, 0])


def test_rollout_mode_plays_every_clip_once_with_fail_safe(refs, config, humanoid):
    env = BatchedImitationEnv(refs, config, 2, seed=0, mode="rollout", humanoid=humanoid)
    # A root wrench pushing down and sideways at full force: the humanoid falls at once.
    steps = sum(len(r) for r in refs)
    roll = env.rollout(steps, constant(-1.0), break_when_any_done=False)
    nxt = roll["next"]
    assert not nxt["terminated"].any()  # terminations never end a rollout episode
    assert env.finished and env.terminations.sum() > 0
    assert int(nxt["info", "fail_safe"].sum()) == int(env.terminations.sum())
    frames = {}
    active = nxt["info", "active"]
    for e in range(2):
        for t in range(steps):
            if active[e, t]:
                frames.setdefault(int(nxt["info", "sequence"][e, t]), []).append(int(nxt["info", "frame"][e, t]))
    # Each clip's frames 1..T-1 appear once, in order (frame 0 is the reset state).
    for s, r in enumerate(refs):
        assert frames[s] == list(range(1, len(r)))
    truncated = nxt["truncated"].reshape(2, -1)
    assert int(truncated.sum()) >= len(refs)
    joints = nxt["info", "joints"]
    assert torch.isfinite(joints).all()
    # A fail-safe frame is the reference state itself.
    e, t = [int(x[0]) for x in torch.nonzero(nxt["info", "fail_safe"], as_tuple=True)]
    s, f = int(nxt["info", "sequence"][e, t]), int(nxt["info", "frame"][e, t])
    assert np.allclose(joints[e, t].numpy(), env.bank.joints[env.bank.index(np.array([s]), np.array([f]))][0], atol=1e-5)


def test_diverging_simulation_is_reset_and_counted(refs, config, humanoid):
    env = BatchedImitationEnv(refs, config, 3, seed=0, humanoid=humanoid)
    td = env.reset()
    td["action"] = torch.zeros(3, 35)
    env._qvel[1, 6:] = 1e9  # blow up env 1
    out = env.step(td)["next"]
    assert out["info", "diverged"].tolist() == [False, True, False]
    assert out["terminated"][1].item() and out["reward"][1].item() == 0.0
    assert torch.isfinite(out["observation"]).all() and torch.isfinite(out["info", "qpos"]).all()
    assert env.num_diverged == 1 and env.diverged.sum() == 1
    env._qpos[2, 3:7] = np.nan  # and a NaN state in env 2
    out = env.step(out.set("action", torch.zeros(3, 35)))["next"]
    assert out["info", "diverged"][2].item() and torch.isfinite(out["observation"]).all()
    assert env.num_diverged == 2


def test_non_finite_actions_are_sanitised(refs, config, humanoid):
    env = BatchedImitationEnv(refs, config, 2, seed=0, humanoid=humanoid)
    td = env.reset()
    td["action"] = torch.full((2, 35), float("nan"))
    out = env.step(td)["next"]
    assert torch.isfinite(out["observation"]).all() and torch.isfinite(out["reward"]).all()


def test_train_mode_resets_only_done_envs(refs, config, humanoid):
    env = BatchedImitationEnv(refs, config, 4, seed=0, humanoid=humanoid)
    roll = env.rollout(60, constant(0.0), break_when_any_done=False)
    done = roll["next", "done"].squeeze(-1)
    steps = roll["info", "frame"]
    # After a done, the env restarts: its frame index does not simply continue.
    e, t = [int(x[0]) for x in torch.nonzero(done[:, :-1], as_tuple=True)]
    assert steps[e, t + 1] != steps[e, t] + 1 or roll["info", "sequence"][e, t + 1] != roll["info", "sequence"][e, t]


def test_round0_follows_random_paths(config, humanoid):
    env = BatchedImitationEnv(None, config, 2, seed=0, humanoid=humanoid)
    td = env.reset()
    assert (td["info", "sequence"] == -1).all()
    obs = td["observation"]
    assert (obs[:, -1] == 0).all()  # no reference pose
    paths = env.bank.qpos[env.bank.seq_start, :2].copy(), env.bank.qpos[env.bank.seq_start + 30, :2].copy()
    assert not np.allclose(paths[1][0], paths[1][1])  # different paths per env
    with pytest.raises(InputError, match="rollout mode"):
        BatchedImitationEnv(None, config, 2, seed=0, mode="rollout", humanoid=humanoid)


def test_mirrored_training_adds_each_clips_mirror_to_training_only(refs, config, humanoid):
    import dataclasses

    mirrored = dataclasses.replace(config, env=dataclasses.replace(config.env, mirrored_training=True))
    train = BatchedImitationEnv(refs, mirrored, 2, seed=0, mode="train", humanoid=humanoid)
    assert train.bank.names == [r.name for r in refs] + [f"{r.name}~mirrored" for r in refs]
    assert train.bank.seq_length.sum() == 2 * sum(len(r) for r in refs)
    # Episodes start on the mirrors too.
    starts = train.task.sample_start(np.random.default_rng(0), 400, config.env.max_episode_steps)[0]
    assert set(starts) == set(range(2 * len(refs)))
    rollout = BatchedImitationEnv(refs, mirrored, 2, seed=0, mode="rollout", humanoid=humanoid)
    assert rollout.bank.names == [r.name for r in refs]
    plain = BatchedImitationEnv(refs, config, 2, seed=0, mode="train", humanoid=humanoid)
    assert plain.bank.names == [r.name for r in refs]
