"""Hand-written mocap files for the importer and CLI tests: a LAFAN1-named BVH skeleton and a
CMU-named ASF skeleton, both Y up, metres in the tables below, written in any unit."""

from __future__ import annotations

import numpy as np

INCH = 0.0254

#: (name, parent, offset in metres (x left, y up, z forward), channels); children follow parents.
LAFAN_JOINTS = [
    ("Hips", None, (0, 0, 0), "Xposition Yposition Zposition Zrotation Yrotation Xrotation"),
    ("LeftUpLeg", "Hips", (0.1, -0.05, 0), "Zrotation Yrotation Xrotation"),
    ("LeftLeg", "LeftUpLeg", (0, -0.42, 0), "Zrotation Yrotation Xrotation"),
    ("LeftFoot", "LeftLeg", (0, -0.42, 0), "Zrotation Yrotation Xrotation"),
    ("LeftToe", "LeftFoot", (0, -0.05, 0.12), "Zrotation Yrotation Xrotation"),
    ("RightUpLeg", "Hips", (-0.1, -0.05, 0), "Zrotation Yrotation Xrotation"),
    ("RightLeg", "RightUpLeg", (0, -0.42, 0), "Zrotation Yrotation Xrotation"),
    ("RightFoot", "RightLeg", (0, -0.42, 0), "Zrotation Yrotation Xrotation"),
    ("RightToe", "RightFoot", (0, -0.05, 0.12), "Zrotation Yrotation Xrotation"),
    ("Spine", "Hips", (0, 0.1, 0), "Zrotation Yrotation Xrotation"),
    ("Spine1", "Spine", (0, 0.12, 0), "Zrotation Yrotation Xrotation"),
    ("Spine2", "Spine1", (0, 0.12, 0), "Zrotation Yrotation Xrotation"),
    ("Neck", "Spine2", (0, 0.15, 0), "Zrotation Yrotation Xrotation"),
    ("Head", "Neck", (0, 0.1, 0), "Zrotation Yrotation Xrotation"),
    ("LeftShoulder", "Spine2", (0.05, 0.12, 0), "Zrotation Yrotation Xrotation"),
    ("LeftArm", "LeftShoulder", (0.12, 0, 0), "Zrotation Yrotation Xrotation"),
    ("LeftForeArm", "LeftArm", (0.28, 0, 0), "Zrotation Yrotation Xrotation"),
    ("LeftHand", "LeftForeArm", (0.25, 0, 0), "Zrotation Yrotation Xrotation"),
    ("RightShoulder", "Spine2", (-0.05, 0.12, 0), "Zrotation Yrotation Xrotation"),
    ("RightArm", "RightShoulder", (-0.12, 0, 0), "Zrotation Yrotation Xrotation"),
    ("RightForeArm", "RightArm", (-0.28, 0, 0), "Zrotation Yrotation Xrotation"),
    ("RightHand", "RightForeArm", (-0.25, 0, 0), "Zrotation Yrotation Xrotation"),
]
#: End Site offsets (metres) of leaf joints.
LAFAN_END_SITES = {"LeftToe": (0, 0, 0.05), "RightToe": (0, 0, 0.05), "Head": (0, 0.15, 0),
                   "LeftHand": (0.08, 0, 0), "RightHand": (-0.08, 0, 0)}


def bvh_text(joints, motion, *, scale=1.0, frame_time=1 / 30, end_sites=None, rename=None) -> str:
    """A BVH file of ``joints`` (the table format above) with ``motion`` rows (values in the
    channel order, positions in metres), lengths times ``scale``."""
    end_sites = LAFAN_END_SITES if end_sites is None else end_sites
    rename = rename or {}
    children = {}
    for name, parent, _, _ in joints:
        children.setdefault(parent, []).append(name)
    table = {name: (offset, channels) for name, _, offset, channels in joints}
    lines = ["HIERARCHY"]

    def emit(name, depth):
        pad = "\t" * depth
        offset, channels = table[name]
        lines.append(f"{pad}{'ROOT' if depth == 0 else 'JOINT'} {rename.get(name, name)}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}\tOFFSET " + " ".join(f"{scale * v:.6f}" for v in offset))
        lines.append(f"{pad}\tCHANNELS {len(channels.split())} {channels}")
        for child in children.get(name, []):
            emit(child, depth + 1)
        if name in end_sites:
            lines.extend([f"{pad}\tEnd Site", f"{pad}\t{{",
                          f"{pad}\t\tOFFSET " + " ".join(f"{scale * v:.6f}" for v in end_sites[name]), f"{pad}\t}}"])
        lines.append(f"{pad}}}")

    emit(children[None][0], 0)
    motion = np.array(motion, dtype=np.float64).copy()
    column = 0
    for _, _, _, channels in joints:  # positions scale with the lengths, angles do not
        for channel in channels.split():
            if channel.endswith("position"):
                motion[:, column] *= scale
            column += 1
    lines += ["MOTION", f"Frames: {len(motion)}", f"Frame Time: {frame_time:.6f}"]
    lines += [" ".join(f"{v:.6f}" for v in row) for row in motion]
    return "\n".join(lines) + "\n"


def channel_count(joints) -> int:
    return sum(len(c.split()) for *_, c in joints)


def random_motion(joints, frames=5, seed=0, root=(0.0, 0.95, 0.0)) -> np.ndarray:
    """Random angles (+-60 degrees), the root near ``root`` metres, non-root position
    channels at the joint's offset plus a little."""
    rng = np.random.default_rng(seed)
    rows = np.zeros((frames, channel_count(joints)))
    column = 0
    for name, parent, offset, channels in joints:
        for channel in channels.split():
            axis = "XYZ".index(channel[0].upper())
            if channel.endswith("rotation"):
                rows[:, column] = rng.uniform(-60, 60, frames)
            elif parent is None:
                rows[:, column] = root[axis] + rng.uniform(-0.2, 0.2, frames)
            else:
                rows[:, column] = offset[axis] + rng.uniform(-0.02, 0.02, frames)
            column += 1
    return rows


# --- ASF/AMC ---------------------------------------------------------------------------

#: (name, parent, direction, length in metres, axis "ax ay az ORDER", dof)
CMU_BONES = [
    ("lhipjoint", "root", (1, 0, 0), 0.1, "0 0 0 XYZ", ""),
    ("lfemur", "lhipjoint", (0, -1, 0), 0.4, "90 0 90 XYZ", "rx ry rz"),
    ("ltibia", "lfemur", (0, -1, 0), 0.4, "0 0 0 XYZ", "rx"),
    ("lfoot", "ltibia", (0, 0, 1), 0.1, "0 0 0 XYZ", "rx rz"),
    ("rhipjoint", "root", (-1, 0, 0), 0.1, "0 0 0 XYZ", ""),
    ("rfemur", "rhipjoint", (0, -1, 0), 0.4, "90 0 90 ZYX", "rx ry rz"),
    ("rtibia", "rfemur", (0, -1, 0), 0.4, "0 0 0 XYZ", "rx"),
    ("rfoot", "rtibia", (0, 0, 1), 0.1, "0 0 0 XYZ", "rx rz"),
    ("lowerback", "root", (0, 1, 0), 0.1, "0 0 0 XYZ", "rx ry rz"),
    ("upperback", "lowerback", (0, 1, 0), 0.1, "0 0 0 XYZ", "rx ry rz"),
    ("thorax", "upperback", (0, 1, 0), 0.1, "0 0 0 XYZ", "rx ry rz"),
    ("lowerneck", "thorax", (0, 1, 0), 0.05, "0 0 0 XYZ", "rx ry rz"),
    ("upperneck", "lowerneck", (0, 1, 0), 0.05, "0 0 0 XYZ", "rx ry rz"),
    ("head", "upperneck", (0, 1, 0), 0.12, "0 0 0 XYZ", "rx ry rz"),
    ("lclavicle", "thorax", (1, 0, 0), 0.15, "0 0 0 XYZ", "ry rz"),
    ("lhumerus", "lclavicle", (1, 0, 0), 0.3, "0 0 -90 XYZ", "rx ry rz"),
    ("lradius", "lhumerus", (1, 0, 0), 0.25, "0 0 -90 XYZ", "rx"),
    ("rclavicle", "thorax", (-1, 0, 0), 0.15, "0 0 0 XYZ", "ry rz"),
    ("rhumerus", "rclavicle", (-1, 0, 0), 0.3, "0 0 90 XYZ", "rx ry rz"),
    ("rradius", "rhumerus", (-1, 0, 0), 0.25, "0 0 90 XYZ", "rx"),
]


def asf_text(bones=CMU_BONES, *, length_unit=0.45, angle="deg", root_order="TX TY TZ RX RY RZ",
             root_axis="XYZ", unit_metres=INCH) -> str:
    """An ASF of ``bones``; lengths are written in ``unit_metres`` units times ``length_unit``
    (CMU: inches times 0.45)."""
    to_file = length_unit / unit_metres
    out = [":version 1.10", ":name test", ":units", "  mass 1.0", f"  length {length_unit}", f"  angle {angle}",
           ":documentation", "  hand-written for the tests", ":root", f"   order {root_order}",
           f"   axis {root_axis}", "   position 0 0 0", "   orientation 0 0 0", ":bonedata"]
    for i, (name, _, direction, length, axis, dof) in enumerate(bones, 1):
        values = axis.split()
        if angle == "rad":
            values = [str(np.deg2rad(float(v))) for v in values[:3]] + values[3:]
        out += ["  begin", f"     id {i}", f"     name {name}",
                "     direction " + " ".join(str(v) for v in direction), f"     length {length * to_file:.8f}",
                "     axis " + " ".join(values)]
        if dof:
            out.append(f"    dof {dof}")
            out.append("    limits " + "\n           ".join("(-180.0 180.0)" for _ in dof.split()))
        out.append("  end")
    out += [":hierarchy", "  begin"]
    children = {}
    for name, parent, *_ in bones:
        children.setdefault(parent, []).append(name)
    out += [f"    {parent} {' '.join(kids)}" for parent, kids in children.items()]
    out += ["  end"]
    return "\n".join(out) + "\n"


def amc_text(frames: list[dict[str, list[float]]], bones=CMU_BONES, *, header=":DEGREES", start=1) -> str:
    """An AMC of ``frames`` (``{bone: values}``; bones with dof not given are zero, the root
    defaults to standing 1 m high in inches * 0.45)."""
    out = ["#!OML:ASF test.asf", ":FULLY-SPECIFIED"] + ([header] if header else [])
    for number, frame in enumerate(frames, start):
        out.append(str(number))
        out.append("root " + " ".join(f"{v:.6f}" for v in frame.get("root", [0, 1.0 / INCH * 0.45, 0, 0, 0, 0])))
        for name, _, _, _, _, dof in bones:
            if dof:
                values = frame.get(name, [0.0] * len(dof.split()))
                out.append(f"{name} " + " ".join(f"{v:.6f}" for v in values))
    return "\n".join(out) + "\n"
