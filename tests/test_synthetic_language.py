"""Captions of the procedural corpus: HumanML3D token conventions, variety, and consistent tags."""

from collections import Counter, defaultdict

import numpy as np
import pytest

from t2mlab.data.captions import UPOS_TAGS, format_caption_line, parse_caption_line
from t2mlab.data.synthetic.config import SynthConfig
from t2mlab.data.synthetic.language import inflect, make_caption, make_captions, mirror_caption_obj
from t2mlab.data.synthetic.motion import sample_plan
from t2mlab.data.synthetic.primitives import Action


@pytest.fixture(scope="module")
def captions():
    rng = np.random.default_rng(11)
    cfg = SynthConfig()
    out = []
    for _ in range(500):
        acts = sample_plan(rng, cfg)
        out.append((acts, make_captions(acts, rng, n=3)))
    return out


def test_tokens_follow_the_humanml3d_conventions(captions):
    for _, caps in captions:
        for c in caps:
            assert parse_caption_line(format_caption_line(c)) == c  # survives the line format
            for tok in c.tokens:
                word, pos = tok.split("/")
                assert word.isalpha() and word == word.lower(), tok  # non-alphabetic tokens dropped
                assert pos in UPOS_TAGS, tok
                if pos == "VERB":
                    assert not word.endswith(("ing", "ed")) or word in ("swing", "spring", "fling", "proceed"), tok
                if pos in ("NOUN", "VERB"):
                    assert word not in ("walks", "hands", "feet", "steps", "arms", "legs", "times", "ran", "sat"), tok


def test_nouns_and_verbs_are_lemmatised_except_left():
    rng = np.random.default_rng(0)
    seen = Counter()
    for _ in range(200):
        c = make_caption([Action("walk", direction="forward", reps=4), Action("wave", side="left", reps=3)], rng)
        seen.update(c.tokens)
    assert seen["walk/VERB"] > 0 and not any(t.startswith(("walks/", "walked/", "walking/")) for t in seen)
    assert any(t.startswith("left/") for t in seen)  # "left" is kept as is


def test_captions_have_5_to_30_words_and_300_distinct_words(captions):
    lengths = [len(c.tokens) for _, caps in captions for c in caps]
    assert min(lengths) >= 5 and max(lengths) <= 30
    vocab = {t.split("/")[0] for _, caps in captions for c in caps for t in c.tokens}
    assert len(vocab) >= 300, len(vocab)


def test_three_different_captions_per_motion(captions):
    for _, caps in captions:
        assert len(caps) == 3 and len({c.text for c in caps}) == 3


def test_captions_use_varied_subjects_and_ordering_words(captions):
    texts = " ".join(c.text.lower() for _, caps in captions for c in caps)
    for phrase in ("a person", "someone", "the man", "a woman", "the figure", " then ", "after that", " before ",
                   " while ", "finally", "slowly", "quickly", "twice", "clockwise"):
        assert phrase in texts, phrase


def test_a_word_in_the_same_context_always_gets_the_same_tag(captions):
    """The tags are learnable: (previous word, word, next word) determines the tag."""
    ctx = defaultdict(set)
    for _, caps in captions:
        for c in caps:
            words, tags = c.words, c.tags
            for i, (w, t) in enumerate(zip(words, tags)):
                prev = words[i - 1] if i else "<s>"
                nxt = words[i + 1] if i + 1 < len(words) else "</s>"
                ctx[(prev, w, nxt)].add(t)
    clashes = {k: v for k, v in ctx.items() if len(v) > 1}
    assert not clashes, list(clashes.items())[:5]


def test_left_and_right_are_tagged_alike_so_mirrors_stay_consistent(captions):
    by_tag = {"left": Counter(), "right": Counter()}
    for _, caps in captions:
        for c in caps:
            for w, t in zip(c.words, c.tags):
                if w in by_tag:
                    by_tag[w][t] += 1
    assert set(by_tag["left"]) == set(by_tag["right"]) == {"ADJ", "ADV", "NOUN"}


def test_mirrored_caption_swaps_sides_in_text_and_tokens():
    rng = np.random.default_rng(3)
    for _ in range(30):
        c = make_caption([Action("kick", side="left", reps=1), Action("circle", direction="clockwise", angle=360)], rng,
                         specificity=1.0, vague_rate=0.0)
        m = mirror_caption_obj(c)
        assert "left" not in m.words and "clockwise" not in m.words
        assert [t.split("/")[1] for t in m.tokens] == [t.split("/")[1] for t in c.tokens]
        assert ("right" in m.words) == ("left" in c.words)


def test_fully_specific_captions_name_the_side_and_direction():
    rng = np.random.default_rng(5)
    for _ in range(40):
        c = make_caption([Action("wave", side="left", reps=3)], rng, specificity=1.0, vague_rate=0.0)
        assert "left" in c.words and "right" not in c.words, c.text
        c = make_caption([Action("walk", direction="backward", reps=4)], rng, specificity=1.0, vague_rate=0.0)
        assert {"backward", "backwards", "back"} & set(c.words), c.text


def test_lower_specificity_gives_vaguer_captions():
    def named_sides(p):
        rng = np.random.default_rng(9)
        caps = [make_caption([Action("kick", side="left", reps=2)], rng, specificity=p, vague_rate=0.0) for _ in range(200)]
        return np.mean(["left" in c.words for c in caps])

    assert named_sides(1.0) > named_sides(0.3) + 0.3


def test_verb_inflection():
    assert [inflect("run", f) for f in ("pres", "past", "ger")] == ["runs", "ran", "running"]
    assert [inflect("dance", f) for f in ("pres", "past", "ger")] == ["dances", "danced", "dancing"]
    assert inflect("touch", "pres") == "touches" and inflect("hurry", "pres") == "hurries"


def test_every_caption_word_is_in_the_official_t2m_vocabulary(captions, official_vocab_fixture):
    """So pretrained T2M word vectors (our_vab, 4199 words) cover the corpus: no 'unk' tokens."""
    import pickle

    class _NoGlobals(pickle.Unpickler):
        def find_class(self, module, name):  # the file holds only a list of str
            raise pickle.UnpicklingError(f"refusing {module}.{name}")

    with open(official_vocab_fixture / "our_vab_words.pkl", "rb") as f:
        vocab = set(_NoGlobals(f).load())
    words = {w for _, caps in captions for c in caps for w in c.words}
    assert not sorted(words - vocab)
