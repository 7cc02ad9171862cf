"""The 15-way POS one-hot matches the official POS_enumerator and VIP lists (official-t2m-code.md §6.1-6.2)."""

import numpy as np
import pytest

from t2mlab.text import POS_DIM, POS_ENUMERATOR, VIP_LISTS, motion_category, pos_index, pos_onehot
from t2mlab.text.vectors import read_data_pickle


def test_enumerator_is_the_official_order():
    assert list(POS_ENUMERATOR) == ["VERB", "NOUN", "DET", "ADP", "NUM", "AUX", "PRON", "ADJ", "ADV", "Loc_VIP",
                                    "Body_VIP", "Obj_VIP", "Act_VIP", "Desc_VIP", "OTHER"]
    assert list(POS_ENUMERATOR.values()) == list(range(15)) and POS_DIM == 15


def test_vip_lists_are_the_official_ones_with_their_quirks():
    assert list(VIP_LISTS) == ["Loc_VIP", "Body_VIP", "Obj_VIP", "Act_VIP", "Desc_VIP"]  # checking order
    assert [len(v) for v in VIP_LISTS.values()] == [12, 13, 10, 35, 12]
    assert VIP_LISTS["Act_VIP"].count("dance") == 2 and len(set(VIP_LISTS["Act_VIP"])) == 34
    assert "feet" in VIP_LISTS["Body_VIP"] and "foot" in VIP_LISTS["Body_VIP"]
    all_words = [w for v in VIP_LISTS.values() for w in set(v)]
    assert len(all_words) == len(set(all_words))  # no overlaps between categories


@pytest.mark.parametrize(
    "word, tag, index",
    [("left", "ADJ", 9), ("left", "VERB", 9), ("counterclockwise", "ADV", 9), ("foot", "NOUN", 10),
     ("ball", "NOUN", 11), ("run", "VERB", 12), ("dance", "NOUN", 12), ("slowly", "ADV", 13), ("happy", "ADJ", 13),
     ("walking", "NOUN", 1), ("person", "NOUN", 1), ("wave", "VERB", 0), ("the", "DET", 2), ("with", "ADP", 3),
     ("two", "NUM", 4), ("is", "AUX", 5), ("someone", "PRON", 6), ("heavy", "ADJ", 7), ("then", "ADV", 8)],
)
def test_category_overrides_tag_else_tag_index(word, tag, index):
    assert pos_index(word, tag) == index


@pytest.mark.parametrize("tag", ["CCONJ", "SCONJ", "PART", "PROPN", "INTJ", "PUNCT", "SYM", "X", "OTHER", "nonsense"])
def test_other_tags_map_to_other(tag):
    assert pos_index("and", tag) == 14


def test_out_of_vocabulary_word_is_other_even_for_a_motion_word():
    assert pos_index("left", "ADJ", in_vocab=False) == 14
    assert pos_index("person", "NOUN", in_vocab=False) == 14


def test_onehot_has_a_single_one_at_the_index():
    v = pos_onehot("kick", "VERB")
    assert v.shape == (15,) and v.dtype == np.float32 and v.sum() == 1.0 and v[12] == 1.0


def test_only_feet_of_the_vip_words_is_missing_from_the_official_vocabulary(official_vocab_fixture):
    vocab = set(read_data_pickle(official_vocab_fixture / "our_vab_words.pkl"))
    missing = {w for words in VIP_LISTS.values() for w in words if w not in vocab}
    assert missing == {"feet"}  # so the 'feet' entry never fires (official quirk)
    assert motion_category("feet") == "Body_VIP"
