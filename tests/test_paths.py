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
