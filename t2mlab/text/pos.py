"""The 15-way part-of-speech one-hot with the five motion-word categories (paper §3.1).

The paper adds a POS embedding to each word vector and singles out motion-relevant words:
direction, body part, object, action and descriptor. The official code (``utils/
word_vectorizer.py``: ``POS_enumerator`` and ``VIP_dict``; official-t2m-code.md §6.1-6.3)
implements this as a 15-way one-hot:

- indices 0-8 for the UPOS tags VERB NOUN DET ADP NUM AUX PRON ADJ ADV;
- 9-13 for the categories Loc_VIP (direction), Body_VIP, Obj_VIP, Act_VIP, Desc_VIP;
- 14 for OTHER: every other tag (CCONJ, SCONJ, PART, PROPN, PUNCT, ...), sos, eos and padding.

A word found in a category list takes that category instead of its tag; the lists are
checked in the order Loc, Body, Obj, Act, Desc (they do not overlap). A word missing from the
vocabulary gets OTHER whatever its tag (the caller, ``t2mlab.text.caption``, decides that).

Official quirks kept for parity: 'dance' is listed twice in Act_VIP (harmless), and 'feet'
is listed in Body_VIP although it never fires (it is lemmatised to 'foot' and is not in the
official vocabulary).
"""

from __future__ import annotations

import numpy as np

POS_ENUMERATOR: dict[str, int] = {
    "VERB": 0,
    "NOUN": 1,
    "DET": 2,
    "ADP": 3,
    "NUM": 4,
    "AUX": 5,
    "PRON": 6,
    "ADJ": 7,
    "ADV": 8,
    "Loc_VIP": 9,
    "Body_VIP": 10,
    "Obj_VIP": 11,
    "Act_VIP": 12,
    "Desc_VIP": 13,
    "OTHER": 14,
}
POS_DIM = len(POS_ENUMERATOR)  # P = 15

# Checked in this order (dict order); lists exactly as in the official code.
VIP_LISTS: dict[str, tuple[str, ...]] = {
    "Loc_VIP": ("left", "right", "clockwise", "counterclockwise", "anticlockwise", "forward", "back",
                "backward", "up", "down", "straight", "curve"),
    "Body_VIP": ("arm", "chin", "foot", "feet", "face", "hand", "mouth", "leg", "waist", "eye", "knee",
                 "shoulder", "thigh"),
    "Obj_VIP": ("stair", "dumbbell", "chair", "window", "floor", "car", "ball", "handrail", "baseball",
                "basketball"),
    "Act_VIP": ("walk", "run", "swing", "pick", "bring", "kick", "put", "squat", "throw", "hop", "dance",
                "jump", "turn", "stumble", "dance", "stop", "sit", "lift", "lower", "raise", "wash", "stand",
                "kneel", "stroll", "rub", "bend", "balance", "flap", "jog", "shuffle", "lean", "rotate", "spin",
                "spread", "climb"),
    "Desc_VIP": ("slowly", "carefully", "fast", "careful", "slow", "quickly", "happy", "angry", "sad",
                 "happily", "angrily", "sadly"),
}

# The paper's names for the five categories, for plots and notebooks.
CATEGORY_NAMES = {
    "Loc_VIP": "direction",
    "Body_VIP": "body part",
    "Obj_VIP": "object",
    "Act_VIP": "action",
    "Desc_VIP": "descriptor",
}


def motion_category(word: str) -> str | None:
    """The motion-word category of a (lemmatised) word, or None; first list in order wins."""
    for category, words in VIP_LISTS.items():
        if word in words:
            return category
    return None


def pos_category(word: str, tag: str, *, in_vocab: bool = True) -> str:
    """The POS slot a ``word/tag`` token fills: its category, else its tag, else OTHER.

    Out-of-vocabulary words get OTHER whatever their tag (official ``WordVectorizer``).
    """
    if not in_vocab:
        return "OTHER"
    category = motion_category(word)
    if category is not None:
        return category
    return tag if tag in POS_ENUMERATOR else "OTHER"


def pos_index(word: str, tag: str, *, in_vocab: bool = True) -> int:
    """Index 0..14 of the token's POS one-hot."""
    return POS_ENUMERATOR[pos_category(word, tag, in_vocab=in_vocab)]


def pos_onehot(word: str, tag: str, *, in_vocab: bool = True) -> np.ndarray:
    """The token's one-hot.

    Shapes: returns (P,) float32.
    """
    out = np.zeros(POS_DIM, dtype=np.float32)  # (P,)
    out[pos_index(word, tag, in_vocab=in_vocab)] = 1.0
    return out
