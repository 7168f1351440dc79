import numpy as np
import pytest

from posetriplet.camera import CameraSampler
from posetriplet.errors import InputError
from posetriplet.formats.demo import load_demo_mocap
from posetriplet.projector.config import ProjectConfig
from posetriplet.projector.project import project_motion
from posetriplet.views import view_motion

TINY_GAN = dict(window=16, context=4, gan_steps=5, gan_batch_size=8, gan_channels=16, noise_dim=4)


@pytest.fixture(scope="module")
def clips():
    motion = load_demo_mocap()
    return motion.select([motion.index(n) for n in ("walk", "kick", "dance_a")])


@pytest.fixture(scope="module")
def real_2d(clips):
    return view_motion(clips, CameraSampler(seed=7), 1, keep_3d=False)


def test_heuristic_only(clips):
    result = project_motion(clips, None, ProjectConfig(cameras_per_sequence=3, learned_fraction=0.0), progress=False)
    pairs = result.pairs
    assert len(pairs) == 9 and result.info["heuristic_views"] == 9 and result.info["learned_windows"] == 0
    assert pairs.names[:3] == ["walk/cam0", "walk/cam1", "walk/cam2"]
    assert {"joints_3d", "joints_3d_camera", "joints_2d", "confidence"} <= set(pairs.frames)
    for seq, cam in zip(pairs, pairs.cameras()):
        np.testing.assert_allclose(cam.project(seq["joints_3d"]), seq["joints_2d"], atol=1e-2)
        assert (seq["joints_3d_camera"][..., 2] >= 1.0).all()


def test_mixed_views_in_the_configured_ratio(clips, real_2d):
    config = ProjectConfig(cameras_per_sequence=4, learned_fraction=0.5, **TINY_GAN)
    result = project_motion(clips, real_2d, config, progress=False)
    pairs, info = result.pairs, result.info
    assert info["heuristic_views"] == 2 * len(clips)
    heuristic = [n for n in pairs.names if "/cam" in n]
    learned = [n for n in pairs.names if "/gan" in n]
    assert len(heuristic) == 6 and len(learned) == info["learned_windows"] > 0
    # Learned views cover each sequence in 16-frame windows plus 4 frames of context a side.
    walk = clips.sequence("walk")["joints_3d"]
    windows = [pairs.sequence(n) for n in pairs.names if n.startswith("walk/gan0/")]
    assert len(windows) == int(np.ceil(len(walk) / 16))
    assert len(windows[0]["joints_3d"]) == 20 and len(windows[1]["joints_3d"]) == 24
    np.testing.assert_allclose(windows[1]["joints_3d"], walk[12:36], atol=1e-6)
    for seq, cam in zip(pairs, pairs.cameras()):
        np.testing.assert_allclose(cam.project(seq["joints_3d"]), seq["joints_2d"], atol=1e-2)
        assert (seq["joints_3d_camera"][..., 2] >= 1.0).all()
        assert np.isfinite(seq["joints_2d"]).all()
    assert len(info["gan_history"]) >= 1


def test_project_is_deterministic(clips, real_2d):
    config = ProjectConfig(cameras_per_sequence=2, learned_fraction=0.5, **TINY_GAN)
    a = project_motion(clips, real_2d, config, progress=False).pairs
    b = project_motion(clips, real_2d, config, progress=False).pairs
    assert a.names == b.names
    np.testing.assert_array_equal(a.frames["joints_2d"], b.frames["joints_2d"])


def test_bad_input(clips):
    with pytest.raises(InputError, match="real 2D"):
        project_motion(clips, None, ProjectConfig(learned_fraction=0.5), progress=False, source="m.zarr")
    with pytest.raises(InputError, match="learned_fraction"):
        project_motion(clips, None, ProjectConfig(learned_fraction=1.5), progress=False)
    two_d = view_motion(clips, CameraSampler(seed=0), 1, keep_3d=False)
    with pytest.raises(InputError, match="m.zarr: no joints_3d"):
        project_motion(two_d, None, ProjectConfig(learned_fraction=0.0), progress=False, source="m.zarr")


def circle_walk(clips, frames=120, radius=6.0):
    """The walk clip's poses carried once around a 6 m circle: every camera the sampler can
    place (4-6.5 m from the path's centre) stands on or next to the path."""
    walk = clips.sequence("walk")["joints_3d"].astype(np.float64)
    poses = walk[np.arange(frames) % len(walk)]
    poses = poses - poses[:, :1] * [1.0, 1.0, 0.0]
    angle = np.linspace(0.0, 2 * np.pi, frames, endpoint=False)
    path = np.stack([radius * np.cos(angle), radius * np.sin(angle), np.zeros(frames)], -1)
    from posetriplet.store import MotionSet

    return MotionSet.from_sequences(["long"], [{"joints_3d": (poses + path[:, None]).astype(np.float32)}],
                                    per_sequence={"fps": np.array([30.0])}, fps=30.0)


def test_motion_longer_than_any_camera_can_see_is_split(clips):
    motion = circle_walk(clips)
    with pytest.raises(ValueError):
        CameraSampler(seed=0).sample(motion.frames["joints_3d"])  # one camera cannot see all of it
    result = project_motion(motion, None, ProjectConfig(cameras_per_sequence=2, learned_fraction=0.0),
                            progress=False)
    pairs = result.pairs
    assert result.info["heuristic_splits"] > 0 and pairs.num_frames == 2 * motion.num_frames
    assert all(n.startswith(("long/cam0/", "long/cam1/")) for n in pairs.names)
    for seq, cam in zip(pairs, pairs.cameras()):
        assert (cam.world_to_camera(seq["joints_3d"])[..., 2] >= 1.0).all()


def test_training_windows_of_a_long_motion_all_get_cameras(clips):
    from posetriplet.projector.heuristic import ProjectedWindowSampler

    sampler = ProjectedWindowSampler.from_motion(circle_walk(clips), 27, seed=0)
    slopes, points = sampler.sample(256)
    assert np.isfinite(slopes).all() and points[..., 2].min() >= 1.0


def test_nothing_left_to_project_writes_an_empty_pair_store_that_training_skips(tmp_path):
    from posetriplet.config import load_config
    from posetriplet.estimator.jobs import train_files
    from posetriplet.errors import InputError
    from posetriplet.projector.project import project_files
    from posetriplet.store import MotionSet, read_store, write_store

    n = 20
    failing = MotionSet(["a"], [n], {"joints_3d": np.zeros((n, 17, 3), np.float32),
                                     "fail_safe": np.ones(n, np.uint8)}, {"fps": np.array([30.0])})
    write_store(tmp_path / "sim.zarr", failing)
    config = load_config("smoke")
    result = project_files(tmp_path / "sim.zarr", None, tmp_path / "pairs.zarr", config, progress=False)
    assert result.info["empty"] and len(read_store(tmp_path / "pairs.zarr")) == 0
    with pytest.raises(InputError, match="every pair store is empty"):
        train_files([tmp_path / "pairs.zarr"], tmp_path / "x.pt", config, progress=False)


def test_round_zero_projects_with_its_own_view_count(tmp_path, clips, real_2d):
    import dataclasses

    from posetriplet.config import load_config
    from posetriplet.projector.project import project_files
    from posetriplet.store import read_store, write_store

    write_store(tmp_path / "motion.zarr", clips)
    config = load_config("smoke")
    config = dataclasses.replace(config, project=dataclasses.replace(
        config.project, cameras_per_sequence=3, round0_cameras_per_sequence=1, learned_fraction=0.0,
        round0_learned_fraction=None))
    views = {}
    for k in (0, 1):
        project_files(tmp_path / "motion.zarr", None, tmp_path / f"pairs{k}.zarr", config, round=k, progress=False)
        pairs = read_store(tmp_path / f"pairs{k}.zarr")
        views[k] = len(pairs)
        assert pairs.attrs["provenance"]["config"]["project"]["cameras_per_sequence"] == (1, 3)[k]
    assert views == {0: len(clips), 1: 3 * len(clips)}
    # Learned cameras in round 0 only (round0_learned_fraction): round 1 trains no camera GAN.
    write_store(tmp_path / "real.zarr", real_2d)
    config = dataclasses.replace(config, project=dataclasses.replace(
        config.project, cameras_per_sequence=2, round0_cameras_per_sequence=0, learned_fraction=0.0,
        round0_learned_fraction=0.5))
    learned = {}
    for k in (0, 1):
        result = project_files(tmp_path / "motion.zarr", tmp_path / "real.zarr", tmp_path / f"mixed{k}.zarr", config,
                               round=k, progress=False)
        learned[k] = result.info["learned_windows"]
        settings = read_store(tmp_path / f"mixed{k}.zarr").attrs["provenance"]["config"]["project"]
        assert settings["learned_fraction"] == (0.5, 0.0)[k]
    assert learned[0] > 0 and learned[1] == 0
    with pytest.raises(InputError, match="cameras_per_sequence must be at least 1"):
        project_motion(clips, None, dataclasses.replace(config.project, cameras_per_sequence=0), progress=False)


def test_source_view_sees_the_motion_through_the_camera_it_was_estimated_from(tmp_path, clips):
    import dataclasses

    from posetriplet.config import load_config
    from posetriplet.projector.project import project_files
    from posetriplet.store import MotionSet, read_store, write_store
    from posetriplet.views import camera_fields

    sampler = CameraSampler(seed=3)
    cameras = [sampler.sample(seq["joints_3d"]) for seq in clips]
    estimated = MotionSet(list(clips.names), clips.lengths, {"joints_3d": clips.frames["joints_3d"]},
                          {"fps": clips.sequence_fps(), **camera_fields(cameras)})
    # The body walked into the camera: that sequence's source view falls back to a heuristic camera.
    estimated.sequences["camera_translation"][2] -= np.array([0.0, 0.0, 50.0])
    write_store(tmp_path / "imitated.zarr", estimated)
    procedural = MotionSet(["p"], [30], {"joints_3d": clips.frames["joints_3d"][:30]}, {"fps": np.array([30.0])})
    write_store(tmp_path / "procedural.zarr", procedural)

    config = load_config("smoke")
    base = dataclasses.replace(config.project, cameras_per_sequence=2, learned_fraction=0.0, source_view=False)
    config = dataclasses.replace(config, project=base)
    plain = project_files(tmp_path / "imitated.zarr", None, tmp_path / "plain.zarr", config, progress=False)
    config = dataclasses.replace(config, project=dataclasses.replace(base, source_view=True))
    result = project_files([tmp_path / "imitated.zarr", tmp_path / "procedural.zarr"], None,
                           tmp_path / "src.zarr", config, progress=False)
    assert result.info["source_views"] == 3 and result.info["source_fallbacks"] == 1
    pairs = read_store(tmp_path / "src.zarr")
    names = [n for n in pairs.names if n.endswith("/src")]
    assert names == ["0:walk/src", "0:kick/src", "0:dance_a/src"]  # none for the procedural motion
    for name, cam in zip(names[:2], cameras[:2]):
        seq = pairs.sequence(name)
        np.testing.assert_allclose(cam.project(seq["joints_3d"]), seq["joints_2d"], atol=1e-2)
        np.testing.assert_allclose(pairs.cameras()[pairs.index(name)].rotation, cam.rotation)
    assert (pairs.sequence(names[2])["joints_3d_camera"][..., 2] >= 1.0).all()
    # The other views are the ones projected without source views.
    others = read_store(tmp_path / "plain.zarr")
    for name in plain.pairs.names:
        np.testing.assert_array_equal(pairs.sequence(f"0:{name}")["joints_2d"], others.sequence(name)["joints_2d"])


def _imitated_like(reference, offset_frames, fail_frames=()):
    """A one-sequence imitated store: the reference itself, moved 0.3 m off it (all joints
    but the root, so root-relative) on ``offset_frames``, with fail-safe flags."""
    from posetriplet.store import MotionSet

    n = len(reference)
    sim = reference.copy()
    sim[np.asarray(offset_frames, dtype=int), 1:] += np.array([0.3, 0.0, 0.0])
    fail = np.zeros(n, np.uint8)
    fail[list(fail_frames)] = 1
    return MotionSet.from_sequences(["s"], [{"joints_3d": sim, "reference_joints_3d": reference, "fail_safe": fail}],
                                    per_sequence={"fps": np.array([30.0])}, fps=30.0)


def test_simulated_segments_cut_fail_safe_frames_with_their_margin(clips):
    from posetriplet.projector.project import simulated_segments

    reference = load_demo_mocap().sequence("spin")["joints_3d"][:60].astype(np.float64)
    motion = _imitated_like(reference, [], fail_frames=[30])
    pieces, info = simulated_segments(motion, min_frames=10, margin=5)
    assert pieces.names == ["s/seg0", "s/seg1"] and list(pieces.lengths) == [25, 29]
    assert info == {"fail_safe_frames": 1, "cut_frames": 6, "segments": 2}


def test_frames_off_the_reference_are_cut_only_when_asked(clips):
    from posetriplet.projector.project import simulated_segments, tracking_errors

    reference = load_demo_mocap().sequence("spin")["joints_3d"][:60].astype(np.float64)
    motion = _imitated_like(reference, range(20, 28))
    errors = tracking_errors(motion)
    assert np.allclose(errors[20:28], 0.3 * 16 / 17) and np.allclose(np.delete(errors, range(20, 28)), 0.0)
    unfiltered, info = simulated_segments(motion, min_frames=10, margin=5)
    assert unfiltered.names == ["s"] and info["cut_frames"] == 0 and "off_reference_frames" not in info
    # A threshold above the offset keeps everything; below it cuts the 8 frames, and the piece
    # after them (32 frames) and before them (20) both stay.
    kept, info = simulated_segments(motion, min_frames=10, margin=5, max_tracking_error=0.3)
    assert kept.names == ["s"] and info["off_reference_frames"] == 0
    cut, info = simulated_segments(motion, min_frames=10, margin=5, max_tracking_error=0.2)
    assert list(cut.lengths) == [20, 32] and info["off_reference_frames"] == 8 and info["cut_frames"] == 8
    np.testing.assert_array_equal(cut.frames["joints_3d"][:20], reference[:20])
    # Motion without the reference it tracked (procedural, hallucinated before imitation) is not filtered.
    del motion.frames["reference_joints_3d"]
    same, info = simulated_segments(motion, min_frames=10, margin=5, max_tracking_error=0.2)
    assert same.names == ["s"] and "off_reference_frames" not in info
