"""`t2mlab data check`: every injected problem is reported with its file; a clean folder passes."""

from __future__ import annotations

import io
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from t2mlab.data import Caption, check_dataset, cli_data_check, format_report, make_splits, write_dataset
from t2mlab.errors import T2MLabError

WALK = Caption("a man walks forward.", ("a/DET", "man/NOUN", "walk/VERB", "forward/ADV"))
WAVE = Caption("he waves.", ("he/PRON", "wave/VERB"), 0.5, 2.5)
BASE = ["000000", "000001", "000002", "000003"]
LENGTHS = {"000000": 40, "000001": 60, "000002": 80, "000003": 250}


def write_clean(root: Path) -> Path:
    rng = np.random.default_rng(0)
    ids = BASE + [f"M{i}" for i in BASE]
    lengths = {i: LENGTHS[i.lstrip("M")] for i in ids}
    features = {i: rng.normal(size=(t, 263)).astype(np.float32) for i, t in lengths.items()}
    joints = {i: rng.normal(size=(t, 22, 3)).astype(np.float32) for i, t in lengths.items()}
    texts = {i: [WALK, WAVE] for i in ids}
    write_dataset(root, features=features, joints=joints, texts=texts, splits=make_splits(BASE, 0, (0.5, 0.25, 0.25)))
    return root


@pytest.fixture()
def clean(tmp_path) -> Path:
    return write_clean(tmp_path / "ds")


def test_a_clean_folder_passes_with_a_correct_summary(clean):
    report = check_dataset(clean)
    assert report.ok and report.problems == [] and report.warnings == []
    s = report.summary
    assert s["split_counts"] == {"train": 4, "val": 2, "test": 2, "train_val": 6, "all": 8}
    assert (s["motions"], s["mirrored_motions"], s["captions"], s["subclip_captions"]) == (8, 4, 16, 8)
    assert (s["frames_min"], s["frames_median"], s["frames_max"]) == (40, 70.0, 250)
    assert s["total_minutes"] == pytest.approx(2 * (40 + 60 + 80 + 250) / 20 / 60)
    assert s["motions_outside_40_to_199_frames"] == 2
    assert s["vocabulary_size"] == 6  # a man walk forward he wave
    assert s["pos_counts"] == {"VERB": 16, "ADV": 8, "DET": 8, "NOUN": 8, "PRON": 8}
    out = io.StringIO()
    assert cli_data_check(clean, stream=out) == 0
    assert "OK: no problems found" in out.getvalue()


def _replace_line(path: Path, old: str, new: str) -> None:
    path.write_text(path.read_text().replace(old, new, 1))


def _save(path: Path, array) -> None:
    np.save(path, np.asarray(array))


def _nan(root):
    x = np.load(root / "new_joint_vecs/000001.npy")
    x[3, 7] = np.nan
    _save(root / "new_joint_vecs/000001.npy", x)


def _inf(root):
    x = np.load(root / "new_joint_vecs/000001.npy")
    x[0, 0] = np.inf
    _save(root / "new_joint_vecs/000001.npy", x)


def _truncate(root):
    path = root / "new_joint_vecs/000002.npy"
    path.write_bytes(path.read_bytes()[:500])


def _bad_joints(root):
    _save(root / "new_joints/000001.npy", np.zeros((60, 21, 3), np.float32))


# (injection, expected file, fragment of the message)
INJECTIONS = {
    "missing features file": (lambda r: (r / "new_joint_vecs/000001.npy").unlink(), "", "has no new_joint_vecs/000001.npy"),
    "truncated npy": (_truncate, "new_joint_vecs/000002.npy", "corrupt"),
    "garbage npy": (lambda r: (r / "new_joint_vecs/M000002.npy").write_bytes(b"\x00garbage" * 40),
                    "new_joint_vecs/M000002.npy", "no NUMPY header"),
    "wrong feature size": (lambda r: _save(r / "new_joint_vecs/000001.npy", np.zeros((60, 262), np.float32)),
                           "new_joint_vecs/000001.npy", "not (T, 263)"),
    "empty motion": (lambda r: _save(r / "new_joint_vecs/000001.npy", np.zeros((0, 263), np.float32)),
                     "new_joint_vecs/000001.npy", "empty motion"),
    "integer features": (lambda r: _save(r / "new_joint_vecs/000001.npy", np.zeros((60, 263), np.int64)),
                         "new_joint_vecs/000001.npy", "not floating point"),
    "wrong joints shape": (_bad_joints, "new_joints/000001.npy", "not (T, 22, 3)"),
    "joints frame count": (lambda r: _save(r / "new_joints/000001.npy", np.zeros((59, 22, 3), np.float32)),
                           "new_joints/000001.npy", "59 frames but its features have 60"),
    "empty caption": (lambda r: _replace_line(r / "texts/000001.txt", "a man walks forward.#", "#"),
                      "texts/000001.txt:1", "empty caption text"),
    "empty tokens": (lambda r: _replace_line(r / "texts/000001.txt", "#a/DET man/NOUN walk/VERB forward/ADV#", "##"),
                     "texts/000001.txt:1", "empty token list"),
    "token without tag": (lambda r: _replace_line(r / "texts/000001.txt", "man/NOUN", "man"),
                          "texts/000001.txt:1", "word/POS"),
    "unknown tag": (lambda r: _replace_line(r / "texts/000001.txt", "man/NOUN", "man/NOUNISH"),
                    "texts/000001.txt:1", "unknown POS tag 'NOUNISH'"),
    "negative start": (lambda r: _replace_line(r / "texts/000001.txt", "#0.5#2.5", "#-0.5#2.5"),
                       "texts/000001.txt:2", ">= 0"),
    "bad field count": (lambda r: _replace_line(r / "texts/000001.txt", "#0.5#2.5", "#0.5"),
                        "texts/000001.txt:2", "fields"),
    "no captions": (lambda r: (r / "texts/000001.txt").write_text(""), "texts/000001.txt", "no captions"),
    "missing texts": (lambda r: (r / "texts/000001.txt").unlink(), "texts/000001.txt", "missing caption file"),
    "not utf8": (lambda r: (r / "texts/000001.txt").write_bytes(b"\xff\xfe caption"), "texts/000001.txt", "UTF-8"),
    "file in no split": (lambda r: _save(r / "new_joint_vecs/000009.npy", np.zeros((50, 263), np.float32)),
                         "new_joint_vecs/000009.npy", "in no split"),
    "missing split file": (lambda r: (r / "val.txt").unlink(), "val.txt", "missing"),
    "split file is a folder": (lambda r: ((r / "val.txt").unlink(), (r / "val.txt").mkdir()), "val.txt",
                               "is a folder, not a file"),
    "texts is a file": (lambda r: (shutil.rmtree(r / "texts"), (r / "texts").write_text("x")), "texts",
                        "folder texts/ is a file, not a folder"),
    "split leakage": (lambda r: (r / "test.txt").write_text((r / "test.txt").read_text() + "000000\n"),
                      "test.txt", "is also in"),
    "mean missing": (lambda r: (r / "Mean.npy").unlink(), "Mean.npy", "missing"),
    "std wrong shape": (lambda r: _save(r / "Std.npy", np.ones(251, np.float32)), "Std.npy", "is not (263,)"),
    "std zero": (lambda r: _save(r / "Std.npy", np.zeros(263, np.float32)), "Std.npy", "zero or negative std"),
    "std corrupt": (lambda r: (r / "Std.npy").write_bytes(b"not an npy"), "Std.npy", "no NUMPY header"),
    "std truncated": (lambda r: (r / "Std.npy").write_bytes((r / "Std.npy").read_bytes()[:200]), "Std.npy", "corrupt"),
}


@pytest.mark.parametrize("kind", sorted(INJECTIONS))
def test_each_injected_problem_is_reported_with_its_file(kind, clean):
    inject, file, fragment = INJECTIONS[kind]
    inject(clean)
    report = check_dataset(clean)
    assert not report.ok
    hits = [p for p in report.problems if fragment in p.message and (not file or p.file == file)]
    assert hits, f"{kind}: expected a problem on {file!r} mentioning {fragment!r}, got {report.problems}"
    assert cli_data_check(clean, stream=io.StringIO()) == 1


def test_every_problem_is_reported_not_only_the_first(clean, tmp_path):
    chosen = ["truncated npy", "mean missing", "wrong joints shape", "unknown tag", "negative start", "file in no split",
              "std zero", "garbage npy"]
    for kind in chosen:
        INJECTIONS[kind][0](clean)
    report = check_dataset(clean)
    for kind in chosen:
        _, file, fragment = INJECTIONS[kind]
        assert any(p.file == file and fragment in p.message for p in report.problems), kind
    # plus one consequence of the "file in no split" injection: that new motion has no captions
    assert any(p.file == "texts/000009.txt" and p.message.startswith("missing caption file for an existing motion; ")
               for p in report.problems)
    assert len(report.problems) == len(chosen) + 1
    text = format_report(report)
    assert f"FAILED: {len(chosen) + 1} problems found" in text
    for kind in chosen:
        assert INJECTIONS[kind][1] in text
    out = tmp_path / "report.json"
    assert cli_data_check(clean, json_out=out, stream=io.StringIO()) == 1
    saved = json.loads(out.read_text())
    assert saved["ok"] is False and len(saved["problems"]) == len(chosen) + 1


def test_a_split_listing_a_missing_motion_names_the_split_file_and_the_id(clean):
    (clean / "train.txt").write_text((clean / "train.txt").read_text() + "123456\n")
    report = check_dataset(clean)
    assert ("train.txt", "id 123456 has no new_joint_vecs/123456.npy") in report.problems
    assert any(p.file == "train_val.txt" and "union" in p.message for p in report.problems)


@pytest.mark.parametrize("inject, what", [(_nan, "1 NaN and 0 inf"), (_inf, "0 NaN and 1 inf")])
def test_a_features_file_with_nan_or_inf_warns_because_every_reader_skips_it(clean, inject, what):
    """HumanML3D's release ships 007975 and M007975 with a NaN: an unmodified download must pass."""
    from t2mlab.data import build_items

    inject(clean)
    report = check_dataset(clean)
    assert report.ok and cli_data_check(clean, stream=io.StringIO()) == 0
    hits = [w for w in report.warnings if w.file == "new_joint_vecs/000001.npy"]
    assert len(hits) == 1 and what in hits[0].message and "skips this motion" in hits[0].message
    with pytest.warns(UserWarning, match="000001"):  # and the readers do skip it, as the warning says
        split = next(n for n in ("train", "val", "test") if "000001" in (clean / f"{n}.txt").read_text().split())
        items = build_items(clean, split)
    assert items and not any(it.source_id == "000001" for it in items)


def test_non_finite_statistics_are_problems_and_non_finite_joints_a_warning(clean):
    # joints as features: HumanML3D's own 007975 (NaN features) has joints recovered from them, and
    # nothing trains or evaluates on new_joints/, so an unmodified download must still pass
    x = np.load(clean / "new_joints/000001.npy")
    x[2, 3, 1] = np.nan
    _save(clean / "new_joints/000001.npy", x)
    std = np.load(clean / "Std.npy")
    std[5] = np.inf
    _save(clean / "Std.npy", std)
    report = check_dataset(clean)
    assert not report.ok
    assert any(p.file == "new_joints/000001.npy" and "1 NaN" in p.message for p in report.warnings)
    assert not any(p.file == "new_joints/000001.npy" for p in report.problems)
    assert any(p.file == "Std.npy" and "1 inf" in p.message and "recompute" in p.message for p in report.problems)


def test_suspicious_but_legal_content_only_warns(clean):
    _replace_line(clean / "texts/000001.txt", "#0.5#2.5", "#nan#nan")
    x = np.load(clean / "new_joint_vecs/000001.npy").astype(np.float64)
    np.save(clean / "new_joint_vecs/000001.npy", x)
    report = check_dataset(clean)
    assert report.ok
    assert ("texts/000001.txt:2", "NaN start/end; the official code reads it as 0") in report.warnings
    assert any(w.file == "new_joint_vecs/000001.npy" and "float64" in w.message for w in report.warnings)


@pytest.mark.parametrize("old, new, fragment", [
    ("#0.5#2.5", "#2.5#0.5", "not after its start 2.5 s; the loaders drop this sub-clip"),
    ("#0.5#2.5", "#9.0#12.0", "past the motion's 60 frames; the loaders drop this sub-clip"),
    ("#0.5#2.5", "#0.5#2.5#", "1 '#'-separated field(s) after start#end, which the loaders ignore"),
    ("\n", "\n\n", "blank line: t2mlab skips it, the official loader drops the whole motion on it"),
])
def test_lines_the_loaders_handle_are_warnings_not_problems(clean, old, new, fragment):
    _replace_line(clean / "texts/000001.txt", old, new)
    report = check_dataset(clean)
    assert report.ok and any(w.file == "texts/000001.txt:2" and fragment in w.message for w in report.warnings)
    assert cli_data_check(clean, stream=io.StringIO()) == 0


def test_a_folder_a_killed_writer_left_incomplete_is_a_problem_as_for_every_reader(clean):
    # audit: data check said "OK" on it while train refused it
    (clean / ".t2mlab-incomplete").write_text("")
    report = check_dataset(clean)
    assert [p.file for p in report.problems] == [".t2mlab-incomplete"]
    assert "incomplete: writing it stopped before the end" in report.problems[0].message
    assert "data synth --out" in report.problems[0].message
    assert cli_data_check(clean, stream=io.StringIO()) == 1


def test_library_warnings_point_at_the_users_line_not_the_librarys(clean):
    """t2mlab.errors.warn: a notebook shows the cell's line under a warning, however deep the
    library call that noticed the problem (here items_for -> build_items)."""
    import warnings

    from t2mlab.config import preset
    from t2mlab.data import HumanML3DFolder
    from t2mlab.data.items import items_for

    for motion_id in ("000001", "M000001"):
        _replace_line(clean / f"texts/{motion_id}.txt", "#a/DET man/NOUN walk/VERB forward/ADV#", "##")
    folder = HumanML3DFolder(clean)
    split = next(k for k in ("train", "val", "test") if "000001" in folder.split_ids(k))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        items_for(folder, split, preset("smoke").data)
    hits = [w for w in caught if "empty tokens field" in str(w.message)]
    assert hits and all(w.filename == __file__ for w in hits), [(w.filename, w.lineno) for w in hits]


def test_a_file_of_blank_lines_has_no_captions(clean):
    (clean / "texts/000001.txt").write_text("\n  \n")
    report = check_dataset(clean)
    assert ("texts/000001.txt", "no captions; every motion needs at least one caption line") in report.problems


def test_sub_clips_the_length_filter_drops_are_counted_and_the_first_named(clean):
    # the clean folder's 40-frame motions cut their 0.5-2.5 s sub-clip to 30 frames (as official)
    s = check_dataset(clean).summary
    assert s["subclips_outside_filter"] == 2
    assert s["subclips_outside_filter_first"] == ["texts/000000.txt:2 (30 frames)", "texts/M000000.txt:2 (30 frames)"]
    _replace_line(clean / "texts/000001.txt", "#0.5#2.5", "#0.5#1.5")  # 20 frames of a 60-frame motion
    report = check_dataset(clean)
    assert report.ok and report.summary["subclips_outside_filter"] == 3
    assert "texts/000001.txt:2 (20 frames)" in report.summary["subclips_outside_filter_first"]
    assert "sub-clip captions the loaders drop (outside 40 to 199 frames, as the official loader does): 3; first: " \
        in format_report(report)
    # the loaders agree: that sub-clip is no longer an item
    from t2mlab.data import HumanML3DFolder

    split = next(k for k in ("train", "val", "test") if "000001" in HumanML3DFolder(clean).split_ids(k))
    assert report.summary["items"][split]["subclips"] == s["items"][split]["subclips"] - 1


def test_a_missing_folder_is_one_problem_and_a_usage_error_on_the_command_line(tmp_path):
    report = check_dataset(tmp_path / "nowhere")
    assert len(report.problems) == 1 and "data synth --out DIR" in report.problems[0].message
    # the CLI: a wrong path is the user's mistake (exit status 2, as every command), not a problem in a dataset
    with pytest.raises(T2MLabError, match="nowhere does not exist; pass a HumanML3D-layout folder"):
        cli_data_check(tmp_path / "nowhere", stream=io.StringIO())


def test_the_real_fixture_clip_checks_clean(tmp_path, hml3d_fixture):
    write_dataset(
        tmp_path,
        features={"012314": np.load(hml3d_fixture / "new_joint_vecs_012314.npy")},
        joints={"012314": np.load(hml3d_fixture / "new_joints_012314.npy")},
        texts={"012314": [WALK]},
        splits={"train": ["012314"], "val": [], "test": [], "train_val": ["012314"], "all": ["012314"]},
        mean=np.load(hml3d_fixture / "Mean.npy"),
        std=np.load(hml3d_fixture / "Std.npy"),
    )
    report = check_dataset(tmp_path)
    assert report.ok and [(w.file, w.message.split(",")[0]) for w in report.warnings] == [
        ("test.txt", "split file test.txt lists no ids")]  # a training-only folder: said, not a problem
    assert report.summary["total_minutes"] == pytest.approx(170 / 20 / 60)


def test_a_kit_folder_is_checked_against_251_dims_and_21_joints(tmp_path):
    rng = np.random.default_rng(1)
    ids = ["00001", "00002", "00003"]
    write_dataset(
        tmp_path / "KIT-ML",
        features={i: rng.normal(size=(30, 251)).astype(np.float32) for i in ids},
        joints={i: rng.normal(size=(30, 21, 3)).astype(np.float32) for i in ids},
        texts={i: [WALK] for i in ids},
        splits=make_splits(ids, 0, mirrors=False),
    )
    report = check_dataset(tmp_path / "KIT-ML")
    assert report.ok and report.summary["dim"] == 251 and report.summary["fps"] == 12.5
    assert report.summary["motions_outside_24_to_199_frames"] == 0
    report = check_dataset(tmp_path / "KIT-ML", dataset="t2m")
    assert sum("is not (T, 263)" in p.message for p in report.problems) == 3


def _kit_folder(root: Path, texts=None) -> Path:
    rng = np.random.default_rng(1)
    ids = ["00001", "00002", "00003"]
    return write_dataset(
        root,
        features={i: rng.normal(size=(60, 251)).astype(np.float32) for i in ids},
        joints={i: rng.normal(size=(60, 21, 3)).astype(np.float32) for i in ids},
        texts=texts or {i: [WALK] for i in ids},
        splits=make_splits(ids, 0, mirrors=False),
    )


def test_a_kit_folder_checked_as_t2m_says_to_check_it_as_kit_not_to_recompute_every_file(tmp_path):
    # --dataset t2m on a whole KIT-ML folder: every file's fix is --dataset kit (or auto), not "recompute
    # its features" or "restore Mean.npy from the download", which would send a KIT user after sound files
    report = check_dataset(_kit_folder(tmp_path / "KIT-ML"), dataset="t2m")
    shape_problems = [p for p in report.problems if "is not (T, 263)" in p.message or "is not (T, 22, 3)" in p.message
                      or "is not (263,)" in p.message]
    assert len(shape_problems) == 3 + 3 + 2  # features, joints, Mean and Std
    for p in shape_problems:
        assert "--dataset kit" in p.message and "recompute" not in p.message and "restore" not in p.message, p
    # the whole sentence once, a short pointer to it after that (82 files of a real folder repeated it 82 times)
    assert sum("which this folder's motions have" in p.message for p in shape_problems) == 1
    assert check_dataset(tmp_path / "KIT-ML", dataset="kit").ok
    # one stray 251-d file in a HumanML3D folder is that file's problem: it keeps the recompute fix
    clean = write_clean(tmp_path / "ds")
    _save(clean / "new_joint_vecs" / "000001.npy", np.zeros((60, 251), np.float32))
    for dataset in ("auto", "t2m"):
        [p] = [p for p in check_dataset(clean, dataset=dataset).problems if "000001.npy" in p.file]
        assert "recompute" in p.message and "--dataset kit" not in p.message


def test_kit_sub_clip_captions_warn_that_they_are_cut_at_20_fps(tmp_path):
    # the official loader (and t2mlab, for parity) cuts motion[int(start*20):int(end*20)] also for
    # KIT-ML's 12.5 fps motions; a KIT folder's report (headed "12.5 fps") says so once, with the factor
    late = Caption("he waves.", ("he/PRON", "wave/VERB"), 5.0, 8.0)  # frame 100 at 20 fps, past the 60 frames
    texts = {"00001": [WALK, WAVE], "00002": [WALK, late], "00003": [WALK]}
    report = check_dataset(_kit_folder(tmp_path / "KIT-ML", texts))
    assert report.ok
    notes = [w for w in report.warnings if "at 20 fps" in w.message]
    assert len(notes) == 1 and notes[0].file == "texts/00001.txt:2" and "12.5 fps" in notes[0].message
    assert "2 sub-clip caption(s)" in notes[0].message and "1.6" in notes[0].message
    past = [w for w in report.warnings if "past the motion" in w.message]
    assert len(past) == 1 and "12.5 fps" in past[0].message
    # HumanML3D folders (20 fps) get no such note
    clean = write_clean(tmp_path / "ds")
    assert not any("at 20 fps" in w.message for w in check_dataset(clean).warnings)


def test_hidden_files_such_as_macos_metadata_are_only_noted(clean):
    # audit: one "._000001.npy" (macOS metadata of a copied file) gave 3 problems, one a bogus missing caption file
    from t2mlab.data import HumanML3DFolder

    for sub in ("new_joint_vecs", "new_joints", "texts"):
        (clean / sub / f"._000001{'.txt' if sub == 'texts' else '.npy'}").write_bytes(b"\x00\x05\x16\x07 AppleDouble")
    (clean / "new_joint_vecs" / ".DS_Store").write_bytes(b"\x00\x00\x00\x01Bud1")
    report = check_dataset(clean)
    assert report.ok, report.problems
    hidden = sorted(w.file for w in report.warnings if w.message.startswith("hidden file"))
    assert hidden == ["new_joint_vecs/.DS_Store", "new_joint_vecs/._000001.npy", "new_joints/._000001.npy",
                      "texts/._000001.txt"]
    assert not any(i.startswith(".") for i in HumanML3DFolder(clean).ids())


def test_the_summary_counts_the_items_the_loaders_build_and_names_a_motion_they_never_see(clean):
    # audit: a motion whose only caption is a sub-clip shorter than the length filter passed silently
    from t2mlab.data import HumanML3DFolder, build_items

    before = check_dataset(clean)
    folder = HumanML3DFolder(clean)
    for split in ("train", "val", "test"):
        try:
            built = build_items(folder, split)
        except T2MLabError:  # a split of this tiny folder with no item at all
            built = []
        assert before.summary["items"][split] == {"items": len(built),
                                                  "subclips": sum(it.name != it.source_id for it in built)}
    assert before.summary["items"]["train"]["items"] > 0
    assert "items the loaders build: train " in format_report(before)
    train_id = folder.split_ids("train")[0]
    (clean / "texts" / f"{train_id}.txt").write_text("a person waves#a/DET person/NOUN wave/VERB#0.0#0.5\n")
    report = check_dataset(clean)
    assert report.ok  # legal, as in the official loader, but said
    assert any(w.file == f"texts/{train_id}.txt" and "gives no item" in w.message for w in report.warnings)
    assert report.summary["items"]["train"]["items"] < before.summary["items"]["train"]["items"]
