"""Which point of a mocap skeleton each Human3.6M-17 joint is.

A *joint map* says, for each H36M joint (:data:`posetriplet.skeleton.JOINT_NAMES`), which
point of the source skeleton it is. A point (a *spec*) is one of:

- ``"Hips"``: the position of the source joint of that name (BVH: where the joint is;
  ASF: the **end** of the bone of that name, the root's position for ``root``);
- ``["LeftUpLeg", "RightUpLeg"]``: the mean of two or more points (each any spec);
- ``{"end_site": "Head"}``: the ``End Site`` of a BVH leaf joint (the offset after it,
  turned with the joint); an end site of zero length does not count (LAFAN1 writes them);
- ``{"extend": "Head"}``: one bone past a joint: the joint plus its own offset (ASF: its
  own bone) turned with the joint, for skeletons whose head has no end site.

Names match exactly, else ignoring case and any namespace before the last ``:``
(``mixamorig:Hips`` is ``Hips``).

The built-in :data:`CONVENTIONS` give, per H36M joint, alternatives tried in order; the
first convention whose every joint resolves (and whose ``signature`` joints exist) is
used. ``--joint-map FILE`` (JSON or YAML, ``{h36m_joint: spec}``) overrides single joints
of it, or names all 17 for a skeleton no convention knows. ``docs/formats.md`` has the table.
"""

from __future__ import annotations

import difflib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import skeleton
from ..errors import InputError

# A spec, normalised: ("joint", name) | ("end_site", name) | ("extend", name) | ("mean", (spec, ...)).

def J(name: str) -> tuple:
    return ("joint", name)


def END(name: str) -> tuple:
    return ("end_site", name)


def EXTEND(name: str) -> tuple:
    return ("extend", name)


def MEAN(*specs) -> tuple:
    return ("mean", tuple(J(s) if isinstance(s, str) else s for s in specs))


@dataclass(frozen=True)
class Convention:
    """A skeleton naming convention: H36M joint -> alternative specs, first that resolves wins."""

    name: str
    description: str
    kinds: tuple[str, ...]
    table: dict[str, tuple[tuple, ...]]
    signature: tuple[str, ...] = ()
    """Joints the skeleton must have for this convention to apply (beyond the table)."""


def _sides(names: dict[str, str]) -> dict[str, tuple[tuple, ...]]:
    """Limb entries for both sides from ``{h36m limb joint: name with {S}/{Side}/{s}}``."""
    out = {}
    for side, (S, Side, s) in (("r", ("R", "Right", "r")), ("l", ("L", "Left", "l"))):
        for joint, pattern in names.items():
            out[f"{side}_{joint}"] = (J(pattern.format(S=S, Side=Side, s=s)),)
    return out


_BVH_LIMBS = _sides({"hip": "{Side}UpLeg", "knee": "{Side}Leg", "ankle": "{Side}Foot",
                     "shoulder": "{Side}Arm", "elbow": "{Side}ForeArm", "wrist": "{Side}Hand"})

CONVENTIONS: tuple[Convention, ...] = (
    Convention(
        "cmu-bvh", "CMU database as BVH (cgspeed conversion: Hips, LHipJoint, LowerBack, Spine, Spine1, Neck, "
        "Neck1, Head)", ("bvh",),
        {"hip": (J("Hips"),), **_BVH_LIMBS, "spine": (MEAN("Spine", "Spine1"),), "thorax": (J("Neck"),),
         "neck_nose": (J("Head"),), "head": (END("Head"), EXTEND("Head"))},
        signature=("LHipJoint", "RHipJoint", "LowerBack", "Neck1")),
    Convention(
        "lafan1-mixamo", "LAFAN1 (Ubisoft), Mixamo (mixamorig:...) and most commercial BVH: Hips, Spine, "
        "Spine1, Spine2, Neck, Head, LeftUpLeg, LeftArm, ...", ("bvh",),
        {"hip": (J("Hips"),), **_BVH_LIMBS,
         "spine": (MEAN("Spine1", "Spine2"), J("Spine1"), J("Spine")), "thorax": (J("Neck"),),
         "neck_nose": (J("Head"),), "head": (J("HeadTop_End"), END("Head"), EXTEND("Head"))}),
    Convention(
        "cmu-asf", "CMU ASF/AMC (root, lhipjoint, lfemur, ltibia, lowerback, upperback, thorax, lowerneck, "
        "upperneck, head, lclavicle, lhumerus, lradius, ...): positions are bone ends", ("asf",),
        {"hip": (J("root"),),
         **_sides({"hip": "{s}hipjoint", "knee": "{s}femur", "ankle": "{s}tibia",
                   "shoulder": "{s}clavicle", "elbow": "{s}humerus", "wrist": "{s}radius"}),
         "spine": (MEAN("lowerback", "upperback"),), "thorax": (J("thorax"),),
         "neck_nose": (J("upperneck"),), "head": (J("head"),)}),
    Convention(
        "cmu-asf-names-bvh", "BVH converted from CMU ASF/AMC keeping the bone names (amc2bvh): a joint sits "
        "at its bone's start", ("bvh",),
        {"hip": (J("root"),),
         **_sides({"hip": "{s}femur", "knee": "{s}tibia", "ankle": "{s}foot",
                   "shoulder": "{s}humerus", "elbow": "{s}radius", "wrist": "{s}wrist"}),
         "spine": (MEAN("upperback", "thorax"),), "thorax": (J("lowerneck"),),
         "neck_nose": (J("head"),), "head": (END("head"), EXTEND("head"))}),
    Convention(
        "rigify", "Blender Rigify deform bones (DEF-spine ... DEF-spine.006, DEF-thigh.L, DEF-shin.L, "
        "DEF-foot.L, DEF-upper_arm.L, DEF-forearm.L, DEF-hand.L)", ("bvh",),
        {"hip": (J("DEF-spine"),),
         **_sides({"hip": "DEF-thigh.{S}", "knee": "DEF-shin.{S}", "ankle": "DEF-foot.{S}",
                   "shoulder": "DEF-upper_arm.{S}", "elbow": "DEF-forearm.{S}", "wrist": "DEF-hand.{S}"}),
         "spine": (J("DEF-spine.002"),), "thorax": (J("DEF-spine.004"),),
         "neck_nose": (J("DEF-spine.006"),), "head": (END("DEF-spine.006"), EXTEND("DEF-spine.006"))}),
    Convention(
        "posetriplet", "this project's own BVH export of simulated motion (pelvis, r_thigh, abdomen, thorax, "
        "head, l_upper_arm, ...)", ("bvh",),
        {"hip": (J("pelvis"),),
         **_sides({"hip": "{s}_thigh", "knee": "{s}_shin", "ankle": "{s}_foot",
                   "shoulder": "{s}_upper_arm", "elbow": "{s}_forearm"}),
         "r_wrist": (END("r_forearm"),), "l_wrist": (END("l_forearm"),),
         "spine": (J("abdomen"),), "thorax": (J("thorax"),),
         "neck_nose": (MEAN("thorax", END("head")),), "head": (END("head"),)}),
)


# --- specs -----------------------------------------------------------------------------

def parse_spec(value: Any, where: str, source) -> tuple:
    """A spec from a joint-map file's value (see the module docstring)."""
    if isinstance(value, str) and value:
        return J(value)
    if isinstance(value, list) and len(value) >= 2:
        return ("mean", tuple(parse_spec(v, where, source) for v in value))
    if isinstance(value, dict) and len(value) == 1:
        (kind, name), = value.items()
        if kind in ("end_site", "extend") and isinstance(name, str) and name:
            return (kind, name)
    raise InputError(source, f"{where}: {value!r} is not a joint: give a joint name, a list of two or more "
                             "(their mean), {end_site: NAME} or {extend: NAME}")


def spec_text(spec: tuple) -> str:
    """How a spec reads in the docs and the store's attributes."""
    kind, arg = spec
    if kind == "joint":
        return arg
    if kind == "end_site":
        return f"end site of {arg}"
    if kind == "extend":
        return f"{arg} extended by its own bone"
    return "mean(" + ", ".join(spec_text(s) for s in arg) + ")"


def spec_names(spec: tuple) -> list[str]:
    kind, arg = spec
    return [n for s in arg for n in spec_names(s)] if kind == "mean" else [arg]


def load_joint_map(path: str | Path) -> dict[str, tuple]:
    """Read a ``--joint-map`` file: a JSON or YAML mapping ``{h36m_joint: spec}``."""
    import yaml

    path = Path(path)
    if not path.is_file():
        raise InputError(path, "no such joint-map file")
    try:
        text = path.read_text()
        data = json.loads(text) if path.suffix.lower() == ".json" else yaml.safe_load(text)
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, yaml.YAMLError) as e:
        first = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise InputError(path, f"unreadable joint map ({first})")
    if not isinstance(data, dict) or not data:
        raise InputError(path, "a joint map is a mapping {h36m_joint: source joint}, e.g. {hip: Hips, ...}")
    out = {}
    for key, value in data.items():
        if key not in skeleton.JOINT_INDEX:
            close = difflib.get_close_matches(str(key), skeleton.JOINT_NAMES, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise InputError(path, f"{key!r} is not an H36M joint{hint}; they are {', '.join(skeleton.JOINT_NAMES)}")
        out[key] = parse_spec(value, str(key), path)
    return out


# --- resolving against a skeleton -----------------------------------------------------

class _Names:
    """Joint lookup by exact name, else by name without namespace, ignoring case."""

    def __init__(self, names: list[str]):
        self.exact = {n: i for i, n in enumerate(names)}
        loose: dict[str, list[int]] = {}
        for i, n in enumerate(names):
            loose.setdefault(self.key(n), []).append(i)
        self.loose = {k: v[0] for k, v in loose.items() if len(v) == 1}

    @staticmethod
    def key(name: str) -> str:
        return name.rsplit(":", 1)[-1].lower()

    def find(self, name: str) -> int | None:
        if name in self.exact:
            return self.exact[name]
        return self.loose.get(self.key(name))


def _usable_end_sites(motion) -> dict[int, np.ndarray]:
    scale = max((float(np.linalg.norm(v)) for v in motion.extend_vectors), default=0.0)
    return {j: v for j, v in motion.end_sites.items() if np.linalg.norm(v) > 1e-6 * max(scale, 1e-12)}


def resolves(spec: tuple, names: _Names, end_sites: dict[int, np.ndarray]) -> bool:
    kind, arg = spec
    if kind == "mean":
        return all(resolves(s, names, end_sites) for s in arg)
    j = names.find(arg)
    if j is None:
        return False
    return kind != "end_site" or j in end_sites


def resolve_mapping(motion, kind: str, user_map: dict[str, tuple] | None, source) -> tuple[str, dict[str, tuple]]:
    """``(convention name, {h36m joint: spec})`` for a parsed skeleton of ``kind``
    (``bvh`` or ``asf``); ``user_map`` entries take precedence over the convention's."""
    names = _Names(motion.names)
    ends = _usable_end_sites(motion)
    user_map = dict(user_map or {})
    for joint, spec in user_map.items():
        if not resolves(spec, names, ends):
            missing = [n for n in spec_names(spec) if names.find(n) is None]
            what = (f"{', '.join(map(repr, missing))} is not a joint of the skeleton" if missing
                    else f"{spec_names(spec)[0]!r} has no end site")
            shown = ", ".join(motion.names[:8]) + (" ..." if len(motion.names) > 8 else "")
            raise InputError(source, f"joint map {joint} -> {spec_text(spec)}: {what} (joints: {shown})")
    wanted = [j for j in skeleton.JOINT_NAMES if j not in user_map]
    if not wanted:
        return "joint map", user_map
    best_missing, best = None, None
    for convention in CONVENTIONS:
        if kind not in convention.kinds:
            continue
        chosen, missing = {}, []
        for joint in wanted:
            spec = next((s for s in convention.table[joint] if resolves(s, names, ends)), None)
            if spec is None:
                missing.append(joint)
            else:
                chosen[joint] = spec
        absent_signature = [n for n in convention.signature if names.find(n) is None]
        if not missing and not absent_signature:
            label = convention.name if not user_map else f"{convention.name} + joint map"
            return label, {**chosen, **user_map}
        if not absent_signature and (best_missing is None or len(missing) < len(best_missing)):
            best_missing, best = missing, convention
    if best is None:
        raise InputError(source, "unknown skeleton: no known naming convention fits; give --joint-map FILE "
                                 "(see docs/formats.md)")
    looked_for = ", ".join(f"{j} ({' / '.join(spec_text(s) for s in best.table[j])})" for j in best_missing)
    raise InputError(source, f"unknown skeleton: closest convention {best.name!r} finds no {looked_for}; "
                             "give --joint-map FILE (see docs/formats.md)")


def _point(spec: tuple, motion, names: _Names) -> tuple[np.ndarray, np.ndarray]:
    """``(positions (T, 3), rest position (3,))`` of one spec."""
    kind, arg = spec
    if kind == "mean":
        parts = [_point(s, motion, names) for s in arg]
        return np.mean([p for p, _ in parts], axis=0), np.mean([r for _, r in parts], axis=0)
    j = names.find(arg)
    if kind == "joint":
        return motion.positions[:, j], motion.rest[j]
    vector = motion.end_sites[j] if kind == "end_site" else motion.extend_vectors[j]
    # at rest every joint frame is the identity, so the rest point is a plain sum
    return motion.positions[:, j] + motion.rotations[:, j] @ vector, motion.rest[j] + vector


def h36m_points(motion, mapping: dict[str, tuple]) -> tuple[np.ndarray, np.ndarray]:
    """``(joints (T, 17, 3), rest (17, 3))`` of a parsed skeleton under ``mapping``, in file
    units and axes."""
    names = _Names(motion.names)
    points = [_point(mapping[j], motion, names) for j in skeleton.JOINT_NAMES]
    return np.stack([p for p, _ in points], axis=1), np.stack([r for _, r in points])


def describe_conventions() -> str:
    """The conventions as a Markdown table (what ``docs/formats.md`` shows)."""
    lines = ["| H36M joint | " + " | ".join(f"`{c.name}`" for c in CONVENTIONS) + " |",
             "|---" * (len(CONVENTIONS) + 1) + "|"]
    for joint in skeleton.JOINT_NAMES:
        cells = [" or ".join(spec_text(s) for s in c.table[joint]) for c in CONVENTIONS]
        lines.append(f"| `{joint}` | " + " | ".join(cells) + " |")
    return "\n".join(lines)
