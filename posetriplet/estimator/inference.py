"""Whole-sequence inference with the full-sequence (dilated) form of the estimator.

Every sequence is padded at both ends by ``receptive_field // 2`` copies of its first and
last frame (edge replication, as VideoPose3D does at test time), so the output has one
estimate per input frame. The same rule covers sequences shorter than the receptive
field — even a single frame — which then see mostly replicated frames; training windows
are clamped the same way (:func:`.data.window_indices`), so the model has seen such ends.

With ``test_flip`` the estimate is averaged with the mirrored estimate of the mirrored
input (VideoPose3D's test-time augmentation). Long sequences run in chunks of
``chunk_frames`` outputs with ``receptive_field - 1`` frames of overlap, so memory stays
bounded and the result equals the unchunked one.
"""

from __future__ import annotations

import numpy as np
import torch

from .. import skeleton
from ..errors import InputError
from .data import flip_keypoints, flip_points, flip_root
from .model import TemporalModel
from .threads import torch_threads


def pad_edges(slopes: np.ndarray, pad: int) -> np.ndarray:
    """Edge-replicate ``pad`` frames at both ends of ``(T, ...)``."""
    return np.concatenate([np.repeat(slopes[:1], pad, 0), slopes, np.repeat(slopes[-1:], pad, 0)])


#: Largest ray slope (``|x / z|`` or ``|y / z|``: the tangent of the angle off the optical
#: axis) the estimator takes: 5 is 79 degrees off axis, far outside any training view. Only
#: keypoints of joints behind or beside the camera go beyond it, and they overflow the model.
MAX_RAY_SLOPE = 5.0


def check_keypoints(slopes: np.ndarray, source=None, name: str | None = None) -> np.ndarray:
    """Validate one sequence of ray slopes ``(T, 17, 2)``: shape, finite values, and every
    slope within :data:`MAX_RAY_SLOPE`; raises :class:`InputError` naming the frames."""
    where = f"sequence {name!r}: " if name else ""
    slopes = np.asarray(slopes)
    if slopes.ndim != 3 or slopes.shape[1:] != (skeleton.NUM_JOINTS, 2):
        raise InputError(source, f"{where}expected keypoints of shape (T, {skeleton.NUM_JOINTS}, 2), "
                                 f"got {slopes.shape}")
    if len(slopes) == 0:
        raise InputError(source, f"{where}zero-length sequence")
    if not np.isfinite(slopes).all():
        raise InputError(source, f"{where}keypoints hold NaN or inf values (fill missing joints on import)")
    far = (np.abs(slopes) > MAX_RAY_SLOPE).any(axis=-1)
    if far.any():
        frames = np.flatnonzero(far.any(axis=1))
        t = int(frames[0])
        j = int(np.flatnonzero(far[t])[0])
        off = float(np.abs(slopes[t, j]).max())
        raise InputError(source, f"{where}keypoints far outside the image or behind the camera in {len(frames)} "
                                 f"frame(s) from frame {t} to {int(frames[-1])} (first: {skeleton.JOINT_NAMES[j]}, "
                                 f"{off:.3g} focal lengths off the optical axis; at most {MAX_RAY_SLOPE:g}); "
                                 "import the keypoints with posetriplet import, which treats such points as "
                                 "missing (docs/formats.md)")
    return slopes.astype(np.float32)


def predict(model: TemporalModel, slopes: np.ndarray, test_flip: bool | None = None,
            chunk_frames: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Camera-frame pose ``(T, 17, 3)`` (root-relative) and root ``(T, 3)`` of one sequence
    of ray slopes ``(T, 17, 2)``, with ``model.config.num_threads`` CPU threads."""
    with torch_threads(model.config.num_threads), torch.no_grad():
        return _predict(model, slopes, test_flip, chunk_frames)


def _predict(model, slopes, test_flip, chunk_frames):
    model.eval()
    device = next(model.parameters()).device
    test_flip = model.config.test_flip if test_flip is None else test_flip
    chunk = int(chunk_frames or model.config.chunk_frames)
    rf = model.receptive_field
    t = len(slopes)
    padded = pad_edges(slopes, rf // 2)
    inputs = [padded, flip_keypoints(padded)] if test_flip else [padded]
    batch = torch.from_numpy(np.stack(inputs)).to(device)
    poses, roots = [], []
    for start in range(0, t, chunk):
        stop = min(t, start + chunk)
        pose, root = model(batch[:, start:stop + rf - 1])
        poses.append(pose)
        roots.append(root)
    pose, root = torch.cat(poses, 1), torch.cat(roots, 1)
    if test_flip:
        pose = 0.5 * (pose[0] + flip_points(pose[1]))
        root = 0.5 * (root[0] + flip_root(root[1]))
    else:
        pose, root = pose[0], root[0]
    return pose.cpu().numpy(), root.cpu().numpy()


def estimate(model: TemporalModel, slopes: np.ndarray, **kwargs) -> np.ndarray:
    """Absolute camera-frame joints ``(T, 17, 3)`` of one sequence: pose plus root, smoothed in
    time by a Gaussian of ``model.config.smoothing`` frames (0: as predicted)."""
    pose, root = predict(model, slopes, **kwargs)
    joints = pose + root[:, None, :]
    sigma = float(getattr(model.config, "smoothing", 0.0))
    if sigma > 0 and len(joints) > 1:
        from scipy.ndimage import gaussian_filter1d

        joints = gaussian_filter1d(joints, sigma, axis=0, mode="nearest")
    return joints


def estimate_sequences(model: TemporalModel, sequences: list[np.ndarray], source=None,
                       names: list[str] | None = None, progress: bool = False, **kwargs) -> list[np.ndarray]:
    """:func:`estimate` for a list of ray-slope sequences, each validated first."""
    from tqdm import tqdm

    names = names or [None] * len(sequences)
    checked = [check_keypoints(s, source, n) for s, n in zip(sequences, names)]
    return [estimate(model, s, **kwargs) for s in tqdm(checked, desc="estimate", disable=not progress)]


def evaluate_motion(model: TemporalModel, motion, source=None, **kwargs) -> dict:
    """Accuracy of ``model`` on a motion set with 2D input and camera-frame 3D ground truth.

    The numbers of :func:`posetriplet.evaluation.accuracy` (millimetres, over every frame of
    every sequence: ``mpjpe`` P1 root-relative, ``pa_mpjpe`` P2, ``n_mpjpe``, ``pck150``,
    ``auc``) plus ``root_error`` (absolute root position, camera frame, mm) and
    ``per_sequence`` P1/P2.
    """
    from ..evaluation import accuracy
    from .data import ray_slopes

    if "joints_3d_camera" not in motion.frames:
        raise InputError(source, "no joints_3d_camera ground truth to evaluate against")
    slopes = np.split(ray_slopes(motion, source), motion.offsets[1:-1])
    truth = [t.astype(np.float64) for t in motion.split("joints_3d_camera")]
    preds = [p.astype(np.float64) for p in estimate_sequences(model, slopes, source, motion.names, **kwargs)]
    pred_all, true_all = np.concatenate(preds), np.concatenate(truth)
    per_sequence = {}
    for name, p, t in zip(motion.names, preds, truth):
        acc = accuracy(p, t)
        per_sequence[name] = {"mpjpe": acc["mpjpe"], "pa_mpjpe": acc["pa_mpjpe"]}
    out = {k: v for k, v in accuracy(pred_all, true_all).items() if k != "frames"}
    out["root_error"] = 1000 * float(np.linalg.norm(pred_all[:, 0] - true_all[:, 0], axis=-1).mean())
    out["per_sequence"] = per_sequence
    return out
