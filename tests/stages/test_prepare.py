import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from posetriplet.camera import Camera, studio_rig
from posetriplet.detector import DetectorNoiseConfig, detect, person_height
from posetriplet.formats.demo import load_demo_mocap, split_demo_in_time
from posetriplet.store import read_store

ROOT = Path(__file__).resolve().parents[2]


def run_prepare(tmp_path):
    train, hidden, test = tmp_path / "train_2d.zarr", tmp_path / "hidden.zarr", tmp_path / "test.zarr"
    result = subprocess.run(
        [sys.executable, "stages/prepare.py", "--profile", "smoke", "--train-out", str(train),
         "--hidden-out", str(hidden), "--test-out", str(test)], cwd=ROOT, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    return read_store(train), read_store(hidden), read_store(test)


@pytest.fixture(scope="module")
def prepared(tmp_path_factory):
    return run_prepare(tmp_path_factory.mktemp("prepare"))


def test_every_clip_is_split_in_time_with_no_frame_on_both_sides(prepared):
    train, hidden, test = prepared
    mocap = load_demo_mocap()
    assert sorted(set(train.sources)) == sorted(set(test.sources)) == sorted(mocap.names)
    for clip in mocap.names:
        whole = mocap.sequence(clip)["joints_3d"]
        first = hidden.sequence(f"{clip}/cam0")["joints_3d"]
        last = test.sequence(f"{clip}/cam0")["joints_3d"]
        assert len(first) + len(last) == len(whole)
        assert len(first) == pytest.approx(0.7 * len(whole), abs=1)
        # The pieces are the clip's own frames (placed in the rig by one rigid motion each).
        def shape(x):
            return x - x[:, :1]
        np.testing.assert_allclose(np.linalg.norm(shape(first), axis=-1),
                                   np.linalg.norm(shape(whole[:len(first)]), axis=-1), atol=1e-5)
        np.testing.assert_allclose(np.linalg.norm(shape(last), axis=-1),
                                   np.linalg.norm(shape(whole[len(first):]), axis=-1), atol=1e-5)


def test_views_come_from_the_fixed_rig_with_detector_noise(prepared):
    train, hidden, test = prepared
    rig = studio_rig()
    assert len(train) == 4 * 20 and train.fps == 30.0 and (train.sequence_fps() == 30.0).all()
    np.testing.assert_allclose(np.unique(train.sequences["camera_intrinsics"], axis=0),
                               np.unique(np.stack([c.intrinsics for c in rig]), axis=0))
    for data in (hidden, test):
        cameras = data.cameras()
        seq = data.sequence(5)
        k = int(data.names[5].rsplit("cam", 1)[1])
        assert isinstance(cameras[5], Camera)
        np.testing.assert_allclose(cameras[5].rotation, rig[k].rotation, atol=1e-9)
        assert (seq["joints_3d_camera"][..., 2] > 1.0).all()
    exact = test.cameras()[0].project(test.sequence(0)["joints_3d"])
    error = np.linalg.norm(test.sequence(0)["joints_2d"] - exact, axis=-1)
    assert 0.5 < np.median(error) < 15.0  # a few pixels of detector noise, not exact, not garbage
    assert train.attrs["provenance"]["stage"] == "prepare"


def test_prepare_is_deterministic(tmp_path, prepared):
    again, _, _ = run_prepare(tmp_path)
    np.testing.assert_array_equal(again.frames["joints_2d"], prepared[0].frames["joints_2d"])
    np.testing.assert_array_equal(again.frames["confidence"], prepared[0].frames["confidence"])


def test_detector_confidence_reflects_the_error():
    rng = np.random.default_rng(0)
    t = np.linspace(0, 2 * np.pi, 400)
    exact = 500 + np.stack([100 * np.cos(t)[:, None] + np.arange(17)[None] * 3,
                            np.arange(17)[None] * 20 + 10 * np.sin(t)[:, None]], -1)
    noisy, confidence = detect(exact, DetectorNoiseConfig(outlier_rate=0.02), rng)
    error = np.linalg.norm(noisy - exact, axis=-1) / person_height(exact)[:, None]
    gross = error > 0.08
    assert gross.mean() > 0.01
    assert confidence[gross].mean() < confidence[~gross].mean() - 0.3
    assert np.corrcoef(error.ravel(), confidence.ravel())[0, 1] < -0.5
    clean, ones = detect(exact, DetectorNoiseConfig(enabled=False), rng)
    np.testing.assert_allclose(clean, exact, atol=1e-3)
    assert (ones == 1).all()


def test_time_split_rejects_bad_fractions():
    from posetriplet.errors import InputError

    with pytest.raises(InputError, match="train_fraction"):
        split_demo_in_time(load_demo_mocap(), 1.0)
