"""Timing of one temporal-VAE training step and one generated batch (issue: speed section).

The reference figures are the official per-step implementation on the project's 2-core CPU:
4.2 s per training step at paper size (batch 32, 49 snippets) and 0.97 s per generated batch
of 32. A training step here is exactly what the trainer does per batch: frozen movement
encoder, text encoder + VAE loop (autoregressive, the 60% case of scheduled sampling), movement
decoder, Eq. 6 losses, backward, per-network gradient clipping and the Adam steps.
Inputs are random (timing does not depend on values). ``vae_step_functions`` gives the two
units of work as callables, for ``t2mlab.bench`` (medians, FLOP counts, same-run baselines).
"""

from __future__ import annotations

import torch

from t2mlab.models import (build_movement_autoencoder, build_temporal_vae, drop_contacts,
                           start_code, vae_losses)
from t2mlab.models.precision import PRECISIONS, precision_context  # noqa: F401 (re-exported)


def vae_step_functions(cfg, batch_size: int = 32, steps: int = 49, caption_len: int = 22,
                       teacher_force: bool = False, seed: int = 0, plain: bool = False,
                       precision: str = "float32"):
    """``(train_step, generate)``: zero-argument callables doing one unit of work each.

    ``train_step`` is one optimisation step of the VAE stage (the trainer's ``train_step``:
    frozen encoder, VAE pass, decoder, Eq. 6, backward, per-network clip, Adam); ``generate``
    is one batch of ``vae.generate`` from the prior plus the movement decoder, in inference
    mode. ``plain=True`` uses ``TemporalVAE.plain_loop`` (the official per-step formulation).
    ``precision="bf16"`` runs the forward passes under ``precision_context("bf16")``.
    The modules are in train mode for ``train_step`` and eval mode for ``generate``.

    Shapes: the random inputs are word_emb (B, L, E), motion (B, 4S, D), m_lens (B,) = 4S.
    """
    precision_context(precision)  # checks the name before anything is built
    torch.manual_seed(seed)
    g = torch.Generator().manual_seed(seed)
    B, S, L = batch_size, steps, caption_len
    D, E, P = cfg.data.dim_pose, cfg.text.word_dim, cfg.text.pos_dim
    vae = build_temporal_vae(cfg)
    unit = vae.unit
    motion = torch.randn(B, unit * S, D, generator=g)  # (B, 4S, D)
    word_emb = torch.randn(B, L, E, generator=g)  # (B, L, E)
    pos = torch.zeros(B, L, P)  # (B, L, P)
    pos[..., 0] = 1
    cap_len = torch.randint(max(1, L // 2), L + 1, (B,), generator=g)
    cap_len[0] = L
    m_lens = torch.full((B,), unit * S)
    if cfg.vae.snippets:
        enc, dec = build_movement_autoencoder(cfg)
        enc.eval()
        for p in enc.parameters():
            p.requires_grad_(False)  # frozen, as in the trainer
        vae.set_start_code(start_code(enc))
        nets = [vae.text_encoder, vae.attention, vae.sent_to_att, vae.prior, vae.posterior,
                vae.generator, dec]
    else:
        enc = dec = None
        nets = [vae.text_encoder, vae.attention, vae.sent_to_att, vae.prior, vae.posterior,
                vae.generator]
    nets = [n for n in nets if n is not None]
    v = cfg.vae
    opts = [torch.optim.Adam(n.parameters(), lr=v.lr * (v.dec_lr_scale if n is dec else 1.0)) for n in nets]

    def train_step():
        vae.train()
        if dec is not None:
            dec.train()
        with precision_context(precision):
            if enc is not None:
                with torch.no_grad():
                    codes = enc(drop_contacts(motion)).float()  # (B, S, C)
            else:
                codes = motion
            if plain:
                out = vae.plain_loop(word_emb, pos, cap_len, m_lens, codes=codes, teacher_force=teacher_force,
                                     generator=g)
            else:
                out = vae(word_emb, pos, cap_len, codes, m_lens, teacher_force, generator=g)
            fake = dec(out.codes) if dec is not None else None  # (B, 4S, D)
            losses = vae_losses(out, codes, fake, motion if dec is not None else None, lambda_kld=v.lambda_kld,
                                lambda_rec_mot=v.lambda_rec_mot, lambda_rec_code=v.lambda_rec_code)
        for o in opts:
            o.zero_grad(set_to_none=True)
        losses["loss"].backward()
        for n in nets:
            torch.nn.utils.clip_grad_norm_(n.parameters(), cfg.vae.clip)
        for o in opts:
            o.step()

    def generate():
        vae.eval()
        if dec is not None:
            dec.eval()
        with torch.inference_mode(), precision_context(precision):
            if plain:
                out = vae.plain_loop(word_emb, pos, cap_len, m_lens, generator=g)
            else:
                out = vae.generate(word_emb, pos, cap_len, m_lens, generator=g)
            if dec is not None:
                dec(out.codes)  # (B, 4S, D)

    return train_step, generate

