"""Ballistic primitives: jump (in place / forward / backward), jumping jacks, hop on one leg.

A crouch, a take-off with the heels rising, a flight on the parabola of the jump height
(flight time ``2 sqrt(2h/g)``) during which both feet leave the floor, and a landing that
absorbs the impact.
"""

from __future__ import annotations

import numpy as np

from t2mlab.data.synthetic.actions import (
    SIDE_INDEX, SPEED_FACTOR, Action, _arm, _commit, _f, _sgn, _spine, keyframes,
)
from t2mlab.data.synthetic.style import DEG, MotionStyle
from t2mlab.data.synthetic.timeline import FPS, GRAVITY, Swing, Timeline, bump, envelope, smoothstep

# ------------------------------------------------------------------------------------------
# Jumps, jumping jacks, hops
# ------------------------------------------------------------------------------------------


def _flight(height: float) -> float:
    return 2.0 * np.sqrt(2.0 * height / GRAVITY)  # seconds in the air


def jump_duration(a: Action, style: MotionStyle) -> float:
    h = 0.22 * a.amount
    per = 0.45 + _flight(h) + 0.3
    return (0.25 + a.reps * per + 0.35) * SPEED_FACTOR[a.speed] ** 0.4 * style.tempo


def _hump(n_pts: int = 21) -> np.ndarray:
    return np.sin(np.linspace(0.0, np.pi, n_pts)) ** 2


def _parabola(height: float, n_pts: int = 21) -> np.ndarray:
    u = np.linspace(0.0, 1.0, n_pts)
    return 4.0 * height * u * (1 - u)


def render_jump(tl: Timeline, a: Action, start: int, n: int, rng: np.random.Generator) -> None:
    st = tl.style
    h = 0.22 * a.amount * st.amplitude
    tf = _f(_flight(h))
    per = (n - _f(0.6)) / a.reps
    prep = per - tf - _f(0.3)  # crouch before each take-off (frames)
    crouch = 0.16 * a.amount
    dist = {"forward": 0.7, "backward": -0.45, "in_place": 0.0}.get(a.direction, 0.0) * a.amount
    times, dy = [0.0], [0.0]
    t = np.arange(n, dtype=np.float64)
    vel = np.zeros(n)
    c = np.zeros((n, 22, 3))
    arm = np.zeros(n)
    for r in range(a.reps):
        t_s = _f(0.25) + r * per
        t_to = t_s + prep
        t_ld = t_to + tf
        times += [t_s + 0.55 * prep, t_to - 0.5, t_ld + 0.5, t_ld + _f(0.15), t_ld + _f(0.3)]
        dy += [-crouch, 0.02, 0.02, -0.7 * crouch, 0.0]
        air = (t >= t_to) & (t <= t_ld)
        if dist:
            vel += bump((t - t_to + _f(0.12)) / (tf + _f(0.24)))
        for side in (0, 1):
            lift = _parabola(h * 0.95) + 0.07 * np.sin(np.linspace(0, np.pi, 21)) ** 2  # legs tuck in the air
            tl.add_swing(side, Swing(start + t_to, start + t_ld, "path" if dist else "stay",
                                     start + t_ld + 1, clearance=0.0, lift=lift, heel_off=_f(0.15)))
        arm += keyframes(n, [t_s, t_s + 0.55 * prep, t_to + 2, t_ld, t_ld + _f(0.35)], [0, -0.4, 1.0, 0.6, 0])
        dy_air = np.zeros(n)
        tau = (t[air] - t_to) / FPS
        v0 = np.sqrt(2 * GRAVITY * h)
        dy_air[air] = v0 * tau - 0.5 * GRAVITY * tau * tau
        tl.add(tl.root_dy, start, dy_air)
    times.append(float(n - 1))
    dy.append(0.0)
    tl.add(tl.root_dy, start, keyframes(n, times, dy))
    if dist:
        tl.add(tl.vel, start, np.stack([np.zeros(n), vel / (vel.sum() / FPS) * dist * a.reps], -1))
    for side in ("left", "right"):
        _arm(c, side, flex=60 * DEG * arm, elbow=20 * DEG * np.abs(arm))
    _spine(c, bend=12 * DEG * np.clip(-arm, 0, 1) + 10 * DEG * (dy_from(times, dy, n) < -0.05))
    env = envelope(n, _f(0.25), _f(0.25))
    _commit(tl, start, c, env, busy=("left", "right"))


def dy_from(times, dy, n) -> np.ndarray:
    return keyframes(n, times, dy)


def jacks_duration(a: Action, style: MotionStyle) -> float:
    return (0.3 + a.reps * 2 * 0.42 + 0.3) * SPEED_FACTOR[a.speed] ** 0.5 * style.tempo


def render_jacks(tl: Timeline, a: Action, start: int, n: int, rng: np.random.Generator) -> None:
    h = 0.07 * tl.style.amplitude
    tf = _f(_flight(h))
    hop = (n - _f(0.6)) / (2 * a.reps)
    t = np.arange(n, dtype=np.float64)
    arms_keys_t, arms_keys_v = [0.0], [0.0]
    dy = np.zeros(n)
    for k in range(2 * a.reps):
        t_to = _f(0.3) + k * hop + 0.5 * (hop - tf)
        t_ld = t_to + tf
        out = k % 2 == 0
        for side in (0, 1):
            sgn = 1.0 if side == 0 else -1.0
            off = (sgn * 0.17, 0.0) if out else (0.0, 0.0)
            tl.add_swing(side, Swing(start + t_to, start + t_ld, "path", start + t_ld + 1, offset=off, clearance=0.0,
                                     lift=_parabola(h) + 0.03 * _hump(), heel_off=_f(0.1)))
        air = (t >= t_to) & (t <= t_ld)
        tau = (t[air] - t_to) / FPS
        v0 = np.sqrt(2 * GRAVITY * h)
        dy[air] += v0 * tau - 0.5 * GRAVITY * tau * tau
        arms_keys_t.append(t_ld)
        arms_keys_v.append(1.0 if out else 0.1)
    arms_keys_t.append(float(n - 1))
    arms_keys_v.append(0.0)
    tl.add(tl.root_dy, start, dy - 0.03 * (1 - np.cos(2 * np.pi * t / hop)) * envelope(n, _f(0.3), _f(0.3)))
    up = keyframes(n, arms_keys_t, arms_keys_v)
    c = np.zeros((n, 22, 3))
    for side in ("left", "right"):
        _arm(c, side, abd=150 * DEG * up, elbow=10 * DEG * up)
    _commit(tl, start, c, envelope(n, _f(0.2), _f(0.2)), busy=("left", "right"))


def hop_duration(a: Action, style: MotionStyle) -> float:
    return (0.6 + a.reps * 0.5 + 0.5) * SPEED_FACTOR[a.speed] ** 0.5 * style.tempo


def render_hop(tl: Timeline, a: Action, start: int, n: int, rng: np.random.Generator) -> None:
    """Hop on the ``side`` leg; the other foot is held up behind."""
    s = _sgn(a.side)
    sup = SIDE_INDEX[a.side]
    free = 1 - sup
    h = 0.08 * tl.style.amplitude * a.amount
    tf = _f(_flight(h))
    t = np.arange(n, dtype=np.float64)
    lift_start, lift_end = _f(0.3), n - _f(0.35)
    rel = np.zeros((21, 3))
    u = np.linspace(0, 1, 21)
    hold = smoothstep(u / 0.2) * smoothstep((1 - u) / 0.2)
    rel[:, 1] = 0.26 * hold
    rel[:, 2] = -0.12 * hold
    tl.add_swing(free, Swing(start + lift_start, start + lift_end, "path", start + lift_end, clearance=0.0, rel=rel,
                             pitch=25 * DEG * hold))
    hop = (lift_end - lift_start - _f(0.3)) / a.reps
    dist = 0.35 if a.direction == "forward" else 0.0
    vel = np.zeros(n)
    dy = np.zeros(n)
    for k in range(a.reps):
        t_to = lift_start + _f(0.2) + k * hop + 0.5 * (hop - tf)
        t_ld = t_to + tf
        tl.add_swing(sup, Swing(start + t_to, start + t_ld, "path" if dist else "stay", start + t_ld + 1,
                                offset=(0.0, 0.0), clearance=0.0, lift=_parabola(h) + 0.02 * _hump(), heel_off=_f(0.1)))
        air = (t >= t_to) & (t <= t_ld)
        tau = (t[air] - t_to) / FPS
        v0 = np.sqrt(2 * GRAVITY * h)
        dy[air] += v0 * tau - 0.5 * GRAVITY * tau * tau
        if dist:
            vel += bump((t - t_to + _f(0.1)) / (tf + _f(0.2)))
    if dist:
        tl.add(tl.vel, start, np.stack([np.zeros(n), vel / (vel.sum() / FPS) * dist * a.reps], -1))
    env = envelope(n, _f(0.35), _f(0.35))
    tl.add(tl.root_dy, start, dy - 0.03 * env)
    shift = np.zeros((n, 2))
    shift[:, 0] = s * 0.055 * env  # hips over the supporting foot
    tl.add(tl.root_shift, start, shift)
    pel = np.zeros((n, 3))
    pel[:, 2] = -s * 4 * DEG
    tl.add(tl.pelvis, start, pel * env[:, None])
    c = np.zeros((n, 22, 3))
    for side in ("left", "right"):
        _arm(c, side, abd=35 * DEG, elbow=35 * DEG)
    _spine(c, lean_left=-s * 4 * DEG)
    _commit(tl, start, c, env, busy=("left", "right"))
