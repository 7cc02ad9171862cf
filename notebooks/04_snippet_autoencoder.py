# %% [markdown]
# # 04 The snippet autoencoder: motions as a stream of snippet codes
# We build T2M's movement encoder and decoder from scratch (two stride-2 convolutions, one code per 4 frames), check them against `t2mlab.models`, train the library's version briefly and look at its codes and reconstructions.

# %% [markdown]
# T2M does not generate poses frame by frame. A pre-trained autoencoder (paper Sec. 3.1, Eq. 1-2;
# official `MovementConvEncoder` / `MovementConvDecoder`) turns every 4 frames into one
# **snippet code**, and the temporal VAE ([06 temporal VAE](06_temporal_vae.ipynb)) generates codes instead
# of poses. The encoder sees the pose features **without** the 4 foot contacts; the decoder
# predicts all 263, contacts included, to fight foot sliding.

# %%
import numpy as np
import torch
import torch.nn.functional as F
from IPython.core.pylabtools import select_figure_formats
from matplotlib.figure import Figure
from torch import nn

from t2mlab.config import config_hash, preset
from t2mlab.data import HumanML3DFolder
from t2mlab.models import MovementConvDecoder, MovementConvEncoder, autoencoder_loss, drop_contacts
from t2mlab.paths import cache_dir, embedded_corpus
from t2mlab.representation import feature_layout, features_to_joints
from t2mlab.train.autoencoder import load_autoencoder, train_autoencoder
from t2mlab.train.dataset import MotionWindowDataset, collate, run_mean_std
from t2mlab.train.loop import read_losses
from t2mlab.viz.plots import plot_loss_curves
from t2mlab.viz.raster import filmstrip

select_figure_formats(get_ipython(), {"png"})  # show matplotlib Figures inline (no pyplot, any backend)
_ = torch.manual_seed(0)  # the networks below are initialised randomly

# %%
import os
SMOKE = os.environ.get("T2MLAB_SMOKE") == "1"   # the tests set this; same code, smaller numbers
PRESET = "smoke" if SMOKE else "lab"
MOTIONS = 60 if SMOKE else None                 # None = the default corpus size (generated once: about 40 s)
# smoke: 200 steps at a 10x larger step size so the curves move in seconds (official lr is 1e-4);
# lab: the preset's 1000 steps at 256/128 widths, about 1 minute on the project's 2-core Intel Xeon
# (times in this series are from the Xeon; on its 2-core AMD EPYC these 1000 steps took 101 s)
OVERRIDES = ["train.autoencoder_max_steps=200", "autoencoder.batch_size=16", "autoencoder.lr=1e-3"] if SMOKE else []

# %%
cfg = preset(PRESET, OVERRIDES)
DATA = embedded_corpus(MOTIONS)
folder = HumanML3DFolder(DATA)
a = cfg.autoencoder
D, H, C = cfg.data.dim_pose, a.enc_hidden, a.latent
print(f"D = {D} features, hidden H = {H}, code size C = {C}, training window {a.window} frames")

# %% [markdown]
# The networks read **normalised** features: `(x - Mean) / Std`, where the training std divides
# the root and foot-contact columns by a further 25 (`feat_bias` 5, applied twice in the
# official code), so those few columns weigh more in the L1 loss.

# %%
mean, std = run_mean_std(folder, cfg)
windows = MotionWindowDataset(folder, "train", mean, std, a.window)
batch = collate([windows[i] for i in range(0, 8 * 37, 37)])
motion = batch["motion"]                                  # (B, T, D) normalised windows
B, T, _ = motion.shape
print(f"{len(windows)} training windows; a batch: {tuple(motion.shape)}")
assert (B, T, motion.shape[2]) == (8, a.window, D)

# %% [markdown]
# ## 1. The encoder and decoder, from scratch
#
# Encoder: Conv1d(kernel 4, stride 2, padding 1) → dropout → LeakyReLU(0.2), twice, then a
# per-snippet Linear. Each convolution halves the time axis, so T frames give `S = T // 4`
# codes. Decoder: the mirror image with transposed convolutions (each doubles the time axis,
# so exactly 4 frames per code).

# %%
class MyEncoder(nn.Module):
    def __init__(self, d_in, hidden, code, dropout):
        super().__init__()
        self.conv1 = nn.Conv1d(d_in, hidden, kernel_size=4, stride=2, padding=1)
        self.conv2 = nn.Conv1d(hidden, code, kernel_size=4, stride=2, padding=1)
        self.drop = nn.Dropout(dropout)
        self.out = nn.Linear(code, code)

    def forward(self, frames):                               # (B, T, D-4)
        x = frames.transpose(1, 2)                           # (B, D-4, T) Conv1d wants channels first
        x = F.leaky_relu(self.drop(self.conv1(x)), 0.2)      # (B, H, T/2)
        x = F.leaky_relu(self.drop(self.conv2(x)), 0.2)      # (B, C, T/4)
        return self.out(x.transpose(1, 2))                   # (B, S, C)


class MyDecoder(nn.Module):
    def __init__(self, code, hidden, d_out):
        super().__init__()
        self.up1 = nn.ConvTranspose1d(code, hidden, kernel_size=4, stride=2, padding=1)
        self.up2 = nn.ConvTranspose1d(hidden, d_out, kernel_size=4, stride=2, padding=1)
        self.out = nn.Linear(d_out, d_out)

    def forward(self, codes):                                # (B, S, C)
        x = codes.transpose(1, 2)                            # (B, C, S)
        x = F.leaky_relu(self.up1(x), 0.2)                   # (B, H, 2S)
        x = F.leaky_relu(self.up2(x), 0.2)                   # (B, D, 4S)
        return self.out(x.transpose(1, 2))                   # (B, 4S, D)


my_enc = MyEncoder(D - 4, H, C, a.dropout).eval()           # eval: no dropout, so outputs are comparable
my_dec = MyDecoder(C, a.dec_hidden, D).eval()
codes = my_enc(motion[..., :-4])                            # contacts are not given to the encoder
recon = my_dec(codes)
print("codes", tuple(codes.shape), "-> reconstruction", tuple(recon.shape))
assert codes.shape == (B, T // 4, C) and recon.shape == motion.shape
assert my_enc(torch.zeros(1, 26, D - 4)).shape[1] == 26 // 4   # T not a multiple of 4: floor

# %% [markdown]
# **Receptive field.** Which input frames can change code number 5? Ask autograd: back-propagate
# from that code and look at which frames get a gradient.

# %%
x = torch.randn(1, 40, D - 4, requires_grad=True)
my_enc(x)[0, 5].sum().backward()
frames = (x.grad[0].abs().sum(1) > 0).nonzero().flatten().tolist()
print(f"code 5 sees frames {frames[0]}..{frames[-1]} ({len(frames)} frames); codes are 4 frames apart")
assert len(frames) == 4 + (4 - 1) * 2 and frames[0] == 4 * 5 - 3

# %% [markdown]
# Two kernel-4, stride-2 layers see `4 + 3·2 = 10` frames: the second layer reads 4 outputs of
# the first, 2 frames apart, each of which reads 4 frames. The paper states "a 8-frame
# receptive field, amounting to around 0.5 second"; 10 frames at 20 fps are the 0.5 s (8 would
# be 0.4 s). Neighbouring codes overlap by 6 frames, which is one reason consecutive codes are
# similar.
#
# ## 2. The same networks in the library
#
# `MovementConvEncoder` keeps the official parameter names (`main.0`, `main.3`, `out_net`), so
# official checkpoints load. Copy our weights in and compare the outputs:

# %%
lib_enc = MovementConvEncoder(D - 4, H, C, a.dropout).eval()
lib_dec = MovementConvDecoder(C, a.dec_hidden, D).eval()
lib_enc.load_state_dict({
    "main.0.weight": my_enc.conv1.weight, "main.0.bias": my_enc.conv1.bias,
    "main.3.weight": my_enc.conv2.weight, "main.3.bias": my_enc.conv2.bias,
    "out_net.weight": my_enc.out.weight, "out_net.bias": my_enc.out.bias,
})
lib_dec.load_state_dict({
    "main.0.weight": my_dec.up1.weight, "main.0.bias": my_dec.up1.bias,
    "main.2.weight": my_dec.up2.weight, "main.2.bias": my_dec.up2.bias,
    "out_net.weight": my_dec.out.weight, "out_net.bias": my_dec.out.bias,
})
with torch.no_grad():
    torch.testing.assert_close(lib_enc(drop_contacts(motion)), my_enc(motion[..., :-4]))
    torch.testing.assert_close(lib_dec(codes), my_dec(codes))
    changed = motion.clone()
    changed[..., -4:] = 1 - changed[..., -4:]                # flip every foot contact
    torch.testing.assert_close(lib_enc(drop_contacts(changed)), lib_enc(drop_contacts(motion)))
print("library encoder and decoder give the same outputs; the encoder ignores the contacts")

# %% [markdown]
# ## 3. The loss (Eq. 2)
#
# Reconstruction plus two small penalties on the codes: their size (sparsity) and the change
# between consecutive codes (smoothness), λ = 0.001 each. The paper writes sums, the official
# trainer means (which only rescales the λs):
#
# $$\mathcal{L} = \lVert \hat P - P \rVert_1 + \lambda_{sp} \lVert C_s \rVert_1 + \lambda_{sm} \sum_t \lVert c^{t+1} - c^{t} \rVert_1$$

# %%
def my_loss(recon, motion, codes, lam_sp=a.lambda_sparsity, lam_sm=a.lambda_smooth):
    rec = (recon - motion).abs().mean()
    sparsity = codes.abs().mean()
    smooth = (codes[:, 1:] - codes[:, :-1]).abs().mean()
    return rec + lam_sp * sparsity + lam_sm * smooth

with torch.no_grad():
    lib_terms = autoencoder_loss(recon, motion, codes, a.lambda_sparsity, a.lambda_smooth)
    torch.testing.assert_close(my_loss(recon, motion, codes), lib_terms["loss"])
print({k: round(float(v), 4) for k, v in lib_terms.items()})

# %% [markdown]
# ## 4. Training (the library's stage 1)
#
# `train_autoencoder` is the official recipe: every window of `autoencoder.window` frames of
# every training motion, two Adam optimisers (encoder and decoder), dropout active, validation
# on the val split after each epoch. It writes `RUN/autoencoder/{checkpoint.pt, losses.csv,
# DONE}`; a second call with the same config reuses the finished stage. In smoke mode it
# takes a few seconds; with the `lab` preset about 1 minute (51-78 s for the six training seeds
# of the reference Table 4 run in `ablations/results/table4/`, one thread; seed 2's shared the
# cores with other work). The curves are the three terms *before* weighting: the sparsity and
# smoothness terms may well grow while the codes learn to carry the motion, since with λ = 0.001
# they make up under 1% of the loss.

# %%
RUN = cache_dir() / "notebook_runs" / f"04_{PRESET}_{config_hash(cfg)[:10]}"
summary = train_autoencoder(cfg, DATA, RUN, progress=not SMOKE)
print({k: summary[k] for k in ("steps", "seconds") if k in summary}, "final:", summary.get("final"))
print("validation at the end (after the last epoch, or where the step budget stopped it):", summary.get("val"))
train_rows = [r for r in read_losses(RUN / "autoencoder" / "losses.csv") if r["split"] == "train"]
plot_loss_curves(train_rows, columns=["rec", "sparsity", "smooth"], group="split", logy=True)

# %%
enc, dec = load_autoencoder(cfg, RUN)                       # eval mode
first, last = train_rows[0]["rec"], train_rows[-1]["rec"]
print(f"training reconstruction L1: {first:.3f} at step 1 -> {last:.3f} at step {train_rows[-1]['step']}")
assert last < first

# %% [markdown]
# ## 5. The codes
#
# Encode one whole validation motion (not a window): T frames give T // 4 codes.

# %%
def encode_decode(motion_id):
    """Features (T, D) of a motion cut to whole snippets, its codes (S, C) and its reconstruction (T, D)."""
    raw = folder.features(motion_id, mmap=False)            # (T, D) un-normalised
    T = len(raw) // 4 * 4                                   # whole snippets only
    motion = torch.from_numpy((raw[:T] - mean) / std)[None].float()   # (1, T, D)
    with torch.no_grad():
        codes = enc(drop_contacts(motion))                  # (1, S, C)
        recon = dec(codes)                                  # (1, T, D)
    return raw[:T], codes[0].numpy(), recon[0].numpy() * std + mean

val_id = max(folder.split_ids("val"), key=folder.num_frames)
raw, c, recon_raw = encode_decode(val_id)
T_val = len(raw)
step_change = np.abs(np.diff(c, axis=0)).mean()
rng = np.random.default_rng(0)
random_change = np.abs(c[rng.permutation(len(c))] - c).mean()
print(f"motion {val_id}: {T_val} frames -> codes {c.shape}")
print(f"mean |c| = {np.abs(c).mean():.3f}; mean |c[t+1] - c[t]| = {step_change:.3f} vs {random_change:.3f} "
      "between codes in random order")
assert c.shape == (T_val // 4, C) and step_change < random_change

# %%
fig = Figure(figsize=(10, 3.4), layout="constrained")
ax = fig.add_subplot(1, 2, 1)
im = ax.imshow(c.T, aspect="auto", cmap="RdBu_r", interpolation="nearest", vmin=-np.abs(c).max(), vmax=np.abs(c).max())
ax.set_xlabel("snippet s (4 frames each)")
ax.set_ylabel("code channel")
ax.set_title(f"snippet codes of {val_id}")
fig.colorbar(im, ax=ax)
ax = fig.add_subplot(1, 2, 2)
ax.hist(c.ravel(), bins=60, color="#4c72b0")
ax.set_xlabel("code value")
ax.set_ylabel("count")
ax.set_title("code values")
fig

# %% [markdown]
# With λ = 0.001 the "sparsity" term is weak: it does not make the codes sparse (their values
# spread over a broad range instead of sitting at exactly zero), it only discourages them from
# growing without need. The smoothness shows: consecutive codes are closer than codes drawn in
# random order (much closer in smoke mode, where a few channels carry everything; a `lab` run
# gave 0.28 against 0.42).
#
# ## 6. Reconstructions
#
# Decode, undo the normalisation, and compare two feature channels and the recovered joints.
# We take the validation motion whose root moves up and down most (a jump or a squat), so the
# curves have some shape.

# %%
lay = feature_layout("t2m")
val_id = max(folder.split_ids("val"), key=lambda i: float(folder.features(i)[:, lay.root_y.start].std()))
raw, _, recon_raw = encode_decode(val_id)
T_val = len(raw)
channel = lay.root_y.start                                  # the root height
fig = Figure(figsize=(9, 3), layout="constrained")
ax = fig.add_subplot(1, 2, 1)
ax.plot(raw[:, channel], label="original")
ax.plot(recon_raw[:, channel], "--", label="reconstructed")
ax.set_title("root height (feature 3)")
ax.set_xlabel("frame")
ax.set_ylabel("height (m)")
ax.legend(fontsize=8)
ax = fig.add_subplot(1, 2, 2)
k = lay.contacts.start                                      # left ankle contact
ax.plot(raw[:, k], label="original")
ax.plot(recon_raw[:, k], "--", label="reconstructed")
ax.set_title("left-ankle contact (feature 259)")
ax.set_xlabel("frame")
ax.set_ylabel("contact (0 or 1; decoded: real-valued)")
fig

# %%
joints_true = features_to_joints(raw)
joints_recon = features_to_joints(recon_raw)
mpjpe = np.linalg.norm(joints_true - joints_recon, axis=-1).mean()
local = np.linalg.norm((joints_true - joints_true[:, :1]) - (joints_recon - joints_recon[:, :1]), axis=-1).mean()
print(f"mean joint position error: {mpjpe * 100:.1f} cm; relative to the root: {local * 100:.1f} cm "
      f"({'smoke: seconds of training' if SMOKE else PRESET}); the rest is the integrated root path drifting")
caption = folder.captions(val_id)[0].text
strip = filmstrip([joints_true, joints_recon], n_keyframes=6, captions=[f"original: {caption}", "reconstruction"])
fig = Figure(figsize=(9, 9 * strip.shape[0] / strip.shape[1] + 0.2), layout="constrained")
ax = fig.add_subplot(1, 1, 1)
ax.imshow(strip)
ax.axis("off")
fig

# %% [markdown]
# ## Summary
#
# * The snippet encoder is two Conv1d(4, stride 2) layers and a Linear: T frames → T // 4 codes,
#   each seeing 10 frames (the paper's "8-frame receptive field"); the decoder mirrors it with
#   transposed convolutions, exactly 4 frames per code. Foot contacts are decoded, never encoded.
# * Our from-scratch networks equal `MovementConvEncoder` / `MovementConvDecoder` with the same
#   weights, and our Eq. 2 equals `autoencoder_loss`.
# * `train_autoencoder` trained it briefly; consecutive codes change much less than codes in
#   random order (the smoothness term and the overlapping receptive fields), and the printed
#   joint error measures the reconstruction (smoke mode trains for seconds: expect a rough one).
#
# ## Exercises
#
# 1. Train with `autoencoder.lambda_smooth=0.1` (add it to `OVERRIDES`) and compare
#    `step_change / random_change`. What does the decoder lose?
# 2. Give the encoder the foot contacts too (build `MyEncoder(D, ...)` and train it with
#    `MyDecoder` for a few hundred steps yourself: Adam on `my_loss` over batches of `windows`,
#    since `train_autoencoder` always drops the contacts): does the contact reconstruction get
#    better, and why did the authors not do this?
# 3. Set `autoencoder.window=40` (the official option default; README uses 24): how do the
#    number of windows and the first-step loss change?
# 4. Replace the second convolution by stride 1: what are `S` and the receptive field now, and
#    what would the temporal VAE have to generate?
# 5. The temporal VAE can run without codes (`vae.snippets=false`, the "w/o SnC" ablation of
#    Table 4). Read `t2mlab/train/autoencoder.py`: what happens if you train this stage then?
