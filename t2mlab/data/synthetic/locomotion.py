"""Locomotion primitives: walk / jog / run (forward, backward, in a curve), sidestep, circle, turn, spin.

Gait as the body produces it: a cadence (steps/s), a stride length and a duty factor
(fraction of the gait cycle a foot is planted) per gait; each footstep is a ``Swing`` that
lands the foot under the hip at the root's mid-stance position, so the planted foot stays
put while the body passes over it.  Arms swing opposite to the legs, the pelvis twists with
them and bobs (lowest at mid-stance).  Turning in place steps the feet around the turn.
"""

from __future__ import annotations

import numpy as np

from t2mlab.data.synthetic.actions import SPEED_FACTOR, Action, _arm, _commit, _f, _sgn, _spine
from t2mlab.data.synthetic.style import DEG, MotionStyle
from t2mlab.data.synthetic.timeline import FPS, Swing, Timeline, bump, envelope, smoothstep

# ------------------------------------------------------------------------------------------
# Locomotion: walk / jog / run forward, backward, sideways, in a curve or a circle
# ------------------------------------------------------------------------------------------

# cadence (steps/s), step length (m), duty factor, toe clearance, bounce, lean, arm swing, elbow
GAITS = {
    "walk": (1.95, 0.56, 0.60, 0.09, 0.010, 3 * DEG, 20 * DEG, 18 * DEG),
    "jog": (2.55, 0.80, 0.36, 0.12, 0.030, 8 * DEG, 30 * DEG, 75 * DEG),
    "run": (2.85, 1.00, 0.30, 0.15, 0.045, 12 * DEG, 38 * DEG, 88 * DEG),
    "side": (1.50, 0.26, 0.55, 0.06, 0.008, 1 * DEG, 3 * DEG, 15 * DEG),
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
    if a.name == "circle":  # people take shorter, slower steps on a tight circle
        step *= 0.85
        cad *= 0.92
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
        # Side steps plant the feet wider so that they never cross while the body passes over them.
        w = {"sidestep": 0.06, "circle": 0.04}.get(a.name, 0.0) if k < steps - 2 else 0.0
        wide = (w if side == 0 else -w, 0.0)
        tl.add_swing(side, Swing(start + t0, start + t1, "path", start + ref, offset=wide,
                                 clearance=clear * st.amplitude ** 0.5, heel_off=heel))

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
