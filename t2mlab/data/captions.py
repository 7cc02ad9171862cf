"""HumanML3D caption lines: ``caption#word/POS word/POS ...#start#end``.

Every ``texts/<id>.txt`` file of HumanML3D (and KIT-ML in the T2M release) holds one
annotation per line. The fields are the raw caption, the spaCy tokens written as
``word/UPOS`` (non-alphabetic tokens dropped, nouns and verbs lemmatised; HumanML3D
``text_process.py``), and the start and end of the described part of the motion in
seconds. ``0.0#0.0`` means "the whole motion"; anything else names a sub-clip that the
official ``Text2MotionDataset`` cuts out at 20 fps (see ``t2mlab.data.items``).

Official-code facts kept here (official-t2m-code.md §6.3-6.4, §8 item 14):

- the line is ``strip()``-ed and split on ``#``; the tokens field is split on single spaces;
- a NaN start or end is read as 0 (``0.0 if np.isnan(tag) else tag``);
- the word vectoriser later does ``word, pos = token.split('/')``, so a token without
  exactly one ``/`` would crash training: it is rejected here, at the boundary. An unknown
  POS tag does not crash (it maps to OTHER), so it is accepted here and flagged by
  ``t2mlab.data.check``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from t2mlab.errors import T2MLabError

# The Universal POS tags spaCy writes (``token.pos_``); HumanML3D tokens carry one of them.
UPOS_TAGS = frozenset(
    "ADJ ADP ADV AUX CCONJ DET INTJ NOUN NUM PART PRON PROPN PUNCT SCONJ SYM VERB X SPACE".split()
)


@dataclass(frozen=True)
class Caption:
    """One annotation of a motion.

    ``tokens`` are ``"word/UPOS"`` strings, e.g. ``("a/DET", "man/NOUN", "walk/VERB")``.
    ``start`` and ``end`` are seconds; both 0.0 means the caption describes the whole motion.
    """

    text: str
    tokens: tuple[str, ...]
    start: float = 0.0
    end: float = 0.0

    def __post_init__(self):
        # accept lists and ints from callers; store the canonical tuple/float form
        object.__setattr__(self, "tokens", tuple(self.tokens))
        object.__setattr__(self, "start", float(self.start))
        object.__setattr__(self, "end", float(self.end))

    @property
    def is_whole(self) -> bool:
        """True for ``0#0`` captions, which describe the whole motion (official rule)."""
        return self.start == 0.0 and self.end == 0.0

    @property
    def words(self) -> tuple[str, ...]:
        return tuple(t.split("/")[0] for t in self.tokens)

    @property
    def tags(self) -> tuple[str, ...]:
        return tuple(t.split("/")[1] for t in self.tokens)


def _parse_time(field: str, what: str) -> float:
    try:
        value = float(field)
    except ValueError:
        raise T2MLabError(f"the {what} field {field!r} is not a number; write seconds such as 0.0 or 2.5") from None
    if math.isnan(value):
        return 0.0  # official: ``0.0 if np.isnan(f_tag) else f_tag``
    if math.isinf(value) or value < 0:
        raise T2MLabError(f"the {what} time {field!r} must be a finite number of seconds >= 0")
    return value


def _check_token(token: str) -> None:
    parts = token.split("/")
    if len(parts) != 2 or not parts[0] or not parts[1]:
        raise T2MLabError(
            f"token {token!r} is not of the form word/POS (exactly one '/', both sides non-empty); "
            "re-tag the caption, e.g. with t2mlab's tagger"
        )


def parse_caption_line(line: str) -> Caption:
    """Parse one ``caption#tokens#start#end`` line (leading/trailing whitespace ignored).

    Raises ``T2MLabError`` for fewer than 4 ``#`` fields, a token that is not ``word/POS``, or
    a start/end that is not a number >= 0 (NaN is read as 0, as official). Fields after the
    fourth are ignored, as the official loader ignores them (``data check`` warns about them).
    """
    fields = line.strip().split("#")
    if len(fields) < 4:
        raise T2MLabError(
            f"caption line has {len(fields)} '#'-separated fields, expected 4 "
            "(caption#word/POS ...#start#end); restore the missing fields"
        )
    text, token_field, start_field, end_field = fields[:4]
    tokens = tuple(token_field.split(" ")) if token_field else ()
    for token in tokens:
        _check_token(token)
    return Caption(text, tokens, _parse_time(start_field, "start"), _parse_time(end_field, "end"))


def format_caption_line(caption: Caption) -> str:
    """Write a caption as one line (no newline); the exact inverse of ``parse_caption_line``.

    Times are written with Python's shortest float repr (``0.0``, ``2.5``), as HumanML3D does.
    """
    if "#" in caption.text or "\n" in caption.text or "\r" in caption.text:
        raise T2MLabError(f"caption {caption.text!r} contains '#' or a line break, which the line format cannot hold")
    if caption.text != caption.text.strip():
        raise T2MLabError(f"caption {caption.text!r} has leading/trailing whitespace, which readers strip; strip it first")
    for token in caption.tokens:
        if " " in token or "#" in token:
            raise T2MLabError(f"token {token!r} contains a space or '#'; tokens must be single word/POS items")
        _check_token(token)
    for what, t in (("start", caption.start), ("end", caption.end)):
        if not (math.isfinite(t) and t >= 0):
            raise T2MLabError(f"caption {what} time {t!r} must be a finite number of seconds >= 0")
    return f"{caption.text}#{' '.join(caption.tokens)}#{float(caption.start)!r}#{float(caption.end)!r}"


def read_texts(path: str | Path) -> list[Caption]:
    """Read every caption of a ``texts/<id>.txt`` file; blank lines are skipped.

    A malformed line raises ``T2MLabError`` naming the file and the 1-based line number.
    """
    path = Path(path)
    try:
        content = path.read_text(encoding="utf-8-sig")  # a byte-order mark (Windows editors) is not text
    except FileNotFoundError:
        raise T2MLabError(f"caption file {path} does not exist; every motion needs texts/<id>.txt") from None
    except UnicodeDecodeError:
        raise T2MLabError(f"caption file {path} is not UTF-8 text; re-save it as UTF-8") from None
    except OSError as exc:
        raise T2MLabError(f"caption file {path} cannot be read ({exc.strerror}); check its permissions") from None
    captions = []
    for number, line in enumerate(content.splitlines(), start=1):
        if not line.strip():
            continue
        try:
            captions.append(parse_caption_line(line))
        except T2MLabError as exc:
            raise T2MLabError(f"{path}, line {number}: {exc}") from None
    return captions


def format_texts(captions: list[Caption]) -> str:
    """The content of a ``texts/<id>.txt`` file: one line per caption, each ending in a newline."""
    return "".join(format_caption_line(c) + "\n" for c in captions)
