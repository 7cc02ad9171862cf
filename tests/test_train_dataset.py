"""The training datasets reproduce the official crops, curriculum filter, normalisation and batching."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from t2mlab.config import preset
from t2mlab.data import HumanML3DFolder, build_items
from t2mlab.text import load_vectors
from t2mlab.train.dataset import (
    EpochBatchSampler, MotionWindowDataset, TextMotionDataset, TextMotionEvalDataset, collate, make_loader,
    run_mean_std,
)


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    from t2mlab.data.synthetic import generate_corpus

    root = tmp_path_factory.mktemp("corpus40")
    generate_corpus(root, motions=40, seed=0, progress=False)
    folder = HumanML3DFolder(root)
    cfg = preset("smoke")
    mean, std = run_mean_std(folder, cfg)
    items = build_items(folder, "train")
    vectors = load_vectors("ppmi_svd", train_tokens=[c.tokens for it in items for c in it.captions], cache_dir=None)
    return folder, cfg, mean, std, items, vectors


def test_meta_std_divides_root_and_contacts_by_25(corpus):
    folder, cfg, mean, std, *_ = corpus
    ratio = folder.std / std
    np.testing.assert_allclose(ratio[:4], 25.0, rtol=1e-5)
    np.testing.assert_allclose(ratio[-4:], 25.0, rtol=1e-5)
    np.testing.assert_allclose(ratio[4:-4], 1.0, rtol=1e-6)
    np.testing.assert_array_equal(mean, folder.mean)


def test_windows_cover_each_official_start_once_and_are_normalised(corpus):
    folder, cfg, mean, std, *_ = corpus
    W = 24
    ds = MotionWindowDataset(folder, "train", mean, std, W)
    lengths = [folder.num_frames(i) for i in folder.split_ids("train")]
    assert len(ds) == sum(T - W for T in lengths if T >= W)  # starts 0..T-W-1 (official count)
    seen = {ds.locate(i) for i in range(len(ds))}
    assert len(seen) == len(ds)  # every window exactly once
    k = len(ds) // 2
    motion_no, start = ds.locate(k)
    raw = folder.features(ds.ids[motion_no])[start : start + W]
    np.testing.assert_allclose(ds[k]["motion"], (raw - mean) / std, rtol=1e-5, atol=1e-5)


def test_official_window_indexing_duplicates_first_and_drops_last(corpus):
    folder, cfg, mean, std, *_ = corpus
    ds = MotionWindowDataset(folder, "train", mean, std, 24, official_indexing=True)
    assert ds.locate(0) == ds.locate(1) == (0, 0)
    located = {ds.locate(i) for i in range(len(ds))}
    last = (len(ds.ids) - 1, int(ds.cumsum[-1] - ds.cumsum[-2]) - 1)
    assert last not in located
    assert len(located) == len(ds) - 1


def _train_ds(corpus, **kw):
    folder, cfg, mean, std, items, vectors = corpus
    return TextMotionDataset(folder, items, vectors, mean, std, seed=3, **kw)


def test_reset_max_len_keeps_exactly_items_at_least_that_long(corpus):
    ds = _train_ds(corpus)
    lengths = sorted(it.length for it in corpus[4])
    for L in (40, 80, 120, 160):
        ds.reset_max_len(L)
        assert len(ds) == sum(1 for x in lengths if x >= L)
        assert all(ds.items[ds.pointer + i].length >= L for i in range(len(ds)))
        sample = ds[0]
        assert sample["motion"].shape == (L, 263)
    assert len(_train_ds(corpus)) == len(lengths)  # the initial max_length (20) keeps all


def test_curriculum_crop_follows_the_official_rule():
    ds = TextMotionDataset.__new__(TextMotionDataset)
    ds.max_length, ds.unit_length = 40, 4
    rng = np.random.default_rng(0)
    assert ds.crop(40, rng) == (0, 40)  # T == L: the whole motion, no coin
    assert all(ds.crop(43, rng) == (0, 40) for _ in range(50))  # gap 0: start always 0 (bug kept)
    gap1 = [ds.crop(46, rng) for _ in range(3000)]  # gap 1: 'double' -> (0, 40), 'single' -> n = 44
    double = np.mean([c == (0, 40) for c in gap1])
    assert abs(double - 1 / 3) < 0.04
    assert {m for _, m in gap1} == {40, 44} and all(0 <= s <= 2 for s, m in gap1 if m == 44)
    gap5 = [ds.crop(61, rng) for _ in range(3000)]  # gap 5: n = 60 (2/3) or 56 (1/3), start in [0, T-n]
    assert {m for _, m in gap5} == {56, 60}
    assert abs(np.mean([m == 56 for _, m in gap5]) - 1 / 3) < 0.04
    assert all(0 <= s <= 61 - m for s, m in gap5)
    assert max(s for s, m in gap5 if m == 56) == 5


def test_curriculum_samples_return_the_first_L_frames_of_the_crop(corpus):
    folder, cfg, mean, std, items, vectors = corpus
    ds = _train_ds(corpus)
    ds.reset_max_len(48)
    for i in range(0, len(ds), 7):
        s = ds[i]
        item = ds.items[ds.pointer + i]
        frames = (folder.features(item.source_id)[item.start_frame : item.end_frame] - mean) / std
        starts = [st for st in range(item.length - s["m_len"] + 1)
                  if np.allclose(frames[st : st + 48], s["motion"], atol=1e-4)]
        assert starts, "the sample is no window of its item"
        assert s["m_len"] % 4 == 0 and 48 <= s["m_len"] <= item.length
        assert s["word_emb"].shape == (22, 300) and s["pos_onehot"].shape == (22, 15)


def test_length_labels_are_coin_rounded_lengths(corpus):
    ds = _train_ds(corpus)  # official: max_length stays 20 for the length estimator
    for i in range(len(ds)):
        T = ds.items[i].length
        assert ds[i]["m_len"] in (4 * (T // 4), 4 * (T // 4) - 4)


def test_eval_samples_are_zero_padded_to_196_with_coin_lengths(corpus):
    folder, cfg, mean, std, items, vectors = corpus
    ds = TextMotionEvalDataset(folder, items, vectors, mean, std, seed=1)
    for i in range(0, len(ds), 5):
        s = ds[i]
        T = ds.items[i].length
        assert s["motion"].shape == (196, 263)
        assert s["m_len"] in (4 * (T // 4), 4 * (T // 4) - 4)
        assert not s["motion"][s["m_len"]:].any() and s["motion"][: s["m_len"]].any()
        parts = s["tokens"].split("_")
        assert len(parts) == 22 and parts[0] == "sos/OTHER" and parts[s["cap_len"] - 1] == "eos/OTHER"


def test_collate_sorts_by_caption_length_and_keeps_rows_aligned(corpus):
    ds = _train_ds(corpus)
    samples = [ds[i] for i in range(8)]
    batch = collate(samples)
    assert torch.all(batch["cap_len"][:-1] >= batch["cap_len"][1:])
    for b, idx in enumerate(batch["index"].tolist()):
        src = next(s for s in samples if s["index"] == idx)
        assert torch.equal(batch["motion"][b], torch.from_numpy(src["motion"]))
        assert batch["m_len"][b] == src["m_len"] and batch["caption"][b] == src["caption"]


def test_loader_is_reproducible_and_resumable_mid_epoch(corpus):
    ds = _train_ds(corpus)
    full = [b["index"].tolist() for b in make_loader(ds, 4, seed=5, epoch=2)]
    again = [b["index"].tolist() for b in make_loader(ds, 4, seed=5, epoch=2)]
    tail = [b["index"].tolist() for b in make_loader(ds, 4, seed=5, epoch=2, start_batch=3)]
    other = [b["index"].tolist() for b in make_loader(ds, 4, seed=5, epoch=3)]
    assert full == again and tail == full[3:] and other != full
    assert len(full) == len(ds) // 4  # drop_last
    m1 = next(iter(make_loader(ds, 4, seed=5, epoch=2)))["motion"]
    m2 = next(iter(make_loader(ds, 4, seed=5, epoch=2)))["motion"]
    assert torch.equal(m1, m2)  # random captions and crops are functions of (seed, epoch, index)


def test_sampler_len_matches_its_batches():
    s = EpochBatchSampler(10, 3, seed=0, epoch=0, drop_last=True, start_batch=1)
    assert len(s) == len(list(s)) == 2
    assert len(EpochBatchSampler(10, 3, drop_last=False)) == 4


def test_a_motion_with_nan_features_is_skipped_with_a_warning_not_trained_on(tmp_path):
    import shutil
    import warnings

    from t2mlab.data.synthetic import generate_corpus

    root = generate_corpus(tmp_path / "c", motions=20, seed=0, progress=False)
    folder = HumanML3DFolder(root)
    clean = build_items(folder, "train")
    victim = clean[len(clean) // 2].source_id
    path = root / "new_joint_vecs" / f"{victim}.npy"
    x = np.load(path)
    x[1, 5] = np.nan  # one value, as in HumanML3D's 007975
    path.unlink()
    np.save(path, x)
    with pytest.warns(UserWarning, match=rf"skipped 1 ids of split 'train' whose features hold NaN or inf \({victim}\)"):
        items = build_items(folder, "train")
    assert {it.source_id for it in items} == {it.source_id for it in clean} - {victim}
    with pytest.warns(UserWarning, match=rf"MotionWindowDataset skipped 1 ids .* NaN or inf \({victim}\)"):
        windows = MotionWindowDataset(folder, "train", np.zeros(263, np.float32), np.ones(263, np.float32), window=8)
    assert victim not in windows.ids
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a clean split: no warning
        build_items(folder, "test")
    shutil.rmtree(root)


@pytest.mark.parametrize("dtype", ["float64", "float16", ">f4"])
def test_feature_files_of_another_dtype_or_byte_order_are_read_as_float32(corpus, tmp_path, dtype):
    """A dataset saved with numpy's default float64 (or float16, or big-endian) trains like float32:
    the fast row reader only takes plain little-endian float32 files and the rest are converted."""
    import shutil

    folder, cfg, mean, std, items, vectors = corpus
    root = tmp_path / "other"
    shutil.copytree(folder.root, root)
    ids = folder.split_ids("train")[:3]
    for motion_id in ids:
        path = root / "new_joint_vecs" / f"{motion_id}.npy"
        np.save(path, np.load(path).astype(dtype))
    other = HumanML3DFolder(root)
    for motion_id in ids:
        f = other.features(motion_id)
        assert type(f) is np.ndarray and f.dtype == np.float32  # a real array, not a file-less memmap
        np.testing.assert_array_equal(f, np.load(folder.root / "new_joint_vecs" / f"{motion_id}.npy").astype(
            dtype).astype(np.float32))
    mine = [it for it in build_items(other, "train") if it.source_id in ids]
    for in_memory in (False, True):
        ds = TextMotionDataset(other, mine, vectors, mean, std, seed=3, in_memory=in_memory)
        for i in range(len(ds)):
            assert ds[i]["motion"].dtype == np.float32 and np.isfinite(ds[i]["motion"]).all()


def test_split_seeds_are_distinct_streams_and_the_known_ones_unchanged():
    import numpy as np

    from t2mlab.train.dataset import split_seed

    # the dataset's own splits keep their codes (committed numbers depend on them)
    for code, split in enumerate(("train", "val", "test", "train_val", "all"), start=1):
        assert split_seed(7, split) == int(np.random.SeedSequence([7, code]).generate_state(1)[0])
    # custom split files: one stream per name, apart from the known ones, the same on every call
    seeds = {split: split_seed(7, split) for split in ("train", "val", "test", "train_val", "all", "hard", "easy")}
    assert len(set(seeds.values())) == len(seeds)
    assert split_seed(7, "hard") == seeds["hard"] and split_seed(8, "hard") != seeds["hard"]


def test_too_small_splits_name_the_setting_to_change(corpus, tmp_path):
    # audit: "lower the batch size" named no key, and an empty val.txt was called "no motion longer than the window"
    import shutil

    from t2mlab.errors import T2MLabError

    folder, cfg, mean, std, *_ = corpus
    ds = MotionWindowDataset(folder, "val", mean, std, cfg.autoencoder.window)
    with pytest.raises(T2MLabError, match=r"fewer than one batch of 100000; lower length.batch_size or use a bigger"):
        make_loader(ds, 100000, batch_key="length.batch_size")
    copy = shutil.copytree(folder.root, tmp_path / "copy")
    (copy / "val.txt").write_text("")
    with pytest.raises(T2MLabError, match=r"split 'val' of .* lists no motions \(val.txt is empty\)"):
        MotionWindowDataset(HumanML3DFolder(copy), "val", mean, std, cfg.autoencoder.window)
    with pytest.raises(T2MLabError, match="no motion longer than the autoencoder window of 100000 frames"):
        MotionWindowDataset(folder, "val", mean, std, 100000)
