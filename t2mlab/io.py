"""Safe file input/output shared by the library and the command line.

Every writer goes through a temporary file in the destination folder and ``os.replace``,
so a killed process never leaves a half-written result; every ``.npy`` reader refuses
pickles (``allow_pickle=False``) and turns low-level failures into one clear sentence.
"""

from __future__ import annotations

import json
import os
import re
import socket
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from t2mlab.errors import T2MLabError, warn


#: this machine in temporary-file names ("-" and "." would make the names ambiguous)
_HOST = re.sub(r"[^A-Za-z0-9_]", "_", socket.gethostname()) or "host"
#: ``.<target name>.t2m-<host>-<pid>-<random>[.suffix]``, the names ``atomic_path`` gives
_TEMP_NAME = re.compile(r"^\..+\.t2m-(?P<host>[A-Za-z0-9_]+)-(?P<pid>\d+)-[A-Za-z0-9_]+(\.[A-Za-z0-9]+)?$")
_SWEPT: set[str] = set()


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        return True
    return True


def is_temp_name(name: str) -> bool:
    """Whether a file name is one ``atomic_path`` gives its temporary files (any host, any process)."""
    return name.startswith(".") and _TEMP_NAME.match(name) is not None


def is_stale_temp(name: str) -> bool:
    """Whether a file name is one ``atomic_path`` gave a writer on this host whose process is gone."""
    m = _TEMP_NAME.match(name) if name.startswith(".") else None
    return m is not None and m["host"] == _HOST and int(m["pid"]) != os.getpid() and not _pid_alive(int(m["pid"]))


def sweep_stale_temps(folder: str | os.PathLike) -> list[Path]:
    """Delete the temporary files that writers on this machine left in ``folder`` when they
    were killed (SIGKILL or a job's time limit skip every clean-up): the files ``atomic_path``
    names after this host and a process that no longer runs. Returns the deleted paths."""
    removed = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    for entry in entries:
        if not is_stale_temp(entry.name):
            continue
        try:
            if entry.is_file(follow_symlinks=False):
                os.unlink(entry.path)
                removed.append(Path(entry.path))
        except OSError:
            pass
    return removed


@contextmanager
def atomic_path(path: str | os.PathLike, *, suffix: str = ".tmp") -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` only if the block succeeds.

    The temporary name carries this host and process (``_TEMP_NAME``), so the first write
    into a folder in a process deletes what killed writers left there (``sweep_stale_temps``).
    ``suffix`` is the temporary file's (``path.suffix`` for writers that pick a format by it).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    folder = str(path.parent.resolve())
    if folder not in _SWEPT:
        _SWEPT.add(folder)
        sweep_stale_temps(folder)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.t2m-{_HOST}-{os.getpid()}-", suffix=suffix)
    os.close(fd)
    # mkstemp creates 0600 files; results are ordinary files, readable as the umask allows
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        os.replace(tmp_path, path)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


def _one_of(items) -> str:
    items = list(items)
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " or " + items[-1]


def _nearest_existing(path: Path) -> Path:
    """The path itself or its closest ancestor that exists (what creating ``path`` would start from)."""
    probe = path
    while not os.path.lexists(probe) and probe.parent != probe:
        probe = probe.parent
    return probe


def _check_writable_folder(folder: Path, what: str, path: Path) -> None:
    """Probe-write a temporary file in an existing ``folder`` (works as root and on read-only mounts)."""
    try:
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=".t2mlab-write-check.", suffix=".tmp")
    except OSError as err:
        raise T2MLabError(f"{what} {path} cannot be written: folder {folder} is not writable ({err.strerror}); "
                          "pick a folder you can write to.") from None
    os.close(fd)
    os.unlink(tmp)


def _check_parent(path: Path, what: str) -> None:
    base = _nearest_existing(path.parent if str(path.parent) else Path("."))
    if not base.is_dir():
        raise T2MLabError(f"{what} {path} cannot be created: {base} is a file, not a folder; pick another path.")
    _check_writable_folder(base, what, path)


def check_output_file(path: str | os.PathLike, what: str = "--out", suffixes: tuple[str, ...] | None = None) -> Path:
    """Check, before any work, that ``path`` can be written as a file; returns it as a ``Path``.

    Refuses (``T2MLabError``, one sentence) an empty path, a name ending in a path separator
    or naming an existing folder, a suffix not in ``suffixes`` (lower-case, with the dot; None:
    any), a parent path that runs through a file, and a folder that cannot be written (probed
    with a temporary file, so it also holds for root and read-only file systems). Nothing is
    created: missing parent folders are made only when the file is written.
    """
    raw = os.fspath(path) if isinstance(path, (str, os.PathLike)) else path
    if not isinstance(raw, str) or not raw.strip():
        raise T2MLabError(f"{what} needs a file name, got {path!r}; give a path such as out{(suffixes or ('.npy',))[0]}.")
    p = Path(raw)
    if raw.endswith(("/", os.sep)) and not p.is_dir():
        raise T2MLabError(f"{what} {raw} ends in a path separator, so it names a folder; give a file name, e.g. {p / ('out' + (suffixes or ('.npy',))[0])}.")
    if p.is_dir():
        raise T2MLabError(f"{what} {raw} is a folder, not a file name; give a file inside it, e.g. {p / ('out' + (suffixes or ('.npy',))[0])}.")
    if suffixes is not None and p.suffix.lower() not in suffixes:
        raise T2MLabError(f"{what} {raw} must end in {_one_of(suffixes)}; rename it.")
    _check_parent(p, what)
    return p


def check_output_folder(path: str | os.PathLike, what: str = "--out") -> Path:
    """Check, before any work, that ``path`` is or can become a writable folder; returns it as a ``Path``.

    Refuses an empty path, an existing file, a parent path that runs through a file and a
    folder that cannot be written. Nothing is created.
    """
    raw = os.fspath(path) if isinstance(path, (str, os.PathLike)) else path
    if not isinstance(raw, str) or not raw.strip():
        raise T2MLabError(f"{what} needs a folder name, got {path!r}; give a path such as runs/lab.")
    p = Path(raw)
    if os.path.lexists(p) and not p.is_dir():
        raise T2MLabError(f"{what} {raw} is an existing file, not a folder; give a folder name (it is created).")
    if p.is_dir():
        _check_writable_folder(p, what, p)
    else:
        _check_parent(p, what)
    return p


def save_npy(path: str | os.PathLike, array: np.ndarray) -> None:
    """Write ``array`` to ``path`` (.npy) atomically."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            np.save(f, np.asarray(array), allow_pickle=False)


def load_npy(path: str | os.PathLike, what: str = "array", *, mmap: bool = False, missing_hint: str = "check the path",
             damaged_hint: str | None = None) -> np.ndarray:
    """Read a ``.npy`` file without unpickling; a missing or corrupt file is a ``T2MLabError``.

    ``mmap=True`` maps the file read-only instead of reading it; ``missing_hint`` is the fix the
    error for a missing file suggests, ``damaged_hint`` the fix for an unreadable one (default:
    write it again with numpy.save).
    """
    path = Path(path)
    if path.is_dir():
        raise T2MLabError(f"{what} file {path} is a folder, not a .npy file; give the path of the .npy file.")
    if not path.is_file():
        raise T2MLabError(f"{what} file {path} does not exist; {missing_hint}.")
    with open(path, "rb") as f:
        magic = f.read(6)
    if magic != b"\x93NUMPY":
        raise T2MLabError(f"{path} is not a readable .npy file (no NUMPY header); "
                          f"{damaged_hint or 'regenerate it with numpy.save'}.")
    try:
        return np.load(path, mmap_mode="r" if mmap else None, allow_pickle=False)
    except ValueError as err:
        if "pickle" in str(err).lower():
            raise T2MLabError(f"{path} holds pickled objects, which t2mlab never loads; save it with numpy.save of a plain array.") from None
        raise T2MLabError(f"{path} is not a readable .npy file ({err}); {damaged_hint or 'regenerate it'}.") from None
    except (OSError, EOFError) as err:
        raise T2MLabError(f"{path} is not a readable .npy file ({err}); {damaged_hint or 'regenerate it'}.") from None


def write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (a temporary file beside it, then ``os.replace``)."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    write_bytes(path, text.encode("utf-8"))


def write_json(path: str | os.PathLike, obj: Any) -> None:
    """Write ``obj`` as indented, key-sorted JSON, atomically."""
    write_text(path, json.dumps(obj, indent=2, sort_keys=True) + "\n")


def read_json(path: str | os.PathLike, what: str = "JSON") -> Any:
    """Read a JSON file; a missing or malformed file is a ``T2MLabError``."""
    path = Path(path)
    if path.is_dir():
        raise T2MLabError(f"{what} file {path} is a folder, not a JSON file; give the path of the .json file.")
    if not path.is_file():
        raise T2MLabError(f"{what} file {path} does not exist; check the path.")
    try:
        return json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise T2MLabError(f"{path} is not valid JSON ({err}); fix or delete it.") from None


# --------------------------------------------------------------------------- generate's files
GENERATION_ARRAYS = {"joints": ".npy", "features": "_features.npy", "lengths": "_lengths.npy",
                     "attention": "_attention.npy", "info": ".json"}


def generation_paths(out: str | os.PathLike) -> dict[str, Path]:
    """The files ``generate`` writes for ``out`` (OUT.npy or OUT.png/.gif/.mp4, or OUT): joints
    ``OUT.npy``, ``OUT_features.npy``, ``OUT_lengths.npy``, ``OUT_attention.npy``, ``OUT.json``."""
    out = Path(out)
    stem = out.with_suffix("") if out.suffix.lower() in (".npy", ".png", ".gif", ".mp4") else out
    return {k: stem.with_name(stem.name + v) for k, v in GENERATION_ARRAYS.items()}


def generation_lengths(path: str | os.PathLike, n: int, T: int) -> np.ndarray | None:
    """The ``(n,)`` frame counts ``generate`` wrote beside a batch file, or None if there is none.

    ``path`` is one of generate's arrays (``OUT.npy``, ``OUT_features.npy`` or
    ``OUT_attention.npy``); the lengths file is ``OUT_lengths.npy``. A lengths file that does
    not fit the batch (n motions of at most T frames) is a ``T2MLabError``, and so is a set
    that ``OUT.json`` (written last, with each array's sha256) does not vouch for: no
    ``OUT.json`` beside the lengths (a generate stopped before its end), or ``path`` or the
    lengths with other bytes than it records (arrays of two generate runs mixed).
    """
    path = Path(path)
    name = path.name
    for tail in ("_features.npy", "_attention.npy", ".npy"):
        if name.endswith(tail):
            name = name[: -len(tail)]
            break
    lengths_path = path.with_name(name + "_lengths.npy")
    if not lengths_path.is_file():
        return None
    _check_generation_set(path.with_name(name + ".json"), (path, lengths_path))
    lengths = load_npy(lengths_path, "lengths")
    if lengths.shape != (n,) or not np.issubdtype(lengths.dtype, np.integer) or lengths.min() < 1 or lengths.max() > T:
        raise T2MLabError(f"{lengths_path} (shape {lengths.shape}) does not fit the batch in {path} ({n} motions of "
                          f"at most {T} frames); regenerate both with `python -m t2mlab generate` or delete it.")
    return lengths.astype(np.int64)


def _check_generation_set(info_path: Path, arrays) -> None:
    """Refuse arrays that the set's ``OUT.json`` does not record with these very bytes."""
    from t2mlab.provenance import file_sha256

    regenerate = "regenerate the set with `python -m t2mlab generate`"
    if not info_path.is_file():
        raise T2MLabError(f"{arrays[1]} has no {info_path.name} beside it, which generate writes last: the generate "
                          f"that wrote it stopped before its end (or the file was deleted); {regenerate} (for a "
                          f"batch of your own, write {info_path.name} holding {{}} beside it).")
    files = read_json(info_path, "generation record").get("files")
    if not isinstance(files, dict):
        return  # a record without checksums (hand-made): nothing to compare
    stem = info_path.name[: -len(GENERATION_ARRAYS["info"])]
    for array in arrays:
        # the kind from the name's tail, so a renamed set still checks (the record keeps the old names)
        kind = next((k for k, tail in GENERATION_ARRAYS.items() if array.name == stem + tail), None)
        entry = files.get(kind) if kind is not None else None
        if isinstance(entry, dict) and entry.get("sha256") != file_sha256(array):
            raise T2MLabError(f"{array} is not the array {info_path.name} records (its bytes differ): the set mixes "
                              f"files of two generate runs, as a stopped generate leaves it; {regenerate}.")


def pick_motions(array: np.ndarray, path: str | os.PathLike, single_ndim: int, index: int | None = None,
                 *, what: str = "this command") -> list[np.ndarray]:
    """One motion, or the motions of a batch as ``generate`` writes it, as a list.

    ``single_ndim`` is 3 for joints (T, J, 3) and 2 for features (T, D); an array with one
    more axis is a batch of n padded motions, each cropped to its length when
    ``OUT_lengths.npy`` is beside ``path`` (``generation_lengths``). ``index`` picks one motion
    of a batch. Shapes: (T, ...) | (n, T, ...) -> list of (T_k, ...)
    """
    if index is not None and (isinstance(index, bool) or not isinstance(index, (int, np.integer))):
        raise T2MLabError(f"--index must be a whole number, got {index!r}.")
    if array.ndim == single_ndim:
        if index not in (None, 0):
            raise T2MLabError(f"--index {index} picks a motion of a batch, but {path} holds one motion {tuple(array.shape)}; drop --index.")
        return [array]
    if array.ndim != single_ndim + 1:
        raise T2MLabError(f"{path} has shape {tuple(array.shape)}, neither one motion nor a batch (n, T, ...); {what} cannot use it.")
    n, T = array.shape[:2]
    if n == 0 or T == 0:
        raise T2MLabError(f"{path} holds an empty batch {tuple(array.shape)}; regenerate it.")
    if index is not None and not 0 <= int(index) < n:
        raise T2MLabError(f"--index {index} is outside the batch in {path} ({n} motions); pick 0 to {n - 1}.")
    lengths = generation_lengths(path, n, T)
    if lengths is None:  # a batch padded to its longest motion: the padding would be drawn as motion
        warn(f"{path} is a batch of {n} motions but has no lengths file beside it (generate writes "
             f"<name>_lengths.npy), so every motion is used with all {T} frames, padding included")
    motions = [array[k, : lengths[k]] if lengths is not None else array[k] for k in range(n)]
    return motions if index is None else [motions[int(index)]]
