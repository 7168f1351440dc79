"""Training the in-betweening model on windows of clean clips.

Each step draws one gap length uniformly from ``[gap_min, gap_max]`` and a batch of
windows with that gap (:class:`.data.WindowSampler`). Losses, all on the gap frames of
the world-frame prediction:

- position: mean Euclidean joint error (MPJPE, metres), root included, so the root
  trajectory is learned in global terms;
- bone length: mean absolute bone-length error (``bone_weight``; with
  ``model.keep_bone_lengths`` the rebuilt output already has the blended lengths);
- adversarial (``adversarial_weight > 0``): least-squares GAN of the short and long window
  critics (:mod:`.discriminator`), as RMIB trains.

Noise: a share of each batch (``noise_share``) gets a noise input, the rest zeros. With
``diversity_samples = K > 1`` the noisy windows use the best of K draws (the one whose
in-between is closest to the truth, chosen without gradients): a best-of-many loss that
makes different noise mean different motion instead of being ignored.

Adam with a cosine-annealed learning rate (``torch.optim.lr_scheduler.CosineAnnealingLR``),
gradient-norm clipping. Deterministic given the seed on one device.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import torch
from tqdm import tqdm

from ..estimator.threads import torch_threads
from . import geometry
from .config import HallucinatorConfig
from .data import WindowSampler
from .discriminator import Discriminators
from .inference import predict
from .models import FEATURES, build_model


def default_device() -> torch.device:
    return torch.device("cuda" if torch.cuda.is_available() else "cpu")


def fit_normalization(sampler: WindowSampler, base: str = "lerp", windows: int = 2048, batch: int = 256) -> tuple:
    """Per-coordinate mean and std of heading-frame window poses, and std of the truth
    minus the ``base`` interpolation over gaps, from windows across the gap range."""
    poses, residuals = [], []
    c = sampler.context
    for _ in range(max(1, windows // batch)):
        g = sampler.draw_gap()
        w = torch.from_numpy(sampler.sample(batch, g)).double()
        origin, rotation = geometry.heading_frame(w[:, c - 1])
        local = geometry.to_local(w, origin, rotation)
        poses.append(local.reshape(-1, FEATURES))
        interp = geometry.interpolate(base, local[:, :c], local[:, c + g], g)
        residuals.append((local[:, c:c + g] - interp).reshape(-1, FEATURES))
    poses, residuals = torch.cat(poses), torch.cat(residuals)
    return (poses.mean(0).float(), poses.std(0).clamp_min(1e-2).float(),
            residuals.std(0).clamp_min(1e-3).float())


def build(config: HallucinatorConfig, sampler: WindowSampler, device=None):
    """A fresh model (seeded init) with its normalisation fitted on ``sampler``'s windows."""
    torch.manual_seed(config.train.seed)
    model = build_model(config.model, config.train.target_noise)
    model.set_normalization(*fit_normalization(sampler, config.model.base))
    return model.to(device or default_device())


def build_discriminators(config: HallucinatorConfig, device=None) -> Discriminators:
    t = config.train
    torch.manual_seed(t.seed + 7)
    return Discriminators(t.short_window, t.long_window, t.discriminator_width).to(device or default_device())


@dataclass
class TrainResult:
    model: torch.nn.Module
    discriminators: Discriminators | None
    history: list[dict]
    """One record per logged step: step, lr, seconds, losses (position error in mm)."""
    seconds: float
    steps: int


def _noise(model, n, k, generator, device):
    return torch.randn(k, n, max(1, model.noise_dim), generator=generator).to(device)


def train(model, sampler: WindowSampler, config: HallucinatorConfig, discriminators: Discriminators | None = None,
          progress: bool = True, log_every: int = 50, evaluate=None, eval_every: int = 0) -> TrainResult:
    """Train ``model`` (and the critics, when ``adversarial_weight > 0``) in place.

    ``evaluate(model) -> dict`` (optional) runs every ``eval_every`` steps (0: only at the
    end); its numbers go into the history."""
    with torch_threads(config.train.num_threads):
        return _train(model, sampler, config, discriminators, progress, log_every, evaluate, eval_every)


def _train(model, sampler, config: HallucinatorConfig, discriminators, progress, log_every, evaluate,
           eval_every) -> TrainResult:
    t = config.train
    device = next(model.parameters()).device
    torch.manual_seed(t.seed + 1)
    generator = torch.Generator().manual_seed(t.seed + 2)
    adversarial = t.adversarial_weight > 0
    if adversarial and discriminators is None:
        discriminators = build_discriminators(config, device)
    optimizer = torch.optim.Adam(model.parameters(), lr=t.lr)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, T_max=max(1, t.steps), eta_min=t.lr_final)
    d_optimizer = torch.optim.Adam(discriminators.parameters(), lr=t.discriminator_lr, betas=(0.5, 0.9)) \
        if adversarial else None
    c = t.context
    # Training fits the whole pose residual; model.pose_residual only shrinks it at inference.
    pose_scale = 1.0 if model.config.pose_residual > 0 else 0.0
    history: list[dict] = []
    running: dict[str, float] = {}
    count = 0
    start = time.perf_counter()
    step = -1
    model.train()
    for step in tqdm(range(t.steps), desc="hallucinator", disable=not progress, mininterval=2.0):
        g = sampler.draw_gap()
        w = torch.from_numpy(sampler.sample(t.batch_size, g)).to(device)
        context, truth, target = w[:, :c], w[:, c:c + g], w[:, c + g]
        batch = len(w)
        z = torch.zeros(batch, max(1, model.noise_dim), device=device)
        noisy = int(round(t.noise_share * batch)) if model.noise_dim > 0 else 0
        if noisy:
            k = max(1, t.diversity_samples)
            candidates = _noise(model, noisy, k, generator, device)
            if k > 1:
                with torch.no_grad():
                    rep = lambda x: x[batch - noisy:].repeat(k, *([1] * (x.dim() - 1)))  # noqa: E731
                    guess = predict(model, rep(context), rep(target), g, candidates.reshape(k * noisy, -1),
                                    pose_scale=pose_scale)
                    error = torch.linalg.norm(guess - rep(truth), dim=-1).mean((1, 2)).reshape(k, noisy)
                    best = error.argmin(0)
                z[batch - noisy:] = candidates[best, torch.arange(noisy, device=device)]
            else:
                z[batch - noisy:] = candidates[0]
        pred = predict(model, context, target, g, z, pose_scale=pose_scale)
        l_pos = torch.linalg.norm(pred - truth, dim=-1).mean()
        l_bone = (geometry.bone_lengths(pred) - geometry.bone_lengths(truth)).abs().mean()
        loss = l_pos + t.bone_weight * l_bone
        record = {"position_mm": 1000 * float(l_pos.detach()), "bone_mm": 1000 * float(l_bone.detach())}
        if adversarial:
            origin, rotation = geometry.heading_frame(context[:, -1])
            real = geometry.to_local(w, origin, rotation).reshape(batch, -1, FEATURES)
            fake = geometry.to_local(torch.cat([context, pred, target[:, None]], 1), origin, rotation)
            fake = fake.reshape(batch, -1, FEATURES)
            feats = lambda x: Discriminators.features(x, model.pose_mean, model.pose_std)  # noqa: E731
            l_d = discriminators.critic_loss(feats(real), feats(fake))
            d_optimizer.zero_grad(set_to_none=True)
            l_d.backward()
            d_optimizer.step()
            l_adv = discriminators.generator_loss(feats(fake))
            loss = loss + t.adversarial_weight * l_adv
            record.update(adversarial=float(l_adv.detach()), critic=float(l_d.detach()))
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        if t.grad_clip > 0:
            torch.nn.utils.clip_grad_norm_(model.parameters(), t.grad_clip)
        optimizer.step()
        schedule.step()
        record["loss"] = float(loss.detach())
        for key, value in record.items():
            running[key] = running.get(key, 0.0) + value
        count += 1
        last = step == t.steps - 1
        over_time = t.max_seconds > 0 and time.perf_counter() - start > t.max_seconds
        due = evaluate is not None and (last or over_time or (eval_every and (step + 1) % eval_every == 0))
        if (step + 1) % log_every == 0 or last or over_time or due:
            entry = {"step": step + 1, "lr": optimizer.param_groups[0]["lr"], "seconds": time.perf_counter() - start,
                     **{k: v / count for k, v in running.items()}}
            if due:
                model.eval()
                entry.update(evaluate(model))
                model.train()
            history.append(entry)
            running, count = {}, 0
        if over_time:
            break
    model.eval()
    return TrainResult(model, discriminators, history, time.perf_counter() - start, step + 1)


def seeded_generator(seed) -> torch.Generator:
    """A CPU generator seeded from an int or a sequence of ints (via numpy's SeedSequence)."""
    state = np.random.SeedSequence(seed).generate_state(1)[0]
    return torch.Generator().manual_seed(int(state))
