"""The `imitate` stage with the smoke budget: store in, simulated store + policy + metrics out."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from posetriplet import skeleton
from posetriplet.formats.bvh import read_bvh
from posetriplet.formats.demo import load_demo_mocap
from posetriplet.imitator.checkpoint import load_checkpoint
from posetriplet.store import read_store, write_store

ROOT = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "MUJOCO_GL": "disable"}


def test_imitate_stage_smoke_with_warm_start(tmp_path):
    demo = load_demo_mocap(str(ROOT / "data/deepmimic_h36m17.npz"), fps=30.0)
    reference = demo.select([demo.index("walk"), demo.index("kick")])
    # a noisy copy (20 mm per joint and frame) must run through the same stage
    rng = np.random.default_rng(0)
    reference.frames["joints_3d"] = (reference.frames["joints_3d"]
                                     + rng.normal(0, 0.02, reference.frames["joints_3d"].shape)).astype(np.float32)
    # as the estimate stage records it: the body the motion's bones were rebuilt with
    body = skeleton.median_bone_lengths(reference.frames["joints_3d"])
    reference.attrs["body"] = {"bone_lengths": body.tolist(), "from": "estimates"}
    write_store(tmp_path / "ref.zarr", reference)

    def stage(tag, *extra):
        out = tmp_path / f"{tag}.zarr"
        cmd = [sys.executable, "stages/imitate.py", "--profile", "smoke", "--reference", str(tmp_path / "ref.zarr"),
               "--out", str(out), "--policy-out", str(tmp_path / f"{tag}.pt"),
               "--metrics-out", str(tmp_path / f"{tag}.json"), *extra]
        result = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, env=ENV)
        assert result.returncode == 0, result.stderr[-2000:]
        return read_store(out), load_checkpoint(tmp_path / f"{tag}.pt"), json.loads((tmp_path / f"{tag}.json").read_text())

    motion, ckpt, metrics = stage("first")
    assert motion.names == ["walk", "kick"]
    assert {"joints_3d", "qpos", "qvel", "reference_joints_3d", "residual_wrench"} <= set(motion.frames)
    assert {"terminations", "fps", "tracking_mpjpe"} <= set(motion.sequences)
    for arr in motion.frames.values():
        assert np.isfinite(arr).all()
    assert motion.attrs["provenance"]["stage"] == "imitate"
    # the humanoid was built with the reference's recorded proportions, not the default body's
    np.testing.assert_allclose(skeleton.bone_lengths(np.asarray(motion.attrs["humanoid"]["rest"])), body, atol=1e-5)
    assert ckpt.frames == 256 and ckpt.config["ppo"]["budget"]["total_frames"] == 256
    # the profile's policy corrects the no-learning controller (env.base_controller), so
    # nothing is cloned (cloning: tests/imitator/test_ppo.py); the statistics saw every PPO frame
    assert ckpt.config["imitator"]["env"]["base_controller"] is True
    assert metrics["training"]["pretrain"] is None
    assert int(ckpt.model.normalizer.count) == 256
    assert metrics["training"]["frames"] == 256
    assert metrics["rollout"]["sequences"] == 2 and "zero_termination_share" in metrics["rollout"]

    # the next round warm-starts from this policy: the sample count carries on
    motion2, ckpt2, metrics2 = stage("second", "--init-policy", str(tmp_path / "first.pt"))
    assert ckpt2.frames == 512 and len(ckpt2.history) == len(ckpt.history) + 2
    assert metrics2["training"]["pretrain"] is None  # a warm start is not cloned again
    assert int(ckpt2.model.normalizer.count) == 256 + 256
    assert motion2.attrs["provenance"]["inputs"]["init_policy"]["path"].endswith("first.pt")

    # and the simulated motion exports to BVH from its joint angles
    from posetriplet.cli import main as cli

    assert cli(["export", str(tmp_path / "first.zarr"), "--format", "bvh", "--out", str(tmp_path / "bvh")]) == 0
    bvh = read_bvh(tmp_path / "bvh" / "walk.bvh")
    assert len(bvh.motion) == motion.lengths[0]
    np.testing.assert_allclose(bvh.motion[:, 1], motion.split("qpos")[0][:, 2] * 100, atol=1e-3)


def test_imitate_stage_bad_input(tmp_path):
    result = subprocess.run([sys.executable, "stages/imitate.py", "--profile", "smoke", "--reference",
                             str(tmp_path / "missing.zarr"), "--out", str(tmp_path / "o.zarr"), "--policy-out",
                             str(tmp_path / "p.pt"), "--metrics-out", str(tmp_path / "m.json")],
                            cwd=ROOT, capture_output=True, text=True, env=ENV)
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [f"error: {tmp_path / 'missing.zarr'}: no such store"]
    assert not (tmp_path / "o.zarr").exists()
