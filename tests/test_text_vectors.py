"""Word-vector readers (GloVe text, official our_vab) and the PPMI+SVD stand-in for GloVe."""

import os
import pickle

import numpy as np
import pytest

from t2mlab.errors import T2MLabError
from t2mlab.text import WordVectors, encode_caption, load_glove_text, load_our_vab, ppmi_svd_vectors

E = 300


# ----------------------------------------------------------------------- official our_vab
@pytest.fixture()
def our_vab_folder(official_vocab_fixture, tmp_path):
    """The real word list and index (linked, not copied) with a made-up (4199, 300) matrix."""
    for name in ("our_vab_words.pkl", "our_vab_idx.pkl"):
        (tmp_path / name).symlink_to(official_vocab_fixture / name)
    data = np.random.default_rng(0).standard_normal((4199, E)).astype(np.float32)
    np.save(tmp_path / "our_vab_data.npy", data)
    return tmp_path, data


def test_our_vab_loads_the_official_layout(our_vab_folder):
    folder, data = our_vab_folder
    wv = load_our_vab(folder)
    assert len(wv) == 4199 and wv.dim == E and wv.matrix.dtype == np.float32
    assert wv.words[:6] == ["sos", "eos", "unk", "a", "man", "kick"]
    assert wv.index["sos"] == 0 and wv.index["eos"] == 1 and wv.index["unk"] == 2
    np.testing.assert_array_equal(wv.matrix, data)
    np.testing.assert_array_equal(wv.vector("kick"), data[5])
    np.testing.assert_array_equal(wv.vector("notawordatall"), data[2])  # unk row


def test_our_vab_feeds_encode_caption_the_official_rows(our_vab_folder):
    folder, data = our_vab_folder
    wv = load_our_vab(folder)
    tokens = "a/DET man/NOUN kick/VERB something/PRON or/CCONJ someone/PRON with/ADP his/DET left/ADJ leg/NOUN".split()
    word_emb, pos_onehot, cap_len = encode_caption(tokens, wv)
    assert cap_len == 12
    rows = [0] + [wv.index[t.split("/")[0]] for t in tokens] + [1] + [2] * 10
    np.testing.assert_array_equal(word_emb, data[rows])
    assert pos_onehot.argmax(1).tolist() == [14, 2, 1, 12, 6, 14, 6, 3, 2, 9, 10] + [14] * 11


def test_pickle_with_a_global_is_refused_without_running_it(our_vab_folder):
    folder, _ = our_vab_folder
    marker = folder / "pwned"

    class Evil:
        def __reduce__(self):
            return (os.mkdir, (str(marker),))

    (folder / "our_vab_words.pkl").unlink()
    (folder / "our_vab_words.pkl").write_bytes(pickle.dumps(Evil()))
    with pytest.raises(T2MLabError, match="tampered"):
        load_our_vab(folder)
    assert not marker.exists()


def test_our_vab_inconsistencies_are_clear_errors(our_vab_folder, tmp_path_factory):
    folder, data = our_vab_folder
    np.save(folder / "our_vab_data.npy", data[:-1])
    with pytest.raises(T2MLabError, match="shape"):
        load_our_vab(folder)
    np.save(folder / "our_vab_data.npy", np.array([{"a": 1}], dtype=object), allow_pickle=True)
    with pytest.raises(T2MLabError, match="object arrays are refused"):
        load_our_vab(folder)
    # a word list whose order disagrees with the index
    other = tmp_path_factory.mktemp("bad_vab")
    words = ["sos", "eos", "unk", "a"]
    (other / "our_vab_words.pkl").write_bytes(pickle.dumps(words))
    (other / "our_vab_idx.pkl").write_bytes(pickle.dumps({"sos": 0, "eos": 1, "unk": 2, "a": 4}))
    np.save(other / "our_vab_data.npy", np.zeros((4, 3), np.float32))
    with pytest.raises(T2MLabError, match="do not match"):
        load_our_vab(other)
    (other / "our_vab_words.pkl").write_bytes(pickle.dumps(["unk", "eos", "sos", "a"]))
    (other / "our_vab_idx.pkl").write_bytes(pickle.dumps({"unk": 0, "eos": 1, "sos": 2, "a": 3}))
    with pytest.raises(T2MLabError, match="sos=0"):
        load_our_vab(other)
    (other / "our_vab_idx.pkl").write_bytes(b"garbage")
    with pytest.raises(T2MLabError, match="not a readable pickle"):
        load_our_vab(other)
    with pytest.raises(T2MLabError, match="not a folder"):
        load_our_vab(other / "nope")


# ----------------------------------------------------------------------- GloVe text
def _glove(path, lines):
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def test_glove_text_reader_keeps_rows_and_adds_specials(tmp_path):
    path = _glove(tmp_path / "g.txt", ["the 0.1 0.2 0.3", "man 1 2 3", "walk -1 -2 -3.5", "unk 0 0 1"])
    wv = load_glove_text(path)
    assert wv.words == ["sos", "eos", "unk", "the", "man", "walk"]
    np.testing.assert_array_equal(wv.vector("walk"), np.array([-1, -2, -3.5], np.float32))
    np.testing.assert_array_equal(wv.vector("unk"), np.array([0, 0, 1], np.float32))  # from the file
    assert wv.meta["specials_added"] == ["sos", "eos"]
    again = load_glove_text(path)
    np.testing.assert_array_equal(again.matrix, wv.matrix)  # seeded, deterministic
    assert not np.allclose(wv.vector("sos"), wv.vector("eos"))


def test_glove_vocab_filter_keeps_order_and_lists_missing_words(tmp_path):
    path = _glove(tmp_path / "g.txt", ["400 3", "the 0.1 0.2 0.3", "man 1 2 3", "walk -1 -2 -3"])  # header skipped
    wv = load_glove_text(path, vocab=["walk", "jump", "the"])
    assert wv.words == ["sos", "eos", "unk", "walk", "the"]
    assert wv.meta["missing"] == ["jump"]
    plain = load_glove_text(path, add_specials=False)
    assert plain.words == ["the", "man", "walk"]


@pytest.mark.parametrize(
    "lines, message",
    [(["the 0.1 0.2", "man 1 2 3"], "has 3 numbers, expected 2"),
     (["the 0.1 0.2", "man 1 x"], "not a number"),
     (["the 0.1 nan"], "NaN or inf"),
     (["the"], "no numbers"),
     ([""], "no word vectors")],
)
def test_glove_corrupt_lines_name_the_line(tmp_path, lines, message):
    path = _glove(tmp_path / "g.txt", lines)
    with pytest.raises(T2MLabError, match=message):
        load_glove_text(path)


def test_glove_missing_file_is_a_clear_error(tmp_path):
    with pytest.raises(T2MLabError, match="does not exist"):
        load_glove_text(tmp_path / "glove.6B.300d.txt")


# ----------------------------------------------------------------------- PPMI + SVD
SUBJECTS = ["a person", "a man", "someone", "the woman", "the figure"]
ACTIONS = ["walk", "stroll"]
FRUIT = ["apple", "pear"]


def _corpus():
    caps = []
    for s in SUBJECTS:
        for a in ACTIONS:
            for d in ["forward", "backward", "in a circle"]:
                caps.append(f"{s} {a} {d} slowly".split())
        for f in FRUIT:
            caps.append(f"{s} eat a red {f} at the table".split())
            caps.append(f"{s} slice the {f} with a knife".split())
    return caps


def test_ppmi_svd_is_deterministic_and_shaped(tmp_path):
    a = ppmi_svd_vectors(_corpus(), dim=E, cache_dir=None)
    b = ppmi_svd_vectors(_corpus(), dim=E, cache_dir=None)
    assert a.words == b.words and a.words[:3] == ["sos", "eos", "unk"]
    np.testing.assert_array_equal(a.matrix, b.matrix)
    assert a.matrix.shape == (len(a.words), E) and a.matrix.dtype == np.float32 and np.isfinite(a.matrix).all()
    # rows rescaled to GloVe's typical norm
    np.testing.assert_allclose(np.linalg.norm(a.matrix, axis=1), 0.4 * np.sqrt(E), rtol=1e-5)
    c = ppmi_svd_vectors(_corpus(), dim=E, seed=1, window=2, cache_dir=None)
    assert not np.array_equal(a.matrix, c.matrix)


def test_words_in_similar_contexts_end_up_nearer():
    wv = ppmi_svd_vectors(_corpus(), dim=16, cache_dir=None)
    assert wv.similarity("walk", "stroll") > wv.similarity("walk", "apple") + 0.2
    assert wv.similarity("apple", "pear") > wv.similarity("apple", "stroll") + 0.2
    top = wv.nearest("walk", k=3)
    assert top[0][0] == "stroll" and all(w != "walk" for w, _ in top)
    sims = [s for _, s in top]
    assert sims == sorted(sims, reverse=True)


def test_ppmi_svd_accepts_tagged_tokens_and_maps_rare_words_to_unk():
    tagged = [[f"{w}/X" for w in c] for c in _corpus()]
    a = ppmi_svd_vectors(tagged, dim=8, cache_dir=None)
    b = ppmi_svd_vectors(_corpus(), dim=8, cache_dir=None)
    np.testing.assert_array_equal(a.matrix, b.matrix)
    rare = ppmi_svd_vectors(_corpus() + [["a", "zebra", "walk"]], dim=8, min_count=2, cache_dir=None)
    assert "zebra" not in rare and "walk" in rare


def test_ppmi_svd_cache_round_trips_and_is_keyed_by_input(tmp_path):
    first = ppmi_svd_vectors(_corpus(), dim=32, cache_dir=tmp_path)
    files = sorted(p.name for p in tmp_path.iterdir())
    assert len(files) == 2 and files[0].endswith(".json") and files[1].endswith(".npy")
    cached = ppmi_svd_vectors(_corpus(), dim=32, cache_dir=tmp_path)
    np.testing.assert_array_equal(first.matrix, cached.matrix)
    assert cached.words == first.words
    ppmi_svd_vectors(_corpus()[:-1], dim=32, cache_dir=tmp_path)  # other captions: another entry
    assert len(list(tmp_path.glob("*.npy"))) == 2
    assert not list(tmp_path.glob("*.tmp"))  # atomic writes leave no temp file


def test_ppmi_svd_refuses_empty_input():
    with pytest.raises(T2MLabError, match="no tokens"):
        ppmi_svd_vectors([[], []], cache_dir=None)


def test_word_vectors_validate_and_round_trip(tmp_path):
    with pytest.raises(T2MLabError, match="one row per word"):
        WordVectors(["a", "b"], np.zeros((3, 4)))
    with pytest.raises(T2MLabError, match="twice"):
        WordVectors(["a", "a"], np.zeros((2, 4)))
    with pytest.raises(T2MLabError, match="finite"):
        WordVectors(["a"], np.full((1, 4), np.nan))
    wv = WordVectors(["sos", "eos", "unk", "walk"], np.arange(16, dtype=np.float32).reshape(4, 4), source="test")
    wv.save(tmp_path)
    back = WordVectors.load(tmp_path)
    assert back.words == wv.words and back.source == "test"
    np.testing.assert_array_equal(back.matrix, wv.matrix)
    with pytest.raises(T2MLabError, match="not in the vocabulary"):
        wv.nearest("run")


def test_a_vector_pair_cut_by_a_kill_is_never_read_as_a_table(tmp_path, monkeypatch):
    import t2mlab.text.vectors as V

    old = WordVectors(["sos", "eos", "unk", "walk"], np.ones((4, 3), np.float32), source="old")
    new = WordVectors(["sos", "eos", "unk", "walk"], np.full((4, 3), 2.0, np.float32), source="new")
    old.save(tmp_path, "vectors")
    real_write = V.write_bytes

    def killed_before_the_json(path, data):
        if path.suffix == ".json":
            raise KeyboardInterrupt  # the new npy is in place, the JSON not yet
        real_write(path, data)

    monkeypatch.setattr(V, "write_bytes", killed_before_the_json)
    with pytest.raises(KeyboardInterrupt):
        new.save(tmp_path, "vectors")
    monkeypatch.setattr(V, "write_bytes", real_write)
    with pytest.raises(T2MLabError, match="no saved word vectors"):  # the old JSON went first
        WordVectors.load(tmp_path, "vectors")
    # a pair mixed any other way (e.g. files copied by hand) fails the recorded checksum
    new.save(tmp_path / "b", "vectors")
    old.save(tmp_path / "c", "vectors")
    (tmp_path / "b" / "vectors.npy").write_bytes((tmp_path / "c" / "vectors.npy").read_bytes())
    with pytest.raises(T2MLabError, match="not the ones vectors.json describes"):
        WordVectors.load(tmp_path / "b", "vectors")


def test_load_vectors_dispatches_on_the_source(tmp_path, our_vab_folder):
    from t2mlab.text import load_vectors

    folder, data = our_vab_folder
    assert len(load_vectors(folder)) == 4199
    path = _glove(tmp_path / "g.txt", ["walk 1 2 3", "the 4 5 6", "apple 7 8 9"])
    wv = load_vectors(path, train_tokens=[["the/DET", "walk/VERB"]], dim=3)
    assert wv.words == ["sos", "eos", "unk", "the", "walk"]
    assert load_vectors("ppmi_svd", train_tokens=_corpus(), dim=8, cache_dir=None).dim == 8
    with pytest.raises(T2MLabError, match="pass dim=3"):
        load_vectors(path, dim=300)
    with pytest.raises(T2MLabError, match="pass train_tokens"):
        load_vectors("ppmi_svd")
    with pytest.raises(T2MLabError, match="neither"):
        load_vectors(tmp_path / "nothing_here")


def test_words_with_identical_contexts_stay_distinguishable_but_close():
    # a mirrored corpus: every caption with "left" has a twin with "right" -> identical PPMI rows
    base = [["a", "man", "wave", "his", side, "hand"] for side in ("left", "right")]
    base += [["someone", "kick", "with", "the", side, "leg", "slowly"] for side in ("left", "right")]
    base += [["a", "person", "walk", "forward", "quickly"], ["the", "woman", "jump", "up", "high"]]
    pure = ppmi_svd_vectors(base * 5, dim=16, identity=0.0, cache_dir=None)
    mixed = ppmi_svd_vectors(base * 5, dim=16, cache_dir=None)
    assert pure.similarity("left", "right") > 0.999  # the failure mode the identity part removes
    assert 0.6 < mixed.similarity("left", "right") < 0.9
    assert mixed.similarity("left", "right") > mixed.similarity("left", "jump") + 0.3
