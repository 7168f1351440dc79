import subprocess
import sys
from pathlib import Path

import yaml

from pipeline import graph, paths

ROOT = Path(__file__).resolve().parents[2]


def test_dvc_yaml_agrees_with_graph():
    result = subprocess.run([sys.executable, "-m", "pipeline", "check"], cwd=ROOT, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


def test_every_dependency_exists_or_is_produced_upstream():
    produced: set[str] = set()
    for stage in graph.stages():
        entry = stage.to_dvc()
        for dep in entry["deps"]:
            assert (ROOT / dep).exists() or dep in produced, f"{stage.name}: {dep} neither exists nor is produced"
        for out in entry["outs"] + entry.get("metrics", []) + entry.get("plots", []):
            produced.update([out] if isinstance(out, str) else out)


def test_stage_scripts_exist_and_params_are_defined():
    params = yaml.safe_load((ROOT / "params.yaml").read_text())
    assert (ROOT / "configs" / f"{params['profile']}.yaml").exists()
    for stage in graph.stages():
        assert (ROOT / stage.script).exists()


def test_round_dir_rejects_negative_rounds():
    assert str(paths.round_dir(2)) == "artifacts/round_2"
    try:
        paths.round_dir(-1)
    except ValueError:
        return
    raise AssertionError("negative round accepted")
