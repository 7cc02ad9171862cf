"""Word vectors: GloVe text files, the official ``our_vab`` files, and an offline default.

The paper feeds fixed 300-d GloVe vectors to the text encoder (§3.1; the official
``WordVectorizer('./glove', 'our_vab')``, official-t2m-code.md §6.3). t2mlab reads:

- ``load_glove_text``: a GloVe text file (``glove.6B.300d.txt``: one word then its floats per
  line), optionally restricted to a vocabulary;
- ``load_our_vab``: the official ``our_vab_data.npy`` (V, 300) + ``our_vab_words.pkl`` (list)
  + ``our_vab_idx.pkl`` (dict) layout, with ``sos`` = 0, ``eos`` = 1, ``unk`` = 2. The pickles
  are read by an unpickler that refuses every global, so a tampered file cannot run code.

GloVe cannot be downloaded here, so the **default is a stand-in for GloVe**:
``ppmi_svd_vectors`` computes 300-d vectors deterministically from the training captions by
positive pointwise mutual information over a co-occurrence window, then a truncated SVD
(Levy, Goldberg & Dagan 2015 showed this matches word2vec/GloVe on similarity tasks when
tuned alike; here the corpus is tiny, so expect only coarse neighbourhoods). Results are
cached on disk, keyed by a hash of the captions and the settings.

Every table keeps ``sos``, ``eos`` and ``unk`` (rows 0, 1, 2) because captions are framed
by ``sos``/``eos`` and padded with ``unk`` (``t2mlab.text.caption``).
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import pickle
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from t2mlab.errors import T2MLabError
from t2mlab.io import write_bytes

SPECIALS = ("sos", "eos", "unk")
# Typical per-entry scale of glove.6B.300d (row norms about 0.4 * sqrt(300) ~ 7); the
# stand-in vectors are rescaled to it so the POS embedding added to them in the text
# encoder has the same relative size as in the official model.
GLOVE_ENTRY_RMS = 0.4


class WordVectors:
    """A fixed word-vector table: ``words``, ``index`` (word -> row) and ``matrix``.

    Shapes: ``matrix`` is (V, E) float32.
    """

    def __init__(self, words: Sequence[str], matrix: np.ndarray, *, source: str = "", meta: dict | None = None):
        words = list(words)
        matrix = np.asarray(matrix)
        if matrix.ndim != 2 or matrix.shape[0] != len(words):
            raise T2MLabError(
                f"word vectors need a (V, E) matrix with one row per word; got shape {matrix.shape} for {len(words)} words"
            )
        if not np.issubdtype(matrix.dtype, np.floating) or not np.isfinite(matrix).all():
            raise T2MLabError("word vectors must be finite floating-point numbers; recompute or re-download the vectors")
        index: dict[str, int] = {}
        for i, w in enumerate(words):
            if not isinstance(w, str) or not w:
                raise T2MLabError(f"word {i} of the vocabulary is {w!r}, not a non-empty string; fix the word list")
            if w in index:
                raise T2MLabError(f"the word {w!r} appears twice in the vocabulary; keep one row per word")
            index[w] = i
        self.words = words
        self.index = index
        self.matrix = np.ascontiguousarray(matrix, dtype=np.float32)  # (V, E)
        self.source = source
        self.meta = dict(meta or {})

    def __len__(self) -> int:
        return len(self.words)

    def __contains__(self, word: object) -> bool:
        return word in self.index

    def __repr__(self) -> str:
        return f"WordVectors({len(self)} words x {self.dim}, source={self.source!r})"

    @property
    def dim(self) -> int:
        """E, the vector size."""
        return int(self.matrix.shape[1])

    def vector(self, word: str) -> np.ndarray:
        """The word's row, or the ``unk`` row for an unknown word (official behaviour).

        Shapes: returns (E,).
        """
        row = self.index.get(word)
        if row is None:
            row = self.index.get("unk")
            if row is None:
                raise T2MLabError(f"{word!r} is not in the vocabulary and it has no 'unk' row; use vectors with sos/eos/unk")
        return self.matrix[row]

    def require_specials(self) -> None:
        """Raise unless ``sos``, ``eos`` and ``unk`` have rows (captions need them)."""
        missing = [s for s in SPECIALS if s not in self.index]
        if missing:
            raise T2MLabError(
                f"the word vectors lack {', '.join(missing)}; load them with add_specials=True or add those rows"
            )

    def nearest(self, word: str, k: int = 5, *, skip_specials: bool = True) -> list[tuple[str, float]]:
        """The ``k`` words with the highest cosine similarity to ``word`` (itself excluded)."""
        if word not in self.index:
            raise T2MLabError(f"{word!r} is not in the vocabulary of {len(self)} words; pick a word from vectors.words")
        if k < 1:
            raise T2MLabError(f"k must be at least 1, got {k}")
        norms = np.linalg.norm(self.matrix, axis=1)  # (V,)
        norms[norms == 0] = 1.0
        q = self.matrix[self.index[word]]
        sims = self.matrix @ q / (norms * max(float(np.linalg.norm(q)), 1e-12))  # (V,)
        sims[self.index[word]] = -np.inf
        if skip_specials:
            for s in SPECIALS:
                if s in self.index:
                    sims[self.index[s]] = -np.inf
        # stable sort: ties keep vocabulary order, so the answer is deterministic
        order = np.argsort(-sims, kind="stable")[:k]
        return [(self.words[i], float(sims[i])) for i in order if np.isfinite(sims[i])]

    def similarity(self, a: str, b: str) -> float:
        """Cosine similarity of two vocabulary words."""
        for w in (a, b):
            if w not in self.index:
                raise T2MLabError(f"{w!r} is not in the vocabulary; pick a word from vectors.words")
        u, v = self.matrix[self.index[a]], self.matrix[self.index[b]]
        den = float(np.linalg.norm(u) * np.linalg.norm(v))
        return float(u @ v) / den if den > 0 else 0.0

    # -------------------------------------------------------------- persistence (no pickle)
    def save(self, folder: str | Path, name: str = "word_vectors") -> Path:
        """Write ``<name>.npy`` (matrix) and ``<name>.json`` (words, source, meta, the npy's
        SHA-256) atomically; the JSON goes first and comes back last, so a pair cut by a kill
        is never read as a table (``load`` also checks the npy against its recorded hash)."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        buf = io.BytesIO()
        np.save(buf, self.matrix, allow_pickle=False)
        data = buf.getvalue()
        (folder / f"{name}.json").unlink(missing_ok=True)  # an old JSON beside the new npy would pass for a pair
        write_bytes(folder / f"{name}.npy", data)
        info = {"words": self.words, "source": self.source, "meta": self.meta, "shape": list(self.matrix.shape),
                "npy_sha256": hashlib.sha256(data).hexdigest()}
        write_bytes(folder / f"{name}.json", json.dumps(info).encode("utf-8"))
        return folder / f"{name}.json"

    @classmethod
    def load(cls, folder: str | Path, name: str = "word_vectors", *, fix: str | None = None) -> "WordVectors":
        """Read a table written by ``save``; ``fix`` replaces the remedy the errors name (a run
        folder's: rebuild its assets with `train`)."""
        folder = Path(folder)
        npy, js = folder / f"{name}.npy", folder / f"{name}.json"
        if not npy.is_file() or not js.is_file():
            raise T2MLabError(f"no saved word vectors {name}.npy/.json in {folder}; "
                              f"{fix or 'save them with WordVectors.save'}")
        fix = fix or ("delete both files and recompute them (a run folder's are rebuilt by rerunning "
                      "`python -m t2mlab train`)")
        damaged = T2MLabError(f"the saved word vectors {name}.npy/.json in {folder} are damaged; {fix}")
        try:
            info = json.loads(js.read_text(encoding="utf-8"))
            raw = npy.read_bytes()
            matrix = np.load(io.BytesIO(raw), allow_pickle=False)
        except (ValueError, OSError, EOFError, UnicodeDecodeError):
            raise damaged from None
        if isinstance(info, dict) and "npy_sha256" in info and info["npy_sha256"] != hashlib.sha256(raw).hexdigest():
            raise T2MLabError(f"the saved word vectors {name}.npy in {folder} are not the ones {name}.json describes "
                              f"(another save replaced one of the pair); {fix}")
        # the JSON must be save's object: a list of words, its source and meta (e.g. not `[]`)
        if (not isinstance(info, dict) or not isinstance(info.get("words"), list)
                or not isinstance(info.get("source", ""), str) or not isinstance(info.get("meta", {}), dict)
                or not isinstance(matrix, np.ndarray) or matrix.ndim != 2
                or not np.issubdtype(matrix.dtype, np.number) or matrix.shape[0] != len(info["words"])):
            raise damaged
        try:
            return cls(info["words"], matrix, source=info.get("source", ""), meta=info.get("meta", {}))
        except T2MLabError as err:
            raise T2MLabError(f"the saved word vectors {name}.npy/.json in {folder} are damaged ({err}); {fix}") from None


def _with_specials(words: list[str], rows: list[np.ndarray], seed: int) -> tuple[list[str], np.ndarray, list[str]]:
    """Put sos/eos/unk first (the our_vab layout); missing ones get seeded random rows."""
    matrix = np.stack(rows).astype(np.float32) if rows else np.zeros((0, 0), np.float32)
    pos = {w: i for i, w in enumerate(words)}
    dim = matrix.shape[1]
    scale = float(matrix.std()) if matrix.size else GLOVE_ENTRY_RMS
    rng = np.random.default_rng(seed)
    special_rows, added = [], []
    for s in SPECIALS:
        if s in pos:
            special_rows.append(matrix[pos[s]])
        else:
            # a random direction at the table's own scale: distinct from every word and from
            # the other specials, so sos, eos and padding stay distinguishable
            special_rows.append(rng.normal(0.0, scale, dim).astype(np.float32))
            added.append(s)
    keep = [i for i, w in enumerate(words) if w not in SPECIALS]
    out_words = list(SPECIALS) + [words[i] for i in keep]
    out = np.concatenate([np.stack(special_rows), matrix[keep]], axis=0)  # (V, E)
    return out_words, out, added


def load_glove_text(
    path: str | Path,
    vocab: Iterable[str] | None = None,
    *,
    add_specials: bool = True,
    seed: int = 0,
) -> WordVectors:
    """Read a GloVe text file (``word v1 v2 ... vE`` per line) into ``WordVectors``.

    ``vocab`` keeps only those words (in ``vocab`` order; the missing ones are listed in
    ``meta["missing"]`` and map to ``unk``). With ``add_specials`` the table starts with
    ``sos``, ``eos``, ``unk`` (rows from the file when it has them, else random rows drawn
    with ``seed`` at the file's scale). A first line ``N E`` (word2vec text header) is skipped;
    a word repeated later in the file keeps its first row.
    """
    path = Path(path)
    if not path.is_file():
        raise T2MLabError(f"GloVe file {path} does not exist; download e.g. glove.6B.300d.txt and pass its path")
    wanted = None if vocab is None else list(dict.fromkeys(vocab))
    wanted_set = None if wanted is None else set(wanted) | set(SPECIALS)
    words: list[str] = []
    rows: list[np.ndarray] = []
    seen: set[str] = set()
    dim = None
    with open(path, encoding="utf-8", errors="strict") as fh:
        for lineno, line in enumerate(_lines(fh, path), start=1):
            line = line.rstrip("\r\n")
            if not line.strip():
                continue
            word, _, rest = line.partition(" ")
            if lineno == 1 and rest.strip().isdigit() and word.isdigit():
                continue  # word2vec-style "count dim" header
            if not word or not rest.strip():
                raise T2MLabError(f"line {lineno} of {path} has no numbers after the word; the file is corrupt or not GloVe text")
            if word in seen or (wanted_set is not None and word not in wanted_set):
                continue
            try:
                values = np.array(rest.split(), dtype=np.float32)
            except ValueError:
                raise T2MLabError(
                    f"line {lineno} of {path} (word {word!r}) holds a value that is not a number; the file is corrupt"
                ) from None
            if dim is None:
                dim = values.size
            elif values.size != dim:
                raise T2MLabError(
                    f"line {lineno} of {path} (word {word!r}) has {values.size} numbers, expected {dim}; the file is corrupt"
                )
            if not np.isfinite(values).all():
                raise T2MLabError(f"line {lineno} of {path} (word {word!r}) holds NaN or inf; the file is corrupt")
            seen.add(word)
            words.append(word)
            rows.append(values)
    if not words:
        raise T2MLabError(f"no word vectors were read from {path}; it must be a GloVe text file (one 'word v1 ... vE' "
                          "per line) holding some of the captions' words")
    meta: dict = {}
    if wanted is not None:
        order = {w: i for i, w in enumerate(wanted)}
        ranked = sorted(range(len(words)), key=lambda i: order.get(words[i], -1))
        words, rows = [words[i] for i in ranked], [rows[i] for i in ranked]
        meta["missing"] = [w for w in wanted if w not in seen and w not in SPECIALS]
    if add_specials:
        words, matrix, added = _with_specials(words, rows, seed)
        meta["specials_added"] = added
    else:
        matrix = np.stack(rows)
    return WordVectors(words, matrix, source=str(path), meta=meta)


def _lines(fh, path: Path):
    try:
        yield from fh
    except UnicodeDecodeError:
        raise T2MLabError(f"{path} is not UTF-8 text; pass a GloVe .txt file (unzipped)") from None


class _RefusingUnpickler(pickle.Unpickler):
    """Unpickler for data-only pickles: any class or function reference is refused."""

    def find_class(self, module: str, name: str):
        raise T2MLabError(
            f"the pickle refers to {module}.{name}, but vocabulary pickles hold only a list and a dict; "
            "it may be tampered with: get the original file"
        )

    def persistent_load(self, pid):
        raise T2MLabError("the pickle uses persistent ids, which vocabulary pickles never do; get the original file")


def read_data_pickle(path: str | Path):
    """Load a pickle that may hold only plain data (lists, dicts, str, numbers); never runs code."""
    path = Path(path)
    if not path.is_file():
        raise T2MLabError(f"{path} does not exist; point to the folder that holds the our_vab_* files")
    try:
        with open(path, "rb") as fh:
            return _RefusingUnpickler(fh).load()
    except T2MLabError:
        raise
    except Exception:  # truncated or garbage bytes raise many different types
        raise T2MLabError(f"{path} is not a readable pickle; get the original file") from None


def load_our_vab(folder: str | Path, prefix: str = "our_vab") -> WordVectors:
    """Read the official ``<prefix>_data.npy`` + ``_words.pkl`` + ``_idx.pkl`` vocabulary.

    Checks: the words are a list of str, the index maps each word to its position, ``sos`` = 0,
    ``eos`` = 1, ``unk`` = 2, and the matrix has one finite row per word.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise T2MLabError(f"{folder} is not a folder; pass the folder that holds {prefix}_data.npy and the two pickles")
    data_path = folder / f"{prefix}_data.npy"
    if not data_path.is_file():
        raise T2MLabError(f"{data_path} does not exist; put the official {prefix}_data.npy beside the pickles")
    try:
        matrix = np.load(data_path, allow_pickle=False)
    except ValueError:
        raise T2MLabError(f"{data_path} is not a plain numeric .npy array (object arrays are refused); get the original file") from None
    words = read_data_pickle(folder / f"{prefix}_words.pkl")
    index = read_data_pickle(folder / f"{prefix}_idx.pkl")
    if not isinstance(words, list) or not all(isinstance(w, str) for w in words):
        raise T2MLabError(f"{prefix}_words.pkl must hold a list of words (str); get the original file")
    if not isinstance(index, dict) or not all(isinstance(k, str) and isinstance(v, int) for k, v in index.items()):
        raise T2MLabError(f"{prefix}_idx.pkl must hold a dict word -> row; get the original file")
    if len(index) != len(words) or any(index.get(w) != i for i, w in enumerate(words)):
        raise T2MLabError(f"{prefix}_idx.pkl does not map every word of {prefix}_words.pkl to its position; the files do not match")
    for i, s in enumerate(SPECIALS):
        if index.get(s) != i:
            raise T2MLabError(f"{prefix} vocabulary must have {s!r} at row {i} (sos=0, eos=1, unk=2); the files do not match")
    if matrix.ndim != 2 or matrix.shape[0] != len(words):
        raise T2MLabError(
            f"{data_path.name} has shape {matrix.shape}, expected ({len(words)}, E) to match the word list; the files do not match"
        )
    if not np.issubdtype(matrix.dtype, np.floating):
        raise T2MLabError(f"{data_path.name} holds {matrix.dtype} values, expected floats; get the original file")
    return WordVectors(words, matrix.astype(np.float32), source=str(folder / prefix))


# ---------------------------------------------------------------------------- PPMI + SVD


def _caption_words(tokens: Iterable[str]) -> list[str]:
    # tokens are "word/POS" (the tag is irrelevant to co-occurrence) or bare words
    return [t.split("/")[0] for t in tokens if t]


def default_cache_dir() -> Path:
    """``paths.cache_dir() / "vectors"``: ``$T2MLAB_CACHE/vectors`` if set, else ``~/.cache/t2mlab/vectors``."""
    from t2mlab.paths import cache_dir

    return cache_dir() / "vectors"


def ppmi_svd_vectors(
    tokenized_captions: Iterable[Sequence[str]],
    dim: int = 300,
    window: int = 5,
    *,
    seed: int = 0,
    min_count: int = 1,
    alpha: float = 0.75,
    identity: float = 0.5,
    cache_dir: str | Path | None = "auto",
) -> WordVectors:
    """Stand-in for GloVe: vectors from the training captions by PPMI co-occurrence + truncated SVD.

    Each row mixes a distributional part (PPMI + SVD, unit length) with a word-identity part
    (a unit vector drawn from a hash of the word and ``seed``): ``sqrt(1 - identity²)·dist +
    identity·ident``. Why: in a corpus with mirrored copies, "left" and "right" (and
    clockwise/counterclockwise) occur in exactly the same contexts, so their distributional
    vectors are identical and a model could not tell them apart, whereas GloVe, trained on
    outside text, keeps them distinct. With ``identity=0.5`` two words with identical contexts
    still have cosine ≈ 0.75, unrelated words ≈ 0; ``identity=0`` gives pure PPMI + SVD.

    Steps: frame each caption as ``sos w1 ... wn eos`` (so sos and eos get vectors); words
    seen fewer than ``min_count`` times become ``unk``; count co-occurrences within
    ``window`` tokens weighted 1/distance; PPMI with context counts raised to ``alpha``
    (context-distribution smoothing); keep the top ``k = min(dim, V - 1)`` singular
    directions, rows ``U_k sqrt(S_k)``; columns beyond ``k`` are zero when the vocabulary is
    smaller than ``dim``; rows rescaled to GloVe's typical norm ``0.4 sqrt(dim)``. A word with
    no positive association (and ``unk`` when no word is rare) gets the mean direction.

    Deterministic: the vocabulary is sorted by (count desc, word), singular-vector signs are
    fixed (largest entry positive) and the sparse solver starts from a vector drawn with
    ``seed``. ``cache_dir="auto"`` caches under ``default_cache_dir()``; ``None`` disables it.

    Shapes: returns a (V, E) table, E = ``dim``.
    """
    if dim < 1 or window < 1 or min_count < 1:
        raise T2MLabError(f"dim, window and min_count must be >= 1 (got {dim}, {window}, {min_count})")
    captions = [_caption_words(c) for c in tokenized_captions]
    captions = [c for c in captions if c]
    if not captions:
        raise T2MLabError("no tokens to compute word vectors from; pass the training captions' token lists")
    if not 0.0 <= identity <= 1.0:
        raise T2MLabError(f"identity must lie in [0, 1] (got {identity}); 0 gives pure PPMI + SVD vectors")
    params = {"method": "ppmi_svd", "version": 2, "dim": dim, "window": window, "seed": seed,
              "min_count": min_count, "alpha": alpha, "identity": identity}
    digest = hashlib.sha256(json.dumps(params, sort_keys=True).encode())
    for c in captions:
        digest.update((" ".join(c) + "\n").encode("utf-8"))
    key = digest.hexdigest()
    folder = None if cache_dir is None else (default_cache_dir() if cache_dir == "auto" else Path(cache_dir))
    name = f"ppmi_svd_{key[:24]}"
    if folder is not None and (folder / f"{name}.json").is_file():
        try:
            cached = WordVectors.load(folder, name)
            if cached.meta.get("key") == key and cached.dim == dim:
                return cached
        except (T2MLabError, KeyError):
            pass  # a damaged cache entry is recomputed and overwritten
    vectors = _compute_ppmi_svd(captions, params)
    vectors.meta["key"] = key
    if folder is not None:
        vectors.save(folder, name)
    return vectors


def _compute_ppmi_svd(captions: list[list[str]], params: dict) -> WordVectors:
    from scipy import sparse
    from scipy.sparse.linalg import svds

    dim, window, min_count, alpha = params["dim"], params["window"], params["min_count"], params["alpha"]
    counts: dict[str, int] = {}
    for c in captions:
        for w in c:
            counts[w] = counts.get(w, 0) + 1
    kept = sorted((w for w, n in counts.items() if n >= min_count and w not in SPECIALS), key=lambda w: (-counts[w], w))
    words = list(SPECIALS) + kept
    index = {w: i for i, w in enumerate(words)}
    sos, eos, unk = index["sos"], index["eos"], index["unk"]
    # one long id stream with `window` separators (-1) between captions, so that pairs at
    # every distance d come from two shifted views instead of a Python loop per caption
    pieces = []
    gap = np.full(window, -1, dtype=np.int64)
    for c in captions:
        ids = [sos] + [index.get(w, unk) for w in c] + [eos]
        pieces.append(np.asarray(ids, dtype=np.int64))
        pieces.append(gap)
    stream = np.concatenate(pieces)
    V = len(words)
    rows, cols, vals = [], [], []
    for d in range(1, window + 1):
        a, b = stream[:-d], stream[d:]
        ok = (a >= 0) & (b >= 0)
        a, b = a[ok], b[ok]
        w = np.full(a.size, 1.0 / d)
        rows += [a, b]  # symmetric window
        cols += [b, a]
        vals += [w, w]
    cooc = sparse.coo_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(V, V)
    ).tocsr()  # (V, V); duplicates summed
    cooc.sum_duplicates()
    total = cooc.sum()
    row_sum = np.asarray(cooc.sum(axis=1)).ravel()
    ctx = np.asarray(cooc.sum(axis=0)).ravel() ** alpha
    ctx_p = ctx / ctx.sum()
    coo = cooc.tocoo()
    pmi = np.log(coo.data * 1.0 / total) - np.log(row_sum[coo.row] / total) - np.log(ctx_p[coo.col])
    keep = pmi > 0
    ppmi = sparse.csr_matrix((pmi[keep], (coo.row[keep], coo.col[keep])), shape=(V, V))  # (V, V)
    k = max(1, min(dim, V - 1))
    if V <= 3000 or k >= V // 2:
        u, s, _ = np.linalg.svd(ppmi.toarray(), full_matrices=False)
        u, s = u[:, :k], s[:k]
    else:
        v0 = np.random.default_rng(params["seed"]).standard_normal(V)
        u, s, _ = svds(ppmi, k=k, v0=v0)
        order = np.argsort(-s, kind="stable")
        u, s = u[:, order], s[order]
    # an SVD fixes each direction only up to sign: make the largest entry positive
    flip = np.sign(u[np.abs(u).argmax(axis=0), np.arange(u.shape[1])])
    flip[flip == 0] = 1.0
    emb = u * flip * np.sqrt(s)  # (V, k)
    norms = np.linalg.norm(emb, axis=1)
    empty = norms < 1e-12
    if empty.all():
        raise T2MLabError("the captions give no positive co-occurrence at all; pass more (and longer) captions")
    unit = emb[~empty] / norms[~empty, None]
    mean_dir = unit.mean(axis=0)
    emb[empty] = mean_dir / max(float(np.linalg.norm(mean_dir)), 1e-12)
    norms[empty] = 1.0
    dist = np.zeros((V, dim))  # (V, E)
    dist[:, :k] = emb / np.linalg.norm(emb, axis=1, keepdims=True)
    beta = float(params.get("identity", 0.0))
    mixed = np.sqrt(1.0 - beta**2) * dist + beta * _identity_vectors(words, dim, params["seed"])
    mixed /= np.linalg.norm(mixed, axis=1, keepdims=True)
    matrix = (mixed * (GLOVE_ENTRY_RMS * np.sqrt(dim))).astype(np.float32)  # (V, E)
    meta = dict(params, svd_rank=int(k), captions=len(captions), tokens=int(sum(len(c) for c in captions)))
    return WordVectors(words, matrix, source="ppmi_svd (a stand-in for GloVe computed from the training captions)", meta=meta)


def _identity_vectors(words: Sequence[str], dim: int, seed: int) -> np.ndarray:
    """One unit vector per word, drawn from a hash of (seed, word): independent of the vocabulary order."""
    rows = np.empty((len(words), dim))
    for i, w in enumerate(words):
        word_seed = int.from_bytes(hashlib.sha256(f"{seed}\0{w}".encode()).digest()[:8], "little")
        v = np.random.default_rng(word_seed).standard_normal(dim)
        rows[i] = v / np.linalg.norm(v)
    return rows  # (V, E)


def load_vectors(
    source: str | Path = "ppmi_svd",
    *,
    train_tokens: Iterable[Sequence[str]] | None = None,
    dim: int = 300,
    seed: int = 0,
    cache_dir: str | Path | None = "auto",
) -> WordVectors:
    """One entry point for a config's ``text.vectors`` setting.

    - ``"ppmi_svd"`` (default): ``ppmi_svd_vectors(train_tokens, dim, seed=seed)``, the
      stand-in for GloVe (needs ``train_tokens``, the training captions' token lists);
    - a folder holding ``our_vab_data.npy`` + the two pickles: ``load_our_vab``;
    - a ``.txt`` file: ``load_glove_text``, restricted to the training words when
      ``train_tokens`` is given.
    """
    if str(source) == "ppmi_svd":
        if train_tokens is None:
            raise T2MLabError("the ppmi_svd word vectors are computed from the training captions; pass train_tokens")
        return ppmi_svd_vectors(train_tokens, dim=dim, seed=seed, cache_dir=cache_dir)
    path = Path(source)
    if path.is_dir() or path.is_file():
        if path.is_dir():
            vectors = load_our_vab(path)
        else:
            vocab = None
            if train_tokens is not None:
                vocab = sorted({w for c in train_tokens for w in _caption_words(c)})
            vectors = load_glove_text(path, vocab, seed=seed)
        if vectors.dim != dim:
            raise T2MLabError(f"{path} holds {vectors.dim}-d vectors but {dim} were asked for; pass dim={vectors.dim}")
        return vectors
    raise T2MLabError(
        f"word vectors {str(source)!r} are neither 'ppmi_svd', an our_vab folder nor a GloVe .txt file; fix the path"
    )
