"""The simulated humanoid: MJCF from a subject's proportions, retargeting, kinematics.

Names are imported lazily so that ``posetriplet.humanoid.config`` (used by the config
schema) does not load MuJoCo.
"""

from importlib import import_module

_EXPORTS = {
    "Humanoid": "model", "fit_rest_pose": "model", "rest_pose_from_bone_lengths": "model",
    "HumanoidConfig": "config", "ReferenceMotion": "retarget", "SanitizeLimits": "retarget",
    "reference_from_joints": "retarget", "references_from_motion_set": "retarget",
    "retarget": "retarget", "sanitize_joints": "retarget",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name):
    if name in _EXPORTS:
        return getattr(import_module(f".{_EXPORTS[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
