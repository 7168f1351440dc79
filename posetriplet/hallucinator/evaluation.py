"""In-betweening accuracy on held-out motion, the model against three baselines.

Protocol (LaFAN1's, on world-frame 17-joint positions): every window of ``context`` known
frames, a gap of ``gap`` frames and one known target frame, at every start frame of every
sequence long enough for it (stride 1: the demo clips are short). Per method, over the gap
frames, millimetres:

- ``mpjpe``: mean joint position error, global positions (the root trajectory counts);
- ``pose``: the same after moving each frame's root onto the truth (the pose alone);
- ``root``: the root joint's position error;
- ``bone``: mean absolute bone-length error;
- ``npss``: normalised power spectrum similarity (Gopalakrishnan et al. 2019, as the
  LaFAN1 benchmark computes it) of the coordinates over the gap, in the heading frame of
  the last context frame (lower is better; 0 = same spectra).

Methods: ``model`` (deterministic: zero noise), ``lerp``, ``zero_velocity`` and ``hermite``
(see :mod:`.geometry`).

Generated motion: :func:`diversity` (K samples from the same key frames),
:func:`nearest_neighbour_mm` (how far generated windows are from the training windows,
i.e. whether the model copies), :func:`motion_quality` (bone-length drift, foot skating,
ground penetration, floating).
"""

from __future__ import annotations

import math

import numpy as np
import torch

from .. import metrics, skeleton
from . import geometry
from .inference import inbetween

METHODS = ("model", "lerp", "zero_velocity", "hermite")


def windows_of(sequences: list[np.ndarray], context: int, gap: int) -> tuple[np.ndarray, np.ndarray]:
    """Every ``context + gap + 1`` frame window ``(N, L, 17, 3)`` and the sequence it is from."""
    length = context + gap + 1
    out, owner = [], []
    for i, seq in enumerate(sequences):
        for s in range(len(seq) - length + 1):
            out.append(seq[s:s + length])
            owner.append(i)
    if not out:
        return np.zeros((0, length, skeleton.NUM_JOINTS, 3), dtype=np.float32), np.zeros(0, dtype=np.int64)
    return np.stack(out).astype(np.float32), np.array(owner)


def npss(truth: np.ndarray, pred: np.ndarray) -> float:
    """NPSS of ``(N, T, D)`` sequences (power-weighted EMD between normalised spectra)."""
    gt_power = np.square(np.real(np.fft.fft(truth, axis=1)))
    pred_power = np.square(np.real(np.fft.fft(pred, axis=1)))
    gt_total, pred_total = gt_power.sum(axis=1), pred_power.sum(axis=1)
    gt_cdf = np.cumsum(gt_power / np.maximum(gt_total[:, None], 1e-12), axis=1)
    pred_cdf = np.cumsum(pred_power / np.maximum(pred_total[:, None], 1e-12), axis=1)
    emd = np.abs(pred_cdf - gt_cdf).sum(axis=1)
    if gt_total.sum() <= 0:
        return 0.0
    return float(np.average(emd, weights=gt_total))


def baseline(method: str, context: np.ndarray, target: np.ndarray, gap: int) -> np.ndarray:
    """A non-learned in-between ``(B, gap, 17, 3)``."""
    ctx, goal = torch.from_numpy(context).double(), torch.from_numpy(target).double()
    if method == "lerp":
        out = geometry.lerp(ctx[:, -1], goal, gap)
    elif method == "zero_velocity":
        out = geometry.zero_velocity(ctx[:, -1], goal, gap)
    elif method == "hermite":
        out = geometry.hermite(ctx[:, -2], ctx[:, -1], goal, gap)
    elif method in ("lerp_bones", "hermite_bones"):
        # What an untrained model gives (its output head starts at zero): the base
        # interpolation rebuilt with bone lengths blended between the ends.
        out = baseline(method.split("_")[0], context, target, gap)
        bones = geometry.interpolated_bone_lengths(ctx[:, -1], goal, gap)
        return geometry.set_bone_lengths(torch.from_numpy(out).double(), bones).numpy().astype(np.float32)
    else:
        raise ValueError(f"unknown baseline {method!r}")
    return out.numpy().astype(np.float32)


def scores(pred: np.ndarray, truth: np.ndarray, last_context: np.ndarray) -> dict:
    """The metrics of predicted gaps ``(N, G, 17, 3)`` against the truth, millimetres."""
    error = np.linalg.norm(pred - truth, axis=-1)
    root = skeleton.ROOT
    pose = np.linalg.norm((pred - pred[..., root:root + 1, :]) - (truth - truth[..., root:root + 1, :]), axis=-1)
    bones = (geometry.bone_lengths(torch.from_numpy(pred)) - geometry.bone_lengths(torch.from_numpy(truth))).abs().numpy()
    origin, rotation = geometry.heading_frame(torch.from_numpy(last_context).double())

    def local(x):
        return geometry.to_local(torch.from_numpy(x).double(), origin, rotation).numpy().reshape(len(x), x.shape[1], -1)

    return {"mpjpe": 1000 * float(error.mean()), "pose": 1000 * float(pose.mean()),
            "root": 1000 * float(error[..., root].mean()), "bone": 1000 * float(bones.mean()),
            "npss": npss(local(truth), local(pred))}


def evaluate(model, sequences: list[np.ndarray], gaps=(5, 15, 30), context: int = 10, batch: int = 512,
             names: list[str] | None = None) -> dict:
    """``{str(gap): {method: scores, "windows": N, "sequences": [names used]}}`` on the
    windows of ``sequences`` (world ``(T, 17, 3)`` arrays); ``model=None`` scores only the
    baselines. A gap no sequence is long enough for reports ``windows: 0``."""
    names = names or [str(i) for i in range(len(sequences))]
    out = {}
    for gap in gaps:
        win, owner = windows_of(sequences, context, gap)
        entry: dict = {"windows": int(len(win)), "sequences": sorted({names[i] for i in owner})}
        if len(win):
            ctx, truth, goal = win[:, :context], win[:, context:context + gap], win[:, context + gap]
            for method in METHODS:
                if method == "model":
                    if model is None:
                        continue
                    pred = np.concatenate([inbetween(model, ctx[i:i + batch], goal[i:i + batch], gap)
                                           for i in range(0, len(win), batch)])
                else:
                    pred = baseline(method, ctx, goal, gap)
                entry[method] = scores(pred, truth, ctx[:, -1])
        out[str(gap)] = entry
    return out


# --- generated motion ------------------------------------------------------------------

def diversity(model, context: np.ndarray, target: np.ndarray, gap: int, samples: int = 8, noise: float = 1.0,
              seed: int = 0) -> float:
    """Mean pairwise distance (mm, mean joint distance over the gap) between ``samples``
    in-betweens of the same windows ``(N, C, 17, 3)`` -> ``(N, 17, 3)`` with different noise."""
    generator = torch.Generator().manual_seed(seed)
    draws = np.stack([inbetween(model, context, target, gap, noise, generator) for _ in range(samples)])
    total, pairs = 0.0, 0
    for a in range(samples):
        for b in range(a + 1, samples):
            total += float(np.linalg.norm(draws[a] - draws[b], axis=-1).mean())
            pairs += 1
    return 1000 * total / max(1, pairs)


def canonical_windows(sequences: list[np.ndarray], length: int, stride: int) -> np.ndarray:
    """Windows ``(N, length * 51)`` in the heading frame of their first frame (what they look
    like wherever and whichever way they happen)."""
    win = []
    for seq in sequences:
        for s in range(0, len(seq) - length + 1, stride):
            win.append(seq[s:s + length])
    if not win:
        return np.zeros((0, length * skeleton.NUM_JOINTS * 3), dtype=np.float32)
    w = torch.from_numpy(np.stack(win).astype(np.float64))
    origin, rotation = geometry.heading_frame(w[:, 0])
    return geometry.to_local(w, origin, rotation).reshape(len(w), -1).float().numpy()


def nearest_neighbour_mm(queries: np.ndarray, references: np.ndarray, batch: int = 1024) -> float:
    """Mean over ``queries`` of the root-mean-square joint distance (mm) to the nearest of
    ``references`` (both from :func:`canonical_windows`)."""
    if not len(queries) or not len(references):
        return float("nan")
    ref = torch.from_numpy(references)
    scale = math.sqrt(queries.shape[1] / 3)
    best = [torch.cdist(torch.from_numpy(queries[i:i + batch]), ref).min(dim=1).values
            for i in range(0, len(queries), batch)]
    return 1000 * float(torch.cat(best).mean()) / scale


def motion_quality(sequences: list[np.ndarray], fps: float) -> dict:
    """Plausibility of world motion: bone-length drift (mm: mean and largest absolute
    deviation of a bone from its median length in the same sequence), foot skating (m/s),
    ground penetration (m) and floating (share of frames), averaged over sequences."""
    drift, worst, skate, pen, flt = [], [], [], [], []
    for seq in sequences:
        j = np.asarray(seq, dtype=np.float64)
        lengths = skeleton.bone_lengths(j)
        dev = np.abs(lengths - np.median(lengths, axis=0))
        drift.append(float(dev.mean()))
        worst.append(float(dev.max()))
        skate.append(float(metrics.foot_skating(j, fps)))
        pen.append(float(metrics.ground_penetration(j)))
        flt.append(float(metrics.floating(j)))
    return {"bone_drift_mm": 1000 * float(np.mean(drift)), "bone_drift_max_mm": 1000 * float(np.max(worst)),
            "foot_skating": float(np.mean(skate)), "ground_penetration": float(np.mean(pen)),
            "floating": float(np.mean(flt))}
