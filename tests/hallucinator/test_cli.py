"""`posetriplet train-inbetween` and `posetriplet inbetween`: happy paths and bad input."""

import json

import numpy as np
import pytest
import zarr

from posetriplet.cli import main
from posetriplet.hallucinator.checkpoint import load_checkpoint, save_checkpoint
from posetriplet.store import read_store, write_store

from .helpers import clip


@pytest.fixture
def run(capsys):
    def _run(*argv):
        code = main([str(a) for a in argv])
        out, err = capsys.readouterr()
        return code, out, err
    return _run


def one_line_error(code, err, *needles):
    assert code == 2 and "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    for n in needles:
        assert str(n) in lines[0], lines[0]


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory, tiny_model):
    model, config, _ = tiny_model
    return save_checkpoint(tmp_path_factory.mktemp("ckpt") / "h.pt", model, config, 30.0)


def gappy_npz(path, demo_motion, **extra):
    walk, kick = clip(demo_motion, "walk"), clip(demo_motion, "kick")
    w, k = walk.copy(), kick.copy()
    w[10:20] = np.nan
    k[5:8] = np.nan
    k[30, 3, 1] = np.nan
    np.savez_compressed(path, **{"poses_3d/walk": w, "poses_3d/kick": k, "fps": np.array(30.0),
                                 "layout": np.array("h36m17"), **extra})
    return path, {"walk": walk, "kick": kick}


def test_train_inbetween_on_a_poses_npz(run, tmp_path, demo_motion):
    src = tmp_path / "poses.npz"
    np.savez_compressed(src, **{f"poses_3d/{n}": clip(demo_motion, n) for n in ("walk", "kick", "punch")})
    out = tmp_path / "h.pt"
    code, stdout, err = run("train-inbetween", "--mocap", src, "--out", out, "--profile", "smoke",
                            "--exclude", "punch", "--steps", "2")
    assert code == 0, err
    assert json.loads(stdout.splitlines()[0])["steps"] == 2
    ckpt = load_checkpoint(out, "cpu")
    assert ckpt.payload["extra"]["excluded_clips"] == ["punch"]
    metrics = json.loads((tmp_path / "h.metrics.json").read_text())
    assert metrics["training"]["sequences"] == 2


def test_inbetween_npz_keeps_known_frames_and_other_keys(run, tmp_path, checkpoint, demo_motion):
    src, _ = gappy_npz(tmp_path / "gappy.npz", demo_motion, **{"keypoints/walk": np.zeros((39, 17, 2)),
                                                             "image_size": np.array([1000, 1000])})
    out = tmp_path / "filled.npz"
    code, stdout, err = run("inbetween", "--model", checkpoint, "--input", src, "--out", out)
    assert code == 0, err
    assert "2 sequences, 3 gaps, 14 frames filled" in stdout
    before, after = np.load(src), np.load(out)
    assert set(before.files) == set(after.files)
    assert np.array_equal(before["keypoints/walk"], after["keypoints/walk"])
    for key in ("poses_3d/walk", "poses_3d/kick"):
        x, y = before[key], after[key]
        known = np.isfinite(x).all(axis=(1, 2))
        assert np.abs(y[known] - x[known]).max() < 1e-3 and np.isfinite(y).all()


def test_inbetween_store_to_store(run, tmp_path, checkpoint, demo_motion):
    """A store with NaN frames (which write_store refuses, so written with zarr directly)."""
    motion = demo_motion.select([demo_motion.index("punch")])
    write_store(tmp_path / "in.zarr", motion)
    group = zarr.open_group(str(tmp_path / "in.zarr"), mode="r+")
    joints = np.asarray(group["frames/joints_3d"][...])
    truth = joints.copy()
    joints[20:30] = np.nan
    group["frames/joints_3d"][...] = joints
    checks = dict(group.attrs["checksums"])
    checks.pop("frames/joints_3d")
    group.attrs["checksums"] = checks
    code, stdout, err = run("inbetween", "--model", checkpoint, "--input", tmp_path / "in.zarr",
                            "--out", tmp_path / "out.zarr")
    assert code == 0, err
    filled = read_store(tmp_path / "out.zarr")
    assert filled.names == ["punch"] and filled.attrs["provenance"]["stage"] == "inbetween"
    y = filled.frames["joints_3d"]
    assert np.array_equal(y[:20], truth[:20]) and np.array_equal(y[30:], truth[30:])
    assert np.linalg.norm(y[20:30] - truth[20:30], axis=-1).mean() < 0.5


@pytest.mark.parametrize("case, problem", [
    ("edge", "no known frame before them"),
    ("nan_only", "every frame is missing"),
    ("shape", "has 16 joints, expected 17"),
    ("camera", "poses_3d is in the camera frame"),
    ("mm", "millimetres"),
    ("fps", "the model works at 30 fps"),
    ("foreign", "not an npz file"),
    ("absent", "no such file"),
])
def test_inbetween_bad_input(run, tmp_path, checkpoint, demo_motion, case, problem):
    x = clip(demo_motion, "walk")
    path = tmp_path / "in.npz"
    arrays = {"poses_3d/walk": x}
    if case == "edge":
        arrays["poses_3d/walk"] = x.copy()
        arrays["poses_3d/walk"][:4] = np.nan
    elif case == "nan_only":
        arrays["poses_3d/walk"] = np.full_like(x, np.nan)
    elif case == "shape":
        arrays["poses_3d/walk"] = x[:, :16]
    elif case == "camera":
        arrays["poses_3d_frame"] = np.array("camera")
    elif case == "mm":
        arrays["poses_3d/walk"] = x * 1000
    elif case == "fps":
        arrays["fps"] = np.array(50.0)
    if case == "foreign":
        path.write_text("not a zip")
    elif case != "absent":
        np.savez(path, **arrays)
    code, _, err = run("inbetween", "--model", checkpoint, "--input", path, "--out", tmp_path / "out.npz")
    one_line_error(code, err, path, problem)
    assert not (tmp_path / "out.npz").exists()


def test_bad_checkpoint_and_training_input(run, tmp_path, demo_motion):
    src, _ = gappy_npz(tmp_path / "gappy.npz", demo_motion)
    code, _, err = run("inbetween", "--model", src, "--input", src, "--out", tmp_path / "o.npz")
    one_line_error(code, err, src, "not a readable torch checkpoint")
    short = tmp_path / "short.npz"
    np.savez(short, **{"poses_3d/a": clip(demo_motion, "walk")[:3]})
    code, _, err = run("train-inbetween", "--mocap", short, "--out", tmp_path / "h.pt", "--profile", "smoke")
    one_line_error(code, err, short, "no clean clip is long enough")
    code, _, err = run("train-inbetween", "--mocap", tmp_path / "absent.npz", "--out", tmp_path / "h.pt")
    one_line_error(code, err, "absent.npz")
    assert not (tmp_path / "h.pt").exists()
