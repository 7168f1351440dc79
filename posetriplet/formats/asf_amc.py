"""Acclaim ASF/AMC motion capture: the format of the CMU Graphics Lab Motion Capture Database.

An ASF file is a skeleton (bones with a rest ``direction`` and ``length`` in the world
frame, a local frame ``axis``, and the ``dof`` the motion drives), an AMC file is its motion
(per frame, each bone's ``dof`` values). :func:`import_asf_amc` reads an ``.amc`` with its
``.asf`` beside it (:func:`find_skeleton`) or given (``skeleton=``, ``--skeleton``), or every
``.amc`` below a folder.

Forward kinematics, the Acclaim/CMU convention (column vectors):

- a rotation written with an order, e.g. ``axis 0 0 -20 XYZ`` or ``dof rx ry rz``, applies
  its elementary rotations in the order written: ``XYZ`` is ``Rz @ Ry @ Rx``; ``axis`` values
  are the angles about x, y and z;
- ``C`` is a bone's ``axis`` rotation, ``M`` its ``dof`` rotation in the frame; the bone's
  global rotation is ``G = G_parent @ C @ M @ C^-1`` (the root: ``C`` from ``orientation``
  with the root's ``axis`` order, ``M`` from the rotations of ``:root order``);
- a bone's end is its parent's end plus ``G @ (direction * length)``; the root's position is
  the AMC's ``TX TY TZ`` (``position`` when ``order`` has none).

Units: lengths are in file units divided by ``:units length`` (CMU's 0.45 makes them
inches); the base unit is then detected from the skeleton's size or given (``units=``).
Angles are ``:units angle`` (``deg`` or ``rad``; an AMC header ``:DEGREES`` / ``:RADIANS``
overrides it for the motion). AMC files record no frame rate: :data:`CMU_FPS` unless
``fps`` is given. Only rotation ``dof`` (``rx ry rz``) are read; bone translation and length
``dof`` (``tx ty tz l``, unused by CMU) are refused.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..store import MotionSet
from .mocap import (SkeletonMotion, axis_rotations, build_motion_set, check_units, check_up, mocap_files,
                    sequence_name, to_h36m_sequence)

#: The CMU database's capture rate; AMC files record none.
CMU_FPS = 120.0
_ROOT_CHANNELS = ("TX", "TY", "TZ", "RX", "RY", "RZ")
_ANGLE_UNITS = {"deg": "deg", "degree": "deg", "degrees": "deg", "rad": "rad", "radian": "rad", "radians": "rad"}


@dataclass
class Bone:
    name: str
    direction: np.ndarray
    length: float
    axis: np.ndarray
    """Angles about x, y, z (file angle units) of the bone's local frame."""
    axis_order: str
    dof: list[str]
    line: int


@dataclass
class ASF:
    """A parsed skeleton file."""

    path: Path
    length_unit: float
    angle: str
    root_order: list[str]
    root_axis: str
    root_position: np.ndarray
    root_orientation: np.ndarray
    bones: dict[str, Bone]
    order: list[str]
    """Bone names parents first (depth first from the root, in :hierarchy order)."""
    parent: dict[str, str] = field(default_factory=dict)


def _angles(values, unit: str) -> np.ndarray:
    values = np.asarray(values, dtype=np.float64)
    return np.deg2rad(values) if unit == "deg" else values


def ordered_rotation(order: str, angles: dict[str, np.ndarray]) -> np.ndarray:
    """Elementary rotations applied in the order written (``XYZ``: x first):
    ``R_last @ ... @ R_first``, ``(T, 3, 3)``; ``angles`` maps an axis to ``(T,)`` radians."""
    size = len(next(iter(angles.values()))) if angles else 1
    result = np.broadcast_to(np.eye(3), (size, 3, 3)).copy()
    for axis in order.lower():
        result = axis_rotations(axis, angles[axis]) @ result
    return result


def read_asf(path: str | Path) -> ASF:
    """Parse an ASF skeleton; problems are one-line InputErrors with the line number."""
    path = Path(path)
    lines = _read_lines(path, "ASF")

    def fail(number, problem):
        raise InputError(path, f"line {number}: {problem}")

    def numbers(parts, count, number, what):
        try:
            if len(parts) < count:
                raise ValueError
            return np.array([float(v) for v in parts[:count]])
        except ValueError:
            fail(number, f"{what} needs {count} number(s), got {' '.join(parts) or 'none'}")

    length_unit, angle = 1.0, "deg"
    root_order, root_axis = list(_ROOT_CHANNELS), "XYZ"
    root_position, root_orientation = np.zeros(3), np.zeros(3)
    bones: dict[str, Bone] = {}
    children: dict[str, list[str]] = {}
    parent: dict[str, str] = {}
    sections, section, bone, in_hierarchy = set(), None, None, False
    for number, raw in enumerate(lines, 1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.split()
        key = parts[0].lower()
        if line.startswith(":"):
            if bone is not None:
                fail(number, f"bone {bone.get('name', '?')!r} (begun on line {bone['line']}) has no 'end'")
            section = key
            sections.add(section)
            continue
        if section is None:
            raise InputError(path, "not an ASF file (no ':' section before line "
                                   f"{number}; an ASF starts with :version, :units, :root, ...)")
        if section == ":units":
            if key == "length":
                length_unit = float(numbers(parts[1:], 1, number, "length")[0])
                if length_unit <= 0:
                    fail(number, f"length unit must be positive, got {length_unit}")
            elif key == "angle":
                if len(parts) < 2 or parts[1].lower() not in _ANGLE_UNITS:
                    fail(number, f"angle unit must be deg or rad, got {' '.join(parts[1:]) or 'none'}")
                angle = _ANGLE_UNITS[parts[1].lower()]
        elif section == ":root":
            if key == "order":
                root_order = [p.upper() for p in parts[1:]]
                unknown = [p for p in root_order if p not in _ROOT_CHANNELS]
                if unknown or len(set(root_order)) != len(root_order):
                    fail(number, f"root order must list TX TY TZ RX RY RZ at most once each, got {' '.join(parts[1:])}")
            elif key == "axis":
                root_axis = _axis_order(parts[1:2], number, fail)
            elif key == "position":
                root_position = numbers(parts[1:], 3, number, "position")
            elif key == "orientation":
                root_orientation = numbers(parts[1:], 3, number, "orientation")
        elif section == ":bonedata":
            if key == "begin":
                if bone is not None:
                    fail(number, f"'begin' inside the bone begun on line {bone['line']}")
                bone = {"line": number}
            elif key == "end":
                if bone is None:
                    fail(number, "'end' without 'begin'")
                b = _finish_bone(path, bone)
                if b.name in bones or b.name == "root":
                    fail(bone["line"], f"bone name {b.name!r} appears twice")
                bones[b.name] = b
                bone = None
            elif bone is None:
                fail(number, f"{parts[0]!r} outside a begin/end bone block")
            elif key == "name":
                if len(parts) < 2:
                    fail(number, "name without a name")
                bone["name"] = parts[1]
            elif key == "direction":
                bone["direction"] = numbers(parts[1:], 3, number, "direction")
            elif key == "length":
                bone["length"] = float(numbers(parts[1:], 1, number, "length")[0])
            elif key == "axis":
                bone["axis"] = numbers(parts[1:], 3, number, "axis")
                bone["axis_order"] = _axis_order(parts[4:5], number, fail)
            elif key == "dof":
                dof = [p.lower() for p in parts[1:]]
                for d in dof:
                    if d in ("tx", "ty", "tz", "l"):
                        fail(number, f"dof {d!r} (bone translation or stretch) is not supported; only rx ry rz")
                    if d not in ("rx", "ry", "rz"):
                        fail(number, f"unknown dof {d!r}")
                if len(set(dof)) != len(dof):
                    fail(number, f"a dof is listed twice in {' '.join(parts[1:])}")
                bone["dof"] = dof
        elif section == ":hierarchy":
            if key == "begin":
                in_hierarchy = True
            elif key == "end":
                in_hierarchy = False
            elif in_hierarchy:
                head, rest = parts[0], parts[1:]
                if head != "root" and head not in bones:
                    fail(number, f"{head!r} in the hierarchy is not a bone of the :bonedata")
                for child in rest:
                    if child not in bones:
                        fail(number, f"{child!r} in the hierarchy is not a bone of the :bonedata")
                    if child in parent:
                        fail(number, f"bone {child!r} has two parents ({parent[child]!r} and {head!r})")
                    parent[child] = head
                children.setdefault(head, []).extend(rest)
    if bone is not None:
        raise InputError(path, f"bone begun on line {bone['line']} has no 'end' (truncated file?)")
    for needed in (":root", ":bonedata", ":hierarchy"):
        if needed not in sections:
            raise InputError(path, f"no {needed} section (truncated file, or not an ASF?)")
    if not bones:
        raise InputError(path, "the :bonedata section has no bones")
    order, stack = [], list(reversed(children.get("root", [])))
    while stack:
        name = stack.pop()
        if name in order:
            raise InputError(path, f"the hierarchy has a cycle through bone {name!r}")
        order.append(name)
        stack.extend(reversed(children.get(name, [])))
    unreached = [b for b in bones if b not in order]
    if unreached:
        raise InputError(path, f"bone(s) {', '.join(unreached[:5])} are not connected to root in the :hierarchy")
    return ASF(path, length_unit, angle, root_order, root_axis, root_position, root_orientation, bones, order,
               parent)


def _axis_order(parts, number, fail) -> str:
    order = parts[0].upper() if parts else "XYZ"
    if sorted(order) != ["X", "Y", "Z"]:
        fail(number, f"axis order must be a permutation of XYZ, got {order!r}")
    return order


def _finish_bone(path, bone: dict) -> Bone:
    for needed in ("name", "direction", "length"):
        if needed not in bone:
            raise InputError(path, f"line {bone['line']}: bone {bone.get('name', '?')!r} has no {needed}")
    direction = bone["direction"]
    norm = float(np.linalg.norm(direction))
    if bone["length"] < 0:
        raise InputError(path, f"line {bone['line']}: bone {bone['name']!r} has a negative length")
    if norm == 0 and bone["length"] > 0:
        raise InputError(path, f"line {bone['line']}: bone {bone['name']!r} has direction 0 0 0")
    # Acclaim directions are unit vectors; a sloppily written one keeps its meaning
    return Bone(bone["name"], direction / norm if norm > 0 else direction, float(bone["length"]),
                bone.get("axis", np.zeros(3)), bone.get("axis_order", "XYZ"), bone.get("dof", []), bone["line"])


def _read_lines(path: Path, kind: str) -> list[str]:
    try:
        return path.read_text(encoding="utf-8-sig", errors="strict").splitlines()
    except FileNotFoundError:
        raise InputError(path, "no such file")
    except IsADirectoryError:
        raise InputError(path, f"is a directory, expected an {kind} file")
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(path, f"unreadable {kind} file ({type(e).__name__})")


def read_amc(path: str | Path, asf: ASF) -> tuple[dict[str, np.ndarray], int, str]:
    """``({bone: (T, dof values)}, T, angle unit)`` of an AMC file for skeleton ``asf``.

    Every frame must give every bone that has ``dof`` (and the root), with as many
    values as its ``dof`` (root: ``order``); frame numbers must count up by one.
    """
    path = Path(path)
    lines = _read_lines(path, "AMC")
    widths = {"root": len(asf.root_order)}
    widths.update({name: len(b.dof) for name, b in asf.bones.items() if b.dof})
    values: dict[str, list] = {name: [] for name in widths}
    angle, frames, previous, seen, seen_line = asf.angle, 0, None, set(), 0

    def close_frame():
        if previous is not None and len(seen) != len(widths):
            missing = [n for n in widths if n not in seen]
            raise InputError(path, f"line {seen_line}: frame {previous} gives no {', '.join(missing[:5])}")

    for number, raw in enumerate(lines, 1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        if line.startswith(":"):
            if frames:
                raise InputError(path, f"line {number}: header {line.split()[0]!r} after the first frame")
            word = line.split()[0].upper()
            if word in (":DEGREES", ":RADIANS"):
                angle = "deg" if word == ":DEGREES" else "rad"
            continue
        parts = line.split()
        if len(parts) == 1 and parts[0].lstrip("-").isdigit():
            close_frame()
            frame = int(parts[0])
            if previous is not None and frame != previous + 1:
                raise InputError(path, f"line {number}: frame {frame} follows frame {previous} (frames must "
                                       "count up by one)")
            previous, seen, seen_line = frame, set(), number
            frames += 1
            continue
        name = parts[0]
        if previous is None:
            raise InputError(path, f"line {number}: values for {name!r} before the first frame number")
        if name not in widths:
            if name in asf.bones:
                raise InputError(path, f"line {number}: bone {name!r} has no dof in {asf.path.name} but "
                                       "values here")
            raise InputError(path, f"line {number}: bone {name!r} is not in the skeleton {asf.path.name}")
        if name in seen:
            raise InputError(path, f"line {number}: bone {name!r} appears twice in frame {previous}")
        if len(parts) - 1 != widths[name]:
            what = "order" if name == "root" else "dof"
            spec = asf.root_order if name == "root" else asf.bones[name].dof
            raise InputError(path, f"line {number}: {name!r} has {len(parts) - 1} values, its {what} "
                                   f"({' '.join(spec)}) needs {widths[name]}")
        try:
            row = [float(v) for v in parts[1:]]
        except ValueError:
            bad = next(v for v in parts[1:] if not _is_number(v))
            raise InputError(path, f"line {number}: {bad!r} is not a number")
        if not np.isfinite(row).all():
            raise InputError(path, f"line {number}: NaN or inf value")
        values[name].append(row)
        seen.add(name)
        seen_line = number
    close_frame()
    if frames == 0:
        raise InputError(path, "no frames (an AMC lists a frame number, then one line per bone)")
    return {k: np.array(v, dtype=np.float64).reshape(frames, widths[k]) for k, v in values.items()}, frames, angle


def _is_number(text: str) -> bool:
    try:
        float(text)
        return True
    except ValueError:
        return False


def _frame_rotation(order: str, angles_xyz, unit: str) -> np.ndarray:
    """``C`` (3, 3) of an ``axis`` / ``orientation``: angles about x, y, z applied in ``order``."""
    return ordered_rotation(order, {a: _angles([v], unit) for a, v in zip("xyz", angles_xyz)})[0]


def asf_amc_skeleton_motion(asf: ASF, values: dict[str, np.ndarray], frames: int, angle: str, fps: float,
                            fps_source: str) -> SkeletonMotion:
    """Forward kinematics (module docstring) of AMC ``values`` on ``asf``, in file units
    (before ``:units length``) and axes. Joint ``root`` is the root; every other joint is
    the **end** of the bone of its name."""
    names = ["root"] + asf.order
    index = {n: i for i, n in enumerate(names)}
    count = len(names)
    positions = np.empty((frames, count, 3))
    rotations = np.empty((frames, count, 3, 3))
    rest = np.zeros((count, 3))
    bone_vectors = np.zeros((count, 3))

    root = values["root"]
    translation = np.tile(asf.root_position, (frames, 1))
    root_angles = {}
    for k, channel in enumerate(asf.root_order):
        if channel[0] == "T":
            translation[:, "XYZ".index(channel[1])] = root[:, k]
        else:
            root_angles[channel[1].lower()] = _angles(root[:, k], angle)
    rotation_order = "".join(c[1] for c in asf.root_order if c[0] == "R")
    motion_rotation = ordered_rotation(rotation_order, root_angles) if rotation_order else np.eye(3)[None]
    frame_c = _frame_rotation(asf.root_axis, asf.root_orientation, asf.angle)
    rotations[:, 0] = frame_c @ motion_rotation @ frame_c.T
    positions[:, 0] = translation

    for name in asf.order:
        bone = asf.bones[name]
        j, p = index[name], index[asf.parent[name]]
        frame_c = _frame_rotation(bone.axis_order, bone.axis, asf.angle)
        if bone.dof:
            dof_angles = {d[1]: _angles(values[name][:, k], angle) for k, d in enumerate(bone.dof)}
            local = frame_c @ ordered_rotation("".join(d[1] for d in bone.dof), dof_angles) @ frame_c.T
            rotations[:, j] = rotations[:, p] @ local
        else:
            rotations[:, j] = rotations[:, p]
        bone_vectors[j] = bone.direction * bone.length
        positions[:, j] = positions[:, p] + rotations[:, j] @ bone_vectors[j]
        rest[j] = rest[p] + bone_vectors[j]
    parents = [-1] + [index[asf.parent[n]] for n in asf.order]
    return SkeletonMotion(names, parents, positions, rotations, bone_vectors, {}, rest, fps, fps_source)


def find_skeleton(amc: Path) -> Path:
    """The ASF beside an AMC: ``NAME.asf``, else CMU's ``SUBJECT.asf`` for ``SUBJECT_TRIAL.amc``,
    else the only ``.asf`` in the folder."""
    candidates = [amc.with_suffix(".asf"), amc.parent / f"{amc.stem.split('_')[0]}.asf"]
    for candidate in candidates:
        for variant in (candidate, candidate.with_suffix(".ASF")):
            if variant.is_file():
                return variant
    beside = sorted({p for p in amc.parent.iterdir() if p.suffix.lower() == ".asf" and p.is_file()})
    if len(beside) == 1:
        return beside[0]
    looked = " or ".join(sorted({c.name for c in candidates}))
    found = f"; the folder has {len(beside)} .asf files" if beside else ""
    raise InputError(amc, f"no ASF skeleton beside it (looked for {looked}{found}); give --skeleton FILE.asf")


def import_asf_amc(path: str | Path, *, skeleton: str | Path | None = None, fps: float | None = None,
                   units: str | None = None, up: str | None = None, joint_map=None,
                   resample: float | None = None) -> MotionSet:
    """An AMC file, or every ``.amc`` below a folder, with its ASF skeleton, as world
    ``joints_3d`` (H36M-17, metres, Z up); one sequence per AMC, named after it.

    Args:
        skeleton: the ASF file (default: :func:`find_skeleton` beside each AMC).
        fps: the capture rate (default :data:`CMU_FPS`; AMC files record none).
        units: the base length unit after ``:units length`` (``in`` for CMU; default:
            detected from the skeleton's size).
        up: the file's up axis, ``y`` (default, as in CMU) or ``z``.
        joint_map: a ``--joint-map`` file (or parsed ``{h36m_joint: spec}``).
        resample: frame rate to resample to.
    """
    from .joint_map import load_joint_map

    path = Path(path)
    if path.suffix.lower() == ".asf":
        raise InputError(path, "an ASF file is the skeleton only: give the .amc motion (its .asf is found "
                               "beside it, or pass --skeleton)")
    units, up = check_units(units, path), check_up(up, path)
    if fps is not None and not (np.isfinite(fps) and fps > 0):
        raise InputError(path, f"--fps must be positive, got {fps}")
    rate = float(fps) if fps is not None else CMU_FPS
    fps_source = "--fps" if fps is not None else f"CMU default {CMU_FPS:g} fps (AMC files record no rate)"
    user_map = load_joint_map(joint_map) if isinstance(joint_map, (str, Path)) else joint_map
    skeletons: dict[Path, ASF] = {}
    items = []
    for amc in mocap_files(path, ".amc"):
        asf_path = Path(skeleton) if skeleton is not None else find_skeleton(amc)
        if asf_path not in skeletons:
            if not asf_path.is_file():
                raise InputError(asf_path, "no such ASF skeleton file")
            skeletons[asf_path] = read_asf(asf_path)
        asf = skeletons[asf_path]
        values, frames, angle = read_amc(amc, asf)
        motion = asf_amc_skeleton_motion(asf, values, frames, angle, rate, fps_source)
        motion.notes["skeleton_file"] = asf_path.name
        name = sequence_name(path, amc)
        joints, info = to_h36m_sequence(amc, name, motion, "asf", units=units, up=up, joint_map=user_map,
                                        length_scale=1.0 / asf.length_unit)
        items.append((name, joints, rate, info))
    return build_motion_set(path, "asf-amc", items, resample)
