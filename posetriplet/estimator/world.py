"""Camera-frame estimates -> world-frame motion for the imitator (Z up, feet on the ground).

:func:`camera_to_world_motion` does four things:

1. **Rotation.** With known extrinsics the camera-frame joints go through them
   (:func:`posetriplet.camera.camera_to_world`). Without, the up direction is recovered
   from the motion itself (:func:`estimate_up`):

   a. an initial guess: the camera's own up (``-y``), i.e. the camera is assumed
      roughly level (``initial_up = "camera"``, the default), or the mean torso
      direction (hip -> thorax unit vectors averaged over frames, ``"torso"``; replaced
      by the camera's up when more than ``max_torso_tilt_deg`` off it, as for crawling).
      Measured on the 20 demo clips under 5 random cameras each (ground-truth joints),
      the final up is off the true up by 6.2 degrees (median; 90th percentile 14) from the
      camera guess (7.5 without step b), by 12.9 (90th percentile 39) from the torso
      guess: people lean more than cameras pitch;
   b. a refinement from the ground contacts: in every frame the lower ankle along the
      current up is a candidate contact; frames whose lowest ankle is within
      ``contact_band`` of the ``ground_quantile`` height are contacts. Their positions lie
      on the ground plane, so every direction along which they spread by at least
      ``min_contact_spread`` (standard deviation, metres) — and that is roughly
      horizontal (within ``max_plane_tilt_deg`` of perpendicular to the guess) — is made
      perpendicular to up. Two such directions give the plane normal outright; one (a
      straight walk) fixes the tilt about that line and leaves the guess for the other
      axis; none (standing in place) keeps the guess. Contacts are re-picked along the
      refined up for ``refine_rounds`` rounds. (A walk towards a camera pitched 8 degrees
      down: 1.9 degrees off after the refinement; the same walk across the view: 8.1 —
      the walking line cannot tell the pitch about itself.)

   The world frame then has z = up, x = the camera's x axis made horizontal, y = z x x
   (so the camera looks roughly along +y), with the first frame's root above the origin.
2. **Bones.** With ``bone_lengths`` (16 in ``skeleton.BONES`` order: the humanoid's, or
   with ``WorldConfig.body == "estimated"`` the mean of all the store's estimates, chosen by
   ``jobs.estimate_motion``) every frame is rebuilt with those lengths and the estimated bone directions
   (:func:`posetriplet.skeleton.set_bone_lengths`; the root stays put).
3. **Ground.** The motion is shifted vertically so that the ``ground_quantile`` of the
   per-frame lowest ankle height equals ``ankle_height`` (the ankle joint's height above
   the floor in a planted foot: the humanoid's, 0.055 m for the demo subject). Known extrinsics get the
   same vertical correction, since depth errors of a monocular estimate move the body up
   and down in the world.
4. **Extrinsics.** The world-to-camera ``(R, t)`` of the result are returned, so that
   ``X_cam = X_world @ R.T + t`` holds for the motion before the bone-length reset.
"""

from __future__ import annotations

import numpy as np

from .. import skeleton
from ..camera import camera_to_world
from .config import WorldConfig

THORAX = skeleton.JOINT_INDEX["thorax"]
#: Ankle height of a planted foot when the config gives none (the demo subject's, metres).
DEFAULT_ANKLE_HEIGHT = 0.055


def _unit(v, axis=-1):
    return v / np.maximum(np.linalg.norm(v, axis=axis, keepdims=True), 1e-12)


def _lowest_feet(joints: np.ndarray, up: np.ndarray):
    feet = joints[:, list(skeleton.FEET)]  # (T, 2, 3)
    heights = feet @ up
    lower = heights.argmin(axis=1)
    rows = np.arange(len(joints))
    return feet[rows, lower], heights[rows, lower]


def estimate_up(joints: np.ndarray, config: WorldConfig = WorldConfig()) -> tuple[np.ndarray, str]:
    """The world up direction in the frame of ``joints`` ``(T, 17, 3)`` (camera frame),
    and how it was found: ``camera`` / ``torso`` (the guess), ``camera+line`` /
    ``torso+line`` (refined about one contact direction) or ``plane``."""
    joints = np.asarray(joints, dtype=np.float64)
    camera_up = np.array([0.0, -1.0, 0.0])
    up, method = camera_up, "camera"
    if config.initial_up == "torso":
        torso = _unit(_unit(joints[:, THORAX] - joints[:, skeleton.ROOT]).mean(axis=0))
        if np.degrees(np.arccos(np.clip(torso @ camera_up, -1, 1))) <= config.max_torso_tilt_deg:
            up, method = torso, "torso"
    elif config.initial_up != "camera":
        raise ValueError(f"unknown initial_up {config.initial_up!r}; known: camera, torso")
    guess, refined_by = up, 0
    # Contacts are picked by height along the current up, so a wrong guess picks a biased
    # set; a few rounds of pick -> refit settle it (measured: 3 rounds, then no change).
    for _ in range(config.refine_rounds):
        points, heights = _lowest_feet(joints, up)
        ground = np.quantile(heights, config.ground_quantile)
        contacts = points[heights <= ground + config.contact_band]
        if len(contacts) < 3:
            break
        centred = contacts - contacts.mean(axis=0)
        _, singular, directions = np.linalg.svd(centred, full_matrices=False)
        spread = singular / np.sqrt(len(contacts))
        horizontal = [d for d, s in zip(directions[:2], spread[:2])
                      if s >= config.min_contact_spread
                      and abs(d @ guess) <= np.sin(np.radians(config.max_plane_tilt_deg))]
        refined = guess.copy()
        for d in horizontal:  # orthonormal rows of the SVD: removing each projection is exact
            refined -= (refined @ d) * d
        up, refined_by = _unit(refined), len(horizontal)
    if refined_by == 2:
        return up, "plane"
    return up, f"{method}+line" if refined_by == 1 else method


def level_rotation(up: np.ndarray) -> np.ndarray:
    """Rotation ``(3, 3)`` from the camera frame to a world frame with z = ``up`` and x the
    camera's x axis made horizontal (rows are the world axes in camera coordinates)."""
    z = _unit(np.asarray(up, dtype=np.float64))
    x = np.array([1.0, 0.0, 0.0])
    x = x - (x @ z) * z
    if np.linalg.norm(x) < 1e-6:  # up along the camera's x axis: take the optical axis
        x = np.array([0.0, 0.0, 1.0]) - z[2] * z
    x = _unit(x)
    return np.stack([x, np.cross(z, x), z])


def ground_offset(joints_world: np.ndarray, config: WorldConfig = WorldConfig()) -> float:
    """Vertical shift that puts the feet of ``joints_world`` (Z up) on the ground."""
    feet = joints_world[:, list(skeleton.FEET), 2].min(axis=1)
    ankle = DEFAULT_ANKLE_HEIGHT if config.ankle_height is None else config.ankle_height
    return float(ankle - np.quantile(feet, config.ground_quantile))


def has_extrinsics(rotation, translation) -> bool:
    """Whether ``(R, t)`` are real extrinsics rather than the identity stored for "unknown"."""
    if rotation is None:
        return False
    t = np.zeros(3) if translation is None else np.asarray(translation, dtype=np.float64)
    return not (np.allclose(rotation, np.eye(3), atol=1e-9) and np.allclose(t, 0.0, atol=1e-9))


def camera_to_world_motion(joints_camera: np.ndarray, rotation: np.ndarray | None = None,
                           translation: np.ndarray | None = None, bone_lengths: np.ndarray | None = None,
                           config: WorldConfig = WorldConfig()) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
    """World-frame motion ``(T, 17, 3)`` from camera-frame joints (see the module docstring).

    Returns ``(joints_world, R, t, info)``: the world-to-camera extrinsics of the result
    and ``info`` = ``{"up": how it was found, "ground_shift": metres}``.
    """
    x_cam = np.asarray(joints_camera, dtype=np.float64)
    if x_cam.ndim != 3 or x_cam.shape[1:] != (skeleton.NUM_JOINTS, 3) or not len(x_cam):
        raise ValueError(f"expected joints of shape (T > 0, {skeleton.NUM_JOINTS}, 3), got {x_cam.shape}")
    if rotation is not None:
        rotation = np.asarray(rotation, dtype=np.float64)
        translation = np.zeros(3) if translation is None else np.asarray(translation, dtype=np.float64)
        world = camera_to_world(x_cam, rotation, translation)
        info = {"up": "extrinsics"}
    else:
        up, method = estimate_up(x_cam, config)
        level = level_rotation(up)  # world = cam @ level.T + offset
        world = x_cam @ level.T
        offset = -np.array([world[0, skeleton.ROOT, 0], world[0, skeleton.ROOT, 1], 0.0])
        world = world + offset
        # X_cam = (X_world - offset) @ level  ->  R = level.T, t = -level.T @ offset
        rotation, translation = level.T, -level.T @ offset
        info = {"up": method}
    if bone_lengths is not None and config.reset_bone_lengths:
        world = skeleton.set_bone_lengths(world, np.asarray(bone_lengths, dtype=np.float64))
    shift = ground_offset(world, config)
    world[..., 2] += shift
    # The camera stays where it was in the world; shifting the body up by `shift` is the
    # camera moving down by it: t' = t - R @ (0, 0, shift).
    translation = translation - rotation @ np.array([0.0, 0.0, shift])
    info["ground_shift"] = shift
    return world.astype(np.float32), rotation, translation, info
