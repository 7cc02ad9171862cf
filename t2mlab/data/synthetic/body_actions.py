"""Leg and whole-body primitives: kick, balance, kneel, lunge, squat, sit, bow, bend over, pick up,
stretch, dance, stand, look around -- and the idle micro-motion laid under every clip.

Feet that leave the floor do so through ``Swing`` records (a kick is a swing that lands where it
took off, with a body-frame path for the toe); pelvis drops, hip shifts and trunk bends are
root and joint-angle channels, and the leg IK keeps the planted feet in place.
"""

from __future__ import annotations

import numpy as np

from t2mlab.data.synthetic.actions import (
    SIDE_INDEX, SPEED_FACTOR, Action, _arm, _arms, _commit, _f, _sgn, _spine, keyframes,
)
from t2mlab.data.synthetic.style import DEG, MotionStyle
from t2mlab.data.synthetic.timeline import FPS, Swing, Timeline, envelope, smoothstep

# ------------------------------------------------------------------------------------------
# Leg actions: kick, balance, kneel, lunge
# ------------------------------------------------------------------------------------------


def kick_duration(a: Action, style: MotionStyle) -> float:
    return (0.35 + a.reps * 0.9 * SPEED_FACTOR[a.speed] ** 0.7 + 0.3) * style.tempo


def render_kick(tl: Timeline, a: Action, start: int, n: int, rng: np.random.Generator) -> None:
    s = _sgn(a.side)
    leg = SIDE_INDEX[a.side]
    amp = a.amount * tl.style.amplitude
    per = (n - _f(0.65)) / a.reps
    side_kick = a.direction == "sideways"
    t = np.arange(n, dtype=np.float64)
    kick_curve = np.zeros(n)
    for k in range(a.reps):
        t0 = _f(0.35) + k * per
        u = np.linspace(0.0, 1.0, 41)
        up = keyframes(41, [0, 10, 22, 32, 40], [0, 0.15, 1.0, 0.3, 0])
        fw = keyframes(41, [0, 10, 22, 32, 40], [0, -0.35, 1.0, 0.3, 0])
        rel = np.zeros((41, 3))
        if side_kick:
            rel[:, 0] = s * 0.45 * amp * np.clip(fw, 0, None)
            rel[:, 1] = 0.45 * amp * up
        else:
            rel[:, 1] = 0.48 * amp * up
            rel[:, 2] = 0.6 * amp * fw
        tl.add_swing(leg, Swing(start + t0, start + t0 + per * 0.92, "stay", clearance=0.0, rel=rel,
                                pitch=30 * DEG * np.clip(fw, 0, None) * (u < 2)))
        kick_curve += keyframes(n, [t0, t0 + 0.25 * per, t0 + 0.55 * per, t0 + 0.92 * per], [0, -0.3, 1.0, 0])
    env = envelope(n, _f(0.35), _f(0.3))
    shift = np.zeros((n, 2))
    shift[:, 0] = -s * 0.05 * env  # weight onto the standing leg
    tl.add(tl.root_shift, start, shift)
    c = np.zeros((n, 22, 3))
    _spine(c, bend=-10 * DEG * np.clip(kick_curve, 0, None), lean_left=s * 3 * DEG)
    _arm(c, a.side, flex=-25 * DEG * kick_curve, abd=20 * DEG)
    other = "right" if a.side == "left" else "left"
    _arm(c, other, flex=30 * DEG * kick_curve, abd=20 * DEG, elbow=25 * DEG)
    _commit(tl, start, c, env, busy=("left", "right"))


def balance_duration(a: Action, style: MotionStyle) -> float:
    return (1.0 + a.reps * 1.0 + 0.8) * SPEED_FACTOR[a.speed] ** 0.5 * style.tempo


def render_balance(tl: Timeline, a: Action, start: int, n: int, rng: np.random.Generator) -> None:
    """Stand on the ``side`` leg with the other knee raised, arms out for balance."""
    s = _sgn(a.side)
    free = 1 - SIDE_INDEX[a.side]
    u = np.linspace(0, 1, 41)
    hold = smoothstep(u / 0.22) * smoothstep((1 - u) / 0.22)
    rel = np.zeros((41, 3))
    behind = a.variant == "behind"
    rel[:, 1] = (0.3 if behind else 0.34) * hold
    rel[:, 2] = (-0.25 if behind else 0.2) * hold
    tl.add_swing(free, Swing(start + _f(0.5), start + n - _f(0.45), "stay", clearance=0.0, rel=rel,
                             pitch=20 * DEG * hold))
    env = envelope(n, _f(0.5), _f(0.5))
    t = np.arange(n, dtype=np.float64)
    wobble = np.sin(2 * np.pi * t / _f(1.7) + rng.uniform(0, 6.28)) * 2.5 * DEG
    shift = np.zeros((n, 2))
    shift[:, 0] = s * 0.06 * env
    tl.add(tl.root_shift, start, shift)
    pel = np.zeros((n, 3))
    pel[:, 2] = wobble - s * 3 * DEG
    tl.add(tl.pelvis, start, pel * env[:, None])
    c = np.zeros((n, 22, 3))
    for side in ("left", "right"):
        _arm(c, side, abd=(65 * DEG + (1 if side == "left" else -1) * wobble * 3) * a.amount, elbow=10 * DEG)
    _spine(c, lean_left=-wobble * 1.5)
    _commit(tl, start, c, env, busy=("left", "right"))


def kneel_duration(a: Action, style: MotionStyle) -> float:
    return (1.2 + a.reps * 1.2 + 1.2) * SPEED_FACTOR[a.speed] ** 0.6 * style.tempo


def render_kneel(tl: Timeline, a: Action, start: int, n: int, rng: np.random.Generator) -> None:
    """Kneel on the ``side`` knee: that foot steps back, the pelvis lowers, then rise again."""
    leg = SIDE_INDEX[a.side]
    step_back = _f(0.55)
    tl.add_swing(leg, Swing(start + _f(0.1), start + step_back, "path", start + step_back, offset=(0.0, -0.5),
                            clearance=0.06, land_pitch=45 * DEG))
    tl.add_swing(leg, Swing(start + n - _f(0.75), start + n - _f(0.25), "path", start + n - _f(0.25),
                            clearance=0.06))
    down = keyframes(n, [_f(0.35), _f(1.2), n - _f(1.3), n - _f(0.55)], [0, 1, 1, 0])
    tl.add(tl.root_dy, start, -0.4 * down)
    shift = np.zeros((n, 2))
    shift[:, 1] = -0.08 * down
    tl.add(tl.root_shift, start, shift)
    c = np.zeros((n, 22, 3))
    _spine(c, bend=8 * DEG * down)
    c[:, 12, 0] += 8 * DEG * down
    for side in ("left", "right"):
        _arm(c, side, flex=15 * DEG * down, elbow=25 * DEG * down)
    _commit(tl, start, c, envelope(n, _f(0.3), _f(0.3)))


def lunge_duration(a: Action, style: MotionStyle) -> float:
    return (0.3 + a.reps * 2.3 * SPEED_FACTOR[a.speed] ** 0.6 + 0.2) * style.tempo


def render_lunge(tl: Timeline, a: Action, start: int, n: int, rng: np.random.Generator) -> None:
    leg = SIDE_INDEX[a.side]
    per = (n - _f(0.5)) / a.reps
    down = np.zeros(n)
    for k in range(a.reps):
        t0 = _f(0.3) + k * per
        out_end = t0 + 0.22 * per
        back0 = t0 + 0.75 * per
        tl.add_swing(leg, Swing(start + t0, start + out_end, "path", start + out_end, offset=(0.0, 0.6), clearance=0.07))
        tl.add_swing(leg, Swing(start + back0, start + t0 + 0.97 * per, "path", start + t0 + 0.97 * per, clearance=0.07))
        down += keyframes(n, [out_end - 1, t0 + 0.4 * per, t0 + 0.58 * per, back0 + 1], [0, 1, 1, 0])
    tl.add(tl.root_dy, start, -0.28 * down * a.amount)
    shift = np.zeros((n, 2))
    shift[:, 1] = 0.26 * down
    tl.add(tl.root_shift, start, shift)
    c = np.zeros((n, 22, 3))
    for side in ("left", "right"):
        _arm(c, side, abd=12 * DEG * down, elbow=20 * DEG * down)
    _commit(tl, start, c, envelope(n, _f(0.3), _f(0.3)))



# ------------------------------------------------------------------------------------------
# Whole-body actions: squat, sit, bow, bend over, pick up, stretch, dance, stand, look around
# ------------------------------------------------------------------------------------------


def squat_duration(a: Action, style: MotionStyle) -> float:
    return (0.3 + a.reps * 1.7 * SPEED_FACTOR[a.speed] ** 0.8 + 0.2) * style.tempo


def render_squat(tl: Timeline, a: Action, start: int, n: int, rng: np.random.Generator) -> None:
    per = (n - _f(0.5)) / a.reps
    t = np.arange(n, dtype=np.float64)
    down = np.zeros(n)
    for k in range(a.reps):
        t0 = _f(0.3) + k * per
        down += keyframes(n, [t0, t0 + 0.45 * per, t0 + 0.55 * per, t0 + per], [0, 1, 1, 0])
    depth = a.amount * tl.style.amplitude
    tl.add(tl.root_dy, start, -0.36 * depth * down)
    shift = np.zeros((n, 2))
    shift[:, 1] = -0.16 * depth * down
    tl.add(tl.root_shift, start, shift)
    pel = np.zeros((n, 3))
    pel[:, 0] = 30 * DEG * depth * down
    tl.add(tl.pelvis, start, pel)
    c = np.zeros((n, 22, 3))
    _spine(c, bend=5 * DEG * down)
    c[:, 12, 0] -= 20 * DEG * down  # keep looking ahead
    arms_forward = a.variant == "arms_forward"
    env = envelope(n, _f(0.3), _f(0.3))
    for side in ("left", "right"):
        if arms_forward:
            _arm(c, side, flex=85 * DEG * env, abd=-3 * DEG, elbow=-8 * DEG)
        else:
            _arm(c, side, flex=30 * DEG * down, elbow=40 * DEG * down)
    _commit(tl, start, c, np.ones(n) if not arms_forward else np.ones(n), busy=("left", "right") if arms_forward else ())


def sit_duration(a: Action, style: MotionStyle) -> float:
    return (1.2 + a.reps * 1.0 + (1.2 if a.variant != "stay" else 0.2)) * SPEED_FACTOR[a.speed] ** 0.6 * style.tempo


def render_sit(tl: Timeline, a: Action, start: int, n: int, rng: np.random.Generator) -> None:
    """Sit down on a chair (not modelled) and, unless ``variant == "stay"``, stand back up."""
    stay = a.variant == "stay"
    d_end = _f(1.2)
    if stay:
        seat = keyframes(n, [_f(0.1), d_end], [0, 1])
    else:
        seat = keyframes(n, [_f(0.1), d_end, n - _f(1.2), n - _f(0.1)], [0, 1, 1, 0])
    transit = 4 * seat * (1 - seat)  # leaning forward while the weight moves
    tl.add(tl.root_dy, start, -0.4 * seat)
    shift = np.zeros((n, 2))
    shift[:, 1] = -0.22 * seat
    tl.add(tl.root_shift, start, shift)
    pel = np.zeros((n, 3))
    pel[:, 0] = 28 * DEG * transit - 6 * DEG * seat
    tl.add(tl.pelvis, start, pel)
    c = np.zeros((n, 22, 3))
    _spine(c, bend=14 * DEG * transit + 4 * DEG * seat)
    for side in ("left", "right"):
        _arm(c, side, flex=(35 * DEG * transit + 30 * DEG * seat), elbow=45 * DEG * seat, abd=5 * DEG * seat)
    _commit(tl, start, c, np.ones(n))


def bow_duration(a: Action, style: MotionStyle) -> float:
    return (1.6 + 0.6 * a.reps) * SPEED_FACTOR[a.speed] ** 0.7 * style.tempo


def render_bow(tl: Timeline, a: Action, start: int, n: int, rng: np.random.Generator) -> None:
    depth = a.angle * DEG
    per = (n - _f(0.4)) / a.reps
    down = np.zeros(n)
    for k in range(a.reps):
        t0 = _f(0.2) + k * per
        down += keyframes(n, [t0, t0 + 0.35 * per, t0 + 0.6 * per, t0 + per], [0, 1, 1, 0])
    pel = np.zeros((n, 3))
    pel[:, 0] = 0.35 * depth * down
    tl.add(tl.pelvis, start, pel)
    shift = np.zeros((n, 2))
    shift[:, 1] = -0.06 * down * depth
    tl.add(tl.root_shift, start, shift)
    c = np.zeros((n, 22, 3))
    _spine(c, bend=0.65 * depth * down)
    c[:, 12, 0] += 10 * DEG * down
    for side in ("left", "right"):
        _arm(c, side, flex=0.7 * depth * down, inward=10 * DEG * down)
    _commit(tl, start, c, np.ones(n))


def bend_duration(a: Action, style: MotionStyle) -> float:
    return (2.4 + 0.6 * a.reps) * SPEED_FACTOR[a.speed] ** 0.7 * style.tempo


def render_bend(tl: Timeline, a: Action, start: int, n: int, rng: np.random.Generator) -> None:
    """Bend over (touch the toes), or ``variant == "pick"``: reach to the floor and pick something up."""
    pick = a.name == "pick_up"
    total = (80 if not pick else 70) * DEG * a.amount
    down = keyframes(n, [_f(0.2), _f(1.0), n - _f(1.0) - _f(0.3) * a.reps, n - _f(0.2)], [0, 1, 1, 0])
    pel = np.zeros((n, 3))
    pel[:, 0] = 0.55 * total * down
    tl.add(tl.pelvis, start, pel)
    tl.add(tl.root_dy, start, -(0.06 if not pick else 0.18) * down)
    shift = np.zeros((n, 2))
    shift[:, 1] = -0.13 * down
    tl.add(tl.root_shift, start, shift)
    c = np.zeros((n, 22, 3))
    _spine(c, bend=0.45 * total * down)
    c[:, 12, 0] -= 10 * DEG * down
    arms = _arms(a.side) if pick else ("left", "right")
    for side in ("left", "right"):
        if side in arms:
            _arm(c, side, flex=0.95 * total * down, inward=8 * DEG * down)
        else:
            _arm(c, side, flex=0.5 * total * down, elbow=30 * DEG * down)
    if pick:  # the picking hand comes up holding the object in front of the chest
        t = np.arange(n, dtype=np.float64)
        hold = smoothstep((t - (n - _f(1.0))) / _f(0.5)) * smoothstep((n - 1 - t) / _f(0.4))
        for side in arms:
            _arm(c, side, flex=40 * DEG * hold, elbow=80 * DEG * hold)
    _commit(tl, start, c, np.ones(n))


def stretch_duration(a: Action, style: MotionStyle) -> float:
    return (1.2 + a.reps * 1.4 * SPEED_FACTOR[a.speed] ** 0.7 + 0.8) * style.tempo


def render_stretch(tl: Timeline, a: Action, start: int, n: int, rng: np.random.Generator) -> None:
    """Arms overhead and lean to alternate sides (reps = number of side bends)."""
    t = np.arange(n, dtype=np.float64)
    up = keyframes(n, [0, _f(0.8), n - _f(0.8), n - 1], [0, 1, 1, 0])
    per = (n - _f(1.6)) / a.reps
    lean = np.zeros(n)
    first = 1.0 if a.side != "right" else -1.0
    for k in range(a.reps):
        t0 = _f(0.8) + k * per
        lean += (first if k % 2 == 0 else -first) * keyframes(n, [t0, t0 + 0.4 * per, t0 + 0.6 * per, t0 + per], [0, 1, 1, 0])
    c = np.zeros((n, 22, 3))
    for side in ("left", "right"):
        _arm(c, side, flex=165 * DEG * up, abd=-(tl.style.arm_abduction + 6 * DEG) * up, elbow=-8 * DEG * up)
    _spine(c, lean_left=25 * DEG * lean * a.amount, bend=-5 * DEG * up)
    pel = np.zeros((n, 3))
    pel[:, 2] = -6 * DEG * lean
    tl.add(tl.pelvis, start, pel)
    shift = np.zeros((n, 2))
    shift[:, 0] = -0.03 * lean
    tl.add(tl.root_shift, start, shift)
    _commit(tl, start, c, np.ones(n), busy=("left", "right"))


def dance_duration(a: Action, style: MotionStyle) -> float:
    return (0.4 + a.reps * 1.15 * SPEED_FACTOR[a.speed] ** 0.7 + 0.3) * style.tempo


def render_dance(tl: Timeline, a: Action, start: int, n: int, rng: np.random.Generator) -> None:
    """Sway the hips from side to side with bouncing knees and swinging arms (reps = cycles)."""
    t = np.arange(n, dtype=np.float64)
    per = (n - _f(0.7)) / a.reps
    env = envelope(n, _f(0.45), _f(0.4))
    ph = 2 * np.pi * (t - _f(0.4)) / per
    amp = a.amount * tl.style.amplitude
    shift = np.zeros((n, 2))
    shift[:, 0] = 0.055 * amp * np.sin(ph) * env
    tl.add(tl.root_shift, start, shift)
    tl.add(tl.root_dy, start, -0.035 * amp * (1 - np.cos(2 * ph)) * env)
    pel = np.zeros((n, 3))
    pel[:, 2] = -7 * DEG * amp * np.sin(ph)
    pel[:, 1] = 5 * DEG * np.sin(ph + 0.7)
    tl.add(tl.pelvis, start, pel * env[:, None])
    c = np.zeros((n, 22, 3))
    _spine(c, lean_left=9 * DEG * amp * np.sin(ph), twist=-6 * DEG * np.sin(ph + 0.7))
    c[:, 15, 2] += -5 * DEG * np.sin(ph)
    if a.variant == "arms_up":
        for side, sg in (("left", 1.0), ("right", -1.0)):
            _arm(c, side, flex=140 * DEG, abd=20 * DEG + sg * 15 * DEG * np.sin(ph), elbow=30 * DEG)
    else:
        for side, sg in (("left", 1.0), ("right", -1.0)):
            _arm(c, side, flex=35 * DEG + 25 * DEG * sg * np.sin(ph), abd=25 * DEG, elbow=70 * DEG)
    _commit(tl, start, c, env, busy=("left", "right"))


def stand_duration(a: Action, style: MotionStyle) -> float:
    return (1.0 + 0.8 * a.reps) * style.tempo


def render_stand(tl: Timeline, a: Action, start: int, n: int, rng: np.random.Generator) -> None:
    t = np.arange(n, dtype=np.float64)
    env = envelope(n, _f(0.4), _f(0.4))
    breath = np.sin(2 * np.pi * t / _f(3.3) + rng.uniform(0, 6.28))
    c = np.zeros((n, 22, 3))
    _spine(c, bend=-1.5 * DEG * breath)
    c[:, 12, 1] += 6 * DEG * np.sin(2 * np.pi * t / _f(4.1) + rng.uniform(0, 6.28))
    shift = np.zeros((n, 2))
    shift[:, 0] = 0.012 * np.sin(2 * np.pi * t / _f(2.9) + rng.uniform(0, 6.28))
    tl.add(tl.root_shift, start, shift * env[:, None])
    _commit(tl, start, c, env)


def look_duration(a: Action, style: MotionStyle) -> float:
    return (0.8 + a.reps * 1.3 * SPEED_FACTOR[a.speed] ** 0.7) * style.tempo


def render_look(tl: Timeline, a: Action, start: int, n: int, rng: np.random.Generator) -> None:
    """Look around: the head turns to one side and the other (reps = sides looked at)."""
    keys_t, keys_v = [0.0], [0.0]
    per = (n - _f(0.8)) / a.reps
    first = 1.0 if a.side != "right" else -1.0
    for k in range(a.reps):
        keys_t += [_f(0.4) + k * per + 0.35 * per, _f(0.4) + k * per + 0.8 * per]
        keys_v += [first * (1 if k % 2 == 0 else -1)] * 2
    keys_t.append(float(n - 1))
    keys_v.append(0.0)
    yaw = keyframes(n, keys_t, keys_v) * 55 * DEG
    c = np.zeros((n, 22, 3))
    c[:, 12, 1] += 0.55 * yaw
    c[:, 15, 1] += 0.3 * yaw
    _spine(c, twist=0.2 * yaw)
    _commit(tl, start, c, np.ones(n))


def add_idle(tl: Timeline, rng: np.random.Generator, noise: float = 1.0) -> None:
    """Low-frequency "aliveness" over the whole clip: breathing, head drift, arm drift, weight shifts.

    Mocap performers are never perfectly still; a little smooth noise (sums of slow sines with
    random phases, a degree or two) keeps standing phases from looking frozen.
    """
    if noise <= 0:
        return
    t = np.arange(tl.T, dtype=np.float64) / FPS

    def drift(amp_deg: float) -> np.ndarray:
        f = rng.uniform(0.12, 0.5, 2)
        ph = rng.uniform(0, 2 * np.pi, 2)
        return noise * amp_deg * DEG * 0.5 * (np.sin(2 * np.pi * f[0] * t + ph[0]) + np.sin(2 * np.pi * f[1] * t + ph[1]))

    c = np.zeros((tl.T, 22, 3))
    _spine(c, bend=drift(1.5), twist=drift(2.0), lean_left=drift(1.0))
    c[:, 12, 1] += drift(4.0)
    c[:, 12, 0] += drift(2.0)
    c[:, 15, 2] += drift(2.0)
    for side in ("left", "right"):
        _arm(c, side, flex=drift(3.0), abd=drift(2.0), elbow=drift(3.0))
    tl.angles += c
    tl.root_shift[:, 0] += noise * 0.004 * np.sin(2 * np.pi * rng.uniform(0.1, 0.3) * t + rng.uniform(0, 6.3))
