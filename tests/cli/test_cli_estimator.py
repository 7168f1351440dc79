import json

import numpy as np
import pytest

from posetriplet.formats.demo import DEMO_PATH, DEMO_TEST_CLIPS


@pytest.fixture(scope="module")
def oracle(tmp_path_factory):
    """A smoke-budget oracle checkpoint trained through the CLI on the demo training clips."""
    from posetriplet.cli import main

    tmp = tmp_path_factory.mktemp("oracle")
    out = tmp / "oracle.pt"
    code = main(["train-supervised", "--mocap", str(DEMO_PATH), "--out", str(out), "--profile", "smoke",
                 "--exclude", ",".join(DEMO_TEST_CLIPS)])
    assert code == 0
    return out


def test_train_supervised_writes_checkpoint_and_metrics(oracle):
    import torch

    payload = torch.load(oracle, weights_only=True)
    assert payload["extra"]["excluded_clips"] == list(DEMO_TEST_CLIPS)
    assert payload["config"]["train"]["steps"] == 6
    metrics = json.loads(oracle.with_name("oracle.metrics.json").read_text())
    assert metrics["steps"] == 6 and metrics["macs_per_frame"] > 0


def test_estimate_npz_in_npz_out(run, tmp_path, oracle, keypoint_npz):
    out = tmp_path / "est.npz"
    code, stdout, err = run("estimate", "--model", oracle, "--input", keypoint_npz, "--out", out)
    assert code == 0, err
    data = np.load(out)
    assert str(data["poses_3d_frame"]) == "camera"
    assert data["poses_3d/a"].shape == (15, 17, 3) and data["poses_3d/b"].shape == (9, 17, 3)
    assert data["poses_3d_world/a"].shape == (15, 17, 3)
    assert (data["poses_3d/a"][..., 2] > 0).all()  # camera frame, absolute: in front of the camera
    code, _, err = run("estimate", "--model", oracle, "--input", keypoint_npz, "--out", tmp_path / "e.zarr",
                       "--no-flip", "--profile", "smoke")
    assert code == 0, err


def test_estimate_bad_input(run, tmp_path, oracle):
    bad = tmp_path / "bad.npz"
    np.savez(bad, **{"keypoints/a": np.zeros((10, 16, 2), np.float32), "image_size": np.array([1000, 1000])})
    code, _, err = run("estimate", "--model", oracle, "--input", bad, "--out", tmp_path / "o.npz")
    assert code == 2 and err.startswith("error:") and "bad.npz" in err and err.count("\n") == 1
    code, _, err = run("estimate", "--model", tmp_path / "none.pt", "--input", bad, "--out", tmp_path / "o.npz")
    assert code == 2 and "no such checkpoint" in err
    code, _, err = run("train-supervised", "--mocap", DEMO_PATH, "--out", tmp_path / "x.pt", "--profile", "smoke",
                       "--exclude", "nope")
    assert code == 2 and "nope" in err


def test_estimate_keypoints_of_joints_behind_the_camera(run, tmp_path, oracle):
    """The issue's case: 2D keypoints of 10^7 px. In a keypoint npz they count as missing
    (repaired when the run is short, a one-line error naming sequence, joint and frames when
    long); in a store that bypassed the importer they are repaired where their confidence says
    so, and the estimator refuses them by frame where it does not."""
    from posetriplet.formats import load_motion
    from posetriplet.store import write_store

    rng = np.random.default_rng(0)
    kp = rng.uniform(300, 700, size=(30, 17, 2)).astype(np.float32)
    kp[8:11, 16] = 1e7
    short = tmp_path / "short.npz"
    np.savez(short, **{"keypoints/a": kp, "image_size": np.array([1000, 1000])})
    code, _, err = run("estimate", "--model", oracle, "--input", short, "--out", tmp_path / "short_est.npz")
    assert code == 0, err
    poses = np.load(tmp_path / "short_est.npz")["poses_3d/a"]
    assert np.isfinite(poses).all() and np.abs(poses).max() < 100

    kp[8:28, 16] = 1e7
    long = tmp_path / "long.npz"
    np.savez(long, **{"keypoints/a": kp, "image_size": np.array([1000, 1000])})
    code, _, err = run("estimate", "--model", oracle, "--input", long, "--out", tmp_path / "long_est.npz")
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err
    assert f"error: {long}: keypoints/a: r_wrist is missing for 20 frames from frame 8" in err
    assert "lie more than 1 image size outside the 1000x1000 image" in err
    assert not (tmp_path / "long_est.npz").exists()

    bypassed = load_motion(short)
    bypassed.frames["joints_2d"][8:11, 16] = 1e7
    # Marked missing (confidence 0, as the importer marks them): repaired before lifting
    # (estimator.min_confidence of the profile the model was trained with).
    write_store(tmp_path / "unsure.zarr", bypassed)
    code, _, err = run("estimate", "--model", oracle, "--input", tmp_path / "unsure.zarr", "--out", tmp_path / "u.npz")
    assert code == 0, err
    assert np.abs(np.load(tmp_path / "u.npz")["poses_3d/a"]).max() < 100
    # Reported with full confidence: nothing to repair, and the estimator refuses them by frame.
    bypassed.frames["confidence"][8:11, 16] = 1.0
    write_store(tmp_path / "raw.zarr", bypassed)
    code, _, err = run("estimate", "--model", oracle, "--input", tmp_path / "raw.zarr", "--out", tmp_path / "r.npz")
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err
    assert (f"error: {tmp_path / 'raw.zarr'}: sequence 'a': keypoints far outside the image or behind the camera in "
            "3 frame(s) from frame 8 to 10 (first: r_wrist, 8.73e+03 focal lengths off the optical axis") in err
    assert "joints_3d_camera" not in err


def test_train_supervised_sizes_the_input_jitter_on_real_2d(run, tmp_path):
    """``--real-2d`` is what a profile's ``train.input_jitter: fit`` is sized on: noisy 2D
    gives jitter; without it there is none."""
    from posetriplet.store import MotionSet, make_provenance, write_store

    rng = np.random.default_rng(0)
    frames = 90
    t = np.arange(frames) / 30.0
    body = rng.uniform(-80, 80, (1, 17, 2)) + np.array([500.0, 500.0])
    pixels = body + 10 * np.sin(2 * np.pi * t)[:, None, None] + rng.normal(0, 4.0, (frames, 17, 2))
    real = MotionSet(["a"], np.array([frames]), {"joints_2d": pixels.astype(np.float32),
                                                 "confidence": np.ones((frames, 17), np.float32)},
                     {"camera_intrinsics": np.array([[1000.0, 1000.0, 500.0, 500.0]])}, ["a"], 30.0)
    store = tmp_path / "real_2d.zarr"
    write_store(store, real, make_provenance("test", {}, {}))
    profile = tmp_path / "fit.yaml"
    profile.write_text("base: smoke\ntrain: {input_jitter: fit}\n")
    jitters = []
    for extra in (["--real-2d", store], []):
        out = tmp_path / f"o{len(extra)}.pt"
        code, stdout, err = run("train-supervised", "--mocap", DEMO_PATH, "--out", out, "--profile", profile, *extra)
        assert code == 0, err
        jitters.append(json.loads(out.with_name(out.stem + ".metrics.json").read_text())["input_jitter"])
    assert jitters[0] > 0.003 and jitters[1] == 0.0
