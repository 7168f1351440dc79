"""What the motion-capture importers (BVH, ASF/AMC) share once a file is parsed.

A parser turns its file into a :class:`SkeletonMotion`: every source joint's position and
global rotation per frame, in the file's own units and axes. From there the way to a
:class:`~posetriplet.store.MotionSet` of H36M-17 world joints is the same for every format:

1. pick the source joint (or midpoint, or end site) of each H36M joint
   (:mod:`posetriplet.formats.joint_map`);
2. scale to metres: ``units`` given, or detected from the skeleton's size
   (:func:`detect_units`);
3. turn the file's up axis into the project's Z up (:data:`UP_AXES`; default Y up, which
   BVH files and the CMU database use);
4. optionally resample to another frame rate.

Nothing is re-grounded or re-centred: the joints are the file's, only scaled and turned,
so they can be checked against any other forward kinematics of the same file.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import skeleton
from ..errors import InputError
from ..motion import resample as resample_frames
from ..store import MotionSet

#: Length units a mocap file may be in -> metres per unit. ``cmu`` is the CMU database's
#: ``:units length 0.45`` (inches times 0.45), which BVH conversions of it (cgspeed's) keep.
UNIT_SCALES: dict[str, float] = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254, "cmu": 0.0254 / 0.45}
UNIT_NAMES = {"m": "metres", "cm": "centimetres", "mm": "millimetres", "in": "inches",
              "cmu": "CMU units (inches times 0.45)"}
#: File up axis -> rotation taking file coordinates to the project's world (Z up).
#: Y up: ``(x, y, z) -> (x, -z, y)``, a turn of +90 degrees about x, so a file's +Z
#: (the usual BVH forward) becomes the world's -Y; the inverse of the BVH exporter's axes.
UP_AXES: dict[str, np.ndarray] = {
    "y": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]),
    "z": np.eye(3),
}
DEFAULT_UP = "y"
#: Ankle-to-head-top length along the skeleton (both leg bones, the four trunk and neck
#: segments) of an adult, in metres: what unit detection compares a skeleton with.
TYPICAL_BODY_LENGTH = 1.6
#: Unit detection accepts a skeleton between these lengths (metres) in the best unit.
PLAUSIBLE_BODY_LENGTH = (0.5, 3.5)


@dataclass
class SkeletonMotion:
    """A parsed mocap file: every source joint through time, in file units and axes.

    Attributes:
        names: joint names in file order (parents before children).
        parents: parent index of each joint, ``-1`` for the root.
        positions: ``(T, J, 3)`` joint positions.
        rotations: ``(T, J, 3, 3)`` global rotation of each joint's frame (identity at rest).
        extend_vectors: ``(J, 3)`` a vector in each joint's own frame one bone long: what
            ``{"extend": NAME}`` adds to a joint (BVH: the joint's own offset; ASF: its bone).
        end_sites: joint index -> end-site offset in that joint's frame (BVH ``End Site``).
        rest: ``(J, 3)`` joint positions with every rotation at zero, root at the origin.
        fps: frame rate.
        fps_source: where the frame rate came from (for the store's attributes).
    """

    names: list[str]
    parents: list[int]
    positions: np.ndarray
    rotations: np.ndarray
    extend_vectors: np.ndarray
    end_sites: dict[int, np.ndarray]
    rest: np.ndarray
    fps: float
    fps_source: str
    notes: dict = field(default_factory=dict)


def axis_rotations(axis: str, angles: np.ndarray) -> np.ndarray:
    """Right-handed rotations ``(T, 3, 3)`` about ``axis`` (``x``, ``y`` or ``z``) by
    ``angles`` ``(T,)`` radians, for column vectors."""
    c, s = np.cos(angles), np.sin(angles)
    one, zero = np.ones_like(c), np.zeros_like(c)
    rows = {
        "x": ((one, zero, zero), (zero, c, -s), (zero, s, c)),
        "y": ((c, zero, s), (zero, one, zero), (-s, zero, c)),
        "z": ((c, -s, zero), (s, c, zero), (zero, zero, one)),
    }[axis.lower()]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def mocap_files(path: Path, suffix: str) -> list[Path]:
    """``path`` itself, or every ``*suffix`` file below the folder ``path`` (sorted)."""
    if path.is_dir():
        files = sorted(p for p in path.rglob(f"*{suffix}") if p.is_file())
        files += sorted(p for p in path.rglob(f"*{suffix.upper()}") if p.is_file() and p not in files)
        if not files:
            raise InputError(path, f"a folder with no {suffix} files")
        return files
    if not path.exists():
        raise InputError(path, "no such file")
    return [path]


def sequence_name(root: Path, file: Path) -> str:
    """A file's sequence name: its stem, or its path below a folder without the suffix."""
    if root.is_dir():
        return file.relative_to(root).with_suffix("").as_posix()
    return file.stem


def body_length(rest_h36m: np.ndarray) -> float:
    """Ankle-to-head length along the H36M skeleton ``(17, 3)``: the mean of both legs'
    two bones plus hip-spine-thorax-neck-head, in the array's units."""
    idx = skeleton.JOINT_INDEX

    def chain(*names):
        pts = rest_h36m[[idx[n] for n in names]]
        return float(np.linalg.norm(np.diff(pts, axis=0), axis=-1).sum())

    legs = 0.5 * (chain("r_hip", "r_knee", "r_ankle") + chain("l_hip", "l_knee", "l_ankle"))
    return legs + chain("hip", "spine", "thorax", "neck_nose", "head")


def detect_units(length: float, source, candidates=tuple(UNIT_SCALES)) -> str:
    """The unit (one of ``candidates``, :data:`UNIT_SCALES` keys) that makes a skeleton
    ``length`` file units long closest to :data:`TYPICAL_BODY_LENGTH` (on a log scale); an
    InputError when even that is outside :data:`PLAUSIBLE_BODY_LENGTH`."""
    if not np.isfinite(length) or length <= 0:
        raise InputError(source, "the skeleton has no size (every bone has zero length); cannot tell its units")
    best = min(candidates, key=lambda u: abs(np.log(length * UNIT_SCALES[u] / TYPICAL_BODY_LENGTH)))
    metres = length * UNIT_SCALES[best]
    lo, hi = PLAUSIBLE_BODY_LENGTH
    if not lo <= metres <= hi:
        raise InputError(source, f"cannot tell the units: the skeleton measures {length:.4g} file units from "
                                 f"ankle to head, not a human size in {', '.join(candidates)}; give --units")
    return best


def check_units(units: str | None, source) -> str | None:
    if units is None or units == "auto":
        return None
    if units not in UNIT_SCALES:
        raise InputError(source, f"unknown units {units!r}; use one of {', '.join(UNIT_SCALES)} (or auto)")
    return units


def check_up(up: str | None, source) -> str:
    up = DEFAULT_UP if up is None else up.lower()
    if up not in UP_AXES:
        raise InputError(source, f"unknown up axis {up!r}; use y or z")
    return up


def to_h36m_sequence(source: Path, name: str, motion: SkeletonMotion, kind: str, *, units: str | None,
                     up: str, joint_map=None, length_scale: float = 1.0) -> tuple[np.ndarray, dict]:
    """World joints ``(T, 17, 3)`` float32 (metres, Z up) of one parsed file, and what was
    decided on the way (convention, units, up axis, the joint table) for the attributes.

    ``length_scale`` multiplies file lengths before units apply (ASF's ``:units length``).
    """
    from .joint_map import h36m_points, resolve_mapping, spec_text

    convention, mapping = resolve_mapping(motion, kind, joint_map, source)
    joints, rest = h36m_points(motion, mapping)
    length = body_length(rest) * length_scale
    detected = units is None
    # an ASF's own ":units length" already undid CMU's 0.45, so only plain units remain
    candidates = tuple(u for u in UNIT_SCALES if kind != "asf" or u != "cmu")
    units = detect_units(length, source, candidates) if detected else units
    scale = UNIT_SCALES[units] * length_scale
    metres = length * UNIT_SCALES[units]
    lo, hi = PLAUSIBLE_BODY_LENGTH
    if not lo <= metres <= hi:
        raise InputError(source, f"in {UNIT_NAMES[units]} the skeleton measures {metres:.3g} m from ankle to "
                                 "head; wrong --units?")
    world = np.einsum("ij,tkj->tki", UP_AXES[up], joints * scale)
    if not np.isfinite(world).all():
        frame = int(np.flatnonzero(~np.isfinite(world).all(axis=(1, 2)))[0])
        raise InputError(source, f"{name}: joint positions overflow (NaN or inf) from frame {frame}")
    info = {
        "skeleton_convention": convention,
        "units": units,
        "units_detected": detected,
        "up_axis": up,
        "fps": motion.fps,
        "fps_source": motion.fps_source,
        "joint_map": {j: spec_text(mapping[j]) for j in skeleton.JOINT_NAMES},
        **motion.notes,
    }
    return world.astype(np.float32), info


def build_motion_set(path: Path, fmt: str, items: list[tuple[str, np.ndarray, float, dict]],
                     resample: float | None) -> MotionSet:
    """A MotionSet of ``joints_3d`` from ``(name, joints, fps, info)`` per imported file,
    optionally resampled to ``resample`` fps."""
    if resample is not None and not (np.isfinite(resample) and resample > 0):
        raise InputError(path, f"--resample must be a positive frame rate, got {resample}")
    names, sequences, rates = [], [], []
    for name, joints, fps, _ in items:
        if resample is not None:
            joints = resample_frames(joints, fps, resample)
            fps = float(resample)
        names.append(name)
        sequences.append({"joints_3d": joints})
        rates.append(float(fps))
    infos = {name: info for name, _, _, info in items}
    attrs = {"source_file": path.name, "source_format": fmt}
    if len(items) == 1:
        attrs.update(next(iter(infos.values())))
    else:
        attrs["files"] = infos
    if resample is not None:
        attrs["resampled_to"] = float(resample)
    return MotionSet.from_sequences(names, sequences, per_sequence={"fps": np.array(rates)},
                                    fps=rates[0] if len(set(rates)) == 1 else None, attrs=attrs)
