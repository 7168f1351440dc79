import numpy as np
import pytest

from posetriplet.errors import InputError
from posetriplet.formats import importer
from posetriplet.formats.demo import DEMO_PATH, DEMO_TEST_CLIPS, load_demo_mocap, split_demo


def test_demo_loads_resampled_to_30fps():
    motion = load_demo_mocap()
    assert len(motion) == 20
    assert (motion.sequence_fps() == 30.0).all()
    raw = np.load(DEMO_PATH)
    # backflip is stored at 16 fps: 29 frames span 1.75 s -> 53 frames at 30 fps.
    assert motion.sequence("backflip")["joints_3d"].shape == (53, 17, 3)
    np.testing.assert_allclose(motion.sequence("walk")["joints_3d"], raw["walk"])  # already 30 fps


def test_demo_split_is_disjoint_and_complete():
    train, test = split_demo(load_demo_mocap())
    assert sorted(test.names) == sorted(DEMO_TEST_CLIPS)
    assert len(train) == 14 and not set(train.names) & set(test.names)


def test_demo_importer_registered_and_unknown_format_fails_loudly():
    assert importer("demo") is load_demo_mocap
    with pytest.raises(InputError, match="unknown import format 'dem0'.*did you mean 'demo'"):
        importer("dem0")


def test_demo_rejects_foreign_files(tmp_path):
    foreign = tmp_path / "other.npz"
    np.savez(foreign, something=np.zeros(3))
    with pytest.raises(InputError, match="other.npz: not a demo mocap file"):
        load_demo_mocap(foreign)
    text = tmp_path / "text.npz"
    text.write_text("hello")
    with pytest.raises(InputError, match="text.npz: not an npz file"):
        load_demo_mocap(text)
    bad = tmp_path / "bad.npz"
    np.savez(bad, clip_names=np.array(["a"]), fps=np.array([30.0]), a=np.zeros((5, 16, 3)))
    with pytest.raises(InputError, match="clip 'a' has shape"):
        load_demo_mocap(bad)
