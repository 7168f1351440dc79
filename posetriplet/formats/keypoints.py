"""The project's plain keypoint npz: 2D detections in, 3D poses in and out.

One ``.npz`` file (``numpy.savez``) holds any number of named sequences. Keys (the full
description is in ``docs/formats.md``):

- ``keypoints/<name>``: float ``(T, 17, 2)`` pixels, joints in ``layout`` order;
- ``confidence/<name>``: optional ``(T, 17)``, 0 = missing;
- ``poses_3d/<name>``: float ``(T, 17, 3)`` metres, in the frame ``poses_3d_frame`` names:
  ``world`` (the default; Z up) or ``camera`` (x right, y down, z forward; absolute,
  root trajectory included) — ``posetriplet estimate`` writes camera frame;
- ``poses_3d_world/<name>``, ``poses_3d_camera/<name>``: the same, frame fixed by the name,
  for files that hold both frames;
- ``image_size`` ``(2,)`` width, height (required with 2D keypoints), ``focal_length``
  ``(2,)`` and ``principal_point`` ``(2,)`` pixels (default:
  :func:`posetriplet.camera.default_intrinsics`), ``camera_rotation`` ``(3, 3)`` and
  ``camera_translation`` ``(3,)`` world-to-camera (default: identity, zero), ``fps``
  (default :data:`DEFAULT_FPS`): file-wide values; the same keys with ``/<name>``
  override them for one sequence;
- ``layout``: ``h36m17`` (default), ``coco17`` or ``h36m32``; converted to H36M-17 on
  import (see :mod:`posetriplet.skeleton`).

Missing keypoints (NaN coordinates, confidence 0, or more than :data:`OUTSIDE_IMAGE_LIMIT`
image sizes outside the image, as projections of joints behind the camera are) are
repaired, not rejected, when the gap is short: :func:`posetriplet.motion.fill_gaps`
interpolates gaps of up to ``max_gap`` frames per joint and the repaired joints keep
confidence 0. Longer gaps, a joint that is missing throughout, all-missing sequences, inf
values, camera-frame 3D behind the camera, wrong shapes and unknown keys are one-line
:class:`InputError`\\ s naming the file.
"""

from __future__ import annotations

import pickle
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from .. import skeleton
from ..camera import default_intrinsics
from ..errors import InputError
from ..motion import fill_gaps
from ..store import CAMERA_FIELDS, MotionSet, atomic_path

#: Frame rate assumed when a file records none.
DEFAULT_FPS = 30.0
#: Longest run of missing frames (per joint) that is interpolated on import.
DEFAULT_MAX_GAP = 10
#: A 2D keypoint more than this many image widths left or right of the image (heights above
#: or below it) counts as missing. Detectors report points inside the image and a joint
#: just out of frame stays within a fraction of an image size; the projection of a joint
#: behind or beside the camera lands anywhere (10^7 px made the estimator overflow).
OUTSIDE_IMAGE_LIMIT = 1.0
#: Joint count of each layout a keypoint file may use.
LAYOUT_JOINTS: dict[str, int] = {"h36m17": 17, "coco17": 17, "h36m32": 32}

#: Per-sequence key prefixes (``<prefix>/<name>``) -> what they hold.
SEQUENCE_KEYS = ("keypoints", "confidence", "poses_3d", "poses_3d_world", "poses_3d_camera", "fps", "image_size",
                 "focal_length", "principal_point", "camera_rotation", "camera_translation")
#: File-wide keys (also usable per sequence, except ``layout``).
FILE_KEYS = ("image_size", "focal_length", "principal_point", "camera_rotation",
             "camera_translation", "fps", "layout", "poses_3d_frame")
_MOTION_PREFIXES = ("keypoints", "poses_3d", "poses_3d_world", "poses_3d_camera")
#: Frames ``poses_3d/<name>`` may be in (``poses_3d_frame``) -> the store field they fill.
POSES_3D_FRAMES = {"world": "joints_3d", "camera": "joints_3d_camera"}
_SHAPES = {"image_size": (2,), "focal_length": (2,), "principal_point": (2,),
           "camera_rotation": (3, 3), "camera_translation": (3,), "fps": ()}


# --- reading npz files -----------------------------------------------------------------

def open_npz(path: str | Path, allow_pickle: bool = False):
    """``np.load`` of an ``.npz`` with every failure turned into a one-line :class:`InputError`.

    ``allow_pickle`` is needed for VideoPose3D's nested-dict files; it runs code stored
    in the file, so only open files you trust with it.
    """
    path = Path(path)
    if not path.exists():
        raise InputError(path, "no such file")
    if path.is_dir():
        raise InputError(path, "is a directory, expected an .npz file")
    try:
        data = np.load(path, allow_pickle=allow_pickle)
    except (zipfile.BadZipFile, ValueError, OSError, EOFError, pickle.UnpicklingError) as e:
        raise InputError(path, f"not an npz file ({type(e).__name__})")
    if not isinstance(data, np.lib.npyio.NpzFile):
        raise InputError(path, "not an npz file (it holds a single .npy array)")
    return data


def read_array(data, key: str, path: str | Path) -> np.ndarray:
    """One array of an opened npz; corrupt members and pickled objects are InputErrors."""
    try:
        return data[key]
    except ValueError as e:
        if "allow_pickle" in str(e):
            raise InputError(path, f"key {key!r} holds Python objects, not numbers (a VideoPose3D "
                                   "file? use --format vp3d-h36m-2d, vp3d-h36m-3d or vp3d-custom)")
        raise InputError(path, f"key {key!r} is unreadable ({e})")
    except (zipfile.BadZipFile, OSError, EOFError, KeyError) as e:
        raise InputError(path, f"key {key!r} is corrupt or truncated ({type(e).__name__})")


def check_layout(layout: Any, source) -> str:
    """The layout name, or an InputError listing the known ones."""
    name = str(np.asarray(layout)) if layout is not None else "h36m17"
    if name not in LAYOUT_JOINTS:
        raise InputError(source, f"unknown layout {name!r}; known layouts: {', '.join(LAYOUT_JOINTS)}")
    return name


# --- cleaning one sequence -------------------------------------------------------------

def clean_keypoints(source, label: str, keypoints, confidence=None, layout: str = "h36m17",
                    max_gap: int = DEFAULT_MAX_GAP, image_size=None) -> tuple[np.ndarray, np.ndarray, int]:
    """Validate, convert to H36M-17 and repair one sequence of 2D keypoints.

    Args:
        source: the file, for error messages.
        label: what the sequence is called in messages (e.g. ``keypoints/walk``).
        keypoints: ``(T, J, 2)`` pixels in ``layout`` order; NaN = missing.
        confidence: optional ``(T, J)``; 0 (or NaN) = missing.
        layout: a :data:`LAYOUT_JOINTS` name.
        max_gap: longest gap (frames, per joint) that is interpolated.
        image_size: ``(width, height)``; keypoints more than :data:`OUTSIDE_IMAGE_LIMIT`
            image sizes outside it count as missing.

    Returns:
        ``(joints_2d (T, 17, 2) float32, confidence (T, 17) float32, repaired)``:
        repaired joints have confidence 0; ``repaired`` counts them.
    """
    kp = check_joint_array(source, label, keypoints, layout, 2).astype(np.float64)
    if np.isinf(kp).any():
        raise InputError(source, f"{label} holds inf values (use NaN or confidence 0 for missing joints)")
    if confidence is None:
        conf = np.ones(kp.shape[:2])
    else:
        conf = np.asarray(confidence)
        if conf.shape != kp.shape[:2] or conf.dtype.kind not in "fiu":
            raise InputError(source, f"confidence of {label} has shape {conf.shape}, expected {kp.shape[:2]}")
        conf = np.nan_to_num(conf.astype(np.float64), nan=0.0, posinf=np.inf)
        if np.isinf(conf).any() or (conf < 0).any():
            raise InputError(source, f"confidence of {label} holds negative or inf values")
    far = outside_image(kp, image_size) if image_size is not None else np.zeros(kp.shape[:2], dtype=bool)
    note = _outside_note(kp, far, image_size, layout)
    missing = ~np.isfinite(kp).all(axis=-1) | (conf <= 0) | far
    if missing.all():
        raise InputError(source, f"{label}: every keypoint is missing (NaN or confidence 0){note}")
    kp[missing] = np.nan  # so joints derived from a missing one are missing too
    conf[missing] = 0.0
    kp, conf = skeleton.to_h36m17(kp, layout, conf)
    valid = np.isfinite(kp).all(axis=-1) & (conf > 0)
    try:
        filled, _ = fill_gaps(kp, valid, max_gap)
    except ValueError as e:
        raise InputError(source, f"{label}: {e}{note}")
    conf = np.where(valid, conf, 0.0)
    return filled.astype(np.float32), conf.astype(np.float32), int((~valid).sum())


def outside_image(keypoints: np.ndarray, image_size, limit: float = OUTSIDE_IMAGE_LIMIT) -> np.ndarray:
    """``(T, J)`` True where a keypoint ``(T, J, 2)`` lies more than ``limit`` image sizes
    outside the image ``(width, height)``."""
    width, height = (float(v) for v in np.asarray(image_size).reshape(2))
    x, y = keypoints[..., 0], keypoints[..., 1]
    with np.errstate(invalid="ignore"):
        return (x < -limit * width) | (x > (1 + limit) * width) | (y < -limit * height) | (y > (1 + limit) * height)


def _outside_note(kp, far, image_size, layout) -> str:
    if not far.any():
        return ""
    t, j = (int(v) for v in np.argwhere(far)[0])
    names = {"h36m17": skeleton.JOINT_NAMES, "coco17": skeleton.COCO17_NAMES}.get(layout)
    joint = names[j] if names else f"joint {j}"
    width, height = np.asarray(image_size, dtype=float).reshape(2)
    return (f"; {int(far.sum())} keypoint(s) lie more than {OUTSIDE_IMAGE_LIMIT:g} image size outside the "
            f"{width:g}x{height:g} image and count as missing (first: frame {t}, {joint} at "
            f"({kp[t, j, 0]:.4g}, {kp[t, j, 1]:.4g}); a joint behind the camera?)")


def check_in_front_of_camera(source, label: str, joints_camera: np.ndarray) -> None:
    """Refuse camera-frame joints at or behind the camera (``z <= 0``): their 2D projections
    are meaningless, so a sequence pairing them with keypoints cannot be right."""
    behind = joints_camera[..., 2] <= 0
    if not behind.any():
        return
    frames = np.flatnonzero(behind.any(axis=1))
    t = int(frames[0])
    j = int(np.flatnonzero(behind[t])[0])
    raise InputError(source, f"{label}: joints at or behind the camera (z <= 0) in {len(frames)} frame(s) from "
                             f"frame {t} (first: {skeleton.JOINT_NAMES[j]} at z = {joints_camera[t, j, 2]:.3g} m); "
                             "camera-frame poses paired with 2D keypoints must be in front of the camera")


def check_joint_array(source, label: str, values, layout: str, dims: int) -> np.ndarray:
    """Check that ``values`` is a non-empty numeric ``(T, J, dims)`` array of ``layout``'s
    joint count; returns it as an array."""
    arr = np.asarray(values)
    joints = LAYOUT_JOINTS[layout]
    if arr.dtype.kind not in "fiu":
        raise InputError(source, f"{label} has dtype {arr.dtype}, expected numbers")
    if arr.ndim != 3 or arr.shape[-1] != dims:
        raise InputError(source, f"{label} has shape {arr.shape}, expected (T, {joints}, {dims})")
    if arr.shape[1] != joints:
        raise InputError(source, f"{label} has {arr.shape[1]} joints, expected {joints} (layout {layout})")
    if arr.shape[0] == 0:
        raise InputError(source, f"{label} is a zero-length sequence")
    return arr


def check_poses_3d(source, label: str, poses, layout: str = "h36m17") -> np.ndarray:
    """Validate one ``(T, J, 3)`` sequence of 3D joints in metres; returns H36M-17 float32."""
    arr = check_joint_array(source, label, poses, layout, 3)
    if not np.isfinite(arr).all():
        raise InputError(source, f"{label} holds NaN or inf values (3D poses cannot have missing joints)")
    largest = float(np.abs(arr).max())
    if largest > 100.0:
        raise InputError(source, f"{label} has coordinates up to {largest:.0f}: millimetres? "
                                 "3D poses must be in metres")
    out, _ = skeleton.to_h36m17(arr.astype(np.float64), layout)
    return out.astype(np.float32)


# --- import ----------------------------------------------------------------------------

def import_keypoints(path: str | Path, *, fps: float | None = None,
                     max_gap: int = DEFAULT_MAX_GAP) -> MotionSet:
    """Read a keypoint npz (see the module docstring and ``docs/formats.md``).

    Args:
        path: the ``.npz`` file.
        fps: frame rate of sequences the file gives none for (default :data:`DEFAULT_FPS`).
        max_gap: longest gap of missing 2D keypoints that is interpolated.
    """
    path = Path(path)
    data = open_npz(path)
    per_seq: dict[str, dict[str, str]] = {p: {} for p in SEQUENCE_KEYS}
    file_wide: dict[str, Any] = {}
    unknown = []
    for key in data.files:
        prefix, sep, name = key.partition("/")
        if sep and prefix in per_seq and name:
            per_seq[prefix][name] = key
        elif not sep and key in FILE_KEYS:
            file_wide[key] = read_array(data, key, path)
        else:
            unknown.append(key)
    if unknown:
        shown = ", ".join(repr(k) for k in unknown[:5]) + (" ..." if len(unknown) > 5 else "")
        raise InputError(path, f"unknown key(s) {shown}; a keypoint npz has keypoints/<name>, "
                               "poses_3d/<name>, poses_3d_camera/<name> (see docs/formats.md)")
    names = list(dict.fromkeys(n for p in _MOTION_PREFIXES for n in per_seq[p]))
    if not names:
        raise InputError(path, "no keypoints/<name>, poses_3d/<name> or poses_3d_camera/<name> "
                               "arrays: not a posetriplet keypoint npz (see docs/formats.md)")
    for prefix in SEQUENCE_KEYS:
        orphans = sorted(set(per_seq[prefix]) - set(names))
        if orphans:
            raise InputError(path, f"{prefix}/{orphans[0]} has no keypoints or poses of its own")
    orphan_conf = sorted(set(per_seq["confidence"]) - set(per_seq["keypoints"]))
    if orphan_conf:
        raise InputError(path, f"confidence/{orphan_conf[0]} has no keypoints/{orphan_conf[0]}")
    layout = check_layout(file_wide.pop("layout", None), path)
    frame = str(file_wide.pop("poses_3d_frame", "world"))
    if frame not in POSES_3D_FRAMES:
        raise InputError(path, f"poses_3d_frame must be 'world' or 'camera', got {frame!r}")

    def value(key, name, default=None):
        if name in per_seq[key]:
            v, label = read_array(data, per_seq[key][name], path), f"{key}/{name}"
        elif key in file_wide:
            v, label = file_wide[key], key
        else:
            return default
        v = np.asarray(v)
        if v.shape != _SHAPES[key] or v.dtype.kind not in "fiu" or not np.isfinite(v).all():
            want = "(" + ", ".join(map(str, _SHAPES[key])) + (",)" if len(_SHAPES[key]) == 1 else ")")
            raise InputError(path, f"{label} must be finite numbers of shape {want}, got {v.shape} {v.dtype}")
        return v.astype(np.float64)

    sequences, rates, cameras, repaired = [], [], [], 0
    for name in names:
        frames: dict[str, np.ndarray] = {}
        if name in per_seq["keypoints"]:
            raw = check_joint_array(path, f"keypoints/{name}", read_array(data, per_seq["keypoints"][name], path),
                                    layout, 2)
        # the image size decides which keypoints are too far outside to be real
        camera = _camera(path, name, value, needs_image=name in per_seq["keypoints"])
        if name in per_seq["keypoints"]:
            conf = read_array(data, per_seq["confidence"][name], path) if name in per_seq["confidence"] else None
            joints_2d, conf, count = clean_keypoints(path, f"keypoints/{name}", raw, conf, layout, max_gap,
                                                     image_size=camera[1])
            frames["joints_2d"], frames["confidence"] = joints_2d, conf
            repaired += count
        for prefix, field in (("poses_3d", POSES_3D_FRAMES[frame]), ("poses_3d_world", "joints_3d"),
                              ("poses_3d_camera", "joints_3d_camera")):
            if name in per_seq[prefix]:
                if field in frames:
                    raise InputError(path, f"sequence {name!r} has {field} twice (poses_3d is in the "
                                           f"{frame} frame, and {prefix}/{name} is too)")
                frames[field] = check_poses_3d(
                    path, f"{prefix}/{name}", read_array(data, per_seq[prefix][name], path), layout)
                if field == "joints_3d_camera" and "joints_2d" in frames:
                    check_in_front_of_camera(path, f"{prefix}/{name}", frames[field])
        lengths = {k: len(v) for k, v in frames.items()}
        if len(set(lengths.values())) > 1:
            raise InputError(path, f"sequence {name!r}: fields have different lengths {lengths}")
        rate = value("fps", name, np.float64(fps if fps is not None else DEFAULT_FPS))
        if rate <= 0:
            raise InputError(path, f"fps of sequence {name!r} must be positive, got {float(rate)}")
        sequences.append(frames)
        rates.append(float(rate))
        cameras.append(camera)

    with_camera = [c is not None for c in cameras]
    if any(with_camera) and not all(with_camera):
        bad = names[with_camera.index(False)]
        raise InputError(path, f"sequence {bad!r} has no image_size while others do")
    per_sequence = {"fps": np.array(rates)}
    if all(with_camera):
        for i, key in enumerate(CAMERA_FIELDS):
            per_sequence[key] = np.stack([c[i] for c in cameras])
    try:
        return MotionSet.from_sequences(
            names, sequences, per_sequence=per_sequence,
            fps=rates[0] if len(set(rates)) == 1 else None,
            attrs={"source_file": path.name, "source_format": "npz", "layout": layout,
                   "interpolated_keypoints": repaired})
    except ValueError as e:  # e.g. one sequence has 3D, another has not
        raise InputError(path, str(e).splitlines()[0])


def _camera(path, name, value, needs_image: bool):
    image_size = value("image_size", name)
    if image_size is None:
        if needs_image:
            raise InputError(path, f"keypoints/{name} needs image_size (width, height) in pixels")
        return None
    if (image_size <= 0).any():
        raise InputError(path, f"image_size of {name!r} must be positive, got {image_size.tolist()}")
    default = default_intrinsics(image_size)
    focal = value("focal_length", name, default[:2])
    principal = value("principal_point", name, default[2:])
    if (focal <= 0).any():
        raise InputError(path, f"focal_length of {name!r} must be positive, got {focal.tolist()}")
    rotation = value("camera_rotation", name, np.eye(3))
    if np.abs(rotation @ rotation.T - np.eye(3)).max() > 1e-4 or np.linalg.det(rotation) < 0:
        raise InputError(path, f"camera_rotation of {name!r} is not a rotation matrix")
    translation = value("camera_translation", name, np.zeros(3))
    return np.concatenate([focal, principal]), image_size, rotation, translation


# --- export ----------------------------------------------------------------------------

def export_keypoints(motion: MotionSet, path: str | Path, poses_3d_frame: str = "world") -> None:
    """Write ``motion`` as a keypoint npz, atomically.

    Frame fields ``joints_2d``, ``confidence``, ``joints_3d`` and ``joints_3d_camera`` are
    written per sequence; fps and cameras file-wide when every sequence shares them, else
    per sequence. ``poses_3d_frame`` picks which 3D field is ``poses_3d/<name>`` (the
    other is ``poses_3d_camera/`` or ``poses_3d_world/``). Simulator state and extra
    fields are not part of the format.
    """
    path = Path(path)
    if poses_3d_frame not in POSES_3D_FRAMES:
        raise ValueError(f"poses_3d_frame must be 'world' or 'camera', got {poses_3d_frame!r}")
    fields = {"joints_2d": "keypoints", "confidence": "confidence"}
    if poses_3d_frame == "world":
        fields.update(joints_3d="poses_3d", joints_3d_camera="poses_3d_camera")
    else:
        fields.update(joints_3d_camera="poses_3d", joints_3d="poses_3d_world")
    if not any(f in motion.frames for f in ("joints_2d", "joints_3d", "joints_3d_camera")):
        raise InputError(path, "nothing to export: the motion has no joints_2d, joints_3d or joints_3d_camera")
    arrays: dict[str, np.ndarray] = {"layout": np.array("h36m17"), "poses_3d_frame": np.array(poses_3d_frame)}
    for field, prefix in fields.items():
        if field in motion.frames:
            for name, arr in zip(motion.names, motion.split(field)):
                arrays[f"{prefix}/{name}"] = np.asarray(arr, dtype=np.float32)
    per_seq: dict[str, np.ndarray] = {}
    if "fps" in motion.sequences or motion.fps:
        per_seq["fps"] = motion.sequence_fps()
    if all(k in motion.sequences for k in CAMERA_FIELDS):
        intrinsics = motion.sequences["camera_intrinsics"]
        per_seq.update(image_size=motion.sequences["camera_image_size"], focal_length=intrinsics[:, :2],
                       principal_point=intrinsics[:, 2:], camera_rotation=motion.sequences["camera_rotation"],
                       camera_translation=motion.sequences["camera_translation"])
    for key, values in per_seq.items():
        values = np.asarray(values, dtype=np.float64)
        if (values == values[0]).all():
            arrays[key] = values[0]
        else:
            arrays.update({f"{key}/{name}": v for name, v in zip(motion.names, values)})
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **arrays)
