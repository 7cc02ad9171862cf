"""Provenance recorded beside every result: code revision, data fingerprint, machine.

A number without the code, data and configuration that produced it cannot be questioned,
so every run folder and result file carries these.
"""

from __future__ import annotations

import hashlib
import os
import platform
import subprocess
from functools import lru_cache
from pathlib import Path

import t2mlab

_PACKAGE_ROOT = Path(t2mlab.__file__).resolve().parents[1]


def code_revision() -> str:
    """The git commit of the t2mlab checkout, ``<commit>+dirty.<hash>`` when the package has uncommitted
    changes, or the version outside a checkout.

    ``<hash>`` is the first 12 hex digits of a sha256 over ``git diff HEAD`` of ``t2mlab/`` and the
    names and bytes of its untracked files (ignored ones such as ``__pycache__`` excluded): two
    different uncommitted edits give two revisions, so a result or a journal keyed by the revision
    is never taken for one computed by other code. Only a repository whose top level holds this
    very ``t2mlab`` package counts: an installed copy inside another project's repository reports
    the version, not that project's commit.
    """
    def git(*args: str) -> bytes:
        return subprocess.run(["git", *args], cwd=_PACKAGE_ROOT, capture_output=True, timeout=10,
                              check=True).stdout

    try:
        top = git("rev-parse", "--show-toplevel").decode().strip()
        if Path(top).resolve() != Path(_PACKAGE_ROOT).resolve():
            return f"t2mlab-{t2mlab.__version__}"
        rev = git("rev-parse", "HEAD").decode().strip()
        # every option that a user's git config could change the text of the diff with is fixed
        diff = git("-c", "core.quotePath=true", "diff", "HEAD", "--binary", "--no-ext-diff", "--no-textconv",
                   "--no-color", "--no-renames", "--src-prefix=a/", "--dst-prefix=b/", "--", "t2mlab")
        untracked = sorted(git("ls-files", "-z", "--others", "--exclude-standard", "--", "t2mlab").split(b"\0"))
        untracked = [name for name in untracked if name]
        if not diff and not untracked:
            return rev
        h = hashlib.sha256(diff)
        for name in untracked:
            h.update(b"\0" + name + b"\0")
            try:
                h.update(hashlib.sha256((_PACKAGE_ROOT / os.fsdecode(name)).read_bytes()).digest())
            except OSError:  # deleted since the listing
                h.update(b"gone")
        return f"{rev}+dirty.{h.hexdigest()[:12]}"
    except (OSError, subprocess.SubprocessError):
        return f"t2mlab-{t2mlab.__version__}"


def state_sha256(module) -> str:
    """sha256 over a module's state (parameter and buffer names, shapes, bytes): identifies its weights."""
    h = hashlib.sha256()
    for name, t in sorted(module.state_dict().items()):
        arr = t.detach().cpu().contiguous().numpy()
        h.update(name.encode())
        h.update(str(arr.shape).encode())
        h.update(arr.tobytes())
    return h.hexdigest()


def file_sha256(path: str | os.PathLike) -> str:
    """sha256 of a file's bytes, read in 1 MiB chunks."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def data_fingerprint(folder: str | os.PathLike, *, patterns=("*.txt", "*.npy", "*/*.npy", "*/*.txt")) -> str:
    """SHA-256 over the relative names and bytes of a dataset folder's files (order-independent)."""
    folder = Path(folder)
    digest = hashlib.sha256()
    files = sorted({p for pattern in patterns for p in folder.glob(pattern) if p.is_file()})
    for path in files:
        digest.update(str(path.relative_to(folder)).encode())
        digest.update(b"\0")
        digest.update(hashlib.sha256(path.read_bytes()).digest())
    return digest.hexdigest()


@lru_cache(maxsize=1)
def _cpuinfo() -> dict[str, str]:
    """The first processor's ``key: value`` fields of ``/proc/cpuinfo`` ({} where there is none)."""
    fields: dict[str, str] = {}
    try:
        text = Path("/proc/cpuinfo").read_text(errors="replace")
    except OSError:
        return fields
    for line in text.splitlines():
        if not line.strip():
            if fields:
                break  # the end of the first processor's block
            continue
        key, sep, value = line.partition(":")
        if sep:
            fields.setdefault(key.strip(), value.strip())
    return fields


def cpuinfo(key: str) -> str:
    """One ``/proc/cpuinfo`` field of this machine ("model name", "vendor_id", "flags"), or ''."""
    return _cpuinfo().get(key, "")


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``), or what ``platform`` knows."""
    return cpuinfo("model name") or platform.processor() or platform.machine()


def machine_info() -> dict:
    """Cores, threads, CPU and library builds of this machine, for benchmark and result records.

    ``float32_packing_backend`` (MKL or oneDNN, by CPU vendor: ``models.packed``) and
    ``bf16_units`` are recorded because paper-size numbers depend on them at rounding level.
    """
    import numpy
    import torch

    from t2mlab.models.packed import backend, cpu_vendor
    from t2mlab.models.precision import bf16_units

    return {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpu_model": cpu_model(),
        "cpu_vendor": cpu_vendor(),
        "cpu_count": os.cpu_count(),
        "torch": torch.__version__,
        "torch_threads": torch.get_num_threads(),
        "cuda": torch.cuda.is_available(),
        "float32_packing_backend": backend(),
        "bf16_units": list(bf16_units()),
        "numpy": numpy.__version__,
        "python": platform.python_version(),
    }
