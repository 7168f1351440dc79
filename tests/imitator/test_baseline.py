import numpy as np
import torch

from posetriplet.imitator.baseline import BaselinePolicy
from posetriplet.imitator.batched_env import BatchedImitationEnv


def track(env, policy, steps):
    with torch.no_grad():
        roll = env.rollout(steps, policy, break_when_any_done=False)
    nxt = roll["next"]
    seq, frame = nxt["info", "sequence"].numpy(), nxt["info", "frame"].numpy()
    err = np.linalg.norm(nxt["info", "joints"].numpy() - env.bank.joints[env.bank.index(seq, frame)], axis=-1)
    return float(err.mean()), int(env.terminations.sum())


def test_baseline_tracks_walk_and_beats_pd_alone(refs, config, humanoid):
    walk = [refs[0]]
    steps = len(walk[0]) - 1
    env = BatchedImitationEnv(walk, config, 1, seed=0, mode="rollout", humanoid=humanoid)
    baseline = BaselinePolicy(env.task)
    err, terminations = track(env, baseline, steps)
    assert err < 0.04 and terminations == 0

    def pd_only(td):
        baseline(td)["action"].zero_()
        return td
    env = BatchedImitationEnv(walk, config, 1, seed=0, mode="rollout", humanoid=humanoid)
    err_pd, terminations_pd = track(env, pd_only, steps)
    assert err_pd > 3 * err or terminations_pd > 0
