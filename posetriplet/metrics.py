"""Pose-accuracy and physical-plausibility metrics: small pure functions.

Every function takes numpy arrays or torch tensors (and returns the same kind), with
joints on axis ``-2`` and coordinates on axis ``-1``; leading axes are frames (and
batches). Units are whatever the inputs use (metres in the project); ``posetriplet
evaluate`` reports millimetres.

Accuracy protocols (Human3.6M practice, as VideoPose3D names them):

- :func:`mpjpe` — **Protocol 1 (P1)**: mean per-joint position error.
- :func:`pa_mpjpe` — **Protocol 2 (P2)**: MPJPE after a similarity Procrustes alignment
  (rotation, translation, scale) per frame.
- :func:`n_mpjpe` — **N-MPJPE**: MPJPE after the least-squares scale per frame
  (Rhodin et al. 2018), for methods without metric scale.
- :func:`pck`, :func:`auc` — MPI-INF-3DHP practice: share of joints within 150 mm, and the
  area under the PCK curve over thresholds 0..150 mm in 5 mm steps.
- :func:`velocity_error`, :func:`acceleration_error` — MPJVE and its second-order twin.

Physical plausibility of world-frame motion (Z up, ground at ``z = 0``):
:func:`foot_skating`, :func:`ground_penetration`, :func:`floating`, :func:`jitter`.
"""

from __future__ import annotations

import sys

import numpy as np

from . import skeleton


def _is_torch(x) -> bool:
    # Torch is only looked up, never imported: if it is not loaded, x is no tensor, and
    # numpy-only callers (the CLI) skip its seconds-long import.
    torch = sys.modules.get("torch")
    return torch is not None and isinstance(x, torch.Tensor)


def _norm(x):
    return sys.modules["torch"].linalg.norm(x, dim=-1) if _is_torch(x) else np.linalg.norm(x, axis=-1)


def _mean(x, axis=None, keepdims=False):
    if _is_torch(x):
        return x.mean() if axis is None else x.mean(dim=axis, keepdim=keepdims)
    return x.mean(axis=axis, keepdims=keepdims)


def _sum(x, axis, keepdims=False):
    return x.sum(dim=axis, keepdim=keepdims) if _is_torch(x) else x.sum(axis=axis, keepdims=keepdims)


def root_relative(joints, root: int = skeleton.ROOT):
    """Joints minus the root joint, per frame."""
    return joints - joints[..., root:root + 1, :]


def per_joint_error(predicted, target):
    """Euclidean error of every joint, ``(..., J)``."""
    _check_shapes(predicted, target)
    return _norm(predicted - target)


def mpjpe(predicted, target):
    """Protocol 1 (P1): mean per-joint position error, over all frames and joints.

    Apply to root-relative joints (:func:`root_relative`) for the usual Human3.6M P1.
    """
    return _mean(per_joint_error(predicted, target))


def n_mpjpe(predicted, target):
    """N-MPJPE: MPJPE after scaling ``predicted`` by the per-frame least-squares factor
    ``s = <p, t> / <p, p>`` (summed over joints and coordinates)."""
    _check_shapes(predicted, target)
    scale = _sum(_sum(predicted * target, -1, True), -2, True) / _sum(_sum(predicted ** 2, -1, True), -2, True)
    return mpjpe(scale * predicted, target)


def procrustes_align(predicted, target):
    """Similarity-align ``predicted`` onto ``target`` per frame (rotation, translation, scale).

    Umeyama's closed form with the reflection fix: the rotation is a proper rotation.
    """
    _check_shapes(predicted, target)
    lin = sys.modules["torch"].linalg if _is_torch(predicted) else np.linalg
    mu_p = _mean(predicted, -2, True)
    mu_t = _mean(target, -2, True)
    p, t = predicted - mu_p, target - mu_t
    norm_p = _sum(_sum(p ** 2, -1, True), -2, True) ** 0.5
    norm_t = _sum(_sum(t ** 2, -1, True), -2, True) ** 0.5
    p, t = p / norm_p, t / norm_t
    h = p.swapaxes(-1, -2) @ t
    u, s, vh = lin.svd(h)
    v = vh.swapaxes(-1, -2)
    rot = v @ u.swapaxes(-1, -2)
    # A reflection (det < 0) is replaced by the closest proper rotation.
    sign = lin.det(rot)
    sign = sign / abs(sign)
    d = sys.modules["torch"].ones_like(s) if _is_torch(s) else np.ones_like(s)
    d[..., -1] = sign
    v_fixed = v * d[..., None, :]
    rot = v_fixed @ u.swapaxes(-1, -2)
    trace = _sum(s * d, -1, True)[..., None]
    scale = trace * norm_t / norm_p
    return scale * (predicted - mu_p) @ rot.swapaxes(-1, -2) + mu_t


def pa_mpjpe(predicted, target):
    """Protocol 2 (P2): MPJPE after a per-frame similarity Procrustes alignment."""
    return mpjpe(procrustes_align(predicted, target), target)


PCK_THRESHOLD = 0.150
AUC_THRESHOLDS = np.linspace(0.0, 0.150, 31)


def pck(predicted, target, threshold: float = PCK_THRESHOLD):
    """Percentage of correct keypoints: share (0..1) of joints with error <= ``threshold``
    (150 mm in MPI-INF-3DHP practice; inputs in metres)."""
    err = per_joint_error(predicted, target)
    return _mean((err <= threshold) * 1.0)


def auc(predicted, target, thresholds=AUC_THRESHOLDS):
    """Area under the PCK curve (0..1), the mean PCK over ``thresholds`` (0..150 mm, 31 steps)."""
    err = per_joint_error(predicted, target)
    values = [_mean((err <= float(th)) * 1.0) for th in thresholds]
    return sys.modules["torch"].stack(values).mean() if _is_torch(err) else float(np.mean(values))


def velocity_error(predicted, target, fps: float = 1.0):
    """MPJVE: mean error of the joints' first time-derivative (frames on axis 0), per second
    when ``fps`` is given."""
    _check_shapes(predicted, target)
    return _mean(_norm((predicted[1:] - predicted[:-1]) - (target[1:] - target[:-1]))) * fps


def acceleration_error(predicted, target, fps: float = 1.0):
    """Mean error of the joints' second time-derivative (frames on axis 0)."""
    _check_shapes(predicted, target)

    def acc(x):
        return x[2:] - 2 * x[1:-1] + x[:-2]

    return _mean(_norm(acc(predicted) - acc(target))) * fps ** 2


# --- physical plausibility of world-frame motion ---------------------------------------

#: Height (metres) of the ankle joint above the floor while the foot is planted; H36M
#: ankles sit 4-8 cm above the sole.
FOOT_CONTACT_HEIGHT = 0.10


def foot_skating(joints, fps: float, contact_height: float = FOOT_CONTACT_HEIGHT,
                 feet=skeleton.FEET):
    """Mean horizontal speed (m/s) of the feet while in ground contact.

    A foot is in contact between frames ``t`` and ``t+1`` when its height is below
    ``contact_height`` at both. Returns 0 when no foot ever touches the ground.
    """
    f = joints[..., list(feet), :]
    z = f[..., 2]
    contact = (z[1:] < contact_height) & (z[:-1] < contact_height)
    speed = _norm(f[1:, ..., :2] - f[:-1, ..., :2]) * fps
    n = contact.sum()
    return _sum((speed * contact).reshape(-1), 0) / n if n else speed.sum() * 0.0


def ground_penetration(joints, ground: float = 0.0):
    """Mean depth (m) below the ground of the lowest joint, over frames (0 = never below)."""
    lowest = joints[..., 2].min(-1).values if _is_torch(joints) else joints[..., 2].min(-1)
    depth = ground - lowest
    return _mean(depth * (depth > 0))


def floating(joints, ground: float = 0.0, threshold: float = 0.25, feet=skeleton.FEET):
    """Share (0..1) of frames in which the lower foot is more than ``threshold`` m above the
    ground. Jumps count as floating too: compare before/after, not to zero."""
    z = joints[..., list(feet), 2]
    lowest = z.min(-1).values if _is_torch(z) else z.min(-1)
    return _mean((lowest - ground > threshold) * 1.0)


def bone_length_drift(joints) -> float:
    """Mean absolute deviation (m) of each bone's length from its median over the frames of
    one sequence ``(T, 17, 3)``: 0 for a rigid body (numpy)."""
    lengths = skeleton.bone_lengths(np.asarray(joints, dtype=np.float64))
    return float(np.abs(lengths - np.median(lengths, axis=0)).mean())


def jitter(joints, fps: float):
    """Mean jerk magnitude (m/s^3): the third time-derivative of every joint, frames on axis 0.

    Clean mocap has tens of m/s^3; 20 mm per-frame noise at 30 fps gives thousands.
    """
    if len(joints) < 4:
        raise ValueError(f"jitter needs at least 4 frames, got {len(joints)}")
    d3 = joints[3:] - 3 * joints[2:-1] + 3 * joints[1:-2] - joints[:-3]
    return _mean(_norm(d3)) * fps ** 3


def _check_shapes(predicted, target):
    if tuple(predicted.shape) != tuple(target.shape):
        raise ValueError(f"prediction shape {tuple(predicted.shape)} != target shape {tuple(target.shape)}")
