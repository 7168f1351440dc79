"""BVH: export of simulated motion, and import of any BVH motion capture.

**Export** (:func:`write_bvh`, :func:`export_bvh`) is of simulated motion, from the
simulator's own joint angles. The hierarchy is the MuJoCo model's body tree: one BVH joint
per body, its ``OFFSET`` the body's position in its parent's frame, an ``End Site`` on every
leaf at the body's farthest site (wrist, toe, head top). Each frame's local rotations come
from forward kinematics of that frame's ``qpos`` (``R_local = R_parent^T R_body``), so the
file reproduces the simulated body positions exactly, whatever the model's joint layout
(hinges, balls, body quaternions).

The root translation is the simulated pelvis position, untouched: the floor stays where the
simulation had it (``z = 0`` becomes ``y = 0`` in the default Y-up file) for the whole clip.
PoseTriplet's original exporter re-grounded every frame, which flattened jumps; here a jump
stays a jump.

Conventions: rotations are written ``Zrotation Xrotation Yrotation`` (intrinsic, degrees), as
most BVH tools expect; lengths are scaled by ``scale`` (default centimetres); ``up="y"``
maps the world (x, y, z) with Z up to BVH (x, z, -y); ``up="z"`` keeps the world axes.

**Import** (:func:`import_bvh`, ``posetriplet import FILE.bvh --format bvh``):
:func:`read_bvh` parses any hierarchy (channel order and subset per joint, position channels
on any joint, ``End Site``\\ s), :func:`bvh_forward_kinematics` computes every joint, and
:mod:`.mocap` / :mod:`.joint_map` turn the skeleton into H36M-17 world joints (metres, Z up).
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from ..errors import InputError
from ..store import MotionSet, atomic_path
from .mocap import (SkeletonMotion, axis_rotations, build_motion_set, check_units, check_up, mocap_files,
                    sequence_name, to_h36m_sequence)

EULER_ORDER = "ZXY"
_ROTATION_CHANNELS = [f"{a}rotation" for a in EULER_ORDER]
_POSITION_CHANNELS = ["Xposition", "Yposition", "Zposition"]
_UP_AXES = {
    "y": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]),
    "z": np.eye(3),
}


@dataclass
class BVH:
    """A parsed BVH file: joints in file order, offsets, channels and motion."""

    names: list[str]
    parents: list[int]
    offsets: np.ndarray
    """``(J, 3)`` joint offsets in the parent's frame."""
    channels: list[list[str]]
    end_sites: dict[int, np.ndarray]
    """Joint index -> end-site offset, for leaves."""
    motion: np.ndarray
    """``(T, C)`` channel values per frame."""
    frame_time: float


def _body_tree(model):
    """Bodies below the world in depth-first order, with parent index into that order."""
    import mujoco

    children: dict[int, list[int]] = {}
    for b in range(1, model.nbody):
        children.setdefault(int(model.body_parentid[b]), []).append(b)
    order, parents = [], []

    def visit(body, parent_index):
        order.append(body)
        parents.append(parent_index)
        here = len(order) - 1
        for child in children.get(body, []):
            visit(child, here)

    for root in children.get(0, []):
        visit(root, -1)
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or f"body{b}" for b in order]
    return order, parents, names


def _end_site(model, body: int) -> np.ndarray:
    sites = [s for s in range(model.nsite) if model.site_bodyid[s] == body]
    if not sites:
        return np.zeros(3)
    pos = model.site_pos[sites]
    return pos[np.argmax(np.linalg.norm(pos, axis=1))].copy()


def write_bvh(path: str | Path, model, qpos: np.ndarray, fps: float, *, scale: float = 100.0,
              up: str = "y") -> Path:
    """Write the motion ``qpos`` ``(T, nq)`` of MuJoCo ``model`` as a BVH file, atomically."""
    import mujoco

    qpos = np.asarray(qpos, dtype=np.float64)
    if qpos.ndim != 2 or qpos.shape[1] != model.nq:
        raise InputError(path, f"qpos has shape {qpos.shape}, the model needs (T, {model.nq})")
    if len(qpos) == 0 or not np.isfinite(qpos).all():
        raise InputError(path, "qpos is empty or holds NaN/inf; nothing sane to export")
    if up not in _UP_AXES:
        raise InputError(path, f"unknown up axis {up!r}; use 'y' or 'z'")
    C = _UP_AXES[up]
    order, parents, names = _body_tree(model)
    children = {i: [j for j, p in enumerate(parents) if p == i] for i in range(len(order))}
    offsets = (model.body_pos[order] @ C.T) * scale

    data = mujoco.MjData(model)
    columns = []
    for q in qpos:
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        xmat = data.xmat[order].reshape(-1, 3, 3)
        local = np.empty_like(xmat)
        for i, p in enumerate(parents):
            local[i] = xmat[i] if p < 0 else xmat[p].T @ xmat[i]
        local = C @ local @ C.T
        euler = Rotation.from_matrix(local).as_euler(EULER_ORDER, degrees=True)
        row = []
        for i, p in enumerate(parents):
            if p < 0:
                row.extend(C @ data.xpos[order[i]] * scale)
            row.extend(euler[i])
        columns.append(row)
    motion = np.asarray(columns)

    lines = ["HIERARCHY"]

    def emit(i, depth):
        pad = "  " * depth
        kind = "ROOT" if parents[i] < 0 else "JOINT"
        lines.append(f"{pad}{kind} {names[i]}")
        lines.append(f"{pad}{{")
        offset = np.zeros(3) if parents[i] < 0 else offsets[i]
        lines.append(f"{pad}  OFFSET {' '.join(f'{v:.6f}' for v in offset)}")
        chans = (_POSITION_CHANNELS if parents[i] < 0 else []) + _ROTATION_CHANNELS
        lines.append(f"{pad}  CHANNELS {len(chans)} {' '.join(chans)}")
        for c in children[i]:
            emit(c, depth + 1)
        if not children[i]:
            end = C @ _end_site(model, order[i]) * scale
            lines.extend([f"{pad}  End Site", f"{pad}  {{",
                          f"{pad}    OFFSET {' '.join(f'{v:.6f}' for v in end)}", f"{pad}  }}"])
        lines.append(f"{pad}}}")

    roots = [i for i, p in enumerate(parents) if p < 0]
    if len(roots) != 1:
        raise InputError(path, f"the model has {len(roots)} root bodies; BVH needs exactly one")
    emit(roots[0], 0)
    lines += ["MOTION", f"Frames: {len(motion)}", f"Frame Time: {1.0 / fps:.8f}"]
    lines += [" ".join(f"{v:.6f}" for v in row) for row in motion]
    path = Path(path)
    with atomic_path(path) as tmp:
        tmp.write_text("\n".join(lines) + "\n")
    return path


def read_bvh(path: str | Path) -> BVH:
    """Parse a BVH file: any number of joints, any channel order and subset per joint
    (position channels included), ``End Site``\\ s, one root. Every problem is a one-line
    :class:`InputError` naming the file and, where there is one, the line."""
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8-sig").splitlines()
    except FileNotFoundError:
        raise InputError(path, "no such file")
    except IsADirectoryError:
        raise InputError(path, "is a directory, expected a .bvh file")
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(path, f"unreadable BVH file ({type(e).__name__})")
    first = next((i for i, line in enumerate(lines) if line.strip()), None)
    if first is None or lines[first].split()[0].upper() != "HIERARCHY":
        raise InputError(path, "not a BVH file (it does not start with HIERARCHY)")
    motion_at = next((i for i, line in enumerate(lines) if [t.upper() for t in line.split()[:1]] == ["MOTION"]), None)
    if motion_at is None:
        raise InputError(path, "no MOTION section (truncated file?)")
    names, parents, offsets, channels, end_sites = _parse_hierarchy(path, lines, first, motion_at)
    motion, frame_time = _parse_motion(path, lines, motion_at, sum(len(c) for c in channels))
    return BVH(names, parents, np.array(offsets).reshape(-1, 3), channels, end_sites, motion, frame_time)


_CHANNELS = {f"{axis}{kind}": f"{axis.upper()}{kind}" for axis in "xyz" for kind in ("position", "rotation")}
_END = "end site"


def _parse_hierarchy(path, lines, first, motion_at):
    tokens = [(tok, number + 1) for number in range(first + 1, motion_at)
              for tok in lines[number].replace("{", " { ").replace("}", " } ").split()]
    names, parents, offsets, channels, end_sites = [], [], [], [], {}
    stack: list = []  # joint indices, and (_END, joint) for an open End Site
    pending = None
    k = 0

    def fail(line, problem):
        raise InputError(path, f"line {line}: {problem}")

    def number_tokens(start, count, line, what):
        values = [t for t, _ in tokens[start:start + count]]
        try:
            if len(values) < count:
                raise ValueError
            return [float(v) for v in values]
        except ValueError:
            fail(line, f"{what} needs {count} numbers, got {' '.join(values[:count]) or 'none'}")

    while k < len(tokens):
        tok, line = tokens[k]
        word = tok.upper()
        if pending is not None and tok != "{":
            fail(line, f"expected '{{' after {'End Site' if isinstance(pending, tuple) else names[pending]!r}, "
                       f"got {tok!r}")
        if word in ("ROOT", "JOINT"):
            if word == "ROOT" and names:
                fail(line, "a second ROOT: only one skeleton per file is read")
            if word == "JOINT" and (not stack or isinstance(stack[-1], tuple)):
                fail(line, "JOINT outside a ROOT or JOINT block")
            if k + 1 >= len(tokens) or tokens[k + 1][0] in "{}":
                fail(line, f"{tok} without a name")
            name = tokens[k + 1][0]
            if name in names:
                fail(line, f"joint name {name!r} appears twice")
            names.append(name)
            parents.append(stack[-1] if stack else -1)
            offsets.append(None)
            channels.append([])
            pending = len(names) - 1
            k += 2
        elif word == "END":
            if k + 1 >= len(tokens) or tokens[k + 1][0].upper() != "SITE":
                fail(line, "'End' must be followed by 'Site'")
            if not stack or isinstance(stack[-1], tuple):
                fail(line, "End Site outside a joint")
            if stack[-1] in end_sites:
                fail(line, f"joint {names[stack[-1]]!r} has two End Sites")
            pending = (_END, stack[-1])
            k += 2
        elif tok == "{":
            if pending is None:
                fail(line, "unexpected '{'")
            stack.append(pending)
            pending = None
            k += 1
        elif tok == "}":
            if not stack:
                fail(line, "unbalanced '}'")
            top = stack.pop()
            if isinstance(top, tuple) and top[1] not in end_sites:
                fail(line, f"End Site of {names[top[1]]!r} has no OFFSET")
            if not isinstance(top, tuple) and offsets[top] is None:
                fail(line, f"joint {names[top]!r} has no OFFSET")
            k += 1
            if not stack and k < len(tokens):
                fail(tokens[k][1], f"{tokens[k][0]!r} after the root joint's closing '}}'")
        elif word == "OFFSET":
            if not stack:
                fail(line, "OFFSET outside a joint")
            value = np.array(number_tokens(k + 1, 3, line, "OFFSET"))
            top = stack[-1]
            if isinstance(top, tuple):
                end_sites[top[1]] = value
            elif offsets[top] is not None:
                fail(line, f"joint {names[top]!r} has two OFFSETs")
            else:
                offsets[top] = value
            k += 4
        elif word == "CHANNELS":
            if not stack or isinstance(stack[-1], tuple):
                fail(line, "CHANNELS outside a joint (an End Site has none)")
            if channels[stack[-1]]:
                fail(line, f"joint {names[stack[-1]]!r} has two CHANNELS lines")
            try:
                count = int(tokens[k + 1][0])
                if count < 0:
                    raise ValueError
            except (IndexError, ValueError):
                fail(line, "CHANNELS needs a channel count")
            listed = [t for t, _ in tokens[k + 2:k + 2 + count]]
            known = [_CHANNELS.get(t.lower()) for t in listed]
            if None in known or len(listed) < count:
                valid = known.index(None) if None in known else len(known)
                if valid < len(listed) and listed[valid].upper() not in ("JOINT", "END", "OFFSET", "}"):
                    fail(line, f"unknown channel {listed[valid]!r} (channels are X/Y/Z position/rotation)")
                fail(line, f"CHANNELS {count} lists {valid} channel(s)")
            following = tokens[k + 2 + count][0] if k + 2 + count < len(tokens) else ""
            if following.lower() in _CHANNELS:
                fail(line, f"CHANNELS {count} lists more than {count} channels")
            if len(set(known)) != len(known):
                fail(line, f"a channel is listed twice in {' '.join(listed)}")
            channels[stack[-1]] = known
            k += 2 + count
        else:
            fail(line, f"unexpected {tok!r} in the hierarchy")
    if pending is not None or stack:
        raise InputError(path, "the hierarchy is not closed (a '}' is missing before MOTION)")
    if not names:
        raise InputError(path, "the hierarchy has no ROOT joint")
    return names, parents, offsets, channels, end_sites


def _parse_motion(path, lines, motion_at, width):
    header = [(number + 1, lines[number].strip()) for number in range(motion_at + 1, len(lines))
              if lines[number].strip()]
    if len(header) < 2:
        raise InputError(path, "the MOTION section has no 'Frames:' and 'Frame Time:' lines (truncated file?)")
    (frames_line, frames_text), (time_line, time_text) = header[:2]
    frames_match = re.fullmatch(r"frames\s*:\s*(\S+)", frames_text, re.IGNORECASE)
    time_match = re.fullmatch(r"frame\s+time\s*:\s*(\S+)", time_text, re.IGNORECASE)
    try:
        if frames_match is None:
            raise ValueError
        frames = int(frames_match.group(1))
        if frames < 0:
            raise ValueError
    except ValueError:
        raise InputError(path, f"line {frames_line}: expected 'Frames: <count>', got {frames_text[:40]!r}")
    try:
        if time_match is None:
            raise ValueError
        frame_time = float(time_match.group(1))
        if not (np.isfinite(frame_time) and frame_time > 0):
            raise ValueError
    except ValueError:
        raise InputError(path, f"line {time_line}: expected 'Frame Time: <seconds>' with a positive time, "
                               f"got {time_text[:40]!r}")
    rows = header[2:]
    if frames == 0:
        raise InputError(path, "the MOTION section has 0 frames")
    if width == 0:
        raise InputError(path, "the hierarchy has no channels: nothing moves")
    if len(rows) != frames:
        problem = "truncated file?" if len(rows) < frames else "more lines of values than frames"
        raise InputError(path, f"MOTION declares {frames} frames but holds {len(rows)} lines of values ({problem})")
    split = [text.split() for _, text in rows]
    for (number, _), values in zip(rows, split):
        if len(values) != width:
            raise InputError(path, f"line {number}: {len(values)} values, the hierarchy has {width} channels")
    try:
        motion = np.array([v for values in split for v in values], dtype=np.float64).reshape(frames, width)
    except ValueError:
        for (number, _), values in zip(rows, split):
            for v in values:
                try:
                    float(v)
                except ValueError:
                    raise InputError(path, f"line {number}: {v!r} is not a number")
        raise
    bad = ~np.isfinite(motion).all(axis=1)
    if bad.any():
        raise InputError(path, f"line {rows[int(np.flatnonzero(bad)[0])][0]}: NaN or inf value")
    return motion, frame_time


def bvh_forward_kinematics(bvh: BVH) -> tuple[np.ndarray, np.ndarray]:
    """Positions ``(T, J, 3)`` and global rotations ``(T, J, 3, 3)`` of every joint, in the
    file's axes and units.

    A joint's local rotation is the product of its rotation channels in the order listed,
    ``R = R_c1 R_c2 R_c3`` (degrees, right-handed, column vectors); its local translation
    is its ``OFFSET``, with any position channel replacing that component (so a root's
    position channels are its position). Then ``R_j = R_parent R_local`` and
    ``p_j = p_parent + R_parent t_local``.
    """
    T, count = len(bvh.motion), len(bvh.names)
    positions = np.empty((T, count, 3))
    rotations = np.empty((T, count, 3, 3))
    column = 0
    for j in range(count):
        chans = bvh.channels[j]
        values = bvh.motion[:, column:column + len(chans)]
        column += len(chans)
        local = np.broadcast_to(np.eye(3), (T, 3, 3)).copy()
        translation = np.tile(np.asarray(bvh.offsets[j], dtype=np.float64), (T, 1))
        for k, channel in enumerate(chans):
            axis = channel[0].lower()
            if channel.endswith("rotation"):
                local = local @ axis_rotations(axis, np.deg2rad(values[:, k]))
            else:
                translation[:, "xyz".index(axis)] = values[:, k]
        p = bvh.parents[j]
        if p < 0:
            rotations[:, j], positions[:, j] = local, translation
        else:
            rotations[:, j] = rotations[:, p] @ local
            positions[:, j] = positions[:, p] + np.einsum("tij,tj->ti", rotations[:, p], translation)
    return positions, rotations


def bvh_joint_positions(bvh: BVH) -> np.ndarray:
    """World positions ``(T, J, 3)`` of every BVH joint, in the file's axes and units."""
    return bvh_forward_kinematics(bvh)[0]


def bvh_frame_rate(frame_time: float) -> float:
    """``1 / frame_time``, snapped to the nearest integer when within 0.01 % of it (files
    write 1/30 s as 0.033333)."""
    fps = 1.0 / frame_time
    return float(round(fps)) if round(fps) > 0 and abs(fps - round(fps)) < 1e-4 * fps else fps


def bvh_skeleton_motion(bvh: BVH) -> SkeletonMotion:
    """The parsed file as a :class:`~posetriplet.formats.mocap.SkeletonMotion`."""
    positions, rotations = bvh_forward_kinematics(bvh)
    offsets = np.asarray(bvh.offsets, dtype=np.float64)
    rest = np.zeros_like(offsets)
    for j, p in enumerate(bvh.parents):
        if p >= 0:
            rest[j] = rest[p] + offsets[j]
    extend = offsets.copy()
    extend[[j for j, p in enumerate(bvh.parents) if p < 0]] = 0.0
    return SkeletonMotion(list(bvh.names), list(bvh.parents), positions, rotations, extend, dict(bvh.end_sites),
                          rest, bvh_frame_rate(bvh.frame_time), f"Frame Time {bvh.frame_time:g} s")


def import_bvh(path: str | Path, *, units: str | None = None, up: str | None = None, joint_map=None,
               resample: float | None = None) -> MotionSet:
    """A BVH file, or every ``.bvh`` below a folder, as world ``joints_3d`` (H36M-17,
    metres, Z up): one sequence per file, named after it (its path below the folder).

    Args:
        units: the file's length unit (``m``, ``cm``, ``mm``, ``in``); default: detected
            from the skeleton's size (:func:`~posetriplet.formats.mocap.detect_units`).
        up: the file's up axis, ``y`` (default, as BVH files usually are) or ``z``.
        joint_map: a ``--joint-map`` file (or a parsed ``{h36m_joint: spec}``) naming the
            source joint of H36M joints the built-in conventions do not find.
        resample: frame rate to resample to (default: keep the file's ``Frame Time``).
    """
    from .joint_map import load_joint_map

    path = Path(path)
    units, up = check_units(units, path), check_up(up, path)
    user_map = load_joint_map(joint_map) if isinstance(joint_map, (str, Path)) else joint_map
    items = []
    for file in mocap_files(path, ".bvh"):
        motion = bvh_skeleton_motion(read_bvh(file))
        name = sequence_name(path, file)
        joints, info = to_h36m_sequence(file, name, motion, "bvh", units=units, up=up, joint_map=user_map)
        items.append((name, joints, motion.fps, info))
    return build_motion_set(path, "bvh", items, resample)


def export_bvh(motion, path: str | Path, *, scale: float = 100.0, up: str = "y") -> Path:
    """Write a simulated motion store's sequences as BVH: one file per sequence in the folder
    ``path`` (``NAME.bvh``), or the single file ``path`` when it ends in ``.bvh`` and the store
    holds one sequence. The humanoid is rebuilt from the store's attributes (``imitate`` writes
    them), so the bones are the simulated ones."""
    from ..imitator.imitate import humanoid_from_attrs

    path = Path(path)
    if "qpos" not in motion.frames:
        raise InputError(path, "the store has no qpos (only simulated motion can be written as BVH)")
    humanoid = humanoid_from_attrs(motion.attrs, str(path))
    fps = motion.sequence_fps()
    if path.suffix == ".bvh":
        if len(motion) != 1:
            raise InputError(path, f"the store holds {len(motion)} sequences; give a folder, not a .bvh file")
        return write_bvh(path, humanoid.model, motion.frames["qpos"], float(fps[0]), scale=scale, up=up)
    with atomic_path(path) as tmp:
        tmp.mkdir(parents=True)
        for i, qpos in enumerate(motion.split("qpos")):
            safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in motion.names[i])
            write_bvh(tmp / f"{safe}.bvh", humanoid.model, qpos, float(fps[i]), scale=scale, up=up)
    return path
