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


def test_rounds_follow_the_layout():
    layout = graph.Layout(rounds=4, hallucinate_from=2, train_on="all")
    names = [s.name for s in graph.stages(layout)]
    assert names[:2] == ["prepare", "bootstrap"]
    assert "estimate_r0" not in names and "hallucinate_r1" not in names
    for k in (2, 3):
        assert {f"hallucinate_r{k}", f"reimitate_r{k}"} <= set(names)
    by_name = {s.name: s for s in graph.stages(layout)}
    assert by_name["imitate_r0"].args["reference"] == str(paths.bootstrap())
    assert by_name["project_r2"].args["motion"] == str(paths.imitated(2))
    assert by_name["project_hallucinated_r2"].args["motion"] == str(paths.reimitated(2))
    assert by_name["train_r3"].args["pairs"].split() == [str(paths.pairs(j)) for j in range(4)] + \
        [str(paths.hallucinated_pairs(j)) for j in (2, 3)]
    # The ablation row: round 2 trained again without its hallucinated pairs, and scored.
    assert by_name["train_without_hallucination_r2"].args["pairs"].split() == [str(paths.pairs(j)) for j in range(3)]
    assert "evaluate_without_hallucination_r2" in by_name and "train_without_hallucination_r3" not in by_name
    assert by_name["report"].args["ablation"] == str(paths.ablation_evaluation(2))
    assert "init" in by_name["hallucinate_r3"].args and "init" not in by_name["hallucinate_r2"].args
    assert "keep-clean-only" in by_name["reimitate_r2"].cmd
    assert by_name["train_r3"].args["init"] == str(paths.estimator(2)) and "init" not in by_name["train_r0"].args
    assert str(paths.estimator(2)) in by_name["train_r3"].deps
    fresh = {s.name: s for s in graph.stages(graph.Layout(rounds=2, warm_start=False))}
    assert "init" not in fresh["train_r1"].args
    current = {s.name: s for s in graph.stages(graph.Layout(rounds=2, hallucinate_from=1, train_on="current"))}
    assert current["train_r1"].args["pairs"].split() == [str(paths.pairs(1)), str(paths.hallucinated_pairs(1))]
    assert "hallucinate_r1" in current
    # Round 0's procedural pairs and the round's own; the earlier rounds' left out.
    first = {s.name: s for s in graph.stages(graph.Layout(rounds=4, hallucinate_from=2, train_on="first+current"))}
    assert first["train_r3"].args["pairs"].split() == [str(paths.pairs(0)), str(paths.pairs(3)),
                                                       str(paths.hallucinated_pairs(3))]
    assert first["train_r1"].args["pairs"].split() == [str(paths.pairs(0)), str(paths.pairs(1))]
    assert first["train_r0"].args["pairs"].split() == [str(paths.pairs(0))]


def test_bad_layouts_are_refused():
    import pytest

    with pytest.raises(ValueError, match="at least one round"):
        graph.Layout(rounds=0)
    with pytest.raises(ValueError, match="train_on"):
        graph.Layout(train_on="some")
    with pytest.raises(ValueError, match="train_processes"):
        graph.Layout(train_processes=0)


def test_training_stages_run_under_torchrun_when_asked():
    one = {s.name: s for s in graph.stages(graph.Layout(rounds=3))}
    assert one["train_r1"].cmd.startswith("python stages/train.py ")
    many = {s.name: s for s in graph.stages(graph.Layout(rounds=3, train_processes=2))}
    torchrun = "python -m torch.distributed.run --standalone --nproc_per_node=2 "
    for name in ("train_r0", "train_r2", "train_without_hallucination_r2", "oracle"):
        assert many[name].cmd.startswith(torchrun), name
    for name in ("imitate_r1", "estimate_r1", "evaluate_r1"):
        assert many[name].cmd == one[name].cmd
