# %% [markdown]
# # 05 Text2length: how long should the motion be?
# We build T2M's length estimator (a BiGRU over the caption and an MLP onto 50 bins of 4 frames) from scratch, check it against `MotionLenEstimatorBiGRU`, train the library's version briefly, compare its predicted distributions with the data, and sample lengths with the official resampling rule.

# %% [markdown]
# Before generating, T2M decides a length (paper Sec. 3.2): "walks forward" should be short,
# "walks forward, jumps, then sits down" longer, "slowly" longer than "quickly". The estimator
# predicts a **distribution** over 50 classes k = 0..49 (class k = k snippets = 4k frames; the
# paper's T_max = 50 snippets would be 200 frames, 10 s), trained with cross entropy; at test
# time a length is *sampled* from it, which is one source of T2M's diversity. The data use only
# part of the range: clips are kept at 40-199 frames, so `4 floor(T/4)` gives k = 10..49 (40-196
# frames), and the official coin of section 1 sometimes takes one snippet less (down to k = 9).

# %%
import numpy as np
import torch
import torch.nn.functional as F
from IPython.core.pylabtools import select_figure_formats
from IPython.display import display
from matplotlib.figure import Figure
from torch import nn

from t2mlab.config import config_hash, preset
from t2mlab.models import MotionLenEstimatorBiGRU, sample_snippet_lengths
from t2mlab.paths import cache_dir, embedded_corpus
from t2mlab.text import collate_captions, encode_text
from t2mlab.train.dataset import collate
from t2mlab.train.length import length_datasets, load_length_estimator, train_length_estimator
from t2mlab.train.loop import read_losses
from t2mlab.train.runner import prepare_run
from t2mlab.viz.plots import plot_length_distribution, plot_loss_curves

select_figure_formats(get_ipython(), {"png"})  # show matplotlib Figures inline (no pyplot, any backend)
_ = torch.manual_seed(0)  # the networks below are initialised randomly

# %%
import os
SMOKE = os.environ.get("T2MLAB_SMOKE") == "1"   # the tests set this; same code, smaller numbers
PRESET = "smoke" if SMOKE else "lab"
MOTIONS = 60 if SMOKE else None                 # None = the default corpus size (generated once: about 40 s)
# smoke: 100 steps, hidden 32, a 30x larger step size so something is learned in seconds (official lr 1e-4);
# lab: the preset (hidden 128, 600 steps), about 40 s on the project's 2-core Intel Xeon
# (times in this series are from the Xeon; on its 2-core AMD EPYC this stage took 46 s)
OVERRIDES = ["train.length_max_steps=100", "length.batch_size=32", "length.lr=3e-3", "length.hidden=32",
             "length.epochs=100"] if SMOKE else []

# %% [markdown]
# `prepare_run` opens a run folder: it stores the config, the data statistics, and the text
# assets of [03 text](03_text.ipynb) (a tagger fitted on the training captions and the word
# vectors), which every stage shares.

# %%
cfg = preset(PRESET, OVERRIDES)
DATA = embedded_corpus(MOTIONS)
RUN = cache_dir() / "notebook_runs" / f"05_{PRESET}_{config_hash(cfg)[:10]}"
ctx = prepare_run(cfg, DATA, RUN)
E, P, H, N_BINS = cfg.text.word_dim, cfg.text.pos_dim, cfg.length.hidden, cfg.length.n_bins
print(f"E = {E}, P = {P}, hidden H = {H}, N_BINS = {N_BINS} length classes of {cfg.data.unit_length} frames")

# %% [markdown]
# ## 1. The labels
#
# A training sample is a random caption of a motion, labelled with `m_len // 4`. The official
# dataset first rounds the length down to whole snippets and, with probability 1/3, takes one
# snippet less (a "double" coin kept for parity), so one motion gives two neighbouring labels.

# %%
datasets = length_datasets(cfg, ctx)
train_ds = datasets["train"]
picked = np.linspace(0, len(train_ds) - 1, min(len(train_ds), 512)).astype(int)   # items are sorted by length
batch = collate([train_ds[int(i)] for i in picked])
word_emb, pos_onehot, cap_len = batch["word_emb"], batch["pos_onehot"], batch["cap_len"]   # (B, L, E), (B, L, P), (B,)
labels = batch["m_len"] // cfg.data.unit_length             # (B,) snippet counts
T_items = torch.tensor([train_ds.items[int(j)].length for j in batch["index"]])   # collate sorted the batch
print(f"{len(train_ds)} training items; {len(labels)} samples: lengths {int(T_items.min())}-{int(T_items.max())} "
      f"frames, labels {int(labels.min())}-{int(labels.max())}; one snippet dropped in "
      f"{float((labels < T_items // 4).float().mean()):.0%} of them")
assert labels.max() < N_BINS and ((labels == T_items // 4) | (labels == T_items // 4 - 1)).all()

# %% [markdown]
# ## 2. The estimator, from scratch
#
# * the POS one-hot goes through a Linear layer and is **added** to the word vector;
# * a Linear layer to H, then a bidirectional GRU (learned initial state) over the `cap_len`
#   valid tokens; the sentence is the two final states `[h_fwd, h_bwd]` (2H);
# * an MLP 2H → H → H/2 → H/4 → 50, with LayerNorm and LeakyReLU(0.2) between.
#
# For clarity we run the GRU caption by caption over its valid tokens only (the library packs the
# batch instead, which computes the same thing in one call). The attribute names match the
# library's (the official parameter names), so weights copy over with `load_state_dict`.

# %%
class MyLengthEstimator(nn.Module):
    def __init__(self, word_size, pos_size, hidden, n_bins):
        super().__init__()
        self.hidden = nn.Parameter(torch.randn(2, 1, hidden))     # learned h0: (directions, 1, H)
        self.pos_emb = nn.Linear(pos_size, word_size)
        self.input_emb = nn.Linear(word_size, hidden)
        self.gru = nn.GRU(hidden, hidden, batch_first=True, bidirectional=True)
        h = hidden
        self.output = nn.Sequential(
            nn.Linear(2 * h, h), nn.LayerNorm(h), nn.LeakyReLU(0.2),
            nn.Linear(h, h // 2), nn.LayerNorm(h // 2), nn.LeakyReLU(0.2),
            nn.Linear(h // 2, h // 4), nn.LayerNorm(h // 4), nn.LeakyReLU(0.2),
            nn.Linear(h // 4, n_bins),
        )

    def forward(self, word_emb, pos_onehot, cap_len):              # (B, L, E), (B, L, P), (B,)
        x = self.input_emb(word_emb + self.pos_emb(pos_onehot))   # (B, L, H)
        finals = []
        for b in range(len(x)):
            valid = x[b : b + 1, : int(cap_len[b])]               # (1, cap_len, H) padding never read
            _, last = self.gru(valid, self.hidden)                # last: (2, 1, H)
            finals.append(torch.cat([last[0, 0], last[1, 0]]))   # (2H,) forward and backward finals
        return self.output(torch.stack(finals))                   # (B, n_bins)


mine = MyLengthEstimator(E, P, H, N_BINS)
model = MotionLenEstimatorBiGRU(E, P, H, N_BINS)
model.load_state_dict(mine.state_dict())
with torch.no_grad():
    torch.testing.assert_close(model(word_emb[:16], pos_onehot[:16], cap_len[:16]),
                               mine(word_emb[:16], pos_onehot[:16], cap_len[:16]), rtol=1e-4, atol=1e-5)
print("same logits as MotionLenEstimatorBiGRU;", sum(p.numel() for p in model.parameters()), "parameters")

# %% [markdown]
# ## 3. Training (the library's stage 2)
#
# `train_length_estimator`: cross entropy on `m_len // 4`, Adam, gradient norm clipped at 0.5
# (official). It writes `RUN/length/{checkpoint.pt, losses.csv, DONE}` and reuses a finished
# stage. Smoke mode: seconds; `lab` preset: about 40 s (30-47 s for the six training seeds of
# the reference Table 4 run in `ablations/results/table4/`, one thread).
#
# In smoke mode the stage warns that it **cannot validate**: the 60-motion corpus has only 6 val
# items, fewer than one batch of 32, so no validation losses are logged. That is expected here
# and harmless (the weights are used either way); the default corpus has 300 val motions.

# %%
summary = train_length_estimator(cfg, DATA, RUN, ctx=ctx, progress=not SMOKE)
print({k: summary[k] for k in ("steps", "seconds") if k in summary}, "final:", summary.get("final"))
train_rows = [r for r in read_losses(RUN / "length" / "losses.csv") if r["split"] == "train"]
plot_loss_curves(train_rows, columns=["loss", "accuracy"], group="split")

# %%
model = load_length_estimator(cfg, RUN)                     # eval mode
with torch.no_grad():
    logits = model(word_emb, pos_onehot, cap_len)           # (B, N_BINS)
loss = F.cross_entropy(logits, labels)
uniform = np.log(N_BINS)
# measured on training items: in smoke mode 100 steps of 32 see each of the 96 items about 33 times,
# so the model partly memorises them and these numbers flatter it (a lab run gave 3.48 and top-1 0.06 here)
print(f"cross entropy on the training items: {loss:.3f} (uniform guess {uniform:.3f}); "
      f"top-1 {float((logits.argmax(1) == labels).float().mean()):.2f}, "
      f"within one class {float(((logits.argmax(1) - labels).abs() <= 1).float().mean()):.2f}")
assert loss < uniform

# %% [markdown]
# ## 4. Predicted distributions against the data
#
# We ask the trained estimator about captions we write ourselves (tokenised with the run's
# tagger, [03](03_text.ipynb)), and set each distribution beside the lengths of training motions
# whose captions look like it: short captions (at most 8 words) for one action, long ones (at
# least 18 words) for several; short captions (at most 10 words) containing "slowly" or
# "quickly" for the speeds.
# (In smoke mode the model has trained for seconds on 96 items, so expect blurry distributions,
# and the adverb rows of the data rest on a handful of captions (the printed counts), so their
# means are noise. With the `lab` preset, reference runs predicted a mean of 85-89 frames for one
# action against 131-138 for four, in the data's order (83 and 162) but closer together; the
# adverb alone moved it by only a frame or two, while the data differ by 30 (106 slowly against
# 76 quickly): a weaker signal that takes longer training to pick up.)

# %%
queries = {
    "one action": "a person walks forward.",
    "four actions": "a person walks forward, jumps up, then sits down on a chair and waves both arms.",
    "slowly": "a person walks forward slowly.",
    "quickly": "a person walks forward quickly.",
}
item_caps = [(it.length, c) for it in train_ds.items for c in it.captions]
empirical = {
    "one action": [n for n, c in item_caps if len(c.tokens) <= 8],
    "four actions": [n for n, c in item_caps if len(c.tokens) >= 18],
    "slowly": [n for n, c in item_caps if "slowly" in c.words and len(c.tokens) <= 10],
    "quickly": [n for n, c in item_caps if "quickly" in c.words and len(c.tokens) <= 10],
}
encoded = [encode_text(text, ctx.tagger, ctx.vectors) for text in queries.values()]
q_emb, q_pos, q_len, order = collate_captions(encoded, to_torch=True)
with torch.no_grad():
    q_logits = model(q_emb, q_pos, q_len)                   # (4, N_BINS) in collate order
q_logits = q_logits[torch.argsort(order)]                   # back to the order of `queries`
probs = torch.softmax(q_logits, dim=-1).numpy()             # (4, N_BINS)
np.testing.assert_allclose(probs.sum(1), 1, rtol=1e-5)
frames = np.arange(N_BINS) * 4 + 2                          # class k stands for raw lengths 4k..4k+3: its centre
for (name, text), p in zip(queries.items(), probs):
    print(f"{name:13s} mean {float(p @ frames):5.1f} frames | data: {np.mean(empirical[name]) if empirical[name] else float('nan'):5.1f} "
          f"frames over {len(empirical[name])} captions | {text}")

# %%
for name in ("one action", "four actions"):
    i = list(queries).index(name)
    display(plot_length_distribution(probs[i], empirical[name] or None, caption=queries[name]))

# %%
fig = Figure(figsize=(7, 3), layout="constrained")
ax = fig.add_subplot(1, 1, 1)
for name in ("slowly", "quickly"):
    p = probs[list(queries).index(name)]
    ax.plot(np.arange(N_BINS) * 4, p, drawstyle="steps-post", label=f"{queries[name]!r}: mean {p @ frames:.0f} frames")
ax.set_xlabel("motion length (frames)")
ax.set_ylabel("p(length | text)")
ax.set_title("text2length: the adverb alone")
ax.legend(fontsize=8)
fig

# %% [markdown]
# ## 5. Sampling with the official rule
#
# At generation time the official code draws a class from the softmax and, while the draw is
# shorter than `min_mov_length` = 10 snippets (40 frames), draws again, at most `resample` = 2
# more times, keeping the last draw even if it is still short. With `q = P(k < 10)` the rule
# turns `p` into
#
# $$p'(k) = p(k)\,(1 + q + q^2) \text{ for } k \ge 10, \qquad p'(k) = p(k)\, q^2 \text{ for } k < 10.$$
#
# We check `sample_snippet_lengths` against that formula on many draws.

# %%
m, R = cfg.generate.min_mov_length, cfg.generate.resample
p = probs[list(queries).index("one action")]
q = p[:m].sum()
p_rule = np.where(np.arange(N_BINS) >= m, p * sum(q ** r for r in range(R + 1)), p * q ** R)
assert abs(p_rule.sum() - 1) < 1e-6

N = 20000
g = torch.Generator().manual_seed(0)
draws = sample_snippet_lengths(q_logits[list(queries).index("one action")].expand(N, N_BINS), generator=g,
                               min_mov_length=m, resample=R)          # (N,) snippet counts
freq = np.bincount(draws.numpy(), minlength=N_BINS) / N
tv = 0.5 * np.abs(freq - p_rule).sum()
print(f"P(k < {m}) = {q:.3f} before the rule, {p_rule[:m].sum():.4f} after; sampled {freq[:m].sum():.4f}; "
      f"total variation between samples and formula {tv:.3f}")
assert tv < 0.03 and (draws.numpy() < m).mean() <= q + 0.01

# %%
fig = Figure(figsize=(7, 3), layout="constrained")
ax = fig.add_subplot(1, 1, 1)
ax.bar(np.arange(N_BINS) * 4, p, width=3.6, align="edge", alpha=0.5, label="softmax p(k)")
ax.step(np.arange(N_BINS) * 4, p_rule, where="post", color="k", label="after the resampling rule (formula)")
ax.plot(np.arange(N_BINS) * 4 + 2, freq, "o", ms=3, color="#dd8452", label=f"{N} draws of sample_snippet_lengths")
ax.axvline(m * 4, color="grey", ls=":", lw=1)
ax.set_xlabel("motion length (frames)")
ax.set_ylabel("probability")
ax.legend(fontsize=8)
fig

# %% [markdown]
# ## Summary
#
# * Text2length is a BiGRU over word vectors + embedded POS one-hots, then an MLP to 50 classes
#   of 4 frames; our from-scratch version gives the same logits as `MotionLenEstimatorBiGRU`.
# * Labels are `m_len // 4` with the official coin that sometimes drops one snippet.
# * Trained briefly with `train_length_estimator`, its cross entropy falls below the uniform
#   guess; its distributions for captions of one vs four actions and "slowly" vs "quickly" are
#   shown beside the lengths in the data (the printed means compare them).
# * The official sampling rule (resample up to twice below 10 snippets) reshapes `p` into
#   `p'`, and `sample_snippet_lengths` follows that formula.
#
# ## Exercises
#
# 1. Train with the `lab` preset (unset `T2MLAB_SMOKE`) and rerun section 4: how far apart are
#    the means for one vs four actions, and for "slowly" vs "quickly"?
# 2. Set `generate.min_mov_length=0` (or `resample=0`): how does `p'` change, and what would
#    the generator then sometimes be asked to produce?
# 3. The ablation "w/ real length" (`generate.length_estimator=false`) skips this module at
#    evaluation. What part of T2M's diversity disappears with it?
# 4. Replace the sampling by the most likely class (`logits.argmax`). Which metric of notebook
#    08 would you expect to drop?
# 5. Feed the estimator a caption of 30 words: `cap_len` stops at 22 (notebook 03). Does the
#    predicted length still grow with the number of actions once the caption is cropped?
