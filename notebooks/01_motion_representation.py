# %% [markdown]
# # 01 The motion representation: from joints to 263 numbers per frame
# We build the HumanML3D pose features of T2M slice by slice from joint positions, with every quirk of the official code, check each slice against `t2mlab.representation`, and turn the features back into joints.

# %% [markdown]
# T2M (Guo et al., CVPR 2022; the pose representation is in Sec. 5, "Pose Representation")
# never sees joint positions directly. Every frame is a 263-d vector: how the root turns and
# moves, how high it is, where the joints are relative to the root, how each bone is rotated,
# how fast every joint moves, and whether the feet touch the floor. This notebook builds that
# vector by hand.
#
# Plan: the skeleton → forward kinematics → one motion from the embedded corpus → the seven
# feature slices (each checked against the library) → the official quirks → the round trip →
# the real HumanML3D clip (if its fixture is present).

# %%
from pathlib import Path

import numpy as np
from IPython.core.pylabtools import select_figure_formats
from IPython.display import display
from matplotlib.figure import Figure
from scipy.ndimage import gaussian_filter1d

from t2mlab import quaternion as Q
from t2mlab.data.synthetic import SynthConfig
from t2mlab.data.synthetic.actions import Action
from t2mlab.data.synthetic.motion import synthesize
from t2mlab.representation import (
    HEADING_SMOOTH_SIGMA,
    canonical_joints,
    feature_layout,
    features_to_joints,
    features_to_joints_from_rotations,
    joints_to_features,
)
from t2mlab.skeleton import T2M_BONE_LENGTHS, bone_lengths, forward_kinematics, get_skeleton
from t2mlab.viz.raster import filmstrip, fit_camera, render_frame_raster

select_figure_formats(get_ipython(), {"png"})  # show matplotlib Figures inline (no pyplot, any backend)

# %%
import os
SMOKE = os.environ.get("T2MLAB_SMOKE") == "1"   # the tests set this; same code, smaller numbers
PRESET = "smoke" if SMOKE else "lab"            # (not used here: no training in this notebook)
MOTIONS = 60 if SMOKE else None                 # None = the default corpus size (not needed here)
SEED = 3                                        # the synthetic motion below
REAL_DIR = os.environ.get("T2MLAB_HUMANML3D")   # optional: your own HumanML3D folder (new_joint_vecs/, ...)
FIXTURE = Path("../../shared/fixtures/humanml3d")  # the real clip 012314, when this checkout has it

# %% [markdown]
# ## 1. The skeleton
#
# HumanML3D uses the 22 SMPL body joints. `get_skeleton("t2m")` holds the official constants:
# joint names, the **kinematic chains** (right leg, left leg, spine, right arm, left arm; both
# arms start at spine3, joint 9), the **raw offsets** (unit bone directions in a rest pose that
# faces +Z with its left side at +X, arms hanging down) and the **target offsets**: every clip
# of HumanML3D is retargeted onto the bone lengths of clip 000021. A bone `parent -> j` is
# stored at index `j`.

# %%
skel = get_skeleton("t2m")
J = skel.num_joints
print(J, "joints; chains:", skel.kinematic_chain)
print("parents:", skel.parents)
assert J == 22 and skel.feature_dim == 263
assert skel.kinematic_chain[3][0] == skel.kinematic_chain[4][0] == skel.joint_index("spine3")

# %% [markdown]
# The rest pose: put each bone's target offset on top of its parent. Its bone lengths are the
# table `T2M_BONE_LENGTHS`.

# %%
rest = np.zeros((J, 3))
for a, b in skel.bones:             # chain order: a parent is always placed before its child
    rest[b] = rest[a] + skel.tgt_offsets[b]
rest[:, 1] -= rest[:, 1].min()      # stand it on the floor
np.testing.assert_allclose(bone_lengths(rest, skel), T2M_BONE_LENGTHS, atol=1e-6)
# the body parts colour the pictures: left limbs in blues, right limbs in red/orange, the spine dark grey
print({p: [skel.joint_names[j] for j in range(J) if skel.body_part(j) == p] for p in ("left_arm", "right_leg")})

# %%
fig = Figure(figsize=(6, 3.2), layout="constrained")
for i, az in enumerate((0, 90)):
    ax = fig.add_subplot(1, 2, i + 1)
    ax.imshow(render_frame_raster(rest, size=(240, 200), camera=fit_camera(rest, (240, 200), azimuth=az)))
    ax.set_title(f"rest pose ({'front' if az == 0 else 'side'})")
    ax.axis("off")
fig

# %% [markdown]
# ## 2. Forward kinematics
#
# A pose can also be given as one rotation per bone. Forward kinematics walks each chain and
# adds the rotated offset of every bone to its parent's position. The **official** version
# restarts every chain from the root rotation, so the arm chains (which start at spine3) do
# not feel the rotations of the spine joints 3, 6 and 9. Here it is from scratch, one joint at
# a time (quaternions are `(w, x, y, z)`; we borrow only the algebra, `Q.qmul` and `Q.qrot`):

# %%
def my_forward_kinematics(local_quat, root_pos, offsets, official_chains=True):
    """local_quat (J, 4), root_pos (3,), offsets (J, 3) -> joints (J, 3); one frame."""
    pos = np.zeros((J, 3))
    pos[0] = root_pos
    glob = [None] * J                           # accumulated rotation of each bone
    glob[0] = local_quat[0]
    for chain in skel.kinematic_chain:
        R = local_quat[0]                       # official: every chain restarts at the root
        for a, b in zip(chain[:-1], chain[1:]):
            parent_R = R if official_chains else glob[a]
            glob[b] = Q.qmul(parent_R, local_quat[b])
            R = glob[b]
            pos[b] = pos[a] + Q.qrot(glob[b], offsets[b])
    return pos

# %% [markdown]
# Test it on a pose of our own: bend the spine forward (15° at each of the three spine joints)
# and lift the left arm forward. The two FK flavours differ exactly where the spine bend should
# carry the arms.

# %%
def about(axis, degrees):
    """Unit quaternion for a rotation of `degrees` about the x, y or z axis."""
    half = np.radians(degrees) / 2
    q = np.zeros(4)
    q[0], q["xyz".index(axis) + 1] = np.cos(half), np.sin(half)
    return q

local = np.tile([1.0, 0, 0, 0], (J, 1))                  # (J, 4) identity everywhere
for j in (3, 6, 9):
    local[j] = about("x", 15)                            # bend the spine forward, 45 degrees in total
local[skel.joint_index("left_shoulder")] = about("x", -80)  # bone left_collar->left_shoulder and the arm below: lift forward
root = np.array([0.0, 0.95, 0.0])

for official in (True, False):
    mine = my_forward_kinematics(local, root, skel.tgt_offsets, official_chains=official)
    lib = forward_kinematics(local, root, None, skel, official_chains=official)
    np.testing.assert_allclose(mine, lib, atol=1e-12)
pose_official = forward_kinematics(local, root, None, skel, official_chains=True)
pose_tree = forward_kinematics(local, root, None, skel, official_chains=False)
moved = np.linalg.norm(pose_official - pose_tree, axis=1)
print("joints that differ between the two FKs:", [skel.joint_names[j] for j in np.flatnonzero(moved > 1e-9)])
assert moved[16:22].min() > 0.01 and moved[:16].max() < 1e-12  # collars point along x: a bend about x leaves them

# %%
fig = Figure(figsize=(6, 3.2), layout="constrained")
for i, (name, pose) in enumerate((("official chains", pose_official), ("anatomical tree", pose_tree))):
    ax = fig.add_subplot(1, 2, i + 1)
    ax.imshow(render_frame_raster(pose, size=(240, 200), camera=fit_camera(pose, (240, 200), azimuth=90)))
    ax.set_title(f"{name} (seen from the left)")
    ax.axis("off")
fig

# %% [markdown]
# With official chains the arms keep the directions they would have on an upright torso (the
# right arm still hangs straight down, the lifted left arm still points forward) although the
# spine bends; with the anatomical tree they tilt forward with it. The official convention is
# the one the HumanML3D **rotation** features assume (quirk 4 below). To animate a skeleton, use
# `official_chains=False`.
#
# ## 3. A motion
#
# We make one motion with the embedded corpus's generator (notebook
# [02 embedded corpus](02_embedded_corpus.ipynb) explains it): a person walks a full circle
# clockwise. Its joints come out with the exact target bone lengths, so retargeting changes
# nothing here.

# %%
synth = synthesize(np.random.default_rng(SEED), SynthConfig(), actions=[Action("circle", direction="clockwise", angle=360.0)])
joints = synth.joints.astype(np.float64)                   # (T, J, 3) float64: the exact path
T = len(joints)
np.testing.assert_allclose(bone_lengths(joints, skel)[0], T2M_BONE_LENGTHS, atol=1e-9)
print(f"T = {T} frames ({T / skel.fps:.1f} s at {skel.fps:g} fps)")
strip = filmstrip(joints, n_keyframes=6, captions="a person walks a full circle clockwise")
fig = Figure(figsize=(9, 2.4), layout="constrained")
ax = fig.add_subplot(1, 1, 1)
ax.imshow(strip)
ax.axis("off")
fig

# %% [markdown]
# ### Steps 1-4: the canonical clip
#
# Before any feature, the official `process_file` retargets the clip (scaled by the right-leg
# length of frame 0 only), puts it on the floor (lowest joint of the whole clip at y = 0), moves
# the frame-0 root to the XZ origin, and turns it so that **frame 0 faces +Z**. The facing
# direction comes from the hips and shoulders: `across = (r_hip - l_hip) + (r_sh - l_sh)` points
# to the body's right, and `forward = y × across`. Floor, origin and facing, by hand:

# %%
r_hip, l_hip, r_sh, l_sh = skel.face_joint_indx           # (2, 1, 17, 16)
g = joints.copy()
g[:, :, 1] -= g[:, :, 1].min()                              # floor
g[:, :, [0, 2]] -= g[0, 0, [0, 2]]                          # frame-0 root at the XZ origin
across = (g[0, r_hip] - g[0, l_hip]) + (g[0, r_sh] - g[0, l_sh])
forward = np.cross([0.0, 1.0, 0.0], across)
angle = np.arctan2(forward[0], forward[2])                  # heading of frame 0 about +Y
c, s = np.cos(-angle), np.sin(-angle)
R_y = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])          # rotate by -angle about +Y
g = g @ R_y.T
np.testing.assert_allclose(g, canonical_joints(joints, skel), atol=1e-9)
facing = np.cross([0, 1, 0], (g[0, r_hip] - g[0, l_hip]) + (g[0, r_sh] - g[0, l_sh]))
print("frame 0 now faces", np.round(facing / np.linalg.norm(facing), 6))

# %% [markdown]
# ### Step 5: foot contacts (4 columns, the last ones)
#
# A foot joint (left ankle and toe, right ankle and toe) is "in contact" between frames t and
# t+1 when its **squared** displacement `dx² + dy² + dz²` is below `feet_thre = 0.002` m²
# (a speed below 0.9 m/s at 20 fps).

# %%
lay = feature_layout(skel)
lib = joints_to_features(joints, skel)                     # (T-1, 263) the library, float64 path
fid = list(skel.fid_l) + list(skel.fid_r)                  # [7, 10, 8, 11]
contacts = np.zeros((T - 1, 4))
for t in range(T - 1):
    for k, j in enumerate(fid):
        step = g[t + 1, j] - g[t, j]
        contacts[t, k] = float(step @ step < skel.feet_thre)
np.testing.assert_array_equal(contacts, lib[:, lay.contacts])
print("share of frames with each foot joint planted:", contacts.mean(0).round(2))

# %% [markdown]
# ### Step 6: the heading, with two official quirks
#
# The features describe the body relative to its **heading**, a rotation about +Y per frame.
#
# * **Hip-order bug.** The official IK unpacks `face_joint_indx` as `(l_hip, r_hip, sdr_r, sdr_l)`,
#   so its hip term is `(left - right)` while the shoulder term is `(right - left)`: the hips
#   *subtract* from the shoulders instead of adding. The shoulders are wider, so the direction
#   survives, but it is noisier (the shoulders swing with the arms).
# * **Sigma-20 smoothing.** The unnormalised forward vectors are smoothed over time with a
#   Gaussian of σ = 20 frames (1 s), edges repeated, and only then normalised.
#
# The smoothing is a plain convolution; here it is without scipy, checked against the
# `gaussian_filter1d` the official code calls:

# %%
def smooth(x, sigma):
    """Gaussian smoothing along axis 0, edges repeated (scipy mode='nearest', truncate=4)."""
    radius = int(4 * sigma + 0.5)
    k = np.exp(-0.5 * (np.arange(-radius, radius + 1) / sigma) ** 2)
    k /= k.sum()
    padded = np.concatenate([np.repeat(x[:1], radius, 0), x, np.repeat(x[-1:], radius, 0)])
    return np.stack([(k[:, None] * padded[t : t + 2 * radius + 1]).sum(0) for t in range(len(x))])

bug_across = (g[:, l_hip] - g[:, r_hip]) + (g[:, r_sh] - g[:, l_sh])   # (T, 3) left-minus-right hips!
bug_across /= np.linalg.norm(bug_across, axis=1, keepdims=True)
raw_forward = np.cross([0.0, 1.0, 0.0], bug_across)                     # (T, 3)
smooth_forward = smooth(raw_forward, HEADING_SMOOTH_SIGMA)
np.testing.assert_allclose(smooth_forward, gaussian_filter1d(raw_forward, 20, axis=0, mode="nearest"), atol=1e-12)
smooth_forward /= np.linalg.norm(smooth_forward, axis=1, keepdims=True)

# %% [markdown]
# The heading quaternion `r[t]` is the shortest arc from the forward direction to +Z. For a
# horizontal unit vector `f = (fx, 0, fz)` the official `qbetween` gives
# `r = normalise(1 + fz, 0, -fx, 0)`: a rotation about +Y whose **w is never negative**. The
# third quirk: **frame 0's heading is forced to the identity**.

# %%
r = np.zeros((T, 4))
for t in range(T):
    fx, fz = smooth_forward[t, 0], smooth_forward[t, 2]
    r[t] = np.array([1 + fz, 0.0, -fx, 0.0]) / np.hypot(1 + fz, fx)
r[0] = (1.0, 0.0, 0.0, 0.0)                                 # official: identity root at frame 0
assert (r[:, 0] >= 0).all()

def rotate_y(q, v):
    """Rotate v (..., 3) by a rotation q = (w, 0, y, 0) about +Y (the matrix of that quaternion)."""
    w, y = q[0], q[2]
    x_new = (1 - 2 * y * y) * v[..., 0] + 2 * w * y * v[..., 2]
    z_new = -2 * w * y * v[..., 0] + (1 - 2 * y * y) * v[..., 2]
    return np.stack([x_new, v[..., 1], z_new], axis=-1)

# %% [markdown]
# ### Step 7: the root (columns 0-3)
#
# * **Rotation velocity** (column 0): `r[t+1] r[t]⁻¹` is again a rotation about +Y,
#   `(cos a, 0, sin a, 0)`; the official code stores `arcsin` of its y component, which for two
#   Y-quaternions is `y[t+1] w[t] - w[t+1] y[t]`. That is **half** the turn angle per frame.
# * **Linear velocity** (columns 1-2): the root's XZ step from t to t+1, rotated by the heading
#   of **t+1**.
# * **Height** (column 3): the root's y.

# %%
rot_vel = np.zeros(T - 1)
lin_vel = np.zeros((T - 1, 2))
root_y = np.zeros(T - 1)
for t in range(T - 1):
    rot_vel[t] = np.arcsin(np.clip(r[t + 1, 2] * r[t, 0] - r[t + 1, 0] * r[t, 2], -1, 1))
    lin_vel[t] = rotate_y(r[t + 1], g[t + 1, 0] - g[t, 0])[[0, 2]]
    root_y[t] = g[t, 0, 1]
np.testing.assert_allclose(rot_vel, lib[:, lay.root_rot_vel][:, 0], atol=1e-12)
np.testing.assert_allclose(lin_vel, lib[:, lay.root_lin_vel], atol=1e-12)
np.testing.assert_allclose(root_y, lib[:, lay.root_y][:, 0], atol=1e-12)
print(f"heading turned {np.degrees(2 * rot_vel.sum()):.1f} degrees in total; mean speed "
      f"{np.linalg.norm(lin_vel, axis=1).mean() * skel.fps:.2f} m/s")

# %% [markdown]
# Two things in that line deserve a word. The angle is **positive** for a clockwise walk: seen
# from above, clockwise is a negative rotation about +Y, but `r[t]` is the rotation that turns
# the body's forward back to +Z, so it turns the opposite way. And it is 354°, not 360°: about
# 5.4° are lost at the heading wrap of section 4 (one row with the wrong sign), the rest to the
# σ = 20 smoothing at the clip's ends.

# %% [markdown]
# ### Step 8: rotation-invariant joint positions, "ric" (columns 4-66)
#
# Joints 1..21 relative to the root's XZ (y stays the absolute height), rotated by the heading
# of t: the same pose gives the same numbers wherever the person stands and whichever way they
# face.

# %%
ric = np.zeros((T - 1, J - 1, 3))
for t in range(T - 1):
    rel = g[t] - np.array([g[t, 0, 0], 0.0, g[t, 0, 2]])
    ric[t] = rotate_y(r[t], rel)[1:]
np.testing.assert_allclose(ric.reshape(T - 1, -1), lib[:, lay.ric], atol=1e-12)

# %% [markdown]
# ### Step 9: local rotations as continuous 6D (columns 67-192)
#
# Inverse kinematics gives each bone the **shortest-arc** rotation from its raw direction to
# its direction in the frame (so twist about a bone is never recovered), then makes it local:
# relative to the previous bone of its chain, or, for the first bone of a chain, relative to
# the **root heading** (quirk 4: arm chains restart from the root, matching official FK).
# Each rotation is stored as the first two columns of its matrix (Zhou et al. 2019), the last
# frame is dropped.

# %%
def matrix_of(q):
    """3x3 rotation matrix of a unit quaternion (w, x, y, z)."""
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])

rot6d = np.zeros((T - 1, J - 1, 6))
for t in range(T - 1):
    for chain in skel.kinematic_chain:
        prev_glob = r[t]                                      # the chain starts from the root heading
        for a, b in zip(chain[:-1], chain[1:]):
            bone = g[t, b] - g[t, a]
            glob = Q.qbetween(skel.raw_offsets[b], bone / np.linalg.norm(bone))
            local_b = Q.qmul(Q.qinv(prev_glob), glob)
            m = matrix_of(local_b)
            rot6d[t, b - 1] = np.concatenate([m[:, 0], m[:, 1]])
            prev_glob = glob
np.testing.assert_allclose(rot6d.reshape(T - 1, -1), lib[:, lay.rot6d], atol=1e-9)

# %% [markdown]
# ### Step 10: local velocities (columns 193-258)
#
# Every joint's step from t to t+1, rotated by the heading of **t** (the root's linear velocity
# used t+1: an official inconsistency, kept).

# %%
local_vel = np.zeros((T - 1, J, 3))
for t in range(T - 1):
    local_vel[t] = rotate_y(r[t], g[t + 1] - g[t])
np.testing.assert_allclose(local_vel.reshape(T - 1, -1), lib[:, lay.local_vel], atol=1e-12)

# %% [markdown]
# All seven slices agree with `joints_to_features`. Concatenated in the official order they are
# the library's feature matrix. (The paper's tuple lists positions, velocities, rotations and
# gives each 3j, 3j and 6j numbers; the code stores ric, rot6d, velocities, and only the
# velocities include the root: 4 + 63 + 126 + 66 + 4 = 263.)

# %%
motion = np.concatenate([rot_vel[:, None], lin_vel, root_y[:, None], ric.reshape(T - 1, -1),
                         rot6d.reshape(T - 1, -1), local_vel.reshape(T - 1, -1), contacts], axis=1)  # (T-1, D)
np.testing.assert_allclose(motion, lib, atol=1e-9)
print(motion.shape, {name: (s.start, s.stop) for name, s in lay.slices.items()})

# %% [markdown]
# The whole clip as a heatmap (each column standardised so all slices are visible), and a few
# columns as curves: the half-angle rotation velocity, the forward speed, and one contact. The
# spike of the rotation velocity at row 0 and its dip to a negative value near row 82 are two
# of the quirks of section 4.

# %%
z = (motion - motion.mean(0)) / (motion.std(0) + 1e-8)
fig = Figure(figsize=(9, 5.5), layout="constrained")
ax = fig.add_subplot(2, 1, 1)
ax.imshow(z.T, aspect="auto", cmap="RdBu_r", vmin=-3, vmax=3, interpolation="nearest")
for name, sl in lay.slices.items():
    ax.axhline(sl.start - 0.5, color="k", lw=0.6)
    if sl.stop - sl.start > 4:                               # the 4 root columns are too thin to label
        ax.text(T, (sl.start + sl.stop) / 2, name, fontsize=7, va="center")
ax.set_xlabel("frame t")
ax.set_ylabel("feature column")
ax.set_title("263-d features, standardised per column")
ax2 = fig.add_subplot(2, 1, 2)
ax2.plot(np.degrees(motion[:, 0]), label="rot vel (half angle, degrees)")
ax2.plot(motion[:, 2] * skel.fps, label="forward speed (m/s)")
ax2.plot(motion[:, lay.contacts.start] * 2, label="left ankle contact (x 2)", lw=0.8)
ax2.set_xlabel("frame t")
ax2.set_ylabel("value (unit in the legend)")
ax2.legend(fontsize=7)
fig

# %% [markdown]
# ## 4. The quirks, seen in the numbers
#
# **Identity root at frame 0.** Row 0's rotation velocity measures the jump from the forced
# identity to the smoothed hip-bug heading of frame 1, not a real turn of the body:

# %%
print(f"rot vel row 0: {np.degrees(motion[0, 0]):+.2f} deg, rows 1-5: {np.degrees(motion[1:6, 0]).round(2)}")
assert abs(motion[0, 0] - motion[1, 0]) > abs(motion[2, 0] - motion[1, 0])

# %% [markdown]
# **Smoothing hides fast turns.** The 360° spin in place below is a 25-frame action (1.25 s at
# 20 fps) whose body turns through the whole circle in 16 of those frames (0.8 s): short against
# the smoothing, whose kernel (σ = 20 frames, 1 s) reaches 80 frames to each side. The smoothed
# forward vectors of a whole turn average out and the features barely see it (the body's turning
# is then encoded in ric and rot6d instead).

# %%
spin = synthesize(np.random.default_rng(SEED), SynthConfig(),
                  actions=[Action("walk", direction="forward", reps=4), Action("spin", side="left", angle=360.0)])
spin_feats = joints_to_features(spin.joints.astype(np.float64), skel)
spin_action = spin.plan[-1]                                 # the spin's place on the clip's timeline
turning = np.flatnonzero(np.abs(np.diff(spin.tracks.heading)) > 1e-9)   # frames where the body's heading moves
print(f"the spin action: {spin_action.frames} frames ({spin_action.frames / skel.fps:.2f} s); the body turns "
      f"during {len(turning)} frames ({len(turning) / skel.fps:.2f} s)")
print(f"spin clip: the heading features turn {np.degrees(2 * spin_feats[:, 0].sum()):.1f} degrees in total")
assert abs(np.degrees(2 * spin_feats[:, 0].sum())) < 30

# %% [markdown]
# **Heading wrap.** Because `w ≥ 0`, `r[t]` flips sign at the frame where the smoothed forward
# passes -Z (w goes through 0). `r[t+1] r[t]⁻¹` then has the *opposite* y component, and one row
# of rotation velocity gets the wrong sign. The circle above passes -Z once. (The sign changes
# twice, into the wrong row and back out of it: that is one wrong row, row `wrap - 1`, the step
# into the frame `wrap`.)

# %%
wrap = int(np.argmin(r[:, 0]))
print(f"w is smallest ({r[wrap, 0]:.4f}) at frame {wrap}; rot vel around it (deg):",
      np.degrees(motion[wrap - 3 : wrap + 3, 0]).round(2))
sign = np.sign(motion[:, 0])
flips = np.flatnonzero(sign[1:-1] != sign[2:]) + 2
print("rows where the rotation velocity changes sign:", flips)
assert any(abs(f - wrap) <= 1 for f in flips)

# %% [markdown]
# ## 5. The round trip: features → joints
#
# `features_to_joints` is the official `recover_from_ric`: integrate the rotation velocity
# (θ[0] = 0, the half angles summed), integrate the root velocity, then rotate the ric back and
# add the root's XZ. This is how the dataset's `new_joints` were made. The rotation features
# are not used at all; `features_to_joints_from_rotations` (official `recover_from_rot`) uses
# them instead, through FK with official chains.

# %%
back = features_to_joints(motion, skel)                     # (T-1, J, 3)
err = np.linalg.norm(back - g[:-1], axis=-1).max(axis=1)   # (T-1,) worst joint per frame
print(f"recover_from_ric: max error before the wrap {err[:wrap].max():.1e} m, after it {err[wrap:].max():.3f} m")
assert err[: wrap - 1].max() < 1e-9

back_rot = features_to_joints_from_rotations(motion, skel)
err_rot = np.linalg.norm(back_rot - back, axis=-1)
print(f"recover_from_rot vs recover_from_ric: max joint difference before the wrap {err_rot[:wrap].max():.0e} m; "
      f"over the whole clip median {np.median(err_rot) * 100:.2f} cm, max {err_rot.max() * 100:.2f} cm")

# %% [markdown]
# Before the wrap the round trip is exact, and the two decoders agree. After it, the recovered
# heading is off by twice one frame's turn, so the rest of the circle is slightly rotated: a real
# property of every HumanML3D clip that turns through -Z, not a bug of this notebook (exercise 5
# asks why the two decoders then disagree as well). Compare the floor paths:

# %%
fig = Figure(figsize=(4.5, 4.2), layout="constrained")
ax = fig.add_subplot(1, 1, 1)
ax.plot(g[:-1, 0, 0], g[:-1, 0, 2], label="canonical joints")
ax.plot(back[:, 0, 0], back[:, 0, 2], "--", label="recovered from features")
ax.plot(*g[wrap, 0, [0, 2]], "ko", label=f"heading wrap (frame {wrap})")
ax.set_aspect("equal")
ax.invert_xaxis()                                           # seen from +Y with z up the page, +x points left
ax.set_xlabel("x (m)")
ax.set_ylabel("z (m)")
ax.legend(fontsize=8)
ax.set_title("root path seen from above (clockwise)")
fig

# %% [markdown]
# ## 6. The real HumanML3D clip
#
# If this checkout has the fixture `../shared/fixtures/humanml3d/` (a path from the repository
# root; `FIXTURE` above is `../../shared/...` because the notebook runs in `notebooks/`; clip
# 012314, a tennis serve, from the public release), we decode its shipped features and compare
# with the shipped joints, which were made by `recover_from_ric` (float32). The fixture also
# holds the 171 input frames of the official extraction, rebuilt from the shipped joints (the
# original input file is not public; see the fixture's README): our float32 extraction of them
# should give the shipped features up to float32 rounding. Point `T2MLAB_HUMANML3D` at your own
# HumanML3D folder to look at its first clip instead. Without either, this section only says so.

# %%
real = None
if REAL_DIR:
    from t2mlab.data.humanml3d import HumanML3DFolder

    folder = HumanML3DFolder(REAL_DIR)
    first = folder.split_ids("all")[0]
    real = (first, folder.features(first, mmap=False), folder.joints(first) if folder.has_joints else None)
    real_skel = get_skeleton(folder.dataset)        # a KIT-ML folder: 21 joints, 251 features
elif (FIXTURE / "new_joint_vecs_012314.npy").is_file():
    real = ("012314", np.load(FIXTURE / "new_joint_vecs_012314.npy"), np.load(FIXTURE / "new_joints_012314.npy"))
    real_skel = skel
print("real clip:", "none found (fixture absent and T2MLAB_HUMANML3D unset)" if real is None else real[0])

# %%
if real is not None:
    name, real_feats, real_joints = real
    decoded = features_to_joints(real_feats, real_skel)
    if real_joints is not None:
        gap = np.abs(decoded - real_joints).max()
        print(f"clip {name}: {len(real_feats)} frames; |recover_from_ric(features) - new_joints| = {gap:.1e}")
        assert gap < 1e-4
    process_input = FIXTURE / "process_input_012314.npy"
    if name == "012314" and process_input.is_file():
        # the 171 frames the official extraction saw (rebuilt): our features should match the shipped ones
        ours = joints_to_features(np.load(process_input).astype(np.float32), skel)
        for slice_name, sl in lay.slices.items():
            print(f"  {slice_name:12s} max |ours - shipped| = {np.abs(ours[:, sl] - real_feats[:, sl]).max():.1e}")
        assert np.abs(ours[:, lay.rot6d] - real_feats[:, lay.rot6d]).max() < 1e-3
    real_strip = filmstrip(decoded, n_keyframes=6, captions=f"{'KIT-ML' if real_skel.name == 'kit' else 'HumanML3D'} clip {name}")
    real_std = (real_feats - real_feats.mean(0)) / (real_feats.std(0) + 1e-8)
    fig = Figure(figsize=(9, 4.5), layout="constrained")
    fig.add_subplot(2, 1, 1).imshow(real_strip)
    fig.axes[0].axis("off")
    ax = fig.add_subplot(2, 1, 2)
    ax.imshow(real_std.T, aspect="auto", cmap="RdBu_r", vmin=-3, vmax=3, interpolation="nearest")
    ax.set_xlabel("frame t")
    ax.set_ylabel("feature column")
    ax.set_title(f"clip {name}: features, standardised per column")
    display(fig)
else:
    print("No real clip: the synthetic corpus uses the same code path (notebook 02), so nothing above depends on it.")

# %% [markdown]
# ## Summary
#
# * The HumanML3D feature of a frame is 263 numbers: root rotation velocity (1, a half angle),
#   root XZ velocity in the heading of t+1 (2), root height (1), ric (63), rot6d (126), local
#   velocities in the heading of t (66) and foot contacts on squared displacement (4).
# * We rebuilt every slice in plain numpy loops and matched `joints_to_features` to 1e-9.
# * The official quirks are in the numbers: the hip-order bug and σ = 20 smoothing of the
#   heading (a quick 360° spin nearly vanishes from the root features), the identity heading at
#   frame 0, arm chains restarting from the root heading (FK and rot6d), and the heading wrap,
#   which makes the round trip exact only up to the frame where the heading passes -Z.
# * `features_to_joints` (recover_from_ric) inverts the features; on the real clip it
#   reproduces the shipped joints.
#
# ## Exercises
#
# 1. Fix the hip-order bug in `bug_across` (use `r_hip - l_hip`) and plot the heading angle of
#    both versions over time. Which is smoother? Why does the official one still work?
# 2. `joints_to_features` reads the module constant `t2mlab.representation.HEADING_SMOOTH_SIGMA`
#    on every call (the name imported at the top is only a copy). Set it to 2 with
#    `import t2mlab.representation as rep; rep.HEADING_SMOOTH_SIGMA = 2`, recompute the spin
#    clip's features and set it back to 20: how many degrees does the spin turn now? What would
#    that change for a model that has to generate spins?
# 3. Lower `feet_thre` from 0.002 to 1e-8 (`joints_to_features(joints, feet_thre=...)`) and
#    watch the share of contact frames, for the circle and, if the fixture is there, for the
#    real clip (`np.load(FIXTURE / "process_input_012314.npy")`). Why does the synthetic share
#    level off near one half while the real one falls to almost zero? (Look at the squared
#    displacement of a planted synthetic foot.)
# 4. Walk the circle counterclockwise (`direction="counterclockwise"`): where does the heading
#    wrap now, and which sign has the wrong row? Then try to make the heading pass -Z twice.
#    Print `synth.plan` first: `synthesize` shrinks what does not fit into
#    `SynthConfig.max_frames` = 196 frames, so a 720° circle, or this circle followed by a turn,
#    comes back with a 180° circle (a `speed="fast"` circle leaves room for a turn; a 720° one
#    never fits).
# 5. Compare `features_to_joints` with `features_to_joints_from_rotations` joint by joint and
#    frame by frame: which joints differ most, from which frame on, and which quirk explains it?
#    (Hint: the heading error enters ric through `qinv(quat)` and the FK through `quat`.)
