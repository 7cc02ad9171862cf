"""Stage 1: the snippet autoencoder (paper §3.1, Eq. 2; official ``train_decomp_v3.py``).

Official facts (official-t2m-code.md §1.2): windows of ``autoencoder.window`` frames (README
24) from every train motion (``MotionDatasetV2``), normalised with the meta std; two Adam
optimisers (encoder, decoder) at lr 1e-4, no gradient clipping; loss
``L1(recon, motion) + 0.001 mean|c| + 0.001 L1(c[1:], c[:-1])``; the encoder is in train
mode, so its dropout (0.2) is active. The encoder sees the features without the 4 foot
contacts; the decoder predicts all D.

Budget: ``autoencoder.epochs`` epochs or ``train.autoencoder_max_steps`` steps, whichever
ends first. Validation (the val split's windows -- at most ``VAL_BATCHES`` batches when the
stage has a step budget --, encoder in eval mode) runs after each epoch and is logged to ``losses.csv``; the official trainer also
validates, and downstream stages use the latest weights either way.
"""

from __future__ import annotations

from pathlib import Path

import torch

from t2mlab.config import resolve_device
from t2mlab.errors import T2MLabError
from t2mlab.models import autoencoder_loss, build_movement_autoencoder, drop_contacts
from t2mlab.train.dataset import MotionWindowDataset, make_loader
from t2mlab.train.loop import (
    LossLog, ValidationCheck, done_hash, mix_seed, optimisation_step, reused_summary, run_epoch_stage,
    seed_everything,
)

STAGE = "autoencoder"
VAL_BATCHES = 50  # validation is a monitor only; a fixed subset keeps its cost bounded


def train_autoencoder(cfg, folder, run_dir, *, progress: bool | str = True, ctx=None, checkpoint_every: int = 200,
                      hook=None) -> dict:
    """Train (or resume, or reuse) the snippet autoencoder of the run in ``run_dir``.

    Writes ``RUN/autoencoder/{checkpoint.pt, losses.csv, DONE}``; the checkpoint's models are
    ``movement_encoder`` and ``movement_decoder``. Returns the stage summary.
    """
    from t2mlab.train.runner import prepare_run

    if not cfg.vae.snippets:
        raise T2MLabError("vae.snippets=false (w/o SnC) trains the temporal VAE on frames, without the snippet "
                          "autoencoder; leave the autoencoder stage out (--stage length / --stage vae)")
    ctx = ctx or prepare_run(cfg, folder, run_dir)
    run_dir = Path(run_dir)
    h = ctx.hashes[STAGE]
    if done_hash(run_dir, STAGE) == h:
        return reused_summary(run_dir, STAGE)
    a, seed = cfg.autoencoder, cfg.train.seed
    device = resolve_device(cfg)
    seed_everything(mix_seed(seed, STAGE))
    encoder, decoder = build_movement_autoencoder(cfg)
    encoder.to(device)
    decoder.to(device)
    models = {"movement_encoder": encoder, "movement_decoder": decoder}
    optimizers = {"movement_encoder": torch.optim.Adam(encoder.parameters(), lr=a.lr),
                  "movement_decoder": torch.optim.Adam(decoder.parameters(), lr=a.lr)}
    train_ds = MotionWindowDataset(ctx.folder, "train", ctx.mean, ctx.std, a.window)
    val_error = None
    try:
        val_ds = MotionWindowDataset(ctx.folder, "val", ctx.mean, ctx.std, a.window)
    except T2MLabError as err:
        val_ds, val_error = None, str(err)  # a tiny corpus may have no val motion longer than the window
    check = ValidationCheck(STAGE, a.batch_size)

    def loader(epoch, start_batch):
        return make_loader(train_ds, a.batch_size, batch_key="autoencoder.batch_size",
                           seed=mix_seed(seed, STAGE, "data"), epoch=epoch, start_batch=start_batch)

    def losses(motion):
        codes = encoder(drop_contacts(motion))  # (B, W/4, C)
        recon = decoder(codes)  # (B, W, D)
        return autoencoder_loss(recon, motion, codes, a.lambda_sparsity, a.lambda_smooth)

    def step(batch, _step):
        motion = batch["motion"].to(device)  # (B, W, D)
        out = losses(motion)
        optimisation_step(out["loss"], optimizers)  # official: no gradient clipping in stage 1
        return {k: float(v.detach()) for k, v in out.items()}

    @torch.no_grad()
    def validate(epoch):
        if not check.usable(val_ds, "no validation losses are logged (give the dataset val motions longer than "
                            "the window, or lower autoencoder.batch_size)", val_error):
            return None
        encoder.eval()
        decoder.eval()
        sums, n = {}, 0
        val_loader = make_loader(val_ds, a.batch_size, batch_key="autoencoder.batch_size",
                                 seed=mix_seed(seed, STAGE, "val"), epoch=0)
        for i, batch in enumerate(val_loader):
            if cfg.train.autoencoder_max_steps > 0 and i >= VAL_BATCHES:
                break
            out = losses(batch["motion"].to(device))
            for k, v in out.items():
                sums[k] = sums.get(k, 0.0) + float(v)
            n += 1
        return {k: v / n for k, v in sums.items()}

    log = LossLog(run_dir / STAGE / "losses.csv", ["loss", "rec", "sparsity", "smooth"], cfg.train.log_every)
    return run_epoch_stage(stage=STAGE, run_dir=run_dir, stage_hash=h, models=models,
                           optimizers=optimizers, make_loader=loader, train_step=step, validate=validate,
                           epochs=a.epochs, max_steps=cfg.train.autoencoder_max_steps, log=log,
                           progress=progress, checkpoint_every=checkpoint_every, hook=hook)


def load_autoencoder(cfg, run_dir, device: str = "cpu"):
    """The trained (encoder, decoder) of a run, in eval mode: a finished stage only (its DONE marker)."""
    from t2mlab.train.loop import load_finished_stage, load_stage_weights

    state = load_finished_stage(Path(run_dir), STAGE, "snippet autoencoder")
    encoder, decoder = build_movement_autoencoder(cfg)
    load_stage_weights(encoder, state, "movement_encoder", Path(run_dir), STAGE)
    load_stage_weights(decoder, state, "movement_decoder", Path(run_dir), STAGE)
    return encoder.to(device).eval(), decoder.to(device).eval()


__all__ = ["train_autoencoder", "load_autoencoder"]
