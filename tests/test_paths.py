"""The embedded corpus is generated once into the cache and then served from it."""

import hashlib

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
    from t2mlab.data.synthetic import SynthConfig

    monkeypatch.setenv("T2MLAB_CACHE", str(tmp_path))
    calls = []
    monkeypatch.setattr(paths, "check_cache_dir", lambda: calls.append(1))  # the write check: must not run
    key = hashlib.sha256(repr(SynthConfig()).encode()).hexdigest()[:10]
    folder = tmp_path / "corpus" / f"synth-20-seed0-{key}"
    folder.mkdir(parents=True)
    (folder / ".complete").write_text("ok\n")
    assert paths.embedded_corpus(20) == folder and calls == []
