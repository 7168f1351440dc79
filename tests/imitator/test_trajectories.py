import numpy as np

from posetriplet.imitator.task_config import TrajectoryConfig
from posetriplet.imitator.trajectories import path_reference, random_root_path


def test_paths_are_seeded_and_within_bounds():
    cfg = TrajectoryConfig()
    a = random_root_path(np.random.default_rng(4), cfg, 30.0)
    b = random_root_path(np.random.default_rng(4), cfg, 30.0)
    c = random_root_path(np.random.default_rng(5), cfg, 30.0)
    assert np.array_equal(a.position, b.position) and not np.allclose(a.position, c.position)
    assert len(a.heading) == round(cfg.seconds * 30) + 1
    speed = np.linalg.norm(a.velocity, axis=1)
    assert speed[0] == 0.0 and speed.max() <= cfg.speed_range[1] + 1e-12
    assert np.all(np.abs(a.yaw_rate) <= speed * cfg.max_curvature + 1e-12)
    # Positions integrate the velocity; headings the yaw rate.
    assert np.allclose(np.diff(a.position, axis=0), a.velocity[:-1] / 30.0)
    assert np.allclose(np.diff(a.heading), a.yaw_rate[:-1] / 30.0)


def test_path_reference_stands_upright_along_the_path(humanoid):
    path = random_root_path(np.random.default_rng(0), TrajectoryConfig(seconds=3.0), 30.0)
    ref = path_reference(path, humanoid)
    assert ref.report["round0"] and ref.qpos.shape == (91, humanoid.nq)
    assert np.allclose(ref.qpos[:, 0:2], path.position)
    assert np.allclose(ref.qpos[:, 2], humanoid.standing_height)
    fk = humanoid.forward_kinematics(ref.qpos[[0, 45, 90]])
    assert np.allclose(fk, ref.joints[[0, 45, 90]], atol=1e-9)
