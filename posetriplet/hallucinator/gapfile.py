"""Reading and writing motion with missing frames (for ``posetriplet inbetween``).

The project's readers (:func:`posetriplet.formats.load_motion`, :func:`~posetriplet.store.read_store`)
refuse NaN in 3D motion, rightly everywhere but here: here NaN frames are the input. This
module reads the two containers that can hold world-frame 3D with gaps, checking
everything the regular readers check except finiteness:

- a keypoint npz (``docs/formats.md``): ``poses_3d/<name>`` when ``poses_3d_frame`` is
  ``world`` (the default), and ``poses_3d_world/<name>``; layout ``h36m17``; frame rate from
  ``fps/<name>``, ``fps`` or 30;
- a motion store: ``frames/joints_3d`` (the schema, offsets and checksums are verified).

:func:`write_filled` writes the result: to an npz as a copy of the input npz with the
filled arrays replaced (every other key kept), or to a store with the input's other fields
(those that hold NaN themselves are dropped and reported).
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..formats.keypoints import DEFAULT_FPS, check_joint_array, open_npz, read_array
from ..store import MotionSet, atomic_path, read_attrs, write_store


@dataclass
class GappyMotion:
    """World-frame 3D sequences that may hold NaN frames, and what is needed to write them back."""

    path: Path
    kind: str
    """``npz`` or ``store``."""
    names: list[str]
    joints: list[np.ndarray]
    """``(T, 17, 3)`` float32 per sequence, NaN where missing."""
    fps: list[float]
    keys: list[str] = field(default_factory=list)
    """npz: the key each sequence was read from."""
    arrays: dict = field(default_factory=dict)
    """npz: every array of the file; store: the other frame and sequence arrays."""
    sources: list[str] | None = None
    attrs: dict = field(default_factory=dict)


def read_gappy(path: str | Path) -> GappyMotion:
    """A keypoint npz or a motion store, by what ``path`` is."""
    path = Path(path)
    if path.is_dir():
        return _read_store(path)
    if not path.exists():
        raise InputError(path, "no such file or store")
    return _read_npz(path)


def _check_values(path, label: str, arr) -> np.ndarray:
    arr = check_joint_array(path, label, arr, "h36m17", 3).astype(np.float32)
    if np.isinf(arr).any():
        raise InputError(path, f"{label} holds inf values (use NaN for missing frames)")
    finite = arr[np.isfinite(arr)]
    if finite.size and np.abs(finite).max() > 100.0:
        raise InputError(path, f"{label} has coordinates up to {np.abs(finite).max():.0f}: millimetres? "
                               "3D poses must be in metres")
    return arr


def _read_npz(path: Path) -> GappyMotion:
    data = open_npz(path)
    arrays = {k: read_array(data, k, path) for k in data.files}
    layout = str(arrays.get("layout", "h36m17"))
    if layout != "h36m17":
        raise InputError(path, f"layout {layout!r}: inbetween needs H36M-17 joints (layout h36m17)")
    frame = str(arrays.get("poses_3d_frame", "world"))
    keys = [k for k in arrays if k.startswith("poses_3d_world/")]
    if frame == "world":
        keys = [k for k in arrays if k.startswith("poses_3d/")] + keys
    if not keys:
        hint = " (poses_3d is in the camera frame)" if frame != "world" and any(
            k.startswith("poses_3d/") for k in arrays) else ""
        raise InputError(path, f"no world-frame poses_3d/<name> or poses_3d_world/<name> arrays to fill{hint}")
    names, joints, rates = [], [], []
    for key in keys:
        name = key.partition("/")[2]
        if name in names:
            raise InputError(path, f"sequence {name!r} has world-frame poses twice (poses_3d and poses_3d_world)")
        names.append(name)
        joints.append(_check_values(path, key, arrays[key]))
        rate = arrays.get(f"fps/{name}", arrays.get("fps", DEFAULT_FPS))
        rate = np.asarray(rate)
        if rate.shape != () or rate.dtype.kind not in "fiu" or not np.isfinite(rate) or float(rate) <= 0:
            raise InputError(path, f"fps of {name!r} must be one positive number, got {rate!r}")
        rates.append(float(rate))
    return GappyMotion(path, "npz", names, joints, rates, keys, arrays)


def _crc(arr: np.ndarray) -> int:
    return zlib.crc32(np.ascontiguousarray(arr).view(np.uint8).reshape(-1).data)


def _read_store(path: Path) -> GappyMotion:
    import zarr

    attrs = read_attrs(path)
    group = zarr.open_group(str(path), mode="r")
    checksums = attrs.get("checksums", {})

    def get(name):
        try:
            arr = np.asarray(group[name][...])
        except Exception as e:  # zarr raises many types for missing or broken arrays
            raise InputError(path, f"array {name!r} is missing or unreadable ({type(e).__name__})")
        if name in checksums and _crc(arr) != checksums[name]:
            raise InputError(path, f"array {name!r} is truncated or corrupt (checksum mismatch)")
        return arr

    frames = group["frames"] if "frames" in group else None
    if frames is None or "joints_3d" not in frames:
        raise InputError(path, "store has no joints_3d (world-frame 3D motion) to fill")
    offsets = get("offsets").astype(np.int64)
    names = list(attrs.get("names") or [])
    joints_all = get("frames/joints_3d")
    if len(offsets) != len(names) + 1 or offsets[0] != 0 or (np.diff(offsets) <= 0).any() \
            or offsets[-1] != len(joints_all):
        raise InputError(path, "offsets do not match the sequences (truncated or corrupt store)")
    joints = [_check_values(path, f"joints_3d of {n!r}", joints_all[a:b])
              for n, a, b in zip(names, offsets[:-1], offsets[1:])]
    other = {f"frames/{k}": get(f"frames/{k}") for k in sorted(frames.keys()) if k != "joints_3d"}
    seqs = group["sequences"] if "sequences" in group else None
    other.update({f"sequences/{k}": get(f"sequences/{k}") for k in (sorted(seqs.keys()) if seqs is not None else [])})
    if "sequences/fps" in other:
        rates = [float(r) for r in other["sequences/fps"]]
    else:
        rates = [float(attrs.get("fps") or DEFAULT_FPS)] * len(names)
    stored = dict(attrs.get("attrs") or {})
    return GappyMotion(path, "store", names, joints, rates, arrays=other,
                       sources=list(attrs.get("sources") or names), attrs={**stored, "fps": attrs.get("fps")})


def write_filled(motion: GappyMotion, filled: list[np.ndarray], out: str | Path, provenance: dict) -> list[str]:
    """Write ``filled`` (one array per sequence of ``motion``) to ``out``: an ``.npz`` or a
    store. Returns the names of input fields that were dropped (they held NaN)."""
    out = Path(out)
    if out.suffix == ".npz":
        if motion.kind == "npz":
            arrays = dict(motion.arrays)
            arrays.update({k: f.astype(np.float32) for k, f in zip(motion.keys, filled)})
            with atomic_path(out) as tmp:
                with open(tmp, "wb") as fh:
                    np.savez_compressed(fh, **arrays)
            return []
        from ..formats.keypoints import export_keypoints

        result, dropped = _as_motion_set(motion, filled)
        export_keypoints(result, out)
        return dropped
    result, dropped = _as_motion_set(motion, filled)
    write_store(out, result, provenance)
    return dropped


def _as_motion_set(motion: GappyMotion, filled: list[np.ndarray]) -> tuple[MotionSet, list[str]]:
    frames = {"joints_3d": np.concatenate(filled).astype(np.float32)}
    sequences = {"fps": np.asarray(motion.fps, dtype=np.float64)}
    dropped = []
    if motion.kind == "store":
        for key, arr in motion.arrays.items():
            kind, _, name = key.partition("/")
            if arr.dtype.kind == "f" and not np.isfinite(arr).all():
                dropped.append(key)
            elif kind == "frames":
                frames[name] = arr
            else:
                sequences[name] = arr
    rates = set(motion.fps)
    attrs = {k: v for k, v in motion.attrs.items() if k not in ("fps", "provenance")}
    return MotionSet(list(motion.names), np.array([len(f) for f in filled]), frames, sequences,
                     motion.sources, rates.pop() if len(rates) == 1 else None, attrs), dropped
