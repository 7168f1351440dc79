import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from posetriplet.imitator.baseline import BaselinePolicy
from posetriplet.imitator.batched_env import BatchedImitationEnv

#: Mean residual root force of the baseline on the walk clip, in body weights.
BASELINE_FORCE_BOUND = 1.0


def track(env, policy, steps):
    """Mean tracking error (m), terminations, and mean residual root force (body weights)."""
    with torch.no_grad():
        roll = env.rollout(steps, policy, break_when_any_done=False)
    nxt = roll["next"]
    seq, frame = nxt["info", "sequence"].numpy(), nxt["info", "frame"].numpy()
    # Measured on the state each step reached (before any fail-safe reset to the reference).
    err = np.linalg.norm(nxt["info", "pre_reset_joints"].numpy() - env.bank.joints[env.bank.index(seq, frame)],
                         axis=-1)
    task = env.task
    force = np.linalg.norm(roll["action"][..., task.num_hinges:task.num_hinges + 3].numpy()
                           * task.wrench_scale[:3], axis=-1)
    body_weight = env.humanoid.total_mass * env.humanoid.gravity
    return float(err.mean()), int(env.terminations.sum()), float(force.mean() / body_weight)


def test_baseline_tracks_walk_and_beats_pd_alone(refs, config, humanoid):
    walk = [refs[0]]
    steps = len(walk[0]) - 1
    env = BatchedImitationEnv(walk, config, 1, seed=0, mode="rollout", humanoid=humanoid)
    baseline = BaselinePolicy(env.task)
    err, terminations, force = track(env, baseline, steps)
    assert err < 0.04 and terminations == 0
    # The force bound: the controller may not carry more than this share of the body's weight
    # through the root (measured 0.95 with the 0.9 body-weight gravity feed-forward).
    assert force < BASELINE_FORCE_BOUND

    def pd_only(td):
        baseline(td)["action"].zero_()
        return td
    env = BatchedImitationEnv(walk, config, 1, seed=0, mode="rollout", humanoid=humanoid)
    err_pd, terminations_pd, force_pd = track(env, pd_only, steps)
    assert err_pd > 3 * err or terminations_pd > 0
    assert force_pd == 0.0


def test_base_controller_env_makes_a_zero_action_the_controller(refs, config, humanoid):
    import dataclasses

    from posetriplet.imitator.rollout import rollout_references

    clips = refs[:2]
    residual = dataclasses.replace(config, env=dataclasses.replace(config.env, base_controller=True))
    zero = lambda td: torch.zeros(td.shape[0], humanoid.num_hinges + 6)  # noqa: E731
    on = rollout_references(zero, clips, residual, humanoid=humanoid, num_envs=2, progress=False)
    off = rollout_references(None, clips, config, humanoid=humanoid, num_envs=2, progress=False,
                             make_policy=lambda env: BaselinePolicy(env.task))
    # (to float32 rounding: as a policy, the controller's action passes through a float32 tensor)
    np.testing.assert_allclose(on.motion.frames["qpos"], off.motion.frames["qpos"], atol=1e-6)
    # the force reported (and penalised) is the applied one, the controller's included
    assert on.summary["residual_force_body_weights"] == pytest.approx(off.summary["residual_force_body_weights"])
    assert on.summary["residual_force_body_weights"] > 0.5
    assert on.summary["reward"] == pytest.approx(off.summary["reward"])


def _with_controller(config, **fields):
    import dataclasses

    return dataclasses.replace(config, controller=dataclasses.replace(config.controller, **fields))


def test_legs_carry_the_body_instead_of_the_root_on_walk(refs, config, humanoid):
    walk = [refs[0]]
    steps = len(walk[0]) - 1
    legs = _with_controller(config, leg_support=1.0)
    env = BatchedImitationEnv(walk, legs, 1, seed=0, mode="rollout", humanoid=humanoid)
    err, terminations, force = track(env, BaselinePolicy(env.task), steps)
    # Measured: 0.16 body weights through the root (0.94 when the root carries the body),
    # world error 34 mm (17 mm), no termination (armature 0.1; at 0.02: 0.13 bw, 35 mm).
    assert force < 0.25 and terminations == 0 and err < 0.06
    env = BatchedImitationEnv(walk, config, 1, seed=0, mode="rollout", humanoid=humanoid)
    _, _, carried = track(env, BaselinePolicy(env.task), steps)
    assert carried > 0.8


def test_a_standing_body_is_held_up_by_its_feet(config, humanoid):
    from posetriplet.humanoid.retarget import reference_from_joints

    standing = humanoid.forward_kinematics(humanoid.standing_qpos())
    ref = reference_from_joints(np.repeat(standing[None], 60, axis=0), 30.0, humanoid, 30.0, "stand")
    legs = _with_controller(config, leg_support=1.0)
    env = BatchedImitationEnv([ref], legs, 1, seed=0, mode="rollout", humanoid=humanoid)
    with torch.no_grad():
        roll = env.rollout(59, BaselinePolicy(env.task), break_when_any_done=False)
    task, weight = env.task, humanoid.total_mass * humanoid.gravity
    wrench = roll["action"][..., task.num_hinges:].numpy() * task.wrench_scale
    # The floor carries the weight (a wrong sign in the leg torques would fold the knees or
    # push the body off the floor, and the root's PD would have to catch it).
    assert np.linalg.norm(wrench[..., :3], axis=-1).mean() < 0.05 * weight
    # Measured: the root within 1 mm of its height, joints 2 mm off (with the leg torques'
    # sign flipped: 15 mm and 48 mm).
    root = roll["next", "info", "qpos"][..., 2].numpy()
    assert np.abs(root - ref.qpos[0, 2]).max() < 0.005
    joints = roll["next", "info", "joints"].numpy()
    assert np.linalg.norm(joints - ref.joints[1:60], axis=-1).mean() < 0.01
    # ... through the knees and hips: their PD targets are offset to push.
    assert np.abs(roll["action"][..., :task.num_hinges].numpy()).max() > 0.05


@pytest.mark.parametrize("fields, message", [({"leg_support": 1.5}, r"leg_support must be in \[0, 1\]"),
                                             ({"support_point": "toe"}, "support_point 'toe'"),
                                             ({"orientation_feedforward": "hips"}, "orientation_feedforward 'hips'"),
                                             ({"pivot_friction": -0.5}, "pivot_friction must be >= 0"),
                                             ({"pivot_rate": 0.0}, r"pivot_rate must be > 0")])
def test_controller_config_errors(fields, message):
    from posetriplet.errors import InputError
    from posetriplet.imitator.task_config import ControllerConfig

    with pytest.raises(InputError, match=message):
        ControllerConfig(**fields)


def test_feeding_the_bodys_angular_momentum_forward_keeps_a_spin_on_track(demo, config, humanoid):
    pelvis, pelvis_terms, _ = _controller_on("spin", demo, config, humanoid, orientation_feedforward="pelvis")
    momentum, momentum_terms, _ = _controller_on("spin", demo, config, humanoid)
    # Measured: 130.9 -> 106.0 mm P1, 2 -> 1 terminations: the pelvis's acceleration times a
    # fixed inertia lags the turn by up to 69 degrees where the arms swing out.
    assert momentum < pelvis - 0.015 and momentum_terms <= pelvis_terms


def test_pivot_torque_on_hand_made_soles(refs, config, humanoid):
    env = BatchedImitationEnv(refs[:1], _with_controller(config, leg_support=1.0, pivot_friction=1.0, pivot_rate=6.0),
                              1, seed=0, mode="rollout", humanoid=humanoid)
    policy = BaselinePolicy(env.task)
    m = humanoid.model
    sole = m.geom("l_foot_geom").id
    mu, (a, b) = m.geom_friction[sole, 0], m.geom_size[sole, :2]
    flat = np.ones((1, 2, 4), bool)
    heel = np.zeros((1, 2, 4), bool)
    heel[0, :, :2] = True                      # the two corners at -x: the heel's edge, 2b long
    one = np.zeros((1, 2, 4), bool)
    one[0, :, 0] = True
    normal = np.array([[500.0, 0.0]])          # the left foot carries 500 N, the right nothing

    def torque(touching, spin):
        return float(policy._pivot_torque(normal, touching, np.array([spin]))[0])

    # Sliding friction at four corners, each a corner radius from the sole's centre.
    assert torque(flat, [10.0, 0.0]) == pytest.approx(mu * 500.0 * np.hypot(a, b))
    assert torque(flat, [-10.0, 0.0]) == pytest.approx(-mu * 500.0 * np.hypot(a, b))
    assert torque(flat, [3.0, 0.0]) == pytest.approx(0.5 * mu * 500.0 * np.hypot(a, b))   # half the rate
    assert torque(heel, [10.0, 0.0]) == pytest.approx(mu * 500.0 * b)
    assert torque(one, [10.0, 0.0]) == 0.0     # a point contact resists no turn
    assert torque(flat, [0.0, 10.0]) == 0.0    # the turning foot carries nothing
    assert mu * 500.0 * np.hypot(a, b) > 20.0  # (N m: as much as the yaw PD gives some 15 degrees off)


def test_feeding_the_pivots_friction_forward_keeps_a_pirouette_on_track(demo, config, humanoid):
    without, without_terms, _ = _controller_on("dance_a", demo, config, humanoid, pivot_friction=0.0, pivot_rate=6.0)
    with_pivot, with_terms, _ = _controller_on("dance_a", demo, config, humanoid, pivot_friction=1.0, pivot_rate=6.0)
    print(f"dance_a P1 {1000 * without:.1f} -> {1000 * with_pivot:.1f} mm, terminations {without_terms} -> {with_terms}")
    # dance_a turns on its left foot at up to 850 degrees/s; the box sole held the turn back.
    assert with_pivot < without - 0.008 and with_terms <= without_terms


def _per_simulation_leg_support(policy, qpos, force):
    """The leg support's definition, one simulation at a time with ``mujoco.mj_jac``: the
    reference the batched implementation must match."""
    import mujoco

    c, m = policy.config, policy.task.humanoid.model
    d, jac = mujoco.MjData(m), np.zeros((3, m.nv))
    soles = [m.geom(f"{side}_foot_geom").id for side in ("l", "r")]
    feet = [m.body(f"{side}_foot").id for side in ("l", "r")]
    corners = np.array([[x, y, -1] for x in (-1, 1) for y in (-1, 1)], float)
    hinges, forces = np.zeros((len(qpos), m.nv - 6)), np.zeros((len(qpos), 3))
    for n, q in enumerate(qpos):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        com = d.subtree_com[policy.task.humanoid.pelvis_id]
        up = c.leg_support * max(force[n, 2], 0.0)
        flat = force[n, :2] / max(force[n, 2], 1e-9)
        flat = flat * min(1.0, c.friction_share / max(np.linalg.norm(flat), 1e-9))
        pressure = com[:2] - flat * com[2]
        points, capacity = np.zeros((2, 3)), np.zeros(2)
        for f, geom in enumerate(soles):
            rot, centre = d.geom_xmat[geom].reshape(3, 3), d.geom_xpos[geom]
            local = corners * m.geom_size[geom]
            touching = (centre + local @ rot.T)[:, 2] < c.contact_height
            if up > 0 and touching.any():
                capacity[f] = touching.mean()
                aim = rot.T @ (np.array([*pressure, 0.0]) - centre)
                points[f] = centre + rot @ np.clip(aim, local[touching].min(0), local[touching].max(0))
        if capacity.all():
            span = points[1, :2] - points[0, :2]
            t = np.clip(np.dot(pressure - points[0, :2], span) / max(span @ span, 1e-9), 0, 1)
            capacity = capacity * [1 - t, t]
        for f in np.flatnonzero(capacity > 0):
            foot_force = capacity[f] * np.array([flat[0] * up, flat[1] * up, up])
            mujoco.mj_jac(m, d, jac, None, points[f], feet[f])
            hinges[n] -= jac[:, 6:].T @ foot_force
            forces[n] += foot_force
    return hinges, forces


def test_batched_leg_support_matches_the_per_simulation_definition(refs, config, humanoid):
    """The batched leg support (no loop over simulations) gives each simulation the torques
    ``-J^T F`` of ``mujoco.mj_jac`` at its feet, on walk, kick and run states in and off contact."""
    clips = refs
    env = BatchedImitationEnv(clips, _with_controller(config, leg_support=1.0), 3, seed=3, mode="rollout",
                              humanoid=humanoid)
    policy = BaselinePolicy(env.task)
    rng = np.random.default_rng(0)
    qpos = np.concatenate([r.qpos[rng.integers(0, len(r), 16)] for r in clips])
    qpos[:, 2] += rng.uniform(-0.05, 0.01, len(qpos))      # some feet off the floor, some in it
    force = rng.normal(0, 100, (len(qpos), 3))
    force[:, 2] = rng.uniform(-200, 800, len(qpos))       # including downward (no support)
    com, pelvis_com, support = policy._kinematics(qpos)
    hinges, residual, _ = policy._through_legs(force.copy(), np.zeros_like(force), com, pelvis_com, support)
    want_hinges, feet_force = _per_simulation_leg_support(policy, qpos, force)
    supported = np.abs(want_hinges).sum(1) > 0
    assert supported.sum() >= 12 and (~supported).sum() >= 3
    np.testing.assert_allclose(hinges, want_hinges, rtol=0, atol=1e-9)
    np.testing.assert_allclose(residual, force - feet_force, rtol=0, atol=1e-9)


def test_the_simulators_own_kinematics_give_the_controller_the_same_actions(refs, config, humanoid):
    """In the batched environment the controller reads the kinematics that ``mujoco.batch``
    computed after each step or reset instead of recomputing them per simulation: the same
    actions to the bit, including right after fail-safe resets to the reference."""
    env = BatchedImitationEnv(refs, _with_controller(config, leg_support=1.0), 3, seed=3, mode="rollout",
                              humanoid=humanoid)
    policy = BaselinePolicy(env.task)
    td = env.reset()
    generator = torch.Generator().manual_seed(0)
    for step in range(60):
        live = policy.actions(env._qpos, env._qvel, env.seq, env.frame, env.physics.kinematics())
        recomputed = policy.actions(env._qpos.copy(), env._qvel.copy(), env.seq, env.frame)
        np.testing.assert_array_equal(live, recomputed)
        # strong random actions every few steps, so that some envs fail and are reset
        scale = 1.0 if step % 10 > 6 else 0.2
        td["action"] = torch.as_tensor(live, dtype=torch.float32) \
            + scale * torch.randn(live.shape, generator=generator)
        td = env.step(td)["next"]
    assert env.terminations.sum() > 0
    assert np.abs(live[:, :humanoid.num_hinges]).sum() > 0      # the legs carried some of the body


def test_the_force_term_penalises_the_applied_or_the_policys_own_wrench(refs, config, humanoid):
    """``reward.residual_force_of``: with ``applied`` a zero policy on a base-controller env is
    charged for the controller's wrench; with ``policy`` only for its own correction, so a
    zero policy scores exactly 1 there and a pushing one less."""
    import dataclasses

    from posetriplet.errors import InputError

    def env_for(of):
        c = dataclasses.replace(_with_controller(config, leg_support=1.0),
                                env=dataclasses.replace(config.env, base_controller=True),
                                reward=dataclasses.replace(config.reward, residual_force_of=of))
        return BatchedImitationEnv(refs, c, 3, seed=0, mode="rollout", humanoid=humanoid)

    term = list(BatchedImitationEnv(refs, config, 1, humanoid=humanoid).reward_term_names).index("residual_force")
    zero = torch.zeros(3, humanoid.num_hinges + 6)
    push = zero.clone()
    push[:, humanoid.num_hinges + 2] = 0.5            # the policy adds 0.5 of the vertical force scale
    values = {}
    for of in ("applied", "policy"):
        for name, action in (("zero", zero), ("push", push)):
            env = env_for(of)
            td = env.reset()
            td["action"] = action
            values[of, name] = env.step(td)["next", "info", "reward_terms"][:, term].numpy()
    np.testing.assert_array_equal(values["policy", "zero"], 1.0)
    np.testing.assert_allclose(values["policy", "push"], np.exp(-config.reward.scales.residual_force * 0.25),
                               rtol=1e-6)
    assert (values["applied", "zero"] < 1.0).all() and values["applied", "zero"].min() < 0.5
    with pytest.raises(InputError, match="residual_force_of"):
        env_for("controller")


def _controller_on(clip, demo, config, humanoid, **fields):
    """P1 (m), terminations and jitter ratio of the profile-like controller (legs carrying the
    body, the angular-momentum feed-forward unless ``fields`` say otherwise, force capped at
    0.5 bw) on one demo clip."""
    import dataclasses

    from posetriplet import metrics
    from posetriplet.humanoid.retarget import reference_from_joints

    ref = reference_from_joints(*demo[clip], humanoid, 30.0, clip)
    fields = {"leg_support": 1.0, "orientation_feedforward": "angular_momentum", **fields}
    cfg = dataclasses.replace(_with_controller(config, **fields),
                              env=dataclasses.replace(config.env, root_force_scale=0.5))
    env = BatchedImitationEnv([ref], cfg, 1, seed=0, mode="rollout", humanoid=humanoid)
    with torch.no_grad():
        roll = env.rollout(len(ref) - 1, BaselinePolicy(env.task), break_when_any_done=False)
    nxt = roll["next"]
    sim = nxt["info", "pre_reset_joints"].numpy()[0]
    target = env.bank.joints[env.bank.index(nxt["info", "sequence"].numpy(), nxt["info", "frame"].numpy())][0]
    error = np.linalg.norm((sim - sim[:, :1]) - (target - target[:, :1]), axis=-1)
    return (float(np.nanmean(error)), int(env.terminations.sum()),
            float(metrics.jitter(sim, 30.0) / metrics.jitter(target, 30.0)))


def test_implicit_yaw_damping_moves_the_pds_damping_into_the_physics(refs, config, humanoid):
    """At one state, the controller's torque with implicit yaw damping plus the physics' own
    damping torque is the torque without it: the PD is the same, only where it is integrated."""
    import dataclasses

    torques = {}
    for implicit in (False, True):
        cfg = dataclasses.replace(_with_controller(config, leg_support=1.0, orientation_feedforward="angular_momentum",
                                                   yaw_inertia=1.0, implicit_yaw_damping=implicit),
                                  env=dataclasses.replace(config.env, root_force_scale=0.5))
        env = BatchedImitationEnv(refs[:1], cfg, 1, seed=0, mode="rollout", humanoid=humanoid)
        task = env.task
        qpos, qvel = task.reference_state(np.array([0]), np.array([5]))
        qvel = qvel.copy()
        qvel[0, 3:6] += [0.3, -0.2, 1.5]  # turning off the reference, about every axis
        action = BaselinePolicy(task).actions(qpos, qvel, np.array([0]), np.array([5]))
        assert np.abs(action).max() < 1.0  # nothing clipped: the torques compare as computed
        torque = action[:, task.num_hinges + 3:] * task.wrench_scale[3:]
        torques[implicit] = torque + task.passive_root_torque(qpos, qvel)
        if implicit:
            # 2 x (2 pi x 2 Hz) x 1 kg m^2 on each rotational dof of the root
            assert task.root_damping == pytest.approx(8 * np.pi)
            rot = Rotation.from_quat(qpos[0, 3:7], scalar_first=True).as_matrix()
            assert np.linalg.norm(task.passive_root_torque(qpos, qvel)) == pytest.approx(
                8 * np.pi * np.linalg.norm(rot @ qvel[0, 3:6]))
        else:
            assert task.root_damping == 0.0 and not task.passive_root_torque(qpos, qvel).any()
    np.testing.assert_allclose(torques[True], torques[False], atol=1e-9)


def test_implicit_yaw_damping_keeps_a_stiffer_yaw_pd_stable(demo, config, humanoid):
    # Measured on walk at 1.5 kg m^2: P1 34.4 -> 23.5 mm, jitter 2.35x -> 0.56x the reference's
    # (held for a 30 Hz control step the yaw damping overshoots the pelvis's own small inertia).
    held_p1, _, held_jitter = _controller_on("walk", demo, config, humanoid, yaw_inertia=1.5)
    p1, _, jitter = _controller_on("walk", demo, config, humanoid, yaw_inertia=1.5, implicit_yaw_damping=True)
    print(f"walk, yaw inertia 1.5: P1 {1000 * held_p1:.1f} -> {1000 * p1:.1f} mm, jitter {held_jitter:.2f} -> {jitter:.2f}")
    assert jitter < 0.5 * held_jitter and p1 < held_p1 - 0.005
    # The profile's gains on spin: 87.5 -> 81.3 mm, 1 -> 0 terminations, jitter 1.95x -> 0.62x.
    held_p1, held_terms, held_jitter = _controller_on("spin", demo, config, humanoid, yaw_inertia=1.0)
    p1, terms, jitter = _controller_on("spin", demo, config, humanoid, yaw_inertia=1.0, implicit_yaw_damping=True)
    print(f"spin, yaw inertia 1.0: P1 {1000 * held_p1:.1f} -> {1000 * p1:.1f} mm, terminations {held_terms} -> {terms}, "
          f"jitter {held_jitter:.2f} -> {jitter:.2f}")
    assert p1 < held_p1 - 0.003 and terms <= held_terms and jitter < 0.5 * held_jitter
