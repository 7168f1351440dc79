"""The simulated humanoid: an MJCF model built from a subject's proportions.

The model is built with :mod:`dm_control.mjcf` from a *rest pose*: the 17 H36M joint
positions of the subject standing upright (facing +x, left +y, up +z, root at the
origin, legs and arms straight down). :func:`rest_pose_from_bone_lengths` makes one
from the 16 bone lengths alone (template directions); :func:`fit_rest_pose` measures
one from motion capture (it also keeps the angles between rigidly linked points, e.g.
where the hips and the spine sit on the pelvis), which is what makes retargeting exact.

Bodies sit at the H36M joints (one frame per body, identity rotation at ``qpos = 0``)::

    pelvis (free joint, at hip) ── r/l_thigh (hip, 3 hinges) ── r/l_shin (knee, 1)
        │                                                   └── r/l_foot (ankle, 2)
        └── abdomen (at spine, 3) ── thorax (at thorax, 3) ── r/l_upper_arm (shoulder, 3)
                                 │                          └── r/l_forearm (elbow, 1)
                                 └── head (neck at thorax, 3; carries neck_nose and head)

That is 14 bodies and 29 hinges, each driven by a position actuator (PD servo with
implicit damping, ``kp`` and ``kv`` below) whose target range is the joint's range.
Geoms are capsules (boxes for the feet) whose masses follow de Leva's (1996)
segment-mass fractions; only geom-floor contacts are enabled (no self-collision), so a
retargeted reference pose that interpenetrates never explodes the simulation.

Hinge order inside a body is intrinsic: ``R = R_parent @ R_axis1(q1) @ R_axis2(q2) @ ...``
as in ``mj_kinematics``; :data:`JOINT_ORDER` names the axes per body.
"""

from __future__ import annotations

import os
from functools import cached_property

import numpy as np

os.environ.setdefault("MUJOCO_GL", "disable")

import mujoco  # noqa: E402
from dm_control import mjcf  # noqa: E402

from .. import skeleton  # noqa: E402
from .config import HumanoidConfig  # noqa: E402,F401  (re-exported)

J = skeleton.NUM_JOINTS
IDX = skeleton.JOINT_INDEX


# Joint axes per body, in the order the hinges are defined (intrinsic rotations).
JOINT_ORDER: dict[str, str] = {
    "r_thigh": "yxz", "l_thigh": "yxz", "r_shin": "y", "l_shin": "y",
    "r_foot": "yx", "l_foot": "yx", "abdomen": "yxz", "thorax": "yxz", "head": "yxz",
    "r_upper_arm": "yxz", "l_upper_arm": "yxz", "r_forearm": "y", "l_forearm": "y",
}

#: body -> (parent body, H36M joint its frame sits at).
BODIES: dict[str, tuple[str | None, int]] = {
    "pelvis": (None, IDX["hip"]),
    "r_thigh": ("pelvis", IDX["r_hip"]), "r_shin": ("r_thigh", IDX["r_knee"]),
    "r_foot": ("r_shin", IDX["r_ankle"]),
    "l_thigh": ("pelvis", IDX["l_hip"]), "l_shin": ("l_thigh", IDX["l_knee"]),
    "l_foot": ("l_shin", IDX["l_ankle"]),
    "abdomen": ("pelvis", IDX["spine"]), "thorax": ("abdomen", IDX["thorax"]),
    "l_upper_arm": ("thorax", IDX["l_shoulder"]), "l_forearm": ("l_upper_arm", IDX["l_elbow"]),
    "r_upper_arm": ("thorax", IDX["r_shoulder"]), "r_forearm": ("r_upper_arm", IDX["r_elbow"]),
    "head": ("abdomen", IDX["thorax"]),
}
# (Depth-first order: MuJoCo numbers joints, hence qpos, in this order.)

#: H36M joint -> body that carries it (as its origin or as a site).
JOINT_BODY: tuple[str, ...] = (
    "pelvis", "r_thigh", "r_shin", "r_foot", "l_thigh", "l_shin", "l_foot", "abdomen",
    "thorax", "head", "head", "l_upper_arm", "l_forearm", "l_forearm", "r_upper_arm",
    "r_forearm", "r_forearm",
)

# Joint ranges in degrees per (body, axis). Signs: +y on a hip/shoulder swings the limb
# backwards, +y on a knee flexes it, +y on an elbow (axis -y) flexes it, +x abducts a left
# limb (adducts a right one). Wide on purpose: they keep the servo targets sane, the mocap
# (acrobatics included) must fit inside them.
_RANGES = {
    "thigh": {"y": (-160, 60), "x": (-60, 100), "z": (-90, 90)},
    "shin": {"y": (-20, 165)},
    "foot": {"y": (-60, 60), "x": (-40, 40)},
    "abdomen": {"y": (-100, 90), "x": (-60, 60), "z": (-70, 70)},
    "thorax": {"y": (-30, 30), "x": (-30, 30), "z": (-30, 30)},
    "head": {"y": (-80, 80), "x": (-60, 60), "z": (-90, 90)},
    "upper_arm": {"y": (-210, 150), "x": (-60, 200), "z": (-150, 150)},
    "forearm": {"y": (-20, 165)},
}

#: Servo stiffness kp (N m / rad) per body kind, for a 70 kg subject (scaled by mass).
SERVO_GAINS = {
    "thigh": 500.0, "shin": 400.0, "foot": 200.0, "abdomen": 600.0, "thorax": 300.0,
    "head": 100.0, "upper_arm": 200.0, "forearm": 120.0,
}

#: de Leva (1996) segment mass fractions (sum to 1) per body.
MASS_FRACTIONS = {
    "pelvis": 0.142, "abdomen": 0.305, "thorax": 0.05, "head": 0.081,
    "upper_arm": 0.028, "forearm": 0.022, "thigh": 0.100, "shin": 0.0465, "foot": 0.0145,
}


def _kind(body: str) -> str:
    return body[2:] if body[:2] in ("l_", "r_") else body


def _mirror_range(body: str, axis: str, lo: float, hi: float) -> tuple[float, float]:
    # Rotations about x and z mirror across the sagittal plane: a right limb's range is
    # the left one's negated.
    if body.startswith("r_") and axis in "xz":
        return -hi, -lo
    return lo, hi


def joint_range(body: str, axis: str) -> tuple[float, float]:
    """Range of hinge ``axis`` of ``body`` in radians."""
    lo, hi = _RANGES[_kind(body)][axis]
    lo, hi = _mirror_range(body, axis, lo, hi)
    return float(np.deg2rad(lo)), float(np.deg2rad(hi))


# --- rest poses ---------------------------------------------------------------------

#: The default body when nothing is known about the subject: Human3.6M subject S1's bone
#: lengths (metres, ``skeleton.BONES`` order; the reference skeleton of the H36M-17 layout,
#: about 1.75 m tall). A documented prior, never measured from the data being processed:
#: the self-supervised loop has no 3D to measure a subject from.
DEFAULT_BONE_LENGTHS = (0.1329, 0.4429, 0.4542, 0.1329, 0.4429, 0.4542, 0.2334, 0.2571,
                        0.1211, 0.1150, 0.1510, 0.2789, 0.2517, 0.1510, 0.2789, 0.2517)

# Template directions of each bone in the rest pose (child - parent), unit vectors.
_TEMPLATE_DIRECTIONS = {
    1: (0, -1, 0), 2: (0, 0, -1), 3: (0, 0, -1), 4: (0, 1, 0), 5: (0, 0, -1), 6: (0, 0, -1),
    7: (0.1, 0, 1), 8: (0, 0, 1), 9: (0.45, 0, 0.9), 10: (-0.2, 0, 1),
    11: (0, 1, 0.12), 12: (0, 0, -1), 13: (0, 0, -1), 14: (0, -1, 0.12), 15: (0, 0, -1),
    16: (0, 0, -1),
}


def rest_pose_from_bone_lengths(lengths) -> np.ndarray:
    """A rest pose ``(17, 3)`` from 16 bone lengths, bones along template directions."""
    lengths = np.asarray(lengths, dtype=np.float64).reshape(-1)
    if lengths.shape != (len(skeleton.BONES),) or not np.all(np.isfinite(lengths)) \
            or np.any(lengths <= 0):
        raise ValueError(f"expected {len(skeleton.BONES)} positive bone lengths, got {lengths}")
    rest = np.zeros((J, 3))
    for bone, (parent, child) in enumerate(skeleton.BONES):
        d = np.asarray(_TEMPLATE_DIRECTIONS[child], dtype=np.float64)
        rest[child] = rest[parent] + lengths[bone] * d / np.linalg.norm(d)
    return rest


def _frame(origin_to_y, origin_to_z_hint):
    """Rotation matrices (..., 3, 3) with y along the first vector, z nearest the second."""
    y = origin_to_y / np.linalg.norm(origin_to_y, axis=-1, keepdims=True)
    z = origin_to_z_hint - np.sum(origin_to_z_hint * y, -1, keepdims=True) * y
    z = z / np.linalg.norm(z, axis=-1, keepdims=True)
    x = np.cross(y, z)
    return np.stack([x, y, z], axis=-1)


def fit_rest_pose(joints: np.ndarray | list[np.ndarray]) -> np.ndarray:
    """Measure a rest pose ``(17, 3)`` from motion capture ``(T, 17, 3)`` (or a list).

    Limb bones get their median lengths, pointing straight down; the rigid groups keep
    their measured geometry: hips and spine on the pelvis (frame: y from right to left
    hip, z towards the spine), thorax and shoulders on the upper trunk (frame: z from
    spine to thorax, y from right to left shoulder), neck_nose and head relative to the
    upper trunk (median over frames, i.e. the neck's average posture is its rest).
    Left and right are made mirror-symmetric.
    """
    x = np.concatenate([np.asarray(j, dtype=np.float64) for j in joints]) \
        if isinstance(joints, (list, tuple)) else np.asarray(joints, dtype=np.float64)
    lengths = skeleton.median_bone_lengths(x)
    rest = rest_pose_from_bone_lengths(lengths)
    pelvis = _frame(x[:, 4] - x[:, 1], x[:, 7] - x[:, 0])
    # The trunk frame has z exactly along spine->thorax, y nearest right->left shoulder.
    z = x[:, 8] - x[:, 7]
    z = z / np.linalg.norm(z, axis=-1, keepdims=True)
    y = (x[:, 11] - x[:, 14]) - np.sum((x[:, 11] - x[:, 14]) * z, -1, keepdims=True) * z
    y = y / np.linalg.norm(y, axis=-1, keepdims=True)
    trunk = np.stack([np.cross(y, z), y, z], axis=-1)

    def local(frame, origin, j):
        return np.median(np.einsum("tji,tj->ti", frame, x[:, j] - x[:, origin]), axis=0)

    rest[:] = 0.0
    for j in (1, 4, 7):
        rest[j] = local(pelvis, 0, j)
    rest[8] = rest[7] + local(trunk, 7, 8)
    for j in (9, 10, 11, 14):
        rest[j] = rest[8] + local(trunk, 8, j)
    bone = {c: i for i, (_, c) in enumerate(skeleton.BONES)}
    for chain in ((1, 2, 3), (4, 5, 6), (11, 12, 13), (14, 15, 16)):
        for parent, child in zip(chain[:-1], chain[1:]):
            rest[child] = rest[parent] + np.array([0, 0, -lengths[bone[child]]])
    # Mirror symmetry: average each left point with its mirrored right partner.
    mirror = np.array([1.0, -1.0, 1.0])
    for left, right in zip(skeleton.LEFT_JOINTS, skeleton.RIGHT_JOINTS):
        avg = 0.5 * (rest[left] + rest[right] * mirror)
        rest[left], rest[right] = avg, avg * mirror
    for j in (7, 8, 9, 10):
        rest[j, 1] = 0.0
    return rest


# --- the model ----------------------------------------------------------------------

def _capsule_radius(mass: float, length: float, density: float = 1000.0) -> float:
    """Radius of a capsule of ``length`` (between end centres) holding ``mass`` at ``density``."""
    # Solve rho*(pi r^2 L + 4/3 pi r^3) = m by bisection (monotone in r).
    lo, hi = 1e-3, 0.5
    for _ in range(60):
        r = 0.5 * (lo + hi)
        if density * (np.pi * r * r * length + 4.0 / 3.0 * np.pi * r ** 3) > mass:
            hi = r
        else:
            lo = r
    return r


def build_mjcf(rest: np.ndarray, config: HumanoidConfig = HumanoidConfig()) -> mjcf.RootElement:
    """The MJCF model of a humanoid with rest pose ``rest`` (17, 3)."""
    rest = np.asarray(rest, dtype=np.float64)
    height = float(rest[10, 2] - rest[3, 2] + config.ankle_height)
    mass = config.body_mass if config.body_mass is not None else 22.0 * height ** 2
    gain_scale = config.kp_scale * mass / 70.0
    size_scale = height / 1.6

    root = mjcf.RootElement(model="posetriplet_humanoid")
    root.compiler.angle = "radian"
    root.option.timestep = config.timestep
    root.option.integrator = config.integrator
    root.option.iterations = config.solver_iterations
    root.option.ls_iterations = 10
    root.option.flag.energy = "disable"
    root.option.cone = config.friction_cone
    root.option.impratio = config.impratio
    root.default.geom.friction = [config.friction, 0.005, 0.0001]
    root.default.geom.condim = 3
    if config.contact_solref is not None:
        root.default.geom.solref = list(config.contact_solref)
    # Bodies collide with the floor only (contype & floor's conaffinity).
    root.default.geom.contype = 1
    root.default.geom.conaffinity = 0
    root.default.joint.armature = config.armature
    root.default.joint.damping = 0.0
    root.default.joint.limited = True
    root.visual.map.znear = 0.01
    root.worldbody.add("light", pos=[0, 0, 4], dir=[0, 0, -1], directional=True)
    root.worldbody.add("geom", name="floor", type="plane", size=[50, 50, 0.1],
                       contype=0, conaffinity=1, rgba=[0.8, 0.8, 0.8, 1])
    root.worldbody.add("camera", name="tracking", mode="trackcom", pos=[0, -4, 1.2],
                       xyaxes=[1, 0, 0, 0, 0.3, 1])

    bodies = {}
    for name, (parent, joint) in BODIES.items():
        parent_el = root.worldbody if parent is None else bodies[parent]
        parent_pos = np.zeros(3) if parent is None else rest[BODIES[parent][1]]
        pos = rest[joint] - parent_pos
        if parent is None:
            pos = pos + np.array([0, 0, -rest[3, 2] + config.ankle_height])
        body = parent_el.add("body", name=name, pos=pos)
        bodies[name] = body
        if parent is None:
            body.add("freejoint", name="root")
        for axis in JOINT_ORDER.get(name, ""):
            vec = {"x": [1, 0, 0], "y": [0, 1, 0], "z": [0, 0, 1]}[axis]
            if _kind(name) == "forearm":
                vec = [0, -1, 0]  # so that +angle flexes the elbow forwards
            arm = config.arm_armature is not None and _kind(name) in ("upper_arm", "forearm")
            body.add("joint", name=f"{name}_{axis}", type="hinge", axis=vec,
                     range=list(joint_range(name, axis)), **({"armature": config.arm_armature} if arm else {}))

    def seg(body, a, b, kind, radius=None, shorten=0.0, name=None):
        pa, pb = rest[a] - rest[BODIES[body][1]], rest[b] - rest[BODIES[body][1]]
        length = float(np.linalg.norm(pb - pa))
        m = MASS_FRACTIONS[kind] * mass
        r = radius if radius is not None else _capsule_radius(m, length)
        d = (pb - pa) / max(length, 1e-9)
        pa, pb = pa + shorten * r * d, pb - shorten * r * d
        bodies[body].add("geom", name=name or f"{body}_geom", type="capsule",
                         fromto=np.concatenate([pa, pb]), size=[r], mass=m)
        return r

    # Pelvis: a transverse capsule through the hips and a short one up towards the spine.
    hip_r = 0.09 * size_scale
    pel = MASS_FRACTIONS["pelvis"] * mass
    bodies["pelvis"].add("geom", name="pelvis_geom", type="capsule", size=[hip_r],
                         fromto=np.concatenate([rest[1] - rest[0], rest[4] - rest[0]]),
                         mass=0.6 * pel)
    bodies["pelvis"].add("geom", name="pelvis_upper_geom", type="capsule", size=[hip_r],
                         fromto=np.concatenate([np.zeros(3), 0.5 * (rest[7] - rest[0])]),
                         mass=0.4 * pel)
    seg("abdomen", 7, 8, "abdomen", radius=0.11 * size_scale, shorten=0.3)
    bodies["thorax"].add("geom", name="thorax_geom", type="capsule", size=[0.06 * size_scale],
                         fromto=np.concatenate([rest[11] - rest[8], rest[14] - rest[8]]),
                         mass=MASS_FRACTIONS["thorax"] * mass)
    head_centre = 0.5 * (rest[9] + rest[10]) - rest[8]
    head_r = 0.1 * size_scale
    bodies["head"].add("geom", name="head_geom", type="sphere", size=[head_r],
                       pos=head_centre, mass=0.8 * MASS_FRACTIONS["head"] * mass)
    bodies["head"].add("geom", name="neck_geom", type="capsule", size=[0.05 * size_scale],
                       fromto=np.concatenate([np.zeros(3), 0.5 * (rest[9] - rest[8])]),
                       mass=0.2 * MASS_FRACTIONS["head"] * mass)
    for side in ("l", "r"):
        hip, knee, ankle = (IDX[f"{side}_{n}"] for n in ("hip", "knee", "ankle"))
        shoulder, elbow, wrist = (IDX[f"{side}_{n}"] for n in ("shoulder", "elbow", "wrist"))
        seg(f"{side}_thigh", hip, knee, "thigh", shorten=0.5)
        seg(f"{side}_shin", knee, ankle, "shin", shorten=0.5)
        seg(f"{side}_upper_arm", shoulder, elbow, "upper_arm", shorten=0.5)
        forearm_r = seg(f"{side}_forearm", elbow, wrist, "forearm", shorten=0.5)
        del forearm_r
        foot_len = config.foot_length * size_scale
        half = [0.5 * foot_len, 0.045 * size_scale, 0.5 * config.ankle_height]
        bodies[f"{side}_foot"].add(
            "geom", name=f"{side}_foot_geom", type="box", size=half,
            pos=[0.5 * foot_len - 0.25 * foot_len, 0, -0.5 * config.ankle_height],
            mass=MASS_FRACTIONS["foot"] * mass)

    for j, body in enumerate(JOINT_BODY):
        bodies[body].add("site", name=f"j_{skeleton.JOINT_NAMES[j]}",
                         pos=rest[j] - rest[BODIES[body][1]], size=[0.02], group=3)

    for name in BODIES:
        for axis in JOINT_ORDER.get(name, ""):
            kp = SERVO_GAINS[_kind(name)] * gain_scale
            lo, hi = joint_range(name, axis)
            root.actuator.add("position", name=f"{name}_{axis}", joint=f"{name}_{axis}",
                              kp=kp, kv=config.damping_ratio * kp, ctrlrange=[lo, hi],
                              forcerange=[-config.torque_limit * kp, config.torque_limit * kp],
                              ctrllimited=True, forcelimited=True)
    return root


class Humanoid:
    """A compiled humanoid: the MJCF, the MjModel and the index maps the task needs.

    Attributes:
        rest: the rest pose ``(17, 3)`` it was built from.
        mjcf_model: the :mod:`dm_control.mjcf` root element.
        model: the compiled ``mujoco.MjModel``.
        hinge_names: the 29 hinges in ``qpos[7:]`` order.
        hinge_range: ``(29, 2)`` radians.
        site_ids: model site id of each of the 17 H36M joints.
        kp, kv: per-actuator servo gains (actuator ``i`` drives hinge ``i``).
    """

    def __init__(self, rest: np.ndarray | None = None, config: HumanoidConfig = HumanoidConfig()):
        if rest is None:
            rest = rest_pose_from_bone_lengths(config.bone_lengths) if config.bone_lengths \
                else default_rest_pose()
        self.rest = np.asarray(rest, dtype=np.float64)
        self.config = config
        self.mjcf_model = build_mjcf(self.rest, config)
        self.model = mujoco.MjModel.from_xml_string(self.mjcf_model.to_xml_string(),
                                                    self.mjcf_model.get_assets())
        m = self.model
        self.nq, self.nv, self.nu = m.nq, m.nv, m.nu
        self.hinge_names = tuple(m.joint(i).name for i in range(1, m.njnt))
        assert self.hinge_names == tuple(f"{b}_{a}" for b in BODIES for a in JOINT_ORDER.get(b, ""))
        self.num_hinges = len(self.hinge_names)
        assert self.nq == 7 + self.num_hinges and self.nu == self.num_hinges
        self.hinge_range = np.array([m.joint(n).range for n in self.hinge_names])
        self.site_ids = np.array([m.site(f"j_{n}").id for n in skeleton.JOINT_NAMES])
        self.body_ids = {n: m.body(n).id for n in BODIES}
        self.pelvis_id = self.body_ids["pelvis"]
        self.kp = m.actuator_gainprm[:, 0].copy()
        self.kv = -m.actuator_biasprm[:, 2].copy()
        self.total_mass = float(m.body_subtreemass[self.pelvis_id])
        self.gravity = float(-m.opt.gravity[2])
        # Height of the pelvis origin above the floor when standing straight.
        self.standing_height = float(self.rest[0, 2] - self.rest[3, 2] + config.ankle_height)
        self._data = mujoco.MjData(m)

    @classmethod
    def from_motion(cls, joints, config: HumanoidConfig = HumanoidConfig()) -> "Humanoid":
        """A humanoid with the proportions measured from mocap (see :func:`fit_rest_pose`)."""
        return cls(fit_rest_pose(joints), config)

    @cached_property
    def xml(self) -> str:
        return self.mjcf_model.to_xml_string()

    def standing_qpos(self) -> np.ndarray:
        """``qpos`` of the upright rest pose with the feet on the floor."""
        q = np.zeros(self.nq)
        q[2] = self.standing_height
        q[3] = 1.0
        return q

    def forward_kinematics(self, qpos: np.ndarray) -> np.ndarray:
        """World positions ``(..., 17, 3)`` of the H36M joints for ``qpos`` ``(..., nq)``."""
        qpos = np.asarray(qpos, dtype=np.float64)
        flat = qpos.reshape(-1, self.nq)
        out = np.empty((len(flat), J, 3))
        d = self._data
        for i, q in enumerate(flat):
            d.qpos[:] = q
            mujoco.mj_kinematics(self.model, d)
            out[i] = d.site_xpos[self.site_ids]
        return out.reshape(qpos.shape[:-1] + (J, 3))

    @cached_property
    def _body_geoms(self) -> np.ndarray:
        """Ids of the geoms that collide with the floor (every geom but the floor)."""
        m = self.model
        ids = np.array([g for g in range(m.ngeom) if m.geom_contype[g] & m.geom_conaffinity[m.geom("floor").id]
                        and g != m.geom("floor").id])
        known = {int(t) for t in (mujoco.mjtGeom.mjGEOM_SPHERE, mujoco.mjtGeom.mjGEOM_CAPSULE,
                                  mujoco.mjtGeom.mjGEOM_BOX, mujoco.mjtGeom.mjGEOM_CYLINDER,
                                  mujoco.mjtGeom.mjGEOM_ELLIPSOID)}
        for g in ids:
            if int(m.geom_type[g]) not in known:
                raise ValueError(f"geom {m.geom(g).name!r}: floor clearance of type {m.geom_type[g]} is not implemented")
        return ids

    def floor_clearance(self, qpos: np.ndarray) -> np.ndarray:
        """Height (m) of the body's lowest point above the floor (negative: into it) for
        ``qpos`` ``(..., nq)``: the lowest point of each colliding geom, exactly, from its pose."""
        qpos = np.asarray(qpos, dtype=np.float64)
        flat = qpos.reshape(-1, self.nq)
        m, d, ids = self.model, self._data, self._body_geoms
        kind, size = m.geom_type[ids].astype(int), m.geom_size[ids]
        out = np.empty(len(flat))
        for i, q in enumerate(flat):
            d.qpos[:] = q
            mujoco.mj_kinematics(self.model, d)
            up = d.geom_xmat[ids].reshape(-1, 3, 3)[:, 2, :]  # world z in each geom's frame
            centre = d.geom_xpos[ids, 2]
            reach = np.select(
                [kind == int(mujoco.mjtGeom.mjGEOM_SPHERE), kind == int(mujoco.mjtGeom.mjGEOM_CAPSULE),
                 kind == int(mujoco.mjtGeom.mjGEOM_BOX), kind == int(mujoco.mjtGeom.mjGEOM_CYLINDER)],
                [size[:, 0], size[:, 0] + np.abs(up[:, 2]) * size[:, 1],
                 (np.abs(up) * size).sum(1),
                 np.abs(up[:, 2]) * size[:, 1] + size[:, 0] * np.sqrt(np.clip(1 - up[:, 2] ** 2, 0, 1))],
                default=np.sqrt(((up * size) ** 2).sum(1)))  # ellipsoid
            out[i] = float((centre - reach).min())
        return out.reshape(qpos.shape[:-1]) - float(m.geom_pos[m.geom("floor").id, 2])

    def velocity(self, qpos: np.ndarray, fps: float) -> np.ndarray:
        """``qvel`` ``(T, nv)`` of a ``qpos`` sequence by central finite differences."""
        qpos = np.asarray(qpos, dtype=np.float64)
        T = len(qpos)
        qvel = np.zeros((T, self.nv))
        if T < 2:
            return qvel
        fwd = np.zeros((T - 1, self.nv))
        for t in range(T - 1):
            mujoco.mj_differentiatePos(self.model, fwd[t], 1.0 / fps, qpos[t], qpos[t + 1])
        qvel[0], qvel[-1] = fwd[0], fwd[-1]
        qvel[1:-1] = 0.5 * (fwd[:-1] + fwd[1:])
        return qvel


def default_rest_pose() -> np.ndarray:
    """Rest pose of the default body (:data:`DEFAULT_BONE_LENGTHS` along template directions)."""
    return rest_pose_from_bone_lengths(DEFAULT_BONE_LENGTHS)
