"""Atomic writers: the temporary file, the rename, and the clean-up of what killed writers left."""

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

import t2mlab.io as IO

ROOT = Path(__file__).resolve().parents[1]


def test_a_failed_write_leaves_the_old_file_and_no_temporary_file(tmp_path):
    target = tmp_path / "result.json"
    IO.write_json(target, {"a": 1})
    with pytest.raises(RuntimeError):
        with IO.atomic_path(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("stopped")
    assert IO.read_json(target) == {"a": 1}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["result.json"]


def test_temporary_files_of_killed_writers_are_swept_by_the_next_write_into_their_folder(tmp_path):
    folder = tmp_path / "run"
    folder.mkdir()
    # a real writer killed with SIGKILL inside atomic_path: its temporary file stays behind
    code = ("import os, signal, sys, t2mlab.io as IO\n"
            "with IO.atomic_path(sys.argv[1]) as tmp:\n"
            "    tmp.write_bytes(b'x' * 1000)\n"
            "    os.kill(os.getpid(), signal.SIGKILL)\n")
    proc = subprocess.run([sys.executable, "-c", code, str(folder / "checkpoint.pt")], cwd=ROOT,
                          env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert proc.returncode == -signal.SIGKILL
    left = [p.name for p in folder.iterdir()]
    assert len(left) == 1 and left[0].startswith(".checkpoint.pt.t2m-") and left[0].endswith(".tmp")
    # names this sweep must not touch: a live process's, another machine's, and not ours at all
    live = f".losses.csv.t2m-{IO._HOST}-{os.getppid()}-abc123.tmp"
    other_host = f".losses.csv.t2m-{IO._HOST}x-999999-abc123.tmp"  # a pid is only known on its own host
    foreign = ".notes.txt.swp"
    for name in (live, other_host, foreign):
        (folder / name).write_text("keep")
    IO.write_json(folder / "DONE", {"ok": True})  # the first write into the folder in this process
    assert sorted(p.name for p in folder.iterdir()) == sorted(["DONE", live, other_host, foreign])


def test_a_picture_writer_keeps_the_suffix_of_its_target(tmp_path):
    from t2mlab.viz.style import atomic_output

    with atomic_output(tmp_path / "walk.gif") as tmp:
        assert tmp.suffix == ".gif" and tmp.name.startswith(".walk.gif.t2m-")
        tmp.write_bytes(b"GIF89a")
    assert (tmp_path / "walk.gif").read_bytes() == b"GIF89a"
    assert [p.name for p in tmp_path.iterdir()] == ["walk.gif"]
