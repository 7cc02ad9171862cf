# %% [markdown]
# # 10 Generate and render: free text to several diverse motions, a gallery, a 3D render and BVH
# We turn a caption of our own into several motions with a trained run, look at how they differ (lengths, poses, attention), draw them as filmstrips and a 3D render, and export one as BVH for Blender or any animation tool.

# %% [markdown]
# Generation is the last step of the pipeline ([05](05_text2length.ipynb) and
# [06](06_temporal_vae.ipynb)): the caption is tokenised with the run's tagger and encoded
# with its word vectors; text2length gives a distribution over lengths and one is **sampled**
# per motion; the temporal VAE runs that many steps from its learned prior, each step drawing
# a new z; the snippet decoder turns the codes into frames, and `features_to_joints` into 3D
# joints. Two sources of diversity, then: the sampled length and the prior's noise. A seed
# fixes both.

# %%
import tempfile
from pathlib import Path

import numpy as np
from IPython.core.pylabtools import select_figure_formats
from IPython.display import Image, display
from matplotlib.figure import Figure

from t2mlab.config import NOTEBOOK_SMOKE_OVERRIDES, config_hash, preset
from t2mlab.data import HumanML3DFolder
from t2mlab.errors import T2MLabError
from t2mlab.generate import generate, load_run, save_generation
from t2mlab.paths import cache_dir, embedded_corpus
from t2mlab.skeleton import bone_lengths, get_skeleton
from t2mlab.text import describe_unknown
from t2mlab.train import train_run
from t2mlab.viz.bvh import bvh_to_joints, write_bvh
from t2mlab.viz.plots import plot_length_distribution, plot_word_attention
from t2mlab.viz.raster import filmstrip
from t2mlab.viz.render3d import opengl_status, render_motion, show_motion

select_figure_formats(get_ipython(), {"png"})  # show matplotlib Figures inline (no pyplot, any backend)

# %%
import os
SMOKE = os.environ.get("T2MLAB_SMOKE") == "1"   # the tests set this; same code, smaller numbers
PRESET = "smoke" if SMOKE else "lab"
MOTIONS = 60 if SMOKE else None                 # None = the default corpus size (generated once: about 40 s)
# the run of 07_training (same settings, so the folder is reused; trained here if missing:
# seconds in smoke mode, about 10 minutes with the lab preset on the project's 2-core Intel Xeon; its
# 2-core AMD EPYC (Zen 2) takes about 2-3x as long). Smoke models train for seconds:
# expect nearly static, barely text-dependent poses; the lab run gives recognisable motions.
OVERRIDES = list(NOTEBOOK_SMOKE_OVERRIDES) if SMOKE else []
TEXT = "a person walks forward, then turns around and waves with the right hand"
N = 4                                           # motions of the caption

# %%
cfg = preset(PRESET, OVERRIDES)
DATA = embedded_corpus(MOTIONS)
RUN = cache_dir() / "notebook_runs" / f"series_{PRESET}_{config_hash(cfg)[:10]}"
train_run(cfg, DATA, RUN, progress=not SMOKE)
run = load_run(RUN)                             # cached: later calls of generate reuse the loaded models
print(f"run {RUN.name}: VAE with {run.cfg.vae.dec_hidden}-unit generator, length estimator: {run.estimator is not None}")

# %% [markdown]
# ## 1. One caption, several motions
#
# `generate(run, text, n, length=None, seed)` returns a `Generation`: per motion the
# de-normalised features (T, D), joints (T, J, 3), its attention (L, S), plus the lengths and
# the estimator's distribution.

# %%
gen = generate(RUN, TEXT, n=N, seed=0)
print(f"{len(gen)} motions of {gen.lengths.tolist()} frames; tokens: {' '.join(gen.tokens)}")
if gen.unknown_words:  # vocabulary forms (lemmas of nouns and verbs); unknown_as_written as you typed them
    print("not in the run's vocabulary (encoded as unk):", describe_unknown(gen.unknown_words, gen.unknown_as_written))
assert len(gen) == N and all(j.shape == (T, 22, 3) for j, T in zip(gen.joints, gen.lengths))
again = generate(RUN, TEXT, n=N, seed=0)
assert all(np.array_equal(a, b) for a, b in zip(gen.joints, again.joints))    # a seed reproduces them
other = generate(RUN, TEXT, n=N, seed=1)
print("another seed gives other lengths:", other.lengths.tolist())

# %% [markdown]
# **How different are they?** Pairwise mean joint distance (after aligning the common
# frames); the diagonal is 0. Diversity between samples of one text is what the
# MultiModality metric of [08](08_evaluation.ipynb) measures in the evaluator's space.

# %%
def mean_joint_distance(a, b):
    T = min(len(a), len(b))
    return float(np.linalg.norm(a[:T] - b[:T], axis=-1).mean())


pairwise = np.array([[mean_joint_distance(a, b) for b in gen.joints] for a in gen.joints])   # (N, N) metres
print(np.round(pairwise, 3))
assert np.allclose(np.diag(pairwise), 0) and (pairwise[~np.eye(N, dtype=bool)] > 0).all()

# %% [markdown]
# ## 2. The length distribution for the caption
#
# The bars are text2length's p(length | caption); the orange step is the lengths of the
# training clips. Draws under 10 snippets (40 frames) are redrawn, at most twice.

# %%
folder = HumanML3DFolder(DATA)
train_lengths = np.array([folder.num_frames(i) for i in folder.split_ids("train")])
plot_length_distribution(gen.length_probs, train_lengths, caption=TEXT, unit_length=cfg.data.unit_length)

# %% [markdown]
# A fixed length (frames, 40–196, rounded down to a multiple of 4) skips the estimator; a
# user mistake gets a one-sentence error:

# %%
fixed = generate(RUN, TEXT, n=2, length=120, seed=0)
print("fixed length:", fixed.lengths.tolist())
try:
    generate(RUN, TEXT, n=2, length=500)
except T2MLabError as err:
    print("T2MLabError:", err)
assert (fixed.lengths == 120).all()

# %% [markdown]
# ## 3. A gallery
#
# `filmstrip` draws keyframes of each motion in a row (the paper's Figs. 4 and 6), with one
# zoom for all rows so sizes compare; the grey line on the floor is the root's path.

# %%
strip = filmstrip(gen.joints, n_keyframes=6, captions=[f"sample {k}: {T} frames" for k, T in enumerate(gen.lengths)])
fig = Figure(figsize=(10, 10 * strip.shape[0] / strip.shape[1] + 0.3), layout="constrained")
ax = fig.add_subplot(1, 1, 1)
ax.imshow(strip)
ax.axis("off")
ax.set_title(TEXT, fontsize=10)
assert strip.ndim == 3 and strip.shape[2] == 3
fig

# %% [markdown]
# Where each step looked in the caption (Eq. 4; one column per snippet):

# %%
words = ["sos"] + [t.split("/")[0] for t in gen.tokens] + ["eos"]
plot_word_attention(gen.attention[0], words[: gen.attention[0].shape[0]], caption=f"sample 0 ({gen.lengths[0]} frames)")

# %% [markdown]
# ## 4. A 3D render
#
# `render_motion` writes a PNG (one frame), GIF or MP4 off-screen with PyVista, or with the
# pure-numpy raster renderer (`renderer="raster"`, no OpenGL needed). `show_motion` shows a
# PyVista scene in the notebook: a frame slider when the interactive backend is installed, a
# static picture otherwise (and when the tests execute the notebook).

# %%
OUT = Path(tempfile.mkdtemp(prefix="t2mlab-10-"))
gl_ok, why = opengl_status()
renderer = "pyvista" if gl_ok else "raster"
info = render_motion(gen.joints[:2], OUT / "two_samples.png", caption=["sample 0", "sample 1"], renderer=renderer,
                     window_size=(800, 400))
print(f"{renderer}: {info['path']} ({info['seconds']:.1f} s)" + ("" if gl_ok else f"; no OpenGL: {why}"))
display(Image(filename=info["path"]))

# %%
if gl_ok and not SMOKE:
    show_motion(gen.joints[0], TEXT, frame=int(gen.lengths[0]) // 2)   # interactive when trame is installed
else:
    print("show_motion skipped in smoke mode (or without OpenGL); the PNG above is the same scene")

# %% [markdown]
# ## 5. Files: arrays and BVH
#
# `save_generation` writes the joints, features, lengths and attention as `.npy` and the
# text, tokens and seed as JSON (the CLI `python -m t2mlab generate` does the same).
# `write_bvh` writes a BVH file on the HumanML3D skeleton: from features it uses the 6D joint
# rotations of the 263-d vector ([01](01_motion_representation.ipynb)); from joints it solves
# the rotations by inverse kinematics. Reading it back and running forward kinematics gives
# the joints again, exactly for a real clip:

# %%
paths = save_generation(gen, OUT / "walk_turn_wave")
print({k: Path(v).name for k, v in paths.items()})
real_id = folder.split_ids("train")[0]                        # first, a real clip of the corpus
real = folder.joints(real_id)                                 # (T, J, 3)
write_bvh(real, OUT / "real.bvh", source="ik")
real_error = np.linalg.norm(bvh_to_joints(OUT / "real.bvh") - real, axis=-1).max()
print(f"real clip {real_id}: BVH round-trip error {real_error * 1000:.4f} mm")
assert real_error < 1e-4

# %% [markdown]
# A BVH file has **fixed** bone lengths and rigid joints. Joints decoded from a generated
# motion keep neither exactly (the network predicts every joint position separately), so a
# generated motion's round trip measures how far it is from a rigid skeleton, not an export
# error. Three things add up: its bones differ from the skeleton's **target** lengths, which
# the export uses by default (`offsets="target"`); they change a little from frame to frame;
# and the pelvis and the chest, each with three child bones, deform, while the export fits
# them as rigid bodies (`residual_m`). `offsets="mean"` (the clip's own mean bone lengths)
# removes the first part; what is left, the bones' change over frames and the deforming
# pelvis and chest, is what a BVH's rigid bones cannot follow. (`multi_child="exact"` adds 6
# zero-length helper joints so that the pelvis's and chest's child bones point exactly where
# the generated ones do. It removes the rigid-fit part, not the bones' change over frames,
# so on a generated motion it need not lower the error; exercise 6.)

# %%
bvh = write_bvh(gen.joints[0], OUT / "sample0.bvh", source="ik")
error = np.linalg.norm(bvh_to_joints(OUT / "sample0.bvh") - gen.joints[0], axis=-1).max()
bones = bone_lengths(gen.joints[0])[:, 1:]                     # (T, J-1) metres, every bone but the root's
target = np.linalg.norm(get_skeleton("t2m").tgt_offsets[1:], axis=-1)   # (J-1,) the skeleton's bone lengths
print(f"{Path(bvh['path']).name}: {bvh['frames']} frames; largest joint error after the round trip {error * 100:.1f} cm")
print(f"  mean bone length - target: up to {np.abs(bones.mean(0) - target).max() * 100:.1f} cm; "
      f"change over frames: up to {bones.std(0).max() * 100:.1f} cm (std); rigid pelvis/chest fit: "
      f"{bvh['residual_m'] * 100:.1f} cm (residual_m)")
write_bvh(gen.joints[0], OUT / "sample0_mean.bvh", source="ik", offsets="mean")
error_mean = np.linalg.norm(bvh_to_joints(OUT / "sample0_mean.bvh") - gen.joints[0], axis=-1).max()
print(f"  with offsets='mean': largest joint error {error_mean * 100:.1f} cm")
assert bvh["frames"] == gen.lengths[0]
print("\n".join((OUT / "sample0.bvh").read_text().splitlines()[:5]))

# %% [markdown]
# ## Summary
#
# * `generate(run, text, n, length, seed)` samples n motions of free text: lengths from
#   text2length (or fixed), codes from the VAE's prior, frames from the snippet decoder;
#   a seed reproduces them, another seed gives other lengths and motions.
# * The gallery (`filmstrip`), the attention heatmap, the length distribution and a 3D render
#   (`render_motion` / `show_motion`) show what was generated.
# * `save_generation` and `write_bvh` export arrays and a BVH; a real clip round-trips exactly,
#   a generated one up to how far it is from a rigid skeleton (its bone lengths against the
#   target's, their change over frames, a deforming pelvis and chest); `offsets="mean"`
#   removes the first; `multi_child="exact"` removes the last only (exact for constant bone
#   lengths), which need not lower a generated motion's error.
#
# ## Exercises
#
# 1. Write your own caption with a word the corpus never uses: what does `gen.unknown_words`
#    say, and does the motion change if you replace that word by `unk`?
# 2. Generate 16 samples and plot a histogram of `gen.lengths` over the length distribution:
#    how often is a short draw resampled?
# 3. Render a GIF (`render_motion(gen.joints, OUT / "all.gif")`) and open it.
# 4. Train the `lab` run (run without `T2MLAB_SMOKE`) and compare the gallery: do "walks"
#    and "waves" appear where the attention heatmap says they are looked at?
# 5. Export from features instead (`write_bvh(gen.features[0], ..., source="rot6d")`) and
#    compare the round-trip error with the IK export.
# 6. `multi_child="exact"` makes every bone of the file, the pelvis's and chest's three child
#    bones included, point exactly along the generated bone, but still at the file's fixed
#    length. Export `gen.joints[0]` with `offsets="mean"` twice, `multi_child="rigid"` and
#    `"exact"`, read both back (`back = bvh_to_joints(...)`) and print the mean error per
#    joint, `np.linalg.norm(back - gen.joints[0], axis=-1).mean(0)`, next to
#    `get_skeleton("t2m").joint_names`: where is "exact" better, where worse (look at the
#    hips and at the legs below them)? Then export the joints read back from the "exact" file
#    (same bone directions, constant lengths) again in both modes: "exact" now round-trips to
#    float precision, "rigid" still leaves the pelvis/chest residual. Which of the two sources
#    dominates the generated motion's error? Hint for the legs: correlate, over frames, the
#    length of a hip bone (pelvis to hip) with that of the thigh below it (`bone_lengths`,
#    `np.corrcoef`); why does a rigid pelvis that does not follow the generated hip joint
#    leave the knee nearer where it was generated?
