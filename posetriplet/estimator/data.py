"""Estimator inputs and targets: ray slopes, left/right flips, training windows.

The estimator sees 2D keypoints as camera ray slopes ``(x/z, y/z)`` — pixels through
:func:`posetriplet.camera.pixels_to_normalized` with the sequence's intrinsics — and
predicts camera-frame 3D. Mirroring the image about the camera's vertical axis maps ray
slopes ``(u, v) -> (-u, v)`` and camera-frame points ``(x, y, z) -> (-x, y, z)``, with
left and right joints swapped; :func:`flip_keypoints` / :func:`flip_points` do that for
numpy arrays and torch tensors alike, and are their own inverses.

Training windows are ``receptive_field`` frames centred on a uniformly drawn frame of a
uniformly drawn frame position (longer sequences are drawn more often). Frames beyond
either end of a sequence repeat its first or last frame — the same edge replication
inference pads with, so the model learns the sequence ends it will be asked about.
"""

from __future__ import annotations

import numpy as np

from .. import skeleton
from ..camera import pixels_to_normalized
from ..errors import InputError
from ..store import MotionSet

PERM = skeleton.FLIP_PERMUTATION


def flip_keypoints(slopes):
    """Mirror ray slopes ``(..., 17, 2)``: negate ``u`` and swap left/right joints."""
    out = slopes[..., PERM, :]
    sign = _sign_like(out, 2)
    return out * sign


def flip_points(points):
    """Mirror camera-frame points ``(..., 17, 3)``: negate ``x`` and swap left/right joints."""
    out = points[..., PERM, :]
    return out * _sign_like(out, 3)


def flip_root(root):
    """Mirror camera-frame positions ``(..., 3)`` (no joint axis): negate ``x``."""
    return root * _sign_like(root, 3)


def _sign_like(x, dims):
    sign = np.ones(dims, dtype=np.float32)
    sign[0] = -1.0
    if isinstance(x, np.ndarray):
        return sign.astype(x.dtype)
    import torch

    return torch.as_tensor(sign, dtype=x.dtype, device=x.device)


def ray_slopes(motion: MotionSet, source=None) -> np.ndarray:
    """Ray slopes ``(F, 17, 2)`` of a motion set's ``joints_2d`` with its per-sequence intrinsics."""
    if "joints_2d" not in motion.frames:
        raise InputError(source, "no joints_2d (2D keypoints) in the input")
    if "camera_intrinsics" not in motion.sequences:
        raise InputError(source, "no camera_intrinsics: the 2D keypoints cannot be turned into rays")
    intrinsics = np.repeat(motion.sequences["camera_intrinsics"], motion.lengths, axis=0)
    slopes = pixels_to_normalized(motion.frames["joints_2d"].astype(np.float64), intrinsics[:, None, :])
    if not np.isfinite(slopes).all():
        raise InputError(source, "2D keypoints or intrinsics hold NaN or inf values")
    return slopes.astype(np.float32)


def window_indices(offsets: np.ndarray, centres: np.ndarray, length: int) -> np.ndarray:
    """Frame indices ``(B, length)`` of windows around global frames ``centres`` (frame
    ``(length - 1) // 2`` of each window is the centre), clamped to each window's own
    sequence (edge replication)."""
    seq = np.searchsorted(offsets, centres, side="right") - 1
    idx = centres[:, None] + (np.arange(length) - (length - 1) // 2)[None, :]
    return np.clip(idx, offsets[seq][:, None], offsets[seq + 1][:, None] - 1)


class FrameWindows:
    """Windows of ``length`` frames of one frame array ``(F, ...)`` of concatenated sequences,
    drawn uniformly over frames with edge replication: ``sample(batch_size) -> (B, length, ...)``."""

    def __init__(self, frames: np.ndarray, lengths, length: int, seed: int = 0):
        self.frames = np.asarray(frames, dtype=np.float32)
        self.offsets = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
        self.length = int(length)
        self.rng = np.random.default_rng(seed)

    def sample(self, batch_size: int) -> np.ndarray:
        centres = self.rng.integers(0, self.offsets[-1], size=batch_size)
        return self.frames[window_indices(self.offsets, centres, self.length)]


def group_edges(group_frames, total_frames: int) -> np.ndarray | None:
    """Frame edges of consecutive groups of sequences (e.g. one per pair store), checked to
    partition ``total_frames``; ``None`` for no groups."""
    if group_frames is None:
        return None
    edges = np.concatenate([[0], np.cumsum(group_frames)]).astype(np.int64)
    if edges[-1] != total_frames or (np.diff(edges) <= 0).any():
        raise ValueError(f"group frame counts {list(group_frames)} do not partition {total_frames} frames")
    return edges


def draw_centres(rng: np.random.Generator, total_frames: int, edges: np.ndarray | None, batch_size: int) -> np.ndarray:
    """Window centre frames: uniform over all frames, or — with group ``edges`` — from every
    group equally often, uniform within it."""
    if edges is None:
        return rng.integers(0, total_frames, size=batch_size)
    group = rng.integers(0, len(edges) - 1, size=batch_size)
    lo, hi = edges[group], edges[group + 1]
    return lo + np.floor(rng.random(batch_size) * (hi - lo)).astype(np.int64)


class WindowSampler:
    """Draws training windows from fixed 2D-3D pairs (a ``project`` stage store).

    Args:
        slopes: ``(F, 17, 2)`` ray slopes, concatenated sequences.
        points: ``(F, 17, 3)`` camera-frame joints (absolute), aligned with ``slopes``.
        lengths: frames per sequence.
        receptive_field: window length.
        seed: seed of the window draws.
        group_frames: optional frame counts of consecutive groups of sequences (e.g. one per
            pair store); windows then come from every group equally often, whatever its size.
    """

    def __init__(self, slopes, points, lengths, receptive_field: int, seed: int = 0, group_frames=None):
        self.slopes = np.asarray(slopes, dtype=np.float32)
        self.points = np.asarray(points, dtype=np.float32)
        self.offsets = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
        self.receptive_field = receptive_field
        self.rng = np.random.default_rng(seed)
        self.group_edges = group_edges(group_frames, self.offsets[-1])

    @classmethod
    def from_motion(cls, motion: MotionSet, receptive_field: int, seed: int = 0, source=None, group_frames=None):
        if "joints_3d_camera" not in motion.frames:
            raise InputError(source, "no joints_3d_camera: a training store needs camera-frame 3D targets")
        return cls(ray_slopes(motion, source), motion.frames["joints_3d_camera"], motion.lengths,
                   receptive_field, seed, group_frames)

    def sample(self, batch_size: int) -> tuple[np.ndarray, np.ndarray]:
        """``(B, RF, 17, 2)`` input windows and ``(B, 17, 3)`` centre-frame targets."""
        centres = draw_centres(self.rng, self.offsets[-1], self.group_edges, batch_size)
        idx = window_indices(self.offsets, centres, self.receptive_field)
        return self.slopes[idx], self.points[centres]


def fit_normalization(slopes: np.ndarray, root_depths: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Mean and std ``(17, 2)`` of ray slopes over the data and its mirror image (so the
    normalisation commutes with flipping), and the median root depth."""
    both = np.concatenate([slopes, flip_keypoints(slopes)]).reshape(-1, skeleton.NUM_JOINTS, 2)
    mean = both.mean(axis=0)
    std = both.std(axis=0)
    return mean.astype(np.float32), np.maximum(std, 1e-4).astype(np.float32), float(np.median(root_depths))


class UnlabeledWindowSampler:
    """Draws windows of the real unlabeled 2D (no 3D): what the self-supervised terms of
    training (reprojection, bone lengths; :mod:`.train`) see.

    ``sample(batch_size)`` returns ``(B, RF, 17, 2)`` ray-slope windows and the centre
    frame's confidences ``(B, 17)`` (1 where the store has none).
    """

    def __init__(self, slopes, confidence, lengths, receptive_field: int, seed: int = 0):
        self.slopes = np.asarray(slopes, dtype=np.float32)
        self.confidence = np.asarray(confidence, dtype=np.float32)
        self.offsets = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
        self.receptive_field = receptive_field
        self.rng = np.random.default_rng(seed)

    @classmethod
    def from_motion(cls, motion: MotionSet, receptive_field: int, seed: int = 0, source=None):
        confidence = motion.frames.get("confidence")
        if confidence is None:
            confidence = np.ones(motion.frames["joints_2d"].shape[:2], dtype=np.float32) \
                if "joints_2d" in motion.frames else None
        return cls(ray_slopes(motion, source), confidence, motion.lengths, receptive_field, seed)

    def sample(self, batch_size: int) -> tuple[np.ndarray, np.ndarray]:
        centres = self.rng.integers(0, self.offsets[-1], size=batch_size)
        idx = window_indices(self.offsets, centres, self.receptive_field)
        return self.slopes[idx], self.confidence[centres]
