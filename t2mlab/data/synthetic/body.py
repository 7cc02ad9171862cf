"""The synthetic body: anatomical joint angles and foot targets -> local joint rotations -> joints.

This is the "motion capture" of the procedural corpus. A pose is described the way an
animator would describe it -- pelvis heading/tilt, Euler angles of the spine, neck, collars,
shoulders and elbows, and for each leg a world-space target for the toe plus a foot pitch --
and turned into the local joint rotations of the HumanML3D SMPL-22 skeleton
(``t2mlab.skeleton``, bone parent->j stored at index j).  Joint positions then come from
``forward_kinematics(..., official_chains=False)`` with the target offsets, so every bone
has exactly the HumanML3D target length (humanml3d-representation.md Sec. 3.1), the same
path real clips take after retargeting.

Conventions (humanml3d-representation.md Sec. 1-2): Y up, metres, the rest frame faces +Z
with the body's left side at +X; the skeleton's rest pose has the arms hanging along -Y and
the head and feet bones along +Z, so a constant "neutral" rotation per bone turns the rest
directions into a natural standing pose (``NEUTRAL_DIRS``).  A positive heading turns the
body toward +X, i.e. to its LEFT (counterclockwise seen from above).

Legs are solved by analytic two-bone inverse kinematics (hip -> knee -> ankle) towards the
ankle implied by the toe target and foot pitch, with the knee bending forward; that is what
keeps a stance foot exactly where it was planted.

Angle channels are radians; for the right limb the caller mirrors a left-limb pose by
negating the Y and Z Euler angles (a mirror x -> -x flips rotations about Y and Z).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from t2mlab import quaternion as Q
from t2mlab.skeleton import forward_kinematics, get_skeleton

SKEL = get_skeleton("t2m")
OFFSETS = np.asarray(SKEL.tgt_offsets, dtype=np.float64)  # (J, 3) target skeleton
BONE_LEN = np.linalg.norm(OFFSETS, axis=1)  # (J,) length of bone parent->j
PARENTS = SKEL.parents

# Joints whose Euler channels the animator drives (each rotates the bones to its children).
ANGLE_JOINTS = (3, 6, 9, 12, 15, 13, 14, 16, 17, 18, 19)
LEFT, RIGHT = 0, 1
HIP = (1, 2)
KNEE = (4, 5)
ANKLE = (7, 8)
TOE = (10, 11)
THIGH_LEN = (BONE_LEN[4], BONE_LEN[5])
SHIN_LEN = (BONE_LEN[7], BONE_LEN[8])
FOOT_LEN = (BONE_LEN[10], BONE_LEN[11])
LEG_LEN = (THIGH_LEN[0] + SHIN_LEN[0], THIGH_LEN[1] + SHIN_LEN[1])
MAX_REACH = 0.9995  # fraction of the leg length the IK may use (keeps the knee solve well conditioned)


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


def _mirror_dir(v) -> np.ndarray:
    return np.array([-v[0], v[1], v[2]])


# Natural standing pose: direction of bone parent->j in the anatomical frame of the parent
# joint (body frame for bones leaving the pelvis).  Left side given; right side mirrored.
_LEFT_NEUTRAL = {
    1: _unit([0.80, -0.60, 0.0]),  # pelvis -> hip: lateral and down, as in mocap skeletons
    4: _unit([0.0, -1.0, 0.0]),  # thigh (replaced by IK)
    7: _unit([0.0, -1.0, 0.0]),  # shin (replaced by IK)
    10: _unit([0.0, -1.0, 1.0]),  # foot (replaced by the foot pitch)
    13: _unit([0.50, 0.85, 0.08]),  # spine3 -> collar: up and out, at the base of the neck
    16: _unit([0.97, -0.18, 0.0]),  # collar -> shoulder: across the shoulder line
    18: _unit([0.10, -0.995, 0.0]),  # upper arm hangs, slightly abducted
    20: _unit([0.04, -0.97, 0.20]),  # forearm: elbow a little flexed
}
NEUTRAL_DIRS = np.zeros((22, 3))
NEUTRAL_DIRS[3] = _unit([0.0, 0.99, -0.12])  # pelvis -> spine1 leans back a little (lumbar curve)
NEUTRAL_DIRS[6] = _unit([0.0, 1.0, 0.04])
NEUTRAL_DIRS[9] = _unit([0.0, 0.98, 0.18])  # thoracic curve
NEUTRAL_DIRS[12] = _unit([0.0, 0.96, 0.28])  # neck forward of the chest
NEUTRAL_DIRS[15] = _unit([0.0, 0.86, 0.51])  # head joint sits up and forward of the neck
for _j, _d in _LEFT_NEUTRAL.items():
    NEUTRAL_DIRS[_j] = _d
for _l, _r in SKEL.left_right:
    NEUTRAL_DIRS[_r] = _mirror_dir(NEUTRAL_DIRS[_l])
# Constant rotation per bone taking the skeleton's raw rest direction to the neutral one.
NEUTRAL_ROT = np.zeros((22, 4))  # (J, 4)
NEUTRAL_ROT[:, 0] = 1.0
NEUTRAL_ROT[1:] = Q.qbetween(np.asarray(SKEL.raw_offsets, dtype=np.float64)[1:], NEUTRAL_DIRS[1:])

# Vertical drop from the root to the hip joints in the neutral pose (pelvis upright).
HIP_OFFSET = np.stack([NEUTRAL_DIRS[1] * BONE_LEN[1], NEUTRAL_DIRS[2] * BONE_LEN[2]])  # (2, 3)


def axis_angle(axis: int, angle: np.ndarray) -> np.ndarray:
    """Quaternion of a rotation by ``angle`` radians about the body axis 0=X, 1=Y, 2=Z.

    Shapes: (T,) -> (T, 4)
    """
    angle = np.asarray(angle, dtype=np.float64)
    q = np.zeros(angle.shape + (4,))
    q[..., 0] = np.cos(angle / 2)
    q[..., axis + 1] = np.sin(angle / 2)
    return q


def euler_yxz(angles: np.ndarray) -> np.ndarray:
    """Joint rotation from (x, y, z) Euler angles, applied Z first, then X, then Y.

    Z is abduction / side bend, X flexion / forward bend, Y twist about the vertical, so
    ``(x, y, z)`` reads "bend sideways, then forward, then turn".

    Shapes: angles (T, 3) -> (T, 4)
    """
    qx = axis_angle(0, angles[:, 0])
    qy = axis_angle(1, angles[:, 1])
    qz = axis_angle(2, angles[:, 2])
    return Q.qmul(qy, Q.qmul(qx, qz))


def heading_quat(heading: np.ndarray) -> np.ndarray:
    """Rotation about +Y by the heading (positive turns the facing from +Z toward +X = left)."""
    return axis_angle(1, heading)


@dataclass
class PoseTracks:
    """Everything the body needs per frame (T frames at 20 fps).

    root:        (T, 3) pelvis position in metres.
    heading:     (T,) facing angle about +Y (radians; + = toward +X, the body's left).
    pelvis:      (T, 3) pelvis Euler angles relative to the heading (x tilt forward, y twist,
                 z side tilt).
    angles:      (T, J, 3) Euler angles of the ANGLE_JOINTS (others ignored), radians.
    toe:         (2, T, 3) world position of the left / right toe (joint 10 / 11).
    foot_pitch:  (2, T) downward pitch of each foot bone (0 = horizontal, + = toe down).
    foot_yaw:    (2, T) world yaw of each foot (same sense as ``heading``).
    """

    root: np.ndarray
    heading: np.ndarray
    pelvis: np.ndarray
    angles: np.ndarray
    toe: np.ndarray
    foot_pitch: np.ndarray
    foot_yaw: np.ndarray


def foot_direction(pitch: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """Unit direction ankle -> toe for a foot pitched down by ``pitch`` and yawed by ``yaw``.

    Shapes: (T,), (T,) -> (T, 3)
    """
    cp = np.cos(pitch)
    return np.stack([np.sin(yaw) * cp, -np.sin(pitch), np.cos(yaw) * cp], axis=-1)  # (T, 3)


def ankle_targets(tracks: PoseTracks) -> np.ndarray:
    """World ankle positions implied by the toe targets and the foot pitch/yaw.

    Shapes: -> (2, T, 3)
    """
    out = np.empty_like(tracks.toe)
    for s in (LEFT, RIGHT):
        out[s] = tracks.toe[s] - FOOT_LEN[s] * foot_direction(tracks.foot_pitch[s], tracks.foot_yaw[s])
    return out


def pelvis_rotation(tracks: PoseTracks) -> np.ndarray:
    """Global pelvis rotation: heading, then the pelvis Euler angles.  Shapes: -> (T, 4)"""
    return Q.qmul(heading_quat(tracks.heading), euler_yxz(tracks.pelvis))


def hip_positions(root: np.ndarray, pelvis_q: np.ndarray) -> np.ndarray:
    """World hip-joint positions.  Shapes: root (T, 3), pelvis_q (T, 4) -> (2, T, 3)"""
    return np.stack([root + Q.qrot(pelvis_q, np.broadcast_to(HIP_OFFSET[s], root.shape)) for s in (LEFT, RIGHT)])


def two_bone_ik(hip: np.ndarray, ankle: np.ndarray, pole: np.ndarray, l1: float, l2: float):
    """Knee position of a two-bone leg reaching from ``hip`` toward ``ankle``.

    The knee lies in the plane of the hip-ankle line and ``pole`` (the direction the knee
    should point to).  A target out of reach is pulled onto the reachable sphere; the
    returned ankle is the one actually reached.

    Shapes: hip (T, 3), ankle (T, 3), pole (T, 3) -> knee (T, 3), reached ankle (T, 3)
    """
    d_vec = ankle - hip
    d = np.linalg.norm(d_vec, axis=-1, keepdims=True)  # (T, 1)
    u = d_vec / np.maximum(d, 1e-9)
    d = np.clip(d, abs(l1 - l2) + 1e-4, MAX_REACH * (l1 + l2))
    cos_a = np.clip((l1 * l1 + d * d - l2 * l2) / (2 * l1 * d), -1.0, 1.0)
    v = pole - (pole * u).sum(-1, keepdims=True) * u
    v = v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-9)
    knee = hip + l1 * (cos_a * u + np.sqrt(1 - cos_a * cos_a) * v)
    return knee, hip + d * u


def local_rotations(tracks: PoseTracks) -> np.ndarray:
    """Local joint rotations (bone parent->j at index j) of the whole pose, anatomical tree.

    Shapes: -> (T, J, 4)
    """
    T = tracks.root.shape[0]
    J = SKEL.num_joints
    glob = np.zeros((T, J, 4))  # global rotation of bone parent->j (what FK accumulates)
    frame = np.zeros((T, J, 4))  # anatomical frame of joint j (rotates the bones it parents)
    pelvis_q = pelvis_rotation(tracks)
    glob[:, 0] = pelvis_q
    frame[:, 0] = pelvis_q
    for a, b in SKEL.bones:
        if b in (4, 5, 7, 8, 10, 11):
            continue  # legs below the hip come from IK
        glob[:, b] = Q.qmul(frame[:, a], np.broadcast_to(NEUTRAL_ROT[b], (T, 4)))
        frame[:, b] = Q.qmul(frame[:, a], euler_yxz(tracks.angles[:, b])) if b in ANGLE_JOINTS else frame[:, a]

    # Legs: two-bone IK toward the ankle, knee pointing the way the pelvis faces.
    hips = hip_positions(tracks.root, pelvis_q)
    ankles = ankle_targets(tracks)
    forward = Q.qrot(pelvis_q, np.broadcast_to(np.array([0.0, 0.0, 1.0]), (T, 3)))
    for s in (LEFT, RIGHT):
        pole = forward + np.stack([np.sin(tracks.foot_yaw[s]), np.zeros(T), np.cos(tracks.foot_yaw[s])], -1)
        knee, ankle = two_bone_ik(hips[s], ankles[s], pole, THIGH_LEN[s], SHIN_LEN[s])
        thigh_dir = (knee - hips[s]) / THIGH_LEN[s]
        shin_dir = (ankle - knee) / SHIN_LEN[s]
        foot_dir = foot_direction(tracks.foot_pitch[s], tracks.foot_yaw[s])
        down = np.broadcast_to(np.array([0.0, -1.0, 0.0]), (T, 3))
        glob[:, KNEE[s]] = Q.qbetween(down, thigh_dir)
        glob[:, ANKLE[s]] = Q.qbetween(down, shin_dir)
        glob[:, TOE[s]] = Q.qbetween(np.broadcast_to(np.array([0.0, 0.0, 1.0]), (T, 3)), foot_dir)

    local = np.empty_like(glob)
    local[:, 0] = glob[:, 0]
    for a, b in SKEL.bones:
        local[:, b] = Q.qmul(Q.qinv(glob[:, a]), glob[:, b])
    return local


def pose_to_joints(tracks: PoseTracks) -> tuple[np.ndarray, np.ndarray]:
    """Local rotations and joint positions of a pose track (target bone lengths, exact).

    Shapes: -> local (T, J, 4), joints (T, J, 3)
    """
    local = local_rotations(tracks)
    joints = forward_kinematics(local, tracks.root, OFFSETS, SKEL, official_chains=False)  # (T, J, 3)
    return local, joints


def max_root_height(tracks: PoseTracks, pelvis_q: np.ndarray) -> np.ndarray:
    """Highest root y per frame at which each leg still reaches its ankle target.

    Used to lower the pelvis when the planted feet are far apart (long strides, lunges)
    instead of letting the IK pull a planted foot off its spot.  Shapes: -> (2, T)
    """
    ankles = ankle_targets(tracks)
    caps = []
    for s in (LEFT, RIGHT):
        hip_rel = Q.qrot(pelvis_q, np.broadcast_to(HIP_OFFSET[s], tracks.root.shape))  # (T, 3)
        hip_xz = tracks.root[:, [0, 2]] + hip_rel[:, [0, 2]]
        dh2 = ((ankles[s][:, [0, 2]] - hip_xz) ** 2).sum(-1)
        reach = (MAX_REACH - 0.0005) * LEG_LEN[s]  # = a 5-degree knee bend
        caps.append(ankles[s][:, 1] + np.sqrt(np.maximum(reach * reach - dh2, 0.0)) - hip_rel[:, 1])
    return np.stack(caps)


def swing_lift(tracks: PoseTracks, pelvis_q: np.ndarray, side: int, reach_frac: float = 0.99) -> np.ndarray:
    """How much a foot must rise so its leg is not over-stretched (the heel kicks up behind a runner).

    Shapes: -> (T,) metres (0 where the leg reaches)
    """
    ankle = ankle_targets(tracks)[side]
    hip = hip_positions(tracks.root, pelvis_q)[side]
    reach = reach_frac * LEG_LEN[side]
    dh2 = ((ankle[:, [0, 2]] - hip[:, [0, 2]]) ** 2).sum(-1)
    lowest = hip[:, 1] - np.sqrt(np.maximum(reach * reach - dh2, 0.0))
    return np.maximum(lowest - ankle[:, 1], 0.0)
