"""The H36M-17 skeleton: tree, symmetry, bones, and the COCO / 32-joint conversions."""

import numpy as np
import pytest

from posetriplet import skeleton as sk


def test_tree_and_bones():
    assert sk.NUM_JOINTS == 17 and len(sk.PARENTS) == 17
    assert sk.PARENTS[sk.ROOT] == -1
    assert all(0 <= p < j for j, p in enumerate(sk.PARENTS) if j != sk.ROOT)  # parents come first
    assert len(sk.BONES) == 16
    assert sk.JOINT_NAMES[sk.PARENTS[sk.JOINT_INDEX["l_wrist"]]] == "l_elbow"
    assert sk.JOINT_NAMES[sk.PARENTS[sk.JOINT_INDEX["r_shoulder"]]] == "thorax"
    assert [sk.JOINT_NAMES[f] for f in sk.FEET] == ["r_ankle", "l_ankle"]


def test_flip_permutation_swaps_named_sides():
    perm = sk.FLIP_PERMUTATION
    assert (perm[perm] == np.arange(17)).all()  # an involution
    for j, name in enumerate(sk.JOINT_NAMES):
        flipped = sk.JOINT_NAMES[perm[j]]
        if name.startswith("l_"):
            assert flipped == "r_" + name[2:]
        elif name.startswith("r_"):
            assert flipped == "l_" + name[2:]
        else:
            assert flipped == name


def test_mirroring_a_symmetric_pose_with_the_flip_gives_it_back():
    pose = np.zeros((17, 3))
    rng = np.random.default_rng(0)
    for left, right in zip(sk.LEFT_JOINTS, sk.RIGHT_JOINTS):
        pose[left] = rng.normal(size=3)
        pose[right] = pose[left] * [-1, 1, 1]   # mirror image across x = 0
    centre = [j for j in range(17) if j not in sk.LEFT_JOINTS + sk.RIGHT_JOINTS]
    pose[centre, 0] = 0.0
    mirrored = (pose * [-1, 1, 1])[sk.FLIP_PERMUTATION]
    np.testing.assert_allclose(mirrored, pose)


def test_bone_lengths_by_hand():
    pose = np.zeros((17, 3))
    pose[sk.JOINT_INDEX["r_hip"]] = [0.3, 0.4, 0]        # 0.5 from the hip
    pose[sk.JOINT_INDEX["r_knee"]] = [0.3, 0.4, -1.0]    # 1.0 below r_hip
    lengths = sk.bone_lengths(pose)
    bone = {child: i for i, (_, child) in enumerate(sk.BONES)}
    assert lengths[bone[sk.JOINT_INDEX["r_hip"]]] == pytest.approx(0.5)
    assert lengths[bone[sk.JOINT_INDEX["r_knee"]]] == pytest.approx(1.0)
    assert sk.bone_lengths(np.zeros((4, 5, 17, 2))).shape == (4, 5, 16)


def test_set_bone_lengths_keeps_directions_and_root():
    rng = np.random.default_rng(1)
    joints = rng.normal(size=(6, 17, 3))
    target = rng.uniform(0.1, 0.5, size=16)
    out = sk.set_bone_lengths(joints, target)
    np.testing.assert_allclose(sk.bone_lengths(out), np.broadcast_to(target, (6, 16)), rtol=1e-9)
    np.testing.assert_allclose(out[:, sk.ROOT], joints[:, sk.ROOT])
    for parent, child in sk.BONES:
        a = joints[:, child] - joints[:, parent]
        b = out[:, child] - out[:, parent]
        cos = (a * b).sum(-1) / np.linalg.norm(a, axis=-1) / np.linalg.norm(b, axis=-1)
        np.testing.assert_allclose(cos, 1.0, atol=1e-9)


def test_median_bone_lengths_are_symmetric():
    rng = np.random.default_rng(2)
    lengths = sk.median_bone_lengths(rng.normal(size=(50, 17, 3)))
    child = [c for _, c in sk.BONES]
    for i, c in enumerate(child):
        mirror = child.index(sk.FLIP_PERMUTATION[c])
        assert lengths[i] == pytest.approx(lengths[mirror])


def test_coco_to_h36m_by_hand():
    c = {n: i for i, n in enumerate(sk.COCO17_NAMES)}
    coco = np.zeros((17, 2))
    coco[c["l_hip"]], coco[c["r_hip"]] = [2, 10], [0, 10]
    coco[c["l_shoulder"]], coco[c["r_shoulder"]] = [3, 4], [-1, 4]
    coco[c["l_eye"]], coco[c["r_eye"]] = [1.5, 2], [0.5, 2]
    coco[c["nose"]] = [1, 2.5]
    coco[c["r_wrist"]] = [7, 7]
    conf = np.linspace(0.1, 0.9, 17)
    out, out_conf = sk.coco17_to_h36m17(coco, conf)
    j = sk.JOINT_INDEX
    np.testing.assert_allclose(out[j["hip"]], [1, 10])
    np.testing.assert_allclose(out[j["thorax"]], [1, 4])
    np.testing.assert_allclose(out[j["spine"]], [1, 7])
    np.testing.assert_allclose(out[j["neck_nose"]], [1, 2.5])
    np.testing.assert_allclose(out[j["head"]], [1, 1])          # eyes (1, 2) + half of (eyes - thorax)
    np.testing.assert_allclose(out[j["r_wrist"]], [7, 7])
    assert out_conf[j["hip"]] == pytest.approx(min(conf[c["l_hip"]], conf[c["r_hip"]]))
    assert out_conf[j["l_wrist"]] == pytest.approx(conf[c["l_wrist"]])
    assert sk.coco17_to_h36m17(np.zeros((3, 4, 17, 2)))[0].shape == (3, 4, 17, 2)


def test_h36m32_subset_and_layout_dispatch():
    joints32 = np.arange(32 * 3, dtype=float).reshape(1, 32, 3)
    out = sk.h36m32_to_h36m17(joints32)
    assert out.shape == (1, 17, 3)
    assert out[0, :, 0].tolist() == [3.0 * i for i in sk.H36M32_TO_17]
    assert sk.to_h36m17(joints32, "h36m32")[0].shape == (1, 17, 3)
    with pytest.raises(ValueError, match="unknown layout 'mpii'"):
        sk.to_h36m17(joints32, "mpii")
    with pytest.raises(ValueError, match="expected 32 joints"):
        sk.h36m32_to_h36m17(np.zeros((1, 17, 3)))


def test_mean_bone_lengths_are_symmetric_means_over_finite_frames():
    rng = np.random.default_rng(3)
    joints = rng.normal(size=(40, 17, 3))
    per_frame = sk.bone_lengths(joints)
    lengths = sk.mean_bone_lengths(joints)
    child = [c for _, c in sk.BONES]
    for i, c in enumerate(child):
        mirror = child.index(sk.FLIP_PERMUTATION[c])
        assert lengths[i] == pytest.approx(0.5 * (per_frame[:, i].mean() + per_frame[:, mirror].mean()))
    joints[5, 3] = np.nan  # a broken frame is left out, not averaged in
    np.testing.assert_allclose(sk.mean_bone_lengths(joints), sk.mean_bone_lengths(np.delete(joints, 5, axis=0)))
    with pytest.raises(ValueError, match="no frame"):
        sk.mean_bone_lengths(np.full((3, 17, 3), np.nan))
