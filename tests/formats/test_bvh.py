"""BVH export: the file reproduces the simulated bodies, and keeps the true floor."""

from __future__ import annotations

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from posetriplet.errors import InputError  # noqa: E402
from posetriplet.formats.bvh import bvh_joint_positions, read_bvh, write_bvh  # noqa: E402

# A small tree with a free root, a ball joint, stacked hinges and a rotated body frame.
XML = """
<mujoco>
  <worldbody>
    <body name="pelvis" pos="0 0 1">
      <freejoint/>
      <geom type="sphere" size="0.1"/>
      <body name="thigh" pos="0 -0.1 0" quat="0.9239 0 0.3827 0">
        <joint name="hip" type="ball"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.4" size="0.05"/>
        <body name="shin" pos="0 0 -0.4">
          <joint name="knee_y" type="hinge" axis="0 1 0"/>
          <joint name="knee_x" type="hinge" axis="1 0 0"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.4" size="0.04"/>
          <site name="ankle" pos="0 0 -0.4"/>
        </body>
      </body>
      <body name="chest" pos="0 0 0.3">
        <joint name="spine" type="hinge" axis="0 0 1"/>
        <geom type="sphere" size="0.1"/>
        <site name="top" pos="0.02 0 0.25"/>
        <site name="near" pos="0 0 0.05"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""
C = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])


def random_motion(model, frames=25, seed=0):
    rng = np.random.default_rng(seed)
    qpos = np.zeros((frames, model.nq))
    t = np.linspace(0, 1, frames)
    qpos[:, 0] = t
    qpos[:, 2] = 1.0 + 0.4 * np.sin(np.pi * t)  # a jump: the root rises 40 cm and lands
    for i in range(frames):
        q = rng.normal(size=4)
        qpos[i, 3:7] = q / np.linalg.norm(q)
        q = rng.normal(size=4)
        qpos[i, 7:11] = q / np.linalg.norm(q)
        qpos[i, 11:] = rng.uniform(-1.5, 1.5, size=model.nq - 11)
    return qpos


def simulated_bodies(model, qpos):
    data = mujoco.MjData(model)
    out = []
    for q in qpos:
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        out.append(data.xpos[1:].copy())
    return np.array(out)


def test_round_trip_reproduces_every_body(tmp_path):
    model = mujoco.MjModel.from_xml_string(XML)
    qpos = random_motion(model)
    path = write_bvh(tmp_path / "m.bvh", model, qpos, fps=30.0)
    bvh = read_bvh(path)
    assert bvh.names == ["pelvis", "thigh", "shin", "chest"]
    assert bvh.parents == [-1, 0, 1, 0]
    assert bvh.frame_time == pytest.approx(1 / 30)
    positions = bvh_joint_positions(bvh) / 100.0 @ C  # back to metres, Z up
    np.testing.assert_allclose(positions, simulated_bodies(model, qpos), atol=1e-5)
    # leaves end at their farthest site
    np.testing.assert_allclose(bvh.end_sites[3], C @ [0.02, 0, 0.25] * 100, atol=1e-6)
    np.testing.assert_allclose(bvh.end_sites[2], C @ [0, 0, -0.4] * 100, atol=1e-6)


def test_ground_is_the_true_floor_never_reset(tmp_path):
    model = mujoco.MjModel.from_xml_string(XML)
    qpos = random_motion(model)
    bvh = read_bvh(write_bvh(tmp_path / "m.bvh", model, qpos, fps=30.0))
    root_height_cm = bvh.motion[:, 1]  # Yposition of the root in the Y-up file
    np.testing.assert_allclose(root_height_cm, qpos[:, 2] * 100, atol=1e-4)
    assert root_height_cm.max() - root_height_cm.min() == pytest.approx(40.0, abs=0.5)
    z_up = read_bvh(write_bvh(tmp_path / "z.bvh", model, qpos, fps=30.0, up="z", scale=1.0))
    np.testing.assert_allclose(bvh_joint_positions(z_up), simulated_bodies(model, qpos), atol=1e-5)


def test_project_humanoid_exports(tmp_path):
    model_module = pytest.importorskip("posetriplet.humanoid.model")
    humanoid = model_module.Humanoid()
    qpos = np.repeat(humanoid.standing_qpos()[None], 5, 0)
    qpos[:, 7:] = np.random.default_rng(1).uniform(*humanoid.hinge_range.T, size=(5, humanoid.nq - 7)) * 0.5
    bvh = read_bvh(write_bvh(tmp_path / "h.bvh", humanoid.model, qpos, fps=30.0))
    assert len(bvh.names) == humanoid.model.nbody - 1
    positions = bvh_joint_positions(bvh) / 100.0 @ C
    np.testing.assert_allclose(positions, simulated_bodies(humanoid.model, qpos), atol=1e-5)


def test_bad_input(tmp_path):
    model = mujoco.MjModel.from_xml_string(XML)
    qpos = random_motion(model, frames=3)
    with pytest.raises(InputError, match="needs"):
        write_bvh(tmp_path / "a.bvh", model, qpos[:, :-1], fps=30)
    qpos[1, 2] = np.nan
    with pytest.raises(InputError, match="NaN"):
        write_bvh(tmp_path / "a.bvh", model, qpos, fps=30)
    assert not (tmp_path / "a.bvh").exists()
    broken = tmp_path / "broken.bvh"
    broken.write_text("HIERARCHY\nROOT a\n{\n OFFSET 0 0\n")
    with pytest.raises(InputError, match="malformed|truncated"):
        read_bvh(broken)
