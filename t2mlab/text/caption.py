"""Caption -> the text encoder's inputs: word vectors, POS one-hots and the caption length.

Official ``Text2MotionDataset.__getitem__`` and ``WordVectorizer.__getitem__``
(official-t2m-code.md §6.3), kept exactly:

- fewer than ``max_text_len`` (20) tokens: ``['sos/OTHER'] + tokens + ['eos/OTHER']``,
  ``cap_len = n + 2``, then padded with ``'unk/OTHER'`` up to 22 rows;
- 20 tokens or more: the first 20, framed by sos/eos, ``cap_len = 22``;
- each row is the word's vector (``unk``'s for an unknown word) and its 15-way POS one-hot
  (motion-word category over tag; OTHER for an unknown word, its tag discarded);
- padding rows hold the ``unk`` vector, not zeros: the BiGRU is packed with ``cap_len`` so
  they are never read. ``cap_len`` counts sos and eos.

The w/o PoS ablation (``text.pos_tags=false`` in the config) is made in the model: the
generator's text encoder is built without a POS embedding (``TextEncoderBiGRU(use_pos=False)``)
and ignores the one-hot the datasets still pass, so no POS information reaches it (the length
estimator and the evaluator keep their POS tags). ``encode_caption(..., pos_tags=False)``
instead returns an all-zero one-hot, for feeding a model that does have the embedding: it
then adds only its bias, the same for every word, which carries no POS information either
(architecture.md "w/o PoS").

``collate_captions`` sorts a batch by ``cap_len``, longest first, as the official
``collate_fn`` does (packed GRUs want that order), and returns the permutation.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from t2mlab.errors import T2MLabError, warn
from t2mlab.text.pos import POS_DIM, pos_index
from t2mlab.text.tokenize import check_caption, surface_tokens, tagged_tokens
from t2mlab.text.vectors import WordVectors

MAX_TEXT_LEN = 20  # official max_text_len: tokens kept before sos/eos are added


def _split_token(token: object) -> tuple[str, str]:
    if not isinstance(token, str) or token.count("/") != 1:
        raise T2MLabError(f"token {token!r} is not of the form word/POS; tokenise captions with a t2mlab tagger")
    word, tag = token.split("/")
    if not word or not tag:
        raise T2MLabError(f"token {token!r} has an empty word or tag; write tokens as word/POS")
    return word, tag


def frame_tokens(tokens: Sequence[str], max_text_len: int = MAX_TEXT_LEN) -> tuple[list[str], int]:
    """Add sos/eos, crop to ``max_text_len`` tokens and pad with unk: (L = max_text_len + 2 tokens, cap_len)."""
    if isinstance(max_text_len, bool) or not isinstance(max_text_len, numbers.Integral) or max_text_len < 1:
        raise T2MLabError(f"max_text_len must be a whole number of tokens >= 1 (official 20), got {max_text_len!r}")
    max_text_len = int(max_text_len)
    tokens = list(tokens)
    if len(tokens) < max_text_len:
        framed = ["sos/OTHER"] + tokens + ["eos/OTHER"]
        cap_len = len(framed)
        framed += ["unk/OTHER"] * (max_text_len + 2 - cap_len)
    else:
        framed = ["sos/OTHER"] + tokens[:max_text_len] + ["eos/OTHER"]
        cap_len = len(framed)
    return framed, cap_len


def encode_caption(
    tokens: Sequence[str],
    vectors: WordVectors,
    *,
    max_text_len: int = MAX_TEXT_LEN,
    pos_tags: bool = True,
) -> tuple[np.ndarray, np.ndarray, int]:
    """``word/POS`` tokens -> ``(word_emb, pos_onehot, cap_len)`` exactly as the official dataset.

    Shapes: returns word_emb (L, E) float32 and pos_onehot (L, P) float32 with
    L = max_text_len + 2 = 22, P = 15, and ``cap_len`` (int, 3..22, sos and eos included).
    """
    if isinstance(tokens, str):
        raise T2MLabError("encode_caption takes a list of word/POS tokens; for free text use encode_text(text, tagger, vectors)")
    if max_text_len < 1:
        raise T2MLabError(f"max_text_len must be at least 1, got {max_text_len}")
    parsed = [_split_token(t) for t in tokens]
    if not parsed:
        raise T2MLabError("the caption has no usable token; give at least one word/POS token")
    vectors.require_specials()
    framed, cap_len = frame_tokens([f"{w}/{t}" for w, t in parsed], max_text_len)
    L = len(framed)
    word_emb = np.empty((L, vectors.dim), dtype=np.float32)  # (L, E)
    pos_onehot = np.zeros((L, POS_DIM), dtype=np.float32)  # (L, P)
    unk_row = vectors.index["unk"]
    for i, tok in enumerate(framed):
        word, tag = tok.split("/")
        row = vectors.index.get(word)
        in_vocab = row is not None
        word_emb[i] = vectors.matrix[row if in_vocab else unk_row]
        if pos_tags:
            pos_onehot[i, pos_index(word, tag, in_vocab=in_vocab)] = 1.0
    return word_emb, pos_onehot, cap_len


@dataclass
class EncodedText:
    """A free-text caption ready for the text encoder, with what became of its words.

    Shapes: word_emb (L, E), pos_onehot (L, P).
    """

    word_emb: np.ndarray
    pos_onehot: np.ndarray
    cap_len: int
    tokens: list[str]
    # the vocabulary forms looked up and not found (NOUN/VERB as lemmas: "wave" for "waves")
    unknown_words: list[str] = field(default_factory=list)
    cropped: bool = False
    # words and numbers that the HumanML3D token filter drops because they are not purely
    # alphabetic ("walks_forward", "3rd", "x2", "3"); punctuation alone is not listed
    dropped_words: list[str] = field(default_factory=list)
    # ``unknown_words`` as the caption wrote them ("waves"), in the same order
    unknown_as_written: list[str] = field(default_factory=list)

    def __iter__(self):
        # so that ``word_emb, pos_onehot, cap_len = encode_text(...)`` works like encode_caption
        return iter((self.word_emb, self.pos_onehot, self.cap_len))


def describe_unknown(unknown_words: Sequence[str], as_written: Sequence[str] | None = None) -> str:
    """Name unknown words for a message, each once, as written, with the form looked up where it
    differs (the vocabulary holds nouns and verbs as lemmas): ``waves (vocabulary form 'wave'), zzqx``."""
    written = list(as_written) if as_written is not None and len(as_written) == len(unknown_words) \
        else list(unknown_words)
    seen, parts = set(), []
    for key, word in zip(unknown_words, written):
        if (key, word) in seen:
            continue
        seen.add((key, word))
        parts.append(word if word == key else f"{word} (vocabulary form {key!r})")
    return ", ".join(parts)


#: what to do about ``EncodedText.dropped_words``
DROPPED_FIX = "write numbers in words ('three') and joined words as separate plain words"


def encode_text(
    text: str,
    tagger,
    vectors: WordVectors,
    *,
    max_text_len: int = MAX_TEXT_LEN,
    pos_tags: bool = True,
    warn_unknown: bool = False,
) -> EncodedText:
    """Free text -> ``EncodedText``: tokenise with ``tagger``, then ``encode_caption``.

    Raises ``T2MLabError`` for an empty or whitespace-only caption, or one with no
    alphabetic word. Words missing from ``vectors`` map to ``unk`` (official) and are listed
    in ``unknown_words``; words and numbers the token filter drops are listed in
    ``dropped_words`` (both warned about with ``warn_unknown=True``).
    """
    check_caption(text)
    pairs = tagged_tokens(tagger, text)  # [(word as written, "word/UPOS"), ...]
    tokens = [token for _, token in pairs]
    # words and numbers the filter drops ("walks_forward", "x2", "3"): listed, since they change the
    # meaning; punctuation is not, nor are "'s", "n't"-style clitics (the filter's own business)
    dropped = [t for t in surface_tokens(text) if not t.isalpha() and any(c.isalnum() for c in t)
               and "'" not in t]
    if not tokens:
        raise T2MLabError(
            f"the caption {text!r} has no usable word (digits, punctuation and words joined by '_' or "
            f"digits are dropped); write it in plain words"
        )
    missing = [(w, t.split("/")[0]) for w, t in pairs if t.split("/")[0] not in vectors]
    unknown, written = [k for _, k in missing], [w for w, _ in missing]
    if unknown and warn_unknown:
        warn(f"words not in the vocabulary, encoded as 'unk': {describe_unknown(unknown, written)}")
    if dropped and warn_unknown:
        warn(f"words dropped because they are not purely alphabetic (as in HumanML3D): {', '.join(dropped)}; "
             f"{DROPPED_FIX}")
    word_emb, pos_onehot, cap_len = encode_caption(tokens, vectors, max_text_len=max_text_len, pos_tags=pos_tags)
    return EncodedText(word_emb, pos_onehot, cap_len, tokens, unknown, cropped=len(tokens) > max_text_len,
                       dropped_words=dropped, unknown_as_written=written)


def collate_captions(items: Sequence, *, to_torch: bool = False):
    """Stack encoded captions into a batch sorted by ``cap_len`` (longest first, official order).

    ``items`` are ``(word_emb, pos_onehot, cap_len)`` triples (or ``EncodedText``). Returns
    ``(word_emb, pos_onehot, cap_len, order)`` where ``order[b]`` is the input position of
    batch row ``b`` (apply it to the motions of the same batch). Equal lengths keep their input
    order (a stable sort, like Python's ``sort(reverse=True)`` in the official collate_fn).
    Captions of different L are padded with zero rows at the end, which packing never reads.

    Shapes: returns word_emb (B, L, E), pos_onehot (B, L, P), cap_len (B,) int64, order (B,).
    """
    if len(items) == 0:
        raise T2MLabError("collate_captions got an empty batch; pass at least one encoded caption")
    triples = [tuple(it)[:3] for it in items]
    embs = [np.asarray(t[0], dtype=np.float32) for t in triples]
    ohs = [np.asarray(t[1], dtype=np.float32) for t in triples]
    lens = np.array([int(t[2]) for t in triples], dtype=np.int64)
    E, P = embs[0].shape[1], ohs[0].shape[1]
    for e, o, n in zip(embs, ohs, lens):
        if e.ndim != 2 or o.ndim != 2 or e.shape[1] != E or o.shape[1] != P or e.shape[0] != o.shape[0]:
            raise T2MLabError("captions in one batch must share the word-vector size E and POS size P; encode them alike")
        if not 1 <= n <= e.shape[0]:
            raise T2MLabError(f"cap_len {n} does not fit a caption of {e.shape[0]} rows; use encode_caption's output")
    L = max(e.shape[0] for e in embs)
    B = len(triples)
    order = np.argsort(-lens, kind="stable")  # (B,)
    word_emb = np.zeros((B, L, E), dtype=np.float32)  # (B, L, E)
    pos_onehot = np.zeros((B, L, P), dtype=np.float32)  # (B, L, P)
    for b, src in enumerate(order):
        word_emb[b, : embs[src].shape[0]] = embs[src]
        pos_onehot[b, : ohs[src].shape[0]] = ohs[src]
    cap_len = lens[order]
    if to_torch:
        import torch

        return (torch.from_numpy(word_emb), torch.from_numpy(pos_onehot), torch.from_numpy(cap_len),
                torch.from_numpy(order.astype(np.int64)))
    return word_emb, pos_onehot, cap_len, order


def describe_tokens(tokens: Sequence[str], vectors: WordVectors, *, max_text_len: int = MAX_TEXT_LEN) -> list[dict]:
    """One row per framed token (sos ... eos, padding) saying what the text encoder receives.

    For notebooks: ``{"position", "token", "word", "in_vocab", "row", "pos_slot", "used"}``,
    where ``pos_slot`` is the POS one-hot's name (e.g. ``Loc_VIP``) and ``used`` is False for
    padding rows beyond ``cap_len``.
    """
    from t2mlab.text.pos import pos_category

    framed, cap_len = frame_tokens([f"{w}/{t}" for w, t in (_split_token(x) for x in tokens)], max_text_len)
    out = []
    for i, tok in enumerate(framed):
        word, tag = tok.split("/")
        in_vocab = word in vectors
        out.append({
            "position": i,
            "token": tok,
            "word": word,
            "in_vocab": in_vocab,
            "row": vectors.index.get(word, vectors.index.get("unk")),
            "pos_slot": pos_category(word, tag, in_vocab=in_vocab),
            "used": i < cap_len,
        })
    return out
