"""Accuracy of 3D predictions against ground truth, per sequence and overall.

Sequences are matched by name. The compared field is ``joints_3d_camera`` when both sides
have it, else ``joints_3d``. P1, N-MPJPE, PCK@150 mm and AUC are computed on root-relative
joints (Human3.6M practice); P2 aligns each frame by similarity Procrustes. Results are in
millimetres (PCK and AUC in percent); "overall" weighs every frame equally.
"""

from __future__ import annotations

import numpy as np

from . import metrics
from .errors import InputError
from .store import MotionSet


def evaluate_motion(pred: MotionSet, gt: MotionSet, pred_source=None, gt_source=None) -> dict:
    """Per-sequence and overall accuracy of ``pred`` against ``gt`` (see the module docstring)."""
    if "joints_3d_camera" in pred.frames and "joints_3d_camera" in gt.frames:
        field = "joints_3d_camera"
    elif "joints_3d" in pred.frames and "joints_3d" in gt.frames:
        field = "joints_3d"
    else:
        three_d = ("joints_3d", "joints_3d_camera")
        raise InputError(pred_source, "no 3D field in common: predictions have "
                         f"{[k for k in pred.frames if k in three_d] or 'none'}, ground truth "
                         f"{[k for k in gt.frames if k in three_d] or 'none'}")
    matched = [n for n in pred.names if n in set(gt.names)]
    if not matched:
        raise InputError(pred_source, f"no sequence name in common with {gt_source} "
                                      f"(predictions: {', '.join(pred.names[:3])}; ground truth: "
                                      f"{', '.join(gt.names[:3])})")
    per_sequence, all_pred, all_gt = {}, [], []
    for name in matched:
        p = np.asarray(pred.sequence(name)[field], dtype=np.float64)
        g = np.asarray(gt.sequence(name)[field], dtype=np.float64)
        if p.shape != g.shape:
            raise InputError(pred_source, f"sequence {name!r} has {len(p)} frames, ground truth has {len(g)}")
        per_sequence[name] = accuracy(p, g)
        all_pred.append(p)
        all_gt.append(g)
    return {
        "field": field,
        "units": "mm (pck and auc: percent)",
        "root_relative": "mpjpe, n_mpjpe, pck150, auc",
        "overall": accuracy(np.concatenate(all_pred), np.concatenate(all_gt)) | {"sequences": len(matched)},
        "sequences": per_sequence,
        "unmatched_pred": [n for n in pred.names if n not in set(matched)],
        "unmatched_gt": [n for n in gt.names if n not in set(matched)],
    }


def accuracy(pred: np.ndarray, gt: np.ndarray) -> dict:
    """P1, P2, N-MPJPE (mm), PCK@150 mm and AUC (percent) of ``(T, 17, 3)`` metre arrays."""
    p, g = metrics.root_relative(pred), metrics.root_relative(gt)
    return {
        "mpjpe": 1000.0 * float(metrics.mpjpe(p, g)),
        "pa_mpjpe": 1000.0 * float(metrics.pa_mpjpe(pred, gt)),
        "n_mpjpe": 1000.0 * float(metrics.n_mpjpe(p, g)),
        "pck150": 100.0 * float(metrics.pck(p, g)),
        "auc": 100.0 * float(metrics.auc(p, g)),
        "frames": int(len(pred)),
    }


# --- generated data against the hidden 3D (the `diagnose` stage; evaluation only) -----------

def camera_frame_joints(motion: MotionSet) -> np.ndarray:
    """``joints_3d`` (world) of every frame through its sequence's extrinsics ``(F, 17, 3)``."""
    from .camera import world_to_camera

    rotation = np.repeat(motion.sequences["camera_rotation"], motion.lengths, axis=0)
    translation = np.repeat(motion.sequences["camera_translation"], motion.lengths, axis=0)
    return world_to_camera(motion.frames["joints_3d"].astype(np.float64), rotation[:, None], translation[:, None])


def against_hidden(joints_camera: np.ndarray, motion: MotionSet, hidden: MotionSet, source=None) -> dict:
    """Accuracy of camera-frame joints ``(F, 17, 3)`` of ``motion``'s sequences against the
    hidden ground truth of the same names (``joints_3d_camera``): root-relative P1 / P2 and
    the absolute root error (mm). Sequences are matched by name, frame for frame; a sequence
    whose length differs is skipped and counted."""
    pred, truth, skipped = [], [], []
    parts = np.split(joints_camera, motion.offsets[1:-1])
    names = set(hidden.names)
    for name, p in zip(motion.names, parts):
        if name not in names:
            skipped.append(name)
            continue
        g = hidden.sequence(name)["joints_3d_camera"]
        if len(g) != len(p):
            skipped.append(name)
            continue
        pred.append(p)
        truth.append(np.asarray(g, dtype=np.float64))
    if not pred:
        raise InputError(source, "no sequence matches the hidden 3D by name and length")
    p, g = np.concatenate(pred), np.concatenate(truth)
    out = {k: v for k, v in accuracy(p, g).items() if k in ("mpjpe", "pa_mpjpe", "pck150", "frames")}
    out["root_error"] = 1000.0 * float(np.linalg.norm(p[:, 0] - g[:, 0], axis=-1).mean())
    out["sequences"], out["skipped"] = len(pred), skipped
    return out


def up_error_degrees(motion: MotionSet, hidden: MotionSet) -> float:
    """Mean angle (degrees) between the recovered world up and the true one, both seen from
    the camera (``R @ (0, 0, 1)``), over sequences matched by name."""
    angles = []
    for i, name in enumerate(motion.names):
        if name in set(hidden.names):
            recovered = motion.sequences["camera_rotation"][i][:, 2]
            true = hidden.sequence(name)["camera_rotation"][:, 2]
            angles.append(np.degrees(np.arccos(np.clip(recovered @ true, -1.0, 1.0))))
    return float(np.mean(angles)) if angles else float("nan")
