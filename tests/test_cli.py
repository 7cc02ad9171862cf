"""The command line keeps its contract: files in, files out, one-line errors with exit status 2."""

import numpy as np
import pytest

from t2mlab.cli import main
from t2mlab.representation import features_to_joints, joints_to_features


def test_features_then_joints_round_trip_through_the_cli(tmp_path, hml3d_fixture, capsys):
    joints = np.load(hml3d_fixture / "process_input_012314.npy")
    np.save(tmp_path / "joints.npy", joints)
    assert main(["features", str(tmp_path / "joints.npy"), "--out", str(tmp_path / "feats.npy")]) == 0
    feats = np.load(tmp_path / "feats.npy")
    assert feats.shape == (170, 263) and feats.dtype == np.float32
    np.testing.assert_array_equal(feats, joints_to_features(joints, dtype="float32"))
    assert main(["joints", str(tmp_path / "feats.npy"), "--out", str(tmp_path / "back.npy")]) == 0
    np.testing.assert_array_equal(np.load(tmp_path / "back.npy"), features_to_joints(feats))
    out = capsys.readouterr().out
    assert "wrote" in out and "one row fewer" in out and "new_joints/" not in out


def test_features_of_a_datasets_new_joints_say_they_are_not_its_shipped_features(tmp_path, hml3d_fixture, capsys):
    # audit: 170 frames of new_joints/ gave 169 rows up to 1.3e-2 off new_joint_vecs/, without a word
    (tmp_path / "new_joints").mkdir()
    np.save(tmp_path / "new_joints" / "012314.npy", np.load(hml3d_fixture / "new_joints_012314.npy"))
    assert main(["features", str(tmp_path / "new_joints" / "012314.npy"), "--out", str(tmp_path / "f.npy")]) == 0
    assert np.load(tmp_path / "f.npy").shape == (169, 263)
    assert "read new_joint_vecs/ for the dataset's own features" in capsys.readouterr().out


@pytest.mark.parametrize("argv, message", [
    (["generate", "RUN", "a person walks", "-n", "2.5", "--out", "x.npy"], "argument -n: invalid int value: '2.5'"),
    (["train"], "the following arguments are required: --data, --out"),
    (["frobnicate"], "invalid choice: 'frobnicate'"),
])
def test_command_line_syntax_errors_are_one_line_too(capsys, argv, message):
    with pytest.raises(SystemExit) as stop:
        main(argv)
    assert stop.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: python -m t2mlab") and message in err and "\n" not in err and "--help" in err


@pytest.mark.parametrize(
    "argv, message",
    [
        (["features", "MISSING.npy", "--out", "x.npy"], "does not exist"),
        (["joints", "BAD.npy", "--out", "x.npy"], "not a readable .npy"),
        (["features", "FEATS.npy", "--out", "x.npy"], "shape (T, 22, 3)"),
        (["features", "FEATS.npy", "--out", "x.npy"], "that is a (263-d) features array, not joints"),
        (["joints", "JOINTS.npy", "--out", "x.npy"], "holds joint positions (166, 22, 3) (T, J, 3), not features"),
    ],
)
def test_user_mistakes_print_one_line_and_exit_2(tmp_path, monkeypatch, capsys, argv, message):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "BAD.npy").write_bytes(b"not numpy at all")
    np.save(tmp_path / "FEATS.npy", np.zeros((10, 263), np.float32))
    np.save(tmp_path / "JOINTS.npy", np.zeros((166, 22, 3), np.float32))
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and message in err and "\n" not in err


def test_a_pickled_npy_is_refused_not_unpickled(tmp_path, capsys):
    np.save(tmp_path / "obj.npy", np.array([{"a": 1}], dtype=object), allow_pickle=True)
    assert main(["joints", str(tmp_path / "obj.npy"), "--out", str(tmp_path / "x.npy")]) == 2
    assert "pickled" in capsys.readouterr().err


def test_train_rejects_a_zero_thread_count(tmp_path, capsys):
    assert main(["train", "--data", str(tmp_path), "--out", str(tmp_path / "run"), "--threads", "0"]) == 2
    assert "--threads must be at least 1" in capsys.readouterr().err


@pytest.mark.parametrize(
    "make, argv, message",
    [
        ("dir:evd.json", ["evaluate", "NO_RUN", "--data", "NO_DATA", "--out", "evd.json"], "is a folder"),
        ("", ["evaluate", "NO_RUN", "--data", "NO_DATA", "--out", "one_j.npy/r.json"], "is a file, not a folder"),
        ("dir:ev.json.partial", ["evaluate", "NO_RUN", "--data", "NO_DATA", "--out", "ev.json"],
         "ev.json.partial is a folder, but evaluate keeps its finished replications"),
        ("dir:bd.json", ["bench", "--quick", "--out", "bd.json"], "is a folder"),
        ("", ["features", "one_j.npy", "--out", "/proc/x.npy"], "not writable"),
        ("dir:feats.npy", ["features", "one_j.npy", "--out", "feats.npy"], "is a folder"),
        ("", ["features", "one_j.npy", "--out", "one_j.npy/f.npy"], "is a file, not a folder"),
        ("", ["joints", "one_f.npy", "--out", "ydir/"], "names a folder"),
        ("", ["joints", "one_f.npy", "--out", "y.txt"], "must end in .npy"),
        ("", ["train", "--data", "NO_DATA", "--out", "one_j.npy/run"], "is a file, not a folder"),
        ("", ["train", "--data", "NO_DATA", "--out", "one_j.npy"], "existing file"),
    ],
)
def test_a_bad_out_path_is_refused_before_any_work(tmp_path, monkeypatch, capsys, make, argv, message):
    """Every writing sub-command checks --out first: one line, exit 2, nothing written (bench would run minutes)."""
    import t2mlab.bench

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(t2mlab.bench, "run_bench", lambda plan: pytest.fail("bench ran before --out was checked"))
    np.save(tmp_path / "one_j.npy", np.zeros((10, 22, 3), np.float32))
    np.save(tmp_path / "one_f.npy", np.zeros((10, 263), np.float32))
    if make.startswith("dir:"):
        (tmp_path / make[4:]).mkdir()
    before = sorted(p.name for p in tmp_path.rglob("*"))
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and message in err and "\n" not in err
    assert sorted(p.name for p in tmp_path.rglob("*")) == before  # nothing written, no stray temp files


def test_features_and_joints_refuse_a_batch_unless_index_picks_one_cropped_to_its_length(tmp_path, hml3d_fixture, capsys):
    """Both directions treat generate's batches alike: an error naming --index, or motion K cropped by OUT_lengths.npy."""
    clip = np.load(hml3d_fixture / "process_input_012314.npy")[:40].astype(np.float32)  # (40, 22, 3)
    feats = joints_to_features(clip, dtype="float32")  # (39, 263)
    joints_batch = np.stack([clip, np.concatenate([clip[:30], np.repeat(clip[29:30], 10, 0)])])  # (2, 40, 22, 3)
    feats_batch = np.zeros((2, 40, 263), np.float32)
    feats_batch[0, :39], feats_batch[1, :20] = feats, feats[:20]
    np.save(tmp_path / "walk.npy", joints_batch)
    np.save(tmp_path / "walk_features.npy", feats_batch)
    np.save(tmp_path / "walk_lengths.npy", np.array([40, 30]))
    (tmp_path / "walk.json").write_text("{}")  # a hand-made set's record: no checksums to compare
    for argv in (["features", str(tmp_path / "walk.npy")], ["joints", str(tmp_path / "walk_features.npy")]):
        assert main(argv + ["--out", str(tmp_path / "x.npy")]) == 2
        err = capsys.readouterr().err
        assert "holds a batch of 2 motions" in err and "--index K" in err and "\n" not in err.strip()
    assert not (tmp_path / "x.npy").exists()
    assert main(["features", str(tmp_path / "walk.npy"), "--index", "1", "--out", str(tmp_path / "f1.npy")]) == 0
    np.testing.assert_array_equal(np.load(tmp_path / "f1.npy"), joints_to_features(clip[:30], dtype="float32"))
    np.save(tmp_path / "walk_lengths.npy", np.array([39, 20]))
    assert main(["joints", str(tmp_path / "walk_features.npy"), "--index", "1", "--out", str(tmp_path / "j1.npy")]) == 0
    np.testing.assert_array_equal(np.load(tmp_path / "j1.npy"), features_to_joints(feats[:20]))
    assert main(["joints", str(tmp_path / "walk_features.npy"), "--index", "5", "--out", str(tmp_path / "j5.npy")]) == 2
    assert "outside the batch" in capsys.readouterr().err


def test_warnings_print_as_one_line_on_stderr(monkeypatch, capsys, tmp_path):
    import warnings

    import t2mlab.cli as cli

    def handler(args):
        warnings.warn("build_items skipped 1 ids of split 'train' (first: 000000)", stacklevel=2)
        return 0

    monkeypatch.setattr(cli, "_cmd_data_check", handler)
    assert main(["data", "check", str(tmp_path)]) == 0
    assert capsys.readouterr().err == "warning: build_items skipped 1 ids of split 'train' (first: 000000)\n"


def test_generate_takes_a_device_and_checks_it_before_any_work(tmp_path, capsys):
    argv = ["generate", str(tmp_path / "NO_RUN"), "a person walks", "--out", str(tmp_path / "g.npy")]
    assert main(argv + ["--device", "bogus"]) == 2
    assert "unknown device 'bogus'" in capsys.readouterr().err
    assert main(argv + ["--device", "cpu"]) == 2  # the device is fine; the run folder is not
    assert "not a t2mlab run folder" in capsys.readouterr().err


@pytest.mark.parametrize("argv, message", [
    (["--out", "AFILE/x"], "cannot be created: AFILE is a file, not a folder"),
    (["--out", ""], "needs a folder name"),
    (["--out", "AFILE"], "is an existing file"),
    (["--out", "DATASET"], "already holds a dataset; choose an empty folder, or overwrite it (CLI: --force"),
    (["--out", "new", "--workers", "0"], "workers=0 must be a whole number >= 1"),
])
def test_data_synth_checks_its_output_and_workers_before_synthesising(tmp_path, monkeypatch, capsys, argv, message):
    import t2mlab.data.synthetic.corpus as corpus

    monkeypatch.chdir(tmp_path)
    (tmp_path / "AFILE").write_text("x")
    (tmp_path / "DATASET").mkdir()
    (tmp_path / "DATASET" / "Mean.npy").write_bytes(b"")

    def no_synthesis(*a, **k):
        raise AssertionError("the synthesis started before the arguments were checked")

    monkeypatch.setattr(corpus, "build_items", no_synthesis)
    assert main(["data", "synth", "--motions", "20", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and message in err and "\n" not in err


@pytest.mark.parametrize("argv, message", [
    (["train", "--data", "AFILE", "--out", "r"], "dataset folder AFILE is a file, not a folder"),
    (["data", "check", "nope"], "dataset folder nope does not exist"),
    (["data", "check", "AFILE"], "dataset folder AFILE is a file, not a folder"),
    (["features", "ADIR", "--out", "x.npy"], "joints file ADIR is a folder, not a .npy file"),
    (["ablate", "ADIR"], "ablation spec ADIR is a folder, not a spec file"),
])
def test_a_path_of_the_wrong_kind_is_named_as_such_not_as_missing(tmp_path, monkeypatch, capsys, argv, message):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "AFILE").write_text("x")
    (tmp_path / "ADIR").mkdir()
    assert main(argv) == 2  # a usage error, data check included
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and message in err and "\n" not in err


def test_read_json_names_a_folder_as_a_folder(tmp_path):
    from t2mlab.errors import T2MLabError
    from t2mlab.io import read_json

    with pytest.raises(T2MLabError, match="bench report file .* is a folder, not a JSON file"):
        read_json(tmp_path, "bench report")


def test_data_check_takes_the_dataset_kind_and_writes_a_json_report(tmp_path, capsys):
    import json

    from t2mlab.data.synthetic import generate_corpus

    root = generate_corpus(tmp_path / "c", motions=20, seed=0, progress=False)
    out = tmp_path / "report.json"
    assert main(["data", "check", str(root), "--dataset", "t2m", "--json", str(out)]) == 0
    report = json.loads(out.read_text())
    assert report["ok"] is True and report["problems"] == []
    assert main(["data", "check", str(root), "--dataset", "kit"]) == 1  # 263-d features are not KIT's
    assert "251" in capsys.readouterr().out


def _readme_command_lines() -> list[str]:
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    block = text.split("## Command line", 1)[1].split("```", 2)[1]
    return [line for line in block.splitlines() if line.startswith("python -m t2mlab ")]


def _subcommands():
    """(name, parser) of every command and `data` sub-command of ``python -m t2mlab``."""
    import argparse

    from t2mlab.cli import build_parser

    def children(parser):
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                return action.choices
        return {}

    for name, sub in children(build_parser()).items():
        nested = children(sub)
        if nested:
            yield from ((f"{name} {n}", p) for n, p in nested.items())
        else:
            yield name, sub


def test_the_readme_command_reference_lists_every_command_and_flag():
    lines = _readme_command_lines()
    for name, parser in _subcommands():
        mine = [line for line in lines if line.split()[3:3 + len(name.split())] == name.split()]
        assert len(mine) == 1, f"README's Command line block has {len(mine)} lines for `{name}`"
        flags = [o for a in parser._actions for o in a.option_strings if o.startswith("--") and o != "--help"]
        missing = [f for f in flags if f not in mine[0].replace("[", " ").replace("]", " ").split()]
        assert not missing, f"README's `{name}` line lacks {missing}"


@pytest.mark.parametrize("command", ["features", "joints"])
def test_an_out_that_is_the_input_file_is_refused_and_the_input_kept(tmp_path, hml3d_fixture, capsys, command):
    joints = np.load(hml3d_fixture / "process_input_012314.npy")
    data = joints if command == "features" else joints_to_features(joints, dtype="float32")
    path = tmp_path / "in.npy"
    np.save(path, data)
    before = path.read_bytes()
    assert main([command, str(path), "--out", str(tmp_path / "." / "in.npy")]) == 2
    assert "is the input file" in capsys.readouterr().err and path.read_bytes() == before
