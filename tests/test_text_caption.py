"""Caption -> (word_emb, pos_onehot, cap_len) exactly as the official dataset (official-t2m-code.md §6.3)."""

import warnings

import numpy as np
import pytest
import torch

from t2mlab.errors import T2MLabError
from t2mlab.text import (
    Tagger,
    WordVectors,
    collate_captions,
    describe_tokens,
    describe_unknown,
    encode_caption,
    encode_text,
    frame_tokens,
)

WORDS = ["sos", "eos", "unk", "a", "man", "walk", "forward", "left", "leg", "kick", "the", "and", "slowly"]


@pytest.fixture(scope="module")
def vectors():
    # row i is filled with the value i, so each output row names the word it came from
    matrix = np.repeat(np.arange(len(WORDS), dtype=np.float32)[:, None], 6, axis=1)
    return WordVectors(WORDS, matrix)


def _rows(word_emb):
    return word_emb[:, 0].astype(int).tolist()


@pytest.fixture(scope="module")
def tagger():
    return Tagger.fit([
        ("a man walks forward.", ["a/DET", "man/NOUN", "walk/VERB", "forward/ADV"]),
        ("the man kicks with his left leg.", ["the/DET", "man/NOUN", "kick/VERB", "with/ADP", "his/DET", "left/ADJ",
                                               "leg/NOUN"]),
        ("a man walks slowly and kicks.", ["a/DET", "man/NOUN", "walk/VERB", "slowly/ADV", "and/CCONJ", "kick/VERB"]),
    ])


def test_short_caption_is_framed_and_padded_with_unk(vectors):
    tokens = ["a/DET", "man/NOUN", "walk/VERB", "forward/ADV"]
    word_emb, pos_onehot, cap_len = encode_caption(tokens, vectors)
    assert word_emb.shape == (22, 6) and pos_onehot.shape == (22, 15) and cap_len == 6
    assert word_emb.dtype == np.float32 and pos_onehot.dtype == np.float32
    assert _rows(word_emb) == [0, 3, 4, 5, 6, 1] + [2] * 16  # sos ... eos, then unk rows (not zeros)
    assert pos_onehot.argmax(1).tolist() == [14, 2, 1, 12, 9, 14] + [14] * 16
    assert (pos_onehot.sum(1) == 1).all()


@pytest.mark.parametrize("n, cap_len", [(1, 3), (18, 20), (19, 21), (20, 22), (21, 22), (35, 22)])
def test_cap_len_and_cropping_follow_the_official_rule(vectors, n, cap_len):
    tokens = [f"{WORDS[3 + i % 10]}/NOUN" for i in range(n)]
    word_emb, _, got = encode_caption(tokens, vectors)
    assert got == cap_len and word_emb.shape[0] == 22
    rows = _rows(word_emb)
    assert rows[0] == 0 and rows[cap_len - 1] == 1  # sos first, eos last
    kept = min(n, 20)
    assert rows[1 : kept + 1] == [3 + i % 10 for i in range(kept)]  # the first 20 tokens
    assert rows[cap_len:] == [2] * (22 - cap_len)


def test_frame_tokens_matches_official_strings():
    framed, cap_len = frame_tokens(["a/DET", "man/NOUN"])
    assert framed == ["sos/OTHER", "a/DET", "man/NOUN", "eos/OTHER"] + ["unk/OTHER"] * 18 and cap_len == 4
    framed, cap_len = frame_tokens([f"w{i}/NOUN" for i in range(20)])
    assert framed[0] == "sos/OTHER" and framed[-1] == "eos/OTHER" and len(framed) == 22 and cap_len == 22


def test_unknown_word_gets_unk_vector_and_other_whatever_its_tag(vectors):
    word_emb, pos_onehot, _ = encode_caption(["zebra/NOUN", "right/ADJ"], vectors)
    assert _rows(word_emb)[1:3] == [2, 2]
    assert pos_onehot[1].argmax() == 14 and pos_onehot[2].argmax() == 14  # 'right' is Loc_VIP, but OOV


def test_without_pos_tags_the_onehot_is_all_zero(vectors):
    tokens = ["a/DET", "man/NOUN", "kick/VERB"]
    with_pos = encode_caption(tokens, vectors)
    without = encode_caption(tokens, vectors, pos_tags=False)
    assert not without[1].any()
    np.testing.assert_array_equal(without[0], with_pos[0])
    assert without[2] == with_pos[2]


@pytest.mark.parametrize(
    "tokens, message",
    [([], "no usable token"), (["a/b/c"], "word/POS"), (["walk"], "word/POS"), (["/NOUN"], "empty word"),
     ("a/DET man/NOUN", "list of word/POS")],
)
def test_bad_tokens_are_clear_errors(vectors, tokens, message):
    with pytest.raises(T2MLabError, match=message):
        encode_caption(tokens, vectors)


def test_vectors_without_specials_are_refused():
    wv = WordVectors(["a", "man"], np.zeros((2, 3), np.float32))
    with pytest.raises(T2MLabError, match="lack sos, eos, unk"):
        encode_caption(["a/DET"], wv)


def test_encode_text_tokenises_and_reports_unknown_words(tagger, vectors):
    enc = encode_text("A man walks forward and waves happily!", tagger, vectors)
    assert enc.tokens[:4] == ["a/DET", "man/NOUN", "walk/VERB", "forward/ADV"]
    assert enc.unknown_words == ["wave", "happily"] and enc.cap_len == len(enc.tokens) + 2
    assert enc.unknown_as_written == ["waves", "happily"]  # what the user wrote, beside the lemma looked up
    word_emb, pos_onehot, cap_len = enc  # unpacks like encode_caption
    np.testing.assert_array_equal(word_emb, encode_caption(enc.tokens, vectors)[0])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        encode_text("a man walks and waves", tagger, vectors, warn_unknown=True)
    assert any("waves (vocabulary form 'wave')" in str(w.message) for w in caught)


def test_describe_unknown_names_each_word_once_as_written():
    assert describe_unknown(["wave", "zzqx", "wave"], ["waves", "zzqx", "waves"]) == \
        "waves (vocabulary form 'wave'), zzqx"
    assert describe_unknown(["zzqx"]) == "zzqx"


def test_a_tagger_with_only_tokenize_still_reports_unknown_words(vectors):
    class Plain:  # the CaptionTagger protocol's minimum: no tagged()
        name = "plain"

        def tokenize(self, caption):
            return ["a/DET", "man/NOUN", "zorble/VERB"]

    enc = encode_text("a man zorbles", Plain(), vectors)
    assert enc.unknown_words == ["zorble"] and enc.unknown_as_written == ["zorble"]


def test_encode_text_reports_words_the_alphabetic_filter_drops(tagger, vectors):
    enc = encode_text("a person walks_forward 3 times, then x2 again", tagger, vectors)
    # "3" is dropped too (it changes the meaning, so it is listed: write "three"); "," is not a word
    assert enc.dropped_words == ["walks_forward", "3", "x2"]
    assert not any("walks" in t for t in enc.tokens)
    assert encode_text("a man's T-pose", tagger, vectors).dropped_words == []  # "'s" is a clitic
    assert encode_text("he doesn't walk", tagger, vectors).dropped_words == []  # and so is "n't"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        encode_text("a person walks_forward", tagger, vectors, warn_unknown=True)
    assert any("walks_forward" in str(w.message) for w in caught)


@pytest.mark.parametrize("text", ["", "   ", "\n\t", "123 456", "!!! ... ,", "--"])
def test_encode_text_refuses_captions_without_words(tagger, vectors, text):
    with pytest.raises(T2MLabError, match="empty|no usable word"):
        encode_text(text, tagger, vectors)


def test_collate_sorts_by_cap_len_descending_and_returns_the_order(vectors):
    caps = [["a/DET"], ["a/DET", "man/NOUN", "walk/VERB"], ["man/NOUN"], ["a/DET", "man/NOUN"]]
    items = [encode_caption(c, vectors) for c in caps]
    word_emb, pos_onehot, cap_len, order = collate_captions(items)
    assert word_emb.shape == (4, 22, 6) and pos_onehot.shape == (4, 22, 15)
    assert cap_len.tolist() == [5, 4, 3, 3] and order.tolist() == [1, 3, 0, 2]  # ties keep input order
    for b, src in enumerate(order):
        np.testing.assert_array_equal(word_emb[b], items[src][0])
    t_emb, t_pos, t_len, t_order = collate_captions(items, to_torch=True)
    assert isinstance(t_emb, torch.Tensor) and t_emb.dtype == torch.float32 and t_len.dtype == torch.int64
    assert torch.equal(t_emb, torch.from_numpy(word_emb)) and t_order.tolist() == order.tolist()


def test_collate_refuses_empty_or_mixed_batches(vectors):
    with pytest.raises(T2MLabError, match="empty batch"):
        collate_captions([])
    a = encode_caption(["a/DET"], vectors)
    b = (np.zeros((22, 7), np.float32), a[1], 3)
    with pytest.raises(T2MLabError, match="share the word-vector size"):
        collate_captions([a, b])


def test_describe_tokens_names_each_row_the_encoder_sees(vectors):
    rows = describe_tokens(["a/DET", "left/ADJ", "zebra/NOUN"], vectors)
    assert [r["pos_slot"] for r in rows[:5]] == ["OTHER", "DET", "Loc_VIP", "OTHER", "OTHER"]
    assert [r["used"] for r in rows].count(True) == 5 and len(rows) == 22
    assert rows[3]["in_vocab"] is False and rows[3]["row"] == 2


def test_wrong_types_are_one_clear_error():
    import numpy as np

    from t2mlab.data import HumanML3DFolder
    from t2mlab.eval.stats import ci95
    from t2mlab.text.caption import frame_tokens

    with pytest.raises(T2MLabError, match="a dataset folder is a path"):
        HumanML3DFolder(None)
    for bad in ("5", 0, True, 2.5):
        with pytest.raises(T2MLabError, match="max_text_len must be a whole number of tokens"):
            frame_tokens(["a/DET"], bad)
    assert frame_tokens(["a/DET"], np.int64(3))[1] == 3  # numpy integers are fine
    with pytest.raises(T2MLabError, match="ci95 needs numbers"):
        ci95(["a"])
