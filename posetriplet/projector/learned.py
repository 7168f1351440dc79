"""Learned cameras (PoseAug / PoseTriplet style): a camera generator trained against the real 2D.

The **generator** looks at one world-frame motion window (``window`` frames, joints
relative to the window's mean root position, so it sees the body's heading and motion)
plus a noise vector, and regresses the camera of that window: its yaw about the body,
horizontal distance, height, the height it looks at, a pitch offset and a roll. Each is
squashed into the bounds of :class:`CameraBounds` (tanh/sigmoid), and a differentiable
look-at turns them into a rotation and translation, so every generated camera is a valid
upright pinhole camera looking at the subject from outside the region the motion covers
(its distance starts ``min_depth`` beyond the farthest joint's horizontal reach).

The **discriminator** is a small temporal conv net on 2D windows (ray slopes ``x/z, y/z``,
the estimator's input) that tells the generated projections from windows of the real,
unlabeled 2D input. Both are trained with the least-squares GAN objective (Mao et al.,
2017): ``D: (D(real) - 1)^2 + D(fake)^2``, ``G: (D(fake) - 1)^2``. Only the 2D
realism is learned here; PoseAug's extra "hardness" feedback from the estimator is not
part of this stage.

Generated windows whose nearest joint is still closer than ``min_depth`` (possible for
extreme pitch with a motion that fills the window's footprint) are reported by
:func:`generate_cameras` and replaced by heuristic cameras by the caller.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F
from tqdm import tqdm

from .. import skeleton
from .config import CameraBounds

J = skeleton.NUM_JOINTS


def _lerp(range_, unit):
    return range_[0] + (range_[1] - range_[0]) * unit


class CameraGenerator(nn.Module):
    """Motion window ``(B, W, 17, 3)`` world + noise -> camera ``R (B, 3, 3)``, ``t (B, 3)``."""

    def __init__(self, window: int, channels: int = 128, noise_dim: int = 16,
                 bounds: CameraBounds | None = None):
        super().__init__()
        self.window, self.noise_dim = window, noise_dim
        self.bounds = bounds or CameraBounds()
        self.encoder = nn.Sequential(
            nn.Conv1d(J * 3, channels, 3, stride=2, padding=1), nn.LeakyReLU(0.2),
            nn.Conv1d(channels, channels, 3, stride=2, padding=1), nn.LeakyReLU(0.2),
            nn.Conv1d(channels, channels, 3, stride=2, padding=1), nn.LeakyReLU(0.2),
        )
        self.head = nn.Sequential(
            nn.Linear(channels + noise_dim, channels), nn.LeakyReLU(0.2),
            nn.Linear(channels, 7),  # yaw (cos, sin), distance, height, target height, pitch, roll
        )

    def parameters_of(self, joints: torch.Tensor, noise: torch.Tensor) -> dict[str, torch.Tensor]:
        """The camera parameters (world units: metres, radians) of each window."""
        b = joints.shape[0]
        centre = joints[:, :, skeleton.ROOT].mean(dim=1)  # (B, 3)
        centre = torch.stack([centre[:, 0], centre[:, 1], torch.zeros_like(centre[:, 0])], -1)
        local = (joints - centre[:, None, None, :]).reshape(b, joints.shape[1], J * 3).transpose(1, 2)
        features = self.encoder(local).mean(dim=2)
        raw = self.head(torch.cat([features, noise], dim=1))
        bounds = self.bounds
        yaw = torch.atan2(raw[:, 1], raw[:, 0] + 1e-6)
        reach = torch.linalg.norm((joints - centre[:, None, None, :])[..., :2], dim=-1).flatten(1).amax(1)
        low = torch.clamp(reach + bounds.min_depth, min=bounds.distance[0])
        high = torch.maximum(low + 0.5, torch.full_like(low, bounds.distance[1]))
        distance = low + (high - low) * torch.sigmoid(raw[:, 2])
        return {
            "centre": centre, "yaw": yaw, "distance": distance,
            "height": _lerp(bounds.height, torch.sigmoid(raw[:, 3])),
            "target_height": _lerp(bounds.target_height, torch.sigmoid(raw[:, 4])),
            "pitch": math.radians(bounds.pitch_deg) * torch.tanh(raw[:, 5]),
            "roll": math.radians(bounds.roll_deg) * torch.tanh(raw[:, 6]),
        }

    def unit_parameters(self, p: dict[str, torch.Tensor]) -> torch.Tensor:
        """``(B, 5)``: the distance, heights, pitch and roll of :meth:`parameters_of`, each
        rescaled from its range to [0, 1], so that differences are comparable. The yaw is left
        out: a generator can spread its yaw alone and keep one height and pitch."""
        b = self.bounds
        span = lambda r: max(r[1] - r[0], 1e-6)  # noqa: E731
        pitch, roll = math.radians(b.pitch_deg), math.radians(b.roll_deg)
        return torch.stack([
            (p["distance"] - b.distance[0]) / span(b.distance),
            (p["height"] - b.height[0]) / span(b.height),
            (p["target_height"] - b.target_height[0]) / span(b.target_height),
            (p["pitch"] + pitch) / max(2 * pitch, 1e-6), (p["roll"] + roll) / max(2 * roll, 1e-6),
        ], dim=1)

    def forward(self, joints: torch.Tensor, noise: torch.Tensor | None = None):
        if noise is None:
            noise = torch.randn(joints.shape[0], self.noise_dim, device=joints.device)
        p = self.parameters_of(joints, noise)
        return look_at_torch(p)


def look_at_torch(p: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
    """Differentiable :func:`posetriplet.camera.look_at` from generator parameters."""
    c = p["centre"]
    eye = torch.stack([c[:, 0] + p["distance"] * torch.cos(p["yaw"]),
                       c[:, 1] + p["distance"] * torch.sin(p["yaw"]), p["height"]], -1)
    target = torch.stack([c[:, 0], c[:, 1], p["target_height"] + torch.tan(p["pitch"]) * p["distance"]], -1)
    forward = F.normalize(target - eye, dim=-1)
    up = torch.tensor([0.0, 0.0, 1.0], device=eye.device).expand_as(forward)
    right = F.normalize(torch.linalg.cross(forward, up), dim=-1)
    down = torch.linalg.cross(forward, right)
    rotation = torch.stack([right, down, forward], dim=1)
    cr, sr = torch.cos(p["roll"]), torch.sin(p["roll"])
    zero, one = torch.zeros_like(cr), torch.ones_like(cr)
    roll = torch.stack([torch.stack([cr, -sr, zero], -1), torch.stack([sr, cr, zero], -1),
                        torch.stack([zero, zero, one], -1)], 1)
    rotation = roll @ rotation
    translation = -(rotation @ eye[:, :, None])[:, :, 0]
    return rotation, translation


def project_slopes(joints: torch.Tensor, rotation: torch.Tensor, translation: torch.Tensor):
    """World windows ``(B, W, 17, 3)`` -> camera-frame points and ray slopes ``(B, W, 17, 2)``."""
    b = joints.shape[0]
    cam = joints.reshape(b, -1, 3) @ rotation.transpose(1, 2) + translation[:, None, :]
    cam = cam.reshape(joints.shape)
    return cam, cam[..., :2] / cam[..., 2:].clamp_min(1e-3)


class WindowDiscriminator(nn.Module):
    """2D window ``(B, W, 17, 2)`` ray slopes -> realism score ``(B,)`` (LSGAN: 1 real, 0 fake).

    Inputs are split into the root track and the root-relative pose (scaled by the
    root's image-plane size scale), so the net judges both where and how big people
    appear and how their 2D pose moves.
    """

    def __init__(self, channels: int = 128, slope_scale: float = 0.2):
        super().__init__()
        self.slope_scale = slope_scale
        self.net = nn.Sequential(
            nn.Conv1d(J * 2, channels, 3, padding=1), nn.LeakyReLU(0.2),
            nn.Conv1d(channels, channels, 3, stride=2, padding=1), nn.LeakyReLU(0.2),
            nn.Conv1d(channels, channels, 3, stride=2, padding=1), nn.LeakyReLU(0.2),
        )
        self.out = nn.Linear(channels, 1)

    def forward(self, slopes: torch.Tensor) -> torch.Tensor:
        root = slopes[:, :, skeleton.ROOT:skeleton.ROOT + 1]
        x = torch.cat([root, slopes[:, :, 1:] - root], dim=2) / self.slope_scale
        x = x.flatten(2).transpose(1, 2)
        return self.out(self.net(x).mean(dim=2))[:, 0]


def lsgan_losses(d_real: torch.Tensor, d_fake: torch.Tensor) -> torch.Tensor:
    """Discriminator loss of the least-squares GAN."""
    return 0.5 * (((d_real - 1) ** 2).mean() + (d_fake ** 2).mean())


@dataclass
class GanResult:
    generator: CameraGenerator
    discriminator: WindowDiscriminator
    history: list[dict]


def train_camera_gan(motion_windows, real_windows, window: int, steps: int, batch_size: int = 64,
                     lr: float = 1e-4, channels: int = 128, noise_dim: int = 16,
                     bounds: CameraBounds | None = None, seed: int = 0, device=None,
                     progress: bool = True, log_every: int = 50, num_threads: int = 1,
                     diversity_weight: float = 0.0) -> GanResult:
    """Train the generator and discriminator.

    Args:
        motion_windows: ``sample(batch_size) -> (B, window, 17, 3)`` world windows of the 3D motion.
        real_windows: ``sample(batch_size) -> (B, window, 17, 2)`` ray-slope windows of the real 2D.
        num_threads: torch CPU threads while training (0 = leave as is); the nets are small
            enough that one thread wins on a shared machine.
        diversity_weight: weight of a mode-seeking term (Mao et al., CVPR 2019): two noise
            draws for the same window, the generator penalised by ``|z1 - z2| / |u1 - u2|``
            (``u``: :meth:`CameraGenerator.unit_parameters`: distance, heights, pitch, roll),
            so that it keeps using its noise instead of collapsing to one viewpoint. 0: off.
    """
    from ..estimator.threads import torch_threads

    with torch_threads(num_threads):
        return _train_gan(motion_windows, real_windows, window, steps, batch_size, lr, channels, noise_dim,
                          bounds, seed, device, progress, log_every, diversity_weight)


def _train_gan(motion_windows, real_windows, window, steps, batch_size, lr, channels, noise_dim, bounds, seed,
               device, progress, log_every, diversity_weight=0.0) -> GanResult:
    device = device or torch.device("cpu")
    torch.manual_seed(seed)
    gen = CameraGenerator(window, channels, noise_dim, bounds).to(device)
    disc = WindowDiscriminator(channels).to(device)
    opt_g = torch.optim.Adam(gen.parameters(), lr=lr, betas=(0.5, 0.999))
    opt_d = torch.optim.Adam(disc.parameters(), lr=lr, betas=(0.5, 0.999))
    history = []
    bar = tqdm(range(steps), desc="camera GAN", disable=not progress, mininterval=2.0)
    for step in bar:
        joints = torch.as_tensor(motion_windows.sample(batch_size), dtype=torch.float32, device=device)
        real = torch.as_tensor(real_windows.sample(batch_size), dtype=torch.float32, device=device)
        noise = torch.randn(joints.shape[0], noise_dim, device=device)
        params = gen.parameters_of(joints, noise)
        _, fake = project_slopes(joints, *look_at_torch(params))
        loss_d = lsgan_losses(disc(real), disc(fake.detach()))
        opt_d.zero_grad(set_to_none=True)
        loss_d.backward()
        opt_d.step()
        loss_g = 0.5 * ((disc(fake) - 1) ** 2).mean()
        if diversity_weight > 0:
            other = torch.randn_like(noise)
            spread = (gen.unit_parameters(params) - gen.unit_parameters(gen.parameters_of(joints, other))).abs().mean()
            loss_g = loss_g + diversity_weight * (noise - other).abs().mean() / (spread + 1e-5)
        opt_g.zero_grad(set_to_none=True)
        loss_g.backward()
        opt_g.step()
        if (step + 1) % log_every == 0 or step == steps - 1:
            history.append({"step": step + 1, "loss_d": float(loss_d.detach()), "loss_g": float(loss_g.detach())})
            bar.set_postfix(d=f"{history[-1]['loss_d']:.3f}", g=f"{history[-1]['loss_g']:.3f}")
    return GanResult(gen.eval(), disc.eval(), history)


@torch.no_grad()
def generate_cameras(generator: CameraGenerator, joints_windows: np.ndarray, seed: int = 0,
                     min_depth: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cameras for world windows ``(B, W, 17, 3)``: ``R (B, 3, 3)``, ``t (B, 3)`` and a mask
    ``(B,)`` of the valid ones (finite, every joint ``min_depth`` in front)."""
    device = next(generator.parameters()).device
    g = torch.Generator().manual_seed(seed)
    joints = torch.as_tensor(joints_windows, dtype=torch.float32, device=device)
    noise = torch.randn(len(joints), generator.noise_dim, generator=g).to(device)
    rotation, translation = look_at_torch(generator.parameters_of(joints, noise))
    cam, _ = project_slopes(joints, rotation, translation)
    min_depth = generator.bounds.min_depth if min_depth is None else min_depth
    finite = torch.isfinite(rotation).flatten(1).all(1) & torch.isfinite(translation).all(1)
    valid = finite & (cam[..., 2].flatten(1).amin(1) >= min_depth)
    return rotation.double().cpu().numpy(), translation.double().cpu().numpy(), valid.cpu().numpy()
