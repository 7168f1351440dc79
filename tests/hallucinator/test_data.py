"""Training data: fail-safe cuts, short clips, windows, displacements."""

import numpy as np
import pytest

from posetriplet.errors import InputError
from posetriplet.hallucinator.data import DisplacementPool, WindowSampler, clean_clips, speed_factors
from posetriplet.store import MotionSet

from .helpers import clip, tiny_config


def motion_of(*arrays, fail_safe=None, fps=30.0):
    seqs = [{"joints_3d": a} for a in arrays]
    if fail_safe is not None:
        for s, f in zip(seqs, fail_safe):
            s["fail_safe"] = np.asarray(f, dtype=np.uint8)
    return MotionSet.from_sequences([f"s{i}" for i in range(len(arrays))], seqs,
                                    per_sequence={"fps": np.full(len(arrays), fps)}, fps=fps)


def test_fail_safe_frames_cut_clips_and_are_left_out(demo_motion):
    x = clip(demo_motion, "punch")  # 65 frames
    fail = np.zeros(len(x), dtype=np.uint8)
    fail[[20, 21, 50]] = 1
    clips = clean_clips(motion_of(x, fail_safe=[fail]), 30.0, min_frames=5)
    assert [(c.start, len(c.joints)) for c in clips] == [(0, 20), (22, 28), (51, 14)]
    for c in clips:
        assert np.array_equal(c.joints, x[c.start:c.start + len(c.joints)])
    # A run too short for min_frames is dropped.
    assert [c.start for c in clean_clips(motion_of(x, fail_safe=[fail]), 30.0, min_frames=15)] == [0, 22]


def test_clips_are_resampled_to_the_model_rate_and_map_back(demo_motion):
    x = clip(demo_motion, "walk")
    clips = clean_clips(motion_of(x, fps=60.0), 30.0)
    assert len(clips[0].joints) == (len(x) - 1) // 2 + 1
    assert clips[0].source_frame(3) == 6


def test_too_short_clips_are_a_clear_error(demo_motion):
    config = tiny_config()
    short = clean_clips(motion_of(clip(demo_motion, "walk")[:3]), 30.0)
    with pytest.raises(InputError, match="no clean clip is long enough"):
        WindowSampler(short, config.train, source="m.zarr")


def test_windows_have_context_gap_target_and_pad_short_context(demo_motion):
    config = tiny_config(train={"short_context": 0.0, "mirror_probability": 0.0, "reverse_probability": 0.0,
                                "speed_range": [1.0, 1.0]})
    x = clip(demo_motion, "walk")[:16]
    sampler = WindowSampler(clean_clips(motion_of(x), 30.0), config.train, seed=0)
    w = sampler.sample(32, 12)  # 16 frames leave 3 of the 10 context frames
    assert w.shape == (32, 10 + 12 + 1, 17, 3)
    assert np.array_equal(w[:, :8], np.repeat(w[:, 7:8], 8, axis=1))
    assert np.array_equal(w[0, 7:], x[:16])
    assert sampler.gap_max == 12 and sampler.draw_gap() <= 12


def test_sampler_is_deterministic_given_the_seed(demo_motion):
    config = tiny_config()
    clips = clean_clips(demo_motion, 30.0, 4)
    a, b = WindowSampler(clips, config.train, seed=5), WindowSampler(clips, config.train, seed=5)
    assert np.array_equal(a.sample(8, a.draw_gap()), b.sample(8, b.draw_gap()))


def test_speed_factors():
    assert np.allclose(speed_factors((0.5, 2.0)), [0.5, 1.0, 1.5, 2.0])
    assert np.allclose(speed_factors((0.8, 1.1)), [0.8, 0.9, 1.0, 1.1])
    assert np.array_equal(speed_factors((1.0, 1.0)), [1.0])
    with pytest.raises(ValueError):
        speed_factors((2.0, 1.0))


def test_displacements_of_a_straight_walk_point_forward():
    t = np.arange(60)
    x = np.zeros((60, 17, 3), dtype=np.float32)
    x[:, 4, 1], x[:, 1, 1] = 0.1, -0.1  # hips: facing +x
    x[:, 11, 1], x[:, 14, 1] = 0.2, -0.2
    x[..., 0] += (0.04 * t)[:, None]  # 1.2 m/s along +x
    x[..., 2] += 0.9
    pool = DisplacementPool(clean_clips(motion_of(x), 30.0), 30)
    assert len(pool) == 30
    assert np.allclose(pool.values, [[1.2, 0.0, 0.0]], atol=1e-5)


def test_displacements_from_clips_shorter_than_the_interval_are_scaled_up():
    t = np.arange(11)
    x = np.zeros((11, 17, 3), dtype=np.float32)
    x[:, 4, 1], x[:, 1, 1] = 0.1, -0.1
    x[..., 0] += (0.04 * t)[:, None]
    pool = DisplacementPool(clean_clips(motion_of(x), 30.0), 30)
    assert pool.span == 10 and len(pool) == 1
    assert np.allclose(pool.values, [[1.2, 0.0, 0.0]], atol=1e-5)
