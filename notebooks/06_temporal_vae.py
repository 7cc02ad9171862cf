# %% [markdown]
# # 06 The temporal VAE: prior, posterior, generator, word attention and time-to-arrival
# We build one step of T2M's three recurrent networks from scratch (explicit concatenations, MLP + LayerNorm + LeakyReLU, + PE[tta], GRUCell, Gaussian heads), check them against `TemporalVAE`, and look at the word attention (Eq. 4), the time-to-arrival encoding (Eq. 5) and the KL to a learned prior (Eq. 3).

# %% [markdown]
# The temporal VAE (paper Sec. 3.3) writes a motion as a sequence of **snippet codes** (the
# 4-frame codes of [04 the snippet autoencoder](04_snippet_autoencoder.ipynb)), one step at a
# time, for a length chosen by [05 text2length](05_text2length.ipynb). At step i three GRUs run
# side by side (official class names in brackets):
#
# | network | official | input (concatenated) | output |
# |---|---|---|---|
# | prior | `TextDecoder` | `[prev code, att_i]` | N(mu_p, sigma_p) |
# | posterior (training only) | `TextDecoder` | `[prev code, target code_i, att_i]` | N(mu_q, sigma_q) |
# | generator | `TextVAEDecoder` | `[prev code, att_i, z_i]` | code_hat_i |
#
# `att_i` is what the generator reads from the caption's words at this step (Eq. 4), and every
# network adds `PE[tta_i]`, a sinusoid of the **time to arrival** (steps left, Eq. 5). `z_i` comes
# from the posterior while training and from the prior when generating; the KL between them
# (Eq. 3) teaches the prior to predict what the posterior sees.

# %%
import math

import numpy as np
import torch
import torch.nn.functional as F
from IPython.core.pylabtools import select_figure_formats
from IPython.display import display
from matplotlib.figure import Figure
from torch import nn

from t2mlab.config import apply_overrides, config_hash, preset
from t2mlab.models import PositionalEncoding, TemporalVAE, kl_divergence, padding_mask
from t2mlab.paths import cache_dir, embedded_corpus
from t2mlab.text import collate_captions, encode_text
from t2mlab.train import train_run
from t2mlab.train.runner import prepare_run
from t2mlab.train.vae import load_vae
from t2mlab.viz.plots import plot_word_attention

select_figure_formats(get_ipython(), {"png"})  # show matplotlib Figures inline (no pyplot, any backend)
_ = torch.manual_seed(0)  # the networks below are initialised randomly

# %%
import os
SMOKE = os.environ.get("T2MLAB_SMOKE") == "1"   # the tests set this; same code, smaller numbers
PRESET = "smoke" if SMOKE else "lab"
MOTIONS = 60 if SMOKE else None                 # None = the default corpus size (generated once: about 40 s)
# smoke: a few dozen VAE steps so the attention is no longer the initial one (seconds);
# lab: the preset's budgets for all three stages, about 10 minutes on the project's 2-core Intel Xeon
# (times in this series are from the Xeon; its 2-core AMD EPYC (Zen 2) takes about 2-3x as long)
OVERRIDES = (["train.autoencoder_max_steps=60", "train.vae_max_steps=45", "train.vae_max_steps_per_stage=15",
              "vae.max_sub_epoch=5", "vae.lr=2e-3"] if SMOKE else [])

# %%
cfg = preset(PRESET, OVERRIDES)
DATA = embedded_corpus(MOTIONS)
v = cfg.vae
C, A, Z = cfg.autoencoder.latent, v.att_dim, v.z_dim          # code, attention and latent sizes
H_text = 2 * v.text_hidden                                      # word / sentence features: both directions
print(f"C = {C}, A = {A}, Z = {Z}, word features 2H = {H_text}, "
      f"hidden sizes prior/posterior/generator = {v.pri_hidden}/{v.pos_hidden}/{v.dec_hidden}")

# %% [markdown]
# ## 1. A batch of captions
#
# `prepare_run` gives the run's tagger and word vectors ([03 text](03_text.ipynb)). Four
# captions of different lengths make a batch; each is already 22 rows (sos, words, eos, then `unk`
# padding, as `t2mlab.text.encode_text` makes them), so `collate_captions` only sorts them longest
# first: row b of the batch is caption `order[b]`, and everything per row below (`m_lens`
# included) follows that sorted order. Random "target codes" stand in for the autoencoder's
# codes for now: the parity checks do not need real ones. The loop below runs S = 6 steps
# (24 frames) while `m_lens` asks for 40, 32, 24 and 28 frames (10, 8, 6 and 7 steps): a motion
# may be longer than the steps a loop runs (the curriculum of [07](07_training.ipynb) trains on
# such crops), and the time to arrival still counts down from `m_len // 4`.

# %%
# named like the series run of 00/07/08/10: with the lab preset the config is the same, so the
# lab model is trained once for all of them (smoke mode's overrides give it its own hash)
RUN = cache_dir() / "notebook_runs" / f"series_{PRESET}_{config_hash(cfg)[:10]}"
ctx = prepare_run(cfg, DATA, RUN)
texts = ["a person walks forward", "a man jumps up and down twice then sits",
         "someone waves with the left hand", "a person slowly turns around and walks back to the start"]
encoded = [encode_text(t, ctx.tagger, ctx.vectors, max_text_len=cfg.text.max_text_len) for t in texts]
word_emb, pos_onehot, cap_len, order = collate_captions(encoded, to_torch=True)  # (B, L, E), (B, L, P), (B,)
B, S = len(texts), 6                                            # 6 steps = 24 frames
codes = torch.randn(B, S, C)                                    # (B, S, C) stand-in targets
m_lens = torch.tensor([40, 32, 24, 28])                         # (B,) frames per sorted row; tta starts at m_len // 4
print("cap_len (sos and eos included):", cap_len.tolist(), "; word_emb", tuple(word_emb.shape))
assert (cap_len[:-1] >= cap_len[1:]).all() and word_emb.shape[:2] == (B, cfg.text.max_text_len + 2)

# %% [markdown]
# The library's `TemporalVAE` at this config, untrained; we will copy its weights into our own
# networks. Its method `model.encode_text` (not `t2mlab.text.encode_text` of the cell above,
# which turned text into tensors) runs the BiGRU text encoder over those tensors: one feature
# per word and one for the sentence (which initialises every hidden state).

# %%
model = TemporalVAE(cfg).eval()
with torch.no_grad():
    words, sentence, mask, Lmax = model.encode_text(word_emb, pos_onehot, cap_len)
print("word features", tuple(words.shape), "sentence", tuple(sentence.shape), "mask", tuple(mask.shape))
assert words.shape == (B, int(cap_len.max()), H_text) and sentence.shape == (B, H_text)

# %% [markdown]
# ## 2. The time-to-arrival encoding (Eq. 5)
#
# At step i the networks are told how many steps are left, `tta_i = m_len // 4 - i` (the current
# one included), as the sinusoid of the Transformer:
#
# $$PE[p, 2k] = \sin\left(p / 10000^{2k/H}\right), \qquad PE[p, 2k+1] = \cos\left(p / 10000^{2k/H}\right)$$
#
# Written the slow way, entry by entry:

# %%
def my_pe_table(n_positions, H):
    pe = torch.zeros(n_positions, H)
    for p in range(n_positions):
        for k in range(0, H, 2):
            angle = p / 10000 ** (k / H)
            pe[p, k] = math.sin(angle)
            if k + 1 < H:
                pe[p, k + 1] = math.cos(angle)
    return pe


H_dec = v.dec_hidden
my_pe = my_pe_table(60, H_dec)                                  # (60, H)
lib_pe = PositionalEncoding(H_dec, v.pe_max_len)
torch.testing.assert_close(lib_pe(torch.arange(60)), my_pe, atol=1e-5, rtol=1e-5)
print(f"our table equals PositionalEncoding for tta 0..59 at H = {H_dec}")

# %%
tta_example = (m_lens[0] // 4 - torch.arange(m_lens[0] // 4))  # (m_lens[0] // 4,) = (10,): 10, 9, ..., 1
similarity = my_pe @ my_pe.T / H_dec                            # (60, 60) how alike two arrival times look
fig = Figure(figsize=(11, 3.4), layout="constrained")
ax = fig.add_subplot(1, 2, 1)
im = ax.imshow(my_pe[:50, : min(H_dec, 64)].T, aspect="auto", cmap="RdBu_r", vmin=-1, vmax=1, interpolation="nearest")
ax.set_xlabel("time to arrival (steps left)")
ax.set_ylabel(f"PE dimension (first {min(H_dec, 64)})")
ax.set_title("PE[tta]: fast dimensions first, slow ones below")
fig.colorbar(im, ax=ax)
ax = fig.add_subplot(1, 2, 2)
im = ax.imshow(similarity[:50, :50], cmap="viridis", interpolation="nearest")
ax.set_xlabel("tta")
ax.set_ylabel("tta")
ax.set_title("PE[a] . PE[b] / H: near arrival times look alike")
fig.colorbar(im, ax=ax)
print(f"a {int(m_lens[0])}-frame motion visits tta = {tta_example.tolist()}")
fig

# %% [markdown]
# Because tta counts *down*, every motion ends at tta = 1 whatever its length: the networks can
# learn "slow down, finish the move" near the end. (Ablation `vae.tta_encoding=false`, the "w/o
# PoE" row of Table 4, drops it.)
#
# ## 3. Local word attention (Eq. 4), from scratch
#
# The query is the generator's hidden state **before** this step's update; keys and values
# are linear maps of the word features (the key map has no bias, as official):
#
# $$\alpha_{w} = \mathrm{softmax}_w\left(\frac{(W_k s_w) \cdot (W_q h)}{\sqrt{A}}\right), \qquad att = \sum_w \alpha_w \, (W_v s_w + b_v)$$
#
# The official code has **no padding mask**: a padded word (feature 0 after the trim) gets key
# 0, score 0, and still takes a share of the softmax. The library masks it by default
# (`vae.attention_mask=true`); `mask=None` is the official behaviour.

# %%
class MyAttention(nn.Module):
    def __init__(self, query_dim, word_dim, A):
        super().__init__()
        self.W_q = nn.Linear(query_dim, A)
        self.W_k = nn.Linear(word_dim, A, bias=False)
        self.W_v = nn.Linear(word_dim, A)
        self.A = A

    def forward(self, h, words, cap_len=None):                  # h (B, Hq), words (B, L, 2H)
        q = self.W_q(h)                                          # (B, A)
        keys, values = self.W_k(words), self.W_v(words)          # (B, L, A) each
        scores = (keys * q[:, None, :]).sum(-1) / math.sqrt(self.A)   # (B, L) one dot product per word
        if cap_len is not None:                                  # mask: only the caption's real words
            for b in range(len(h)):
                scores[b, int(cap_len[b]):] = float("-inf")
        weights = torch.softmax(scores, dim=-1)                  # (B, L)
        att = (weights[:, :, None] * values).sum(1)              # (B, A) weighted sum of the values
        return att, weights


my_att = MyAttention(v.dec_hidden, H_text, A)
my_att.load_state_dict(model.attention.state_dict())           # same parameter names: W_q, W_k, W_v
h0 = torch.randn(B, v.dec_hidden)
with torch.no_grad():
    for cl, m in ((cap_len, mask), (None, None)):               # masked, then official (no mask)
        mine, w_mine = my_att(h0, words, cl)
        lib, w_lib = model.attention(h0, words, m)
        torch.testing.assert_close(mine, lib)
        torch.testing.assert_close(w_mine, w_lib)
    _, w_official = my_att(h0, words, None)
pad_mass = [float(w_official[b, int(cap_len[b]):].sum()) for b in range(B)]
print("attention mass on padded words without the mask:", [f"{m:.2f}" for m in pad_mass])
assert pad_mass[0] == 0.0 and pad_mass[-1] > 0                  # the longest caption has no padding

# %% [markdown]
# ## 4. One step of the prior, the posterior and the generator
#
# Each network: a Linear of the **concatenated** input, LayerNorm, LeakyReLU(0.2), **+ PE[tta]**,
# a GRUCell; then two linear heads (mu, log-variance) or, for the generator, an output MLP.
# The initial hidden state is a linear map of the sentence feature (`z2init`).

# %%
class MyGaussianGRU(nn.Module):
    """prior / posterior: input -> MLP (+ PE) -> GRUCell -> (mu, logvar)."""

    def __init__(self, text_size, d_in, H, Z):
        super().__init__()
        self.init = nn.Linear(text_size, H)
        self.lin, self.norm = nn.Linear(d_in, H), nn.LayerNorm(H)
        self.gru = nn.GRUCell(H, H)
        self.mu, self.logvar = nn.Linear(H, Z), nn.Linear(H, Z)

    def forward(self, x, h, pe):                                 # x (B, d_in), h (B, H), pe (B, H)
        e = F.leaky_relu(self.norm(self.lin(x)), 0.2) + pe     # (B, H)
        h = self.gru(e, h)                                       # (B, H)
        return self.mu(h), self.logvar(h), h                     # (B, Z), (B, Z), (B, H)


class MyGenerator(nn.Module):
    """generator: input -> MLP (+ PE) -> GRUCell -> MLP -> next code."""

    def __init__(self, text_size, d_in, H, C):
        super().__init__()
        self.init = nn.Linear(text_size, H)
        self.lin, self.norm = nn.Linear(d_in, H), nn.LayerNorm(H)
        self.gru = nn.GRUCell(H, H)
        self.out1, self.out_norm, self.out2 = nn.Linear(H, H), nn.LayerNorm(H), nn.Linear(H, C)

    def forward(self, x, h, pe):
        e = F.leaky_relu(self.norm(self.lin(x)), 0.2) + pe     # (B, H)
        h = self.gru(e, h)                                       # (B, H)
        code = self.out2(F.leaky_relu(self.out_norm(self.out1(h)), 0.2))   # (B, C)
        return code, h


def copy_weights(mine, lib):
    """Library names (official ones: emb.0, z2init, gru.0, mu_net, output.0 ...) -> ours."""
    names = {"init": "z2init", "lin": "emb.0", "norm": "emb.1", "gru": "gru.0", "mu": "mu_net",
             "logvar": "logvar_net", "out1": "output.0", "out_norm": "output.1", "out2": "output.3"}
    lib_state = lib.state_dict()
    state = {}
    for key in mine.state_dict():
        module, _, param = key.partition(".")
        state[key] = lib_state[f"{names[module]}.{param}"]
    mine.load_state_dict(state)


my_prior = MyGaussianGRU(H_text, C + A, v.pri_hidden, Z)
my_post = MyGaussianGRU(H_text, C + C + A, v.pos_hidden, Z)
my_gen = MyGenerator(H_text, C + A + Z, v.dec_hidden, C)
copy_weights(my_prior, model.prior)
copy_weights(my_post, model.posterior)
copy_weights(my_gen, model.generator)

# %% [markdown]
# One step (i = 0) by hand, with explicit concatenations, against the library modules' own
# `forward` (the official formulation):

# %%
with torch.no_grad():
    prev = model.start_code.expand(B, C)                         # (B, C) the "previous code" of step 0
    tta = m_lens // 4                                            # (B,) steps left at i = 0
    hp, hq, hd = my_prior.init(sentence), my_post.init(sentence), my_gen.init(sentence)   # (B, H) each
    att, _ = my_att(hd, words, cap_len)                          # (B, A) query = generator state before the step
    z_noise = torch.randn(B, Z)
    mu_p, logvar_p, hp1 = my_prior(torch.cat([prev, att], -1), hp, my_pe[tta])
    mu_q, logvar_q, hq1 = my_post(torch.cat([prev, codes[:, 0], att], -1), hq, my_pe[tta])
    z = mu_q + z_noise * torch.exp(0.5 * logvar_q)               # (B, Z) reparameterisation, posterior z
    code_hat, hd1 = my_gen(torch.cat([prev, att, z], -1), hd, my_pe[tta])

    lib_mu_p, lib_lv_p, _ = model.prior(torch.cat([prev, att], -1), model.prior.get_init_hidden(sentence), tta)
    lib_mu_q, lib_lv_q, _ = model.posterior(torch.cat([prev, codes[:, 0], att], -1),
                                            model.posterior.get_init_hidden(sentence), tta)
    lib_code, _ = model.generator(torch.cat([prev, att, z], -1), model.generator.get_init_hidden(sentence), tta)
for ours, theirs in ((mu_p, lib_mu_p), (logvar_p, lib_lv_p), (mu_q, lib_mu_q), (logvar_q, lib_lv_q),
                     (code_hat, lib_code)):
    torch.testing.assert_close(ours, theirs, atol=1e-5, rtol=1e-5)
print("one step of prior, posterior and generator equals the library's; code_hat", tuple(code_hat.shape))

# %% [markdown]
# ## 5. The whole loop
#
# Repeat the step S times. The previous code is the **target** code under teacher forcing and
# the generator's own (detached) output otherwise ([07 training](07_training.ipynb) mixes the
# two). All noise is drawn up front from one seeded generator, shape (S, B, Z), as the library
# does, so the same seed gives the same z.

# %%
def my_loop(codes, m_lens, teacher_force, seed, use_posterior=True):
    g = torch.Generator().manual_seed(seed)
    eps = torch.randn(codes.shape[1], B, Z, generator=g)        # (S, B, Z) all noise up front
    prev = model.start_code.expand(B, C)
    hp, hq, hd = my_prior.init(sentence), my_post.init(sentence), my_gen.init(sentence)
    out, mus_p, lvs_p, mus_q, lvs_q, alphas = [], [], [], [], [], []
    for i in range(codes.shape[1]):
        tta = (m_lens // 4 - i).clamp(min=0)                      # (B,)
        att, alpha = my_att(hd, words, cap_len)                   # (B, A), (B, L)
        mu_p, lv_p, hp = my_prior(torch.cat([prev, att], -1), hp, my_pe[tta])
        mu, lv = mu_p, lv_p
        if use_posterior:
            mu_q, lv_q, hq = my_post(torch.cat([prev, codes[:, i], att], -1), hq, my_pe[tta])
            mu, lv = mu_q, lv_q
            mus_q.append(mu_q)
            lvs_q.append(lv_q)
        z = mu + eps[i] * torch.exp(0.5 * lv)                     # (B, Z)
        code_hat, hd = my_gen(torch.cat([prev, att, z], -1), hd, my_pe[tta])
        prev = codes[:, i] if teacher_force else code_hat        # (B, C)
        out.append(code_hat)
        mus_p.append(mu_p)
        lvs_p.append(lv_p)
        alphas.append(alpha)
    stack = lambda xs: torch.stack(xs, 1) if xs else None       # noqa: E731  list of (B, .) -> (B, S, .)
    return stack(out), stack(mus_p), stack(lvs_p), stack(mus_q), stack(lvs_q), torch.stack(alphas, -1)


with torch.no_grad():
    for tf in (True, False):
        mine = my_loop(codes, m_lens, teacher_force=tf, seed=7)
        lib = model(word_emb, pos_onehot, cap_len, codes, m_lens, teacher_force=tf,
                    generator=torch.Generator().manual_seed(7))
        for ours, theirs in zip(mine, (lib.codes, lib.mu_pri, lib.logvar_pri, lib.mu_post, lib.logvar_post)):
            torch.testing.assert_close(ours, theirs, atol=1e-4, rtol=1e-4)
        torch.testing.assert_close(mine[5], lib.att_weights[:, :Lmax], atol=1e-5, rtol=1e-5)
    plain = model.plain_loop(word_emb, pos_onehot, cap_len, m_lens, codes=codes, teacher_force=False,
                             generator=torch.Generator().manual_seed(7))
    torch.testing.assert_close(plain.codes, lib.codes, atol=1e-4, rtol=1e-4)
print(f"our {S}-step loop equals TemporalVAE.forward (teacher forcing on and off) and plain_loop; "
      f"codes {tuple(lib.codes.shape)}, attention {tuple(lib.att_weights.shape)}")

# %% [markdown]
# The library's `forward` computes the same numbers faster: everything that does not depend
# on the recurrence (target codes, attention values, biases) is projected for all steps in one
# matmul, and the keys and values once per sequence; the gradient of each weight the loop
# reuses at every step is one matrix product over all steps (`t2mlab/models/deferred.py`),
# and at paper size the large weights are packed once per sequence for the CPU's matrix
# kernels (`t2mlab/models/packed.py`; the README's Speed section has the measurements).
# `plain_loop` is the official formulation, kept for teaching and for the tests.
#
# **Generation** uses the prior's z instead (no target codes, no posterior); `generate` runs
# `max(m_lens) // 4` steps, and each motion is valid for its own `m_len // 4`:

# %%
with torch.no_grad():
    S_gen = int(m_lens.max()) // 4
    mine = my_loop(torch.zeros(B, S_gen, C), m_lens, teacher_force=False, seed=3, use_posterior=False)
    gen = model.generate(word_emb, pos_onehot, cap_len, m_lens, generator=torch.Generator().manual_seed(3))
torch.testing.assert_close(mine[0], gen.codes, atol=1e-4, rtol=1e-4)
print("prior sampling equals TemporalVAE.generate; steps per motion:", gen.lengths.tolist())

# %% [markdown]
# ## 6. KL to a learned prior (Eq. 3)
#
# Unlike a plain VAE, whose prior is N(0, I), T2M's prior is itself a network: at every step
# it predicts a Gaussian from the text and the motion so far. The loss pulls the posterior and
# the prior together (gradients reach both), summed over Z and averaged over the B x S steps
# (the official code's mean; the paper's Eq. 6 writes a sum over the steps, which only rescales
# the KL term's weight λ_KL by the number of steps):
#
# $$KL\left(\mathcal N(\mu_q, \sigma_q^2) \,\|\, \mathcal N(\mu_p, \sigma_p^2)\right) = \sum_z \log\frac{\sigma_p}{\sigma_q} + \frac{\sigma_q^2 + (\mu_q - \mu_p)^2}{2\sigma_p^2} - \frac12$$

# %%
def my_kl(mu_q, logvar_q, mu_p, logvar_p):
    total, n = 0.0, 0
    for b in range(mu_q.shape[0]):
        for s in range(mu_q.shape[1]):                           # one step at a time
            var_q, var_p = logvar_q[b, s].exp(), logvar_p[b, s].exp()
            kl = (0.5 * torch.log(var_p / var_q) + (var_q + (mu_q[b, s] - mu_p[b, s]) ** 2) / (2 * var_p) - 0.5)
            total, n = total + kl.sum(), n + 1
    return total / n


kl_lib = kl_divergence(lib.mu_post, lib.logvar_post, lib.mu_pri, lib.logvar_pri)
kl_mine = my_kl(lib.mu_post, lib.logvar_post, lib.mu_pri, lib.logvar_pri)
torch.testing.assert_close(kl_mine, kl_lib)
# a Monte-Carlo check of the closed form: E_q[log q(z) - log p(z)] with many z ~ q
q = torch.distributions.Normal(lib.mu_post, (0.5 * lib.logvar_post).exp())
p = torch.distributions.Normal(lib.mu_pri, (0.5 * lib.logvar_pri).exp())
zs = q.sample((4000,))                                          # (4000, B, S, Z)
kl_mc = (q.log_prob(zs) - p.log_prob(zs)).sum(-1).mean()
print(f"KL by hand {float(kl_mine):.4f} = kl_divergence {float(kl_lib):.4f}; Monte Carlo {float(kl_mc):.4f}")
assert abs(float(kl_mc) - float(kl_lib)) < 0.05 * float(kl_lib) + 0.05

# %% [markdown]
# ## 7. A trained model's attention
#
# Now the library's pipeline ([07 training](07_training.ipynb) explains it): `train_run` trains
# the autoencoder, text2length and the temporal VAE into `RUN` (smoke: seconds of training, so
# expect rough pictures; lab: about 10 minutes, or seconds if another notebook of the series
# trained the lab run already; a second run of this cell reuses the finished
# stages). We generate codes for our captions from the prior and plot where each step looks.

# %%
summary = train_run(cfg, DATA, RUN, progress=not SMOKE)
trained, _ = load_vae(cfg, RUN)
with torch.no_grad():
    out = trained.generate(word_emb, pos_onehot, cap_len, m_lens, generator=torch.Generator().manual_seed(0))
b = 1                                                           # the second-longest caption
words_b = ["sos"] + [t.split("/")[0] for t in encoded[int(order[b])].tokens] + ["eos"]
w_b = out.att_weights[b, : int(cap_len[b]), : int(out.lengths[b])]   # (L, S) this motion's steps
print(f"VAE: {summary['vae'].get('steps')} steps; each column sums to 1:",
      torch.allclose(w_b.sum(0), torch.ones(w_b.shape[1])))
assert torch.allclose(w_b.sum(0), torch.ones(w_b.shape[1]), atol=1e-5)
plot_word_attention(w_b.numpy(), words_b, caption=texts[int(order[b])])

# %% [markdown]
# **Without the mask.** Build the same trained model with `vae.attention_mask=false` (the
# official behaviour) and count the attention mass that lands on padded positions. In a
# batch, the shorter a caption, the more padding it has:

# %%
official_cfg = apply_overrides(cfg, ["vae.attention_mask=false"])
official = TemporalVAE(official_cfg).eval()
official.load_state_dict(trained.state_dict())
with torch.no_grad():
    out_off = official.generate(word_emb, pos_onehot, cap_len, m_lens, generator=torch.Generator().manual_seed(0))
pad = ~padding_mask(cap_len, out_off.att_weights.shape[1])      # (B, L) True at padded positions
mass = (out_off.att_weights * pad[:, :, None]).sum(1)           # (B, S) per step
mass_masked = (out.att_weights * pad[:, :, None]).sum(1)
pads = (int(cap_len.max()) - cap_len).tolist()
print("padded positions per caption:", pads)
print("mean mass on padding, official (no mask):", [f"{float(m):.2f}" for m in mass.mean(1)])
assert float(mass_masked.abs().max()) == 0.0 and float(mass[-1].mean()) > 0
fig = Figure(figsize=(6, 3), layout="constrained")
ax = fig.add_subplot(1, 1, 1)
ax.bar(range(B), mass.mean(1).numpy(), color="#c44e52", label="no mask (official)")
ax.bar(range(B), mass_masked.mean(1).numpy(), color="#4c72b0", label="mask (t2mlab default)")
ax.set_xticks(range(B), [f"{int(c) - 2} words\n+sos/eos\n+{p} pad" for c, p in zip(cap_len, pads)])
ax.set_ylabel("attention on padding")
ax.set_title("with the mask (t2mlab's default) the mass on padding is exactly 0", fontsize=9)
ax.legend(fontsize=8)
fig

# %% [markdown]
# Every padded position has the same zero feature, hence the same key and the same value
# (`W_v`'s bias); unmasked, it is a constant extra "word" whose weight depends only on how many
# padded rows the batch gave this caption, so the same caption reads differently in different
# batches. The masked model attends only to the caption's words.
#
# ## Summary
#
# * One step of each network is `Linear(cat[...]) -> LayerNorm -> LeakyReLU -> + PE[tta] ->
#   GRUCell`, then Gaussian heads (prior, posterior) or an output MLP (generator); our
#   from-scratch step, loop and prior sampling equal `TemporalVAE.forward`, `.generate` and
#   `.plain_loop` with the same weights and seed.
# * Word attention (Eq. 4) queries the words with the generator's state before the step; the
#   official code has no padding mask, and the printed padding mass shows what that costs.
# * The time-to-arrival sinusoid (Eq. 5) counts steps left, so every motion ends at tta = 1.
# * The KL to the learned prior (Eq. 3) by hand equals `kl_divergence` and a Monte-Carlo
#   estimate.
#
# ## Exercises
#
# 1. "w/o Att" in Table 4: build `wo_att = TemporalVAE(apply_overrides(cfg, ["vae.attention=false"]))`
#    and run its `forward` on this batch (the from-scratch cells of §§3-5 build the full model,
#    so leave them as they are). What replaces `att_i` in the input of each network, and what
#    are `wo_att.attention` and the output's `att_weights`? Train it into its own folder
#    (`train_run(apply_overrides(cfg, [...]), DATA, RUN.parent / "wo_att")`) to see its samples.
# 2. "w/o PoE": build `wo_poe = TemporalVAE(apply_overrides(cfg, ["vae.tta_encoding=false"]))`,
#    copy `model`'s weights into it (`load_state_dict(model.state_dict(), strict=False)`: it
#    lacks only the PE tables) and run `wo_poe(word_emb, pos_onehot, cap_len, codes, m_lens,
#    teacher_force=False, generator=torch.Generator().manual_seed(7))` again with `m_lens + 20`
#    (the loop still runs S = 6 steps and draws the same noise). Do its codes change? Do
#    `model`'s? (`generate` runs `m_len // 4` steps and draws noise for all of them, so there
#    the sequences differ for that reason too.)
# 3. Change the query of `MyAttention` to the generator state *after* the step. Which part of
#    the loop would have to change order, and why is that not possible for the generator?
# 4. Train with `vae.attention_mask=false` and compare the heatmap of the same caption in a
#    batch alone and in a batch with a longer caption.
# 5. Replace the learned prior by N(0, I) in `my_kl` (mu_p = 0, logvar_p = 0): how much larger
#    is the KL of the trained model's posterior, and what would the generator lose? For real
#    posteriors, encode real motions: `encoder, _ = t2mlab.train.autoencoder.load_autoencoder(cfg,
#    RUN)`, codes = `encoder(drop_contacts(motion))` (`t2mlab.models.snippet_autoencoder`) for
#    normalised motions of the training set (`t2mlab.train.dataset`), then
#    `trained(word_emb, pos_onehot, cap_len, codes, m_lens, teacher_force=True)`.
