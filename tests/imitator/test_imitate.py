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
    np.testing.assert_array_equal(again.rest, built.rest)
    # nothing recorded (round 0, a mocap file): the profile's body
    exact = rest_pose_from_bone_lengths(DEFAULT_BONE_LENGTHS)
    for reference in (None, _motion({})):
        np.testing.assert_array_equal(reference_humanoid(reference, config).rest, exact)
    # the profile's body as the bootstrap store records it: the profile's to the bit, so the
    # record cannot change round 0's simulation
    profile = reference_humanoid(None, config)
    recorded = reference_humanoid(_motion({"humanoid": humanoid_attrs(profile)}), config)
    np.testing.assert_array_equal(recorded.rest, exact)
    assert recorded.mjcf_model.to_xml_string() == profile.mjcf_model.to_xml_string()


def test_a_recorded_body_survives_the_store_to_the_bit(tmp_path):
    """Zarr keeps the attributes' float64 exactly: nothing is rounded on the way."""
    from posetriplet.store import read_store, write_store

    config = load_config("smoke")
    fitted = np.asarray(DEFAULT_BONE_LENGTHS) * np.linspace(0.8, 1.1, 16) + 1e-9 * np.pi
    built = reference_humanoid(_motion({"body": {"bone_lengths": fitted.tolist(), "from": "estimates"}}), config)
    motion = _motion({"humanoid": humanoid_attrs(built), "body": {"bone_lengths": fitted.tolist(), "from": "estimates"}})
    path = tmp_path / "m.zarr"
    write_store(path, motion)
    back = read_store(path)
    np.testing.assert_array_equal(back.attrs["body"]["bone_lengths"], fitted)
    np.testing.assert_array_equal(reference_humanoid(back, config).rest, built.rest)
    del back.attrs["body"]
    np.testing.assert_array_equal(reference_humanoid(back, config).rest, built.rest)
