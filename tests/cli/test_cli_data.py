"""posetriplet import / inspect / export / evaluate / render on small files."""

import json

import numpy as np
import pytest
from PIL import Image

from posetriplet import skeleton
from posetriplet.formats.keypoints import import_keypoints
from posetriplet.store import MotionSet, read_store, write_store


def test_import_inspect_export(run, keypoint_npz, tmp_path):
    store = tmp_path / "k.zarr"
    code, out, err = run("import", keypoint_npz, "--format", "npz", "--out", store)
    assert code == 0, err
    assert "2 sequences, 24 frames" in out
    motion = read_store(store)
    assert motion.attrs["provenance"]["stage"] == "import"
    assert motion.attrs["provenance"]["inputs"]["file"]["hash"]
    assert motion.attrs["interpolated_keypoints"] == 2

    code, out, _ = run("inspect", store)
    assert code == 0
    for text in ("2 sequences, 24 frames", "fps 25", "joints_2d", "(24, 17, 2)", "confidence",
                 "camera_intrinsics", "sequences: a, b", "provenance: stage import"):
        assert text in out
    code, out, _ = run("inspect", store, "--json")
    summary = json.loads(out)
    assert summary["sequences"] == 2 and summary["frames"] == 24
    assert summary["frame_arrays"]["confidence"]["min"] == 0.0

    code, out, _ = run("export", store, "--format", "npz", "--out", tmp_path / "back.npz")
    assert code == 0
    again = import_keypoints(tmp_path / "back.npz")
    np.testing.assert_array_equal(again.frames["joints_2d"], motion.frames["joints_2d"])
    np.testing.assert_array_equal(again.frames["confidence"], motion.frames["confidence"])


def test_import_all_vp3d_formats(run, vp3d_files, tmp_path):
    for fmt, key, sequences in (("vp3d-h36m-3d", "3d", 4), ("vp3d-h36m-2d", "2d", 4), ("vp3d-custom", "custom", 1)):
        code, out, err = run("import", vp3d_files[key], "--format", fmt, "--out", tmp_path / f"{key}.zarr")
        assert code == 0, err
        assert f"{sequences} sequences" in out
    assert read_store(tmp_path / "2d.zarr").names == read_store(tmp_path / "3d.zarr").names
    code, _, _ = run("import", vp3d_files["3d"], "--format", "vp3d-h36m-3d", "--no-cameras",
                     "--out", tmp_path / "w.zarr")
    assert read_store(tmp_path / "w.zarr").names == ["S9/Walking"]
    code, _, _ = run("import", vp3d_files["custom"], "--format", "vp3d-custom", "--fps", "24",
                     "--out", tmp_path / "c24.zarr")
    assert read_store(tmp_path / "c24.zarr").fps == 24.0


def test_import_demo(run, tmp_path):
    code, out, err = run("import", "data/deepmimic_h36m17.npz", "--format", "demo", "--out", tmp_path / "d.zarr")
    assert code == 0, err
    assert "20 sequences" in out


def test_options_a_format_does_not_take_are_refused(run, keypoint_npz, tmp_path):
    code, _, err = run("import", keypoint_npz, "--format", "npz", "--subjects", "S1", "--out", tmp_path / "x.zarr")
    assert code == 2 and "format 'npz' does not take --subjects" in err
    code, _, err = run("import", keypoint_npz, "--format", "vp3d", "--out", tmp_path / "x.zarr")
    assert code == 2 and "unknown import format 'vp3d'" in err
    assert not (tmp_path / "x.zarr").exists()


def offset_joint(joints, joint, offset):
    out = np.array(joints, copy=True)
    out[:, joint] += offset
    return out


def test_evaluate_hand_computed(run, poses_npz, tmp_path):
    gt = import_keypoints(poses_npz)
    write_store(tmp_path / "gt.zarr", gt)
    wrist = skeleton.JOINT_INDEX["r_wrist"]
    # Prediction: r_wrist 200 mm off along x in every frame.
    preds = {f"poses_3d/{n}": offset_joint(gt.split("joints_3d")[i], wrist, [0.2, 0, 0])
             for i, n in enumerate(gt.names)}
    np.savez(tmp_path / "pred.npz", **preds)
    code, out, err = run("evaluate", "--pred", tmp_path / "pred.npz", "--gt", tmp_path / "gt.zarr",
                         "--out", tmp_path / "m.json")
    assert code == 0, err
    result = json.loads(out)
    assert result == json.loads((tmp_path / "m.json").read_text())
    assert result["field"] == "joints_3d"
    overall = result["overall"]
    assert overall["mpjpe"] == pytest.approx(200.0 / 17, abs=1e-3)
    assert overall["pck150"] == pytest.approx(100.0 * 16 / 17)
    assert overall["auc"] == pytest.approx(100.0 * 16 / 17)  # the wrist is beyond every threshold
    assert overall["frames"] == 20 and overall["sequences"] == 2
    assert overall["pa_mpjpe"] > 0
    assert set(result["sequences"]) == {"a", "b"}
    assert result["sequences"]["b"]["frames"] == 8
    # A global translation is invisible to root-relative P1 and to P2.
    np.savez(tmp_path / "moved.npz", **{k: v + np.float32([1, 0, 0]) for k, v in preds.items()})
    moved = json.loads(run("evaluate", "--pred", tmp_path / "moved.npz", "--gt", tmp_path / "gt.zarr")[1])
    assert moved["overall"]["mpjpe"] == pytest.approx(overall["mpjpe"], abs=1e-3)
    assert moved["overall"]["pa_mpjpe"] == pytest.approx(overall["pa_mpjpe"], abs=1e-3)


def test_evaluate_scaled_and_rotated(run, poses_npz, tmp_path):
    gt = import_keypoints(poses_npz)
    c, s = np.cos(0.3), np.sin(0.3)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    scaled = {f"poses_3d/{n}": 1.2 * x for n, x in zip(gt.names, gt.split("joints_3d"))}
    turned = {f"poses_3d/{n}": x @ rot.T for n, x in zip(gt.names, gt.split("joints_3d"))}
    np.savez(tmp_path / "scaled.npz", **scaled)
    np.savez(tmp_path / "turned.npz", **turned)
    rel = [x - x[:, :1] for x in gt.split("joints_3d")]
    want_p1 = 1000 * 0.2 * np.mean(np.concatenate([np.linalg.norm(r, axis=-1) for r in rel]))
    result = json.loads(run("evaluate", "--pred", tmp_path / "scaled.npz", "--gt", poses_npz)[1])["overall"]
    assert result["mpjpe"] == pytest.approx(want_p1, rel=1e-4)       # 20 % of the mean joint-to-root distance
    assert result["n_mpjpe"] == pytest.approx(0.0, abs=1e-3)         # scale is all N-MPJPE removes
    assert result["pa_mpjpe"] == pytest.approx(0.0, abs=1e-3)
    result = json.loads(run("evaluate", "--pred", tmp_path / "turned.npz", "--gt", poses_npz)[1])["overall"]
    # Turning by 0.3 rad about Z moves a joint by 2 sin(0.15) times its horizontal distance from the root.
    want_p1 = 1000 * 2 * np.sin(0.15) * np.mean(np.concatenate([np.linalg.norm(r[..., :2], axis=-1) for r in rel]))
    assert result["mpjpe"] == pytest.approx(want_p1, rel=1e-4)
    assert result["n_mpjpe"] > 10
    assert result["pa_mpjpe"] == pytest.approx(0.0, abs=1e-3)        # but not after Procrustes


def test_evaluate_prefers_camera_frame_and_matches_by_name(run, tmp_path):
    rng = np.random.default_rng(0)
    world, cam = rng.normal(size=(2, 6, 17, 3)).astype(np.float32)
    gt = MotionSet.from_sequences(["x", "y"], [{"joints_3d": world, "joints_3d_camera": cam}] * 2)
    write_store(tmp_path / "gt.zarr", gt)
    pred = MotionSet.from_sequences(["y", "z"], [{"joints_3d": world + 5.0, "joints_3d_camera": cam}] * 2)
    write_store(tmp_path / "pred.zarr", pred)
    code, out, err = run("evaluate", "--pred", tmp_path / "pred.zarr", "--gt", tmp_path / "gt.zarr")
    result = json.loads(out)
    assert code == 0 and result["field"] == "joints_3d_camera"
    assert result["overall"]["mpjpe"] == pytest.approx(0.0, abs=1e-6)   # world offset ignored
    assert list(result["sequences"]) == ["y"]
    assert result["unmatched_pred"] == ["z"] and result["unmatched_gt"] == ["x"]
    assert "1 predicted sequence(s) have no ground truth" in err


def test_evaluate_errors(run, poses_npz, keypoint_npz, tmp_path):
    np.savez(tmp_path / "short.npz", **{"poses_3d/a": np.zeros((3, 17, 3))})
    code, _, err = run("evaluate", "--pred", tmp_path / "short.npz", "--gt", poses_npz)
    assert code == 2 and "sequence 'a' has 3 frames, ground truth has 12" in err
    np.savez(tmp_path / "other.npz", **{"poses_3d/q": np.zeros((3, 17, 3))})
    code, _, err = run("evaluate", "--pred", tmp_path / "other.npz", "--gt", poses_npz)
    assert code == 2 and "no sequence name in common" in err
    code, _, err = run("evaluate", "--pred", keypoint_npz, "--gt", poses_npz)
    assert code == 2 and "no 3D field in common" in err


def test_render_3d_compare_and_2d(run, poses_npz, keypoint_npz, tmp_path):
    write_store(tmp_path / "p.zarr", import_keypoints(poses_npz))
    code, out, err = run("render", tmp_path / "p.zarr", "--seq", "a", "--compare", tmp_path / "p.zarr",
                         "--out", tmp_path / "a.gif")
    assert code == 0, err
    gif = Image.open(tmp_path / "a.gif")
    assert gif.n_frames == 12
    assert gif.size[0] == 2 * gif.size[1]       # two panels side by side
    write_store(tmp_path / "k.zarr", import_keypoints(keypoint_npz))
    code, _, err = run("render", tmp_path / "k.zarr", "--seq", "b", "--out", tmp_path / "b.gif", "--stride", "2")
    assert code == 0, err
    assert Image.open(tmp_path / "b.gif").n_frames == 5
    code, _, err = run("render", tmp_path / "k.zarr", "--seq", "nope", "--out", tmp_path / "c.gif")
    assert code == 2 and "no sequence named 'nope'" in err and not (tmp_path / "c.gif").exists()
    code, _, err = run("render", tmp_path / "k.zarr", "--seq", "a", "--compare", tmp_path / "p.zarr",
                       "--out", tmp_path / "c.gif")
    assert code == 2 and "share no drawable field" in err
