"""The procedural motions are physically plausible and do what their captions say."""

import numpy as np
import pytest

from t2mlab.data.synthetic.body import BONE_LEN
from t2mlab.data.synthetic.config import SynthConfig
from t2mlab.data.synthetic.corpus import motion_rng
from t2mlab.data.synthetic.motion import sample_action, synthesize
from t2mlab.data.synthetic.primitives import PRIMITIVES, Action, action_duration
from t2mlab.data.synthetic.style import MotionStyle, sample_style
from t2mlab.representation import features_to_joints, joints_to_features
from t2mlab.skeleton import bone_lengths, get_skeleton

FPS = 20.0
STYLE = MotionStyle()


def _one(action: Action, seed: int = 0, style: MotionStyle = STYLE):
    return synthesize(np.random.default_rng(seed), SynthConfig(), actions=[action], style=style)


def _feats(joints):
    return joints_to_features(joints.astype(np.float32))


@pytest.fixture(scope="module")
def every_primitive():
    """Two random parameterisations of every primitive, each with a random performer."""
    rng = np.random.default_rng(7)
    out = []
    for name in PRIMITIVES:
        for _ in range(2):
            a = sample_action(name, rng)
            out.append((a, synthesize(rng, SynthConfig(), actions=[a], style=sample_style(rng))))
    return out


def test_there_are_at_least_twenty_parameterised_primitives():
    assert len(PRIMITIVES) >= 20
    params = {f for name in PRIMITIVES for f in ("side", "direction", "speed", "reps", "angle", "amount")}
    assert params <= set(Action.__dataclass_fields__)


def test_every_primitive_has_exact_target_bone_lengths(every_primitive):
    skel = get_skeleton("t2m")
    for a, m in every_primitive:
        lengths = bone_lengths(m.joints, skel)  # (T, J)
        np.testing.assert_allclose(lengths[:, 1:], np.broadcast_to(BONE_LEN[1:], lengths[:, 1:].shape), atol=1e-6,
                                   err_msg=a.name)


def test_no_joint_goes_below_the_floor_and_feet_touch_it(every_primitive):
    for a, m in every_primitive:
        per_frame_min = m.joints[:, :, 1].min(1)
        assert per_frame_min.min() > -0.01, (a.name, per_frame_min.min())  # penetration < 1 cm
        assert abs(m.joints[:, :, 1].min()) < 1e-3, a.name  # planted toes are on the floor


def test_planted_feet_do_not_slide(every_primitive):
    for a, m in every_primitive:
        toes = m.joints[:, [10, 11]]  # (T, 2, 3)
        for s in (0, 1):
            both = m.stance[s, 1:] & m.stance[s, :-1]
            step = np.linalg.norm(np.diff(toes[:, s, [0, 2]], axis=0), axis=-1) * FPS  # m/s
            if both.any():
                assert step[both].max() < 0.01, (a.name, s, step[both].max())


def test_root_height_and_joint_speeds_are_human(every_primitive):
    for a, m in every_primitive:
        root_y = m.joints[:, 0, 1]
        assert 0.4 < root_y.min() and root_y.max() < 1.45, (a.name, root_y.min(), root_y.max())
        speed = np.linalg.norm(np.diff(m.joints, axis=0), axis=-1) * FPS
        assert speed.max() < 15.0, (a.name, speed.max())  # a fast throw reaches ~12 m/s at the wrist


def _max_acc(joints):
    return (np.linalg.norm(np.diff(joints, 2, axis=0), axis=-1) * FPS * FPS).max()  # m/s^2


@pytest.mark.parametrize("acts", [
    [Action("wave", side="left", reps=3), Action("walk", direction="forward", reps=4),
     Action("raise_arms", side="both", direction="up"), Action("turn", side="right", angle=90)],
    [Action("squat", reps=1), Action("sidestep", direction="left", reps=3), Action("bow", angle=45)],
    [Action("jog", direction="forward", reps=6), Action("clap", reps=3), Action("sit")],
])
def test_blending_actions_adds_no_pops(acts):
    # A transition that jumped would show an acceleration far above that of the actions alone
    # (a 1 m/s velocity jump within one frame is 20 m/s^2 at 20 fps).
    alone = max(_max_acc(_one(a).joints) for a in acts)
    together = _max_acc(_one_seq(acts).joints)
    assert together < 1.15 * alone + 5.0, (together, alone)


def _one_seq(actions, seed=0):
    return synthesize(np.random.default_rng(seed), SynthConfig(), actions=actions, style=STYLE)


@pytest.mark.parametrize("gait", ["walk", "jog", "run"])
def test_contact_bits_are_on_while_a_foot_is_planted(gait):
    m = _one(Action(gait, direction="forward", reps=6))
    f = _feats(m.joints)
    for s, cols in ((0, (259, 260)), (1, (261, 262))):
        planted = m.stance[s, :-1] & m.stance[s, 1:]
        assert planted.sum() > 5
        assert f[planted][:, list(cols)].min() == 1.0
    # ... and off for part of every swing (the swing foot moves fast)
    assert f[:, 259:263].mean() < 0.95


def test_a_jump_leaves_the_ground():
    m = _one(Action("jump", direction="in_place", reps=1))
    feet_low = m.joints[:, [7, 8, 10, 11], 1].min(1)  # lowest foot joint per frame
    assert feet_low.max() > 0.1  # both feet clearly in the air at the top
    assert (feet_low > 0.05).sum() >= 3
    assert m.joints[:, 0, 1].max() > STYLE.stand_height + 0.1


def test_waving_the_left_hand_moves_the_left_wrist_much_more_than_the_right():
    m = _one(Action("wave", side="left", reps=4))
    rel = m.joints - m.joints[:, :1]  # root-relative
    path = np.linalg.norm(np.diff(rel, axis=0), axis=-1).sum(0)  # (J,)
    assert path[20] > 5 * path[21]
    assert rel[:, 20, 1].max() > rel[:, 15, 1].max() - 0.2  # the hand comes up to the head


def test_walking_backward_moves_the_root_against_the_facing_direction():
    fwd = _feats(_one(Action("walk", direction="forward", reps=5)).joints)
    back = _feats(_one(Action("walk", direction="backward", reps=5)).joints)
    # cols 1:3 are the root velocity (x, z) in the heading frame, where +z is the facing direction
    assert fwd[:, 2].sum() > 1.0 and back[:, 2].sum() < -0.5
    assert abs(back[:, 1].sum()) < 0.2 * abs(back[:, 2].sum())


def _facing(joints):
    across = (joints[:, 2] - joints[:, 1]) + (joints[:, 17] - joints[:, 16])  # right - left
    fwd = np.cross(np.array([0.0, 1.0, 0.0]), across)
    return fwd / np.linalg.norm(fwd, axis=-1, keepdims=True)


@pytest.mark.parametrize("side", ["left", "right"])
def test_turning_left_rotates_the_facing_toward_plus_x(side):
    """Heading is about +Y; the body faces +Z with its left at +X, so "turn left" turns toward +X.

    In the features this is a NEGATIVE root rotation velocity (col 0 is arcsin of the y of
    r_rot[t+1] r_rot[t]^-1, where r_rot rotates the facing back to +Z): about -pi/4 summed
    over a 90-degree left turn (half-angle radians).
    """
    m = _one(Action("turn", side=side, angle=90))
    f = _feats(m.joints)
    joints = features_to_joints(f)  # canonical frame: frame 0 faces +Z
    end = _facing(joints[-1:])[0]
    sign = 1.0 if side == "left" else -1.0
    assert sign * end[0] > 0.9
    np.testing.assert_allclose(f[:, 0].sum(), -sign * np.pi / 4, atol=0.15)


def test_walking_counterclockwise_turns_left():
    ccw = _feats(_one(Action("circle", direction="counterclockwise", angle=360, amount=1.0)).joints)
    cw = _feats(_one(Action("circle", direction="clockwise", angle=360, amount=1.0)).joints)
    assert ccw[:, 0].sum() < -2.5 and cw[:, 0].sum() > 2.5  # about -/+ pi (a full turn in half-angles)


@pytest.mark.parametrize("a", [Action("walk", direction="forward", reps=5), Action("wave", side="right", reps=3),
                               Action("squat", reps=2), Action("turn", side="left", angle=90),
                               Action("kick", side="left", reps=2), Action("clap", reps=4)])
def test_slowly_lengthens_the_same_action_and_quickly_shortens_it(a):
    from dataclasses import replace

    slow, normal, fast = (action_duration(replace(a, speed=s), STYLE) for s in ("slow", "normal", "fast"))
    assert slow > 1.2 * normal and fast < 0.9 * normal
    n_slow = len(_one(replace(a, speed="slow")).joints)
    n_norm = len(_one(replace(a, speed="normal")).joints)
    assert n_slow > n_norm


def test_more_repetitions_make_longer_motions():
    short = action_duration(Action("clap", reps=2), STYLE)
    long = action_duration(Action("clap", reps=6), STYLE)
    assert long > short + 1.0


def test_every_clip_is_between_40_and_196_feature_frames():
    for i in range(40):
        m = synthesize(motion_rng(3, i))
        assert 41 <= len(m.joints) <= 197  # the features drop one frame


def test_no_two_walks_are_identical():
    a = Action("walk", direction="forward", reps=5)
    rng = np.random.default_rng(0)
    j1 = synthesize(rng, SynthConfig(), actions=[a]).joints
    j2 = synthesize(rng, SynthConfig(), actions=[a]).joints
    n = min(len(j1), len(j2))
    f1, f2 = _feats(j1[:n]), _feats(j2[:n])
    assert np.abs(f1[:, 4:67] - f2[:, 4:67]).max() > 0.02  # different performers, different poses
