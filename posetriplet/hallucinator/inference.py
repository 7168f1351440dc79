"""Running an in-betweening model on world-frame motion.

- :func:`inbetween`: batches of (context, target) -> the frames between, world frame;
- :func:`fill_gaps`: every run of missing (NaN) frames of one sequence filled, known frames
  copied through unchanged.

A window is moved into the heading frame of its last context frame, the model predicts
the gap there, the result is moved back; with ``keep_bone_lengths`` every predicted frame
is rebuilt with bone lengths blended between the last context frame and the target.
"""

from __future__ import annotations

import numpy as np
import torch

from .. import skeleton
from ..errors import InputError
from . import geometry
from .models import FEATURES


def model_device(model) -> torch.device:
    return next(model.parameters()).device


def predict(model, context: torch.Tensor, target: torch.Tensor, gap: int, z: torch.Tensor | None = None,
            keep_bone_lengths: bool | None = None, pose_scale: float | None = None) -> torch.Tensor:
    """Gap frames ``(B, gap, 17, 3)`` between world ``context (B, C, 17, 3)`` and ``target
    (B, 17, 3)``; differentiable (training calls it too). ``z``: noise ``(B, model.noise_dim)``
    (default zeros). ``pose_scale``: share of the learned pose residual applied (default
    ``model.config.pose_residual``; training applies all of it)."""
    keep = model.config.keep_bone_lengths if keep_bone_lengths is None else keep_bone_lengths
    pose_scale = model.config.pose_residual if pose_scale is None else pose_scale
    batch = context.shape[0]
    origin, rotation = geometry.heading_frame(context[:, -1])
    ctx = geometry.to_local(context, origin, rotation)
    goal = geometry.to_local(target, origin, rotation)
    base = geometry.interpolate(model.config.base, ctx, goal, gap)
    if z is None:
        z = context.new_zeros(batch, max(1, model.noise_dim))
    out = model(ctx.reshape(batch, -1, FEATURES), goal.reshape(batch, FEATURES),
                base.reshape(batch, gap, FEATURES), z).reshape(batch, gap, skeleton.NUM_JOINTS, 3)
    if pose_scale != 1.0:
        # The root's residual moves the whole body; the rest of each joint's residual (the
        # pose) is shrunk towards the interpolation's pose.
        residual = out - base
        root = residual[:, :, skeleton.ROOT:skeleton.ROOT + 1]
        out = base + root + pose_scale * (residual - root)
    if keep:
        out = geometry.set_bone_lengths(out, geometry.interpolated_bone_lengths(ctx[:, -1], goal, gap))
    return geometry.to_world(out, origin, rotation)


def inbetween(model, context, target, gap: int, noise: float = 0.0, generator: torch.Generator | None = None,
              keep_bone_lengths: bool | None = None) -> np.ndarray:
    """:func:`predict` from numpy arrays, without gradients: ``(B, gap, 17, 3)`` float32.

    ``noise`` scales the standard-normal noise input (drawn from ``generator``; 0 gives
    the deterministic in-between)."""
    device = model_device(model)
    ctx = torch.as_tensor(np.asarray(context, dtype=np.float32), device=device)
    goal = torch.as_tensor(np.asarray(target, dtype=np.float32), device=device)
    z = None
    if noise > 0:
        z = torch.randn(ctx.shape[0], max(1, model.noise_dim), generator=generator).to(device) * noise
    was_training = model.training
    model.eval()
    with torch.no_grad():
        out = predict(model, ctx, goal, gap, z, keep_bone_lengths)
    model.train(was_training)
    return out.cpu().numpy().astype(np.float32)


def pad_context(frames: np.ndarray, context: int) -> np.ndarray:
    """The last ``context`` frames of ``(T, 17, 3)``; fewer are padded in front with the
    first (as training pads short windows)."""
    frames = np.asarray(frames)[-context:]
    if len(frames) < context:
        frames = np.concatenate([np.repeat(frames[:1], context - len(frames), axis=0), frames])
    return frames


def missing_runs(joints: np.ndarray) -> list[tuple[int, int]]:
    """``[start, stop)`` of every run of frames with any non-finite coordinate."""
    missing = ~np.isfinite(joints).all(axis=(-1, -2))
    padded = np.concatenate([[False], missing, [False]])
    edges = np.flatnonzero(padded[1:] != padded[:-1])
    return list(zip(edges[::2].tolist(), edges[1::2].tolist()))


def fill_gaps(model, joints: np.ndarray, context: int, max_gap: int, source=None, label: str = "sequence",
              noise: float = 0.0, generator: torch.Generator | None = None) -> tuple[np.ndarray, list]:
    """Fill every run of missing frames of ``joints (T, 17, 3)`` (a frame is missing when any
    coordinate is NaN or inf) with the model, left to right, so a filled gap is context for
    the next one. Known frames are copied unchanged.

    Returns ``(filled (T, 17, 3) float32, gaps [(start, stop), ...])``. A gap at the start or
    end (no known frame on one side), a gap longer than ``max_gap``, or a sequence with no
    known frame is an :class:`InputError` naming ``label`` and the frames.
    """
    joints = np.asarray(joints)
    if joints.ndim != 3 or joints.shape[1:] != (skeleton.NUM_JOINTS, 3):
        raise InputError(source, f"{label} has shape {joints.shape}, expected (T, {skeleton.NUM_JOINTS}, 3)")
    if len(joints) == 0:
        raise InputError(source, f"{label} is a zero-length sequence")
    runs = missing_runs(joints)
    if runs and runs[0] == (0, len(joints)):
        raise InputError(source, f"{label}: every frame is missing (NaN), nothing to in-between from")
    out = np.array(joints, dtype=np.float32, copy=True)
    for start, stop in runs:
        where = f"{label}: frames {start}-{stop - 1} are missing"
        if start == 0:
            raise InputError(source, f"{where} with no known frame before them (in-betweening needs "
                                     "known frames on both sides; trim the sequence start)")
        if stop == len(joints):
            raise InputError(source, f"{where} with no known frame after them (in-betweening needs "
                                     "known frames on both sides; trim the sequence end)")
        if stop - start > max_gap:
            raise InputError(source, f"{where}: a {stop - start}-frame gap is longer than the "
                                     f"{max_gap} frames the model was trained for (hallucinate.train.gap_max)")
        ctx = pad_context(out[:start], context)[None]
        out[start:stop] = inbetween(model, ctx, out[stop][None], stop - start, noise, generator)[0]
    return out, runs
