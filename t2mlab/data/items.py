"""Training/evaluation items as the official ``Text2MotionDataset`` builds them, and sampling.

Official-code facts (official-t2m-code.md §8 items 13-14, §9.2), reproduced on purpose:

- A motion whose full length fails the filter ``min_len <= T < max_len`` (40, or 24 for
  KIT, and 200) is skipped **with all its sub-clips**, before its captions are read.
- A caption with start/end other than ``0#0`` becomes its own item, the sub-clip
  ``motion[int(start*20):int(end*20)]`` with that single caption. The 20 is hard-coded,
  **also for KIT** (12.5 fps); kept for parity (``subclip_fps``). The sub-clip must pass
  the same length filter or it is dropped. Its name is a random letter A-W + ``_`` + id
  (the official code draws it with unseeded ``random``; here it comes from ``seed``).
- The whole motion is an item only if at least one caption is ``0#0`` (NaN counts as 0);
  its captions are exactly the ``0#0`` ones. It is listed after that motion's sub-clips.
- ``M``-prefixed mirror ids are ordinary samples (trained and evaluated on).
- Ids whose features or captions are missing or unreadable are skipped (the official loader
  wraps each motion in ``try/except: pass``); here one warning says how many, and
  ``t2mlab.data.check`` lists them. Deliberate difference: blank caption lines are
  skipped, where the official loader crashes on them and so silently drops the motion; so
  are caption lines with an empty tokens field (one warning names the first file), on which
  the official code (and t2mlab before) stops training whenever one is drawn.
- The item list is sorted by length, ascending and stable (the curriculum's
  ``reset_max_len`` relies on it); ties keep construction order.
- Deliberate difference: a motion whose features hold NaN or inf is skipped with its
  sub-clips (one warning names them). HumanML3D ships two (007975 and its mirror, 84 frames,
  which pass the length filter); the official Mean/Std computation skips them, its loaders do
  not, and one such frame in a batch turns every loss and weight into NaN. Each file is read
  once per process for this check (``motion_is_finite``; the autoencoder's
  windows skip such motions too).

Per draw: a random caption (``random_caption``); a length rounded to a multiple of
``unit_length`` with the single/double coin (``crop_length``); a random window of that
length (``random_crop``).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from t2mlab.data.captions import Caption
from t2mlab.data.humanml3d import HumanML3DFolder
from t2mlab.errors import T2MLabError, warn

SUBCLIP_PREFIXES = "ABCDEFGHIJKLMNOPQRSTUVW"  # official: random.choice('ABCDEFGHIJKLMNOPQRSTUVW')


@dataclass(frozen=True)
class MotionItem:
    """One sample: frames ``[start_frame, end_frame)`` of motion ``source_id`` and its captions."""

    name: str
    source_id: str
    start_frame: int
    end_frame: int
    captions: tuple[Caption, ...]

    @property
    def length(self) -> int:
        """Number of frames T of the item."""
        return self.end_frame - self.start_frame


_FINITE: dict[tuple[str, int, int], bool] = {}  # (path, mtime_ns, size) -> all values finite


def motion_is_finite(folder: HumanML3DFolder, motion_id: str) -> bool:
    """Whether a motion's features are all finite (read once per file version and process)."""
    path = folder.root / "new_joint_vecs" / f"{motion_id}.npy"
    st = path.stat()
    key = (str(path), st.st_mtime_ns, st.st_size)
    if key not in _FINITE:
        _FINITE[key] = bool(np.isfinite(folder.features(motion_id, mmap=True)).all())
    return _FINITE[key]


def report_nonfinite(who: str, split: str, root, skipped: list[str], *, kept: bool, unit: str, pool: str) -> None:
    """After ``who`` skipped the motions ``skipped`` for NaN or inf features: one warning naming
    them, or, when nothing usable was ``kept``, one error (``unit`` is what is missing, "item" or
    "motion"; ``pool`` which motions were looked at). Used by ``build_items`` and the
    autoencoder's ``MotionWindowDataset``."""
    if not skipped:
        return
    if not kept:
        raise T2MLabError(
            f"split {split!r} of {root} has no usable {unit}: all {len(skipped)} {pool} hold NaN or inf features "
            f"(first: new_joint_vecs/{skipped[0]}.npy), which would train a NaN model; fix or regenerate them "
            f"(`python -m t2mlab data check {root}` lists every one)")
    warn(
        f"{who} skipped {len(skipped)} ids of split {split!r} whose features hold NaN or inf "
        f"({', '.join(skipped[:4])}{', ...' if len(skipped) > 4 else ''}), which would train a NaN model; "
        f"`python -m t2mlab data check {root}` lists them"
    )


def _as_folder(folder: HumanML3DFolder | str | Path) -> HumanML3DFolder:
    return folder if isinstance(folder, HumanML3DFolder) else HumanML3DFolder(folder)


def subclip_frames(caption: Caption, n_frames: int, subclip_fps: float = 20.0) -> tuple[int, int]:
    """A sub-clip caption's frames ``[start, end)`` in a motion of ``n_frames``, as the official
    loader cuts them: ``int()`` truncation of start*fps and end*fps, clamped to the motion."""
    start = min(int(caption.start * subclip_fps), n_frames)
    end = max(start, min(int(caption.end * subclip_fps), n_frames))
    return start, end


def build_items(
    folder: HumanML3DFolder | str | Path,
    split: str,
    *,
    min_len: int | None = None,
    max_len: int = 200,
    unit_length: int = 4,
    subclip_fps: float = 20.0,
    seed: int = 0,
) -> list[MotionItem]:
    """The items of one split, built and sorted as the official ``Text2MotionDataset`` does.

    ``min_len`` defaults to the dataset's (40 t2m, 24 kit); ``max_len`` is exclusive.
    ``unit_length`` is only used to check that every kept item can be cropped to a
    positive multiple of it (``min_len >= 2 * unit_length``). ``seed`` fixes the sub-clip
    name prefixes. Raises T2MLabError when no item survives.
    """
    folder = _as_folder(folder)
    min_len = folder.spec.min_len if min_len is None else min_len
    if unit_length < 1 or min_len < 2 * unit_length or max_len <= min_len:
        raise T2MLabError(
            f"length filter {min_len} <= T < {max_len} with unit_length {unit_length} is unusable; "
            "need unit_length >= 1, min_len >= 2*unit_length and max_len > min_len"
        )
    rng = np.random.default_rng(seed)
    items: list[MotionItem] = []
    unreadable: list[str] = []
    nonfinite: list[str] = []
    untokenised: list[str] = []  # caption files with a line whose tokens field is empty
    for motion_id in folder.split_ids(split):
        try:
            n_frames = folder.num_frames(motion_id)
        except T2MLabError:
            unreadable.append(motion_id)  # official: missing/unreadable motions are skipped
            continue
        if not (min_len <= n_frames < max_len):
            continue  # official: the whole file, sub-clips included, is skipped
        if not motion_is_finite(folder, motion_id):
            nonfinite.append(motion_id)  # deliberate difference (module docstring)
            continue
        try:
            captions = folder.captions(motion_id)
        except T2MLabError:
            unreadable.append(motion_id)
            continue
        whole: list[Caption] = []
        used: set[str] = set()
        for caption in captions:
            if not caption.tokens:  # deliberate difference (module docstring): skipped, not a crash when drawn
                untokenised.append(f"texts/{motion_id}.txt")
                continue
            if caption.is_whole:
                whole.append(caption)
                continue
            start, end = subclip_frames(caption, n_frames, subclip_fps)
            if not (min_len <= end - start < max_len):
                continue
            free = [c for c in SUBCLIP_PREFIXES if f"{c}_{motion_id}" not in used]
            if free:  # official redraws until unused: the same as drawing among unused letters
                name = f"{free[rng.integers(len(free))]}_{motion_id}"
            else:  # official would loop forever with > 23 sub-clips of one motion
                name = f"{SUBCLIP_PREFIXES[rng.integers(len(SUBCLIP_PREFIXES))]}{len(used)}_{motion_id}"
            used.add(name)
            items.append(MotionItem(name, motion_id, start, end, (caption,)))
        if whole:
            items.append(MotionItem(motion_id, motion_id, 0, n_frames, tuple(whole)))
    if unreadable:
        warn(
            f"build_items skipped {len(unreadable)} ids of split {split!r} whose features or captions are missing or "
            f"unreadable (first: {unreadable[0]}); run `python -m t2mlab data check {folder.root}`"
        )
    if untokenised:
        warn(
            f"build_items skipped {len(untokenised)} captions of split {split!r} with an empty tokens field "
            f"(first: {untokenised[0]}; the caption has no word/POS tokens to encode); tokenise them as HumanML3D "
            f"does or delete those lines (`python -m t2mlab data check {folder.root}` lists them)"
        )
    report_nonfinite("build_items", split, folder.root, nonfinite, kept=bool(items), unit="item",
                     pool="motions that pass the length filter")
    if not items:
        raise T2MLabError(
            f"split {split!r} of {folder.root} has no item with {min_len} <= frames < {max_len}; "
            "check the split file and the motion lengths (python -m t2mlab data check DIR)"
        )
    items.sort(key=lambda item: item.length)  # stable, as official sorted(..., key=length)
    return items


def item_features(folder: HumanML3DFolder, item: MotionItem, *, mmap: bool = True) -> np.ndarray:
    """The frames of an item. Shapes: -> (T, D) float32."""
    return folder.features(item.source_id, mmap=mmap)[item.start_frame : item.end_frame]  # (T, D)


def random_caption(item: MotionItem, rng: np.random.Generator) -> Caption:
    """One of the item's captions, uniformly (official ``random.choice(text_list)``)."""
    return item.captions[int(rng.integers(len(item.captions)))]


def crop_length(m_len: int, rng: np.random.Generator, unit_length: int = 4) -> int:
    """Round a length down to a multiple of ``unit_length`` with the official coin.

    With p = 2/3 ('single') ``u*floor(m/u)``, with p = 1/3 ('double') ``u*(floor(m/u) - 1)``;
    the coin is only thrown when ``unit_length < 10`` (else always 'single', no draw), as
    ``Text2MotionDatasetV2``. So ground-truth test lengths go down to 36 frames for t2m.
    """
    if m_len < 1 or unit_length < 1:
        raise T2MLabError(f"crop_length needs m_len >= 1 and unit_length >= 1, got {m_len} and {unit_length}")
    units = m_len // unit_length
    if unit_length < 10 and int(rng.integers(3)) == 2:  # choice(['single', 'single', 'double'])
        units -= 1
    if units < 1:
        raise T2MLabError(
            f"a motion of {m_len} frames is too short to crop to a positive multiple of {unit_length}; "
            "raise the length filter's min_len"
        )
    return units * unit_length


def random_crop(motion: np.ndarray, length: int, rng: np.random.Generator) -> np.ndarray:
    """A random window of ``length`` frames; the start is uniform in [0, T - length].

    Shapes: motion (T, ...) -> (length, ...).
    """
    n_frames = len(motion)
    if not 1 <= length <= n_frames:
        raise T2MLabError(f"cannot crop {length} frames from a motion of {n_frames} frames; use 1 <= length <= T")
    start = int(rng.integers(n_frames - length + 1))
    return motion[start : start + length]  # (length, D)


@dataclass(frozen=True)
class SplitStats:
    """Length and caption statistics of one split's items, for plots.

    ``lengths`` (N,) frames per item; ``words_per_caption`` (K,) tokens per caption;
    ``vocabulary`` word -> count; ``pos_counts`` tag -> count; ``fps`` of the frames.
    """

    lengths: np.ndarray
    words_per_caption: np.ndarray
    vocabulary: Counter
    pos_counts: Counter
    fps: float

    @property
    def seconds(self) -> np.ndarray:
        return self.lengths / self.fps


def items_for(folder: HumanML3DFolder | str | Path, split: str, data, *, seed: int = 0) -> list[MotionItem]:
    """``build_items`` with a run config's length filter: ``data`` is ``RunConfig.data``
    (``min_motion_len``, ``max_motion_len``, ``unit_length``), as every stage and the protocol use it."""
    return build_items(folder, split, min_len=data.min_motion_len, max_len=data.max_motion_len,
                       unit_length=data.unit_length, seed=seed)


def length_and_caption_stats(folder: HumanML3DFolder | str | Path, split: str, **build_kwargs) -> SplitStats:
    """Statistics of ``build_items(folder, split, **build_kwargs)``; each caption counted once."""
    folder = _as_folder(folder)
    items = build_items(folder, split, **build_kwargs)
    vocabulary: Counter = Counter()
    pos_counts: Counter = Counter()
    words_per_caption = []
    for item in items:
        for caption in item.captions:
            words_per_caption.append(len(caption.tokens))
            vocabulary.update(caption.words)
            pos_counts.update(caption.tags)
    return SplitStats(
        lengths=np.array([item.length for item in items], dtype=np.int64),
        words_per_caption=np.array(words_per_caption, dtype=np.int64),
        vocabulary=vocabulary,
        pos_counts=pos_counts,
        fps=folder.fps,
    )
