"""ASF/AMC import: a hand-computed pose, an independent forward kinematics, units, frame
rate, finding the skeleton, and bad input."""

from __future__ import annotations

import numpy as np
import pytest
from mocap_samples import CMU_BONES, INCH, LAFAN_JOINTS, amc_text, asf_text, bvh_text, random_motion
from scipy.spatial.transform import Rotation

from posetriplet import skeleton
from posetriplet.errors import InputError
from posetriplet.formats import load_motion
from posetriplet.formats.asf_amc import import_asf_amc
from posetriplet.formats.bvh import import_bvh

IDX = skeleton.JOINT_INDEX
Y_UP = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])
STANDING = 1.0 / INCH * 0.45  # 1 m in CMU units (inches times 0.45)


def world(points_file_metres):
    return np.asarray(points_file_metres, dtype=float) @ Y_UP.T


def test_a_hand_computed_pose(write_asf_amc):
    """Frame 1: both thighs rx = 90 degrees, but the left thigh's axis is ``90 0 90 XYZ``
    (x turns to y: the rotation is about +Y, which leaves the thigh hanging) and the right's
    ``90 0 90 ZYX`` (x turns to z: about +Z, the thigh swings out to +X). Frame 2: the left
    upper arm, axis ``0 0 -90`` so its x is -Y, rx = 90 swings it forward (+Z). Frame 3: root
    rx = ry = 90 in order RX RY: the back points along +X."""
    amc = write_asf_amc([{"lfemur": [90, 0, 0], "rfemur": [90, 0, 0]}, {"lhumerus": [90, 0, 0]},
                         {"root": [0, STANDING, 0, 90, 90, 0]}])
    m = import_asf_amc(amc)
    assert m.attrs["skeleton_convention"] == "cmu-asf" and m.attrs["units"] == "in"
    w = m.frames["joints_3d"]
    expected_1 = {"hip": (0, 1, 0), "l_hip": (0.1, 1, 0), "l_knee": (0.1, 0.6, 0), "l_ankle": (0.1, 0.2, 0),
                  "r_hip": (-0.1, 1, 0), "r_knee": (0.3, 1, 0), "r_ankle": (0.7, 1, 0), "spine": (0, 1.15, 0),
                  "thorax": (0, 1.3, 0), "neck_nose": (0, 1.4, 0), "head": (0, 1.52, 0),
                  "l_shoulder": (0.15, 1.3, 0), "l_elbow": (0.45, 1.3, 0), "l_wrist": (0.7, 1.3, 0),
                  "r_shoulder": (-0.15, 1.3, 0), "r_elbow": (-0.45, 1.3, 0), "r_wrist": (-0.7, 1.3, 0)}
    for name, point in expected_1.items():
        np.testing.assert_allclose(w[0, IDX[name]], world(point), atol=1e-6, err_msg=name)
    np.testing.assert_allclose(w[1, IDX["l_elbow"]], world((0.15, 1.3, 0.3)), atol=1e-6)
    np.testing.assert_allclose(w[1, IDX["l_wrist"]], world((0.15, 1.3, 0.55)), atol=1e-6)
    np.testing.assert_allclose(w[2, IDX["thorax"]], world((0.3, 1, 0)), atol=1e-6)
    np.testing.assert_allclose(w[2, IDX["l_hip"]], world((0, 1, -0.1)), atol=1e-6)


def independent_fk(bones, root, values, root_order="TX TY TZ RX RY RZ"):
    """Bone ends (metres, file axes) from the Acclaim definition with scipy rotations:
    ``G = G_parent C M C^-1``, orders applied as written (scipy's extrinsic lower-case)."""
    order = root_order.split()
    rot = "".join(c[1].lower() for c in order if c[0] == "R")
    angles = [root[order.index(f"R{a.upper()}")] for a in rot]
    global_rot = {"root": Rotation.from_euler(rot, angles, degrees=True)}
    ends = {"root": np.array([root[order.index(t)] for t in ("TX", "TY", "TZ")]) * INCH / 0.45}
    for name, parent, direction, length, axis, dof in bones:
        *axis_angles, axis_order = axis.split()
        by_axis = dict(zip("xyz", map(float, axis_angles)))
        frame = Rotation.from_euler(axis_order.lower(), [by_axis[a] for a in axis_order.lower()], degrees=True)
        motion = Rotation.from_euler("".join(d[1] for d in dof.split()), values[name], degrees=True) if dof \
            else Rotation.identity()
        global_rot[name] = global_rot[parent] * frame * motion * frame.inv()
        ends[name] = ends[parent] + global_rot[name].apply(np.array(direction, float) * length)
    return ends


def random_bones(seed):
    rng = np.random.default_rng(seed)
    out = []
    for name, parent, direction, length, _, dof in CMU_BONES:
        order = "".join(rng.permutation(list("XYZ")))
        axis = " ".join(f"{v:.3f}" for v in rng.uniform(-90, 90, 3)) + f" {order}"
        dof_order = " ".join(rng.permutation(dof.split())) if dof else ""
        out.append((name, parent, direction, length, axis, dof_order))
    return out


@pytest.mark.parametrize("seed, root_order", [(0, "TX TY TZ RX RY RZ"), (1, "TX TY TZ RZ RY RX"),
                                              (2, "RY TX RX TY RZ TZ")])
def test_forward_kinematics_matches_an_independent_one(tmp_path, seed, root_order):
    bones = random_bones(seed)
    rng = np.random.default_rng(seed + 10)
    frames = []
    for _ in range(4):
        frame = {name: list(rng.uniform(-60, 60, len(dof.split()))) for name, *_, dof in bones if dof}
        by_channel = {"TX": 0.1, "TY": STANDING, "TZ": -0.3, "RX": rng.uniform(-90, 90), "RY": rng.uniform(-180, 180),
                      "RZ": rng.uniform(-90, 90)}
        frame["root"] = [by_channel[c] for c in root_order.split()]
        frames.append(frame)
    (tmp_path / "s.asf").write_text(asf_text(bones, root_order=root_order))
    (tmp_path / "s.amc").write_text(amc_text(frames, bones))
    m = import_asf_amc(tmp_path / "s.amc")
    mapping = {"hip": "root", "r_hip": "rhipjoint", "r_knee": "rfemur", "r_ankle": "rtibia", "l_hip": "lhipjoint",
               "l_knee": "lfemur", "l_ankle": "ltibia", "thorax": "thorax", "neck_nose": "upperneck", "head": "head",
               "l_shoulder": "lclavicle", "l_elbow": "lhumerus", "l_wrist": "lradius", "r_shoulder": "rclavicle",
               "r_elbow": "rhumerus", "r_wrist": "rradius"}
    for t, frame in enumerate(frames):
        ends = independent_fk(bones, frame["root"], frame, root_order)
        for joint, bone in mapping.items():
            np.testing.assert_allclose(m.frames["joints_3d"][t, IDX[joint]], world(ends[bone]), atol=2e-6,
                                       err_msg=f"frame {t} {joint}")
        np.testing.assert_allclose(m.frames["joints_3d"][t, IDX["spine"]],
                                   world(0.5 * (ends["lowerback"] + ends["upperback"])), atol=2e-6)


def test_units_and_angles(tmp_path, write_asf_amc):
    pose = [{"lfemur": [30, -20, 10], "lhumerus": [45, 10, 0], "root": [0.1, STANDING, 0, 10, 20, 30]}]
    cmu = import_asf_amc(write_asf_amc(pose)).frames["joints_3d"]
    # the same skeleton in plain metres (length 1), detected as metres
    metres = [{**pose[0], "root": [0.1 * 0.0254 / 0.45, 1.0, 0, 10, 20, 30]}]
    m = import_asf_amc(write_asf_amc(metres, asf_name="m.asf", amc_name="m.amc", length_unit=1.0, unit_metres=1.0))
    assert m.attrs["units"] == "m"
    np.testing.assert_allclose(m.frames["joints_3d"], cmu, atol=2e-5)
    # angles in radians, from the ASF units or from the AMC header
    radians = [{k: list(np.deg2rad(v)) if k != "root" else v[:3] + list(np.deg2rad(v[3:])) for k, v in pose[0].items()}]
    rad = import_asf_amc(write_asf_amc(radians, asf_name="r.asf", amc_name="r.amc", angle="rad", header=None))
    np.testing.assert_allclose(rad.frames["joints_3d"], cmu, atol=2e-5)
    header = import_asf_amc(write_asf_amc(radians, asf_name="h.asf", amc_name="h.amc", header=":RADIANS"))
    np.testing.assert_allclose(header.frames["joints_3d"], cmu, atol=2e-5)
    given = import_asf_amc(write_asf_amc(pose), units="in")
    assert not given.attrs["units_detected"]
    np.testing.assert_allclose(given.frames["joints_3d"], cmu)


def test_frame_rate(write_asf_amc):
    amc = write_asf_amc([{}] * 9)
    m = import_asf_amc(amc)
    assert m.fps == 120.0 and "CMU default 120 fps" in m.attrs["fps_source"]
    assert import_asf_amc(amc, fps=60.0).fps == 60.0
    resampled = import_asf_amc(amc, resample=30.0)
    assert resampled.fps == 30.0 and resampled.lengths.tolist() == [3]
    with pytest.raises(InputError, match="--fps must be positive"):
        import_asf_amc(amc, fps=0)


def test_finding_the_skeleton(tmp_path):
    text = asf_text()
    motion = amc_text([{}])
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "07.asf").write_text(text)
    (tmp_path / "a" / "07_01.amc").write_text(motion)  # CMU naming: SUBJECT_TRIAL.amc beside SUBJECT.asf
    assert import_asf_amc(tmp_path / "a" / "07_01.amc").attrs["skeleton_file"] == "07.asf"
    (tmp_path / "a" / "jump.asf").write_text(text)
    (tmp_path / "a" / "jump.amc").write_text(motion)  # same stem first
    assert import_asf_amc(tmp_path / "a" / "jump.amc").attrs["skeleton_file"] == "jump.asf"
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "actor.asf").write_text(text)
    (tmp_path / "b" / "take.amc").write_text(motion)  # the only .asf in the folder
    assert import_asf_amc(tmp_path / "b" / "take.amc").attrs["skeleton_file"] == "actor.asf"
    (tmp_path / "b" / "other.asf").write_text(text)
    with pytest.raises(InputError, match=r"take.amc: no ASF skeleton beside it \(looked for take.asf; the folder "
                                         r"has 2 .asf files\); give --skeleton FILE.asf"):
        import_asf_amc(tmp_path / "b" / "take.amc")
    given = import_asf_amc(tmp_path / "b" / "take.amc", skeleton=tmp_path / "b" / "other.asf")
    assert given.attrs["skeleton_file"] == "other.asf"
    with pytest.raises(InputError, match="the skeleton only: give the .amc motion"):
        import_asf_amc(tmp_path / "b" / "actor.asf")
    with pytest.raises(InputError, match="no such ASF skeleton file"):
        import_asf_amc(tmp_path / "b" / "take.amc", skeleton=tmp_path / "none.asf")
    folder = import_asf_amc(tmp_path / "a")
    assert folder.names == ["07_01", "jump"]


def test_load_motion_reads_amc_and_mocap_folders(tmp_path):
    (tmp_path / "mocap").mkdir()
    (tmp_path / "mocap" / "01.asf").write_text(asf_text())
    (tmp_path / "mocap" / "01_01.amc").write_text(amc_text([{}, {}]))
    (tmp_path / "mocap" / "walk.bvh").write_text(bvh_text(LAFAN_JOINTS, random_motion(LAFAN_JOINTS), scale=100.0))
    m = load_motion(tmp_path / "mocap" / "01_01.amc")
    assert m.names == ["01_01"] and m.fps == 120.0
    both = load_motion(tmp_path / "mocap")
    assert both.names == ["walk", "01_01"] and both.sequences["fps"].tolist() == [30.0, 120.0]
    assert both.attrs["files"]["walk"]["skeleton_convention"] == "lafan1-mixamo"
    assert both.attrs["files"]["01_01"]["skeleton_file"] == "01.asf"
    with pytest.raises(InputError, match="the skeleton only"):
        load_motion(tmp_path / "mocap" / "01.asf")


# --- bad input ---------------------------------------------------------------------------

GOOD_AMC = amc_text([{}, {}])


def amc_line(text, prefix, occurrence=0):
    hits = [i for i, line in enumerate(text.splitlines()) if line.startswith(prefix)]
    return hits[occurrence] + 1


@pytest.mark.parametrize("edit, problem", [
    (lambda t: t.replace("lfemur 0.000000 0.000000 0.000000", "lfemurr 0.000000 0.000000 0.000000", 1),
     "line {lfemur}: bone 'lfemurr' is not in the skeleton test.asf"),
    (lambda t: t.replace("lfemur 0.000000 0.000000 0.000000", "lfemur 0.000000 0.000000", 1),
     "line {lfemur}: 'lfemur' has 2 values, its dof (rx ry rz) needs 3"),
    (lambda t: t.replace("lfemur 0.000000 0.000000 0.000000", "lfemur 0.000000 x 0.000000", 1),
     "line {lfemur}: 'x' is not a number"),
    (lambda t: t.replace("lfemur 0.000000 0.000000 0.000000\n", "", 1), "frame 1 gives no lfemur"),
    (lambda t: t.replace("\n2\n", "\n3\n"), "frame 3 follows frame 1 (frames must count up by one)"),
    (lambda t: t.replace(":DEGREES\n1\n", ":DEGREES\n"), "values for 'root' before the first frame number"),
    (lambda t: t.replace("lfemur 0.000000 0.000000 0.000000", "lhipjoint 0 0 0", 1),
     "bone 'lhipjoint' has no dof in test.asf but values here"),
    (lambda t: "#!OML:ASF test.asf\n:FULLY-SPECIFIED\n", "no frames"),
])
def test_bad_amc_files(tmp_path, edit, problem):
    (tmp_path / "test.asf").write_text(asf_text())
    path = tmp_path / "test_01.amc"
    path.write_text(edit(GOOD_AMC))
    problem = problem.format(lfemur=amc_line(GOOD_AMC, "lfemur"))
    with pytest.raises(InputError) as e:
        import_asf_amc(path)
    assert str(e.value).startswith(str(path)) and problem in str(e.value) and "\n" not in str(e.value), str(e.value)


GOOD_ASF = asf_text()


@pytest.mark.parametrize("edit, problem", [
    (lambda t: t.split(":hierarchy")[0], "no :hierarchy section (truncated file, or not an ASF?)"),
    (lambda t: t.split("  end\n:hierarchy")[0], "has no 'end' (truncated file?)"),
    (lambda t: t.replace("dof rx ry rz", "dof rx ry tz", 1), "dof 'tz' (bone translation or stretch) is not supported"),
    (lambda t: t.replace("dof rx ry rz", "dof rx ry rq", 1), "unknown dof 'rq'"),
    (lambda t: t.replace("angle deg", "angle grad"), "angle unit must be deg or rad, got grad"),
    (lambda t: t.replace("axis 90 0 90 XYZ", "axis 90 0 90 XYY"), "axis order must be a permutation of XYZ"),
    (lambda t: t.replace("direction 0 -1 0", "direction 0 -1", 1), "direction needs 3 number(s)"),
    (lambda t: t.replace("    root lhipjoint", "    root lhipjont"), "'lhipjont' in the hierarchy is not a bone"),
    (lambda t: t.replace("lhipjoint rhipjoint lowerback", "rhipjoint lowerback"),
     "lhipjoint, lfemur, ltibia, lfoot are not connected to root"),
    (lambda t: "hello\n" + t, "not an ASF file"),
])
def test_bad_asf_files(tmp_path, edit, problem):
    path = tmp_path / "test.asf"
    path.write_text(edit(GOOD_ASF))
    (tmp_path / "test_01.amc").write_text(GOOD_AMC)
    with pytest.raises(InputError) as e:
        import_asf_amc(tmp_path / "test_01.amc")
    assert str(e.value).startswith(str(path)) and problem in str(e.value) and "\n" not in str(e.value), str(e.value)


# CMU bone -> (cgspeed BVH joint at the bone's start, its parent joint)
CGSPEED = {"lowerback": ("LowerBack", "Hips"), "upperback": ("Spine", "LowerBack"), "thorax": ("Spine1", "Spine"),
           "lowerneck": ("Neck", "Spine1"), "upperneck": ("Neck1", "Neck"), "head": ("Head", "Neck1")}
for s, side in (("l", "Left"), ("r", "Right")):
    CGSPEED.update({f"{s}hipjoint": (f"{s.upper()}HipJoint", "Hips"),
                    f"{s}femur": (f"{side}UpLeg", f"{s.upper()}HipJoint"),
                    f"{s}tibia": (f"{side}Leg", f"{side}UpLeg"), f"{s}foot": (f"{side}Foot", f"{side}Leg"),
                    f"{s}clavicle": (f"{side}Shoulder", "Spine1"), f"{s}humerus": (f"{side}Arm", f"{side}Shoulder"),
                    f"{s}radius": (f"{side}ForeArm", f"{side}Arm")})


def test_cmu_as_bvh_in_cmu_units_gives_the_same_joints_as_the_asf(tmp_path):
    """The same random motion written as ASF/AMC and as a cgspeed-style BVH (joints at bone
    starts, lengths in CMU's inches x 0.45): both conventions give the same 17 joints, and
    the BVH's unit is detected as ``cmu``."""
    bones = [(n, p, d, length, "0 0 0 XYZ", dof) for n, p, d, length, _, dof in CMU_BONES]
    vector = {n: np.array(d, float) * length for n, _, d, length, _, _ in bones}
    parent = {n: p for n, p, *_ in bones}
    rng = np.random.default_rng(7)
    frames = []
    for _ in range(3):
        frame = {n: list(rng.uniform(-50, 50, len(dof.split()))) for n, *_, dof in bones if dof}
        frame["root"] = [0.2, STANDING, -0.1, *rng.uniform(-40, 40, 3)]
        frames.append(frame)
    (tmp_path / "s.asf").write_text(asf_text(bones))
    (tmp_path / "s.amc").write_text(amc_text(frames, bones))
    asf = import_asf_amc(tmp_path / "s.amc")

    joints = [("Hips", None, (0, 0, 0), "Xposition Yposition Zposition Zrotation Yrotation Xrotation")]
    for name, bone_parent, _, _, _, dof in bones:
        joint, joint_parent = CGSPEED[name]
        offset = vector[bone_parent] if bone_parent != "root" else np.zeros(3)
        channels = " ".join(f"{d[1].upper()}rotation" for d in reversed(dof.split()))  # rx ry rz: Rz Ry Rx
        joints.append((joint, joint_parent, tuple(offset), channels))
    for side, s in (("Left", "l"), ("Right", "r")):
        joints.append((f"{side}Hand", f"{side}ForeArm", tuple(vector[f"{s}radius"]), ""))
    ends = {"LeftFoot": vector["lfoot"], "RightFoot": vector["rfoot"], "Head": vector["head"],
            "LeftHand": (0.05, 0, 0), "RightHand": (-0.05, 0, 0)}
    rows = []
    for frame in frames:
        root = np.array(frame["root"])
        row = [*(root[:3] * INCH / 0.45), root[5], root[4], root[3]]
        for name, *_, dof in bones:
            row += list(reversed(frame[name])) if dof else []
        rows.append(row)
    (tmp_path / "s.bvh").write_text(bvh_text(joints, rows, scale=0.45 / INCH, end_sites=ends))
    bvh = import_bvh(tmp_path / "s.bvh")
    assert bvh.attrs["skeleton_convention"] == "cmu-bvh" and bvh.attrs["units"] == "cmu"
    assert asf.attrs["units"] == "in"
    np.testing.assert_allclose(bvh.frames["joints_3d"], asf.frames["joints_3d"], atol=2e-5)
