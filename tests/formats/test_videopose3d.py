"""VideoPose3D's Human3.6M and custom-video files, built small in exactly VideoPose3D's layout."""

import numpy as np
import pytest

from posetriplet import skeleton
from posetriplet.camera import default_intrinsics
from posetriplet.errors import InputError
from posetriplet.formats import importer
from posetriplet.formats.videopose3d import (H36M_CAMERA_IDS, H36M_EXTRINSICS, H36M_INTRINSICS, h36m_camera,
                                             import_custom, import_h36m_2d, import_h36m_3d)

H36M_META = {"layout_name": "h36m", "num_joints": 17,
             "keypoints_symmetry": [[4, 5, 6, 11, 12, 13], [1, 2, 3, 14, 15, 16]]}
COCO_META = {"layout_name": "coco", "num_joints": 17,
             "keypoints_symmetry": [[1, 3, 5, 7, 9, 11, 13, 15], [2, 4, 6, 8, 10, 12, 14, 16]]}


def standing_person_32(T=6):
    """A (T, 32, 3) Human3.6M-like person near the world origin, metres, Z up, walking along x."""
    rng = np.random.default_rng(0)
    base = np.zeros((32, 3))
    base[:, 2] = np.linspace(0.05, 1.75, 32)   # spread joints over the body height
    base[:, :2] = rng.normal(scale=0.15, size=(32, 2))
    steps = np.arange(T)[:, None, None] * np.array([0.02, 0.0, 0.0])
    return (base[None] + steps).astype(np.float32)


def qrot(q, v):
    """VideoPose3D's quaternion rotation (w, x, y, z), written independently of the importer."""
    w, u = q[0], np.asarray(q[1:])
    uv = np.cross(u, v)
    return v + 2 * (w * uv + np.cross(u, uv))


def vp3d_world_to_camera(x, orientation, position_mm):
    """VideoPose3D's world_to_camera: rotate (X - t) by the inverse orientation."""
    q_inv = np.array([orientation[0], -orientation[1], -orientation[2], -orientation[3]])
    return np.stack([qrot(q_inv, p) for p in (x - np.asarray(position_mm) / 1000.0).reshape(-1, 3)]).reshape(x.shape)


def save_3d(path, positions):
    np.savez_compressed(path, positions_3d=positions)
    return path


def save_2d(path, positions, metadata=H36M_META):
    if metadata is None:
        np.savez_compressed(path, positions_2d=positions)
    else:
        np.savez_compressed(path, positions_2d=positions, metadata=metadata)
    return path


def test_registry():
    assert importer("vp3d-h36m-2d") is import_h36m_2d
    assert importer("vp3d-h36m-3d") is import_h36m_3d
    assert importer("vp3d-custom") is import_custom


def test_camera_conversion_matches_videopose3d_convention():
    world = standing_person_32(3)
    for subject in ("S1", "S9"):
        for index in range(4):
            _, _, rotation, translation = h36m_camera(subject, index)
            orientation, position = H36M_EXTRINSICS[subject][index]
            ours = world @ rotation.T + translation
            np.testing.assert_allclose(ours, vp3d_world_to_camera(world, orientation, position), atol=1e-5)
            assert np.linalg.det(rotation) == pytest.approx(1.0)


def test_h36m_cameras_see_the_capture_area_upright():
    hip, head = np.array([0.0, 0.0, 0.9]), np.array([0.0, 0.0, 1.7])
    for subject in H36M_EXTRINSICS:
        for index in range(4):
            intr, size, rotation, translation = h36m_camera(subject, index)
            cam = np.stack([hip, head]) @ rotation.T + translation
            assert 3.0 < cam[0, 2] < 7.0                       # 3-7 m in front
            u, v = cam[:, :2].T / cam[:, 2] * intr[:2, None] + intr[2:, None]
            assert v[1] < v[0]                                 # head above hip in the image
            assert (0 < u).all() and (u < size[0]).all() and (0 < v).all() and (v < size[1]).all()


def test_import_3d_with_cameras(tmp_path):
    walk, sit = standing_person_32(6), standing_person_32(4) + np.float32([0.3, 0.2, 0.0])
    path = save_3d(tmp_path / "data_3d_h36m.npz", {"S1": {"Walking 1": walk}, "S9": {"Sitting": sit}})
    motion = import_h36m_3d(path)
    assert len(motion) == 8
    assert motion.names[:4] == [f"S1/Walking 1/{c}" for c in H36M_CAMERA_IDS]
    assert motion.sources[0] == "S1/Walking 1" and motion.fps == 50.0
    seq = motion.sequence("S9/Sitting/58860488")
    np.testing.assert_allclose(seq["joints_3d"], sit[:, list(skeleton.H36M32_TO_17)])
    orientation, position = H36M_EXTRINSICS["S9"][2]
    want_cam = vp3d_world_to_camera(sit[:, list(skeleton.H36M32_TO_17)].astype(np.float64), orientation, position)
    np.testing.assert_allclose(seq["joints_3d_camera"], want_cam, atol=1e-5)
    fx, fy, cx, cy, w, h = H36M_INTRINSICS["58860488"]
    np.testing.assert_allclose(seq["joints_2d"][..., 0], want_cam[..., 0] / want_cam[..., 2] * fx + cx, rtol=1e-5)
    np.testing.assert_array_equal(seq["camera_image_size"], [w, h])
    world_only = import_h36m_3d(path, cameras=False, subjects="S9")
    assert world_only.names == ["S9/Sitting"] and "joints_3d_camera" not in world_only.frames


def test_import_2d_matches_3d_names_and_cameras(tmp_path):
    rng = np.random.default_rng(2)
    views = [rng.uniform(0, 1000, size=(10 + i, 17, 2)).astype(np.float32) for i in range(4)]
    path = save_2d(tmp_path / "data_2d_h36m_cpn.npz", {"S11": {"Walking": views}})
    motion = import_h36m_2d(path)
    assert motion.names == [f"S11/Walking/{c}" for c in H36M_CAMERA_IDS]
    assert motion.lengths.tolist() == [10, 11, 12, 13]
    for i in range(4):
        np.testing.assert_array_equal(motion.split("joints_2d")[i], views[i])
        intr, size, rotation, translation = h36m_camera("S11", i)
        np.testing.assert_allclose(motion.sequences["camera_intrinsics"][i], intr)
        np.testing.assert_allclose(motion.sequences["camera_rotation"][i], rotation)
    assert motion.sequences["camera_image_size"][0].tolist() == [1000, 1002]
    assert (motion.frames["confidence"] == 1).all()


def test_ground_truth_2d_file_without_layout_name(tmp_path):
    gt_meta = {"num_joints": 17, "keypoints_symmetry": H36M_META["keypoints_symmetry"]}
    views = [np.full((3, 17, 2), 500.0, dtype=np.float32)] * 4
    motion = import_h36m_2d(save_2d(tmp_path / "data_2d_h36m_gt.npz", {"S1": {"Eating": views}}, gt_meta))
    assert motion.attrs["layout"] == "h36m17"


def test_coco_detections_are_mapped(tmp_path):
    coco = np.random.default_rng(0).uniform(0, 1000, size=(5, 17, 2)).astype(np.float32)
    path = save_2d(tmp_path / "data_2d_h36m_detectron_pt_coco.npz", {"S1": {"Walking": [coco] * 4}}, COCO_META)
    motion = import_h36m_2d(path)
    want, _ = skeleton.coco17_to_h36m17(coco.astype(np.float64))
    np.testing.assert_allclose(motion.split("joints_2d")[0], want, rtol=1e-6)


def test_custom_video_file(tmp_path):
    coco = np.random.default_rng(0).uniform(0, 600, size=(8, 17, 2)).astype(np.float32)
    coco[3] = np.nan  # a frame without detection (VideoPose3D would have interpolated it)
    meta = dict(COCO_META, video_metadata={"clip.mp4": {"w": 1920, "h": 1080}})
    path = tmp_path / "data_2d_custom_myvideos.npz"
    np.savez_compressed(path, positions_2d={"clip.mp4": {"custom": [coco]}}, metadata=meta)
    motion = import_custom(path, fps=25.0)
    assert motion.names == ["clip.mp4"] and motion.fps == 25.0
    np.testing.assert_allclose(motion.sequences["camera_intrinsics"][0], default_intrinsics((1920, 1080)))
    j2d, conf = motion.frames["joints_2d"], motion.frames["confidence"]
    assert (conf[3] == 0).all() and (np.delete(conf, 3, axis=0) == 1).all()
    want, _ = skeleton.coco17_to_h36m17(coco.astype(np.float64))
    np.testing.assert_allclose(j2d[3], 0.5 * (want[2] + want[4]), rtol=1e-5)
    assert motion.attrs["interpolated_keypoints"] == 17


def test_subject_selection(tmp_path):
    views = [np.full((3, 17, 2), 500.0, dtype=np.float32)] * 4
    path = save_2d(tmp_path / "d.npz", {"S1": {"A": views}, "S9": {"A": views}, "S11": {"B": views}})
    assert {n.split("/")[0] for n in import_h36m_2d(path, subjects="S9,S11").names} == {"S9", "S11"}
    with pytest.raises(InputError, match="subject.s. S5 not in the file"):
        import_h36m_2d(path, subjects=["S5"])


def views_of(T=3, joints=17):
    return [np.full((T, joints, 2), 500.0, dtype=np.float32)] * 4


@pytest.mark.parametrize("positions, metadata, message", [
    ({"S2": {"A": views_of()}}, H36M_META, "subject 'S2' has no public Human3.6M calibration"),
    ({"S1": {"A": views_of(joints=16)}}, H36M_META, r"positions_2d\['S1'\]\['A'\]\[0\] has 16 joints"),
    ({"S1": {"A": views_of(T=0)}}, H36M_META, "zero-length"),
    ({"S1": {"A": views_of()}}, dict(H36M_META, layout_name="mpii"), "unknown layout 'mpii'"),
    ({"S1": {"A": views_of()}}, dict(H36M_META, num_joints=16), "metadata says 16 joints"),
    ({"S1": {"A": views_of()}}, dict(H36M_META, keypoints_symmetry=[[1, 2], [3, 4]]), "does not match"),
    ({"S1": {"A": views_of() + views_of()}}, H36M_META, "list of 1-4 per-camera arrays"),
    ({"S1": ["not", "a", "dict"]}, H36M_META, "is not a dict of actions"),
    ({}, H36M_META, "no sequences"),
])
def test_bad_h36m_2d_files(tmp_path, positions, metadata, message):
    path = save_2d(tmp_path / "bad.npz", positions, metadata)
    with pytest.raises(InputError, match=message) as info:
        import_h36m_2d(path)
    assert str(info.value).startswith(str(path)) and "\n" not in str(info.value)


def test_nan_detections_are_repaired_or_rejected(tmp_path):
    views = [np.full((30, 17, 2), 500.0, dtype=np.float32) for _ in range(4)]
    views[1][10:12, 5] = np.nan
    motion = import_h36m_2d(save_2d(tmp_path / "ok.npz", {"S1": {"A": views}}))
    assert motion.attrs["interpolated_keypoints"] == 2
    views[2][:, :] = np.nan
    with pytest.raises(InputError, match=r"\[2\]: every keypoint is missing"):
        import_h36m_2d(save_2d(tmp_path / "bad.npz", {"S1": {"A": views}}))


def test_detections_far_outside_the_image_count_as_missing(tmp_path):
    views = [np.full((30, 17, 2), 500.0, dtype=np.float32) for _ in range(4)]
    views[0][4:6, 13] = 2001.0  # camera 54138969 is 1000x1002: more than one width to the right
    views[0][7, 13] = 1999.0    # within one image size: a joint just out of frame, kept
    motion = import_h36m_2d(save_2d(tmp_path / "far.npz", {"S1": {"A": views}}))
    conf = motion.sequence("S1/A/54138969")["confidence"]
    assert (conf[4:6, 13] == 0).all() and conf[7, 13] == 1 and motion.attrs["interpolated_keypoints"] == 2
    coco = np.full((10, 17, 2), 300.0, dtype=np.float32)
    coco[:, 0] = [1e7, 300.0]  # the nose, in every frame
    meta = dict(COCO_META, video_metadata={"v": {"w": 640, "h": 480}})
    path = tmp_path / "data_2d_custom_far.npz"
    np.savez_compressed(path, positions_2d={"v": {"custom": [coco]}}, metadata=meta)
    with pytest.raises(InputError, match=r"neck_nose is missing in every frame; 10 keypoint\(s\) lie more than 1 "
                                         r"image size outside the 640x480 image"):
        import_custom(path)


@pytest.mark.parametrize("positions, message", [
    ({"S1": {"A": np.zeros((4, 25, 3), np.float32)}}, "has 25 joints, expected 32"),
    ({"S1": {"A": np.full((4, 32, 3), 1500.0, np.float32)}}, "millimetres"),
    ({"S1": {"A": np.full((4, 32, 3), np.nan, np.float32)}}, "NaN"),
    ({"S3": {"A": np.zeros((4, 32, 3), np.float32)}}, "subject 'S3' has no public"),
])
def test_bad_h36m_3d_files(tmp_path, positions, message):
    with pytest.raises(InputError, match=message):
        import_h36m_3d(save_3d(tmp_path / "bad.npz", positions))


def test_custom_needs_video_metadata(tmp_path):
    path = tmp_path / "c.npz"
    np.savez_compressed(path, positions_2d={"v": {"custom": [np.zeros((3, 17, 2))]}}, metadata=COCO_META)
    with pytest.raises(InputError, match="no video_metadata"):
        import_custom(path)
    np.savez_compressed(path, positions_2d={"v": {"custom": [np.zeros((3, 17, 2))]}},
                        metadata=dict(COCO_META, video_metadata={"other": {"w": 1, "h": 1}}))
    with pytest.raises(InputError, match="video 'v' has no resolution"):
        import_custom(path)
    np.savez_compressed(path, positions_2d={"v": {"wild": []}},
                        metadata=dict(COCO_META, video_metadata={"v": {"w": 1, "h": 1}}))
    with pytest.raises(InputError, match="no 'custom' entry"):
        import_custom(path)


def test_a_plain_npz_is_not_a_videopose3d_file(tmp_path):
    np.savez(tmp_path / "plain.npz", **{"keypoints/a": np.zeros((3, 17, 2))})
    with pytest.raises(InputError, match="no 'positions_2d' key: not a VideoPose3D file"):
        import_h36m_2d(tmp_path / "plain.npz")
    np.savez(tmp_path / "arr.npz", positions_3d=np.zeros((3, 32, 3)))
    with pytest.raises(InputError, match="expected VideoPose3D's nested dict"):
        import_h36m_3d(tmp_path / "arr.npz")
