"""Text -> motions with a trained run: text2length, then the temporal VAE's prior (paper §3.2-3.3).

The official inference (official-t2m-code.md §4.5, §10), kept:

- the caption is tokenised with the run's tagger and encoded with its word vectors;
- unless a length is given, the number of snippets k is drawn from softmax(text2length) over
  50 bins; a draw below ``generate.min_mov_length`` (10 snippets) is redrawn up to
  ``generate.resample`` (2) more times and the last draw is kept even if still short;
  the motion has 4k frames;
- the generator runs k steps from the start code (the encoder's code of 4 mean-pose
  frames), z drawn from the learned prior at every step, each output fed back; the movement
  decoder turns the codes into 4k normalised frames, de-normalised with the run's meta
  mean/std and turned into joints by ``t2mlab.representation.features_to_joints``.

n motions of one text are generated as one batch of n copies with one seeded generator, so
they differ by their noise (and sampled lengths) and a seed reproduces them. Each motion is
decoded from its own codes only (the convolutional decoder would otherwise mix in the steps
past a shorter motion's end). ``MotionGenerator`` holds the trained models and draws the
lengths and motions; the evaluation protocol uses the same object, so free text and the
evaluation generate alike (also in the run's precision: with ``train.precision=bf16`` the
decoder runs under bf16 autocast, as in training). The official ``gen_motion_script.py``
also smooths the joints with a Gaussian filter (sigma 1) before saving; that is display-only
and not done here.

The module itself is callable: ``import t2mlab; t2mlab.generate(run, "a person walks", n=3)``
is ``t2mlab.generate.generate(...)`` (the API of the model issue), while ``from t2mlab.generate
import generate, load_run, ...`` keeps working as for any module.

Shapes: features (T, D), joints (T, J, 3), attention (L, S) with L = the caption's tokens
(sos ... eos) and S = steps (snippets; frames with ``vae.snippets=false``); each column sums
to 1 over the words.
"""

from __future__ import annotations

import json
import numbers
import os
import sys
import types
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from t2mlab.errors import T2MLabError

MIN_LENGTH, MAX_LENGTH = 40, 196  # frames a user may ask for (the training length filter; 49 snippets)


@dataclass
class Generation:
    """n generated motions of one text.

    ``features[k]`` (T_k, D) de-normalised, ``joints[k]`` (T_k, J, 3), ``lengths`` (n,) frames,
    ``attention[k]`` (L, S_k) or None (w/o attention), ``tokens`` the caption's word/POS tokens
    the model saw (the first ``text.max_text_len``, 20), ``cut_tokens`` those cut off after them
    (empty unless the caption was longer), ``dropped_words`` words and numbers that the
    HumanML3D token filter dropped ("walks_forward", "3"), ``length_probs`` (n_bins,) the
    estimator's distribution (None for a given length).
    """

    text: str
    tokens: list[str]
    features: list[np.ndarray]
    joints: list[np.ndarray]
    lengths: np.ndarray
    attention: list[np.ndarray | None]
    normalized: list[np.ndarray] = field(repr=False, default_factory=list)
    length_probs: np.ndarray | None = None
    seed: int = 0
    unknown_words: list[str] = field(default_factory=list)  # vocabulary forms ("wave")
    provenance: dict = field(default_factory=dict)  # the run, the request, code revision, machine (save_generation)
    cut_tokens: list[str] = field(default_factory=list)
    dropped_words: list[str] = field(default_factory=list)
    unknown_as_written: list[str] = field(default_factory=list)  # unknown_words as the text wrote them ("waves")

    def __len__(self) -> int:
        return len(self.features)

    def __repr__(self) -> str:
        """A few lines a notebook can show (the dataclass default prints every array and the provenance)."""
        att = "none (vae.attention=false)" if not self.attention or self.attention[0] is None else \
            f"{len(self.attention)} x (L={self.attention[0].shape[0]}, S)"
        lines = [f"Generation({len(self)} motion{'s' if len(self) != 1 else ''} of {self.text!r}, seed {self.seed}",
                 f"  lengths (frames): {', '.join(str(int(x)) for x in self.lengths)}",
                 f"  features: {len(self.features)} x (T, {self.features[0].shape[1] if self.features else '?'}), "
                 f"joints: {len(self.joints)} x (T, {self.joints[0].shape[1] if self.joints else '?'}, 3), "
                 f"attention: {att}",
                 f"  tokens: {' '.join(self.tokens)}"]
        if self.unknown_words:
            from t2mlab.text.caption import describe_unknown

            lines.append(f"  unknown_words: {describe_unknown(self.unknown_words, self.unknown_as_written)}")
        for name in ("cut_tokens", "dropped_words"):
            if getattr(self, name):
                lines.append(f"  {name}: {', '.join(getattr(self, name))}")
        run = self.provenance.get("run") if isinstance(self.provenance, dict) else None
        if run:
            lines.append(f"  run: {run}")
        return "\n".join(lines) + ")"

    def padded(self, what: str = "joints") -> np.ndarray:
        """All motions in one array padded to the longest: joints (n, T, J, 3) hold their last
        pose, features (n, T, D) and attention (n, L, S) are zero-padded."""
        arrays = {"joints": self.joints, "features": self.features, "attention": self.attention}.get(what)
        if arrays is None:
            raise T2MLabError(f"unknown array {what!r}; use 'joints', 'features' or 'attention'")
        if what == "attention":
            if arrays[0] is None:
                raise T2MLabError("this run has no attention (vae.attention=false), so there are no weights to pad")
            S = max(a.shape[1] for a in arrays)
            out = np.zeros((len(arrays), arrays[0].shape[0], S), dtype=np.float32)
            for k, a in enumerate(arrays):
                out[k, :, : a.shape[1]] = a
            return out
        T = max(len(a) for a in arrays)
        out = np.zeros((len(arrays), T) + arrays[0].shape[1:], dtype=np.float32)
        for k, a in enumerate(arrays):
            out[k, : len(a)] = a
            if what == "joints":
                out[k, len(a):] = a[-1]  # hold the last pose rather than collapse to the origin
        return out


# ----------------------------------------------------------------------- a trained model
@dataclass
class GeneratedBatch:
    """One batch from the prior (``MotionGenerator.sample``).

    Shapes: motion (B, T, D) normalised, zero past each item's length, T = data.max_motion_length;
    steps (B,) generator steps per item (snippets; frames with ``vae.snippets=false``);
    attention (B, L, S) word weights per step, or None without attention.
    """

    motion: np.ndarray
    steps: np.ndarray
    attention: torch.Tensor | None


@dataclass
class MotionGenerator:
    """A trained run for inference: encoded captions in, normalised zero-padded motions out.

    The one inference path of t2mlab: ``generate`` (free text) and the evaluation protocol
    (``eval.protocol``) both draw lengths and motions through it. ``vectors``, ``mean`` and
    ``std`` are the run's own (captions are encoded with its vectors; its motions live in its
    normalised space).
    """

    name: str
    cfg: object  # RunConfig
    vae: torch.nn.Module
    decoder: torch.nn.Module | None
    length_estimator: torch.nn.Module | None
    vectors: object  # WordVectors
    mean: np.ndarray
    std: np.ndarray
    run_dir: Path | None = None
    info: dict = field(default_factory=dict)

    @classmethod
    def from_run(cls, run_dir, *, name: str | None = None, device: str | None = None) -> "MotionGenerator":
        """Load the temporal VAE (+ decoder) and, when trained, the length estimator of a run folder
        (finished stages only), on ``device`` (default: the run's ``train.device``)."""
        from t2mlab.checkpoint import load_config
        from t2mlab.config import concrete_device, config_hash
        from t2mlab.text.vectors import WordVectors
        from t2mlab.train.length import load_length_estimator
        from t2mlab.train.runner import assets_fix, load_meta_stats, run_record
        from t2mlab.train.vae import load_vae

        run_dir = Path(run_dir)
        if run_dir.is_file():
            raise T2MLabError(f"{run_dir} is a file, not a run folder; pass the folder made by "
                              "`python -m t2mlab train --data DIR --out RUN` (the RUN)")
        if not run_dir.is_dir() or not (run_dir / "config.json").is_file():
            raise T2MLabError(f"{run_dir} is not a t2mlab run folder (no config.json); train one with "
                              "`python -m t2mlab train --data DIR --out RUN` or point at an existing run")
        cfg = load_config(run_dir)
        for part in ("tagger.json", "vectors.npy", "meta/mean.npy"):
            if not (run_dir / part).is_file():
                raise T2MLabError(f"run folder {run_dir} lacks {part}; {assets_fix(run_dir)}")
        if device is None:  # the run's own train.device, which may name a GPU this machine lacks
            device = concrete_device(cfg.train.device, f"the run's train.device ({run_dir / 'config.json'})",
                                     "load it on the CPU: device='cpu' (evaluate --device cpu)")
        vae, decoder = load_vae(cfg, run_dir, device)  # a finished stage only (vae/DONE)
        record = run_record(run_dir)  # the finished stages, how they were trained, the training data
        est = load_length_estimator(cfg, run_dir, device) if "length" in record["stages"] else None
        info = {"config_hash": config_hash(cfg),
                "stages_done": {s: s in record["stages"] for s in ("autoencoder", "length", "vae")}, **record}
        vectors = WordVectors.load(run_dir, "vectors", fix=assets_fix(run_dir))
        return cls(name or run_dir.name, cfg, vae, decoder, est, vectors,
                   *load_meta_stats(run_dir, cfg), run_dir, info)

    @property
    def device(self) -> torch.device:
        return next(self.vae.parameters()).device

    @property
    def config_hash(self) -> str:
        from t2mlab.config import config_hash

        return config_hash(self.cfg)

    def length_logits(self, word_emb, pos_onehot, cap_len) -> torch.Tensor:
        """text2length's scores over the snippet-count bins, on the CPU.

        Shapes: word_emb (B, L, E), pos_onehot (B, L, P), cap_len (B,) -> (B, n_bins) float32.
        """
        if self.length_estimator is None:
            raise T2MLabError(no_estimator_message(self.name))
        dev = self.device
        with torch.inference_mode():
            logits = self.length_estimator(torch.as_tensor(word_emb).to(dev), torch.as_tensor(pos_onehot).to(dev),
                                           torch.as_tensor(cap_len))  # (B, n_bins)
        return logits.float().cpu()

    def lengths_from_logits(self, logits: torch.Tensor, generator: torch.Generator) -> np.ndarray:
        """Lengths in frames drawn from ``length_logits`` with the official resampling of short draws.

        Shapes: logits (B, n_bins) -> (B,) int64 frames.
        """
        from t2mlab.models.length_estimator import sample_snippet_lengths

        g = self.cfg.generate
        snippets = sample_snippet_lengths(logits, generator, g.min_mov_length, g.resample)  # (B,)
        # bin k is k snippets; a draw of 0 snippets cannot be generated, so it becomes 1 (never
        # reached in practice: 0 is under min_mov_length and redrawn; the official code would crash)
        return np.maximum(snippets.numpy().astype(np.int64), 1) * self.cfg.data.unit_length

    def sample_lengths(self, word_emb, pos_onehot, cap_len, generator: torch.Generator) -> np.ndarray:
        """Lengths in frames drawn from text2length (official resampling of short draws).

        Shapes: word_emb (B, L, E), pos_onehot (B, L, P), cap_len (B,) -> (B,) int64 frames.
        """
        return self.lengths_from_logits(self.length_logits(word_emb, pos_onehot, cap_len), generator)

    def sample(self, word_emb, pos_onehot, cap_len, m_lens, generator: torch.Generator) -> GeneratedBatch:
        """Motions (and the attention) for encoded captions and lengths, in the run's precision.

        One batch: the caller groups items (by caption length when the attention has no padding
        mask). The decoder runs once per distinct length on exactly that many codes, as when an
        item is decoded alone (its transposed convolutions would otherwise see the codes
        generated past the item's end at its last frames), and under the same precision as in
        training (bf16 autocast with ``train.precision=bf16``).

        Shapes: word_emb (B, L, E), pos_onehot (B, L, P), cap_len (B,), m_lens (B,) frames -> see
        ``GeneratedBatch``.
        """
        from t2mlab.models.precision import precision_context

        d = self.cfg.data
        T = d.max_motion_length
        m_lens = np.asarray(m_lens, dtype=np.int64)
        dev = self.device
        with torch.inference_mode(), precision_context(self.cfg.train.precision, dev):
            out = self.vae.generate(torch.as_tensor(word_emb).to(dev), torch.as_tensor(pos_onehot).to(dev),
                                    torch.as_tensor(cap_len), torch.from_numpy(m_lens), generator=generator)
            codes = out.codes.float()  # (B, S, C); with w/o SnC the "codes" are frames (B, T', D)
            unit = self.vae.unit
            steps = m_lens // unit  # (B,)
            motion = np.zeros((codes.shape[0], T, d.dim_pose), dtype=np.float32)  # (B, T, D)
            for s in np.unique(steps):
                rows = np.nonzero(steps == s)[0]
                own = codes[torch.from_numpy(rows).to(codes.device), :s]  # (b, s, C): only its own steps
                frames = self.decoder(own) if self.decoder is not None else own  # (b, unit * s, D)
                n = min(int(s) * unit, T)
                motion[rows, :n] = frames[:, :n].float().cpu().numpy()  # official: then zero padding to 196
        return GeneratedBatch(motion, steps, out.att_weights)

    def generate(self, word_emb, pos_onehot, cap_len, m_lens, generator: torch.Generator) -> np.ndarray:
        """``sample``'s motions only. Shapes: as ``sample`` -> (B, T, D) normalised, zero-padded."""
        return self.sample(word_emb, pos_onehot, cap_len, m_lens, generator).motion


def no_estimator_message(name: str) -> str:
    return (f"run {name!r} has no trained length estimator; train it (`python -m t2mlab train --stage length`) "
            "or evaluate with ground-truth lengths (`--length-protocol real`; in Python length_protocol='real')")


@dataclass
class Run:
    """A trained run folder loaded for free text (``load_run``): its ``MotionGenerator`` and tagger."""

    path: Path
    generator: MotionGenerator
    tagger: object
    device: str = "cpu"

    @property
    def cfg(self):
        return self.generator.cfg

    @property
    def vectors(self):
        return self.generator.vectors

    @property
    def mean(self) -> np.ndarray:
        return self.generator.mean

    @property
    def std(self) -> np.ndarray:
        return self.generator.std

    @property
    def vae(self) -> torch.nn.Module:
        return self.generator.vae

    @property
    def decoder(self) -> torch.nn.Module | None:
        return self.generator.decoder

    @property
    def estimator(self) -> torch.nn.Module | None:
        return self.generator.length_estimator


_CACHE: dict = {}
#: what a loaded run is read from: when one of these changes on disk, ``load_run`` loads it again
_STAMPED = ("config.json", "tagger.json", "vectors.npy", "vectors.json", "meta/mean.npy", "meta/std.npy",
            "vae/checkpoint.pt", "vae/DONE", "length/checkpoint.pt", "length/DONE")


def _stamp(path: Path) -> tuple:
    files = [path / name for name in _STAMPED]
    return tuple(f.stat().st_mtime_ns if f.is_file() else 0 for f in files)


def load_run(run, device: str = "cpu") -> Run:
    """Load (and cache) what generation needs from a run folder: config, text assets, models.

    A ``Run`` already loaded on ``device`` is returned as it is; one loaded on another device is
    loaded again from its folder onto ``device``.
    """
    device = check_device(device)
    if isinstance(run, Run):
        if run.device == device:
            return run
        run = run.path
    if not isinstance(run, (str, os.PathLike)):
        raise T2MLabError(f"run must be a run folder path (or a Run from load_run), got {type(run).__name__}; "
                          "pass the folder made by `python -m t2mlab train`")
    from t2mlab.text.tokenize import run_tagger
    from t2mlab.train.runner import assets_fix

    path = Path(run)
    key = (str(path.resolve()), device)
    stamp = _stamp(path)
    hit = _CACHE.get(key)
    if hit is not None and hit[0] == stamp:
        return hit[1]
    gen = MotionGenerator.from_run(path, device=device)  # checks the folder first
    loaded = Run(path, gen, run_tagger(path, fix=assets_fix(path)), device)
    _CACHE[key] = (stamp, loaded)
    return loaded


# ------------------------------------------------------------------------------ lengths
def check_length(length, min_len: int = MIN_LENGTH, max_len: int = MAX_LENGTH, fps: float = 20.0) -> int:
    """A user's length in frames -> a multiple of 4 in [min_len, max_len] (rounded down); clear errors.

    The defaults are HumanML3D's (40-196 frames at 20 fps); ``generate`` passes the run's own
    dataset conventions (KIT-ML: 24-196 frames at 12.5 fps).
    """
    span = f"{min_len} to {max_len}"
    if isinstance(length, bool):
        raise T2MLabError(f"length {length!r} is not a number of frames; give an integer from {span}")
    try:
        if isinstance(length, str):
            value = int(length.strip())
        elif isinstance(length, numbers.Integral):
            value = int(length)
        elif isinstance(length, numbers.Real) and float(length).is_integer():
            value = int(length)
        else:
            raise ValueError
    except (ValueError, TypeError, OverflowError):
        raise T2MLabError(f"length {length!r} is not a whole number of frames; give an integer from {span} "
                          f"(it is rounded down to a multiple of 4)") from None
    if not min_len <= value <= max_len:
        raise T2MLabError(f"length {value} frames is outside {min_len}-{max_len} ({min_len / fps:.1f} to "
                          f"{max_len / fps:.1f} s at {fps:g} fps); give a length in that range (it is rounded "
                          f"down to a multiple of 4)")
    return value - value % 4


# ------------------------------------------------------------------------ device and seed
def check_device(device) -> str:
    """A device name for generation, as ``train.device`` takes them (``config.concrete_device``):
    "cpu", "cuda[:N]" (only where that CUDA device exists) or "auto" (cuda when available)."""
    import re

    from t2mlab.config import DEVICE_PATTERN, concrete_device

    if isinstance(device, torch.device):
        device = str(device)
    if not isinstance(device, str):
        raise T2MLabError(f"device must be a string such as 'cpu' or 'cuda', got {device!r}")
    name = device.strip().lower()
    if re.fullmatch(DEVICE_PATTERN, name) is None:
        raise T2MLabError(f"unknown device {device!r}; use 'cpu', 'cuda' (or 'cuda:N') or 'auto'")
    return concrete_device(name, "device", "use device='cpu' or 'auto' (CLI: --device cpu)")


MAX_SEED = 2**63 - 1


def check_seed(seed) -> int:
    """A seed: a whole number from 0 to 2**63 - 1 (what ``torch.Generator.manual_seed`` takes)."""
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral):
        raise T2MLabError(f"seed must be a whole number from 0 to 2**63 - 1, got {seed!r}")
    if not 0 <= int(seed) <= MAX_SEED:
        raise T2MLabError(f"seed {int(seed)} is outside 0 to 2**63 - 1; pick a whole number in that range")
    return int(seed)


# --------------------------------------------------------------------------- generation
def generate(run, text: str, n: int = 3, length=None, seed: int = 0, *, device: str = "cpu") -> Generation:
    """Generate ``n`` motions of ``text`` with the trained run in folder ``run``.

    ``length`` (frames, 40-196 for HumanML3D, 24-196 for KIT-ML, rounded down to a multiple of 4)
    fixes every motion's length;
    None samples each from the run's text2length estimator with the official resampling rule.
    ``seed`` (0 to 2**63 - 1) fixes the lengths and the noise; ``device`` is "cpu", "cuda[:N]"
    or "auto". A caption longer than ``text.max_text_len`` (20) tokens is cut to its first 20
    (as the official code does); ``Generation.cut_tokens`` lists what was cut. Returns a
    ``Generation``.
    """
    from t2mlab.representation import features_to_joints
    from t2mlab.text.caption import describe_unknown, encode_text

    if isinstance(n, bool) or not isinstance(n, numbers.Integral) or not 1 <= int(n) <= 256:
        raise T2MLabError(f"n must be a whole number of motions from 1 to 256, got {n!r}")
    n = int(n)
    seed = check_seed(seed)
    device = check_device(device)
    r = load_run(run, device)
    cfg = r.cfg
    from t2mlab.data.humanml3d import DATASETS

    lo, hi, fps = cfg.data.min_motion_len, cfg.data.max_motion_length, DATASETS[cfg.data.dataset].fps
    frames = None if length is None else check_length(length, lo, hi, fps)
    enc = encode_text(text, r.tagger, r.vectors, max_text_len=cfg.text.max_text_len)
    words = [t.split("/")[0] for t in enc.tokens[: cfg.text.max_text_len]]
    unknown = set(enc.unknown_words)
    if words and all(w in unknown for w in words):
        raise T2MLabError(f"none of the words of {text!r} is in the run's vocabulary "
                          f"({describe_unknown(enc.unknown_words, enc.unknown_as_written)}), "
                          "so every word would be encoded as unk and the motions would not depend on the text; "
                          "describe the motion in English words like the training captions' (e.g. 'a person walks "
                          "forward and waves')")
    word_emb = np.repeat(enc.word_emb[None], n, axis=0)  # (n, L, E)
    pos_onehot = np.repeat(enc.pos_onehot[None], n, axis=0)  # (n, L, P)
    cap_len = np.full((n,), enc.cap_len, dtype=np.int64)  # (n,)
    g = torch.Generator().manual_seed(int(seed))
    gen = r.generator
    probs = None
    if frames is None:
        if gen.length_estimator is None:
            raise T2MLabError(f"run {r.path} has no trained length estimator (length/DONE); give a length in frames "
                              f"({lo}-{hi}) or train it with --stage length")
        logits = gen.length_logits(word_emb, pos_onehot, cap_len)  # (n, n_bins)
        probs = torch.softmax(logits[0], -1).numpy()
        m_lens = gen.lengths_from_logits(logits, g)  # (n,) frames
    else:
        m_lens = np.full((n,), frames, dtype=np.int64)
    batch = gen.sample(word_emb, pos_onehot, cap_len, m_lens, g)
    feats, joints, norm, atts = [], [], [], []
    for k in range(n):
        S_k = int(batch.steps[k])
        motion = batch.motion[k, : S_k * gen.vae.unit]  # (T_k, D) normalised
        norm.append(motion)
        f = motion * r.std + r.mean  # de-normalised with the run's meta statistics  # (T_k, D)
        if not np.isfinite(f).all():
            raise T2MLabError(f"run {r.path} generated NaN or inf features: its weights hold non-finite values "
                              f"(a diverged or damaged {Path(r.path) / 'vae' / 'checkpoint.pt'}); retrain the vae "
                              f"stage: delete {Path(r.path) / 'vae'} and rerun `python -m t2mlab train` with the "
                              "same flags")
        feats.append(f.astype(np.float32))
        joints.append(np.asarray(features_to_joints(f.astype(np.float32), cfg.data.dataset), dtype=np.float32))
        if batch.attention is not None:
            atts.append(batch.attention[k, : enc.cap_len, :S_k].float().cpu().numpy())  # (L, S_k)
        else:
            atts.append(None)
    used, cut = list(enc.tokens[: cfg.text.max_text_len]), list(enc.tokens[cfg.text.max_text_len:])
    seen = {t.split("/")[0] for t in used}
    unknown_used = [(k, w) for k, w in zip(enc.unknown_words, enc.unknown_as_written) if k in seen]
    return Generation(text=text, tokens=used, features=feats, joints=joints,
                      lengths=np.array([len(f) for f in feats], dtype=np.int64), attention=atts, normalized=norm,
                      length_probs=probs, seed=seed, unknown_words=[k for k, _ in unknown_used],
                      unknown_as_written=[w for _, w in unknown_used],
                      cut_tokens=cut, dropped_words=list(enc.dropped_words),
                      provenance=_provenance(r, n=n, length=frames, device=device))


def _provenance(r: Run, **request) -> dict:
    """What a generation came from: the run (folder, config and its hash, each stage's hash and how
    it was trained, the data it was trained on: ``train.runner.run_record``, read when the run was
    loaded), the request, the tagger, this code revision and machine."""
    from t2mlab.config import to_dict
    from t2mlab.provenance import code_revision, machine_info

    info = r.generator.info
    return {"run": str(Path(r.path).resolve()), "config_hash": info["config_hash"], "config": to_dict(r.cfg),
            "stages": info["stages"], "trained_on": info["trained_on"], "request": request,
            "tagger": getattr(r.tagger, "name", type(r.tagger).__name__), "code_revision": code_revision(),
            "machine": machine_info()}


# ------------------------------------------------------------------------------ the CLI
IMAGE_SUFFIXES = (".png", ".gif", ".mp4")
OUT_SUFFIXES = (".npy",) + IMAGE_SUFFIXES


def save_generation(gen: Generation, out) -> dict:
    """Write ``OUT.npy`` (joints (n, T, J, 3), last pose held past each length),
    ``OUT_features.npy`` ((n, T, D) de-normalised, zero-padded), ``OUT_lengths.npy`` ((n,)
    frames), ``OUT_attention.npy`` ((n, L, S), when the run has attention) and, last, ``OUT.json``
    (text, tokens used, tokens cut, lengths, seed, the provenance: run, stages, request, tagger,
    code revision, machine; and the sha256 of each array of the set). ``out`` may end in .npy or
    not. Returns the paths."""
    from t2mlab.io import generation_paths, save_npy, write_json

    if out is None or Path(out).is_dir():
        raise T2MLabError(f"save_generation needs a file name such as motions.npy, got {out!r}"
                          f"{' (a folder)' if out is not None else ''}; its arrays and JSON are named after it")
    paths = generation_paths(out)
    # first: without OUT.json the readers refuse the set, so a kill below never leaves old and new arrays
    # that pass for one set (OUT.json comes back last, with every array's sha256)
    Path(paths["info"]).unlink(missing_ok=True)
    if gen.attention[0] is None:
        # a run without attention writes none; an older OUT_attention.npy would not belong to this set
        Path(paths.pop("attention")).unlink(missing_ok=True)
    save_npy(paths["joints"], gen.padded("joints"))
    save_npy(paths["features"], gen.padded("features"))
    save_npy(paths["lengths"], gen.lengths)
    if "attention" in paths:
        save_npy(paths["attention"], gen.padded("attention"))
    from t2mlab.provenance import file_sha256

    # written last: the JSON names the sha256 of each array of this set, so a set mixed by a kill
    # between two renames shows (an array's hash differs from the one recorded)
    write_json(paths["info"], {"text": gen.text, "tokens": gen.tokens, "cut_tokens": gen.cut_tokens,
                               "dropped_words": gen.dropped_words, "lengths": gen.lengths.tolist(), "seed": gen.seed,
                               "unknown_words": gen.unknown_words,
                               "unknown_as_written": gen.unknown_as_written, "provenance": gen.provenance,
                               "files": {k: {"name": Path(p).name, "sha256": file_sha256(p)}
                                         for k, p in paths.items() if k != "info"}})
    order = ("joints", "features", "lengths", "attention", "info")
    return {k: str(paths[k]) for k in order if k in paths}


def check_generation_out(out, run=None) -> Path:
    """Check ``generate``'s --out before generating: OUT.npy or OUT.png/.gif/.mp4, and every file
    it leads to (the arrays, the JSON and the picture) writable, not a folder, and not inside the
    ``run`` folder being read (``--out RUN/meta/mean.npy`` would overwrite the run's statistics)."""
    from t2mlab.io import check_output_file, generation_paths

    out = check_output_file(out, "--out", OUT_SUFFIXES)
    for p in generation_paths(out).values():
        check_output_file(p, "--out (the file beside it)")
    if run is not None and Path(run).is_dir() and Path(out).resolve().is_relative_to(Path(run).resolve()):
        raise T2MLabError(f"--out {out} is inside the run folder {run}, whose files generate reads (and could "
                          "overwrite); write the motions outside it, e.g. --out generated.npy")
    return out


def cli_generate(run, text: str, n: int = 3, length=None, out="generated.npy", seed: int = 0,
                 renderer: str = "raster", device: str = "cpu") -> int:
    """``python -m t2mlab generate RUN "..." [-n 3] [--length F] [--seed S] [--device D] --out OUT``.

    ``OUT.npy`` etc. as ``save_generation``; if OUT ends in .png/.gif/.mp4 the n motions are
    also rendered side by side with ``t2mlab.viz`` (the arrays go beside it, same stem). The
    output names are checked before anything is generated.
    """
    out = check_generation_out(out, run)
    if renderer not in ("raster", "pyvista"):
        raise T2MLabError(f"unknown renderer {renderer!r}; use 'pyvista' or 'raster'")
    gen = generate(run, text, n=n, length=length, seed=seed, device=device)  # checks device before any work
    image = out.suffix.lower() in IMAGE_SUFFIXES
    paths = save_generation(gen, out.with_suffix(".npy") if image else out)
    print(f"generated {len(gen)} motion{'s' if len(gen) != 1 else ''} of {', '.join(str(x) for x in gen.lengths)} "
          f"frames for {text!r}")
    if gen.cut_tokens:
        print(f"the caption was cut to its first {len(gen.tokens)} words (the model's text length, as in the official "
              f"code); the other {len(gen.cut_tokens)} were not used (cut_tokens in the .json)")
    if gen.unknown_words:
        from t2mlab.text.caption import describe_unknown

        print(f"words not in the run's vocabulary (encoded as unk): "
              f"{describe_unknown(gen.unknown_words, gen.unknown_as_written)}")
    if gen.dropped_words:
        from t2mlab.text.caption import DROPPED_FIX

        print(f"words dropped because they are not purely alphabetic (as in HumanML3D): {', '.join(gen.dropped_words)}; "
              f"{DROPPED_FIX}")
    for k, p in paths.items():
        print(f"  {k}: {p}")
    if image:
        from t2mlab.viz.render3d import render_motion

        info = render_motion(gen.joints if len(gen) > 1 else gen.joints[0], out,
                             caption=[text] + [""] * (len(gen) - 1) if len(gen) > 1 else text, renderer=renderer)
        print(f"  picture: {info['path']}")
    return 0


class _CallableModule(types.ModuleType):
    """This module's type: calling the module calls ``generate`` (``t2mlab.generate(run, text, n=3)``),
    with its arguments and defaults as they are there."""

    def __call__(self, *args, **kwargs) -> Generation:
        return generate(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule

__all__ = ["Generation", "GeneratedBatch", "MotionGenerator", "Run", "load_run", "check_length", "check_device",
           "check_seed", "generate", "check_generation_out", "save_generation", "cli_generate", "MIN_LENGTH",
           "MAX_LENGTH"]
