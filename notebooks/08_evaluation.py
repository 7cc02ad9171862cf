# %% [markdown]
# # 08 Evaluation: the evaluator, the five metrics from scratch, and why real motions score below 1
# We train T2M's text-motion evaluator, rebuild R-precision, MultiModal distance, FID, Diversity and MultiModality from their definitions, check each against `t2mlab.eval.metrics` on the same embeddings, run the replicated protocol, and look at why even real motions miss in a pool of 32.

# %% [markdown]
# T2M's numbers (paper Sec. 5.1.1, Tables 2-4) are not measured on poses but on the
# embeddings of a separate **evaluator**: a text encoder and a motion encoder trained
# contrastively so that a caption lands near its motion. Every metric is a distance in that
# space. The evaluator is a measuring instrument: trained once per dataset and shared by all
# models (`train_evaluator` caches it by data fingerprint and config).

# %%
import numpy as np
import torch
from IPython.core.pylabtools import select_figure_formats
from IPython.display import display
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from t2mlab.config import NOTEBOOK_SMOKE_EVAL_OVERRIDES, NOTEBOOK_SMOKE_OVERRIDES, config_hash, preset
from t2mlab.data import HumanML3DFolder
from t2mlab.data.items import build_items
from t2mlab.eval import metrics as M
from t2mlab.eval.evaluator import train_evaluator, vectors_sha256
from t2mlab.eval.protocol import embed_generated, evaluate
from t2mlab.generate import MotionGenerator
from t2mlab.paths import cache_dir, embedded_corpus
from t2mlab.train import collate, read_losses, text_datasets, train_run
from t2mlab.viz.plots import plot_metric_bars

select_figure_formats(get_ipython(), {"png"})  # show matplotlib Figures inline (no pyplot, any backend)

# %%
import os
SMOKE = os.environ.get("T2MLAB_SMOKE") == "1"   # the tests set this; same code, smaller numbers
PRESET = "smoke" if SMOKE else "lab"
MOTIONS = 60 if SMOKE else None                 # None = the default corpus size (generated once: about 40 s)
# the evaluator: smoke trains it for 50 steps at a 10x step size (seconds); lab uses the preset (2400 steps,
# about 10 minutes the first time; cached afterwards). The generator is the run of 07_training (same settings: reused).
# Times: the project's 2-core Intel Xeon; its 2-core AMD EPYC (Zen 2) takes about 2-3x as long.
EVAL_OVERRIDES = list(NOTEBOOK_SMOKE_EVAL_OVERRIDES) if SMOKE else []
RUN_OVERRIDES = list(NOTEBOOK_SMOKE_OVERRIDES) if SMOKE else []
REPLICATIONS = 3 if SMOKE else 20               # the paper reports 20; lab: about 15 s per replication

# %% [markdown]
# ## 1. Train the evaluator
#
# Official `text_mot_match`: a BiGRU over word vectors + POS one-hots, and a BiGRU over the
# snippet codes of a frozen movement encoder, both ending in a co-embedding of size H; the
# Hadsell contrastive loss pulls matched pairs together and pushes a shifted (mismatched)
# pair at least margin 10 apart: `mean(d_pos²) + mean(max(0, 10 − d_neg)²)`. The loss is in
# squared distance units, so a val loss near 50 (smoke) means matched and mismatched pairs
# are both about 5 apart (5² + (10 − 5)²): the evaluator has hardly begun to separate them.

# %%
eval_cfg = preset(PRESET, EVAL_OVERRIDES)
DATA = embedded_corpus(MOTIONS)
folder = HumanML3DFolder(DATA)
ev = train_evaluator(eval_cfg, DATA, cache_dir() / "evaluators", progress=not SMOKE)
log = ev.info.get("train_log", {})
best = log.get("best_val_loss")
print(f"evaluator {ev.checksum[:12]} ({ev.source}), co-embedding H = {ev.coemb}; "
      f"best val loss {'?' if best is None else f'{best:.2f}'} at step {log.get('best_step')} "
      f"(the checkpoint kept, as the official finest.tar)")
assert ev.coemb == eval_cfg.evaluator.coemb

# %% [markdown]
# ## 2. Embeddings of real motions
#
# The protocol draws, per item, a random caption and a random crop rounded to whole snippets
# (official `Text2MotionDatasetV2`), motions zero-padded to 196 frames. The smoke corpus's
# test split is small (18 clips; a pool needs 32 pairs), so the metric checks below use the
# split with enough items: in smoke mode the train split, which the evaluator was trained on
# (its numbers there flatter it); with `lab` the test split.

# %%
d = eval_cfg.data
items = {s: build_items(folder, s, min_len=d.min_motion_len, max_len=d.max_motion_len, unit_length=d.unit_length)
         for s in ("train", "test")}
SPLIT = "test" if len(items["test"]) >= 3 * M.POOL_SIZE else "train"
ds = text_datasets(folder, {SPLIT: items[SPLIT]}, ev.vectors, ev.mean, ev.std, eval_cfg, kind="eval", seed=0)[SPLIT]


def embed_pass(epoch):
    """One pass over the split: random captions and crops of this epoch -> (text, motion) embeddings."""
    ds.set_epoch(epoch)
    batch = collate([ds[i] for i in range(len(ds))])           # sorted by caption length, longest first
    # batch: word_emb (N, L, E), pos_onehot (N, L, P), cap_len (N,), motion (N, 196, D), m_len (N,) frames
    text_emb = ev.embed_texts(batch["word_emb"], batch["pos_onehot"], batch["cap_len"])   # (N, H)
    motion_emb = ev.embed_motions(batch["motion"], batch["m_len"])                       # (N, H)
    return text_emb, motion_emb, batch


text_emb, motion_emb, batch = embed_pass(0)
N, H = text_emb.shape
print(f"{SPLIT} split: {N} pairs, embeddings {text_emb.shape}")
assert motion_emb.shape == (N, H) and np.isfinite(text_emb).all()

# %% [markdown]
# ## 3. The metrics from scratch
#
# **Distances.** Plain Euclidean distances between raw (not normalised) embeddings.

# %%
def my_distances(a, b):
    out = np.zeros((len(a), len(b)))
    for i in range(len(a)):
        for j in range(len(b)):
            out[i, j] = np.sqrt(((a[i] - b[j]) ** 2).sum())
    return out


np.testing.assert_allclose(my_distances(text_emb[:40], motion_emb[:40]),
                           M.euclidean_distance_matrix(text_emb[:40], motion_emb[:40]), rtol=1e-6, atol=1e-6)

# %% [markdown]
# **R-precision** (top 1, 2, 3). Shuffle the pairs, cut pools of 32 (the last partial pool is
# dropped). In each pool, for each text rank the 32 motions by distance; a hit at k when its
# own motion is among the k nearest. **MultiModal distance**: the mean distance between each
# text and its own motion, over the same pools.

# %%
def my_matching(text, motion, pool=M.POOL_SIZE, seed=0):
    order = np.random.default_rng(seed).permutation(len(text))   # the same shuffle as the library
    n_pools = len(text) // pool
    hits, own = np.zeros(3), []
    for p in range(n_pools):
        idx = order[p * pool : (p + 1) * pool]
        dist = my_distances(text[idx], motion[idx])              # (32, 32) rows: texts, columns: motions
        for i in range(pool):
            rank = int((dist[i] < dist[i, i]).sum())             # motions strictly closer than its own
            hits += rank < np.arange(1, 4)                       # hit at k = 1, 2, 3
            own.append(dist[i, i])
    return hits / (n_pools * pool), float(np.mean(own))


mine_top, mine_mm = my_matching(text_emb, motion_emb)
lib_top, lib_mm = M.matching_metrics_pooled(text_emb, motion_emb, M.POOL_SIZE, 3, rng=0)
np.testing.assert_allclose(mine_top, lib_top)
np.testing.assert_allclose(mine_mm, lib_mm, rtol=1e-6)
print(f"real motions: R-precision top-1/2/3 = {np.round(lib_top, 3)}, MultiModal distance {lib_mm:.3f}; "
      f"chance top-1 = {1 / M.POOL_SIZE:.3f}")

# %% [markdown]
# **FID**: fit a Gaussian to each set of motion embeddings and take the Fréchet distance
#
# $$\lVert\mu_1-\mu_2\rVert^2 + \mathrm{Tr}\,\Sigma_1 + \mathrm{Tr}\,\Sigma_2 - 2\,\mathrm{Tr}\left(\Sigma_1^{1/2}\Sigma_2\Sigma_1^{1/2}\right)^{1/2}$$
#
# written with eigen-decompositions (the library follows the official `sqrtm(Σ1 Σ2)`; the two
# traces are equal). The protocol measures every FID against a **second** pass over the real
# motions (other captions, other crops), so real-vs-real is a little above 0.

# %%
def my_fid(a, b):
    mu1, mu2 = a.mean(0), b.mean(0)
    s1, s2 = np.cov(a, rowvar=False), np.cov(b, rowvar=False)    # unbiased, as official
    w, V = np.linalg.eigh(s1)
    s1_half = V @ np.diag(np.sqrt(np.clip(w, 0, None))) @ V.T    # symmetric square root of Sigma_1
    inner = np.linalg.eigvalsh(s1_half @ s2 @ s1_half)
    return float(((mu1 - mu2) ** 2).sum() + np.trace(s1) + np.trace(s2) - 2 * np.sqrt(np.clip(inner, 0, None)).sum())


_, motion_emb2, _ = embed_pass(1)                              # the second real pass
lib_fid = M.frechet_distance(*M.activation_statistics(motion_emb), *M.activation_statistics(motion_emb2))
np.testing.assert_allclose(my_fid(motion_emb, motion_emb2), lib_fid, rtol=1e-4, atol=1e-6)
print(f"FID real vs real (second pass) = {lib_fid:.4f}")

# %% [markdown]
# **Diversity**: the mean distance between two random index sets of motions (300 in the
# protocol; two independent draws, so a pair can be (i, i)). **MultiModality**: the same
# within the motions generated for *one* text (30 per text, 10 pairs, 100 texts), which needs
# a generator: the run of [07 training](07_training.ipynb) (reused if 07 has run; trained here
# if missing: seconds in smoke mode, about 10 minutes with the `lab` preset).

# %%
def my_diversity(emb, times, seed):
    rng = np.random.default_rng(seed)
    first = rng.choice(len(emb), times, replace=False)
    second = rng.choice(len(emb), times, replace=False)
    return float(np.mean([np.linalg.norm(emb[i] - emb[j]) for i, j in zip(first, second)]))


times = min(M.DIVERSITY_TIMES, N - 1)
np.testing.assert_allclose(my_diversity(motion_emb, times, 5), M.diversity(motion_emb, times, rng=5), rtol=1e-6)
print(f"Diversity of real motions ({times} pairs) = {M.diversity(motion_emb, times, rng=5):.3f}")

# %% [markdown]
# The generated embeddings come from the protocol's own `embed_generated`, the function
# `evaluate` calls (below): it generates every row's motion (batched by length), zero-pads it
# to 196 frames, re-expresses it in the evaluator's normalisation when the run was normalised
# otherwise, and embeds it. Here each text is repeated K times, with a length drawn from
# text2length for each sample.

# %%
run_cfg = preset(PRESET, RUN_OVERRIDES)
RUN = cache_dir() / "notebook_runs" / f"series_{PRESET}_{config_hash(run_cfg)[:10]}"
train_run(run_cfg, DATA, RUN, progress=not SMOKE)
gen = MotionGenerator.from_run(RUN)                            # the run as the protocol sees it
assert vectors_sha256(gen.vectors) == vectors_sha256(ev.vectors)   # same word vectors: the batch's caption tensors fit
K, MM_TIMES = (12, 5) if SMOKE else (30, 10)
first_row = {}
for i, caption in enumerate(batch["caption"]):
    first_row.setdefault(caption, i)
rows = np.array(list(first_row.values())[: 8 if SMOKE else 100])   # one row per distinct caption
texts = [batch["caption"][i] for i in rows]
rep = np.repeat(rows, K)                                       # (texts * K,) each text K times
word_emb, pos_onehot, cap_len = (np.asarray(batch[k])[rep] for k in ("word_emb", "pos_onehot", "cap_len"))
tg = torch.Generator().manual_seed(0)
m_len = gen.sample_lengths(word_emb, pos_onehot, cap_len, tg)   # (texts * K,) frames, from text2length
emb, converted = embed_generated(gen, ev, word_emb, pos_onehot, cap_len, m_len, tg)   # (texts * K, H)
assert not converted                                           # run and evaluator share data statistics here
mm_emb = emb.reshape(len(rows), K, -1)                         # (texts, K, H)


def my_multimodality(emb, times, seed):
    rng = np.random.default_rng(seed)
    first = rng.choice(emb.shape[1], times, replace=False)     # one pair of index sets for all texts
    second = rng.choice(emb.shape[1], times, replace=False)
    return float(np.mean([[np.linalg.norm(e[i] - e[j]) for i, j in zip(first, second)] for e in emb]))


np.testing.assert_allclose(my_multimodality(mm_emb, MM_TIMES, 3), M.multimodality(mm_emb, MM_TIMES, rng=3), rtol=1e-6)
print(f"MultiModality of the run over {len(texts)} texts x {K} samples = {M.multimodality(mm_emb, MM_TIMES, rng=3):.3f}")

# %% [markdown]
# All five from-scratch versions agree with `t2mlab.eval.metrics`. A picture of the space:
# the distance matrix of one pool (rows texts, columns motions); a good evaluator makes the
# diagonal dark.

# %%
pool_idx = np.random.default_rng(0).permutation(N)[: M.POOL_SIZE]
dist = M.euclidean_distance_matrix(text_emb[pool_idx], motion_emb[pool_idx])   # (32, 32)
fig = Figure(figsize=(10, 3.8), layout="constrained")
ax = fig.add_subplot(1, 2, 1)
im = ax.imshow(dist, cmap="magma", interpolation="nearest")
ax.set_xlabel("motion in the pool")
ax.set_ylabel("text in the pool")
ax.set_title("distances in one pool of 32")
fig.colorbar(im, ax=ax)
fig.axes[-1].set_ylabel("Euclidean distance")                 # the colour bar
ax = fig.add_subplot(1, 2, 2)
ranks = (dist < np.diag(dist)[:, None]).sum(1)                 # rank of each text's own motion (0 = best)
ax.hist(ranks, bins=np.arange(M.POOL_SIZE + 1) - 0.5, color="#4c72b0")
ax.set_xlabel("rank of the matched motion (0 = nearest)")
ax.set_ylabel("texts")
ax.yaxis.set_major_locator(MaxNLocator(integer=True))
ax.set_title("where the right motion lands")
fig

# %% [markdown]
# ## 4. Why real motions score below 1
#
# Even the real motion of a caption is not always the nearest in its pool. Part of that is
# the evaluator's error (in smoke mode it has trained for seconds and is close to chance, so
# most misses are its error; often one "hub" motion is nearest to many texts). But part is
# the data: a pool of 32 can hold **near-duplicates**, two clips whose captions describe the
# same actions and whose motions are alike ("a person jogs forward, then turns left" and
# "someone trots ahead and turns"). Then the "wrong" motion is as right as the matched one,
# and R-precision counts a miss. HumanML3D has many such pairs; the embedded corpus, built
# from a caption grammar over 29 motion primitives (and mirrored copies), has them too.
#
# A data-only measure: call two clips near-duplicates when their captions use the same set of
# verbs. Even an evaluator that understood every caption perfectly, but could not tell
# near-duplicates apart, would pick the right one of the tied clips only by chance:
# its top-1 is at most the mean of 1 / (1 + near-duplicates in the pool). The rule is crude:
# it ignores directions, body parts and repetitions, so it also pairs captions that say more
# than their twin (the printed pair may show one), and it misses paraphrases with other verbs
# ("jogs" and "trots").

# %%
captions = [str(c) for c in batch["caption"]]
verb_sets = [frozenset(t.split("/")[0] for t in tok.split("_") if t.endswith("/VERB")) for tok in batch["tokens"]]
rng = np.random.default_rng(0)
ceilings, example = [], None
for _ in range(200):                                           # 200 random pools of 32
    idx = rng.permutation(N)[: M.POOL_SIZE]
    for i in idx:
        twins = [j for j in idx if j != i and verb_sets[j] == verb_sets[i]]
        ceilings.append(1 / (1 + len(twins)))
        if twins and example is None and captions[twins[0]] != captions[i]:
            example = (i, twins[0])
print(f"texts with at least one near-duplicate in their pool: {np.mean(np.array(ceilings) < 1):.0%}; "
      f"top-1 ceiling of a caption-perfect evaluator: {np.mean(ceilings):.3f}")
if example is not None:
    i, j = example
    print(f"a near-duplicate pair (verbs {sorted(verb_sets[i])}):\n  {captions[i]!r}\n  {captions[j]!r}")
assert np.mean(ceilings) < 1.0

# %%
misses = [(i, j) for i, j in enumerate(dist.argmin(1)) if i != j]
hubs = np.bincount(dist.argmin(1), minlength=M.POOL_SIZE)
print(f"{len(misses)} of {M.POOL_SIZE} texts in the pool of section 3 miss at top-1; the most popular motion is "
      f"nearest to {hubs.max()} texts")
for i, j in misses[:2]:
    twin = verb_sets[pool_idx[i]] == verb_sets[pool_idx[j]]
    print(f"text {captions[pool_idx[i]]!r}\n   nearest motion's caption {captions[pool_idx[j]]!r}"
          f"{'  <- a near-duplicate' if twin else ''}")

# %% [markdown]
# So the "real motions" row of the paper's Table 2 (HumanML3D top-1 0.511, not 1.0) is the
# ceiling this metric can show, and a generated model is judged against it, not against 1. (The
# official code ranks motions for each text; `rank="texts"` in `t2mlab.eval.metrics` gives the
# paper's prose, texts for each motion; with hubs the two differ.)
#
# ## 5. The protocol
#
# `evaluate(run, data, evaluator)` does all of it per replication, as the official
# `final_evaluations.py`: a generation pass over the test split (lengths from text2length),
# the MultiModality set, two real passes, pools of 32, and `mean ± 1.96 std / sqrt(R)` over R
# replications (20 in the paper; population std, as the official code). We name the run "Ours"
# (`evaluate` takes a `{name: run}` dict; a bare run folder is named after the folder).
# Smoke mode: 3 replications with pools of 8 on an 18-clip test split, so the numbers mean
# little; lab: about 15 s per replication on the project's 2-core Intel Xeon (measured: 6
# minutes for the whole notebook with the run and the evaluator cached).

# %%
n_test = len(items["test"])
pool = M.POOL_SIZE if n_test >= 2 * M.POOL_SIZE else 8
result = evaluate({"Ours": RUN}, DATA, ev, replications=REPLICATIONS, batch_size=pool,
                  mm_num_samples=min(100, n_test), mm_num_repeats=K, mm_times=MM_TIMES,
                  diversity_times=min(M.DIVERSITY_TIMES, n_test // pool * pool - 1), progress=not SMOKE, seed=0)
print(result.table())
for model in ("real motions", "Ours"):
    per_rep = [round(r["value"], 4) for r in result.records if r["variant"] == model and r["metric"] == "top1"]
    print(f"{model} top-1 per replication: {per_rep}")
top1_real, ci_real = result.value("real motions", "top1")
assert 0 <= top1_real <= 1 and len({r["replication"] for r in result.records}) == REPLICATIONS

# %% [markdown]
# **Reading the smoke table.** Two pools of 8 hold 16 of the 18 test texts, so top-1 moves in
# steps of 1/16 = 0.0625 and chance is 1/8 = 0.125: the real motions hit exactly 2 of 16 in
# every replication (the per-replication values above), hence "± 0.000", an evaluator at
# chance, not a precise one. The real-vs-real FID (about 0.2) is far above section 3's 0.002
# because each Gaussian is now fitted to 16 embeddings instead of 96 (exercise 5). And the
# smoke generator's Diversity and MultiModality (below 0.1, against the real motions'
# Diversity of about 1.4) say that after a few dozen steps it makes nearly the same motion
# for every caption. With `lab` (20 replications on the 900-clip test split, pools of 32) the
# README (Evaluation) reports real motions top-1 0.566 ± 0.006 and the run's 0.255 ± 0.005.

# %%
# the library's bars (t2mlab.viz.plots): from zero, the metric's arrow in the y label, 95% intervals
plot_metric_bars(result.summary, metrics=["top1", "fid", "diversity"], reference=None)

# %% [markdown]
# ## Summary
#
# * The evaluator is trained once per dataset and cached; every metric lives in its
#   co-embedding space with raw Euclidean distances.
# * R-precision (pools of 32), MultiModal distance, FID (against a second real pass),
#   Diversity and MultiModality, each built from its definition, equal `t2mlab.eval.metrics`.
# * Real motions miss at top-1 partly because pools contain near-duplicates (same actions,
#   other words, or mirrored copies): even a caption-perfect evaluator has the printed ceiling.
# * `evaluate` runs R replications and reports mean ± 95% interval per metric.
#
# ## Exercises
#
# 1. Rank texts for each motion (`rank="texts"` in `M.r_precision_pooled`): is the real
#    motions' top-1 higher or lower, and why can the two differ?
# 2. `my_matching` counts only motions *strictly* closer than the text's own, so a tie is a
#    hit. Count a tie as a miss instead: `rank = int((dist[i] <= dist[i, i]).sum()) - 1` (the
#    `- 1` removes the own motion, which always ties with itself). The library breaks ties by
#    column index (`argsort(kind="stable")`): check that in `t2mlab/eval/metrics.py`. When could
#    the three rules give different numbers?
# 3. Evaluate with `length_protocol="real"` (the paper's "Ours w/ real length", a row of its
#    Table 2, which t2mlab's Table 4 adds): which metrics move?
# 4. Remove duplicate captions from each pool before ranking: how much does the real top-1 rise?
# 5. Compute FID with only 20 embeddings per set and compare with all of them: why do small
#    sets inflate FID?
