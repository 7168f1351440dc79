import numpy as np
import pytest
import torch
from torchrl.envs import DMControlWrapper
from torchrl.envs.utils import check_env_specs

from posetriplet.imitator.batched_env import BatchedImitationEnv
from posetriplet.imitator.dmc_env import make_dmc_env


def test_dm_control_driver_specs(refs, config, humanoid):
    env = DMControlWrapper(make_dmc_env(refs, config, seed=0, humanoid=humanoid))
    check_env_specs(env)
    assert env.observation_spec["observation"].shape[-1] == BatchedImitationEnv(
        refs, config, 1, humanoid=humanoid).observation_size


@pytest.mark.parametrize("with_refs, mode, base_controller", [(True, "train", False), (False, "train", False),
                                                             (True, "rollout", False), (True, "train", True)])
def test_drivers_agree_step_for_step(refs, config, humanoid, with_refs, mode, base_controller):
    import dataclasses

    references = refs if with_refs else None
    config = dataclasses.replace(config, env=dataclasses.replace(config.env, base_controller=base_controller))
    batched = BatchedImitationEnv(references, config, 1, seed=3, mode=mode, humanoid=humanoid)
    dm = make_dmc_env(references, config, seed=3, mode=mode, humanoid=humanoid)
    td, ts = batched.reset(), dm.reset()
    assert np.array_equal(td["observation"][0].numpy(), ts.observation["observation"])
    rng = np.random.default_rng(1)
    amplitude = 1.0 if mode == "rollout" else 0.3  # rollout: force some fail-safe resets
    episodes_ended = 0
    for step in range(45):
        action = (amplitude * rng.uniform(-1, 1, batched.action_size)).astype(np.float32)
        out = batched.step(td.set("action", torch.from_numpy(action[None])))["next"]
        ts = dm.step(action.astype(np.float64))
        np.testing.assert_allclose(out["observation"][0].numpy(), ts.observation["observation"], atol=1e-5)
        assert out["reward"].item() == pytest.approx(ts.reward, abs=1e-6)
        assert out["done"].item() == ts.last()
        if ts.last():
            assert out["terminated"].item() == (ts.discount == 0.0)
            episodes_ended += 1
            # As a collector does: a partial reset (a full one restarts the rollout queue).
            td = batched.reset(out.set("_reset", torch.ones(1, 1, dtype=torch.bool)))
            ts = dm.reset()
            assert np.array_equal(td["observation"][0].numpy(), ts.observation["observation"])
        else:
            td = out
    if mode == "rollout":
        assert batched.terminations.sum() == dm.task.terminations.sum() > 0


def test_dm_control_driver_survives_a_diverging_step(refs, config, humanoid):
    env = make_dmc_env(refs, config, seed=0, humanoid=humanoid)
    env.reset()
    env.physics.data.qvel[6:] = 1e9
    ts = env.step(np.zeros(35))
    assert ts.last() and ts.discount == 0.0 and ts.reward == 0.0
    assert np.isfinite(ts.observation["observation"]).all() and np.isfinite(env.physics.data.qpos).all()
    assert env.task.num_diverged == 1


def test_drivers_agree_with_implicit_yaw_damping(refs, config, humanoid):
    """Both drivers' physics damp the root's rotation by the controller's root damping."""
    import dataclasses

    config = dataclasses.replace(config, env=dataclasses.replace(config.env, base_controller=True),
                                 controller=dataclasses.replace(config.controller, implicit_yaw_damping=True))
    batched = BatchedImitationEnv(refs, config, 1, seed=3, mode="train", humanoid=humanoid)
    dm = make_dmc_env(refs, config, seed=3, mode="train", humanoid=humanoid)
    assert dm.physics.model.dof_damping[3:6] == pytest.approx([config.controller.root_damping] * 3)
    assert not dm.physics.model.dof_damping[:3].any() and config.controller.root_damping > 0
    td, ts = batched.reset(), dm.reset()
    rng = np.random.default_rng(1)
    for step in range(30):
        action = (0.3 * rng.uniform(-1, 1, batched.action_size)).astype(np.float32)
        out = batched.step(td.set("action", torch.from_numpy(action[None])))["next"]
        ts = dm.step(action.astype(np.float64))
        np.testing.assert_allclose(out["observation"][0].numpy(), ts.observation["observation"], atol=1e-5)
        if ts.last():
            break
        td = out


def test_drivers_start_on_the_floor_alike(refs, config, humanoid):
    """With ``env.start_on_floor`` both drivers start the walk (which begins 5 mm above the
    floor) with the body's lowest point on it, and step alike from there."""
    import dataclasses

    config = dataclasses.replace(config, env=dataclasses.replace(config.env, start_on_floor=0.03))
    batched = BatchedImitationEnv(refs[:1], config, 1, seed=0, mode="rollout", humanoid=humanoid)
    dm = make_dmc_env(refs[:1], config, seed=0, mode="rollout", humanoid=humanoid)
    td, ts = batched.reset(), dm.reset()
    assert humanoid.floor_clearance(refs[0].qpos[0]) > 0.003
    assert humanoid.floor_clearance(dm.physics.data.qpos) == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(td["observation"][0].numpy(), ts.observation["observation"], atol=1e-5)
    for step in range(10):
        action = np.zeros(batched.action_size, dtype=np.float32)
        out = batched.step(td.set("action", torch.from_numpy(action[None])))["next"]
        ts = dm.step(action.astype(np.float64))
        np.testing.assert_allclose(out["observation"][0].numpy(), ts.observation["observation"], atol=1e-5)
        td = out
