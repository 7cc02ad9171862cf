"""The evaluator as an instrument: it learns to match, it is trained once and cached, it loads the official layout."""

import hashlib
import re
import shutil

from pathlib import Path

import numpy as np
import pytest
import torch

from t2mlab.config import preset
from t2mlab.data import HumanML3DFolder, build_items
from t2mlab.data.synthetic import generate_corpus
from t2mlab.errors import T2MLabError
from t2mlab.eval import evaluator as E
from t2mlab.models import build_evaluator, build_movement_autoencoder
from t2mlab.provenance import data_fingerprint, state_sha256
from t2mlab.train import StageStopped
from t2mlab.train.dataset import make_loader, text_datasets

SMOKE = ["train.device=cpu"]


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    return generate_corpus(tmp_path_factory.mktemp("corpus") / "c", motions=40, seed=0, progress=False)


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("evaluators")


@pytest.fixture(scope="module")
def smoke_evaluator(corpus, cache):
    return E.train_evaluator(preset("smoke", SMOKE), corpus, cache, progress=False)


def _pairs(handle, cfg, corpus, split):
    folder = HumanML3DFolder(corpus)
    ds = text_datasets(folder, {split: build_items(folder, split)}, handle.vectors, handle.mean, handle.std, cfg,
                       kind="eval")[split]
    batch = next(iter(make_loader(ds, len(ds), seed=1)))
    text = handle.embed_texts(batch["word_emb"], batch["pos_onehot"], batch["cap_len"])
    motion = handle.embed_motions(batch["motion"], batch["m_len"])
    return text, motion, batch


def test_training_lowers_the_loss_and_pulls_matched_pairs_closer_than_mismatched(corpus, tmp_path):
    # a little wider than smoke and a faster lr, so that 120 steps on 64 items learn something
    cfg = preset("smoke", SMOKE + ["train.evaluator_max_steps=120", "evaluator.lr=1e-3", "evaluator.batch_size=8",
                                   "evaluator.text_hidden=32", "evaluator.motion_hidden=32", "evaluator.coemb=16"])
    handle = E.train_evaluator(cfg, corpus, tmp_path, progress=False)
    loss = handle.info["train_log"]["loss"]
    assert len(loss) == 120
    assert np.mean(loss[-20:]) < 0.8 * np.mean(loss[:20])
    text, motion, _ = _pairs(handle, cfg, corpus, "train")
    dist = np.linalg.norm(text[:, None] - motion[None], axis=2)  # (B, B)
    matched = dist.diagonal().mean()
    mismatched = dist[~np.eye(len(dist), dtype=bool)].mean()
    assert matched < 0.8 * mismatched
    # best-val selection: the kept state is the one with the lowest recorded val loss
    log = handle.info["train_log"]
    assert log["best_val_loss"] == min(log["val_loss"])


def test_second_call_loads_the_cache_without_training_and_keeps_the_checksum(smoke_evaluator, corpus, cache,
                                                                             monkeypatch):
    cfg = preset("smoke", SMOKE)
    monkeypatch.setattr(E, "_fit", lambda *a, **k: pytest.fail("the cached evaluator was retrained"))
    again = E.train_evaluator(cfg, corpus, cache, progress=False)
    assert again.source == "cache" and smoke_evaluator.source == "trained"
    assert again.checksum == smoke_evaluator.checksum
    assert again.checksum == hashlib.sha256((again.path / E.WEIGHTS_FILE).read_bytes()).hexdigest()
    t1, m1, _ = _pairs(smoke_evaluator, cfg, corpus, "test")
    t2, m2, _ = _pairs(again, cfg, corpus, "test")
    np.testing.assert_array_equal(t1, t2)
    np.testing.assert_array_equal(m1, m2)


def test_the_cache_entry_records_how_the_evaluator_was_trained(smoke_evaluator):
    import json

    import torch

    info = json.loads((smoke_evaluator.path / E.INFO_FILE).read_text())
    now = torch.get_num_threads()
    assert info["trained"]["threads_during_training"] == [now]  # of the encoders ...
    assert info["trained"]["autoencoder_threads_during_training"] == [now]  # ... and of its own autoencoder
    assert "cpu_model" in info["trained"]["machine"] and Path(info["data"]).is_absolute()


def test_cache_key_follows_data_and_evaluator_config_but_not_generator_settings(smoke_evaluator, corpus, cache,
                                                                                tmp_path):
    cfg = preset("smoke", SMOKE)
    fp = data_fingerprint(corpus)

    def key(c, folder_fp=fp):
        return E.evaluator_key(folder_fp, E.evaluator_config_part(c))

    assert key(cfg) == smoke_evaluator.key
    # generator-only settings and the run seed share the evaluator
    for over in (["vae.z_dim=2"], ["train.seed=7"], ["vae.attention=false"], ["text.pos_tags=false"]):
        assert key(preset("smoke", SMOKE + over)) == smoke_evaluator.key, over
    # the evaluator's own settings, its autoencoder and its budget do not
    for over in (["evaluator.margin=5.0"], ["autoencoder.latent=4"], ["train.evaluator_max_steps=4"]):
        assert key(preset("smoke", SMOKE + over)) != smoke_evaluator.key, over
    # changing one caption of the data gives a new key, and a new evaluator
    changed = tmp_path / "changed"
    shutil.copytree(corpus, changed)
    text_file = sorted((changed / "texts").glob("*.txt"))[0]
    text_file.write_text(text_file.read_text().replace("a ", "the ", 1))
    assert data_fingerprint(changed) != fp
    other = E.train_evaluator(cfg, changed, cache, progress=False)
    assert other.source == "trained" and other.key != smoke_evaluator.key and other.path != smoke_evaluator.path


def test_given_movement_encoder_is_used_frozen_and_keyed(corpus, cache):
    cfg = preset("smoke", SMOKE)
    torch.manual_seed(3)
    enc, _ = build_movement_autoencoder(cfg)
    handle = E.train_evaluator(cfg, corpus, cache, movement_encoder=enc, progress=False)
    for (name, a), b in zip(enc.state_dict().items(), handle.movement_encoder.state_dict().values()):
        torch.testing.assert_close(a, b, msg=name)
    with torch.no_grad():
        enc.main[0].weight.add_(0.1)
    assert E.evaluator_key(data_fingerprint(corpus), E.evaluator_config_part(
        cfg, movement_encoder_sha=state_sha256(enc))) != handle.key


def test_official_layout_checkpoint_loads_into_a_handle(tmp_path, rng):
    cfg = preset("smoke", SMOKE)
    torch.manual_seed(0)
    text, motion = build_evaluator(cfg)
    enc, _ = build_movement_autoencoder(cfg)
    opt = torch.optim.Adam(text.parameters())
    state = {"text_encoder": text.state_dict(), "motion_encoder": motion.state_dict(),
             "movement_encoder": enc.state_dict(), "opt_text_encoder": opt.state_dict(),
             "opt_motion_encoder": opt.state_dict(), "epoch": 3, "iter": 10}
    path = tmp_path / "text_mot_match" / "model" / "finest.tar"
    path.parent.mkdir(parents=True)
    torch.save(state, path)
    handle = E.load_evaluator(path, cfg)
    assert handle.source == "official"
    assert handle.checksum == hashlib.sha256(path.read_bytes()).hexdigest()
    # embeddings equal the official computation with the original modules
    B, D = 5, cfg.data.dim_pose
    m_lens = np.array([148, 40, 120, 64, 88])  # < 188: embed_motions crops, the reference does not
    mo = rng.standard_normal((B, 196, D)).astype(np.float32)
    mo[np.arange(196)[None, :] >= m_lens[:, None]] = 0.0
    enc.eval(), motion.eval(), text.eval()
    with torch.no_grad():
        codes = enc(torch.from_numpy(mo)[..., :-4])
        want = motion(codes, torch.from_numpy(m_lens // 4)).numpy()
        we = torch.from_numpy(rng.standard_normal((B, 22, cfg.text.word_dim)).astype(np.float32))
        po = torch.zeros(B, 22, cfg.text.pos_dim)
        cl = torch.tensor([22, 9, 5, 12, 3])
        want_text = text(we, po, cl).numpy()
    np.testing.assert_allclose(handle.embed_motions(mo, m_lens), want, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(handle.embed_texts(we, po, cl), want_text, rtol=1e-5, atol=1e-5)
    # a file in another layout is refused with a clear error
    del state["motion_encoder"]
    torch.save(state, tmp_path / "bad.tar")
    with pytest.raises(T2MLabError, match="motion_encoder"):
        E.load_evaluator(tmp_path / "bad.tar", cfg)


def test_embed_motions_undoes_the_length_resort_and_is_batch_independent(smoke_evaluator, rng):
    D = smoke_evaluator.dim_pose
    m_lens = np.array([60, 196, 36, 120, 120, 88, 44])
    mo = rng.standard_normal((len(m_lens), 196, D)).astype(np.float32)
    mo[np.arange(196)[None, :] >= m_lens[:, None]] = 0.0
    full = smoke_evaluator.embed_motions(mo, m_lens)
    one_by_one = np.concatenate([smoke_evaluator.embed_motions(mo[i:i + 1], m_lens[i:i + 1])
                                 for i in range(len(m_lens))])
    np.testing.assert_allclose(full, one_by_one, rtol=1e-5, atol=1e-5)
    perm = rng.permutation(len(m_lens))
    np.testing.assert_allclose(smoke_evaluator.embed_motions(mo[perm], m_lens[perm], batch_size=3), full[perm],
                               rtol=1e-5, atol=1e-5)


def test_embed_rejects_bad_motions(smoke_evaluator):
    D = smoke_evaluator.dim_pose
    with pytest.raises(T2MLabError, match=f"{D}"):
        smoke_evaluator.embed_motions(np.zeros((2, 196, D - 1), np.float32), [40, 40])
    bad = np.zeros((2, 196, D), np.float32)
    bad[0, 0, 0] = np.nan
    with pytest.raises(T2MLabError, match="NaN"):
        smoke_evaluator.embed_motions(bad, [40, 40])
    with pytest.raises(T2MLabError, match="m_lens"):
        smoke_evaluator.embed_motions(np.zeros((2, 196, D), np.float32), [40, 200])


def test_corrupted_cached_weights_are_refused(smoke_evaluator, tmp_path):
    entry = tmp_path / "entry"
    shutil.copytree(smoke_evaluator.path, entry)
    with open(entry / E.WEIGHTS_FILE, "ab") as fh:
        fh.write(b"x")
    with pytest.raises(T2MLabError, match="checksum"):
        E.load_evaluator(entry)
    assert E.load_evaluator(smoke_evaluator.path).checksum == smoke_evaluator.checksum


def test_a_damaged_cache_entry_mean_is_one_clear_error_naming_the_file_and_the_fix(smoke_evaluator):
    entry = smoke_evaluator.path
    damaged = entry.parent / "damaged-entry"
    shutil.copytree(entry, damaged)
    mean = damaged / "meta" / "mean.npy"
    mean.write_bytes(mean.read_bytes()[:20])  # truncated inside the header
    with pytest.raises(T2MLabError, match=r"mean\.npy.*delete .*damaged-entry"):
        E.load_cached_evaluator(damaged, preset("smoke", SMOKE))
    mean.unlink()
    with pytest.raises(T2MLabError, match=r"mean\.npy does not exist.*delete .*damaged-entry"):
        E.load_cached_evaluator(damaged, preset("smoke", SMOKE))


RESUME = SMOKE + ["train.evaluator_max_steps=12", "evaluator.batch_size=16"]  # 3 epochs of 4 steps: validations, best state


@pytest.fixture(scope="module")
def uninterrupted(corpus, tmp_path_factory):
    return E.train_evaluator(preset("smoke", RESUME), corpus, tmp_path_factory.mktemp("uninterrupted"),
                             progress=False)


@pytest.mark.parametrize("stop_stage, stop_step, error", [("autoencoder", 2, KeyboardInterrupt),
                                                          ("evaluator", 5, StageStopped),
                                                          ("evaluator", 10, StageStopped)])
def test_interrupted_evaluator_resumes_to_bit_identical_weights(uninterrupted, corpus, tmp_path, stop_stage,
                                                                stop_step, error):
    cfg = preset("smoke", RESUME)
    key = uninterrupted.key
    stale = tmp_path / f".evaluator-{key}.k3x9q_2a"  # what older versions left behind after a kill
    (stale / "autoencoder").mkdir(parents=True)

    def stop(stage, step, losses):
        if (stage, step) == (stop_stage, stop_step):
            raise error(f"simulated kill at {stage} step {step}")

    with pytest.raises(error):
        E.train_evaluator(cfg, corpus, tmp_path, progress=False, checkpoint_every=2, hook=stop)
    partial = tmp_path / f".evaluator-{key}{E.PARTIAL_SUFFIX}"
    assert partial.is_dir() and not (tmp_path / f"evaluator-{key}").exists()  # kept, not published
    assert (partial / E.FIT_CHECKPOINT).is_file() == (stop_stage == "evaluator")
    seen = []
    again = E.train_evaluator(cfg, corpus, tmp_path, progress=False, checkpoint_every=2,
                              hook=lambda stage, step, losses: seen.append((stage, step)))
    assert again.source == "trained" and again.checksum == uninterrupted.checksum  # bit-identical weights
    assert again.info["train_log"]["loss"] == uninterrupted.info["train_log"]["loss"]
    assert again.info["train_log"]["val_loss"] == uninterrupted.info["train_log"]["val_loss"]
    resumed_at = stop_step - stop_step % 2 + 1  # the step after the last checkpoint
    first = [s for st, s in seen if st == stop_stage][0]
    assert first == resumed_at  # finished steps are not redone
    if stop_stage == "evaluator":
        assert not [s for st, s in seen if st == "autoencoder"]  # the finished autoencoder is reused
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"evaluator-{key}"]  # no temp folder is left
    assert sorted(p.name for p in again.path.iterdir()) == sorted(p.name for p in uninterrupted.path.iterdir())


def test_a_kill_after_the_last_step_but_before_the_entry_is_written_redoes_no_training(
        uninterrupted, corpus, tmp_path, monkeypatch):
    cfg = preset("smoke", RESUME)
    real_save_npy = E.save_npy

    def killed(*args, **kwargs):
        raise KeyboardInterrupt  # the weights are saved, the entry's other files and evaluator.json not yet

    monkeypatch.setattr(E, "save_npy", killed)
    with pytest.raises(KeyboardInterrupt):
        E.train_evaluator(cfg, corpus, tmp_path, progress=False, checkpoint_every=2)
    monkeypatch.setattr(E, "save_npy", real_save_npy)
    seen = []
    again = E.train_evaluator(cfg, corpus, tmp_path, progress=False, checkpoint_every=2,
                              hook=lambda stage, step, losses: seen.append((stage, step)))
    assert seen == []  # neither the autoencoder nor the encoders train again
    assert again.checksum == uninterrupted.checksum
    assert again.info["train_log"]["val_loss"] == uninterrupted.info["train_log"]["val_loss"]


def test_twins_training_the_same_evaluator_train_it_once(uninterrupted, corpus, tmp_path):
    from concurrent.futures import ThreadPoolExecutor

    cfg = preset("smoke", RESUME)
    with ThreadPoolExecutor(2) as pool:  # flock: separate opens exclude each other, threads too
        handles = list(pool.map(lambda _: E.train_evaluator(cfg, corpus, tmp_path, progress=False), range(2)))
    assert sorted(h.source for h in handles) == ["cache", "trained"]
    assert {h.checksum for h in handles} == {uninterrupted.checksum}
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"evaluator-{uninterrupted.key}"]


def test_a_mistake_before_any_training_leaves_no_work_folder(corpus, tmp_path):
    cfg = preset("smoke", SMOKE + ["text.vectors=glove:/nonexistent/glove.txt"])
    enc, _ = build_movement_autoencoder(cfg)  # given: nothing is trained before the vectors are read
    with pytest.raises(T2MLabError, match="does not exist"):
        E.train_evaluator(cfg, corpus, tmp_path, movement_encoder=enc, progress=False)
    assert list(tmp_path.iterdir()) == []


def test_a_diverging_evaluator_loss_stops_without_publishing(corpus, tmp_path, monkeypatch):
    real = E.contrastive_loss
    monkeypatch.setattr(E, "contrastive_loss", lambda *a, **k: {n: x * float("nan") for n, x in real(*a, **k).items()})
    with pytest.raises(T2MLabError, match=r"evaluator's training loss became nan at step 1, .*lower evaluator.lr"):
        E.train_evaluator(preset("smoke", SMOKE), corpus, tmp_path, progress=False)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith("evaluator-")]  # nothing published


@pytest.mark.parametrize("stop_stage, damaged", [("evaluator", E.FIT_CHECKPOINT),
                                                      ("autoencoder", "autoencoder/autoencoder/checkpoint.pt")])
def test_a_damaged_checkpoint_in_the_evaluator_work_folder_says_to_delete_that_folder(corpus, tmp_path, stop_stage,
                                                                                      damaged):
    cfg = preset("smoke", RESUME)

    def stop(stage, step, losses):
        if (stage, step) == (stop_stage, 5 if stage == "evaluator" else 2):
            raise StageStopped("simulated kill")

    with pytest.raises(StageStopped):
        E.train_evaluator(cfg, corpus, tmp_path, progress=False, checkpoint_every=2, hook=stop)
    partial = next(tmp_path.glob(f".evaluator-*{E.PARTIAL_SUFFIX}"))
    (partial / damaged).write_bytes(b"garbage")
    with pytest.raises(T2MLabError, match=rf"delete {re.escape(str(partial))}.* retrain"):
        E.train_evaluator(cfg, corpus, tmp_path, progress=False, checkpoint_every=2)


def test_an_unwritable_cache_is_one_clear_error_before_training(corpus, tmp_path, monkeypatch):
    (tmp_path / "afile").write_text("x")
    monkeypatch.setattr(E, "_fit", lambda *a, **k: pytest.fail("trained before checking the cache folder"))
    with pytest.raises(T2MLabError, match=r"the evaluator cache folder .* cannot be created: .*afile is a file"):
        E.train_evaluator(preset("smoke", SMOKE), corpus, tmp_path / "afile" / "evaluators", progress=False)


@pytest.mark.parametrize("source", ["ppmi", "glove"])
def test_the_evaluator_builds_its_word_vectors_as_a_run_does(corpus, tmp_path, source):
    from t2mlab.text.vectors import _caption_words
    from t2mlab.train.runner import prepare_run

    overrides = SMOKE
    if source == "glove":  # a GloVe file with every word of every split: val/test-only words get their own rows
        folder = HumanML3DFolder(corpus)
        words = {w for s in ("train", "val", "test") for it in build_items(folder, s) for c in it.captions
                 for w in _caption_words(c.tokens)}
        rng = np.random.default_rng(0)
        glove = tmp_path / "glove.txt"
        dim = preset("smoke").text.word_dim
        glove.write_text("".join(f"{w} {' '.join(f'{x:.4f}' for x in rng.normal(size=dim))}\n" for w in sorted(words)))
        overrides = SMOKE + [f"text.vectors=glove:{glove}"]
    cfg = preset("smoke", overrides + ["train.seed=7"])
    run = prepare_run(cfg, corpus, tmp_path / "run").vectors
    ev = E.evaluator_vectors(HumanML3DFolder(corpus), cfg, seed=7)
    assert ev.words == run.words
    np.testing.assert_array_equal(ev.matrix, run.matrix)
    if source == "glove":
        test_only = {w for it in build_items(HumanML3DFolder(corpus), "test") for c in it.captions
                     for w in _caption_words(c.tokens)} - {w for it in build_items(HumanML3DFolder(corpus), "train")
                                                           for c in it.captions for w in _caption_words(c.tokens)}
        assert test_only and test_only <= set(ev.words)  # not unk in the evaluator either
