"""The HumanML3D on-disk layout: captions, reading, writing, items, sampling, statistics."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest

from t2mlab.data import (
    Caption,
    HumanML3DFolder,
    build_items,
    crop_length,
    denormalize,
    feature_groups,
    format_caption_line,
    item_features,
    length_and_caption_stats,
    make_splits,
    mean_std,
    normalize,
    parse_caption_line,
    random_caption,
    random_crop,
    read_texts,
    training_std,
    write_dataset,
)
from t2mlab.errors import T2MLabError

WALK = Caption("a man walks forward.", ("a/DET", "man/NOUN", "walk/VERB", "forward/ADV"))


def cap(start: float = 0.0, end: float = 0.0, text: str = "a person waves.") -> Caption:
    return Caption(text, ("a/DET", "person/NOUN", "wave/VERB"), start, end)


def small_corpus(rng: np.random.Generator, lengths: dict[str, int], dim: int = 263):
    joints_num = (dim + 1) // 12
    features = {i: rng.normal(size=(t, dim)).astype(np.float32) for i, t in lengths.items()}
    joints = {i: rng.normal(size=(t, joints_num, 3)).astype(np.float32) for i, t in lengths.items()}
    return features, joints


def tree_bytes(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


# --- caption lines ---------------------------------------------------------------------------
@pytest.mark.parametrize(
    "line",
    [
        "a man kicks something or someone with his left leg.#a/DET man/NOUN kick/VERB something/PRON or/CCONJ "
        "someone/PRON with/ADP his/PRON left/ADJ leg/NOUN#0.0#0.0",
        "the person jumps twice.#the/DET person/NOUN jump/VERB twice/ADV#2.5#7.35",
        "turns left#turn/VERB left/ADV#0.0#3.0",
    ],
)
def test_caption_line_parse_then_format_is_identity(line):
    caption = parse_caption_line(line)
    assert format_caption_line(caption) == line
    assert parse_caption_line(format_caption_line(caption)) == caption


def test_caption_fields_are_split_as_official():
    c = parse_caption_line("  the person jumps.#the/DET person/NOUN jump/VERB#1.5#4.0\n")
    assert c.text == "the person jumps."
    assert c.tokens == ("the/DET", "person/NOUN", "jump/VERB")
    assert c.words == ("the", "person", "jump") and c.tags == ("DET", "NOUN", "VERB")
    assert (c.start, c.end, c.is_whole) == (1.5, 4.0, False)


def test_fields_after_the_fourth_are_ignored_like_the_official_loader():
    c = parse_caption_line("walks.#walk/VERB#0.5#2.0#")
    assert (c.text, c.tokens, c.start, c.end) == ("walks.", ("walk/VERB",), 0.5, 2.0)


def test_nan_start_and_end_are_read_as_zero_like_the_official_code():
    c = parse_caption_line("walks.#walk/VERB#nan#nan")
    assert (c.start, c.end, c.is_whole) == (0.0, 0.0, True)


@pytest.mark.parametrize(
    "line, fragment",
    [
        ("walks.#walk/VERB#0.0", "fields"),
        ("walks #1#walk/VERB#0.0#0.0", "word/POS"),  # a '#' in the caption shifts the fields: '1' is no token
        ("walks.#walk#0.0#0.0", "word/POS"),
        ("walks.#walk/VERB/X#0.0#0.0", "word/POS"),
        ("walks.#walk/VERB  fast/ADV#0.0#0.0", "word/POS"),
        ("walks.#walk/VERB#zero#0.0", "not a number"),
        ("walks.#walk/VERB#-1.0#2.0", ">= 0"),
        ("walks.#walk/VERB#0.0#inf", ">= 0"),
    ],
)
def test_malformed_caption_lines_raise_a_clear_error(line, fragment):
    with pytest.raises(T2MLabError, match=fragment):
        parse_caption_line(line)


def test_read_texts_names_file_and_line_of_a_malformed_line(tmp_path):
    path = tmp_path / "000001.txt"
    path.write_text(format_caption_line(WALK) + "\nbroken line without fields\n", encoding="utf-8")
    with pytest.raises(T2MLabError, match=r"000001\.txt, line 2"):
        read_texts(path)


def test_format_refuses_captions_the_line_format_cannot_hold():
    with pytest.raises(T2MLabError, match="'#'"):
        format_caption_line(Caption("one # two", ("one/NUM",)))
    with pytest.raises(T2MLabError, match="word/POS"):
        format_caption_line(Caption("walk", ("walk",)))


# --- writing and reading ---------------------------------------------------------------------
def write_small(root: Path, rng: np.random.Generator, n_base: int = 6, **kwargs) -> dict:
    lengths = {}
    for k in range(n_base):
        lengths[f"{k:06d}"] = 40 + 7 * k
        lengths[f"M{k:06d}"] = 40 + 7 * k
    features, joints = small_corpus(rng, lengths)
    texts = {i: [WALK, cap(0.5, 2.5)] for i in lengths}
    splits = make_splits([f"{k:06d}" for k in range(n_base)], rng)
    write_dataset(root, features=features, joints=joints, texts=texts, splits=splits, **kwargs)
    return {"features": features, "joints": joints, "texts": texts, "splits": splits}


def test_write_then_read_returns_the_same_data_and_rewriting_is_byte_identical(tmp_path, rng):
    data = write_small(tmp_path / "a", rng)
    folder = HumanML3DFolder(tmp_path / "a")
    assert (folder.dataset, folder.dim, folder.joints_num, folder.fps) == ("t2m", 263, 22, 20.0)
    assert folder.ids() == sorted(data["features"])
    for i, x in data["features"].items():
        np.testing.assert_array_equal(folder.features(i), x)
        np.testing.assert_array_equal(folder.joints(i), data["joints"][i])
        assert folder.captions(i) == data["texts"][i]
    for name, ids in data["splits"].items():
        assert folder.split_ids(name) == ids
    ref_mean, ref_std = mean_std(data["features"][i] for i in sorted(data["features"]))
    np.testing.assert_array_equal(folder.mean, ref_mean)
    np.testing.assert_array_equal(folder.std, ref_std)

    ids = folder.ids()
    write_dataset(
        tmp_path / "b",
        features={i: np.array(folder.features(i)) for i in reversed(ids)},  # other dict order
        joints={i: folder.joints(i) for i in ids},
        texts={i: folder.captions(i) for i in ids},
        splits={s: folder.split_ids(s) for s in ("train", "val", "test", "train_val", "all")},
        mean=folder.mean,
        std=folder.std,
    )
    assert tree_bytes(tmp_path / "a") == tree_bytes(tmp_path / "b")


def test_written_npy_files_are_plain_float32_np_save(tmp_path, rng):
    features, _ = small_corpus(rng, {"000001": 45})
    features64 = {"000001": features["000001"].astype(np.float64)}
    write_dataset(tmp_path, features=features64, texts={"000001": [WALK]},
                  splits={"train": ["000001"], "val": [], "test": []})
    buffer = io.BytesIO()
    np.save(buffer, features["000001"])
    assert (tmp_path / "new_joint_vecs" / "000001.npy").read_bytes() == buffer.getvalue()
    assert (tmp_path / "texts" / "000001.txt").read_text() == format_caption_line(WALK) + "\n"
    assert not list(tmp_path.rglob(".*tmp*"))  # temp files were all renamed into place


def test_writer_refuses_an_existing_dataset_unless_overwrite_and_then_drops_stale_ids(tmp_path, rng):
    write_small(tmp_path, rng, n_base=4)
    with pytest.raises(T2MLabError, match="overwrite=True"):
        write_small(tmp_path, rng, n_base=3)
    write_small(tmp_path, rng, n_base=3, overwrite=True)
    folder = HumanML3DFolder(tmp_path)
    assert folder.ids() == sorted(folder.split_ids("all"))
    assert len(folder.ids()) == 6
    assert len(list((tmp_path / "texts").glob("*.txt"))) == 6


@pytest.mark.parametrize("over_an_old_dataset", [True, False])
def test_a_write_stopped_midway_is_refused_by_readers_and_replaced_by_the_next_write(tmp_path, monkeypatch,
                                                                                   over_an_old_dataset):
    from t2mlab.data import humanml3d as H

    root = tmp_path / "data"
    if over_an_old_dataset:
        write_small(root, np.random.default_rng(1), n_base=4)  # 8 old motions, other values
    real_write, calls = H.write_bytes, []

    def killed_after_5(path, data):
        if len(calls) == 5:
            raise KeyboardInterrupt  # stands for a kill: files 1-5 are new, the rest old or missing
        calls.append(path)
        real_write(path, data)

    monkeypatch.setattr(H, "write_bytes", killed_after_5)
    with pytest.raises(KeyboardInterrupt):
        write_small(root, np.random.default_rng(2), n_base=3, overwrite=True)
    monkeypatch.setattr(H, "write_bytes", real_write)
    with pytest.raises(T2MLabError, match=r"is incomplete: writing it stopped.*run the command that wrote it again"):
        HumanML3DFolder(root)
    # the same command again (no overwrite needed: the folder is an unfinished write of ours)
    write_small(root, np.random.default_rng(2), n_base=3)
    write_small(tmp_path / "fresh", np.random.default_rng(2), n_base=3)
    assert tree_bytes(root) == tree_bytes(tmp_path / "fresh")  # the old motions' files are gone too
    assert HumanML3DFolder(root).ids() == HumanML3DFolder(tmp_path / "fresh").ids()
    with pytest.raises(T2MLabError, match="overwrite=True"):  # a finished dataset is protected again
        write_small(root, np.random.default_rng(2), n_base=3)


def test_writer_rejects_inconsistent_inputs(tmp_path, rng):
    features, joints = small_corpus(rng, {"000001": 45})
    ok = dict(features=features, texts={"000001": [WALK]}, splits={"train": ["000001"], "val": [], "test": []})
    with pytest.raises(T2MLabError, match="no captions"):
        write_dataset(tmp_path, **{**ok, "texts": {"000001": []}})
    with pytest.raises(T2MLabError, match="without features"):
        write_dataset(tmp_path, **{**ok, "splits": {"train": ["000001", "000002"], "val": [], "test": []}})
    with pytest.raises(T2MLabError, match=r"\(45, 22, 3\)"):
        write_dataset(tmp_path, **ok, joints={"000001": joints["000001"][:, :21]})
    with pytest.raises(T2MLabError, match="263"):
        write_dataset(tmp_path, **{**ok, "features": {"000001": features["000001"][:, :100]}})
    bad = features["000001"].copy()
    bad[2, 3] = np.nan
    with pytest.raises(T2MLabError, match="NaN"):
        write_dataset(tmp_path, **{**ok, "features": {"000001": bad}})
    with pytest.raises(T2MLabError, match="captions of '000001'.*'#'"):
        write_dataset(tmp_path, **{**ok, "texts": {"000001": [Caption("a # b", ("a/DET",))]}})
    assert not any(tmp_path.iterdir())  # nothing was written by the refused calls


def test_reader_errors_name_the_problem_and_the_fix(tmp_path, rng):
    with pytest.raises(T2MLabError, match="data synth --out DIR"):
        HumanML3DFolder(tmp_path / "nowhere")
    (tmp_path / "texts").mkdir()
    with pytest.raises(T2MLabError, match="new_joint_vecs/"):
        HumanML3DFolder(tmp_path)
    write_small(tmp_path / "d", rng, n_base=3)
    (tmp_path / "d" / "val.txt").unlink()
    folder = HumanML3DFolder(tmp_path / "d")
    with pytest.raises(T2MLabError, match=r"split file .*val\.txt is missing"):
        folder.split_ids("val")
    with pytest.raises(T2MLabError, match="unknown split"):
        folder.split_ids("training")
    with pytest.raises(T2MLabError, match="no features file"):
        folder.features("999999")
    with pytest.raises(T2MLabError, match=r"expected \(T, 251\)"):
        HumanML3DFolder(tmp_path / "d", dataset="kit").features("000000")


def test_dataset_is_detected_from_feature_size_or_folder_name(tmp_path, rng):
    features, joints = small_corpus(rng, {"00001": 30}, dim=251)
    write_dataset(tmp_path / "any", features=features, joints=joints, texts={"00001": [WALK]},
                  splits={"train": ["00001"], "val": [], "test": []})
    kit = HumanML3DFolder(tmp_path / "any")
    assert (kit.dataset, kit.dim, kit.joints_num, kit.fps) == ("kit", 251, 21, 12.5)
    for sub in ("new_joint_vecs", "texts"):
        (tmp_path / "KIT-ML" / sub).mkdir(parents=True)
    assert HumanML3DFolder(tmp_path / "KIT-ML").dataset == "kit"


def test_real_fixture_clip_survives_a_write_read_round_trip(tmp_path, hml3d_fixture):
    feats = np.load(hml3d_fixture / "new_joint_vecs_012314.npy")
    joints = np.load(hml3d_fixture / "new_joints_012314.npy")
    mean, std = np.load(hml3d_fixture / "Mean.npy"), np.load(hml3d_fixture / "Std.npy")
    write_dataset(tmp_path, features={"012314": feats}, joints={"012314": joints},
                  texts={"012314": [cap()]}, splits={"train": ["012314"], "val": [], "test": []},
                  mean=mean, std=std)
    assert (tmp_path / "new_joint_vecs" / "012314.npy").read_bytes() == (
        hml3d_fixture / "new_joint_vecs_012314.npy").read_bytes()
    assert (tmp_path / "Std.npy").read_bytes() == (hml3d_fixture / "Std.npy").read_bytes()
    folder = HumanML3DFolder(tmp_path)
    assert folder.features("012314").shape == (170, 263)
    np.testing.assert_array_equal(folder.joints("012314"), joints)


# --- splits ----------------------------------------------------------------------------------
def test_make_splits_keeps_each_mirror_with_its_original_and_is_seeded():
    base = [f"{k:06d}" for k in range(100)]
    splits = make_splits(base, 7)
    assert [len(splits[s]) for s in ("train", "val", "test")] == [160, 10, 30]
    for name in ("train", "val", "test"):
        ids = set(splits[name])
        assert all(f"M{i}" in ids for i in ids if not i.startswith("M"))
    assert not set(splits["train"]) & set(splits["test"]) and not set(splits["val"]) & set(splits["test"])
    assert splits["train_val"] == sorted(splits["train"] + splits["val"])
    assert splits["all"] == sorted(base + [f"M{i}" for i in base])
    assert make_splits(base, 7) == splits and make_splits(base, np.random.default_rng(8)) != splits
    tiny = make_splits(["a", "b", "c"], 0, mirrors=False)
    assert [len(tiny[s]) for s in ("train", "val", "test")] == [1, 1, 1]


# --- items -----------------------------------------------------------------------------------
def items_corpus(root: Path, rng: np.random.Generator, dim: int = 263, missing_id: bool = False) -> None:
    lengths = {"000001": 100, "000002": 250, "000003": 120, "M000001": 100,
               "000039": 39, "000040": 40, "000199": 199, "000200": 200}
    features, _ = small_corpus(rng, lengths, dim)
    texts = {
        # whole + 3 sub-clips: 0.5-3.0 s -> frames 10:60 (kept), 1.0-2.5 -> 20:50 (30 frames, too short),
        # 1.19-4.0 -> int(23.8)=23 : 80 (57 frames, kept; int() truncates, as official, it does not round)
        "000001": [WALK, cap(0.5, 3.0, "a"), cap(1.0, 2.5, "b"), cap(1.19, 4.0, "c")],
        "000002": [WALK, cap(0.0, 5.0, "d")],  # 250 frames >= 200: skipped, sub-clips included
        "000003": [cap(0.0, 4.0, "e"), cap(2.0, 9.0, "f")],  # no 0#0: no whole item; 2-9 s -> 40:120 (clamped)
        "M000001": [WALK],
        "000039": [WALK], "000040": [WALK], "000199": [WALK], "000200": [WALK],
    }
    write_dataset(root, features=features, texts=texts, splits={"train": sorted(lengths), "val": [], "test": []})
    if missing_id:  # an id without files, which the official loader skips
        (root / "train.txt").write_text("".join(f"{i}\n" for i in [*sorted(lengths), "999999"]))


def folder_ids(root: Path) -> list[str]:
    return HumanML3DFolder(root).ids()


def test_build_items_cuts_subclips_at_20_fps_with_the_0_0_rule_and_the_length_filter(tmp_path, rng):
    items_corpus(tmp_path, rng, missing_id=True)
    with pytest.warns(UserWarning, match="skipped 1 ids"):  # 999999 has no files: skipped, as official
        items = build_items(tmp_path, "train", seed=3)
    summary = sorted((it.source_id, it.start_frame, it.end_frame, tuple(c.text for c in it.captions)) for it in items)
    assert summary == [
        ("000001", 0, 100, (WALK.text,)),
        ("000001", 10, 60, ("a",)),
        ("000001", 23, 80, ("c",)),
        ("000003", 0, 80, ("e",)),
        ("000003", 40, 120, ("f",)),
        ("000040", 0, 40, (WALK.text,)),
        ("000199", 0, 199, (WALK.text,)),
        ("M000001", 0, 100, (WALK.text,)),
    ]
    lengths = [it.length for it in items]
    assert lengths == sorted(lengths)
    for it in items:
        if all(c.is_whole for c in it.captions):  # whole motions keep their id
            assert it.name == it.source_id and it.start_frame == 0
        else:  # sub-clips: one caption, named <letter A-W>_<id>
            assert it.name[0] in "ABCDEFGHIJKLMNOPQRSTUVW" and it.name[1:] == "_" + it.source_id
            assert len(it.captions) == 1
    assert len({it.name for it in items}) == len(items)
    (tmp_path / "train.txt").write_text("".join(f"{i}\n" for i in folder_ids(tmp_path)))
    assert [it.name for it in build_items(tmp_path, "train", seed=3)] == [it.name for it in items]
    folder = HumanML3DFolder(tmp_path)
    sub = next(it for it in items if it.start_frame == 23)
    np.testing.assert_array_equal(item_features(folder, sub), folder.features("000001")[23:80])


def test_kit_subclips_also_use_20_fps_and_the_24_frame_filter(tmp_path, rng):
    items_corpus(tmp_path, rng, dim=251)
    items = build_items(tmp_path, "train")
    spans = {(it.source_id, it.start_frame, it.end_frame) for it in items}
    assert ("000001", 20, 50) in spans  # 1.0-2.5 s at a hard-coded 20 fps: 30 frames >= 24
    assert ("000039", 0, 39) in spans


def test_build_items_rejects_an_unusable_filter_and_an_empty_result(tmp_path, rng):
    items_corpus(tmp_path, rng)
    with pytest.raises(T2MLabError, match="min_len >= 2\\*unit_length"):
        build_items(tmp_path, "train", min_len=4)
    with pytest.raises(T2MLabError, match="no item"):
        build_items(tmp_path, "train", min_len=300, max_len=400)


def test_length_and_caption_stats_count_every_item_caption_once(tmp_path, rng):
    items_corpus(tmp_path, rng)
    stats = length_and_caption_stats(tmp_path, "train")
    assert sorted(stats.lengths.tolist()) == [40, 50, 57, 80, 80, 100, 100, 199]
    assert stats.words_per_caption.tolist().count(4) == 4  # WALK on 000001, 000040, 000199, M000001
    assert stats.vocabulary["walk"] == 4 and stats.vocabulary["wave"] == 4
    assert stats.pos_counts["VERB"] == 8 and stats.pos_counts["ADV"] == 4
    np.testing.assert_allclose(stats.seconds, stats.lengths / 20.0)


# --- sampling --------------------------------------------------------------------------------
def test_crop_length_single_double_coin_has_the_official_two_thirds_frequency():
    rng = np.random.default_rng(0)
    draws = np.array([crop_length(103, rng) for _ in range(30000)])
    assert set(draws.tolist()) == {96, 100}
    assert abs((draws == 100).mean() - 2 / 3) < 0.015
    rng_a, rng_b = np.random.default_rng(1), np.random.default_rng(1)
    assert {crop_length(103, rng_a, unit_length=10) for _ in range(50)} == {100}
    assert rng_a.random() == rng_b.random()  # no coin is thrown when unit_length >= 10
    with pytest.raises(T2MLabError, match="too short"):
        crop_length(3, rng)


def test_random_crop_start_is_uniform_over_every_valid_offset():
    motion = np.arange(10 * 2).reshape(10, 2)
    rng = np.random.default_rng(0)
    starts = [int(random_crop(motion, 8, rng)[0, 0]) // 2 for _ in range(3000)]
    counts = np.bincount(starts, minlength=3)
    assert counts.size == 3 and (np.abs(counts / 3000 - 1 / 3) < 0.04).all()
    crop = random_crop(motion, 8, np.random.default_rng(5))
    np.testing.assert_array_equal(crop, motion[crop[0, 0] // 2 : crop[0, 0] // 2 + 8])
    with pytest.raises(T2MLabError, match="cannot crop"):
        random_crop(motion, 11, rng)


def test_random_caption_picks_uniformly_among_the_item_captions(tmp_path, rng):
    from t2mlab.data import MotionItem

    item = MotionItem("000001", "000001", 0, 50, (cap(text="a"), cap(text="b"), cap(text="c")))
    picks = [random_caption(item, rng).text for _ in range(3000)]
    assert all(abs(picks.count(t) / 3000 - 1 / 3) < 0.04 for t in "abc")


# --- statistics and normalisation ------------------------------------------------------------
def test_mean_std_pools_frames_and_group_averages_the_std_on_a_hand_checked_example():
    a = np.arange(1, 264, dtype=np.float64)  # dim k gets frames {0, 2(k+1)}: mean k+1, std k+1
    first, second = np.zeros((1, 263)), (2 * a)[None]
    with_nan = np.full((3, 263), np.nan)
    mean, std = mean_std([first, with_nan, second])
    np.testing.assert_allclose(mean, a, rtol=1e-6)
    expected = {"root_rot_vel": 1.0, "root_lin_vel": 2.5, "root_y": 4.0, "ric": 36.0,  # mean of 5..67
                "rot6d": 130.5, "local_vel": 226.5, "foot_contact": 261.5}  # 68..193, 194..259, 260..263
    for name, sl in feature_groups(263).items():
        np.testing.assert_allclose(std[sl], expected[name], rtol=1e-6)
    assert mean.dtype == std.dtype == np.float32


def test_mean_std_matches_the_official_concatenate_then_np_std_formula(rng):
    arrays = [rng.normal(0.3, 1.0 + k, size=(20 + 13 * k, 251)).astype(np.float32) for k in range(4)]
    mean, std = mean_std(arrays)
    pooled = np.concatenate(arrays).astype(np.float64)
    ref = pooled.std(axis=0)
    for sl in feature_groups(251).values():
        ref[sl] = ref[sl].mean()
    np.testing.assert_allclose(mean, pooled.mean(axis=0), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(std, ref, rtol=1e-5)


def test_shipped_std_is_constant_per_group_and_training_std_divides_by_25(hml3d_fixture):
    std = np.load(hml3d_fixture / "Std.npy")
    groups = feature_groups(263)
    for sl in groups.values():
        assert np.ptp(std[sl]) == 0.0
    train = training_std(std)
    expected = {"root_rot_vel": 5.13e-4, "root_lin_vel": 6.77e-4, "root_y": 6.15e-3, "foot_contact": 1.424e-2}
    for name, value in expected.items():
        np.testing.assert_allclose(train[groups[name]], value, rtol=2e-3)
    for name in ("ric", "rot6d", "local_vel"):
        np.testing.assert_array_equal(train[groups[name]], std[groups[name]])
    single = training_std(std, official_double_division=False)
    np.testing.assert_allclose(single[:4], std[:4] / 5, rtol=1e-6)
    np.testing.assert_allclose(single[259:], std[259:] / 5, rtol=1e-6)
    before = std.copy()
    training_std(std)
    assert train.dtype == np.float32 and (std == before).all()  # the input is not divided in place


def test_normalize_and_denormalize_are_inverse_and_check_sizes(hml3d_fixture):
    feats = np.load(hml3d_fixture / "new_joint_vecs_012314.npy")
    mean, std = np.load(hml3d_fixture / "Mean.npy"), np.load(hml3d_fixture / "Std.npy")
    train = training_std(std)
    z = normalize(feats, mean, train)
    np.testing.assert_allclose(z, (feats - mean) / train, rtol=1e-6)
    assert -61 < (0 - mean[259]) / train[259] < -58  # a contact of 0 maps to about -60 (§5.5)
    np.testing.assert_allclose(denormalize(z, mean, training_std(std)), feats, atol=1e-5)
    with pytest.raises(T2MLabError, match="263"):
        normalize(feats[:, :251], mean, std)
    with pytest.raises(T2MLabError, match="zero"):
        normalize(feats, mean, np.zeros(263))


def test_reader_reports_corrupt_and_non_npy_files_clearly(tmp_path, rng):
    write_small(tmp_path, rng, n_base=3)
    path = tmp_path / "new_joint_vecs" / "000001.npy"
    path.write_bytes(path.read_bytes()[:300])
    folder = HumanML3DFolder(tmp_path)
    with pytest.raises(T2MLabError, match="not a readable .npy file"):
        folder.features("000001")
    path.write_bytes(b"garbage" * 50)
    with pytest.raises(T2MLabError, match="no NUMPY header"):
        folder.features("000001")
    # build_items skips unreadable motions, as the official try/except does
    with pytest.warns(UserWarning, match="first: 000001"):
        assert all(item.source_id != "000001" for item in build_items(folder, "all"))


def test_build_items_warns_once_about_skipped_unreadable_ids(tmp_path, rng):
    items_corpus(tmp_path, rng, missing_id=True)
    with pytest.warns(UserWarning, match="skipped 1 ids .*first: 999999"):
        build_items(tmp_path, "train")


def test_mean_std_accepts_a_dataset_name_and_rejects_mixed_sizes(rng):
    x = rng.normal(size=(10, 251)).astype(np.float32)
    assert mean_std([x], "kit")[0].shape == (251,)
    with pytest.raises(T2MLabError, match="263"):
        mean_std([x], "t2m")
    with pytest.raises(T2MLabError, match="no finite"):
        mean_std([np.full((3, 263), np.nan)])


def test_normalize_works_on_torch_tensors_too(hml3d_fixture):
    torch = pytest.importorskip("torch")
    feats = np.load(hml3d_fixture / "new_joint_vecs_012314.npy")
    mean, std = np.load(hml3d_fixture / "Mean.npy"), training_std(np.load(hml3d_fixture / "Std.npy"))
    z = normalize(torch.from_numpy(feats)[None], mean, std)  # (1, T, D)
    assert isinstance(z, torch.Tensor) and z.dtype == torch.float32 and z.shape == (1, 170, 263)
    np.testing.assert_allclose(z[0].numpy(), normalize(feats, mean, std), rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(denormalize(z, mean, std)[0].numpy(), feats, atol=1e-5)


def test_caption_accepts_lists_and_ints_and_stores_tuples_and_floats():
    c = Caption("walks.", ["walk/VERB"], 1, 3)
    assert c.tokens == ("walk/VERB",) and (c.start, c.end) == (1.0, 3.0)
    assert format_caption_line(c) == "walks.#walk/VERB#1.0#3.0"
    assert hash(c) == hash(parse_caption_line("walks.#walk/VERB#1.0#3.0"))


@pytest.mark.parametrize("name", ["Mean.npy", "Std.npy"])
def test_non_finite_mean_or_std_is_a_clear_error(tmp_path, rng, name):
    write_small(tmp_path, rng, n_base=3)
    x = np.load(tmp_path / name)
    x[3] = np.nan
    np.save(tmp_path / name, x)
    folder = HumanML3DFolder(tmp_path)
    with pytest.raises(T2MLabError, match=rf"{name} holds NaN or inf values; recompute"):
        folder.mean if name == "Mean.npy" else folder.std


def test_items_for_applies_a_run_configs_length_filter(tmp_path, rng):
    from t2mlab.config import preset
    from t2mlab.data import items_for

    write_small(tmp_path, rng)  # clips of 40 + 7k frames, k = 0..5
    d = preset("smoke", ["data.min_motion_len=50", "data.max_motion_len=70"]).data
    kept = items_for(tmp_path, "all", d)
    assert kept == build_items(tmp_path, "all", min_len=50, max_len=70, unit_length=4)
    assert kept and all(50 <= it.length < 70 for it in kept)


def test_a_caption_without_tokens_is_skipped_with_one_warning_not_a_crash_when_drawn(tmp_path, rng):
    # audit: "a person serves##0.0#0.0" trained two stages, then stopped the VAE whenever it was drawn
    items_corpus(tmp_path, rng)
    path = tmp_path / "texts" / "000001.txt"
    lines = path.read_text().splitlines()
    text, _, start, end = lines[0].split("#")
    path.write_text("\n".join([f"{text}##{start}#{end}", *lines[1:]]) + "\n")
    with pytest.warns(UserWarning, match=r"skipped 1 captions of split 'train' with an empty tokens field "
                                         r"\(first: texts/000001.txt"):
        items = build_items(tmp_path, "train", seed=3)
    assert all(c.tokens for it in items for c in it.captions)
    assert not any(c.text == text and c.start == float(start) for it in items if it.source_id == "000001"
                   for c in it.captions)


def test_the_motions_decide_the_dataset_not_one_damaged_mean(tmp_path, rng):
    # audit: a 251-entry Mean.npy beside 263-d motions made the folder "kit" and every motion "wrong"
    from t2mlab.data.check import check_dataset

    features, joints = small_corpus(rng, {"00001": 30, "00002": 40}, dim=263)
    write_dataset(tmp_path / "d", features=features, joints=joints, texts={k: [WALK] for k in features},
                  splits={"train": list(features), "val": [], "test": []})
    np.save(tmp_path / "d" / "Mean.npy", np.zeros(251, np.float32))
    assert HumanML3DFolder(tmp_path / "d").dataset == "t2m"
    report = check_dataset(tmp_path / "d")
    assert [p.file for p in report.problems if not p.file.endswith(".txt")] == ["Mean.npy"], report.problems
    mean = next(p for p in report.problems if p.file == "Mean.npy")
    assert "shape (251,)" in mean.message and "(263,)" in mean.message


def test_a_byte_order_mark_in_a_split_or_caption_file_is_not_part_of_the_first_id_or_caption(tmp_path, rng):
    # audit: a UTF-8 BOM (Windows editors) made the first id "\ufeff000001", which has no files
    from t2mlab.data.check import check_dataset

    items_corpus(tmp_path, rng)
    for name in ("train.txt", "texts/000001.txt"):
        path = tmp_path / name
        path.write_bytes(b"\xef\xbb\xbf" + path.read_bytes())
    folder = HumanML3DFolder(tmp_path)
    assert folder.split_ids("train")[0] == sorted(folder.split_ids("train"))[0] == "000001"
    assert folder.captions("000001")[0].text == WALK.text
    assert not any("\ufeff" in p.file + p.message for p in check_dataset(tmp_path).problems)
