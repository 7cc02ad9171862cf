"""``python -m t2mlab data check DIR``: validate a HumanML3D-layout folder, report every problem.

The official loaders hide most data errors: ``Text2MotionDataset`` wraps each motion in
``try/except: pass`` (a corrupt file, a missing caption file or one blank line silently
drops the motion), ``cal_mean_variance`` skips NaN files, and a token without ``/``
crashes the word vectoriser mid-training. This check walks the whole folder once and lists
every problem with the file it is in, without stopping at the first, plus a summary
(counts per split, lengths, minutes, vocabulary, POS tags) of what the loaders will see.

Problems make the command exit 1; warnings (legal but suspicious, e.g. a NaN start time
that the official code reads as 0, or a features file holding NaN, which every reader skips
as HumanML3D's release needs) are listed but do not. Every ``.npy`` is loaded with
``allow_pickle=False``.
"""

from __future__ import annotations

import sys
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple, TextIO

import numpy as np

from t2mlab.data.captions import UPOS_TAGS, parse_caption_line
from t2mlab.data.humanml3d import DATASETS, INCOMPLETE_MARKER, NPY_MAGIC, SPLITS, dataset_from_sizes, incomplete_fix, \
    is_hidden, is_incomplete
from t2mlab.data.items import subclip_frames
from t2mlab.data.normalize import feature_groups
from t2mlab.errors import T2MLabError
from t2mlab.io import write_json


#: a file whose name starts with "." (macOS writes "._<name>" metadata beside files copied to other disks)
HIDDEN_NOTE = ("hidden file (such as macOS's .DS_Store and '._<name>' metadata of copied files); the loaders "
               "ignore it: leave it or delete it")


class Problem(NamedTuple):
    """One finding: the file (relative to the dataset root) and what is wrong with it."""

    file: str
    message: str


@dataclass
class CheckReport:
    """Result of ``check_dataset``: ``problems`` (exit 1), ``warnings`` and a ``summary``."""

    root: str
    problems: list[Problem] = field(default_factory=list)
    warnings: list[Problem] = field(default_factory=list)
    summary: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.problems

    def to_dict(self) -> dict:
        return {
            "root": self.root,
            "ok": self.ok,
            "problems": [p._asdict() for p in self.problems],
            "warnings": [w._asdict() for w in self.warnings],
            "summary": self.summary,
        }


def _load(path: Path) -> tuple[np.ndarray | None, str | None]:
    try:
        with open(path, "rb") as f:
            if f.read(6) != NPY_MAGIC:  # else np.load would blame "pickled data" for any garbage
                return None, "not a .npy file (no NUMPY header); regenerate or re-download it"
        return np.load(path, allow_pickle=False), None
    except (ValueError, OSError, EOFError) as exc:
        return None, f"unreadable or corrupt .npy file ({type(exc).__name__}: {exc})"


def _missing(path: Path) -> str:
    """How an expected file or folder is absent: "missing", or "a folder"/"a file" where the other kind is."""
    if path.is_dir():
        return "a folder, not a file"
    if path.exists():
        return "a file, not a folder"
    return "missing"


def _non_finite(arr: np.ndarray) -> str | None:
    if arr.dtype.kind != "f":
        return None
    n_nan, n_inf = int(np.isnan(arr).sum()), int(np.isinf(arr).sum())
    if n_nan or n_inf:
        return f"contains {n_nan} NaN and {n_inf} inf values"
    return None


class _Checker:
    def __init__(self, root: Path, dataset: str):
        self.root = root
        self.dataset = dataset
        self.report = CheckReport(str(root))
        self.frames: dict[str, int] = {}  # id -> T of every readable, well-shaped feature file
        self.nonfinite: set[str] = set()  # ids whose features hold NaN or inf (warned about; the loaders skip them)
        self.feature_ids: set[str] = set()  # every id with a .npy in new_joint_vecs (readable or not)
        # (file:line, frames) of each sub-clip caption of a kept motion that the length filter drops
        self.short_subclips: list[tuple[str, int]] = []
        self.detected: str | None = None  # the dataset the motions' sizes say (what --dataset auto picks)
        self.first_subclip: str | None = None  # file:line of the first sub-clip caption (KIT-ML's 20 fps note)
        self.said_other = False  # the --dataset hint was given in full once (_other_dataset)

    def problem(self, path: Path | str, message: str) -> None:
        self.report.problems.append(Problem(self._rel(path), message))

    def warn(self, path: Path | str, message: str) -> None:
        self.report.warnings.append(Problem(self._rel(path), message))

    def _rel(self, path: Path | str) -> str:
        path = Path(path)
        try:
            rel = str(path.relative_to(self.root))
        except ValueError:
            return str(path)
        return str(path) if rel == "." else rel

    # ---------------------------------------------------------------------------------------
    def run(self) -> CheckReport:
        if not self.root.is_dir():
            self.problem(self.root, "dataset folder does not exist; pass a HumanML3D-layout folder "
                         "or create one with `python -m t2mlab data synth --out DIR`")
            return self.report
        if is_incomplete(self.root):  # every reader refuses it; the rest is still checked
            self.problem(self.root / INCOMPLETE_MARKER, f"the folder is incomplete: {incomplete_fix(self.root)}")
        infos = self.load_features()
        self.spec = DATASETS[self.decide_dataset(infos)]
        self.check_features(infos)
        self.check_joints()
        captions = self.check_texts()
        split_ids = self.check_splits()
        self.check_stats()
        self.summarize(captions, split_ids)
        self.summarize_items(split_ids)
        return self.report

    def load_features(self) -> dict[str, tuple[tuple[int, ...], np.dtype, str | None]]:
        """Shape, dtype and non-finite finding of every readable feature file (arrays not kept)."""
        folder = self.root / "new_joint_vecs"
        infos: dict[str, tuple[tuple[int, ...], np.dtype, str | None]] = {}
        if not folder.is_dir():
            self.problem(folder, f"folder new_joint_vecs/ is {_missing(folder)}; it must hold one (T, D) .npy per motion")
            return infos
        for path in sorted(folder.iterdir()):
            if is_hidden(path):
                self.warn(path, HIDDEN_NOTE)
                continue
            if path.suffix != ".npy":
                self.warn(path, "not a .npy file; ignored by the loaders")
                continue
            self.feature_ids.add(path.stem)
            arr, error = _load(path)
            if error:
                self.problem(path, error)
            else:  # one file in memory at a time: real HumanML3D is 4 GB of features
                infos[path.stem] = (arr.shape, arr.dtype, _non_finite(arr))
        return infos

    def decide_dataset(self, infos: dict) -> str:
        if self.dataset != "auto" and self.dataset not in DATASETS:
            raise T2MLabError(f"unknown dataset {self.dataset!r}; use 't2m', 'kit' or 'auto'")
        self.detected = self._detect(infos)
        return self.detected if self.dataset == "auto" else self.dataset

    def _other_dataset(self, size: int, attr: str) -> str:
        """``"; that is the kit (KIT-ML) size ...: check it with --dataset kit ..."`` when a file of
        ``size`` (``attr``: dim or joints_num) fits the dataset the folder's motions are, but
        --dataset named another one (the whole sentence once, then a short pointer to it); else ""."""
        if self.dataset == "auto" or self.detected in (None, self.spec.name):
            return ""
        other = DATASETS[self.detected]
        if getattr(other, attr) != size:
            return ""
        if self.said_other:
            return f"; the {other.name} size: check the folder with --dataset {other.name} (first such problem)"
        self.said_other = True
        label = "KIT-ML" if other.name == "kit" else "HumanML3D"
        return (f"; that is the {other.name} ({label}) size, which this folder's motions have, but the folder was "
                f"checked as {self.spec.name} (--dataset {self.spec.name}): check it with --dataset {other.name} or auto "
                f"(in Python dataset={other.name!r})")

    def _detect(self, infos: dict) -> str:
        # every readable motion's size (HumanML3DFolder's rule, dataset_from_sizes), then Mean.npy
        def mean_dim() -> int | None:
            mean_path = self.root / "Mean.npy"
            mean = _load(mean_path)[0] if mean_path.is_file() else None
            return mean.shape[0] if mean is not None and mean.ndim == 1 else None

        return dataset_from_sizes([shape[-1] for shape, _, _ in infos.values() if len(shape) == 2], mean_dim, self.root)

    def check_features(self, infos: dict) -> None:
        dim = self.spec.dim
        for motion_id, (shape, dtype, non_finite) in infos.items():
            path = self.root / "new_joint_vecs" / f"{motion_id}.npy"
            if dtype.kind != "f":
                self.problem(path, f"dtype {dtype} is not floating point; save the features as float32")
                continue
            if len(shape) != 2 or shape[1] != dim:
                other = self._other_dataset(shape[1], "dim") if len(shape) == 2 else ""
                self.problem(path, f"shape {shape} is not (T, {dim}) for {self.spec.name}" + (other or (
                    "; wrong feature size: recompute its features from its joints (`python -m t2mlab features`) or "
                    "remove the id from the split files")))
                continue
            if shape[0] == 0:
                self.problem(path, "empty motion (0 frames)")
                continue
            if dtype != np.float32:
                self.warn(path, f"dtype {dtype}; HumanML3D ships float32 (the reader converts)")
            if non_finite is not None:  # legal: every reader skips it (HumanML3D itself ships two such files)
                self.nonfinite.add(motion_id)
                self.warn(path, f"{non_finite}: every t2mlab training and evaluation dataset skips this motion and "
                                "its sub-clips, as HumanML3D's own 007975 and M007975, and the official Mean/Std "
                                "skip the file; regenerate it if you need the motion")
            self.frames[motion_id] = shape[0]

    def check_joints(self) -> None:
        folder = self.root / "new_joints"
        if not folder.is_dir():
            return  # optional: training uses features only
        shape = (self.spec.joints_num, 3)
        seen = set()
        for path in sorted(folder.glob("*.npy")):
            if is_hidden(path):
                self.warn(path, HIDDEN_NOTE)
                continue
            seen.add(path.stem)
            arr, error = _load(path)
            if error:
                self.problem(path, error)
                continue
            if arr.ndim != 3 or arr.shape[1:] != shape:
                other = self._other_dataset(arr.shape[1], "joints_num") if arr.ndim == 3 and arr.shape[2] == 3 else ""
                self.problem(path, f"shape {arr.shape} is not (T, {shape[0]}, 3)" + (other or "; wrong joints shape"))
                continue
            if (message := _non_finite(arr)) is not None:  # as for features: legal, nothing trains on joints
                self.warn(path, f"{message}; rendering this file would fail (training and evaluation use "
                                "new_joint_vecs/ only); regenerate it from the features (`python -m t2mlab joints`) "
                                "if you need it")
            if path.stem not in self.feature_ids:
                self.warn(path, "joints without a features file in new_joint_vecs/")
            elif path.stem in self.frames and arr.shape[0] != self.frames[path.stem]:
                self.problem(path, f"{arr.shape[0]} frames but its features have {self.frames[path.stem]}")
        for motion_id in sorted(self.feature_ids - seen):
            self.warn(folder / f"{motion_id}.npy", "missing (new_joints/ exists but this motion has no joints)")

    def check_texts(self) -> list:
        folder = self.root / "texts"
        captions = []
        if not folder.is_dir():
            self.problem(folder, f"folder texts/ is {_missing(folder)}; it must hold one caption file per motion")
            return captions
        text_ids = {p.stem for p in folder.glob("*.txt") if not is_hidden(p)}
        for motion_id in sorted(self.feature_ids - text_ids):
            self.problem(folder / f"{motion_id}.txt", "missing caption file for an existing motion; restore it from the "
                         "dataset download or remove the id from the split files")
        for path in sorted(folder.glob("*.txt")):
            if is_hidden(path):
                self.warn(path, HIDDEN_NOTE)
                continue
            if path.stem not in self.feature_ids:
                self.warn(path, "captions without a features file in new_joint_vecs/")
            try:
                lines = path.read_text(encoding="utf-8-sig").splitlines()
            except UnicodeDecodeError:
                self.problem(path, "not UTF-8 text")
                continue
            except OSError as exc:
                self.problem(path, f"unreadable ({exc.strerror})")
                continue
            n_frames = self.frames.get(path.stem)
            n_ok = 0
            n_before = len(self.report.problems)
            for number, line in enumerate(lines, start=1):
                where = f"{self._rel(path)}:{number}"
                if not line.strip():
                    # a warning: the loaders here skip the line (README), but the official one drops the whole
                    # motion on it, so results on this folder would differ from the official code's
                    self.warn(where, "blank line: t2mlab skips it, the official loader drops the whole motion on it; "
                                     "delete it")
                    continue
                try:
                    caption = parse_caption_line(line)
                except T2MLabError as exc:
                    self.problem(where, str(exc))
                    continue
                n_ok += 1
                captions.append(caption)
                extra = line.strip().count("#") - 3
                if extra > 0:
                    self.warn(where, f"{extra} '#'-separated field(s) after start#end, which the loaders ignore; "
                                        "remove the stray '#' characters")
                self.check_caption(where, line, caption, n_frames)
            if n_ok == 0 and len(self.report.problems) == n_before:  # not already explained by a bad line
                self.problem(path, "no captions; every motion needs at least one caption line")
        n_sub = sum(1 for c in captions if not c.is_whole)
        if n_sub and self.spec.fps != 20 and self.first_subclip is not None:
            # official quirk, kept (t2mlab.data.items): motion[int(start*20):int(end*20)] whatever the frame rate
            r = 20 / self.spec.fps
            self.warn(self.first_subclip, f"{n_sub} sub-clip caption(s) in this {self.spec.name} folder (this is the first): "
                      f"the loaders cut start#end seconds at 20 fps, as the official loader does also for "
                      f"{self.spec.fps:g} fps motions, so seconds s to e become frames 20·s to 20·e, i.e. seconds {r:g}·s "
                      f"to {r:g}·e of the motion; write the times as frame / 20, or 0.0#0.0 for the whole motion")
        return captions

    def check_caption(self, where: str, line: str, caption, n_frames: int | None) -> None:
        if not caption.text.strip():
            self.problem(where, "empty caption text; write the caption before the first '#', or delete the line")
        if not caption.tokens:
            self.problem(where, "empty token list; tag the caption (word/POS ...)")
        for token in caption.tokens:
            word, tag = token.split("/")
            if tag not in UPOS_TAGS:
                self.problem(where, f"token {token!r} has unknown POS tag {tag!r}; expected a UPOS tag such as NOUN or VERB")
            elif not word.isalpha():
                self.warn(where, f"token {token!r} is not alphabetic (HumanML3D drops such tokens)")
        start_field, end_field = line.strip().split("#")[2:4]
        if "nan" in (start_field.strip().lower(), end_field.strip().lower()):
            self.warn(where, "NaN start/end; the official code reads it as 0")
        if caption.is_whole:
            return
        if self.first_subclip is None:
            self.first_subclip = where
        at = ("20 fps" if self.spec.fps == 20 else
              f"20 fps, as the official loader cuts sub-clips also for this folder's {self.spec.fps:g} fps motions")
        # legal but suspicious: the loaders (official and ours) drop such a sub-clip and keep the rest
        if caption.end <= caption.start:
            self.warn(where, f"sub-clip end {caption.end} s is not after its start {caption.start} s; the loaders "
                             "drop this sub-clip")
        elif n_frames is not None and int(caption.start * 20) >= n_frames:
            self.warn(where, f"sub-clip starts at frame {int(caption.start * 20)} ({at}), past the motion's "
                             f"{n_frames} frames; the loaders drop this sub-clip")
        elif n_frames is not None and self.spec.min_len <= n_frames < 200:
            # legal and common (HumanML3D has many): counted in the summary, one line for all
            start, end = subclip_frames(caption, n_frames)
            if not self.spec.min_len <= end - start < 200:
                self.short_subclips.append((where, end - start))

    def check_splits(self) -> dict[str, list[str]]:
        split_ids: dict[str, list[str]] = {}
        for name in SPLITS:
            path = self.root / f"{name}.txt"
            if not path.is_file():
                self.problem(path, f"split file {name}.txt is {_missing(path)}; restore it (one motion id per line; "
                                  "HumanML3D ships train, val, test, train_val and all)")
                continue
            try:
                ids = [s.strip() for s in path.read_text(encoding="utf-8-sig").splitlines() if s.strip()]
            except (UnicodeDecodeError, OSError):
                self.problem(path, "unreadable split file (not UTF-8 text)")
                continue
            split_ids[name] = ids
            if not ids and name in ("train", "test"):  # legal (a folder for one use), but say what it rules out
                use = "training" if name == "train" else "evaluation"
                self.warn(path, f"split file {name}.txt lists no ids, so {use} finds no motions in this folder; "
                                f"list the {name} motions, one id per line, to use it for {use}")
            for motion_id, count in Counter(ids).items():
                if count > 1:
                    self.warn(path, f"id {motion_id} is listed {count} times")
            for motion_id in dict.fromkeys(ids):
                if motion_id not in self.feature_ids:
                    self.problem(path, f"id {motion_id} has no new_joint_vecs/{motion_id}.npy")
        sets = {name: set(ids) for name, ids in split_ids.items()}
        pairs = [("train", "val"), ("train", "test"), ("val", "test")]
        for a, b in pairs:
            if a in sets and b in sets:
                for motion_id in sorted(sets[a] & sets[b]):
                    self.problem(f"{b}.txt", f"id {motion_id} is also in {a}.txt (train/val/test must not overlap)")
        base_split = {i: n for n in ("train", "val", "test") if n in sets for i in sets[n]}
        for motion_id, name in sorted(base_split.items()):
            mirror = base_split.get(f"M{motion_id}")
            if mirror is not None and mirror != name:
                self.warn(f"{name}.txt", f"id {motion_id} is in {name} but its mirror M{motion_id} is in {mirror} (leakage)")
        for union_name, parts in (("train_val", ("train", "val")), ("all", ("train", "val", "test"))):
            if union_name in sets and all(p in sets for p in parts):
                expected = set().union(*(sets[p] for p in parts))
                if sets[union_name] != expected:
                    self.problem(
                        f"{union_name}.txt",
                        f"differs from the union of {'+'.join(parts)} ({len(sets[union_name] - expected)} extra, "
                        f"{len(expected - sets[union_name])} missing ids)",
                    )
        listed = set().union(*sets.values()) if sets else set()
        for motion_id in sorted(self.feature_ids - listed):
            self.problem(f"new_joint_vecs/{motion_id}.npy", "motion is in no split file")
        return split_ids

    def check_stats(self) -> None:
        dim = self.spec.dim
        for name in ("Mean.npy", "Std.npy"):
            path = self.root / name
            if not path.is_file():
                self.problem(path, f"{name} is {_missing(path)}; compute it with t2mlab.data.normalize.mean_std")
                continue
            arr, error = _load(path)
            if error:
                self.problem(path, error)
                continue
            if arr.shape != (dim,) or arr.dtype.kind != "f":
                other = self._other_dataset(arr.shape[0], "dim") if arr.ndim == 1 and arr.dtype.kind == "f" else ""
                self.problem(path, f"shape {arr.shape} dtype {arr.dtype} is not ({dim},) float for {self.spec.name}" + (
                    other or "; restore it from the dataset download, or recompute it from the training "
                             "features with t2mlab.data.normalize.mean_std"))
                continue
            if (message := _non_finite(arr)) is not None:
                self.problem(path, f"{message}; recompute it (t2mlab.data.normalize.mean_std skips non-finite files)")
                continue
            if name == "Std.npy":
                bad = np.flatnonzero(arr <= 0)
                if bad.size:
                    self.problem(path, f"zero or negative std in {bad.size} dims (first: {bad[:5].tolist()}); normalising would divide by zero")
                    continue
                for group, sl in feature_groups(dim).items():
                    if np.ptp(arr[sl]) > 1e-6 * max(float(np.abs(arr[sl]).max()), 1e-12):
                        self.warn(path, f"std of group {group} is not constant; HumanML3D group-averages it")

    def summarize(self, captions: list, split_ids: dict[str, list[str]]) -> None:
        lengths = np.array(sorted(self.frames.values()), dtype=np.int64)
        spec = self.spec
        filtered = int(((lengths < spec.min_len) | (lengths >= 200)).sum()) if lengths.size else 0
        pos = Counter(tag for c in captions for tag in c.tags)
        self.report.summary = {
            "dataset": spec.name,
            "dim": spec.dim,
            "fps": spec.fps,
            "split_counts": {name: len(ids) for name, ids in split_ids.items()},
            "motions": int(lengths.size),
            "mirrored_motions": sum(1 for i in self.frames if i.startswith("M")),
            "captions": len(captions),
            "subclip_captions": sum(1 for c in captions if not c.is_whole),
            "frames_min": int(lengths.min()) if lengths.size else 0,
            "frames_median": float(np.median(lengths)) if lengths.size else 0.0,
            "frames_max": int(lengths.max()) if lengths.size else 0,
            "total_minutes": float(lengths.sum() / spec.fps / 60.0),
            f"motions_outside_{spec.min_len}_to_199_frames": filtered,
            "vocabulary_size": len({w for c in captions for w in c.words}),
            "pos_counts": dict(sorted(pos.items(), key=lambda kv: (-kv[1], kv[0]))),
            # sub-clip captions of motions that pass the filter, themselves outside it: the loaders
            # (official and ours) drop them; the first few are named
            "subclips_outside_filter": len(self.short_subclips),
            "subclips_outside_filter_first": [f"{where} ({n} frames)" for where, n in self.short_subclips[:3]],
        }


    def summarize_items(self, split_ids: dict[str, list[str]]) -> None:
        """What the loaders will see: each split's items (``data.items.build_items``: the length
        filter, sub-clips, skipped motions), and a warning for each motion that passes the filter
        but gives no item (its only captions are sub-clips outside the filter)."""
        import warnings

        from t2mlab.data.humanml3d import HumanML3DFolder
        from t2mlab.data.items import build_items

        try:
            folder = HumanML3DFolder(self.root, dataset=self.spec.name)
        except T2MLabError:
            return  # the layout itself is broken (or the folder incomplete): the problems above say how
        items = {}
        for split in ("train", "val", "test"):
            if split not in split_ids:
                continue
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # what it skips is reported above, file by file
                try:
                    built = build_items(folder, split, min_len=self.spec.min_len)
                except T2MLabError:
                    built = []
            items[split] = {"items": len(built), "subclips": sum(it.name != it.source_id for it in built)}
            sources = {it.source_id for it in built}
            for motion_id in split_ids[split]:
                n = self.frames.get(motion_id)
                if n is not None and self.spec.min_len <= n < 200 and motion_id not in sources \
                        and motion_id not in self.nonfinite:
                    self.warn(f"texts/{motion_id}.txt", f"the motion is in {split}.txt and passes the length filter, "
                              "but gives no item: it has no whole-motion (0#0) caption and none of its sub-clips "
                              f"is {self.spec.min_len} to 199 frames long, so the loaders never see it")
        self.report.summary["items"] = items


def check_dataset(root: str | Path, *, dataset: str = "auto") -> CheckReport:
    """Validate a dataset folder; every problem is reported with its file (see module docs)."""
    return _Checker(Path(root), dataset).run()


def format_report(report: CheckReport) -> str:
    """Human-readable report for the command line."""
    s = report.summary
    lines = [f"t2mlab data check: {report.root}"]
    if s:
        lines[0] += f" ({s['dataset']}, D={s['dim']}, {s['fps']:g} fps)"
    for title, entries in (("problems", report.problems), ("warnings", report.warnings)):
        if entries:
            lines.append(f"{len(entries)} {title if len(entries) > 1 else title[:-1]}:")
            lines += [f"  {p.file}: {p.message}" for p in entries]
    if s:
        lines.append("summary:")
        splits = ", ".join(f"{k} {v}" for k, v in s["split_counts"].items()) or "none"
        lines.append(f"  split ids: {splits}")
        lines.append(f"  motions: {s['motions']} ({s['mirrored_motions']} mirrored), {s['total_minutes']:.2f} min")
        lines.append(f"  frames per motion: min {s['frames_min']}, median {s['frames_median']:g}, max {s['frames_max']}")
        key = next(k for k in s if k.startswith("motions_outside_"))
        lines.append(f"  motions outside the length filter ({key[16:].replace('_', ' ')}): {s[key]}")
        lines.append(f"  captions: {s['captions']} ({s['subclip_captions']} on sub-clips); vocabulary {s['vocabulary_size']} words")
        if s.get("subclips_outside_filter"):
            lines.append(f"  sub-clip captions the loaders drop (outside {DATASETS[s['dataset']].min_len} to 199 frames, as "
                         f"the official loader does): {s['subclips_outside_filter']}; first: "
                         + ", ".join(s["subclips_outside_filter_first"]))
        if s["pos_counts"]:
            lines.append("  POS tags: " + ", ".join(f"{k} {v}" for k, v in s["pos_counts"].items()))
        if s.get("items"):
            lines.append("  items the loaders build: " + ", ".join(
                f"{k} {v['items']} ({v['subclips']} sub-clips)" for k, v in s["items"].items()))
    n = len(report.problems)
    lines.append("OK: no problems found" if report.ok else f"FAILED: {n} problem{'s' if n > 1 else ''} found")
    return "\n".join(lines)


def cli_data_check(root: str | Path, *, dataset: str = "auto", json_out: str | Path | None = None,
                   stream: TextIO | None = None) -> int:
    """``python -m t2mlab data check DIR [--dataset t2m|kit|auto] [--json OUT]``: 0 clean, 1 problems.

    A DIR that is not a folder at all is a usage error (T2MLabError, exit status 2), not a
    problem found in a dataset."""
    root_path = Path(root)
    if not root_path.is_dir():
        what = "is a file, not a folder" if root_path.exists() else "does not exist"
        raise T2MLabError(f"dataset folder {root_path} {what}; pass a HumanML3D-layout folder or create one with "
                          "`python -m t2mlab data synth --out DIR`")
    report = check_dataset(root, dataset=dataset)
    print(format_report(report), file=stream or sys.stdout)
    if json_out is not None:
        write_json(json_out, report.to_dict())
    return 0 if report.ok else 1
