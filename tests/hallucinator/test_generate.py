"""Hallucination: key frames of different clips, recorded; seeded; plausible bodies."""

import numpy as np
import pytest

from posetriplet import skeleton
from posetriplet.errors import InputError
from posetriplet.hallucinator.generate import hallucinate

from .helpers import tiny_config


def test_key_frames_come_from_different_clips_and_are_recorded(tiny_model):
    model, config, clips = tiny_model
    out = hallucinate(model, clips, config, 30.0)
    g = config.generate
    assert out.names == [f"hallucinated/{i:04d}" for i in range(g.num_sequences)]
    assert (out.lengths == g.sequence_frames).all() and out.fps == 30.0
    by_source = {c.source: c for c in clips}
    for name, joints, marks in zip(out.names, out.split("joints_3d"), out.split("key_frame")):
        rows = out.attrs["key_frames"][name]
        assert np.array_equal(np.flatnonzero(marks), [r[0] for r in rows])
        keys = [r for r in rows if r[0] >= config.train.context]
        assert [r[0] for r in keys] == list(range(config.train.context - 1 + g.key_interval, g.sequence_frames,
                                                  g.key_interval))
        previous = rows[config.train.context - 1][1]
        for frame, source, sequence, source_frame in keys:
            assert source != previous  # a different clip each time
            previous = source
            # A key frame is its source pose, turned and moved: same height, same bone lengths.
            original = by_source[source].joints[source_frame]
            assert np.allclose(joints[frame, :, 2], original[:, 2], atol=1e-5)
            assert np.allclose(skeleton.bone_lengths(joints[frame]), skeleton.bone_lengths(original), atol=1e-5)
        assert np.isfinite(joints).all()


def test_generation_is_deterministic_given_the_seed(tiny_model):
    model, config, clips = tiny_model
    a = hallucinate(model, clips, config, 30.0)
    b = hallucinate(model, clips, config, 30.0)
    c = hallucinate(model, clips, tiny_config(generate={"seed": 1}), 30.0)
    assert np.array_equal(a.frames["joints_3d"], b.frames["joints_3d"])
    assert a.attrs["key_frames"] == b.attrs["key_frames"]
    assert not np.array_equal(a.frames["joints_3d"], c.frames["joints_3d"])


def test_bad_generation_settings(tiny_model):
    model, config, clips = tiny_model
    with pytest.raises(InputError, match="longer than the model's gap_max"):
        hallucinate(model, clips, tiny_config(generate={"key_interval": 40}), 30.0)
    with pytest.raises(InputError, match="mixes key frames of different clips"):
        hallucinate(model, clips[:1], config, 30.0)


def test_generated_frames_are_lifted_onto_the_ground(tiny_model):
    import dataclasses

    model, config, clips = tiny_model
    # Clips sunk 20 cm into the floor: key frames stay where they are, fills are lifted.
    sunk = [dataclasses.replace(c, joints=c.joints - np.float32([0, 0, 0.2])) for c in clips]
    out = hallucinate(model, sunk, config, 30.0)
    generated = out.frames["key_frame"] == 0
    z = out.frames["joints_3d"][..., 2]
    assert z[~generated].min() < -0.05 and z[generated].min() >= 0.0
    flat = hallucinate(model, sunk, tiny_config(generate={"lift_to_ground": False}), 30.0)
    assert flat.frames["joints_3d"][generated][..., 2].min() < 0.0
