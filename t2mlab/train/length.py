"""Stage 2: text2length, the motion-length estimator (paper §3.2; official ``train_length_est.py``).

Official facts (official-t2m-code.md §1.2): ``Text2MotionDataset`` with ``is_train`` and its
``max_length`` left at 20, so the label is ``m_len // 4`` where ``m_len`` is ``4 floor(T/4)``
with p = 2/3 or ``4 floor(T/4) - 4`` with p = 1/3 (the double coin); cross entropy over
``length.n_bins`` = 50 bins; Adam at lr 1e-4; ``clip_grad_norm_(0.5)``; batch 64. This stage
is independent of the autoencoder. The official code keeps ``finest.tar`` (lowest val loss)
but generation and evaluation load ``latest.tar``; here the checkpoint holds the latest
weights and the val loss is logged.

Budget: ``length.epochs`` epochs or ``train.length_max_steps`` steps, whichever ends first.
"""

from __future__ import annotations

from pathlib import Path

import torch
import torch.nn.functional as F

from t2mlab.config import resolve_device
from t2mlab.errors import T2MLabError
from t2mlab.models import build_length_estimator
from t2mlab.train.dataset import make_loader
from t2mlab.train.loop import (
    LossLog, ValidationCheck, done_hash, mix_seed, optimisation_step, reused_summary, run_epoch_stage,
    seed_everything, stage_text_datasets,
)

STAGE = "length"


def length_datasets(cfg, ctx) -> dict:
    """Train/val ``TextMotionDataset``s at the official initial max_length (20 frames)."""
    return stage_text_datasets(cfg, ctx, STAGE)


def train_length_estimator(cfg, folder, run_dir, *, progress: bool | str = True, ctx=None, checkpoint_every: int = 200,
                           hook=None) -> dict:
    """Train (or resume, or reuse) the length estimator; writes ``RUN/length/*``.

    The checkpoint's model is ``estimator``. Returns the stage summary (val loss and accuracy).
    """
    from t2mlab.train.runner import prepare_run

    ctx = ctx or prepare_run(cfg, folder, run_dir)
    run_dir = Path(run_dir)
    h = ctx.hashes[STAGE]
    if done_hash(run_dir, STAGE) == h:
        return reused_summary(run_dir, STAGE)
    c, seed, unit = cfg.length, cfg.train.seed, cfg.data.unit_length
    device = resolve_device(cfg)
    seed_everything(mix_seed(seed, STAGE))
    estimator = build_length_estimator(cfg).to(device)
    models = {"estimator": estimator}
    optimizers = {"estimator": torch.optim.Adam(estimator.parameters(), lr=c.lr)}
    ds = length_datasets(cfg, ctx)

    def labels(batch):
        # bins of unit_length frames; m_len < 200 so the label is at most 49 < n_bins
        return (batch["m_len"] // unit).clamp(max=c.n_bins - 1).to(device)  # (B,)

    def logits_of(batch):
        return estimator(batch["word_emb"].to(device), batch["pos_onehot"].to(device), batch["cap_len"])  # (B, n_bins)

    def loader(epoch, start_batch):
        return make_loader(ds["train"], c.batch_size, batch_key="length.batch_size",
                           seed=mix_seed(seed, STAGE, "data"), epoch=epoch, start_batch=start_batch)

    def step(batch, _step):
        logits = logits_of(batch)
        target = labels(batch)
        loss = F.cross_entropy(logits, target)
        optimisation_step(loss, optimizers, models, c.clip)
        acc = (logits.argmax(-1) == target).float().mean()
        return {"loss": float(loss.detach()), "accuracy": float(acc)}

    check = ValidationCheck(STAGE, c.batch_size)

    @torch.no_grad()
    def validate(epoch):
        val = ds.get("val")
        if not check.usable(val, "no validation losses are logged (give the val split more clips, or lower "
                            "length.batch_size)", ds.get("val_error")):
            return None
        estimator.eval()
        total, correct, n = 0.0, 0.0, 0
        for batch in make_loader(val, c.batch_size, batch_key="length.batch_size",
                                 seed=mix_seed(seed, STAGE, "val"), epoch=epoch):
            logits, target = logits_of(batch), labels(batch)
            total += float(F.cross_entropy(logits, target, reduction="sum"))
            correct += float((logits.argmax(-1) == target).sum())
            n += len(target)
        return {"loss": total / n, "accuracy": correct / n}

    log = LossLog(run_dir / STAGE / "losses.csv", ["loss", "accuracy"], cfg.train.log_every)
    return run_epoch_stage(stage=STAGE, run_dir=run_dir, stage_hash=h, models=models,
                           optimizers=optimizers, make_loader=loader, train_step=step, validate=validate,
                           epochs=c.epochs, max_steps=cfg.train.length_max_steps, log=log, progress=progress,
                           checkpoint_every=checkpoint_every, hook=hook)


def load_length_estimator(cfg, run_dir, device: str = "cpu"):
    """The trained length estimator of a run (a finished stage: ``length/DONE``), in eval mode."""
    from t2mlab.train.loop import load_finished_stage, load_stage_weights

    state = load_finished_stage(Path(run_dir), STAGE, "length estimator")
    est = build_length_estimator(cfg)
    load_stage_weights(est, state, "estimator", Path(run_dir), STAGE)
    return est.to(device).eval()


__all__ = ["train_length_estimator", "load_length_estimator", "length_datasets"]
