"""Finished replications of an evaluation kept on disk, so that a killed ``evaluate`` resumes.

Replication r of the protocol depends only on what it evaluates (weights, configs, word
vectors, normalisation), the evaluator, the test data, the protocol sizes, the replication
seed ``mix(seed, "replication", r)`` and the code, and runs on one torch thread whatever the
worker count (``protocol.REPLICATION_THREADS``). So a replication finished before a kill can
be reused as it is: a resumed evaluation gives the same records, bit for bit, as one that was
never interrupted.

The journal is one JSON file, rewritten atomically (temporary file, then rename) after each
replication: ``{"format", "key", "replications": {r: {"rows", "info", "converted"}}}``.
``key`` is everything a replication depends on (``protocol._journal_key``); a journal with another key
(another run, evaluator, dataset, protocol size, code revision or machine) is deleted, never
mixed in. The caller deletes the journal once its final result is saved, or keeps it
(``keep_journal``; the ablation runner does, in the cell's run folder) so that a later evaluation of
the same run with more replications computes only the new ones.
(The code revision of a checkout with uncommitted changes, ``<commit>+dirty.<hash>``, hashes those
changes: edit the code between a kill and the resume, and the journal is not reused.)
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np
import torch

from t2mlab.errors import warn
from t2mlab.io import write_json
from t2mlab.provenance import state_sha256

FORMAT = "t2mlab-evaluate-journal-1"


def weights_sha256(*modules: torch.nn.Module | None) -> str:
    """SHA-256 over the modules' ``provenance.state_sha256`` in order (None for a missing one)."""
    return text_sha256(f"{i}: {'none' if m is None else type(m).__name__} {'' if m is None else state_sha256(m)}"
                       for i, m in enumerate(modules))


def array_sha256(*arrays) -> str:
    digest = hashlib.sha256()
    for a in arrays:
        a = np.ascontiguousarray(a)
        digest.update(f"{a.dtype} {a.shape}\0".encode())
        digest.update(a.tobytes())
    return digest.hexdigest()


def text_sha256(lines) -> str:
    return hashlib.sha256("\n".join(lines).encode()).hexdigest()


def read_journal(path: str | os.PathLike | None, key: dict, *, quiet: bool = False) -> dict[int, dict]:
    """{replication: {"rows", "info", "converted"}} of a journal written with this ``key``; {} otherwise.

    A missing journal is a fresh start; an unreadable one, or one of another evaluation, is
    reported with a warning and deleted (so that it can never be kept as this evaluation's).
    ``quiet``: an earlier evaluation's journal kept for reuse, which may well be of another one:
    ignored without a word and left as it is.
    """
    if path is None:
        return {}
    path = Path(path)
    if not path.is_file():
        return {}
    try:
        data = json.loads(path.read_text())
        if data.get("format") != FORMAT:
            raise ValueError(f"format {data.get('format')!r}")
        done = {int(r): {"rows": v["rows"], "info": v["info"], "converted": v["converted"]}
                for r, v in data["replications"].items()}
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as err:
        if quiet:
            return {}
        warn(f"the evaluation journal {path} is unreadable ({err}); it is deleted and its replications "
             "are run again")
        path.unlink(missing_ok=True)
        return {}
    if data.get("key") != key:
        if quiet:
            return {}
        changed = sorted(k for k in set(key) | set(data.get("key") or {})
                         if (data.get("key") or {}).get(k) != key.get(k))
        warn(f"the evaluation journal {path} belongs to another evaluation (it differs in "
             f"{', '.join(changed)}); its {len(done)} replication(s) are not reused and it is deleted")
        path.unlink(missing_ok=True)
        return {}
    return done


def write_journal(path: str | os.PathLike | None, key: dict, done: dict[int, dict]) -> None:
    """Rewrite the journal with every finished replication (atomically)."""
    if path is None:
        return
    write_json(path, {"format": FORMAT, "key": key,
                      "replications": {str(r): done[r] for r in sorted(done)}})


def keep_journal(path: str | os.PathLike | None, kept: str | os.PathLike) -> None:
    """Move the journal to ``kept`` once the final result is saved (instead of discarding it): a
    later evaluation of the same thing with more replications reuses it (``evaluate(reuse=...)``)."""
    if path is not None and Path(path).is_file():
        Path(kept).parent.mkdir(parents=True, exist_ok=True)
        os.replace(path, kept)


def discard_journal(path: str | os.PathLike | None) -> None:
    """Delete the journal once the evaluation's final result has been saved."""
    if path is not None:
        Path(path).unlink(missing_ok=True)


def plain(obj):
    """JSON-ready copy of a replication's rows/info (numpy scalars become Python numbers)."""
    if isinstance(obj, dict):
        return {str(k): plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [plain(v) for v in obj]
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, (np.floating, float)):
        return float(obj)
    return obj
