"""RMIB's temporal discriminators and their least-squares GAN losses.

Two 1-D conv critics slide over a whole window (context, gap, target) in the heading
frame: a short one (2 frames: is this step plausible?) and a long one (10 frames: is this
movement plausible?). Each frame is its normalised pose and velocity. The generator is
pushed towards a score of 1 on its windows, the critics towards 1 on real windows and 0
on generated ones (LSGAN, Mao et al. 2017; Harvey et al. 2020).
"""

from __future__ import annotations

import torch
from torch import nn

from .models import FEATURES


class TemporalDiscriminator(nn.Module):
    """Scores every ``window``-frame span of a sequence ``(B, T, 2F)`` -> ``(B, T - window + 1)``."""

    def __init__(self, window: int, width: int):
        super().__init__()
        self.window = window
        self.net = nn.Sequential(
            nn.Conv1d(2 * FEATURES, width, window), nn.LeakyReLU(0.2),
            nn.Conv1d(width, width // 2, 1), nn.LeakyReLU(0.2),
            nn.Conv1d(width // 2, 1, 1))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x.transpose(1, 2))[:, 0]


class Discriminators(nn.Module):
    """The short and long window critics together."""

    def __init__(self, short_window: int, long_window: int, width: int):
        super().__init__()
        self.short = TemporalDiscriminator(short_window, width)
        self.long = TemporalDiscriminator(long_window, width)
        self.mse = nn.MSELoss()

    @staticmethod
    def features(poses: torch.Tensor, pose_mean: torch.Tensor, pose_std: torch.Tensor) -> torch.Tensor:
        """``(B, T, F)`` heading-frame poses -> normalised pose + velocity ``(B, T, 2F)``."""
        velocity = torch.cat([torch.zeros_like(poses[:, :1]), poses[:, 1:] - poses[:, :-1]], dim=1)
        return torch.cat([(poses - pose_mean) / pose_std, velocity / pose_std], dim=-1)

    def _scores(self, x):
        return [d(x) for d in (self.short, self.long) if x.shape[1] >= d.window]

    def critic_loss(self, real: torch.Tensor, fake: torch.Tensor) -> torch.Tensor:
        loss = real.new_zeros(())
        for r, f in zip(self._scores(real), self._scores(fake.detach())):
            loss = loss + 0.5 * (self.mse(r, torch.ones_like(r)) + self.mse(f, torch.zeros_like(f)))
        return loss

    def generator_loss(self, fake: torch.Tensor) -> torch.Tensor:
        loss = fake.new_zeros(())
        for f in self._scores(fake):
            loss = loss + 0.5 * self.mse(f, torch.ones_like(f))
        return loss
