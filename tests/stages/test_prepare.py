import subprocess
import sys
from pathlib import Path

import numpy as np

from posetriplet.camera import Camera
from posetriplet.formats.demo import DEMO_TEST_CLIPS
from posetriplet.store import read_store

ROOT = Path(__file__).resolve().parents[2]


def run_prepare(tmp_path):
    train, test = tmp_path / "train_2d.zarr", tmp_path / "test.zarr"
    result = subprocess.run(
        [sys.executable, "stages/prepare.py", "--profile", "smoke", "--train-out", str(train),
         "--test-out", str(test)], cwd=ROOT, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    return read_store(train), read_store(test)


def test_prepare_writes_unlabeled_train_and_labeled_test(tmp_path):
    train, test = run_prepare(tmp_path)
    assert set(train.frames) == {"joints_2d", "confidence"}  # no 3D leaks into training input
    assert {"joints_3d", "joints_3d_camera", "joints_2d"} <= set(test.frames)
    assert sorted(set(test.sources)) == sorted(DEMO_TEST_CLIPS)
    assert not set(train.sources) & set(DEMO_TEST_CLIPS)
    assert train.fps == 30.0 and (train.sequence_fps() == 30.0).all()
    assert train.attrs["provenance"]["stage"] == "prepare"
    # Test 2D is the projection of the test 3D through the stored camera.
    seq = test.sequence(0)
    camera = test.cameras()[0]
    np.testing.assert_allclose(camera.project(seq["joints_3d"]), seq["joints_2d"], atol=1e-2)
    assert (seq["joints_3d_camera"][..., 2] > 1.0).all()


def test_prepare_is_deterministic(tmp_path):
    a, _ = run_prepare(tmp_path / "a")
    b, _ = run_prepare(tmp_path / "b")
    np.testing.assert_array_equal(a.frames["joints_2d"], b.frames["joints_2d"])
    assert isinstance(a.cameras()[0], Camera)
