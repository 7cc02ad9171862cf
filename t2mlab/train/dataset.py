"""Torch datasets and seeded batching for the three training stages and the evaluator.

The official code has three dataset classes (official-t2m-code.md §9.2); here they are:

| t2mlab                  | official               | used by                                      |
|-------------------------|------------------------|----------------------------------------------|
| ``MotionWindowDataset`` | ``MotionDatasetV2``     | snippet autoencoder (``train_decomp_v3``)     |
| ``TextMotionDataset``   | ``Text2MotionDataset``  | temporal VAE (curriculum) and length estimator |
| ``TextMotionEvalDataset``| ``Text2MotionDatasetV2``| evaluator training and the evaluation protocol |

Normalisation (§5.5): every dataset is normalised with the run's *meta* statistics,
``mean = Mean.npy`` and ``std = training_std(Std.npy)`` (root and foot-contact dims divided
by ``feat_bias`` twice, i.e. 25, as the released ``meta/std.npy``); ``run_mean_std`` builds
them from a config, and the runner saves them as ``RUN/meta/{mean,std}.npy``.

Reproducibility, deliberately different from the official code (which draws captions and
crops from the unseeded global ``random``/``np.random`` in ``__getitem__``): every random draw
of a sample comes from ``np.random.default_rng([seed, epoch, max_length, index])``, so the
sample is a pure function of (dataset seed, epoch, curriculum length, index). Shuffling comes
from ``EpochBatchSampler``, a ``torch.Generator`` seeded from (seed, epoch). A run interrupted
mid-epoch is resumed by rebuilding the loader with ``start_batch``: no RNG state of the data
pipeline needs saving, and ``num_workers`` cannot change the result.

Batches are dicts (``collate``) sorted by ``cap_len``, longest first, as the official
``collate_fn`` does (the BiGRUs pack their input). Shapes: see ``collate``.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset, Sampler

from t2mlab.data.humanml3d import HumanML3DFolder
from t2mlab.data.items import MotionItem, crop_length, item_features, motion_is_finite, random_caption, report_nonfinite
from t2mlab.data.normalize import training_std
from t2mlab.errors import T2MLabError, warn
from t2mlab.text.caption import encode_caption, frame_tokens
from t2mlab.text.vectors import WordVectors
from t2mlab.train.loop import mix_seed


# ------------------------------------------------------------------------ normalisation
def run_mean_std(folder: HumanML3DFolder, cfg) -> tuple[np.ndarray, np.ndarray]:
    """The run's meta mean/std: ``Mean.npy`` and ``training_std(Std.npy)`` per ``cfg.data``.

    Shapes: returns mean (D,), std (D,) float32.
    """
    mean = folder.mean.astype(np.float32)
    std = training_std(folder.std, feat_bias=cfg.data.feat_bias,
                       official_double_division=cfg.data.official_double_division).astype(np.float32)
    return mean, std


class _FeatureCache:
    """Reads frame ranges of the motions' feature files, cheaply.

    ``in_memory=True`` loads each motion once and keeps it. Otherwise (the default: a big
    corpus need not fit in memory) the .npy header of each file is parsed once and every
    sample reads only its rows with one ``np.fromfile`` at the right offset, which costs a
    small fraction of an ``np.load`` per sample. Files that are not plain little-endian
    C-order float32 fall back to ``HumanML3DFolder.features``.
    """

    def __init__(self, folder: HumanML3DFolder, in_memory: bool):
        self.folder = folder
        self.in_memory = in_memory
        self._cache: dict[str, np.ndarray] = {}
        self._headers: dict[str, tuple | None] = {}

    def _header(self, motion_id: str):
        if motion_id not in self._headers:
            arr = self.folder.features(motion_id, mmap=True)  # validates the file and its shape
            info = None
            if (isinstance(arr, np.memmap) and arr.filename is not None and arr.dtype == np.dtype("<f4")
                    and arr.flags.c_contiguous):
                info = (str(arr.filename), int(arr.offset), int(arr.shape[0]), int(arr.shape[1]))
            self._headers[motion_id] = info
            del arr
        return self._headers[motion_id]

    def rows(self, motion_id: str, start: int, stop: int) -> np.ndarray:
        """Frames ``[start, stop)`` of a motion (clipped to its length). Shapes: -> (stop - start, D).

        Raises T2MLabError naming the file when the frames hold NaN or inf: one such value
        turns every loss and weight of a training stage into NaN.
        """
        frames = self._rows(motion_id, start, stop)
        if not np.isfinite(frames).all():
            bad = np.argwhere(~np.isfinite(frames))[0]
            path = self.folder.root / "new_joint_vecs" / f"{motion_id}.npy"
            raise T2MLabError(
                f"{path} holds non-finite feature values (NaN or inf, first at frame {max(0, start) + int(bad[0])}, "
                f"column {int(bad[1])}), which would train a NaN model; fix or remove that clip "
                f"(`python -m t2mlab data check {self.folder.root}` lists every such file)")
        return frames

    def _rows(self, motion_id: str, start: int, stop: int) -> np.ndarray:
        if self.in_memory:
            arr = self._cache.get(motion_id)
            if arr is None:
                arr = np.ascontiguousarray(self.folder.features(motion_id, mmap=False), dtype=np.float32)
                self._cache[motion_id] = arr
            return arr[start:stop]
        info = self._header(motion_id)
        if info is None:
            return np.asarray(self.folder.features(motion_id, mmap=True)[start:stop], dtype=np.float32)
        path, offset, T, D = info
        start, stop = max(0, min(start, T)), max(0, min(stop, T))
        count = (stop - start) * D
        return np.fromfile(path, dtype="<f4", count=count, offset=offset + 4 * start * D).reshape(stop - start, D)


def _sample_rng(seed: int, epoch: int, max_length: int, index: int) -> np.random.Generator:
    # one generator per (seed, epoch, curriculum length, index): a sample is reproducible
    # without any saved RNG state, whatever the loader's order or worker count
    return np.random.default_rng([int(seed) & 0xFFFFFFFF, int(epoch), int(max_length), int(index)])


# ------------------------------------------------------------------ autoencoder windows
class MotionWindowDataset(Dataset):
    """Every ``window``-frame window of every motion of a split (official ``MotionDatasetV2``).

    Official facts kept: whole motions from the split file, no length filter, no sub-clips,
    no captions; motions shorter than ``window`` are skipped; a motion of T frames gives the
    window starts ``0 .. T - window - 1`` (T - window windows: the final possible window is
    not used, so a motion of exactly ``window`` frames gives none).

    Official off-by-one (§8 item 18): its index -> window map sends indices 0 and 1 to the
    same window (motion 0, start 0) and never reaches the last window of the last motion.
    By default each window is visited once (``official_indexing=False``); pass True to
    reproduce the official map exactly (same length, the duplicate and the missing window).

    Returns ``{"motion": (window, D) float32 normalised}``.
    """

    def __init__(self, folder: HumanML3DFolder, split: str, mean: np.ndarray, std: np.ndarray, window: int, *,
                 official_indexing: bool = False, in_memory: bool = False, ids: Sequence[str] | None = None):
        if window < 4:
            raise T2MLabError(f"autoencoder window must be at least 4 frames, got {window}; set autoencoder.window")
        self.folder = folder
        self.window = int(window)
        self.mean = np.asarray(mean, dtype=np.float32)
        self.std = np.asarray(std, dtype=np.float32)
        self.official_indexing = official_indexing
        self._features = _FeatureCache(folder, in_memory)
        self.ids: list[str] = []
        counts: list[int] = []
        unreadable: list[str] = []
        nonfinite: list[str] = []
        for motion_id in (folder.split_ids(split) if ids is None else ids):
            try:
                n_frames = folder.num_frames(motion_id)
            except T2MLabError:
                unreadable.append(motion_id)  # official: unreadable files are skipped
                continue
            if n_frames < self.window:
                continue
            if not motion_is_finite(folder, motion_id):
                nonfinite.append(motion_id)  # deliberate difference, as build_items (data/items.py)
                continue
            self.ids.append(motion_id)
            counts.append(n_frames - self.window)
        if unreadable:  # as build_items: skipped like the official loader, but not silently
            warn(
                f"MotionWindowDataset skipped {len(unreadable)} ids of split {split!r} whose features are missing or "
                f"unreadable (first: {unreadable[0]}); run `python -m t2mlab data check {folder.root}`"
            )
        self.cumsum = np.cumsum([0] + counts)  # (N + 1,)
        report_nonfinite("MotionWindowDataset", split, folder.root, nonfinite, kept=self.cumsum[-1] > 0,
                         unit="motion", pool="motions long enough for the autoencoder window")
        if self.cumsum[-1] == 0:
            if ids is None and not folder.split_ids(split):
                raise T2MLabError(f"split {split!r} of {folder.root} lists no motions ({split}.txt is empty); add "
                                  "motion ids to it or use a bigger corpus")
            raise T2MLabError(f"split {split!r} of {folder.root} has no motion longer than the autoencoder window of "
                              f"{self.window} frames; lower autoencoder.window or use a bigger corpus")

    def __len__(self) -> int:
        return int(self.cumsum[-1])

    def locate(self, index: int) -> tuple[int, int]:
        """(motion number, window start) of a dataset index."""
        if not 0 <= index < len(self):
            raise IndexError(index)
        if self.official_indexing:
            if index == 0:
                return 0, 0
            motion = int(np.searchsorted(self.cumsum, index)) - 1  # official: searchsorted(...) - 1
            return motion, index - int(self.cumsum[motion]) - 1
        motion = int(np.searchsorted(self.cumsum, index, side="right")) - 1
        return motion, index - int(self.cumsum[motion])

    def __getitem__(self, index: int) -> dict:
        motion_no, start = self.locate(int(index))
        frames = self._features.rows(self.ids[motion_no], start, start + self.window)  # (window, D)
        motion = (np.asarray(frames, dtype=np.float32) - self.mean) / self.std
        return {"motion": motion.astype(np.float32), "index": int(index)}


# ---------------------------------------------------------------- text-motion (training)
class _CaptionedDataset(Dataset):
    """Shared parts: items sorted by length, a ``pointer`` for ``reset_max_len``, captions."""

    def __init__(self, folder: HumanML3DFolder, items: Sequence[MotionItem], vectors: WordVectors,
                 mean: np.ndarray, std: np.ndarray, *, unit_length: int = 4, max_text_len: int = 20,
                 seed: int = 0, in_memory: bool = False):
        if not items:
            raise T2MLabError("the dataset got no items; build them with t2mlab.data.build_items(folder, split)")
        lengths = [it.length for it in items]
        if any(a > b for a, b in zip(lengths, lengths[1:])):
            items = sorted(items, key=lambda it: it.length)  # reset_max_len needs ascending lengths
        self.folder = folder
        self.items = list(items)
        self.lengths = np.array([it.length for it in self.items], dtype=np.int64)  # (N,)
        self.vectors = vectors
        self.mean = np.asarray(mean, dtype=np.float32)
        self.std = np.asarray(std, dtype=np.float32)
        self.unit_length = int(unit_length)
        self.max_text_len = int(max_text_len)
        self.seed = int(seed)
        self.epoch = 0
        self.pointer = 0
        self.max_length = 0
        self._features = _FeatureCache(folder, in_memory)
        vectors.require_specials()

    def set_epoch(self, epoch: int) -> None:
        """Select the epoch's random draws (captions, coins, crops)."""
        self.epoch = int(epoch)

    def reset_max_len(self, length: int) -> None:
        """Keep only items of at least ``length`` frames (official ``pointer = searchsorted``)."""
        self.pointer = int(np.searchsorted(self.lengths, length))  # lengths sorted ascending
        self.max_length = int(length)

    def __len__(self) -> int:
        return len(self.items) - self.pointer

    def _caption(self, item: MotionItem, rng: np.random.Generator):
        caption = random_caption(item, rng)
        word_emb, pos_onehot, cap_len = encode_caption(caption.tokens, self.vectors, max_text_len=self.max_text_len)
        return caption, word_emb, pos_onehot, cap_len

    def _normalise(self, frames: np.ndarray) -> np.ndarray:
        return ((np.asarray(frames, dtype=np.float32) - self.mean) / self.std).astype(np.float32)


class TextMotionDataset(_CaptionedDataset):
    """Training samples of the temporal VAE and the length estimator (official ``Text2MotionDataset``).

    ``reset_max_len(L)`` (L = curriculum snippets x 4 frames) keeps the items of at least L
    frames; each sample then holds a random caption and an L-frame motion crop. The official
    crop, kept for parity (§8 items 11-13), with ``gap = (T - L) // 4`` and a coin that is
    'double' with p = 1/3 (only when unit_length < 10):

    - T == L: the whole motion, ``m_len = L`` (no coin is thrown);
    - gap == 0, or gap == 1 with 'double': the first L frames (start always 0: the official
      code overwrites ``m_length`` before drawing the start), ``m_len = L``;
    - otherwise: a window of ``n = L + 4 gap`` ('single') or ``L + 4 (gap - 1)`` ('double')
      frames at a uniform start in [0, T - n], of which only the FIRST L frames are returned,
      and ``m_len = n`` -- the time-to-arrival then counts from the cropped full length.

    The length estimator uses the dataset at the initial ``max_length = 20`` (never reset), so
    its label ``m_len`` is ``4 floor(T/4)`` (p 2/3) or that minus 4 (p 1/3), as official.

    Returns ``{"word_emb": (L, E), "pos_onehot": (L, P), "cap_len": int, "motion": (max_length, D)
    normalised, "m_len": int, "caption": str, "index": int}``.
    """

    def __init__(self, *args, initial_max_len: int = 20, **kwargs):
        super().__init__(*args, **kwargs)
        self.reset_max_len(initial_max_len)  # official initial max_length = 20

    def crop(self, T: int, rng: np.random.Generator) -> tuple[int, int]:
        """(start frame, m_len) of the official training crop of a T-frame item at ``max_length``."""
        L, u = self.max_length, self.unit_length
        if T == L:
            return 0, L
        double = u < 10 and int(rng.integers(3)) == 2  # choice(['single', 'single', 'double'])
        gap = (T - L) // u
        if gap == 0 or (gap == 1 and double):
            return 0, L  # official bug: randint(0, m_length - max_length) after m_length = max_length
        n = L + u * (gap - 1 if double else gap)
        start = int(rng.integers(T - n + 1))  # random.randint(0, T - n), inclusive
        return start, n

    def __getitem__(self, index: int) -> dict:
        absolute = self.pointer + int(index)
        item = self.items[absolute]
        rng = _sample_rng(self.seed, self.epoch, self.max_length, absolute)
        caption, word_emb, pos_onehot, cap_len = self._caption(item, rng)
        start, m_len = self.crop(item.length, rng)
        first = item.start_frame + start
        motion = self._normalise(self._features.rows(item.source_id, first, first + self.max_length))  # (max_length, D)
        return {"word_emb": word_emb, "pos_onehot": pos_onehot, "cap_len": int(cap_len), "motion": motion,
                "m_len": int(m_len), "caption": caption.text, "index": absolute}


class TextMotionEvalDataset(_CaptionedDataset):
    """Evaluation samples (official ``Text2MotionDatasetV2``): the whole item, padded to 196.

    A random caption; the length rounded to a multiple of 4 with the single/double coin
    (``crop_length``: ground-truth lengths go down to 36 frames); a uniform random window of
    that length; normalised with the meta mean/std; zero-padded to ``max_motion_length``.
    ``tokens`` is ``'_'.join`` of the framed tokens (sos ... eos, unk padding), as official.

    Returns ``{"word_emb": (L, E), "pos_onehot": (L, P), "cap_len": int, "motion": (196, D),
    "m_len": int, "tokens": str, "caption": str, "index": int}``.
    """

    def __init__(self, *args, max_motion_length: int = 196, **kwargs):
        super().__init__(*args, **kwargs)
        self.max_motion_length = int(max_motion_length)
        self.reset_max_len(20)  # official V2 starts at max_length 20 too: every item passes

    def __getitem__(self, index: int) -> dict:
        absolute = self.pointer + int(index)
        item = self.items[absolute]
        rng = _sample_rng(self.seed, self.epoch, self.max_length, absolute)
        caption, word_emb, pos_onehot, cap_len = self._caption(item, rng)
        m_len = crop_length(item.length, rng, self.unit_length)
        start = int(rng.integers(item.length - m_len + 1))  # random.randint(0, len - m_length)
        m_len = min(m_len, self.max_motion_length)
        first = item.start_frame + start
        motion = np.zeros((self.max_motion_length, self.mean.shape[0]), dtype=np.float32)  # (196, D)
        motion[:m_len] = self._normalise(self._features.rows(item.source_id, first, first + m_len))
        framed, _ = frame_tokens(caption.tokens, self.max_text_len)
        return {"word_emb": word_emb, "pos_onehot": pos_onehot, "cap_len": int(cap_len), "motion": motion,
                "m_len": int(m_len), "tokens": "_".join(framed), "caption": caption.text, "index": absolute}


# ------------------------------------------------------------------------------ batching
def collate(samples: Sequence[dict]) -> dict:
    """Stack samples into a batch sorted by ``cap_len``, longest first (official ``collate_fn``).

    Tensors are stacked; strings become lists; every field follows the same order. Motions of
    unequal length (not produced by these datasets) are zero-padded at the end.

    Shapes: word_emb (B, L, E), pos_onehot (B, L, P), cap_len (B,) int64, motion (B, T, D),
    m_len (B,) int64, index (B,) int64; window batches hold only motion (B, T, D) and index.
    """
    if not samples:
        raise T2MLabError("collate got an empty batch")
    if "cap_len" in samples[0]:
        lens = np.array([s["cap_len"] for s in samples])
        order = np.argsort(-lens, kind="stable")  # stable, like sort(reverse=True)
        samples = [samples[i] for i in order]
    out: dict = {}
    for key in samples[0]:
        values = [s[key] for s in samples]
        if isinstance(values[0], str):
            out[key] = values
        elif isinstance(values[0], (int, np.integer)):
            out[key] = torch.tensor(values, dtype=torch.int64)  # (B,)
        else:
            T = max(v.shape[0] for v in values)
            stacked = np.zeros((len(values), T) + values[0].shape[1:], dtype=np.float32)
            for b, v in enumerate(values):
                stacked[b, : v.shape[0]] = v
            out[key] = torch.from_numpy(stacked)  # (B, T, ...)
    return out


class EpochBatchSampler(Sampler):
    """Batches of one epoch: a permutation from ``torch.Generator`` seeded by (seed, epoch).

    ``drop_last`` drops the final partial batch (official loaders all do); ``start_batch``
    skips the first batches (resume mid-epoch). The order depends only on
    (n, batch_size, seed, epoch, shuffle), so a resumed run sees the same batches.
    """

    def __init__(self, n: int, batch_size: int, *, seed: int = 0, epoch: int = 0, shuffle: bool = True,
                 drop_last: bool = True, start_batch: int = 0):
        if batch_size < 1:
            raise T2MLabError(f"batch size must be at least 1, got {batch_size}")
        self.n, self.batch_size, self.seed, self.epoch = int(n), int(batch_size), int(seed), int(epoch)
        self.shuffle, self.drop_last, self.start_batch = shuffle, drop_last, int(start_batch)

    def batches(self) -> list[list[int]]:
        if self.shuffle:
            g = torch.Generator().manual_seed(mix_seed(self.seed, self.epoch))
            order = torch.randperm(self.n, generator=g).tolist()
        else:
            order = list(range(self.n))
        out = [order[i : i + self.batch_size] for i in range(0, self.n, self.batch_size)]
        if self.drop_last and out and len(out[-1]) < self.batch_size:
            out.pop()
        return out

    def __iter__(self) -> Iterator[list[int]]:
        return iter(self.batches()[self.start_batch :])

    def __len__(self) -> int:
        full = self.n // self.batch_size if self.drop_last else -(-self.n // self.batch_size)
        return max(0, full - self.start_batch)


def make_loader(dataset: Dataset, batch_size: int, *, seed: int = 0, epoch: int = 0, shuffle: bool = True,
                drop_last: bool = True, start_batch: int = 0, num_workers: int = 0,
                batch_key: str | None = None) -> DataLoader:
    """A DataLoader over ``dataset`` for one epoch, reproducible from (seed, epoch).

    Calls ``dataset.set_epoch(epoch)`` when the dataset has it (random captions/crops), then
    batches with ``EpochBatchSampler`` and ``collate``. Raises T2MLabError when the dataset is
    smaller than one batch and ``drop_last`` is on (no batch at all), naming ``batch_key`` (the
    config key of the batch size, e.g. "length.batch_size") as the fix.
    """
    if hasattr(dataset, "set_epoch"):
        dataset.set_epoch(epoch)
    if drop_last and len(dataset) < batch_size:
        raise T2MLabError(f"the dataset has {len(dataset)} samples, fewer than one batch of {batch_size}; "
                          f"lower {batch_key or 'the batch size'} or use a bigger corpus")
    sampler = EpochBatchSampler(len(dataset), batch_size, seed=seed, epoch=epoch, shuffle=shuffle,
                                drop_last=drop_last, start_batch=start_batch)
    # the DataLoader draws a base seed for its workers when an iterator starts; from its own
    # generator, so rebuilding a loader on resume never moves the global torch RNG (dropout)
    loader_gen = torch.Generator().manual_seed(mix_seed(seed, epoch))
    return DataLoader(dataset, batch_sampler=sampler, collate_fn=collate, num_workers=num_workers,
                      generator=loader_gen)


# ------------------------------------------------------------------ building from a run
def text_datasets(folder: HumanML3DFolder, items_by_split: dict, vectors: WordVectors, mean, std, cfg, *,
                  kind: str = "train", seed: int | None = None) -> dict:
    """``{split: dataset}`` for each split of ``items_by_split``, at ``cfg``'s text/data settings.

    ``kind`` is ``"train"`` (``TextMotionDataset``) or ``"eval"`` (``TextMotionEvalDataset``).
    Each split gets its own seed stream (``seed`` defaults to ``cfg.train.seed``).
    """
    cls = {"train": TextMotionDataset, "eval": TextMotionEvalDataset}.get(kind)
    if cls is None:
        raise T2MLabError(f"unknown dataset kind {kind!r}; use 'train' or 'eval'")
    seed = cfg.train.seed if seed is None else seed
    extra = {"max_motion_length": cfg.data.max_motion_length} if kind == "eval" else {}
    return {split: cls(folder, items, vectors, mean, std, unit_length=cfg.data.unit_length,
                       max_text_len=cfg.text.max_text_len, seed=split_seed(seed, split), **extra)
            for split, items in items_by_split.items()}


def split_seed(seed: int, split: str) -> int:
    """A per-split seed, so train and val draws are independent streams of one run seed.

    The dataset's own splits have fixed codes; any other split file (``mysplit.txt``) gets a
    code from the sha256 of its name, so two custom splits never share a stream.
    """
    code = {"train": 1, "val": 2, "test": 3, "train_val": 4, "all": 5}.get(split)
    if code is None:
        code = int.from_bytes(hashlib.sha256(str(split).encode()).digest()[:4], "little") | 1 << 32
    return int(np.random.SeedSequence([int(seed) & 0xFFFFFFFF, code]).generate_state(1)[0])


__all__ = [
    "run_mean_std", "MotionWindowDataset", "TextMotionDataset", "TextMotionEvalDataset", "collate",
    "EpochBatchSampler", "make_loader", "text_datasets", "split_seed",
]
