"""The whole pipeline, end to end, at the smoke profile's tiny budgets, through `dvc repro`.

Two copies of the checkout run the graph side by side: the reference (one uninterrupted
`dvc repro`) and the one that is killed mid-stage and resumed. Runs are deterministic given
the profile's seeds and thread counts, so running them together changes no store (the kill
test compares them to the bit); it shortens the suite by sharing the cores.
"""

import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from pipeline import graph, paths

ROOT = Path(__file__).resolve().parents[2]
DVC = str(Path(sys.executable).parent / "dvc")
#: The stage in whose middle the second copy is killed.
KILL_AT = "train_r1"


def tracked_files() -> list[str]:
    out = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT, capture_output=True,
                         text=True, check=True).stdout.split()
    return [f for f in out if not f.startswith("artifacts/") and (ROOT / f).is_file()]


def copy_fresh(tmp_path_factory, name: str) -> Path:
    """A copy of the checkout (no artifacts, no lock file) on the smoke profile."""
    dest = tmp_path_factory.mktemp(name)
    for f in tracked_files():
        (dest / f).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / f, dest / f)
    subprocess.run(["git", "init", "-q"], cwd=dest, check=True)
    params = (dest / "params.yaml").read_text().replace("profile: default", "profile: smoke")
    (dest / "params.yaml").write_text(params)
    (dest / "dvc.lock").unlink(missing_ok=True)
    return dest


def dvc_env() -> dict:
    return dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")


def dvc(repo: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([DVC, *args], cwd=repo, env=dvc_env(), capture_output=True, text=True)


class BackgroundRepro:
    """`dvc repro` started in ``repo``, its output going to ``repo/<log>``."""

    def __init__(self, repo: Path, log: str = "repro.log"):
        self.repo = repo
        self.log = repo / log
        with open(self.log, "w") as out:
            self.proc = subprocess.Popen([DVC, "repro"], cwd=repo, env=dvc_env(), stdout=out,
                                         stderr=subprocess.STDOUT, start_new_session=True)

    def wait(self) -> tuple[int, str]:
        returncode = self.proc.wait()
        return returncode, self.log.read_text()

    def kill(self) -> None:
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGKILL)
        self.proc.wait()


class KilledRepro:
    """`dvc repro` in ``repo``, `kill -9`-ed a second into stage ``KILL_AT``, then (the
    documented next step) `dvc repro` again; all on a thread, beside the reference run."""

    def __init__(self, repo: Path):
        self.repo = repo
        self.first = BackgroundRepro(repo, "first.log")
        self.resumed: BackgroundRepro | None = None
        self.error: str | None = None
        self.finished: list[str] = []
        self.thread = threading.Thread(target=self._kill_then_resume, daemon=True)
        self.thread.start()

    def _kill_then_resume(self) -> None:
        target = f"Running stage '{KILL_AT}'"
        deadline = time.time() + 1800
        while target not in self.first.log.read_text() and self.first.proc.poll() is None \
                and time.time() < deadline:
            time.sleep(0.2)
        if self.first.proc.poll() is not None or target not in self.first.log.read_text():
            self.error = "the run ended before the stage to interrupt: " + self.first.log.read_text()[-2000:]
            self.first.kill()
            return
        time.sleep(1.0)
        self.first.kill()
        self.finished = [line.split("'")[1] for line in self.first.log.read_text().splitlines()
                         if line.startswith("Running stage")][:-1]
        self.resumed = BackgroundRepro(self.repo, "resumed.log")

    def wait(self) -> tuple[int, str]:
        self.thread.join()
        assert self.error is None, self.error
        return self.resumed.wait()

    def kill(self) -> None:
        # Killing the first run ends the watcher's wait; joining it means no resume starts after.
        self.first.kill()
        self.thread.join()
        if self.resumed is not None:
            self.resumed.kill()


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    if shutil.which("git") is None:
        pytest.skip("git is needed to copy the checkout")
    reference = BackgroundRepro(copy_fresh(tmp_path_factory, "repro"))
    killed = KilledRepro(copy_fresh(tmp_path_factory, "killed"))
    yield {"reference": reference, "killed": killed}
    reference.kill()
    killed.kill()


def test_repro_runs_every_stage_then_is_a_no_op(runs):
    run = runs["reference"]
    repo = run.repo
    returncode, first = run.wait()
    assert returncode == 0, first[-6000:]
    for stage in graph.stages():
        assert f"Running stage '{stage.name}'" in first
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


def stores(repo: Path) -> dict:
    from posetriplet.store import read_store

    out = {}
    for path in sorted((repo / "artifacts").rglob("*.zarr")):
        motion = read_store(path)
        out[str(path.relative_to(repo))] = (motion.names, {k: v for k, v in motion.frames.items()})
    return out


def test_kill_mid_stage_then_repro_finishes_without_rerunning_finished_stages(runs):
    """`kill -9` of `dvc repro` in the middle of a stage; the documented next step (`dvc repro`)
    finishes with the same stores as an uninterrupted run and reruns no finished stage."""
    run = runs["killed"]
    returncode, second = run.wait()
    assert returncode == 0, second[-6000:]
    assert "imitate_r1" in run.finished
    for stage in run.finished:
        assert f"Running stage '{stage}'" not in second, f"{stage} ran again after the kill"
    assert f"Running stage '{KILL_AT}'" in second
    returncode, log = runs["reference"].wait()
    assert returncode == 0, log[-6000:]
    got, want = stores(run.repo), stores(runs["reference"].repo)
    assert got.keys() == want.keys()
    for path in want:
        assert got[path][0] == want[path][0], path
        for field, array in want[path][1].items():
            np.testing.assert_array_equal(got[path][1][field], array, err_msg=f"{path}:{field}")
