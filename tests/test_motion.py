import numpy as np
import pytest

from posetriplet.motion import fill_gaps, resample


def test_resample_keeps_linear_motion_and_span():
    t = np.arange(61) / 60.0
    x = np.stack([t, 2 * t], axis=-1)[:, None, :]  # (61, 1, 2), linear in time
    y = resample(x, 60.0, 30.0)
    assert y.shape == (31, 1, 2)
    np.testing.assert_allclose(y[:, 0, 0], np.arange(31) / 30.0, atol=1e-12)
    up = resample(x, 60.0, 90.0)
    assert len(up) == 91
    np.testing.assert_allclose(up[:, 0, 1], 2 * np.arange(91) / 90.0, atol=1e-12)


def test_resample_same_rate_is_identity():
    x = np.random.default_rng(0).normal(size=(7, 17, 3))
    np.testing.assert_array_equal(resample(x, 30, 30), x)


def test_fill_gaps_interpolates_short_gaps_and_holds_edges():
    x = np.zeros((6, 17, 2))
    x[:, 3, 0] = np.arange(6.0)
    valid = np.ones((6, 17), dtype=bool)
    valid[2:4, 3] = False
    x[2:4, 3, 0] = np.nan
    valid[0, 5] = False
    x[0, 5] = 99.0
    filled, ok = fill_gaps(x, valid, max_gap=2)
    np.testing.assert_allclose(filled[:, 3, 0], np.arange(6.0))
    assert filled[0, 5, 0] == 0.0  # held from frame 1
    assert not ok[2, 3] and ok[1, 3]


def test_fill_gaps_rejects_long_gaps_and_missing_joints():
    x = np.zeros((10, 17, 2))
    valid = np.ones((10, 17), dtype=bool)
    valid[1:6, 12] = False
    with pytest.raises(ValueError, match="l_elbow is missing for 5 frames from frame 1"):
        fill_gaps(x, valid, max_gap=4)
    valid[:, 12] = False
    with pytest.raises(ValueError, match="l_elbow is missing in every frame"):
        fill_gaps(x, valid, max_gap=4)


def test_repair_low_confidence_interpolates_only_the_unsure_joints_of_each_sequence():
    from posetriplet.motion import repair_low_confidence

    t = np.arange(10, dtype=np.float64)
    truth = np.stack([np.stack([t * (j + 1), -t], axis=-1) for j in range(3)], axis=1)  # (10, 3, 2) linear
    keypoints = np.concatenate([truth, truth + 100.0])  # two sequences of 10 frames
    confidence = np.ones((20, 3))
    keypoints[4, 1] = [500.0, 500.0]  # an outlier the detector was unsure of
    confidence[4, 1] = 0.2
    keypoints[0, 2] = [-300.0, 7.0]  # at a sequence start: held from the next sure frame
    confidence[0, 2] = 0.1
    keypoints[15, 0] = [900.0, 900.0]  # confidently wrong: a repair cannot know
    confidence[15, 0] = 0.95
    confidence[10:, 2] = 0.3  # unsure in every frame of the second sequence: left as it is
    repaired, count = repair_low_confidence(keypoints.astype(np.float32), confidence, [10, 10], 0.5)
    assert count == 2 and repaired.dtype == np.float32
    np.testing.assert_allclose(repaired[4, 1], truth[4, 1], atol=1e-4)
    np.testing.assert_allclose(repaired[0, 2], truth[1, 2], atol=1e-4)
    np.testing.assert_array_equal(repaired[15, 0], keypoints[15, 0])
    np.testing.assert_array_equal(repaired[10:, 2], keypoints[10:, 2])
    untouched = np.ones((20, 3), bool)
    untouched[[4, 0], [1, 2]] = False
    np.testing.assert_array_equal(repaired[untouched], keypoints[untouched].astype(np.float32))
    # The first sequence's frames never borrow from the second's.
    np.testing.assert_allclose(repaired[9], keypoints[9], atol=1e-4)
    off, none = repair_low_confidence(keypoints, confidence, [10, 10], 0.0)
    assert none == 0 and np.array_equal(off, keypoints)
    # A NaN where the detector was sure is not repaired: the estimator's input check reports it.
    keypoints[6, 0] = np.nan
    kept, _ = repair_low_confidence(keypoints, confidence, [10, 10], 0.5)
    assert np.isnan(kept[6, 0]).all() and np.isfinite(np.delete(kept, 6, axis=0)[:, :2]).all()
