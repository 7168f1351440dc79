"""Novel-view realism: the estimator's 3D of real 2D, seen from elsewhere, must look real.

Reprojection and bone lengths (:mod:`.train`) pin a prediction to the observed 2D but leave
each bone's depth ambiguous: a limb reaching towards the camera and one reaching away
project alike. They do not look alike from the side. Following the adversarial lifting
literature (Kudo et al. 2018, Chen et al. CVPR 2019 "Unsupervised 3D pose estimation with
geometric self-supervision", Drover et al. 2018), the estimator's prediction for a real
window is turned about the vertical axis through its root by a random angle and projected
again; a small discriminator that only ever sees *real* 2D poses (the unlabeled store, never
3D) tells whether that novel view is a pose a camera could have seen. Its least-squares GAN
loss is a training term of the estimator (``train.novel_view_weight``); a wrong depth shows
up as an implausible 2D pose from the side, a right one does not.

Poses enter the discriminator normalised — centred on the root and divided by their mean
joint distance from it — so it judges shape, not where or how large the person is. The
vertical axis is the camera's (``-y``): the cameras of real footage are near level (the
rigs of Human3.6M pitch by less than 10 degrees), and the turn only needs to be roughly
about the body's up to produce views from the same family as the real ones.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from .. import skeleton


def normalize_pose_2d(points: torch.Tensor) -> torch.Tensor:
    """Root-centred, scale-normalised 2D poses ``(B, 34)`` of ``(B, 17, 2)``."""
    centred = points - points[:, skeleton.ROOT:skeleton.ROOT + 1]
    scale = torch.linalg.norm(centred, dim=-1).mean(-1, keepdim=True).clamp_min(1e-6)
    return (centred / scale[..., None]).flatten(1)


def turn_about_vertical(joints: torch.Tensor, angle: torch.Tensor) -> torch.Tensor:
    """Camera-frame joints ``(B, 17, 3)`` turned by ``angle`` ``(B,)`` (radians) about the
    camera's vertical axis through each pose's root."""
    root = joints[:, skeleton.ROOT:skeleton.ROOT + 1]
    rel = joints - root
    c, s = torch.cos(angle)[:, None], torch.sin(angle)[:, None]
    x, y, z = rel[..., 0], rel[..., 1], rel[..., 2]
    turned = torch.stack([c * x + s * z, y, -s * x + c * z], dim=-1)
    return turned + root


def project(joints: torch.Tensor) -> torch.Tensor:
    """Ray slopes ``(B, 17, 2)`` of camera-frame joints (depth clamped at 0.1 m)."""
    return joints[..., :2] / joints[..., 2:].clamp_min(0.1)


class PoseDiscriminator(nn.Module):
    """An MLP scoring normalised 2D poses: real (1) or a novel view of a prediction (0)."""

    def __init__(self, hidden: int = 256):
        super().__init__()
        j = skeleton.NUM_JOINTS
        self.net = nn.Sequential(nn.Linear(2 * j, hidden), nn.LeakyReLU(0.2), nn.Linear(hidden, hidden),
                                 nn.LeakyReLU(0.2), nn.Linear(hidden, hidden), nn.LeakyReLU(0.2),
                                 nn.Linear(hidden, 1))

    def forward(self, slopes_2d: torch.Tensor) -> torch.Tensor:
        return self.net(normalize_pose_2d(slopes_2d))[:, 0]


class NovelViewCritic:
    """The discriminator, its optimiser and one training step per estimator step."""

    def __init__(self, device, seed: int, hidden: int = 256, lr: float = 1e-4, min_angle_deg: float = 30.0,
                 ranks=None, batch: int | None = None):
        from .distributed import Ranks, wrap

        generator = torch.Generator().manual_seed(seed)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            self.discriminator = PoseDiscriminator(hidden).to(device)
        self.optimizer = torch.optim.Adam(self.discriminator.parameters(), lr=lr, betas=(0.5, 0.999))
        self.generator = generator
        self.min_angle = math.radians(min_angle_deg)
        self.device = device
        # Data-parallel (:mod:`.distributed`): the turns are drawn for the global batch and
        # sliced like the windows, and the discriminator's gradients are averaged by DDP.
        self.ranks = ranks or Ranks()
        self.batch = batch
        self.score = wrap(self.discriminator, self.ranks)

    def angles(self, n: int) -> torch.Tensor:
        """Turns in ``[min_angle, 2 pi - min_angle]``: every novel view differs from the observed one."""
        if self.ranks.distributed:
            u = torch.rand(self.batch, generator=self.generator)[self.ranks.shard(self.batch, "novel-view batch")]
            if len(u) != n:
                raise ValueError(f"expected this rank's {len(u)} windows, got {n}")
        else:
            u = torch.rand(n, generator=self.generator)
        return (self.min_angle + u * (2 * math.pi - 2 * self.min_angle)).to(self.device)

    def novel_views(self, joints: torch.Tensor) -> torch.Tensor:
        return project(turn_about_vertical(joints, self.angles(len(joints))))

    def generator_loss(self, joints: torch.Tensor) -> torch.Tensor:
        """Least-squares GAN loss of the estimator: its novel views should score 1."""
        fake = self.novel_views(joints)
        self._last_fake = fake.detach()
        return ((self.score(fake) - 1.0) ** 2).mean()

    def step(self, real_slopes: torch.Tensor) -> float:
        """One discriminator update on observed 2D (real) and the last novel views (fake)."""
        fake = self._last_fake
        if self.ranks.distributed:
            # One forward over both halves (an MLP: the same scores as two), as DDP expects.
            scores = self.score(torch.cat([real_slopes, fake]))
            real_score, fake_score = scores[:len(real_slopes)], scores[len(real_slopes):]
        else:
            real_score, fake_score = self.discriminator(real_slopes), self.discriminator(fake)
        loss = 0.5 * ((real_score - 1.0) ** 2).mean() + 0.5 * (fake_score ** 2).mean()
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.optimizer.step()
        return float(loss.detach())
