"""The MuJoCo Warp backend (``imitator.env.physics: warp``) against ``mujoco.batch``, on the CPU.

MuJoCo Warp and Warp come with the ``test`` extra (``warp``). The first run on a machine
compiles Warp's kernels (26 s of the file's 34 s here; cached under ``~/.cache/warp``).
"""

import dataclasses
import os
import sys

import numpy as np
import pytest
import torch

if not torch.cuda.is_available():
    os.environ.setdefault("CUDA_VISIBLE_DEVICES", "")  # Warp on the CPU, quietly

from posetriplet.config import load_config  # noqa: E402
from posetriplet.errors import InputError  # noqa: E402
from posetriplet.imitator.batched_env import BatchedImitationEnv  # noqa: E402
from posetriplet.imitator.physics import resolve_physics, warp_available  # noqa: E402
from posetriplet.imitator.task_config import EnvConfig  # noqa: E402
from posetriplet.imitator.warp_driver import (WarpPhysics, max_constraint_rows, max_contacts,  # noqa: E402
                                               parity_max_error)

#: qpos difference (m, rad) allowed after 50 control steps (250 substeps): float32 against
#: float64 (measured: 1.5e-5, seed 0; 3.4e-5, seed 1). After 100 steps, with contacts made
#: and broken at slightly different substeps, it grows to 5e-2: parity is for short horizons.
PARITY_TOLERANCE = 1e-3


def with_physics(config, physics):
    return dataclasses.replace(config, env=dataclasses.replace(config.env, physics=physics))


def test_parity_with_mujoco_batch():
    error = parity_max_error(steps=50, seed=0)
    assert 0.0 < error < PARITY_TOLERANCE


def test_env_on_warp_matches_mujoco(refs, config, humanoid):
    envs = [BatchedImitationEnv(refs, with_physics(config, p), 3, seed=0, humanoid=humanoid, mode="rollout")
            for p in ("mujoco", "warp")]
    assert [e.physics.name for e in envs] == ["mujoco", "warp"]
    tds = [e.reset() for e in envs]
    np.testing.assert_allclose(tds[1]["observation"].numpy(), tds[0]["observation"].numpy(), atol=1e-5)
    rng = np.random.default_rng(1)
    for _ in range(15):
        action = torch.from_numpy((0.3 * rng.uniform(-1, 1, (3, 35))).astype(np.float32))
        outs = [e.step(td.set("action", action.clone()))["next"] for e, td in zip(envs, tds)]
        ref, warp = outs
        assert set(warp.keys(True, True)) == set(ref.keys(True, True))
        for key in ref.keys(True, True):
            assert warp[key].dtype == ref[key].dtype and warp[key].shape == ref[key].shape, key
        np.testing.assert_allclose(warp["observation"].numpy(), ref["observation"].numpy(), atol=1e-4)
        np.testing.assert_allclose(warp["reward"].numpy(), ref["reward"].numpy(), atol=1e-5)
        np.testing.assert_allclose(warp["info", "reward_terms"].numpy(), ref["info", "reward_terms"].numpy(),
                                   atol=1e-5)
        np.testing.assert_allclose(warp["info", "qpos"].numpy(), ref["info", "qpos"].numpy(), atol=1e-4)
        for key in ("done", "terminated", "truncated", ("info", "fail_safe"), ("info", "diverged")):
            assert torch.equal(warp[key], ref[key]), key
        tds = outs


def test_warp_divergence_is_detected_and_reset(refs, config, humanoid):
    env = BatchedImitationEnv(refs, with_physics(config, "warp"), 3, seed=0, humanoid=humanoid)
    views = env.physics.torch
    assert views["qpos"].data_ptr() == env.physics.data.qpos.ptr  # a view, not a copy
    td = env.reset()
    views["qpos"][1, 3:7] = float("nan")  # a NaN state in env 1
    out = env.step(td.set("action", torch.zeros(3, 35)))["next"]
    assert out["info", "diverged"].tolist() == [False, True, False]
    assert out["terminated"][1].item() and out["reward"][1].item() == 0.0
    assert torch.isfinite(out["observation"]).all() and torch.isfinite(out["info", "qpos"]).all()
    assert env.num_diverged == 1
    # Overflow without a NaN: a velocity above MuJoCo's 1e10 is a failure of the engine itself.
    views["qvel"][2, 6:] = 1e12
    assert env.physics.failed().tolist() == [False, False, True]
    out = env.step(out.set("action", torch.zeros(3, 35)))["next"]
    assert out["info", "diverged"][2].item() and torch.isfinite(out["observation"]).all()
    assert env.num_diverged == 2 and not env.physics.failed().any()


def test_warp_dropped_constraints_count_as_failure(humanoid):
    physics = WarpPhysics(humanoid.model, 2, device="cpu", njmax=8)  # standing needs 32 rows
    qpos = np.repeat(humanoid.standing_qpos()[None], 2, axis=0)
    physics.set_state(np.arange(2), qpos, np.zeros((2, humanoid.nv)), qpos[:, 7:])
    assert physics.step(qpos[:, 7:], humanoid.pelvis_id, np.zeros((2, 6)), 5).all()
    assert max_constraint_rows(humanoid.model, max_contacts(humanoid.model)) >= 32  # the default


def test_physics_config():
    assert EnvConfig().physics == "mujoco"  # the default profile stays on mujoco.batch
    with pytest.raises(InputError, match=r"physics 'bullet' is not one of mujoco, warp, auto"):
        EnvConfig(physics="bullet")
    with pytest.raises(InputError, match="physics"):
        load_config("smoke", {"imitator": {"env": {"physics": "bullet"}}})
    paper = load_config("paper").imitator.env.physics
    assert paper == "auto"
    expected = "warp" if torch.cuda.is_available() and warp_available() else "mujoco"
    assert resolve_physics(paper) == expected


def test_warp_missing_is_one_line(monkeypatch, config, humanoid):
    monkeypatch.setitem(sys.modules, "mujoco_warp", None)  # import fails
    with pytest.raises(InputError) as e:
        BatchedImitationEnv(None, with_physics(config, "warp"), 1, humanoid=humanoid)
    assert "pip install 'posetriplet[warp]'" in str(e.value) and "\n" not in str(e.value)
