"""Round-0 reference motion, from no data at all: a procedural motion prior.

Before the estimator exists there is no pose to imitate. The paper lets its humanoid find
walking by itself along random root paths (thousands of PPO iterations); a CPU budget of
minutes cannot discover a gait, and a humanoid that only glides teaches the estimator one
pose. So round 0 gives the imitator something to track: kinematic motion generated from a
few hand-set rules in the humanoid's joint space, which the imitator then makes physical.

Each sequence belongs to one family — upright (the rest), bending over
(``bend_probability``), on the floor (``floor_probability``: lying prone, supine or on the
side, or crawling on hands and knees) or tumbling through any orientation
(``tumble_probability``: rolls, flips) — and is built on a random root path
(:func:`.trajectories.random_root_path`, slow for the floor families) from three layers of
hinge angles, clipped to the humanoid's joint ranges:

- **gait**: a walking cycle whose frequency and amplitude follow the path speed (hips
  swing in antiphase, knees flex in the swing phase, arms swing against the legs, the
  trunk leans with speed); it fades out when the path slows to a stop;
- **gestures**: every hinge moves between random key angles (PCHIP, so no overshoot)
  about a natural centre, with a per-sequence activity level scaling how far — arms
  reach, wave and cross, the trunk bends and twists, the head looks around;
- **crouching**: a per-sequence crouch level, itself moving between keys, flexes both hips
  and knees together (squats, lunges) and leans the trunk forward.

The root follows the path's heading with a small random lean (or the family's pitch and
roll, moving between keys); its height is whatever puts the lowest body point on the floor in
every frame (a foot's sole, or any other joint with a body's thickness of clearance). Nothing here is fitted to any data: the
angles are anatomical rules of thumb (degrees in :data:`GESTURES`), documented here.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import PchipInterpolator

from .. import skeleton
from ..humanoid.model import Humanoid
from .task_config import BootstrapConfig, TrajectoryConfig  # noqa: F401  (re-exported)
from .trajectories import random_root_path

#: Natural centre and spread (degrees) of every hinge's gestures, by body kind and axis.
#: Signs as in :mod:`posetriplet.humanoid.model`: +y swings a limb backwards, flexes a knee or
#: an elbow and bends the trunk forward; +x abducts a left limb (mirrored on the right).
GESTURES: dict[str, dict[str, tuple[float, float]]] = {
    "thigh": {"y": (-8.0, 22.0), "x": (6.0, 10.0), "z": (0.0, 12.0)},
    "shin": {"y": (18.0, 20.0)},
    "foot": {"y": (0.0, 10.0), "x": (0.0, 6.0)},
    "abdomen": {"y": (8.0, 22.0), "x": (0.0, 10.0), "z": (0.0, 22.0)},
    "thorax": {"y": (3.0, 8.0), "x": (0.0, 7.0), "z": (0.0, 10.0)},
    "head": {"y": (5.0, 18.0), "x": (0.0, 10.0), "z": (0.0, 30.0)},
    "upper_arm": {"y": (-15.0, 55.0), "x": (20.0, 40.0), "z": (0.0, 40.0)},
    "forearm": {"y": (35.0, 40.0)},
}


def _keyed(rng: np.random.Generator, t: np.ndarray, key_seconds: tuple[float, float], n: int) -> np.ndarray:
    """``n`` smooth random curves ``(T, n)`` in about [-1, 1] through standard-normal keys."""
    keys = [0.0]
    while keys[-1] < t[-1]:
        keys.append(keys[-1] + rng.uniform(*key_seconds))
    values = np.clip(rng.standard_normal((len(keys), n)), -2.0, 2.0) * 0.6
    return PchipInterpolator(np.array(keys), values, axis=0)(t)


def _hinge_table(humanoid: Humanoid):
    """Per hinge: (body kind, axis, side sign for x/z mirroring)."""
    out = []
    for name in humanoid.hinge_names:
        body, axis = name.rsplit("_", 1)
        kind = body[2:] if body[:2] in ("l_", "r_") else body
        mirror = -1.0 if body.startswith("r_") and axis in "xz" else 1.0
        out.append((body, kind, axis, mirror))
    return out


FAMILIES = ("upright", "bend", "floor", "tumble")
#: Clearance of a joint above the floor when it is the lowest point (a body's half thickness).
JOINT_CLEARANCE = 0.06


def pick_family(config: BootstrapConfig, rng: np.random.Generator) -> str:
    weights = np.array([0.0, config.bend_probability, config.floor_probability, config.tumble_probability])
    weights[0] = max(0.0, 1.0 - weights[1:].sum())
    return str(rng.choice(FAMILIES, p=weights / weights.sum()))


def procedural_qpos(humanoid: Humanoid, config: BootstrapConfig, trajectory: TrajectoryConfig, fps: float,
                    rng: np.random.Generator, family: str | None = None) -> np.ndarray:
    """One sequence of ``qpos`` ``(T, nq)`` of ``family`` (default: drawn; module docstring)."""
    T = int(round(config.seconds * fps)) + 1
    t = np.arange(T) / fps
    family = family or pick_family(config, rng)
    if family not in FAMILIES:
        raise ValueError(f"unknown family {family!r}; known: {', '.join(FAMILIES)}")
    still = family != "upright" or rng.random() < config.still_probability
    slow = (0.0, 0.5) if family == "floor" else (0.0, 0.25)
    path_cfg = trajectory if not still else TrajectoryConfig(**{**trajectory.__dict__, "speed_range": slow})
    path = random_root_path(rng, path_cfg, fps, num_frames=T)
    speed = np.linalg.norm(path.velocity, axis=-1)
    table = _hinge_table(humanoid)
    deg = np.pi / 180.0
    activity = rng.uniform(*config.activity)
    gesture = _keyed(rng, t, config.key_seconds, len(table))
    q = np.zeros((T, len(table)))
    for h, (body, kind, axis, mirror) in enumerate(table):
        centre, spread = GESTURES[kind][axis]
        q[:, h] = mirror * centre * deg + activity * spread * deg * gesture[:, h]

    # Gait: cycle frequency and amplitude grow with speed; fades out below 0.15 m/s.
    fade = np.clip((speed - 0.05) / 0.25, 0.0, 1.0)
    phase = 2 * np.pi * np.cumsum(0.75 + 0.3 * speed) / fps + rng.uniform(0, 2 * np.pi)
    hip_amp = np.minimum(0.6, 0.25 + 0.12 * speed) * fade
    knee_amp = (0.6 + 0.25 * speed) * fade
    arm_amp = (0.2 + 0.12 * speed) * fade
    index = {f"{b}_{a}": i for i, (b, _, a, _) in enumerate(table)}
    for side, shift in (("r", 0.0), ("l", np.pi)):
        p = phase + shift
        q[:, index[f"{side}_thigh_y"]] += -hip_amp * np.sin(p)
        q[:, index[f"{side}_shin_y"]] += knee_amp * np.maximum(0.0, np.cos(p + 0.5)) ** 1.5
        q[:, index[f"{side}_upper_arm_y"]] += arm_amp * np.sin(p)
    q[:, index["abdomen_y"]] += 0.06 * speed

    if family == "upright" and rng.random() < config.crouch_probability:
        crouch = config.max_crouch * np.clip(_keyed(rng, t, (1.0, 2.5), 1)[:, 0] + 0.3, 0.0, 1.0)
        for side in ("r", "l"):
            q[:, index[f"{side}_thigh_y"]] -= 80 * deg * crouch
            q[:, index[f"{side}_shin_y"]] += 110 * deg * crouch
            q[:, index[f"{side}_foot_y"]] -= 25 * deg * crouch
        q[:, index["abdomen_y"]] += 30 * deg * crouch

    lean = np.deg2rad(config.lean_deg) * _keyed(rng, t, (1.0, 3.0), 2)
    pitch, roll = lean[:, 0], lean[:, 1]
    if family == "bend":
        # Bend from the hips: the pelvis pitches forward, the thighs swing forward relative to it
        # (negative y) to stay under the body.
        bend = np.deg2rad(100.0) * np.clip(_keyed(rng, t, (1.0, 2.5), 1)[:, 0] + 0.5, 0.0, 1.0)
        pitch = pitch + bend
        keep = rng.uniform(0.75, 1.0)
        for side in ("r", "l"):
            q[:, index[f"{side}_thigh_y"]] -= keep * bend
    elif family == "floor":
        pose = str(rng.choice(("prone", "supine", "side", "crawl")))
        wobble = np.deg2rad(15.0) * _keyed(rng, t, (1.0, 3.0), 2)
        pitch = {"prone": np.pi / 2, "supine": -np.pi / 2, "side": 0.0, "crawl": np.pi / 2}[pose] + wobble[:, 0]
        roll = (np.pi / 2 * rng.choice((-1.0, 1.0)) if pose == "side" else 0.0) + wobble[:, 1]
        if pose == "crawl":
            # Hands and knees: thighs and upper arms point down at the floor, shins lie on it.
            crawl_phase = 2 * np.pi * np.cumsum(0.4 + 0.8 * speed) / fps
            for side, shift in (("r", 0.0), ("l", np.pi)):
                swing = 0.3 * np.sin(crawl_phase + shift) * fade
                q[:, index[f"{side}_thigh_y"]] += -np.pi / 2 + swing
                q[:, index[f"{side}_shin_y"]] += np.pi / 2 - GESTURES["shin"]["y"][0] * deg
                q[:, index[f"{side}_upper_arm_y"]] += -np.pi / 2 - GESTURES["upper_arm"]["y"][0] * deg - swing
                q[:, index[f"{side}_forearm_y"]] -= GESTURES["forearm"]["y"][0] * deg
    elif family == "tumble":
        turns = rng.uniform(0.3, 1.5)
        pitch = pitch + 2 * np.pi * turns * _keyed(rng, t, (1.5, 3.0), 1)[:, 0]
        roll = roll + np.deg2rad(60.0) * _keyed(rng, t, (1.0, 3.0), 1)[:, 0]

    q = np.clip(q, humanoid.hinge_range[:, 0], humanoid.hinge_range[:, 1])
    qpos = np.zeros((T, humanoid.nq))
    qpos[:, 7:] = q
    qpos[:, 0:2] = path.position
    qpos[:, 3:7] = _quaternion(path.heading, pitch, roll)
    # Lowest body point on the floor: the ankle sits ankle_height above its sole, any other
    # joint a body's thickness above the floor.
    joints = humanoid.forward_kinematics(qpos)
    clearance = np.full(skeleton.NUM_JOINTS, JOINT_CLEARANCE)
    clearance[list(skeleton.FEET)] = humanoid.config.ankle_height
    qpos[:, 2] = (clearance - joints[..., 2]).max(axis=1)
    return qpos


def _quaternion(yaw: np.ndarray, pitch: np.ndarray, roll: np.ndarray) -> np.ndarray:
    """MuJoCo quaternions (w, x, y, z) of ``R = Rz(yaw) Ry(pitch) Rx(roll)``."""
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    return np.stack([cy * cp * cr + sy * sp * sr, cy * cp * sr - sy * sp * cr,
                     cy * sp * cr + sy * cp * sr, sy * cp * cr - cy * sp * sr], axis=-1)


def bootstrap_motion(humanoid: Humanoid, config: BootstrapConfig, trajectory: TrajectoryConfig, fps: float):
    """``config.sequences`` procedural sequences as a :class:`~posetriplet.store.MotionSet`
    (world ``joints_3d`` and ``qpos`` at ``fps``), deterministic given ``config.seed``."""
    from ..store import MotionSet

    rng = np.random.default_rng([config.seed, 21])
    names, frames = [], []
    for i in range(config.sequences):
        family = pick_family(config, rng)
        qpos = procedural_qpos(humanoid, config, trajectory, fps, rng, family)
        names.append(f"bootstrap_{i:04d}_{family}")
        frames.append({"joints_3d": humanoid.forward_kinematics(qpos).astype(np.float32), "qpos": qpos})
    return MotionSet.from_sequences(names, frames, per_sequence={"fps": np.full(len(names), float(fps))},
                                    fps=float(fps), attrs={"bootstrap": True})
