"""The simulated humanoid: MJCF from a subject's proportions, retargeting, kinematics."""

from .model import Humanoid, HumanoidConfig, fit_rest_pose, rest_pose_from_bone_lengths
from .retarget import (ReferenceMotion, SanitizeLimits, reference_from_joints,
                       references_from_motion_set, retarget, sanitize_joints)

__all__ = ["Humanoid", "HumanoidConfig", "fit_rest_pose", "rest_pose_from_bone_lengths",
           "ReferenceMotion", "SanitizeLimits", "reference_from_joints",
           "references_from_motion_set", "retarget", "sanitize_joints"]
