"""A detector-like noise model for synthetic 2D keypoints (the demo's "real" 2D input).

Projected mocap is exact; a 2D detector's output is not. :func:`detect` turns exact
keypoints ``(T, 17, 2)`` into what a detector would plausibly report, with three kinds of
error, all in units of the person's 2D size (the height of the box around the keypoints,
per frame), so a far, small person gets proportionally smaller pixel errors:

- **jitter**: every joint, every frame, a Gaussian error of standard deviation
  ``jitter * JOINT_SCALE[j]``, correlated in time by an AR(1) process (``correlation``):
  detectors err coherently over a few frames rather than independently per frame. Hips
  are the least precise joints of a detector (they are under clothing), wrists and
  ankles next; the scale per joint follows the COCO keypoint sigmas in spirit.
- **outliers**: with probability ``outlier_rate`` per joint and frame a burst of
  ``outlier_frames`` frames starts in which the joint is displaced by ``outlier_size``
  (uniform) in a random direction — a detector locking onto the wrong limb or background.
- **swaps**: with probability ``swap_rate`` per frame a burst starts in which the left and
  right joints of one limb (arm or leg) are exchanged — the classic left/right confusion.

**Confidence** reflects the error: ``1 - error / confidence_scale`` (clipped to
``[confidence_floor, 1]``) plus Gaussian noise of ``confidence_noise``; a share
``confident_outliers`` of the outliers and swaps keep the confidence they would have had
without the error, as real detectors are sometimes confidently wrong.

Everything is drawn from one seeded generator: the same input and seed give the same output.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import skeleton

#: Relative jitter per joint (H36M order): hips least precise, head and shoulders most.
JOINT_SCALE = np.array([1.6, 1.5, 1.1, 1.0, 1.5, 1.1, 1.0, 1.4, 0.9, 0.8, 0.8, 0.9, 1.0, 1.1, 0.9, 1.0, 1.1])

#: Limbs that a detector may swap left for right: (right joints, left joints).
SWAPPABLE_LIMBS = (
    ((1, 2, 3), (4, 5, 6)),          # legs
    ((14, 15, 16), (11, 12, 13)),    # arms
)


@dataclass(frozen=True)
class DetectorNoiseConfig:
    """The error model of :func:`detect` (module docstring); sizes are fractions of the
    person's 2D height. Defaults: a few pixels of jitter for a person 400 px tall (a good
    modern detector on studio footage) and a few percent of bad joints."""

    jitter: float = 0.01
    """Standard deviation of the per-joint jitter before ``JOINT_SCALE`` (0.01 = 4 px at 400 px)."""
    correlation: float = 0.5
    """AR(1) coefficient of the jitter from one frame to the next (0 = independent frames)."""
    outlier_rate: float = 0.004
    """Chance per joint and frame that an outlier burst starts."""
    outlier_frames: tuple[int, int] = (1, 6)
    """Length range of an outlier burst, frames (inclusive)."""
    outlier_size: tuple[float, float] = (0.08, 0.3)
    """Range of an outlier's displacement."""
    swap_rate: float = 0.002
    """Chance per frame that a left/right swap of one limb starts."""
    swap_frames: tuple[int, int] = (1, 4)
    """Length range of a swap burst, frames (inclusive)."""
    confidence_scale: float = 0.15
    """Error (fraction of the 2D height) at which the confidence reaches 0."""
    confidence_floor: float = 0.02
    """Lowest reported confidence (a detector reports every joint)."""
    confidence_noise: float = 0.05
    """Standard deviation of noise on the confidence."""
    confident_outliers: float = 0.25
    """Share of outliers and swaps whose confidence does not show the error."""
    enabled: bool = True
    """False: exact keypoints with confidence 1 (the old noise-free demo)."""


def person_height(keypoints: np.ndarray) -> np.ndarray:
    """Height ``(T,)`` of the box around each frame's keypoints ``(T, J, 2)``, pixels (at least 1)."""
    return np.maximum(np.ptp(keypoints[..., 1], axis=-1), np.ptp(keypoints[..., 0], axis=-1) * 0.5).clip(1.0)


def _bursts(rng: np.random.Generator, shape: tuple[int, ...], rate: float, frames: tuple[int, int]) -> np.ndarray:
    """Boolean mask ``shape`` (time on axis 0) of bursts starting with probability ``rate``."""
    starts = rng.random(shape) < rate
    mask = np.zeros(shape, dtype=bool)
    for index in zip(*np.nonzero(starts)):
        t, rest = index[0], index[1:]
        n = int(rng.integers(frames[0], frames[1] + 1))
        mask[(slice(t, t + n),) + rest] = True
    return mask


def detect(keypoints: np.ndarray, config: DetectorNoiseConfig, rng: np.random.Generator
           ) -> tuple[np.ndarray, np.ndarray]:
    """Detector-like keypoints ``(T, 17, 2)`` and confidences ``(T, 17)`` of exact ones."""
    exact = np.asarray(keypoints, dtype=np.float64)
    T, J = exact.shape[:2]
    if not config.enabled:
        return exact.astype(np.float32), np.ones((T, J), dtype=np.float32)
    size = person_height(exact)[:, None, None]  # (T, 1, 1)
    # AR(1) jitter with unit stationary variance: e_t = a e_{t-1} + sqrt(1 - a^2) n_t.
    a = float(np.clip(config.correlation, 0.0, 0.99))
    white = rng.standard_normal((T, J, 2))
    unit = np.empty_like(white)
    unit[0] = white[0]
    for t in range(1, T):
        unit[t] = a * unit[t - 1] + np.sqrt(1.0 - a * a) * white[t]
    error = unit * config.jitter * JOINT_SCALE[None, :, None] * size
    noisy = exact + error

    outlier = _bursts(rng, (T, J), config.outlier_rate, config.outlier_frames)
    if outlier.any():
        angle = rng.uniform(0, 2 * np.pi, (T, J))
        length = rng.uniform(*config.outlier_size, (T, J)) * size[..., 0]
        # One displacement per burst would need burst ids; a fresh one per frame of a burst
        # is what a detector flickering between wrong candidates looks like.
        offset = np.stack([np.cos(angle), np.sin(angle)], -1) * length[..., None]
        noisy = np.where(outlier[..., None], noisy + offset, noisy)
    swapped = np.zeros((T, J), dtype=bool)
    swap = _bursts(rng, (T, len(SWAPPABLE_LIMBS)), config.swap_rate, config.swap_frames)
    for limb, (right, left) in enumerate(SWAPPABLE_LIMBS):
        frames = swap[:, limb]
        if frames.any():
            r, l = list(right), list(left)
            block = noisy[frames]
            block[:, r + l] = block[:, l + r]
            noisy[frames] = block
            swapped[np.ix_(frames, r + l)] = True

    distance = np.linalg.norm(noisy - exact, axis=-1) / size[..., 0]
    honest = 1.0 - distance / config.confidence_scale
    bad = outlier | swapped
    if bad.any():
        # Confidently wrong: the confidence the joint would have had with jitter alone.
        jitter_only = 1.0 - np.linalg.norm(error, axis=-1) / size[..., 0] / config.confidence_scale
        fooled = bad & (rng.random((T, J)) < config.confident_outliers)
        honest = np.where(fooled, jitter_only, honest)
    confidence = honest + rng.normal(0.0, config.confidence_noise, (T, J))
    confidence = np.clip(confidence, config.confidence_floor, 1.0)
    return noisy.astype(np.float32), confidence.astype(np.float32)


def keypoint_error(noisy: np.ndarray, exact: np.ndarray) -> dict:
    """Summary of a noise draw: mean and 95th-percentile error (px), share of joints off by
    more than 10% of the person's height."""
    err = np.linalg.norm(np.asarray(noisy, dtype=np.float64) - exact, axis=-1)
    rel = err / person_height(np.asarray(exact, dtype=np.float64))[:, None]
    return {"mean_px": float(err.mean()), "p95_px": float(np.percentile(err, 95)),
            "gross_share": float((rel > 0.1).mean())}


assert len(JOINT_SCALE) == skeleton.NUM_JOINTS
