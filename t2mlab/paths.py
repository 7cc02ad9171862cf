"""Where t2mlab keeps derived files, and the embedded corpus on demand.

``cache_dir()`` is ``$T2MLAB_CACHE`` if set, else ``~/.cache/t2mlab``. Everything under it
can be deleted at any time: it is recomputed (deterministically) when needed.
``embedded_corpus(motions, seed)`` returns the folder of the procedural corpus with that
size and seed, generating it into the cache the first time, so notebooks, tests and the
ablation runner share one copy instead of each writing their own.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path



#: the file written into an embedded corpus's cache folder after its last file
CORPUS_COMPLETE = ".complete"
#: in an evaluator cache entry: written last, its presence marks a complete entry (``eval.evaluator``)
EVALUATOR_INFO_FILE = "evaluator.json"
#: in an evaluator's work folder: held while it trains (``eval.evaluator``)
EVALUATOR_LOCK_FILE = "LOCK"


def cache_dir() -> Path:
    """The root of t2mlab's cache (``$T2MLAB_CACHE`` or ``~/.cache/t2mlab``)."""
    root = os.environ.get("T2MLAB_CACHE")
    return Path(root) if root else Path.home() / ".cache" / "t2mlab"


def check_cache_dir() -> Path:
    """``cache_dir()``, checked to be (or to be able to become) a writable folder, before work that
    fills it: a T2MLAB_CACHE that is a file or read-only is one clear error, not a traceback later."""
    from t2mlab.errors import T2MLabError
    from t2mlab.io import check_output_folder

    root = os.environ.get("T2MLAB_CACHE")
    what = f"the cache folder T2MLAB_CACHE={root}" if root else "the cache folder"
    try:
        return check_output_folder(cache_dir(), what)
    except T2MLabError as err:
        raise T2MLabError(f"{err} (point T2MLAB_CACHE at a writable folder)") from None


def embedded_corpus_name(motions: int, seed: int) -> str:
    """The cache folder name of the embedded corpus: ``synth-<motions>-seed<seed>-<generator hash>``,
    the hash of the generator's default config (a change of the defaults never serves a stale corpus)."""
    from t2mlab.data.synthetic import SynthConfig

    key = hashlib.sha256(repr(SynthConfig()).encode()).hexdigest()[:10]
    return f"synth-{int(motions)}-seed{int(seed)}-{key}"


def is_embedded_corpus_name(name: str) -> bool:
    """Whether a folder name has ``embedded_corpus_name``'s form (any size, seed and generator hash)."""
    parts = str(name).split("-")
    return (len(parts) == 4 and parts[0] == "synth" and parts[1].isdigit() and parts[2].startswith("seed")
            and parts[2][4:].isdigit() and len(parts[3]) == 10 and parts[3].isalnum())


def embedded_corpus(motions: int | None = None, seed: int = 0, *, progress: bool = False, workers: int = 1) -> Path:
    """The embedded corpus of ``motions`` base motions (default size if None) and ``seed``, cached.

    The folder name carries the size, the seed and a hash of the generator's default config,
    so a change of the generator's defaults never serves a stale corpus.
    """
    from t2mlab.data.synthetic import generate_corpus
    from t2mlab.data.synthetic.corpus import DEFAULT_MOTIONS

    motions = DEFAULT_MOTIONS if motions is None else int(motions)
    folder = cache_dir() / "corpus" / embedded_corpus_name(motions, seed)
    marker = folder / CORPUS_COMPLETE  # written after the last file: a killed generation is redone
    if not marker.is_file():
        check_cache_dir()  # only to write: a finished corpus in a read-only cache is still served
        generate_corpus(folder, motions=motions, seed=seed, progress=progress, overwrite=True, workers=workers)
        marker.write_text("ok\n")
    return folder
