"""Which body a reference is imitated on (``imitate.reference_humanoid``)."""

import numpy as np

from posetriplet import skeleton
from posetriplet.config import load_config
from posetriplet.humanoid.model import DEFAULT_BONE_LENGTHS, rest_pose_from_bone_lengths
from posetriplet.imitator.imitate import humanoid_attrs, reference_humanoid
from posetriplet.store import MotionSet


def _motion(attrs):
    joints = np.zeros((3, 17, 3), np.float32)
    return MotionSet.from_sequences(["s"], [{"joints_3d": joints}], per_sequence={"fps": np.array([30.0])},
                                    fps=30.0, attrs=attrs)


def test_the_body_comes_from_what_the_reference_records():
    config = load_config("smoke")
    fitted = np.asarray(DEFAULT_BONE_LENGTHS) * np.linspace(0.8, 1.1, 16)
    # the estimate stage's record
    built = reference_humanoid(_motion({"body": {"bone_lengths": fitted.tolist(), "from": "estimates"}}), config)
    np.testing.assert_allclose(skeleton.bone_lengths(built.rest), fitted, atol=1e-9)
    assert built.config == config.imitator.humanoid  # the physics settings stay the profile's
    # an imitated (or hallucinated) store's record of the humanoid it was simulated on
    again = reference_humanoid(_motion({"humanoid": humanoid_attrs(built)}), config)
    np.testing.assert_allclose(again.rest, built.rest, atol=1e-6)
    # nothing recorded (round 0, a mocap file): the profile's body
    exact = rest_pose_from_bone_lengths(DEFAULT_BONE_LENGTHS)
    for reference in (None, _motion({})):
        np.testing.assert_array_equal(reference_humanoid(reference, config).rest, exact)
    # the profile's body as a store records it, rounded to 1 um (the bootstrap store's): the
    # profile's body to the bit, so the rounding cannot change round 0's simulation
    recorded = {"rest": np.round(exact, 6).tolist(), "config": {}}
    assert np.abs(np.asarray(recorded["rest"]) - exact).max() > 0
    np.testing.assert_array_equal(reference_humanoid(_motion({"humanoid": recorded}), config).rest, exact)
