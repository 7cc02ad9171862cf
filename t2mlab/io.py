"""Safe file input/output shared by the library and the command line.

Every writer goes through a temporary file in the destination folder and ``os.replace``,
so a killed process never leaves a half-written result; every ``.npy`` reader refuses
pickles (``allow_pickle=False``) and turns low-level failures into one clear sentence.
"""

from __future__ import annotations

import json
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from t2mlab.errors import T2MLabError


@contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` only if the block succeeds."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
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


def save_npy(path: str | os.PathLike, array: np.ndarray) -> None:
    """Write ``array`` to ``path`` (.npy) atomically."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            np.save(f, np.asarray(array), allow_pickle=False)


def load_npy(path: str | os.PathLike, what: str = "array", *, mmap: bool = False, missing_hint: str = "check the path") -> np.ndarray:
    """Read a ``.npy`` file without unpickling; a missing or corrupt file is a ``T2MLabError``.

    ``mmap=True`` maps the file read-only instead of reading it; ``missing_hint`` is the fix the
    error for a missing file suggests.
    """
    path = Path(path)
    if not path.is_file():
        raise T2MLabError(f"{what} file {path} does not exist; {missing_hint}.")
    with open(path, "rb") as f:
        magic = f.read(6)
    if magic != b"\x93NUMPY":
        raise T2MLabError(f"{path} is not a readable .npy file (no NUMPY header); regenerate it with numpy.save.")
    try:
        return np.load(path, mmap_mode="r" if mmap else None, allow_pickle=False)
    except ValueError as err:
        if "pickle" in str(err).lower():
            raise T2MLabError(f"{path} holds pickled objects, which t2mlab never loads; save it with numpy.save of a plain array.") from None
        raise T2MLabError(f"{path} is not a readable .npy file ({err}); regenerate it.") from None
    except (OSError, EOFError) as err:
        raise T2MLabError(f"{path} is not a readable .npy file ({err}); regenerate it.") from None


def write_json(path: str | os.PathLike, obj: Any) -> None:
    """Write ``obj`` as indented, key-sorted JSON, atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(obj, indent=2, sort_keys=True) + "\n")


def read_json(path: str | os.PathLike, what: str = "JSON") -> Any:
    """Read a JSON file; a missing or malformed file is a ``T2MLabError``."""
    path = Path(path)
    if not path.is_file():
        raise T2MLabError(f"{what} file {path} does not exist; check the path.")
    try:
        return json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise T2MLabError(f"{path} is not valid JSON ({err}); fix or delete it.") from None
