"""Operations on joint sequences ``(T, J, D)``: resampling and filling missing joints."""

from __future__ import annotations

import numpy as np

from . import skeleton


def resample(x: np.ndarray, fps_in: float, fps_out: float) -> np.ndarray:
    """Linearly resample frames (axis 0) from ``fps_in`` to ``fps_out``.

    The output covers the same time span ``[0, (T-1)/fps_in]`` with frames at
    ``k / fps_out``; a sequence at the target rate is returned unchanged.
    """
    x = np.asarray(x)
    if fps_in <= 0 or fps_out <= 0:
        raise ValueError(f"frame rates must be positive (got {fps_in} -> {fps_out})")
    if abs(fps_in - fps_out) < 1e-9 or len(x) < 2:
        return x.copy()
    duration = (len(x) - 1) / fps_in
    count = int(np.floor(duration * fps_out + 1e-9)) + 1
    t = np.arange(count) * (fps_in / fps_out)
    lo = np.minimum(np.floor(t).astype(int), len(x) - 2)
    w = (t - lo).reshape((-1,) + (1,) * (x.ndim - 1))
    return ((1.0 - w) * x[lo] + w * x[lo + 1]).astype(x.dtype)


def fill_gaps(x: np.ndarray, valid: np.ndarray, max_gap: int) -> tuple[np.ndarray, np.ndarray]:
    """Fill missing joints by linear interpolation over time (the documented repair).

    Args:
        x: ``(T, J, D)`` values; entries where ``valid`` is False are ignored (may be NaN).
        valid: ``(T, J)`` booleans.
        max_gap: longest run of missing frames (per joint) that is filled; gaps at the
            start or end are filled with the nearest valid frame.

    Returns:
        ``(filled, valid)``: the filled values and the unchanged validity mask (callers
        keep confidence 0 for filled joints).

    Raises:
        ValueError: a joint is missing in every frame, or has a gap longer than
            ``max_gap``; the message names the joint and the frames.
    """
    x = np.array(x, dtype=np.float64, copy=True)
    valid = np.asarray(valid, dtype=bool) & np.isfinite(x).all(axis=-1)
    names = skeleton.JOINT_NAMES if x.shape[1] == skeleton.NUM_JOINTS else None
    for j in range(x.shape[1]):
        ok = valid[:, j]
        if ok.all():
            continue
        label = names[j] if names else f"joint {j}"
        if not ok.any():
            raise ValueError(f"{label} is missing in every frame")
        longest, start = _longest_gap(~ok)
        if longest > max_gap:
            raise ValueError(f"{label} is missing for {longest} frames from frame {start} "
                             f"(at most {max_gap} are interpolated)")
        _interpolate_joint(x, j, ~ok, ok)
    return x, valid


def _interpolate_joint(x: np.ndarray, j: int, fill: np.ndarray, known: np.ndarray) -> None:
    """In place: joint ``j`` of ``x`` ``(T, J, D)`` at the frames ``fill``, linearly interpolated
    over time from the frames ``known`` (nearest known frame before the first / after the last)."""
    t = np.arange(len(x))
    for d in range(x.shape[2]):
        x[fill, j, d] = np.interp(t[fill], t[known], x[known, j, d])


def repair_low_confidence(joints_2d: np.ndarray, confidence: np.ndarray, lengths, threshold: float
                          ) -> tuple[np.ndarray, int]:
    """Treat 2D joints with ``confidence < threshold`` as missing and interpolate them linearly
    over time from the same joint's frames at or above it (nearest such frame at the ends, as
    :func:`fill_gaps` does; any gap length), sequence by sequence.

    Args:
        joints_2d: ``(F, J, 2)`` keypoints of concatenated sequences.
        confidence: ``(F, J)`` detector confidences.
        lengths: frames per sequence (summing to ``F``).
        threshold: confidences below it are repaired; 0 repairs nothing.

    Returns:
        ``(repaired, count)``: the keypoints (a copy, same dtype) and how many joints were
        replaced. A joint with no finite frame at or above the threshold in a sequence is left
        as it is (nothing to interpolate from), and so are non-finite values of sure joints:
        the estimator's input check reports those.
    """
    dtype = np.asarray(joints_2d).dtype
    out = np.array(joints_2d, dtype=np.float64, copy=True)
    if threshold <= 0:
        return out.astype(dtype), 0
    confidence = np.asarray(confidence)
    finite = np.isfinite(out).all(axis=-1)
    offsets = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
    count = 0
    for a, b in zip(offsets[:-1], offsets[1:]):
        low = confidence[a:b] < threshold
        sure = ~low & finite[a:b]
        for j in np.flatnonzero(low.any(axis=0) & sure.any(axis=0)):
            _interpolate_joint(out[a:b], j, low[:, j], sure[:, j])
            count += int(low[:, j].sum())
    return out.astype(dtype), count


def _longest_gap(missing: np.ndarray) -> tuple[int, int]:
    longest, start, run, run_start = 0, 0, 0, 0
    for i, m in enumerate(missing):
        if m:
            if run == 0:
                run_start = i
            run += 1
            if run > longest:
                longest, start = run, run_start
        else:
            run = 0
    return longest, start
