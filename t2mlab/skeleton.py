"""Skeletons of HumanML3D (SMPL-22, "t2m") and KIT-ML (MMM-21, "kit"), and forward kinematics.

Facts from the fact sheet ``humanml3d-representation.md`` Sec. 2 (which transcribes the
official ``paramUtil.py`` and ``common/skeleton.py`` of EricGuo5513/HumanML3D and
text-to-motion):

* ``raw_offsets`` are unit bone directions in a rest frame that faces +Z with its left side
  at +X (arms hang down: it is not a T-pose); a bone ``parent -> j`` is stored at index ``j``.
* ``kinematic_chain`` is the official list of chains, in the official order; ``parents``
  is derived from it.  Both arm chains start at spine3 (joint 9) for t2m and at joint 3 for
  KIT.
* ``tgt_offsets`` (t2m only) is the target skeleton every HumanML3D clip is retargeted onto:
  raw direction times the bone lengths of clip 000021 frame 0 (``T2M_BONE_LENGTHS``).  For
  KIT the target comes from clip 03950, which is not shipped; build it yourself with
  ``offsets_from_joints(joints_03950[0], get_skeleton("kit"))``.
* ``fid_l/fid_r`` (foot-contact joints), ``face_joint_indx`` (r_hip, l_hip, r_shoulder,
  l_shoulder, as the official comment names them), ``leg_idx`` (``l_idx1, l_idx2``, the
  two bones whose frame-0 lengths set the retarget scale) and ``feet_thre`` are the
  constants of the official ``process_file`` calls.

KIT joint names are the commonly used MMM names (third-party).  Under those names the
official ``fid_r`` / "r_hip" indices are on the MMM-*left* side; the official indices are
kept unchanged because the shipped KIT features were made with them.

Forward kinematics comes in two flavours (see ``forward_kinematics``): the official one,
where every chain restarts from the root rotation, and an anatomical tree.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from t2mlab import quaternion as Q
from t2mlab.errors import T2MLabError

Array = Any  # numpy.ndarray or torch.Tensor

# --------------------------------------------------------------------------------------
# SMPL-22 (HumanML3D)
# --------------------------------------------------------------------------------------

T2M_JOINT_NAMES = (
    "pelvis", "left_hip", "right_hip", "spine1", "left_knee", "right_knee", "spine2",
    "left_ankle", "right_ankle", "spine3", "left_foot", "right_foot", "neck",
    "left_collar", "right_collar", "head", "left_shoulder", "right_shoulder",
    "left_elbow", "right_elbow", "left_wrist", "right_wrist",
)

T2M_RAW_OFFSETS = np.array(
    [
        [0, 0, 0], [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, -1, 0], [0, 1, 0],
        [0, -1, 0], [0, -1, 0], [0, 1, 0], [0, 0, 1], [0, 0, 1], [0, 1, 0], [1, 0, 0],
        [-1, 0, 0], [0, 0, 1], [0, -1, 0], [0, -1, 0], [0, -1, 0], [0, -1, 0], [0, -1, 0],
        [0, -1, 0],
    ],
    dtype=np.float64,
)  # (J, 3)

# Official order: right leg, left leg, spine/head, right arm, left arm.
T2M_KINEMATIC_CHAIN = (
    (0, 2, 5, 8, 11),
    (0, 1, 4, 7, 10),
    (0, 3, 6, 9, 12, 15),
    (9, 14, 17, 19, 21),
    (9, 13, 16, 18, 20),
)

# Target-skeleton bone lengths (metres) of bone parent->j, index j (0 for the root).  These
# are the fact sheet's table values (0.103074, 0.109883, ...) written to float32 round-trip
# precision, so that raw_dirs * lengths in float32 equals the shipped tgt_offsets exactly.
T2M_BONE_LENGTHS = (
    0.0, 0.10307397, 0.10988336, 0.13156824, 0.3936232, 0.39018822, 0.14319022,
    0.432433, 0.4256434, 0.05736474, 0.14338179, 0.14941905, 0.21936005, 0.1374868,
    0.1433828, 0.103039205, 0.13161395, 0.12298439, 0.2568399, 0.26309186, 0.2660118,
    0.2698763,
)

T2M_LEFT_RIGHT = ((1, 2), (4, 5), (7, 8), (10, 11), (13, 14), (16, 17), (18, 19), (20, 21))

T2M_TGT_SKEL_ID = "000021"

# --------------------------------------------------------------------------------------
# KIT-ML (MMM, 21 joints)
# --------------------------------------------------------------------------------------

KIT_JOINT_NAMES = (
    "root", "BP", "BT", "BLN", "BUN", "LS", "LE", "LW", "RS", "RE", "RW",
    "LH", "LK", "LA", "LMrot", "LF", "RH", "RK", "RA", "RMrot", "RF",
)

KIT_RAW_OFFSETS = np.array(
    [
        [0, 0, 0], [0, 1, 0], [0, 1, 0], [0, 1, 0], [0, 1, 0], [1, 0, 0], [0, -1, 0],
        [0, -1, 0], [-1, 0, 0], [0, -1, 0], [0, -1, 0], [1, 0, 0], [0, -1, 0], [0, -1, 0],
        [0, 0, 1], [0, 0, 1], [-1, 0, 0], [0, -1, 0], [0, -1, 0], [0, 0, 1], [0, 0, 1],
    ],
    dtype=np.float64,
)  # (J, 3)

KIT_KINEMATIC_CHAIN = (
    (0, 11, 12, 13, 14, 15),
    (0, 16, 17, 18, 19, 20),
    (0, 1, 2, 3, 4),
    (3, 5, 6, 7),
    (3, 8, 9, 10),
)

KIT_LEFT_RIGHT = ((5, 8), (6, 9), (7, 10), (11, 16), (12, 17), (13, 18), (14, 19), (15, 20))

KIT_TGT_SKEL_ID = "03950"
TGT_SKEL_IDS = {"t2m": T2M_TGT_SKEL_ID, "kit": KIT_TGT_SKEL_ID}  # the clips the target offsets come from

BODY_PARTS = ("spine", "left_leg", "right_leg", "left_arm", "right_arm")


def _parents_from_chains(n: int, chains: tuple[tuple[int, ...], ...]) -> tuple[int, ...]:
    parents = [-2] * n
    parents[chains[0][0]] = -1
    for chain in chains:
        for a, b in zip(chain[:-1], chain[1:]):
            parents[b] = a
    assert all(p != -2 for p in parents), "every joint must be in a chain"
    return tuple(parents)


#: a vertical extent above this many units means joints are in millimetres (no body is 20 m tall,
#: none is 20 mm): the renderers' and the BVH writer's rule, and the feature extraction's check
MM_THRESHOLD = 20.0


def in_millimetres(positions) -> bool:
    """Whether joint positions are in millimetres: a body more than ``MM_THRESHOLD`` units tall.

    Shapes: positions (..., J, 3)
    """
    return bool(np.ptp(np.asarray(positions)[..., 1]) > MM_THRESHOLD)


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Skeleton:
    """One kinematic tree with the constants the HumanML3D feature extraction uses."""

    name: str
    joint_names: tuple[str, ...]
    parents: tuple[int, ...]
    kinematic_chain: tuple[tuple[int, ...], ...]
    raw_offsets: np.ndarray  # (J, 3) unit directions, float64
    tgt_offsets: np.ndarray | None  # (J, 3) float32 target skeleton, or None (KIT)
    left_right: tuple[tuple[int, int], ...]
    fps: float
    feet_thre: float
    leg_idx: tuple[int, int]
    fid_l: tuple[int, int]
    fid_r: tuple[int, int]
    face_joint_indx: tuple[int, int, int, int]
    feature_dim: int
    body_parts: tuple[str, ...] = field(default=())  # one of BODY_PARTS per joint
    units: str = "m"  # the dataset's length unit: "m" (HumanML3D) or "mm" (KIT-ML); feet_thre is in units²

    @property
    def num_joints(self) -> int:
        return len(self.joint_names)

    @property
    def bones(self) -> tuple[tuple[int, int], ...]:
        """``(parent, child)`` for every bone, in official chain order (parents come first)."""
        return tuple((a, b) for chain in self.kinematic_chain for a, b in zip(chain[:-1], chain[1:]))

    @property
    def mirror_index(self) -> tuple[int, ...]:
        """Joint permutation that swaps each left joint with its right partner."""
        perm = list(range(self.num_joints))
        for left, right in self.left_right:
            perm[left], perm[right] = right, left
        return tuple(perm)

    @property
    def chain_start_child(self) -> tuple[bool, ...]:
        """True for joint j if bone parent->j is the first bone of an official chain.

        In the official IK/FK such a bone's rotation is relative to the ROOT rotation, not to
        its parent's (so the arms, starting at spine3, ignore the spine's bending).
        """
        flags = [False] * self.num_joints
        for chain in self.kinematic_chain:
            flags[chain[1]] = True
        return tuple(flags)

    def joint_index(self, name: str) -> int:
        """Index of a joint by name (T2MLabError listing the names if unknown)."""
        try:
            return self.joint_names.index(name)
        except ValueError:
            raise T2MLabError(
                f"unknown joint {name!r} for skeleton {self.name!r}; use one of {', '.join(self.joint_names)}."
            ) from None

    def body_part(self, j: int) -> str:
        """Body part of joint j for colouring: spine, left_leg, right_leg, left_arm or right_arm."""
        if not 0 <= int(j) < self.num_joints:
            raise T2MLabError(f"joint index {j} is out of range for skeleton {self.name!r} (0..{self.num_joints - 1}).")
        return self.body_parts[int(j)] if self.body_parts else "spine"


def _t2m_body_parts() -> tuple[str, ...]:
    parts = ["spine"] * 22
    for j in (1, 4, 7, 10):
        parts[j] = "left_leg"
    for j in (2, 5, 8, 11):
        parts[j] = "right_leg"
    for j in (13, 16, 18, 20):
        parts[j] = "left_arm"
    for j in (14, 17, 19, 21):
        parts[j] = "right_arm"
    return tuple(parts)


def _kit_body_parts() -> tuple[str, ...]:
    # By the MMM names (see the module docstring about the official label mirroring).
    parts = ["spine"] * 21
    for j in (11, 12, 13, 14, 15):
        parts[j] = "left_leg"
    for j in (16, 17, 18, 19, 20):
        parts[j] = "right_leg"
    for j in (5, 6, 7):
        parts[j] = "left_arm"
    for j in (8, 9, 10):
        parts[j] = "right_arm"
    return tuple(parts)


def _feature_dim(j: int) -> int:
    # root(4) + ric 3(J-1) + rot6d 6(J-1) + local velocity 3J + contacts 4
    return 4 + 3 * (j - 1) + 6 * (j - 1) + 3 * j + 4


T2M = Skeleton(
    name="t2m",
    joint_names=T2M_JOINT_NAMES,
    parents=_parents_from_chains(22, T2M_KINEMATIC_CHAIN),
    kinematic_chain=T2M_KINEMATIC_CHAIN,
    raw_offsets=_frozen(T2M_RAW_OFFSETS),
    tgt_offsets=_frozen((T2M_RAW_OFFSETS * np.array(T2M_BONE_LENGTHS)[:, None]).astype(np.float32)),
    left_right=T2M_LEFT_RIGHT,
    fps=20.0,
    feet_thre=0.002,
    leg_idx=(5, 8),
    fid_l=(7, 10),
    fid_r=(8, 11),
    face_joint_indx=(2, 1, 17, 16),
    feature_dim=_feature_dim(22),
    body_parts=_t2m_body_parts(),
)

KIT = Skeleton(
    name="kit",
    joint_names=KIT_JOINT_NAMES,
    parents=_parents_from_chains(21, KIT_KINEMATIC_CHAIN),
    kinematic_chain=KIT_KINEMATIC_CHAIN,
    raw_offsets=_frozen(KIT_RAW_OFFSETS),
    tgt_offsets=None,
    left_right=KIT_LEFT_RIGHT,
    fps=12.5,
    feet_thre=0.05,
    leg_idx=(17, 18),
    fid_l=(19, 20),
    fid_r=(14, 15),
    face_joint_indx=(11, 16, 5, 8),
    feature_dim=_feature_dim(21),
    body_parts=_kit_body_parts(),
    units="mm",
)

SKELETONS = {"t2m": T2M, "kit": KIT}



def get_skeleton(name: "str | Skeleton") -> Skeleton:
    """The skeleton called ``name`` ("t2m" or "kit"); a Skeleton passes through unchanged."""
    if isinstance(name, Skeleton):
        return name
    try:
        return SKELETONS[str(name).lower()]
    except KeyError:
        raise T2MLabError(
            f"unknown skeleton {name!r}; use one of {', '.join(repr(k) for k in SKELETONS)}."
        ) from None


# --------------------------------------------------------------------------------------
# Bone lengths and offsets
# --------------------------------------------------------------------------------------


def _check_joints_shape(joints: Array, skel: Skeleton, what: str = "joints") -> None:
    shape = tuple(joints.shape)
    if len(shape) < 2 or shape[-2] != skel.num_joints or shape[-1] != 3:
        raise T2MLabError(
            f"{what} must have shape (..., {skel.num_joints}, 3) for skeleton {skel.name!r}, got {shape}."
        )


def bone_lengths(joints: Array, skeleton: "str | Skeleton" = "t2m") -> Array:
    """Length of bone parent->j at index j (0 for the root).

    Shapes: joints (..., J, 3) -> (..., J)
    """
    skel = get_skeleton(skeleton)
    if not Q._is_torch(joints):
        joints = np.asarray(joints)
    _check_joints_shape(joints, skel)
    parents = [max(p, 0) for p in skel.parents]  # root pairs with itself -> length 0
    diff = joints - joints[..., parents, :]  # (..., J, 3)
    return Q._sqrt((diff * diff).sum(-1))  # (..., J)


def offsets_from_joints(joints_frame: Array, skeleton: "str | Skeleton" = "t2m") -> np.ndarray:
    """Raw direction times that frame's bone length (official ``get_offsets_joints``), float32.

    For KIT this is how to build the target skeleton: ``offsets_from_joints(j03950[0], "kit")``.

    Shapes: joints_frame (J, 3) -> (J, 3)
    """
    skel = get_skeleton(skeleton)
    jf = np.asarray(joints_frame.detach().cpu() if Q._is_torch(joints_frame) else joints_frame, dtype=np.float64)
    if jf.shape != (skel.num_joints, 3):
        raise T2MLabError(
            f"joints_frame must have shape ({skel.num_joints}, 3) (one frame) for skeleton {skel.name!r}, "
            f"got {jf.shape}."
        )
    if not np.isfinite(jf).all():
        raise T2MLabError("joints_frame contains NaN or inf; pass a frame of finite joint positions.")
    lengths = bone_lengths(jf, skel)  # (J,)
    return (skel.raw_offsets * lengths[:, None]).astype(np.float32)  # (J, 3)


# --------------------------------------------------------------------------------------
# Forward kinematics
# --------------------------------------------------------------------------------------


def _as_like(x: Array, like: Array) -> Array:
    """``x`` (numpy) as an array of the same kind / dtype / device as ``like``."""
    if Q._is_torch(like):
        import torch

        if Q._is_torch(x):
            return x.to(dtype=like.dtype, device=like.device)
        return torch.as_tensor(np.array(x), dtype=like.dtype, device=like.device)  # copy: read-only constants
    return np.asarray(x, dtype=like.dtype)


def _fk(local, root_pos, offsets, skel, official_chains, compose, apply):
    """Shared FK loop; ``compose(R, r)`` multiplies rotations, ``apply(R, v)`` rotates."""
    J = skel.num_joints
    pos: list = [None] * J
    pos[0] = root_pos
    if official_chains:
        # Official forward_kinematics(_cont6d): each chain restarts from the root rotation.
        for chain in skel.kinematic_chain:
            R = _take(local, 0)
            for a, b in zip(chain[:-1], chain[1:]):
                R = compose(R, _take(local, b))
                pos[b] = apply(R, offsets[..., b, :]) + pos[a]
    else:
        # Anatomical tree: global(j) = global(parent j) * local(j).
        glob: list = [None] * J
        glob[0] = _take(local, 0)
        for a, b in skel.bones:
            glob[b] = compose(glob[a], _take(local, b))
            pos[b] = apply(glob[b], offsets[..., b, :]) + pos[a]
    if Q._is_torch(root_pos):
        import torch

        return torch.stack(torch.broadcast_tensors(*pos), dim=-2)  # (..., J, 3)
    return np.stack(np.broadcast_arrays(*pos), axis=-2)  # (..., J, 3)


def _take(local, j):
    # Quaternions are (..., J, 4); matrices are (..., J, 3, 3).
    return local[..., j, :] if local.shape[-1] == 4 else local[..., j, :, :]


def _prep_fk(local, root_pos, offsets, skel, rot_shape, what):
    if not Q._is_torch(local):
        local = np.asarray(local)
        if not np.issubdtype(local.dtype, np.floating):
            local = local.astype(np.float64)
    shape = tuple(local.shape)
    n = len(rot_shape)
    if len(shape) < n + 1 or shape[-n - 1] != skel.num_joints or shape[-n:] != rot_shape:
        want = ", ".join(str(s) for s in rot_shape)
        raise T2MLabError(
            f"{what} must have shape (..., {skel.num_joints}, {want}) for skeleton {skel.name!r}, got {shape}."
        )
    root_pos = _as_like(root_pos, local)
    if tuple(root_pos.shape[-1:]) != (3,):
        raise T2MLabError(f"root_pos must have shape (..., 3), got {tuple(root_pos.shape)}.")
    if offsets is None:
        if skel.tgt_offsets is None:
            raise T2MLabError(
                f"skeleton {skel.name!r} has no built-in target offsets; "
                f"pass offsets=offsets_from_joints(frame, {skel.name!r})."
            )
        offsets = skel.tgt_offsets
    offsets = _as_like(offsets, local)
    if tuple(offsets.shape[-2:]) != (skel.num_joints, 3):
        raise T2MLabError(
            f"offsets must have shape ({skel.num_joints}, 3) for skeleton {skel.name!r}, got {tuple(offsets.shape)}."
        )
    return local, root_pos, offsets


def forward_kinematics(
    local_quat: Array,
    root_pos: Array,
    offsets: Array | None,
    skeleton: "str | Skeleton" = "t2m",
    *,
    official_chains: bool = True,
) -> Array:
    """Joint positions from local rotations (quaternions, w first) and a root trajectory.

    ``local_quat[..., j]`` is the rotation of bone parent->j, stored at the CHILD index (the
    official convention); ``local_quat[..., 0]`` is the root rotation.  Each bone adds
    ``rotate(R_j, offsets[j])`` to its parent's position, where ``R_j`` is:

    * ``official_chains=True`` (official ``Skeleton.forward_kinematics``): the product of the
      root rotation and the locals along the bone's official chain -- every chain restarts
      from the root, so the arm chains that start at spine3 IGNORE the spine rotations
      (joints 3, 6, 9).  This is what the HumanML3D rotation features assume.
    * ``official_chains=False``: an anatomical tree, ``R_j = R_parent(j) * local_j``; bending
      the spine carries the neck and the arms.  Use this to animate a skeleton.

    The two agree whenever the spine locals (3, 6, 9) are the identity.  ``offsets=None``
    uses the skeleton's target offsets.  Works for numpy arrays and torch tensors.

    Shapes: local_quat (..., J, 4), root_pos (..., 3), offsets (J, 3) -> (..., J, 3)
    """
    skel = get_skeleton(skeleton)
    local, root_pos, offsets = _prep_fk(local_quat, root_pos, offsets, skel, (4,), "local_quat")
    return _fk(local, root_pos, offsets, skel, official_chains, Q.qmul, Q.qrot)


def _matmul(a, b):
    return a @ b


def _apply_mat(R, v):
    return (R @ v[..., None])[..., 0]


def forward_kinematics_matrices(
    local_mat: Array,
    root_pos: Array,
    offsets: Array | None,
    skeleton: "str | Skeleton" = "t2m",
    *,
    official_chains: bool = True,
) -> Array:
    """``forward_kinematics`` with rotation matrices (official ``forward_kinematics_cont6d``).

    Shapes: local_mat (..., J, 3, 3), root_pos (..., 3), offsets (J, 3) -> (..., J, 3)
    """
    skel = get_skeleton(skeleton)
    local, root_pos, offsets = _prep_fk(local_mat, root_pos, offsets, skel, (3, 3), "local_mat")
    return _fk(local, root_pos, offsets, skel, official_chains, _matmul, _apply_mat)
