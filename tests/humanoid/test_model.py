import mujoco
import numpy as np
import pytest

from posetriplet import skeleton
from posetriplet.humanoid import Humanoid, HumanoidConfig, fit_rest_pose, rest_pose_from_bone_lengths
from posetriplet.humanoid.model import DEFAULT_BONE_LENGTHS, MASS_FRACTIONS


def test_model_structure(humanoid):
    m = humanoid.model
    assert (m.nq, m.nv, m.nu) == (36, 35, 29)
    assert m.nbody == 15  # world + 14
    assert humanoid.hinge_names[0] == "r_thigh_y" and len(humanoid.hinge_names) == 29
    assert np.isclose(sum(MASS_FRACTIONS[k] * (2 if k in ("upper_arm", "forearm", "thigh", "shin", "foot") else 1)
                          for k in MASS_FRACTIONS), 1.0)
    assert np.isclose(humanoid.total_mass, 22.0 * (humanoid.rest[10, 2] - humanoid.rest[3, 2]
                                                   + humanoid.config.ankle_height) ** 2)
    # Every actuator drives the hinge of the same index, within the joint's range.
    for i, name in enumerate(humanoid.hinge_names):
        assert m.actuator(i).name == name
        assert np.allclose(m.actuator_ctrlrange[i], m.joint(name).range)


def test_standing_pose_reproduces_rest(humanoid):
    joints = humanoid.forward_kinematics(humanoid.standing_qpos())
    rest = humanoid.rest - humanoid.rest[0] + joints[0]
    assert np.abs(joints - rest).max() < 1e-9
    # The ankles sit at the ankle height: the feet rest on the floor.
    assert np.allclose(joints[list(skeleton.FEET), 2], humanoid.config.ankle_height)


def test_bone_lengths_define_the_model():
    lengths = np.array(DEFAULT_BONE_LENGTHS) * 1.2
    h = Humanoid(None, HumanoidConfig(bone_lengths=tuple(lengths)))
    fk = h.forward_kinematics(h.standing_qpos())
    assert np.allclose(skeleton.bone_lengths(fk), lengths, atol=1e-9)
    assert h.total_mass > Humanoid().total_mass
    with pytest.raises(ValueError):
        rest_pose_from_bone_lengths(np.ones(5))


def test_fit_rest_pose_matches_mocap_proportions(demo):
    joints = demo["walk"][0]
    rest = fit_rest_pose(joints)
    assert np.allclose(skeleton.bone_lengths(rest), skeleton.median_bone_lengths(joints), atol=2e-3)
    # Mirror symmetric, upright.
    assert np.allclose(rest[list(skeleton.LEFT_JOINTS), 1], -rest[list(skeleton.RIGHT_JOINTS), 1])
    assert rest[10, 2] > rest[8, 2] > rest[0, 2] > rest[2, 2] > rest[3, 2]


def test_stands_under_pd_control(humanoid):
    m, d = humanoid.model, mujoco.MjData(humanoid.model)
    d.qpos[:] = humanoid.standing_qpos()
    mujoco.mj_forward(m, d)
    for _ in range(150):  # 1 s
        mujoco.mj_step(m, d)
    assert abs(d.qpos[2] - humanoid.standing_height) < 0.02
    assert d.ncon >= 4 and np.isfinite(d.qpos).all()


def test_velocity_matches_finite_difference(humanoid, demo):
    from posetriplet.humanoid.retarget import retarget

    qpos = retarget(demo["walk"][0], humanoid)
    qvel = humanoid.velocity(qpos, 30.0)
    assert qvel.shape == (len(qpos), humanoid.nv)
    hinge_diff = (qpos[2:, 7:] - qpos[:-2, 7:]) * 15.0
    assert np.allclose(qvel[1:-1, 6:], hinge_diff, atol=1e-9)
    assert np.allclose(qvel[1:-1, 0:3], (qpos[2:, :3] - qpos[:-2, :3]) * 15.0, atol=1e-9)


def test_arm_armature_and_contact_solref_reach_the_model():
    from posetriplet.errors import InputError

    default = Humanoid()
    assert np.allclose(default.model.dof_armature[6:], default.config.armature)
    assert np.allclose(default.model.geom_solref[:, 0], 0.02)  # MuJoCo's own
    h = Humanoid(None, HumanoidConfig(arm_armature=0.5, contact_solref=[0.04, 1]))
    arms = [i for i, n in enumerate(h.hinge_names) if "arm" in n]
    assert len(arms) == 8  # shoulders 3 + elbow 1, each side
    armature = h.model.dof_armature[6:]
    assert np.allclose(armature[arms], 0.5)
    assert np.allclose(np.delete(armature, arms), h.config.armature)
    assert np.allclose(h.model.geom_solref, [0.04, 1.0])
    with pytest.raises(InputError, match="contact_solref"):
        HumanoidConfig(contact_solref=(0.0, 1.0))


def test_friction_cone_and_impratio_reach_the_model():
    import mujoco

    from posetriplet.errors import InputError

    default = Humanoid()
    assert default.model.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL and default.model.opt.impratio == 1.0
    h = Humanoid(None, HumanoidConfig(friction_cone="elliptic", impratio=10.0))
    assert h.model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC and h.model.opt.impratio == 10.0
    with pytest.raises(InputError, match="friction_cone"):
        HumanoidConfig(friction_cone="round")
    with pytest.raises(InputError, match="impratio"):
        HumanoidConfig(impratio=0.0)


def test_floor_clearance_is_mujocos_own_distance_to_the_floor(humanoid, demo):
    from posetriplet.humanoid.retarget import reference_from_joints

    # Against MuJoCo's collision distance of every geom to the floor plane, on retargeted clips'
    # states (crawl's knees and hands in the floor, the walk's feet above it) and on a standing
    # body lifted, sunk and tumbled.
    refs = [reference_from_joints(*demo[n], humanoid, 30.0, n) for n in ("walk", "crawl", "backflip")]
    m = humanoid.model
    d = mujoco.MjData(m)
    floor = m.geom("floor").id
    fromto = np.zeros(6)
    standing = humanoid.standing_qpos()
    tumbled = standing.copy()
    tumbled[3:7] = [np.cos(0.6), np.sin(0.6), 0.0, 0.0]  # rolled 69 degrees about x
    states = [r.qpos[::5] for r in refs] + [standing[None] + [[0, 0, dz] + [0] * (humanoid.nq - 3)]
                                             for dz in (0.1, -0.03)] + [tumbled[None]]
    qpos = np.concatenate(states)
    clearance = humanoid.floor_clearance(qpos)
    assert clearance.shape == (len(qpos),)
    for q, c in zip(qpos, clearance):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        expected = min(mujoco.mj_geomDistance(m, d, g, floor, 10.0, fromto) for g in range(m.ngeom) if g != floor)
        assert c == pytest.approx(expected, abs=1e-9)
    assert humanoid.floor_clearance(standing) == pytest.approx(0.0, abs=1e-9)  # the soles on the floor
    assert clearance[-3:-1] == pytest.approx([0.1, -0.03], abs=1e-9)
