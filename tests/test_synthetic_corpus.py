"""The procedural corpus is written in the HumanML3D layout, deterministically, with consistent mirrors."""

import hashlib
from pathlib import Path

import numpy as np
import pytest

from t2mlab.data.check import check_dataset
from t2mlab.data.humanml3d import HumanML3DFolder
from t2mlab.data.synthetic import SynthConfig, cli_data_synth, corpus_stats, generate_corpus
from t2mlab.errors import T2MLabError
from t2mlab.representation import mirror_joints

N = 24


def _digest(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def corpus(tmp_path_factory) -> Path:
    return generate_corpus(tmp_path_factory.mktemp("synth") / "c", motions=N, seed=5, progress=False)


def test_the_humanml3d_reader_reads_the_corpus(corpus):
    folder = HumanML3DFolder(corpus)
    assert folder.dim == 263 and folder.joints_num == 22
    ids = folder.split_ids("all")
    assert len(ids) == 2 * N and sum(i.startswith("M") for i in ids) == N
    for mid in ids[:6]:
        f = folder.features(mid)
        assert f.dtype == np.float32 and f.shape[1] == 263 and 40 <= f.shape[0] <= 196
        assert folder.joints(mid).shape == (f.shape[0], 22, 3)
        caps = folder.captions(mid)
        assert len(caps) == 3 and all(c.is_whole and c.tokens for c in caps)
    for name in ("Mean.npy", "Std.npy"):
        assert np.load(corpus / name).shape == (263,)


def test_data_check_passes(corpus):
    report = check_dataset(corpus)
    assert report.ok, report.problems


def test_splits_hold_80_5_15_percent_of_base_ids_with_mirrors_beside_them(corpus):
    folder = HumanML3DFolder(corpus)
    parts = {s: folder.split_ids(s) for s in ("train", "val", "test", "train_val", "all")}
    for ids in parts.values():
        base = {i for i in ids if not i.startswith("M")}
        assert {f"M{i}" for i in base} == {i for i in ids if i.startswith("M")}
    assert len(parts["train"]) + len(parts["val"]) + len(parts["test"]) == 2 * N
    assert len(parts["test"]) == 2 * round(0.15 * N) and len(parts["val"]) == 2 * max(1, round(0.05 * N))
    assert sorted(parts["train_val"]) == sorted(parts["train"] + parts["val"])


def test_same_seed_gives_byte_identical_files_and_another_seed_a_different_corpus(tmp_path, corpus):
    again = generate_corpus(tmp_path / "again", motions=N, seed=5, progress=False)
    assert _digest(again) == _digest(corpus)
    other = generate_corpus(tmp_path / "other", motions=N, seed=6, progress=False)
    d_other = _digest(other)
    same = [k for k, v in _digest(corpus).items() if d_other.get(k) == v]
    assert not [k for k in same if k.endswith(".npy")]


def test_the_corpus_records_how_it_was_made(corpus):
    import json

    rec = json.loads((corpus / "synth.json").read_text())
    assert (rec["motions"], rec["seed"]) == (N, 5) and rec["code_revision"] and rec["machine"]["cpu_model"]
    assert rec["config"] and rec["generator"] == "t2mlab.data.synthetic"


def test_worker_processes_do_not_change_the_files(tmp_path, corpus):
    par = generate_corpus(tmp_path / "par", motions=N, seed=5, progress=False, workers=2)
    assert _digest(par) == _digest(corpus)


def test_mirror_motion_is_the_mirrored_joints_and_swapped_captions(corpus):
    """M<id> is built as HumanML3D builds it: mirror the joints, THEN extract features.

    The target skeleton is slightly asymmetric (left leg 1 cm longer), and the feature
    extraction retargets every clip onto it, so the M clip equals the mirrored clip up to
    that asymmetry (a few cm), not bit for bit -- exactly as in the official data.
    """
    from t2mlab.data.synthetic.corpus import make_item
    from t2mlab.representation import joints_to_features

    folder = HumanML3DFolder(corpus)
    for index in range(4):
        mid = f"{index:06d}"
        raw = make_item(index, 5, keep_motion=True).motion.joints
        np.testing.assert_array_equal(folder.features("M" + mid), joints_to_features(mirror_joints(raw).astype(np.float32)))
        j, mj = folder.joints(mid), folder.joints("M" + mid)
        assert np.abs(mj - mirror_joints(j)).max() < 0.06
        assert (np.abs(mj[:, 0, 0] + j[:, 0, 0]) <= 0.03 + 0.02 * np.abs(j[:, 0, 0])).all()  # root path mirrored
        for c, mc in zip(folder.captions(mid), folder.captions("M" + mid)):
            swap = {"left": "right", "right": "left", "clockwise": "counterclockwise", "counterclockwise": "clockwise"}
            assert list(mc.words) == [swap.get(w, w) for w in c.words]
            assert mc.tags == c.tags


def test_stats_give_length_distribution_and_caption_statistics(corpus):
    s = corpus_stats(corpus)
    assert s["n_motions"] == 2 * N and s["n_captions"] == 6 * N
    assert s["lengths"].shape == (2 * N,) and s["lengths"].min() >= 40
    np.testing.assert_allclose(s["seconds"], s["lengths"] / 20.0)
    assert 5 <= s["caption_words"].min() and s["caption_words"].max() <= 30
    assert s["vocabulary"] == len(s["word_counts"]) and s["pos_counts"]["VERB"] > 0


def test_motion_lengths_vary_with_content(corpus):
    s = corpus_stats(corpus)
    assert s["lengths"].std() > 15  # not a fixed length: text2length has a signal to learn


def test_cli_writes_a_corpus_and_reports(tmp_path, capsys):
    assert cli_data_synth(tmp_path / "cli", motions=20, seed=1) == 0
    assert "motions/s" in capsys.readouterr().out
    assert len(HumanML3DFolder(tmp_path / "cli").split_ids("all")) == 40


@pytest.mark.parametrize("kwargs", [{"motions": 3}, {"motions": 2.5}, {"seed": -1}, {"config": {"style_noise": 1}}])
def test_bad_arguments_are_one_sentence_errors(tmp_path, kwargs):
    with pytest.raises(T2MLabError):
        generate_corpus(tmp_path / "bad", progress=False, **{"motions": 20, **kwargs})


def test_refuses_to_overwrite_an_existing_corpus(corpus):
    with pytest.raises(T2MLabError):
        generate_corpus(corpus, motions=20, seed=5, progress=False)


@pytest.mark.parametrize("bad", [{"style_noise": -1}, {"caption_specificity": 1.5}, {"max_actions": 5},
                                 {"min_frames": 10}, {"captions_per_motion": 0}])
def test_config_knobs_are_validated(bad):
    with pytest.raises(T2MLabError):
        SynthConfig(**bad)


def test_knobs_change_the_corpus():
    from t2mlab.data.synthetic.corpus import make_item

    one = [len(make_item(i, 0, SynthConfig(max_actions=1)).captions[0].tokens) for i in range(30)]
    four = [len(make_item(i, 0, SynthConfig(max_actions=4, action_weights=(0, 0, 0, 1))).captions[0].tokens)
            for i in range(30)]
    assert np.mean(four) > np.mean(one) + 3


def test_written_clips_stay_on_the_floor_and_feet_do_not_skate(corpus):
    """Measured on what a user loads: new_joints and the foot-contact bits of new_joint_vecs."""
    folder = HumanML3DFolder(corpus)
    speeds = []
    for mid in folder.split_ids("all"):
        f, j = folder.features(mid), folder.joints(mid)
        assert j[:, :, 1].min(1).min() > -0.01  # no frame has a joint more than 1 cm below the floor
        for joint, col in ((7, 259), (10, 260), (8, 261), (11, 262)):
            v = np.linalg.norm(np.diff(j[:, joint, [0, 2]], axis=0), axis=-1) * 20.0  # m/s
            speeds.append(v[f[:-1, col] > 0.5])
    speeds = np.concatenate(speeds)
    # Horizontal foot speed while the contact bit is on (real clip 012314: mean 0.10 m/s, p95 0.48 m/s).
    assert speeds.mean() < 0.05 and np.percentile(speeds, 95) < 0.3, (speeds.mean(), np.percentile(speeds, 95))
