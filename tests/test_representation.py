"""HumanML3D features: parity with the shipped clip 012314, and properties on other clips."""

import numpy as np
import pytest
import torch
from scipy.ndimage import gaussian_filter1d

from t2mlab import quaternion as Q
from t2mlab.errors import T2MLabError
from t2mlab.representation import (
    KIT_LAYOUT,
    T2M_LAYOUT,
    canonical_joints,
    feature_layout,
    feature_slices,
    features_to_joints,
    features_to_joints_from_rotations,
    joints_to_features,
    mirror_caption,
    mirror_joints,
)
from t2mlab.skeleton import bone_lengths, forward_kinematics, get_skeleton, offsets_from_joints

# Achievable max-abs tolerances against the official float32 output (fact sheet Sec. 10).
TOLERANCES = {
    "root_rot_vel": 2e-5,
    "root_lin_vel": 5e-6,
    "root_y": 2e-6,
    "ric": 2e-5,
    "rot6d": 1e-4,
    "local_vel": 3e-5,
    "contacts": 0.0,
}


@pytest.fixture(scope="module")
def clip(hml3d_fixture):
    """The real clip: the 171 input frames, shipped features and shipped joints."""
    return {
        "input": np.load(hml3d_fixture / "process_input_012314.npy"),  # (171, 22, 3) float64
        "feats": np.load(hml3d_fixture / "new_joint_vecs_012314.npy"),  # (170, 263) float32
        "joints": np.load(hml3d_fixture / "new_joints_012314.npy"),  # (170, 22, 3) float32
    }


def synthetic_clip(rng, T, skeleton="t2m", offsets=None, root_height=0.95):
    """A smooth random motion built by tree FK: every joint swings about its own axis,
    the body yaws gently and walks forward."""
    skel = get_skeleton(skeleton)
    J = skel.num_joints
    if offsets is None:
        offsets = skel.tgt_offsets * 1.1 if skel.tgt_offsets is not None else skel.raw_offsets * 0.2
    t = np.arange(T) / skel.fps  # (T,)
    axes = rng.normal(size=(J, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    amp, freq, phase = rng.uniform(0.1, 0.5, J), rng.uniform(1.0, 8.0, J), rng.uniform(0, 6.3, J)
    ang = amp * np.sin(freq * t[:, None] + phase)  # (T, J)
    quat = np.concatenate([np.cos(ang / 2)[..., None], np.sin(ang / 2)[..., None] * axes], -1)  # (T, J, 4)
    yaw = rng.uniform(-3, 3) + 0.4 * np.sin(0.7 * t)  # (T,)
    quat[:, 0] = Q.qmul(Q.quat_about_y(yaw), quat[:, 0])
    root = np.stack([0.3 * np.sin(0.5 * t), root_height + 0.03 * np.sin(5 * t), 0.8 * t], -1)  # (T, 3)
    return forward_kinematics(quat, root, offsets, skel, official_chains=False)  # (T, J, 3)


def spin(joints, degrees):
    """Add an in-place spin about the vertical axis through each frame's root."""
    T = len(joints)
    a = np.deg2rad(degrees) * np.arange(T) / max(T - 1, 1)
    c, s = np.cos(a)[:, None], np.sin(a)[:, None]
    root = joints[:, :1] * [1, 0, 1]
    p = joints - root
    out = p.copy()
    out[..., 0] = c * p[..., 0] + s * p[..., 2]
    out[..., 2] = -s * p[..., 0] + c * p[..., 2]
    return out + root


def yaw(joints, angle):
    c, s = np.cos(angle), np.sin(angle)
    rot = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return joints @ rot.T


def assert_slices_close(a, b, tolerances, skeleton="t2m"):
    for name, sl in feature_slices(skeleton).items():
        err = np.abs(a[:, sl].astype(np.float64) - b[:, sl]).max()
        assert err <= tolerances[name], f"{name}: max abs error {err:.3g} > {tolerances[name]:.3g}"


# --------------------------------------------------------------------------------------
# Parity with the shipped clip
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_features_of_the_real_clip_match_the_shipped_ones_per_slice(clip, dtype):
    feats = joints_to_features(clip["input"], "t2m", feet_thre=0.002, dtype=dtype)
    assert feats.shape == (170, 263) and feats.dtype == dtype
    assert_slices_close(feats, clip["feats"], TOLERANCES)
    # the float64 path reaches the fact sheet's independent-float64 figure (7.7e-6)
    if dtype == np.float64:
        assert np.abs(feats - clip["feats"]).max() < 1e-5


def test_known_values_of_the_real_clip(clip):
    feats = joints_to_features(clip["input"].astype(np.float32))
    lay = T2M_LAYOUT
    # row-0 quirk: identity root at frame 0, so row 0 is the half angle of r_rot[1]
    assert abs(feats[0, 0] - 0.1064) < 1e-4
    np.testing.assert_array_equal(feats[:, lay.contacts].sum(0), [135, 138, 127, 127])
    np.testing.assert_array_equal(feats[:, lay.contacts], clip["feats"][:, lay.contacts])


@pytest.mark.parametrize("dtype, tol", [(np.float32, 2e-5), (np.float64, 1e-6)])
def test_features_to_joints_reproduces_the_shipped_new_joints(clip, dtype, tol):
    joints = features_to_joints(clip["feats"].astype(dtype))
    assert joints.shape == (170, 22, 3) and joints.dtype == dtype
    assert np.abs(joints - clip["joints"]).max() < tol


def test_features_to_joints_batched_torch_matches_numpy_and_is_differentiable(clip):
    feats = torch.from_numpy(np.stack([clip["feats"], clip["feats"][::-1].copy()]))  # (2, 170, 263)
    feats.requires_grad_(True)
    joints = features_to_joints(feats)  # (2, 170, 22, 3)
    assert isinstance(joints, torch.Tensor) and joints.shape == (2, 170, 22, 3) and joints.dtype == torch.float32
    assert (joints[0] - torch.from_numpy(clip["joints"])).abs().max() < 2e-5
    np.testing.assert_allclose(joints[1].detach().numpy(), features_to_joints(clip["feats"][::-1]), atol=1e-5)
    joints.sum().backward()
    assert torch.isfinite(feats.grad).all() and feats.grad.abs().sum() > 0


def test_rotation_decoder_reproduces_the_shipped_joints(clip):
    joints = features_to_joints_from_rotations(clip["feats"])
    assert joints.shape == (170, 22, 3)
    assert np.abs(joints - clip["joints"]).max() < 1e-5
    batched = features_to_joints_from_rotations(torch.from_numpy(clip["feats"][None]))
    assert (batched[0] - torch.from_numpy(clip["joints"])).abs().max() < 1e-5


def test_feeding_new_joints_back_does_not_reproduce_the_features(clip):
    """Fact sheet Sec. 7 item 13: new_joints lacks the last frame, so the sigma-20 heading
    smoothing changes the tail; rows >= 117 differ, earlier rows still match (up to the
    gaussian's far tail, < 1e-4)."""
    naive = joints_to_features(clip["joints"])  # 170 frames -> 169 rows
    assert naive.shape == (169, 263)
    assert np.abs(naive[:117] - clip["feats"][:117]).max() < 1e-4
    tail = np.abs(naive[117:] - clip["feats"][117:169]).max()
    assert tail > 5e-3


# --------------------------------------------------------------------------------------
# Properties on other clips
# --------------------------------------------------------------------------------------


def _other_clips(clip, rng):
    return {"real": clip["input"], "synthetic": synthetic_clip(rng, 120)}


def test_features_are_invariant_to_yaw_translation_and_uniform_scale(clip, rng):
    for name, joints in _other_clips(clip, rng).items():
        ref = joints_to_features(joints)
        for moved in (yaw(joints, 2.1), yaw(joints, -0.7), joints + [3.0, 0.4, -2.0], joints * 1.37):
            out = joints_to_features(moved)
            np.testing.assert_allclose(out, ref, atol=1e-9, err_msg=name)
        # the float32 path is invariant to float32 accuracy
        out32 = joints_to_features(yaw(joints, 2.1).astype(np.float32))
        assert_slices_close(out32, ref, TOLERANCES | {"contacts": 0.0})


def test_canonical_joints_are_retargeted_floored_centred_and_face_plus_z(clip, rng):
    skel = get_skeleton("t2m")
    for joints in _other_clips(clip, rng).values():
        g = canonical_joints(yaw(joints * 0.8, 1.0) + [1.0, 0.3, 2.0])
        assert abs(g[..., 1].min()) < 1e-12  # on the floor
        np.testing.assert_allclose(g[0, 0, [0, 2]], 0, atol=1e-12)  # XZ origin at frame-0 root
        across = (g[0, 2] - g[0, 1]) + (g[0, 17] - g[0, 16])  # correct convention (r - l)
        forward = np.cross([0, 1, 0], across)
        np.testing.assert_allclose(forward / np.linalg.norm(forward), [0, 0, 1], atol=1e-12)
        target = np.broadcast_to(np.linalg.norm(skel.tgt_offsets, axis=1), g.shape[:2])  # (T, J)
        np.testing.assert_allclose(bone_lengths(g, skel), target, atol=1e-6)


def test_round_trip_returns_the_canonical_positions(clip, rng):
    for joints in _other_clips(clip, rng).values():
        for dtype, tol in ((np.float64, 1e-10), (np.float32, 2e-5)):
            feats = joints_to_features(joints, dtype=dtype)
            g = canonical_joints(joints, dtype=dtype)
            assert np.abs(features_to_joints(feats) - g[:-1]).max() < tol
            assert np.abs(features_to_joints_from_rotations(feats) - g[:-1]).max() < max(tol, 1e-5)


def test_noisy_input_stays_finite_and_well_formed(clip, rng):
    noisy = clip["input"] + rng.normal(scale=0.02, size=clip["input"].shape)
    feats = joints_to_features(noisy)
    assert np.isfinite(feats).all()
    lay = T2M_LAYOUT
    assert set(np.unique(feats[:, lay.contacts])) <= {0.0, 1.0}
    rot = feats[:, lay.rot6d].reshape(-1, 21, 2, 3)
    np.testing.assert_allclose(np.linalg.norm(rot, axis=-1), 1, atol=1e-9)  # columns of rotations
    np.testing.assert_allclose((rot[:, :, 0] * rot[:, :, 1]).sum(-1), 0, atol=1e-9)
    assert np.abs(feats[:, lay.root_rot_vel]).max() <= np.pi / 2


def _smoothed_forward(g):
    """The IK heading straight from the fact sheet: hip-bug across, sigma-20 smoothing of
    the unnormalised forward, then normalised."""
    across = (g[:, 1] - g[:, 2]) + (g[:, 17] - g[:, 16])
    across /= np.linalg.norm(across, axis=1, keepdims=True)
    forward = gaussian_filter1d(np.cross([0.0, 1.0, 0.0], across), 20, axis=0, mode="nearest")
    return forward / np.linalg.norm(forward, axis=1, keepdims=True)


@pytest.mark.parametrize("degrees, expected_flips", [(0, 0), (-1080, 2), (720, 1)])
def test_spins_reproduce_the_official_heading_wrap(clip, degrees, expected_flips):
    """qbetween keeps w >= 0, so r_rot changes hemisphere when the smoothed forward passes
    -Z; at exactly those rows arcsin gives the increment with the wrong sign (official)."""
    joints = spin(clip["input"], degrees)
    feats = joints_to_features(joints)
    g = canonical_joints(joints)
    fw = _smoothed_forward(g)  # (T, 3)
    # heading angle of qbetween(fw, +Z) = 2 atan2(-fw_x, 1 + fw_z): jumps by 2 pi at -Z
    angle = 2 * np.arctan2(-fw[:, 0], 1 + fw[:, 2])
    true_half = np.angle(np.exp(1j * np.diff(angle))) / 2  # wrapped half increments (T-1,)
    crosses = (np.sign(fw[1:, 0]) != np.sign(fw[:-1, 0])) & (fw[1:, 2] < 0) & (fw[:-1, 2] < 0)
    rows = np.arange(1, len(feats))  # row 0 is the identity-root quirk
    flipped = np.abs(feats[rows, 0] + true_half[rows]) < 1e-8
    unflipped = np.abs(feats[rows, 0] - true_half[rows]) < 1e-8
    assert (flipped | unflipped).all()
    np.testing.assert_array_equal(flipped & ~unflipped, crosses[rows])
    assert int(crosses[rows].sum()) == expected_flips
    # the decoder integrates the wrong sign: exact before the first flip, wrong after it
    err = np.abs(features_to_joints(feats) - g[:-1]).max(axis=(1, 2))
    if expected_flips:
        first = rows[crosses[rows]][0]
        assert err[: first + 1].max() < 1e-9 and err[first + 1 :].max() > 1e-2
    else:
        assert err.max() < 1e-9


@pytest.mark.parametrize("T", [2, 3, 4, 5, 41, 400])
def test_clips_of_2_to_400_frames(rng, T):
    """T = 3 is the length where the official torch.cross (no dim) crosses over the time
    axis; here the cross product is always over xyz, so 3 frames behave like any other."""
    joints = synthetic_clip(rng, T)
    feats = joints_to_features(joints)
    assert feats.shape == (T - 1, 263) and np.isfinite(feats).all()
    g = canonical_joints(joints)
    assert np.abs(features_to_joints(feats) - g[:-1]).max() < 1e-10
    np.testing.assert_allclose(joints_to_features(yaw(joints, 1.3) * 0.9), feats, atol=1e-9)


def test_kit_skeleton_gives_251_features_with_user_target_offsets(rng):
    kit = get_skeleton("kit")
    target = synthetic_clip(rng, 2, "kit", offsets=kit.raw_offsets * rng.uniform(0.1, 0.4, (21, 1)))
    tgt = offsets_from_joints(target[0], "kit")
    joints = synthetic_clip(rng, 60, "kit", offsets=kit.raw_offsets * rng.uniform(0.1, 0.4, (21, 1)), root_height=1.0)
    with pytest.warns(UserWarning, match=r"feet_thre=0.05 is in mm², but the target skeleton makes the body .* so it "
                                         r"is in m; pass tgt_offsets \(and joints\) in mm, or feet_thre=5e-08 for m"):
        feats = joints_to_features(joints, "kit", tgt_offsets=tgt)  # a metre-sized KIT body: said, then computed
    assert feats.shape == (59, 251) and np.isfinite(feats).all()
    assert KIT_LAYOUT.contacts == slice(247, 251) and feature_layout("kit").dim == 251
    g = canonical_joints(joints, "kit", tgt_offsets=tgt)
    np.testing.assert_allclose(bone_lengths(g, kit)[0], np.linalg.norm(tgt, axis=1), atol=1e-6)
    assert np.abs(features_to_joints(feats, "kit") - g[:-1]).max() < 1e-10
    assert np.abs(features_to_joints_from_rotations(feats, "kit", tgt_offsets=tgt) - g[:-1]).max() < 1e-6
    # KIT contacts use feet_thre 0.05 on the squared displacement of (fid_l, fid_r)
    d2 = ((g[1:, [19, 20, 14, 15]] - g[:-1, [19, 20, 14, 15]]) ** 2).sum(-1)
    np.testing.assert_array_equal(feats[:, KIT_LAYOUT.contacts], (d2 < 0.05).astype(float))


def test_kit_features_in_millimetres_as_shipped_raise_no_unit_warning(rng):
    """KIT-ML ships millimetres; its feet_thre (0.05) is in mm², HumanML3D's (0.002) in m²."""
    import warnings

    kit = get_skeleton("kit")
    assert (kit.units, get_skeleton("t2m").units) == ("mm", "m")
    target = synthetic_clip(rng, 2, "kit", offsets=kit.raw_offsets * rng.uniform(100, 400, (21, 1)))
    joints = synthetic_clip(rng, 30, "kit", offsets=kit.raw_offsets * rng.uniform(100, 400, (21, 1)), root_height=1000.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        joints_to_features(joints, "kit", tgt_offsets=offsets_from_joints(target[0], "kit"))
        joints_to_features(joints / 1000, "kit", tgt_offsets=offsets_from_joints(target[0] / 1000, "kit"),
                           feet_thre=5e-8)  # metres with a threshold in m²: the user chose
        joints_to_features(synthetic_clip(rng, 30))  # HumanML3D in metres
    with pytest.warns(UserWarning, match=r"feet_thre=0.002 is in m², .* so it is in mm; .* or feet_thre=2000 for mm"):
        joints_to_features(synthetic_clip(rng, 30), tgt_offsets=get_skeleton("t2m").tgt_offsets * 1000)


def test_dtype_follows_the_input_unless_forced(clip):
    x = clip["input"][:20]
    assert joints_to_features(x.astype(np.float32)).dtype == np.float32
    assert joints_to_features(x).dtype == np.float64
    assert joints_to_features((x * 1000).astype(np.int64)).dtype == np.float64
    assert joints_to_features(x, dtype="float32").dtype == np.float32
    assert joints_to_features(torch.from_numpy(x)).dtype == np.float64


# --------------------------------------------------------------------------------------
# Mirroring
# --------------------------------------------------------------------------------------


def test_mirroring_twice_is_the_identity_and_swaps_sides(clip):
    j = clip["input"]
    m = mirror_joints(j)
    np.testing.assert_array_equal(mirror_joints(m), j)
    np.testing.assert_array_equal(m[:, 21], j[:, 20] * [-1, 1, 1])  # right wrist <- left wrist
    np.testing.assert_array_equal(m[:, 0], j[:, 0] * [-1, 1, 1])
    t = torch.from_numpy(j)
    assert torch.equal(mirror_joints(mirror_joints(t)), t)
    # the mirror is a valid clip of the same skeleton
    assert np.isfinite(joints_to_features(m)).all()


@pytest.mark.parametrize(
    "text, mirrored",
    [
        ("A person walks to the left and turns clockwise.", "A person walks to the right and turns counterclockwise."),
        ("Left hand waves; RIGHT foot kicks!", "Right hand waves; LEFT foot kicks!"),
        ("he spins counter-clockwise, then anticlockwise", "he spins clockwise, then clockwise"),
        ("Anti-clockwise circle, leftwards", "Clockwise circle, rightwards"),
        ("stands upright, bright and righteous", "stands upright, bright and righteous"),
        ("a/DET person/NOUN raise/VERB left/ADJ arm/NOUN", "a/DET person/NOUN raise/VERB right/ADJ arm/NOUN"),
    ],
)
def test_mirror_caption_swaps_directions_keeping_case_and_punctuation(text, mirrored):
    assert mirror_caption(text) == mirrored


def test_mirror_caption_twice_is_the_identity_for_left_right_and_clockwise():
    text = "Turn left, then right; walk clockwise and counterclockwise."
    assert mirror_caption(mirror_caption(text)) == text


# --------------------------------------------------------------------------------------
# Bad input
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "joints, match",
    [
        (np.zeros((10, 21, 3)), r"shape \(T, 22, 3\)"),
        (np.zeros((10, 66)), r"shape \(T, 22, 3\)"),
        (np.zeros((1, 22, 3)), "at least 2 frames"),
        ([["a"]], "numeric array"),
    ],
)
def test_bad_joints_raise_one_clear_error(joints, match):
    with pytest.raises(T2MLabError, match=match):
        joints_to_features(joints)


def test_non_finite_joints_name_the_frame(clip):
    for bad in (np.nan, np.inf):
        j = clip["input"][:30].copy()
        j[7, 3, 1] = bad
        with pytest.raises(T2MLabError, match="NaN or inf.*frame 7"):
            joints_to_features(j)


def test_a_shape_of_the_other_skeleton_or_of_smplh_names_the_fix():
    with pytest.raises(T2MLabError, match=r"got \(30, 21, 3\); that is the kit skeleton's size: pass skeleton='kit' "
                                          r"\(--skeleton kit"):
        joints_to_features(np.zeros((30, 21, 3)))
    with pytest.raises(T2MLabError, match=r"got \(30, 22, 3\); that is the t2m skeleton's size: pass skeleton='t2m'"):
        joints_to_features(np.zeros((30, 22, 3)), "kit")
    with pytest.raises(T2MLabError, match=r"got \(30, 52, 3\); HumanML3D keeps the body, the first 22 joints of "
                                          r"SMPL-H's 52: pass joints\[:, :22\]"):
        joints_to_features(np.zeros((30, 52, 3)))
    with pytest.raises(T2MLabError, match=r"got \(30, 251\); that is the kit skeleton's size: pass skeleton='kit'"):
        features_to_joints(np.zeros((30, 251), np.float32))
    with pytest.raises(T2MLabError, match=r"got \(30, 262\)\.$"):  # no size of any skeleton: no hint
        features_to_joints(np.zeros((30, 262), np.float32))


def test_other_bad_arguments_raise_one_clear_error(clip):
    x = clip["input"][:10]
    with pytest.raises(T2MLabError, match="unknown skeleton 'smplx'"):
        joints_to_features(x, "smplx")
    with pytest.raises(T2MLabError, match="offsets_from_joints"):
        joints_to_features(np.zeros((10, 21, 3)), "kit")
    with pytest.raises(T2MLabError, match="float32 or float64"):
        joints_to_features(x, dtype="float16")
    with pytest.raises(T2MLabError, match=r"tgt_offsets must have shape \(22, 3\)"):
        joints_to_features(x, tgt_offsets=np.ones((21, 3)))
    flat = get_skeleton("t2m").tgt_offsets.copy()
    flat[4] = 0
    with pytest.raises(T2MLabError, match="bone 4 \\(left_knee\\) zero length"):
        joints_to_features(x, tgt_offsets=flat)
    collapsed = x.copy()
    collapsed[4, 7] = collapsed[4, 4]
    with pytest.raises(T2MLabError, match="joint 7 \\(left_ankle\\) coincides with its parent in frame 4"):
        joints_to_features(collapsed)
    with pytest.raises(T2MLabError, match=r"\(\.\.\., T, 263\)"):
        features_to_joints(np.zeros((10, 251)))
    with pytest.raises(T2MLabError, match="NaN or inf"):
        features_to_joints(torch.full((3, 263), float("nan")))
    with pytest.raises(T2MLabError, match=r"\(\.\.\., 22, 3\)"):
        mirror_joints(np.zeros((4, 21, 3)))
    with pytest.raises(T2MLabError, match="string"):
        mirror_caption(None)


def test_the_feature_layouts_have_the_official_sizes_and_slices():
    from t2mlab.representation import KIT_LAYOUT, T2M_LAYOUT
    from t2mlab.skeleton import KIT, T2M

    assert (T2M_LAYOUT.dim, KIT_LAYOUT.dim, T2M.feature_dim, KIT.feature_dim) == (263, 251, 263, 251)
    # root 4 | ric (J-1)*3 | rot6d (J-1)*6 | local velocities J*3 | foot contacts 4
    assert (T2M_LAYOUT.ric, T2M_LAYOUT.rot6d, T2M_LAYOUT.local_vel) == (slice(4, 67), slice(67, 193), slice(193, 259))
    assert (KIT_LAYOUT.ric, KIT_LAYOUT.rot6d, KIT_LAYOUT.local_vel) == (slice(4, 64), slice(64, 184), slice(184, 247))
