"""The whole pipeline, end to end, at the smoke profile's tiny budgets, through `dvc repro`."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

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
