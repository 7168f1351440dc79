import numpy as np

from posetriplet.camera import CameraSampler
from posetriplet.formats.demo import load_demo_mocap
from posetriplet.views import view_motion


def test_views_project_consistently_and_are_seeded():
    motion = load_demo_mocap().select([0, 1])
    a = view_motion(motion, CameraSampler(seed=3), views_per_sequence=2)
    b = view_motion(motion, CameraSampler(seed=3), views_per_sequence=2)
    assert a.names == ["backflip/view0", "backflip/view1", "cartwheel/view0", "cartwheel/view1"]
    assert a.sources == ["backflip", "backflip", "cartwheel", "cartwheel"]
    np.testing.assert_array_equal(a.frames["joints_2d"], b.frames["joints_2d"])
    for seq, cam in zip(a, a.cameras()):
        np.testing.assert_allclose(cam.world_to_camera(seq["joints_3d"]), seq["joints_3d_camera"], atol=1e-5)
        assert (seq["joints_3d_camera"][..., 2] >= 1.0).all()
    c = view_motion(motion, CameraSampler(seed=4), views_per_sequence=2, keep_3d=False)
    assert set(c.frames) == {"joints_2d", "confidence"}
    assert not np.allclose(c.frames["joints_2d"], a.frames["joints_2d"])
