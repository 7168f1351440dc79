"""The `hallucinate` stage on the smoke budget, as DVC runs it."""

import contextlib
import io
import json
import runpy
import sys
from pathlib import Path

import numpy as np
import pytest

from posetriplet.hallucinator.checkpoint import load_checkpoint
from posetriplet.store import read_store, write_store

ROOT = Path(__file__).resolve().parents[2]


def stage(*args):
    """Run ``stages/hallucinate.py`` in this process; returns ``(exit code, stdout, stderr)``."""
    argv = ["stages/hallucinate.py", "--profile", "smoke", *map(str, args)]
    out, err = io.StringIO(), io.StringIO()
    saved_argv, saved_path = sys.argv, list(sys.path)
    sys.argv = argv
    sys.path.insert(0, str(ROOT / "stages"))
    code = 0
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
            runpy.run_path(str(ROOT / argv[0]), run_name="__main__")
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else 1
    finally:
        sys.argv, sys.path[:] = saved_argv, saved_path
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def imitated(tmp_path_factory, demo_motion):
    """An imitated-like store (joints_3d, fail_safe, terminations) and a test store."""
    tmp = tmp_path_factory.mktemp("hallucinate")
    motion = demo_motion.select([demo_motion.index(n) for n in ("walk", "kick", "punch", "jump")])
    fail = np.zeros(motion.num_frames, dtype=np.uint8)
    fail[[20, 60]] = 1
    motion.frames["fail_safe"] = fail
    motion.sequences["terminations"] = np.array([0, 1, 1, 0])
    motion.attrs["humanoid"] = {"rest": np.eye(17, 3).tolist(), "config": {}}  # the body it was simulated on
    write_store(tmp / "imitated.zarr", motion)
    write_store(tmp / "test.zarr", demo_motion.select([demo_motion.index("run")]))
    return tmp


def test_stage_trains_generates_and_warm_starts(imitated):
    tmp = imitated
    code, out, err = stage("--round", "2", "--motion", tmp / "imitated.zarr", "--out", tmp / "gen.zarr",
                           "--model-out", tmp / "h.pt", "--metrics", tmp / "h.json", "--test", tmp / "test.zarr")
    assert code == 0, err
    assert "wrote" in out and "generated 2 x 30 frames" in out
    gen = read_store(tmp / "gen.zarr")
    assert len(gen) == 2 and (gen.lengths == 30).all() and set(gen.frames) == {"joints_3d", "key_frame"}
    prov = gen.attrs["provenance"]
    assert prov["stage"] == "hallucinate" and prov["round"] == 2 and "motion" in prov["inputs"]
    assert prov["config"]["hallucinate"]["train"]["steps"] == 4
    assert set(gen.attrs["key_frames"]) == set(gen.names)
    assert gen.attrs["humanoid"]["rest"] == np.eye(17, 3).tolist()  # re-imitation simulates that body again
    ckpt = load_checkpoint(tmp / "h.pt", "cpu")
    assert ckpt.payload["round"] == 2 and ckpt.config.model.width == 16
    metrics = json.loads((tmp / "h.json").read_text())
    assert metrics["steps"] == 4 and metrics["training"]["fail_safe_frames"] == 2
    assert metrics["training"]["clean_clips"] == 6  # 4 sequences, 2 of them cut once
    assert set(metrics["test"]) == {"5", "15", "30"}
    assert metrics["test"]["5"]["windows"] == 25 - 16 + 1 and metrics["test"]["30"]["windows"] == 0
    assert metrics["generation"]["frames"] == 60

    code, _, err = stage("--round", "3", "--motion", tmp / "imitated.zarr", "--out", tmp / "gen3.zarr",
                         "--model-out", tmp / "h3.pt", "--init", tmp / "h.pt")
    assert code == 0, err
    warm = load_checkpoint(tmp / "h3.pt", "cpu")
    assert warm.payload["extra"]["provenance"]["inputs"]["init"]["path"] == str(tmp / "h.pt")


def test_stage_bad_input_is_one_line(imitated, tmp_path):
    tmp = imitated
    code, _, err = stage("--motion", tmp_path / "absent.zarr", "--out", tmp_path / "g.zarr", "--model-out",
                         tmp_path / "h.pt")
    assert code == 2 and err.strip().startswith("error: ") and len(err.strip().splitlines()) == 1
    code, _, err = stage("--motion", tmp / "imitated.zarr", "--out", tmp_path / "g.zarr", "--model-out",
                         tmp_path / "h.pt", "--init", tmp / "imitated.zarr")
    assert code == 2 and "hallucinator checkpoint" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "g.zarr").exists() and not (tmp_path / "h.pt").exists()
