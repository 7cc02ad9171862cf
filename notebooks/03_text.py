# %% [markdown]
# # 03 Text: tokens, POS tags, motion words, word vectors and caption tensors
# How a caption becomes the text encoder's input in T2M: HumanML3D tokens, a tagger learned from the corpus, the 15-way POS one-hot with the five motion-word categories, word vectors built from scratch, and the padded 22-row caption tensors.

# %% [markdown]
# T2M's text encoder (paper Sec. 3.3, "Text Encoder") reads each word as a 300-d GloVe vector
# **plus** an embedded part-of-speech one-hot, in which motion words get their own slots. The
# paper lists four kinds (direction, body part, object, action); the official code adds a fifth,
# descriptor (`Desc_VIP`: slowly, quickly, happily, ...), and t2mlab follows the code. This
# notebook builds each piece and checks it against `t2mlab.text`. Data: the embedded corpus
# ([02](02_embedded_corpus.ipynb)).

# %%
from collections import Counter, defaultdict

import numpy as np
from IPython.core.pylabtools import select_figure_formats
from matplotlib.figure import Figure

from t2mlab.data import HumanML3DFolder
from t2mlab.paths import embedded_corpus
from t2mlab.text import (
    MAX_TEXT_LEN,
    POS_DIM,
    POS_ENUMERATOR,
    VIP_LISTS,
    CATEGORY_NAMES,
    Tagger,
    alpha_tokens,
    collate_captions,
    encode_caption,
    encode_text,
    motion_category,
    pos_index,
    ppmi_svd_vectors,
    surface_tokens,
)

select_figure_formats(get_ipython(), {"png"})  # show matplotlib Figures inline (no pyplot, any backend)

# %%
import os
SMOKE = os.environ.get("T2MLAB_SMOKE") == "1"   # the tests set this; same code, smaller numbers
PRESET = "smoke" if SMOKE else "lab"
MOTIONS = 60 if SMOKE else None                 # None = the default corpus size (generated once: about 40 s)
# Times: the project's 2-core Intel Xeon; its 2-core AMD EPYC (Zen 2) takes about 2-3x as long.
SEED = 0

# %%
DATA = embedded_corpus(MOTIONS, seed=SEED)
folder = HumanML3DFolder(DATA)
train = [c for mid in folder.split_ids("train") for c in folder.captions(mid)]
test = [c for mid in folder.split_ids("test") for c in folder.captions(mid)]
print(f"{len(train)} training captions, {len(test)} held-out test captions")
print(train[0].text)
print(" ".join(train[0].tokens))

# %% [markdown]
# ## 1. Tokens, the HumanML3D way
#
# HumanML3D's `text_process.py` removes every `-`, runs spaCy (tokenise, tag, lemmatise), drops
# every token that is not alphabetic (punctuation, digits, `'s`), and writes **nouns and verbs
# as their lemma**, except the word "left" (so that it stays a direction and not "leave"); every
# other word stays as it is. t2mlab lowercases too (the official vocabulary has no capitals).

# %%
text = "A man walks counter-clockwise, then he's waving his left hand 3 times."
print(surface_tokens(text))
print(alpha_tokens(text))
assert "counterclockwise" in alpha_tokens(text) and "3" not in alpha_tokens(text)

# %% [markdown]
# ## 2. A tagger learned from the corpus
#
# spaCy is an optional extra (`pip install -e '.[spacy]'`; without it nothing is downloaded at run
# time), but every HumanML3D-layout caption file is already tagged, so t2mlab *learns* a tagger from the training captions: an averaged perceptron over
# the word, its neighbours, suffixes and the previous tags (`t2mlab.text.Tagger`). We score it on
# the held-out test captions against their stored tokens (the tagger never saw them, but half
# of them are the mirrors of the other half, `M` ids with left and right swapped, as in
# HumanML3D: the score counts most test sentences twice, nearly word for word). As a yardstick,
# first the simplest tagger there is: each word gets the tag (and lemma) it had most often in
# training.

# %%
seen = defaultdict(Counter)                       # surface word -> Counter of stored tokens
for cap in train:
    words = alpha_tokens(cap.text)
    if len(words) == len(cap.tokens):             # skip the rare caption that does not line up
        for w, tok in zip(words, cap.tokens):
            seen[w][tok] += 1
most_frequent = {w: c.most_common(1)[0][0] for w, c in seen.items()}

def baseline_tokens(caption_text):
    return [most_frequent.get(w, f"{w}/NOUN") for w in alpha_tokens(caption_text)]   # unseen: guess NOUN

hits = total = 0
for cap in test:
    pred = baseline_tokens(cap.text)
    if len(pred) == len(cap.tokens):
        hits += sum(p == g for p, g in zip(pred, cap.tokens))
        total += len(cap.tokens)
baseline_acc = hits / total
print(f"most-frequent-tag baseline: {baseline_acc:.3f} of {total} test tokens")

# %%
tagger = Tagger.fit(train, seed=SEED)
result = tagger.evaluate(test)
print(f"learned tagger: {result['accuracy']:.3f} of {result['tokens']} test tokens")
print("most common errors (stored -> predicted):", result["errors"][:5])
assert result["accuracy"] >= baseline_acc and result["accuracy"] > 0.9

# %% [markdown]
# The difference lies in ambiguous words, decided by context: "turn" as a verb or a noun, and
# "left", which the tagger makes an adverb in "turns left", an adjective in "the left foot" and
# a noun in "to the left" (the stored tokens use all three). Both words are on motion-word lists
# (section 3), whose slot overrides the tag, so for these two the tag never reaches the model;
# for other words ("step" as a noun or a verb) it does.

# %%
for t in ("A person turns left and kicks with the left foot.", "The person makes a left turn, then sits down.",
          "A man walks to the left."):
    print(tagger.tokenize(t))

# %% [markdown]
# ## 3. The motion-word lexicon and the 15-way POS one-hot
#
# The official `WordVectorizer` maps each token to one of 15 slots: nine UPOS tags (VERB NOUN
# DET ADP NUM AUX PRON ADJ ADV), then the five motion-word categories, then OTHER. A word on a
# category list takes that **category instead of its tag**; lists are checked in order; a word
# missing from the vocabulary always gets OTHER, and so do sos, eos and padding.

# %%
print(POS_ENUMERATOR)
for cat, words in VIP_LISTS.items():
    print(f"{cat:9s} ({CATEGORY_NAMES[cat]}): {', '.join(words[:10])}{' ...' if len(words) > 10 else ''}")

# %% [markdown]
# The rule, written out, and checked against `pos_index` on every token of the corpus:

# %%
def my_pos_slot(word, tag, in_vocab=True):
    if not in_vocab:
        return POS_ENUMERATOR["OTHER"]
    for category in ("Loc_VIP", "Body_VIP", "Obj_VIP", "Act_VIP", "Desc_VIP"):
        if word in VIP_LISTS[category]:
            return POS_ENUMERATOR[category]
    return POS_ENUMERATOR.get(tag, POS_ENUMERATOR["OTHER"])

tokens = [t for cap in train + test for t in cap.tokens]
for tok in set(tokens):
    word, tag = tok.split("/")
    assert my_pos_slot(word, tag) == pos_index(word, tag), tok
slots = Counter(my_pos_slot(*t.split("/")) for t in tokens)
names = {i: n for n, i in POS_ENUMERATOR.items()}
print({names[i]: n for i, n in sorted(slots.items())})
assert motion_category("left") == "Loc_VIP" and motion_category("walk") == "Act_VIP"

# %% [markdown]
# ## 4. Word vectors: a stand-in for GloVe, from scratch
#
# GloVe cannot be downloaded here (nothing is, at run time). t2mlab's default is the classic count-based recipe
# that Levy, Goldberg & Dagan (2015) showed competes with GloVe/word2vec: count co-occurrences
# in a window, turn them into **positive pointwise mutual information**, and keep the top
# singular directions. We write it for a toy corpus first. The recipe (as `ppmi_svd_vectors`
# documents it):
#
# 1. frame each caption `sos w1 ... wn eos`;
# 2. count pairs up to `window` tokens apart inside a caption, weighted 1/distance, both ways;
# 3. `PMI(w, c) = log P(w, c) - log P(w) - log P_α(c)`, with context counts raised to α = 0.75;
#    keep the positive part;
# 4. SVD; rows `U_k sqrt(S_k)`; rescale every row to GloVe's typical norm `0.4 sqrt(E)`.
#
# (The library adds a fifth step, a word-identity vector mixed into each row, explained at the
# end of this section; `identity=0.0` turns it off, which is what we compare against here.)

# %%
toy = [
    "a/DET man/NOUN walk/VERB forward/ADV slowly/ADV".split(),
    "a/DET woman/NOUN walk/VERB forward/ADV quickly/ADV".split(),
    "a/DET man/NOUN run/VERB forward/ADV quickly/ADV".split(),
    "a/DET person/NOUN jump/VERB up/ADV".split(),
    "a/DET woman/NOUN jump/VERB forward/ADV".split(),
    "the/DET person/NOUN wave/VERB his/DET left/ADJ hand/NOUN".split(),
    "the/DET man/NOUN raise/VERB his/DET right/ADJ hand/NOUN slowly/ADV".split(),
    "the/DET woman/NOUN kick/VERB with/ADP her/DET left/ADJ foot/NOUN".split(),
    "a/DET person/NOUN run/VERB in/ADP a/DET circle/NOUN".split(),
]
E_TOY, WINDOW, ALPHA = 16, 5, 0.75

def toy_vectors(captions, dim, window=WINDOW, alpha=ALPHA):
    sentences = [["sos"] + [t.split("/")[0] for t in c] + ["eos"] for c in captions]
    count = Counter(w for s in sentences for w in s)
    vocab = sorted(count, key=lambda w: (-count[w], w))
    idx = {w: i for i, w in enumerate(vocab)}
    V = len(vocab)
    cooc = np.zeros((V, V))
    for s in sentences:
        for i in range(len(s)):
            for d in range(1, window + 1):
                if i + d < len(s):
                    a, b = idx[s[i]], idx[s[i + d]]
                    cooc[a, b] += 1 / d
                    cooc[b, a] += 1 / d
    total = cooc.sum()
    p_w = cooc.sum(1) / total
    ctx = cooc.sum(0) ** alpha
    p_c = ctx / ctx.sum()
    with np.errstate(divide="ignore"):
        pmi = np.log(cooc / total) - np.log(p_w)[:, None] - np.log(p_c)[None, :]
    ppmi = np.where(cooc > 0, np.maximum(pmi, 0), 0.0)
    u, s, _ = np.linalg.svd(ppmi)
    k = min(dim, V - 1)
    emb = u[:, :k] * np.sqrt(s[:k])
    emb = emb / np.linalg.norm(emb, axis=1, keepdims=True) * 0.4 * np.sqrt(dim)
    return vocab, emb, s

vocab, mine, singular = toy_vectors(toy, E_TOY)
print(len(vocab), "words:", vocab)

# %% [markdown]
# An SVD fixes each direction only up to its sign (and, for equal singular values, up to a
# rotation), so two correct implementations can give different coordinates. What does not
# depend on that choice is the geometry: the **cosine similarity between every pair of words**.
# We compare that with the library run on the same captions (the library also makes the signs
# deterministic and gives the unused `unk` row the mean direction; we leave `unk` out).

# %%
lib = ppmi_svd_vectors(toy, dim=E_TOY, window=WINDOW, alpha=ALPHA, identity=0.0, cache_dir=None)  # pure PPMI+SVD

def cosines(rows):
    unit = rows / np.linalg.norm(rows, axis=1, keepdims=True)
    return unit @ unit.T

lib_rows = np.stack([lib.vector(w) for w in vocab])
np.testing.assert_allclose(cosines(mine), cosines(lib_rows), atol=1e-5)
np.testing.assert_allclose(np.linalg.norm(lib_rows, axis=1), 0.4 * np.sqrt(E_TOY), rtol=1e-5)
print("same geometry as ppmi_svd_vectors; e.g. cos(slowly, quickly) =", round(lib.similarity("slowly", "quickly"), 3))

# %% [markdown]
# Now the real thing: 300-d vectors from the corpus's training captions, and each word's nearest
# neighbours by cosine. With a corpus this small expect coarse neighbourhoods (GloVe learned
# from 6 billion tokens; this from about 200,000 at the default corpus size, 14,400 training
# captions, and about 4,000 in smoke mode: the count is printed).

# %%
word_vectors = ppmi_svd_vectors([c.tokens for c in train], dim=300, seed=SEED, cache_dir=None)
print(word_vectors, f"from {sum(len(c.tokens) for c in train):,} tokens of {len(train):,} captions")
for w in ("walk", "kick", "slowly", "arm", "circle"):
    if w in word_vectors:
        print(f"{w:8s} ->", ", ".join(f"{n} {s:.2f}" for n, s in word_vectors.nearest(w, 4)))

# %% [markdown]
# **A property worth knowing: mirrored captions make "left" and "right" the same vector.** The
# training split contains every caption twice, once as written and once mirrored (left↔right,
# clockwise↔counterclockwise, notebook 02). Then "left" and "right" occur in exactly the same
# contexts overall, and any method that learns only from contexts — pure PPMI + SVD
# (`identity=0.0`) — gives them the same vector. The POS one-hot does not separate them either
# (both are `Loc_VIP`), so a model could not tell "turn left" from "turn right". GloVe does not
# have this problem: it learned from outside text. The library's default therefore mixes each
# distributional vector with a word-identity vector (`identity=0.5`, drawn from a hash of the
# word): words with identical contexts stay close (cosine ≈ 0.75) but distinct.

# %%
pure_vectors = ppmi_svd_vectors([c.tokens for c in train], dim=300, seed=SEED, identity=0.0, cache_dir=None)
for name, vec in (("pure PPMI+SVD", pure_vectors), ("library default", word_vectors)):
    print(f"{name:16s} cos(left, right) = {vec.similarity('left', 'right'):.3f}   "
          f"cos(clockwise, counterclockwise) = {vec.similarity('clockwise', 'counterclockwise'):.3f}")
assert pure_vectors.similarity("left", "right") > 0.999 > 0.9 > word_vectors.similarity("left", "right")

# %%
probe = [w for w in ("left", "right", "forward", "backward", "walk", "run", "jog", "jump", "hop", "kick",
                     "slowly", "quickly", "arm", "hand", "leg", "foot") if w in word_vectors]
fig = Figure(figsize=(11, 4.6), layout="constrained")
for i, (name, vec) in enumerate((("pure PPMI+SVD (identity=0)", pure_vectors), ("library default (identity=0.5)", word_vectors))):
    ax = fig.add_subplot(1, 2, i + 1)
    rows = np.stack([vec.vector(w) for w in probe])
    im = ax.imshow(cosines(rows), cmap="RdBu_r", vmin=-1, vmax=1)
    ax.set_xticks(range(len(probe)), probe, rotation=90, fontsize=7)
    ax.set_yticks(range(len(probe)), probe, fontsize=7)
    ax.set_title(f"cosine similarity: {name}", fontsize=9)
fig.colorbar(im, ax=fig.axes, shrink=0.8)
fig

# %% [markdown]
# ## 5. Caption tensors
#
# The official dataset frames a caption as `sos + tokens + eos` and pads it with `unk` to
# `max_text_len + 2 = 22` rows; `cap_len` counts sos and eos (so it is 3..22), and a caption of
# 20 tokens or more keeps its first 20. Each row is the word's vector (the `unk` vector for a
# word not in the vocabulary) and its POS one-hot (OTHER for sos, eos, padding and unknown
# words). Padding rows hold the `unk` vector, not zeros: the BiGRU is packed with `cap_len`, so
# it never reads them. From scratch:

# %%
def my_encode(tokens, vectors, max_text_len=MAX_TEXT_LEN):
    tokens = list(tokens)[:max_text_len]
    framed = ["sos/OTHER"] + tokens + ["eos/OTHER"]
    cap_len = len(framed)
    framed += ["unk/OTHER"] * (max_text_len + 2 - cap_len)
    L = len(framed)
    word_emb = np.zeros((L, vectors.dim), dtype=np.float32)     # (L, E)
    pos_onehot = np.zeros((L, POS_DIM), dtype=np.float32)       # (L, P)
    for i, tok in enumerate(framed):
        word, tag = tok.split("/")
        in_vocab = word in vectors
        word_emb[i] = vectors.vector(word)                      # unknown words -> the unk row
        pos_onehot[i, my_pos_slot(word, tag, in_vocab)] = 1.0
    return word_emb, pos_onehot, cap_len

cap = test[0]
tokens_in = list(cap.tokens) + ["zigzag/VERB"]                  # plus a word the vectors do not know
word_emb, pos_onehot, cap_len = encode_caption(tokens_in, word_vectors)
mine_emb, mine_pos, mine_len = my_encode(tokens_in, word_vectors)
np.testing.assert_array_equal(word_emb, mine_emb)
np.testing.assert_array_equal(pos_onehot, mine_pos)
assert cap_len == mine_len == len(tokens_in) + 2 and word_emb.shape == (22, 300) and pos_onehot.shape == (22, POS_DIM)
np.testing.assert_array_equal(word_emb[cap_len - 2], word_vectors.vector("unk"))   # zigzag -> unk
print(cap.text, "| cap_len =", cap_len)

# %%
framed = ["sos"] + [t.split("/")[0] for t in tokens_in] + ["eos"] + ["(pad)"] * (22 - cap_len)
fig = Figure(figsize=(8, 4.2), layout="constrained")
ax = fig.add_subplot(1, 1, 1)
ax.imshow(pos_onehot.T, cmap="Greys", aspect="auto", interpolation="nearest")
ax.set_xticks(range(22), framed, rotation=70, fontsize=7)
ax.set_yticks(range(POS_DIM), list(POS_ENUMERATOR), fontsize=7)
ax.axvline(cap_len - 0.5, color="#dd8452", lw=2)
ax.text(cap_len - 0.3, 0.5, "cap_len", color="#dd8452", fontsize=8, va="top")
ax.set_title("pos_onehot (L = 22 rows) of one caption: motion words take their category's slot")
fig

# %% [markdown]
# Long captions are cut at 20 tokens (`cap_len = 22`). Free text goes through the tagger first
# (`encode_text`), and a batch is sorted by `cap_len`, longest first, for the packed GRU:

# %%
long_tokens = [t for c in train[:3] for t in c.tokens]
assert encode_caption(long_tokens, word_vectors)[2] == 22
free = encode_text("A person walks forward quickly, then waves the right hand.", tagger, word_vectors)
print(free.tokens, "| cap_len", free.cap_len, "| unknown:", free.unknown_words)
batch = [encode_caption(c.tokens, word_vectors) for c in test[:4]] + [tuple(free)]
word_emb_b, pos_onehot_b, cap_len_b, order = collate_captions(batch, to_torch=True)
print("batch:", tuple(word_emb_b.shape), tuple(pos_onehot_b.shape), "cap_len", cap_len_b.tolist(), "order", order.tolist())
assert (cap_len_b[:-1] >= cap_len_b[1:]).all()

# %% [markdown]
# ## Summary
#
# * Tokens follow HumanML3D: no hyphens, alphabetic only, nouns and verbs lemmatised (except
#   "left"). The tagger learned from the training captions beats a most-frequent-tag baseline on
#   held-out captions (both accuracies printed above): at the default corpus size the baseline
#   already gets about 98% of the test tokens right (0.978), and the learned tagger removes its
#   remaining ~2% of errors (1.000); on the small smoke corpus both are lower.
# * Each token gets one of 15 POS slots; the five motion-word categories override the tag.
# * The PPMI+SVD stand-in for GloVe, written in a few lines, has the same geometry as
#   `ppmi_svd_vectors(identity=0)`. Because the training split includes mirrored captions, pure
#   PPMI+SVD gives "left" and "right" (and clockwise/counterclockwise) identical vectors; the
#   library's default mixes in a word-identity vector so they stay close but distinct.
# * A caption tensor is `word_emb (22, 300)`, `pos_onehot (22, 15)` and `cap_len`; padding is
#   `unk` and unknown words map to `unk` / OTHER.
#
# ## Exercises
#
# 1. Train the tagger on 10% of the training captions (`Tagger.fit(train[:len(train)//10])`):
#    how does the accuracy fall, and which words go wrong first?
# 2. Change `window` to 2 and `alpha` to 1.0 in `ppmi_svd_vectors`: do the nearest neighbours of
#    "walk" improve? (Levy et al. found α = 0.75 helps rare contexts.)
# 3. Set `pos_tags=False` in `encode_caption`: what does `pos_onehot` hold then, and why does the
#    text encoder still run? (The "w/o PoS" ablation, `text.pos_tags=false`, works differently: the
#    text encoder is built without its POS input, `TextEncoderBiGRU(use_pos=False)`.)
# 4. Another fix for the left/right problem: vectors from the base captions only (ids without
#    the `M` prefix) with `identity=0.0`. Compare `similarity('left', 'right')` with the library
#    default; which fix would you trust on real HumanML3D, and why?
# 5. Add "zigzag" to the Act_VIP list in your own copy of `my_pos_slot`: which slot does it take
#    in a caption where it is unknown to the vectors, and why?
