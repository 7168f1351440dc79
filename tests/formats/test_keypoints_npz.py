"""The project's keypoint npz: import, repair of missing joints, export round trip, errors."""

import numpy as np
import pytest

from posetriplet import skeleton
from posetriplet.camera import default_intrinsics
from posetriplet.errors import InputError
from posetriplet.formats import exporter, importer
from posetriplet.formats.keypoints import DEFAULT_FPS, export_keypoints, import_keypoints
from posetriplet.store import read_store, write_store


def keypoints(T=20, seed=0):
    rng = np.random.default_rng(seed)
    return (rng.uniform(100, 900, size=(T, 17, 2))).astype(np.float32)


def save(path, **arrays):
    np.savez_compressed(path, **arrays)
    return path


def test_registry_names_the_formats():
    assert importer("npz") is import_keypoints
    assert exporter("npz") is export_keypoints
    with pytest.raises(InputError, match="unknown import format 'npy'"):
        importer("npy")


def test_import_2d_with_default_intrinsics(tmp_path):
    a, b = keypoints(20, 0), keypoints(7, 1)
    path = save(tmp_path / "k.npz", **{"keypoints/a": a, "keypoints/b": b, "image_size": np.array([1280, 720])})
    motion = import_keypoints(path)
    assert motion.names == ["a", "b"]
    assert motion.lengths.tolist() == [20, 7]
    np.testing.assert_array_equal(motion.split("joints_2d")[0], a)
    assert (motion.frames["confidence"] == 1).all()
    np.testing.assert_allclose(motion.sequences["camera_intrinsics"][0], default_intrinsics((1280, 720)))
    np.testing.assert_array_equal(motion.sequences["camera_image_size"][1], [1280, 720])
    np.testing.assert_array_equal(motion.sequences["camera_rotation"][0], np.eye(3))
    assert motion.fps == DEFAULT_FPS and (motion.sequences["fps"] == DEFAULT_FPS).all()


def test_file_wide_and_per_sequence_camera_and_fps(tmp_path):
    path = save(tmp_path / "k.npz", **{
        "keypoints/a": keypoints(5), "keypoints/b": keypoints(6),
        "image_size": np.array([1000, 1000]), "focal_length": np.array([1500.0, 1490.0]),
        "principal_point": np.array([510.0, 490.0]), "fps": np.array(50.0),
        "fps/b": np.array(25.0), "image_size/b": np.array([640, 480])})
    motion = import_keypoints(path)
    np.testing.assert_array_equal(motion.sequences["camera_intrinsics"],
                                  [[1500, 1490, 510, 490], [1500, 1490, 510, 490]])
    np.testing.assert_array_equal(motion.sequences["camera_image_size"], [[1000, 1000], [640, 480]])
    assert motion.sequences["fps"].tolist() == [50.0, 25.0]
    assert motion.fps is None  # mixed rates


def test_fps_option_only_fills_in_a_missing_rate(tmp_path):
    path = save(tmp_path / "k.npz", **{"keypoints/a": keypoints(5), "image_size": np.array([1000, 1000])})
    assert import_keypoints(path, fps=24.0).fps == 24.0
    path = save(tmp_path / "k2.npz", **{"keypoints/a": keypoints(5), "image_size": np.array([1000, 1000]),
                                        "fps": np.array(60.0)})
    assert import_keypoints(path, fps=24.0).fps == 60.0


def test_short_gaps_are_interpolated_with_confidence_zero(tmp_path):
    kp = keypoints(12)
    conf = np.full((12, 17), 0.9, dtype=np.float32)
    kp[4:7, 3] = np.nan              # 3-frame NaN gap of the right ankle
    conf[2, 10] = 0.0                # 1-frame confidence gap of the head
    path = save(tmp_path / "k.npz", **{"keypoints/a": kp, "confidence/a": conf, "image_size": np.array([1000, 1000])})
    motion = import_keypoints(path, max_gap=3)
    out, c = motion.frames["joints_2d"], motion.frames["confidence"]
    for t in (4, 5, 6):  # linear between frames 3 and 7
        w = (t - 3) / 4
        np.testing.assert_allclose(out[t, 3], (1 - w) * kp[3, 3] + w * kp[7, 3], rtol=1e-6)
    np.testing.assert_allclose(out[2, 10], 0.5 * (kp[1, 10] + kp[3, 10]), rtol=1e-6)
    assert c[4:7, 3].tolist() == [0, 0, 0] and c[2, 10] == 0
    assert c[0, 0] == pytest.approx(0.9)
    assert motion.attrs["interpolated_keypoints"] == 4
    assert np.isfinite(out).all()


def test_long_gap_is_an_error_naming_the_joint(tmp_path):
    kp = keypoints(30)
    kp[5:20, skeleton.JOINT_INDEX["l_wrist"]] = np.nan
    path = save(tmp_path / "gap.npz", **{"keypoints/a": kp, "image_size": np.array([1000, 1000])})
    with pytest.raises(InputError, match=r"gap\.npz: keypoints/a: l_wrist is missing for 15 frames from frame 5"):
        import_keypoints(path, max_gap=10)
    assert import_keypoints(path, max_gap=15).attrs["interpolated_keypoints"] == 15


def test_joint_or_sequence_missing_throughout_is_an_error(tmp_path):
    kp = keypoints(10)
    kp[:, 0] = np.nan
    path = save(tmp_path / "j.npz", **{"keypoints/a": kp, "image_size": np.array([1000, 1000])})
    with pytest.raises(InputError, match="hip is missing in every frame"):
        import_keypoints(path)
    path = save(tmp_path / "all.npz", **{"keypoints/a": keypoints(4), "confidence/a": np.zeros((4, 17)),
                                         "image_size": np.array([1000, 1000])})
    with pytest.raises(InputError, match="every keypoint is missing"):
        import_keypoints(path)


def test_coco_layout_is_mapped_to_h36m(tmp_path):
    coco = keypoints(6)
    conf = np.random.default_rng(3).uniform(0.2, 1.0, size=(6, 17)).astype(np.float32)
    path = save(tmp_path / "c.npz", **{"keypoints/v": coco, "confidence/v": conf, "layout": np.array("coco17"),
                                       "image_size": np.array([1000, 1000])})
    motion = import_keypoints(path)
    want, want_conf = skeleton.coco17_to_h36m17(coco.astype(np.float64), conf.astype(np.float64))
    np.testing.assert_allclose(motion.frames["joints_2d"], want, rtol=1e-6)
    np.testing.assert_allclose(motion.frames["confidence"], want_conf, rtol=1e-6)
    assert motion.attrs["layout"] == "coco17"


def test_coco_missing_eye_makes_head_missing_and_repaired(tmp_path):
    coco = keypoints(6)
    coco[2, skeleton.COCO17_NAMES.index("l_eye")] = np.nan
    path = save(tmp_path / "c.npz", **{"keypoints/v": coco, "layout": np.array("coco17"),
                                       "image_size": np.array([1000, 1000])})
    motion = import_keypoints(path)
    conf = motion.frames["confidence"]
    assert conf[2, skeleton.HEAD] == 0 and conf[2].sum() == 16
    assert np.isfinite(motion.frames["joints_2d"]).all()


def test_3d_world_and_camera_poses(tmp_path):
    rng = np.random.default_rng(0)
    world, cam = rng.normal(size=(8, 17, 3)), rng.normal(size=(8, 17, 3)) + [0, 0, 5]
    path = save(tmp_path / "p.npz", **{"poses_3d/a": world, "poses_3d_camera/a": cam})
    motion = import_keypoints(path)
    np.testing.assert_allclose(motion.frames["joints_3d"], world, rtol=1e-6)
    np.testing.assert_allclose(motion.frames["joints_3d_camera"], cam, rtol=1e-6)
    assert "camera_intrinsics" not in motion.sequences  # 3D only: no image, no camera


def test_export_import_round_trip_through_a_store(tmp_path):
    rng = np.random.default_rng(1)
    arrays = {"keypoints/s1/walk/cam0": keypoints(9), "keypoints/b": keypoints(4),
              "confidence/s1/walk/cam0": rng.uniform(0.1, 1, (9, 17)), "confidence/b": rng.uniform(0.1, 1, (4, 17)),
              "poses_3d/s1/walk/cam0": rng.normal(size=(9, 17, 3)), "poses_3d/b": rng.normal(size=(4, 17, 3)),
              "image_size": np.array([1000, 1002]), "fps/b": np.array(25.0), "fps/s1/walk/cam0": np.array(50.0),
              "focal_length/b": np.array([900.0, 900.0]), "focal_length/s1/walk/cam0": np.array([1100.0, 1100.0])}
    first = import_keypoints(save(tmp_path / "in.npz", **arrays))
    write_store(tmp_path / "s.zarr", first)
    export_keypoints(read_store(tmp_path / "s.zarr"), tmp_path / "out.npz")
    exported = np.load(tmp_path / "out.npz")
    assert "image_size" in exported.files and "image_size/b" not in exported.files  # shared: file-wide
    assert "focal_length/b" in exported.files                                      # differs: per sequence
    again = import_keypoints(tmp_path / "out.npz")
    assert again.names == first.names
    for k in first.frames:
        np.testing.assert_array_equal(again.frames[k], first.frames[k])
    for k in first.sequences:
        np.testing.assert_allclose(again.sequences[k], first.sequences[k])


def test_export_refuses_motion_without_joints(tmp_path):
    from posetriplet.store import MotionSet
    motion = MotionSet(["a"], [3], {"qpos": np.zeros((3, 5))}, {"fps": np.array([30.0])})
    with pytest.raises(InputError, match="nothing to export"):
        export_keypoints(motion, tmp_path / "x.npz")
    assert not (tmp_path / "x.npz").exists()


@pytest.mark.parametrize("arrays, message", [
    ({"keypoints/a": np.zeros((5, 16, 2))}, "keypoints/a has 16 joints, expected 17"),
    ({"keypoints/a": np.zeros((5, 17, 3))}, r"keypoints/a has shape \(5, 17, 3\), expected \(T, 17, 2\)"),
    ({"keypoints/a": np.zeros((0, 17, 2))}, "keypoints/a is a zero-length sequence"),
    ({"keypoints/a": np.full((5, 17, 2), np.inf)}, "holds inf values"),
    ({"keypoints/a": np.ones((5, 17, 2)), "layout": np.array("mpii")}, "unknown layout 'mpii'"),
    ({"keypoints/a": np.ones((5, 17, 2)), "extra": np.zeros(2)}, "unknown key"),
    ({"kp/a": np.ones((5, 17, 2))}, "unknown key"),
    ({"image_size": np.array([10, 10])}, "no keypoints/<name>"),
    ({"keypoints/a": np.ones((5, 17, 2)), "confidence/a": np.ones((4, 17))}, "confidence of keypoints/a has shape"),
    ({"keypoints/a": np.ones((5, 17, 2)), "confidence/b": np.ones((5, 17))}, "confidence/b has no"),
    ({"keypoints/a": np.ones((5, 17, 2)), "image_size": np.array([10, 0])}, "image_size of 'a' must be positive"),
    ({"keypoints/a": np.ones((5, 17, 2)), "fps": np.array(-1.0)}, "fps of sequence 'a' must be positive"),
    ({"keypoints/a": np.ones((5, 17, 2)), "image_size": np.array([1, 2, 3])}, "image_size must be finite numbers"),
    ({"poses_3d/a": np.full((5, 17, 3), 900.0)}, "millimetres"),
    ({"poses_3d/a": np.full((5, 17, 3), np.nan)}, "poses_3d/a holds NaN"),
    ({"poses_3d/a": np.zeros((5, 17, 3)), "poses_3d/b": np.zeros((5, 17, 3)),
      "poses_3d_camera/a": np.zeros((5, 17, 3))}, "sequence 'b' has fields"),
    ({"poses_3d/a": np.zeros((5, 17, 3)), "poses_3d_camera/a": np.zeros((6, 17, 3))}, "different lengths"),
])
def test_bad_files_name_the_file_and_problem(tmp_path, arrays, message):
    if any(k.startswith("keypoints/") for k in arrays) and "image_size" not in arrays:
        arrays["image_size"] = np.array([1000, 1000])
    path = save(tmp_path / "bad.npz", **arrays)
    with pytest.raises(InputError, match=message) as info:
        import_keypoints(path)
    assert str(info.value).startswith(str(path))
    assert "\n" not in str(info.value)


def test_keypoints_need_an_image_size(tmp_path):
    path = save(tmp_path / "k.npz", **{"keypoints/a": keypoints(3)})
    with pytest.raises(InputError, match="needs image_size"):
        import_keypoints(path)


@pytest.mark.parametrize("content", [b"hello, not a zip", b""])
def test_not_an_npz(tmp_path, content):
    path = tmp_path / "x.npz"
    path.write_bytes(content)
    with pytest.raises(InputError, match="not an npz file"):
        import_keypoints(path)


def test_single_npy_and_pickled_objects_are_refused(tmp_path):
    np.save(tmp_path / "a.npy", np.zeros(3))
    with pytest.raises(InputError, match="single .npy array"):
        import_keypoints(tmp_path / "a.npy")
    np.savez(tmp_path / "vp3d.npz", positions_2d={"S1": {}})
    with pytest.raises(InputError, match="unknown key"):
        import_keypoints(tmp_path / "vp3d.npz")
    np.savez(tmp_path / "obj.npz", **{"keypoints/a": np.array({"x": 1})})
    with pytest.raises(InputError, match="holds Python objects"):
        import_keypoints(tmp_path / "obj.npz")


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        import_keypoints(tmp_path / "nope.npz")


def test_poses_3d_frame_selects_the_field_and_round_trips(tmp_path):
    rng = np.random.default_rng(5)
    cam, world = rng.normal(size=(6, 17, 3)) + [0, 0, 5], rng.normal(size=(6, 17, 3))
    path = tmp_path / "cam.npz"
    np.savez(path, **{"poses_3d/a": cam, "poses_3d_world/a": world, "poses_3d_frame": np.array("camera")})
    motion = import_keypoints(path)
    np.testing.assert_allclose(motion.frames["joints_3d_camera"], cam, rtol=1e-6)
    np.testing.assert_allclose(motion.frames["joints_3d"], world, rtol=1e-6)
    export_keypoints(motion, tmp_path / "back.npz", poses_3d_frame="camera")
    back = import_keypoints(tmp_path / "back.npz")
    np.testing.assert_array_equal(back.frames["joints_3d_camera"], motion.frames["joints_3d_camera"])
    np.savez(tmp_path / "twice.npz", **{"poses_3d/a": cam, "poses_3d_camera/a": cam,
                                        "poses_3d_frame": np.array("camera")})
    with pytest.raises(InputError, match="joints_3d_camera twice"):
        import_keypoints(tmp_path / "twice.npz")
    np.savez(tmp_path / "bad.npz", **{"poses_3d/a": cam, "poses_3d_frame": np.array("image")})
    with pytest.raises(InputError, match="poses_3d_frame must be 'world' or 'camera'"):
        import_keypoints(tmp_path / "bad.npz")


# --- degenerate keypoints: far outside the image, behind the camera -----------------------

def test_keypoints_far_outside_the_image_are_repaired_as_missing(tmp_path):
    kp = keypoints(30)
    kp[10:13, skeleton.JOINT_INDEX["r_wrist"]] = [1e7, 5e6]      # a joint behind the camera, 3 frames
    kp[20, skeleton.JOINT_INDEX["l_ankle"]] = [500, -1001]       # just over one image height above
    kp[21, skeleton.JOINT_INDEX["l_ankle"]] = [1999, -999]       # within one image size: kept
    path = save(tmp_path / "far.npz", **{"keypoints/a": kp, "image_size": np.array([1000, 1000])})
    motion = import_keypoints(path)
    conf, joints = motion.frames["confidence"], motion.frames["joints_2d"]
    r_wrist, l_ankle = skeleton.JOINT_INDEX["r_wrist"], skeleton.JOINT_INDEX["l_ankle"]
    assert (conf[10:13, r_wrist] == 0).all() and conf[20, l_ankle] == 0 and conf[21, l_ankle] == 1
    assert motion.attrs["interpolated_keypoints"] == 4
    np.testing.assert_allclose(joints[11, r_wrist], 0.5 * (kp[9, r_wrist] + kp[13, r_wrist]), rtol=1e-5)
    np.testing.assert_allclose(joints[21, l_ankle], [1999, -999])
    assert np.abs(joints).max() < 2000


def test_long_runs_far_outside_the_image_name_the_sequence_joint_and_frames(tmp_path):
    kp = keypoints(40)
    kp[5:25, skeleton.JOINT_INDEX["r_wrist"]] = 1e7
    path = save(tmp_path / "behind.npz", **{"keypoints/clip": kp, "image_size": np.array([1920, 1080])})
    with pytest.raises(InputError) as e:
        import_keypoints(path)
    message = str(e.value)
    assert message.startswith(str(path)) and "\n" not in message
    assert ("keypoints/clip: r_wrist is missing for 20 frames from frame 5 (at most 10 are interpolated); 20 "
            "keypoint(s) lie more than 1 image size outside the 1920x1080 image and count as missing (first: "
            "frame 5, r_wrist at (1e+07, 1e+07); a joint behind the camera?)") in message


def test_coco_keypoints_far_outside_are_named_in_the_source_layout(tmp_path):
    kp = keypoints(12)
    kp[:, skeleton.COCO17_NAMES.index("l_wrist")] = -5e6
    path = save(tmp_path / "coco.npz", **{"keypoints/v": kp, "layout": np.array("coco17"),
                                          "image_size": np.array([1000, 1000])})
    with pytest.raises(InputError, match=r"l_wrist is missing in every frame; 12 keypoint\(s\) lie more than 1 image "
                                         r"size outside .* \(first: frame 0, l_wrist at \(-5e\+06, -5e\+06\)"):
        import_keypoints(path)


def test_camera_frame_poses_behind_the_camera_are_refused_beside_2d(tmp_path):
    cam = np.random.default_rng(2).normal(scale=0.3, size=(8, 17, 3)) + [0, 0, 4]
    cam[3:5, skeleton.JOINT_INDEX["head"], 2] = -0.5
    path = save(tmp_path / "gt.npz", **{"keypoints/a": keypoints(8), "poses_3d_camera/a": cam,
                                        "image_size": np.array([1000, 1000])})
    with pytest.raises(InputError, match=r"poses_3d_camera/a: joints at or behind the camera \(z <= 0\) in 2 "
                                         r"frame\(s\) from frame 3 \(first: head at z = -0.5 m\)"):
        import_keypoints(path)
    only_3d = save(tmp_path / "3d.npz", **{"poses_3d_camera/a": cam})  # no 2D to contradict: accepted
    assert import_keypoints(only_3d).frames["joints_3d_camera"].shape == (8, 17, 3)
