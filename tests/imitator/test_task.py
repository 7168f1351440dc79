import dataclasses

import numpy as np
import pytest

from posetriplet import skeleton
from posetriplet.errors import InputError
from posetriplet.humanoid.retarget import ReferenceMotion
from posetriplet.imitator.task import (TERM_NAMES, ImitationTask, ReferenceBank,
                                       quat_to_mat, yaw_matrix)


@pytest.fixture(scope="module")
def task(humanoid, config, refs):
    return ImitationTask(humanoid, config, ReferenceBank(refs, humanoid, 30.0))


def perfect_state(task, seq, frame):
    qpos, qvel = task.reference_state(seq, frame)
    joints = task.bank.joints[task.bank.index(seq, frame)]
    return qpos, qvel, joints, task.previous_joints(seq, frame)


def test_perfect_tracking_scores_exactly_one(task):
    seq, frame = np.array([0, 1, 2, 0]), np.array([1, 5, 10, 20])
    qpos, qvel, joints, prev = perfect_state(task, seq, frame)
    action = np.zeros((4, task.action_size))
    action[:, :task.num_hinges] = 0.7  # joint residuals are not penalised
    terms = task.reward_terms(qpos, qvel, joints, prev, action, seq, frame)
    assert terms.shape == (4, len(TERM_NAMES))
    assert np.allclose(terms, 1.0, atol=1e-9)
    assert np.allclose(task.reward(terms), 1.0)
    assert not task.terminated(qpos, joints, seq, frame).any()


def term(task, state, name, action=None, seq=np.array([0]), frame=np.array([10])):
    qpos, qvel, joints, prev = state
    a = np.zeros((1, task.action_size)) if action is None else action
    return task.reward_terms(qpos, qvel, joints, prev, a, seq, frame)[0, TERM_NAMES.index(name)]


def test_each_term_is_exp_of_its_squared_distance(task, config):
    k = config.reward.scales
    seq, frame = np.array([0]), np.array([10])
    qpos, qvel, joints, prev = perfect_state(task, seq, frame)
    up = qpos.copy()
    up[:, 2] += 0.1
    assert term(task, (up, qvel, joints + [0, 0, 0.1], prev), "root_height") == pytest.approx(np.exp(-k.root_height * 0.01))
    bent = qpos.copy()
    bent[:, 7 + 3] += 0.3  # r_shin_y
    assert term(task, (bent, qvel, joints, prev), "pose") == pytest.approx(np.exp(-k.pose * 0.09))
    fast = qvel.copy()
    fast[:, 0] += 0.5
    assert term(task, (qpos, fast, joints, prev), "linear_velocity") == pytest.approx(np.exp(-k.linear_velocity * 0.25))
    side = qpos.copy()
    side[:, 1] += 0.2
    assert term(task, (side, qvel, joints, prev), "root_position") == pytest.approx(np.exp(-k.root_position * 0.04))
    action = np.zeros((1, task.action_size))
    action[0, task.num_hinges + 1] = 0.5
    assert term(task, (qpos, qvel, joints, prev), "residual_force", action) == pytest.approx(np.exp(-k.residual_force * 0.25))
    skate = prev.copy()
    skate[:, skeleton.FEET[0], 0] -= 0.01  # right foot moved 1 cm more than the reference
    assert term(task, (qpos, qvel, joints, skate), "foot_velocity") == pytest.approx(np.exp(-k.foot_velocity * 0.09))
    # Moving a hand changes the end-effector term and nothing that does not depend on it.
    hand = joints.copy()
    hand[:, skeleton.HANDS[0]] += [0.0, 0.0, 0.1]
    assert term(task, (qpos, qvel, hand, prev), "end_effector") == pytest.approx(np.exp(-k.end_effector * 0.01))
    assert term(task, (qpos, qvel, hand, prev), "pose") == pytest.approx(1.0)


def test_reward_is_a_normalised_weighted_sum(task):
    assert task.weights.sum() == pytest.approx(1.0)
    terms = np.random.default_rng(0).random((5, len(TERM_NAMES)))
    r = task.reward(terms)
    assert np.all((r >= terms.min(1) - 1e-12) & (r <= terms.max(1) + 1e-12))


def test_round0_weights_ignore_the_pose(humanoid, config, refs):
    t = ImitationTask(humanoid, config, ReferenceBank(refs, humanoid, 30.0), round0=True)
    for name in ("pose", "velocity", "end_effector", "foot_relative", "foot_velocity"):
        assert t.weights[TERM_NAMES.index(name)] == 0.0
    assert t.weights[TERM_NAMES.index("root_position")] > 0


def test_termination_on_head_drop_and_deviation(task):
    seq, frame = np.array([0, 0, 0]), np.array([10, 10, 10])
    qpos, qvel, joints, _ = perfect_state(task, seq, frame)
    joints = joints.copy()
    joints[1, skeleton.HEAD, 2] -= 0.5
    joints[2] += [0.6, 0.0, 0.0]
    assert task.terminated(qpos, joints, seq, frame).tolist() == [False, True, True]


def test_observation_is_invariant_to_heading(task):
    seq, frame = np.array([0, 2]), np.array([3, 12])
    qpos, qvel, joints, _ = perfect_state(task, seq, frame)
    qpos = qpos.copy()
    qpos[:, 0] += 0.05  # some tracking error, so relative terms are not zero
    obs = task.observe(qpos, qvel, joints, seq, frame)
    assert obs.shape == (2, task.observation_size) and np.isfinite(obs).all()
    # Turn the whole world (state and references) about the vertical through the origin.
    rot = yaw_matrix(np.array(1.1))
    b = task.bank
    saved = b.qpos.copy(), b.joints.copy(), b.rot.copy()
    try:
        b.joints[:] = b.joints @ rot.T
        b.qpos[:, 0:3] = b.qpos[:, 0:3] @ rot.T
        b.rot[:] = rot @ b.rot
        turned_q = qpos.copy()
        turned_q[:, 0:3] = qpos[:, 0:3] @ rot.T
        from scipy.spatial.transform import Rotation
        turned_rot = rot @ quat_to_mat(qpos[:, 3:7])
        turned_q[:, 3:7] = Rotation.from_matrix(turned_rot).as_quat()[:, [3, 0, 1, 2]]
        turned_v = qvel.copy()
        turned_v[:, 0:3] = qvel[:, 0:3] @ rot.T  # angular velocity is local: unchanged
        turned = task.observe(turned_q, turned_v, joints @ rot.T, seq, frame)
    finally:
        b.qpos[:], b.joints[:], b.rot[:] = saved
    assert np.allclose(obs, turned, atol=1e-9)


def test_control_targets_and_heading_frame_wrench(task, humanoid):
    seq, frame = np.array([0]), np.array([4])
    qpos, _, _, _ = perfect_state(task, seq, frame)
    action = np.zeros((1, task.action_size))
    action[0, task.num_hinges] = 0.5  # forward force in the heading frame
    target, wrench = task.control(action, qpos, seq, frame)
    i = task.bank.index(seq, frame + 1)
    expected = np.clip(task.bank.qpos[i, 7:] + humanoid.kv / humanoid.kp * task.bank.qvel[i, 6:],
                       humanoid.hinge_range[:, 0], humanoid.hinge_range[:, 1])
    assert np.allclose(target, expected)
    heading = quat_to_mat(qpos[:, 3:7])[0, :, 0]
    heading[2] = 0.0
    heading /= np.linalg.norm(heading)
    assert np.allclose(wrench[0, :3], 0.5 * task.wrench_scale[0] * heading)
    assert np.allclose(wrench[0, 3:], 0.0)


def test_config_and_reference_validation(humanoid, config, refs):
    bad = dataclasses.replace(config, env=dataclasses.replace(config.env, substeps=7))
    with pytest.raises(InputError, match="substeps"):
        bad.validate()
    r = refs[0]
    nan = ReferenceMotion("nan", r.qpos.copy(), r.qvel, r.joints, 30.0)
    nan.qpos[3, 9] = np.nan
    with pytest.raises(InputError, match="non-finite qpos"):
        ReferenceBank([nan], humanoid, 30.0)
    with pytest.raises(InputError, match="fps"):
        ReferenceBank([ReferenceMotion("x", r.qpos, r.qvel, r.joints, 60.0)], humanoid, 30.0)
    with pytest.raises(InputError, match="another humanoid"):
        ReferenceBank([ReferenceMotion("x", r.qpos[:, :30], r.qvel, r.joints, 30.0)], humanoid, 30.0)
    with pytest.raises(InputError, match="weights"):
        zero = dataclasses.replace(config.reward, weights=type(config.reward.weights)(**{n: 0.0 for n in TERM_NAMES}))
        ImitationTask(humanoid, dataclasses.replace(config, reward=zero), ReferenceBank(refs, humanoid, 30.0))


# --- every reward term pinned on hand-made states ------------------------------------------
#
# Each case perturbs the perfect state in one way and lists the squared distance it gives each
# term (computed by hand, not by the task); every other term must stay exactly 1. A term made
# constant, or computed in the wrong frame, or on the wrong joints, fails its case.

L_FOOT, R_FOOT = skeleton.JOINT_INDEX["l_ankle"], skeleton.JOINT_INDEX["r_ankle"]


def _axis_rotation(axis, angle):
    from scipy.spatial.transform import Rotation
    return Rotation.from_rotvec(np.asarray(axis, dtype=np.float64) * angle).as_matrix()


def _quat(rot):
    from scipy.spatial.transform import Rotation
    return Rotation.from_matrix(rot).as_quat()[..., [3, 0, 1, 2]]


def _perturb_pose(qpos, qvel, joints, prev, action):
    qpos[:, 7 + 3] += 0.3                       # one hinge (r_shin_y) 0.3 rad off
    return {"pose": 0.09}


def _perturb_velocity(qpos, qvel, joints, prev, action):
    qvel[:, 6:] += 3.0                          # every hinge 3 rad/s off
    return {"velocity": 29 * 9.0}


def _perturb_end_effector(qpos, qvel, joints, prev, action):
    joints[:, skeleton.HANDS[0]] += [0.0, 0.0, 0.1]   # a hand 10 cm up
    return {"end_effector": 0.01}


def _perturb_foot_relative(qpos, qvel, joints, prev, action):
    # The left foot 10 cm forward and 5 cm up, at the same speed as the reference (prev
    # moves too), so the foot-velocity term stays 1: the left-right offset is off by
    # (0.1, 0, 0.05) and the left foot's height by 0.05.
    joints[:, L_FOOT] += [0.1, 0.0, 0.05]
    prev[:, L_FOOT] += [0.1, 0.0, 0.05]
    return {"foot_relative": 0.0125 + 0.0025, "end_effector": 0.0125}


def _perturb_foot_velocity(qpos, qvel, joints, prev, action):
    prev[:, R_FOOT, 0] -= 0.01                 # right foot moved 1 cm more in one 1/30 s step
    return {"foot_velocity": (0.01 * 30) ** 2}


def _perturb_root_height(qpos, qvel, joints, prev, action):
    # The whole body 10 cm higher: the root height is off, and so are both foot heights.
    qpos[:, 2] += 0.1
    joints += [0.0, 0.0, 0.1]
    prev += [0.0, 0.0, 0.1]
    return {"root_height": 0.01, "foot_relative": 2 * 0.01}


def _perturb_orientation(qpos, qvel, joints, prev, action):
    # Tilt the root 0.3 rad about the horizontal axis across its heading (the heading itself
    # is kept, so nothing measured in the heading frame moves), keeping the world angular
    # velocity unchanged.
    rot = quat_to_mat(qpos[:, 3:7])[0]
    h = np.arctan2(rot[1, 0], rot[0, 0])
    tilt = _axis_rotation([-np.sin(h), np.cos(h), 0.0], 0.3)
    new = tilt @ rot
    qpos[:, 3:7] = _quat(new)
    qvel[:, 3:6] = (new.T @ rot @ qvel[0, 3:6])[None]
    return {"orientation": 0.09}


def _perturb_linear_velocity(qpos, qvel, joints, prev, action):
    qvel[:, 0:3] += [0.5, 0.0, -0.3]
    return {"linear_velocity": 0.25 + 0.09}


def _perturb_angular_velocity(qpos, qvel, joints, prev, action):
    # qvel[3:6] is the angular velocity in the root frame: 2 rad/s about the world vertical
    # expressed there.
    rot = quat_to_mat(qpos[:, 3:7])[0]
    qvel[:, 3:6] += rot.T @ np.array([0.0, 0.0, 2.0])
    return {"angular_velocity": 4.0}


def _perturb_residual_force(qpos, qvel, joints, prev, action):
    action[:, -6:] = [0.5, 0.0, 2.0, 0.0, -0.2, 0.0]   # 2.0 is clipped to 1
    return {"residual_force": 0.25 + 1.0 + 0.04}


def _perturb_root_position(qpos, qvel, joints, prev, action):
    # The whole body 20 cm to the side: only the global root position is off.
    qpos[:, 0:2] += [0.0, 0.2]
    joints += [0.0, 0.2, 0.0]
    prev += [0.0, 0.2, 0.0]
    return {"root_position": 0.04}


PERTURBATIONS = {
    "pose": _perturb_pose, "velocity": _perturb_velocity, "end_effector": _perturb_end_effector,
    "foot_relative": _perturb_foot_relative, "foot_velocity": _perturb_foot_velocity,
    "root_height": _perturb_root_height, "orientation": _perturb_orientation,
    "linear_velocity": _perturb_linear_velocity, "angular_velocity": _perturb_angular_velocity,
    "residual_force": _perturb_residual_force, "root_position": _perturb_root_position,
}


def test_every_term_has_a_hand_made_case():
    assert sorted(PERTURBATIONS) == sorted(TERM_NAMES)


@pytest.mark.parametrize("name", list(PERTURBATIONS))
@pytest.mark.parametrize("seq, frame", [(0, 10), (2, 7)])
def test_reward_term_value_on_a_hand_made_state(task, config, name, seq, frame):
    seq, frame = np.array([seq]), np.array([frame])
    qpos, qvel, joints, prev = (x.copy() for x in perfect_state(task, seq, frame))
    action = np.zeros((1, task.action_size))
    action[:, :task.num_hinges] = 0.4  # joint residuals are never penalised
    d2 = PERTURBATIONS[name](qpos, qvel, joints, prev, action)
    assert name in d2
    terms = task.reward_terms(qpos, qvel, joints, prev, action, seq, frame)[0]
    k = config.reward.scales
    expected = np.array([np.exp(-getattr(k, n) * d2.get(n, 0.0)) for n in TERM_NAMES])
    np.testing.assert_allclose(terms, expected, rtol=1e-7, atol=1e-9,
                               err_msg=str(dict(zip(TERM_NAMES, terms.round(6)))))
    assert terms[TERM_NAMES.index(name)] < 0.99  # the case really moves its term
    # and the reward is the normalised weighted sum of exactly these values
    w = np.array([getattr(config.reward.weights, n) for n in TERM_NAMES])
    assert task.reward(terms[None])[0] == pytest.approx(float(expected @ w / w.sum()), rel=1e-9)


def test_end_effectors_are_compared_in_each_bodys_heading_frame(task):
    # The simulated body turned about the vertical through its root, pose unchanged: the end
    # effectors, measured in each body's own heading frame, do not see it; the root rotation
    # and the world-frame left-right foot offset do.
    seq, frame = np.array([1]), np.array([12])
    qpos, qvel, joints, prev = (x.copy() for x in perfect_state(task, seq, frame))
    turn = yaw_matrix(np.array(0.8))
    root = qpos[0, 0:3].copy()
    rot = quat_to_mat(qpos[:, 3:7])[0]
    qpos[:, 3:7] = _quat(turn @ rot)
    joints[:] = (joints - root) @ turn.T + root
    terms = dict(zip(TERM_NAMES, task.reward_terms(qpos, qvel, joints, prev, np.zeros((1, task.action_size)),
                                                   seq, frame)[0]))
    assert terms["end_effector"] == pytest.approx(1.0, abs=1e-9)
    assert terms["pose"] == pytest.approx(1.0, abs=1e-12)
    assert terms["orientation"] == pytest.approx(np.exp(-task.scales[TERM_NAMES.index("orientation")] * 0.8 ** 2))
    assert terms["foot_relative"] < 0.999


# --- terminations: deviation and the paper's fall --------------------------------------------

def task_with(humanoid, config, refs, **termination):
    cfg = dataclasses.replace(config, termination=dataclasses.replace(config.termination, **termination))
    return ImitationTask(humanoid, cfg, ReferenceBank(refs, humanoid, 30.0))


@pytest.fixture(scope="module")
def fall_task(humanoid, config, refs, demo):
    from posetriplet.humanoid.retarget import reference_from_joints

    crawl = reference_from_joints(*demo["crawl"], humanoid, 30.0, "crawl")
    return task_with(humanoid, config, [*refs, crawl], rule="fall")


def test_reference_states_never_fall(fall_task):
    b = fall_task.bank
    seq = np.repeat(np.arange(len(b)), b.seq_length)
    frame = np.concatenate([np.arange(n) for n in b.seq_length])
    assert not fall_task.fell(b.joints, seq, frame).any()
    assert not fall_task.terminated(b.qpos, b.joints, seq, frame).any()


def test_fall_parts_on_hand_made_states(fall_task, config):
    t = config.termination
    seq, frame = np.zeros(6, dtype=np.int64), np.full(6, 20)          # walk: upright throughout
    i = fall_task.bank.index(seq[:1], frame[:1])[0]
    joints = np.repeat(fall_task.bank.joints[i][None], 6, 0).copy()
    head_floor = fall_task.head_floor[i]
    assert head_floor <= joints[0, skeleton.HEAD, 2]
    joints[1, skeleton.HEAD, 2] = head_floor - t.fall_head_margin + 0.02   # sinks, within the margin
    joints[2, skeleton.HEAD, 2] = head_floor - t.fall_head_margin - 0.02   # head too low
    joints[3, skeleton.ROOT, 2] = fall_task.root_floor[i] - t.fall_root_margin - 0.02  # torso too low
    joints[4, skeleton.JOINT_INDEX["l_knee"], 2] = 0.05                     # on one knee
    joints[5, skeleton.FEET[0], 2] = 0.0                                    # an ankle down: still on its feet
    parts = fall_task.fall_parts(joints, seq, frame)
    assert parts["head_low"].tolist() == [False, False, True, False, False, False]
    assert parts["root_low"].tolist() == [False, False, False, True, False, False]
    assert parts["off_feet"].tolist() == [False, False, False, False, True, False]
    assert fall_task.fell(joints, seq, frame).tolist() == [False, False, True, True, True, False]


def test_a_knee_down_is_no_fall_when_the_reference_crawls(fall_task):
    s = fall_task.bank.names.index("crawl")
    frame = np.array([fall_task.bank.seq_length[s] // 2])
    i = fall_task.bank.index(np.array([s]), frame)
    joints = fall_task.bank.joints[i].copy()
    joints[0, skeleton.JOINT_INDEX["r_knee"], 2] = 0.02
    assert fall_task.support_floor[i][0] < 2 * fall_task.config.termination.support_height
    assert not fall_task.fell(joints, np.array([s]), frame).any()


def test_termination_rules_choose_what_ends_an_episode(humanoid, config, refs):
    seq, frame = np.array([0, 0, 0]), np.array([20, 20, 20])
    rules = {r: task_with(humanoid, config, refs, rule=r) for r in ("deviation", "fall", "either")}
    qpos, _, joints, _ = perfect_state(rules["fall"], seq, frame)
    joints = joints.copy()
    joints[1] += [0.6, 0.0, 0.0]                          # 0.6 m off, upright: a deviation only
    joints[2, skeleton.JOINT_INDEX["r_wrist"], 2] = 0.05  # a hand on the floor: a fall only
    assert rules["deviation"].terminated(qpos, joints, seq, frame).tolist() == [False, True, False]
    assert rules["fall"].terminated(qpos, joints, seq, frame).tolist() == [False, False, True]
    assert rules["either"].terminated(qpos, joints, seq, frame).tolist() == [False, True, True]
    with pytest.raises(InputError, match="termination.rule"):
        task_with(humanoid, config, refs, rule="stumble")


def _standing_clip(humanoid, qvel_row, frames=3, name="stand"):
    q = np.repeat(humanoid.standing_qpos()[None], frames, axis=0)
    v = np.repeat(np.asarray(qvel_row, dtype=np.float64)[None], frames, axis=0)
    joints = np.repeat(humanoid.forward_kinematics(q[0])[None], frames, axis=0)
    return ReferenceMotion(name, q, v, joints, 30.0)


def test_reference_angular_momentum_on_hand_made_states(humanoid):
    import mujoco

    nv = humanoid.nv
    still = np.zeros(nv)
    sliding = np.zeros(nv)
    sliding[0:3] = [1.0, -0.5, 0.2]           # the whole body translating: no angular momentum
    spinning = np.zeros(nv)
    spinning[5] = 2.0                          # rigid spin about the vertical, 2 rad/s
    bank = ReferenceBank([_standing_clip(humanoid, v, name=n) for n, v in
                          (("still", still), ("sliding", sliding), ("spinning", spinning))], humanoid, 30.0)
    momentum = bank.angular_momentum()
    assert momentum.shape == (9, 3)
    np.testing.assert_allclose(momentum[:6], 0.0, atol=1e-9)
    # A rigid spin: L = I w, I the composite inertia about the centre of mass (the rest pose
    # is not symmetric front to back, so it has a small L_x too), summed here from each body's
    # own inertia and mass.
    m = humanoid.model
    d = mujoco.MjData(m)
    d.qpos[:] = humanoid.standing_qpos()
    mujoco.mj_forward(m, d)
    com = (m.body_mass[:, None] * d.xipos).sum(0) / m.body_mass.sum()
    inertia = np.zeros((3, 3))
    for b in range(1, m.nbody):
        rot, r = d.ximat[b].reshape(3, 3), d.xipos[b] - com
        inertia += rot @ np.diag(m.body_inertia[b]) @ rot.T + m.body_mass[b] * (r @ r * np.eye(3) - np.outer(r, r))
    np.testing.assert_allclose(momentum[6:], np.tile(inertia @ [0.0, 0.0, 2.0], (3, 1)), rtol=1e-6, atol=1e-9)
    assert momentum[6, 2] > 0.5                 # (kg m^2/s: a body's yaw inertia is about 1)
    spin = momentum[6:].copy()
    # Recomputed for the clip that is replaced, and only for it.
    bank.replace(2, _standing_clip(humanoid, still))
    np.testing.assert_allclose(bank.angular_momentum(), 0.0, atol=1e-9)
    bank.replace(0, _standing_clip(humanoid, spinning))
    np.testing.assert_allclose(bank.angular_momentum()[:3], spin, rtol=1e-12)
    np.testing.assert_allclose(bank.angular_momentum()[3:], 0.0, atol=1e-9)


def test_reference_foot_spin_on_hand_made_states(humanoid):
    nv = humanoid.nv
    still, sliding, spinning, tilting = (np.zeros(nv) for _ in range(4))
    sliding[0:3] = [1.0, -0.5, 0.2]
    spinning[5] = 2.0                          # rigid spin about the vertical, 2 rad/s
    tilting[3] = 1.5                           # rolling about the horizontal: no turn about the vertical
    bank = ReferenceBank([_standing_clip(humanoid, v, name=n) for n, v in
                          (("still", still), ("sliding", sliding), ("spinning", spinning), ("tilting", tilting))],
                         humanoid, 30.0)
    spin = bank.foot_spin()
    assert spin.shape == (12, 2)
    np.testing.assert_allclose(spin[:6], 0.0, atol=1e-12)
    np.testing.assert_allclose(spin[6:9], 2.0, rtol=1e-9)        # both feet turn with the body
    np.testing.assert_allclose(spin[9:], 0.0, atol=1e-9)
    # Recomputed for the clip that is replaced, and only for it.
    bank.replace(2, _standing_clip(humanoid, still))
    np.testing.assert_allclose(bank.foot_spin(), 0.0, atol=1e-9)
    bank.replace(0, _standing_clip(humanoid, spinning))
    np.testing.assert_allclose(bank.foot_spin()[:3], 2.0, rtol=1e-9)
    np.testing.assert_allclose(bank.foot_spin()[3:], 0.0, atol=1e-9)


def test_with_root_damping_damps_the_roots_rotation_only(humanoid):
    import mujoco

    from posetriplet.imitator.physics import with_root_damping

    model = humanoid.model
    assert with_root_damping(model, 0.0) is model
    damped = with_root_damping(model, 7.0)
    np.testing.assert_allclose(damped.dof_damping[3:6] - model.dof_damping[3:6], 7.0)
    np.testing.assert_array_equal(np.delete(damped.dof_damping, [3, 4, 5]), np.delete(model.dof_damping, [3, 4, 5]))
    assert not model.dof_damping[:6].any()  # the humanoid's own model is left as it was
    hinge_only = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><body><joint type='hinge'/><geom size='.1'/></body></worldbody></mujoco>")
    with pytest.raises(InputError, match="not a free root joint"):
        with_root_damping(hinge_only, 1.0)


def test_start_state_puts_the_body_on_the_floor(humanoid, config, refs, monkeypatch):
    # A reference floating a little above the floor starts on it, one in the floor starts out of
    # it, one higher up (a flight) starts where it is; the previous joints move with the body.
    bank = ReferenceBank(refs, humanoid, 30.0)
    on = dataclasses.replace(config, env=dataclasses.replace(config.env, start_on_floor=0.03))
    plain, grounded = ImitationTask(humanoid, config, bank), ImitationTask(humanoid, on, bank)
    seq, frame = np.zeros(3, dtype=int), np.full(3, 4)
    qpos, qvel = plain.reference_state(seq, frame)
    lift = np.array([0.02, -0.05, 0.08]) - humanoid.floor_clearance(qpos[0])  # 2 cm up, 5 cm in, 8 cm up
    raised = qpos.copy()
    raised[:, 2] += lift
    monkeypatch.setattr(grounded, "reference_state", lambda s, f, rng=None: (raised.copy(), qvel.copy()))
    start, start_vel, previous = grounded.start_state(seq, frame)
    assert humanoid.floor_clearance(start) == pytest.approx([0.0, 0.0, 0.08], abs=1e-9)
    np.testing.assert_array_equal(start_vel, qvel)
    moved = start[:, 2] - raised[:, 2]
    assert moved == pytest.approx([-0.02, 0.05, 0.0], abs=1e-9)
    np.testing.assert_allclose(previous - plain.previous_joints(seq, frame),
                               np.broadcast_to(np.stack([0 * moved, 0 * moved, moved], -1)[:, None], previous.shape),
                               atol=1e-12)
    # Off (the default): the reference state and previous joints as they are.
    q0, v0, p0 = plain.start_state(seq, frame)
    np.testing.assert_array_equal(q0, qpos)
    np.testing.assert_array_equal(p0, plain.previous_joints(seq, frame))
    with pytest.raises(InputError, match="start_on_floor"):
        ImitationTask(humanoid, dataclasses.replace(config, env=dataclasses.replace(config.env, start_on_floor=-0.1)),
                      bank)
