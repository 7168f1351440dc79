"""The whole pipeline, end to end, at the smoke profile's tiny budgets, through `dvc repro`."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pipeline import graph, paths

ROOT = Path(__file__).resolve().parents[2]


def tracked_files() -> list[str]:
    out = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT, capture_output=True,
                         text=True, check=True).stdout.split()
    return [f for f in out if not f.startswith("artifacts/") and (ROOT / f).is_file()]


@pytest.fixture(scope="module")
def repo(tmp_path_factory):
    if shutil.which("git") is None:
        pytest.skip("git is needed to copy the checkout")
    dest = tmp_path_factory.mktemp("repro")
    for f in tracked_files():
        (dest / f).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / f, dest / f)
    subprocess.run(["git", "init", "-q"], cwd=dest, check=True)
    params = (dest / "params.yaml").read_text().replace("profile: default", "profile: smoke")
    (dest / "params.yaml").write_text(params)
    (dest / "dvc.lock").unlink(missing_ok=True)
    return dest


def dvc(repo: Path, *args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    return subprocess.run([str(Path(sys.executable).parent / "dvc"), *args], cwd=repo, env=env,
                          capture_output=True, text=True)


def test_repro_runs_every_stage_then_is_a_no_op(repo):
    first = dvc(repo, "repro")
    assert first.returncode == 0, first.stdout[-3000:] + first.stderr[-3000:]
    for stage in graph.stages():
        assert f"Running stage '{stage.name}'" in first.stdout
        for out in stage.outs + stage.logs + stage.metrics + stage.plots:
            assert (repo / out).exists(), f"{stage.name} did not write {out}"
    table = json.loads((repo / paths.ROUNDS_TABLE).read_text())
    assert [row["round"] for row in table["rounds"]] == list(range(graph.configured_rounds()))
    assert all(row["mpjpe"] > 0 for row in table["rounds"])
    second = dvc(repo, "repro")
    assert second.returncode == 0
    assert "Running stage" not in second.stdout
    status = dvc(repo, "status")
    assert "up to date" in status.stdout


def copy_fresh(tmp_path_factory, name: str) -> Path:
    dest = tmp_path_factory.mktemp(name)
    for f in tracked_files():
        (dest / f).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / f, dest / f)
    subprocess.run(["git", "init", "-q"], cwd=dest, check=True)
    params = (dest / "params.yaml").read_text().replace("profile: default", "profile: smoke")
    (dest / "params.yaml").write_text(params)
    (dest / "dvc.lock").unlink(missing_ok=True)
    return dest


def stores(repo: Path) -> dict:
    from posetriplet.store import read_store

    out = {}
    for path in sorted((repo / "artifacts").rglob("*.zarr")):
        motion = read_store(path)
        out[str(path.relative_to(repo))] = (motion.names, {k: v for k, v in motion.frames.items()})
    return out


def test_kill_mid_stage_then_repro_finishes_without_rerunning_finished_stages(repo, tmp_path_factory):
    """`kill -9` of `dvc repro` in the middle of a stage; the documented next step (`dvc repro`)
    finishes with the same stores as an uninterrupted run and reruns no finished stage."""
    import signal
    import time

    reference = repo  # the uninterrupted run of test_repro_runs_every_stage_then_is_a_no_op
    if not (reference / paths.ROUNDS_TABLE).exists():
        assert dvc(reference, "repro").returncode == 0
    killed = copy_fresh(tmp_path_factory, "killed")
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    log = killed / "first.log"
    with open(log, "w") as out:
        proc = subprocess.Popen([str(Path(sys.executable).parent / "dvc"), "repro"], cwd=killed, env=env,
                                stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
    target = "Running stage 'train_r1'"
    deadline = time.time() + 600
    while target not in log.read_text() and proc.poll() is None and time.time() < deadline:
        time.sleep(0.2)
    assert proc.poll() is None, "the run ended before the stage to interrupt: " + log.read_text()[-2000:]
    time.sleep(1.0)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    finished = [line.split("'")[1] for line in log.read_text().splitlines() if line.startswith("Running stage")][:-1]
    assert "imitate_r1" in finished
    second = dvc(killed, "repro")
    assert second.returncode == 0, second.stdout[-3000:] + second.stderr[-3000:]
    for stage in finished:
        assert f"Running stage '{stage}'" not in second.stdout, f"{stage} ran again after the kill"
    assert "Running stage 'train_r1'" in second.stdout
    got, want = stores(killed), stores(reference)
    assert got.keys() == want.keys()
    for path in want:
        assert got[path][0] == want[path][0], path
        for field, array in want[path][1].items():
            np.testing.assert_array_equal(got[path][1][field], array, err_msg=f"{path}:{field}")
