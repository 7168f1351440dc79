"""Mocap files (BVH, ASF/AMC) through the CLI: import, and every command that takes motion."""

import json

import numpy as np
import pytest

from posetriplet.formats import load_motion
from posetriplet.store import read_store, write_store


def one_line_error(code, err, *needles):
    assert code == 2 and "Traceback" not in err and err.count("\n") == 1, err
    assert err.startswith("error: ") and all(n in err for n in needles), err


def test_import_bvh_and_asf_amc(run, tmp_path, mocap_bvh, mocap_amc):
    code, out, err = run("import", mocap_bvh, "--format", "bvh", "--out", tmp_path / "w.zarr")
    assert code == 0, err
    store = read_store(tmp_path / "w.zarr")
    assert store.names == ["walk"] and store.fps == 30.0 and list(store.frames) == ["joints_3d"]
    np.testing.assert_array_equal(store.frames["joints_3d"], load_motion(mocap_bvh).frames["joints_3d"])
    assert store.attrs["skeleton_convention"] == "lafan1-mixamo" and store.attrs["units"] == "cm"
    assert store.attrs["provenance"]["config"]["format"] == "bvh"

    code, _, err = run("import", mocap_bvh, "--format", "bvh", "--units", "cm", "--up", "y", "--resample", "10",
                       "--out", tmp_path / "w10.zarr")
    assert code == 0, err
    assert read_store(tmp_path / "w10.zarr").lengths.tolist() == [7]

    code, _, err = run("import", mocap_amc, "--format", "asf-amc", "--fps", "60", "--out", tmp_path / "c.zarr")
    assert code == 0, err
    cmu = read_store(tmp_path / "c.zarr")
    assert cmu.names == ["07_01"] and cmu.fps == 60.0 and cmu.attrs["skeleton_file"] == "07.asf"
    code, _, err = run("import", mocap_amc, "--format", "asf-amc", "--skeleton", mocap_amc.with_name("07.asf"),
                       "--out", tmp_path / "c2.zarr")
    assert code == 0 and read_store(tmp_path / "c2.zarr").fps == 120.0, err
    code, _, err = run("import", mocap_amc.parent, "--format", "asf-amc", "--out", tmp_path / "folder.zarr")
    assert code == 0 and read_store(tmp_path / "folder.zarr").names == ["07_01"], err


def test_import_refuses_options_a_format_does_not_take_and_bad_files(run, tmp_path, mocap_bvh, mocap_amc):
    code, _, err = run("import", mocap_bvh, "--format", "bvh", "--skeleton", "x.asf", "--out", tmp_path / "s.zarr")
    one_line_error(code, err, "format 'bvh' does not take --skeleton")
    code, _, err = run("import", mocap_amc, "--format", "npz", "--joint-map", "m.json", "--out", tmp_path / "s.zarr")
    one_line_error(code, err, "format 'npz' does not take --joint-map")
    broken = tmp_path / "broken.bvh"
    broken.write_text(mocap_bvh.read_text().split("MOTION")[0])
    code, _, err = run("import", broken, "--format", "bvh", "--out", tmp_path / "s.zarr")
    one_line_error(code, err, str(broken), "no MOTION section")
    (tmp_path / "odd.json").write_text('{"hip": "Pelvis"}')
    code, _, err = run("import", mocap_bvh, "--format", "bvh", "--joint-map", tmp_path / "odd.json",
                       "--out", tmp_path / "s.zarr")
    one_line_error(code, err, "joint map hip -> Pelvis: 'Pelvis' is not a joint of the skeleton")
    assert not (tmp_path / "s.zarr").exists()


def test_evaluate_with_a_bvh(run, tmp_path, mocap_bvh):
    code, out, err = run("evaluate", "--pred", mocap_bvh, "--gt", mocap_bvh)
    assert code == 0, err
    assert json.loads(out)["overall"]["mpjpe"] == pytest.approx(0.0, abs=1e-6)
    noisy = load_motion(mocap_bvh)
    noisy.frames["joints_3d"] = noisy.frames["joints_3d"] + np.float32(0.01) * np.sign(
        np.random.default_rng(0).normal(size=noisy.frames["joints_3d"].shape)).astype(np.float32)
    write_store(tmp_path / "noisy.zarr", noisy)
    code, out, err = run("evaluate", "--pred", tmp_path / "noisy.zarr", "--gt", mocap_bvh, "--out", tmp_path / "e.json")
    assert code == 0, err
    result = json.loads((tmp_path / "e.json").read_text())
    assert result["field"] == "joints_3d" and 5.0 < result["overall"]["mpjpe"] < 25.0


def test_render_and_export_a_bvh(run, tmp_path, mocap_bvh):
    code, out, err = run("render", mocap_bvh, "--seq", "walk", "--out", tmp_path / "w.gif", "--max-frames", "4")
    assert code == 0 and (tmp_path / "w.gif").stat().st_size > 0, err
    code, _, err = run("export", mocap_bvh, "--format", "npz", "--out", tmp_path / "w.npz")
    assert code == 0, err
    np.testing.assert_array_equal(np.load(tmp_path / "w.npz")["poses_3d/walk"],
                                  load_motion(mocap_bvh).frames["joints_3d"])
    code, _, err = run("render", mocap_bvh, "--seq", "run", "--out", tmp_path / "r.gif")
    one_line_error(code, err, "no sequence named 'run'")


def test_train_supervised_on_bvh_and_a_mocap_folder(run, tmp_path, mocap_bvh, mocap_amc):
    code, out, err = run("train-supervised", "--mocap", mocap_bvh, "--out", tmp_path / "o.pt", "--profile", "smoke",
                         "--test", mocap_amc)
    assert code == 0, err
    brief = json.loads(out.splitlines()[0])
    assert brief["steps"] == 6 and (tmp_path / "o.pt").exists()
    # the 3D-only test mocap was seen by a virtual camera and scored
    assert brief["test"]["mpjpe"] > 0
    metrics = json.loads((tmp_path / "o.metrics.json").read_text())
    assert list(metrics["test"]["per_sequence"]) == ["07_01"]
    folder = mocap_amc.parent
    mocap_bvh.rename(folder / "walk.bvh")
    code, out, err = run("train-supervised", "--mocap", folder, "--out", tmp_path / "f.pt", "--profile", "smoke",
                         "--exclude", "07_01")
    assert code == 0, err
    import torch

    payload = torch.load(tmp_path / "f.pt", weights_only=True)
    assert payload["extra"]["excluded_clips"] == ["07_01"]


def test_imitate_a_bvh_reference(run, tmp_path, mocap_bvh):
    pytest.importorskip("mujoco")
    out = tmp_path / "sim.zarr"
    code, stdout, err = run("imitate", "--reference", mocap_bvh, "--out", out, "--profile", "smoke")
    assert code == 0, err
    sim = read_store(out)
    assert sim.names == ["walk"] and {"joints_3d", "qpos"} <= set(sim.frames)
    assert sim.attrs["provenance"]["inputs"]["reference"]["path"] == str(mocap_bvh)


def test_train_inbetween_on_a_bvh(run, tmp_path, mocap_bvh):
    import importlib.util

    if importlib.util.find_spec("posetriplet.cli.hallucinator") is None:
        pytest.skip("the in-betweening commands are not in this checkout")
    code, out, err = run("train-inbetween", "--mocap", mocap_bvh, "--out", tmp_path / "h.pt", "--profile", "smoke")
    assert code == 0, err
    assert (tmp_path / "h.pt").exists()
