"""Captions for synthetic motions: a small English grammar that knows every word's POS and lemma.

HumanML3D captions were typed by people and tagged by spaCy (``text_process.py``): each
caption line is ``caption#word/UPOS ...#start#end`` with non-alphabetic tokens dropped and
NOUN / VERB tokens lemmatised except the word "left" (official-t2m-code.md Sec. 6.4).  No
tagger is available offline, so this grammar emits the tags itself.  Tags follow spaCy's
conventions for these constructions (e.g. "left" is ADJ in "left hand", ADV in "turns
left", NOUN in "to the left"; possessives "his/her/their" are DET as in the HumanML3D
release; verb particles "up/down/over" are ADP) and are *consistent*: the same word in the
same construction always gets the same tag, so a tagger learned from these tokens can
reproduce them on held-out captions.

A caption describes the motion's action sequence with varied subjects, synonyms, sentence
structures and ordering words ("then", "after that", "before", "while", "finally"); each
detail (side, count, direction, speed, angle) is named with probability
``specificity``, and some captions are deliberately vague, as human annotators are.  The
motion words are those of the T2M part-of-speech lexicon (walk, run, jump, turn, kick,
squat, sit, kneel, jog, spin, ...; left, right, forward, backward, clockwise, ...).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from t2mlab.data.captions import Caption
from t2mlab.data.synthetic.primitives import Action
from t2mlab.errors import T2MLabError

# ------------------------------------------------------------------------------------------
# Lexicon: the POS of every word the grammar writes without an explicit tag
# ------------------------------------------------------------------------------------------

_LEX_SRC = {
    "DET": "a an the this both another each some any every all his her their that_d",
    "PRON": "someone somebody something he she it him them himself herself themselves one anything nothing",
    "ADP": "to on with in from of at over up down into toward towards along for above across behind before after "
           "like through onto out off by",
    "CCONJ": "and or but",
    "SCONJ": "while as if",
    "PART": "to_inf",
    "AUX": "is",
    "NUM": "two three four five six seven eight nine ten ninety",
    "ADV": "forward backward backwards back then finally first next afterwards also again slowly quickly fast "
           "briskly rapidly carefully gently calmly casually swiftly steadily energetically leisurely straight "
           "ahead sideways clockwise counterclockwise twice once still away together there slightly deeply "
           "forth briefly repeatedly halfway upward quite very just alternately overhead around energetically casually happily "
           "gracefully confidently awkwardly smoothly vigorously lazily cheerfully nervously cautiously excitedly "
           "playfully firmly hastily patiently sadly angrily proudly politely lightly wildly loosely quietly "
           "rhythmically stiffly clumsily elegantly aggressively powerfully naturally normally comfortably "
           "enthusiastically",
    "ADJ": "slow quick short long few little high low deep full half small big quick light brief same "
           "other several single standing circular heavy wide young elderly old tall shaky starting upright "
           "original open steady imaginary multiple outstretched moderate idle motionless whole entire relaxed happy angry sad careful slight straight_a",
    "NOUN": "person man woman figure individual guy human character step steps circle circles turn turns "
            "degree degrees hand hands arm arms leg legs foot feet knee knees head hip hips toe toes body "
            "waist shoulder shoulders side sides time times place chair seat floor ground ball object thing "
            "squat squats lunge lunges kick kicks jump jumps jack jacks punch punches fist fists wave "
            "movement movements exercise exercises motion dance stretch bow pace distance way air circle_n "
            "quarter front direction ceiling moment sky jog run curve semicircle lap jumping "
            "torso balance stop room walk stroll meter friend chest elbow elbows palm palms stool bench box item stone "
            "baseball shelf audience star face obstacle hallway frisbee dart heel line routine workout sport boxing "
            "karate pose salute performer gentleman adult student worker couple second seconds "
            "boy girl lady subject athlete child kid stick height music area beat rhythm "
            "boxer someone_n position start spot bit manner hurry",
    "INTJ": "hello goodbye",
    "VERB": "",  # verbs are inflected by the grammar and carry their lemma
}
LEXICON: dict[str, str] = {}
for _tag, _words in _LEX_SRC.items():
    for _w in _words.split():
        LEXICON.setdefault(_w.split("_")[0], _tag)

NOUN_LEMMA = {
    "steps": "step", "circles": "circle", "turns": "turn", "degrees": "degree", "hands": "hand", "arms": "arm",
    "legs": "leg", "feet": "foot", "knees": "knee", "hips": "hip", "toes": "toe", "shoulders": "shoulder",
    "sides": "side", "times": "time", "squats": "squat", "lunges": "lunge", "kicks": "kick", "jumps": "jump",
    "jacks": "jack", "jumps": "jump", "punches": "punch", "fists": "fist", "movements": "movement", "exercises": "exercise",
    "elbows": "elbow", "palms": "palm", "seconds": "second",
}

_IRREGULAR = {  # base: (3sg, past, gerund)
    "run": ("runs", "ran", "running"), "sit": ("sits", "sat", "sitting"), "kneel": ("kneels", "knelt", "kneeling"),
    "throw": ("throws", "threw", "throwing"), "spin": ("spins", "spun", "spinning"), "stand": ("stands", "stood", "standing"),
    "bend": ("bends", "bent", "bending"), "take": ("takes", "took", "taking"), "make": ("makes", "made", "making"),
    "get": ("gets", "got", "getting"), "do": ("does", "did", "doing"), "go": ("goes", "went", "going"),
    "swing": ("swings", "swung", "swinging"), "hop": ("hops", "hopped", "hopping"), "clap": ("claps", "clapped", "clapping"),
    "jog": ("jogs", "jogged", "jogging"), "step": ("steps", "stepped", "stepping"), "squat": ("squats", "squatted", "squatting"),
    "stop": ("stops", "stopped", "stopping"), "put": ("puts", "put", "putting"), "drop": ("drops", "dropped", "dropping"),
    "leap": ("leaps", "leapt", "leaping"), "sidestep": ("sidesteps", "sidestepped", "sidestepping"),
    "begin": ("begins", "began", "beginning"), "swim": ("swims", "swam", "swimming"),
}


def inflect(base: str, form: str) -> str:
    """English verb form: "base", "pres" (3rd person singular), "past" or "ger"."""
    if form == "base":
        return base
    if base in _IRREGULAR:
        return _IRREGULAR[base][("pres", "past", "ger").index(form)]
    if form == "pres":
        if base.endswith(("s", "sh", "ch", "x", "z")):
            return base + "es"
        if base.endswith("y") and base[-2] not in "aeiou":
            return base[:-1] + "ies"
        return base + "s"
    if form == "past":
        if base.endswith("e"):
            return base + "d"
        if base.endswith("y") and base[-2] not in "aeiou":
            return base[:-1] + "ied"
        return base + "ed"
    if form == "ger":
        if base.endswith("e") and not base.endswith("ee"):
            return base[:-1] + "ing"
        return base + "ing"
    raise ValueError(form)


@dataclass(frozen=True)
class Word:
    """One emitted word: surface text, UPOS tag and lemma (punctuation has tag PUNCT)."""

    text: str
    pos: str
    lemma: str

    @property
    def token(self) -> str | None:
        """The HumanML3D token ``word/POS``; None for tokens the dataset drops (non-alphabetic)."""
        if not self.text.isalpha():
            return None
        word = self.text.lower()
        if self.pos in ("NOUN", "VERB") and word != "left":
            word = self.lemma
        return f"{word}/{self.pos}"


def _word(item: str) -> Word:
    if item in (",", ".", ";"):
        return Word(item, "PUNCT", item)
    if item.count("|") == 2:  # word|POS|lemma
        text, pos, lemma = item.split("|")
        return Word(text, pos, lemma)
    if "|" in item:
        text, pos = item.split("|")
    else:
        text = item
        pos = LEXICON.get(item.lower())
        if pos is None:
            raise KeyError(f"word {item!r} is not in the caption lexicon")
    lemma = NOUN_LEMMA.get(text.lower(), text.lower()) if pos == "NOUN" else text.lower()
    return Word(text, pos, lemma)


# ------------------------------------------------------------------------------------------
# Verb phrases
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class VP:
    """A verb phrase: head verb (base form) + the words after it (template items)."""

    verb: str
    rest: tuple[str, ...] = ()

    def words(self, form: str, ctx: "Ctx") -> list[Word]:
        out = [Word(inflect(self.verb, form), "VERB", self.verb)]
        for item in self.rest:
            if item.startswith("&"):  # a coordinated verb takes the head verb's form
                out.append(Word(inflect(item[1:], form), "VERB", item[1:]))
            else:
                out.extend(ctx.expand(item))
        return out


NUM_WORDS = {2: "two", 3: "three", 4: "four", 5: "five", 6: "six", 7: "seven", 8: "eight", 9: "nine", 10: "ten"}


class Ctx:
    """Per-caption choices: subject, possessive, and the random source."""

    def __init__(self, rng: np.random.Generator, specificity: float):
        self.rng = rng
        self.p = specificity
        subject = SUBJECTS[int(rng.integers(len(SUBJECTS)))]
        self.subject, gender = subject
        if gender == "m":
            self.poss, self.pron = "his", "he"
        elif gender == "f":
            self.poss, self.pron = "her", "she"
        else:
            self.poss = ("their", "his", "her")[int(rng.choice(3, p=[0.5, 0.3, 0.2]))]
            self.pron = {"their": "the|DET person", "his": "he", "her": "she"}[self.poss]
        self.obj = {"his": "him|PRON", "her": "her|PRON", "their": "them|PRON"}[self.poss]

    def times(self, n: int) -> str:
        """"twice", "three times" -- or, less specifically, "a few times", "repeatedly"."""
        if n > 2 and self.rng.random() < 0.3:
            return self.pick(("several times", "a few times", "multiple times", "repeatedly", "a couple of times"))
        if n == 2 and self.rng.random() < 0.2:
            return "two times"
        return _times(n)

    def say(self, p_extra: float = 0.0) -> bool:
        """Whether to name a detail (more likely for essential ones)."""
        return bool(self.rng.random() < min(1.0, self.p + p_extra))

    def pick(self, options):
        return options[int(self.rng.integers(len(options)))]

    def expand(self, item: str) -> list[Word]:
        return [Word(self.poss, "DET", self.poss) if x == "{poss}" else _word(x) for x in item.split()]


SUBJECTS = (
    ("a person", "n"), ("the person", "n"), ("someone", "n"), ("a man", "m"), ("the man", "m"), ("a woman", "f"),
    ("the woman", "f"), ("a figure", "n"), ("the figure", "n"), ("a guy", "m"), ("an individual", "n"),
    ("a human", "n"), ("this person", "n"), ("the character", "n"), ("somebody", "n"), ("a young man", "m"),
    ("an elderly man", "m"), ("a girl", "f"), ("a boy", "m"), ("a lady", "f"), ("the subject", "n"),
    ("an athlete", "n"), ("a child", "n"), ("a kid", "n"), ("the worker", "m"), ("a stick figure", "n"),
    ("a tall man", "m"), ("an old woman", "f"), ("a young woman", "f"), ("the performer", "n"), ("the guy", "m"),
    ("a gentleman", "m"), ("an adult", "n"), ("a student", "n"), ("the boy", "m"), ("the girl", "f"), ("the lady", "f"),
)

# Manner adverbs annotators add without a motion meaning (noise the models must ignore).
FLOURISH = ("energetically casually happily gracefully confidently awkwardly smoothly vigorously lazily cheerfully "
            "nervously cautiously excitedly playfully firmly proudly lightly sadly angrily quietly rhythmically "
            "stiffly clumsily elegantly aggressively powerfully naturally normally comfortably "
            "enthusiastically").split()


def _count(n: int, noun: str) -> str:
    return f"{NUM_WORDS.get(n, 'several|ADJ')}|NUM {noun}" if n in NUM_WORDS else f"a|DET {noun}"


def _times(n: int) -> str:
    if n == 1:
        return "once"
    if n == 2:
        return "twice"
    return f"{NUM_WORDS.get(n, 'several')} times"


def _speed_words(ctx: Ctx, speed: str, kind: str = "move") -> list[str]:
    """Adverbial for "slow"/"fast" (empty for normal or when the detail is skipped)."""
    if speed == "normal" or not ctx.say(0.05):
        return []
    if speed == "slow":
        return [ctx.pick(("slowly", "slowly", "slowly", "carefully", "at a slow pace", "gently", "patiently",
                          "very slowly", "in a slow manner", "leisurely" if kind == "walk" else "slowly"))]
    return [ctx.pick(("quickly", "quickly", "fast", "rapidly", "swiftly", "hastily", "in a hurry", "very quickly",
                      "at a fast pace", "briskly" if kind == "walk" else "quickly"))]


def _side(ctx: Ctx, side: str, noun: str) -> str:
    """"{poss} left hand", "the right leg", "both hands" ...; side may be skipped (vaguer)."""
    if side == "both":
        return ctx.pick(("both " + noun + "s", "{poss} " + noun + "s", "both of|ADP {poss} " + noun + "s"))
    if not ctx.say(0.05):
        return ctx.pick(("{poss} " + noun, "one " + noun)).replace("one ", "one|NUM ")
    det = ctx.pick(("{poss}", "{poss}", "the"))
    return f"{det} {side}|ADJ {noun}"


def _vp(a: Action, ctx: Ctx) -> list[VP]:
    """Candidate verb phrases for one action; the caller picks one."""
    s, n = a.side, a.reps
    say = ctx.say
    spd = _speed_words(ctx, a.speed, "walk" if a.name in ("walk", "sidestep", "circle") else "move")
    S = tuple(spd)
    if a.name == "walk":
        if a.direction == "backward":
            opts = [VP("walk", ("backward",) + S), VP("walk", ("backwards",) + S), VP("step", ("back",) + S),
                    VP("move", ("backward",) + S)]
            if say():
                opts.append(VP("take", (_count(n, "steps"), "backward") + S))
            return opts
        opts = [VP("walk", ("forward",) + S), VP("walk", S), VP("walk", ("straight", "ahead") + S),
                VP("move", ("forward",) + S), VP("stride", ("forward",) + S), VP("head", ("forward",) + S),
                VP("walk", ("forward", "a", "few", "steps") + S), VP("proceed", ("forward",) + S),
                VP("walk", ("across", "the", "room") + S), VP("walk", ("a", "short", "distance") + S),
                VP("go", ("for", "a", "short", "walk")), VP("walk", ("forward", "swinging|VERB|swing", "{poss} arms") + S),
                VP("walk", ("forward", "with", "{poss} arms", "at", "{poss} sides") + S),
                VP("walk", ("along", "a", "straight|ADJ", "line") + S), VP("walk", ("across", "the", "floor") + S),
                VP("walk", ("down", "a", "hallway") + S)]
        if a.speed == "slow":
            opts += [VP("stroll", ("forward",)), VP("amble", ("forward",)), VP("wander", ("forward",))]
        if a.speed == "fast":
            opts += [VP("march", ("forward",)), VP("hurry", ("forward",))]
        if say():
            opts += [VP("take", (_count(n, "steps"), "forward") + S), VP("walk", (_count(n, "steps"), "forward") + S)]
        if a.angle and say(0.1):
            side_words = ("to the", f"{s}|NOUN")
            opts = [VP("walk", ("forward", "and|CCONJ", "&curve") + side_words),
                    VP("walk", ("in", "a", "curve") + side_words + S),
                    VP("walk", ("forward", "while|SCONJ", "veering|VERB|veer") + side_words)]
        return opts
    if a.name in ("jog", "run"):
        verb = a.name
        opts = [VP(verb, ("forward",) + S), VP(verb, S), VP(verb, ("straight", "ahead") + S)]
        if a.name == "run":
            opts += [VP("dash", ("forward",) + S), VP("race", ("forward",)), VP("run", ("across", "the", "room") + S)]
            if a.speed == "fast":
                opts.append(VP("sprint", ("forward",)))
        else:
            opts += [VP("trot", ("forward",) + S), VP("jog", ("forward", "at", "a", "steady", "pace"))]
        if a.name == "jog" and say():
            opts.append(VP("jog", ("a", "short", "distance") + S))
        return opts
    if a.name == "sidestep":
        d = ("to the", f"{a.direction}|NOUN") if say(0.1) else ("sideways",)
        opts = [VP("sidestep", d + S), VP("step", d + S), VP("shuffle", d + S), VP("walk", ("sideways",) + S)]
        if d[0] == "to the":
            opts.append(VP("walk", ("sideways",) + d + S))
            if say():
                opts.append(VP("take", (_count(n, "steps"), *d) + S))
        return opts
    if a.name == "circle":
        d = (a.direction,) if say(0.1) else ()
        shape = ("in", "a", "half", "circle") if a.angle < 300 else ("in", "a", "circle")
        return [VP("walk", shape + d + S), VP("walk", d + shape + S), VP("walk", ("around",) + shape + d + S),
                VP("walk", ("around", "the", "room") + d + S) if a.angle > 300 else VP("walk", shape + d + S),
                VP("circle", ("around",) + d + S)]
    if a.name == "turn":
        ang = int(a.angle)
        side_adv = (f"{s}|ADV",)
        side_np = ("to the", f"{s}|NOUN")
        opts = [VP("turn", side_adv + S), VP("turn", side_np + S), VP("rotate", side_np + S), VP("pivot", side_adv + S),
                VP("swivel", side_np + S), VP("turn", ("{poss} body", "to the", f"{s}|NOUN") + S)]
        if ang >= 180:
            opts = [VP("turn", ("around",) + S), VP("turn", ("back", "around") + S), VP("face", ("the", "other", "way")),
                    VP("turn", ("to", "face", "the", "opposite|ADJ", "direction"))]
            if say():
                opts.append(VP("turn", ("around", "to the", f"{s}|NOUN") + S))
        elif ang == 90 and say():
            opts += [VP("turn", ("ninety", "degrees") + side_np + S), VP("make", ("a", "quarter", "turn") + side_np)]
        if not say(0.1):
            opts = [VP("turn", S), VP("turn", ("to", "one|NUM", "side")), VP("change", ("direction",))]
        elif ang == 45:
            opts += [VP("turn", ("slightly", "to", "the", f"{s}|NOUN") + S), VP("turn", ("a", "little", "to", "the", f"{s}|NOUN"))]
        return opts
    if a.name == "spin":
        twice = ("twice",) if a.angle > 400 else ()
        side_np = ("to the", f"{s}|NOUN") if say() else ()
        return [VP("spin", ("around",) + twice + side_np + S), VP("spin", ("in", "a", "full", "circle") + twice),
                VP("twirl", ("around",) + twice + S), VP("do", ("a", "full", "turn") + side_np),
                VP("spin", ("on", "{poss} heel") + twice + side_np),
                VP("turn", ("all", "the", "way", "around") + twice + S), VP("spin", twice + side_np + S)]
    if a.name == "jump":
        cnt = (ctx.times(n),) if n > 1 and say() else ()
        if a.direction == "forward":
            d = ("forward",)
        elif a.direction == "backward":
            d = ("backward",) if say(0.1) else ()
        else:
            d = ctx.pick((("in", "place"), ("up",), ("up", "and|CCONJ", "down"), ())) if say() else ()
        opts = [VP("jump", d + cnt + S), VP("jump", d + cnt), VP("spring", ("up",) + cnt),
                VP("jump", ("with", "both", "feet") + d + cnt), VP("jump", ("off", "the", "ground") + cnt)]
        if a.direction == "forward":
            opts += [VP("leap", ("forward",) + cnt), VP("jump", ("ahead",) + cnt)]
            if n == 1 and say(-0.4):
                opts.append(VP("jump", ("over", "an", "imaginary", "obstacle")))
        if n == 1 and a.amount > 1.15 and say():
            opts.append(VP("jump", ("high", "into", "the", "air")))
        return opts
    if a.name == "jumping_jacks":
        c = _count(n, "jumping jacks") if say() else "jumping jacks"
        return [VP("do", (c,) + S), VP("perform", (c,) + S), VP("do", ("star", "jumps") + S)]
    if a.name == "hop":
        leg = _side(ctx, s, ctx.pick(("leg", "foot")))
        d = ("forward",) if a.direction == "forward" and say() else ()
        cnt = (ctx.times(n),) if say(-0.2) else ()
        return [VP("hop", d + ("on", leg) + cnt + S), VP("hop", ("on", leg) + d + cnt + S),
                VP("jump", d + ("on", leg) + cnt)]
    if a.name == "kick":
        leg = _side(ctx, s, ctx.pick(("leg", "foot")))
        cnt = (ctx.times(n),) if n > 1 and say() else ()
        d = ("to the", "side") if a.direction == "sideways" else ("forward",)
        opts = [VP("kick", ("with", leg) + cnt + S), VP("kick", (leg, *d) + cnt + S), VP("kick", d + ("with", leg) + cnt),
                VP("swing", (leg, *d, "in", "a", "kick") + cnt),
                VP("do", ("a", "side" if a.direction == "sideways" else "front", "kick", "with", leg) + cnt)]
        if a.direction != "sideways" and say(-0.5):
            opts.append(VP("kick", ("an", "imaginary|ADJ", "ball", "with", leg)))
        if a.amount > 1.1 and say():
            opts.append(VP("do", ("a", "high", "kick", "with", leg)))
        return opts
    if a.name == "balance":
        leg = _side(ctx, s, ctx.pick(("leg", "foot")))
        opts = [VP("balance", ("on", leg) + S), VP("stand", ("on", leg)), VP("stand", ("on", "one|NUM", "leg")),
                VP("stand", ("on", "one|NUM", "foot")), VP("keep", ("{poss} balance", "on", leg))]
        if say():
            other = "right" if s == "left" else "left"
            if a.variant == "behind":
                opts.append(VP("raise", (f"{{poss}} {other}|ADJ leg", "behind", ctx.obj, "and|CCONJ", "&balance", "on", leg)))
            else:
                opts.append(VP("lift", (f"{{poss}} {other}|ADJ knee", "up", "and|CCONJ", "&balance", "on", leg)))
        return opts
    if a.name == "kneel":
        knee = _side(ctx, s, "knee")
        return [VP("kneel", ("down", "on", knee) + S), VP("kneel", ("on", knee, "and|CCONJ", "&stand", "back", "up")),
                VP("get", ("down", "on", "one|NUM", "knee")), VP("drop", ("to", "one|NUM", "knee") + S),
                VP("kneel", ("down",) + S), VP("go", ("down", "on", knee)), VP("kneel", ("briefly", "on", knee))]
    if a.name == "lunge":
        leg = _side(ctx, s, "leg")
        cnt = (ctx.times(n),) if n > 1 and say() else ()
        return [VP("lunge", ("forward", "with", leg) + cnt + S), VP("do", ("a", "lunge", "with", leg) + cnt),
                VP("step", ("forward", "into", "a", "lunge") + cnt + S), VP("lunge", ("forward",) + cnt + S)]
    if a.name == "squat":
        cnt = (ctx.times(n),) if n > 1 and say() else ()
        opts = [VP("squat", ("down",) + cnt + S), VP("squat", cnt + S), VP("crouch", ("down",) + cnt + S),
                VP("bend", ("{poss} knees", "and|CCONJ", "&squat", "down") + cnt),
                VP("squat", ("down", "and|CCONJ", "&stand", "back", "up") + cnt)]
        if n > 1 and say():
            opts.append(VP("do", (_count(n, "squats"),) + S))
        if a.variant == "arms_forward" and say(-0.2):
            opts.append(VP("squat", cnt + ("with", "{poss} arms", "stretched|VERB|stretch", "forward")))
        if a.amount > 1.05 and n == 1 and say():
            opts.append(VP("do", ("a", "deep", "squat")))
        if n > 1 and say(-0.5):
            opts.append(VP("do", ("a", "squat", "workout")))
        return opts
    if a.name == "sit":
        if a.variant == "stay":
            return [VP("sit", ("down",) + S), VP("sit", ("down", "on", "a", "chair") + S), VP("take", ("a", "seat")),
                    VP("sit", ("on", "a", ctx.pick(("stool", "bench", "chair"))) + S)]
        return [VP("sit", ("down", "and|CCONJ", "&stand", "back", "up")), VP("sit", ("down", "on", "a", "chair", "and|CCONJ", "&get", "up") + S),
                VP("sit", ("down", "for", "a", "moment", "and|CCONJ", "then", "&stand", "up")), VP("sit", ("down",) + S)]
    if a.name == "bow":
        deep = ("deeply",) if a.angle > 48 and say() else ()
        cnt = (ctx.times(n),) if n > 1 and say() else ()
        return [VP("bow", deep + cnt + S), VP("bow", ("forward",) + deep + cnt), VP("bow", ("down",) + cnt + S),
                VP("take", ("a", "bow")), VP("bow", ("to", "the", "audience") + deep), VP("bow", ("politely",))]
    if a.name == "bend_over":
        return [VP("bend", ("over",) + S), VP("bend", ("forward", "and|CCONJ", "&touch", "{poss} toes")),
                VP("bend", ("down",) + S), VP("lean", ("forward", "and|CCONJ", "&reach", "for", "{poss} feet")),
                VP("touch", ("{poss} toes",) + S)]
    if a.name == "pick_up":
        where = ctx.pick(("from the floor", "from the ground", "off the floor")).replace("off", "off|ADP")
        hand = ("with", _side(ctx, s, "hand")) if say(-0.3) else ()
        return [VP("pick", ("something", "up", *where.split()) + hand), VP("pick", ("up", "something") + hand + S),
                VP("bend", ("down", "to|PART", "pick|VERB|pick", "something", "up")),
                VP("reach", ("down", "and|CCONJ", "&pick", "up", "an", "object") + hand),
                VP("pick", ("up", "a", ctx.pick(("box", "ball", "stone")), *where.split()) + hand),
                VP("grab", ("something", *where.split()) + hand)]
    if a.name == "stretch":
        return [VP("stretch", S), VP("stretch", ("{poss} arms", "over", "{poss} head")),
                VP("stretch", ("{poss} whole", "body") + S), VP("stretch", ("{poss} back|NOUN", "and", "arms")),
                VP("do", ("a", "stretching|NOUN", "routine")),
                VP("raise", ("{poss} arms", "and|CCONJ", "&lean", "to", "the", f"{s}|NOUN", "and|CCONJ", "to", "the",
                             f"{'right' if s == 'left' else 'left'}|NOUN")),
                VP("do", ("a", "side", "stretch") + S), VP("stretch", ("to", "both", "sides"))]
    if a.name == "dance":
        opts = [VP("dance", S), VP("sway", ("from", "side", "to", "side") + S), VP("dance", ("in", "place") + S),
                VP("do", ("a", "little", "dance")), VP("sway", ("{poss} hips",) + S),
                VP("dance", ("to", "the", "music") + S), VP("move", ("to", "the", "beat")),
                VP("sway", ("back", "and|CCONJ", "forth") + S), VP("shake", ("{poss} hips",) + S),
                VP("move", ("{poss} hips", "to", "the", "rhythm"))]
        if a.variant == "arms_up" and say():
            opts.append(VP("dance", ("with", "{poss} arms", "up")))
        return opts
    if a.name == "stand":
        return [VP("stand", ("still",)), VP("stand", ("in", "place")), VP("stand", ("there",)), VP("wait"),
                VP("pause", ("for", "a", "moment")), VP("stay", ("still",)), VP("rest", ("for", "a", "bit")),
                VP("stand", ("still", "for", "a", "few", "seconds")), VP("wait", ("for", "a", "second")),
                VP("stand", ("on", "the", "spot")),
                VP("remain", ("standing|ADJ",)), VP("stand", ("upright",)), VP("stand", ("idle",)),
                VP("stand", ("motionless",)), VP("stand", ("with", "{poss} arms", "at", "{poss} sides")),
                VP("stand", ("and|CCONJ", "&do", "nothing"))]
    if a.name == "look_around":
        other = "right" if s == "left" else "left"
        return [VP("look", ("around",) + S), VP("look", (f"{s}|ADV", "and|CCONJ", f"{other}|ADV")),
                VP("glance", ("around",) + S), VP("scan", ("the", "area")), VP("look", ("around", "the", "area")),
                VP("look", ("over", "{poss} shoulder")),
                VP("turn", ("{poss} head", f"{s}|ADV", "and|CCONJ", f"{other}|ADV")),
                VP("look", ("to", "the", f"{s}|NOUN", "and", "then", "to", "the", f"{other}|NOUN"))]
    if a.name == "wave":
        hand = _side(ctx, s, ctx.pick(("hand", "arm"))) if s != "both" else _side(ctx, "both", "hand")
        cnt = (ctx.times(n),) if say(-0.4) else ()
        high = ("above", "{poss} head") if a.variant == "high" and say(-0.2) else ()
        opts = [VP("wave", (hand,) + high + cnt + S), VP("wave", ("with", hand) + high + cnt),
                VP("wave", (hand, "back", "and|CCONJ", "forth") + high), VP("wave", ("at", "someone", "with", hand)),
                VP("wave", ("to", "a", "friend", "with", hand)), VP("wave", (hand, "with", "an", "open", "palm"))]
        if s != "both" and say(-0.5):
            opts.append(VP("wave", (ctx.pick(("hello", "goodbye")), "with", hand)))
        if say(-0.6):
            opts.append(VP("wave", (hand,) + ("as", "if", "greeting|VERB|greet", "someone")))
        if not say(0.05):
            opts = [VP("wave", S), VP("wave", ("hello",))]
        return opts
    if a.name == "raise_arms":
        arm = _side(ctx, s, "arm")
        cnt = (ctx.times(n),) if n > 1 and say() else ()
        where = {"up": ctx.pick((("up",), ("above", "{poss} head"), ("over", "{poss} head"))),
                 "forward": ("forward",) if say() else ("in", "front", "of", ctx.obj),
                 "out": ("out", "to", "the", "sides")}[a.direction]
        if not say(0.05):
            where = ()
        verb = ctx.pick(("raise", "lift", "raise", "hold", "extend"))
        if verb == "hold" and where:
            where = where + ()
        opts = [VP(verb, (arm,) + where + cnt + S)]
        if a.direction == "out" and s == "both":
            opts.append(VP("stand", ("with", "outstretched", "arms")))
        if n > 1:
            opts.append(VP("raise", ("and|CCONJ", "&lower", arm) + where[:1] + cnt))
        if a.direction == "up" and s == "both":
            opts.append(VP("put", ("{poss} hands", "up")))
        return opts
    if a.name == "clap":
        cnt = (ctx.times(n),) if say(-0.2) else ()
        high = ("above", "{poss} head") if a.variant == "high" and say() else ()
        return [VP("clap", ("{poss} hands",) + high + cnt + S), VP("clap", high + cnt + S),
                VP("clap", ("{poss} hands", "in", "front", "of", "{poss} chest") + cnt),
                VP("clap", ("{poss} hands", "together") + high + cnt), VP("applaud", cnt + S)]
    if a.name == "punch":
        hand = _side(ctx, s, ctx.pick(("hand", "fist", "arm"))) if s != "both" else "both fists"
        cnt = (ctx.times(n),) if n > 1 and say() else ()
        if s == "both":
            return [VP("punch", ("with", "both", "fists") + cnt + S), VP("throw", ("punches", "with", "both", "hands") + S),
                    VP("punch", ("forward",) + cnt + S), VP("punch", ("the", "air") + cnt)]
        return [VP("punch", ("with", hand) + cnt + S), VP("punch", ("forward", "with", hand) + cnt),
                VP("practice", ("boxing", "with", hand)), VP("do", ("a", "karate", "punch", "with", hand)),
                VP("throw", ("a", "punch", "with", hand) + S), VP("punch", ("the", "air") + cnt),
                VP("jab", ("forward", "with", hand) + cnt), VP("punch", ("forward", "like", "a", "boxer") + cnt)]
    if a.name == "throw":
        hand = ("with", _side(ctx, s, ctx.pick(("hand", "arm")))) if say(-0.1) else ()
        cnt = (ctx.times(n),) if n > 1 and say() else ()
        return [VP("throw", ("something",) + hand + cnt), VP("throw", ("a", "ball") + hand + cnt),
                VP("toss", ("a", "ball") + hand + cnt), VP("fling", ("something", "forward") + hand),
                VP("throw", ("a", ctx.pick(("stone", "baseball", "ball", "dart", "frisbee")), "overhand|ADV") + hand + cnt),
                VP("make", ("a", "throwing|NOUN", "motion") + hand + cnt), VP("throw", ("an", "object", "overhead") + hand)]
    if a.name == "reach":
        hand = _side(ctx, s, "hand") if s != "both" else "both hands"
        if a.direction == "up":
            return [VP("reach", ("up", "with", hand) + S), VP("reach", ("up", "toward", "the", "ceiling")),
                    VP("reach", ("for", "something", "on", "a", "high", "shelf")), VP("reach", ("toward", "the", "sky")),
                    VP("stretch", (hand, "up") + S)]
        return [VP("reach", ("forward", "with", hand) + S), VP("reach", ("out", "with", hand)),
                VP("reach", ("out", "in", "front", "of", "{poss} body")),
                VP("reach", ("forward",) + S)]
    raise T2MLabError(f"no caption grammar for action {a.name!r}; add it to t2mlab.data.synthetic.language")


# Very general phrases for deliberately unspecific captions, by body part of the action.
_VAGUE = {
    "locomotion": (VP("walk", ("around",)), VP("move", ("around",)), VP("move", ("a", "little"))),
    "legs": (VP("move", ("{poss} legs",)), VP("exercise"), VP("do", ("some", "exercise"))),
    "body": (VP("exercise"), VP("move", ("{poss} body",)), VP("do", ("a", "movement"))),
    "arms": (VP("move", ("{poss} arms",)), VP("gesture"), VP("move", ("{poss} hands",))),
}


def _subject(ctx: Ctx, first: bool) -> list[Word]:
    text = ctx.subject if first else ctx.pron
    return [_word(x if "|" in x else x) for x in text.split()]


def _join(words: list[Word], capitalise: bool) -> str:
    text = ""
    for w in words:
        if w.pos == "PUNCT":
            text += w.text
        else:
            text += (" " if text else "") + w.text
    if capitalise and text:
        text = text[0].upper() + text[1:]
    return text


def caption_words(actions: list[Action], rng: np.random.Generator, specificity: float = 0.85,
                  vague_rate: float = 0.06) -> list[Word]:
    """One caption for an action sequence, as tagged words (punctuation included)."""
    from t2mlab.data.synthetic.primitives import PRIMITIVES

    ctx = Ctx(rng, specificity)
    if rng.random() < vague_rate:
        parts = []
        for a in actions[:2]:
            opts = _VAGUE[PRIMITIVES[a.name].part]
            parts.append(opts[int(rng.integers(len(opts)))])
        if len(parts) == 2 and parts[0] == parts[1]:
            parts = parts[:1]
        words = _subject(ctx, True) + parts[0].words("pres", ctx)
        if len(parts) > 1:
            words += [_word("and|CCONJ"), _word("then")] + parts[1].words("pres", ctx)
        return words + [_word(".")]

    tense = "past" if rng.random() < 0.12 else "pres"
    clauses = []  # (main VP, overlay VP or None)
    for a in actions:
        main = ctx.pick(_vp(a, ctx))
        over = ctx.pick(_vp(a.overlay, ctx)) if a.overlay is not None else None
        clauses.append((main, over, a))

    def clause_words(i: int, form: str) -> list[Word]:
        main, over, a = clauses[i]
        words = main.words(form, ctx)
        if rng.random() < 0.06:
            words.append(_word(FLOURISH[int(rng.integers(len(FLOURISH)))]))
        if over is not None:
            style = int(rng.integers(3))
            if style == 0:
                words += [_word("while|SCONJ")] + over.words("ger", ctx)
            elif style == 1:
                words += [_word("and|CCONJ")] + over.words(form, ctx) + [_word("at"), _word("the"), _word("same|ADJ"), _word("time|NOUN")]
            else:
                words = over.words(form, ctx) + [_word("while|SCONJ")] + main.words("ger", ctx)
        return words

    k = len(clauses)
    subj = _subject(ctx, True)
    structure = int(rng.integers(6)) if k > 1 else 0
    if k == 1:
        if clauses[0][1] is not None and rng.random() < 0.3:
            main, over, _ = clauses[0]
            words = [_word("while|SCONJ")] + main.words("ger", ctx) + [_word(",")] + subj + over.words(tense, ctx)
        else:
            words = subj + clause_words(0, tense)
    elif structure == 0 and k == 2:  # X before Y-ing
        words = subj + clause_words(0, tense) + [_word("before|ADP")] + clause_words(1, "ger")
    elif structure == 1 and k == 2:  # after X-ing, S Y
        words = [_word("after|ADP")] + clause_words(0, "ger") + [_word(",")] + subj + clause_words(1, tense)
    elif structure == 2:  # first ..., then ..., and finally ...
        words = [_word("first"), _word(",")] + subj + clause_words(0, tense)
        for i in range(1, k):
            if i == k - 1 and k > 2:
                words += [_word(","), _word("and|CCONJ"), _word("finally")]
            else:
                words += [_word(","), _word("then")]
            words += clause_words(i, tense)
    elif structure == 3:  # S X. after that, he Y.
        words = subj + clause_words(0, tense)
        for i in range(1, k):
            link = [_word("."), _word("after|ADP"), _word("that|PRON"), _word(",")] if i == 1 else [_word(","), _word("and|CCONJ"), _word("then")]
            words += link + _subject(ctx, False) + clause_words(i, tense)
    else:  # S X, Y and then Z / S X and then Y
        words = subj + clause_words(0, tense)
        for i in range(1, k):
            if i == k - 1:
                words += [_word("and|CCONJ"), _word("then")] if rng.random() < 0.6 else [_word(","), _word("then")]
            else:
                words += [_word(",")]
            words += clause_words(i, tense)
    r = rng.random()
    if r < 0.05:
        words = subj + [_word("is"), Word("standing", "VERB", "stand"), _word("and|CCONJ"), _word("then")] + words[len(subj):] \
            if words[: len(subj)] == subj else words
    elif r < 0.12:
        tail = TAILS[int(rng.integers(len(TAILS)))]
        words += [_word(x) if x != "&stop" else Word(inflect("stop", tense), "VERB", "stop") for x in tail]
    return words + [_word(".")]


TAILS = (
    (",", "and|CCONJ", "then", "&stop"), ("and|CCONJ", "then", "&stop"), (",", "then", "&stop"),
    ("before", "coming|VERB|come", "to", "a", "stop"), (",", "ending|VERB|end", "in", "the", "starting|ADJ", "position"),
)


def make_caption(actions: list[Action], rng: np.random.Generator, specificity: float = 0.85,
                 vague_rate: float = 0.06) -> Caption:
    """A HumanML3D caption (text + ``word/UPOS`` tokens, whole-motion ``0.0#0.0``)."""
    words = caption_words(actions, rng, specificity, vague_rate)
    text = _join(words, capitalise=bool(rng.random() < 0.3))
    tokens = tuple(t for t in (w.token for w in words) if t is not None)
    return Caption(text, tokens, 0.0, 0.0)


def make_captions(actions: list[Action], rng: np.random.Generator, n: int = 3, specificity: float = 0.85,
                  vague_rate: float = 0.06, min_words: int = 5, max_words: int = 30) -> list[Caption]:
    """``n`` different captions with 5-30 words each (long sequences drop to fewer, vaguer clauses)."""
    out: list[Caption] = []
    seen = set()
    for tries in range(1000):
        cap = make_caption(actions, rng, specificity, vague_rate)
        if len(cap.tokens) > max_words:  # describe the first actions only, as annotators do for long clips
            for keep in range(len(actions) - 1, 0, -1):
                cap = make_caption(actions[:keep], rng, specificity, vague_rate)
                if len(cap.tokens) <= max_words:
                    break
        if not min_words <= len(cap.tokens) <= max_words or (cap.text in seen and tries < 30):
            continue
        seen.add(cap.text)
        out.append(cap)
        if len(out) == n:
            return out
    raise T2MLabError(f"could not write {n} captions of {min_words}-{max_words} words for {actions}; widen the word limits")


def mirror_caption_obj(caption: Caption) -> Caption:
    """Caption of the mirrored motion: left<->right, clockwise<->counterclockwise in text and tokens."""
    from t2mlab.representation import mirror_caption

    tokens = tuple(mirror_caption(t.split("/")[0]) + "/" + t.split("/")[1] for t in caption.tokens)
    return Caption(mirror_caption(caption.text), tokens, caption.start, caption.end)
