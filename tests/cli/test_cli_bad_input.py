"""Bad input gives one line ``error: <file>: <problem>`` and exit code 2; imports are atomic."""

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import zarr

import posetriplet.store as store_module
from posetriplet.cli import main
from posetriplet.store import read_store


def assert_one_line_error(code, err, path, problem):
    assert code == 2
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("error: ") and str(path) in lines[0] and problem in lines[0], lines[0]


def kp_file(path, **arrays):
    arrays.setdefault("image_size", np.array([1000, 1000]))
    np.savez_compressed(path, **arrays)
    return path


def good_keypoints(T=20):
    return np.random.default_rng(0).uniform(100, 900, size=(T, 17, 2)).astype(np.float32)


def test_missing_file(run, tmp_path):
    path = tmp_path / "absent.npz"
    code, _, err = run("import", path, "--format", "npz", "--out", tmp_path / "s.zarr")
    assert_one_line_error(code, err, path, "no such file")
    code, _, err = run("inspect", tmp_path / "absent.zarr")
    assert_one_line_error(code, err, tmp_path / "absent.zarr", "no such store")


def test_not_an_npz_or_zarr(run, tmp_path):
    path = tmp_path / "notes.npz"
    path.write_text("just text\n")
    for fmt in ("npz", "vp3d-h36m-2d", "vp3d-h36m-3d", "vp3d-custom", "demo"):
        code, _, err = run("import", path, "--format", fmt, "--out", tmp_path / "s.zarr")
        assert_one_line_error(code, err, path, "not an npz file")
    code, _, err = run("inspect", path)
    assert_one_line_error(code, err, path, "not a Zarr store")
    (tmp_path / "empty.zarr").mkdir()
    code, _, err = run("inspect", tmp_path / "empty.zarr")
    assert_one_line_error(code, err, tmp_path / "empty.zarr", "not a Zarr store")
    zarr.open_group(str(tmp_path / "foreign.zarr"), mode="w").attrs["hello"] = 1
    code, _, err = run("export", tmp_path / "foreign.zarr", "--out", tmp_path / "x.npz")
    assert_one_line_error(code, err, tmp_path / "foreign.zarr", "not a posetriplet motion store")


@pytest.mark.parametrize("arrays, problem", [
    ({"keypoints/a": np.zeros((5, 18, 2))}, "keypoints/a has 18 joints, expected 17"),
    ({"keypoints/a": np.zeros((5, 17))}, "keypoints/a has shape (5, 17), expected (T, 17, 2)"),
    ({"keypoints/a": np.zeros((0, 17, 2))}, "keypoints/a is a zero-length sequence"),
    ({"keypoints/a": np.full((5, 17, 2), np.nan)}, "every keypoint is missing"),
    ({"keypoints/a": np.full((5, 17, 2), -np.inf)}, "holds inf values"),
    ({"keypoints/a": np.ones((5, 17, 2)), "layout": np.array("openpose25")}, "unknown layout 'openpose25'"),
    ({"poses_3d/a": np.zeros((5, 17, 2))}, "poses_3d/a has shape (5, 17, 2), expected (T, 17, 3)"),
])
def test_bad_npz_content(run, tmp_path, arrays, problem):
    path = kp_file(tmp_path / "bad.npz", **arrays)
    code, _, err = run("import", path, "--format", "npz", "--out", tmp_path / "s.zarr")
    assert_one_line_error(code, err, path, problem)
    assert not (tmp_path / "s.zarr").exists()


def test_nan_gaps_repaired_when_short_and_refused_when_long(run, tmp_path):
    kp = good_keypoints(40)
    kp[10:14, 7] = np.nan
    path = kp_file(tmp_path / "gap.npz", **{"keypoints/a": kp})
    code, _, err = run("import", path, "--format", "npz", "--out", tmp_path / "ok.zarr")
    assert code == 0, err
    assert (read_store(tmp_path / "ok.zarr").frames["confidence"][10:14, 7] == 0).all()
    code, _, err = run("import", path, "--format", "npz", "--max-gap", "3", "--out", tmp_path / "no.zarr")
    assert_one_line_error(code, err, path, "spine is missing for 4 frames from frame 10 (at most 3 are interpolated)")


def test_bad_vp3d_files(run, tmp_path):
    path = tmp_path / "data_2d_h36m_x.npz"
    np.savez_compressed(path, positions_2d={"S1": {"Walk": [np.zeros((4, 16, 2))] * 4}},
                        metadata={"layout_name": "h36m", "num_joints": 16})
    code, _, err = run("import", path, "--format", "vp3d-h36m-2d", "--out", tmp_path / "s.zarr")
    assert_one_line_error(code, err, path, "metadata says 16 joints")
    np.savez_compressed(path, positions_2d={"S1": {"Walk": [np.zeros((4, 17, 2))] * 4}},
                        metadata={"layout_name": "openpose"})
    code, _, err = run("import", path, "--format", "vp3d-h36m-2d", "--out", tmp_path / "s.zarr")
    assert_one_line_error(code, err, path, "unknown layout 'openpose'")


def test_store_from_a_newer_schema(run, tmp_path, keypoint_npz):
    out = tmp_path / "s.zarr"
    assert run("import", keypoint_npz, "--format", "npz", "--out", out)[0] == 0
    group = zarr.open_group(str(out), mode="r+")
    group.attrs["schema_version"] = store_module.SCHEMA_VERSION + 1
    for command in (("inspect", out), ("export", out, "--out", tmp_path / "x.npz"),
                    ("render", out, "--seq", "a", "--out", tmp_path / "x.gif"),
                    ("evaluate", "--pred", out, "--gt", out)):
        code, _, err = run(*command)
        assert_one_line_error(code, err, out, "is newer than this posetriplet reads")


def test_truncated_store(run, tmp_path, keypoint_npz):
    out = tmp_path / "s.zarr"
    assert run("import", keypoint_npz, "--format", "npz", "--out", out)[0] == 0
    chunks = [p for p in (out / "frames" / "joints_2d").rglob("*") if p.is_file() and p.name != "zarr.json"]
    assert chunks
    chunks[0].unlink()
    code, _, err = run("inspect", out)
    assert_one_line_error(code, err, out, "truncated or corrupt")


def test_failed_import_leaves_no_partial_store(tmp_path, keypoint_npz, monkeypatch):
    calls = []
    real_crc = store_module._crc

    def failing_crc(arr):  # fail after some arrays were already written
        calls.append(1)
        if len(calls) == 3:
            raise RuntimeError("disk full")
        return real_crc(arr)

    monkeypatch.setattr(store_module, "_crc", failing_crc)
    out = tmp_path / "new.zarr"
    with pytest.raises(RuntimeError, match="disk full"):
        main(["import", str(keypoint_npz), "--format", "npz", "--out", str(out)])
    assert len(calls) == 3
    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir() if ".tmp-" in p.name] == []


KILLED_IMPORT = textwrap.dedent("""
    import sys, time
    import posetriplet.store as store
    real_crc, calls = store._crc, []
    def slow_crc(arr):
        calls.append(1)
        if len(calls) == 3:
            print("half written", flush=True)
            time.sleep(120)
        return real_crc(arr)
    store._crc = slow_crc
    from posetriplet.cli import main
    sys.exit(main(["import", sys.argv[1], "--format", "npz", "--out", sys.argv[2]]))
""")


def test_killed_import_keeps_the_old_store(run, tmp_path, keypoint_npz, poses_npz):
    out = tmp_path / "s.zarr"
    assert run("import", poses_npz, "--format", "npz", "--out", out)[0] == 0
    before = read_store(out)
    proc = subprocess.Popen([sys.executable, "-c", KILLED_IMPORT, str(keypoint_npz), str(out)],
                            stdout=subprocess.PIPE, text=True, cwd=Path(__file__).parents[2],
                            env={**os.environ, "MUJOCO_GL": "disable"})
    try:
        assert proc.stdout.readline().strip() == "half written"
        leftovers = [p for p in tmp_path.iterdir() if p.name.startswith(".s.zarr.tmp-")]
        assert leftovers and (leftovers[0] / "zarr.json").exists()   # the new store was being written
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    after = read_store(out)                                           # the old store, whole
    assert after.names == before.names
    np.testing.assert_array_equal(after.frames["joints_3d"], before.frames["joints_3d"])
    assert "joints_2d" not in after.frames
