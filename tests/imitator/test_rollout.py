"""Deterministic rollouts: every frame recorded, fail-safe terminations counted, no NaN stored."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from posetriplet.config import load_config
from posetriplet.formats.demo import load_demo_mocap
from posetriplet.humanoid.retarget import references_from_motion_set
from posetriplet.imitator.batched_env import BatchedImitationEnv
from posetriplet.imitator.imitate import imitate, make_humanoid
from posetriplet.humanoid.retarget import ReferenceMotion
from posetriplet.imitator.rollout import _finish, rollout_references, rollout_round0, tracking_errors
from posetriplet.store import MotionSet, read_store, write_store

#: The plain environment (a zero action is PD tracking alone: nothing holds the body up or damps
#: its root), not the profile's residual policy on the controller: these tests are of the rollout
#: machinery.
PLAIN = {"imitator": {"env": {"base_controller": False, "root_force_scale": 1.5},
                      "controller": {"leg_support": 0.0, "implicit_yaw_damping": False}}}
CONFIG = load_config("smoke", PLAIN)


@pytest.fixture(scope="module")
def humanoid():
    return make_humanoid(CONFIG)


@pytest.fixture(scope="module")
def demo():
    return load_demo_mocap("data/deepmimic_h36m17.npz", fps=30.0)


@pytest.fixture(scope="module")
def references(demo, humanoid):
    clips = demo.select([demo.index("walk"), demo.index("kick"), demo.index("run")])
    return references_from_motion_set(clips, humanoid, CONFIG.imitator.env.control_fps)


def standing_store(humanoid, frames=20) -> MotionSet:
    joints = humanoid.forward_kinematics(humanoid.standing_qpos())
    return MotionSet.from_sequences(["stand"], [{"joints_3d": np.repeat(joints[None], frames, 0).astype(np.float32)}],
                                    fps=30.0)


def zero_policy(action_size):
    return lambda td: torch.zeros(td.shape[0], action_size)


def shove_policy(humanoid):
    """Pushes the root sideways with the full residual force: the humanoid is knocked off
    its reference again and again."""
    def act(td):
        a = torch.zeros(td.shape[0], humanoid.num_hinges + 6)
        a[:, humanoid.num_hinges + 1] = 1.0
        return a
    return act


def test_every_frame_recorded_and_terminations_counted(references, humanoid):
    result = rollout_references(shove_policy(humanoid), references, CONFIG.imitator, humanoid=humanoid,
                                num_envs=2, progress=False)
    motion = result.motion
    assert motion.names == [r.name for r in references]
    np.testing.assert_array_equal(motion.lengths, [len(r) for r in references])
    assert not result.summary["incomplete"]
    terminations = motion.sequences["terminations"]
    assert (terminations > 0).all()
    # A fail-safe reset puts the humanoid exactly in the reference state of that frame, so the
    # frames where simulation == reference are the first one plus one per termination.
    for i, ref in enumerate(references):
        sim = motion.split("joints_3d")[i]
        exact = np.linalg.norm(sim - ref.joints, axis=-1).max(-1) < 1e-4
        assert exact[0]
        assert motion.sequences["diverged"][i] == 0
        assert exact[1:].sum() == terminations[i], (ref.name, exact[1:].sum(), terminations[i])
        np.testing.assert_array_equal(exact[1:], motion.split("fail_safe")[i][1:] == 1)
    # pushing with 1.5 body weights: the residual force metric sees it
    assert result.summary["residual_force_body_weights"] == pytest.approx(1.5, rel=1e-3)
    np.testing.assert_allclose(np.abs(motion.frames["residual_wrench"][:, 1]).max(),
                               1.5 * humanoid.total_mass * humanoid.gravity, rtol=1e-4)


def test_the_physics_root_damping_counts_as_residual_torque(references, humanoid):
    """With the controller's implicit yaw damping the physics damps the root's rotation: a
    residual torque the actions do not show, which the rollout counts."""
    config = load_config("smoke", {**PLAIN, "imitator": {**PLAIN["imitator"], "controller": {
        "leg_support": 0.0, "implicit_yaw_damping": True}}}).imitator
    result = rollout_references(zero_policy(humanoid.num_hinges + 6), references[:1], config, humanoid=humanoid,
                                num_envs=1, progress=False)
    env_task = BatchedImitationEnv(references[:1], config, 1, humanoid=humanoid, mode="rollout").task
    frames = result.motion.frames
    wrench = frames["residual_wrench"].astype(np.float64)
    assert not wrench[:, :3].any()  # a zero action: no force
    expected = env_task.passive_root_torque(frames["qpos"].astype(np.float64), frames["qvel"].astype(np.float64))
    np.testing.assert_allclose(wrench[1:, 3:], expected[1:], rtol=1e-4, atol=1e-3)
    assert result.summary["residual_torque_body_weight_metres"] > 0.001


def test_rollout_is_deterministic(references, humanoid):
    a = rollout_references(zero_policy(humanoid.num_hinges + 6), references, CONFIG.imitator, humanoid=humanoid,
                           num_envs=3, progress=False)
    b = rollout_references(zero_policy(humanoid.num_hinges + 6), references, CONFIG.imitator, humanoid=humanoid,
                           num_envs=2, progress=False)
    np.testing.assert_allclose(a.motion.frames["qpos"], b.motion.frames["qpos"], atol=1e-9)
    np.testing.assert_array_equal(a.motion.sequences["terminations"], b.motion.sequences["terminations"])


def test_nan_actions_never_reach_the_motion(references, humanoid, tmp_path):
    nan = lambda td: torch.full((td.shape[0], humanoid.num_hinges + 6), float("nan"))  # noqa: E731
    result = rollout_references(nan, references[:1], CONFIG.imitator, humanoid=humanoid, num_envs=1,
                                progress=False)
    for name, arr in result.motion.frames.items():
        assert np.isfinite(arr).all(), name
    write_store(tmp_path / "ok.zarr", result.motion)


def test_non_finite_sequences_are_dropped_not_stored(tmp_path):
    T, nq, nv = 6, 36, 35
    good = np.zeros((T, 17, 3))
    bad = good.copy()
    bad[3, 2, 1] = np.nan
    out = _finish(["good", "bad"], 30.0, [good, bad], [np.zeros((T, nq))] * 2, [np.zeros((T, nv))] * 2,
                  [good, good], [np.zeros((T, 6))] * 2, [np.zeros(T)] * 2, np.zeros(2, int), np.zeros(2, int), 700.0)
    assert out.motion.names == ["good"] and out.summary["dropped_non_finite"] == ["bad"]
    write_store(tmp_path / "s.zarr", out.motion)
    assert read_store(tmp_path / "s.zarr").names == ["good"]
    with pytest.raises(FloatingPointError):
        _finish(["bad"], 30.0, [bad], [np.zeros((T, nq))], [np.zeros((T, nv))], [good], [np.zeros((T, 6))],
                [np.zeros(T)], np.zeros(1, int), np.zeros(1, int), 700.0)


def test_round0_rollout_follows_paths(humanoid):
    result = rollout_round0(zero_policy(humanoid.num_hinges + 6), CONFIG.imitator, humanoid=humanoid,
                            num_sequences=3, seed=0, min_frames=5, fall_trim=5, progress=False)
    s = result.summary
    assert s["paths"] == 3 and s["simulated_frames"] > 3
    # a fall ends a sequence: it is kept (one termination) or dropped as too short
    assert s["falls"] == int(result.motion.sequences["terminations"].sum()) + s["too_short_after_fall"]
    assert set(result.motion.sequences["terminations"]) <= {0, 1}
    assert s["path_distance"] >= 0 and np.isfinite(s["falls_per_minute"])
    assert "target_root" in result.motion.frames


def rising_store(humanoid, frames=30, speed=1.5) -> MotionSet:
    """A standing body rising into the air at ``speed`` m/s: nothing pushes it up but the
    residual root force, capped below one body weight, so no imitation can follow it (a
    backflip served until the controller learnt to turn the body with its angular momentum)."""
    joints = np.repeat(humanoid.forward_kinematics(humanoid.standing_qpos())[None], frames, 0)
    joints[..., 2] += speed / 30.0 * np.arange(frames)[:, None]
    return MotionSet.from_sequences(["rise"], [{"joints_3d": joints.astype(np.float32)}], fps=30.0)


def test_keep_clean_only(humanoid, tmp_path):
    # one clip a standing humanoid holds without help, one it cannot (rising into the air)
    rising = rising_store(humanoid)
    clips = MotionSet.concatenate([standing_store(humanoid), rising])
    from posetriplet.config import load_config as load
    config = load("smoke", {"ppo": {"budget": {"total_frames": 128}}})
    kept = imitate(clips, config, keep_clean_only=True, progress=False, policy_out=tmp_path / "p.pt")
    assert kept.motion.names == ["stand"]
    assert kept.metrics["rolled_out_sequences"] == 2 and kept.metrics["kept_sequences"] == 1
    assert (kept.motion.sequences["terminations"] == 0).all()
    # What re-imitation did to the kept motion: measured on the kept sequence only.
    plaus = kept.metrics["kept"]
    assert plaus["sequences"] == 1
    assert plaus["bone_drift_mm_after"] < 1.0  # the simulated body is rigid
    stand = kept.metrics["per_sequence"][[r["name"] for r in kept.metrics["per_sequence"]].index("stand")]
    assert plaus["foot_skating_after"] == pytest.approx(stand["foot_skating"])
    assert plaus["foot_skating_before"] == pytest.approx(stand["reference_foot_skating"])
    rollout_only = load("smoke", {"ppo": {"budget": {"total_frames": 0}}})
    # None clean: an empty result is an honest outcome, and the metrics say so.
    none = imitate(rising, rollout_only, init_policy=tmp_path / "p.pt", keep_clean_only=True, progress=False)
    assert len(none.motion) == 0
    assert none.metrics["rolled_out_sequences"] == 1 and none.metrics["kept_sequences"] == 0
    assert none.metrics["rollout"]["terminations"] > 0


def teleporting_reference(humanoid, frames=10, step=0.6) -> ReferenceMotion:
    """A standing body that jumps ``step`` metres forward every frame, at rest (qvel 0): no
    simulation can follow it, so every control step ends in a fail-safe reset."""
    qpos = np.repeat(humanoid.standing_qpos()[None], frames, 0)
    qpos[:, 0] = step * np.arange(frames)
    return ReferenceMotion("teleport", qpos, np.zeros((frames, humanoid.nv)),
                           humanoid.forward_kinematics(qpos), 30.0)


def test_a_clip_that_fails_every_step_reports_its_error_not_zero(humanoid):
    ref = teleporting_reference(humanoid)
    result = rollout_references(zero_policy(humanoid.num_hinges + 6), [ref], CONFIG.imitator, humanoid=humanoid,
                                num_envs=1, progress=False)
    record = result.per_sequence[0]
    assert record["terminations"] == len(ref) - 1
    assert record["fail_safe_share"] == 1.0 and result.summary["fail_safe_share"] == 1.0
    # Each step starts on the reference and ends about 0.6 m behind the next frame: that is
    # the error reported (the stored frames are reference copies, with an error of 0).
    assert 0.5 < record["tracking_mpjpe"] < 0.7
    assert result.summary["tracking_mpjpe"] == pytest.approx(record["tracking_mpjpe"])
    stored = result.motion.split("joints_3d")[0]
    np.testing.assert_allclose(stored, ref.joints, atol=1e-4)


def test_tracking_errors_use_the_state_before_each_reset():
    T = 5
    ref = np.zeros((T, 17, 3))
    sim = ref.copy()
    sim[1] += 0.1
    reached = np.full((T, 17, 3), np.nan)
    reached[2] = 0.4         # the state that failed at frame 2 (frame 2 stores the reference)
    fail = np.array([0, 0, 1, 1, 0], dtype=bool)   # frame 3 diverged: nothing finite reached
    state, counted = tracking_errors(sim, ref, fail, reached)
    assert counted.tolist() == [False, True, True, False, True]
    np.testing.assert_allclose(state[2], 0.4)
    # Without the reached states, fail-safe frames are left out; with nothing left, NaN.
    assert tracking_errors(sim, ref, fail)[1].tolist() == [False, True, False, False, True]
    # A clip with no simulated state at all is measured (its terminations count) but not stored.
    good = ref.copy()
    good[1:] += 0.05
    n = lambda k: [np.zeros((T, k))] * 2  # noqa: E731
    out = _finish(["lost", "good"], 30.0, [ref, good], n(36), n(35), [ref, ref], n(6),
                  [np.zeros(T)] * 2, np.array([4, 0]), np.zeros(2, int), 700.0,
                  fail_safe=[np.array([0, 1, 1, 1, 1], dtype=bool), np.zeros(T, dtype=bool)])
    assert out.motion.names == ["good"] and out.summary["untracked"] == ["lost"]
    assert out.summary["terminations"] == 4 and out.summary["zero_termination_share"] == 0.5
    assert out.summary["fail_safe_share"] == pytest.approx(0.5)
    assert out.summary["tracking_mpjpe"] == pytest.approx(0.05 * np.sqrt(3))


def test_count_falls_on_clean_motion(references, humanoid):
    from posetriplet.imitator.imitate import baseline_controller
    from posetriplet.imitator.rollout import count_falls

    walk = [r for r in references if r.name == "walk"]
    held = count_falls(None, walk, CONFIG.imitator, humanoid=humanoid, make_policy=baseline_controller)
    assert held["falls"] == 0 and held["zero_fall_share"] == 1.0 and held["per_clip"] == {"walk": 0}
    # Zero action is PD tracking alone: nothing holds the body up, it falls.
    limp = count_falls(zero_policy(humanoid.num_hinges + 6), walk, CONFIG.imitator, humanoid=humanoid)
    assert limp["falls"] >= 1 and limp["zero_fall_share"] == 0.0
    assert limp["frames"] == len(walk[0]) and limp["falls_per_minute"] > 0
    # The rule is the fall rule whatever the config says (it is trained with deviation).
    assert CONFIG.imitator.termination.rule == "deviation"
