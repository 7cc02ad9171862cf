"""BVH export of a motion on the HumanML3D (or KIT-ML) skeleton, and a small BVH reader with its own FK.

BVH (Biovision Hierarchy) is the motion format animation tools (Blender, MotionBuilder,
Maya) open: a joint tree with fixed OFFSETs, then per frame the root position and one
Euler rotation per joint, each rotating the joint's CHILD offsets. HumanML3D instead stores
per bone ``parent -> j`` a rotation at the child index, and in the official code every
kinematic chain restarts from the root heading (the arm chains start at spine3 but ignore
the spine; humanml3d-representation.md Sec. 3.2 step 6 and Sec. 4). So the export:

1. gets one GLOBAL rotation ``G[j]`` per bone ``parent(j) -> j`` and the joint positions:
   * ``source="rot6d"`` (features): ``G`` by the official per-chain composition of the
     integrated heading and the 6D locals (cols 67:193), positions by the same FK with the
     target offsets (= the official ``recover_from_rot``);
   * ``source="ik"`` (joints): ``G[j]`` = shortest arc from the raw bone direction to the
     observed one (no twist, like the official IK);
2. turns them into a proper tree: a joint with ONE child gets that child bone's ``G``; a
   leaf keeps its own bone's ``G`` (its End Site continues the bone); the two joints with
   several children (pelvis: hips + spine1; spine3: neck + collars) get the rotation that
   best maps their child offsets onto the observed child bones (Kabsch), with those child
   OFFSETs fitted once per clip (their lengths are the target's, their directions the
   clip's mean pelvis / chest shape, starting from frame 0); ``multi_child="exact"``
   instead adds a zero-length helper joint per such child bone that carries its own ``G``
   (what it does and does not fix: see Limits);
3. writes local rotations ``inv(R_parent) R_joint`` as ZXY Euler angles in degrees.

Limits (documented, not hidden): bone lengths are fixed (target skeleton, or a clip's mean
lengths with ``offsets="mean"``), so joints whose input bone lengths vary (``ric``-decoded
generated motions) are placed at the fixed length; positions carry no twist, so the IK
path's rotations are twist-free (a forearm's roll is lost); a multi-child joint is rigid,
so a non-rigid pelvis / chest (possible in generated motions) leaves a small residual that
shifts the hips / neck / collars and their subtrees (``write_bvh`` returns it). For real
HumanML3D clips (rigid by construction) the round trip is exact to float precision.

``multi_child="exact"`` removes the rigid-fit part only, not the fixed-length part: every
bone of the file then points exactly along the source bone, but with the file's length.
So it round-trips any motion with CONSTANT bone lengths exactly, however its pelvis / chest
deform. When lengths vary per frame, each bone misplaces its child by ``|source length -
file length|`` along the bone and these errors add up down each chain (exact at the hips
does not make the knees exact). The rigid fit's residual can partly cancel them: in
``ric``-decoded motions a hip joint placed too far from the pelvis tends to be too close to
its knee, and a rigid pelvis that does not follow the hip keeps the leg nearer the source.
So on a generated motion "exact" lowers the error at the 6 children of the pelvis / chest
but need not lower the mean over all joints; re-exporting the joints read back from an
"exact" file (constant lengths, same bone directions) separates the two sources.

Units are metres times ``scale`` (``scale=100`` gives the centimetres some tools expect).
A motion in millimetres (KIT-ML ships its joints, and so its features, in millimetres: a body
more than ``MM_THRESHOLD`` units tall, ``skeleton.in_millimetres``, the renderers' rule) is converted to metres first,
so a KIT-ML file is in metres like a HumanML3D one and ``residual_m`` is in metres; pass
``scale=1000`` for a file in millimetres. An ``offsets`` array is judged by its own size (the
skeleton it builds), so millimetre joints may come with metre offsets and the other way round.
A body that is then not 0.25-3 m tall (centimetres read as millimetres) is warned about.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from t2mlab.errors import T2MLabError, warn
from t2mlab.skeleton import TGT_SKEL_IDS, in_millimetres
from t2mlab.viz.style import atomic_output, check_fps

EULER_ORDER = "ZXY"  # channel order Zrotation Xrotation Yrotation (the common CMU layout)


def _children(parents) -> list[list[int]]:
    kids: list[list[int]] = [[] for _ in parents]
    for j, p in enumerate(parents):
        if p >= 0:
            kids[p].append(j)
    return kids


def _normalize(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(n, 1e-12)


def _shortest_arc(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotation matrices taking unit vector(s) ``a`` to unit vectors ``b`` by the shortest arc.

    Rodrigues form; for opposite vectors it turns by pi about an axis perpendicular to ``a``.

    Shapes: a (3,) or (..., 3), b (..., 3) -> (..., 3, 3)
    """
    a, b = np.broadcast_arrays(_normalize(np.asarray(a, float)), _normalize(np.asarray(b, float)))
    v = np.cross(a, b)  # (..., 3)
    c = (a * b).sum(-1)  # (..., )
    K = np.zeros(v.shape[:-1] + (3, 3))
    K[..., 0, 1], K[..., 0, 2], K[..., 1, 0] = -v[..., 2], v[..., 1], v[..., 2]
    K[..., 1, 2], K[..., 2, 0], K[..., 2, 1] = -v[..., 0], -v[..., 1], v[..., 0]
    factor = 1.0 / np.maximum(1.0 + c, 1e-12)
    R = np.eye(3) + K + (K @ K) * factor[..., None, None]
    opposite = c < -1.0 + 1e-9
    if opposite.any():
        helper = np.where(np.abs(a[opposite][:, :1]) < 0.9, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
        axis = _normalize(np.cross(a[opposite], helper))
        R[opposite] = 2.0 * axis[:, :, None] * axis[:, None, :] - np.eye(3)  # rotation by pi
    return R


def _kabsch(rest: np.ndarray, obs: np.ndarray) -> np.ndarray:
    """Rotations R minimising sum_k |R rest_k - obs_k|^2 (per frame).

    Shapes: rest (K, 3), obs (T, K, 3) -> (T, 3, 3)
    """
    H = np.einsum("ki,tkj->tij", rest, obs)  # (T, 3, 3) cross-covariance
    U, _, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(np.einsum("tij,tjk->tik", U, Vt).transpose(0, 2, 1)))
    D = np.zeros_like(H)
    D[:, 0, 0], D[:, 1, 1], D[:, 2, 2] = 1.0, 1.0, d
    return np.einsum("tji,tjk,tkl->til", Vt, D, U.transpose(0, 2, 1))  # V D U^T


def _global_rotations_from_features(features: np.ndarray, skel, offsets: np.ndarray):
    """Per-bone global rotations and positions from features (official recover_from_rot).

    Shapes: features (T, D) -> G (T, J, 3, 3), positions (T, J, 3)
    """
    from t2mlab import quaternion as Q
    from t2mlab.representation import feature_layout, features_to_joints

    lay = feature_layout(skel)
    T, J = features.shape[0], skel.num_joints
    # Heading as in features_to_joints: theta[t] = sum_{s<t} f[s, 0] (half angles), a turn
    # by 2 theta about +Y.
    theta = np.concatenate([[0.0], np.cumsum(features[:-1, 0])])  # (T,)
    heading = Q.quat_to_matrix(np.stack([np.cos(theta), 0 * theta, np.sin(theta), 0 * theta], -1))  # (T, 3, 3)
    local = Q.cont6d_to_matrix(features[:, lay.rot6d].reshape(T, J - 1, 6))  # (T, J-1, 3, 3) bones 1..J-1
    root = np.asarray(features_to_joints(features, skel), dtype=np.float64)[:, 0]  # (T, 3)
    G = np.zeros((T, J, 3, 3))
    G[:, 0] = heading
    pos = np.zeros((T, J, 3))
    pos[:, 0] = root
    for chain in skel.kinematic_chain:
        R = heading  # official quirk: every chain, the arms included, restarts from the root
        for a, b in zip(chain[:-1], chain[1:]):
            R = R @ local[:, b - 1]
            G[:, b] = R
            pos[:, b] = pos[:, a] + np.einsum("tij,j->ti", R, offsets[b])
    return G, pos


def _global_rotations_from_joints(joints: np.ndarray, skel) -> np.ndarray:
    """Per-bone shortest-arc global rotations from positions (official IK, no twist).

    Shapes: joints (T, J, 3) -> G (T, J, 3, 3) (G[:, 0] = identity)
    """
    T, J = joints.shape[:2]
    G = np.tile(np.eye(3), (T, J, 1, 1))
    for j, p in enumerate(skel.parents):
        if p >= 0:
            G[:, j] = _shortest_arc(np.asarray(skel.raw_offsets[j], float), joints[:, j] - joints[:, p])
    return G


def _rest_pose(offsets: np.ndarray, skel) -> np.ndarray:
    """Joint positions of the skeleton that ``offsets`` describe (each joint its parent plus its
    offset), to judge their units by the body's size. Shapes: offsets (J, 3) -> (J, 3)"""
    pos = np.zeros_like(offsets, dtype=np.float64)
    for a, b in skel.bones:  # parents come first
        pos[b] = pos[a] + offsets[b]
    return pos


def _other_skeleton_hint(skel, shape) -> str:
    """``"; that is the kit skeleton's ...: pass skeleton='kit'"`` when ``shape`` fits another skeleton."""
    from t2mlab.skeleton import SKELETONS

    for name, other in SKELETONS.items():
        if name == skel.name:
            continue
        if (len(shape) == 2 and shape[1] == other.feature_dim) or (len(shape) == 3 and tuple(shape[1:]) == (other.num_joints, 3)):
            return f"; that is the {name} skeleton's size: pass skeleton={name!r}"
    return ""


def _check_scale(scale: Any) -> float:
    """The length factor of a BVH file: a finite number above 0, else a ``T2MLabError``."""
    if isinstance(scale, bool) or not isinstance(scale, (int, float, np.number)) or not np.isfinite(scale) or scale <= 0:
        raise T2MLabError(f"scale must be a finite positive number (1 for metres, 100 for a file in centimetres); "
                          f"got {scale!r}.")
    return float(scale)


@dataclass
class BvhData:
    """A parsed BVH file. ``channels[j]`` lists joint j's channel names in file order."""

    names: list[str]
    parents: list[int]
    offsets: np.ndarray  # (J, 3)
    channels: list[list[str]]
    end_sites: dict[int, np.ndarray]
    frames: np.ndarray  # (T, C) channel values in file order
    frame_time: float

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time


def write_bvh(
    motion: Any,
    path: str | os.PathLike,
    *,
    skeleton: Any = "t2m",
    source: str = "auto",
    fps: float | None = None,
    scale: float = 1.0,
    offsets: Any = "target",
    multi_child: str = "rigid",
    kabsch_iterations: int = 3,
) -> dict:
    """Write a motion as a BVH file on the HumanML3D or KIT-ML skeleton (see the module docstring).

    ``motion`` is features (T, D) (``source="rot6d"``, the default for features) or joints
    (T, J, 3) (``source="ik"``): D = 263 and J = 22 for ``skeleton="t2m"``, 251 and 21 for
    ``"kit"``. ``offsets`` is ``"target"`` (the skeleton's target offsets; KIT-ML ships none,
    so pass ``offsets_from_joints(j03950[0], "kit")`` or use ``source="ik", offsets="mean"``),
    ``"mean"`` (the clip's mean bone lengths; IK only) or a (J, 3) array. Joints in millimetres
    are written in metres (module docstring, last paragraph).
    ``multi_child="rigid"`` (default) keeps the J joints and fits the multi-child joints (t2m:
    the pelvis and spine3; kit: the root and BLN) as
    rigid bodies; ``"exact"`` adds a zero-length helper joint ``<child>_base`` under each of
    their 6 child bones, so every bone points along the source bone even when the source
    pelvis or chest deforms, at the price of 6 extra joints in the file. Positions are then
    exact only if the source bone lengths are constant (real clips, FK motions); bone
    lengths that vary per frame (generated motions) still leave an error that grows down
    the chains, and it can be larger than in "rigid" mode (module docstring, Limits).
    Returns ``{"path", "frames", "source", "residual_m", "input_units"}`` where ``residual_m`` is the
    largest distance between a rigidly fitted and an observed child of a multi-child joint
    (0 in "exact" mode; bone-length errors are not in it) and ``"input_units"`` ("m", or "mm"
    when the motion was converted from millimetres). ``fps`` (0.1 to 500) defaults to
    the skeleton's; ``scale`` (finite, > 0) multiplies every length (100: centimetres). Bad
    arguments are a ``T2MLabError`` before anything is written.

    Shapes: motion (T, D) | (T, J, 3)
    """
    from t2mlab.skeleton import bone_lengths, get_skeleton

    from t2mlab.io import check_output_file

    skel = get_skeleton(skeleton)
    path = check_output_file(path, "BVH output", (".bvh",))
    fps = check_fps(fps) if fps is not None else float(skel.fps)
    scale = _check_scale(scale)
    if hasattr(motion, "detach"):
        motion = motion.detach().cpu().numpy()
    try:
        arr = np.asarray(motion, dtype=np.float64)
    except (TypeError, ValueError):
        raise T2MLabError(f"motion must be a numeric array of features (T, {skel.feature_dim}) or joints (T, {skel.num_joints}, 3); "
                          f"got {type(motion).__name__}.") from None
    if not np.isfinite(arr).all():
        raise T2MLabError("motion contains NaN or inf; pass finite features or joints.")
    is_features = arr.ndim == 2 and arr.shape[1] == skel.feature_dim
    is_joints = arr.ndim == 3 and arr.shape[1:] == (skel.num_joints, 3)
    if not (is_features or is_joints):
        raise T2MLabError(
            f"motion must be features (T, {skel.feature_dim}) or joints (T, {skel.num_joints}, 3) for skeleton {skel.name!r}; "
            f"got {arr.shape}{_other_skeleton_hint(skel, arr.shape)}."
        )
    if source == "auto":
        source = "rot6d" if is_features else "ik"
    if source not in ("rot6d", "ik"):
        raise T2MLabError(f"unknown source {source!r}; use 'rot6d' (features), 'ik' (joints or features) or 'auto'.")
    if source == "rot6d" and not is_features:
        raise T2MLabError(f"source='rot6d' needs features (T, {skel.feature_dim}); for joints use source='ik'.")
    if arr.shape[0] < 1:
        raise T2MLabError("motion has no frames; pass at least one frame.")

    if multi_child not in ("rigid", "exact"):
        helpers = sum(len(k) for k in _children(skel.parents) if len(k) > 1)
        raise T2MLabError(f"unknown multi_child {multi_child!r}; use 'rigid' ({skel.num_joints} joints) or 'exact' (adds "
                          f"{helpers} zero-length helper joints).")
    if source == "ik" and is_features:
        from t2mlab.representation import features_to_joints

        arr = np.asarray(features_to_joints(arr, skel), dtype=np.float64)  # (T, J, 3)
        is_features, is_joints = False, True
    if isinstance(offsets, str):
        if offsets == "target":
            if skel.tgt_offsets is None:
                fix = (f"pass offsets='mean' (the clip's mean bone lengths) or a ({skel.num_joints}, 3) array" if is_joints
                       else f"pass its target skeleton as offsets=t2mlab.skeleton.offsets_from_joints(target_clip[0], "
                            f"{skel.name!r}) (its target clip: {TGT_SKEL_IDS.get(skel.name, '?')}), or source='ik' with offsets='mean' (the "
                            "clip's mean bone lengths, what `python -m t2mlab render` uses)")
                raise T2MLabError(f"skeleton {skel.name!r} has no built-in target offsets; {fix}.")
            off = np.asarray(skel.tgt_offsets, dtype=np.float64)
        elif offsets == "mean":
            if not is_joints:
                raise T2MLabError("offsets='mean' needs source='ik' (joints); add source='ik' (features are then decoded to "
                                  "joints), or with source='rot6d' use offsets='target' or an array.")
            off = np.asarray(skel.raw_offsets, float) * np.asarray(bone_lengths(arr, skel)).mean(0)[:, None]
        else:
            raise T2MLabError(f"unknown offsets {offsets!r}; use 'target', 'mean' or a (J, 3) array.")
    else:
        try:
            off = np.asarray(offsets, dtype=np.float64)
        except (TypeError, ValueError):
            raise T2MLabError(f"offsets must be 'target', 'mean' or a numeric ({skel.num_joints}, 3) array; got {type(offsets).__name__}.") from None
        if off.shape != (skel.num_joints, 3):
            raise T2MLabError(f"offsets must have shape ({skel.num_joints}, 3); got {off.shape}.")
        if not np.isfinite(off).all():
            raise T2MLabError("offsets contain NaN or inf; pass finite bone offsets (metres, or millimetres).")
    zero = [j for j in range(1, skel.num_joints) if not np.abs(off[j]).max() > 0]
    if zero:
        raise T2MLabError(f"offsets give bone {zero[0]} ({skel.joint_names[zero[0]]}) zero length; pass offsets with "
                          "every bone longer than zero (e.g. offsets='target').")

    if source == "rot6d":
        G, pos = _global_rotations_from_features(arr, skel, off)  # (T, J, 3, 3), (T, J, 3)
    else:
        pos = arr
        G = _global_rotations_from_joints(pos, skel)
    # Millimetres (KIT-ML): the file is in metres times scale as documented, and so is residual_m
    # (the renderers' rule, skeleton.in_millimetres). The motion and the offsets are judged each by
    # their own size: features decode in the offsets' units, joints come with theirs.
    millimetres = in_millimetres(pos)
    if millimetres:
        pos = pos / 1000.0
    if in_millimetres(_rest_pose(off, skel)):
        off = off / 1000.0
    height = float(np.median(np.ptp(pos[..., 1], axis=-1)))  # the body's height, frame by frame
    if not 0.25 <= height <= 3.0:
        warn(f"the motion's body is {height:.3g} m tall (read as {'millimetres' if millimetres else 'metres'}); BVH "
             "lengths are metres times scale, so pass joints (and offsets) in metres or millimetres: centimetres "
             "divided by 100")
    T, J = pos.shape[:2]
    parents = list(skel.parents)
    kids = _children(parents)
    lengths = np.linalg.norm(off, axis=-1)  # (J,)

    # BVH nodes: (name, parent node, offset, global rotation (T, 3, 3)); a child's offset is
    # the target's unless its parent has several children and the mode is "rigid".
    Rb = np.zeros((T, J, 3, 3))  # BVH global rotation of each skeleton joint
    bvh_off = off.copy()
    residual = 0.0
    for j in range(J):
        if len(kids[j]) == 1:
            Rb[:, j] = G[:, kids[j][0]]
        elif not kids[j]:
            Rb[:, j] = G[:, j]  # a leaf: its End Site continues its own bone
        else:
            ks = kids[j]
            obs = pos[:, ks] - pos[:, j : j + 1]  # (T, K, 3) observed child bones
            rest = _normalize(obs[0]) * lengths[ks, None]  # (K, 3) start from frame 0's shape
            for _ in range(max(1, kabsch_iterations)):
                Rj = _kabsch(rest, obs)  # (T, 3, 3)
                back = np.einsum("tji,tkj->tki", Rj, obs)  # (T, K, 3) observed bones in the joint frame
                rest = _normalize(back.mean(0)) * lengths[ks, None]
            Rj = _kabsch(rest, obs)
            Rb[:, j] = Rj
            if multi_child == "rigid":
                fit = np.einsum("tij,kj->tki", Rj, rest)  # (T, K, 3)
                residual = max(residual, float(np.linalg.norm(fit - obs, axis=-1).max()))
                bvh_off[ks] = rest
    names = list(skel.joint_names)
    node_name, node_parent, node_off, node_rot, node_joint = [], [], [], [], []
    index_of = {}

    def add_node(name, parent, offset, rot, joint):
        node_name.append(name), node_parent.append(parent), node_off.append(offset), node_rot.append(rot), node_joint.append(joint)
        return len(node_name) - 1

    def build(j, parent_node):
        p = parents[j]
        if p >= 0 and multi_child == "exact" and len(kids[p]) > 1:
            # A zero-length helper at the parent carries this bone's own rotation G[j], so the
            # bone points exactly along the source bone however the pelvis / chest deform; the
            # child lands on the source only if the bone's source length is the file's.
            parent_node = add_node(f"{names[j]}_base", parent_node, np.zeros(3), G[:, j], None)
        index_of[j] = add_node(names[j], parent_node, np.zeros(3) if p < 0 else bvh_off[j], Rb[:, j], j)
        for c in kids[j]:
            build(c, index_of[j])

    build(0, -1)
    N = len(node_name)
    euler = np.zeros((T, N, 3))
    from scipy.spatial.transform import Rotation

    for n in range(N):
        R = node_rot[n] if node_parent[n] < 0 else np.swapaxes(node_rot[node_parent[n]], -1, -2) @ node_rot[n]  # inv(R_parent) R
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # gimbal lock: angles stay valid, just not unique
            euler[:, n] = Rotation.from_matrix(R).as_euler(EULER_ORDER, degrees=True)

    node_kids = _children(node_parent)
    axes = " ".join(f"{a}rotation" for a in EULER_ORDER)
    lines = ["HIERARCHY"]

    def emit(n, depth):
        ind = "  " * depth
        o = node_off[n] * scale
        lines.append(f"{ind}{'ROOT' if node_parent[n] < 0 else 'JOINT'} {node_name[n]}")
        lines.append(f"{ind}{{")
        lines.append(f"{ind}  OFFSET {o[0]:.6f} {o[1]:.6f} {o[2]:.6f}")
        lines.append(f"{ind}  CHANNELS 6 Xposition Yposition Zposition {axes}" if node_parent[n] < 0 else f"{ind}  CHANNELS 3 {axes}")
        for c in node_kids[n]:
            emit(c, depth + 1)
        if not node_kids[n]:
            j = node_joint[n]
            e = np.asarray(skel.raw_offsets[j], float) * max(0.25 * lengths[j], 0.02) * scale
            lines.extend([f"{ind}  End Site", f"{ind}  {{", f"{ind}    OFFSET {e[0]:.6f} {e[1]:.6f} {e[2]:.6f}", f"{ind}  }}"])
        lines.append(f"{ind}}}")

    emit(0, 0)
    lines += ["MOTION", f"Frames: {T}", f"Frame Time: {1.0 / fps:.8f}"]
    root_xyz = pos[:, 0] * scale  # (T, 3)
    # Nodes were numbered depth-first, which is the order of the channels in the file.
    for t in range(T):
        vals = [*root_xyz[t], *euler[t].ravel()]
        lines.append(" ".join(f"{v:.6f}" for v in vals))
    with atomic_output(path) as tmp:
        tmp.write_text("\n".join(lines) + "\n")
    return {"path": str(path), "frames": T, "source": source, "residual_m": residual,
            "input_units": "mm" if millimetres else "m"}


def read_bvh(path: str | os.PathLike) -> BvhData:
    """Parse a BVH file (any channel order; position channels on any joint)."""
    path = Path(path)
    if path.is_dir():
        raise T2MLabError(f"BVH file {path} is a folder; pass the path of a .bvh file.")
    if not path.is_file():
        raise T2MLabError(f"BVH file {path} does not exist; check the path.")
    try:
        tokens = path.read_text(encoding="utf-8").split()
    except UnicodeDecodeError:
        raise T2MLabError(f"{path} is not a BVH text file (it is binary or not UTF-8); pass a .bvh file as written by "
                          "write_bvh or exported from an animation tool.") from None
    names: list[str] = []
    parents: list[int] = []
    offsets: list[np.ndarray] = []
    channels: list[list[str]] = []
    end_sites: dict[int, np.ndarray] = {}
    stack: list[int] = []
    i = 0
    pending_end = False
    try:
        if tokens[0] != "HIERARCHY":
            raise ValueError("missing HIERARCHY")
        i = 1
        while tokens[i] != "MOTION":
            tok = tokens[i]
            if tok in ("ROOT", "JOINT"):
                names.append(tokens[i + 1])
                parents.append(stack[-1] if stack else -1)
                offsets.append(np.zeros(3))
                channels.append([])
                i += 2
            elif tok == "End":
                pending_end = True
                i += 2  # "End Site"
            elif tok == "{":
                stack.append(-2 if pending_end else len(names) - 1)
                i += 1
            elif tok == "}":
                stack.pop()
                pending_end = False
                i += 1
            elif tok == "OFFSET":
                vec = np.array([float(x) for x in tokens[i + 1 : i + 4]])
                if stack[-1] == -2:
                    end_sites[stack[-2]] = vec
                else:
                    offsets[stack[-1]] = vec
                i += 4
            elif tok == "CHANNELS":
                n = int(tokens[i + 1])
                channels[stack[-1]] = tokens[i + 2 : i + 2 + n]
                i += 2 + n
            else:
                raise ValueError(f"unexpected token {tok!r}")
        n_frames = int(tokens[i + 2])  # MOTION Frames: N Frame Time: dt
        frame_time = float(tokens[i + 5])
        n_ch = sum(len(c) for c in channels)
        values = np.array([float(x) for x in tokens[i + 6 : i + 6 + n_frames * n_ch]])
        frames = values.reshape(n_frames, n_ch)
    except (IndexError, ValueError) as err:
        raise T2MLabError(f"{path} is not a readable BVH file ({err}); re-export it.") from None
    return BvhData(names, parents, np.array(offsets), channels, end_sites, frames, frame_time)


def _axis_rotation(axis: str, degrees: np.ndarray) -> np.ndarray:
    """Elementary rotations about X, Y or Z (right-handed). Shapes: degrees (T,) -> (T, 3, 3)"""
    a = np.radians(degrees)
    c, s = np.cos(a), np.sin(a)
    R = np.zeros(a.shape + (3, 3))
    i, j, k = {"X": (0, 1, 2), "Y": (1, 2, 0), "Z": (2, 0, 1)}[axis]
    R[..., i, i] = 1.0
    R[..., j, j], R[..., j, k], R[..., k, j], R[..., k, k] = c, -s, s, c
    return R


def bvh_forward_kinematics(bvh: BvhData) -> np.ndarray:
    """World positions of every joint (End Sites excluded), in file units.

    Written independently of the writer (explicit elementary rotations, composed in channel
    order: ``R = R_first @ R_second @ R_third``), so a round trip tests both.

    Shapes: -> (T, J, 3)
    """
    T, J = bvh.frames.shape[0], len(bvh.names)
    pos = np.zeros((T, J, 3))
    rot = np.zeros((T, J, 3, 3))
    col = 0
    for j in range(J):
        R = np.tile(np.eye(3), (T, 1, 1))
        trans = np.tile(bvh.offsets[j], (T, 1))
        for name in bvh.channels[j]:
            v = bvh.frames[:, col]
            col += 1
            if name.endswith("position"):
                trans[:, "XYZ".index(name[0])] += v
            else:
                R = R @ _axis_rotation(name[0].upper(), v)
        p = bvh.parents[j]
        if p < 0:
            pos[:, j], rot[:, j] = trans, R
        else:
            pos[:, j] = pos[:, p] + np.einsum("tij,tj->ti", rot[:, p], trans)
            rot[:, j] = rot[:, p] @ R
    return pos


def bvh_to_joints(path: str | os.PathLike, *, scale: float = 1.0, skeleton: Any = "t2m") -> np.ndarray:
    """Joint positions (T, J, 3) of a BVH file written by ``write_bvh``, in skeleton order.

    ``scale`` is the one the file was written with (positions are divided by it; finite, > 0).
    """
    from t2mlab.skeleton import get_skeleton

    scale = _check_scale(scale)
    skel = get_skeleton(skeleton)
    bvh = read_bvh(path)
    pos = bvh_forward_kinematics(bvh) / scale  # (T, J_file, 3)
    try:
        idx = [bvh.names.index(n) for n in skel.joint_names]
    except ValueError:
        from t2mlab.skeleton import SKELETONS

        other = [k for k, s in SKELETONS.items() if k != skel.name and set(s.joint_names) <= set(bvh.names)]
        fix = f"it holds the {other[0]!r} joints: pass skeleton={other[0]!r}" if other else "read it with read_bvh"
        raise T2MLabError(f"{path} does not hold the {skel.name!r} joints ({', '.join(skel.joint_names[:3])}, ...); {fix}.") from None
    return pos[:, idx]  # (T, J, 3)
