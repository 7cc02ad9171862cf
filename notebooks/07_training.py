# %% [markdown]
# # 07 Training the temporal VAE: curriculum, scheduled sampling and what teacher forcing does
# We write Eq. 6 and the early-stopping rule by hand and check them against the library, train a small run with `train_run`, read its loss curves from the CSV, and measure what teacher forcing changes between training and generation.

# %% [markdown]
# [06 the temporal VAE](06_temporal_vae.ipynb) built the networks. The official trainer
# (`CompTrainerV6`; paper Sec. 3.3, "Training Scheme") trains them with two tricks:
#
# * a **curriculum** over motion length: first only the first 10 snippets (40 frames) of every
#   motion at least that long, then 11, 12, ... up to 49, moving on when the validation loss
#   stops improving;
# * **scheduled sampling**: per batch, a coin with p = 0.4 decides whether the generator is fed
#   the true previous code (teacher forcing) or its own previous output, as at test time.
#
# The three stages run in order: the snippet autoencoder ([04](04_snippet_autoencoder.ipynb)),
# text2length ([05](05_text2length.ipynb)), then the VAE, which fine-tunes the autoencoder's
# decoder at a tenth of the learning rate while its encoder stays frozen.

# %%
import numpy as np
import torch
import torch.nn.functional as F
from IPython.core.pylabtools import select_figure_formats
from IPython.display import display
from matplotlib.figure import Figure

from t2mlab.config import NOTEBOOK_SMOKE_OVERRIDES, config_hash, preset
from t2mlab.models import drop_contacts, kl_divergence, vae_losses
from t2mlab.paths import cache_dir, embedded_corpus
from t2mlab.train import collate, read_losses, train_run
from t2mlab.train.autoencoder import load_autoencoder
from t2mlab.train.runner import prepare_run
from t2mlab.train.vae import (build_vae_for_training, curriculum_datasets, early_stopping, load_vae,
                              require_a_full_batch, teacher_force_coin)
from t2mlab.viz.plots import plot_loss_curves

select_figure_formats(get_ipython(), {"png"})  # show matplotlib Figures inline (no pyplot, any backend)
_ = torch.manual_seed(0)

# %%
import os
SMOKE = os.environ.get("T2MLAB_SMOKE") == "1"   # the tests set this; same code, smaller numbers
PRESET = "smoke" if SMOKE else "lab"
MOTIONS = 60 if SMOKE else None                 # None = the default corpus size (generated once: about 40 s)
# 60 motions and their 60 mirrored copies: 96 train, 6 val and 18 test clips (default corpus: 3000 motions)
# smoke: larger steps and a few dozen steps per stage so the curves move (about 10 s of training);
# lab: the preset's step budgets for the three stages, about 10 minutes in all on the project's 2-core
# Intel Xeon (times in this series are from the Xeon; its 2-core AMD EPYC (Zen 2) takes about 2-3x as long).
# 10_generate_and_render and 00_tour use the same settings, so they reuse this run folder.
OVERRIDES = list(NOTEBOOK_SMOKE_OVERRIDES) if SMOKE else []

# %%
cfg = preset(PRESET, OVERRIDES)
DATA = embedded_corpus(MOTIONS)
RUN = cache_dir() / "notebook_runs" / f"series_{PRESET}_{config_hash(cfg)[:10]}"
ctx = prepare_run(cfg, DATA, RUN)
v, unit = cfg.vae, cfg.data.unit_length
print(f"curriculum {v.curriculum_start}..{v.curriculum_end} snippets, teacher forcing p = {v.tf_ratio}, "
      f"patience {v.patience}, at most {v.max_sub_epoch} epochs per length, batch {v.batch_size}")

# %% [markdown]
# ## 1. The curriculum
#
# At curriculum length T_cur (the paper's name; in snippets, so the S of the shape comments) the
# dataset keeps only the motions of at least 4·T_cur frames and crops each to 4·T_cur frames
# (`reset_max_len`). `m_len` keeps the length of the window the crop came from, so
# time-to-arrival still counts down to the end of the *whole* motion (an official detail: the
# generator learns the start of long motions before it ever sees their end).

# %%
datasets = curriculum_datasets(cfg, ctx)
train_ds = datasets["train"]
full_range = range(10, 50)                                     # the paper's curriculum, for the picture
n_items = []
for T_cur in full_range:
    train_ds.reset_max_len(T_cur * unit)
    n_items.append(len(train_ds))
T_cur = v.curriculum_start
require_a_full_batch(cfg, train_ds)   # the VAE stage's own check: its first length must fill one batch
train_ds.reset_max_len(T_cur * unit)
sample = train_ds[0]                  # motion (4 T_cur, D) normalised, m_len an int (frames)
print(f"T_cur = {T_cur}: {len(train_ds)} training items, motion crop {sample['motion'].shape}, "
      f"m_len {sample['m_len']} frames")
assert sample["motion"].shape == (T_cur * unit, cfg.data.dim_pose) and sample["m_len"] >= T_cur * unit
assert all(a >= b for a, b in zip(n_items, n_items[1:]))       # longer lengths keep fewer motions
fig = Figure(figsize=(6, 3), layout="constrained")
ax = fig.add_subplot(1, 1, 1)
ax.step(list(full_range), n_items, where="mid")
ax.set_xlabel("curriculum length T_cur (snippets; x4 frames)")
ax.set_ylabel("training items kept")
ax.set_title("the longer the stage, the fewer motions are long enough")
fig

# %% [markdown]
# **Moving on.** After each epoch a validation pass (posterior z, no teacher forcing) decides
# whether to stay at T_cur. A new minimum resets a counter; otherwise the counter grows up to
# `patience` and the next non-improving epoch ends the length; a loss 0.1 above the minimum
# also ends it. That is the official rule (the paper: "as long as the reconstruction loss on
# the validation starts raising"); section 4 shows what ends the lengths of this notebook's
# runs. Written out, and checked against `early_stopping` on a made-up series:

# %%
def my_early_stopping(val_losses, patience):
    best, count = float("inf"), 0
    for epoch, val in enumerate(val_losses):
        if val < best:
            best, count = val, 0
        elif count < patience:
            count += 1
        else:
            return epoch, "early stop"
        if val - best >= 0.1:
            return epoch, "val - min >= 0.1"
    return None, None


def library_stopping(val_losses, patience):
    best, count = float("inf"), 0
    for epoch, val in enumerate(val_losses):
        best, count, reason = early_stopping(val, best, count, patience)
        if reason:
            return epoch, reason
    return None, None


series = [1.0, 0.8, 0.82, 0.81, 0.79, 0.8, 0.85, 0.83]
for patience in (0, 1, 3):
    assert my_early_stopping(series, patience) == library_stopping(series, patience)
    print(f"patience {patience}: leaves the length after epoch", library_stopping(series, patience))
assert library_stopping([0.5, 0.62], 3) == (1, "val - min >= 0.1")

# %% [markdown]
# ## 2. Scheduled sampling: one coin per batch
#
# The coin of training step `step` comes from a generator seeded by (seed, stage, step), so a
# resumed run throws the same coins; the same generator then draws that step's z noise.

# %%
coins = np.array([teacher_force_coin(cfg.train.seed, step, v.tf_ratio)[0] for step in range(2000)])
print(f"teacher forcing in {coins.mean():.1%} of 2000 steps (p = {v.tf_ratio}); "
      f"same coins again: {all(teacher_force_coin(cfg.train.seed, s, v.tf_ratio)[0] == coins[s] for s in range(50))}")
assert abs(coins.mean() - v.tf_ratio) < 0.04

# %% [markdown]
# ## 3. The loss (Eq. 6), by hand
#
# The paper writes L = L_rec^code + λ_mot L_rec^mot + λ_KL L_KL with L1 sums; the official
# trainer uses SmoothL1 means: on the decoded frames, on the snippet codes (λ_mot = 1, both
# `vae.lambda_rec_mot` and `vae.lambda_rec_code` are 1), plus λ_KL = 0.01 times the KL to the
# learned prior of [06](06_temporal_vae.ipynb) (summed over Z, averaged over the B·S steps).
# We compute it on one batch with the autoencoder of stage 1 and a fresh VAE (the library
# trains them next).

# %%
summary_ae = train_run(cfg, DATA, RUN, stages=("autoencoder",), progress=not SMOKE)["autoencoder"]
encoder, decoder = load_autoencoder(cfg, RUN)
batch = collate([train_ds[i] for i in range(v.batch_size)])
motion, m_len = batch["motion"], batch["m_len"]                # (B, T, D) normalised, T = 4 T_cur; (B,)
word_emb, pos_onehot, cap_len = batch["word_emb"], batch["pos_onehot"], batch["cap_len"]
with torch.no_grad():
    codes = encoder(drop_contacts(motion))                     # (B, S, C), S = T_cur: targets from the frozen encoder

vae, _, _ = build_vae_for_training(cfg, RUN, "cpu")            # start code = the encoder's code of the mean pose
out = vae(word_emb, pos_onehot, cap_len, codes, m_len, teacher_force=False, generator=torch.Generator().manual_seed(0))
# out.codes (B, S, C); out.mu_post, out.logvar_post, out.mu_pri, out.logvar_pri (B, S, Z)
fake_motion = decoder(out.codes)                               # (B, T, D)


def my_eq6(out, codes, fake_motion, motion, lam_kld=v.lambda_kld):
    rec_mot = F.smooth_l1_loss(fake_motion, motion)
    rec_code = F.smooth_l1_loss(out.codes, codes)
    kl = kl_divergence(out.mu_post, out.logvar_post, out.mu_pri, out.logvar_pri)
    return rec_mot + rec_code + lam_kld * kl


lib = vae_losses(out, codes, fake_motion, motion, lambda_kld=v.lambda_kld)
torch.testing.assert_close(my_eq6(out, codes, fake_motion, motion), lib["loss"])
print({k: round(float(x.detach()), 4) for k, x in lib.items()})

# %% [markdown]
# ## 4. Training the run
#
# `train_run` trains what is missing (here text2length and the VAE), writing
# `RUN/<stage>/{checkpoint.pt, losses.csv, DONE}`; a second call with the same config reuses
# everything. In smoke mode this takes seconds and the curriculum runs over lengths
# 2..4 snippets; with the `lab` preset about 10 minutes on the Xeon.
#
# Two things the output shows. In smoke mode the **length stage warns** that it cannot
# validate: the smoke corpus's val split has 6 clips, fewer than its batch of 32
# (`length.batch_size=32` in the smoke overrides), so text2length trains on its step budget
# without validation losses ([05](05_text2length.ipynb)); the VAE's batch of 4 fills one
# validation batch. And every length here ends **by its step budget**, not by early stopping:
# `train.vae_max_steps_per_stage` (20 in smoke mode, 25 with `lab`; the official code has
# none) runs out inside the first epoch (smoke: 96 items, 24 batches of 4). With `lab`,
# lengths 10-45 have more than 25 batches of 32, so each ends on its budget within one epoch;
# 46 and 47 need a second epoch to spend it, and 48 (five batches) runs three epochs and ends
# by early stopping on the loss of 0 that a validation split without a full batch counts
# (below): 36 x 25 + 25 + 25 + 15 = 965 VAE steps, the README's count.

# %%
summaries = train_run(cfg, DATA, RUN, progress=not SMOKE)
s = summaries["vae"]
print(f"VAE: {s['steps']} steps{' (reused)' if s.get('reused') else ''}; per length:")
for rec in s["lengths"]:
    print(f"  T_cur = {rec['length']}: {rec['epochs']} epochs, {rec['steps']} steps, {rec['items']} items, ended by {rec['end']}")
rows = read_losses(RUN / "vae" / "losses.csv")
plot_loss_curves(rows, columns=["loss", "rec_mot", "rec_code", "kl"], group="split", logy=True)

# %% [markdown]
# **Why the val curve sits below the train curve.** The validation loss is the sum over its
# batches divided by the number of batches + 1 (official: `len(val_loader) + 1`, a quirk kept
# for parity; with a step budget, as here, at most 5 batches are used, so n + 1 with n ≤ 5).
# The smoke run validates on one batch, so its val losses are half a batch mean: it is not
# doing better on unseen data. With `lab` the divisor is 6 (5 batches) at short lengths and 2
# at lengths 44-46 (only one batch of the 300 val items is that long); at 47 and 48 no val
# batch is left: the stage says it cannot validate, and the loss counts as 0 / (0 + 1) = 0,
# as in the official code.
#
# The training rows are means over `log_every` steps; the `teacher_force` column is the share
# of teacher-forced batches in each window, and the `length` column is the curriculum:

# %%
train_rows = [r for r in rows if r["split"] == "train"]
steps = [r["step"] for r in train_rows]
fig = Figure(figsize=(9, 2.8), layout="constrained")
ax = fig.add_subplot(1, 2, 1)
ax.step(steps, [r["length"] for r in train_rows], where="post")
ax.set_xlabel("step")
ax.set_ylabel("T_cur (snippets)")
ax.set_title("curriculum")
ax = fig.add_subplot(1, 2, 2)
ax.bar(steps, [r["teacher_force"] for r in train_rows], width=0.8 * cfg.train.log_every)
ax.axhline(v.tf_ratio, color="k", lw=0.8, ls="--")
ax.set_xlabel("step")
ax.set_ylabel("teacher-forced share")
ax.set_title(f"scheduled sampling (p = {v.tf_ratio})")
first, last = train_rows[0]["loss"], train_rows[-1]["loss"]
print(f"training loss {first:.3f} -> {last:.3f}")
assert [r["length"] for r in train_rows] == sorted(r["length"] for r in train_rows)
fig

# %% [markdown]
# ## 5. What teacher forcing does
#
# With teacher forcing the generator is always one step from the truth; without it, its own
# errors are fed back and can pile up (**exposure bias**). Take the trained VAE and a batch of
# validation motions and compare, step by step, the code error of three passes: posterior z
# with teacher forcing, posterior z without (the validation pass of the trainer), and prior z
# without (generation, which knows nothing of the target).

# %%
trained, _ = load_vae(cfg, RUN)                                # the trained TemporalVAE (no decoder needed)
val_ds = datasets["val"]
val_ds.reset_max_len(0)
enough = min(8, len(val_ds))                                   # validation motions wanted in the batch
S_eval = min((s.get("final_length") or v.curriculum_end) + 6, 49)   # a few steps past the trained lengths
val_ds.reset_max_len(S_eval * unit)
while len(val_ds) < enough:                                    # shorten until enough motions are that long
    S_eval -= 1
    val_ds.reset_max_len(S_eval * unit)
val_batch = collate([val_ds[i] for i in range(min(len(val_ds), 32))])
with torch.no_grad():
    codes_val = encoder(drop_contacts(val_batch["motion"]))    # (B, S, C), S = S_eval
    args = (val_batch["word_emb"], val_batch["pos_onehot"], val_batch["cap_len"])
    errors = {}
    for name, tf in (("posterior z, teacher forcing", True), ("posterior z, own outputs", False)):
        o = trained(*args, codes_val, val_batch["m_len"], teacher_force=tf, generator=torch.Generator().manual_seed(1))
        errors[name] = (o.codes - codes_val).abs().mean((0, 2))  # (S,) per step
    g = trained.generate(*args, val_batch["m_len"], generator=torch.Generator().manual_seed(1))
    # g.codes (B, max(m_len) // 4, C): every row has at least S_eval valid steps (m_len >= 4 S_eval)
    errors["prior z (generation)"] = (g.codes[:, :S_eval] - codes_val).abs().mean((0, 2))
for name, e in errors.items():
    print(f"{name:30s} mean |code error| {float(e.mean()):.3f}")
tf_first, free_first = (float(errors[k][0]) for k in list(errors)[:2])
assert abs(tf_first - free_first) < 1e-5   # step 1 feeds the start code in both passes: same input, same z
fig = Figure(figsize=(6, 3.2), layout="constrained")
ax = fig.add_subplot(1, 1, 1)
for name, e in errors.items():
    ax.plot(range(1, S_eval + 1), e.numpy(), marker="o", ms=3, label=name)
ax.axvline(s.get("final_length") or v.curriculum_end, color="grey", lw=0.8, ls=":")
ax.set_xlabel("step (snippet); dotted: the longest curriculum length trained")
ax.set_ylabel("mean |code - target|")
ax.legend(fontsize=8)
fig

# %% [markdown]
# Step 1 is the same in both posterior passes (the start code, the same seeded z). After it,
# a well-trained model shows the textbook picture: teacher forcing keeps the error low and
# flat, the free-running passes drift, most of all past the longest curriculum length trained
# (dotted line), which is what the growing T_cur is for. **In smoke mode** the VAE has had a few
# dozen steps: the three curves lie on top of each other and the error mostly reflects the
# targets (run without `T2MLAB_SMOKE`, about 10 minutes, to see them separate). Generation's
# "error" also contains genuine diversity: the prior's z is not the posterior's, so a
# different but plausible motion counts as error here; [08](08_evaluation.ipynb) measures
# quality with an evaluator instead.
#
# ## Summary
#
# * The curriculum trains on 4·T_cur-frame crops of motions at least 4·T_cur frames long,
#   T_cur growing when the validation loss stalls (`early_stopping`, which our version
#   reproduces) or, in the smoke and `lab` runs, when the per-length step budget is spent.
# * The validation loss is divided by its batch count + 1 (an official quirk): the smoke val
#   curve is half a batch mean.
# * Scheduled sampling throws one seeded coin per batch (p = 0.4 teacher forcing).
# * Eq. 6 is two SmoothL1 reconstructions (frames, codes) plus 0.01 x KL; ours equals `vae_losses`.
# * `train_run` wrote `losses.csv` per stage; the per-step code error with and without teacher
#   forcing is the exposure bias that scheduled sampling trains against (visible with the `lab`
#   run; a smoke model is too young to show it).
#
# ## Exercises
#
# 1. Set `vae.tf_ratio=1.0` (always teacher forcing) in `OVERRIDES`, retrain, and redo the plot of
#    section 5. Then `vae.tf_ratio=0.0`. Which gives the lowest *generation* error? (Do it with
#    the `lab` preset, about 10 minutes per run: smoke models are too young for the curves to
#    separate.)
# 2. Start the curriculum at the end (`vae.curriculum_start` equal to `vae.curriculum_end`): how do
#    the loss curves change, and how many items does the first length keep? (With the `lab`
#    preset use 48, not its end of 49: the embedded corpus has no 196-frame clip, so at 49 no
#    item is kept and section 1 stops with the error the VAE stage would raise; read it too.)
# 3. Make `lambda_kld` 10x larger (`vae.lambda_kld=0.1`): watch the kl and rec columns of the CSV.
# 4. The validation loss is divided by the number of validation batches + 1 (an official quirk,
#    section 4). How does that change the meaning of the 0.1 threshold in `early_stopping` for a
#    small validation set, say one batch?
