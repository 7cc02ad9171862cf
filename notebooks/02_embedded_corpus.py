# %% [markdown]
# # 02 The embedded corpus and the HumanML3D layout
# How t2mlab makes its motion-text pairs (actions, performers, timelines, a caption grammar), what the corpus looks like, how mirroring works, and how to point t2mlab at real HumanML3D.

# %% [markdown]
# HumanML3D (14,616 motions, 44,970 captions) cannot be downloaded or redistributed here, so
# t2mlab ships a **procedural** corpus instead, written in exactly the HumanML3D layout: the
# same reader, the same feature extraction (notebook
# [01 motion representation](01_motion_representation.ipynb)) and the same training code
# serve both. This notebook opens the generator up, generates a corpus, measures it, and then
# shows how to swap in the real data.

# %%
import shutil
import tempfile
from dataclasses import fields, replace
from pathlib import Path

import numpy as np
from IPython.core.pylabtools import select_figure_formats
from IPython.display import display
from matplotlib.figure import Figure

from t2mlab.data import HumanML3DFolder, check_dataset, format_report, parse_caption_line, read_texts
from t2mlab.data.synthetic import SynthConfig, corpus_stats, make_item
from t2mlab.data.synthetic.actions import Action
from t2mlab.data.synthetic.language import make_captions
from t2mlab.data.synthetic.motion import ACTION_WEIGHTS, layout, render_motion, sample_plan, synthesize
from t2mlab.data.synthetic.primitives import PRIMITIVES, action_duration
from t2mlab.data.synthetic.style import sample_style
from t2mlab.paths import embedded_corpus
from t2mlab.representation import features_to_joints, mirror_caption, mirror_joints
from t2mlab.skeleton import bone_lengths, get_skeleton
from t2mlab.viz.plots import plot_length_histogram
from t2mlab.viz.raster import filmstrip

select_figure_formats(get_ipython(), {"png"})  # show matplotlib Figures inline (no pyplot, any backend)

# %%
import os
SMOKE = os.environ.get("T2MLAB_SMOKE") == "1"   # the tests set this; same code, smaller numbers
PRESET = "smoke" if SMOKE else "lab"            # (not used here: no training in this notebook)
MOTIONS = 60 if SMOKE else None                 # None = the default corpus size (3000 base motions)
SEED = 0
REAL_DIR = os.environ.get("T2MLAB_HUMANML3D")   # optional: a real HumanML3D folder to check at the end

# %%
def show(image, title=None, width=9.0):
    """Show an RGB image array (a filmstrip) as a figure."""
    fig = Figure(figsize=(width, width * image.shape[0] / image.shape[1] + 0.3), layout="constrained")
    ax = fig.add_subplot(1, 1, 1)
    ax.imshow(image)
    ax.axis("off")
    if title:
        ax.set_title(title, fontsize=9)
    return fig

# %% [markdown]
# ## 1. Actions: 29 parameterised primitives
#
# A motion is a short sequence of **actions**. Each primitive is a recipe (walk, jump, kick,
# wave, sit down, ...) with parameters: side, direction, speed, repetitions, angle, amount. Its
# natural duration follows its content, so the caption carries information about the length
# (which is exactly what text2length learns in [05 text2length](05_text2length.ipynb)).

# %%
by_part = {}
for name, prim in PRIMITIVES.items():
    by_part.setdefault(prim.part, []).append(name)
for part, names in by_part.items():
    print(f"{part:10s} {', '.join(names)}")
assert len(PRIMITIVES) == 29 and set(ACTION_WEIGHTS) == set(PRIMITIVES)

# %% [markdown]
# A **style** is one performer: tempo, amplitude, arm swing, posture, stance. The same action
# takes longer slowly, with more repetitions, or for a slower performer:

# %%
style = sample_style(np.random.default_rng(SEED), noise=0.0)   # the default performer
walk = Action("walk", direction="forward", reps=4)
durations = {
    "walk 4 steps": action_duration(walk, style),
    "walk 8 steps": action_duration(replace(walk, reps=8), style),
    "walk 4 steps slowly": action_duration(replace(walk, speed="slow"), style),
    "walk 4 steps, slow performer": action_duration(walk, replace(style, tempo=1.3)),
}
for k, v in durations.items():
    print(f"{k:30s} {v:.2f} s")
assert durations["walk 8 steps"] > durations["walk 4 steps"] < durations["walk 4 steps slowly"]

# %% [markdown]
# ## 2. From a plan to joints
#
# `synthesize` = `sample_plan` (1-4 actions, sometimes an upper-body overlay such as waving
# while walking) → `layout` (frame spans that overlap by a 0.3 s blend; content that does not
# fit 196 frames is shrunk (fewer repetitions, a smaller circle, normal instead of slow speed, or
# one action less), and a short clip is padded to 40) → `render_motion` (the primitives write root velocity, heading, joint
# angles and foot swings onto a timeline; a body model solves it on the SMPL-22 target skeleton
# with planted feet). `reps` counts repetitions for most primitives; for `kneel` and `sit` it
# sets how long the pose is held (about a second per rep), and `sit` with `variant="stay"`
# stays seated to the end of the clip. Step by step:

# %%
cfg = SynthConfig()
rng = np.random.default_rng(7)
style = sample_style(rng, cfg.style_noise)
actions = sample_plan(rng, cfg)
plan, T = layout(actions, style, rng, cfg)
synth = render_motion(plan, T, style, rng)
planned = [p.action for p in plan]                          # the actions after layout's shrinking
for drawn, p in zip(actions, plan):
    print(f"frames {p.start:3d}-{p.start + p.frames:3d}: {p.action.name} {p.action.side} {p.action.direction} "
          f"x{p.action.reps} (drawn x{drawn.reps}) {p.action.speed} {p.action.variant}"
          + (f" + {p.action.overlay.name}" if p.action.overlay else ""))
print("joints", synth.joints.shape)                         # (T, J, 3)
skel = get_skeleton("t2m")
np.testing.assert_allclose(bone_lengths(synth.joints, skel), bone_lengths(synth.joints[:1], skel).repeat(T, 0), atol=1e-9)
assert cfg.min_frames + 1 <= T <= cfg.max_frames + 1      # +1: the features drop one frame

# %% [markdown]
# ## 3. Captions: a small grammar
#
# `make_captions` writes three different captions per motion: a subject, one clause per action
# (with synonyms, optional details, adverbs), joined by one of several structures ("X before
# Y-ing", "first ..., then ..., and finally ..."). Each caption comes already tagged, like a
# HumanML3D line: `word/UPOS` tokens with nouns and verbs lemmatised. Captions describe the
# *planned* actions (the corpus's `make_item` does the same), so a repetition that `layout`
# removed is not mentioned. About one clause in 16 also gets a manner adverb without motion
# meaning ("gracefully", "excitedly"), noise that a model must learn to ignore; it can land
# right after a speed word, which reads oddly ("sits on a stool carefully excitedly").

# %%
captions = make_captions(planned, np.random.default_rng(1), n=3, specificity=cfg.caption_specificity)
for c in captions:
    print("-", c.text)
print(" ", " ".join(captions[0].tokens))
assert len({c.text for c in captions}) == 3 and all(t.count("/") == 1 for t in captions[0].tokens)

# %%
show(filmstrip(synth.joints, n_keyframes=6, captions=captions[0].text), "one synthetic motion, keyframes left to right")

# %% [markdown]
# ## 4. The knobs: `SynthConfig`
#
# The corpus's difficulty is set by a handful of knobs (see `t2mlab/data/synthetic/config.py`):

# %%
for f in fields(SynthConfig):
    print(f"{f.name:22s} {getattr(cfg, f.name)}")

# %% [markdown]
# `caption_specificity` is the probability that a caption names each detail it could name
# (side, count, direction, speed, angle): lower values give vaguer captions and make the text
# harder to ground. It applies where a phrasing has a slot for the detail; some phrasings have
# none ("gets down on one knee"), so even 1.0 does not name everything. The same actions,
# described at two settings, and the share of 300 captions that name the kneeling side and the
# slow speed:

# %%
SLOW_WORDS = ("slowly", "carefully", "slow pace", "gently", "patiently", "slow manner", "leisurely")
assert any(a.side == "right" for a in planned) and any(a.speed == "slow" for a in planned)  # the plan above
for spec in (1.0, 0.2):
    caps = make_captions(planned, np.random.default_rng(2), n=3, specificity=spec)
    print(f"specificity {spec}:")
    for c in caps:
        print("   ", c.text)
    many = [c.text for k in range(100) for c in make_captions(planned, np.random.default_rng(100 + k), n=3, specificity=spec)]
    print(f"    ... of 300 captions, {np.mean(['right' in t for t in many]):.0%} name the side, "
          f"{np.mean([any(w in t for w in SLOW_WORDS) for t in many]):.0%} the slow speed")

# %% [markdown]
# `style_noise` scales how different performers are: 0 makes identical performers, 2 sloppy
# ones. The same two actions at `style_noise` 0 and 2 (note the posture and the arm swing):

# %%
two = [Action("walk", direction="forward", reps=4), Action("raise_arms", side="both")]
rows = [synthesize(np.random.default_rng(5), SynthConfig(style_noise=noise), actions=two).joints for noise in (0.0, 2.0)]
show(filmstrip(rows, n_keyframes=6, captions=["style_noise = 0", "style_noise = 2"]), "the same actions, two performers")

# %% [markdown]
# ## 5. Generating a corpus
#
# `embedded_corpus(MOTIONS)` generates `MOTIONS` base motions plus their mirrors into the cache
# (`$T2MLAB_CACHE`, default `~/.cache/t2mlab`) the first time and returns the folder afterwards.
# Each motion has its own seed `(seed, index)`, so the same seed gives byte-identical files.
# In smoke mode (60 motions) this takes a second or two; **the default size (3000 base
# motions) takes about 40 s the first time on the project's 2-core Intel Xeon** and about a
# minute on its 2-core AMD EPYC (300 motions took 6.3 s there, one worker), then it is read from
# the cache. The command line does the same: `python -m t2mlab data synth --out DIR --motions N
# --seed S`.

# %%
DATA = embedded_corpus(MOTIONS, seed=SEED)
folder = HumanML3DFolder(DATA)
print(folder, "| ids:", len(folder.ids()))
assert len(folder.ids()) == 2 * len([i for i in folder.ids() if not i.startswith("M")])

# %% [markdown]
# ## 6. Statistics
#
# `corpus_stats` measures the files as written: motion lengths, captions per motion, words per
# caption, the vocabulary and the POS tags. (What training sees comes after the length filter
# and the cutting of captioned sub-clips: `t2mlab.data.length_and_caption_stats(folder, "train")`
# measures the items that `t2mlab.data.build_items(folder, "train")` makes.)

# %%
stats = corpus_stats(folder)
print(f"{stats['n_motions']} motions, {stats['n_captions']} captions, {stats['hours']:.2f} h of motion, "
      f"vocabulary {stats['vocabulary']} words")
print(f"lengths {stats['lengths'].min()}-{stats['lengths'].max()} frames, "
      f"words per caption {stats['caption_words'].min()}-{stats['caption_words'].max()} "
      f"(median {np.median(stats['caption_words']):.0f})")
print("most common words:", [w for w, _ in stats["word_counts"].most_common(12)])
assert 40 <= stats["lengths"].min() and stats["lengths"].max() <= 196
assert (stats["captions_per_motion"] == cfg.captions_per_motion).all()

# %%
plot_length_histogram(stats["lengths"], title=f"embedded corpus: {stats['n_motions']} motions (HumanML3D: 40-196 frames)")

# %%
tags, counts = zip(*stats["pos_counts"].most_common())
fig = Figure(figsize=(7, 2.6), layout="constrained")
ax = fig.add_subplot(1, 1, 1)
ax.bar(tags, counts, color="#4c72b0")
ax.set_xlabel("UPOS tag")
ax.set_ylabel("tokens")
ax.set_title("POS tags of the caption tokens")
fig

# %% [markdown]
# ## 7. Mirroring: the M-clips
#
# HumanML3D doubles its data by mirroring: negate x and swap every left joint with its right
# partner (`mirror_joints`), and swap left/right, clockwise/counterclockwise in the captions
# (`mirror_caption`). Mirrors get the id `M<id>` and always sit in the same split as their
# original, so no test motion leaks into training through its mirror.

# %%
item = make_item(0, SEED, keep_motion=True)                 # base motion 000000, regenerated
raw = item.motion.joints                                    # (T, J, 3) before the feature extraction
mirrored = mirror_joints(raw)
np.testing.assert_allclose(mirror_joints(mirrored), raw)   # mirroring twice is the identity
np.testing.assert_array_equal(item.features, folder.features("000000"))   # the corpus file, bit for bit
print(item.captions[0].text)
print(mirror_caption(item.captions[0].text))
assert folder.captions("M000000")[0].text == mirror_caption(folder.captions("000000")[0].text)
splits = {s: set(folder.split_ids(s)) for s in ("train", "val", "test")}
assert all(("M" + i in ids) for ids in splits.values() for i in ids if not i.startswith("M"))

# %% [markdown]
# The M-clip's features are extracted from the mirrored joints, which is **not** the same as
# mirroring the extracted clip: the retargeting step scales each clip by its right-leg length,
# and the target skeleton's legs differ (right thigh and shin 0.390 + 0.426 m, left 0.394 +
# 0.432 m). The mirrored clip's "right" leg is the original left leg, so it is shrunk by about
# 1% and its bones take the target lengths:

# %%
base_joints = features_to_joints(item.features, skel)          # (T-1, J, 3)
m_joints = features_to_joints(item.m_features, skel)
src = bone_lengths(raw[0], skel)                              # (J,) bone parent->j at index j
right_leg = src[list(skel.leg_idx)].sum()                      # bones to right_knee and right_ankle
left_leg = src[[skel.joint_index("left_knee"), skel.joint_index("left_ankle")]].sum()
scale = right_leg / left_leg                                   # target right leg / the mirror's "right" leg
gap = np.linalg.norm(mirror_joints(base_joints) - m_joints, axis=-1)   # (T-1, J) metres
reach = np.linalg.norm(base_joints[:, 0, [0, 2]], axis=-1).max()      # how far the root travels from the start
print(f"the mirror is scaled by {scale:.4f}; max distance between mirror_joints(base) and the M-clip: "
      f"{gap.max() * 100:.1f} cm, mostly the root path: it reaches {reach:.1f} m from the start, and "
      f"{(1 - scale) * 100:.1f}% of that is {(1 - scale) * reach * 100:.1f} cm")
assert 0.98 < scale < 1.0
show(filmstrip([base_joints, m_joints], n_keyframes=6, captions=["000000", "M000000 (mirror)"]), "a motion and its mirror")

# %% [markdown]
# ## 8. The layout on disk
#
# The folder is exactly what HumanML3D's release (and `HumanML3DFolder`) expects:
#
# | path | what |
# |---|---|
# | `new_joint_vecs/<id>.npy` | (T, 263) float32 features (notebook 01) |
# | `new_joints/<id>.npy` | (T, 22, 3) float32 joints, `recover_from_ric` of the features |
# | `texts/<id>.txt` | one caption per line: `caption#word/POS ...#start#end` |
# | `Mean.npy`, `Std.npy` | (263,) statistics over every file (Std averaged within the 7 feature groups) |
# | `train.txt`, `val.txt`, `test.txt`, `train_val.txt`, `all.txt` | one id per line |
# | `synth.json` | t2mlab's own record of how the corpus was made (size, seed, `SynthConfig`, code revision, CPU); not part of the HumanML3D layout |

# %%
print(sorted(p.name for p in Path(DATA).iterdir() if not p.name.startswith(".")))
line = (Path(DATA) / "texts" / "000000.txt").read_text().splitlines()[0]
print(line)
cap = parse_caption_line(line)
print("text:", cap.text)
print("tokens:", cap.tokens[:6], "...", "| start, end:", cap.start, cap.end, "| whole motion:", cap.is_whole)
assert cap == read_texts(Path(DATA) / "texts" / "000000.txt")[0]
assert folder.mean.shape == folder.std.shape == (263,)
print("train/val/test:", [len(folder.split_ids(s)) for s in ("train", "val", "test")])

# %% [markdown]
# `start#end` other than `0.0#0.0` names a sub-clip in seconds: the official loader cuts
# `[int(start * 20), int(end * 20))` out of the motion and treats it as its own item. The
# embedded corpus always describes the whole motion.
#
# ## 9. Checking a folder, and pointing t2mlab at real data
#
# The official loaders silently skip motions with a broken file (a `try/except: pass`), and a
# token without `/` crashes training hours in. `check_dataset` (`python -m t2mlab data check
# DIR`) walks the whole folder first and reports every problem with its file:

# %%
report = check_dataset(DATA)
print(format_report(report))
assert report.ok

# %% [markdown]
# To see it catch something, copy the corpus and damage one caption file:

# %%
with tempfile.TemporaryDirectory() as tmp:
    broken = Path(tmp) / "broken"
    shutil.copytree(DATA, broken)
    path = broken / "texts" / "000001.txt"
    path.write_text(path.read_text().replace("/", " ", 3))      # three tokens lose their POS tag
    (broken / "new_joint_vecs" / "000002.npy").write_bytes(b"not a numpy file")
    bad = check_dataset(broken)
    for problem in bad.problems:
        print(problem.file, "->", problem.message)
assert not bad.ok and {Path(p.file.split(":")[0]).name for p in bad.problems} >= {"000001.txt", "000002.npy"}

# %% [markdown]
# **Real HumanML3D.** Download and process it with the official HumanML3D instructions, then
# check it and use the folder anywhere a corpus folder goes:
#
# ```bash
# python -m t2mlab data check /path/to/HumanML3D
# python -m t2mlab train --data /path/to/HumanML3D --out runs/real --preset lab
# ```
#
# In Python, `HumanML3DFolder("/path/to/HumanML3D")` reads it (KIT-ML is detected from the
# size of its feature files, 251 columns, and then of its `Mean.npy`). Set `T2MLAB_HUMANML3D` before starting Jupyter to run the next cell on it.

# %%
if REAL_DIR:
    real = HumanML3DFolder(REAL_DIR)
    real_report = check_dataset(real.root)
    print(format_report(real_report))
    real_stats = corpus_stats(real)
    display(plot_length_histogram(real_stats["lengths"], fps=real.fps,  # KIT-ML: 12.5 fps
                                  title=f"{real.root.name}: {real_stats['n_motions']} motions"))
else:
    print("T2MLAB_HUMANML3D is not set: skipping the real-data check (everything above used the embedded corpus).")

# %% [markdown]
# ## Summary
#
# * A synthetic motion is a plan of 1-4 parameterised actions (29 primitives), laid out with
#   blends on a timeline and solved on the SMPL-22 target skeleton; a grammar writes three
#   tagged captions whose details (side, count, speed) match the plan.
# * `embedded_corpus(MOTIONS)` writes base motions and their `M` mirrors in the HumanML3D layout;
#   the smoke corpus has 120 motions and 360 captions (the default one 6000 and 18000, about 10 h
#   of motion), lengths within HumanML3D's 40-196 frames.
# * Mirrors are extracted from mirrored joints, so the right-leg retarget scale makes them about
#   1% smaller than a mirror of the extracted clip: the official pipeline does the same.
# * `check_dataset` / `python -m t2mlab data check DIR` validates any folder, real or synthetic,
#   before training.
#
# ## Exercises
#
# 1. Generate two small corpora with `SynthConfig(caption_specificity=0.3)` and the default
#    (`generate_corpus(DIR, motions=60, config=...)`) and compare their vocabularies and the
#    share of captions that mention "left" or "right".
# 2. Set `max_actions=1`: how does the length histogram change, and why?
# 3. Which primitive has the widest range of natural durations over its parameters? Use
#    `action_duration` with several `reps`, `speed` and `angle` values.
# 4. Write a caption file with a sub-clip (`...#1.0#3.5`) into a copy of the corpus and look at
#    what `t2mlab.data.build_items(folder, "train")` makes of it.
# 5. Mirror a clip twice through the whole pipeline (`joints_to_features` of
#    `mirror_joints(features_to_joints(...))`): is the result the original clip?
