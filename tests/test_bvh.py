"""BVH export: write, read back with the independent reader, run its FK, compare positions."""

import numpy as np
import pytest

from t2mlab.errors import T2MLabError
from t2mlab.representation import features_to_joints_from_rotations
from t2mlab.skeleton import bone_lengths, forward_kinematics, get_skeleton
from t2mlab.viz.bvh import _global_rotations_from_features, bvh_forward_kinematics, bvh_to_joints, read_bvh, write_bvh

SKEL = get_skeleton("t2m")


def _random_motion(rng, T=30, rigid=True) -> np.ndarray:
    """Joints from FK (anatomical tree) of smooth random local rotations on the target skeleton.

    ``rigid`` keeps the pelvis and chest rigid (identity locals for the children of the two
    multi-child joints), as in real SMPL-derived data. Shapes: -> (T, 22, 3)
    """
    axis = rng.normal(size=(22, 3))
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    angle = 0.6 * np.sin(np.linspace(0, 2 * np.pi, T)[:, None] + rng.uniform(0, 6, size=22))  # (T, 22)
    quat = np.concatenate([np.cos(angle / 2)[..., None], np.sin(angle / 2)[..., None] * axis], -1)  # (T, 22, 4)
    if rigid:
        quat[:, [1, 2, 3, 12, 13, 14]] = [1.0, 0.0, 0.0, 0.0]
    root = np.stack([np.linspace(0, 2, T), 0.95 + 0.05 * np.sin(np.linspace(0, 6, T)), np.zeros(T)], -1)
    return forward_kinematics(quat, root, None, SKEL, official_chains=False)


def test_rot6d_positions_are_the_official_recover_from_rot(hml3d_fixture):
    feats = np.load(hml3d_fixture / "new_joint_vecs_012314.npy").astype(np.float64)
    _, pos = _global_rotations_from_features(feats, SKEL, np.asarray(SKEL.tgt_offsets, float))
    np.testing.assert_allclose(pos, features_to_joints_from_rotations(feats), atol=1e-9)


def test_round_trip_from_rotation_features_is_under_a_hundredth_of_a_millimetre(hml3d_fixture, tmp_path):
    feats = np.load(hml3d_fixture / "new_joint_vecs_012314.npy")
    joints = np.load(hml3d_fixture / "new_joints_012314.npy")
    info = write_bvh(feats, tmp_path / "clip.bvh")
    assert info["source"] == "rot6d" and info["frames"] == 170
    back = bvh_to_joints(tmp_path / "clip.bvh")
    err = np.linalg.norm(back - joints, axis=-1).max()
    assert err < 1e-5, f"round trip error {err} m"  # measured 2.3e-6 m (6-decimal file + float32 data)


def test_round_trip_from_joints_by_ik_in_centimetres(hml3d_fixture, tmp_path):
    joints = np.load(hml3d_fixture / "new_joints_012314.npy")
    info = write_bvh(joints, tmp_path / "clip.bvh", scale=100.0)
    assert info["source"] == "ik" and info["residual_m"] < 1e-5  # real clips have a rigid pelvis/chest
    back = bvh_to_joints(tmp_path / "clip.bvh", scale=100.0)
    assert np.linalg.norm(back - joints, axis=-1).max() < 1e-5


def test_round_trip_of_a_synthetic_rigid_motion_is_exact(rng, tmp_path):
    joints = _random_motion(rng, rigid=True)
    write_bvh(joints, tmp_path / "m.bvh")
    assert np.abs(bvh_to_joints(tmp_path / "m.bvh") - joints).max() < 5e-6


def test_non_rigid_pelvis_error_is_bounded_by_the_reported_residual(rng, tmp_path):
    joints = _random_motion(rng, rigid=False)
    info = write_bvh(joints, tmp_path / "m.bvh")
    err = np.linalg.norm(bvh_to_joints(tmp_path / "m.bvh") - joints, axis=-1).max()
    assert info["residual_m"] > 1e-3  # the limit is real and reported ...
    assert err <= 2 * info["residual_m"] + 1e-5  # ... and bounds the error (two rigid fits on an arm's path)


def test_file_has_the_skeleton_tree_and_frame_time(hml3d_fixture, tmp_path):
    write_bvh(np.load(hml3d_fixture / "new_joints_012314.npy"), tmp_path / "c.bvh")
    bvh = read_bvh(tmp_path / "c.bvh")
    assert bvh.names[0] == "pelvis" and sorted(bvh.names) == sorted(SKEL.joint_names)
    for j, name in enumerate(bvh.names):
        p = bvh.parents[j]
        assert (SKEL.parents[SKEL.joint_index(name)] == -1) if p < 0 else (SKEL.joint_index(bvh.names[p]) == SKEL.parents[SKEL.joint_index(name)])
    assert bvh.fps == pytest.approx(20.0)
    assert len(bvh.end_sites) == 5  # feet, head, wrists
    # Single-child joints keep the target offsets exactly (6-decimal file).
    knee = bvh.names.index("left_knee")
    np.testing.assert_allclose(bvh.offsets[knee], SKEL.tgt_offsets[4], atol=1e-6)


def test_reader_fk_on_a_hand_written_file(tmp_path):
    text = """HIERARCHY
ROOT a
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT b
  {
    OFFSET 0 1 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 1 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.05
0 0 0 90 0 0 0 0 0
1 2 3 0 90 0 0 0 0
"""
    (tmp_path / "t.bvh").write_text(text)
    pos = bvh_forward_kinematics(read_bvh(tmp_path / "t.bvh"))
    # +90 deg about Z turns +Y to -X; +90 deg about X turns +Y to +Z.
    np.testing.assert_allclose(pos[0], [[0, 0, 0], [-1, 0, 0]], atol=1e-12)
    np.testing.assert_allclose(pos[1], [[1, 2, 3], [1, 2, 4]], atol=1e-12)


def test_bad_inputs_raise_one_clear_error(tmp_path):
    with pytest.raises(T2MLabError, match=r"\(T, 263\) or joints"):
        write_bvh(np.zeros((10, 5)), tmp_path / "x.bvh")
    with pytest.raises(T2MLabError, match=r"\.bvh"):
        write_bvh(np.zeros((3, 22, 3)) + np.arange(22)[:, None], tmp_path / "x.txt")
    with pytest.raises(T2MLabError, match="rot6d"):
        write_bvh(np.zeros((3, 22, 3)), tmp_path / "x.bvh", source="rot6d")
    (tmp_path / "bad.bvh").write_text("HIERARCHY\nROOT a\n{\nOFFSET 0 0\n")
    with pytest.raises(T2MLabError, match="not a readable BVH"):
        read_bvh(tmp_path / "bad.bvh")


def test_exact_mode_reproduces_a_deforming_pelvis_with_helper_joints(rng, tmp_path):
    joints = _random_motion(rng, rigid=False)
    info = write_bvh(joints, tmp_path / "m.bvh", multi_child="exact")
    assert info["residual_m"] == 0.0
    bvh = read_bvh(tmp_path / "m.bvh")
    assert len(bvh.names) == 22 + 6 and "left_hip_base" in bvh.names and "neck_base" in bvh.names
    assert np.abs(bvh_to_joints(tmp_path / "m.bvh") - joints).max() < 5e-6



def test_exact_mode_fixes_the_bone_directions_not_bone_lengths_that_vary_per_frame(rng, tmp_path):
    # A deforming pelvis / chest AND per-frame bone lengths (1 cm noise on every joint but the
    # root), as in ric-decoded generated motions.
    joints = _random_motion(rng, T=40, rigid=False)
    joints[:, 1:] += 0.01 * rng.normal(size=joints[:, 1:].shape)
    parents = [max(p, 0) for p in SKEL.parents]
    write_bvh(joints, tmp_path / "e.bvh", offsets="mean", multi_child="exact")
    back = bvh_to_joints(tmp_path / "e.bvh")  # (T, J, 3)
    src, got = joints - joints[:, parents], back - back[:, parents]  # (T, J, 3) bone vectors
    mean_len = bone_lengths(joints).mean(0)  # (J,) the file's lengths
    # Every bone, the 6 children of the pelvis and spine3 included, points along the source
    # bone at the file's (mean) length ...
    unit = src[:, 1:] / np.linalg.norm(src[:, 1:], axis=-1, keepdims=True)
    np.testing.assert_allclose(got[:, 1:], unit * mean_len[1:, None], atol=1e-5)
    # ... so the root's children are as close as any fixed-length file can put them ...
    kids = [1, 2, 3]
    np.testing.assert_allclose(np.linalg.norm(back[:, kids] - joints[:, kids], axis=-1),
                               np.abs(np.linalg.norm(src[:, kids], axis=-1) - mean_len[kids]), atol=1e-5)
    # ... but the joints further down are not exact: the length errors add up along the chains.
    assert np.linalg.norm(back - joints, axis=-1).max() > 5e-3
    # With the lengths made constant (the joints read back) "exact" is exact and "rigid" not.
    write_bvh(back, tmp_path / "e2.bvh", offsets="mean", multi_child="exact")
    assert np.abs(bvh_to_joints(tmp_path / "e2.bvh") - back).max() < 5e-6
    assert write_bvh(back, tmp_path / "r2.bvh", offsets="mean")["residual_m"] > 1e-3

@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"scale": float("nan")}, "scale must be a finite positive number"),
        ({"scale": 0.0}, "scale must be a finite positive number"),
        ({"offsets": np.zeros((22, 3))}, "zero length"),
        ({"offsets": np.full((22, 3), np.nan)}, "NaN"),
        ({"offsets": "x"}, "unknown offsets"),
        ({"fps": 0}, "fps"),
        ({"fps": -5}, "fps"),
        ({"fps": float("inf")}, "fps"),
    ],
)
def test_bad_bvh_arguments_are_clear_errors_and_write_nothing(rng, tmp_path, kwargs, message):
    with pytest.raises(T2MLabError, match=message):
        write_bvh(_random_motion(rng, T=5), tmp_path / "m.bvh", source="ik", **kwargs)
    assert list(tmp_path.iterdir()) == []


def test_a_folder_or_text_in_place_of_a_file_or_motion_is_a_clear_error(rng, tmp_path):
    (tmp_path / "d.bvh").mkdir()
    with pytest.raises(T2MLabError, match="is a folder"):
        write_bvh(_random_motion(rng, T=5), tmp_path / "d.bvh")
    with pytest.raises(T2MLabError, match="numeric array"):
        write_bvh("hello", tmp_path / "m.bvh")


# --------------------------------------------------------------------------------------- KIT-ML
KIT = get_skeleton("kit")
KIT_LENGTHS = np.array([0, .10, .15, .20, .15, .18, .28, .25, .18, .28, .25,
                        .10, .42, .41, .06, .12, .10, .42, .41, .06, .12])  # metres, MMM-like proportions


def _kit_motion(rng, T=25, rigid=True) -> np.ndarray:
    """KIT-ML (21 joints) joints in metres by FK of smooth random locals; ``rigid`` keeps the root's
    and BLN's children (1, 11, 16 and 4, 5, 8) rigid. Shapes: -> (T, 21, 3)"""
    axis = rng.normal(size=(21, 3))
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    angle = 0.5 * np.sin(np.linspace(0, 2 * np.pi, T)[:, None] + rng.uniform(0, 6, size=21))  # (T, 21)
    quat = np.concatenate([np.cos(angle / 2)[..., None], np.sin(angle / 2)[..., None] * axis], -1)  # (T, 21, 4)
    if rigid:
        quat[:, [1, 11, 16, 4, 5, 8]] = [1.0, 0.0, 0.0, 0.0]
    root = np.stack([np.linspace(0, 1.5, T), np.full(T, 0.9), np.zeros(T)], -1)
    return forward_kinematics(quat, root, KIT.raw_offsets * KIT_LENGTHS[:, None], KIT, official_chains=False)


def test_kit_joints_in_millimetres_are_written_in_metres_with_a_residual_in_metres(rng, tmp_path):
    # KIT-ML ships millimetres; the file is documented as metres times scale, and residual_m as
    # metres (the render command prints it in mm): before, both were 1000 times too large
    metres = _kit_motion(rng, rigid=False)
    a = write_bvh(metres, tmp_path / "m.bvh", skeleton="kit", offsets="mean")
    b = write_bvh(metres * 1000.0, tmp_path / "mm.bvh", skeleton="kit", offsets="mean")
    assert a["residual_m"] > 1e-3 and b["residual_m"] == pytest.approx(a["residual_m"], rel=1e-6)
    np.testing.assert_allclose(bvh_to_joints(tmp_path / "mm.bvh", skeleton="kit"),
                               bvh_to_joints(tmp_path / "m.bvh", skeleton="kit"), atol=2e-6)
    assert a["input_units"] == "m" and b["input_units"] == "mm"
    assert read_bvh(tmp_path / "mm.bvh").fps == pytest.approx(12.5)  # KIT-ML's frame rate: Frame Time 0.08
    # a rigid KIT motion round-trips exactly; scale=1000 gives a file in millimetres
    rigid = _kit_motion(rng, rigid=True) * 1000.0
    write_bvh(rigid, tmp_path / "r.bvh", skeleton="kit", offsets="mean", scale=1000.0)
    bvh = read_bvh(tmp_path / "r.bvh")
    assert bvh.offsets[bvh.names.index("BT")][1] == pytest.approx(150.0, abs=1e-3)
    np.testing.assert_allclose(bvh_to_joints(tmp_path / "r.bvh", skeleton="kit", scale=1000.0), rigid / 1000.0, atol=5e-6)


def test_joints_and_offsets_are_each_read_in_their_own_units_and_centimetres_are_said(rng, tmp_path):
    """Review: millimetre joints with metre offsets had their offsets divided by 1000 too (a 4 cm
    body, without a word), and centimetres were silently read as millimetres."""
    from t2mlab.skeleton import offsets_from_joints

    rigid = _kit_motion(rng, rigid=True)  # metres
    off_m = offsets_from_joints(rigid[0], "kit")
    for joints, offsets in ((rigid * 1000.0, off_m), (rigid, off_m * 1000.0), (rigid * 1000.0, off_m * 1000.0)):
        write_bvh(joints, tmp_path / "u.bvh", skeleton="kit", offsets=offsets)
        np.testing.assert_allclose(bvh_to_joints(tmp_path / "u.bvh", skeleton="kit"), rigid, atol=5e-6)
    with pytest.warns(UserWarning, match=r"body is 0.1\d* m tall \(read as millimetres\).* centimetres divided by 100"):
        write_bvh(rigid * 100.0, tmp_path / "cm.bvh", skeleton="kit", offsets="mean")


def test_kit_rotation_features_round_trip_through_their_target_offsets(rng, tmp_path):
    from t2mlab.representation import joints_to_features
    from t2mlab.skeleton import offsets_from_joints

    joints = _kit_motion(rng, T=30) * 1000.0  # millimetres, as KIT-ML
    tgt = offsets_from_joints(joints[0], "kit")  # stands in for clip 03950's frame 0
    feats = joints_to_features(joints, "kit", tgt_offsets=tgt, dtype=np.float64)  # (29, 251)
    info = write_bvh(feats, tmp_path / "f.bvh", skeleton="kit", offsets=tgt)
    want = np.asarray(features_to_joints_from_rotations(feats, "kit", tgt)) / 1000.0  # metres
    np.testing.assert_allclose(bvh_to_joints(tmp_path / "f.bvh", skeleton="kit"), want, atol=1e-5)
    assert info["source"] == "rot6d" and info["residual_m"] < 1e-5 and info["input_units"] == "mm"


def test_kit_inputs_get_kit_fixes_in_their_errors(rng, tmp_path):
    joints = _kit_motion(rng, T=5)
    with pytest.raises(T2MLabError, match=r"got \(5, 21, 3\); that is the kit skeleton's size: pass skeleton='kit'"):
        write_bvh(joints, tmp_path / "x.bvh")  # the default skeleton is t2m
    with pytest.raises(T2MLabError, match=r"got \(5, 251\); that is the kit skeleton's size"):
        write_bvh(np.zeros((5, 251)), tmp_path / "x.bvh")
    with pytest.raises(T2MLabError, match=r"needs features \(T, 251\)"):
        write_bvh(joints, tmp_path / "x.bvh", skeleton="kit", source="rot6d")
    with pytest.raises(T2MLabError, match=r"'rigid' \(21 joints\)"):
        write_bvh(joints, tmp_path / "x.bvh", skeleton="kit", offsets="mean", multi_child="x")
    # KIT-ML ships no target skeleton: features need one, or the IK path with the clip's mean lengths
    with pytest.raises(T2MLabError, match=r"offsets_from_joints\(target_clip\[0\], 'kit'\) \(its target clip: 03950\), "
                                          r"or source='ik' with offsets='mean'"):
        write_bvh(np.zeros((5, 251)), tmp_path / "x.bvh", skeleton="kit")
    with pytest.raises(T2MLabError, match="add source='ik'"):
        write_bvh(np.zeros((5, 251)), tmp_path / "x.bvh", skeleton="kit", offsets="mean")
    write_bvh(joints, tmp_path / "k.bvh", skeleton="kit", offsets="mean")
    with pytest.raises(T2MLabError, match="it holds the 'kit' joints: pass skeleton='kit'"):
        bvh_to_joints(tmp_path / "k.bvh")
