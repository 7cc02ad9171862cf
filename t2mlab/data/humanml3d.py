"""The HumanML3D on-disk layout: read a dataset folder, and write one.

The layout (official-t2m-code.md §9.1; KIT-ML in the T2M release uses the same one)::

    ROOT/
      new_joint_vecs/<id>.npy   (T, D) float32 features (D = 263 t2m, 251 kit)
      new_joints/<id>.npy       (T, J, 3) float32 joint positions (optional for training)
      texts/<id>.txt            caption#word/POS ...#start#end lines (t2mlab.data.captions)
      Mean.npy, Std.npy         (D,) float32 dataset statistics (t2mlab.data.normalize)
      train.txt val.txt test.txt train_val.txt all.txt   one id per line

Ids ``M<id>`` are the left/right mirrors of ``<id>``; the official loaders treat them as
ordinary samples, and every mirror sits in the same split as its original (no leakage).
``make_splits`` keeps that property for new corpora. The same reader serves the embedded
procedural corpus (written by ``write_dataset``) and a real HumanML3D or KIT-ML folder.
"""

from __future__ import annotations

import io
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from t2mlab.data.captions import Caption, format_caption_line, format_texts, parse_caption_line, read_texts  # noqa: F401
from t2mlab.data.normalize import KNOWN_DIMS, mean_std
from t2mlab.errors import T2MLabError
from t2mlab.io import load_npy as _io_load_npy
from t2mlab.io import write_bytes


@dataclass(frozen=True)
class DatasetSpec:
    """Per-dataset constants of the official code (official-t2m-code.md §0)."""

    name: str
    dim: int  # D
    joints_num: int  # J
    fps: float
    min_len: int  # length filter lower bound, frames


DATASETS = {
    "t2m": DatasetSpec("t2m", 263, 22, 20.0, 40),
    "kit": DatasetSpec("kit", 251, 21, 12.5, 24),
}
SPLITS = ("train", "val", "test", "train_val", "all")
LAYOUT_HINT = (
    "expected a HumanML3D-layout folder holding new_joint_vecs/<id>.npy, texts/<id>.txt, Mean.npy, Std.npy "
    "and train/val/test/train_val/all.txt (create the embedded corpus with `python -m t2mlab data synth --out DIR`)"
)


NPY_MAGIC = b"\x93NUMPY"


def load_npy(path: Path, *, mmap: bool = False) -> np.ndarray:
    """``t2mlab.io.load_npy`` with the dataset-layout hint for a missing file."""
    return _io_load_npy(path, "dataset", mmap=mmap, missing_hint=LAYOUT_HINT)


def _dim_from_file(path: Path) -> int | None:
    try:
        arr = np.load(path, mmap_mode="r", allow_pickle=False)
    except (ValueError, OSError, EOFError):
        return None
    return int(arr.shape[-1]) if arr.ndim >= 1 else None


DETECT_FILES = 5  # feature files whose size decides the dataset (a header read each)


def dataset_from_sizes(feature_dims, mean_dim, root: Path) -> str:
    """The dataset a folder holds: the most common size among ``feature_dims`` (the motions
    decide, so one damaged Mean.npy is that file's problem, not a folder of "wrong" motions),
    then ``mean_dim()`` (called only when no motion has a known size), then the folder's name.
    The one rule of ``HumanML3DFolder`` and ``data check``."""
    by_dim = {spec.dim: name for name, spec in DATASETS.items()}
    dims = [d for d in feature_dims if d in by_dim]
    if dims:
        return by_dim[max(sorted(set(dims)), key=dims.count)]
    if (dim := mean_dim()) in by_dim:
        return by_dim[dim]
    return "kit" if "kit" in Path(root).resolve().name.lower() else "t2m"


def is_hidden(path: Path) -> bool:
    """A file no loader reads: its name starts with "." (macOS's .DS_Store and '._<name>' metadata)."""
    return Path(path).name.startswith(".")


class HumanML3DFolder:
    """A dataset folder in the HumanML3D layout (HumanML3D, KIT-ML or the embedded corpus).

    ``dataset`` is ``"t2m"``, ``"kit"`` or ``"auto"``: auto takes the most common size of the
    first ``DETECT_FILES`` feature files (263 -> t2m, 251 -> kit), else that of ``Mean.npy``,
    else the folder name (``KIT-ML`` -> kit), else t2m.
    """

    def __init__(self, root: str | Path, *, dataset: str = "auto"):
        if not isinstance(root, (str, os.PathLike)):
            raise T2MLabError(f"a dataset folder is a path (str or Path), got {root!r}; {LAYOUT_HINT}")
        self.root = Path(root)
        if self.root.exists() and not self.root.is_dir():
            raise T2MLabError(f"dataset folder {self.root} is a file, not a folder; {LAYOUT_HINT}")
        if not self.root.is_dir():
            raise T2MLabError(f"dataset folder {self.root} does not exist; {LAYOUT_HINT}")
        if is_incomplete(self.root):
            raise T2MLabError(f"dataset folder {self.root} is incomplete: {incomplete_fix(self.root)}")
        for sub in ("new_joint_vecs", "texts"):
            if not (self.root / sub).is_dir():
                raise T2MLabError(f"dataset folder {self.root} has no {sub}/ subfolder; {LAYOUT_HINT}")
        if dataset == "auto":
            dataset = self._detect()
        if dataset not in DATASETS:
            raise T2MLabError(f"unknown dataset {dataset!r}; use 't2m' (HumanML3D), 'kit' (KIT-ML) or 'auto'")
        self.spec = DATASETS[dataset]

    def _detect(self) -> str:
        # the most common size of the first few feature files (a header read each)
        files = [self.root / "new_joint_vecs" / f"{i}.npy" for i in self.ids()[:DETECT_FILES]]
        return dataset_from_sizes([_dim_from_file(p) for p in files], lambda: _dim_from_file(self.root / "Mean.npy"),
                                  self.root)

    def __repr__(self) -> str:
        return f"HumanML3DFolder({str(self.root)!r}, dataset={self.dataset!r})"

    # --- constants ------------------------------------------------------------------------
    @property
    def dataset(self) -> str:
        return self.spec.name

    @property
    def dim(self) -> int:
        """D: 263 (t2m) or 251 (kit)."""
        return self.spec.dim

    @property
    def joints_num(self) -> int:
        """J: 22 (t2m) or 21 (kit)."""
        return self.spec.joints_num

    @property
    def fps(self) -> float:
        """Frame rate of the motions: 20 (t2m) or 12.5 (kit)."""
        return self.spec.fps

    @property
    def has_joints(self) -> bool:
        return (self.root / "new_joints").is_dir()

    # --- statistics -----------------------------------------------------------------------
    def _stat(self, name: str) -> np.ndarray:
        arr = load_npy(self.root / name)
        if arr.shape != (self.dim,):
            raise T2MLabError(
                f"{self.root / name} has shape {arr.shape}, expected ({self.dim},) for {self.dataset}; "
                "recompute it with t2mlab.data.normalize.mean_std"
            )
        if not np.isfinite(arr).all():  # would normalise every motion to NaN and train a NaN model
            raise T2MLabError(f"{self.root / name} holds NaN or inf values; recompute it with t2mlab.data.normalize.mean_std")
        return arr.astype(np.float32)

    @cached_property
    def mean(self) -> np.ndarray:
        """Mean.npy, (D,) float32."""
        return self._stat("Mean.npy")

    @cached_property
    def std(self) -> np.ndarray:
        """Std.npy, (D,) float32 (group-averaged; not yet divided by feat_bias)."""
        std = self._stat("Std.npy")
        if not (std > 0).all():
            raise T2MLabError(f"{self.root / 'Std.npy'} has zero or negative entries; recompute it with mean_std")
        return std

    # --- ids and splits -------------------------------------------------------------------
    def split_ids(self, split: str) -> list[str]:
        """Ids listed in ``<split>.txt`` (train, val, test, train_val or all), in file order (a
        byte-order mark, as some Windows editors write, is dropped)."""
        if split not in SPLITS:
            raise T2MLabError(f"unknown split {split!r}; use one of {', '.join(SPLITS)}")
        path = self.root / f"{split}.txt"
        if not path.is_file():
            raise T2MLabError(f"split file {path} is missing; {LAYOUT_HINT}")
        return [line.strip() for line in path.read_text(encoding="utf-8-sig").splitlines() if line.strip()]

    def ids(self) -> list[str]:
        """Every id with a features file, sorted (hidden files such as macOS's "._<id>.npy" are not motions)."""
        return sorted(p.stem for p in (self.root / "new_joint_vecs").glob("*.npy") if not is_hidden(p))

    # --- per-motion data ------------------------------------------------------------------
    def features(self, motion_id: str, *, mmap: bool = True) -> np.ndarray:
        """``new_joint_vecs/<id>.npy``. Shapes: -> (T, D) float32 (memory-mapped by default)."""
        path = self.root / "new_joint_vecs" / f"{motion_id}.npy"
        if not path.is_file():
            raise T2MLabError(f"motion {motion_id!r} has no features file {path}; check the id against the split files")
        arr = load_npy(path, mmap=mmap)
        if arr.ndim != 2 or arr.shape[1] != self.dim:
            raise T2MLabError(
                f"{path} has shape {arr.shape}, expected (T, {self.dim}) for {self.dataset}; "
                "pass dataset='t2m' or 'kit' to match the data"
            )
        # np.array, not astype: a converted memmap stays an np.memmap object that maps no file
        return arr if arr.dtype == np.dtype("=f4") else np.array(arr, dtype=np.float32)

    def joints(self, motion_id: str) -> np.ndarray:
        """``new_joints/<id>.npy``. Shapes: -> (T, J, 3) float32."""
        path = self.root / "new_joints" / f"{motion_id}.npy"
        if not path.is_file():
            raise T2MLabError(
                f"motion {motion_id!r} has no joints file {path}; recover joints from the features with "
                "t2mlab.representation.features_to_joints instead"
            )
        arr = load_npy(path)
        if arr.shape[1:] != (self.joints_num, 3) or arr.ndim != 3:
            raise T2MLabError(f"{path} has shape {arr.shape}, expected (T, {self.joints_num}, 3) for {self.dataset}")
        return arr.astype(np.float32, copy=False)

    def captions(self, motion_id: str) -> list[Caption]:
        """The captions of ``texts/<id>.txt``."""
        return read_texts(self.root / "texts" / f"{motion_id}.txt")

    def num_frames(self, motion_id: str) -> int:
        """T of a motion, read from the .npy header only."""
        return int(self.features(motion_id, mmap=True).shape[0])


# --- writing -------------------------------------------------------------------------------
def _npy_bytes(array: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    np.save(buffer, np.ascontiguousarray(array, dtype=np.float32), allow_pickle=False)
    return buffer.getvalue()


def _validate_id(motion_id: str) -> None:
    if not isinstance(motion_id, str) or not motion_id or motion_id != motion_id.strip() or any(
        c in motion_id for c in "/\\\n#"
    ):
        raise T2MLabError(f"motion id {motion_id!r} is not usable as a file name; use letters, digits and '_'")


DATASET_LAYOUT = ("new_joint_vecs", "new_joints", "texts", "Mean.npy", "Std.npy") + tuple(f"{s}.txt" for s in SPLITS)
#: present while ``write_dataset`` writes a folder, deleted after its last file: a folder that
#: still holds it was left by a killed write (new files beside old ones, or missing ones)
INCOMPLETE_MARKER = ".t2mlab-incomplete"


def incomplete_fix(root: str | Path) -> str:
    """What an incomplete folder is and how to mend it (the readers' and ``data check``'s words)."""
    return (f"writing it stopped before the end (it still holds {INCOMPLETE_MARKER}); run the command that wrote "
            f"it again (e.g. `python -m t2mlab data synth --out {root}`), which replaces it")


def is_incomplete(root: str | Path) -> bool:
    """Whether ``root`` holds a dataset whose writing stopped before it finished."""
    return (Path(root) / INCOMPLETE_MARKER).exists()


def check_no_dataset(root: str | Path) -> None:
    """Raise unless ``root`` is free for a new dataset (absent, holding none of its files, or
    left incomplete by a stopped ``write_dataset``, which a new write replaces)."""
    root = Path(root)
    if is_incomplete(root):
        return
    if root.is_dir() and any((root / entry).exists() for entry in DATASET_LAYOUT):
        raise T2MLabError(f"{root} already holds a dataset; choose an empty folder, or overwrite it "
                          "(CLI: --force; Python: overwrite=True)")


def write_dataset(
    root: str | Path,
    *,
    features: Mapping[str, np.ndarray],
    joints: Mapping[str, np.ndarray] | None = None,
    texts: Mapping[str, Sequence[Caption]],
    splits: Mapping[str, Sequence[str]],
    mean: np.ndarray | None = None,
    std: np.ndarray | None = None,
    overwrite: bool = False,
) -> Path:
    """Write a dataset folder in the HumanML3D layout; the bytes depend only on the inputs.

    ``features`` maps id -> (T, D) with D 263 or 251; ``joints`` (optional) id -> (T, J, 3);
    ``texts`` id -> captions; ``splits`` split name -> ids (at least train, val, test; write
    ``make_splits`` output for all five). Missing ``mean``/``std`` are computed from all
    features with ``mean_std`` (as HumanML3D does, over every file). Arrays are saved as
    float32 and ids sorted; every file goes to a temp file first, then ``os.replace``.
    An existing dataset folder is refused unless ``overwrite=True``, which also deletes
    files of ids that are no longer written. While it writes, ``INCOMPLETE_MARKER`` marks the
    folder, so a killed write is never read as a dataset (``HumanML3DFolder`` refuses it) and
    the next write replaces it without ``overwrite``. Returns the root.
    """
    root = Path(root)
    if not features:
        raise T2MLabError("write_dataset got no features; pass at least one motion")
    ids = sorted(features)
    for motion_id in ids:
        _validate_id(motion_id)
    dims = sorted({(np.shape(features[i]) or (0,))[-1] for i in ids})
    if len(dims) != 1 or dims[0] not in KNOWN_DIMS:
        raise T2MLabError(f"feature arrays must all be (T, 263) or all (T, 251); got last dims {dims}")
    dim = dims[0]
    joints_num = KNOWN_DIMS[dim]
    text_files: dict[str, bytes] = {}
    for motion_id in ids:
        x = np.asarray(features[motion_id])
        if x.ndim != 2 or x.shape[0] == 0:
            raise T2MLabError(f"features of {motion_id!r} have shape {x.shape}; expected (T, {dim}) with T >= 1")
        if not np.isfinite(x).all():
            raise T2MLabError(f"features of {motion_id!r} contain NaN or inf; fix the motion before writing it")
        if not texts.get(motion_id):
            raise T2MLabError(f"motion {motion_id!r} has no captions; every motion needs at least one")
        try:  # format every caption before writing anything, so a bad one leaves no half dataset
            text_files[motion_id] = format_texts(list(texts[motion_id])).encode("utf-8")
        except T2MLabError as exc:
            raise T2MLabError(f"captions of {motion_id!r}: {exc}") from None
        if joints is not None:
            if motion_id not in joints:
                raise T2MLabError(f"motion {motion_id!r} has features but no joints; pass joints for every motion or None")
            if np.shape(joints[motion_id]) != (x.shape[0], joints_num, 3):
                raise T2MLabError(
                    f"joints of {motion_id!r} have shape {np.shape(joints[motion_id])}, "
                    f"expected ({x.shape[0]}, {joints_num}, 3) to match its features"
                )
            if not np.isfinite(joints[motion_id]).all():
                raise T2MLabError(f"joints of {motion_id!r} contain NaN or inf; fix the motion before writing it")
    extra = sorted(set(texts) - set(features)) + (sorted(set(joints) - set(features)) if joints else [])
    if extra:
        raise T2MLabError(f"captions or joints given for ids without features: {extra[:5]}; pass features for them or drop them")
    for name in ("train", "val", "test"):
        if name not in splits:
            raise T2MLabError(f"splits has no {name!r} list; build the splits with make_splits")
    for name, split in splits.items():
        if not name.isidentifier():
            raise T2MLabError(f"split name {name!r} is not a plain name such as 'train'")
        unknown = sorted(set(split) - set(features))
        if unknown:
            raise T2MLabError(f"split {name!r} lists ids without features: {unknown[:5]}; fix the split lists")
    if mean is None or std is None:
        computed_mean, computed_std = mean_std((features[i] for i in ids), dim)
        mean = computed_mean if mean is None else mean
        std = computed_std if std is None else std
    for name, stat in (("mean", mean), ("std", std)):
        if np.shape(stat) != (dim,):
            raise T2MLabError(f"{name} has shape {np.shape(stat)}, expected ({dim},)")

    if not overwrite:
        check_no_dataset(root)
    replace_old = overwrite or is_incomplete(root)
    root.mkdir(parents=True, exist_ok=True)
    marker = root / INCOMPLETE_MARKER
    marker.write_text("t2mlab is writing this dataset; if no process is, the write was stopped: run it again\n")
    folders = {"new_joint_vecs": root / "new_joint_vecs", "texts": root / "texts"}
    if joints is not None:
        folders["new_joints"] = root / "new_joints"
    for folder in folders.values():
        folder.mkdir(parents=True, exist_ok=True)

    for motion_id in ids:
        write_bytes(folders["new_joint_vecs"] / f"{motion_id}.npy", _npy_bytes(features[motion_id]))
        if joints is not None:
            write_bytes(folders["new_joints"] / f"{motion_id}.npy", _npy_bytes(joints[motion_id]))
        write_bytes(folders["texts"] / f"{motion_id}.txt", text_files[motion_id])
    for name in sorted(splits):
        write_bytes(root / f"{name}.txt", "".join(f"{i}\n" for i in sorted(splits[name])).encode("utf-8"))
    write_bytes(root / "Mean.npy", _npy_bytes(mean))
    write_bytes(root / "Std.npy", _npy_bytes(std))

    if replace_old:  # drop files of ids that are no longer part of the dataset
        keep = set(ids)
        for sub, suffix in (("new_joint_vecs", ".npy"), ("new_joints", ".npy"), ("texts", ".txt")):
            folder = root / sub
            if not folder.is_dir():
                continue
            for path in folder.glob(f"*{suffix}"):
                if (sub == "new_joints" and joints is None) or path.stem not in keep:
                    path.unlink()
            if sub == "new_joints" and joints is None and not any(folder.iterdir()):
                folder.rmdir()
    marker.unlink()  # last: the folder is a whole dataset from here on
    return root


def make_splits(
    base_ids: Sequence[str],
    rng: np.random.Generator | int,
    fractions: tuple[float, float, float] = (0.8, 0.05, 0.15),
    *,
    mirrors: bool = True,
) -> dict[str, list[str]]:
    """Random train/val/test split of base ids, with each mirror ``M<id>`` beside its original.

    Returns sorted id lists for train, val, test, train_val (train + val) and all, like the
    HumanML3D split files. Each non-zero fraction gets at least one base id when there are
    enough ids. ``mirrors=False`` lists the base ids only.
    """
    base = list(base_ids)
    if len(set(base)) != len(base):
        raise T2MLabError("base_ids contains duplicates; pass each motion id once")
    if mirrors and set(base) & {f"M{i}" for i in base}:
        raise T2MLabError("base_ids already contains mirror ids M<id>; pass the original ids only")
    if len(fractions) != 3 or min(fractions) < 0 or abs(sum(fractions) - 1.0) > 1e-9 or fractions[0] == 0:
        raise T2MLabError(f"fractions {fractions} must be three numbers >= 0 (train > 0) that sum to 1")
    n = len(base)
    if n < sum(1 for f in fractions if f > 0):
        raise T2MLabError(f"{n} base ids cannot fill {sum(1 for f in fractions if f > 0)} splits; make more motions")
    rng = np.random.default_rng(rng) if not isinstance(rng, np.random.Generator) else rng
    order = [base[k] for k in rng.permutation(n)]
    n_val = max(1, round(fractions[1] * n)) if fractions[1] > 0 else 0
    n_test = max(1, round(fractions[2] * n)) if fractions[2] > 0 else 0
    while n - n_val - n_test < 1:  # tiny corpora: keep at least one training id
        if n_test >= n_val and n_test > 1:
            n_test -= 1
        else:
            n_val -= 1
    parts = {"train": order[: n - n_val - n_test], "val": order[n - n_val - n_test : n - n_test], "test": order[n - n_test :]}

    def expand(ids: list[str]) -> list[str]:
        return sorted(ids + [f"M{i}" for i in ids]) if mirrors else sorted(ids)

    out = {name: expand(ids) for name, ids in parts.items()}
    out["train_val"] = sorted(out["train"] + out["val"])
    out["all"] = sorted(out["train_val"] + out["test"])
    return out

