"""The action primitives of the procedural corpus (walk, jump, kick, wave, sit down, ...).

Each primitive is a parameterised recipe -- side, direction, speed, amplitude, repetitions,
angle -- that writes its contribution into a ``Timeline`` (root velocity, yaw rate and
height, pelvis and joint angles, arm swing, foot swings) over the frames it is given.  Its
natural duration follows its content: more repetitions or steps, a larger angle, or
"slowly" make it longer, "quickly" shorter, and the performer's tempo stretches it, so the
caption carries a signal about the length (what the paper's text2length, Sec. 3.1, learns).

Angles are in radians and written for the LEFT limb; ``_sgn(side)`` mirrors them (a left
-> right mirror flips the sign of rotations about Y and Z, and of lateral offsets).  Joint
Euler conventions (``body.euler_yxz``): x > 0 bends the trunk/neck forward, x < 0 raises
an arm forward or flexes an elbow; z > 0 abducts a left arm; y > 0 turns toward the body's
left.  Every curve starts and ends at rest with zero slope so that blending never pops.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from t2mlab.data.synthetic.style import DEG, MotionStyle
from t2mlab.data.synthetic.timeline import FPS, GRAVITY, Swing, Timeline, bump, envelope, smoothstep

SPEED_FACTOR = {"slow": 1.6, "normal": 1.0, "fast": 0.7}  # duration multiplier of the cyclic part
SHOULDER = {"left": 16, "right": 17}
ELBOW = {"left": 18, "right": 19}
COLLAR = {"left": 13, "right": 14}
SIDE_INDEX = {"left": 0, "right": 1}


@dataclass(frozen=True)
class Action:
    """One primitive with its parameters (what a caption describes).

    side:      "left", "right" or "both" (arms), the leg used (kick/hop/kneel/lunge/balance),
               or the turning side (turn, spin, curve of a walk).
    direction: "forward", "backward", "left", "right", "clockwise", "counterclockwise",
               "in_place", or a variant word ("up", "out", "floor", ...).
    speed:     "slow", "normal" or "fast".
    reps:      repetitions (steps for locomotion, waves, claps, jumps, squats, ...).
    angle:     degrees (turns, circles, curves, bows).
    amount:    amplitude factor (jump height, kick height, squat depth).
    overlay:   an upper-body action performed at the same time (walking while waving).
    """

    name: str
    side: str = ""
    direction: str = ""
    speed: str = "normal"
    reps: int = 1
    angle: float = 0.0
    amount: float = 1.0
    variant: str = ""
    overlay: "Action | None" = None


def _sgn(side: str) -> float:
    return -1.0 if side == "right" else 1.0


def _arms(side: str) -> tuple[str, ...]:
    return ("left", "right") if side == "both" else (side,)


def _f(seconds: float) -> float:
    return seconds * FPS


def keyframes(n: int, times: list[float], values: list, ease: bool = True) -> np.ndarray:
    """Piecewise ease-in-out curve through keyframes (frame times) sampled at 0..n-1.

    Between keys the value moves on a quintic ease, so the curve is C2 with zero slope at
    every key (held poses are still, motion between them smooth).  Shapes: -> (n,) or (n, K)
    """
    t = np.arange(n, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    times = [float(x) for x in times]
    for k in range(1, len(times)):  # keys too close for a short clip: keep their order, then squeeze
        times[k] = max(times[k], times[k - 1] + 1.0)
    if times[-1] > n - 1 and times[-1] > times[0]:
        lo = min(times[0], max(n - 1.0, 0.0))
        times = [lo + (x - times[0]) * (n - 1 - lo) / (times[-1] - times[0]) for x in times]
    out = np.empty((n,) + v.shape[1:])
    out[...] = v[0]
    for k in range(len(times) - 1):
        a, b = times[k], times[k + 1]
        if b <= a:
            continue
        u = (t - a) / (b - a)
        s = smoothstep(u) if ease else np.clip(u, 0, 1)
        sel = t >= a
        if v.ndim > 1:
            out[sel] = v[k] + (v[k + 1] - v[k]) * s[sel, None]
        else:
            out[sel] = v[k] + (v[k + 1] - v[k]) * s[sel]
    return out


def _arm(c: np.ndarray, side: str, flex=0.0, abd=0.0, inward=0.0, elbow=0.0, elbow_z=0.0, w=None) -> None:
    """Add anatomical arm angles to a (n, J, 3) contribution array (radians, left-limb sense).

    flex raises the arm forward, abd sideways, inward turns it toward the midline,
    elbow flexes the elbow forward, elbow_z swings the forearm up in the arm's plane.
    """
    s = _sgn(side)
    w = 1.0 if w is None else w
    sh, el = SHOULDER[side], ELBOW[side]
    c[:, sh, 0] += -np.asarray(flex) * w
    c[:, sh, 1] += -s * np.asarray(inward) * w
    c[:, sh, 2] += s * np.asarray(abd) * w
    c[:, el, 0] += -np.asarray(elbow) * w
    c[:, el, 2] += s * np.asarray(elbow_z) * w


def _spine(c: np.ndarray, bend=0.0, twist=0.0, lean_left=0.0, w=None) -> None:
    """Distribute a forward bend / twist toward the left / side lean to the left over spine1-3."""
    w = 1.0 if w is None else w
    for j, share in ((3, 0.3), (6, 0.35), (9, 0.35)):
        c[:, j, 0] += share * np.asarray(bend) * w
        c[:, j, 1] += share * np.asarray(twist) * w
        c[:, j, 2] += -share * np.asarray(lean_left) * w


def _commit(tl: Timeline, start: int, c: np.ndarray, env: np.ndarray, busy: tuple[str, ...] = ()) -> None:
    """Add joint-angle contributions; ``busy`` arms stop the locomotion arm swing (smoothly)."""
    tl.add(tl.angles, start, c * env[:, None, None])
    gate = envelope(len(env), _f(0.35), _f(0.35))
    for side in busy:
        busy_curve = np.zeros((len(env), 2))
        busy_curve[:, SIDE_INDEX[side]] = gate
        tl.add(tl.arm_busy, start, busy_curve)


# ------------------------------------------------------------------------------------------
# Locomotion: walk / jog / run forward, backward, sideways, in a curve or a circle
# ------------------------------------------------------------------------------------------

# cadence (steps/s), step length (m), duty factor, toe clearance, bounce, lean, arm swing, elbow
GAITS = {
    "walk": (1.95, 0.56, 0.60, 0.09, 0.010, 3 * DEG, 20 * DEG, 18 * DEG),
    "jog": (2.55, 0.80, 0.36, 0.12, 0.030, 8 * DEG, 30 * DEG, 75 * DEG),
    "run": (2.85, 1.00, 0.30, 0.15, 0.045, 12 * DEG, 38 * DEG, 88 * DEG),
    "side": (1.50, 0.30, 0.66, 0.06, 0.008, 1 * DEG, 3 * DEG, 15 * DEG),
    "back": (1.60, 0.42, 0.62, 0.07, 0.008, -2 * DEG, 12 * DEG, 18 * DEG),
}


def _gait_params(a: Action, style: MotionStyle):
    if a.name == "sidestep":
        key = "side"
    elif a.name == "walk" and a.direction == "backward":
        key = "back"
    else:
        key = {"walk": "walk", "circle": "walk", "jog": "jog", "run": "run"}[a.name]
    cad, step, duty, clear, bounce, lean, arm, elbow = GAITS[key]
    sf = SPEED_FACTOR[a.speed]
    ex = 0.25 if key in ("jog", "run") else 0.5  # "quickly" changes a run less than a walk
    cad = cad / (sf**ex) / (style.tempo**0.5)
    step = step * style.step_scale / (sf**ex)
    if key == "walk" and a.speed == "slow":
        duty = 0.66
    return cad, step, duty, clear, bounce, lean, arm * style.arm_swing, elbow


def _loco_steps(a: Action, style: MotionStyle) -> int:
    if a.name == "circle":
        cad, step, *_ = _gait_params(a, style)
        radius = a.amount
        return max(4, int(np.ceil(abs(a.angle) * DEG * radius / step)) + 1)
    return a.reps


def loco_duration(a: Action, style: MotionStyle) -> float:
    cad, step, duty, *_ = _gait_params(a, style)
    P = 1.0 / cad
    sw = (1 - duty) * 2 * P
    return 0.1 + (_loco_steps(a, style) - 1) * P + sw + 0.3


def render_loco(tl: Timeline, a: Action, start: int, n: int, rng: np.random.Generator) -> None:
    st = tl.style
    cad, step, duty, clear, bounce, lean, arm_amp, elbow = _gait_params(a, st)
    steps = _loco_steps(a, st)
    P = _f(1.0 / cad)
    sw = (1 - duty) * 2 * P
    delay = _f(0.1)
    t_last = delay + (steps - 1) * P + sw  # landing of the closing step (local frames)
    # Which way the root travels in the body frame (left, forward).
    dvec = {"forward": (0.0, 1.0), "backward": (0.0, -1.0), "left": (1.0, 0.0), "right": (-1.0, 0.0)}
    d = np.array(dvec.get(a.direction, (0.0, 1.0)))
    t = np.arange(n, dtype=np.float64)
    # Cruise at cadence x step length; the first and last steps are shorter (speeding up, stopping).
    profile = smoothstep((t - delay) / (1.5 * P)) * smoothstep((t_last - t) / (1.5 * P))
    v = profile * step * cad  # (n,) m/s
    distance = max(v.sum() / FPS, 1e-6)
    tl.add(tl.vel, start, v[:, None] * d[None, :])
    if a.name == "circle" or (a.name == "walk" and a.side in ("left", "right") and a.angle):
        turn = a.angle * DEG * (1.0 if a.side == "left" or a.direction == "counterclockwise" else -1.0)
        if a.name == "circle":
            turn = abs(a.angle) * DEG * (1.0 if a.direction == "counterclockwise" else -1.0)
        tl.add(tl.yaw_rate, start, v / distance * turn)  # heading follows the travelled arc

    # Footsteps: the leading foot is the one on the side we move to (sidesteps) or random.
    if a.direction in ("left", "right") and a.name == "sidestep":
        first = 0 if a.direction == "left" else 1
    elif a.name == "circle":
        first = 0 if a.direction == "counterclockwise" else 1
    else:
        first = int(rng.integers(2))
    heel = 0.35 * (2 * P - sw) if a.name in ("walk", "circle") and a.direction != "backward" else 0.0
    for k in range(steps):
        side = first if k % 2 == 0 else 1 - first
        t0 = delay + k * P
        t1 = t0 + sw
        ref = min(t1 + (2 * P - sw) / 2, t_last) if k < steps - 2 else t_last
        tl.add_swing(side, Swing(start + t0, start + t1, "path", start + ref, clearance=clear * st.amplitude ** 0.5,
                                 heel_off=heel))

    env = envelope(n, 1.2 * P, 1.2 * P)
    # Phase: 0 when the first foot lands (its leg is then forward).
    phase = np.pi * (t - (delay + sw)) / P  # (n,)
    lead = 1.0 if first == 0 else -1.0  # +1 if the left leg leads
    c = np.zeros((n, 22, 3))
    # Arms swing opposite to the legs; running and jogging bend the elbows.
    swing = arm_amp * np.cos(phase) * lead  # > 0: left leg forward -> left arm back
    for side, sgn in (("left", -1.0), ("right", 1.0)):
        _arm(c, side, flex=sgn * swing, elbow=elbow + 0.3 * np.abs(swing) + 0 * t, abd=3 * DEG)
    # Trunk: lean into the direction of travel, pelvis twists with the legs, chest counter-twists.
    pel = np.zeros((n, 3))
    pel[:, 0] = lean * d[1] * 0.6
    pel[:, 1] = 5 * DEG * np.cos(phase) * lead * d[1] * st.amplitude
    pel[:, 2] = 2.5 * DEG * np.sin(phase) * lead
    tl.add(tl.pelvis, start, pel * env[:, None])
    cs = np.zeros((n, 22, 3))
    _spine(cs, bend=lean * d[1] * 0.5, twist=-4 * DEG * np.cos(phase) * lead * d[1])
    tl.add(tl.angles, start, cs * env[:, None, None])
    tl.add(tl.swing_angles, start, c * env[:, None, None])
    # Pelvis bob (lowest at mid-stance) and sway over the stance foot.
    mid = delay + sw + (2 * P - sw) / 2
    bob = -bounce * np.cos(2 * np.pi * (t - mid) / P)
    tl.add(tl.root_dy, start, bob * env)
    sway = np.zeros((n, 2))
    sway[:, 0] = 0.022 * lead * np.cos(np.pi * (t - mid) / P) * (1 if a.name != "run" else 0.3)
    tl.add(tl.root_shift, start, sway * env[:, None])


# ------------------------------------------------------------------------------------------
# Turning in place and spinning
# ------------------------------------------------------------------------------------------


def turn_duration(a: Action, style: MotionStyle) -> float:
    rate = 330.0 if a.name == "spin" else 150.0  # degrees per second at normal speed
    return (0.55 + abs(a.angle) / rate) * SPEED_FACTOR[a.speed] ** 0.8 * style.tempo


def render_turn(tl: Timeline, a: Action, start: int, n: int, rng: np.random.Generator) -> None:
    s = _sgn(a.side)  # left turns are positive yaw
    w0, w1 = _f(0.2), n - _f(0.2)
    t = np.arange(n, dtype=np.float64)
    rate = bump((t - w0) / (w1 - w0))
    tl.add(tl.yaw_rate, start, rate / (rate.sum() / FPS) * s * abs(a.angle) * DEG)
    spin = a.name == "spin"
    steps = max(2, int(np.ceil(abs(a.angle) / (80.0 if spin else 60.0))) + 1)
    dur = (w1 - w0) / steps
    sw = min(dur * 1.25, _f(0.45))
    first = 0 if s > 0 else 1
    for k in range(steps):
        side = first if k % 2 == 0 else 1 - first
        t0 = w0 + k * dur - 0.15 * dur
        t1 = t0 + sw
        tl.add_swing(side, Swing(start + t0, start + t1, "path", start + min(t1 + 1, w1), clearance=0.05))
    env = envelope(n, _f(0.35), _f(0.35))
    c = np.zeros((n, 22, 3))
    lookahead = s * 18 * DEG * bump((t - w0 + _f(0.15)) / (w1 - w0))  # the head leads the turn
    c[:, 12, 1] += lookahead * 0.6
    c[:, 15, 1] += lookahead * 0.4
    _spine(c, twist=lookahead * 0.5)
    if spin:
        for side in ("left", "right"):
            _arm(c, side, abd=25 * DEG, elbow=30 * DEG)
    _commit(tl, start, c, env, busy=("left", "right") if spin else ())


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
            rel[:, 1] = 0.42 * amp * up
            rel[:, 2] = 0.5 * amp * fw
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
        _arm(c, side, flex=165 * DEG * up, abd=8 * DEG * up, elbow=-8 * DEG * up)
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


# ------------------------------------------------------------------------------------------
# Registry
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Primitive:
    """A named action: how long it takes and how it moves the body."""

    name: str
    duration: Callable[[Action, MotionStyle], float]  # seconds
    render: Callable[[Timeline, Action, int, int, np.random.Generator], None]
    part: str  # "locomotion", "legs", "body" or "arms" (arms can overlay locomotion)


PRIMITIVES: dict[str, Primitive] = {
    p.name: p
    for p in (
        Primitive("walk", loco_duration, render_loco, "locomotion"),
        Primitive("jog", loco_duration, render_loco, "locomotion"),
        Primitive("run", loco_duration, render_loco, "locomotion"),
        Primitive("sidestep", loco_duration, render_loco, "locomotion"),
        Primitive("circle", loco_duration, render_loco, "locomotion"),
        Primitive("turn", turn_duration, render_turn, "locomotion"),
        Primitive("spin", turn_duration, render_turn, "locomotion"),
        Primitive("jump", jump_duration, render_jump, "legs"),
        Primitive("jumping_jacks", jacks_duration, render_jacks, "legs"),
        Primitive("hop", hop_duration, render_hop, "legs"),
        Primitive("kick", kick_duration, render_kick, "legs"),
        Primitive("balance", balance_duration, render_balance, "legs"),
        Primitive("kneel", kneel_duration, render_kneel, "legs"),
        Primitive("lunge", lunge_duration, render_lunge, "legs"),
        Primitive("squat", squat_duration, render_squat, "body"),
        Primitive("sit", sit_duration, render_sit, "body"),
        Primitive("bow", bow_duration, render_bow, "body"),
        Primitive("bend_over", bend_duration, render_bend, "body"),
        Primitive("pick_up", bend_duration, render_bend, "body"),
        Primitive("stretch", stretch_duration, render_stretch, "body"),
        Primitive("dance", dance_duration, render_dance, "body"),
        Primitive("stand", stand_duration, render_stand, "body"),
        Primitive("look_around", look_duration, render_look, "arms"),
        Primitive("wave", wave_duration, render_wave, "arms"),
        Primitive("raise_arms", raise_duration, render_raise, "arms"),
        Primitive("clap", clap_duration, render_clap, "arms"),
        Primitive("punch", punch_duration, render_punch, "arms"),
        Primitive("throw", throw_duration, render_throw, "arms"),
        Primitive("reach", reach_duration, render_reach, "arms"),
    )
}


def action_duration(a: Action, style: MotionStyle) -> float:
    """Natural duration of an action in seconds (its overlay runs along, so it does not count)."""
    return float(PRIMITIVES[a.name].duration(a, style))


def with_speed(a: Action, speed: str) -> Action:
    return replace(a, speed=speed)
