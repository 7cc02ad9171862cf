"""Building blocks of the action primitives: the ``Action`` record and smooth pose curves.

An ``Action`` is what a caption describes (a primitive name with side, direction, speed,
repetitions, angle, amplitude and an optional simultaneous upper-body action).  The helpers
write anatomical joint angles into a contribution array and commit it to a ``Timeline``.

Angles are in radians and written for the LEFT limb; ``_sgn(side)`` mirrors them (a left
-> right mirror flips the sign of rotations about Y and Z, and of lateral offsets).  Joint
Euler conventions (``body.euler_yxz``): x > 0 bends the trunk/neck forward, x < 0 raises
an arm forward or flexes an elbow; z > 0 abducts a left arm; y > 0 turns toward the body's
left.  Every curve starts and ends at rest with zero slope so that blending never pops.
"""


from __future__ import annotations

from dataclasses import dataclass

import numpy as np


from t2mlab.data.synthetic.timeline import FPS, Timeline, envelope, smoothstep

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
