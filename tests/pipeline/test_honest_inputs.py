"""Honest self-supervision: ground-truth 3D, extrinsics and the raw mocap reach evaluation
stages only; the unlabeled store holds what a detector's output holds, nothing more."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pipeline import graph, paths
from posetriplet.config import load_config
from posetriplet.estimator.jobs import read_unlabeled
from posetriplet.store import MotionSet, read_store, write_store

ROOT = Path(__file__).resolve().parents[2]

#: Stages that may read ground truth: they score, and nothing trains on what they write.
EVALUATION_PREFIXES = ("prepare", "evaluate_", "diagnose_", "oracle", "report")
#: What only evaluation may read.
SECRETS = {str(paths.TEST), str(paths.TRAIN_3D_HIDDEN), "data/deepmimic_h36m17.npz",
           str(paths.ORACLE_MODEL), str(paths.ORACLE_ESTIMATE), str(paths.ORACLE_EVALUATION)}


def evaluation_outputs(stages) -> set[str]:
    out = set()
    for s in stages:
        if s.name.startswith(EVALUATION_PREFIXES) and s.name != "prepare":
            out |= set(s.outs) | set(s.metrics) | set(s.logs) | set(s.plots)
    return out


@pytest.mark.parametrize("layout", [graph.Layout(4, 2, "all"), graph.Layout(3, 1, "current")])
def test_no_training_stage_reads_ground_truth(layout):
    stages = graph.stages(layout)
    forbidden = SECRETS | evaluation_outputs(stages)
    for stage in stages:
        if stage.name.startswith(EVALUATION_PREFIXES):
            continue
        reads = set(stage.deps) | set(stage.args.values()) | {a for v in stage.args.values() for a in v.split()}
        leaked = reads & forbidden
        assert not leaked, f"stage {stage.name} reads {sorted(leaked)}"


def test_evaluation_outputs_feed_nothing_but_the_report():
    stages = graph.stages(graph.Layout(4, 2, "all"))
    produced = evaluation_outputs(stages)
    for stage in stages:
        if stage.name == "report" or stage.name.startswith("diagnose_"):
            continue
        assert not set(stage.deps) & produced, stage.name


def test_prepare_keeps_only_detector_output_in_the_unlabeled_store(tmp_path):
    train, hidden, test = tmp_path / "train.zarr", tmp_path / "hidden.zarr", tmp_path / "test.zarr"
    result = subprocess.run([sys.executable, "stages/prepare.py", "--profile", "smoke", "--train-out", str(train),
                             "--hidden-out", str(hidden), "--test-out", str(test)],
                            cwd=ROOT, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    unlabeled = read_store(train)
    assert set(unlabeled.frames) == {"joints_2d", "confidence"}
    assert set(unlabeled.sequences) == {"fps", "camera_intrinsics", "camera_image_size"}
    secret = read_store(hidden)
    assert secret.names == unlabeled.names
    assert {"joints_3d", "joints_3d_camera", "camera_rotation", "camera_translation"} <= \
        set(secret.frames) | set(secret.sequences)


def test_training_reads_only_the_2d_side_of_an_unlabeled_store(tmp_path):
    n = 12
    motion = MotionSet(["a"], [n], {
        "joints_2d": np.full((n, 17, 2), 500, np.float32), "confidence": np.ones((n, 17), np.float32),
        "joints_3d": np.ones((n, 17, 3), np.float32), "joints_3d_camera": np.ones((n, 17, 3), np.float32)},
        {"fps": np.array([30.0]), "camera_intrinsics": np.array([[1000.0, 1000, 500, 500]]),
         "camera_image_size": np.array([[1000.0, 1000]]), "camera_rotation": np.eye(3)[None],
         "camera_translation": np.ones((1, 3))})
    write_store(tmp_path / "s.zarr", motion)
    loaded = read_unlabeled(tmp_path / "s.zarr")
    assert set(loaded.frames) == {"joints_2d", "confidence"}
    assert set(loaded.sequences) == {"fps", "camera_intrinsics", "camera_image_size"}


@pytest.mark.parametrize("profile", ["smoke", "default", "paper"])
def test_the_humanoid_is_not_fitted_to_the_data(profile):
    """Round 0's body is the documented default; from round 1 the estimates' own (below)."""
    from posetriplet.humanoid.model import DEFAULT_BONE_LENGTHS, Humanoid, rest_pose_from_bone_lengths

    config = load_config(profile)
    assert config.imitator.humanoid.bone_lengths is None
    body = Humanoid(None, config.imitator.humanoid)
    np.testing.assert_allclose(body.rest, rest_pose_from_bone_lengths(DEFAULT_BONE_LENGTHS))


def test_the_estimated_body_comes_from_the_2d_alone(tmp_path):
    """The proportions the estimate stage records (and the imitator's humanoid takes) are the
    estimates' of the 2D: ground-truth 3D and extrinsics in the input change nothing."""
    from posetriplet.camera import CameraSampler
    from posetriplet.estimator.checkpoint import save_checkpoint
    from posetriplet.estimator.jobs import estimate_files
    from posetriplet.formats.demo import load_demo_mocap
    from posetriplet.views import view_motion
    from tests.estimator.test_model import random_model

    clips = load_demo_mocap()
    seen = view_motion(clips.select([clips.index("walk")]), CameraSampler(seed=4), 2, keep_3d=True)
    model = random_model((3, 3, 3))
    save_checkpoint(tmp_path / "p.pt", model)
    write_store(tmp_path / "with_truth.zarr", seen)
    detector_only = MotionSet(list(seen.names), seen.lengths,
                              {k: seen.frames[k] for k in ("joints_2d", "confidence") if k in seen.frames},
                              {k: seen.sequences[k] for k in ("fps", "camera_intrinsics", "camera_image_size")},
                              list(seen.sources), seen.fps)
    write_store(tmp_path / "detector_only.zarr", detector_only)
    config = load_config("smoke")
    bodies = [estimate_files(tmp_path / "p.pt", tmp_path / f"{name}.zarr", tmp_path / f"{name}_out.zarr", config,
                             progress=False).attrs["body"] for name in ("with_truth", "detector_only")]
    assert bodies[0] == bodies[1] and bodies[0]["from"] == "estimates"
