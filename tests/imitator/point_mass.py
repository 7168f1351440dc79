"""A tiny batched TorchRL environment for testing the PPO machinery without physics.

A point mass in the plane is pushed towards a per-episode target. The observation carries a
large constant offset on one feature, so an un-normalised policy learns visibly worse; the
mass terminates when it leaves a disc and is truncated after ``max_steps``. Resets are
partial (``_reset`` mask), exactly like the batched imitation environment.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict
from torchrl.data import Bounded, Composite, Unbounded
from torchrl.envs import EnvBase

OFFSET = 50.0


class PointMassEnv(EnvBase):
    def __init__(self, num_envs: int = 8, seed: int = 0, max_steps: int = 40, device="cpu"):
        super().__init__(device=device, batch_size=torch.Size([num_envs]))
        self.num_envs, self.max_steps = num_envs, max_steps
        n = num_envs
        self.observation_spec = Composite(observation=Unbounded((n, 7), dtype=torch.float32), shape=(n,))
        self.action_spec = Bounded(-1.0, 1.0, (n, 2), dtype=torch.float32)
        self.reward_spec = Unbounded((n, 1), dtype=torch.float32)
        self.done_spec = Composite(
            done=Unbounded((n, 1), dtype=torch.bool), terminated=Unbounded((n, 1), dtype=torch.bool),
            truncated=Unbounded((n, 1), dtype=torch.bool), shape=(n,))
        self.pos = torch.zeros(n, 2)
        self.vel = torch.zeros(n, 2)
        self.target = torch.zeros(n, 2)
        self.steps = torch.zeros(n, dtype=torch.long)
        self._set_seed(seed)

    def _set_seed(self, seed):
        self.rng = torch.Generator().manual_seed(int(seed or 0))
        return seed

    def _obs(self):
        offset = torch.full((self.num_envs, 1), OFFSET)
        return torch.cat([self.pos, self.vel, self.target, offset + self.pos[:, :1]], -1)

    def _reset(self, tensordict=None):
        mask = torch.ones(self.num_envs, dtype=torch.bool)
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict["_reset"].reshape(-1)
        k = int(mask.sum())
        self.pos[mask] = torch.rand(k, 2, generator=self.rng) * 2 - 1
        self.vel[mask] = 0
        self.target[mask] = torch.rand(k, 2, generator=self.rng) * 2 - 1
        self.steps[mask] = 0
        false = torch.zeros(self.num_envs, 1, dtype=torch.bool)
        return TensorDict(observation=self._obs(), done=false, terminated=false.clone(),
                          truncated=false.clone(), batch_size=self.batch_size)

    def _step(self, tensordict):
        action = tensordict["action"][..., :2].clamp(-1, 1)
        self.vel = 0.8 * self.vel + 0.1 * action
        self.pos = self.pos + self.vel
        self.steps += 1
        dist2 = ((self.pos - self.target) ** 2).sum(-1, keepdim=True)
        reward = torch.exp(-4.0 * dist2)
        terminated = (self.pos.norm(dim=-1, keepdim=True) > 3.0)
        truncated = (self.steps >= self.max_steps).unsqueeze(-1) & ~terminated
        return TensorDict(observation=self._obs(), reward=reward, done=terminated | truncated,
                          terminated=terminated, truncated=truncated, batch_size=self.batch_size)


class PaddedPointMassEnv(PointMassEnv):
    """The point mass with six more action dimensions after its two, which do nothing: an
    action laid out like the imitator's (joints first, then the residual wrench's
    :data:`~posetriplet.imitator.task.NUM_ROOT_ACTIONS`), the point mass's push as its joints."""

    def __init__(self, num_envs: int = 8, seed: int = 0, max_steps: int = 40, device="cpu"):
        super().__init__(num_envs, seed, max_steps, device)
        self.action_spec = Bounded(-1.0, 1.0, (num_envs, 8), dtype=torch.float32)
