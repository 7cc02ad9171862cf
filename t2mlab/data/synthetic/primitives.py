"""The registry of action primitives of the procedural corpus (walk, jump, kick, wave, sit down, ...).

Each primitive is a parameterised recipe -- side, direction, speed, amplitude, repetitions,
angle -- that writes its contribution into a ``Timeline`` (root velocity, yaw rate and
height, pelvis and joint angles, arm swing, foot swings) over the frames it is given.  Its
natural duration follows its content: more repetitions or steps, a larger angle, or
"slowly" make it longer, "quickly" shorter, and the performer's tempo stretches it, so the
caption carries a signal about the length (what the paper's text2length, Sec. 3.1, learns).

The recipes live in ``locomotion``, ``jumps``, ``body_actions`` and ``arm_actions``; the
``Action`` record and the curve helpers in ``actions``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from t2mlab.data.synthetic.actions import SPEED_FACTOR, Action, keyframes  # noqa: F401  (re-exported)
from t2mlab.data.synthetic.arm_actions import (
    clap_duration, punch_duration, raise_duration, reach_duration, render_clap, render_punch, render_raise,
    render_reach, render_throw, render_wave, throw_duration, wave_duration,
)
from t2mlab.data.synthetic.body_actions import (
    add_idle, balance_duration, bend_duration, bow_duration, dance_duration, kick_duration, kneel_duration,
    look_duration, lunge_duration, render_balance, render_bend, render_bow, render_dance, render_kick,
    render_kneel, render_look, render_lunge, render_sit, render_squat, render_stand, render_stretch,
    sit_duration, squat_duration, stand_duration, stretch_duration,
)
from t2mlab.data.synthetic.jumps import (
    hop_duration, jacks_duration, jump_duration, render_hop, render_jacks, render_jump,
)
from t2mlab.data.synthetic.locomotion import loco_duration, render_loco, render_turn, turn_duration
from t2mlab.data.synthetic.style import MotionStyle
from t2mlab.data.synthetic.timeline import Timeline

__all__ = ["Action", "PRIMITIVES", "Primitive", "SPEED_FACTOR", "action_duration", "add_idle", "keyframes"]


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

