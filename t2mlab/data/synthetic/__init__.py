"""The embedded procedural motion-language corpus: t2mlab's default data.

Real HumanML3D cannot be downloaded or redistributed here, so t2mlab generates a corpus of
motion-text pairs in exactly the HumanML3D layout (the same reader serves real data):

* ``primitives`` -- the registry of 29 parameterised actions (walk/jog/run, sidestep, circle,
  turn, spin, jump, jumping jacks, hop, kick, balance, kneel, lunge, squat, sit, bow, bend
  over, pick up, stretch, dance, stand, look around, wave, raise arms, clap, punch, throw,
  reach), written in ``locomotion``, ``jumps``, ``body_actions`` and ``arm_actions`` from the
  building blocks in ``actions``;
* ``motion`` / ``timeline`` / ``body`` / ``style`` -- sampling and laying out a sequence,
  blending it, solving it on the SMPL-22 target skeleton with planted feet, per-performer
  style; ``config`` holds the difficulty knobs (``SynthConfig``);
* ``language`` -- a grammar that writes three tagged captions per motion;
* ``corpus`` -- seeding, mirrors, splits, statistics and the writer.

Entry points: ``generate_corpus(out_dir, motions=..., seed=..., config=SynthConfig(...))``,
``corpus_stats(folder)`` and ``cli_data_synth(out, motions, seed)``.
"""

from t2mlab.data.synthetic.config import SynthConfig
from t2mlab.data.synthetic.corpus import DEFAULT_MOTIONS, cli_data_synth, corpus_stats, generate_corpus, make_item

__all__ = ["SynthConfig", "DEFAULT_MOTIONS", "cli_data_synth", "corpus_stats", "generate_corpus", "make_item"]
