"""Skeleton constants (SMPL-22 / KIT-21) and forward kinematics."""

import numpy as np
import pytest
import torch

from t2mlab import quaternion as Q
from t2mlab.errors import T2MLabError
from t2mlab.skeleton import (
    BODY_PARTS,
    T2M_BONE_LENGTHS,
    bone_lengths,
    forward_kinematics,
    forward_kinematics_matrices,
    get_skeleton,
    offsets_from_joints,
)

# The fact sheet's table (6 decimals), bone parent->j at j.
FACT_SHEET_LENGTHS = [
    0.0, 0.103074, 0.109883, 0.131568, 0.393623, 0.390188, 0.143190, 0.432433, 0.425643,
    0.057365, 0.143382, 0.149419, 0.219360, 0.137487, 0.143383, 0.103039, 0.131614,
    0.122984, 0.256840, 0.263092, 0.266012, 0.269876,
]


def _random_quats(rng, shape, scale=0.6):
    axis = rng.normal(size=shape + (3,))
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    ang = rng.uniform(-scale, scale, size=shape)
    return np.concatenate([np.cos(ang / 2)[..., None], np.sin(ang / 2)[..., None] * axis], axis=-1)


def test_t2m_target_offsets_equal_the_shipped_fixture(hml3d_fixture):
    shipped = np.load(hml3d_fixture / "tgt_offsets.npy")
    skel = get_skeleton("t2m")
    assert skel.tgt_offsets.dtype == np.float32
    np.testing.assert_array_equal(skel.tgt_offsets, shipped)


def test_bone_length_constants_round_to_the_fact_sheet_table():
    np.testing.assert_allclose(T2M_BONE_LENGTHS, FACT_SHEET_LENGTHS, atol=5e-7)
    # target leg length (j5 + j8) quoted in the fact sheet
    assert abs(T2M_BONE_LENGTHS[5] + T2M_BONE_LENGTHS[8] - 0.815832) < 1e-6


def test_parents_come_from_the_official_chains():
    t2m = get_skeleton("t2m")
    assert t2m.kinematic_chain[0] == (0, 2, 5, 8, 11)  # right leg first, as official
    assert t2m.kinematic_chain[3][0] == 9 and t2m.kinematic_chain[4][0] == 9  # arms at spine3
    assert t2m.parents == (-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19)
    kit = get_skeleton("kit")
    assert kit.parents == (-1, 0, 1, 2, 3, 3, 5, 6, 3, 8, 9, 0, 11, 12, 13, 14, 0, 16, 17, 18, 19)
    for skel in (t2m, kit):
        # every bone in chain order has its parent placed earlier (FK can run in order)
        seen = {0}
        for a, b in skel.bones:
            assert a in seen and skel.parents[b] == a
            seen.add(b)
        assert seen == set(range(skel.num_joints))


def test_constants_of_the_official_process_file():
    t2m, kit = get_skeleton("t2m"), get_skeleton("kit")
    assert (t2m.num_joints, t2m.feature_dim, t2m.fps, t2m.feet_thre) == (22, 263, 20.0, 0.002)
    assert (t2m.leg_idx, t2m.fid_l, t2m.fid_r, t2m.face_joint_indx) == ((5, 8), (7, 10), (8, 11), (2, 1, 17, 16))
    assert (kit.num_joints, kit.feature_dim, kit.fps, kit.feet_thre) == (21, 251, 12.5, 0.05)
    assert (kit.leg_idx, kit.fid_l, kit.fid_r, kit.face_joint_indx) == ((17, 18), (19, 20), (14, 15), (11, 16, 5, 8))
    assert kit.tgt_offsets is None
    for skel in (t2m, kit):
        np.testing.assert_array_equal(np.abs(skel.raw_offsets).sum(1)[1:], 1.0)  # unit axis directions
        assert not skel.raw_offsets.flags.writeable


def test_left_right_pairs_swap_left_and_right_names():
    t2m = get_skeleton("t2m")
    for left, right in t2m.left_right:
        assert t2m.joint_names[left].startswith("left_")
        assert t2m.joint_names[right] == "right_" + t2m.joint_names[left][5:]
        # mirrored rest directions: x flips between the partners
        np.testing.assert_array_equal(t2m.raw_offsets[left] * [-1, 1, 1], t2m.raw_offsets[right])
    kit = get_skeleton("kit")
    for left, right in kit.left_right:
        assert kit.joint_names[left][0] == "L" and kit.joint_names[right] == "R" + kit.joint_names[left][1:]
    for skel in (t2m, kit):
        perm = np.array(skel.mirror_index)
        np.testing.assert_array_equal(perm[perm], np.arange(skel.num_joints))


def test_body_parts_label_every_joint_by_side():
    t2m = get_skeleton("t2m")
    assert t2m.body_part(0) == "spine" and t2m.body_part(15) == "spine"
    assert t2m.body_part(10) == "left_leg" and t2m.body_part(11) == "right_leg"
    assert t2m.body_part(20) == "left_arm" and t2m.body_part(21) == "right_arm"
    for skel in (t2m, get_skeleton("kit")):
        assert set(skel.body_parts) == set(BODY_PARTS)
        for left, right in skel.left_right:
            assert skel.body_part(left).replace("left", "right") == skel.body_part(right)
    with pytest.raises(T2MLabError, match="out of range"):
        t2m.body_part(22)


def test_unknown_skeleton_name_lists_the_known_ones():
    with pytest.raises(T2MLabError, match="'t2m', 'kit'"):
        get_skeleton("smpl")
    assert get_skeleton("T2M") is get_skeleton("t2m")
    assert get_skeleton(get_skeleton("kit")).name == "kit"


def test_shipped_joints_have_the_target_bone_lengths(hml3d_fixture):
    joints = np.load(hml3d_fixture / "new_joints_012314.npy")  # (T, 22, 3)
    lengths = bone_lengths(joints, "t2m")  # (T, 22)
    assert lengths.shape == (170, 22)
    np.testing.assert_allclose(lengths, np.broadcast_to(T2M_BONE_LENGTHS, lengths.shape), atol=2e-6)
    offsets = offsets_from_joints(joints[0], "t2m")
    assert offsets.dtype == np.float32
    np.testing.assert_allclose(offsets, get_skeleton("t2m").tgt_offsets, atol=2e-6)


def test_offsets_from_joints_rejects_a_clip_instead_of_a_frame():
    with pytest.raises(T2MLabError, match="one frame"):
        offsets_from_joints(np.zeros((5, 22, 3)), "t2m")


def test_identity_rotations_give_the_rest_pose():
    skel = get_skeleton("t2m")
    quat = np.zeros((3, 22, 4))
    quat[..., 0] = 1
    root = np.array([[0.0, 1.0, 0.0], [1.0, 1.0, 2.0], [0.0, 0.5, 0.0]])
    pos = forward_kinematics(quat, root, None, skel)  # (3, 22, 3)
    rest = np.zeros((22, 3))
    for a, b in skel.bones:
        rest[b] = rest[a] + skel.tgt_offsets[b]
    np.testing.assert_allclose(pos - root[:, None], np.broadcast_to(rest, (3, 22, 3)), atol=1e-7)
    # arms hang down (not a T-pose): the wrists are below the shoulders
    assert (pos[:, 20, 1] < pos[:, 16, 1]).all()


@pytest.mark.parametrize("official_chains", [True, False])
def test_forward_kinematics_keeps_bone_lengths(rng, official_chains):
    skel = get_skeleton("t2m")
    quat = _random_quats(rng, (7, 22), scale=3.0)
    pos = forward_kinematics(quat, rng.normal(size=(7, 3)), skel.tgt_offsets, skel, official_chains=official_chains)
    np.testing.assert_allclose(bone_lengths(pos, skel), np.broadcast_to(T2M_BONE_LENGTHS, (7, 22)), atol=1e-6)


def test_official_chains_ignore_spine_rotation_but_the_tree_carries_the_arms(rng):
    skel = get_skeleton("t2m")
    quat = np.zeros((1, 22, 4))
    quat[..., 0] = 1
    root = np.zeros((1, 3))
    rest = forward_kinematics(quat, root, None, skel)
    bent = quat.copy()
    bent[0, 6] = [np.cos(0.4), np.sin(0.4), 0.0, 0.0]  # bend spine2 by 0.8 rad about x
    arm = [13, 16, 18, 20]
    official = forward_kinematics(bent, root, None, skel, official_chains=True)
    tree = forward_kinematics(bent, root, None, skel, official_chains=False)
    # the spine chain itself bends in both
    assert np.abs(official[0, 9] - rest[0, 9]).max() > 0.01
    np.testing.assert_allclose(official[0, 9], tree[0, 9], atol=1e-12)
    # official: arm chains restart from the root rotation, so the arm keeps its shape
    # relative to spine3; the tree rotates the whole arm with the spine
    np.testing.assert_allclose(official[0, arm] - official[0, 9], rest[0, arm] - rest[0, 9], atol=1e-12)
    assert np.abs((tree[0, arm] - tree[0, 9]) - (rest[0, arm] - rest[0, 9])).max() > 0.05
    # with identity spine locals both agree for any other rotations
    quat = _random_quats(rng, (4, 22))
    quat[:, [3, 6, 9]] = [1.0, 0.0, 0.0, 0.0]
    np.testing.assert_allclose(
        forward_kinematics(quat, np.zeros((4, 3)), None, skel),
        forward_kinematics(quat, np.zeros((4, 3)), None, skel, official_chains=False),
        atol=1e-12,
    )


@pytest.mark.parametrize("official_chains", [True, False])
def test_forward_kinematics_torch_matches_numpy_and_matrices_match_quaternions(rng, official_chains):
    skel = get_skeleton("kit")
    offsets = skel.raw_offsets * rng.uniform(0.1, 0.4, size=(21, 1))
    quat = _random_quats(rng, (2, 5, 21))
    root = rng.normal(size=(2, 5, 3))
    ref = forward_kinematics(quat, root, offsets, skel, official_chains=official_chains)  # (2, 5, 21, 3)
    assert ref.shape == (2, 5, 21, 3)
    out = forward_kinematics(torch.tensor(quat), torch.tensor(root), offsets, skel, official_chains=official_chains)
    assert isinstance(out, torch.Tensor)
    np.testing.assert_allclose(out.numpy(), ref, atol=1e-12)
    mats = forward_kinematics_matrices(Q.quat_to_matrix(quat), root, offsets, skel, official_chains=official_chains)
    np.testing.assert_allclose(mats, ref, atol=1e-12)


def test_forward_kinematics_rejects_wrong_shapes():
    with pytest.raises(T2MLabError, match=r"\(\.\.\., 22, 4\)"):
        forward_kinematics(np.zeros((5, 21, 4)), np.zeros((5, 3)), None, "t2m")
    with pytest.raises(T2MLabError, match="target offsets"):
        forward_kinematics(np.zeros((5, 21, 4)), np.zeros((5, 3)), None, "kit")
