"""The embedded corpus is generated once into the cache and then served from it."""

from t2mlab.data import HumanML3DFolder
from t2mlab.paths import cache_dir, embedded_corpus


def test_embedded_corpus_is_generated_once_and_reused(tmp_path, monkeypatch):
    monkeypatch.setenv("T2MLAB_CACHE", str(tmp_path))
    assert cache_dir() == tmp_path
    folder = embedded_corpus(20, seed=3)
    assert folder.is_relative_to(tmp_path) and (folder / ".complete").is_file()
    assert len(HumanML3DFolder(folder).split_ids("all")) == 40  # 20 base motions + mirrors
    stamp = (folder / "Mean.npy").stat().st_mtime_ns
    assert embedded_corpus(20, seed=3) == folder
    assert (folder / "Mean.npy").stat().st_mtime_ns == stamp, "a complete corpus must not be rewritten"
    assert embedded_corpus(20, seed=4) != folder


def test_a_finished_corpus_is_served_from_a_cache_that_cannot_be_written(tmp_path, monkeypatch):
    from t2mlab import paths

    monkeypatch.setenv("T2MLAB_CACHE", str(tmp_path))
    calls = []
    monkeypatch.setattr(paths, "check_cache_dir", lambda: calls.append(1))  # the write check: must not run
    folder = tmp_path / "corpus" / paths.embedded_corpus_name(20, 0)
    folder.mkdir(parents=True)
    (folder / ".complete").write_text("ok\n")
    assert paths.embedded_corpus(20) == folder and calls == []


def test_the_embedded_corpus_folder_name_is_recognised_and_nothing_else_is():
    from t2mlab.paths import embedded_corpus_name, is_embedded_corpus_name

    name = embedded_corpus_name(3000, 0)
    assert name.startswith("synth-3000-seed0-") and is_embedded_corpus_name(name)
    for other in ("HumanML3D", "synth-3000-seed0", "synth-x-seed0-4721391794", "mydata-1-seed0-4721391794"):
        assert not is_embedded_corpus_name(other)
