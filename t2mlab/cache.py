"""What t2mlab keeps in its cache, and cleaning it up: ``python -m t2mlab cache [clean]``.

The cache (``paths.cache_dir()``: ``$T2MLAB_CACHE`` or ``~/.cache/t2mlab``) holds derived
files only, each recomputed deterministically when it is needed again::

    corpus/synth-<N>-seed<S>-<hash>/      embedded corpora            finished: .complete
    vectors/ppmi_svd_<key>.json/.npy      PPMI + SVD word vectors     finished: the .json (written last)
    evaluators/evaluator-<key>/           trained evaluators          finished: evaluator.json
    evaluators/.evaluator-<key>.partial/  an evaluator's resumable training (always unfinished; LOCK
                                          is held while it trains; older versions left .<key>.<random>)
    ablation/stages/<stage>-<hash>/       the ablation runner's stages  finished: <stage>/DONE
    ablation/cells/<cell>-<hash>-<fp>/    cell run folders (links to stages and a few small files)
    notebook_runs/<name>/                 the notebooks' run folders  finished: no stage without DONE

plus the temporary files of writers that were killed (``io.atomic_path`` names them after
their host and process; one whose process is gone is "unfinished" too).

``survey`` lists these entries with their size and state; ``clean`` deletes the unfinished
ones (``everything=True``: every entry). Work left by a killed run is resumable, so cleaning
only costs that resume. An unfinished entry touched within ``older_than_s``, or an evaluator
training whose lock a live process holds, may belong to a job that is still running and is
kept; ``everything`` refuses to run at all then, because such a job also reads finished
entries (its corpus, stages, evaluator) and would fail without them. Anything in the cache that
t2mlab did not name this way is listed as not t2mlab's and never deleted, so a
``T2MLAB_CACHE`` pointed at the wrong folder loses nothing.
"""

from __future__ import annotations

import os
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

from t2mlab.errors import T2MLabError

#: the kinds of entries, in the order ``survey`` lists them, with their labels
KINDS = {
    "corpus": "embedded corpus",
    "vectors": "word vectors",
    "evaluator": "evaluator",
    "evaluator-partial": "evaluator training (resumable)",
    "stage": "ablation stage",
    "cell": "ablation cell folder",
    "notebook-run": "notebook run folder",
    "temp": "temporary file of a killed writer",
    "foreign": "not t2mlab's (never deleted)",
}
STAGES = ("autoencoder", "length", "vae")


@dataclass(frozen=True)
class Entry:
    """One cache entry: its kind (a ``KINDS`` key), path, whether it is finished, size and last change."""

    kind: str
    path: Path
    finished: bool
    bytes: int
    modified: float  # the latest mtime of the entry and everything in it (seconds since the epoch)


def _size_and_mtime(path: Path) -> tuple[int, float]:
    """Bytes and latest mtime of a file or folder tree; links count as themselves (never followed)."""
    try:
        st = path.lstat()
    except OSError:
        return 0, 0.0
    total, latest = st.st_size, st.st_mtime
    if path.is_dir() and not path.is_symlink():
        for root, dirs, files in os.walk(path):
            for name in dirs + files:
                try:
                    s = os.lstat(os.path.join(root, name))
                except OSError:
                    continue
                latest = max(latest, s.st_mtime)
                if name in files or os.path.islink(os.path.join(root, name)):
                    total += s.st_size
    return total, latest


def _entry(kind: str, path: Path, finished: bool) -> Entry:
    size, modified = _size_and_mtime(path)
    return Entry(kind, path, finished, size, modified)


def _children(folder: Path) -> list[Path]:
    """The folder's entries, without writers' temporary files (a dead one is a "temp" entry of its own)."""
    from t2mlab.io import is_temp_name

    try:
        return sorted(p for p in folder.iterdir() if not is_temp_name(p.name))
    except OSError:
        return []


def _classified(folder: Path, classify) -> list[Entry]:
    """Each child of ``folder`` as the entry ``classify(path)`` names, ``(kind, finished)``, or as
    not t2mlab's when it gives None."""
    out = []
    for p in _children(folder):
        got = classify(p)
        out.append(_entry(got[0], p, got[1]) if got else _entry("foreign", p, True))
    return out


def _corpus(folder: Path) -> list[Entry]:
    from t2mlab.data.humanml3d import INCOMPLETE_MARKER
    from t2mlab.paths import CORPUS_COMPLETE, is_embedded_corpus_name

    return _classified(folder, lambda p: ("corpus", (p / CORPUS_COMPLETE).is_file()
                                          and not (p / INCOMPLETE_MARKER).exists())
                       if p.is_dir() and is_embedded_corpus_name(p.name) else None)


def _vectors(folder: Path) -> list[Entry]:
    out, seen = [], set()
    for p in _children(folder):
        stem, suffix = p.stem, p.suffix
        if p.is_file() and stem.startswith("ppmi_svd_") and suffix in (".json", ".npy"):
            if stem in seen:
                continue
            seen.add(stem)
            pair = [q for q in (folder / f"{stem}.json", folder / f"{stem}.npy") if q.exists()]
            sizes = [_size_and_mtime(q) for q in pair]
            out.append(Entry("vectors", folder / stem, (folder / f"{stem}.json").is_file()
                             and (folder / f"{stem}.npy").is_file(),
                             sum(s for s, _ in sizes), max(m for _, m in sizes)))
        else:
            out.append(_entry("foreign", p, True))
    return out


def _evaluators(folder: Path) -> list[Entry]:
    from t2mlab.paths import EVALUATOR_INFO_FILE as INFO_FILE

    def classify(p: Path):
        if p.is_dir() and p.name.startswith("evaluator-"):
            return "evaluator", (p / INFO_FILE).is_file()
        if p.is_dir() and p.name.startswith(".evaluator-"):  # .partial, or an older version's .<random>
            return "evaluator-partial", False
        return None

    return _classified(folder, classify)


def _stage(p: Path):
    stage = p.name.rsplit("-", 1)[0]
    return ("stage", (p / stage / "DONE").is_file()) if p.is_dir() and stage in STAGES else None


def _ablation(folder: Path) -> list[Entry]:
    out = []
    for p in _children(folder):
        if p.name == "stages" and p.is_dir():
            out += _classified(p, _stage)
        elif p.name == "cells" and p.is_dir():
            out += _classified(p, lambda c: ("cell", True) if c.is_dir() else None)
        else:
            out.append(_entry("foreign", p, True))
    return out


def _notebook_runs(folder: Path) -> list[Entry]:
    def unfinished(p: Path) -> bool:
        return any((p / s / "checkpoint.pt").is_file() and not (p / s / "DONE").is_file() for s in STAGES)

    return _classified(folder, lambda p: ("notebook-run", not unfinished(p)) if p.is_dir() else None)


SECTIONS = {"corpus": _corpus, "vectors": _vectors, "evaluators": _evaluators, "ablation": _ablation,
            "notebook_runs": _notebook_runs}


def in_use(e: Entry) -> bool:
    """Whether a live process holds the entry's lock (an evaluator training holds its LOCK file)."""
    import fcntl

    from t2mlab.paths import EVALUATOR_LOCK_FILE as LOCK_FILE

    lock = e.path / LOCK_FILE
    if e.kind != "evaluator-partial" or not lock.is_file():
        return False
    try:
        with open(lock, "a") as fh:
            try:
                fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                return True
            fcntl.flock(fh.fileno(), fcntl.LOCK_UN)
    except OSError:
        return False
    return False


def _dead_temps(root: Path) -> list[Entry]:
    """Temporary files anywhere under ``root`` left by killed writers on this host (``io.is_stale_temp``)."""
    from t2mlab.io import is_stale_temp

    out = []
    for folder, dirs, files in os.walk(root):
        dirs[:] = [d for d in dirs if not os.path.islink(os.path.join(folder, d))]
        out += [_entry("temp", Path(folder) / f, False) for f in files if is_stale_temp(f)]
    return out


def survey(root: str | os.PathLike | None = None) -> list[Entry]:
    """Every entry of the cache at ``root`` (default ``paths.cache_dir()``), in ``KINDS`` order then by path."""
    from t2mlab.paths import cache_dir

    root = Path(root) if root is not None else cache_dir()
    if not root.exists():
        return []
    if not root.is_dir():
        raise T2MLabError(f"the cache {root} is not a folder; point T2MLAB_CACHE at a folder (or unset it).")
    entries = []
    for p in _children(root):
        section = SECTIONS.get(p.name) if p.is_dir() and not p.is_symlink() else None
        entries += section(p) if section else [_entry("foreign", p, True)]
    entries += _dead_temps(root)
    order = list(KINDS)
    return sorted(entries, key=lambda e: (order.index(e.kind), str(e.path)))


def clean(root: str | os.PathLike | None = None, *, everything: bool = False, older_than_s: float = 3600.0,
          dry_run: bool = False, now: float | None = None) -> tuple[list[Entry], list[Entry]]:
    """Delete the unfinished entries (with ``everything``, every t2mlab entry) of the cache.

    An unfinished entry touched less than ``older_than_s`` seconds ago, or one a live process
    holds the lock of (``in_use``), is kept: a running job may be writing it. With
    ``everything`` such an entry is a ``T2MLabError`` instead and nothing is deleted: the job
    reads finished entries too (its corpus, stages, evaluator) and would fail without them.
    Entries that are not t2mlab's are never deleted. With ``dry_run`` nothing is deleted.
    Returns (removed, kept because recent or in use).
    """
    if older_than_s < 0:
        raise T2MLabError(f"--older-than must be at least 0 minutes, got {older_than_s / 60:g}.")
    now = time.time() if now is None else now
    entries = survey(root)
    busy = [e for e in entries if in_use(e)]
    recent = [e for e in entries if not e.finished and e.kind != "temp" and e not in busy
              and now - e.modified < older_than_s]
    if everything and (busy or recent):
        e = (busy or recent)[0]
        why = ("is locked by a running process" if busy else
               f"changed {max(0.0, now - e.modified) / 60:.0f} minutes ago")
        raise T2MLabError(f"a t2mlab job seems to be running: {e.path} ({KINDS[e.kind]}) {why}; --all would delete "
                          "the corpus, stages and evaluator such a job reads, and make it fail; let it finish or stop "
                          f"it first{'' if busy else ', or add --older-than 0 to delete everything anyway'}.")
    kept = busy + recent
    removed = []
    for e in entries:  # folders before the temporary files (KINDS order)
        if e.kind == "foreign" or (e.finished and not everything) or e in kept:
            continue
        if e.kind == "temp" and any(e.path.is_relative_to(r.path) for r in removed):
            continue  # it went with the folder it was in
        if not dry_run:
            _remove(e)
        removed.append(e)
    return removed, kept


def _remove(e: Entry) -> None:
    if e.kind == "vectors":  # a pair of files named by the entry's stem
        for suffix in (".npy", ".json"):  # the .json marks it finished: it goes last
            e.path.with_name(e.path.name + suffix).unlink(missing_ok=True)
        return
    if e.path.is_dir() and not e.path.is_symlink():
        shutil.rmtree(e.path, ignore_errors=True)
    else:
        e.path.unlink(missing_ok=True)


def human(n: float) -> str:
    """Bytes as ``12.3 MB`` (powers of 1000, as ``du --si``)."""
    for unit in ("B", "kB", "MB", "GB", "TB"):
        if n < 1000 or unit == "TB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000
    raise AssertionError("unreachable")


def summary_table(entries: list[Entry]) -> str:
    """One row per kind present: entries, unfinished entries, size."""
    rows = [("kind", "entries", "unfinished", "size")]
    for kind, label in KINDS.items():
        mine = [e for e in entries if e.kind == kind]
        if mine:
            rows.append((label, str(len(mine)), str(sum(not e.finished for e in mine)),
                         human(sum(e.bytes for e in mine))))
    widths = [max(len(r[i]) for r in rows) for i in range(4)]
    return "\n".join("  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths)))
                     for r in rows)


def cli_cache(action: str | None, *, everything: bool = False, older_than_min: float = 60.0,
              dry_run: bool = False) -> int:
    """``python -m t2mlab cache`` (what is there) and ``cache clean`` (delete unfinished or all entries)."""
    from t2mlab.paths import cache_dir

    root = cache_dir()
    if action is None:
        if everything or dry_run:
            raise T2MLabError("--all and --dry-run belong to `cache clean`; run `python -m t2mlab cache clean --all`.")
        entries = survey(root)
        if not entries:
            print(f"cache {root}: empty")
            return 0
        ours = [e for e in entries if e.kind != "foreign"]
        unfinished = [e for e in ours if not e.finished]
        print(f"cache {root}: {human(sum(e.bytes for e in ours))} in {len(ours)} entries")
        print(summary_table(entries))
        print(f"`python -m t2mlab cache clean` deletes the {len(unfinished)} unfinished "
              f"({human(sum(e.bytes for e in unfinished))}: killed or abandoned work, resumable until then); "
              f"`cache clean --all` deletes every entry ({human(sum(e.bytes for e in ours))}), each recomputed when "
              "needed (ablation results folders, such as ablations/results/, are not in the cache)")
        return 0
    removed, recent = clean(root, everything=everything, older_than_s=older_than_min * 60, dry_run=dry_run)
    verb = "would delete" if dry_run else "deleted"
    for e in removed:
        print(f"{verb} {e.path} ({KINDS[e.kind]}, {'finished' if e.finished else 'unfinished'}, {human(e.bytes)})")
    print(f"cache {root}: {verb} {len(removed)} entries, {human(sum(e.bytes for e in removed))}")
    if recent:
        print(f"kept {len(recent)} unfinished entries changed in the last {older_than_min:g} minutes or locked by a "
              f"running process, which a running job may be writing "
              f"({', '.join(str(e.path) for e in recent[:3])}{', ...' if len(recent) > 3 else ''}); "
              "add --older-than 0 to delete the unlocked ones too")
    return 0


__all__ = ["Entry", "KINDS", "survey", "clean", "in_use", "summary_table", "human", "cli_cache"]
