"""Tiny-budget runs of the project -> train -> estimate stages as DVC runs them (smoke profile)."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from posetriplet.camera import CameraSampler
from posetriplet.estimator.checkpoint import load_checkpoint
from posetriplet.formats.demo import load_demo_mocap
from posetriplet.store import read_store, write_store
from posetriplet.views import view_motion

ROOT = Path(__file__).resolve().parents[2]


class Result:
    def __init__(self, returncode, stderr):
        self.returncode, self.stderr = returncode, stderr


def stage(name, *args):
    """Run ``stages/NAME.py`` as DVC does, in this process (saves a torch import per call)."""
    import contextlib
    import io
    import runpy

    argv = [f"stages/{name}.py", "--profile", "smoke", "--round", "0", *map(str, args)]
    err = io.StringIO()
    saved_argv, saved_path = sys.argv, list(sys.path)
    sys.argv = argv
    sys.path.insert(0, str(ROOT / "stages"))  # as when the script runs: its folder first
    code = 0
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            runpy.run_path(str(ROOT / argv[0]), run_name="__main__")
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else 1
    finally:
        sys.argv, sys.path[:] = saved_argv, saved_path
    return Result(code, err.getvalue())


@pytest.fixture(scope="module")
def stores(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("stages")
    demo = load_demo_mocap()
    clips = demo.select([demo.index(n) for n in ("walk", "kick", "punch")])
    paths = {"motion": tmp / "motion.zarr", "real": tmp / "real_2d.zarr", "test": tmp / "test.zarr"}
    write_store(paths["motion"], clips.select([0, 1]))
    write_store(paths["real"], view_motion(clips, CameraSampler(seed=1), 1, keep_3d=False))
    write_store(paths["test"], view_motion(clips.select([2]), CameraSampler(seed=2), 1))
    return tmp, paths


def test_project_train_estimate(stores):
    tmp, paths = stores
    pairs, info = tmp / "pairs.zarr", tmp / "project.json"
    r = stage("project", "--motion", paths["motion"], "--real-2d", paths["real"], "--out", pairs, "--info", info)
    assert r.returncode == 0, r.stderr
    p = read_store(pairs)
    assert p.attrs["provenance"]["stage"] == "project" and p.attrs["provenance"]["round"] == 0
    assert any("/gan" in n for n in p.names) and any("/cam" in n for n in p.names)
    assert json.loads(info.read_text())["heuristic_views"] == 2

    ckpt, metrics = tmp / "model.pt", tmp / "train.json"
    r = stage("train", "--pairs", pairs, "--out", ckpt, "--metrics", metrics, "--test", paths["test"])
    assert r.returncode == 0, r.stderr
    summary = json.loads(metrics.read_text())
    assert summary["steps"] == 6 and len(summary["history"]) >= 1
    assert summary["test"]["mpjpe"] > 0 and "punch" in summary["test"]["per_sequence"]
    model, payload = load_checkpoint(ckpt, device="cpu")
    assert payload["round"] == 0 and payload["config"]["estimator"]["channels"] == 32
    assert payload["normalization"]["kind"] == "ray_slopes" and model.receptive_field == 9

    out = tmp / "estimate.zarr"
    r = stage("estimate", "--model", ckpt, "--input", paths["real"], "--out", out)
    assert r.returncode == 0, r.stderr
    est = read_store(out)
    real = read_store(paths["real"])
    assert est.names == real.names and est.num_frames == real.num_frames
    assert est.frames["joints_3d"].shape == est.frames["joints_3d_camera"].shape == (real.num_frames, 17, 3)
    assert np.isfinite(est.frames["joints_3d"]).all()
    # World motion stands on the ground; the stored extrinsics relate the two frames' roots.
    feet = est.frames["joints_3d"][:, [3, 6], 2].min(axis=1)
    for seq, cam in zip(est, est.cameras()):
        lowest = seq["joints_3d"][:, [3, 6], 2].min(axis=1)
        assert abs(np.quantile(lowest, 0.1) - 0.055) < 1e-4
    assert np.isfinite(feet).all()
    assert est.attrs["provenance"]["stage"] == "estimate"

    # Warm start from the previous round's checkpoint.
    r = stage("train", "--pairs", pairs, "--out", tmp / "model1.pt", "--metrics", tmp / "t1.json", "--init", ckpt)
    assert r.returncode == 0, r.stderr


def test_stage_errors_are_one_line(stores):
    tmp, paths = stores
    r = stage("train", "--pairs", paths["real"], "--out", tmp / "x.pt", "--metrics", tmp / "x.json")
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and "not a 2D-3D pair store" in r.stderr
    r = stage("project", "--motion", paths["real"], "--out", tmp / "x.zarr")
    assert r.returncode == 2 and "no joints_3d" in r.stderr
