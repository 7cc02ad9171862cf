"""Load the released official T2M checkpoints into t2mlab modules (fact sheet §1.1, keys JSON).

The official training scripts save one ``.tar`` (a torch pickle) per model folder under
``checkpoints/<t2m|kit>/``; each holds state dicts under fixed keys:

    Decomp_SP001_SM001_H512/model/latest.tar  mov_enc... -> movement_enc, movement_dec
    Comp_v6_KLD01/model/latest.tar            text_enc, att_layer, seq_pri, seq_post, seq_dec,
                                              mov_enc, mov_dec  (KIT: Comp_v6_KLD005)
    length_est_bigru/model/latest.tar         estimator
    text_mot_match/model/finest.tar           text_encoder, motion_encoder, movement_encoder

plus optimizer states and epoch counters. Files are read with ``weights_only=True`` (tensors
and plain containers only) and every state dict is loaded with ``strict=True``; any missing,
unexpected or mis-shaped key is a ``T2MLabError`` naming the entry.

``official_config`` is the ``paper`` preset made to behave exactly like the official code:
no attention padding mask (``vae.attention_mask=false``) and the flipped backward word
states (``text.official_flip=true``, already the default).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import torch
from torch import nn

from t2mlab.checkpoint import load_checkpoint, load_state_strict
from t2mlab.config import RunConfig, preset
from t2mlab.errors import T2MLabError
from t2mlab.models import (build_evaluator, build_length_estimator, build_movement_autoencoder,
                           build_temporal_vae)
from t2mlab.models.snippet_autoencoder import start_code

GENERATOR_NAME = {"t2m": "Comp_v6_KLD01", "kit": "Comp_v6_KLD005"}
FILES = {
    "autoencoder": "Decomp_SP001_SM001_H512/model/latest.tar",
    "length_estimator": "length_est_bigru/model/latest.tar",
    "evaluator": "text_mot_match/model/finest.tar",
}


def official_config(dataset: str = "t2m") -> RunConfig:
    """The official sizes and behaviour (no attention mask) for ``dataset`` 't2m' or 'kit'.

    ``data.dataset=kit`` brings KIT's official constants itself (``config.DATASET_CONSTANTS``:
    length filter 24, curriculum start 6, min_mov_length 6, lambda_kld 0.005).
    """
    return preset("paper", [f"data.dataset={dataset}", "vae.attention_mask=false", "text.official_flip=true"])


def generator_file(dataset: str = "t2m") -> str:
    return f"{GENERATOR_NAME[dataset]}/model/latest.tar"


def _read(path) -> dict:
    return load_checkpoint(path)


def _entry(ckpt: dict, key: str, path):
    if key not in ckpt:
        raise T2MLabError(f"{path} has no {key!r} entry (it has {sorted(ckpt)[:8]}); "
                          "it is not the expected official checkpoint.")
    return ckpt[key]


def load_official_autoencoder(path: str | os.PathLike, cfg: RunConfig | None = None):
    """``Decomp_SP001_SM001_H512/model/latest.tar`` -> (MovementConvEncoder, MovementConvDecoder)."""
    cfg = cfg or official_config()
    ckpt = _read(path)
    enc, dec = build_movement_autoencoder(cfg)
    load_state_strict(enc, _entry(ckpt, "movement_enc", path), "movement_enc", path)
    load_state_strict(dec, _entry(ckpt, "movement_dec", path), "movement_dec", path)
    return enc, dec


def load_official_generator(path: str | os.PathLike, cfg: RunConfig | None = None):
    """``Comp_v6_KLD01/model/latest.tar`` -> (TemporalVAE, movement encoder, movement decoder).

    The VAE's start code is set from the loaded (frozen, eval-mode) movement encoder.
    """
    cfg = cfg or official_config()
    if not (cfg.vae.snippets and cfg.vae.attention and cfg.vae.tta_encoding and cfg.text.pos_tags):
        raise T2MLabError("official checkpoints hold the full model; load them with all four "
                          "ablation switches on (vae.snippets, vae.attention, vae.tta_encoding, "
                          "text.pos_tags).")
    ckpt = _read(path)
    vae = build_temporal_vae(cfg)
    enc, dec = build_movement_autoencoder(cfg)
    for key, module in [("text_enc", vae.text_encoder), ("att_layer", vae.attention),
                        ("seq_pri", vae.prior), ("seq_post", vae.posterior),
                        ("seq_dec", vae.generator), ("mov_enc", enc), ("mov_dec", dec)]:
        load_state_strict(module, _entry(ckpt, key, path), key, path)
    enc.eval()
    vae.set_start_code(start_code(enc))
    return vae, enc, dec


def load_official_length_estimator(path: str | os.PathLike, cfg: RunConfig | None = None):
    """``length_est_bigru/model/latest.tar`` -> MotionLenEstimatorBiGRU."""
    cfg = cfg or official_config()
    ckpt = _read(path)
    est = build_length_estimator(cfg)
    load_state_strict(est, _entry(ckpt, "estimator", path), "estimator", path)
    return est


def load_official_evaluator(path: str | os.PathLike, cfg: RunConfig | None = None):
    """``text_mot_match/model/finest.tar`` -> (text encoder, motion encoder, movement encoder)."""
    cfg = cfg or official_config()
    ckpt = _read(path)
    text, motion = build_evaluator(cfg)
    enc, _ = build_movement_autoencoder(cfg)
    load_state_strict(text, _entry(ckpt, "text_encoder", path), "text_encoder", path)
    load_state_strict(motion, _entry(ckpt, "motion_encoder", path), "motion_encoder", path)
    load_state_strict(enc, _entry(ckpt, "movement_encoder", path), "movement_encoder", path)
    enc.eval()
    return text, motion, enc


def load_official_meta(root: str | os.PathLike, dataset: str = "t2m") -> tuple[np.ndarray, np.ndarray]:
    """The generator's ``meta/mean.npy`` and ``meta/std.npy`` (std already /25 on 8 dims, §5.5)."""
    meta = Path(root) / GENERATOR_NAME[dataset] / "meta"
    out = []
    for name in ("mean.npy", "std.npy"):
        f = meta / name
        if not f.is_file():
            raise T2MLabError(f"{f} is missing; point at the official checkpoints/{dataset} folder.")
        out.append(np.load(f, allow_pickle=False).astype(np.float32))
    return out[0], out[1]


def load_official_models(root: str | os.PathLike, dataset: str = "t2m",
                         cfg: RunConfig | None = None) -> dict[str, nn.Module]:
    """Every released model under ``root`` (the official ``checkpoints/<dataset>`` folder).

    Returns a dict with 'vae', 'movement_encoder', 'movement_decoder', 'length_estimator',
    'evaluator_text', 'evaluator_motion', 'evaluator_movement_encoder'. The autoencoder
    file is not needed (the generator checkpoint carries its own fine-tuned copy).
    """
    root = Path(root)
    if not root.is_dir():
        raise T2MLabError(f"{root} is not a folder; point at the official checkpoints/{dataset} folder.")
    if dataset not in GENERATOR_NAME:
        official_config(dataset)  # raises its one-sentence error for an unknown dataset name
    cfg = cfg or official_config(dataset)
    others = [d for d, name in GENERATOR_NAME.items() if d != dataset and (root / name).is_dir()]
    if not (root / GENERATOR_NAME[dataset]).is_dir() and others:
        raise T2MLabError(f"{root} has no {GENERATOR_NAME[dataset]}/ but {GENERATOR_NAME[others[0]]}/, the "
                          f"{others[0]} generator; pass dataset={others[0]!r} (the folder is checkpoints/{others[0]})")
    vae, enc, dec = load_official_generator(root / generator_file(dataset), cfg)
    est = load_official_length_estimator(root / FILES["length_estimator"], cfg)
    text, motion, ev_enc = load_official_evaluator(root / FILES["evaluator"], cfg)
    return {"vae": vae, "movement_encoder": enc, "movement_decoder": dec, "length_estimator": est,
            "evaluator_text": text, "evaluator_motion": motion, "evaluator_movement_encoder": ev_enc}
