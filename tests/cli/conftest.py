"""Small input files for the CLI tests, and a runner that captures exit code and output."""

import sys
from pathlib import Path

import numpy as np
import pytest

from posetriplet.cli import main


@pytest.fixture
def run(capsys):
    """``run(*argv) -> (exit code, stdout, stderr)`` of the ``posetriplet`` command."""
    def _run(*argv):
        code = main([str(a) for a in argv])
        out, err = capsys.readouterr()
        return code, out, err
    return _run


def person_world(T=12, seed=0):
    """(T, 17, 3) joints: a body-shaped random pose drifting along x, metres, Z up."""
    rng = np.random.default_rng(seed)
    base = np.zeros((17, 3))
    base[:, 2] = [0.9, 0.9, 0.5, 0.1, 0.9, 0.5, 0.1, 1.15, 1.4, 1.5, 1.65, 1.4, 1.15, 0.9, 1.4, 1.15, 0.9]
    base[:, 1] = [0, -.12, -.12, -.12, .12, .12, .12, 0, 0, 0, 0, .18, .25, .3, -.18, -.25, -.3]
    wobble = rng.normal(scale=0.02, size=(T, 17, 3))
    return (base[None] + wobble + np.arange(T)[:, None, None] * [0.03, 0, 0]).astype(np.float32)


@pytest.fixture
def keypoint_npz(tmp_path):
    """A 2D keypoint npz with two sequences (one with a short NaN gap)."""
    rng = np.random.default_rng(0)
    a = rng.uniform(200, 800, size=(15, 17, 2)).astype(np.float32)
    a[5:7, 2] = np.nan
    b = rng.uniform(200, 800, size=(9, 17, 2)).astype(np.float32)
    path = tmp_path / "keypoints.npz"
    np.savez_compressed(path, **{"keypoints/a": a, "keypoints/b": b, "image_size": np.array([1000, 1000]),
                                 "fps": np.array(25.0)})
    return path


@pytest.fixture
def poses_npz(tmp_path):
    """A 3D npz with world poses of two sequences."""
    path = tmp_path / "poses.npz"
    np.savez_compressed(path, **{"poses_3d/a": person_world(12, 0), "poses_3d/b": person_world(8, 1)})
    return path


@pytest.fixture
def vp3d_files(tmp_path):
    """Small ``data_3d_h36m.npz``, ``data_2d_h36m_gt.npz`` and ``data_2d_custom_x.npz``."""
    walk = np.zeros((10, 32, 3), dtype=np.float32)
    from posetriplet import skeleton
    walk[:, list(skeleton.H36M32_TO_17)] = person_world(10)
    p3 = tmp_path / "data_3d_h36m.npz"
    np.savez_compressed(p3, positions_3d={"S9": {"Walking": walk}})
    views = [np.random.default_rng(i).uniform(100, 900, size=(10, 17, 2)).astype(np.float32) for i in range(4)]
    p2 = tmp_path / "data_2d_h36m_gt.npz"
    np.savez_compressed(p2, positions_2d={"S9": {"Walking": views}},
                        metadata={"num_joints": 17,
                                  "keypoints_symmetry": [[4, 5, 6, 11, 12, 13], [1, 2, 3, 14, 15, 16]]})
    pc = tmp_path / "data_2d_custom_x.npz"
    np.savez_compressed(pc, positions_2d={"v1": {"custom": [views[0]]}},
                        metadata={"layout_name": "coco", "num_joints": 17,
                                  "keypoints_symmetry": [[1, 3, 5, 7, 9, 11, 13, 15], [2, 4, 6, 8, 10, 12, 14, 16]],
                                  "video_metadata": {"v1": {"w": 1280, "h": 720}}})
    return {"3d": p3, "2d": p2, "custom": pc}


# --- mocap files (the hand-made samples of tests/formats/mocap_samples.py) ----------------

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "formats"))


@pytest.fixture
def mocap_bvh(tmp_path):
    """A LAFAN1-named BVH in centimetres, 20 frames at 30 fps, a smooth sway of every joint."""
    from mocap_samples import LAFAN_JOINTS, bvh_text, channel_count

    t = np.linspace(0, 1, 20)[:, None]
    phases = np.random.default_rng(0).uniform(0, 2 * np.pi, channel_count(LAFAN_JOINTS))
    motion = 15.0 * np.sin(2 * np.pi * t + phases)  # degrees
    motion[:, :3] = np.column_stack([0.5 * t[:, 0], np.full(20, 0.95), np.zeros(20)])  # root walks 0.5 m along x
    path = tmp_path / "walk.bvh"
    path.write_text(bvh_text(LAFAN_JOINTS, motion, scale=100.0))
    return path


@pytest.fixture
def mocap_amc(tmp_path):
    """A CMU-named ASF/AMC pair (``cmu/07.asf`` beside ``cmu/07_01.amc``), 12 frames."""
    from mocap_samples import amc_text, asf_text

    folder = tmp_path / "cmu"
    folder.mkdir()
    (folder / "07.asf").write_text(asf_text())
    frames = [{"lfemur": [20 * np.sin(i / 3), 0, 0], "rfemur": [-20 * np.sin(i / 3), 0, 0]} for i in range(12)]
    (folder / "07_01.amc").write_text(amc_text(frames))
    return folder / "07_01.amc"
