"""The default offline tagger: surface form -> (lemma, UPOS), learned from tagged captions.

The paper tags captions with spaCy (official-t2m-code.md §6.4), whose models cannot be
downloaded here. Every HumanML3D-layout dataset, though, stores its captions already tagged
(``caption#word/UPOS ...#start#end``), so t2mlab learns a tagger from them:

- **UPOS**: a greedy left-to-right averaged perceptron (the classic recipe of Collins 2002,
  popularised for POS tagging by Honnibal's "a good POS tagger in about 200 lines"; written
  here from the idea, not from code). Features: the word, its neighbours two either side
  (punctuation included), suffixes, the two previous predicted tags, and a suffix-rule guess
  (``t2mlab.text.lexicon.rule_tag_guess``). Frequent words that almost always carry one tag
  skip the perceptron (a tag dictionary); a word seen in training chooses only among the tags
  it was seen with (a word seen fewer than ``rare_count`` times with open-class tags only may
  take any open class), so ambiguous words ("left", "back", "turn", "up") are decided from
  their context. Training scores every class and hides the identity of words seen once, so
  the context and suffix weights that decide unseen words are trained on words like them.
- **Unseen words**: function words take their tag from a closed-class list (the perceptron
  picks when a word has several, "to": ADP/PART), ``-ly`` words become ADV, an inflection
  whose rule lemma was stored as NOUN or VERB inherits that class ("knees" -> "knee"), other
  words get the perceptron's best open-class tag (NOUN, VERB, ADJ, ADV, PROPN, NUM, INTJ, X).
- **Lemmas**: the lemma seen most often for that (surface form, UPOS) in training; else suffix
  rules (``-s/-es/-ies``, ``-ing``, ``-ed``, irregular forms), preferring a known lemma.

Tokens are then written with the HumanML3D conventions (``t2mlab.text.tokenize``). The tagger
is saved and loaded as JSON (no pickle).

Training captions whose alphabetic tokens do not line up one-to-one with the stored tokens
(a tokenisation difference between t2mlab's splitter and spaCy's) are skipped and counted in
``stats["misaligned"]``.
"""

from __future__ import annotations

import difflib
import json
from collections import Counter, defaultdict
from functools import lru_cache
from pathlib import Path
from typing import Iterable

import numpy as np

from t2mlab.errors import T2MLabError
from t2mlab.io import write_text
from t2mlab.text.lexicon import CLOSED_CLASS_OPTIONS, NOT_LY_ADVERBS, lemma_candidates, rule_lemma, rule_tag_guess
from t2mlab.text.tokenize import check_caption, format_token, surface_tokens

FORMAT = "t2mlab-tagger"
VERSION = 1
OPEN_CLASS = ("NOUN", "VERB", "ADJ", "ADV", "PROPN", "NUM", "INTJ", "X")
_START, _END = "<s>", "</s>"


def _fixed_tag(token: str) -> str | None:
    """Tag of a token HumanML3D drops (not alphabetic); None for a word to be tagged."""
    if token.isalpha():
        return None
    return "NUM" if any(ch.isdigit() for ch in token) else "PUNCT"


@lru_cache(maxsize=65536)
def _guess(word: str) -> str:
    return rule_tag_guess(word)


def _features(stream: list[str], i: int, prev: str, prev2: str, *, lexical: bool = True) -> list[str]:
    """Perceptron features of token ``i`` given the two previous tags.

    ``lexical=False`` hides the word's identity (its spelling still shows through the
    suffix features): used for unseen words, and in training for words seen once, so the
    weights that decide unseen words are trained on words that look like them.
    """
    w = stream[i] if lexical else "<unk>"
    spelling = stream[i]
    w_1 = stream[i - 1] if i >= 1 else _START
    w_2 = stream[i - 2] if i >= 2 else _START
    w1 = stream[i + 1] if i + 1 < len(stream) else _END
    w2 = stream[i + 2] if i + 2 < len(stream) else _END
    return [
        "bias",
        "w=" + w,
        "s3=" + spelling[-3:],
        "s2=" + spelling[-2:],
        "s1=" + spelling[-1:],
        "p1=" + spelling[:1],
        "g=" + _guess(spelling),
        "t1=" + prev,
        "t12=" + prev2 + "|" + prev,
        "t1w=" + prev + "|" + w,
        "w-1=" + w_1,
        "w-2=" + w_2,
        "w+1=" + w1,
        "w+2=" + w2,
        "w-1w=" + w_1 + "|" + w,
        "ww+1=" + w + "|" + w1,
        "s3-1=" + w_1[-3:],
        "s3+1=" + w1[-3:],
        "g+1=" + (_guess(w1) if w1 != _END else _END),
    ]


def _as_pair(item) -> tuple[str, list[str]]:
    """Accept ``(text, tokens)`` or an object with ``.text`` and ``.tokens``."""
    if hasattr(item, "text") and hasattr(item, "tokens"):
        text, tokens = item.text, item.tokens
    else:
        try:
            text, tokens = item
        except (TypeError, ValueError):
            raise T2MLabError(
                "each training caption must be a (caption_text, ['word/UPOS', ...]) pair or a Caption; "
                f"got {type(item).__name__}"
            ) from None
    if not isinstance(text, str):
        raise T2MLabError(f"a caption text must be a string, not {type(text).__name__}; pass (text, tokens) pairs")
    tokens = list(tokens)
    for tok in tokens:
        if not isinstance(tok, str) or tok.count("/") != 1 or tok.startswith("/") or tok.endswith("/"):
            raise T2MLabError(f"token {tok!r} is not of the form word/UPOS; fix the caption line it came from")
    return text, tokens


def _align(text: str, tokens: list[str]):
    """The surface stream plus gold (stored word, UPOS) per alphabetic position, or None."""
    stream = surface_tokens(text)
    alpha = [i for i, t in enumerate(stream) if t.isalpha()]
    if len(alpha) != len(tokens):
        return None
    gold: dict[int, tuple[str, str]] = {}
    for i, tok in zip(alpha, tokens):
        word, upos = tok.split("/")
        gold[i] = (word, upos)
    return stream, gold


class Tagger:
    """Learned HumanML3D-convention tagger; build with ``Tagger.fit`` or ``Tagger.load``."""

    name = "learned"

    def __init__(
        self,
        weights: dict[str, dict[str, float]],
        classes: list[str],
        tagdict: dict[str, str],
        lemmas: dict[str, dict[str, str]],
        seen: dict[str, tuple[list[str], int]],
        known_lemmas: set[str],
        stats: dict | None = None,
        rare_count: int = 3,
    ) -> None:
        self.weights = weights
        self.classes = sorted(classes)
        self.tagdict = tagdict
        self.lemmas = lemmas
        self.seen = {w: (sorted(tags), int(n)) for w, (tags, n) in seen.items()}  # word -> (tags, count)
        self.rare_count = int(rare_count)
        self.known_lemmas = set(known_lemmas)
        self.stats = dict(stats or {})
        self._open = [c for c in self.classes if c in OPEN_CLASS] or list(self.classes)
        # lemma -> tags it was stored with (from the lemma table), for _lemma_classes
        self.lemma_tags: dict[str, set[str]] = defaultdict(set)
        for by_tag in self.lemmas.values():
            for upos, lemma in by_tag.items():
                self.lemma_tags[lemma].add(upos)

    # ------------------------------------------------------------------ prediction
    def _score(self, feats: list[str], candidates: list[str]) -> str:
        scores: dict[str, float] = defaultdict(float)
        for f in feats:
            row = self.weights.get(f)
            if row:
                for tag, wt in row.items():
                    scores[tag] += wt
        # ties broken by tag name so the result never depends on dict order
        return max(candidates, key=lambda t: (scores.get(t, 0.0), t))

    def _candidates(self, w: str) -> list[str] | str:
        """Tags the perceptron may choose for ``w`` (a str when the answer is fixed)."""
        if w in self.tagdict:
            return self.tagdict[w]
        observed = self.seen.get(w)
        if observed is None:  # unseen word: rules first
            options = CLOSED_CLASS_OPTIONS.get(w)
            if options is not None:
                return options[0] if len(options) == 1 else list(options)
            if len(w) >= 5 and w.endswith("ly") and w not in NOT_LY_ADVERBS:
                return "ADV"
            by_lemma = self._lemma_classes(w)
            if by_lemma:
                return by_lemma[0] if len(by_lemma) == 1 else by_lemma
            return self._open
        tags, count = observed
        # a word keeps to the tags it was seen with; a rarely seen open-class word may also
        # take another open class (one sighting of "crawl" as NOUN says little)
        if count < self.rare_count and all(t in OPEN_CLASS for t in tags):
            return sorted(set(tags) | set(self._open))
        return list(tags)

    def _tag_word(self, stream: list[str], i: int, prev: str, prev2: str) -> str:
        cands = self._candidates(stream[i])
        if isinstance(cands, str):
            return cands
        if len(cands) == 1:
            return cands[0]
        # words seen once had their identity hidden in training (see fit): hide it here too
        feats = _features(stream, i, prev, prev2, lexical=self.seen.get(stream[i], ((), 0))[1] > 1)
        return self._score(feats, cands)

    def _lemma_classes(self, w: str) -> list[str]:
        """NOUN and/or VERB when a suffix-rule lemma of ``w`` was stored with that tag.

        This lets an unseen inflection inherit its lemma's class ("knees" -> "knee", a NOUN).
        """
        return [
            upos for upos in ("NOUN", "VERB")
            if any(upos in self.lemma_tags.get(c, ()) for c in lemma_candidates(w, upos))
        ]

    def _lemma(self, word: str, upos: str) -> str:
        learned = self.lemmas.get(word, {}).get(upos)
        if learned is not None:
            return learned
        return rule_lemma(word, upos, self.known_lemmas)

    def tag(self, caption: str) -> list[tuple[str, str, str]]:
        """``(surface word, lemma, UPOS)`` for every alphabetic token of the caption."""
        stream = surface_tokens(check_caption(caption))
        prev, prev2 = _START, _START
        out = []
        for i, tok in enumerate(stream):
            fixed = _fixed_tag(tok)
            upos = fixed if fixed is not None else self._tag_word(stream, i, prev, prev2)
            if fixed is None:
                out.append((tok, self._lemma(tok, upos), upos))
            prev2, prev = prev, upos
        return out

    def tagged(self, caption: str) -> list[tuple[str, str]]:
        """``[(word as written, "word/UPOS"), ...]``: ``tokenize`` beside the words it came from."""
        return [(w, format_token(w, lemma, upos)) for w, lemma, upos in self.tag(caption)]

    def tokenize(self, caption: str) -> list[str]:
        """Caption -> ``["word/UPOS", ...]`` in the HumanML3D convention (may be empty)."""
        return [token for _, token in self.tagged(caption)]

    # ------------------------------------------------------------------ training
    @classmethod
    def fit(
        cls,
        captions: Iterable,
        *,
        n_iter: int = 5,
        seed: int = 0,
        tagdict_min_count: int = 10,
        tagdict_max_ambiguity: float = 0.02,
        rare_count: int = 3,
    ) -> "Tagger":
        """Learn the tagger from ``(caption_text, ["word/UPOS", ...])`` pairs (or ``Caption``s)."""
        if n_iter < 1:
            raise T2MLabError(f"n_iter must be at least 1, got {n_iter}")
        sentences = []
        n_total = n_misaligned = 0
        tag_counts: dict[str, Counter] = defaultdict(Counter)
        lemma_counts: dict[tuple[str, str], Counter] = defaultdict(Counter)
        for item in captions:
            text, tokens = _as_pair(item)
            n_total += 1
            aligned = _align(text, tokens)
            if aligned is None:
                n_misaligned += 1
                continue
            stream, gold = aligned
            for i, (word, upos) in gold.items():
                tag_counts[stream[i]][upos] += 1
                lemma_counts[(stream[i], upos)][word] += 1
            sentences.append(aligned)
        if not sentences:
            raise T2MLabError(
                "no training caption could be used (none given, or none whose words line up with its tokens); "
                "pass HumanML3D caption lines with their word/UPOS tokens"
            )
        tagdict = {}
        for word, counts in tag_counts.items():
            total = sum(counts.values())
            tag, top = max(counts.items(), key=lambda kv: (kv[1], kv[0]))
            if total >= tagdict_min_count and 1.0 - top / total <= tagdict_max_ambiguity:
                tagdict[word] = tag
        classes = sorted({t for c in tag_counts.values() for t in c})
        lemmas: dict[str, dict[str, str]] = defaultdict(dict)
        for (word, upos), counts in sorted(lemma_counts.items()):
            lemmas[word][upos] = max(counts.items(), key=lambda kv: (kv[1], kv[0]))[0]
        known_lemmas = {lem for d in lemmas.values() for lem in d.values()}

        weights: dict[str, dict[str, float]] = defaultdict(dict)
        totals: dict[tuple[str, str], float] = defaultdict(float)
        stamps: dict[tuple[str, str], int] = defaultdict(int)
        step = 0

        def update(truth: str, guess: str, feats: list[str]) -> None:
            for f in feats:
                row = weights[f]
                for tag, delta in ((truth, 1.0), (guess, -1.0)):
                    key = (f, tag)
                    w = row.get(tag, 0.0)
                    totals[key] += (step - stamps[key]) * w
                    stamps[key] = step
                    row[tag] = w + delta

        seen = {w: (sorted(c), sum(c.values())) for w, c in tag_counts.items()}
        model = cls(weights, classes, tagdict, dict(lemmas), seen, known_lemmas, rare_count=rare_count)
        rng = np.random.default_rng(seed)
        n_train_tokens = sum(len(g) for _, g in sentences)
        for _ in range(n_iter):
            for k in rng.permutation(len(sentences)):
                stream, gold = sentences[k]
                prev, prev2 = _START, _START
                for i, tok in enumerate(stream):
                    fixed = _fixed_tag(tok)
                    # training scores every class (not only the word's candidates) so the
                    # context and suffix features get trained on every word, including the
                    # unambiguous ones; they are what decides unseen words at prediction time
                    if fixed is not None:
                        guess = fixed
                    elif tok in tagdict:
                        guess = tagdict[tok]
                    else:
                        truth = gold[i][1]
                        feats = _features(stream, i, prev, prev2, lexical=seen[tok][1] > 1)
                        guess = model._score(feats, classes)
                        step += 1
                        if guess != truth:
                            update(truth, guess, feats)
                    # the history is the model's own guesses, as at prediction time, so the
                    # weights learn to live with its mistakes
                    prev2, prev = prev, guess
        averaged: dict[str, dict[str, float]] = {}
        for f, row in weights.items():
            new_row = {}
            for tag, w in row.items():
                key = (f, tag)
                total = totals[key] + (step - stamps[key]) * w
                avg = round(total / max(step, 1), 6)
                if avg != 0.0:
                    new_row[tag] = avg
            if new_row:
                averaged[f] = new_row
        stats = {
            "captions": n_total,
            "misaligned": n_misaligned,
            "train_tokens": n_train_tokens,
            "n_iter": n_iter,
            "seed": seed,
            "tagdict_words": len(tagdict),
            "features": len(averaged),
        }
        return cls(averaged, classes, tagdict, dict(lemmas), seen, known_lemmas, stats, rare_count)

    # ------------------------------------------------------------------ evaluation
    def evaluate(self, captions: Iterable) -> dict:
        """Token accuracy against stored tokens: ``{"accuracy", "correct", "tokens", "captions", "errors"}``.

        A token counts as correct when its full ``word/UPOS`` string matches; captions whose
        token count differs are compared by longest matching blocks (``difflib``).
        """
        correct = total = n_caps = 0
        errors: Counter = Counter()
        for item in captions:
            text, gold = _as_pair(item)
            pred = self.tokenize(text)
            n_caps += 1
            total += len(gold)
            if len(pred) == len(gold):
                for p, g in zip(pred, gold):
                    if p == g:
                        correct += 1
                    else:
                        errors[(g, p)] += 1
            else:
                sm = difflib.SequenceMatcher(None, pred, gold, autojunk=False)
                correct += sum(b.size for b in sm.get_matching_blocks())
                errors[("<length>", f"{len(gold)}->{len(pred)}")] += 1
        if total == 0:
            raise T2MLabError("no tokens to evaluate the tagger on; pass tagged captions")
        return {
            "accuracy": correct / total,
            "correct": correct,
            "tokens": total,
            "captions": n_caps,
            "errors": errors.most_common(20),
        }

    # ------------------------------------------------------------------ persistence
    def to_dict(self) -> dict:
        return {
            "format": FORMAT,
            "version": VERSION,
            "classes": self.classes,
            "tagdict": dict(sorted(self.tagdict.items())),
            "lemmas": {w: dict(sorted(d.items())) for w, d in sorted(self.lemmas.items())},
            "seen": {w: [tags, n] for w, (tags, n) in sorted(self.seen.items())},
            "rare_count": self.rare_count,
            "known_lemmas": sorted(self.known_lemmas),
            "weights": {f: dict(sorted(r.items())) for f, r in sorted(self.weights.items())},
            "stats": self.stats,
        }

    def save(self, path: str | Path) -> Path:
        """Write the tagger as JSON (atomically: temp file, then ``os.replace``)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        write_text(path, json.dumps(self.to_dict(), separators=(",", ":")))
        return path

    @classmethod
    def load(cls, path: str | Path, *, fix: str | None = None) -> "Tagger":
        """Read a tagger written by ``save``; ``fix`` replaces the remedy the errors name (a run
        folder's: rebuild its assets with `train`)."""
        path = Path(path)
        if not path.is_file():
            raise T2MLabError(f"tagger file {path} does not exist; {fix or 'fit one with Tagger.fit(captions).save(path)'}")
        fix = fix or "re-create it with Tagger.save"
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (json.JSONDecodeError, UnicodeDecodeError):
            raise T2MLabError(f"tagger file {path} is not valid JSON; {fix}") from None
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise T2MLabError(f"{path} is not a t2mlab tagger file; {fix}")
        if data.get("version") != VERSION:
            raise T2MLabError(f"tagger file {path} has version {data.get('version')}, expected {VERSION}; "
                              f"{fix if fix != 're-create it with Tagger.save' else 'refit it'}")
        try:
            return cls(
                {f: {t: float(w) for t, w in r.items()} for f, r in data["weights"].items()},
                list(data["classes"]),
                dict(data["tagdict"]),
                {w: dict(d) for w, d in data["lemmas"].items()},
                {w: (list(tags), int(n)) for w, (tags, n) in data["seen"].items()},
                set(data["known_lemmas"]),
                data.get("stats", {}),
                int(data["rare_count"]),
            )
        except (KeyError, AttributeError, TypeError, ValueError):
            raise T2MLabError(f"tagger file {path} is incomplete or damaged; {fix}") from None
