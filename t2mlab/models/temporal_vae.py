"""Temporal VAE: prior, posterior and generator GRUs that write snippet codes (§3.3, Eq. 3-6).

Official classes ``TextDecoder`` (used as prior and posterior), ``TextVAEDecoder`` (the
generator), ``PositionalEncoding`` and the per-step loop of ``CompTrainerV6.forward`` /
``.generate`` (fact sheet §4). At step i (i = 0 .. S-1):

    att_i, w_i  = attention(query = generator hidden BEFORE this step, words)      Eq. 4
    tta_i       = m_len // unit - i   (remaining steps, current one included)      Eq. 5
    posterior   : emb(cat[prev, code_i, att_i]) + PE[tta_i] -> GRU -> mu_q, logvar_q
    prior       : emb(cat[prev, att_i])         + PE[tta_i] -> GRU -> mu_p, logvar_p
    z_i         = mu + eps * exp(logvar / 2)   (posterior in training, prior when generating)
    generator   : emb(cat[prev, att_i, z_i])    + PE[tta_i] -> GRU -> output MLP -> code_hat_i
    prev        = code_i (teacher forcing) or code_hat_i, detached

``prev`` starts as the movement encoder's code for 4 zero (= mean-pose) frames
(``start_code`` buffer; set it with ``set_start_code``). Initial hidden states are separate
linear maps (``z2init``) of the sentence feature. KL (Eq. 3) is between the two diagonal
Gaussians, summed over Z and averaged over S * B as in the official code.

To learn the loop, read ``TemporalVAE.plain_loop`` first: it is the official formulation, step
by step as above. ``forward`` and ``generate`` run the same mathematics faster (``_loop``, whose
docstring says how); tests check that both give the same values and gradients.
Opt-in bfloat16 (changes numerics; float32 is the default): call ``forward``/``generate``
inside ``torch.autocast(device, dtype=torch.bfloat16)`` (``train.precision=bf16``, ``models.precision``);
every loop weight is then cast once per sequence, not at every step (``deferred.py``).

Attention padding mask: ``vae.attention_mask=True`` (default) keeps padded words out of the
softmax (Eq. 4 over the caption's words); the official code has no mask, so padded words take
some attention mass in mixed-length training batches (``official_config`` turns it off).

Ablation switches (config fields): ``vae.attention=False`` replaces the attentive vector by
a learned projection ``sent_to_att`` of the sentence feature, the same at every step;
``vae.tta_encoding=False`` drops PE[tta] in all three networks; ``text.pos_tags=False``
gives the text encoder no POS input; ``vae.snippets=False`` makes every step one pose frame:
the "code" is the D-dim normalised frame (C = D, all inputs and the generator output widen
to D, no autoencoder), tta counts frames (unit 1) and the start input is the zero (mean) frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from t2mlab.errors import T2MLabError
from t2mlab.models.attention import AttLayer, padding_mask
from t2mlab.models.common import init_weight, linear_ln_lrelu
from t2mlab.models.deferred import DeferredOperand, DeferredWeight, autocast_dtype, gru_cell
from t2mlab.models.packed import worth_packing
from t2mlab.models.text_encoder import TextEncoderBiGRU


class PositionalEncoding(nn.Module):
    """Sinusoid table PE[p, 2i] = sin(p / 10000^(2i/d)), PE[p, 2i+1] = cos(...) (Eq. 5).

    Shapes: tta (...) int64 -> (..., d). The table is a (persistent) buffer, as official.
    """

    def __init__(self, d_model: int, max_len: int = 300):
        super().__init__()
        pe = torch.zeros(max_len, d_model)
        position = torch.arange(max_len, dtype=torch.float32).unsqueeze(1)  # (max_len, 1)
        div = torch.exp(torch.arange(0, d_model, 2, dtype=torch.float32) * (-math.log(10000.0) / d_model))
        pe[:, 0::2] = torch.sin(position * div)
        pe[:, 1::2] = torch.cos(position * div)[:, : d_model // 2]
        self.register_buffer("pe", pe)

    def forward(self, tta: torch.Tensor) -> torch.Tensor:
        return self.pe[tta]


class _RecurrentCell(nn.Module):
    """Shared part of prior/posterior/generator: emb MLP (+ PE) -> stacked GRUCells, z2init."""

    def __init__(self, text_size: int, input_size: int, hidden_size: int, n_layers: int,
                 tta_encoding: bool, pe_max_len: int):
        super().__init__()
        self.input_size, self.hidden_size, self.n_layers = input_size, hidden_size, n_layers
        self.emb = nn.Sequential(*linear_ln_lrelu(input_size, hidden_size))
        self.z2init = nn.Linear(text_size, hidden_size * n_layers)
        self.gru = nn.ModuleList([nn.GRUCell(hidden_size, hidden_size) for _ in range(n_layers)])
        self.positional_encoder = PositionalEncoding(hidden_size, pe_max_len) if tta_encoding else None
        self.emb.apply(init_weight)
        self.z2init.apply(init_weight)

    def get_init_hidden(self, sentence: torch.Tensor) -> list[torch.Tensor]:
        """Sentence feature (B, 2H_text) -> n_layers hidden states (B, H), no nonlinearity."""
        return list(self.z2init(sentence).split(self.hidden_size, dim=-1))

    def pe(self, tta: torch.Tensor) -> torch.Tensor | None:
        return None if self.positional_encoder is None else self.positional_encoder(tta)

    def deferred_gru_weights(self) -> list[tuple[DeferredWeight, DeferredWeight]] | None:
        """Per-layer (W_ih, W_hh) for one sequence: one-GEMM weight gradients in training,
        packed once per sequence for every step's product (training and inference), and
        cast once per sequence under bf16 autocast (``deferred.py``, ``packed.py``).

        None in float32 inference with unpacked (small) weights: there is no gradient to defer,
        no cast and no packing, so ``nn.GRUCell`` runs the same maths in one fused call.
        """
        w = self.gru[0].weight_hh
        if (not torch.is_grad_enabled() and autocast_dtype(w.device.type) is None
                and not worth_packing(w)):
            return None
        return [(DeferredWeight(layer.weight_ih), DeferredWeight(layer.weight_hh)) for layer in self.gru]

    def cell(self, pre: torch.Tensor, hidden: list[torch.Tensor], pe: torch.Tensor | None,
             gru_weights=None) -> list[torch.Tensor]:
        """One step from the input Linear's output ``pre`` (B, H): LN, LReLU, + PE, GRU stack.

        Layers are properly stacked (layer k's output is layer k+1's input). The official
        ``TextDecoder`` feeds every layer the same input (a bug that only shows with
        n_layers > 1; the released models have 1 layer). ``gru_weights`` (from
        ``deferred_gru_weights``) selects the same GRU maths with batched weight gradients.
        """
        h = self.emb[2](self.emb[1](pre))  # (B, H)
        if pe is not None:
            h = h + pe  # time-to-arrival encoding added after the input MLP (§4.4)
        new = []
        for k, (layer, h_prev) in enumerate(zip(self.gru, hidden)):
            if gru_weights is None:
                h = layer(h, h_prev)  # (B, H)
            else:
                w_ih, w_hh = gru_weights[k]
                h = gru_cell(h, h_prev, w_ih, w_hh, layer.bias_ih, layer.bias_hh)  # (B, H)
            new.append(h)
        return new

    def step(self, inputs: torch.Tensor, hidden: list[torch.Tensor], tta: torch.Tensor
             ) -> list[torch.Tensor]:
        """The plain (official-style) step: inputs (B, input_size) -> new hidden list."""
        return self.cell(self.emb[0](inputs), hidden, self.pe(tta))


class TextDecoder(_RecurrentCell):
    """Prior / posterior network (official ``TextDecoder``): a GRU that outputs N(mu, sigma).

    Shapes:
        inputs (B, input_size), hidden n_layers x (B, H), tta (B,) ->
        mu (B, Z), logvar (B, Z), new hidden.
    """

    def __init__(self, text_size: int, input_size: int, output_size: int, hidden_size: int,
                 n_layers: int = 1, tta_encoding: bool = True, pe_max_len: int = 300):
        super().__init__(text_size, input_size, hidden_size, n_layers, tta_encoding, pe_max_len)
        self.mu_net = nn.Linear(hidden_size, output_size)
        self.logvar_net = nn.Linear(hidden_size, output_size)
        self.mu_net.apply(init_weight)
        self.logvar_net.apply(init_weight)

    def gaussian_weights(self) -> tuple[torch.Tensor, torch.Tensor]:
        """mu_net and logvar_net stacked, (2Z, H) and (2Z,), so both heads are one matmul."""
        return (torch.cat([self.mu_net.weight, self.logvar_net.weight], 0),
                torch.cat([self.mu_net.bias, self.logvar_net.bias], 0))

    def gaussian(self, top: torch.Tensor, weights=None) -> tuple[torch.Tensor, torch.Tensor]:
        """Top hidden (..., H) -> mu, logvar (..., Z); pass ``gaussian_weights()`` in loops."""
        w, b = self.gaussian_weights() if weights is None else weights
        return F.linear(top, w, b).chunk(2, dim=-1)

    def forward(self, inputs, hidden, tta):
        hidden = self.step(inputs, hidden, tta)
        mu, logvar = self.gaussian(hidden[-1])
        return mu, logvar, hidden


class TextVAEDecoder(_RecurrentCell):
    """Generator network (official ``TextVAEDecoder``): a GRU that outputs the next code.

    The official ``forward`` also takes ``last_pred`` and ignores it (its residual is commented
    out), so the output is an absolute code; here the argument is simply absent.

    Shapes:
        inputs (B, input_size), hidden n_layers x (B, H), tta (B,) -> code (B, C), new hidden.
    """

    def __init__(self, text_size: int, input_size: int, output_size: int, hidden_size: int,
                 n_layers: int = 1, tta_encoding: bool = True, pe_max_len: int = 300):
        super().__init__(text_size, input_size, hidden_size, n_layers, tta_encoding, pe_max_len)
        self.output = nn.Sequential(*linear_ln_lrelu(hidden_size, hidden_size),
                                    nn.Linear(hidden_size, output_size))
        self.output.apply(init_weight)

    def forward(self, inputs, hidden, tta):
        hidden = self.step(inputs, hidden, tta)
        return self.output(hidden[-1]), hidden


def kl_divergence(mu_q: torch.Tensor, logvar_q: torch.Tensor, mu_p: torch.Tensor,
                  logvar_p: torch.Tensor) -> torch.Tensor:
    """KL(N(mu_q, var_q) || N(mu_p, var_p)) summed over Z, averaged over all other positions.

    Eq. 3's KL term as the official ``kl_criterion``: gradients reach both distributions.

    Shapes: all (..., Z) -> scalar.
    """
    kld = (0.5 * (logvar_p - logvar_q)
           + (logvar_q.exp() + (mu_q - mu_p) ** 2) / (2 * logvar_p.exp()) - 0.5)
    return kld.sum() / (mu_q.numel() // mu_q.shape[-1])


@dataclass
class VAEOutput:
    """What one pass of the temporal VAE returns.

    Shapes: codes (B, S, C); mu/logvar (B, S, Z) (posterior ones None when generating);
    att_weights (B, L, S) or None when ``vae.attention`` is off; lengths (B,) steps.
    """

    codes: torch.Tensor
    mu_pri: torch.Tensor
    logvar_pri: torch.Tensor
    mu_post: torch.Tensor | None
    logvar_post: torch.Tensor | None
    att_weights: torch.Tensor | None
    lengths: torch.Tensor


class TemporalVAE(nn.Module):
    """Text encoder + attention + prior + posterior + generator; runs the §4.2 loop.

    Built from a ``RunConfig`` (sizes and switches). ``code_dim`` is C (``autoencoder.latent``)
    with snippets and D (pose features) without; ``unit`` is 4 frames per step or 1.
    """

    def __init__(self, cfg):
        super().__init__()
        v, t = cfg.vae, cfg.text
        self.attention_mask = v.attention_mask
        self.unit = cfg.data.unit_length if v.snippets else 1
        self.code_dim = cfg.autoencoder.latent if v.snippets else cfg.data.dim_pose  # C
        self.pe_max_len = v.pe_max_len
        self.z_dim = v.z_dim
        C, A, Z, text_size = self.code_dim, v.att_dim, v.z_dim, 2 * v.text_hidden
        self.att_dim = A

        self.text_encoder = TextEncoderBiGRU(t.word_dim, t.pos_dim, v.text_hidden,
                                             use_pos=t.pos_tags, official_flip=t.official_flip)
        if v.attention:
            # official builds it with query_dim = dim_pos_hidden but queries it with the
            # generator hidden; dec_hidden is the honest size (equal at paper size)
            self.attention = AttLayer(v.dec_hidden, text_size, A)
            self.sent_to_att = None
        else:
            self.attention = None
            self.sent_to_att = nn.Linear(text_size, A)  # "w/o Att": fixed per sequence
            self.sent_to_att.apply(init_weight)
        common = dict(tta_encoding=v.tta_encoding, pe_max_len=v.pe_max_len)
        self.prior = TextDecoder(text_size, C + A, Z, v.pri_hidden, v.n_layers_pri, **common)
        self.posterior = TextDecoder(text_size, C + C + A, Z, v.pos_hidden, v.n_layers_pos, **common)
        self.generator = TextVAEDecoder(text_size, C + A + Z, C, v.dec_hidden, v.n_layers_dec, **common)
        self.register_buffer("start_code", torch.zeros(C))

    # ----------------------------------------------------------------------- helpers
    def set_start_code(self, code: torch.Tensor) -> None:
        """Store the first 'previous code' (C,): ``snippet_autoencoder.start_code(encoder)``."""
        if code.shape != (self.code_dim,):
            raise T2MLabError(f"start code must have shape ({self.code_dim},), got {tuple(code.shape)}.")
        with torch.no_grad():
            self.start_code.copy_(code.detach())

    def encode_text(self, word_emb, pos_onehot, cap_len):
        """Word features trimmed to the longest caption (as official), sentence, mask, lengths."""
        words, sentence = self.text_encoder(word_emb, pos_onehot, cap_len)  # (B, L, 2H), (B, 2H)
        lengths = torch.as_tensor(cap_len).detach().cpu().long().reshape(-1)
        Lmax = int(lengths.max())
        words = words[:, :Lmax]  # (B, L', 2H): the official encoder pads to the batch maximum
        mask = padding_mask(lengths.to(words.device), Lmax) if self.attention_mask else None
        return words, sentence, mask, Lmax

    def _steps(self, m_lens, B: int, device) -> torch.Tensor:
        """m_lens (B,) frames -> tta0 = m_lens // unit (B,), validated."""
        m = torch.as_tensor(m_lens).detach().cpu().reshape(-1)
        if m.numel() != B:
            raise T2MLabError(f"m_lens has {m.numel()} entries for a batch of {B}; give one per item.")
        steps = m.long() // self.unit
        if int(steps.min()) < 1 or int(steps.max()) >= self.pe_max_len:
            raise T2MLabError(f"motion lengths must give 1..{self.pe_max_len - 1} steps of "
                              f"{self.unit} frames, got {m.tolist()}; fix m_lens.")
        return steps.to(device)

    def _input_weights(self, nets):
        """Split each net's input Linear into per-block weights, stacked over ``nets``.

        Returns W_prev (Hsum, C), W_att (Hsum, A), bias (Hsum,), sizes [H_k]. Block order in
        each concatenated input: prior [prev, att], posterior [prev, code, att],
        generator [prev, att, z] (the official orders).
        """
        C, A = self.code_dim, self.att_dim
        att_cols = {"prior": slice(C, C + A), "posterior": slice(2 * C, 2 * C + A),
                    "generator": slice(C, C + A)}
        W_prev, W_att, bias, sizes = [], [], [], []
        for name in nets:
            lin = getattr(self, name).emb[0]
            W_prev.append(lin.weight[:, :C])
            W_att.append(lin.weight[:, att_cols[name]])
            bias.append(lin.bias)
            sizes.append(lin.out_features)
        return torch.cat(W_prev), torch.cat(W_att), torch.cat(bias), sizes

    # --------------------------------------------------------------------------- loop
    def _loop(self, words, sentence, mask, tta0, codes, S: int, *, teacher_force: bool,
              use_posterior: bool, generator: torch.Generator | None):
        """The §4.2 loop of ``plain_loop``, the same mathematics with fewer and larger products.

        ``use_posterior``: the posterior's z drives the generator (training and validation:
        ``codes`` are the targets) or the prior's (generation: ``codes`` None).

        How it differs from ``plain_loop`` (same values; rounding-level differences):

        - every input layer is a Linear of a concatenation, so it is split into per-block weight
          slices (``_input_weights``); the blocks that do not depend on the recurrence (the
          posterior's target code, the previous code under teacher forcing, the attention-free
          sentence projection, the biases) are projected for all steps in one batched matmul;
        - attention values are pushed through the three input layers once per sequence: the
          softmax weights are linear in V, so ``W_emb @ (w V) = w (V W_emb^T)``, and the keys
          are projected once, not at every step;
        - the prior's mu/logvar (training) and, under teacher forcing, the generator's output
          MLP are applied to all steps at once after the loop;
        - the gradient of every weight used at every step (GRU, previous code, query, z, output
          MLP) and of the per-sequence keys and projected values is one GEMM over all steps
          (``deferred.py``), not S small ones summed;
        - on the CPU each step's small-batch products use weights packed once per sequence for
          the BLAS kernel (``packed.py``; the same products).

        Shapes: words (B, L', 2H_text), sentence (B, 2H_text), mask (B, L') or None, tta0 (B,)
        steps, codes (B, S, C) or None -> codes (B, S, C), mu_p/logvar_p (B, S, Z),
        mu_q/logvar_q (B, S, Z) or None, attention (B, L', S) or None. Inside: L' = the
        longest caption of the batch, Hsum = the summed input-layer widths of the nets run
        (prior, posterior if used, generator), H_n = one net's width, A = ``vae.att_dim``.
        """
        train = use_posterior
        B = sentence.shape[0]
        C, A = self.code_dim, self.att_dim
        dev, dt = sentence.device, sentence.dtype
        nets = ("prior", "posterior", "generator") if train else ("prior", "generator")
        W_prev, W_att, bias, sizes = self._input_weights(nets)

        # time-to-arrival per step; finished items of a mixed-length generation batch are
        # clamped to 0 (their outputs are cropped away; the recurrence is causal)
        steps = torch.arange(S, device=dev)
        tta = (tta0.unsqueeze(0) - steps.unsqueeze(1)).clamp(min=0)  # (S, B)
        pes = {n: getattr(self, n).pe(tta) for n in nets}  # (S, B, H_n) or None

        hidden = {n: getattr(self, n).get_init_hidden(sentence) for n in nets}

        # parts of the input layers that do not depend on the recurrence, for all steps at once
        base = bias.expand(B, -1)  # (B, Hsum)
        if self.attention is not None:
            keys, values = self.attention.precompute(words)  # (B, L', A) x2
            att_proj = torch.matmul(values, W_att.t())  # (B, L', Hsum): W_emb pushed through V
        else:
            att_vec = self.sent_to_att(sentence)  # (B, A), the same at every step
            base = base + att_vec @ W_att.t()  # (B, Hsum)
        pre_all = base.unsqueeze(1).expand(B, S, -1)  # (B, S, Hsum)
        start = self.start_code.to(dt).expand(B, C)  # (B, C)
        if teacher_force:
            prev_seq = torch.cat([start.unsqueeze(1), codes[:, :-1].detach()], dim=1)  # (B, S, C)
            pre_all = pre_all + torch.matmul(prev_seq, W_prev.t())  # (B, S, Hsum)
        if train:
            post_lin = self.posterior.emb[0]
            code_part = torch.matmul(codes, post_lin.weight[:, C:2 * C].t())  # (B, S, H_pos)
            zeros_p = code_part.new_zeros(B, S, sizes[0])
            zeros_g = code_part.new_zeros(B, S, sizes[2])
            pre_all = pre_all + torch.cat([zeros_p, code_part, zeros_g], dim=-1)
        gen_lin = self.generator.emb[0]
        W_z = gen_lin.weight[:, C + A:]  # (H_dec, Z)
        # the net whose z drives the generator: the posterior in training, the prior otherwise
        z_net = self.posterior if train else self.prior
        z_heads = z_net.gaussian_weights()

        # all noise drawn up front on the CPU generator, so a seed gives the same z on any device
        eps = torch.randn(S, B, self.z_dim, generator=generator).to(dev, dt)  # (S, B, Z)

        # every weight used at every step gets one weight-gradient GEMM per sequence
        # (deferred.py); in inference mode these are plain matmuls
        gru_w = {n: getattr(self, n).deferred_gru_weights() for n in nets}
        prev_w = DeferredWeight(W_prev)
        z_w = DeferredWeight(W_z)
        heads_w, heads_b = DeferredWeight(z_heads[0]), z_heads[1]
        out0, out_ln, out_act, out3 = self.generator.output
        out0_w, out3_w = DeferredWeight(out0.weight), DeferredWeight(out3.weight)
        if self.attention is not None:
            q_w, q_b = DeferredWeight(self.attention.W_q.weight), self.attention.W_q.bias
            keys_d, att_proj_d = DeferredOperand(keys), DeferredOperand(att_proj)  # one gradient bmm each

        prev = start
        tops = {n: [] for n in nets}
        mu_q_all, logvar_q_all, mu_p_all, logvar_p_all, fake_all, w_all = [], [], [], [], [], []
        # unbind once: indexing pre_all[:, i] inside the loop would make autograd zero-fill a
        # full (B, S, Hsum) gradient at every step
        pre_steps = pre_all.unbind(1)  # S x (B, Hsum)
        for i in range(S):
            pre = pre_steps[i]  # (B, Hsum)
            if not teacher_force:
                pre = pre + prev_w(prev)  # (B, Hsum)
            if self.attention is not None:
                # query: the generator's top hidden state from BEFORE this step's update
                q = q_w(hidden["generator"][-1]) + q_b  # (B, A)
                w = self.attention.softmax(keys_d.score(q), mask)  # (B, L')
                pre = pre + att_proj_d.mix(w)  # (B, Hsum)
                w_all.append(w)
            parts = dict(zip(nets, pre.split(sizes, dim=-1)))
            pe_i = {n: (None if pes[n] is None else pes[n][i]) for n in nets}

            hidden["prior"] = self.prior.cell(parts["prior"], hidden["prior"], pe_i["prior"], gru_w["prior"])
            tops["prior"].append(hidden["prior"][-1])
            if train:
                hidden["posterior"] = self.posterior.cell(parts["posterior"], hidden["posterior"],
                                                          pe_i["posterior"], gru_w["posterior"])
                mu, logvar = (heads_w(hidden["posterior"][-1]) + heads_b).chunk(2, dim=-1)  # (B, Z) x2
                mu_q_all.append(mu)
                logvar_q_all.append(logvar)
            else:
                mu, logvar = (heads_w(hidden["prior"][-1]) + heads_b).chunk(2, dim=-1)
                mu_p_all.append(mu)
                logvar_p_all.append(logvar)
            z = mu + eps[i] * torch.exp(0.5 * logvar)  # reparameterisation  # (B, Z)
            g_pre = parts["generator"] + z_w(z)  # (B, H_dec)
            hidden["generator"] = self.generator.cell(g_pre, hidden["generator"], pe_i["generator"],
                                                      gru_w["generator"])
            tops["generator"].append(hidden["generator"][-1])
            if not teacher_force:
                # generator.output (Linear, LN, LReLU, Linear) with deferred weights
                top = hidden["generator"][-1]
                fake = out3_w(out_act(out_ln(out0_w(top) + out0.bias))) + out3.bias  # (B, C)
                fake_all.append(fake)
                prev = fake.detach()  # autoregressive input is detached (BPTT via hidden only)

        if teacher_force:
            codes_out = self.generator.output(torch.stack(tops["generator"], 1))  # (B, S, C)
        else:
            codes_out = torch.stack(fake_all, 1)  # (B, S, C)
        if train:
            mu_p, logvar_p = self.prior.gaussian(torch.stack(tops["prior"], 1))  # (B, S, Z)
            mu_q, logvar_q = torch.stack(mu_q_all, 1), torch.stack(logvar_q_all, 1)
        else:
            mu_p, logvar_p = torch.stack(mu_p_all, 1), torch.stack(logvar_p_all, 1)
            mu_q = logvar_q = None
        att = torch.stack(w_all, -1) if w_all else None  # (B, L', S)
        return codes_out, mu_p, logvar_p, mu_q, logvar_q, att

    def plain_loop(self, word_emb: torch.Tensor, pos_onehot: torch.Tensor | None, cap_len, m_lens, *,
                   codes: torch.Tensor | None = None, teacher_force: bool = False,
                   generator: torch.Generator | None = None) -> VAEOutput:
        """The §4.2 loop written the official way (module forwards on concatenated inputs,
        keys and values projected at every step). Same numbers as ``forward`` (codes given:
        posterior z) or ``generate`` (codes None: prior z) for the same generator seed; kept
        for teaching, for the parity tests and as the speed baseline. ``generate``'s argument
        order, with ``codes`` keyword-only (``forward`` takes them before ``m_lens``).

        Shapes:
            word_emb (B, L, E), pos_onehot (B, L, P), cap_len (B,), m_lens (B,) frames,
            codes (B, S, C) or None -> VAEOutput with codes (B, S, C) (S = max(m_lens // unit)
            without codes), mu/logvar (B, S, Z), att_weights (B, L, S).
        """
        B = word_emb.shape[0]
        tta0 = self._steps(m_lens, B, word_emb.device)
        train = codes is not None
        S = codes.shape[1] if train else int(tta0.max())
        words, sent, mask, _ = self.encode_text(word_emb, pos_onehot, cap_len)
        eps = torch.randn(S, B, self.z_dim, generator=generator).to(sent.device, sent.dtype)
        hp = self.prior.get_init_hidden(sent)
        hq = self.posterior.get_init_hidden(sent)
        hd = self.generator.get_init_hidden(sent)
        prev = self.start_code.to(sent.dtype).expand(B, -1)  # (B, C)
        fakes, mqs, lqs, mps, lps, ws = [], [], [], [], [], []
        for i in range(S):
            if self.attention is not None:
                att, w = self.attention(hd[-1], words, mask)  # (B, A), (B, L')
                ws.append(w)
            else:
                att = self.sent_to_att(sent)
            tta = (tta0 - i).clamp(min=0)
            mu_p, lv_p, hp = self.prior(torch.cat([prev, att], -1), hp, tta)
            mps.append(mu_p)
            lps.append(lv_p)
            mu, lv = mu_p, lv_p
            if train:
                mu, lv, hq = self.posterior(torch.cat([prev, codes[:, i], att], -1), hq, tta)
                mqs.append(mu)
                lqs.append(lv)
            z = mu + eps[i] * torch.exp(0.5 * lv)  # (B, Z)
            fake, hd = self.generator(torch.cat([prev, att, z], -1), hd, tta)  # (B, C)
            fakes.append(fake)
            prev = codes[:, i].detach() if (train and teacher_force) else fake.detach()
        att_w = self._pad_words(torch.stack(ws, -1), word_emb.shape[1]) if ws else None
        return VAEOutput(torch.stack(fakes, 1), torch.stack(mps, 1), torch.stack(lps, 1),
                         torch.stack(mqs, 1) if train else None,
                         torch.stack(lqs, 1) if train else None, att_w,
                         tta0.new_full((B,), S) if train else tta0)

    @staticmethod
    def _pad_words(att: torch.Tensor | None, L: int) -> torch.Tensor | None:
        if att is None or att.shape[1] == L:
            return att
        return F.pad(att, (0, 0, 0, L - att.shape[1]))  # (B, L, S): zero weight on padding

    # ------------------------------------------------------------------------ public
    def forward(self, word_emb: torch.Tensor, pos_onehot: torch.Tensor | None, cap_len,
                codes: torch.Tensor, m_lens, teacher_force: bool,
                generator: torch.Generator | None = None) -> VAEOutput:
        """Training / validation pass: the posterior z drives the generator.

        ``codes`` are the target snippet codes of the curriculum window (frames when
        ``vae.snippets`` is off); ``m_lens`` are the full cropped lengths in frames, which
        set time-to-arrival, so ``m_lens // unit >= S`` is required. ``generator`` seeds the
        posterior samples.

        Shapes:
            word_emb (B, L, E), pos_onehot (B, L, P), cap_len (B,), codes (B, S, C),
            m_lens (B,) -> VAEOutput with codes (B, S, C), mu/logvar (B, S, Z),
            att_weights (B, L, S).
        """
        if codes.dim() != 3 or codes.shape[-1] != self.code_dim or codes.shape[0] != word_emb.shape[0]:
            raise T2MLabError(f"codes must be (B, S, {self.code_dim}) for a batch of "
                              f"{word_emb.shape[0]}, got {tuple(codes.shape)}.")
        B, S, _ = codes.shape
        codes = codes.detach()  # targets from the frozen encoder (official: .detach())
        tta0 = self._steps(m_lens, B, codes.device)
        if int(tta0.min()) < S:
            raise T2MLabError(f"every m_lens // {self.unit} must be at least the {S} target steps, "
                              f"got {(tta0 * self.unit).tolist()}; pass the full cropped lengths.")
        words, sentence, mask, _ = self.encode_text(word_emb, pos_onehot, cap_len)
        out = self._loop(words, sentence, mask, tta0, codes, S, teacher_force=bool(teacher_force),
                         use_posterior=True, generator=generator)
        codes_out, mu_p, logvar_p, mu_q, logvar_q, att = out
        return VAEOutput(codes_out, mu_p, logvar_p, mu_q, logvar_q,
                         self._pad_words(att, word_emb.shape[1]), tta0.new_full((B,), S))

    @torch.inference_mode()
    def generate(self, word_emb: torch.Tensor, pos_onehot: torch.Tensor | None, cap_len,
                 m_lens, generator: torch.Generator | None = None) -> VAEOutput:
        """Sample codes from the learned prior for lengths ``m_lens`` (frames).

        Runs ``max(m_lens // unit)`` steps; item b is valid for its first ``lengths[b]``
        steps (zero them or crop them). z is drawn from the prior at every step.

        Shapes:
            word_emb (B, L, E), pos_onehot (B, L, P), cap_len (B,), m_lens (B,) ->
            VAEOutput with codes (B, S, C), mu_pri/logvar_pri (B, S, Z), att_weights (B, L, S).
        """
        B = word_emb.shape[0]
        tta0 = self._steps(m_lens, B, word_emb.device)
        S = int(tta0.max())
        words, sentence, mask, _ = self.encode_text(word_emb, pos_onehot, cap_len)
        codes_out, mu_p, logvar_p, _, _, att = self._loop(words, sentence, mask, tta0, None, S, teacher_force=False,
                                                          use_posterior=False, generator=generator)
        return VAEOutput(codes_out, mu_p, logvar_p, None, None,
                         self._pad_words(att, word_emb.shape[1]), tta0)


def vae_losses(out: VAEOutput, codes: torch.Tensor, fake_motion: torch.Tensor | None,
               motion: torch.Tensor | None, lambda_kld: float = 0.01, lambda_rec_mot: float = 1.0,
               lambda_rec_code: float = 1.0) -> dict[str, torch.Tensor]:
    """Eq. 6 as the official trainer computes it: SmoothL1 means (not L1 sums) and the KL.

    ``fake_motion``/``motion`` are the decoded frames (B, 4S, D) and their target; pass None
    for both in the w/o SnC variant, where the codes ARE the frames and one reconstruction
    term (weighted by ``lambda_rec_mot``) replaces the two.

    Shapes: codes (B, S, C) -> dict of scalars 'loss', 'rec_mot', 'rec_code', 'kl'.
    """
    rec_code = F.smooth_l1_loss(out.codes, codes)
    kl = kl_divergence(out.mu_post, out.logvar_post, out.mu_pri, out.logvar_pri)
    if fake_motion is None:
        rec_mot = rec_code
        loss = lambda_rec_mot * rec_mot + lambda_kld * kl
    else:
        rec_mot = F.smooth_l1_loss(fake_motion, motion)
        loss = lambda_rec_mot * rec_mot + lambda_rec_code * rec_code + lambda_kld * kl
    return {"loss": loss, "rec_mot": rec_mot, "rec_code": rec_code, "kl": kl}
