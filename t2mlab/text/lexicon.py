"""Hand-written English rules the learned tagger falls back on for words it never saw.

HumanML3D tokens were produced by spaCy (``text_process.py``, official-t2m-code.md §6.4):
nouns and verbs are written as their lemma, every other word as it stands. t2mlab's default
tagger learns surface form -> (lemma, UPOS) from a dataset's own tagged captions
(``t2mlab.text.tagger``); this module holds what it cannot learn from a small corpus:

- ``CLOSED_CLASS``: function words (determiners, pronouns, prepositions, conjunctions,
  auxiliaries, particles) with the UPOS spaCy usually gives them. These classes are closed,
  so a fixed list is a fair prior; it is used only for words absent from the training
  captions (a word seen in training keeps its learned tag). ``CLOSED_CLASS_OPTIONS`` lists
  every class a word can take ("to": ADP or PART); the tagger picks among them by context.
- ``IRREGULAR_NOUNS`` / ``IRREGULAR_VERBS``: plural and past forms no suffix rule undoes
  (``feet`` -> ``foot``, ``ran`` -> ``run``).
- ``rule_lemma``: suffix rules in the spirit of spaCy's English rule lemmatiser
  (``-s/-es/-ies``, ``-ing``, ``-ed``); where several stems are possible, one that is a known
  lemma (seen in training) wins, else a spelling heuristic picks one (restore a silent ``e``
  after ``v``/``c``/``-ate`` and one-syllable consonant-vowel-consonant stems, undo a doubled
  final consonant).
- ``rule_tag_guess``: a suffix-based UPOS guess (``-ly`` -> ADV, ``-ing``/``-ed`` -> VERB,
  ...); the tagger uses it as a feature whose weight it learns, and applies the ``-ly`` rule
  outright to unseen words.
"""

from __future__ import annotations

import re

# --- closed-class words -> the UPOS spaCy's English model gives them in motion captions.
# HumanML3D (spaCy 2.3) writes possessives such as "his" as DET, see the example line.
_CLOSED = {
    "DET": "a an the this that these those his her their its my your our each every some any "
    "another no both either neither all whose which what",
    "PRON": "he she it they them him i me we us you someone somebody something anyone anybody "
    "anything everyone everybody everything nobody nothing himself herself itself themselves "
    "oneself myself yourself who whom",
    "ADP": "in on at to of with from into onto over under above below across through along "
    "around behind beside besides between by for near off out toward towards upon within "
    "without against among amid during after before until till via inside outside "
    "throughout underneath beneath past like than per about",
    "CCONJ": "and or but nor yet plus",
    "SCONJ": "while as if because though although whereas since unless whether so once when "
    "where",
    "AUX": "is are was were be been being am do does did has have had can could will would "
    "shall should may might must",
    "PART": "not to n't",
    "ADV": "then also again back forward forwards backward backwards sideways away up down "
    "very too slightly still just only almost quite really now there here together apart "
    "upward upwards downward downwards clockwise counterclockwise anticlockwise afterwards "
    "finally first twice thrice repeatedly quickly slowly",
    "NUM": "one two three four five six seven eight nine ten eleven twelve twenty hundred",
}
# A word listed under several classes keeps the first class in this order of preference
# (e.g. "to" is ADP before nouns and PART before verbs: the tagger's context decides when it
# has seen the word; the fallback takes ADP).
CLOSED_CLASS_OPTIONS: dict[str, tuple[str, ...]] = {}
for _tag in ("DET", "PRON", "ADP", "CCONJ", "SCONJ", "AUX", "PART", "ADV", "NUM"):
    for _w in _CLOSED[_tag].split():
        CLOSED_CLASS_OPTIONS[_w] = CLOSED_CLASS_OPTIONS.get(_w, ()) + (_tag,)
# "one" is mostly a number in motion captions ("on one leg"), sometimes a pronoun
CLOSED_CLASS_OPTIONS["one"] += ("PRON",)
# "do", "have" are main verbs too ("does a cartwheel")
for _w in ("do", "does", "did", "has", "have", "had"):
    CLOSED_CLASS_OPTIONS[_w] += ("VERB",)
# spaCy often tags the particles "up", "down", "over", "around" after a verb as ADP
for _w in ("up", "down", "over", "around", "off", "out", "back", "along", "across", "through"):
    if "ADP" not in CLOSED_CLASS_OPTIONS[_w]:
        CLOSED_CLASS_OPTIONS[_w] += ("ADP",)
    if "ADV" not in CLOSED_CLASS_OPTIONS[_w]:
        CLOSED_CLASS_OPTIONS[_w] += ("ADV",)
CLOSED_CLASS: dict[str, str] = {w: tags[0] for w, tags in CLOSED_CLASS_OPTIONS.items()}

IRREGULAR_NOUNS: dict[str, str] = {
    "feet": "foot", "teeth": "tooth", "men": "man", "women": "woman", "children": "child",
    "mice": "mouse", "geese": "goose", "knives": "knife", "leaves": "leaf", "halves": "half",
    "shelves": "shelf", "wolves": "wolf", "lives": "life", "wives": "wife", "calves": "calf",
    "thieves": "thief", "loaves": "loaf", "scarves": "scarf", "hooves": "hoof",
    "elves": "elf", "selves": "self", "dice": "die", "oxen": "ox", "criteria": "criterion",
}

IRREGULAR_VERBS: dict[str, str] = {}
for _line in (
    "go went gone goes", "run ran", "sit sat", "stand stood", "throw threw thrown",
    "take took taken", "come came", "get got gotten", "bring brought", "hold held",
    "fall fell fallen", "swing swung", "spin spun", "kneel knelt kneeled", "bend bent",
    "make made", "begin began begun", "do did done does", "be was were been is are am",
    "have has had", "catch caught", "strike struck stricken", "leap leapt", "lead led",
    "ride rode ridden", "draw drew drawn", "fly flew flown flies", "shake shook shaken",
    "sing sang sung", "stick stuck", "swim swam swum", "wear wore worn", "tear tore torn",
    "find found", "keep kept", "slide slid", "creep crept", "sweep swept", "dig dug",
    "hang hung", "spring sprang sprung", "speed sped", "blow blew blown", "break broke broken",
    "choose chose chosen", "drive drove driven", "eat ate eaten", "fight fought",
    "give gave given", "grow grew grown", "know knew known", "lie lay lain lying",
    "die dying", "tie tying", "lose lost", "meet met", "rise rose risen", "say said",
    "see saw seen", "sell sold", "send sent", "shoot shot", "sleep slept", "speak spoke spoken",
    "spend spent", "steal stole stolen", "swear swore sworn", "teach taught", "tell told",
    "think thought", "wake woke woken", "win won", "write wrote written", "seek sought",
    "buy bought", "feel felt", "stride strode stridden", "cling clung", "fling flung",
    "sling slung", "wring wrung", "bite bit bitten", "hide hid hidden", "shine shone",
    "dive dove", "weave wove woven", "freeze froze frozen", "forget forgot forgotten",
    "understand understood", "withdraw withdrew withdrawn", "undergo underwent undergone",
    "become became", "arise arose arisen", "overcome overcame",
):
    _lemma, *_forms = _line.split()
    for _form in _forms:
        IRREGULAR_VERBS.setdefault(_form, _lemma)

# Words ending in -ly that are not adverbs (the -ly rule skips them).
NOT_LY_ADVERBS = frozenset(
    "fly belly jelly family rally bully apply reply supply ally italy lily july assembly "
    "anomaly butterfly dragonfly comply rely multiply imply ugly holy".split()
)

_VOWELS = "aeiou"
# One-syllable consonant-vowel-consonant stems take back a silent e ("wav" -> "wave"),
# because a real one-syllable CVC verb doubles its consonant ("hop" -> "hopping").
_CVC_ONE_SYLLABLE = re.compile(r"^[^aeiou]*[aeiou][^aeiouwxy]$")


def _needs_e(stem: str) -> bool:
    """Spelling heuristic: does this -ing/-ed stem end a word that has a silent final e?"""
    if len(stem) < 2:
        return False
    last, prev = stem[-1], stem[-2]
    if last in "vcu":  # wave, dance, balance, continue
        return True
    if last == "z" and prev in _VOWELS:  # squeeze, gaze
        return True
    if last == "l" and prev in "bcdfgkptz":  # wobble, circle, wiggle, shuffle, whistle
        return True
    if last == "s" and prev in _VOWELS and len(stem) >= 3 and stem[-3] in _VOWELS:
        return True  # raise, pause, please, cruise
    if last == "s" and prev in "rlnp":  # reverse, pulse, rinse, collapse
        return True
    if last == "g" and prev in "drl":  # dodge, merge, bulge
        return True
    if stem.endswith(("ung", "eng")) or (stem.endswith("ang") and len(stem) >= 5):
        return True  # lunge, challenge, change (but hang, bang, swing, prolong take none)
    if stem.endswith("at") and len(stem) >= 4 and stem[-3] not in _VOWELS:
        return True  # rotate, gyrate, imitate
    if stem.endswith(("ur", "ir")) and len(stem) >= 4 and stem[-3] not in _VOWELS:
        return True  # measure, admire
    return bool(_CVC_ONE_SYLLABLE.match(stem))


def _verb_stems(stem: str) -> list[str]:
    """Candidate lemmas for the stem left after removing -ing or -ed, best guess first."""
    if len(stem) >= 3 and stem[-1] == stem[-2] and stem[-1] not in _VOWELS + "wxylsfz":
        return [stem[:-1], stem]  # hopping -> hop; keep "roll", "toss", "buzz" as they are
    if _needs_e(stem):
        return [stem + "e", stem]
    return [stem, stem + "e"]


def lemma_candidates(word: str, upos: str) -> list[str]:
    """Possible lemmas of a NOUN or VERB form by suffix rules, best guess first."""
    w = word
    if upos == "NOUN":
        if w in IRREGULAR_NOUNS:
            return [IRREGULAR_NOUNS[w]]
        if w.endswith("ies") and len(w) > 4:
            return [w[:-3] + "y", w[:-1]]
        if w.endswith(("sses", "shes", "ches", "xes", "zes")):
            return [w[:-2], w[:-1]]
        if w.endswith(("ss", "us", "is", "ics")) or len(w) <= 3:
            return [w]
        if w.endswith("s"):
            return [w[:-1], w]
        return [w]
    if upos == "VERB":
        if w in IRREGULAR_VERBS:
            return [IRREGULAR_VERBS[w]]
        if w.endswith("ies") and len(w) > 4:
            return [w[:-3] + "y"]
        if w.endswith("ied") and len(w) > 4:
            return [w[:-3] + "y"]
        if w.endswith("ing") and len(w) > 4:
            return _verb_stems(w[:-3]) + [w]
        if w.endswith("eed"):
            # need, feed, speed are lemmas, not past forms; agreed -> agree
            return [w] if len(w) <= 5 else [w[:-1], w]
        if w.endswith("ed") and len(w) > 3:
            stems = _verb_stems(w[:-2])
            return stems + [w[:-1]] if w[:-1] not in stems else stems
        if w.endswith(("sses", "shes", "ches", "xes", "zzes", "oes")):
            return [w[:-2], w[:-1]]
        if w.endswith("es") and len(w) > 3:
            return [w[:-1], w[:-2]]
        if w.endswith(("ss", "us", "is")) or len(w) <= 2:
            return [w]
        if w.endswith("s"):
            return [w[:-1], w]
        return [w]
    return [w]


def rule_lemma(word: str, upos: str, known_lemmas: frozenset[str] | set[str] = frozenset()) -> str:
    """Lemma of an unseen word: NOUN and VERB by suffix rules (a known lemma wins), else the word.

    "left" is never lemmatised (HumanML3D ``text_process.py`` skips it so "left" stays a
    direction instead of becoming "leave").
    """
    if upos not in ("NOUN", "VERB") or word == "left":
        return word
    candidates = lemma_candidates(word, upos)
    for cand in candidates:
        if cand in known_lemmas:
            return cand
    return candidates[0]


def rule_tag_guess(word: str) -> str:
    """Suffix-based UPOS guess for a word, used as a tagger feature and for unseen words."""
    if word in CLOSED_CLASS:
        return CLOSED_CLASS[word]
    if word in IRREGULAR_VERBS:
        return "VERB"
    if word in IRREGULAR_NOUNS:
        return "NOUN"
    if len(word) >= 5 and word.endswith("ly") and word not in NOT_LY_ADVERBS:
        return "ADV"
    if word.endswith(("ing", "ed")) and len(word) > 4:
        return "VERB"
    if word.endswith(("ful", "ous", "ive", "able", "ible", "al", "ic", "less", "ish", "est", "er")):
        return "ADJ"
    if word.endswith(("wise", "ward", "wards")):
        return "ADV"
    if word.endswith(("tion", "sion", "ment", "ness", "ity", "ance", "ence", "ship", "s")):
        return "NOUN"
    return "NOUN"
