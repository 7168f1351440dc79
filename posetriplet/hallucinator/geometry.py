"""World-frame geometry of in-betweening windows (torch): heading frames, interpolation, bones.

The network sees every window in the **heading frame of its last context frame**: origin
under that frame's root (on the ground plane), +x the way the body faces, Z up. Heights
stay absolute, so the ground is where it was; yaw and horizontal position are factored
out, which is why training needs no yaw augmentation.

The baselines the benchmark compares against live here too, since the model's output is
a residual over one of them (:func:`lerp`): :func:`zero_velocity`, :func:`lerp` and
:func:`hermite` (cubic, with the context's last velocity as the start tangent).
"""

from __future__ import annotations

import torch

from .. import skeleton

_L_HIP, _R_HIP = skeleton.JOINT_INDEX["l_hip"], skeleton.JOINT_INDEX["r_hip"]
_L_SHOULDER, _R_SHOULDER = skeleton.JOINT_INDEX["l_shoulder"], skeleton.JOINT_INDEX["r_shoulder"]
_PARENTS, _CHILDREN = (list(x) for x in zip(*skeleton.BONES))


def heading(pose: torch.Tensor) -> torch.Tensor:
    """Facing angle (radians about Z, 0 = +x) of poses ``(..., 17, 3)``.

    The left-minus-right vector of hips and shoulders together (one of them is usually
    horizontal even when the other is not, e.g. in a cartwheel) crossed with up.
    """
    side = (pose[..., _L_HIP, :] - pose[..., _R_HIP, :]) + (pose[..., _L_SHOULDER, :] - pose[..., _R_SHOULDER, :])
    # forward = side x up = (side_y, -side_x, 0)
    return torch.atan2(-side[..., 0], side[..., 1])


def yaw_matrix(angle: torch.Tensor) -> torch.Tensor:
    """Rotations ``(..., 3, 3)`` about Z by ``angle``."""
    c, s = torch.cos(angle), torch.sin(angle)
    zero, one = torch.zeros_like(c), torch.ones_like(c)
    return torch.stack([torch.stack([c, -s, zero], -1), torch.stack([s, c, zero], -1),
                        torch.stack([zero, zero, one], -1)], -2)


def heading_frame(pose: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """``(origin (..., 3), rotation (..., 3, 3))`` of the heading frame of ``(..., 17, 3)``:
    world = local @ rotation.T + origin."""
    origin = pose[..., skeleton.ROOT, :].clone()
    origin[..., 2] = 0.0
    return origin, yaw_matrix(heading(pose))


def to_local(x: torch.Tensor, origin: torch.Tensor, rotation: torch.Tensor) -> torch.Tensor:
    """World points ``(B, ..., 3)`` into the frame ``(origin (B, 3), rotation (B, 3, 3))``."""
    shape = x.shape
    flat = x.reshape(shape[0], -1, 3)
    return ((flat - origin[:, None]) @ rotation).reshape(shape)


def to_world(x: torch.Tensor, origin: torch.Tensor, rotation: torch.Tensor) -> torch.Tensor:
    """Inverse of :func:`to_local`."""
    shape = x.shape
    flat = x.reshape(shape[0], -1, 3)
    return (flat @ rotation.transpose(-1, -2) + origin[:, None]).reshape(shape)


def mirror(x: torch.Tensor) -> torch.Tensor:
    """Left/right mirror of world joints ``(..., 17, 3)``: Y negated, left and right swapped."""
    out = x[..., skeleton.FLIP_PERMUTATION, :].clone()
    out[..., 1] = -out[..., 1]
    return out


# --- interpolation baselines -------------------------------------------------------------

def _weights(gap: int, like: torch.Tensor) -> torch.Tensor:
    return torch.arange(1, gap + 1, dtype=like.dtype, device=like.device) / (gap + 1)


def zero_velocity(last: torch.Tensor, target: torch.Tensor, gap: int) -> torch.Tensor:
    """The last context frame held through the gap: ``(B, gap, ...)``."""
    return last[:, None].expand(last.shape[0], gap, *last.shape[1:]).clone()


def lerp(last: torch.Tensor, target: torch.Tensor, gap: int) -> torch.Tensor:
    """Linear interpolation from the last context frame to the target: ``(B, gap, ...)``."""
    w = _weights(gap, last).reshape((1, gap) + (1,) * (last.dim() - 1))
    return last[:, None] + w * (target - last)[:, None]


def hermite(before_last: torch.Tensor, last: torch.Tensor, target: torch.Tensor, gap: int) -> torch.Tensor:
    """Cubic Hermite from the last context frame to the target: ``(B, gap, ...)``.

    Start tangent: the context's last velocity (``last - before_last`` per frame); end
    tangent: the mean velocity across the gap (``(target - last) / (gap + 1)``), since one
    target frame has no velocity of its own.
    """
    s = _weights(gap, last).reshape((1, gap) + (1,) * (last.dim() - 1))
    span = gap + 1
    m0 = (last - before_last)[:, None] * span
    m1 = (target - last)[:, None]
    h00, h10 = 2 * s ** 3 - 3 * s ** 2 + 1, s ** 3 - 2 * s ** 2 + s
    h01, h11 = -2 * s ** 3 + 3 * s ** 2, s ** 3 - s ** 2
    return h00 * last[:, None] + h10 * m0 + h01 * target[:, None] + h11 * m1


BASES = ("lerp", "hermite")


def interpolate(kind: str, context: torch.Tensor, target: torch.Tensor, gap: int) -> torch.Tensor:
    """The interpolation ``kind`` (``lerp`` or ``hermite``) of a context ``(B, C, ...)``
    (``C >= 2`` for ``hermite``) to the target: ``(B, gap, ...)``."""
    if kind == "lerp":
        return lerp(context[:, -1], target, gap)
    if kind == "hermite":
        return hermite(context[:, -2], context[:, -1], target, gap)
    raise ValueError(f"unknown interpolation {kind!r}; known: {', '.join(BASES)}")


# --- bones -----------------------------------------------------------------------------

def bone_lengths(joints: torch.Tensor) -> torch.Tensor:
    """Bone lengths ``(..., 16)`` of ``(..., 17, 3)``, in ``skeleton.BONES`` order."""
    return torch.linalg.norm(joints[..., _CHILDREN, :] - joints[..., _PARENTS, :], dim=-1)


def set_bone_lengths(joints: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
    """Rebuild ``(..., 17, 3)`` parent first with bone ``lengths`` ``(..., 16)``, keeping the
    root and every bone's direction (differentiable, so training sees the final output)."""
    out = [None] * skeleton.NUM_JOINTS
    out[skeleton.ROOT] = joints[..., skeleton.ROOT, :]
    for bone, (parent, child) in enumerate(skeleton.BONES):
        direction = joints[..., child, :] - joints[..., parent, :]
        direction = direction / torch.linalg.norm(direction, dim=-1, keepdim=True).clamp_min(1e-6)
        out[child] = out[parent] + lengths[..., bone:bone + 1] * direction
    return torch.stack(out, dim=-2)


def interpolated_bone_lengths(last: torch.Tensor, target: torch.Tensor, gap: int) -> torch.Tensor:
    """Bone lengths ``(B, gap, 16)`` blended linearly from the last context frame to the target."""
    return lerp(bone_lengths(last), bone_lengths(target), gap)

