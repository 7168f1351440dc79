"""VideoPose3D's temporal convolutional network, with a pose head and a trajectory head.

The network (Pavllo et al., CVPR 2019) maps a window of 2D keypoints to the 3D pose of
its centre frame: an "expand" convolution of width ``filter_widths[0]``, then residual
blocks of one temporal convolution (width ``filter_widths[i]``) and one 1x1 convolution,
each followed by batch norm, ReLU and dropout. The receptive field is the product of the
filter widths: ``(3, 3, 3)`` -> 27 frames, ``(3, 3, 3, 3)`` -> 81, ``(3,) * 5`` -> 243.

One set of weights, two ways to run it (identical results in eval mode):

- :meth:`TemporalModel.forward` — the **full-sequence form** for inference: dilated
  convolutions (dilation = product of the previous widths) over a whole sequence, one
  output per input frame minus ``receptive_field - 1``.
- :meth:`TemporalModel.forward_window` — the **single-frame form** for training
  (VideoPose3D's ``TemporalModelOptimized1f``): on windows of exactly ``receptive_field``
  frames each layer is a strided convolution (stride = width), which computes only the
  activations the centre frame needs. It is implemented as reshape + matrix multiply on a
  channels-last tensor, which on CPU is about 2.5x faster than a strided ``conv1d``.

Inputs are 2D keypoints as camera **ray slopes** ``(x/z, y/z)`` (pixels through
:func:`posetriplet.camera.pixels_to_normalized`), shape ``(..., T, 17, 2)``; the model
standardises them with the ``input_mean`` / ``input_std`` buffers fitted on the
training data (:meth:`TemporalModel.set_normalization`). Ray slopes do not depend on
the image size or focal length, so a model trained on virtual cameras runs on any
camera with known (or default) intrinsics.

Outputs, camera frame, metres:

- ``pose`` ``(..., 17, 3)``: root-relative joints (the root is exactly zero; the head
  predicts the 16 others).
- ``root`` ``(..., 3)``: the root joint's position. The head predicts
  ``(du, dv, s)``; the root is ``((u + du) z, (v + dv) z, z)`` with ``z = z_ref exp(s)``,
  where ``(u, v)`` is the observed root keypoint of that frame and ``z_ref`` the
  ``reference_depth`` buffer. Parametrising by the observed ray keeps the network's job
  to depth (from apparent size) and a small correction, instead of a product of slope
  and depth that a conv net fits poorly.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from .. import skeleton
from .config import EstimatorConfig

J = skeleton.NUM_JOINTS


class TemporalModel(nn.Module):
    """The temporal conv net; see the module docstring for its two forms."""

    def __init__(self, config: EstimatorConfig | None = None):
        super().__init__()
        self.config = config = config or EstimatorConfig()
        widths = tuple(int(w) for w in config.filter_widths)
        if not widths or any(w < 1 or w % 2 == 0 for w in widths):
            raise ValueError(f"filter widths must be odd and positive, got {widths}")
        self.filter_widths = widths
        self.receptive_field = math.prod(widths)
        c = int(config.channels)
        in_features = J * 2
        # Bias-free convolutions: each is followed by batch norm (as in VideoPose3D).
        self.expand = nn.Parameter(torch.empty(c, in_features, widths[0]))
        self.expand_bn = nn.BatchNorm1d(c, momentum=0.1)
        self.temporal = nn.ParameterList(nn.Parameter(torch.empty(c, c, w)) for w in widths[1:])
        self.temporal_bn = nn.ModuleList(nn.BatchNorm1d(c, momentum=0.1) for _ in widths[1:])
        self.pointwise = nn.ParameterList(nn.Parameter(torch.empty(c, c, 1)) for _ in widths[1:])
        self.pointwise_bn = nn.ModuleList(nn.BatchNorm1d(c, momentum=0.1) for _ in widths[1:])
        self.pose_head = nn.Conv1d(c, (J - 1) * 3, 1)
        self.root_head = nn.Conv1d(c, 3, 1)
        self.dropout = float(config.dropout)
        #: Source of dropout masks on CPU (:meth:`seed_dropout`); ``None`` uses torch's RNG.
        self.dropout_generator: np.random.Generator | None = np.random.default_rng(0)
        for w in [self.expand, *self.temporal, *self.pointwise]:
            nn.init.kaiming_uniform_(w, a=math.sqrt(5))  # nn.Conv1d's default
        # Start the trajectory at the reference depth on the observed root ray.
        nn.init.zeros_(self.root_head.weight)
        nn.init.zeros_(self.root_head.bias)
        self.register_buffer("input_mean", torch.zeros(J, 2))
        self.register_buffer("input_std", torch.ones(J, 2))
        self.register_buffer("reference_depth", torch.tensor(5.0))

    def seed_dropout(self, seed) -> None:
        """Reseed the dropout masks (training runs are deterministic given this seed)."""
        self.dropout_generator = np.random.default_rng(seed)

    # --- normalisation ----------------------------------------------------------------
    def set_normalization(self, mean, std, reference_depth: float) -> None:
        """Input statistics ``(17, 2)`` of the ray slopes and the reference root depth (m)."""
        self.input_mean.copy_(torch.as_tensor(mean, dtype=torch.float32).reshape(J, 2))
        self.input_std.copy_(torch.as_tensor(std, dtype=torch.float32).reshape(J, 2).clamp_min(1e-6))
        self.reference_depth.fill_(float(reference_depth))

    def normalization(self) -> dict:
        """The input normalisation as plain lists (stored in checkpoints)."""
        return {"kind": "ray_slopes", "mean": self.input_mean.tolist(), "std": self.input_std.tolist(),
                "reference_depth": float(self.reference_depth)}

    def _standardize(self, slopes: torch.Tensor) -> torch.Tensor:
        if slopes.shape[-2:] != (J, 2):
            raise ValueError(f"expected keypoints of shape (..., {J}, 2), got {tuple(slopes.shape)}")
        return ((slopes - self.input_mean) / self.input_std).flatten(-2)

    def _bn(self, x, bn: nn.BatchNorm1d):
        return F.batch_norm(x, bn.running_mean, bn.running_var, bn.weight, bn.bias,
                            self.training, bn.momentum, bn.eps)

    def _act(self, x):
        x = F.relu(x)
        if not self.training or self.dropout <= 0:
            return x
        if x.is_cuda or self.dropout_generator is None:
            return F.dropout(x, self.dropout, True)
        # On CPU torch's Bernoulli sampling costs more than the layer's matmul (measured:
        # 19 ms vs 1.4 ms for 1.2M draws); numpy's PCG64 fills random bytes 13x faster.
        # The keep probability is quantised to 1/65536.
        # The bits are those of ``Generator.bytes(2 n)`` (the same stream, draw for draw)
        # without its three copies, and one scaled mask (0 or 1 / (1 - p)) makes one multiply
        # forward and backward: the same floats as masking and then scaling, since a product
        # with exactly 0 or 1 is exact.
        n = x.numel()
        words = self.dropout_generator.integers(0, 1 << 32, size=(2 * n - 1) // 4 + 1, dtype=np.uint32)
        bits = words.astype("<u4", copy=False).view(np.uint16)[:n]
        keep = torch.from_numpy(bits.reshape(x.shape) >= int(round(self.dropout * 65536)))
        return x * keep.to(x.dtype).mul_(1.0 / (1.0 - self.dropout))

    def _decode(self, pose_flat, root_raw, root_slopes):
        pose = pose_flat.unflatten(-1, (J - 1, 3))
        pose = torch.cat([torch.zeros_like(pose[..., :1, :]), pose], dim=-2)
        depth = self.reference_depth * torch.exp(root_raw[..., 2:3])
        root = torch.cat([(root_slopes + root_raw[..., :2]) * depth, depth], dim=-1)
        return pose, root

    # --- the two forms ----------------------------------------------------------------
    def forward(self, slopes: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Full-sequence form: ``(B, T, 17, 2)`` -> pose ``(B, T', 17, 3)``, root ``(B, T', 3)``.

        ``T' = T - receptive_field + 1``; output ``t`` is the estimate for input frame
        ``t + receptive_field // 2``. Pad the input (see :mod:`.inference`) to get one
        output per frame.
        """
        if slopes.ndim != 4 or slopes.shape[1] < self.receptive_field:
            raise ValueError(f"expected (B, T >= {self.receptive_field}, {J}, 2) keypoints, "
                             f"got {tuple(slopes.shape)}")
        x = self._standardize(slopes).transpose(1, 2)  # (B, 34, T)
        if self.training:
            def layer(x, weight, bn, dilation=1):
                return self._act(self._bn(F.conv1d(x, weight, dilation=dilation), bn))
        else:
            # Inference: batch norm folded into the convolution (one fused conv + bias) and
            # ReLU / residual in place. On CPU the elementwise passes over fresh tensors
            # cost a quarter of the time otherwise (measured at width 256).
            def layer(x, weight, bn, dilation=1):
                scale = bn.weight * torch.rsqrt(bn.running_var + bn.eps)
                bias = bn.bias - bn.running_mean * scale
                return F.conv1d(x, weight * scale[:, None, None], bias, dilation=dilation).clamp_min_(0.0)
        x = layer(x, self.expand, self.expand_bn)
        dilation = self.filter_widths[0]
        for i, w in enumerate(self.filter_widths[1:]):
            pad = (w - 1) // 2 * dilation
            residual = x[:, :, pad:x.shape[2] - pad]
            x = layer(x, self.temporal[i], self.temporal_bn[i], dilation)
            x = layer(x, self.pointwise[i], self.pointwise_bn[i])
            x = x.add_(residual) if not self.training else residual + x
            dilation *= w
        pose = self.pose_head(x).transpose(1, 2)
        root = self.root_head(x).transpose(1, 2)
        pad = self.receptive_field // 2
        centre = slopes[:, pad:slopes.shape[1] - pad, skeleton.ROOT]
        return self._decode(pose, root, centre)

    def forward_window(self, slopes: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Single-frame form: ``(B, receptive_field, 17, 2)`` -> pose ``(B, 17, 3)``, root ``(B, 3)``."""
        if slopes.ndim != 4 or slopes.shape[1] != self.receptive_field:
            raise ValueError(f"expected (B, {self.receptive_field}, {J}, 2) windows, got {tuple(slopes.shape)}")
        b = slopes.shape[0]
        x = self._standardize(slopes)  # (B, RF, 34), channels last

        def strided(x, weight, bn):
            # A convolution with stride = width = k on (B, L, C) is one matrix multiply
            # of (B * L/k, k*C) rows with the weight laid out as (k*C_in, C_out).
            out_c, in_c, k = weight.shape
            rows = x.reshape(-1, k * in_c)
            y = rows @ weight.permute(2, 1, 0).reshape(k * in_c, out_c)
            return self._act(self._bn(y, bn)).reshape(b, -1, out_c)

        x = strided(x, self.expand, self.expand_bn)
        for i, w in enumerate(self.filter_widths[1:]):
            residual = x[:, w // 2::w]
            x = strided(x, self.temporal[i], self.temporal_bn[i])
            x = strided(x, self.pointwise[i], self.pointwise_bn[i])
            x = residual + x
        x = x[:, 0]
        pose = F.linear(x, self.pose_head.weight[:, :, 0], self.pose_head.bias)
        root = F.linear(x, self.root_head.weight[:, :, 0], self.root_head.bias)
        return self._decode(pose, root, slopes[:, self.receptive_field // 2, skeleton.ROOT])

    # --- accounting -------------------------------------------------------------------
    def macs_per_frame(self) -> int:
        """Multiply-adds per output frame of the full-sequence form."""
        c = self.config.channels
        macs = J * 2 * self.filter_widths[0] * c
        macs += sum(c * c * w + c * c for w in self.filter_widths[1:])
        return macs + c * ((J - 1) * 3 + 3)

    def macs_per_window(self) -> int:
        """Multiply-adds of one single-frame (training-form) window."""
        c, widths = self.config.channels, self.filter_widths
        outputs = self.receptive_field // widths[0]
        macs = outputs * J * 2 * widths[0] * c
        for w in widths[1:]:
            outputs //= w
            macs += outputs * (c * c * w + c * c)
        return macs + c * ((J - 1) * 3 + 3)
