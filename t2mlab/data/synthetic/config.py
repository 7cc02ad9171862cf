"""Difficulty knobs of the procedural corpus (one frozen dataclass).

The corpus is meant to be calibrated once the evaluator exists: the issue's target is a
real-motion R-precision top-1 between 0.45 and 0.85 -- hard enough that the paper's
components have something to learn, not a saturated benchmark.  These knobs move it:

* ``style_noise`` scales every per-motion style variation (tempo, amplitude, arm swing,
  posture, stance); 0 gives identical performers, 1 is the default spread, 2 is sloppy.
* ``caption_specificity`` is the probability that a caption names each detail its chosen
  phrasing has a slot for (side, count, direction, adverb, angle; some phrasings have none,
  so 1.0 does not name everything); lower values give vaguer captions, as human annotators
  write, and make retrieval harder.
* ``vague_caption_rate`` is the probability that a caption is a deliberately unspecific
  summary ("a person moves around and then exercises").
* ``max_actions`` / ``action_weights`` set how many primitives share one motion (1..4);
  more actions per motion means longer, more compositional captions.
* ``overlay_rate`` is how often an upper-body action runs during locomotion
  ("walks forward while waving").
* ``min_frames`` / ``max_frames`` bound the clip length (HumanML3D: 40..196 at 20 fps).
"""

from __future__ import annotations

from dataclasses import dataclass

from t2mlab.errors import T2MLabError


@dataclass(frozen=True)
class SynthConfig:
    """Knobs of ``generate_corpus``; see the module docstring for what each one does."""

    style_noise: float = 1.0
    caption_specificity: float = 0.85
    vague_caption_rate: float = 0.06
    max_actions: int = 4
    action_weights: tuple[float, ...] = (0.34, 0.36, 0.2, 0.1)  # P(1), P(2), P(3), P(4) actions
    overlay_rate: float = 0.25
    min_frames: int = 40
    max_frames: int = 196
    captions_per_motion: int = 3

    def __post_init__(self):
        if not 0.0 <= self.style_noise <= 3.0:
            raise T2MLabError(f"style_noise={self.style_noise} must be between 0 and 3; 1 is the default spread.")
        for name in ("caption_specificity", "vague_caption_rate", "overlay_rate"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise T2MLabError(f"{name}={v} must be a probability between 0 and 1.")
        if not 1 <= self.max_actions <= 4:
            raise T2MLabError(f"max_actions={self.max_actions} must be 1, 2, 3 or 4.")
        if len(self.action_weights) < self.max_actions or any(w < 0 for w in self.action_weights) or sum(
            self.action_weights[: self.max_actions]
        ) <= 0:
            raise T2MLabError("action_weights needs a non-negative weight for each of 1..max_actions actions, not all zero.")
        if not 40 <= self.min_frames < self.max_frames <= 196:
            raise T2MLabError(
                f"min_frames={self.min_frames}, max_frames={self.max_frames} must satisfy 40 <= min < max <= 196."
            )
        if not 1 <= self.captions_per_motion <= 10:
            raise T2MLabError(f"captions_per_motion={self.captions_per_motion} must be between 1 and 10.")
