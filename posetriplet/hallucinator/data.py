"""Training data of the hallucinator: clean clips, windows around gaps, root displacements.

- :func:`clean_clips` turns a motion set's ``joints_3d`` into :class:`Clip`\\ s at the
  model's frame rate, **cut at fail-safe frames**: an imitated store marks with
  ``fail_safe = 1`` the frames where the simulator was re-initialised from the reference,
  a jump no real motion makes, so each such frame ends one clip and the next frame starts
  another.
- :class:`WindowSampler` draws batches of ``context + gap + 1`` frame windows (context,
  gap, target) from the clips, with time-warp (clips resampled at several speeds) and
  mirror augmentation; a clip too short for the full context gives a window whose first
  context frames repeat its first frame. Windows are also played backwards.
- :class:`DisplacementPool` holds the data's own root displacements over a key-frame
  interval (in the heading frame of its start) and heading changes, which generation
  draws from.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from .. import skeleton
from ..errors import InputError
from ..motion import resample
from ..store import MotionSet
from . import geometry
from .config import InbetweenTrainConfig


@dataclass
class Clip:
    """A run of clean frames of one sequence, at the model's frame rate."""

    joints: np.ndarray
    """``(T, 17, 3)`` float32 world joints."""
    name: str
    """The sequence it was cut from."""
    source: str
    """That sequence's source clip (key frames are drawn from different sources)."""
    start: int
    """Index of its first frame in the sequence, in the sequence's own frames."""
    step: float
    """Sequence frames per clip frame (``fps_in / fps``); frame ``i`` is sequence frame
    ``start + i * step``."""

    def source_frame(self, i: int) -> int:
        return int(round(self.start + i * self.step))


def clean_clips(motion: MotionSet, fps: float, min_frames: int = 1, source=None) -> list[Clip]:
    """The clean runs of ``joints_3d`` of every sequence of ``motion``, resampled to ``fps``;
    runs shorter than ``min_frames`` (after resampling) are dropped."""
    if "joints_3d" not in motion.frames:
        raise InputError(source, "no joints_3d (world-frame 3D motion) to train the hallucinator on")
    rates = motion.sequence_fps() if ("fps" in motion.sequences or motion.fps) else np.full(len(motion), fps)
    fail = motion.split("fail_safe") if "fail_safe" in motion.frames else [None] * len(motion)
    clips = []
    for i, joints in enumerate(motion.split("joints_3d")):
        bad = np.zeros(len(joints), dtype=bool) if fail[i] is None else np.asarray(fail[i]).astype(bool)
        for start, stop in _runs(~bad):
            part = resample(np.asarray(joints[start:stop], dtype=np.float32), float(rates[i]), fps)
            if len(part) >= min_frames:
                clips.append(Clip(part, motion.names[i], motion.sources[i], start, float(rates[i]) / fps))
    return clips


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``[start, stop)`` of every run of True in a 1-D mask."""
    padded = np.concatenate([[False], mask, [False]])
    edges = np.flatnonzero(padded[1:] != padded[:-1])
    return list(zip(edges[::2].tolist(), edges[1::2].tolist()))


def speed_factors(speed_range: tuple[float, float]) -> np.ndarray:
    """The speeds clips are resampled at: four across the range, plus 1 when inside it."""
    lo, hi = float(speed_range[0]), float(speed_range[1])
    if hi < lo or lo <= 0:
        raise ValueError(f"speed_range must be positive and increasing, got {speed_range}")
    values = np.linspace(lo, hi, 4) if hi > lo else np.array([lo])
    if lo <= 1.0 <= hi:
        values = np.concatenate([values, [1.0]])
    return np.unique(values)


class WindowSampler:
    """Batches of windows ``(B, context + gap + 1, 17, 3)`` around a gap, seeded."""

    def __init__(self, clips: list[Clip], config: InbetweenTrainConfig, seed=0, source=None):
        self.config = config
        self.context = config.context
        self.rng = np.random.default_rng(seed)
        shortest = config.min_context + config.gap_min + 1
        # Too short at its own speed is too short: slowing it down would invent the frames.
        usable = [c.joints for c in clips if len(c.joints) >= shortest]
        if not usable:
            longest = max((len(c.joints) for c in clips), default=0)
            raise InputError(source, f"no clean clip is long enough to train on: the longest has {longest} "
                                     f"frames, a window needs {shortest} (min_context {config.min_context} + "
                                     f"gap_min {config.gap_min} + 1 target)")
        self.clips = [resample(c, 1.0, 1.0 / s) if s != 1.0 else c
                      for c in usable for s in speed_factors(config.speed_range)]
        self.lengths = np.array([len(c) for c in self.clips], dtype=np.int64)
        self.gap_max = int(min(config.gap_max, self.lengths.max() - config.min_context - 1))

    def sample(self, batch: int, gap: int) -> np.ndarray:
        cfg, c = self.config, self.context
        need = cfg.min_context + gap + 1
        # Every window start in every long-enough clip is equally likely.
        starts_per_clip = np.maximum(self.lengths - need + 1, 0)
        if starts_per_clip.sum() == 0:
            raise ValueError(f"no clip holds a gap of {gap} frames")
        which = self.rng.choice(len(self.clips), size=batch, p=starts_per_clip / starts_per_clip.sum())
        out = np.empty((batch, c + gap + 1, skeleton.NUM_JOINTS, 3), dtype=np.float32)
        for b, k in enumerate(which):
            clip = self.clips[k]
            real = int(min(c, len(clip) - gap - 1))
            if self.rng.random() < cfg.short_context and real > cfg.min_context:
                real = int(self.rng.integers(cfg.min_context, real + 1))
            s = int(self.rng.integers(0, len(clip) - (real + gap + 1) + 1))
            window = clip[s:s + real + gap + 1]
            if self.rng.random() < cfg.reverse_probability:
                window = window[::-1]
            out[b, c - real:] = window
            out[b, :c - real] = window[0]
        flip = self.rng.random(batch) < cfg.mirror_probability
        if flip.any():
            out[flip] = geometry.mirror(torch.from_numpy(out[flip])).numpy()
        return out

    def draw_gap(self) -> int:
        return int(self.rng.integers(self.config.gap_min, self.gap_max + 1))


class DisplacementPool:
    """Root displacements ``(dx, dy)`` over ``interval`` frames, in the heading frame of the
    first frame, and the heading change, from every clip frame that has one.

    When no clip is longer than ``interval``, the displacements over the longest span there
    is are scaled up to ``interval`` (``span`` says which span was used)."""

    def __init__(self, clips: list[Clip], interval: int):
        longest = max((len(c.joints) for c in clips), default=0)
        self.span = min(interval, longest - 1)
        rows = []
        for clip in clips if self.span >= 1 else []:
            if len(clip.joints) <= self.span:
                continue
            j = torch.from_numpy(np.asarray(clip.joints, dtype=np.float64))
            a, b = j[:-self.span], j[self.span:]
            origin, rotation = geometry.heading_frame(a)
            moved = ((b[:, skeleton.ROOT] - origin)[:, None] @ rotation)[:, 0]
            turn = geometry.heading(b) - geometry.heading(a)
            turn = torch.atan2(torch.sin(turn), torch.cos(turn))
            rows.append(torch.stack([moved[:, 0], moved[:, 1], turn], dim=-1).numpy())
        self.values = np.concatenate(rows) * (interval / self.span) if rows else np.zeros((0, 3))

    def __len__(self) -> int:
        return len(self.values)

    def draw(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``(n, 3)``: ``dx, dy`` (metres) and ``dheading`` (radians)."""
        return self.values[rng.integers(0, len(self.values), size=n)]
