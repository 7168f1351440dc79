"""BVH import: forward kinematics in any channel order, units, axes, frame rate, skeleton
conventions and bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from mocap_samples import LAFAN_END_SITES, LAFAN_JOINTS, bvh_text, channel_count, random_motion
from scipy.spatial.transform import Rotation

from posetriplet import skeleton
from posetriplet.errors import InputError
from posetriplet.formats import load_motion
from posetriplet.formats.bvh import bvh_forward_kinematics, import_bvh, read_bvh

IDX = skeleton.JOINT_INDEX
Y_UP = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])  # file (x, y, z) -> world (x, -z, y)


def independent_fk(bvh):
    """A second forward kinematics written from the BVH definition with scipy: intrinsic
    Euler angles in channel order, 4x4 transforms T(offset or position channels) R."""
    T = len(bvh.motion)
    world = [None] * len(bvh.names)
    out = np.zeros((T, len(bvh.names), 3))
    column = 0
    for j, chans in enumerate(bvh.channels):
        values = bvh.motion[:, column:column + len(chans)]
        column += len(chans)
        local = np.tile(np.eye(4), (T, 1, 1))
        local[:, :3, 3] = bvh.offsets[j]
        rot_cols = [k for k, c in enumerate(chans) if c.endswith("rotation")]
        if rot_cols:
            seq = "".join(chans[k][0].upper() for k in rot_cols)
            local[:, :3, :3] = Rotation.from_euler(seq, values[:, rot_cols], degrees=True).as_matrix()
        for k, c in enumerate(chans):
            if c.endswith("position"):
                local[:, "XYZ".index(c[0].upper()), 3] = values[:, k]
        p = bvh.parents[j]
        world[j] = local if p < 0 else world[p] @ local
        out[:, j] = world[j][:, :3, 3]
    return out


def shuffled_channels(seed):
    """LAFAN joints with random channel orders: permutations, a two-channel joint, a
    one-channel joint, positions on a non-root joint and rotation-before-position at the root."""
    rng = np.random.default_rng(seed)
    joints = []
    for i, (name, parent, offset, _) in enumerate(LAFAN_JOINTS):
        rotations = [f"{a}rotation" for a in rng.permutation(list("XYZ"))]
        if parent is None:
            channels = rotations + ["Xposition", "Zposition", "Yposition"]
        elif name == "LeftLeg":
            channels = rotations[:1]
        elif name == "RightLeg":
            channels = rotations[:2]
        elif name == "Spine1":
            channels = ["Yposition", "Xposition", "Zposition"] + rotations
        else:
            channels = rotations
        joints.append((name, parent, offset, " ".join(channels)))
    return joints


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_forward_kinematics_matches_an_independent_one_in_any_channel_order(tmp_path, seed):
    joints = shuffled_channels(seed)
    path = tmp_path / "m.bvh"
    path.write_text(bvh_text(joints, random_motion(joints, frames=7, seed=seed)))
    bvh = read_bvh(path)
    positions, rotations = bvh_forward_kinematics(bvh)
    np.testing.assert_allclose(positions, independent_fk(bvh), atol=1e-9)
    np.testing.assert_allclose(rotations @ rotations.transpose(0, 1, 3, 2), np.broadcast_to(np.eye(3), rotations.shape),
                               atol=1e-9)


def test_a_hand_computed_pose_in_world_metres(write_bvh_file):
    """Hips at (0, 95, 0) cm yawed +90 degrees about Y; the left thigh swung 90 degrees
    forward (about X) in a Yrotation-Xrotation-Zrotation joint."""
    joints = [(n, p, o, "Yrotation Xrotation Zrotation" if n == "LeftUpLeg" else c) for n, p, o, c in LAFAN_JOINTS]
    motion = np.zeros((1, sum(len(c.split()) for *_, c in joints)))
    motion[0, :6] = [0, 0.95, 0, 0, 90, 0]  # Xpos Ypos Zpos Zrot Yrot Xrot of Hips
    motion[0, 6:9] = [0, -90, 0]  # LeftUpLeg: Y 0, X -90 (knee forward, +Z), Z 0
    m = import_bvh(write_bvh_file("pose.bvh", joints, motion, scale=100.0))
    world = m.frames["joints_3d"][0]
    # Hips yaw +90 about Y turns file +X (left) into -Z; the leg then points along +Z (file),
    # which the yaw turns into +X: the knee is 0.42 m along file +X from the hip
    hip_file = np.array([0, 0.95, 0])
    l_hip_file = hip_file + [0, -0.05, -0.1]
    l_knee_file = l_hip_file + [0.42, 0, 0]
    l_ankle_file = l_knee_file + [0.42, 0, 0]
    for name, file_point in (("hip", hip_file), ("l_hip", l_hip_file), ("l_knee", l_knee_file),
                             ("l_ankle", l_ankle_file)):
        np.testing.assert_allclose(world[IDX[name]], Y_UP @ file_point, atol=1e-5, err_msg=name)
    # world Z is up: the straight right leg hangs below its hip
    np.testing.assert_allclose(world[IDX["r_ankle"]], Y_UP @ (hip_file + [0, -0.89, 0.1]), atol=1e-5)
    assert m.attrs["units"] == "cm" and m.attrs["units_detected"]


@pytest.mark.parametrize("unit, scale", [("cm", 100.0), ("m", 1.0), ("in", 1 / 0.0254), ("mm", 1000.0)])
def test_units_are_detected_and_give_the_same_metres(write_bvh_file, unit, scale):
    motion = random_motion(LAFAN_JOINTS, frames=4, seed=3)
    reference = import_bvh(write_bvh_file("m.bvh", motion=motion, scale=1.0), units="m").frames["joints_3d"]
    m = import_bvh(write_bvh_file(f"{unit}.bvh", motion=motion, scale=scale))
    assert m.attrs["units"] == unit and m.attrs["units_detected"]
    np.testing.assert_allclose(m.frames["joints_3d"], reference, atol=2e-5)
    given = import_bvh(write_bvh_file(f"{unit}.bvh", motion=motion, scale=scale), units=unit)
    assert not given.attrs["units_detected"]
    np.testing.assert_allclose(given.frames["joints_3d"], reference, atol=2e-5)


def test_wrong_units_and_unsizable_skeletons_are_refused(write_bvh_file):
    path = write_bvh_file("cm.bvh", scale=100.0)
    with pytest.raises(InputError, match=r"in metres the skeleton measures 158 m .* wrong --units"):
        import_bvh(path, units="m")
    with pytest.raises(InputError, match="unknown units 'feet'"):
        import_bvh(path, units="feet")
    with pytest.raises(InputError, match="cannot tell the units: the skeleton measures 0.00158 file units"):
        import_bvh(write_bvh_file("tiny.bvh", scale=1e-3))


def test_y_up_becomes_z_up_and_z_up_files_keep_their_axes(write_bvh_file):
    motion = np.zeros((2, channel_count(LAFAN_JOINTS)))
    motion[:, 1] = 0.95
    m = import_bvh(write_bvh_file("rest.bvh", motion=motion, scale=100.0))
    w = m.frames["joints_3d"][0]
    assert w[IDX["head"], 2] > w[IDX["thorax"], 2] > w[IDX["hip"], 2] > w[IDX["l_knee"], 2] > w[IDX["l_ankle"], 2]
    np.testing.assert_allclose(w[IDX["hip"]], [0, 0, 0.95], atol=1e-6)
    assert w[IDX["l_hip"], 0] == pytest.approx(0.1)  # x stays x
    z_up = import_bvh(write_bvh_file("rest.bvh", motion=motion, scale=100.0), up="z")
    np.testing.assert_allclose(z_up.frames["joints_3d"], m.frames["joints_3d"] @ Y_UP, atol=1e-6)
    with pytest.raises(InputError, match="unknown up axis 'x'"):
        import_bvh(write_bvh_file("rest.bvh", motion=motion), up="x")


@pytest.mark.parametrize("frame_time, fps", [(1 / 30, 30.0), (1 / 120, 120.0), (0.04, 25.0), (0.0123, 1 / 0.0123)])
def test_frame_rate_comes_from_frame_time(write_bvh_file, frame_time, fps):
    m = import_bvh(write_bvh_file(frame_time=frame_time, scale=100.0))
    assert m.fps == pytest.approx(fps) and m.sequences["fps"][0] == pytest.approx(fps)


def test_resample(write_bvh_file):
    path = write_bvh_file(motion=random_motion(LAFAN_JOINTS, frames=13), frame_time=1 / 120, scale=100.0)
    m = import_bvh(path, resample=30.0)
    assert m.fps == 30.0 and m.lengths.tolist() == [4] and m.attrs["resampled_to"] == 30.0
    full = import_bvh(path).frames["joints_3d"]
    np.testing.assert_allclose(m.frames["joints_3d"], full[::4], atol=1e-6)


def test_round_trip_through_the_project_exporter(tmp_path, humanoid):
    mujoco = pytest.importorskip("mujoco")
    from posetriplet.formats.bvh import write_bvh

    rng = np.random.default_rng(4)
    T = 6
    qpos = np.repeat(humanoid.standing_qpos()[None], T, 0)
    qpos[:, 7:] = rng.uniform(*humanoid.hinge_range.T, size=(T, humanoid.nq - 7)) * 0.5
    q = rng.normal(size=(T, 4))
    qpos[:, 3:7] = q / np.linalg.norm(q, axis=1, keepdims=True)
    qpos[:, 0] = np.linspace(0, 1, T)
    path = write_bvh(tmp_path / "sim.bvh", humanoid.model, qpos, fps=25.0)
    m = load_motion(path)
    assert m.attrs["skeleton_convention"] == "posetriplet" and m.fps == 25.0 and m.attrs["units"] == "cm"
    data = mujoco.MjData(humanoid.model)
    truth = []
    for row in qpos:
        data.qpos[:] = row
        mujoco.mj_kinematics(humanoid.model, data)
        truth.append(data.site_xpos[humanoid.site_ids].copy())
    error = np.linalg.norm(m.frames["joints_3d"] - np.array(truth), axis=-1)
    exact = [j for j in range(17) if j != IDX["neck_nose"]]
    assert error[:, exact].max() < 1e-5
    # the exporter writes no neck point: the midpoint of thorax and head top stands in
    assert error[:, IDX["neck_nose"]].max() < 0.05


# --- conventions ------------------------------------------------------------------------

def test_lafan1_zero_end_sites_fall_back_to_extending_the_head(write_bvh_file):
    zero_ends = {k: (0, 0, 0) for k in LAFAN_END_SITES}
    motion = np.zeros((1, channel_count(LAFAN_JOINTS)))
    motion[0, 1] = 0.95
    m = import_bvh(write_bvh_file("lafan.bvh", motion=motion, end_sites=zero_ends, scale=100.0))
    assert m.attrs["skeleton_convention"] == "lafan1-mixamo"
    assert m.attrs["joint_map"]["head"] == "Head extended by its own bone"
    assert m.attrs["joint_map"]["spine"] == "mean(Spine1, Spine2)"
    w = m.frames["joints_3d"][0]
    assert w[IDX["head"], 2] == pytest.approx(0.95 + 0.49 + 0.1 + 0.1, abs=1e-5)  # Head + its own 0.1 m offset
    with_ends = import_bvh(write_bvh_file("ends.bvh", motion=motion, scale=100.0))
    assert with_ends.frames["joints_3d"][0, IDX["head"], 2] == pytest.approx(0.95 + 0.59 + 0.15, abs=1e-5)


def renamed(mapping):
    return {name: mapping(name) for name, *_ in LAFAN_JOINTS}


def test_mixamo_names_with_a_namespace(write_bvh_file):
    m = import_bvh(write_bvh_file("mixamo.bvh", rename=renamed(lambda n: f"mixamorig:{n}"), scale=100.0))
    reference = import_bvh(write_bvh_file("plain.bvh", scale=100.0))
    assert m.attrs["skeleton_convention"] == "lafan1-mixamo"
    np.testing.assert_allclose(m.frames["joints_3d"], reference.frames["joints_3d"])


RIGIFY = {"Hips": "DEF-spine", "Spine": "DEF-spine.001", "Spine1": "DEF-spine.002", "Spine2": "DEF-spine.003",
          "Neck": "DEF-spine.004", "Head": "DEF-spine.006"}
for side, s in (("Left", "L"), ("Right", "R")):
    RIGIFY.update({f"{side}UpLeg": f"DEF-thigh.{s}", f"{side}Leg": f"DEF-shin.{s}", f"{side}Foot": f"DEF-foot.{s}",
                   f"{side}Toe": f"DEF-toe.{s}", f"{side}Shoulder": f"DEF-shoulder.{s}",
                   f"{side}Arm": f"DEF-upper_arm.{s}", f"{side}ForeArm": f"DEF-forearm.{s}",
                   f"{side}Hand": f"DEF-hand.{s}"})


def test_rigify_names(write_bvh_file):
    m = import_bvh(write_bvh_file("rigify.bvh", rename=RIGIFY, scale=100.0))
    plain = import_bvh(write_bvh_file("plain.bvh", scale=100.0))
    assert m.attrs["skeleton_convention"] == "rigify"
    assert m.attrs["joint_map"]["thorax"] == "DEF-spine.004"
    assert m.attrs["joint_map"]["head"] == "end site of DEF-spine.006"
    same = [IDX[j] for j in skeleton.JOINT_NAMES if j != "spine"]
    np.testing.assert_allclose(m.frames["joints_3d"][:, same], plain.frames["joints_3d"][:, same], atol=1e-6)
    # Rigify's spine is DEF-spine.002 (Spine1 here), not the Spine1-Spine2 midpoint
    np.testing.assert_allclose(m.frames["joints_3d"][:, IDX["spine"]], plain.frames["joints_3d"][:, IDX["spine"]],
                               atol=0.07)


def test_unknown_skeleton_names_the_joints_it_cannot_find(write_bvh_file):
    odd = write_bvh_file("odd.bvh", rename={"LeftUpLeg": "LThigh", "RightUpLeg": "RThigh", "Neck": "Collar"})
    with pytest.raises(InputError) as e:
        import_bvh(odd)
    message = str(e.value)
    assert "\n" not in message and "odd.bvh" in message
    assert "closest convention 'lafan1-mixamo' finds no r_hip (RightUpLeg), l_hip (LeftUpLeg), thorax (Neck)" in message
    assert "--joint-map" in message


@pytest.mark.parametrize("suffix", [".json", ".yaml"])
def test_a_joint_map_completes_an_unknown_skeleton(write_bvh_file, tmp_path, suffix):
    odd = write_bvh_file("odd.bvh", rename={"LeftUpLeg": "LThigh", "RightUpLeg": "RThigh", "Neck": "Collar"},
                         scale=100.0)
    table = {"r_hip": "RThigh", "l_hip": "LThigh", "thorax": ["LeftArm", "RightArm"]}
    path = tmp_path / f"map{suffix}"
    path.write_text(json.dumps(table) if suffix == ".json" else
                    "r_hip: RThigh\nl_hip: LThigh\nthorax: [LeftArm, RightArm]\n")
    m = import_bvh(odd, joint_map=path)
    assert m.attrs["skeleton_convention"] == "lafan1-mixamo + joint map"
    assert m.attrs["joint_map"]["thorax"] == "mean(LeftArm, RightArm)"
    plain = import_bvh(write_bvh_file("plain.bvh", scale=100.0)).frames["joints_3d"]
    w = m.frames["joints_3d"]
    np.testing.assert_allclose(w[:, IDX["l_hip"]], plain[:, IDX["l_hip"]], atol=1e-6)
    np.testing.assert_allclose(w[:, IDX["thorax"]], 0.5 * (plain[:, IDX["l_shoulder"]] + plain[:, IDX["r_shoulder"]]),
                               atol=1e-6)


def test_a_complete_joint_map_needs_no_convention(write_bvh_file, tmp_path):
    names = {j: f"J{i}" for i, j in enumerate(skeleton.JOINT_NAMES)}
    lafan = {"hip": "Hips", "r_hip": "RightUpLeg", "r_knee": "RightLeg", "r_ankle": "RightFoot", "l_hip": "LeftUpLeg",
             "l_knee": "LeftLeg", "l_ankle": "LeftFoot", "spine": "Spine1", "thorax": "Neck", "neck_nose": "Head",
             "l_shoulder": "LeftArm", "l_elbow": "LeftForeArm", "l_wrist": "LeftHand", "r_shoulder": "RightArm",
             "r_elbow": "RightForeArm", "r_wrist": "RightHand"}
    rename = {v: names[k] for k, v in lafan.items()}
    path = write_bvh_file("anon.bvh", rename=rename, scale=100.0)
    table = {k: names[k] for k in lafan} | {"head": {"end_site": names["neck_nose"]}}
    (tmp_path / "all.json").write_text(json.dumps(table))
    m = import_bvh(path, joint_map=tmp_path / "all.json")
    assert m.attrs["skeleton_convention"] == "joint map"
    plain = import_bvh(write_bvh_file("plain.bvh", scale=100.0)).frames["joints_3d"]
    np.testing.assert_allclose(m.frames["joints_3d"][:, IDX["head"]], plain[:, IDX["head"]], atol=1e-6)


@pytest.mark.parametrize("content, problem", [
    ('{"hip": "Pelvis"}', "joint map hip -> Pelvis: 'Pelvis' is not a joint of the skeleton (joints: Hips, LeftUpLeg"),
    ('{"hips": "Hips"}', "'hips' is not an H36M joint (did you mean 'hip'?)"),
    ('{"hip": 3}', "hip: 3 is not a joint: give a joint name"),
    ('{"head": {"end_site": "Spine"}}', "joint map head -> end site of Spine: 'Spine' has no end site"),
    ('[1, 2]', "a joint map is a mapping"),
    ('{"hip": "Hips"', "unreadable joint map"),
])
def test_bad_joint_maps(write_bvh_file, tmp_path, content, problem):
    (tmp_path / "map.json").write_text(content)
    with pytest.raises(InputError) as e:
        import_bvh(write_bvh_file(scale=100.0), joint_map=tmp_path / "map.json")
    assert problem in str(e.value) and "\n" not in str(e.value)


# --- bad files ---------------------------------------------------------------------------

GOOD = bvh_text(LAFAN_JOINTS, random_motion(LAFAN_JOINTS, frames=3), scale=100.0)


def corrupt(old, new, count=1):
    assert old in GOOD
    return GOOD.replace(old, new, count)


def line_of(text, needle):
    return text.splitlines().index(next(line for line in text.splitlines() if needle in line)) + 1


@pytest.mark.parametrize("text, problem", [
    ("", "not a BVH file (it does not start with HIERARCHY)"),
    ("MOTION\nFrames: 1\n", "not a BVH file"),
    (GOOD.split("MOTION")[0], "no MOTION section (truncated file?)"),
    (GOOD.rsplit("\n", 3)[0] + "\n", "MOTION declares 3 frames but holds 1 lines of values (truncated file?)"),
    (GOOD + "0 " * 69 + "\n", "MOTION declares 3 frames but holds 4 lines of values"),
    (corrupt("CHANNELS 3 Zrotation Yrotation Xrotation\n\t\tJOINT LeftLeg",
             "CHANNELS 3 Zrotation Yrotation\n\t\tJOINT LeftLeg"), "CHANNELS 3 lists 2 channel(s)"),
    (corrupt("CHANNELS 3 Zrotation Yrotation Xrotation", "CHANNELS 2 Zrotation Yrotation Xrotation"),
     "CHANNELS 2 lists more than 2 channels"),
    (corrupt("CHANNELS 3 Zrotation Yrotation Xrotation", "CHANNELS 3 Zrotation Yrotation Wrotation"),
     "unknown channel 'Wrotation'"),
    (corrupt("OFFSET 0.000000 -42.000000 0.000000", "OFFSET 0.000000 -42.000000"), "OFFSET needs 3 numbers"),
    (corrupt("Frames: 3", "Frames: three"), "expected 'Frames: <count>'"),
    (corrupt("Frame Time: 0.033333", "Frame Time: 0"), "expected 'Frame Time: <seconds>' with a positive time"),
    (corrupt("\t}\n}\nMOTION", "\t}\nMOTION"), "the hierarchy is not closed"),
    (corrupt("JOINT Spine1", "JOINT Spine"), "joint name 'Spine' appears twice"),
])
def test_bad_bvh_files_give_one_line_errors(tmp_path, text, problem):
    path = tmp_path / "bad.bvh"
    path.write_text(text)
    with pytest.raises(InputError) as e:
        import_bvh(path)
    message = str(e.value)
    assert message.startswith(str(path)) and problem in message and "\n" not in message, message


def test_motion_errors_name_the_line(tmp_path):
    lines = GOOD.splitlines()
    first_row = line_of(GOOD, "Frame Time") + 1
    short = lines.copy()
    short[first_row] = " ".join(short[first_row].split()[:-1])
    path = tmp_path / "short.bvh"
    path.write_text("\n".join(short) + "\n")
    with pytest.raises(InputError, match=rf"line {first_row + 1}: 68 values, the hierarchy has 69 channels"):
        import_bvh(path)
    word = lines.copy()
    word[first_row - 1] = " ".join(v if k != 4 else "abc" for k, v in enumerate(word[first_row - 1].split()))
    path.write_text("\n".join(word) + "\n")
    with pytest.raises(InputError, match=rf"line {first_row}: 'abc' is not a number"):
        import_bvh(path)
    nan = lines.copy()
    nan[first_row] = " ".join(v if k != 2 else "nan" for k, v in enumerate(nan[first_row].split()))
    path.write_text("\n".join(nan) + "\n")
    with pytest.raises(InputError, match=rf"line {first_row + 1}: NaN or inf value"):
        import_bvh(path)


def test_missing_files_and_folders(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        import_bvh(tmp_path / "none.bvh")
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="a folder with no .bvh files"):
        import_bvh(tmp_path / "empty")


def test_a_folder_becomes_one_sequence_per_file(write_bvh_file, tmp_path):
    write_bvh_file("clips/a.bvh", scale=100.0)
    write_bvh_file("clips/sub/b.bvh", motion=random_motion(LAFAN_JOINTS, frames=3), frame_time=1 / 60, scale=100.0)
    m = import_bvh(tmp_path / "clips")
    assert m.names == ["a", "sub/b"] and m.lengths.tolist() == [5, 3]
    assert m.fps is None and m.sequences["fps"].tolist() == [30.0, 60.0]
    assert set(m.attrs["files"]) == {"a", "sub/b"} and m.attrs["files"]["a"]["units"] == "cm"


# --- the documentation -------------------------------------------------------------------

DOCS = Path(__file__).resolve().parents[2] / "docs" / "formats.md"


def test_the_documented_convention_table_is_the_code():
    from posetriplet.formats.joint_map import describe_conventions

    assert describe_conventions() in DOCS.read_text()


def test_the_documented_joint_map_example_works(write_bvh_file, tmp_path):
    text = DOCS.read_text()
    example = text.split("```yaml\n", 1)[1].split("```", 1)[0]
    (tmp_path / "map.yaml").write_text(example)
    odd = write_bvh_file("odd.bvh", rename={"LeftUpLeg": "LThigh", "RightUpLeg": "RThigh", "Neck": "Collar"},
                         scale=100.0)
    m = import_bvh(odd, joint_map=tmp_path / "map.yaml")
    assert m.attrs["joint_map"]["head"] == "Head extended by its own bone"
    assert m.attrs["joint_map"]["l_hip"] == "LThigh"
