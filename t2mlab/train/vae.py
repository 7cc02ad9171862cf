"""Stage 3: the temporal VAE with the curriculum (paper §3.3, Eq. 6; official ``train_comp_v6.py``).

Official training scheme (official-t2m-code.md §4, §5), kept:

- **Curriculum** (§5.1): at length L snippets (from ``vae.curriculum_start`` = 10 to
  ``vae.curriculum_end`` = 49) the dataset keeps the items of at least 4L frames
  (``reset_max_len``) and crops them to 4L frames with the official quirks (§8 items 11-13,
  ``TextMotionDataset``); up to ``vae.max_sub_epoch`` epochs per length; after each epoch a
  validation pass (posterior z, no teacher forcing, no gradients) whose summed loss is divided
  by the number of batches used + 1 (official: ``len(val_loader) + 1``, a quirk kept: it scales
  the 0.1 threshold below; with a step budget at most ``VAL_BATCHES`` + 1).
  Early stopping: a new minimum resets the counter; otherwise the counter grows up to
  ``vae.patience`` and the next non-improving epoch ends the length; the length also ends when
  ``val - min >= 0.1``. Then L += 1. Optimisers are not reset between lengths; no LR schedule.
- **Scheduled sampling** (§5.2): teacher forcing is drawn once per batch with probability
  ``vae.tf_ratio`` (0.4) -- here from the step's seeded generator (``teacher_force_coin``).
- **Networks** (§5.4): the movement encoder is frozen in eval mode (codes computed on the fly
  from the frames without foot contacts, detached); the movement decoder is fine-tuned at
  ``lr * dec_lr_scale``; one Adam per network (text encoder, attention, prior, posterior,
  generator, movement decoder) and ``clip_grad_norm_(vae.clip)`` separately per network.
- **Loss** (Eq. 6, §5.3): SmoothL1 on the decoded frames and on the snippet codes plus
  ``lambda_kld`` times the KL to the learned prior (``t2mlab.models.vae_losses``).
- ``vae.snippets=False`` ("w/o SnC"): no autoencoder; every step is one normalised frame
  (the TemporalVAE's frame mode), one reconstruction term. The curriculum still counts
  snippets of 4 frames for the crop, so a step count of 4L frames.

Budgets that bound time (deliberately not official): ``train.vae_max_steps_per_stage``
steps at most per curriculum length and ``train.vae_max_steps`` in total (0 = unbounded);
with a budget, validation uses at most ``VAL_BATCHES`` batches (all of them without, as official).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import torch

from t2mlab.config import resolve_device
from t2mlab.errors import T2MLabError
from t2mlab.models import build_temporal_vae, drop_contacts, start_code, vae_losses
from t2mlab.models.precision import precision_context
from t2mlab.train.dataset import make_loader
from t2mlab.train.loop import (
    LossLog, StepTimer, ValidationCheck, budget_left, done_hash, load_finished_stage, load_stage_weights, mark_done,
    mix_seed, optimisation_step, progress_bar, resume_stage, reused_summary, save_stage, seed_everything,
    stage_summary, stage_text_datasets, step_generator, train_batches,
)

STAGE = "vae"
VAL_BATCHES = 5  # validation batches per epoch when the run has a step budget (all when unbounded, official)
LOSS_COLUMNS = ["loss", "rec_mot", "rec_code", "kl", "teacher_force"]


def teacher_force_coin(seed: int, step: int, tf_ratio: float) -> tuple[bool, torch.Generator]:
    """The step's teacher-forcing decision (p = tf_ratio) and its generator (then used for z noise)."""
    g = step_generator(seed, STAGE, step)
    return bool(torch.rand((), generator=g) < tf_ratio), g


def early_stopping(val: float, min_val: float, stop_cnt: int, patience: int) -> tuple[float, int, str | None]:
    """One epoch of the official curriculum's early stopping (``CompTrainerV6.train``).

    A new minimum resets the counter; otherwise the counter grows while below ``patience``
    and the next non-improving epoch stops the length (the (patience+1)-th in a row); a
    validation loss 0.1 or more above the minimum also stops it. Returns the new
    (min_val, stop_cnt, reason or None).
    """
    if val < min_val:
        min_val, stop_cnt = val, 0
    elif stop_cnt < patience:
        stop_cnt += 1
    else:
        return min_val, stop_cnt, "early stop"
    if val - min_val >= 0.1:
        return min_val, stop_cnt, "val - min >= 0.1"
    return min_val, stop_cnt, None


def val_noise_id(epoch: int, batch: int) -> int | str:
    """Which noise stream batch ``batch`` of the validation pass after ``epoch`` draws its z from.

    ``epoch * 1000 + batch`` below 1000 batches (the numbers every run so far has used); from
    batch 1000 on (e.g. ``vae.batch_size=1`` on HumanML3D's 1,460 validation clips) that number
    would repeat the next epoch's batch ``batch - 1000``, so those batches get an id of their own.
    """
    return epoch * 1000 + batch if batch < 1000 else f"{epoch}/{batch}"


def vae_networks(vae) -> dict:
    """The VAE's networks by official name, each with its own optimiser and gradient clip."""
    nets = {"text_encoder": vae.text_encoder, "prior": vae.prior, "posterior": vae.posterior,
            "generator": vae.generator}
    nets["attention"] = vae.attention if vae.attention is not None else vae.sent_to_att
    return nets


def vae_optimisers(vae, decoder, cfg) -> tuple[dict, dict]:
    """(networks, optimisers) of stage 3 by official name: one Adam per VAE network at ``vae.lr``
    and, with snippets, the movement decoder's at ``vae.lr * vae.dec_lr_scale`` (fine-tuned)."""
    v = cfg.vae
    nets = vae_networks(vae)
    optimizers = {k: torch.optim.Adam(n.parameters(), lr=v.lr) for k, n in nets.items()}
    if decoder is not None:
        nets["movement_decoder"] = decoder
        optimizers["movement_decoder"] = torch.optim.Adam(decoder.parameters(), lr=v.lr * v.dec_lr_scale)
    return nets, optimizers


def vae_batch_losses(vae, encoder, decoder, word_emb, pos_onehot, cap_len, motion, m_lens, *, teacher_force: bool,
                     generator: torch.Generator, cfg, device="cpu", plain: bool = False) -> dict:
    """Eq. 6 losses of one batch, as float32 tensors: the frozen movement encoder's codes (float32,
    no gradient), the VAE pass (``plain=True``: ``plain_loop``, the official per-step formulation
    the bench times as its baseline), the movement decoder, ``vae_losses``; the last three in
    ``train.precision``. With ``vae.snippets=false`` (no encoder) the frames are the steps.

    Shapes: word_emb (B, L, E), pos_onehot (B, L, P), cap_len (B,), motion (B, 4S, D) normalised
    frames, m_lens (B,) frames -> {"loss", "rec_mot", "rec_code", "kl"} scalars.
    """
    v = cfg.vae
    if encoder is not None:
        with torch.no_grad():
            codes = encoder(drop_contacts(motion))  # (B, S, C): frozen, eval mode, float32
    else:
        codes = motion  # (B, 4S, D): w/o SnC, the frames are the steps
    with precision_context(cfg.train.precision, device):  # float32 unless train.precision=bf16
        if plain:
            out = vae.plain_loop(word_emb, pos_onehot, cap_len, m_lens, codes=codes, teacher_force=teacher_force,
                                 generator=generator)
        else:
            out = vae(word_emb, pos_onehot, cap_len, codes, m_lens, teacher_force=teacher_force, generator=generator)
        fake_motion = decoder(out.codes) if decoder is not None else None  # (B, 4S, D)
        losses = vae_losses(out, codes, fake_motion, motion if decoder is not None else None,
                            lambda_kld=v.lambda_kld, lambda_rec_mot=v.lambda_rec_mot, lambda_rec_code=v.lambda_rec_code)
    return {k: x.float() for k, x in losses.items()}


def build_vae_for_training(cfg, run_dir, device):
    """(vae, movement encoder, movement decoder); the autoencoder comes from the run's stage 1."""
    vae = build_temporal_vae(cfg)
    if not cfg.vae.snippets:
        return vae.to(device), None, None
    from t2mlab.train.autoencoder import load_autoencoder

    encoder, decoder = load_autoencoder(cfg, run_dir, device)  # refused unless stage 1 is finished
    for p in encoder.parameters():
        p.requires_grad_(False)  # frozen (official: not in any optimiser)
    vae.set_start_code(start_code(encoder).cpu())  # codes of 4 mean-pose frames (§8 item 4)
    return vae.to(device), encoder, decoder


def require_a_full_batch(cfg, train_ds) -> None:
    """Raise unless some curriculum length has at least ``vae.batch_size`` train items.

    A length with fewer items than a batch is skipped (official ``drop_last``: no batch); when
    every length is, the stage would train zero steps and mark an untrained VAE done. The
    autoencoder and length stages refuse the same situation (``make_loader``).
    """
    v, unit = cfg.vae, cfg.data.unit_length
    # reset_max_len(L) keeps the items of at least L snippets, so the first length has the most
    train_ds.reset_max_len(v.curriculum_start * unit)
    if len(train_ds) < v.batch_size:
        raise T2MLabError(
            f"the temporal VAE would train 0 steps: vae.batch_size={v.batch_size} but the train split has only "
            f"{len(train_ds)} items of at least {v.curriculum_start * unit} frames (curriculum lengths "
            f"{v.curriculum_start}-{v.curriculum_end}), so no length has a full batch; lower vae.batch_size or "
            "vae.curriculum_start, or use a bigger corpus")


def curriculum_datasets(cfg, ctx) -> dict:
    """Train/val ``TextMotionDataset``s of the curriculum (``reset_max_len`` sets the length)."""
    return stage_text_datasets(cfg, ctx, STAGE)


def train_vae(cfg, folder, run_dir, *, progress: bool | str = True, ctx=None, checkpoint_every: int = 200,
              hook=None) -> dict:
    """Train (or resume, or reuse) the temporal VAE with the curriculum; writes ``RUN/vae/*``.

    The checkpoint's models are ``vae`` (TemporalVAE), and with snippets ``movement_decoder``
    (fine-tuned) and ``movement_encoder`` (frozen copy), so generation needs this stage only
    (plus ``length`` for sampled lengths). Returns the summary, including per-length records.
    """
    from t2mlab.train.runner import prepare_run

    ctx = ctx or prepare_run(cfg, folder, run_dir)
    run_dir = Path(run_dir)
    h = ctx.hashes[STAGE]
    if done_hash(run_dir, STAGE) == h:
        return reused_summary(run_dir, STAGE)
    v, t, seed, unit = cfg.vae, cfg.train, cfg.train.seed, cfg.data.unit_length
    device = resolve_device(cfg)
    seed_everything(mix_seed(seed, STAGE))
    vae, encoder, decoder = build_vae_for_training(cfg, run_dir, device)
    nets, optimizers = vae_optimisers(vae, decoder, cfg)
    models = {"vae": vae}
    if decoder is not None:
        models.update(movement_decoder=decoder, movement_encoder=encoder)
    ds = curriculum_datasets(cfg, ctx)
    train_ds, val_ds = ds["train"], ds.get("val")
    check = ValidationCheck(STAGE, v.batch_size)

    def forward(batch, step: int, kind: str):
        if kind == "train":
            tf, g = teacher_force_coin(seed, step, v.tf_ratio)
        else:
            tf, g = False, step_generator(seed, STAGE, step, kind)
        losses = vae_batch_losses(vae, encoder, decoder, batch["word_emb"].to(device), batch["pos_onehot"].to(device),
                                  batch["cap_len"], batch["motion"].to(device), batch["m_len"], teacher_force=tf,
                                  generator=g, cfg=cfg, device=device)
        return losses, tf

    def train_step(batch, step):
        losses, tf = forward(batch, step, "train")
        optimisation_step(losses["loss"], optimizers, nets, v.clip)
        return {**{k: float(x.detach()) for k, x in losses.items()}, "teacher_force": float(tf)}

    @torch.no_grad()
    def validate(epoch):
        # official: networks stay in train mode (they have no dropout), posterior z, tf 0
        consequence = ("each curriculum length then ends on vae.max_sub_epoch or a step budget only" if val_ds is None
                       else "as in the official code its loss then counts as 0, so a length stops after patience + 2 "
                            "epochs (lower vae.batch_size or give the dataset more val clips)")
        if not check.usable(val_ds, consequence, ds.get("val_error"), f" of at least {prog['length'] * unit} frames"):
            return None
        sums, n = {}, 0
        loader = make_loader(val_ds, v.batch_size, batch_key="vae.batch_size", seed=mix_seed(seed, STAGE, "val"),
                             epoch=epoch)
        for i, batch in enumerate(loader):
            if val_cap is not None and i >= val_cap:
                break
            losses, _ = forward(batch, val_noise_id(epoch, i), "val")
            for k, x in losses.items():
                sums[k] = sums.get(k, 0.0) + float(x)
            n += 1
        return {k: x / (n + 1) for k, x in sums.items()}  # official: len(val_loader) + 1 (n batches used here)

    require_a_full_batch(cfg, train_ds)
    budgeted = t.vae_max_steps > 0 or t.vae_max_steps_per_stage > 0
    val_cap = VAL_BATCHES if budgeted else None
    log = LossLog(run_dir / STAGE / "losses.csv", LOSS_COLUMNS, t.log_every)
    prog = {"step": 0, "epoch": 0, "length": v.curriculum_start, "epoch_in_length": 0, "batch": 0,
            "length_steps": 0, "min_val": math.inf, "stop_cnt": 0, "seconds": 0.0, "lengths": [],
            "last": {}, "timer": None}  # the last step's losses and the step timer ride in the checkpoint
    resume_stage(run_dir, STAGE, models, optimizers, log, prog)
    timer = StepTimer(prog["timer"])
    t0, seconds0 = time.perf_counter(), prog["seconds"]
    bar = progress_bar(t.vae_max_steps or None, STAGE, progress, initial=prog["step"])

    def save():
        prog["seconds"] = seconds0 + time.perf_counter() - t0
        prog["timer"] = timer.state()
        save_stage(run_dir, STAGE, h, models, optimizers, prog, log)

    def next_length(reason: str):
        prog["lengths"].append({"length": prog["length"], "epochs": prog["epoch_in_length"],
                                "steps": prog["length_steps"],
                                "min_val": None if math.isinf(prog["min_val"]) else prog["min_val"],
                                "items": len(train_ds), "end": reason})
        prog.update(length=prog["length"] + 1, epoch_in_length=0, batch=0, length_steps=0, min_val=math.inf,
                    stop_cnt=0)

    def spent() -> bool:  # this length's or the total step budget
        return not (budget_left(prog["length_steps"], t.vae_max_steps_per_stage)
                    and budget_left(prog["step"], t.vae_max_steps))

    try:
        # prog["batch"] > 0 with the total budget spent: resumed from a checkpoint taken on its last
        # step, before that epoch's validation and stopping decision, which still have to run
        while (prog["length"] <= v.curriculum_end
               and (budget_left(prog["step"], t.vae_max_steps) or prog["batch"] > 0)):
            L = prog["length"]
            train_ds.reset_max_len(L * unit)
            if val_ds is not None:
                val_ds.reset_max_len(L * unit)
            if len(train_ds) < v.batch_size:
                # official drop_last would give no batch at all: nothing to train at this length
                next_length("fewer items than one batch")
                save()
                continue
            bar.set_description(f"{STAGE} L={L}")
            stop = None
            while stop is None:
                # modes are set here, outside the timed steps; validation keeps them (the official
                # networks stay in train mode there, and have no dropout)
                vae.train()
                if decoder is not None:
                    decoder.train()
                    encoder.eval()
                loader = ()  # spent already: resumed from a checkpoint on a budget's last step
                if not spent():
                    loader = make_loader(train_ds, v.batch_size, batch_key="vae.batch_size",
                                         seed=mix_seed(seed, STAGE, "data", L), epoch=prog["epoch"],
                                         start_batch=prog["batch"])
                train_batches(loader, train_step, prog, stage=STAGE, run_dir=run_dir, log=log, bar=bar, timer=timer,
                              save=save, checkpoint_every=checkpoint_every, hook=hook, spent=spent, length=L,
                              counters=("step", "batch", "length_steps"))
                val = validate(prog["epoch"])
                if val is not None:
                    log.add_val(prog["step"], prog["epoch"], L, val)
                    score = val["loss"]
                else:
                    # official: a val split with fewer items than a batch gives drop_last no batch,
                    # so its loss is 0 / (0 + 1) = 0 every epoch and the length stops after
                    # patience + 2 epochs; nothing is logged for it here (no split, no stopping)
                    score = None if val_ds is None else 0.0
                if score is not None:
                    prog["min_val"], prog["stop_cnt"], stop = early_stopping(
                        score, prog["min_val"], prog["stop_cnt"], v.patience)
                prog["epoch"] += 1
                prog["epoch_in_length"] += 1
                prog["batch"] = 0
                if stop is None and prog["epoch_in_length"] >= v.max_sub_epoch:
                    stop = "max_sub_epoch"
                if stop is None and not budget_left(prog["length_steps"], t.vae_max_steps_per_stage):
                    stop = "step budget per length"
                if stop is None and not budget_left(prog["step"], t.vae_max_steps):
                    stop = "total step budget"
                if stop is not None:
                    next_length(stop)  # decided and recorded before saving: a resume never repeats it
                save()
    finally:
        bar.close()
    save()
    summary = {**stage_summary(prog, timer),
               # the longest length actually trained (a length with fewer items than a batch is skipped)
               "final_length": max((x["length"] for x in prog["lengths"] if x["steps"] > 0), default=None),
               # every length up to curriculum_end was visited (no total-budget cut)
               "reached_end": bool(prog["lengths"]) and prog["lengths"][-1]["length"] >= v.curriculum_end,
               "lengths": prog["lengths"]}
    mark_done(run_dir, STAGE, h, summary)
    return summary


def load_vae(cfg, run_dir, device: str = "cpu"):
    """(TemporalVAE, movement decoder or None) of a trained run (a finished stage: ``vae/DONE``), in eval mode.

    Its users that de-normalise the output (``generate.load_run``, the protocol's
    ``MotionGenerator.from_run``) read the run's mean/std with ``train.runner.load_meta_stats``.
    """
    state = load_finished_stage(Path(run_dir), STAGE, "temporal VAE")
    vae = build_temporal_vae(cfg)
    load_stage_weights(vae, state, "vae", Path(run_dir), STAGE)
    decoder = None
    if cfg.vae.snippets:
        from t2mlab.models import build_movement_autoencoder

        _, decoder = build_movement_autoencoder(cfg)
        load_stage_weights(decoder, state, "movement_decoder", Path(run_dir), STAGE)
        decoder = decoder.to(device).eval()
    return vae.to(device).eval(), decoder


__all__ = ["train_vae", "load_vae", "teacher_force_coin", "early_stopping", "vae_networks", "curriculum_datasets", "VAL_BATCHES",
           "require_a_full_batch"]
