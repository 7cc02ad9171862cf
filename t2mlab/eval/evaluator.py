"""The evaluator as a measuring instrument: train it once per dataset, cache it, load it, embed.

Paper §5.1.1 and official-t2m-code.md §11.1 (``train_tex_mot_match.py``, ``text_mot_match``):
a text co-embedding encoder (word vectors + POS one-hots, BiGRU) and a motion encoder (BiGRU
over the snippet codes of a FROZEN movement encoder) trained with the Hadsell contrastive
loss (margin 10, one cyclic-shift negative per pair; the official shift can be 0, kept), on
the train split with ``Text2MotionDatasetV2`` samples (``TextMotionEvalDataset``), Adam
lr 1e-4, gradient norm clipped at 0.5 per network, selected on the val split (the lowest
val loss is kept: the official ``finest.tar``).

What this module adds around the networks of ``t2mlab.models.evaluator``:

- ``train_evaluator(cfg, folder, cache_root)`` trains ONCE per dataset: the result is cached
  under ``cache_root/evaluator-<key>`` where the key hashes the data fingerprint
  (``provenance.data_fingerprint``), the evaluator part of the config (evaluator, snippet
  autoencoder, text and data conventions, the step budgets) and the movement encoder when
  one is given. A second call with the same data and config loads the cache; changing either
  gives another key (a new evaluator). Every model evaluated on that dataset thus uses the
  same instrument, and results record its ``checksum`` (sha256 of the weights file).
- Training resumes: it runs in ``cache_root/.evaluator-<key>.partial`` (the snippet
  autoencoder as a training-stage run folder, the encoders with a checkpoint every 200
  steps); a killed or interrupted call leaves it, the next continues from the last
  checkpoint to the same weights, bit for bit, and only the final rename publishes the entry.
- The official evaluator loads the decomp autoencoder's movement encoder. The evaluator is
  shared by every ablation variant (also "w/o SnC", which has no autoencoder), so here it
  gets its own snippet autoencoder, trained on the same data with the training helper's
  ``train_autoencoder`` unless ``movement_encoder=`` passes one.
- The weights file uses the official ``finest.tar`` key layout (``text_encoder``,
  ``motion_encoder``, ``movement_encoder``; no optimizer states), so
  ``load_official_evaluator`` reads both; ``load_evaluator(path)`` turns the official file
  into the same ``EvaluatorHandle`` for users with real HumanML3D.
- ``embed_texts`` / ``embed_motions`` batch the encoders under ``torch.inference_mode``.
  The motion side follows the official ``get_co_embeddings``: zero-padded normalised motions
  (B, 196, D), foot contacts dropped, codes for all 49 snippets, lengths ``m_len // 4``,
  the batch re-sorted by motion length (longest first) before the motion encoder; the
  re-sort is undone, so callers keep their own order.

Deliberate differences (all reproducibility): the validation loss is computed on one fixed
draw of val samples and negative shifts (the official code redraws them every epoch), so
model selection compares like with like; initialisation and shifts come from ``seed``. The
fixed val batches are the val split in the dataset's order (sorted by motion length, as the
official dataset sorts it), unshuffled and with the last partial batch kept (official: a
shuffled loader with ``drop_last=True``), so one val batch holds motions of similar length and
its shifted negatives differ little in length; this changes which epoch's weights are kept, not
how the evaluator trains.

Shapes: B items, L caption tokens, E word-vector size, P POS size, T = 196 padded frames,
D pose features, S = T // 4 snippets, C code size, H co-embedding size.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import os
import shutil
import time
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import torch
from torch import nn

from t2mlab.config import RunConfig, to_dict
from t2mlab.data.humanml3d import HumanML3DFolder
from t2mlab.data.items import items_for
from t2mlab.errors import T2MLabError
from t2mlab.checkpoint import load_checkpoint, save_checkpoint
from t2mlab.io import load_npy, read_json, save_npy, write_json
from t2mlab.models import build_evaluator, contrastive_loss
from t2mlab.models.snippet_autoencoder import MovementConvEncoder, drop_contacts
from t2mlab.provenance import code_revision, data_fingerprint, file_sha256, machine_info, state_sha256
from t2mlab.paths import EVALUATOR_INFO_FILE, EVALUATOR_LOCK_FILE
from t2mlab.text.vectors import WordVectors

WEIGHTS_FILE = "evaluator.pt"  # official layout of text_mot_match/model/finest.tar
INFO_FILE = EVALUATOR_INFO_FILE  # written last: its presence marks a complete cache entry
VECTORS_NAME = "vectors"
#: the evaluator belongs to the dataset, not to a run: its seed is fixed, not ``train.seed``
EVALUATOR_SEED = 0
EMBED_BATCH = 256  # rows per forward pass when embedding (memory only; results do not depend on it)
PARTIAL_SUFFIX = ".partial"  # cache_root/.evaluator-<key>.partial: the resumable work folder
FIT_CHECKPOINT = "fit_checkpoint.pt"  # the encoders' training state inside the work folder
FIT_FORMAT = "t2mlab-evaluator-fit-1"
LOCK_FILE = EVALUATOR_LOCK_FILE
CHECKPOINT_EVERY = 200  # steps between checkpoints (as the training stages)


# ----------------------------------------------------------------------------- the handle


@dataclass
class EvaluatorHandle:
    """A ready evaluator: its three networks, the inputs it expects, and its identity.

    ``vectors``, ``mean`` and ``std`` are the word vectors and the normalisation the
    evaluator was trained with (captions must be encoded with those vectors and motions
    normalised with those statistics); they are None for an official checkpoint, which was
    trained with GloVe and the Comp meta statistics of the released run. ``checksum`` is the
    sha256 of the weights file; ``info`` holds the training log or the source description.
    """

    text_encoder: nn.Module
    motion_encoder: nn.Module
    movement_encoder: MovementConvEncoder
    checksum: str
    source: str  # "trained", "cache" or "official"
    vectors: WordVectors | None = None
    mean: np.ndarray | None = None
    std: np.ndarray | None = None
    path: Path | None = None
    key: str | None = None
    unit_length: int = 4
    max_motion_length: int = 196
    info: dict = field(default_factory=dict)

    def __post_init__(self):
        for m in (self.text_encoder, self.motion_encoder, self.movement_encoder):
            m.eval()
            for p in m.parameters():
                p.requires_grad_(False)

    @property
    def dim_pose(self) -> int:
        """D: the movement encoder reads D - 4 features (foot contacts dropped)."""
        return self.movement_encoder.input_size + 4

    @property
    def coemb(self) -> int:
        """H: the size of both embeddings."""
        return int(self.text_encoder.output_net[-1].out_features)

    def describe(self) -> dict:
        """Plain facts for result provenance."""
        trained_on = None
        if self.info.get("data_fingerprint"):  # a t2mlab evaluator: the data it was trained on
            trained_on = {"data": self.info.get("data"), "data_fingerprint": self.info["data_fingerprint"]}
        return {"checksum": self.checksum, "source": self.source, "key": self.key,
                "path": None if self.path is None else str(Path(self.path).resolve()), "coemb": self.coemb,
                "dim_pose": self.dim_pose, "trained_on": trained_on}

    def embed_texts(self, word_emb, pos_onehot, cap_len, *, batch_size: int = EMBED_BATCH) -> np.ndarray:
        """Caption co-embeddings in the callers' order. Shapes: (B, L, E), (B, L, P), (B,) -> (B, H)."""
        return embed_texts(self, word_emb, pos_onehot, cap_len, batch_size=batch_size)

    def embed_motions(self, motion, m_lens, *, batch_size: int = EMBED_BATCH) -> np.ndarray:
        """Motion co-embeddings in the callers' order. Shapes: (B, T, D) normalised, (B,) frames -> (B, H)."""
        return embed_motions(self, motion, m_lens, batch_size=batch_size)


def _device_of(module: nn.Module) -> torch.device:
    return next(module.parameters()).device


def _motion_codes_and_steps(movement_encoder, motion: torch.Tensor, m_lens: torch.Tensor, unit: int):
    """Frozen snippet codes of zero-padded motions and their lengths in snippets.

    Shapes: motion (B, T, D), m_lens (B,) frames -> codes (B, T // 4, C), steps (B,).
    """
    with torch.no_grad():
        codes = movement_encoder(drop_contacts(motion)).detach()  # (B, S, C); frozen, as official
    steps = torch.div(m_lens, unit, rounding_mode="floor")  # (B,) official m_lens // unit_length
    return codes, steps


def co_embed(text_encoder, motion_encoder, movement_encoder, word_emb, pos_onehot, cap_len, motion, m_lens,
             unit: int = 4) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Both embeddings of a batch of pairs, re-sorted by motion length as the official code does.

    Official ``get_co_embeddings`` / the trainer's ``forward``: ``align_idx`` sorts the batch
    by ``m_len``, longest first; the motions are encoded in that order and the text
    embeddings (computed in caption-length order) are permuted to match. Returned in the
    aligned order, with ``align_idx`` to undo it. Gradients flow into the two BiGRU
    encoders (training), never into the frozen movement encoder.

    Shapes: word_emb (B, L, E), pos_onehot (B, L, P), cap_len (B,), motion (B, T, D),
    m_lens (B,) -> text (B, H), motion (B, H), align_idx (B,).
    """
    m_lens = torch.as_tensor(m_lens).long().cpu()
    align_idx = torch.argsort(m_lens, descending=True, stable=True)  # (B,) longest motion first
    Tc = crop_frames(int(m_lens.max()), motion.shape[1], unit)  # same codes as the full 196 frames
    codes, steps = _motion_codes_and_steps(movement_encoder, motion[align_idx.to(motion.device), :Tc],
                                           m_lens[align_idx], unit)
    if int(steps.min()) < 1:
        raise T2MLabError(f"every motion needs at least {unit} frames for the evaluator, got lengths "
                          f"{m_lens.min().item()}..; drop shorter motions")
    motion_emb = motion_encoder(codes, steps)  # (B, H)
    text_emb = text_encoder(word_emb, pos_onehot, cap_len)[align_idx.to(word_emb.device)]  # (B, H)
    return text_emb, motion_emb, align_idx


def embed_texts(evaluator: EvaluatorHandle, word_emb, pos_onehot, cap_len, *,
                batch_size: int = EMBED_BATCH) -> np.ndarray:
    """Text co-embeddings of encoded captions, in the order given.

    Shapes: word_emb (B, L, E), pos_onehot (B, L, P), cap_len (B,) -> (B, H) float32.
    """
    we = torch.as_tensor(word_emb, dtype=torch.float32)
    po = torch.as_tensor(pos_onehot, dtype=torch.float32)
    cl = torch.as_tensor(cap_len).long().reshape(-1)
    if we.dim() != 3 or po.shape[:2] != we.shape[:2] or cl.shape != (we.shape[0],):
        raise T2MLabError(f"embed_texts needs word_emb (B, L, E), pos_onehot (B, L, P) and cap_len (B,); "
                          f"got {tuple(we.shape)}, {tuple(po.shape)}, {tuple(cl.shape)}")
    dev = _device_of(evaluator.text_encoder)
    out = []
    with torch.inference_mode():
        for i in range(0, we.shape[0], batch_size):
            e = evaluator.text_encoder(we[i:i + batch_size].to(dev), po[i:i + batch_size].to(dev),
                                       cl[i:i + batch_size])  # (b, H)
            out.append(e.float().cpu())
    emb = torch.cat(out).numpy() if out else np.zeros((0, evaluator.coemb), np.float32)
    if not np.isfinite(emb).all():
        raise T2MLabError("the text embeddings are not finite: the word vectors contain NaN or inf; "
                          "check the caption encoding")
    return emb


def crop_frames(max_len: int, total: int, unit: int = 4) -> int:
    """Frames of a zero-padded batch that decide every valid snippet code of its items.

    The movement encoder's two convolutions (kernel 4, stride 2, padding 1) give code k a
    receptive field up to frame 4k + 6; past the items' lengths the frames are zero, and
    zero padding is what the convolutions add at the edge. So cropping the batch to its
    longest item plus 8 frames (rounded to ``unit``) leaves every code below ``m_len // 4``
    bit-for-bit what the full 196-frame pass gives -- at a fraction of the cost.
    """
    return min(total, -(-(int(max_len) + 8) // unit) * unit)


def embed_motions(evaluator: EvaluatorHandle, motion, m_lens, *, batch_size: int = EMBED_BATCH) -> np.ndarray:
    """Motion co-embeddings of zero-padded normalised motions, in the order given.

    The motions must be normalised with the evaluator's statistics and NOT de-normalised
    (official §8 item 16); frames beyond ``m_len`` should be zero, as the official loaders
    pad them (the convolutions of the movement encoder see the padding at the boundary).
    Items are encoded longest first (the official re-sort by motion length), in batches of
    similar length cropped by ``crop_frames``; the order is restored on return.

    Shapes: motion (B, T, D) with T = 196, m_lens (B,) frames -> (B, H) float32.
    """
    ml = np.asarray(m_lens.detach().cpu() if isinstance(m_lens, torch.Tensor) else m_lens)
    if ml.dtype.kind == "f":
        if not np.all(ml == np.round(ml)):
            raise T2MLabError("m_lens must be whole numbers of frames; round them before embedding")
    if ml.dtype.kind not in "iuf":
        raise T2MLabError(f"m_lens must be numbers of frames, got dtype {ml.dtype}")
    ml = ml.astype(np.int64).reshape(-1)
    shape = tuple(motion.shape) if hasattr(motion, "shape") else np.shape(motion)
    if len(shape) != 3 or shape[-1] != evaluator.dim_pose or ml.shape[0] != shape[0]:
        raise T2MLabError(f"embed_motions needs motion (B, T, {evaluator.dim_pose}) and m_lens (B,); "
                          f"got {shape} and {ml.shape}")
    B, T = shape[0], shape[1]
    if B and (int(ml.min()) < evaluator.unit_length or int(ml.max()) > T):
        raise T2MLabError(f"m_lens must lie in {evaluator.unit_length}..{T} frames, got "
                          f"{int(ml.min())}..{int(ml.max())}; fix the lengths")
    dev = _device_of(evaluator.motion_encoder)
    out = np.zeros((B, evaluator.coemb), np.float32)
    order = np.argsort(-ml, kind="stable")  # official align_idx: longest motion first
    with torch.inference_mode():
        for i in range(0, B, batch_size):
            rows = order[i:i + batch_size]
            Tc = crop_frames(ml[rows[0]], T, evaluator.unit_length)
            m = motion[torch.from_numpy(rows)] if isinstance(motion, torch.Tensor) else motion[rows]
            m = torch.as_tensor(m[:, :Tc], dtype=torch.float32).to(dev)  # (b, Tc, D)
            codes, steps = _motion_codes_and_steps(evaluator.movement_encoder, m, torch.from_numpy(ml[rows]),
                                                   evaluator.unit_length)
            out[rows] = evaluator.motion_encoder(codes, steps).float().cpu().numpy()  # (b, H)
    if not np.isfinite(out).all():  # checked on the result: a NaN or inf in any input frame ends here
        raise T2MLabError("the motion embeddings are not finite: the motions contain NaN or inf (or huge values); "
                          "check the generated or loaded motions and their normalisation")
    return out


# ----------------------------------------------------------------------------- cache key


def evaluator_config_part(cfg: RunConfig, *, movement_encoder_sha: str | None = None, seed: int = EVALUATOR_SEED) -> dict:
    """The part of a run config that defines the evaluator (what its cache key hashes).

    Generator-only settings (the VAE, the length estimator, the ablation switches, the run
    seed, the device) are left out, so every variant trained on one dataset shares one
    evaluator.
    """
    d = to_dict(cfg)
    data = {k: v for k, v in d["data"].items() if k != "path"}
    text = {k: d["text"][k] for k in ("word_dim", "pos_dim", "max_text_len", "vectors")}
    part = {"evaluator": d["evaluator"], "data": data, "text": text, "seed": int(seed),
            "evaluator_max_steps": cfg.train.evaluator_max_steps}
    if cfg.text.vectors.startswith("glove:"):  # a new key: older evaluators read GloVe for train words only
        part["glove_vocabulary"] = "all splits"
    if movement_encoder_sha is None:  # its own snippet autoencoder, trained here
        part["autoencoder"] = d["autoencoder"]
        part["autoencoder_max_steps"] = cfg.train.autoencoder_max_steps
    else:
        part["movement_encoder_sha256"] = movement_encoder_sha
        part["autoencoder"] = {k: d["autoencoder"][k] for k in ("enc_hidden", "latent")}
    return part


def evaluator_key(fingerprint: str, part: dict) -> str:
    """24 hex digits naming one (data, evaluator config) pair."""
    canon = json.dumps({"data_fingerprint": fingerprint, "config": part}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canon.encode()).hexdigest()[:24]


def default_cache_root() -> Path:
    """``$T2MLAB_CACHE/evaluators`` if set, else ``~/.cache/t2mlab/evaluators`` (``paths.cache_dir``)."""
    from t2mlab.paths import cache_dir

    return cache_dir() / "evaluators"


# ----------------------------------------------------------------------------- inputs


def evaluator_vectors(folder: HumanML3DFolder, cfg: RunConfig, seed: int = EVALUATOR_SEED) -> WordVectors:
    """The evaluator's word vectors per ``cfg.text.vectors``, built by the same function as a
    run's (``train.runner.vectors_for``): ``ppmi`` is the PPMI+SVD stand-in for GloVe from the
    train captions, ``glove:PATH`` covers the words of every split, ``our_vab:DIR`` is read
    whole. With ``seed`` equal to a run's ``train.seed`` the two tables are identical.
    """
    from t2mlab.train.runner import vectors_for  # checks the path and its kind before reading

    d = cfg.data

    def split_items(split):
        return items_for(folder, split, d, seed=seed)

    return vectors_for(cfg, split_items("train"), split_items, seed=seed)


def vectors_sha256(vectors: WordVectors) -> str:
    """Identity of a word-vector table (words and matrix bytes)."""
    h = hashlib.sha256("\n".join(vectors.words).encode())
    h.update(np.ascontiguousarray(vectors.matrix, dtype=np.float32).tobytes())
    return h.hexdigest()


def _eval_datasets(folder, cfg, vectors, mean, std, splits, seed):
    from t2mlab.train.dataset import text_datasets  # the training helper's official V2 dataset

    items = {s: items_for(folder, s, cfg.data) for s in splits}
    return text_datasets(folder, items, vectors, mean, std, cfg, kind="eval", seed=seed)


def _train_movement_encoder(cfg: RunConfig, folder, work: Path, progress: bool, seed: int, *,
                            checkpoint_every: int = CHECKPOINT_EVERY, hook=None) -> MovementConvEncoder:
    """A snippet autoencoder for the evaluator, trained by the training stage's own function.

    It is trained in a scratch run folder (removed once the evaluator is published: only the
    frozen encoder is kept, inside the evaluator's weights), with the evaluator's seed and
    ``vae.snippets`` on whatever variant ``cfg`` describes; the stage resumes from its own
    checkpoint there, or is reused when it is done.
    """
    from t2mlab.train.autoencoder import load_autoencoder, train_autoencoder

    ae_cfg = replace(cfg, vae=replace(cfg.vae, snippets=True), train=replace(cfg.train, seed=seed))
    train_autoencoder(ae_cfg, folder, work, progress=progress, checkpoint_every=checkpoint_every, hook=hook)
    encoder, _ = load_autoencoder(ae_cfg, work)
    return encoder.cpu().eval()


# ----------------------------------------------------------------------------- training


def _batch_tensors(batch: dict, device):
    return (batch["word_emb"].to(device), batch["pos_onehot"].to(device), batch["cap_len"],
            batch["motion"].to(device), batch["m_len"])


def _val_loss(nets, loader_batches, cfg, unit, device) -> float:
    text, motion, mov = nets
    text.eval()
    motion.eval()
    g = torch.Generator().manual_seed(EVALUATOR_SEED + 1)  # the same shifts at every validation
    total, n = 0.0, 0
    with torch.inference_mode():
        for batch in loader_batches:
            if batch["cap_len"].shape[0] < 2:
                continue
            t, m, _ = co_embed(text, motion, mov, *_batch_tensors(batch, device), unit=unit)
            total += float(contrastive_loss(t, m, cfg.evaluator.margin, generator=g)["loss"])
            n += 1
    text.train()
    motion.train()
    return total / max(n, 1)


def _fit(cfg: RunConfig, train_ds, val_ds, movement_encoder, seed: int, progress: bool, *,
         work: Path | None = None, checkpoint_every: int = CHECKPOINT_EVERY, hook=None) -> tuple[dict, dict]:
    """Train the two encoders; return the best-val state dicts and the training log.

    With ``work`` a checkpoint (``work/FIT_CHECKPOINT``: both encoders, both optimisers, the
    shift generator, the counters, the log and the best state so far) is written atomically
    every ``checkpoint_every`` steps, and a later call with the same ``work`` continues from
    it: the data order is a function of (seed, epoch, batch) and the shifts come from the
    saved generator, so the result is bit-identical to an uninterrupted run. ``hook(stage,
    step, losses)`` runs after every step (tests raise ``StageStopped`` in it).
    """
    from t2mlab.config import resolve_device
    from t2mlab.train.dataset import make_loader
    from t2mlab.train.loop import threads_so_far

    e = cfg.evaluator
    device = torch.device(resolve_device(cfg))
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)  # initialisation from the evaluator's seed, global RNG untouched
        text, motion = build_evaluator(cfg)
    text.to(device).train()
    motion.to(device).train()
    mov = movement_encoder.to(device).eval()  # frozen, dropout off
    for p in mov.parameters():
        p.requires_grad_(False)
    bs = min(e.batch_size, len(train_ds))
    if bs < 2:
        raise T2MLabError(f"the train split has {len(train_ds)} items; the contrastive loss needs at least 2")
    steps_per_epoch = len(train_ds) // bs
    max_steps = cfg.train.evaluator_max_steps or e.epochs * steps_per_epoch
    opt_t = torch.optim.Adam(text.parameters(), lr=e.lr)
    opt_m = torch.optim.Adam(motion.parameters(), lr=e.lr)
    shift_gen = torch.Generator().manual_seed(seed)
    val_batches = list(make_loader(val_ds, min(bs, len(val_ds)), seed=seed, epoch=0, shuffle=False,
                                   drop_last=False))
    unit = cfg.data.unit_length
    log = {"step": [], "loss": [], "pos": [], "neg": [], "val_step": [], "val_loss": []}
    best = {"val_loss": math.inf, "step": 0, "epoch": 0, "state": None}
    step, epoch, batch_i, seconds0 = 0, 0, 0, 0.0
    threads = threads_so_far(None, "the evaluator's training", 0)
    ckpt = None if work is None else Path(work) / FIT_CHECKPOINT
    if ckpt is not None and ckpt.is_file():
        state = load_checkpoint(ckpt, fix=f"delete {ckpt.parent} to retrain the evaluator")
        if state.get("format") != FIT_FORMAT or state.get("max_steps") != max_steps or state.get("bs") != bs:
            raise T2MLabError(f"{ckpt} is not a checkpoint of this evaluator; delete {ckpt.parent} to retrain it")
        text.load_state_dict(state["text_encoder"])
        motion.load_state_dict(state["motion_encoder"])
        opt_t.load_state_dict(state["opt_text"])
        opt_m.load_state_dict(state["opt_motion"])
        shift_gen.set_state(state["shift_gen"])
        step, epoch, batch_i, seconds0 = state["step"], state["epoch"], state["batch"], state["seconds"]
        threads = threads_so_far(state.get("torch_threads"), f"the evaluator's training in {ckpt.parent}", step)
        log = state["log"]
        best = dict(state["best"])
        if best["state"] is not None:
            # a state dict as the live run copies it: on the model's device and with the module's version
            # metadata, which the checkpoint's plain dict lost (it is pickled into evaluator.pt, so into its checksum)
            restored = []
            for net, module in (("text", text), ("motion", motion)):
                scratch = copy.deepcopy(module)
                scratch.load_state_dict(best["state"][net])
                restored.append(copy.deepcopy(scratch.state_dict()))
            best["state"] = tuple(restored)
    bar = _bar(max_steps, "evaluator", progress)
    if bar is not None and step:
        bar.update(step)
    t0 = time.perf_counter()

    def save():
        b = dict(best)
        if b["state"] is not None:
            b["state"] = {"text": b["state"][0], "motion": b["state"][1]}
        save_checkpoint(ckpt, {
            "format": FIT_FORMAT, "max_steps": max_steps, "bs": bs,
            "text_encoder": text.state_dict(), "motion_encoder": motion.state_dict(),
            "opt_text": opt_t.state_dict(), "opt_motion": opt_m.state_dict(), "shift_gen": shift_gen.get_state(),
            "step": step, "epoch": epoch, "batch": batch_i, "seconds": seconds0 + time.perf_counter() - t0,
            "log": log, "best": b, "torch_threads": threads}, None)

    try:
        while step < max_steps:
            for batch in make_loader(train_ds, bs, seed=seed, epoch=epoch, start_batch=batch_i):
                t, m, _ = co_embed(text, motion, mov, *_batch_tensors(batch, device), unit=unit)
                losses = contrastive_loss(t, m, e.margin, generator=shift_gen)
                value = float(losses["loss"].detach())
                if not math.isfinite(value):
                    where = "" if work is None else f", delete {work} (its checkpoints hold the diverging run)"
                    raise T2MLabError(
                        f"the evaluator's training loss became {value} at step {step + 1}, so it stopped without "
                        f"publishing its weights; lower evaluator.lr or check the data (`python -m t2mlab data check "
                        f"DIR`){where} and rerun")
                opt_t.zero_grad()
                opt_m.zero_grad()
                losses["loss"].backward()
                nn.utils.clip_grad_norm_(text.parameters(), e.clip)  # official: 0.5 per network
                nn.utils.clip_grad_norm_(motion.parameters(), e.clip)
                opt_t.step()
                opt_m.step()
                step += 1
                batch_i += 1
                for k in ("loss", "pos", "neg"):
                    log[k].append(float(losses[k].detach()))
                log["step"].append(step)
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix(loss=f"{log['loss'][-1]:.3f}")
                # never at the last step: a resume from there would skip the final validation
                if ckpt is not None and checkpoint_every and step % checkpoint_every == 0 and step < max_steps:
                    save()
                if hook is not None:
                    hook("evaluator", step, {k: log[k][-1] for k in ("loss", "pos", "neg")})
                if step >= max_steps:
                    break
            val = _val_loss((text, motion, mov), val_batches, cfg, unit, device)  # per epoch, as official
            log["val_step"].append(step)
            log["val_loss"].append(val)
            if val < best["val_loss"]:  # official finest.tar: the lowest val loss so far
                best = {"val_loss": val, "step": step, "epoch": epoch,
                        "state": (copy.deepcopy(text.state_dict()), copy.deepcopy(motion.state_dict()))}
            epoch += 1
            batch_i = 0
        if ckpt is not None:  # after the last validation: a kill before the entry is written redoes no step
            save()
    finally:
        if bar is not None:
            bar.close()
    log.update(seconds=seconds0 + time.perf_counter() - t0, steps=step, epochs=epoch,
               best_val_loss=best["val_loss"], best_step=best["step"], best_epoch=best["epoch"], batch_size=bs,
               threads_during_training=threads)
    text_state, motion_state = best["state"]
    return {"text_encoder": text_state, "motion_encoder": motion_state,
            "movement_encoder": {k: v.detach().cpu() for k, v in mov.state_dict().items()}}, log


@contextmanager
def _locked(path: Path):
    """An exclusive ``flock`` on ``path`` for the block (blocks while another process holds it).

    Yields False, holding nothing, when the folder of ``path`` is gone (a twin published it).
    """
    import fcntl

    try:
        fh = open(path, "a")
    except FileNotFoundError:
        yield False
        return
    with fh:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX)
        try:
            yield True
        finally:
            fcntl.flock(fh.fileno(), fcntl.LOCK_UN)


def _remove_if_empty(work: Path) -> None:
    """Remove a work folder that holds nothing but its lock file."""
    try:
        if [p.name for p in work.iterdir()] == [LOCK_FILE]:
            (work / LOCK_FILE).unlink(missing_ok=True)
        work.rmdir()  # fails, leaving it alone, when it holds anything else
    except OSError:  # gone already (a twin published it) or not empty
        pass


def _remove_stale_work(cache_root: Path, key: str) -> None:
    """Delete ``.evaluator-<key>.<random>`` folders that older versions left (they cannot be resumed)."""
    for old in cache_root.glob(f".evaluator-{key}.*"):
        if old.is_dir() and old.name != f".evaluator-{key}{PARTIAL_SUFFIX}":
            shutil.rmtree(old, ignore_errors=True)


def _autoencoder_threads(work: Path) -> list[int] | None:
    """The thread counts the evaluator's own snippet autoencoder trained with (its DONE marker in
    the work folder), or None when it was given, not trained here."""
    done = work / "autoencoder" / "autoencoder" / "DONE"
    return read_json(done, "stage marker").get("threads_during_training") if done.is_file() else None


def _bar(total: int, desc: str, progress: bool):
    if not progress:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc, leave=False)


def _train_into(work: Path, cfg: RunConfig, folder, movement_encoder, seed: int, progress: bool,
                checkpoint_every: int, hook, *, key: str, fingerprint: str, part: dict) -> None:
    """Train (or resume) the autoencoder and the encoders in ``work``; write the entry's files, info last."""
    from t2mlab.train.dataset import run_mean_std

    t0 = time.perf_counter()
    ae_seconds = 0.0
    if movement_encoder is None:
        movement_encoder = _train_movement_encoder(cfg, folder, work / "autoencoder", progress, seed,
                                                   checkpoint_every=checkpoint_every, hook=hook)
        ae_seconds = time.perf_counter() - t0
    movement_encoder = copy.deepcopy(movement_encoder).cpu()
    vectors = evaluator_vectors(folder, cfg, seed)
    mean, std = run_mean_std(folder, cfg)
    ds = _eval_datasets(folder, cfg, vectors, mean, std, ("train", "val"), seed)
    state, log = _fit(cfg, ds["train"], ds["val"], movement_encoder, seed, progress, work=work,
                      checkpoint_every=checkpoint_every, hook=hook)
    # not through a temporary name: torch.save names the archive after the file (part of the checksum);
    # a kill here leaves no info file, so the next call rewrites it from the checkpoint
    torch.save(state, work / WEIGHTS_FILE)  # official finest.tar layout (no optimizer states)
    vectors.save(work, VECTORS_NAME)
    save_npy(work / "meta" / "mean.npy", mean)
    save_npy(work / "meta" / "std.npy", std)
    info = {
        "key": key, "data_fingerprint": fingerprint, "data": str(Path(folder.root).resolve()), "config_part": part,
        "checksum": file_sha256(work / WEIGHTS_FILE), "code_revision": code_revision(),
        # not in the key, but they change the weights' rounding (so the checksum): see ablation.runner
        "trained": {"threads_during_training": log["threads_during_training"],
                    "autoencoder_threads_during_training": _autoencoder_threads(work), "machine": machine_info()},
        "autoencoder_seconds": ae_seconds, "evaluator_seconds": log["seconds"],
        "total_seconds": time.perf_counter() - t0, "train_log": log,
        "n_train": len(ds["train"]), "n_val": len(ds["val"]),
    }
    write_json(work / INFO_FILE, info)


def train_evaluator(cfg: RunConfig, folder, cache_root=None, *, movement_encoder: MovementConvEncoder | None = None,
                    progress: bool = True, seed: int = EVALUATOR_SEED, checkpoint_every: int = CHECKPOINT_EVERY,
                    hook=None) -> EvaluatorHandle:
    """The dataset's evaluator: loaded from ``cache_root`` when it exists, else trained and cached.

    ``folder`` is a HumanML3D-layout dataset; ``cfg`` supplies the evaluator, autoencoder,
    text and data settings and the budget ``train.evaluator_max_steps`` (0 = ``evaluator.epochs``
    epochs). ``movement_encoder`` is frozen and used as given (it becomes part of the key);
    without it a snippet autoencoder is trained first with ``train.autoencoder_max_steps``.
    ``cache_root`` defaults to ``default_cache_root()``.

    Training is resumable: it runs in ``cache_root/.evaluator-<key>.partial`` (the snippet
    autoencoder as a training-stage run folder, the encoders with their own checkpoint, both
    every ``checkpoint_every`` steps), which a killed or interrupted call leaves in place; the
    next call continues from the last checkpoint and ends with the same weights, to the bit,
    as an uninterrupted run. Only the final rename publishes ``evaluator-<key>``. ``hook``
    (stage, step, losses) runs after every training step of both parts.
    """
    if not isinstance(cfg, RunConfig):
        raise T2MLabError("train_evaluator needs a RunConfig (t2mlab.config.preset('lab') for instance)")
    folder = folder if isinstance(folder, HumanML3DFolder) else HumanML3DFolder(folder)
    if folder.dim != cfg.data.dim_pose:
        raise T2MLabError(f"the data has {folder.dim}-d features but the config is for {cfg.data.dataset} "
                          f"({cfg.data.dim_pose}-d); set data.dataset to match the folder")
    cache_root = Path(cache_root) if cache_root is not None else default_cache_root()
    mov_sha = None if movement_encoder is None else state_sha256(movement_encoder)
    fingerprint = data_fingerprint(folder.root)
    part = evaluator_config_part(cfg, movement_encoder_sha=mov_sha, seed=seed)
    key = evaluator_key(fingerprint, part)
    entry = cache_root / f"evaluator-{key}"
    if (entry / INFO_FILE).is_file():
        return load_cached_evaluator(entry, cfg)

    from t2mlab.io import check_output_folder

    check_output_folder(cache_root, "the evaluator cache folder (T2MLAB_CACHE/evaluators)")  # before training
    cache_root.mkdir(parents=True, exist_ok=True)
    work = cache_root / f".evaluator-{key}{PARTIAL_SUFFIX}"  # deterministic: a rerun resumes in it
    work.mkdir(exist_ok=True)
    with _locked(work / LOCK_FILE) as held:  # one trainer per key; a twin waits here, then loads its result
        if not held and not (entry / INFO_FILE).is_file():
            raise T2MLabError(f"{work} was removed while this call started; run it again")
        if (entry / INFO_FILE).is_file():  # a twin published it meanwhile
            _remove_if_empty(work)
            return load_cached_evaluator(entry, cfg)
        _remove_stale_work(cache_root, key)
        if not (work / INFO_FILE).is_file():  # else complete but not yet published: publish it
            try:
                _train_into(work, cfg, folder, movement_encoder, seed, progress, checkpoint_every, hook,
                            key=key, fingerprint=fingerprint, part=part)
            except BaseException:
                _remove_if_empty(work)  # nothing done yet: leave no folder; else keep it to resume
                raise
        # the scratch run and the checkpoint go only now: the weights hold what they made
        shutil.rmtree(work / "autoencoder", ignore_errors=True)
        (work / FIT_CHECKPOINT).unlink(missing_ok=True)
        (work / LOCK_FILE).unlink(missing_ok=True)  # still held through the open descriptor
        try:
            os.replace(work, entry)  # atomic publish of the whole folder
        except OSError:
            if not (entry / INFO_FILE).is_file():  # not a concurrent twin: a real error
                raise
            shutil.rmtree(work, ignore_errors=True)
    handle = load_cached_evaluator(entry, cfg)
    handle.source = "trained"
    return handle


# ----------------------------------------------------------------------------- loading


def load_cached_evaluator(entry, cfg: RunConfig) -> EvaluatorHandle:
    """An evaluator cache folder (written by ``train_evaluator``) as an ``EvaluatorHandle``.

    The weights file is checked against the checksum recorded at training time.
    """
    from t2mlab.models.official import load_official_evaluator

    entry = Path(entry)
    info = read_json(entry / INFO_FILE, "evaluator info")
    checksum = file_sha256(entry / WEIGHTS_FILE)
    if checksum != info.get("checksum"):
        raise T2MLabError(f"the evaluator weights in {entry} do not match their recorded checksum; "
                          "delete that folder so the evaluator is retrained")
    text, motion, mov = load_official_evaluator(entry / WEIGHTS_FILE, cfg)
    vectors = WordVectors.load(entry, VECTORS_NAME)
    hint = f"delete {entry} so the evaluator is retrained"
    mean = _load_meta(entry / "meta" / "mean.npy", "evaluator mean", hint)
    std = _load_meta(entry / "meta" / "std.npy", "evaluator std", hint)
    return EvaluatorHandle(text, motion, mov, checksum, "cache", vectors=vectors, mean=mean, std=std, path=entry,
                           key=info.get("key"), unit_length=cfg.data.unit_length,
                           max_motion_length=cfg.data.max_motion_length, info=info)


def _load_meta(path: Path, what: str, hint: str) -> np.ndarray:
    """One normalisation array of a cache entry, read with the checked loader; a bad file names the fix."""
    try:
        return load_npy(path, what, missing_hint=hint)
    except T2MLabError:
        if not path.is_file():
            raise  # load_npy's message already names the file and the hint
        raise T2MLabError(f"{path} is not a readable .npy file (truncated or damaged); {hint}.") from None


def load_evaluator(path, cfg: RunConfig | None = None, *, dataset: str = "t2m", vectors: WordVectors | None = None,
                   mean=None, std=None) -> EvaluatorHandle:
    """An evaluator from a cache folder or from an official ``text_mot_match/model/finest.tar``.

    For the official file ``cfg`` defaults to ``official_config(dataset)`` (paper sizes of
    HumanML3D, ``dataset="t2m"``, or KIT-ML, ``"kit"``: 263- or 251-d motions) and the caller
    may pass the GloVe ``vectors`` and the Comp ``meta`` mean/std it was trained with.
    Otherwise ``protocol.evaluate`` uses the evaluated run's vectors (as in the official
    protocol; a run with the PPMI stand-in vectors is refused) and the official meta
    normalisation of the test data (``Mean.npy``, ``Std.npy`` with the root and contact dims
    /25, official-t2m-code.md §5.5), whatever the run's own normalisation.
    """
    from t2mlab.models.official import load_official_evaluator, official_config

    path = Path(path)
    if path.is_dir() and (path / INFO_FILE).is_file():
        return load_cached_evaluator(path, cfg or _cfg_from_info(path))
    if not path.is_file():
        raise T2MLabError(f"{path} is neither an evaluator cache folder nor a finest.tar file; check the path")
    cfg = cfg or official_config(dataset)
    text, motion, mov = load_official_evaluator(path, cfg)
    return EvaluatorHandle(text, motion, mov, file_sha256(path), "official", vectors=vectors,
                           mean=None if mean is None else np.asarray(mean, np.float32),
                           std=None if std is None else np.asarray(std, np.float32), path=path,
                           unit_length=cfg.data.unit_length, max_motion_length=cfg.data.max_motion_length,
                           info={"file": str(path)})


def _cfg_from_info(entry: Path) -> RunConfig:
    """Rebuild a config with the evaluator's sizes from a cache entry's recorded config part."""
    from t2mlab.config import apply_overrides, preset

    part = read_json(entry / INFO_FILE)["config_part"]
    over = [f"evaluator.{k}={v}" for k, v in part["evaluator"].items()]
    over += [f"data.{k}={v}" for k, v in part["data"].items()]
    over += [f"text.{k}={v}" for k, v in part["text"].items()]
    over += [f"autoencoder.{k}={v}" for k, v in part["autoencoder"].items()]
    return apply_overrides(preset("paper"), over)


__all__ = [
    "EvaluatorHandle", "co_embed", "embed_texts", "embed_motions", "train_evaluator", "load_evaluator",
    "load_cached_evaluator", "evaluator_config_part", "evaluator_key", "evaluator_vectors", "default_cache_root",
    "file_sha256", "WEIGHTS_FILE", "INFO_FILE", "EVALUATOR_SEED",
]
