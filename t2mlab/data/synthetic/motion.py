"""One synthetic motion: sample a sequence of parameterised actions, lay it out in time, render it.

``sample_plan`` draws 1-4 actions (``SynthConfig.max_actions``), their parameters and
sometimes an upper-body overlay (walking while waving); ``layout`` turns natural durations
into frame spans that overlap by a short blend, with a little idle time before and after, and
shrinks the content until the clip fits 40-196 frames; ``render_motion`` runs the
primitives on a ``Timeline`` and the body model, returning joints with exact target bone
lengths plus the bookkeeping tests need (which foot is planted when).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from t2mlab.data.synthetic import body
from t2mlab.data.synthetic.config import SynthConfig
from t2mlab.data.synthetic.primitives import PRIMITIVES, Action, action_duration, add_idle
from t2mlab.data.synthetic.style import MotionStyle, sample_style
from t2mlab.data.synthetic.timeline import FPS, Timeline

# How often each primitive is drawn (locomotion dominates, as in HumanML3D).
ACTION_WEIGHTS = {
    "walk": 14, "jog": 4, "run": 4, "sidestep": 3, "circle": 3, "turn": 6, "spin": 2, "jump": 5,
    "jumping_jacks": 2, "hop": 3, "kick": 4, "balance": 2, "kneel": 2, "lunge": 2, "squat": 3, "sit": 3,
    "bow": 2, "bend_over": 2, "pick_up": 3, "stretch": 2, "dance": 3, "stand": 2, "look_around": 2,
    "wave": 4, "raise_arms": 4, "clap": 3, "punch": 3, "throw": 3, "reach": 2,
}
OVERLAYS = ("wave", "clap", "raise_arms", "look_around", "punch")
BLEND_S = 0.3  # seconds by which consecutive actions overlap


def _pick(rng: np.random.Generator, options, weights=None):
    options = list(options)
    if weights is None:
        return options[int(rng.integers(len(options)))]
    w = np.asarray(weights, dtype=np.float64)
    return options[int(rng.choice(len(options), p=w / w.sum()))]


def _speed(rng: np.random.Generator, p_slow=0.18, p_fast=0.18) -> str:
    return _pick(rng, ("slow", "normal", "fast"), (p_slow, 1 - p_slow - p_fast, p_fast))


def sample_action(name: str, rng: np.random.Generator, *, last: bool = False) -> Action:
    """Draw the parameters of one primitive."""
    side = _pick(rng, ("left", "right"))
    if name == "walk":
        if rng.random() < 0.25:
            return Action(name, direction="backward", reps=int(rng.integers(2, 7)), speed=_speed(rng, 0.25, 0.1))
        curve = rng.random() < 0.15
        return Action(name, direction="forward", reps=int(rng.integers(3, 10)), speed=_speed(rng),
                      side=side if curve else "", angle=float(_pick(rng, (45, 90))) if curve else 0.0)
    if name in ("jog", "run"):
        return Action(name, direction="forward", reps=int(rng.integers(4, 11)), speed=_speed(rng, 0.12, 0.12))
    if name == "sidestep":
        return Action(name, direction=side, reps=int(rng.integers(2, 7)), speed=_speed(rng, 0.2, 0.1))
    if name == "circle":
        return Action(name, direction=_pick(rng, ("clockwise", "counterclockwise")),
                      angle=float(_pick(rng, (360, 180), (0.7, 0.3))), amount=float(rng.uniform(0.75, 1.05)),
                      speed=_speed(rng, 0.15, 0.1))
    if name == "turn":
        return Action(name, side=side, angle=float(_pick(rng, (45, 90, 135, 180), (0.15, 0.4, 0.1, 0.35))),
                      speed=_speed(rng, 0.15, 0.15))
    if name == "spin":
        return Action(name, side=side, angle=float(_pick(rng, (360, 720), (0.85, 0.15))), speed=_speed(rng, 0.1, 0.2))
    if name == "jump":
        return Action(name, direction=_pick(rng, ("in_place", "forward", "backward"), (0.55, 0.35, 0.1)),
                      reps=int(_pick(rng, (1, 2, 3), (0.45, 0.35, 0.2))), amount=float(rng.uniform(0.8, 1.3)),
                      speed=_speed(rng, 0.1, 0.1))
    if name == "jumping_jacks":
        return Action(name, reps=int(rng.integers(2, 6)), speed=_speed(rng, 0.1, 0.15))
    if name == "hop":
        return Action(name, side=side, reps=int(rng.integers(2, 6)), direction=_pick(rng, ("in_place", "forward")))
    if name == "kick":
        return Action(name, side=side, reps=int(_pick(rng, (1, 2, 3), (0.5, 0.3, 0.2))),
                      amount=float(rng.uniform(0.7, 1.25)), direction=_pick(rng, ("forward", "sideways"), (0.8, 0.2)),
                      speed=_speed(rng, 0.12, 0.15))
    if name == "balance":
        return Action(name, side=side, reps=int(rng.integers(1, 4)), variant=_pick(rng, ("front", "behind"), (0.7, 0.3)))
    if name == "kneel":
        return Action(name, side=side, reps=int(rng.integers(1, 3)), speed=_speed(rng, 0.2, 0.1))
    if name == "lunge":
        return Action(name, side=side, reps=int(rng.integers(1, 3)), speed=_speed(rng, 0.2, 0.1))
    if name == "squat":
        return Action(name, reps=int(rng.integers(1, 5)), amount=float(rng.uniform(0.75, 1.15)),
                      variant=_pick(rng, ("", "arms_forward"), (0.6, 0.4)), speed=_speed(rng))
    if name == "sit":
        return Action(name, reps=int(rng.integers(1, 3)), variant="stay" if last and rng.random() < 0.5 else "",
                      speed=_speed(rng, 0.25, 0.1))
    if name == "bow":
        return Action(name, angle=float(rng.uniform(30, 60)), reps=int(_pick(rng, (1, 2), (0.7, 0.3))), speed=_speed(rng))
    if name == "bend_over":
        return Action(name, reps=int(rng.integers(1, 3)), amount=float(rng.uniform(0.9, 1.1)), speed=_speed(rng))
    if name == "pick_up":
        return Action(name, side=_pick(rng, ("left", "right", "both"), (0.4, 0.4, 0.2)), reps=1, speed=_speed(rng))
    if name == "stretch":
        return Action(name, side=side, reps=int(rng.integers(2, 5)), speed=_speed(rng, 0.2, 0.1))
    if name == "dance":
        return Action(name, reps=int(rng.integers(2, 6)), amount=float(rng.uniform(0.8, 1.2)),
                      variant=_pick(rng, ("", "arms_up"), (0.7, 0.3)), speed=_speed(rng, 0.15, 0.15))
    if name == "stand":
        return Action(name, reps=int(rng.integers(1, 4)))
    if name == "look_around":
        return Action(name, side=side, reps=int(rng.integers(2, 4)), speed=_speed(rng))
    if name == "wave":
        return Action(name, side=_pick(rng, ("left", "right", "both"), (0.4, 0.4, 0.2)), reps=int(rng.integers(2, 7)),
                      variant=_pick(rng, ("", "high"), (0.6, 0.4)), speed=_speed(rng))
    if name == "raise_arms":
        return Action(name, side=_pick(rng, ("left", "right", "both"), (0.2, 0.2, 0.6)),
                      direction=_pick(rng, ("up", "forward", "out"), (0.5, 0.25, 0.25)),
                      reps=int(_pick(rng, (1, 2, 3), (0.6, 0.25, 0.15))), speed=_speed(rng))
    if name == "clap":
        return Action(name, reps=int(rng.integers(2, 7)), variant=_pick(rng, ("", "high"), (0.85, 0.15)), speed=_speed(rng))
    if name == "punch":
        return Action(name, side=_pick(rng, ("left", "right", "both"), (0.3, 0.3, 0.4)), reps=int(rng.integers(1, 7)),
                      speed=_speed(rng, 0.1, 0.2))
    if name == "throw":
        return Action(name, side=_pick(rng, ("right", "left"), (0.65, 0.35)), reps=int(_pick(rng, (1, 2), (0.7, 0.3))),
                      speed=_speed(rng, 0.1, 0.15))
    if name == "reach":
        return Action(name, side=_pick(rng, ("left", "right", "both"), (0.4, 0.4, 0.2)),
                      direction=_pick(rng, ("forward", "up")), speed=_speed(rng))
    raise KeyError(name)


@dataclass(frozen=True)
class PlannedAction:
    """An action placed on the clip: frames [start, start + frames)."""

    action: Action
    start: int
    frames: int


@dataclass
class SynthMotion:
    """A rendered motion: joints (T, J, 3), local rotations (T, J, 4), planted feet (2, T)."""

    plan: list[PlannedAction]
    style: MotionStyle
    joints: np.ndarray
    local_rot: np.ndarray
    stance: np.ndarray
    tracks: body.PoseTracks


def sample_plan(rng: np.random.Generator, cfg: SynthConfig) -> list[Action]:
    """Draw the action sequence of one motion (before timing)."""
    w = np.asarray(cfg.action_weights[: cfg.max_actions], dtype=np.float64)
    k = int(rng.choice(len(w), p=w / w.sum())) + 1
    names = list(ACTION_WEIGHTS)
    weights = np.array([ACTION_WEIGHTS[n] for n in names], dtype=np.float64)
    actions: list[Action] = []
    for i in range(k):
        wi = weights.copy()
        if actions:  # rarely the same primitive twice in a row
            wi[names.index(actions[-1].name)] *= 0.1
        if i < k - 1:
            wi[names.index("stand")] *= 0.5
        name = names[int(rng.choice(len(names), p=wi / wi.sum()))]
        a = sample_action(name, rng, last=i == k - 1)
        if name in ("walk", "circle") and a.direction in ("forward", "clockwise", "counterclockwise") and not a.angle or (
            name == "circle"
        ):
            if rng.random() < cfg.overlay_rate:
                over = sample_action(_pick(rng, OVERLAYS, (0.4, 0.15, 0.2, 0.15, 0.1)), rng)
                a = replace(a, overlay=replace(over, speed="normal"))
        actions.append(a)
    return actions


def _shrink(actions: list[Action]) -> list[Action] | None:
    """One step of making the content shorter: fewer repetitions / steps, or a smaller turn."""
    best, best_i = None, -1
    for i, a in enumerate(actions):
        room = a.reps - (3 if a.name in ("walk", "jog", "run") else 2 if a.name == "sidestep" else 1)
        if room > 0 and (best is None or room > best):
            best, best_i = room, i
    if best_i >= 0:
        a = actions[best_i]
        return actions[:best_i] + [replace(a, reps=a.reps - 1)] + actions[best_i + 1 :]
    for i, a in enumerate(actions):
        if a.name == "circle" and a.angle > 180:
            return actions[:i] + [replace(a, angle=180.0)] + actions[i + 1 :]
        if a.speed == "slow":
            return actions[:i] + [replace(a, speed="normal")] + actions[i + 1 :]
    if len(actions) > 1:
        return actions[:-1]
    return None


def layout(actions: list[Action], style: MotionStyle, rng: np.random.Generator, cfg: SynthConfig):
    """Frame spans of the actions (with natural jitter), shrinking the content to fit the length bounds.

    Returns (planned actions, total frames T); the actions may have fewer repetitions than
    drawn, a circle of 180 degrees instead of more, normal instead of slow speed, or lose the
    last action (``_shrink``, one step at a time until the content fits).
    """
    lead_in = float(rng.uniform(0.15, 0.5))
    lead_out = float(rng.uniform(0.2, 0.6))
    jitter = np.exp(0.06 * cfg.style_noise * rng.standard_normal(len(actions)))
    blend = BLEND_S * FPS
    while True:
        frames = [max(int(round(action_duration(a, style) * j * FPS)), 12) for a, j in zip(actions, jitter)]
        total = lead_in * FPS + sum(frames) - blend * (len(frames) - 1) + lead_out * FPS
        if total <= cfg.max_frames - 1:
            break
        smaller = _shrink(actions)
        if smaller is None:
            break
        actions = smaller
        jitter = jitter[: len(actions)]
    plan, t = [], lead_in * FPS
    for a, n in zip(actions, frames):
        start = int(round(t))
        plan.append(PlannedAction(a, start, n))
        t = start + n - blend
    T = int(round(t + blend + lead_out * FPS))
    T = int(np.clip(T, cfg.min_frames + 1, cfg.max_frames + 1))  # +1: the features drop one frame
    last = plan[-1]
    if last.action.name == "sit" and last.action.variant == "stay":  # stays seated to the end of the clip
        plan[-1] = PlannedAction(last.action, last.start, T - last.start)
    return plan, T


def render_motion(plan: list[PlannedAction], T: int, style: MotionStyle, rng: np.random.Generator,
                  idle: float = 1.0) -> SynthMotion:
    """Run the primitives of a plan on one timeline and the body model (``idle`` scales the micro-motion)."""
    tl = Timeline(T, style)
    add_idle(tl, rng, idle)
    for p in plan:
        PRIMITIVES[p.action.name].render(tl, p.action, p.start, p.frames, rng)
        if p.action.overlay is not None:
            PRIMITIVES[p.action.overlay.name].render(tl, p.action.overlay, p.start, p.frames, rng)
    tracks = tl.build()
    local, joints = body.pose_to_joints(tracks)
    return SynthMotion(plan=plan, style=style, joints=joints, local_rot=local, stance=tl.stance.copy(), tracks=tracks)


def synthesize(rng: np.random.Generator, cfg: SynthConfig = SynthConfig(), actions: list[Action] | None = None,
               style: MotionStyle | None = None) -> SynthMotion:
    """Sample (or take) the actions and the performer, lay them out, render.  Joints: (T, J, 3).

    Given ``actions`` are laid out like sampled ones: what does not fit ``cfg.max_frames`` is
    shrunk (fewer repetitions, a smaller circle, normal instead of slow speed, or the last
    action dropped; a 720-degree circle comes back as 180), so read the result's ``plan`` for what
    was rendered.
    """
    style = sample_style(rng, cfg.style_noise) if style is None else style
    actions = sample_plan(rng, cfg) if actions is None else list(actions)
    plan, T = layout(actions, style, rng, cfg)
    return render_motion(plan, T, style, rng, idle=cfg.style_noise)
