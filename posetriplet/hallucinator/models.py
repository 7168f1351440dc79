"""The in-betweening networks: one interface, two architectures.

Both take a window in the heading frame of its last context frame (see
:mod:`.geometry`), as flat poses of ``F = 17 * 3`` coordinates, metres:

    model(context (B, C, F), target (B, F), base (B, G, F), z (B, noise_dim)) -> (B, G, F)

``base`` is an interpolation from the context to the target (``model.base``); both
models predict a **residual over it** for every joint, the root included, so the root
stays global (no integrated per-frame deltas that drift and miss the target). ``z`` is
the noise input (zeros: the deterministic in-between). Known frames never pass through
the network; :func:`posetriplet.hallucinator.inference.inbetween` copies them.

- :class:`DeltaInterpolator` (``kind = "delta"``): a transformer encoder over the whole
  window (context, gap tokens holding the interpolation, target), one pass per gap, in
  the manner of the Delta-Interpolator (Oreshkin et al.).
- :class:`RecurrentInbetweener` (``kind = "rmib"``): Robust Motion In-betweening
  (Harvey et al. 2020): state, offset and target encoders, a sinusoidal time-to-arrival
  embedding added to their outputs, scheduled target noise on the offset and target
  embeddings, an LSTM stepped frame by frame (teacher-forced over the context,
  autoregressive over the gap) and an MLP decoder.

Each model holds its normalisation statistics as buffers (:meth:`set_normalization`), so
a checkpoint's state dict is complete.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from .. import skeleton
from .config import MODEL_KINDS, ModelConfig

FEATURES = skeleton.NUM_JOINTS * 3


def sinusoid(t: torch.Tensor, dim: int, basis: float = 10000.0) -> torch.Tensor:
    """Transformer-style sinusoidal encoding ``(..., dim)`` of (possibly negative) times ``t``."""
    half = dim // 2
    freq = torch.exp(-math.log(basis) * torch.arange(half, dtype=t.dtype, device=t.device) / half)
    angle = t[..., None] * freq
    return torch.cat([torch.sin(angle), torch.cos(angle)], dim=-1)


class _Normalized(nn.Module):
    """Buffers: ``pose_mean``/``pose_std`` of window poses, ``residual_std`` of the truth
    minus the interpolation (the output scale)."""

    def _init_buffers(self):
        self.register_buffer("pose_mean", torch.zeros(FEATURES))
        self.register_buffer("pose_std", torch.ones(FEATURES))
        self.register_buffer("residual_std", torch.ones(FEATURES))

    def set_normalization(self, pose_mean, pose_std, residual_std) -> None:
        for name, value in (("pose_mean", pose_mean), ("pose_std", pose_std), ("residual_std", residual_std)):
            getattr(self, name).copy_(torch.as_tensor(value, dtype=torch.float32).reshape(FEATURES))

    def normalization(self) -> dict:
        return {"kind": "heading_frame_positions", "pose_mean": self.pose_mean.cpu().tolist(),
                "pose_std": self.pose_std.cpu().tolist(), "residual_std": self.residual_std.cpu().tolist()}

    def _norm(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.pose_mean) / self.pose_std


class DeltaInterpolator(_Normalized):
    """Transformer over ``[context, gap, target]`` tokens predicting the gap's residual."""

    def __init__(self, config: ModelConfig):
        super().__init__()
        self.config = config
        w = config.width
        self._init_buffers()
        self.noise_dim = config.noise_dim
        self.pose_in = nn.Linear(FEATURES + 1, w)  # + "this frame is known"
        self.time_in = nn.Linear(2 * w, w)
        self.noise_in = nn.Linear(max(1, config.noise_dim), w, bias=False)
        layer = nn.TransformerEncoderLayer(w, config.heads, config.feedforward, config.dropout,
                                           activation="gelu", batch_first=True, norm_first=True)
        self.encoder = nn.TransformerEncoder(layer, config.layers, enable_nested_tensor=False)
        self.norm = nn.LayerNorm(w)
        self.head = nn.Linear(w, FEATURES)
        # Start exactly at the interpolation: with little data, the net only learns what
        # improves on it.
        nn.init.zeros_(self.head.weight)
        nn.init.zeros_(self.head.bias)

    def forward(self, context, target, base, z):
        batch, c, g = context.shape[0], context.shape[1], base.shape[1]
        poses = torch.cat([context, base, target[:, None]], dim=1)
        known = torch.ones(batch, c + g + 1, 1, dtype=poses.dtype, device=poses.device)
        known[:, c:c + g] = 0.0
        x = self.pose_in(torch.cat([self._norm(poses), known], dim=-1))
        t = torch.arange(c + g + 1, dtype=poses.dtype, device=poses.device)
        since, to_go = t - (c - 1), (c + g) - t
        x = x + self.time_in(torch.cat([sinusoid(since, self.config.width),
                                        sinusoid(to_go, self.config.width)], dim=-1))[None]
        if self.noise_dim > 0:
            x = x + self.noise_in(z)[:, None]
        x = self.norm(self.encoder(x))
        return base + self.head(x[:, c:c + g]) * self.residual_std


def _mlp(sizes: list[int]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            layers.append(nn.PReLU())
    return nn.Sequential(*layers)


class RecurrentInbetweener(_Normalized):
    """RMIB: encoders + time-to-arrival embedding + target noise -> LSTM -> decoder, per frame."""

    #: Scheduled target noise: none within this many frames of the target ...
    NOISE_NEAR = 5
    #: ... full from this many on (RMIB's schedule).
    NOISE_FAR = 30

    def __init__(self, config: ModelConfig, target_noise: float = 0.5):
        super().__init__()
        self.config = config
        e, w = config.encoder_width, config.width
        self._init_buffers()
        self.target_noise = float(target_noise)
        # RMIB's noise lives in the offset and target embedding space.
        self.noise_dim = 2 * e
        self.state_encoder = _mlp([2 * FEATURES, 2 * e, e])
        self.offset_encoder = _mlp([FEATURES, 2 * e, e])
        self.target_encoder = _mlp([FEATURES, 2 * e, e])
        self.lstm = nn.LSTMCell(3 * e, w)
        self.decoder = _mlp([w] + [w] * config.layers + [FEATURES])
        nn.init.zeros_(self.decoder[-1].weight)
        nn.init.zeros_(self.decoder[-1].bias)

    def _noise_scale(self, tta: int) -> float:
        return min(1.0, max(0.0, (tta - self.NOISE_NEAR) / (self.NOISE_FAR - self.NOISE_NEAR)))

    def forward(self, context, target, base, z):
        batch, c, g = context.shape[0], context.shape[1], base.shape[1]
        e = self.config.encoder_width
        target_n = self._norm(target)
        target_code = self.target_encoder(target_n)
        h = context.new_zeros(batch, self.config.width)
        cell = context.new_zeros(batch, self.config.width)
        previous = context[:, 0]
        outputs = []
        # Context frames are fed as they are (teacher forcing); gap frames are the
        # model's own previous outputs.
        for step in range(c + g - 1):
            current = context[:, step] if step < c else outputs[-1]
            tta = c + g - step  # frames from the current one to the target
            state = torch.cat([self._norm(current), (current - previous) / self.pose_std], dim=-1)
            ztta = sinusoid(torch.tensor(float(min(tta, self.config.max_gap)), device=context.device), e)
            state_code = self.state_encoder(state) + ztta
            offset_code = self.offset_encoder((target - current) / self.pose_std) + ztta
            goal_code = target_code + ztta
            scale = self.target_noise * self._noise_scale(tta)
            if scale > 0:
                offset_code = offset_code + scale * z[:, :e]
                goal_code = goal_code + scale * z[:, e:]
            h, cell = self.lstm(torch.cat([state_code, offset_code, goal_code], dim=-1), (h, cell))
            previous = current
            if step >= c - 1:
                k = step - (c - 1)  # index of the gap frame predicted now
                outputs.append(base[:, k] + self.decoder(h) * self.residual_std)
        return torch.stack(outputs, dim=1)


def build_model(config: ModelConfig, target_noise: float = 0.5) -> nn.Module:
    """The network ``config.kind`` names (``target_noise``: RMIB's noise scale)."""
    if config.kind == "delta":
        if config.width % config.heads:
            raise ValueError(f"model width {config.width} is not a multiple of {config.heads} heads")
        return DeltaInterpolator(config)
    if config.kind == "rmib":
        return RecurrentInbetweener(config, target_noise)
    raise ValueError(f"unknown hallucinator model kind {config.kind!r}; known: {', '.join(MODEL_KINDS)}")
