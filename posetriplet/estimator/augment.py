"""Detector-like noise on the training pairs' 2D, sized from the real 2D.

Projected 2D is exact; the real 2D the estimator is applied to comes from a detector. On the
demo, the median squared second difference of the real 2D (in units of the person's 2D height)
is several times that of the projected pairs: the estimator trains on smoother input than it
meets. :class:`InputNoise` adds two kinds of error to the labeled windows (never to the real
ones), in units of the person's 2D height in the window's centre frame:

- **jitter**: independent Gaussian noise of standard deviation ``jitter`` on every coordinate
  of every joint and frame. :func:`fit_input_jitter` sizes it from the real 2D alone (no 3D):
  the jitter under which the labeled 2D's median squared second difference equals the real
  2D's (the median, not the mean, so that the real 2D's outliers do not count as jitter);
- **outliers**: with probability ``outlier_rate`` per joint and frame, the joint is displaced
  by a uniform ``outlier_size`` in a random direction for that frame, as a detector locking
  onto the wrong limb does. Not fitted: a generic setting (docs/coevolution.md says what was
  measured).

Drawn from one seeded generator, so training stays deterministic given its seed.
"""

from __future__ import annotations

import math

import numpy as np

#: For i.i.d. jitter ``s`` the squared second difference of a 2D point is ``6 s^2 chi^2_2``,
#: whose median is this times ``s^2``.
_JITTER_TO_MEDIAN = 6.0 * 2.0 * math.log(2.0)


def person_heights(windows: np.ndarray) -> np.ndarray:
    """2D height (vertical extent of the joints) of the centre frame of windows ``(B, RF, 17, 2)``."""
    centre = windows[:, windows.shape[1] // 2, :, 1]
    return np.maximum(centre.max(-1) - centre.min(-1), 1e-6)


def median_second_difference(windows: np.ndarray) -> float:
    """Median squared second difference of the joints of windows ``(B, RF, 17, 2)``, in units of
    the person's height squared. Zero differences (frames replicated beyond a sequence's end)
    are left out."""
    d2 = windows[:, 2:] - 2 * windows[:, 1:-1] + windows[:, :-2]
    sq = (d2 ** 2).sum(-1) / person_heights(windows)[:, None, None] ** 2
    sq = sq[sq > 0]
    return float(np.median(sq)) if sq.size else 0.0


def fit_input_jitter(labeled_windows: np.ndarray, real_windows: np.ndarray, seed=0, iterations: int = 30) -> float:
    """The jitter (fraction of the person's height) under which the labeled windows' median
    squared second difference equals the real windows' (0 when the labeled 2D is already as
    rough): bisection over one fixed draw of the noise."""
    target = median_second_difference(real_windows)
    labeled = labeled_windows.astype(np.float64)
    smooth = median_second_difference(labeled)
    if smooth >= target:
        return 0.0
    draw = np.random.default_rng(seed).standard_normal(labeled.shape) * person_heights(labeled)[:, None, None, None]
    # The first guess treats the medians as additive; the bracket is twice it.
    guess = math.sqrt((target - smooth) / _JITTER_TO_MEDIAN)
    lo, hi = 0.0, 2.0 * guess
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        if median_second_difference(labeled + mid * draw) < target:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


class InputNoise:
    """``noise(windows) -> windows``: jitter and outliers on 2D windows ``(B, RF, 17, 2)`` (module docstring)."""

    def __init__(self, jitter: float, outlier_rate: float, outlier_size: tuple[float, float], seed):
        self.jitter, self.outlier_rate = float(jitter), float(outlier_rate)
        self.outlier_size = (float(outlier_size[0]), float(outlier_size[1]))
        self.rng = np.random.default_rng(seed)

    @property
    def active(self) -> bool:
        return self.jitter > 0 or self.outlier_rate > 0

    def __call__(self, windows: np.ndarray) -> np.ndarray:
        if not self.active:
            return windows
        scale = person_heights(windows)[:, None, None, None].astype(np.float32)
        out = windows.astype(np.float32, copy=True)
        if self.jitter > 0:
            out += self.rng.standard_normal(out.shape, dtype=np.float32) * (self.jitter * scale)
        if self.outlier_rate > 0:
            b, f, j = np.nonzero(self.rng.random(out.shape[:3], dtype=np.float32) < self.outlier_rate)
            angle = self.rng.uniform(0, 2 * np.pi, len(b))
            size = self.rng.uniform(*self.outlier_size, len(b)) * scale[b, 0, 0, 0]
            out[b, f, j] += (np.stack([np.cos(angle), np.sin(angle)], -1) * size[:, None]).astype(np.float32)
        return out


def resolve_input_jitter(config, labeled_sampler, real_sampler, windows: int = 4096):
    """``config`` (a :class:`~.config.TrainConfig`, ``input_jitter = "fit"``) with the jitter
    fitted on ``windows`` windows of each sampler (0 without a real sampler)."""
    import dataclasses

    jitter = 0.0 if real_sampler is None else \
        fit_input_jitter(labeled_sampler.sample(windows)[0], real_sampler.sample(windows)[0], seed=[config.seed, 8])
    return dataclasses.replace(config, input_jitter=jitter)
