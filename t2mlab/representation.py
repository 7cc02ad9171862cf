"""The HumanML3D motion representation: joint positions <-> 263-d pose features (251-d KIT).

This is the pose representation of Guo et al., "Generating Diverse and Natural 3D Human
Motions from Text" (CVPR 2022, the "Pose Representation" paragraph of Sec. 5, and the HumanML3D release): per frame, the root's
rotation velocity about Y, its XZ velocity and height, the rotation-invariant joint
positions ("ric"), the local joint rotations as continuous 6D, the joint velocities and
four foot contacts.  The algorithm is the official ``process_file`` of
EricGuo5513/HumanML3D ``motion_representation.ipynb`` as written down in the fact sheet
``humanml3d-representation.md`` (Sec. 3.2, 3.3, 4); every official quirk is reproduced
and marked where it lives:

* retargeting scales by the frame-0 RIGHT-leg length only (``leg_idx``);
* the IK heading uses the hip-order bug ``(l_hip - r_hip) + (r_sh - l_sh)`` and smooths
  the UNnormalised forward with a sigma-20 gaussian (``mode='nearest'``);
* the root rotation of frame 0 is forced to the identity;
* every kinematic chain restarts from the root heading (the arms ignore the spine);
* the root rotation velocity is ``arcsin`` of the y component of the heading increment
  (a half angle), and since ``qbetween`` keeps ``w >= 0`` it flips sign at the row where
  the smoothed forward passes -Z (the "heading wrap");
* the root linear velocity uses the heading of frame t+1, the joint velocities that of t.

Two numeric paths: ``float32`` mirrors the official computation (its ``*_np`` helpers cast
to float32 torch tensors) and ``float64`` is the same algorithm in double precision.  One
deliberate difference: the official ``torch.cross`` without ``dim`` crosses over the wrong
axis for 3-frame clips; here the cross product is always over xyz, so T = 3 is correct
(and differs from the official garbage for that length only).

Shapes (letters of ``t2mlab/__init__.py``): joints (T, J, 3); features (T-1, D).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.ndimage import gaussian_filter1d

from t2mlab import quaternion as Q
from t2mlab.errors import T2MLabError, warn
from t2mlab.skeleton import TGT_SKEL_IDS, Skeleton, forward_kinematics_matrices, get_skeleton, in_millimetres

Array = Any  # numpy.ndarray or torch.Tensor

# sigma of the official heading smoothing (frames); truncate 4 -> radius 80 frames
HEADING_SMOOTH_SIGMA = 20



# --------------------------------------------------------------------------------------
# Feature layout
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FeatureLayout:
    """Column slices of the D-dim pose feature (fact sheet Sec. 3.3)."""

    num_joints: int
    root_rot_vel: slice  # 1: arcsin(y of heading increment), half-angle radians
    root_lin_vel: slice  # 2: root (x, z) velocity in the heading of t+1
    root_y: slice  # 1: root height
    ric: slice  # 3(J-1): joints 1..J-1, root-XZ-relative, heading removed
    rot6d: slice  # 6(J-1): local rotations of bones parent->j, j = 1..J-1
    local_vel: slice  # 3J: joint velocities in the heading of t
    contacts: slice  # 4: fid_l[0], fid_l[1], fid_r[0], fid_r[1]

    @property
    def dim(self) -> int:
        return self.contacts.stop

    @property
    def root(self) -> slice:
        """The 4 root columns (rot vel, lin vel, height)."""
        return slice(0, self.root_y.stop)

    @property
    def slices(self) -> dict[str, slice]:
        """Name -> slice, in column order (also the 7 groups of the HumanML3D Std)."""
        names = ("root_rot_vel", "root_lin_vel", "root_y", "ric", "rot6d", "local_vel", "contacts")
        return {n: getattr(self, n) for n in names}


def _make_layout(J: int) -> FeatureLayout:
    a = 4
    b = a + 3 * (J - 1)
    c = b + 6 * (J - 1)
    d = c + 3 * J
    return FeatureLayout(
        J, slice(0, 1), slice(1, 3), slice(3, 4), slice(a, b), slice(b, c), slice(c, d), slice(d, d + 4)
    )


T2M_LAYOUT = _make_layout(22)
KIT_LAYOUT = _make_layout(21)


def feature_layout(skeleton: "str | Skeleton" = "t2m") -> FeatureLayout:
    """The feature column slices for a skeleton ("t2m": 263-d, "kit": 251-d)."""
    return _make_layout(get_skeleton(skeleton).num_joints)


def feature_slices(skeleton: "str | Skeleton" = "t2m") -> dict[str, slice]:
    """Name -> column slice (root_rot_vel, root_lin_vel, root_y, ric, rot6d, local_vel, contacts)."""
    return feature_layout(skeleton).slices


# --------------------------------------------------------------------------------------
# Input checks (the boundary)
# --------------------------------------------------------------------------------------


def _to_numpy(x: Array, what: str) -> np.ndarray:
    if Q._is_torch(x):
        x = x.detach().cpu().numpy()
    try:
        a = np.asarray(x)
    except Exception:  # ragged lists and the like
        raise T2MLabError(f"{what} must be a numeric array; got {type(x).__name__}.") from None
    if a.dtype == object or not (np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)):
        raise T2MLabError(f"{what} must be a numeric array; got dtype {a.dtype}.")
    return a


def _path_dtype(a: np.ndarray, dtype) -> np.dtype:
    if dtype is None:
        return np.dtype(np.float32) if a.dtype == np.float32 else np.dtype(np.float64)
    dt = np.dtype(dtype)
    if dt not in (np.dtype(np.float32), np.dtype(np.float64)):
        raise T2MLabError(f"dtype must be float32 or float64, got {dt}.")
    return dt


def _other_skeleton(skel: Skeleton, size: int, attr: str) -> str:
    """`` (the size of skeleton X: pass skeleton='X', --skeleton X)`` when another skeleton has ``size``."""
    from t2mlab.skeleton import SKELETONS

    for name, other in SKELETONS.items():
        if name != skel.name and getattr(other, attr) == size:
            return f"; that is the {name} skeleton's size: pass skeleton={name!r} (--skeleton {name} on the command line)"
    return ""


def _check_joints(joints: Array, skel: Skeleton) -> np.ndarray:
    a = _to_numpy(joints, "joints")
    J = skel.num_joints
    if a.ndim != 3 or a.shape[1] != J or a.shape[2] != 3:
        hint = ""
        if a.ndim == 3 and a.shape[2] == 3:
            hint = _other_skeleton(skel, a.shape[1], "num_joints")
            if not hint and skel.name == "t2m" and a.shape[1] > J:  # e.g. SMPL-H's 52 joints from AMASS
                hint = f"; HumanML3D keeps the body, the first {J} joints of SMPL-H's 52: pass joints[:, :{J}]"
        elif a.ndim == 2 and a.shape[1] == skel.feature_dim:  # a features file given where joints belong
            hint = (f"; that is a ({skel.feature_dim}-d) features array, not joints: these are features already "
                    "(`python -m t2mlab joints` turns features into joints)")
        raise T2MLabError(
            f"joints must have shape (T, {J}, 3) for skeleton {skel.name!r} ({skel.name} has {J} joints), "
            f"got {a.shape}{hint}."
        )
    if a.shape[0] < 2:
        raise T2MLabError(f"joints must have at least 2 frames (features are frame differences), got {a.shape[0]}.")
    if not np.isfinite(a).all():
        t = int(np.argwhere(~np.isfinite(a))[0, 0])
        raise T2MLabError(f"joints contain NaN or inf (first at frame {t}); clean or drop those frames first.")
    return a


def _check_offsets(tgt_offsets: Array | None, skel: Skeleton) -> np.ndarray:
    if tgt_offsets is None:
        if skel.tgt_offsets is None:
            raise T2MLabError(
                f"skeleton {skel.name!r} has no built-in target offsets; pass "
                f"tgt_offsets=t2mlab.skeleton.offsets_from_joints(target_clip[0], {skel.name!r}) "
                f"built from frame 0 of the dataset's target clip ({skel.name}: {TGT_SKEL_IDS.get(skel.name, '?')}); "
                "on the command line, save those offsets with numpy.save and pass --tgt-offsets OFF.npy."
            )
        return skel.tgt_offsets
    o = _to_numpy(tgt_offsets, "tgt_offsets").astype(np.float32)
    if o.shape != (skel.num_joints, 3):
        raise T2MLabError(
            f"tgt_offsets must have shape ({skel.num_joints}, 3) for skeleton {skel.name!r}, got {o.shape}."
        )
    if not np.isfinite(o).all():
        raise T2MLabError("tgt_offsets contain NaN or inf; rebuild them with offsets_from_joints.")
    zero = [j for j in range(1, skel.num_joints) if not np.abs(o[j]).max() > 0]
    if zero:
        raise T2MLabError(
            f"tgt_offsets give bone {zero[0]} ({skel.joint_names[zero[0]]}) zero length; rebuild them "
            "with offsets_from_joints from a frame where no joints coincide."
        )
    return o


# --------------------------------------------------------------------------------------
# Steps 1-4: retarget, floor, XZ origin, face +Z
# --------------------------------------------------------------------------------------


def _bone_arrays(skel: Skeleton):
    bones = skel.bones
    parents = np.array([a for a, _ in bones])
    children = np.array([b for _, b in bones])
    return parents, children


def _retarget(p: np.ndarray, skel: Skeleton, tgt: np.ndarray, dt: np.dtype) -> np.ndarray:
    """uniform_skeleton: frame-0 leg-length scale, then IK (no smoothing) + FK on tgt offsets.

    Shapes: p (T, J, 3) float64 -> (T, J, 3) float64
    """
    parents, children = _bone_arrays(skel)
    vec = p[:, children] - p[:, parents]  # (T, J-1, 3)
    length = np.sqrt(Q._sum_last(vec * vec))  # (T, J-1)
    if (length <= 0).any():
        t, k = np.argwhere(length <= 0)[0]
        j = int(children[k])
        raise T2MLabError(
            f"joint {j} ({skel.joint_names[j]}) coincides with its parent in frame {int(t)}; "
            "bones need a non-zero length to have a direction."
        )
    # Official get_offsets_joints stores the source offsets as float32 (frame 0 only).
    l1, l2 = skel.leg_idx
    src0 = np.zeros(skel.num_joints, dtype=dt)
    src0[children] = length[0].astype(dt)
    src_leg = src0[l1] + src0[l2]
    tgt_leg = np.abs(tgt[l1]).max().astype(dt) + np.abs(tgt[l2]).max().astype(dt)
    scale = tgt_leg / src_leg
    # IK then FK: each bone keeps its direction, rotated from the raw direction by the
    # shortest arc (the IK root rotation cancels in FK), so each new bone vector is
    # qrot(qbetween(raw_b, dir_b), tgt_b).  For target offsets along the raw directions
    # (always, when built by offsets_from_joints) that is exactly dir_b * |tgt_b|.
    raw = skel.raw_offsets[children]  # (J-1, 3)
    tgt_c = tgt[children].astype(np.float64)  # (J-1, 3)
    tgt_len = np.sqrt(Q._sum_last(tgt_c * tgt_c))  # (J-1,)
    dirs = vec / length[..., None]  # (T, J-1, 3)
    if np.allclose(raw * tgt_len[:, None], tgt_c, rtol=0, atol=1e-7):
        bone = dirs * tgt_len[:, None]  # (T, J-1, 3)
    else:
        rot = Q.qbetween(raw.astype(dt), dirs.astype(dt))  # (T, J-1, 4)
        bone = Q.qrot(rot, tgt_c.astype(dt)).astype(np.float64)  # (T, J-1, 3)
    out = np.empty_like(p)
    out[:, 0] = p[:, 0] * np.float64(scale)  # the whole root trajectory, y included
    for k, (a, b) in enumerate(zip(parents, children)):  # chain order: parents come first
        out[:, b] = out[:, a] + bone[:, k]
    return out


def _face_z(p: np.ndarray, skel: Skeleton, dt: np.dtype) -> np.ndarray:
    """Floor, XZ origin, then rotate so frame 0 faces +Z (correct hip convention).

    Shapes: p (T, J, 3) float64 -> (T, J, 3) dt
    """
    p = p.copy()
    p[:, :, 1] -= p[:, :, 1].min()  # put on floor (global min over frames and joints)
    p0 = p[0].copy()
    p[:, :, 0] -= p0[0, 0]  # XZ origin at the frame-0 root
    p[:, :, 2] -= p0[0, 2]
    r_hip, l_hip, sdr_r, sdr_l = skel.face_joint_indx
    across = (p0[r_hip] - p0[l_hip]) + (p0[sdr_r] - p0[sdr_l])  # (3,)
    across = across / np.sqrt((across**2).sum())
    forward = np.cross(np.array([0.0, 1.0, 0.0]), across)
    norm = np.sqrt((forward**2).sum())
    if not norm > 1e-12:
        raise T2MLabError(
            "cannot tell which way frame 0 faces (the hip and shoulder lines are vertical); "
            "pass a clip whose first frame stands upright."
        )
    forward = forward / norm
    q = Q.qbetween(forward.astype(dt), np.array([0.0, 0.0, 1.0], dtype=dt))  # (4,), float32 as official
    return Q.qrot(q, p.astype(dt))  # (T, J, 3)


def canonical_joints(
    joints: Array,
    skeleton: "str | Skeleton" = "t2m",
    *,
    tgt_offsets: Array | None = None,
    dtype=None,
) -> np.ndarray:
    """The positions the features describe: retargeted, on the floor, XZ origin, facing +Z.

    Steps 1-4 of the official ``process_file`` (its ``global_positions``):
    ``features_to_joints(joints_to_features(j))`` returns ``canonical_joints(j)[:-1]``.

    Shapes: joints (T, J, 3) -> (T, J, 3)
    """
    skel = get_skeleton(skeleton)
    a = _check_joints(joints, skel)
    dt = _path_dtype(a, dtype)
    tgt = _check_offsets(tgt_offsets, skel)
    return _face_z(_retarget(a.astype(np.float64), skel, tgt, dt), skel, dt)


# --------------------------------------------------------------------------------------
# Steps 5-9: the features
# --------------------------------------------------------------------------------------


def _heading(g: np.ndarray, skel: Skeleton, dt: np.dtype) -> np.ndarray:
    """Root quaternion per frame: qbetween(smoothed hip-bug forward, +Z), identity at frame 0.

    Shapes: g (T, J, 3) -> (T, 4)
    """
    # Official IK unpacks face_joint_indx as (l_hip, r_hip, sdr_r, sdr_l): the hip term is
    # (left - right) while the shoulder term is (right - left).  Bug kept for parity.
    l_hip, r_hip, sdr_r, sdr_l = skel.face_joint_indx
    across = (g[:, r_hip] - g[:, l_hip]) + (g[:, sdr_r] - g[:, sdr_l])  # (T, 3)
    across = across / np.sqrt(Q._sum_last(across**2))[:, None]
    # forward = y x across, in float64 like the official np.cross with an int array.
    across = across.astype(np.float64)
    forward = np.stack([across[:, 2], np.zeros(len(across)), -across[:, 0]], axis=-1)  # (T, 3)
    # Smooth the UNnormalised forward, then normalise (official order).
    forward = gaussian_filter1d(forward, HEADING_SMOOTH_SIGMA, axis=0, mode="nearest")
    forward = forward / np.sqrt(Q._sum_last(forward**2))[:, None]
    target = np.array([0.0, 0.0, 1.0], dtype=dt)
    root_quat = Q.qbetween(forward.astype(dt), target)  # (T, 4)
    root_quat[0] = (1.0, 0.0, 0.0, 0.0)  # official: frame-0 root forced to identity
    return root_quat


def _local_rotations(g: np.ndarray, root_quat: np.ndarray, skel: Skeleton, dt: np.dtype) -> np.ndarray:
    """IK: local rotation of bone parent->j at index j, chains restarting from the root heading.

    Shapes: g (T, J, 3), root_quat (T, 4) -> (T, J, 4)
    """
    parents, children = _bone_arrays(skel)
    v = g[:, children] - g[:, parents]  # (T, J-1, 3)
    v = Q.normalize(v)
    glob = np.empty(g.shape[:2] + (4,), dtype=dt)  # (T, J, 4)
    glob[:, 0] = root_quat
    # Shortest arc from the raw direction: no twist is ever recovered.
    glob[:, children] = Q.qbetween(skel.raw_offsets[children].astype(dt), v)
    # R before bone a->b is the root for a chain's first bone (official restart, so the arm
    # chains at spine3 are relative to the root heading, not spine3), else the global
    # rotation of a (official R <- R * local equals it).
    start = np.array(skel.chain_start_child)
    prev = np.where(start[children], 0, parents)
    quat = np.empty_like(glob)
    quat[:, 0] = root_quat
    quat[:, children] = Q.qmul(Q.qinv(glob[:, prev]), glob[:, children])
    return quat


def _check_units(g: np.ndarray, skel: Skeleton) -> None:
    """Warn when the retargeted body's size says another unit than the one ``skel.feet_thre``
    is in (KIT-ML: mm²; HumanML3D: m²): every frame would then count as a foot contact, or none.

    Shapes: g (T, J, 3)
    """
    extent = float(np.ptp(g[..., 1]))
    seen = "mm" if in_millimetres(g) else "m"
    if seen != skel.units:
        warn(f"the {skel.name} feature extraction's foot-contact threshold feet_thre={skel.feet_thre} is in "
             f"{skel.units}², but the target skeleton makes the body {extent:.3g} units tall, so it is in {seen}; "
             f"pass tgt_offsets (and joints) in {skel.units}, or feet_thre={skel.feet_thre * (1e6 if seen == 'mm' else 1e-6):g} "
             f"for {seen}")


def joints_to_features(
    joints: Array,
    skeleton: "str | Skeleton" = "t2m",
    *,
    tgt_offsets: Array | None = None,
    feet_thre: float | None = None,
    dtype=None,
) -> np.ndarray:
    """HumanML3D pose features of a clip (official ``process_file``, quirks included).

    ``skeleton`` "t2m" gives 263 columns, "kit" 251 (KIT needs ``tgt_offsets``, see
    ``skeleton.offsets_from_joints``).  ``feet_thre`` defaults to the skeleton's (0.002 /
    0.05): a contact is a squared per-frame displacement strictly below it.  The numeric
    path is float32 (as official) for float32 input, float64 otherwise; ``dtype`` forces one.
    Column slices: ``feature_layout(skeleton)``.

    Shapes: joints (T, J, 3) -> (T-1, D)
    """
    skel = get_skeleton(skeleton)
    a = _check_joints(joints, skel)
    dt = _path_dtype(a, dtype)
    tgt = _check_offsets(tgt_offsets, skel)
    thre = skel.feet_thre if feet_thre is None else float(feet_thre)
    T, J = a.shape[:2]

    g = _face_z(_retarget(a.astype(np.float64), skel, tgt, dt), skel, dt)  # (T, J, 3) global_positions
    if feet_thre is None:
        _check_units(g, skel)

    # 5. Foot contacts: squared displacement (x^2 + y^2 + z^2) < thre, compared in float64.
    fid = list(skel.fid_l) + list(skel.fid_r)
    d = g[1:, fid] - g[:-1, fid]  # (T-1, 4, 3)
    d2 = d[..., 0] ** 2 + d[..., 1] ** 2 + d[..., 2] ** 2  # (T-1, 4)
    contacts = (d2.astype(np.float64) < thre).astype(dt)  # (T-1, 4)

    # 6. IK with the smoothed, hip-bug heading.
    r_rot = _heading(g, skel, dt)  # (T, 4)
    quat = _local_rotations(g, r_rot, skel, dt)  # (T, J, 4)
    rot6d = Q.quat_to_cont6d(quat[:-1, 1:]).reshape(T - 1, -1)  # (T-1, 6(J-1)) last pose dropped

    # 7. Root: linear velocity in the heading of t+1; rotation velocity as a half angle.
    lin_vel = Q.qrot(r_rot[1:], g[1:, 0] - g[:-1, 0])[:, [0, 2]]  # (T-1, 2)
    r_vel = Q.qmul(r_rot[1:], Q.qinv(r_rot[:-1]))  # (T-1, 4)
    # arcsin of y, a half angle (official); the clip only guards rounding just past +-1.
    rot_vel = np.arcsin(np.clip(r_vel[:, 2:3], -1, 1))  # (T-1, 1)

    # 8. ric: XZ relative to the root (y stays absolute height), heading removed.
    # 9. Joint velocities in the heading of t (not t+1 as for the root: official).
    # Both rotate by the heading of frame t and only rows 0..T-2 are kept, so one qrot.
    rel = g[:-1].copy()  # (T-1, J, 3)
    rel[..., 0] -= g[:-1, 0:1, 0]
    rel[..., 2] -= g[:-1, 0:1, 2]
    both = Q.qrot(r_rot[:-1, None], np.concatenate([rel, g[1:] - g[:-1]], axis=1))  # (T-1, 2J, 3)
    root_y = both[:, 0, 1:2]  # (T-1, 1)
    ric = both[:, 1:J].reshape(T - 1, -1)  # (T-1, 3(J-1))
    local_vel = both[:, J:].reshape(T - 1, -1)  # (T-1, 3J)

    feats = np.concatenate(
        [rot_vel, lin_vel, root_y, ric, rot6d, local_vel, contacts], axis=-1
    )  # (T-1, D)
    return feats.astype(dt, copy=False)


# --------------------------------------------------------------------------------------
# Decoders (official recover_root_rot_pos / recover_from_ric / recover_from_rot)
# --------------------------------------------------------------------------------------


def _check_features(features: Array, skel: Skeleton):
    if Q._is_torch(features):
        import torch

        f = features
        if not torch.is_floating_point(f):
            f = f.double()
        finite = bool(torch.isfinite(f).all())
    else:
        f = _to_numpy(features, "features")
        if not np.issubdtype(f.dtype, np.floating):
            f = f.astype(np.float64)
        finite = bool(np.isfinite(f).all())
    D = skel.feature_dim
    if f.ndim < 2 or f.shape[-1] != D:
        hint = _other_skeleton(skel, f.shape[-1], "feature_dim") if f.ndim >= 2 else ""
        raise T2MLabError(
            f"features must have shape (..., T, {D}) for skeleton {skel.name!r}, got {tuple(f.shape)}{hint}."
        )
    if f.shape[-2] < 1:
        raise T2MLabError("features must have at least 1 frame, got 0.")
    if not finite:
        raise T2MLabError("features contain NaN or inf; check the file or the model output.")
    return f


def _cat(xs, axis, like):
    if Q._is_torch(like):
        import torch

        return torch.cat(xs, dim=axis)
    return np.concatenate(xs, axis=axis)


def _cumsum(x, axis):
    if Q._is_torch(x):
        import torch

        return torch.cumsum(x, dim=axis)
    return np.cumsum(x, axis=axis)


def _recover_root(f):
    """Heading quaternion and root position from the 4 root columns.

    theta[0] = 0, theta[t] = sum_{s<t} f[s, 0]; quat = (cos theta, 0, sin theta, 0), a
    rotation by 2 theta about +Y (the features hold half angles).

    Shapes: f (..., T, D) -> quat (..., T, 4), root (..., T, 3)
    """
    zero = f[..., :1, 0] * 0  # (..., 1)
    ang = _cat([zero, _cumsum(f[..., :-1, 0], -1)], -1, f)  # (..., T)
    if Q._is_torch(f):
        import torch

        c, s = torch.cos(ang), torch.sin(ang)
    else:
        c, s = np.cos(ang), np.sin(ang)
    quat = Q._stack([c, s * 0, s, s * 0], c)  # (..., T, 4)
    vel = Q._stack([f[..., :-1, 1], f[..., :-1, 1] * 0, f[..., :-1, 2]], f)  # (..., T-1, 3)
    step = Q.qrot(Q.qinv(quat[..., 1:, :]), vel)  # (..., T-1, 3) world-frame steps
    xz = _cat([f[..., :1, 1:4] * 0, _cumsum(step, -2)], -2, f)  # (..., T, 3)
    root = Q._stack([xz[..., 0], f[..., 3], xz[..., 2]], f)  # (..., T, 3) y = root height
    return quat, root


def features_to_joints(features: Array, skeleton: "str | Skeleton" = "t2m") -> Array:
    """Joint positions from features by root integration + ric (official ``recover_from_ric``).

    This is how the dataset's ``new_joints`` were made.  numpy in, numpy out; torch in,
    torch out (differentiable); the dtype is kept.

    Shapes: features (..., T, D) -> (..., T, J, 3)
    """
    skel = get_skeleton(skeleton)
    f = _check_features(features, skel)
    J = skel.num_joints
    lay = feature_layout(skel)
    quat, root = _recover_root(f)  # (..., T, 4), (..., T, 3)
    ric = f[..., lay.ric].reshape(tuple(f.shape[:-1]) + (J - 1, 3))  # (..., T, J-1, 3)
    pos = Q.qrot(Q.qinv(quat[..., None, :]), ric)  # (..., T, J-1, 3)
    off = Q._stack([root[..., 0], root[..., 0] * 0, root[..., 2]], root)[..., None, :]  # (..., T, 1, 3)
    pos = pos + off
    return _cat([root[..., None, :], pos], -2, f)  # (..., T, J, 3)


def features_to_joints_from_rotations(
    features: Array, skeleton: "str | Skeleton" = "t2m", tgt_offsets: Array | None = None
) -> Array:
    """Joint positions by FK through the 6D rotations (official ``recover_from_rot``).

    The root rotation is the integrated heading; joints 1..J-1 use the rot6d columns and the
    official chains (each restarting from the root).  Bone lengths come from ``tgt_offsets``
    (default: the skeleton's target skeleton; required for KIT).

    Shapes: features (..., T, D) -> (..., T, J, 3)
    """
    skel = get_skeleton(skeleton)
    f = _check_features(features, skel)
    tgt = _check_offsets(tgt_offsets, skel)
    J = skel.num_joints
    lay = feature_layout(skel)
    quat, root = _recover_root(f)  # (..., T, 4), (..., T, 3)
    root6d = Q.quat_to_cont6d(quat)[..., None, :]  # (..., T, 1, 6)
    rot6d = f[..., lay.rot6d].reshape(tuple(f.shape[:-1]) + (J - 1, 6))  # (..., T, J-1, 6)
    mats = Q.cont6d_to_matrix(_cat([root6d, rot6d], -2, f))  # (..., T, J, 3, 3)
    return forward_kinematics_matrices(mats, root, tgt, skel, official_chains=True)  # (..., T, J, 3)


# --------------------------------------------------------------------------------------
# Mirroring (the HumanML3D "M" copies)
# --------------------------------------------------------------------------------------


def mirror_joints(joints: Array, skeleton: "str | Skeleton" = "t2m") -> Array:
    """Left-right mirror: x negated and every left joint swapped with its right partner.

    As the official ``raw_pose_processing`` builds the ``M``-prefixed clips; mirroring twice
    is the identity.  numpy or torch.

    Shapes: joints (..., J, 3) -> (..., J, 3)
    """
    skel = get_skeleton(skeleton)
    if not Q._is_torch(joints):
        joints = _to_numpy(joints, "joints")
    if joints.ndim < 2 or joints.shape[-2] != skel.num_joints or joints.shape[-1] != 3:
        raise T2MLabError(
            f"joints must have shape (..., {skel.num_joints}, 3) for skeleton {skel.name!r}, got {tuple(joints.shape)}."
        )
    out = joints[..., list(skel.mirror_index), :]  # (..., J, 3) copy
    out[..., 0] = -out[..., 0]
    return out


_MIRROR_WORDS = {
    "left": "right",
    "right": "left",
    "leftward": "rightward",
    "rightward": "leftward",
    "leftwards": "rightwards",
    "rightwards": "leftwards",
    "leftmost": "rightmost",
    "rightmost": "leftmost",
    "clockwise": "counterclockwise",
    "counterclockwise": "clockwise",
    "counter-clockwise": "clockwise",
    "counter clockwise": "clockwise",
    "anticlockwise": "clockwise",
    "anti-clockwise": "clockwise",
}
# Longest first so "counter-clockwise" wins over "clockwise"; \b keeps "upright", "bright".
_MIRROR_RE = re.compile(
    r"\b(" + "|".join(re.escape(w) for w in sorted(_MIRROR_WORDS, key=len, reverse=True)) + r")\b",
    re.IGNORECASE,
)


def _match_case(src: str, word: str) -> str:
    if src.isupper() and len(src) > 1:
        return word.upper()
    if src[0].isupper():
        return word[0].upper() + word[1:]
    return word


def mirror_caption(text: str) -> str:
    """Caption of the mirrored motion: left<->right, clockwise<->counterclockwise.

    Handles leftward(s)/leftmost, counter-clockwise / counter clockwise / anticlockwise /
    anti-clockwise (all become "clockwise"), keeps case and punctuation, and works on
    tagged token strings ("left/ADJ").  Idioms such as "right away" are swapped too: the
    caption vocabulary of HumanML3D is about directions.
    """
    if not isinstance(text, str):
        raise T2MLabError(f"caption must be a string, got {type(text).__name__}.")
    return _MIRROR_RE.sub(lambda m: _match_case(m.group(0), _MIRROR_WORDS[m.group(0).lower()]), text)
