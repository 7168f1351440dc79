"""BVH export of simulated motion, from the simulator's own joint angles.

The hierarchy is the MuJoCo model's body tree: one BVH joint per body, its ``OFFSET`` the
body's position in its parent's frame, an ``End Site`` on every leaf at the body's farthest
site (wrist, toe, head top). Each frame's local rotations come from forward kinematics of
that frame's ``qpos`` (``R_local = R_parent^T R_body``), so the file reproduces the simulated
body positions exactly, whatever the model's joint layout (hinges, balls, body quaternions).

The root translation is the simulated pelvis position, untouched: the floor stays where the
simulation had it (``z = 0`` becomes ``y = 0`` in the default Y-up file) for the whole clip.
PoseTriplet's original exporter re-grounded every frame, which flattened jumps; here a jump
stays a jump.

Conventions: rotations are written ``Zrotation Xrotation Yrotation`` (intrinsic, degrees), as
most BVH tools expect; lengths are scaled by ``scale`` (default centimetres); ``up="y"``
maps the world (x, y, z) with Z up to BVH (x, z, -y); ``up="z"`` keeps the world axes.

:func:`read_bvh` and :func:`bvh_joint_positions` read such a file back (enough of the format
for files with ``OFFSET``/``CHANNELS``/``End Site`` and 3 or 6 channels per joint), which the
tests use to check a round trip.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from ..errors import InputError
from ..store import atomic_path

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
    """Parse a BVH file (see the module docstring for the subset understood)."""
    path = Path(path)
    try:
        tokens = path.read_text().split()
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(path, f"unreadable BVH file ({type(e).__name__})")
    names, parents, offsets, channels, end_sites = [], [], [], [], {}
    stack: list[int] = []
    i = 0
    try:
        if tokens[0] != "HIERARCHY":
            raise InputError(path, "not a BVH file (no HIERARCHY)")
        i = 1
        pending_end = False
        while tokens[i] != "MOTION":
            tok = tokens[i]
            if tok in ("ROOT", "JOINT"):
                names.append(tokens[i + 1])
                parents.append(stack[-1] if stack else -1)
                i += 2
            elif tok == "End":
                pending_end = True
                i += 2
            elif tok == "{":
                stack.append(-2 if pending_end else len(names) - 1)
                i += 1
            elif tok == "}":
                stack.pop()
                pending_end = False
                i += 1
            elif tok == "OFFSET":
                value = np.array(tokens[i + 1:i + 4], dtype=float)
                if pending_end:
                    end_sites[stack[-2]] = value
                else:
                    offsets.append(value)
                i += 4
            elif tok == "CHANNELS":
                n = int(tokens[i + 1])
                channels.append(tokens[i + 2:i + 2 + n])
                i += 2 + n
            else:
                raise InputError(path, f"unexpected token {tok!r} in the hierarchy")
        frames = int(tokens[i + 2])
        frame_time = float(tokens[i + 5])
        width = sum(len(c) for c in channels)
        values = np.array(tokens[i + 6:], dtype=float)
    except (IndexError, ValueError):
        raise InputError(path, "truncated or malformed BVH file")
    if values.size != frames * width:
        raise InputError(path, f"BVH motion holds {values.size} values, expected {frames} x {width}")
    return BVH(names, parents, np.array(offsets), channels, end_sites, values.reshape(frames, width),
               frame_time)


def bvh_joint_positions(bvh: BVH) -> np.ndarray:
    """World positions ``(T, J, 3)`` of every BVH joint, in the file's axes and units."""
    T, J = len(bvh.motion), len(bvh.names)
    out = np.zeros((T, J, 3))
    rot = np.zeros((T, J, 3, 3))
    column = 0
    for j in range(J):
        chans = bvh.channels[j]
        values = bvh.motion[:, column:column + len(chans)]
        column += len(chans)
        pos_cols = [chans.index(c) for c in _POSITION_CHANNELS if c in chans]
        rot_names = [c for c in chans if c.endswith("rotation")]
        order = "".join(c[0] for c in rot_names)
        local = Rotation.from_euler(order, values[:, [chans.index(c) for c in rot_names]],
                                    degrees=True).as_matrix()
        p = bvh.parents[j]
        translation = values[:, pos_cols] if len(pos_cols) == 3 else np.broadcast_to(bvh.offsets[j], (T, 3))
        if p < 0:
            rot[:, j], out[:, j] = local, translation
        else:
            rot[:, j] = rot[:, p] @ local
            out[:, j] = out[:, p] + np.einsum("tij,j->ti", rot[:, p], bvh.offsets[j])
    return out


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
