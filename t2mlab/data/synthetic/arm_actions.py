"""Arm primitives: wave, raise arms, clap, punch, throw, reach.

They own the arms they move (``_commit(..., busy=...)``), which fades out the locomotion arm
swing on those arms, so "walks forward while waving the right hand" swings only the left arm.
"""

from __future__ import annotations

import numpy as np

from t2mlab.data.synthetic.actions import (
    COLLAR, SPEED_FACTOR, Action, _arm, _arms, _commit, _f, _sgn, _spine, keyframes,
)
from t2mlab.data.synthetic.style import DEG, MotionStyle
from t2mlab.data.synthetic.timeline import Timeline, envelope, smoothstep

# ------------------------------------------------------------------------------------------
# Arm actions: wave, raise arms, clap, punch, throw, reach
# ------------------------------------------------------------------------------------------


def wave_duration(a: Action, style: MotionStyle) -> float:
    return (0.9 + a.reps * 0.45 * SPEED_FACTOR[a.speed] ** 0.7) * style.tempo


def render_wave(tl: Timeline, a: Action, start: int, n: int, rng: np.random.Generator) -> None:
    t = np.arange(n, dtype=np.float64)
    env = envelope(n, _f(0.45), _f(0.45))
    per = max((n - _f(0.9)) / max(a.reps, 1), _f(0.3))
    osc = np.sin(2 * np.pi * (t - _f(0.45)) / per) * smoothstep((t - _f(0.3)) / _f(0.3))
    high = a.variant == "high"
    c = np.zeros((n, 22, 3))
    for side in _arms(a.side):
        _arm(c, side, abd=(125 if high else 88) * DEG + 6 * DEG * osc, flex=18 * DEG,
             elbow_z=(55 if high else 95) * DEG + 28 * DEG * osc * a.amount)
        c[:, COLLAR[side], 2] += _sgn(side) * 6 * DEG
    if a.side != "both":
        c[:, 12, 1] += _sgn(a.side) * 8 * DEG
    _commit(tl, start, c, env, busy=_arms(a.side))


def raise_duration(a: Action, style: MotionStyle) -> float:
    return (0.2 + a.reps * 1.6 * SPEED_FACTOR[a.speed] ** 0.7 + 0.2) * style.tempo


def render_raise(tl: Timeline, a: Action, start: int, n: int, rng: np.random.Generator) -> None:
    """Raise one or both arms up (overhead), forward, or out to the sides (``direction``)."""
    per = (n - _f(0.4)) / a.reps
    lift = np.zeros(n)
    for k in range(a.reps):
        t0 = _f(0.2) + k * per
        lift += keyframes(n, [t0, t0 + 0.35 * per, t0 + 0.7 * per, t0 + per], [0, 1, 1, 0])
    c = np.zeros((n, 22, 3))
    for side in _arms(a.side):
        if a.direction == "forward":
            _arm(c, side, flex=88 * DEG * lift, elbow=-10 * DEG * lift)
        elif a.direction == "out":
            _arm(c, side, abd=85 * DEG * lift, elbow=-10 * DEG * lift)
        else:
            _arm(c, side, flex=160 * DEG * lift, abd=10 * DEG * lift, elbow=-10 * DEG * lift)
    _commit(tl, start, c, np.ones(n), busy=_arms(a.side))


def clap_duration(a: Action, style: MotionStyle) -> float:
    return (1.0 + a.reps * 0.4 * SPEED_FACTOR[a.speed] ** 0.7) * style.tempo


def render_clap(tl: Timeline, a: Action, start: int, n: int, rng: np.random.Generator) -> None:
    t = np.arange(n, dtype=np.float64)
    env = envelope(n, _f(0.5), _f(0.5))
    per = max((n - _f(1.0)) / max(a.reps, 1), _f(0.25))
    osc = 0.5 + 0.5 * np.cos(2 * np.pi * (t - _f(0.5)) / per)  # 1 = hands together
    c = np.zeros((n, 22, 3))
    high = a.variant == "high"
    for side in ("left", "right"):
        _arm(c, side, flex=(120 if high else 50) * DEG, inward=(10 + 32 * osc) * DEG, abd=(-5 + 12 * (1 - osc)) * DEG,
             elbow=(35 if high else 75) * DEG)
    _commit(tl, start, c, env, busy=("left", "right"))


def punch_duration(a: Action, style: MotionStyle) -> float:
    return (1.0 + a.reps * 0.45 * SPEED_FACTOR[a.speed] ** 0.7) * style.tempo


def render_punch(tl: Timeline, a: Action, start: int, n: int, rng: np.random.Generator) -> None:
    t = np.arange(n, dtype=np.float64)
    env = envelope(n, _f(0.45), _f(0.45))
    per = (n - _f(1.0)) / a.reps
    c = np.zeros((n, 22, 3))
    hits = {"left": np.zeros(n), "right": np.zeros(n)}
    for k in range(a.reps):
        side = a.side if a.side != "both" else ("left", "right")[k % 2]
        t0 = _f(0.5) + k * per
        hits[side] += keyframes(n, [t0, t0 + 0.35 * per, t0 + 0.5 * per, t0 + per], [0, 1, 0.9, 0])
    twist = np.zeros(n)
    for side in ("left", "right"):
        p = hits[side]
        _arm(c, side, flex=(40 + 48 * p) * DEG * env, abd=(18 - 12 * p) * DEG * env, inward=(25 - 10 * p) * DEG * env,
             elbow=(115 - 110 * p) * DEG * env)
        twist += -_sgn(side) * 18 * DEG * p
    _spine(c, twist=twist * env)
    c[:, 12, 1] -= 0.5 * twist * env
    _commit(tl, start, c, np.ones(n), busy=("left", "right"))


def throw_duration(a: Action, style: MotionStyle) -> float:
    return (0.4 + a.reps * 1.6 * SPEED_FACTOR[a.speed] ** 0.6) * style.tempo


def render_throw(tl: Timeline, a: Action, start: int, n: int, rng: np.random.Generator) -> None:
    s = _sgn(a.side)
    per = (n - _f(0.4)) / a.reps
    wind = np.zeros(n)
    fling = np.zeros(n)
    for k in range(a.reps):
        t0 = _f(0.2) + k * per
        wind += keyframes(n, [t0, t0 + 0.45 * per, t0 + 0.58 * per], [0, 1, 0])
        fling += keyframes(n, [t0 + 0.42 * per, t0 + 0.64 * per, t0 + 0.76 * per, t0 + per], [0, 1, 0.8, 0])
    c = np.zeros((n, 22, 3))
    _arm(c, a.side, abd=95 * DEG * wind + 25 * DEG * fling, flex=-25 * DEG * wind + 95 * DEG * fling,
         elbow_z=95 * DEG * wind, elbow=15 * DEG * fling)
    other = "right" if a.side == "left" else "left"
    _arm(c, other, flex=50 * DEG * wind + 10 * DEG * fling, abd=15 * DEG * wind, elbow=40 * DEG * (wind + fling))
    _spine(c, twist=s * 25 * DEG * wind - s * 20 * DEG * fling, bend=-8 * DEG * wind + 18 * DEG * fling)
    pel = np.zeros((n, 3))
    pel[:, 1] = s * 10 * DEG * wind - s * 10 * DEG * fling
    tl.add(tl.pelvis, start, pel)
    _commit(tl, start, c, np.ones(n), busy=("left", "right"))


def reach_duration(a: Action, style: MotionStyle) -> float:
    return (2.0 + 0.5 * a.reps) * SPEED_FACTOR[a.speed] ** 0.7 * style.tempo


def render_reach(tl: Timeline, a: Action, start: int, n: int, rng: np.random.Generator) -> None:
    """Reach forward or up high with one or both hands, hold, and come back."""
    out = keyframes(n, [_f(0.2), _f(0.9), n - _f(0.9), n - _f(0.2)], [0, 1, 1, 0])
    c = np.zeros((n, 22, 3))
    up = a.direction == "up"
    for side in _arms(a.side):
        _arm(c, side, flex=(170 if up else 92) * DEG * out, abd=(5 if up else 0) * DEG * out, elbow=-10 * DEG * out,
             inward=(0 if up else 8) * DEG * out)
        c[:, COLLAR[side], 0] += -8 * DEG * out
    _spine(c, bend=(-4 if up else 14) * DEG * out, twist=(0 if a.side == "both" else -_sgn(a.side) * 10 * DEG * out))
    if up:  # up on the toes
        tl.add(tl.root_dy, start, 0.0 * out)
    else:
        shift = np.zeros((n, 2))
        shift[:, 1] = 0.03 * out
        tl.add(tl.root_shift, start, shift)
    _commit(tl, start, c, np.ones(n), busy=_arms(a.side))
