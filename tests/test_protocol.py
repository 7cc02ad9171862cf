"""The replicated protocol on a smoke run: records, intervals, seeds, length protocols, provenance."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from t2mlab.config import preset
from t2mlab.data import HumanML3DFolder, build_items
from t2mlab.errors import T2MLabError
from t2mlab.eval import protocol as P
from t2mlab.provenance import data_fingerprint
from t2mlab.train.dataset import TextMotionEvalDataset

R = 3
# the test split of a 40-motion corpus has 12 items: small pools and sets instead of 32/300/100x30
SMALL = dict(batch_size=4, mm_num_samples=5, mm_num_repeats=4, mm_times=2, diversity_times=5, progress=False)


@pytest.fixture(scope="module")
def setup(smoke_protocol_setup):
    return smoke_protocol_setup  # conftest: the 40-motion corpus, a smoke run, the smoke evaluator


@pytest.fixture(scope="module")
def result(setup):
    return P.evaluate(setup["run"], setup["corpus"], setup["ev"], replications=R, seed=5, **SMALL)


def _values(res, model, metric):
    recs = sorted((r for r in res.records if r["model"] == model and r["metric"] == metric),
                  key=lambda r: r["replication"])
    return [r["value"] for r in recs]


def test_records_hold_every_metric_for_every_replication_and_real_motions_lack_multimodality(result):
    model = "run"
    for metric in P.METRICS:
        assert [r["replication"] for r in result.records if r["model"] == model and r["metric"] == metric] == \
            list(range(R)), metric
    gt_metrics = {r["metric"] for r in result.records if r["model"] == P.GT_NAME}
    assert gt_metrics == set(P.METRICS) - {"multimodality"}
    for r in result.records:
        assert set(r) == {"model", "variant", "seed", "replication", "eval_seed", "metric", "value"}
        assert math.isfinite(r["value"])
    # R-precision is a fraction of hits, non-decreasing in k; the real-vs-real FID uses a second pass, so is > 0
    for model in (model, P.GT_NAME):
        t1, t2, t3 = (np.array(_values(result, model, m)) for m in ("top1", "top2", "top3"))
        assert np.all((0 <= t1) & (t1 <= t2) & (t2 <= t3) & (t3 <= 1))
    assert all(v > 0 for v in _values(result, P.GT_NAME, "fid"))


def test_summary_is_mean_plus_minus_1_96_population_std_over_sqrt_r(result):
    for row in result.summary:
        values = np.array(_values(result, row["variant"], row["metric"]))
        assert row["n"] == R
        assert row["mean"] == pytest.approx(values.mean())
        assert row["ci95"] == pytest.approx(1.96 * values.std(ddof=0) / math.sqrt(R))
    mean, half = result.value("run", "fid")
    assert mean == pytest.approx(np.mean(_values(result, "run", "fid")))
    assert "R-precision top-1" in result.table()


def test_same_seed_gives_identical_results_and_another_seed_differs(setup, result):
    again = P.evaluate(setup["run"], setup["corpus"], setup["ev"], replications=R, seed=5, **SMALL)
    assert again.records == result.records
    other = P.evaluate(setup["run"], setup["corpus"], setup["ev"], replications=1, seed=6, **SMALL)
    assert _values(other, "run", "fid")[0] != _values(result, "run", "fid")[0]
    # replications differ from each other (each redraws captions, crops, lengths, samples)
    assert len(set(_values(result, P.GT_NAME, "mm_dist"))) == R
    assert len({r["eval_seed"] for r in result.records}) == R


def test_worker_processes_give_the_same_records(setup, result):
    parallel = P.evaluate(setup["run"], setup["corpus"], setup["ev"], replications=2, seed=5, workers=2, **SMALL)
    assert parallel.records == [r for r in result.records if r["replication"] < 2]


def test_records_do_not_depend_on_the_callers_thread_count(setup, result):
    import torch

    old = torch.get_num_threads()
    torch.set_num_threads(2)  # the CLI's default on a 2-core machine; replications still run on one
    try:
        two = P.evaluate(setup["run"], setup["corpus"], setup["ev"], replications=2, seed=5, workers=1, **SMALL)
    finally:
        torch.set_num_threads(old)
    assert two.records == [r for r in result.records if r["replication"] < 2]
    assert two.provenance["protocol"]["replication_threads"] == P.REPLICATION_THREADS == 1


def test_real_length_protocol_generates_with_the_ground_truth_lengths(setup, result):
    real = P.evaluate(setup["run"], setup["corpus"], setup["ev"], replications=R, seed=5, length_protocol="real",
                      **SMALL)
    ev = setup["ev"]
    folder = HumanML3DFolder(setup["corpus"])
    ds = TextMotionEvalDataset(folder, build_items(folder, "test"), ev.vectors, ev.mean, ev.std,
                               seed=real.replications[0]["data_seed"])
    for rep_real, rep_est in zip(real.replications, result.replications):
        gt_lengths = P._read_pass(ds, rep_real["epochs"]["generation"]).m_len
        assert rep_real["lengths"]["run"]["sha256"] == P._lengths_sha(gt_lengths)
        assert rep_real["lengths"]["run"]["protocol"] == "real"
        assert rep_est["lengths"]["run"]["protocol"] == "estimated"
        assert rep_est["lengths"]["run"]["sha256"] != rep_real["lengths"]["run"]["sha256"]
    # the ground truth does not depend on how the model's lengths are chosen
    assert _values(real, P.GT_NAME, "top1") == _values(result, P.GT_NAME, "top1")
    assert _values(real, "run", "fid") != _values(result, "run", "fid")


def test_a_models_numbers_do_not_depend_on_the_other_models_evaluated_with_it(setup, result):
    both = P.evaluate({"first": setup["run"], "run": setup["run"]}, setup["corpus"], setup["ev"],
                      replications=R, seed=5, **SMALL)
    for metric in P.METRICS:
        assert _values(both, "run", metric) == _values(result, "run", metric)
        assert _values(both, "first", metric) == _values(result, "run", metric)
    assert _values(both, P.GT_NAME, "top1") == _values(result, P.GT_NAME, "top1")


def test_json_written_atomically_with_provenance(setup, result, tmp_path):
    out = tmp_path / "res.json"
    assert P.cli_evaluate(setup["run"], setup["corpus"], 1, out, None, 5, evaluator=setup["ev"], **SMALL) == 0
    saved = json.loads(out.read_text())
    assert not list(tmp_path.glob(".*tmp"))
    prov = saved["provenance"]
    assert prov["evaluator_checksum"] == setup["ev"].checksum
    assert prov["data_fingerprint"] == data_fingerprint(setup["corpus"])
    assert prov["config_hash"] == P.MotionGenerator.from_run(setup["run"]).config_hash
    from t2mlab.config import config_hash, from_dict

    # the whole config, not only its hash, and absolute paths whatever the caller typed
    assert config_hash(from_dict(prov["models"]["run"]["config"])) == prov["config_hash"]
    assert prov["models"]["run"]["run"] == str(setup["run"].resolve()) and prov["data"] == str(setup["corpus"].resolve())
    assert prov["code_revision"]
    assert len(prov["seeds"]["replications"]) == 1 and prov["seeds"]["seed"] == 5
    assert prov["protocol"]["batch_size"] == SMALL["batch_size"]
    assert prov["models"]["run"]["length_protocol"] == "estimated"
    # which weights were scored: their hash, each stage's hash and how it was trained, the training data
    from t2mlab.eval.journal import weights_sha256
    from t2mlab.train.loop import done_hash

    gen, model = P.MotionGenerator.from_run(setup["run"]), prov["models"]["run"]
    assert model["weights_sha256"] == weights_sha256(gen.vae, gen.decoder, gen.length_estimator)
    assert {s: v["hash"] for s, v in model["stages"].items()} == {
        s: done_hash(setup["run"], s) for s in ("autoencoder", "length", "vae")}
    assert model["stages"]["vae"]["trained"]["code_revision"] and model["stages"]["vae"]["threads_during_training"]
    run_prov = json.loads((setup["run"] / "provenance.json").read_text())
    assert model["trained_on"] == {"data": run_prov["data"], "data_fingerprint": run_prov["data_fingerprint"]}
    # the saved records are the per-replication records of the in-memory result
    full = json.loads(json.dumps(result.to_dict()))
    assert full["provenance"]["seeds"]["replications"] == [r["seed"] for r in result.replications]


def test_generated_motions_are_zero_past_their_length(setup):
    gen = P.MotionGenerator.from_run(setup["run"])
    folder = HumanML3DFolder(setup["corpus"])
    ds = TextMotionEvalDataset(folder, build_items(folder, "test"), gen.vectors, gen.mean, gen.std)
    p = P._read_pass(ds, 0)
    import torch

    m_len = np.array([40, 196, 64] * 4)[: len(p.m_len)]
    motion = gen.generate(p.word_emb, p.pos_onehot, p.cap_len, m_len, torch.Generator().manual_seed(0))
    assert motion.shape == (len(m_len), 196, folder.dim)
    for b, n in enumerate(m_len):
        assert np.all(motion[b, n:] == 0) and np.any(motion[b, :n] != 0)


def test_batched_decoding_equals_decoding_each_item_alone(setup, monkeypatch):
    import types

    import torch

    gen = P.MotionGenerator.from_run(setup["run"])
    C = gen.cfg.autoencoder.latent
    codes = torch.randn(4, 49, C, generator=torch.Generator().manual_seed(0))  # fixed "generated" codes

    def fake_generate(word_emb, pos_onehot, cap_len, m_lens, generator=None):
        S = int(torch.as_tensor(m_lens).max()) // 4
        rows = [int(b) for b in word_emb[:, 0, 0]]  # the row number travels in the first feature
        return types.SimpleNamespace(codes=codes[rows, :S], att_weights=None)

    monkeypatch.setattr(gen.vae, "generate", fake_generate)
    E, Pd = gen.cfg.text.word_dim, gen.cfg.text.pos_dim
    word_emb = torch.zeros(4, 22, E)
    word_emb[:, 0, 0] = torch.arange(4.0)
    m_len = np.array([196, 40, 120, 64])
    args = (word_emb, torch.zeros(4, 22, Pd), torch.full((4,), 5))
    batch = gen.generate(*args, m_len, None)
    alone = np.concatenate([gen.generate(*(a[b:b + 1] for a in args), m_len[b:b + 1], None) for b in range(4)])
    np.testing.assert_array_equal(batch, alone)


def test_bad_protocol_arguments_are_clear_errors(setup):
    with pytest.raises(T2MLabError, match="length_protocol"):
        P.evaluate(setup["run"], setup["corpus"], setup["ev"], replications=1, length_protocol="oracle", **SMALL)
    with pytest.raises(T2MLabError, match="pool"):
        P.evaluate(setup["run"], setup["corpus"], setup["ev"], replications=1,
                   **{**SMALL, "batch_size": 32})
    with pytest.raises(T2MLabError, match="out"):
        P.cli_evaluate(setup["run"], setup["corpus"], 1, None, None, 0, evaluator=setup["ev"])
    with pytest.raises(T2MLabError, match=r"seed must be below 2\*\*32, got 4294967296"):
        P.evaluate(setup["run"], setup["corpus"], setup["ev"], replications=1, seed=2**32, **SMALL)


def test_an_official_layout_evaluator_takes_its_vectors_and_normalisation(setup, tmp_path):
    import torch

    from t2mlab.eval.evaluator import load_evaluator

    src = setup["ev"]
    path = tmp_path / "finest.tar"
    torch.save({"text_encoder": src.text_encoder.state_dict(), "motion_encoder": src.motion_encoder.state_dict(),
                "movement_encoder": src.movement_encoder.state_dict()}, path)
    cfg = preset("smoke", ["train.device=cpu"])
    bare = load_evaluator(path, cfg)
    assert bare.vectors is None and bare.mean is None
    # an official evaluator knows GloVe words; a run with t2mlab's PPMI stand-in cannot lend it its vectors
    with pytest.raises(T2MLabError, match=r"official evaluator was trained on GloVe word vectors, but run .* uses "
                                          r"text.vectors=ppmi .*; evaluate a run trained with text.vectors=our_vab"):
        P.evaluate(setup["run"], setup["corpus"], bare, replications=1, seed=5, **SMALL)
    official = load_evaluator(path, cfg, vectors=src.vectors, mean=src.mean, std=src.std)
    res = P.evaluate(setup["run"], setup["corpus"], official, replications=1, seed=5, **SMALL)
    assert res.provenance["evaluator"]["source"] == "official"
    assert res.provenance["evaluator_checksum"] == official.checksum != src.checksum
    # same weights, and the run's vectors and meta statistics equal the cached evaluator's here
    ref = P.evaluate(setup["run"], setup["corpus"], src, replications=1, seed=5, **SMALL)
    assert [r["value"] for r in res.records] == pytest.approx([r["value"] for r in ref.records], rel=1e-6)


def test_an_official_evaluator_sees_the_official_meta_normalisation_whatever_the_run_used(setup, tmp_path):
    """official-t2m-code.md §5.5/§11.1: the official evaluator was trained on the Comp meta statistics
    (Mean.npy; Std.npy with the root and contact dims /25). A run normalised otherwise has its
    motions converted into them, instead of the evaluator being fed the run's statistics."""
    import dataclasses

    import torch

    from t2mlab.eval.evaluator import load_evaluator
    from t2mlab.models.official import official_config
    from t2mlab.train.dataset import run_mean_std

    src = setup["ev"]
    path = tmp_path / "finest.tar"
    torch.save({"text_encoder": src.text_encoder.state_dict(), "motion_encoder": src.motion_encoder.state_dict(),
                "movement_encoder": src.movement_encoder.state_dict()}, path)
    official = load_evaluator(path, preset("smoke", ["train.device=cpu"]), vectors=src.vectors)  # no mean/std
    gen = P.MotionGenerator.from_run(setup["run"])
    meta_mean, meta_std = run_mean_std(HumanML3DFolder(setup["corpus"]), official_config())
    assert np.array_equal(gen.mean, meta_mean) and np.array_equal(gen.std, meta_std)  # a default run: the same

    res = P.evaluate(gen, setup["corpus"], official, replications=1, seed=5, **SMALL)
    assert official.mean is None  # the caller's handle is not changed
    assert res.provenance["evaluator_normalisation"].startswith("official meta of the test data")
    model = res.provenance["models"][gen.name]
    assert model["normalisation_converted"] is False
    ref = P.evaluate(gen, setup["corpus"], src, replications=1, seed=5, **SMALL)
    assert [r["value"] for r in res.records] == pytest.approx([r["value"] for r in ref.records], rel=1e-6)

    # the same generator claiming another normalisation (as data.official_double_division=false gives:
    # std/5 on the 8 dims) is converted into the evaluator's; the real-motions row does not move
    single = run_mean_std(HumanML3DFolder(setup["corpus"]),
                          preset("smoke", ["data.official_double_division=false"]))[1]
    other = dataclasses.replace(gen, std=single.astype(np.float32))
    moved = P.evaluate(other, setup["corpus"], official, replications=1, seed=5, **SMALL)
    assert moved.provenance["models"][gen.name]["normalisation_converted"] is True
    real = [r["value"] for r in res.records if r["model"] == P.GT_NAME]
    assert [r["value"] for r in moved.records if r["model"] == P.GT_NAME] == real
    assert [r["value"] for r in moved.records if r["model"] != P.GT_NAME] != \
        [r["value"] for r in res.records if r["model"] != P.GT_NAME]


def test_an_official_kit_evaluator_file_is_built_with_kit_sizes(tmp_path):
    import torch

    from t2mlab.eval.evaluator import load_evaluator
    from t2mlab.models import build_evaluator, build_movement_autoencoder
    from t2mlab.models.official import official_config

    cfg = official_config("kit")
    text, motion = build_evaluator(cfg)
    enc, _ = build_movement_autoencoder(cfg)
    path = tmp_path / "finest.tar"
    torch.save({"text_encoder": text.state_dict(), "motion_encoder": motion.state_dict(),
                "movement_encoder": enc.state_dict()}, path)
    assert load_evaluator(path, dataset="kit").movement_encoder.state_dict()["main.0.weight"].shape[1] == 247
    with pytest.raises(T2MLabError, match=r"official_config\('kit'\) for KIT-ML"):
        load_evaluator(path)  # HumanML3D's sizes by default: the error names the KIT fix


def test_evaluate_loads_an_evaluator_file_for_the_dataset_it_evaluates(setup, monkeypatch):
    seen = []

    def fake_load(path, cfg=None, *, dataset="t2m", **kw):
        seen.append(dataset)
        raise T2MLabError("stop here")

    monkeypatch.setattr(P, "load_evaluator", fake_load)
    monkeypatch.setattr(HumanML3DFolder, "dataset", property(lambda self: "kit"))
    with pytest.raises(T2MLabError, match="stop here"):
        P.evaluate(None, setup["corpus"], "finest.tar", replications=1, **SMALL)
    assert seen == ["kit"]


def test_real_motions_alone_give_the_same_row_as_beside_a_model(setup, result):
    alone = P.evaluate(None, setup["corpus"], setup["ev"], replications=R, seed=5, **SMALL)
    assert {r["model"] for r in alone.records} == {P.GT_NAME}
    for metric in ("top1", "top3", "fid", "mm_dist", "diversity"):
        assert _values(alone, P.GT_NAME, metric) == _values(result, P.GT_NAME, metric)


def test_a_killed_evaluation_resumes_at_the_first_missing_replication_with_the_same_records(
        setup, result, tmp_path, monkeypatch, capsys):
    out = tmp_path / "res.json"
    journal = P.journal_path(out)
    real_replication, ran = P._replication, []

    def killed_at_2(S, r, rs):
        if r == 2:
            raise KeyboardInterrupt  # Ctrl-C (or a kill) during the third replication
        ran.append(r)
        return real_replication(S, r, rs)

    monkeypatch.setattr(P, "_replication", killed_at_2)
    with pytest.raises(KeyboardInterrupt):
        P.cli_evaluate(setup["run"], setup["corpus"], R, out, None, 5, evaluator=setup["ev"], **SMALL)
    assert ran == [0, 1] and not out.exists()
    kept = json.loads(journal.read_text())
    assert sorted(kept["replications"]) == ["0", "1"]
    assert not list(tmp_path.glob(".*tmp"))  # the journal too is written through a renamed temporary file

    def counted(S, r, rs):
        ran.append(r)
        return real_replication(S, r, rs)

    monkeypatch.setattr(P, "_replication", counted)
    ran.clear()
    assert P.cli_evaluate(setup["run"], setup["corpus"], R, out, None, 5, evaluator=setup["ev"], **SMALL) == 0
    assert ran == [2]  # the two finished replications are not run again
    said = capsys.readouterr().out
    assert "resumed: 2 replication(s) reused (finished by an earlier or killed run" in said
    assert "3 replications (1 run now, 2 from the journal)" in said
    saved = json.loads(out.read_text())
    assert saved["records"] == result.records  # bit for bit the uninterrupted evaluation
    assert saved["replications"][2]["seed"] == result.replications[2]["seed"]
    assert saved["provenance"]["replications_resumed"] == [0, 1]
    assert not journal.exists()  # moved beside the result once it is saved (the next test reuses it)
    P.kept_journal_path(out).unlink()  # here: a start from nothing

    # a journal of another evaluation (here another seed) is never mixed in
    ran.clear()
    with pytest.raises(KeyboardInterrupt):
        monkeypatch.setattr(P, "_replication", killed_at_2)
        P.cli_evaluate(setup["run"], setup["corpus"], R, out, None, 6, evaluator=setup["ev"], **SMALL)
    monkeypatch.setattr(P, "_replication", counted)
    ran.clear()
    with pytest.warns(UserWarning, match=r"belongs to another evaluation \(it differs in .*seed"):
        P.cli_evaluate(setup["run"], setup["corpus"], R, out, None, 5, evaluator=setup["ev"], **SMALL)
    assert ran == [0, 1, 2] and json.loads(out.read_text())["records"] == result.records
    # nor is a damaged one (a half-written file cannot come from the atomic writer, but a disk can fail)
    P.kept_journal_path(out).unlink()
    journal.write_text('{"format": "t2mlab-evaluate-journal-1", "repl')
    ran.clear()
    with pytest.warns(UserWarning, match="journal .* is unreadable"):
        P.cli_evaluate(setup["run"], setup["corpus"], 1, out, None, 5, evaluator=setup["ev"], **SMALL)
    assert ran == [0] and not journal.exists()


def test_a_finished_evaluation_run_again_computes_only_what_is_missing(setup, result, tmp_path, monkeypatch, capsys):
    # audit: rerunning a finished `evaluate` (or asking for more replications) recomputed every replication
    out = tmp_path / "res.json"
    real_replication, ran = P._replication, []

    def counted(S, r, rs):
        ran.append(r)
        return real_replication(S, r, rs)

    monkeypatch.setattr(P, "_replication", counted)
    assert P.cli_evaluate(setup["run"], setup["corpus"], R - 1, out, None, 5, evaluator=setup["ev"], **SMALL) == 0
    assert ran == list(range(R - 1)) and P.kept_journal_path(out).is_file() and not P.journal_path(out).exists()
    assert "over R = 2 replications, meant for R = 20" in capsys.readouterr().out  # the small-R caveat
    ran.clear()
    assert P.cli_evaluate(setup["run"], setup["corpus"], R - 1, out, None, 5, evaluator=setup["ev"], **SMALL) == 0
    assert ran == []  # the same command again: nothing is recomputed ...
    ran.clear()
    assert P.cli_evaluate(setup["run"], setup["corpus"], R, out, None, 5, evaluator=setup["ev"], **SMALL) == 0
    assert ran == [R - 1]  # ... one more replication: only that one
    assert json.loads(out.read_text())["records"] == result.records  # bit for bit the evaluation from scratch
    ran.clear()
    capsys.readouterr()
    assert P.cli_evaluate(setup["run"], setup["corpus"], 1, out, None, 6, evaluator=setup["ev"], **SMALL) == 0
    assert ran == [0]  # another seed is another evaluation: nothing of the kept one is used
    assert "reused" not in capsys.readouterr().out


def test_the_journal_key_changes_with_the_weights(setup):
    import torch

    from t2mlab.eval.journal import weights_sha256

    gen = P.MotionGenerator.from_run(setup["run"])
    before = weights_sha256(gen.vae, gen.decoder, gen.length_estimator)
    again = P.MotionGenerator.from_run(setup["run"])  # the same weights loaded again
    assert weights_sha256(again.vae, again.decoder, again.length_estimator) == before
    with torch.no_grad():
        next(gen.vae.parameters()).view(-1)[0] += 1e-6
    assert weights_sha256(gen.vae, gen.decoder, gen.length_estimator) != before
    assert weights_sha256(gen.vae, None, gen.length_estimator) != weights_sha256(gen.vae, gen.decoder,
                                                                                gen.length_estimator)


def test_protocol_sizes_are_checked_together_before_the_evaluator_is_trained(setup, monkeypatch, capsys):
    monkeypatch.setattr(P, "train_evaluator", lambda *a, **k: pytest.fail("trained before checking the sizes"))
    n = len(build_items(HumanML3DFolder(setup["corpus"]), "test"))  # 12 of the 40-motion corpus
    with pytest.raises(T2MLabError) as err:
        P.evaluate(setup["run"], setup["corpus"], None, replications=1, progress=False,
                   cache_root=setup["root"] / "unused")  # the official 32 / 100 / 300
    msg = str(err.value)
    assert f"has {n} items" in msg and "at least 320" in msg
    for need in ("batch_size=32", "mm_num_samples=100", "diversity_times=300"):  # every unmet size at once
        assert need in msg, need
    assert "data synth --motions 1064" in msg  # the bigger corpus, in motions to synthesise
    assert f"--batch-size {n}" in msg and f"batch_size={n}" in msg  # the smaller sizes, CLI and Python
    # the relation of motions to test items holds for a generated corpus: 40 motions give n, no more
    assert P.synth_motions_for(n) <= 40 < P.synth_motions_for(n + 1)
    # a real dataset folder (no synth.json) is not told to run data synth, which writes the embedded corpus
    with pytest.raises(T2MLabError) as err:
        P.check_protocol_sizes(n, "KIT-ML", pool=32, mm_n=100, mm_k=30, diversity_times=300, mm_times=10,
                               synthetic=False)
    assert "a test split of at least 320 items" in str(err.value) and "data synth" not in str(err.value)
    # MultiModality's own pair: reported before any work too
    with pytest.raises(T2MLabError, match="mm_num_repeats=4"):
        P.evaluate(setup["run"], setup["corpus"], None, replications=1, **{**SMALL, "mm_times": 4})
    # the CLI flags exist and reach the protocol; its error names them
    from t2mlab.cli import main

    rc = main(["evaluate", str(setup["run"]), "--data", str(setup["corpus"]), "--out", str(setup["root"] / "x.json"),
               "--evaluator", str(setup["ev"].path), "--replications", "1", "--workers", "1", "--no-progress"])
    assert rc == 2 and "--mm-num-samples" in capsys.readouterr().err
    monkeypatch.undo()
    rc = main(["evaluate", str(setup["run"]), "--data", str(setup["corpus"]), "--out", str(setup["root"] / "x.json"),
               "--evaluator", str(setup["ev"].path), "--replications", "1", "--workers", "1", "--no-progress",
               "--batch-size", "4", "--mm-num-samples", "5", "--diversity-times", "5"])
    assert rc == 0
    prot = json.loads((setup["root"] / "x.json").read_text())["provenance"]["protocol"]
    assert (prot["batch_size"], prot["mm_num_samples"], prot["diversity_times"]) == (4, 5, 5)


def test_estimated_lengths_without_a_length_stage_fail_first_naming_the_cli_flag(setup, monkeypatch):
    from dataclasses import replace

    gen = replace(P.MotionGenerator.from_run(setup["run"]), length_estimator=None)
    monkeypatch.setattr(P, "train_evaluator", lambda *a, **k: pytest.fail("trained before checking the protocol"))
    with pytest.raises(T2MLabError, match=r"--length-protocol real.*length_protocol='real'"):
        P.evaluate(gen, setup["corpus"], None, replications=1, length_protocol="estimated", **SMALL)


def test_the_table_shows_an_undefined_interval_for_one_replication():
    from t2mlab.eval.protocol import EvalResult

    one = {"variant": "m", "metric": "top1", "mean": 0.25, "ci95": 0.0, "n": 1}
    many = {"variant": "r", "metric": "top1", "mean": 0.5, "ci95": 0.01, "n": 20}
    table = EvalResult([], [one, many], {}, []).table()
    assert "0.250 ±n/a" in table and "0.500 ±0.010" in table and "±0.000" not in table


def test_an_eval_result_shows_as_its_table_not_its_records():
    from t2mlab.eval.protocol import EvalResult

    records = [{"variant": "m", "replication": k, "metric": "top1", "value": 0.25} for k in range(20)]
    summary = [{"variant": "m", "metric": "top1", "mean": 0.25, "ci95": 0.01, "n": 20}]
    shown = repr(EvalResult(records, summary, {"code_revision": "x" * 5000}, []))
    assert shown.startswith("EvalResult(20 replications, 20 records in .records") and "0.250 ±0.010" in shown
    assert len(shown) < 500


@pytest.mark.skipif(__import__("torch").cuda.is_available(), reason="needs a machine without CUDA")
def test_a_run_trained_on_a_gpu_is_evaluated_here_with_device_cpu(setup, tmp_path):
    import shutil

    run = tmp_path / "gpu_run"
    shutil.copytree(setup["run"], run, symlinks=True)
    cfg = json.loads((run / "config.json").read_text())
    cfg["train"]["device"] = "cuda"  # as written by a GPU machine
    (run / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(T2MLabError, match=r"train.device.*evaluate --device cpu"):
        P.MotionGenerator.from_run(run)
    assert str(P.MotionGenerator.from_run(run, device="cpu").device) == "cpu"
    res = P.evaluate(run, setup["corpus"], setup["ev"], replications=1, seed=5, device="cpu", **SMALL)
    assert {r["model"] for r in res.records} == {P.GT_NAME, "gpu_run"}
    with pytest.raises(T2MLabError, match="unknown device"):
        P.evaluate(run, setup["corpus"], setup["ev"], replications=1, device="tpu", **SMALL)


def test_an_earlier_evaluations_journal_is_reused_only_where_its_key_fits_and_silently_otherwise(
        setup, result, tmp_path, monkeypatch):
    import warnings

    from t2mlab.eval.journal import keep_journal

    first = tmp_path / "first.partial"
    P.evaluate(setup["run"], setup["corpus"], setup["ev"], replications=2, seed=5, journal=first, **SMALL)
    kept = tmp_path / "kept.json"
    keep_journal(first, kept)
    assert kept.is_file() and not first.exists()
    real_replication, ran = P._replication, []
    monkeypatch.setattr(P, "_replication", lambda S, r, rs: ran.append(r) or real_replication(S, r, rs))
    more = P.evaluate(setup["run"], setup["corpus"], setup["ev"], replications=R, seed=5, reuse=[kept], **SMALL)
    assert ran == list(range(2, R)) and more.records == result.records and more.provenance["replications_resumed"] == [0, 1]
    ran.clear()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # another seed: not this evaluation's, ignored without a word
        P.evaluate(setup["run"], setup["corpus"], setup["ev"], replications=2, seed=6, reuse=[kept], **SMALL)
    assert ran == [0, 1] and kept.is_file()
    # a killed evaluation's journal of another evaluation is deleted when rejected, so that the runner's
    # keep_journal can never move it over the kept one when every replication came from there
    stale = tmp_path / "stale.partial"
    P.evaluate(setup["run"], setup["corpus"], setup["ev"], replications=1, seed=6, journal=stale, **SMALL)
    with pytest.warns(UserWarning, match="belongs to another evaluation .* it is deleted"):
        P.evaluate(setup["run"], setup["corpus"], setup["ev"], replications=2, seed=5, journal=stale, reuse=[kept],
                   **SMALL)
    assert not stale.exists()


def test_an_evaluator_or_a_run_trained_on_other_data_is_said_and_recorded(setup, tmp_path):
    # audit: --evaluator of another dataset ran silently, and RESULTS could not tell what it was trained on
    import shutil
    import warnings

    other = shutil.copytree(setup["corpus"], tmp_path / "other")
    first = sorted((other / "texts").glob("*.txt"))[0]
    first.write_text(first.read_text().replace("#", " slowly#", 1))  # one caption changed: another fingerprint
    assert data_fingerprint(other) != data_fingerprint(setup["corpus"])
    entry = setup["ev"].path
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the data both were trained on: nothing to say
        same = P.evaluate(setup["run"], setup["corpus"], str(entry), replications=1, seed=5, **SMALL)
    told = same.provenance["evaluator"]["trained_on"]
    assert told["data_fingerprint"] == data_fingerprint(setup["corpus"]) and Path(told["data"]) == setup["corpus"].resolve()
    assert same.provenance["evaluator"]["path"] == str(Path(entry).resolve())
    assert same.provenance["protocol"]["length_protocol"] == "estimated"  # the run's own, not None
    with pytest.warns(UserWarning) as caught:
        P.evaluate(setup["run"], other, str(entry), replications=1, seed=5, **SMALL)
    said = [str(w.message) for w in caught if "trained on other data" in str(w.message)]
    assert len(said) == 2 and said[0].startswith(f"the evaluator {entry} was trained on other data")
    assert said[1].startswith("run 'run' was trained on other data") and str(other) in said[1]
