"""Retargeting: world-frame H36M-17 joint positions <-> humanoid ``qpos``.

The solver is analytic and vectorised over frames, with a pass in time for continuity:

- rigid groups get the rotation that best maps their rest-pose points onto the observed
  ones (weighted Kabsch): the pelvis (hips, spine), the upper trunk (thorax, shoulders
  seen from the spine), the shoulder girdle (shoulders, seen from the thorax) and the
  head (neck_nose, head, seen from the thorax);
- a limb (thigh + shin, upper arm + forearm) gets the frame whose long axis is the
  upper bone and whose hinge axis is normal to the plane of the two bones, so the 1-DoF
  knee/elbow reproduces the lower bone exactly; on a nearly straight limb the plane says
  little, and the hinge axis keeps to the previous frame's side (the twist no joint
  position shows is held, instead of flipping by half a turn);
- feet are unobserved (the ankle is a leaf of H36M-17): the ankle angles keep the sole
  level with the ground, within the ankle's range;
- relative rotations become hinge angles by intrinsic Euler decomposition in each body's
  hinge order; of the two Euler triples of a rotation (up to turns) the one inside the
  joint range is taken, the closest to the previous frame on ties, and what is still
  outside is clamped (counted in the report: it is how "impossible" poses are repaired).
  Where the angles would still jump (a rotation passing near gimbal lock), a regularised
  solve spreads the swing over frames at a rotation error of at most ``EULER_MAX_ERROR``.

On the demo mocap, retarget -> forward kinematics reproduces the joints to 0.64 mm MPJPE
(at most 51 mm, in the few frames where continuity costs some rotation) at about 0.3 ms per
frame (``benchmarks/retarget.py``; without the continuity pass 0.55 mm at 0.12 ms, but 40 of
1,189 frames at 30 Hz had a hinge step over 1 rad, now 19); a numerical IK with ``mink``
(differential IK, a QP per iteration) reached about 0.8 mm at about 3 ms per frame on the
same clips and gets stuck on fast ones, so this closed form was chosen, and it adds no
dependency.

:func:`sanitize_joints` repairs or rejects bad input before retargeting (NaN frames,
teleports, wrong units, non-finite values), raising :class:`InputError` with one line.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from .. import skeleton
from ..errors import InputError
from .model import BODIES, JOINT_ORDER, Humanoid

J = skeleton.NUM_JOINTS


@dataclass
class ReferenceMotion:
    """One retargeted clip at the control rate.

    Attributes:
        name: the clip's name.
        qpos: ``(T, nq)`` humanoid configuration per frame.
        qvel: ``(T, nv)`` its velocity (central differences, ``mj_differentiatePos``).
        joints: ``(T, 17, 3)`` world joints of ``qpos`` by forward kinematics (what the
            simulator can reach; the reward compares the simulation with these).
        fps: frame rate of the arrays.
        report: what sanitising and retargeting repaired (counts), for the logs.
    """

    name: str
    qpos: np.ndarray
    qvel: np.ndarray
    joints: np.ndarray
    fps: float
    report: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.qpos)


# --- rotations ----------------------------------------------------------------------

def _unit(v, eps=1e-12):
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), eps)


def kabsch(rest_vectors: np.ndarray, observed: np.ndarray, weights=None) -> np.ndarray:
    """Rotations ``(T, 3, 3)`` minimising ``sum_k w_k |R a_k - b_k|^2``.

    ``rest_vectors`` ``(K, 3)`` are the ``a_k``, ``observed`` ``(T, K, 3)`` the ``b_k``.
    """
    w = np.ones(len(rest_vectors)) if weights is None else np.asarray(weights, dtype=np.float64)
    m = np.einsum("k,tki,kj->tij", w, observed, rest_vectors)
    u, _, vt = np.linalg.svd(m)
    det = np.sign(np.linalg.det(u @ vt))
    det[det == 0] = 1.0
    d = np.ones((len(m), 3))
    d[:, 2] = det
    return (u * d[:, None, :]) @ vt


#: Weight of the previous frame's hinge axis beside the bend's normal (of length sin(bend)):
#: below a bend of about this many radians the twist of a straight limb, which no joint
#: position shows, is held where it was instead of spinning with the noise of the bend.
LIMB_AXIS_MEMORY = 0.02


def _limb_frame(upper, lower, fallback, cross_sign):
    """Frame ``(T, 3, 3)`` of an upper limb segment and the signed hinge angle ``(T,)``.

    Body z points from the distal joint to the proximal one (``-upper``); body y is the
    hinge axis (``cross_sign`` = +1 knee: axis +y; -1 elbow: axis -y). On a nearly straight
    limb the bend's plane says little, so the axis keeps to the side of the previous frame's
    (of ``fallback`` on the first frame) and a hyperextended limb gets a small negative angle
    instead of a half-turn of twist; the choice by the parent's lateral axis alone flipped
    the twist by about pi whenever the bend's plane crossed it (demo mocap: punch, dance).
    """
    a, b = _unit(upper), _unit(lower)
    cross = np.cross(a, b)
    n = cross_sign * cross
    f = fallback - np.sum(fallback * a, -1, keepdims=True) * a
    f = _unit(f)
    # Hyperextension (a small negative angle) only where the limb is nearly straight;
    # otherwise the bend is a flexion whatever the side, and the twist follows it.
    nearly_straight = np.sum(a * b, -1) > np.cos(np.deg2rad(15.0))
    side = np.ones(len(a))
    y = np.empty_like(a)
    reference = f[0]
    for t in range(len(a)):
        if nearly_straight[t] and np.dot(n[t], reference) < 0:
            side[t] = -1.0
        axis = side[t] * n[t] + LIMB_AXIS_MEMORY * reference
        axis = axis - np.dot(axis, a[t]) * a[t]
        norm = np.linalg.norm(axis)
        y[t] = axis / norm if norm > 1e-12 else f[t]
        # The next frame's reference: this axis carried onto the next upper bone.
        if t + 1 < len(a):
            carried = y[t] - np.dot(y[t], a[t + 1]) * a[t + 1]
            norm = np.linalg.norm(carried)
            reference = carried / norm if norm > 1e-6 else f[t + 1]
    z = -a
    x = np.cross(y, z)
    angle = np.arctan2(side * np.linalg.norm(cross, axis=-1), np.sum(a * b, -1))
    return np.stack([x, y, z], axis=-1), angle


def _wrap(angle, centre):
    return (angle - centre + np.pi) % (2 * np.pi) - np.pi + centre


#: A 3-hinge joint's step between frames beyond which the analytic angles are replaced by a
#: regularised solve (rad per frame); beneath it, the exact angles are kept.
EULER_MAX_STEP = 0.3
#: Weight of the step against the rotation's residual in that solve (rad^2 per rad^2).
EULER_SMOOTHNESS = 0.01
#: The regularised solve is kept only where its rotation is within this angle (rad) of the
#: exact one; beyond it the exact angles stand, swing and all.
EULER_MAX_ERROR = 0.1
#: Gauss-Newton iterations of that solve (8 and 20 gave the same angles on the demo mocap).
EULER_ITERATIONS = 8


def _axis_matrix(axis: str, angle: float) -> np.ndarray:
    """One hinge's rotation for one scalar angle (``_hinge_matrix`` is its per-frame array
    form; built through scipy it differs in the last bits, which the measured runs would not
    reproduce)."""
    c, s = np.cos(angle), np.sin(angle)
    if axis == "x":
        return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    if axis == "y":
        return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _smooth_euler_step(target: np.ndarray, previous: np.ndarray, order: str, lo: np.ndarray,
                       hi: np.ndarray) -> tuple[np.ndarray, float]:
    """Angles near ``previous`` whose rotation is near ``target``: Gauss-Newton on
    ``|log(R(q)^T target)|^2 + EULER_SMOOTHNESS |q - previous|^2``, kept in range.

    Near gimbal lock (the middle angle at +-pi/2) the exact angles swing the outer two by up
    to pi within a frame for a small change of rotation; a servo chasing that swing flails.
    The penalty spreads the swing over frames at a rotation error of a few degrees.
    """
    unit = dict(zip("xyz", np.eye(3)))

    def rotations(angles):
        return [_axis_matrix(axis, angle) for axis, angle in zip(order, angles)]

    def residual_of(m):
        return Rotation.from_matrix((m[0] @ m[1] @ m[2]).T @ target).as_rotvec()

    q = previous.copy()
    for _ in range(EULER_ITERATIONS):
        m = rotations(q)
        # Body-frame angular velocity per unit change of each angle.
        jac = np.stack([(m[1] @ m[2]).T @ unit[order[0]], m[2].T @ unit[order[1]], unit[order[2]]], axis=1)
        lhs = jac.T @ jac + EULER_SMOOTHNESS * np.eye(3)
        rhs = jac.T @ residual_of(m) - EULER_SMOOTHNESS * (q - previous)
        q = np.clip(q + np.linalg.solve(lhs, rhs), lo, hi)
    residual = residual_of(rotations(q))
    return q, float(np.linalg.norm(residual))


def _euler(rel: np.ndarray, order: str, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Intrinsic Euler angles ``(T, 3)`` of relative rotations in hinge ``order``.

    A rotation has two Euler triples, ``(a, b, c)`` and ``(a + pi, pi - b, c + pi)``, each
    up to turns: per frame, the one that fits the joint range ``[lo, hi]`` best is taken,
    ties broken by closeness to the previous frame (so trajectories stay continuous). Where
    even that one is more than ``EULER_MAX_STEP`` from the previous frame's angles (a
    rotation passing near gimbal lock, or one triple leaving the range), the angles come
    from :func:`_smooth_euler_step` instead. On the demo mocap at 30 fps, 40 of 1,189 frames
    had a hinge step over 1 rad (30 rad/s) before, 19 after: those left are at the range
    limits, where no angles near the previous frame's reach the rotation.
    """
    with warnings.catch_warnings():
        # At the lock scipy sets the third angle to zero and says so; the loop below
        # replaces such angles by continuous ones.
        warnings.filterwarnings("ignore", message="Gimbal lock detected")
        first = Rotation.from_matrix(rel).as_euler(order.upper())
    second = first + np.array([np.pi, 0.0, np.pi])
    second[:, 1] = np.pi - first[:, 1]
    centre = 0.5 * (lo + hi)
    cands = np.stack([_wrap(first, centre), _wrap(second, centre)], axis=1)  # (T, 2, 3)
    out = np.empty_like(first)
    prev = None
    for t in range(len(first)):
        options = cands[t]
        if prev is not None:
            # A hinge is not periodic: of the same angle up to turns, the turn nearest the
            # previous frame's (within the range) is the continuous one.
            turned = options + 2 * np.pi * np.round((prev - options) / (2 * np.pi))
            options = np.where((turned >= lo) & (turned <= hi), turned, options)
        cost = np.sum(np.maximum(lo - options, 0) + np.maximum(options - hi, 0), axis=-1)
        if prev is not None:
            cost = cost + 1e-3 * np.sum(np.abs(options - prev), axis=-1)
        chosen = options[int(np.argmin(cost))]
        if prev is not None and np.max(np.abs(chosen - prev)) > EULER_MAX_STEP:
            smooth, error = _smooth_euler_step(rel[t], prev, order, lo, hi)
            if error <= EULER_MAX_ERROR:
                chosen = smooth
        prev = chosen
        out[t] = prev
    return out


def _ankle_angles(shin: np.ndarray) -> np.ndarray:
    """Ankle (pitch y, roll x) ``(T, 2)`` that level the sole; neutral when upside down."""
    up = np.swapaxes(shin, 1, 2)[:, :, 2]  # world up in the shin's frame
    # foot z in the shin frame = Ry(a) Rx(b) z = (cos b sin a, -sin b, cos b cos a)
    roll = -np.arcsin(np.clip(up[:, 1], -1.0, 1.0))
    pitch = np.arctan2(up[:, 0], up[:, 2])
    # Levelling is meaningless with the shin horizontal or inverted: fade to neutral.
    weight = np.clip(up[:, 2] / 0.5, 0.0, 1.0)
    return np.stack([pitch * weight, roll * weight], axis=1)


def body_rotations(joints: np.ndarray, humanoid: Humanoid) -> tuple[dict, dict]:
    """World rotation of every body ``{name: (T, 3, 3)}`` and the knee/elbow angles."""
    x = np.asarray(joints, dtype=np.float64)
    rest = humanoid.rest
    I = skeleton.JOINT_INDEX

    def vec(frame_joint, targets):
        return np.stack([x[:, t] - x[:, frame_joint] for t in targets], axis=1)

    def rvec(frame_joint, targets):
        return np.stack([rest[t] - rest[frame_joint] for t in targets])

    R = {}
    groups = {
        "pelvis": (I["hip"], (I["r_hip"], I["l_hip"], I["spine"]), (1, 1, 1)),
        "abdomen": (I["spine"], (I["thorax"], I["l_shoulder"], I["r_shoulder"]), (2, 1, 1)),
        "thorax": (I["thorax"], (I["l_shoulder"], I["r_shoulder"], I["spine"]), (1, 1, 0.2)),
        "head": (I["thorax"], (I["neck_nose"], I["head"]), (1, 1)),
    }
    for body, (origin, targets, w) in groups.items():
        R[body] = kabsch(rvec(origin, targets), vec(origin, targets), w)
    hinge = {}
    lateral = lambda rot: rot[:, :, 1]  # noqa: E731  (parent's y axis, world)
    for side in ("r", "l"):
        hip, knee, ankle = (I[f"{side}_{n}"] for n in ("hip", "knee", "ankle"))
        R[f"{side}_thigh"], hinge[f"{side}_shin"] = _limb_frame(
            x[:, knee] - x[:, hip], x[:, ankle] - x[:, knee], lateral(R["pelvis"]), +1.0)
        shoulder, elbow, wrist = (I[f"{side}_{n}"] for n in ("shoulder", "elbow", "wrist"))
        R[f"{side}_upper_arm"], hinge[f"{side}_forearm"] = _limb_frame(
            x[:, elbow] - x[:, shoulder], x[:, wrist] - x[:, elbow], lateral(R["thorax"]), -1.0)
        shin = R[f"{side}_thigh"] @ _hinge_matrix("y", hinge[f"{side}_shin"])
        R[f"{side}_shin"] = shin
        R[f"{side}_forearm"] = R[f"{side}_upper_arm"] @ _hinge_matrix("-y", hinge[f"{side}_forearm"])
    return R, hinge


def _hinge_matrix(axis: str, angle: np.ndarray) -> np.ndarray:
    vec = {"x": [1, 0, 0], "y": [0, 1, 0], "-y": [0, -1, 0], "z": [0, 0, 1]}[axis]
    return Rotation.from_rotvec(np.outer(angle, vec)).as_matrix()


def retarget(joints: np.ndarray, humanoid: Humanoid, report: dict | None = None) -> np.ndarray:
    """``qpos`` ``(T, nq)`` whose forward kinematics reproduce ``joints`` ``(T, 17, 3)``.

    ``joints`` must be finite (see :func:`sanitize_joints`). If ``report`` is given, the
    number of hinge values clamped to their range is added under ``"clamped"``.
    """
    x = np.asarray(joints, dtype=np.float64)
    if x.ndim != 3 or x.shape[1:] != (J, 3):
        raise ValueError(f"expected joints of shape (T, {J}, 3), got {x.shape}")
    T = len(x)
    R, hinge = body_rotations(x, humanoid)
    qpos = np.zeros((T, humanoid.nq))
    qpos[:, 0:3] = x[:, skeleton.ROOT]
    quat = Rotation.from_matrix(R["pelvis"]).as_quat()[:, [3, 0, 1, 2]]
    # Keep the quaternion on one hemisphere over time (q and -q are the same rotation).
    for t in range(1, T):
        if np.dot(quat[t], quat[t - 1]) < 0:
            quat[t] = -quat[t]
    qpos[:, 3:7] = quat
    lo_all, hi_all = humanoid.hinge_range[:, 0], humanoid.hinge_range[:, 1]
    index = {name: i for i, name in enumerate(humanoid.hinge_names)}
    q = np.zeros((T, humanoid.num_hinges))
    for body, (parent, _) in BODIES.items():
        order = JOINT_ORDER.get(body, "")
        if not order:
            continue
        cols = [index[f"{body}_{axis}"] for axis in order]
        if body in hinge:
            q[:, cols[0]] = hinge[body]
        elif body.endswith("_foot"):
            q[:, cols] = _ankle_angles(R[body.replace("foot", "shin")])
        else:
            rel = np.swapaxes(R[parent], 1, 2) @ R[body]
            q[:, cols] = _euler(rel, order, lo_all[cols], hi_all[cols])
    lo, hi = lo_all, hi_all
    outside = (q < lo - 1e-9) | (q > hi + 1e-9)
    # The ankle angles are a heuristic (feet are unobserved), clamped by design: not counted.
    counted = np.array([not name.split("_")[1] == "foot" for name in humanoid.hinge_names])
    if report is not None:
        report["clamped"] = report.get("clamped", 0) + int(outside[:, counted].sum())
        by_hinge = report.setdefault("clamped_by_hinge", {})
        for i in np.flatnonzero(outside[:, counted].any(0)):
            name = str(np.array(humanoid.hinge_names)[counted][i])
            by_hinge[name] = by_hinge.get(name, 0) + int(outside[:, counted][:, i].sum())
    qpos[:, 7:] = np.clip(q, lo, hi)
    return qpos


def mpjpe(a: np.ndarray, b: np.ndarray) -> float:
    """Mean per-joint position error (same units as the input)."""
    return float(np.mean(np.linalg.norm(np.asarray(a) - np.asarray(b), axis=-1)))


# --- sanitising ---------------------------------------------------------------------

@dataclass(frozen=True)
class SanitizeLimits:
    """Thresholds of :func:`sanitize_joints` (defaults suit human motion in metres)."""

    max_missing_fraction: float = 0.2
    """Frames with NaN/inf joints are interpolated; more than this fraction is an error."""
    max_root_speed: float = 12.0
    """A root jump faster than this (m/s) is a teleport: the clip after it is shifted back."""
    min_frames: int = 8
    """Shorter clips (at the control rate) are rejected."""
    scale_tolerance: float = 2.0
    """The subject's size may differ from the humanoid's by at most this factor."""


def sanitize_joints(joints, fps: float, humanoid: Humanoid, source: str = "motion",
                    limits: SanitizeLimits = SanitizeLimits()) -> tuple[np.ndarray, dict]:
    """Repair or reject a world-frame joint sequence ``(T, 17, 3)`` before retargeting.

    Repairs (counted in the returned report): NaN/inf frames are linearly interpolated
    from their neighbours; a teleport (root faster than ``max_root_speed``) is undone by
    shifting the rest of the clip; the clip is moved vertically so that its feet touch
    the floor (lowest ankle at the humanoid's ankle height). Rejections raise
    :class:`InputError`: wrong shape, too short, too many missing frames, wrong scale
    (e.g. millimetres), degenerate (collapsed) skeletons.
    """
    x = np.array(joints, dtype=np.float64)
    if x.ndim != 3 or x.shape[1:] != (J, 3):
        raise InputError(source, f"expected joints of shape (T, {J}, 3), got {tuple(x.shape)}")
    T = len(x)
    if T < limits.min_frames:
        raise InputError(source, f"{T} frames; at least {limits.min_frames} are needed")
    if not np.isfinite(fps) or fps <= 0:
        raise InputError(source, f"invalid frame rate {fps!r}")
    report = {"interpolated_frames": 0, "teleports": 0, "ground_shift": 0.0}
    bad = ~np.all(np.isfinite(x), axis=(1, 2))
    # A collapsed skeleton (all bones ~0) is as unusable as NaN.
    bones = skeleton.bone_lengths(np.where(np.isfinite(x), x, 0.0))
    bad |= np.median(bones, axis=1) < 1e-4
    if bad.mean() > limits.max_missing_fraction:
        raise InputError(source, f"{int(bad.sum())} of {T} frames are missing or non-finite "
                                 f"(at most {limits.max_missing_fraction:.0%} can be repaired)")
    if bad.any():
        good = np.flatnonzero(~bad)
        t = np.arange(T)
        for j in range(J):
            for c in range(3):
                x[bad, j, c] = np.interp(t[bad], good, x[good, j, c])
        report["interpolated_frames"] = int(bad.sum())
    size = np.median(np.sum(skeleton.bone_lengths(x), axis=1))
    model_size = float(np.sum(skeleton.bone_lengths(humanoid.rest[None]))[()])
    ratio = size / model_size
    if not (1.0 / limits.scale_tolerance <= ratio <= limits.scale_tolerance):
        hint = ""
        for unit, factor in (("millimetres", 1000.0), ("centimetres", 100.0)):
            if 0.5 < ratio / factor < 2.0:
                hint = f"; it looks like {unit}, expected metres"
        raise InputError(source, f"skeleton is {ratio:.3g}x the humanoid's size{hint}")
    step = np.linalg.norm(np.diff(x[:, skeleton.ROOT], axis=0), axis=-1) * fps
    jumps = np.flatnonzero(step > limits.max_root_speed)
    for k in jumps:
        # Continue at the velocity of the frames around the jump, shifting what follows.
        before = x[k, skeleton.ROOT] - x[k - 1, skeleton.ROOT] if k > 0 else 0.0
        offset = x[k + 1, skeleton.ROOT] - x[k, skeleton.ROOT] - before
        x[k + 1:] -= offset
    report["teleports"] = int(len(jumps))
    feet = x[:, list(skeleton.FEET), 2]
    shift = humanoid.config.ankle_height - float(np.percentile(feet.min(axis=1), 2))
    x[..., 2] += shift
    report["ground_shift"] = shift
    return x, report


def resample(joints: np.ndarray, fps: float, target_fps: float) -> np.ndarray:
    """Linearly resample ``(T, ...)`` from ``fps`` to ``target_fps`` (first frame kept)."""
    x = np.asarray(joints, dtype=np.float64)
    if abs(fps - target_fps) < 1e-9:
        return x.copy()
    T = len(x)
    duration = (T - 1) / fps
    n = int(np.floor(duration * target_fps + 1e-9)) + 1
    t_new = np.arange(n) / target_fps * fps
    lo = np.clip(np.floor(t_new).astype(int), 0, T - 1)
    hi = np.clip(lo + 1, 0, T - 1)
    w = (t_new - lo).reshape((-1,) + (1,) * (x.ndim - 1))
    return (1 - w) * x[lo] + w * x[hi]


def reference_from_joints(joints, fps: float, humanoid: Humanoid, control_fps: float,
                          name: str = "motion", source: str | None = None,
                          limits: SanitizeLimits = SanitizeLimits()) -> ReferenceMotion:
    """Sanitise, resample to ``control_fps``, retarget: one :class:`ReferenceMotion`."""
    source = source or name
    x, report = sanitize_joints(joints, fps, humanoid, source, limits)
    x = resample(x, fps, control_fps)
    if len(x) < limits.min_frames:
        raise InputError(source, f"{len(x)} frames at {control_fps:g} fps; at least "
                                 f"{limits.min_frames} are needed")
    qpos = retarget(x, humanoid, report)
    qvel = humanoid.velocity(qpos, control_fps)
    fk = humanoid.forward_kinematics(qpos)
    report["retarget_mpjpe"] = mpjpe(fk, x)
    return ReferenceMotion(name, qpos, qvel, fk, float(control_fps), report)


def mirrored_reference(reference: ReferenceMotion, humanoid: Humanoid) -> ReferenceMotion:
    """The left/right mirror of a retargeted clip (world Y negated, left and right joints
    swapped), retargeted again onto ``humanoid``: the same motion performed the other way round
    (a left turn for a right one), named ``<name>~mirrored``."""
    joints = reference.joints[:, skeleton.FLIP_PERMUTATION].copy()
    joints[..., 1] = -joints[..., 1]
    out = reference_from_joints(joints, reference.fps, humanoid, reference.fps, f"{reference.name}~mirrored")
    out.report.update({k: v for k, v in reference.report.items() if k not in out.report}, mirrored=True)
    return out


def references_from_motion_set(motion, humanoid: Humanoid, control_fps: float = 30.0,
                               field_name: str = "joints_3d", source: str = "motion store",
                               limits: SanitizeLimits = SanitizeLimits()) -> list[ReferenceMotion]:
    """Retarget every sequence of a :class:`posetriplet.store.MotionSet`'s ``joints_3d``."""
    if field_name not in motion.frames:
        raise InputError(source, f"has no {field_name!r} frames (fields: {', '.join(motion.frames)})")
    fps = motion.sequence_fps()
    out = []
    for i, joints in enumerate(motion.split(field_name)):
        name = motion.names[i]
        out.append(reference_from_joints(joints, float(fps[i]), humanoid, control_fps, name,
                                         f"{source} sequence {name!r}", limits))
    return out
