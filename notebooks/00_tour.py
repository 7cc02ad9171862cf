# %% [markdown]
# # 00 A tour of t2mlab: from a corpus to evaluated text-to-motion in a few minutes
# The whole T2M pipeline (Guo et al., CVPR 2022) end to end with the library: make a motion-text corpus, train a tiny model, generate motions from free text, render them, and evaluate them with the paper's protocol; each step links to the notebook that builds it from scratch.

# %% [markdown]
# T2M turns a caption into 3D human motion in three trained stages: a **snippet
# autoencoder** (4 frames → one code), **text2length** (how many snippets), and a **temporal
# VAE** that writes the codes one step at a time, reading the caption's words through
# attention. The series:
#
# | notebook | what you build |
# |---|---|
# | [01 motion representation](01_motion_representation.ipynb) | the skeleton, forward kinematics, the 263-d features slice by slice, the round trip |
# | [02 the embedded corpus](02_embedded_corpus.ipynb) | how motions and captions are made, statistics, mirroring, the HumanML3D layout |
# | [03 text](03_text.ipynb) | tokens, POS tags, the motion-word lexicon, word vectors, caption tensors |
# | [04 the snippet autoencoder](04_snippet_autoencoder.ipynb) | the convolutional encoder/decoder, its codes and reconstructions |
# | [05 text2length](05_text2length.ipynb) | the length estimator, its distributions, sampling |
# | [06 the temporal VAE](06_temporal_vae.ipynb) | prior, posterior, generator, word attention, time-to-arrival, KL to a learned prior |
# | [07 training](07_training.ipynb) | curriculum, scheduled sampling, loss curves, what teacher forcing does |
# | [08 evaluation](08_evaluation.ipynb) | the evaluator, the five metrics from scratch, why real motions score below 1 |
# | [09 ablations](09_ablations.ipynb) | a grid of variants, Table 4 with intervals, the Bayesian comparison, the paper |
# | [10 generate and render](10_generate_and_render.ipynb) | free text to diverse motions, gallery, 3D render, BVH |

# %%
import tempfile
from pathlib import Path

import numpy as np
from IPython.core.pylabtools import select_figure_formats
from IPython.display import Image, display
from matplotlib.figure import Figure

from t2mlab.config import NOTEBOOK_SMOKE_EVAL_OVERRIDES, NOTEBOOK_SMOKE_OVERRIDES, config_hash, preset
from t2mlab.data import HumanML3DFolder
from t2mlab.eval.evaluator import train_evaluator
from t2mlab.eval.protocol import evaluate
from t2mlab.generate import generate
from t2mlab.paths import cache_dir, embedded_corpus
from t2mlab.train import read_losses, train_run
from t2mlab.viz.plots import plot_loss_curves
from t2mlab.viz.raster import filmstrip
from t2mlab.viz.render3d import opengl_status, render_motion

select_figure_formats(get_ipython(), {"png"})  # show matplotlib Figures inline (no pyplot, any backend)

# %%
import os
SMOKE = os.environ.get("T2MLAB_SMOKE") == "1"   # the tests set this; same code, smaller numbers
PRESET = "smoke" if SMOKE else "lab"
MOTIONS = 60 if SMOKE else None                 # None = the default corpus size (generated once: about 40 s)
# smoke: a tiny model trained for seconds (the same settings as 07, 08 and 10, so they reuse it);
# lab: the preset on a 2-core CPU: about 10 minutes of training (one run shared with 06, 07, 08 and 10),
# about 10 minutes for the evaluator the first time (then cached) and 5 for 20 replications
# (measured: 6 minutes for the whole notebook with the run and the evaluator cached). The times in this
# series are from the project's 2-core Intel Xeon; a 2-core AMD EPYC (Zen 2) takes about 2-3x as long.
OVERRIDES = list(NOTEBOOK_SMOKE_OVERRIDES) if SMOKE else []
EVAL_OVERRIDES = list(NOTEBOOK_SMOKE_EVAL_OVERRIDES) if SMOKE else []
TEXT = "a person jumps forward and then waves with both hands"

# %% [markdown]
# ## 1. A corpus
#
# t2mlab ships a procedural corpus in the HumanML3D layout (`new_joint_vecs/*.npy`,
# `texts/*.txt`, splits, `Mean.npy`/`Std.npy`): motions composed of 29 action primitives,
# performed in different styles, each with three captions from a grammar
# ([02](02_embedded_corpus.ipynb)). The real HumanML3D works the same way: point `DATA` at it.

# %%
DATA = embedded_corpus(MOTIONS)                 # cached; the default size takes about 40 s the first time
folder = HumanML3DFolder(DATA)
ids = folder.ids()
lengths = np.array([folder.num_frames(i) for i in ids])
print(f"{len(ids)} clips ({', '.join(f'{s}: {len(folder.split_ids(s))}' for s in ('train', 'val', 'test'))}), "
      f"{folder.dim}-d features at {folder.fps:.0f} fps, {lengths.min()}-{lengths.max()} frames")
for caption in folder.captions(ids[0]):
    print("  ", caption.text)
assert folder.dim == 263 and len(folder.captions(ids[0])) >= 1

# %% [markdown]
# ## 2. Train a tiny model
#
# `train_run` trains the three stages in the official order into a run folder
# ([04](04_snippet_autoencoder.ipynb), [05](05_text2length.ipynb), [07](07_training.ipynb)).
# It is resumable and reuses finished stages, so rerunning this cell is instant. The
# command line does the same: `python -m t2mlab train --data DIR --out RUN --preset lab`.
# Trained in smoke mode, the length stage warns that it cannot validate: the 60-clip corpus has 6
# validation captions, fewer than one of its batches of 32, so it trains without validation
# losses (the default corpus has hundreds). The VAE's loss is `rec_mot + rec_code + λ_KL kl`
# (Eq. 6). Its validation loss can sit below the training loss: validation divides its sum
# by the number of batches + 1, as the official code does (with smoke mode's single
# validation batch that halves it; with many batches it hardly matters).

# %%
cfg = preset(PRESET, OVERRIDES)
RUN = cache_dir() / "notebook_runs" / f"series_{PRESET}_{config_hash(cfg)[:10]}"
summaries = train_run(cfg, DATA, RUN, progress=not SMOKE)
for stage, s in summaries.items():
    how = "reused" if s.get("reused") else f"{s.get('steps')} steps, {s.get('seconds', 0):.1f} s"
    print(f"{stage:12s} {how}")
assert all((RUN / stage / "DONE").is_file() for stage in ("autoencoder", "length", "vae"))
plot_loss_curves(read_losses(RUN / "vae" / "losses.csv"), columns=["loss", "rec_mot", "rec_code", "kl"], group="split",
                 logy=True)

# %% [markdown]
# ## 3. Generate from free text
#
# Three motions of one caption: each gets its own length from text2length and its own noise
# from the VAE's prior ([06](06_temporal_vae.ipynb), [10](10_generate_and_render.ipynb)).
# Smoke models have trained for seconds, so expect nearly static poses; the `lab` run moves.

# %%
gen = generate(RUN, TEXT, n=3, seed=0)
print(f"{TEXT!r} -> {len(gen)} motions of {gen.lengths.tolist()} frames")
assert all(j.shape == (T, 22, 3) for j, T in zip(gen.joints, gen.lengths))

# %% [markdown]
# ## 4. Render
#
# Keyframes as a filmstrip (pure numpy, always available), and a 3D frame off-screen with
# PyVista when OpenGL is there (smoke mode uses the faster numpy raster renderer;
# `render_motion` also writes GIF and MP4).

# %%
strip = filmstrip(gen.joints, n_keyframes=5, captions=[f"{T} frames" for T in gen.lengths])
fig = Figure(figsize=(9, 9 * strip.shape[0] / strip.shape[1] + 0.3), layout="constrained")
ax = fig.add_subplot(1, 1, 1)
ax.imshow(strip)
ax.axis("off")
ax.set_title(TEXT, fontsize=10)
fig

# %%
gl_ok, _ = opengl_status()
out = Path(tempfile.mkdtemp(prefix="t2mlab-00-")) / "sample.png"
info = render_motion(gen.joints[0], out, caption="sample 0", renderer="pyvista" if gl_ok and not SMOKE else "raster",
                     window_size=(480, 360))
display(Image(filename=info["path"]))

# %% [markdown]
# ## 5. Evaluate
#
# The paper's metrics live in the space of a separately trained text-motion **evaluator**
# ([08](08_evaluation.ipynb)): R-precision (is the caption's motion among the nearest 1, 2, 3
# of a pool?), FID, MultiModal distance, Diversity and MultiModality, as mean ± 95% interval
# over replications. Smoke mode: 2 replications with small pools on an 18-clip test split
# (numbers mean nothing); the paper uses 20 replications and pools of 32.
# [09](09_ablations.ipynb) runs this for every ablation of Table 4.

# %%
ev = train_evaluator(preset(PRESET, EVAL_OVERRIDES), DATA, cache_dir() / "evaluators", progress=not SMOKE)
n_test = len(folder.split_ids("test"))
pool = 32 if n_test >= 64 else 8
result = evaluate(RUN, DATA, ev, replications=2 if SMOKE else 20, batch_size=pool,
                  mm_num_samples=min(100, n_test), mm_num_repeats=6 if SMOKE else 30, mm_times=3 if SMOKE else 10,
                  diversity_times=min(300, n_test // pool * pool - 1), progress=not SMOKE)
print(result.table())
assert {r["variant"] for r in result.summary} == {"real motions", RUN.name}

# %% [markdown]
# ## Summary
#
# * Corpus → `train_run` (three stages, resumable) → `generate` (free text, sampled lengths,
#   prior noise) → `filmstrip` / `render_motion` → `evaluate` (the paper's five metrics with
#   95% intervals), all with the library in a few cells.
# * Every step has a notebook that builds it from scratch and checks it against the library
#   (table above).
#
# ## Exercises
#
# 1. Rerun without `T2MLAB_SMOKE` (the `lab` preset; about 25 minutes from scratch) and compare the
#    filmstrip and the R-precision with the smoke run's.
# 2. Add `"vae.attention=false"` to `OVERRIDES` (the "w/o Att" ablation): a new run folder is
#    trained (its config hash changes), all three stages of it, although the autoencoder and the
#    length estimator do not depend on attention. Which stages would the ablation runner share
#    between the two ([09 ablations](09_ablations.ipynb), `make_plan`)?
# 3. Give `generate` a fixed `length=80` and 5 samples: what still differs between them?
# 4. Read `RUN/config.json` and `RUN/provenance.json`: what would you need to rebuild this run?
