"""The Zarr motion store: the one on-disk format every stage reads and writes.

A store is a Zarr v3 group holding many sequences of different lengths, concatenated
along the frame axis, with an ``offsets`` array: sequence ``i`` is frames
``offsets[i]:offsets[i+1]``. The full schema is in ``docs/store.md``; in short:

- frame arrays ``(F, ...)``: ``joints_3d`` (world, metres, Z up), ``joints_3d_camera``
  (camera frame, metres), ``joints_2d`` (pixels), ``confidence`` (0 = missing),
  ``qpos`` / ``qvel`` (simulator state); any other name is allowed as an extra;
- sequence arrays ``(N, ...)``: ``fps``, ``camera_intrinsics`` ``(fx, fy, cx, cy)``,
  ``camera_image_size`` ``(w, h)``, ``camera_rotation``, ``camera_translation``,
  ``terminations``; any other name is allowed as an extra;
- attributes: ``schema``, ``schema_version``, ``skeleton``, ``fps``, ``frame``,
  ``units``, ``names``, ``sources``, ``provenance``, ``checksums``.

Frames are chunked in blocks of :data:`FRAME_CHUNK`, so even a 10,000-sequence store is
a few dozen files (DVC hashes every file). Writes go to a temporary sibling directory
that is renamed into place; reads validate the schema, the shapes and a CRC32 of every
array, so a foreign, newer or truncated store fails with a one-line :class:`InputError`.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import uuid
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Mapping

import numpy as np
import zarr

from . import skeleton
from .errors import InputError

SCHEMA = "posetriplet.motion"
SCHEMA_VERSION = 1
FRAME_CHUNK = 65536

J = skeleton.NUM_JOINTS
#: Known frame arrays: name -> (trailing shape, dtype); ``None`` = any width.
FRAME_FIELDS: dict[str, tuple[tuple, str]] = {
    "joints_3d": ((J, 3), "float32"),
    "joints_3d_camera": ((J, 3), "float32"),
    "joints_2d": ((J, 2), "float32"),
    "confidence": ((J,), "float32"),
    "qpos": ((None,), "float64"),
    "qvel": ((None,), "float64"),
}
#: Known sequence arrays: name -> (trailing shape, dtype).
SEQUENCE_FIELDS: dict[str, tuple[tuple, str]] = {
    "fps": ((), "float64"),
    "camera_intrinsics": ((4,), "float64"),
    "camera_image_size": ((2,), "float64"),
    "camera_rotation": ((3, 3), "float64"),
    "camera_translation": ((3,), "float64"),
    "terminations": ((), "int64"),
}
CAMERA_FIELDS = ("camera_intrinsics", "camera_image_size", "camera_rotation", "camera_translation")


@dataclass
class MotionSet:
    """Sequences of motion held in memory, concatenated on the frame axis.

    Attributes:
        names: one unique name per sequence.
        lengths: frames per sequence, ``(N,)``.
        frames: frame arrays ``(sum(lengths), ...)`` (see :data:`FRAME_FIELDS`).
        sequences: per-sequence arrays ``(N, ...)`` (see :data:`SEQUENCE_FIELDS`).
        sources: the clip each sequence came from (defaults to its name).
        fps: the store's nominal frame rate (``None`` when sequences differ; see
            ``sequences["fps"]``).
        attrs: free-form JSON attributes; ``provenance`` is kept here on read.
    """

    names: list[str]
    lengths: np.ndarray
    frames: dict[str, np.ndarray] = field(default_factory=dict)
    sequences: dict[str, np.ndarray] = field(default_factory=dict)
    sources: list[str] | None = None
    fps: float | None = None
    attrs: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        self.names = [str(n) for n in self.names]
        self.lengths = np.asarray(self.lengths, dtype=np.int64).reshape(-1)
        if self.sources is None:
            self.sources = list(self.names)
        self.validate()

    # --- construction -------------------------------------------------------------
    @classmethod
    def from_sequences(cls, names, sequences: list[Mapping[str, np.ndarray]], *,
                       per_sequence: Mapping[str, Any] | None = None, sources=None,
                       fps: float | None = None, attrs=None) -> "MotionSet":
        """Build from one dict of frame arrays ``(T_i, ...)`` per sequence.

        ``per_sequence`` maps a sequence field to ``(N, ...)`` values.
        """
        names = list(names)
        if len(names) != len(sequences):
            raise ValueError(f"{len(names)} names for {len(sequences)} sequences")
        keys = set().union(*(s.keys() for s in sequences)) if sequences else set()
        for i, s in enumerate(sequences):
            if set(s.keys()) != keys:
                raise ValueError(f"sequence {names[i]!r} has fields {sorted(s)}, others have {sorted(keys)}")
        lengths = [len(next(iter(s.values()))) if s else 0 for s in sequences]
        frames = {k: _concat([s[k] for s in sequences], k) for k in sorted(keys)}
        seqs = {k: np.asarray(v) for k, v in (per_sequence or {}).items()}
        return cls(names, np.array(lengths, dtype=np.int64), frames, seqs, sources, fps, dict(attrs or {}))

    @classmethod
    def concatenate(cls, sets: list["MotionSet"]) -> "MotionSet":
        """Join several sets (same fields) into one; names must stay unique."""
        if not sets:
            raise ValueError("nothing to concatenate")
        frame_keys = set(sets[0].frames)
        seq_keys = set(sets[0].sequences)
        for s in sets[1:]:
            if set(s.frames) != frame_keys or set(s.sequences) != seq_keys:
                raise ValueError("motion sets with different fields cannot be concatenated")
        return cls(
            names=[n for s in sets for n in s.names],
            lengths=np.concatenate([s.lengths for s in sets]),
            frames={k: np.concatenate([s.frames[k] for s in sets]) for k in sorted(frame_keys)},
            sequences={k: np.concatenate([s.sequences[k] for s in sets]) for k in sorted(seq_keys)},
            sources=[x for s in sets for x in s.sources],
            fps=sets[0].fps if all(s.fps == sets[0].fps for s in sets) else None,
            attrs=dict(sets[0].attrs),
        )

    # --- access -------------------------------------------------------------------
    @property
    def offsets(self) -> np.ndarray:
        return np.concatenate([[0], np.cumsum(self.lengths)]).astype(np.int64)

    @property
    def num_frames(self) -> int:
        return int(self.lengths.sum())

    def __len__(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            shown = ", ".join(self.names[:10]) + (" ..." if len(self.names) > 10 else "")
            raise KeyError(f"no sequence named {name!r}; sequences: {shown}") from None

    def sequence(self, key: int | str) -> dict[str, Any]:
        """Frame arrays (views) and per-sequence values of one sequence, plus ``name``/``source``."""
        i = self.index(key) if isinstance(key, str) else int(key)
        start, stop = self.offsets[i], self.offsets[i + 1]
        out: dict[str, Any] = {k: v[start:stop] for k, v in self.frames.items()}
        out.update({k: v[i] for k, v in self.sequences.items()})
        out["name"], out["source"] = self.names[i], self.sources[i]
        return out

    def __iter__(self) -> Iterator[dict[str, Any]]:
        for i in range(len(self)):
            yield self.sequence(i)

    def split(self, name: str) -> list[np.ndarray]:
        """One frame array cut into its sequences."""
        return np.split(self.frames[name], self.offsets[1:-1])

    def select(self, indices) -> "MotionSet":
        """A new set with the given sequences (by index or boolean mask), in that order."""
        indices = np.arange(len(self))[np.asarray(indices)] if np.asarray(indices).dtype == bool \
            else np.asarray(indices, dtype=np.int64)
        offsets = self.offsets
        frame_index = np.concatenate([np.arange(offsets[i], offsets[i + 1]) for i in indices]) \
            if len(indices) else np.zeros(0, dtype=np.int64)
        return MotionSet(
            names=[self.names[i] for i in indices], lengths=self.lengths[indices],
            frames={k: v[frame_index] for k, v in self.frames.items()},
            sequences={k: v[indices] for k, v in self.sequences.items()},
            sources=[self.sources[i] for i in indices], fps=self.fps, attrs=dict(self.attrs))

    def cameras(self):
        """The per-sequence cameras as :class:`posetriplet.camera.Camera` objects."""
        from .camera import Camera

        missing = [k for k in CAMERA_FIELDS if k not in self.sequences]
        if missing:
            raise KeyError(f"this motion set has no cameras (missing {', '.join(missing)})")
        return [Camera(*(self.sequences[k][i] for k in CAMERA_FIELDS)) for i in range(len(self))]

    def sequence_fps(self) -> np.ndarray:
        """Frame rate of every sequence, from ``sequences['fps']`` or the nominal ``fps``."""
        if "fps" in self.sequences:
            return self.sequences["fps"].astype(np.float64)
        if self.fps is None:
            raise ValueError("motion set has neither a nominal fps nor per-sequence fps")
        return np.full(len(self), float(self.fps))

    # --- checks -------------------------------------------------------------------
    def validate(self, source: str | Path | None = None) -> None:
        """Raise :class:`InputError` unless shapes, dtypes, names and values are sane."""
        n, f = len(self.names), int(self.lengths.sum())
        if len(set(self.names)) != n:
            dup = sorted({x for x in self.names if self.names.count(x) > 1})[:5]
            raise InputError(source, f"duplicate sequence names: {', '.join(dup)}")
        if len(self.lengths) != n:
            raise InputError(source, f"{len(self.lengths)} lengths for {n} sequences")
        if len(self.sources) != n:
            raise InputError(source, f"{len(self.sources)} sources for {n} sequences")
        if (self.lengths <= 0).any():
            bad = [self.names[i] for i in np.flatnonzero(self.lengths <= 0)[:5]]
            raise InputError(source, f"zero-length sequence(s): {', '.join(bad)}")
        for name, arr in self.frames.items():
            _check_field(source, name, arr, f, FRAME_FIELDS.get(name), "frames")
        for name, arr in self.sequences.items():
            _check_field(source, name, arr, n, SEQUENCE_FIELDS.get(name), "sequences")


def _concat(arrays, name):
    try:
        return np.concatenate([np.asarray(a) for a in arrays])
    except ValueError as e:
        raise ValueError(f"field {name!r}: sequences disagree in shape ({e})") from None


def _check_field(source, name, arr, leading, spec, kind):
    if not isinstance(arr, np.ndarray):
        raise InputError(source, f"{kind} field {name!r} is not an array")
    if arr.ndim == 0 or arr.shape[0] != leading:
        raise InputError(source, f"{kind} field {name!r} has {arr.shape[0] if arr.ndim else 0} rows, "
                                 f"expected {leading}")
    if spec is not None:
        trailing = spec[0]
        ok = len(arr.shape) == 1 + len(trailing) and all(
            t is None or t == s for t, s in zip(trailing, arr.shape[1:]))
        if not ok:
            want = "(" + ", ".join(["N"] + ["*" if t is None else str(t) for t in trailing]) + ")"
            raise InputError(source, f"{kind} field {name!r} has shape {arr.shape}, expected {want}")
    if arr.dtype.kind == "f" and not np.isfinite(arr).all():
        raise InputError(source, f"{kind} field {name!r} holds NaN or inf values")


# --- provenance -----------------------------------------------------------------------

def config_hash(config: Any) -> str:
    """Stable short hash of a JSON-able config."""
    blob = json.dumps(config, sort_keys=True, default=str).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


def code_version() -> str:
    """Package version plus the git commit of the checkout, when there is one."""
    from . import __version__

    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                                cwd=Path(__file__).parent, timeout=5).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit = ""
    return f"{__version__}+{commit}" if commit else __version__


def content_hash(path: str | Path) -> str:
    """SHA-256 (first 16 hex digits) of a file, or of every file under a directory."""
    path = Path(path)
    h = hashlib.sha256()
    files = [path] if path.is_file() else sorted(p for p in path.rglob("*") if p.is_file())
    for p in files:
        h.update(str(p.relative_to(path) if p != path else p.name).encode())
        with open(p, "rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                h.update(block)
    return h.hexdigest()[:16]


def make_provenance(stage: str, config: Any = None, inputs: Mapping[str, str | Path] | None = None,
                    round: int | None = None) -> dict:
    """The provenance record every output store carries."""
    return {
        "stage": stage,
        "round": round,
        "config": config,
        "config_hash": config_hash(config),
        "inputs": {k: {"path": str(p), "hash": content_hash(p) if Path(p).exists() else None}
                   for k, p in (inputs or {}).items()},
        "code_version": code_version(),
    }


# --- atomic file system helpers -------------------------------------------------------

def _temporary_sibling(path: Path) -> Path:
    return path.with_name(f".{path.name}.tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}")


def replace_atomically(tmp: Path, path: Path) -> None:
    """Move ``tmp`` onto ``path``; an existing ``path`` is kept until the move succeeded."""
    if path.exists():
        old = path.with_name(f".{path.name}.old-{uuid.uuid4().hex[:8]}")
        os.replace(path, old)
        try:
            os.replace(tmp, path)
        except BaseException:
            os.replace(old, path)
            raise
        shutil.rmtree(old) if old.is_dir() else old.unlink()
    else:
        os.replace(tmp, path)


class atomic_path:
    """Context manager yielding a temporary path that becomes ``path`` on success.

    On an exception (or a kill) the temporary path is removed (or left as a hidden
    ``.name.tmp-*`` sibling), and ``path`` keeps its old content.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.tmp = _temporary_sibling(self.path)

    def __enter__(self) -> Path:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        return self.tmp

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            replace_atomically(self.tmp, self.path)
        elif self.tmp.exists():
            shutil.rmtree(self.tmp) if self.tmp.is_dir() else self.tmp.unlink()
        return False


# --- read / write ---------------------------------------------------------------------

def _crc(arr: np.ndarray) -> int:
    return zlib.crc32(np.ascontiguousarray(arr).view(np.uint8).reshape(-1).data)


def write_store(path: str | Path, motion: MotionSet, provenance: dict | None = None) -> Path:
    """Write ``motion`` as a Zarr store at ``path``, atomically. Returns the path."""
    path = Path(path)
    motion.validate()
    with atomic_path(path) as tmp:
        group = zarr.open_group(str(tmp), mode="w", zarr_format=3)
        checksums = {}

        def put(name, arr, dtype, chunk_rows):
            arr = np.ascontiguousarray(np.asarray(arr, dtype=dtype))
            chunks = (max(1, min(chunk_rows, arr.shape[0])),) + arr.shape[1:]
            fill = np.nan if np.dtype(dtype).kind == "f" else 0
            z = group.create_array(name, shape=arr.shape, dtype=arr.dtype, chunks=chunks, fill_value=fill)
            if arr.size:
                z[...] = arr
            checksums[name] = _crc(arr)

        put("offsets", motion.offsets, "int64", FRAME_CHUNK)
        for name, arr in motion.frames.items():
            put(f"frames/{name}", arr, FRAME_FIELDS.get(name, (None, arr.dtype))[1], FRAME_CHUNK)
        for name, arr in motion.sequences.items():
            put(f"sequences/{name}", arr, SEQUENCE_FIELDS.get(name, (None, arr.dtype))[1], max(1, len(motion)))
        attrs = {k: v for k, v in motion.attrs.items() if k != "provenance"}
        group.attrs.update({
            "schema": SCHEMA,
            "schema_version": SCHEMA_VERSION,
            "skeleton": skeleton.NAME,
            "fps": motion.fps,
            "frame": "world: metres, Z up; camera: x right, y down, z forward",
            "units": {"joints_3d": "m", "joints_3d_camera": "m", "joints_2d": "px"},
            "names": motion.names,
            "sources": motion.sources,
            "provenance": provenance if provenance is not None else motion.attrs.get("provenance"),
            "checksums": checksums,
            "attrs": attrs,
        })
    return path


def read_attrs(path: str | Path) -> dict:
    """The store's attributes, after checking that it is a motion store this code can read."""
    path = Path(path)
    if not path.exists():
        raise InputError(path, "no such store")
    if not (path / "zarr.json").is_file():
        raise InputError(path, "not a Zarr store (no zarr.json); expected a posetriplet motion store")
    try:
        group = zarr.open_group(str(path), mode="r")
        attrs = dict(group.attrs)
    except Exception as e:  # zarr raises many types for broken metadata
        raise InputError(path, f"unreadable Zarr metadata ({type(e).__name__}: {str(e).splitlines()[0]})")
    if attrs.get("schema") != SCHEMA:
        raise InputError(path, f"not a posetriplet motion store (schema {attrs.get('schema')!r})")
    version = attrs.get("schema_version")
    if not isinstance(version, int) or version > SCHEMA_VERSION:
        raise InputError(path, f"store schema version {version} is newer than this posetriplet reads "
                               f"(up to {SCHEMA_VERSION}); upgrade posetriplet")
    if attrs.get("skeleton") != skeleton.NAME:
        raise InputError(path, f"store skeleton {attrs.get('skeleton')!r} is not {skeleton.NAME!r}")
    return attrs


def read_store_fields(path: str | Path) -> list[str]:
    """Names of the frame arrays a store holds (without reading them)."""
    read_attrs(path)
    group = zarr.open_group(str(path), mode="r")
    return sorted(group["frames"].keys()) if "frames" in group else []


def read_store(path: str | Path, fields: list[str] | None = None) -> MotionSet:
    """Read and validate a store. ``fields`` limits the frame arrays read (default: all)."""
    path = Path(path)
    attrs = read_attrs(path)
    group = zarr.open_group(str(path), mode="r")
    checksums = attrs.get("checksums", {})

    def get(name):
        try:
            arr = np.asarray(group[name][...])
        except Exception as e:
            raise InputError(path, f"array {name!r} is missing or unreadable ({type(e).__name__})")
        if name in checksums and _crc(arr) != checksums[name]:
            raise InputError(path, f"array {name!r} is truncated or corrupt (checksum mismatch)")
        return arr

    offsets = get("offsets")
    frames_group = group["frames"] if "frames" in group else {}
    frame_names = sorted(frames_group.keys()) if frames_group else []
    if fields is not None:
        unknown = set(fields) - set(frame_names)
        if unknown:
            raise InputError(path, f"store has no frame field(s) {', '.join(sorted(unknown))}")
        frame_names = [n for n in frame_names if n in fields]
    seq_group = group["sequences"] if "sequences" in group else {}
    names = attrs.get("names") or []
    if len(offsets) != len(names) + 1 or (np.diff(offsets) < 0).any() or (len(offsets) and offsets[0] != 0):
        raise InputError(path, "offsets do not match the sequence names (truncated or corrupt store)")
    stored = dict(attrs.get("attrs") or {})
    stored["provenance"] = attrs.get("provenance")
    motion = MotionSet.__new__(MotionSet)
    motion.names = list(names)
    motion.lengths = np.diff(offsets).astype(np.int64)
    motion.frames = {n: get(f"frames/{n}") for n in frame_names}
    motion.sequences = {n: get(f"sequences/{n}") for n in (sorted(seq_group.keys()) if seq_group else [])}
    motion.sources = list(attrs.get("sources") or names)
    motion.fps = attrs.get("fps")
    motion.attrs = stored
    motion.validate(path)
    return motion


def summarize(path: str | Path) -> dict:
    """A JSON-able summary of a store (for ``posetriplet inspect``)."""
    motion = read_store(path)
    fps = motion.sequence_fps() if ("fps" in motion.sequences or motion.fps) else None
    out = {
        "path": str(path),
        "schema_version": read_attrs(path)["schema_version"],
        "sequences": len(motion),
        "frames": motion.num_frames,
        "fps": motion.fps,
        "seconds": float((motion.lengths / fps).sum()) if fps is not None else None,
        "length_frames": {"min": int(motion.lengths.min()), "median": float(np.median(motion.lengths)),
                          "max": int(motion.lengths.max())} if len(motion) else None,
        "frame_arrays": {k: _array_summary(v) for k, v in motion.frames.items()},
        "sequence_arrays": {k: _array_summary(v) for k, v in motion.sequences.items()},
        "names": motion.names[:20] + (["..."] if len(motion) > 20 else []),
        "provenance": motion.attrs.get("provenance"),
    }
    return out


def _array_summary(arr: np.ndarray) -> dict:
    s = {"shape": list(arr.shape), "dtype": str(arr.dtype)}
    if arr.size and arr.dtype.kind in "fiu":
        s.update(min=float(arr.min()), max=float(arr.max()), mean=float(arr.mean()))
    return s
