"""The Human3.6M 17-joint skeleton and conversions from other keypoint layouts.

Joint order is VideoPose3D's (and the demo data's)::

    0 hip  1 r_hip  2 r_knee  3 r_ankle  4 l_hip  5 l_knee  6 l_ankle  7 spine
    8 thorax  9 neck_nose  10 head  11 l_shoulder  12 l_elbow  13 l_wrist
    14 r_shoulder  15 r_elbow  16 r_wrist

Every array of joints in the project has this order on its joint axis (``-2`` for
``(..., 17, 3)`` positions and ``(..., 17, 2)`` keypoints).
"""

from __future__ import annotations

import numpy as np

NAME = "h36m17"

JOINT_NAMES: tuple[str, ...] = (
    "hip", "r_hip", "r_knee", "r_ankle", "l_hip", "l_knee", "l_ankle", "spine",
    "thorax", "neck_nose", "head", "l_shoulder", "l_elbow", "l_wrist",
    "r_shoulder", "r_elbow", "r_wrist",
)
NUM_JOINTS = len(JOINT_NAMES)
JOINT_INDEX: dict[str, int] = {name: i for i, name in enumerate(JOINT_NAMES)}

PARENTS: tuple[int, ...] = (-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 9, 8, 11, 12, 8, 14, 15)

LEFT_JOINTS: tuple[int, ...] = (4, 5, 6, 11, 12, 13)
RIGHT_JOINTS: tuple[int, ...] = (1, 2, 3, 14, 15, 16)

#: Bones as (parent, child) pairs, one per non-root joint, in joint order.
BONES: tuple[tuple[int, int], ...] = tuple(
    (PARENTS[j], j) for j in range(NUM_JOINTS) if PARENTS[j] >= 0
)

FEET: tuple[int, ...] = (JOINT_INDEX["r_ankle"], JOINT_INDEX["l_ankle"])
HANDS: tuple[int, ...] = (JOINT_INDEX["r_wrist"], JOINT_INDEX["l_wrist"])
HEAD = JOINT_INDEX["head"]
ROOT = JOINT_INDEX["hip"]


def flip_permutation() -> np.ndarray:
    """Index array that swaps left and right joints (``x[..., perm, :]``)."""
    perm = np.arange(NUM_JOINTS)
    perm[list(LEFT_JOINTS)] = RIGHT_JOINTS
    perm[list(RIGHT_JOINTS)] = LEFT_JOINTS
    return perm


FLIP_PERMUTATION = flip_permutation()


def bone_lengths(joints: np.ndarray) -> np.ndarray:
    """Bone lengths ``(..., 16)`` of joint positions ``(..., 17, D)``, in ``BONES`` order."""
    parents, children = np.array(BONES).T
    return np.linalg.norm(joints[..., children, :] - joints[..., parents, :], axis=-1)


def _symmetric(lengths: np.ndarray) -> np.ndarray:
    child_of_bone = [c for _, c in BONES]
    flipped = [child_of_bone.index(FLIP_PERMUTATION[c]) for c in child_of_bone]
    return 0.5 * (lengths + lengths[flipped])


def median_bone_lengths(joints: np.ndarray) -> np.ndarray:
    """Per-bone median length over all frames of ``(T, 17, 3)``, made left/right symmetric."""
    return _symmetric(np.median(bone_lengths(joints).reshape(-1, len(BONES)), axis=0))


def mean_bone_lengths(joints: np.ndarray) -> np.ndarray:
    """Per-bone mean length over the finite frames of ``(T, 17, 3)``, made left/right symmetric."""
    lengths = bone_lengths(np.asarray(joints, dtype=np.float64)).reshape(-1, len(BONES))
    lengths = lengths[np.isfinite(lengths).all(axis=1)]
    if not len(lengths):
        raise ValueError("no frame with every joint finite to measure bone lengths on")
    return _symmetric(lengths.mean(axis=0))


def set_bone_lengths(joints: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Rescale every bone of ``(..., 17, 3)`` to ``lengths`` (16,), keeping bone directions.

    The root stays where it is; children are rebuilt parent first, so the result has
    exactly the given proportions.
    """
    out = np.array(joints, dtype=np.float64, copy=True)
    for bone, (parent, child) in enumerate(BONES):
        direction = joints[..., child, :] - joints[..., parent, :]
        norm = np.linalg.norm(direction, axis=-1, keepdims=True)
        direction = direction / np.maximum(norm, 1e-9)
        out[..., child, :] = out[..., parent, :] + lengths[bone] * direction
    return out.astype(joints.dtype, copy=False)


# --- Other layouts ----------------------------------------------------------------

#: Indices of the 17 VideoPose3D joints in Human3.6M's original 32-joint layout
#: (the joints VideoPose3D's ``prepare_data_h36m.py`` keeps).
H36M32_TO_17: tuple[int, ...] = (0, 1, 2, 3, 6, 7, 8, 12, 13, 14, 15, 17, 18, 19, 25, 26, 27)

COCO17_NAMES: tuple[str, ...] = (
    "nose", "l_eye", "r_eye", "l_ear", "r_ear", "l_shoulder", "r_shoulder",
    "l_elbow", "r_elbow", "l_wrist", "r_wrist", "l_hip", "r_hip", "l_knee",
    "r_knee", "l_ankle", "r_ankle",
)

LAYOUTS = ("h36m17", "coco17", "h36m32")


def h36m32_to_h36m17(joints: np.ndarray) -> np.ndarray:
    """Select the 17 VideoPose3D joints from Human3.6M's 32-joint arrays ``(..., 32, D)``."""
    if joints.shape[-2] != 32:
        raise ValueError(f"expected 32 joints on axis -2, got {joints.shape[-2]}")
    return joints[..., list(H36M32_TO_17), :]


def coco17_to_h36m17(keypoints: np.ndarray, confidence: np.ndarray | None = None):
    """Map COCO-17 keypoints ``(..., 17, D)`` to H36M-17, the common-practice way.

    - hip = midpoint of the hips; thorax = midpoint of the shoulders;
    - spine = midpoint of hip and thorax;
    - neck_nose = the nose;
    - head = midpoint of the eyes pushed away from the thorax by half the
      thorax-to-eyes distance (COCO has no top-of-head point; this estimates it);
    - limbs map one to one.

    A derived joint's confidence is the minimum of the confidences it is built from.
    Returns ``(keypoints_h36m, confidence_h36m or None)``.
    """
    if keypoints.shape[-2] != 17:
        raise ValueError(f"expected 17 COCO joints on axis -2, got {keypoints.shape[-2]}")
    c = {name: i for i, name in enumerate(COCO17_NAMES)}
    k = keypoints
    out = np.zeros_like(k)

    def mid(a, b):
        return 0.5 * (k[..., c[a], :] + k[..., c[b], :])

    hip = mid("l_hip", "r_hip")
    thorax = mid("l_shoulder", "r_shoulder")
    eyes = mid("l_eye", "r_eye")
    out[..., 0, :] = hip
    out[..., 7, :] = 0.5 * (hip + thorax)
    out[..., 8, :] = thorax
    out[..., 9, :] = k[..., c["nose"], :]
    out[..., 10, :] = eyes + 0.5 * (eyes - thorax)
    one_to_one = {
        1: "r_hip", 2: "r_knee", 3: "r_ankle", 4: "l_hip", 5: "l_knee", 6: "l_ankle",
        11: "l_shoulder", 12: "l_elbow", 13: "l_wrist",
        14: "r_shoulder", 15: "r_elbow", 16: "r_wrist",
    }
    for h, name in one_to_one.items():
        out[..., h, :] = k[..., c[name], :]
    if confidence is None:
        return out, None
    s = confidence
    conf = np.zeros_like(s)

    def cmin(*names):
        return np.min(np.stack([s[..., c[n]] for n in names], axis=-1), axis=-1)

    conf[..., 0] = cmin("l_hip", "r_hip")
    conf[..., 7] = cmin("l_hip", "r_hip", "l_shoulder", "r_shoulder")
    conf[..., 8] = cmin("l_shoulder", "r_shoulder")
    conf[..., 9] = s[..., c["nose"]]
    conf[..., 10] = cmin("l_eye", "r_eye", "l_shoulder", "r_shoulder")
    for h, name in one_to_one.items():
        conf[..., h] = s[..., c[name]]
    return out, conf


def to_h36m17(keypoints: np.ndarray, layout: str, confidence: np.ndarray | None = None):
    """Convert ``keypoints`` of a named layout (``LAYOUTS``) to H36M-17."""
    if layout == "h36m17":
        return keypoints, confidence
    if layout == "coco17":
        return coco17_to_h36m17(keypoints, confidence)
    if layout == "h36m32":
        conf = None if confidence is None else confidence[..., list(H36M32_TO_17)]
        return h36m32_to_h36m17(keypoints), conf
    raise ValueError(f"unknown layout {layout!r}; known layouts: {', '.join(LAYOUTS)}")
