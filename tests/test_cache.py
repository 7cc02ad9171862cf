"""``python -m t2mlab cache [clean]``: what the cache holds, and deleting unfinished or all entries.

The fake cache is built with the library's own writers and markers (``WordVectors.save``,
``loop.mark_done``, the evaluator's and the corpus's marker names), so a renamed marker
fails here instead of leaving ``cache clean`` deleting finished work.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time

import numpy as np
import pytest

from t2mlab import cache as tcache
from t2mlab.cli import main
from t2mlab.data.humanml3d import INCOMPLETE_MARKER
from t2mlab.errors import T2MLabError
from t2mlab.eval.evaluator import INFO_FILE, PARTIAL_SUFFIX
from t2mlab.io import _HOST
from t2mlab.paths import CORPUS_COMPLETE, embedded_corpus_name
from t2mlab.text.vectors import WordVectors
from t2mlab.train.loop import mark_done

HOUR = 3600.0


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def _age(path, seconds: float) -> None:
    """Set the mtime of ``path`` and everything in it ``seconds`` into the past."""
    t = time.time() - seconds
    for root, dirs, files in os.walk(path):
        for name in dirs + files:
            os.utime(os.path.join(root, name), (t, t), follow_symlinks=False)
    os.utime(path, (t, t), follow_symlinks=False)


@pytest.fixture()
def fake_cache(tmp_path, monkeypatch):
    root = tmp_path / "cache"
    corpus = root / "corpus"
    done_corpus = corpus / embedded_corpus_name(40, 0)
    (done_corpus / "new_joint_vecs").mkdir(parents=True)
    np.save(done_corpus / "new_joint_vecs" / "000000.npy", np.zeros((50, 263), np.float32))
    (done_corpus / CORPUS_COMPLETE).write_text("ok\n")
    killed_corpus = corpus / embedded_corpus_name(40, 1)  # generation killed: no .complete
    (killed_corpus / "texts").mkdir(parents=True)
    (killed_corpus / INCOMPLETE_MARKER).write_text("")
    (corpus / "my_notes.txt").write_text("the user's own file")

    vecs = WordVectors(["sos", "eos", "unk", "walk"], np.ones((4, 3), np.float32), source="test")
    vecs.save(root / "vectors", "ppmi_svd_aaaa")
    vecs.save(root / "vectors", "ppmi_svd_bbbb")
    (root / "vectors" / "ppmi_svd_bbbb.json").unlink()  # killed between the npy and the json

    ev = root / "evaluators"
    (ev / "evaluator-0123").mkdir(parents=True)
    (ev / "evaluator-0123" / INFO_FILE).write_text("{}")
    (ev / f".evaluator-4567{PARTIAL_SUFFIX}").mkdir()
    (ev / f".evaluator-4567{PARTIAL_SUFFIX}" / "checkpoint.pt").write_bytes(b"x" * 1000)

    stages = root / "ablation" / "stages"
    mark_done(stages / "vae-1111", "vae", "1111", {"steps": 1})
    (stages / "vae-2222" / "vae").mkdir(parents=True)  # killed mid-training: a checkpoint, no DONE
    (stages / "vae-2222" / "vae" / "checkpoint.pt").write_bytes(b"y" * 2000)
    (stages / "vae-2222" / "autoencoder").symlink_to(stages / "vae-1111")  # links are never followed
    cell = root / "ablation" / "cells" / "full-seed0-abcd"
    cell.mkdir(parents=True)
    (cell / "vae").symlink_to(stages / "vae-1111" / "vae")

    dead = _dead_pid()
    dead_temp = done_corpus / f".Mean.npy.t2m-{_HOST}-{dead}-abc123.npy"
    dead_temp.write_bytes(b"z" * 300)
    live_temp = done_corpus / f".Std.npy.t2m-{_HOST}-{os.getppid()}-def456.npy"  # a live writer's
    live_temp.write_bytes(b"w")
    vec_temp = root / "vectors" / f".ppmi_svd_cccc.npy.t2m-{_HOST}-{dead}-ghi789.npy"  # directly in a section
    vec_temp.write_bytes(b"v" * 50)
    legacy = ev / ".evaluator-89ab.x7f3k2"  # an older version's work folder (not resumable)
    legacy.mkdir()
    (legacy / "evaluator.pt").write_bytes(b"o" * 10)
    nb = root / "notebook_runs"
    mark_done(nb / "series_smoke_done", "vae", "1", {"steps": 1})
    (nb / "05_smoke_half" / "length").mkdir(parents=True)
    (nb / "05_smoke_half" / "length" / "checkpoint.pt").write_bytes(b"h")
    (root / "README-mine").write_text("not t2mlab's")
    _age(root, 2 * HOUR)
    monkeypatch.setenv("T2MLAB_CACHE", str(root))
    return {"root": root, "done_corpus": done_corpus, "killed_corpus": killed_corpus, "dead_temp": dead_temp,
            "live_temp": live_temp, "partial_ev": ev / f".evaluator-4567{PARTIAL_SUFFIX}",
            "done_stage": stages / "vae-1111", "killed_stage": stages / "vae-2222", "cell": cell,
            "vectors": root / "vectors", "vec_temp": vec_temp, "legacy_ev": legacy,
            "nb_done": nb / "series_smoke_done", "nb_half": nb / "05_smoke_half"}


def _by_path(entries):
    return {e.path: e for e in entries}


def test_survey_names_every_entry_with_its_kind_and_state(fake_cache):
    c = fake_cache
    entries = _by_path(tcache.survey(c["root"]))
    expect = {
        c["done_corpus"]: ("corpus", True), c["killed_corpus"]: ("corpus", False),
        c["root"] / "corpus" / "my_notes.txt": ("foreign", True),
        c["vectors"] / "ppmi_svd_aaaa": ("vectors", True), c["vectors"] / "ppmi_svd_bbbb": ("vectors", False),
        c["root"] / "evaluators" / "evaluator-0123": ("evaluator", True),
        c["partial_ev"]: ("evaluator-partial", False),
        c["done_stage"]: ("stage", True), c["killed_stage"]: ("stage", False), c["cell"]: ("cell", True),
        c["dead_temp"]: ("temp", False), c["root"] / "README-mine": ("foreign", True),
        c["vec_temp"]: ("temp", False),  # once, not also as "not t2mlab's"
        c["legacy_ev"]: ("evaluator-partial", False),
        c["nb_done"]: ("notebook-run", True), c["nb_half"]: ("notebook-run", False),
    }
    assert {p: (e.kind, e.finished) for p, e in entries.items()} == expect  # the live writer's temp is not listed
    assert entries[c["partial_ev"]].bytes >= 1000 and entries[c["killed_stage"]].bytes >= 2000
    assert entries[c["killed_stage"]].bytes < 2000 + 10_000  # the link to the finished stage is not followed


def test_clean_deletes_unfinished_old_entries_only(fake_cache):
    c = fake_cache
    recent = c["killed_stage"] / "vae" / "checkpoint.pt"
    recent.write_bytes(b"still training")  # touched now: a running job may own it
    removed, kept = tcache.clean(c["root"])
    assert {e.path for e in removed} == {c["killed_corpus"], c["vectors"] / "ppmi_svd_bbbb", c["partial_ev"],
                                         c["dead_temp"], c["vec_temp"], c["legacy_ev"], c["nb_half"]}
    assert [e.path for e in kept] == [c["killed_stage"]]
    for e in removed:
        assert not e.path.exists() and not e.path.with_name(e.path.name + ".npy").exists()
    for still in (c["done_corpus"], c["vectors"] / "ppmi_svd_aaaa.json", c["vectors"] / "ppmi_svd_aaaa.npy",
                  c["done_stage"] / "vae" / "DONE", c["killed_stage"], c["cell"], c["live_temp"],
                  c["root"] / "corpus" / "my_notes.txt", c["root"] / "README-mine"):
        assert still.exists() or still.is_symlink(), still
    assert WordVectors.load(c["vectors"], "ppmi_svd_aaaa").words[-1] == "walk"

    removed, kept = tcache.clean(c["root"], older_than_s=0)
    assert [e.path for e in removed] == [c["killed_stage"]] and not kept and not c["killed_stage"].exists()


def test_clean_all_keeps_what_is_not_t2mlabs_and_a_dry_run_deletes_nothing(fake_cache):
    c = fake_cache
    before = sorted(str(p) for p in c["root"].rglob("*"))
    removed, _ = tcache.clean(c["root"], everything=True, dry_run=True)
    assert sorted(str(p) for p in c["root"].rglob("*")) == before
    assert {e.kind for e in removed} == set(tcache.KINDS) - {"foreign"}
    # the dead writer's temporary file in the corpus folder goes with it; the one in vectors/ on its own
    assert [e.path for e in removed if e.kind == "temp"] == [c["vec_temp"]]
    tcache.clean(c["root"], everything=True)
    left = sorted(p.relative_to(c["root"]).as_posix() for p in c["root"].rglob("*") if not p.is_dir())
    assert left == ["README-mine", "corpus/my_notes.txt"]
    assert tcache.survey(c["root"]) and all(e.kind == "foreign" for e in tcache.survey(c["root"]))


def test_the_cache_command_reports_and_cleans(fake_cache, capsys):
    c = fake_cache
    assert main(["cache"]) == 0
    out = capsys.readouterr().out
    assert str(c["root"]) in out and "ablation stage" in out and "not t2mlab's (never deleted)" in out
    # killed corpus, cut vectors, partial and legacy evaluator work, killed stage, half notebook run, 2 temps
    assert "deletes the 8 unfinished" in out
    assert main(["cache", "clean", "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert f"would delete {c['partial_ev']}" in out and c["partial_ev"].exists()
    assert main(["cache", "clean"]) == 0
    out = capsys.readouterr().out
    assert "deleted 8 entries" in out and not c["partial_ev"].exists() and c["done_stage"].exists()


def test_a_recent_unfinished_entry_is_kept_and_the_command_says_so(fake_cache, capsys):
    c = fake_cache
    (c["partial_ev"] / "checkpoint.pt").write_bytes(b"fresh")
    assert main(["cache", "clean", "--older-than", "30"]) == 0
    out = capsys.readouterr().out
    assert c["partial_ev"].exists() and "kept 1 unfinished entries changed in the last 30 minutes" in out
    assert "--older-than 0" in out


def test_clean_all_refuses_while_a_job_seems_to_run_and_a_locked_evaluator_is_never_deleted(fake_cache):
    """--all would delete the corpus, stages and evaluator a running job reads: refused while an
    unfinished entry changed recently or an evaluator training holds its lock."""
    import fcntl

    from t2mlab.eval.evaluator import LOCK_FILE

    c = fake_cache
    before = sorted(str(p) for p in c["root"].rglob("*"))
    (c["killed_stage"] / "vae" / "checkpoint.pt").write_bytes(b"training now")
    with pytest.raises(T2MLabError, match=r"a t2mlab job seems to be running: .*vae-2222 \(ablation stage\) changed "
                                          r"0 minutes ago; --all would delete .*or add --older-than 0"):
        tcache.clean(c["root"], everything=True)
    assert sorted(str(p) for p in c["root"].rglob("*")) == before
    with open(c["partial_ev"] / LOCK_FILE, "a") as fh:  # an evaluator training in progress
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX)
        assert tcache.in_use(next(e for e in tcache.survey(c["root"]) if e.path == c["partial_ev"]))
        with pytest.raises(T2MLabError, match=r"evaluator training \(resumable\)\) is locked by a running process"):
            tcache.clean(c["root"], everything=True, older_than_s=0)
        removed, kept = tcache.clean(c["root"], older_than_s=0)  # the default clean keeps it even at age 0
        assert c["partial_ev"] in {e.path for e in kept} and c["partial_ev"].exists()
        assert c["killed_stage"] in {e.path for e in removed}
    removed, _ = tcache.clean(c["root"], everything=True, older_than_s=0)  # unlocked: everything goes
    assert not c["partial_ev"].exists() and not c["done_corpus"].exists()


def test_bad_cache_arguments_are_one_clear_error(fake_cache, tmp_path, monkeypatch, capsys):
    assert main(["cache", "--all"]) == 2
    assert "belong to `cache clean`" in capsys.readouterr().err
    assert main(["cache", "clean", "--older-than", "-1"]) == 2
    assert "--older-than must be at least 0" in capsys.readouterr().err
    not_a_folder = tmp_path / "file"
    not_a_folder.write_text("x")
    monkeypatch.setenv("T2MLAB_CACHE", str(not_a_folder))
    assert main(["cache"]) == 2
    assert "is not a folder; point T2MLAB_CACHE at a folder" in capsys.readouterr().err
    monkeypatch.setenv("T2MLAB_CACHE", str(tmp_path / "absent"))
    assert main(["cache"]) == 0 and "empty" in capsys.readouterr().out
    with pytest.raises(T2MLabError, match="not a folder"):
        tcache.survey(not_a_folder)


def test_sizes_are_human_readable():
    assert [tcache.human(n) for n in (0, 999, 1000, 1_234_567, 5e12)] == ["0 B", "999 B", "1.0 kB", "1.2 MB",
                                                                         "5.0 TB"]


def test_the_cache_command_starts_without_importing_torch():
    """`python -m t2mlab cache` only walks folders: it answered in 2 s when it imported torch, 0.3 s now."""
    import subprocess
    import sys

    code = "import sys, t2mlab.cache; print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
