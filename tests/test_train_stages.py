"""The three training stages, the run folder, resume to the bit, reuse, and the 16 ablations."""

from __future__ import annotations

import json
import re
import shutil

import numpy as np
import pytest
import torch

from t2mlab.checkpoint import load_checkpoint
from t2mlab.config import config_hash, from_json, preset
from t2mlab.errors import T2MLabError
from t2mlab.train import StageStopped, read_losses, train_run
from t2mlab.train.runner import cli_train
from t2mlab.train.vae import early_stopping, teacher_force_coin


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory):
    from t2mlab.data.synthetic import generate_corpus

    root = tmp_path_factory.mktemp("corpus40")
    generate_corpus(root, motions=40, seed=0, progress=False)
    return root


@pytest.fixture(scope="module")
def smoke_run(data_dir, tmp_path_factory):
    run = tmp_path_factory.mktemp("runs") / "smoke"
    summaries = train_run(preset("smoke"), data_dir, run, progress=False)
    return run, summaries


def _weights(run, stage):
    return load_checkpoint(run / stage / "checkpoint.pt")["models"]


def _assert_same_weights(a, b):
    assert a.keys() == b.keys()
    for net in a:
        assert a[net].keys() == b[net].keys()
        for k in a[net]:
            assert torch.equal(a[net][k], b[net][k]), f"{net}.{k} differs"


def test_run_folder_holds_everything_to_rebuild_the_run(smoke_run, data_dir):
    run, _ = smoke_run
    for rel in ("config.json", "provenance.json", "meta/mean.npy", "meta/std.npy", "tagger.json", "vectors.npy",
                "vectors.json"):
        assert (run / rel).is_file(), rel
    for stage in ("autoencoder", "length", "vae"):
        for rel in ("checkpoint.pt", "losses.csv", "DONE"):
            assert (run / stage / rel).is_file(), f"{stage}/{rel}"
    cfg = from_json((run / "config.json").read_text())
    assert cfg.preset == "smoke" and cfg.data.path == str(data_dir.resolve())
    prov = json.loads((run / "provenance.json").read_text())
    assert prov["config_hash"] == config_hash(cfg) and len(prov["data_fingerprint"]) == 64
    assert {"code_revision", "machine", "stage_hashes"} <= prov.keys()
    assert prov["machine"]["float32_packing_backend"] in ("mkl", "onednn")  # paper-size rounding depends on it
    assert {"cpu_model", "cpu_vendor", "bf16_units"} <= prov["machine"].keys()
    std = np.load(run / "meta" / "std.npy")
    from t2mlab.data import HumanML3DFolder

    np.testing.assert_allclose(HumanML3DFolder(data_dir).std[:4] / std[:4], 25.0, rtol=1e-5)
    rows = read_losses(run / "vae" / "losses.csv")
    assert {r["length"] for r in rows} == {2, 3, 4}  # the smoke curriculum, 2..4 snippets
    assert {"loss", "rec_mot", "rec_code", "kl", "teacher_force"} <= rows[0].keys()


def test_smoke_budgets_bound_every_stage(smoke_run):
    _, s = smoke_run
    cfg = preset("smoke")
    assert s["autoencoder"]["steps"] == cfg.train.autoencoder_max_steps
    assert s["length"]["steps"] == cfg.train.length_max_steps
    assert s["vae"]["steps"] == cfg.train.vae_max_steps
    assert [x["steps"] for x in s["vae"]["lengths"]] == [2, 2, 2]  # vae_max_steps_per_stage
    assert s["vae"]["reached_end"]


def test_rerun_reuses_done_stages(smoke_run, data_dir):
    run, _ = smoke_run
    before = (run / "vae" / "checkpoint.pt").stat().st_mtime_ns
    again = train_run(preset("smoke"), data_dir, run, progress=False)
    assert all(s["reused"] for s in again.values())
    assert (run / "vae" / "checkpoint.pt").stat().st_mtime_ns == before


def test_changed_config_of_a_trained_stage_is_refused_with_the_fix(smoke_run, data_dir):
    run, _ = smoke_run
    with pytest.raises(T2MLabError, match="--out"):
        train_run(preset("smoke", ["vae.z_dim=6"]), data_dir, run, progress=False)


def test_untrained_stages_may_change_config(data_dir, tmp_path):
    run = tmp_path / "run"
    train_run(preset("smoke"), data_dir, run, stages=("autoencoder",), progress=False)
    out = train_run(preset("smoke", ["vae.z_dim=6"]), data_dir, run, stages=("autoencoder", "vae"), progress=False)
    assert out["autoencoder"]["reused"] and not out["vae"].get("reused")
    assert from_json((run / "config.json").read_text()).vae.z_dim == 6


def test_losses_decrease_when_overfitting_a_tiny_corpus(data_dir, tmp_path):
    tiny = tmp_path / "tiny"  # the same corpus with only 4 training motions
    shutil.copytree(data_dir, tiny)
    (tiny / "train.txt").write_text("\n".join((data_dir / "train.txt").read_text().split()[:4]) + "\n")
    cfg = preset("smoke", [
        "data.feat_bias=1",  # unit-scale features: the /25 root and contact dims take long to fit
        "autoencoder.enc_hidden=64", "autoencoder.dec_hidden=64", "autoencoder.latent=32",
        "autoencoder.batch_size=16", "autoencoder.lr=0.003", "autoencoder.epochs=100",
        "train.autoencoder_max_steps=40",
        "length.hidden=32", "length.lr=0.01", "length.epochs=100", "train.length_max_steps=40",
        "vae.lr=0.003", "vae.curriculum_start=2", "vae.curriculum_end=2", "vae.max_sub_epoch=100",
        "vae.patience=100", "train.vae_max_steps_per_stage=40", "train.vae_max_steps=40",
    ])
    run = tmp_path / "overfit"
    train_run(cfg, tiny, run, progress=False)
    for stage in ("autoencoder", "length", "vae"):
        loss = [r["loss"] for r in read_losses(run / stage / "losses.csv") if r["split"] == "train"]
        assert len(loss) == 40
        assert np.mean(loss[-8:]) < 0.8 * np.mean(loss[:8]), stage


def test_curriculum_advances_and_the_dataset_shrinks_to_long_items(data_dir, tmp_path):
    cfg = preset("smoke", ["vae.curriculum_start=11", "vae.curriculum_end=20", "train.vae_max_steps_per_stage=1",
                           "train.vae_max_steps=0"])
    s = train_run(cfg, data_dir, tmp_path / "cur", stages=("autoencoder", "vae"), progress=False)["vae"]
    trained = [x for x in s["lengths"] if x["steps"] > 0]
    assert [x["length"] for x in s["lengths"]] == list(range(11, 21))
    items = [x["items"] for x in s["lengths"]]
    assert all(a >= b for a, b in zip(items, items[1:])) and items[-1] < items[0]
    from t2mlab.data import build_items

    lengths = [it.length for it in build_items(data_dir, "train")]
    assert items == [sum(1 for T in lengths if T >= 4 * L) for L in range(11, 21)]
    rows = read_losses(tmp_path / "cur" / "vae" / "losses.csv")
    assert sorted({r["length"] for r in rows}) == [x["length"] for x in trained]


def test_early_stopping_follows_the_official_rule():
    # patience 3: improving resets, 3 non-improving epochs are tolerated, the 4th stops
    m, c, stop = early_stopping(1.0, float("inf"), 0, 3)
    assert (m, c, stop) == (1.0, 0, None)
    for expected in (1, 2, 3):
        m, c, stop = early_stopping(1.05, m, c, 3)
        assert (c, stop) == (expected, None)
    assert early_stopping(1.05, m, c, 3)[2] == "early stop"
    assert early_stopping(1.2, 1.0, 0, 3)[2] == "val - min >= 0.1"  # a jump of 0.1 ends the length
    assert early_stopping(0.5, 1.0, 2, 0) == (0.5, 0, None)
    assert early_stopping(1.0, 1.0, 0, 0)[2] == "early stop"  # patience 0: first non-improvement stops


def test_a_val_split_smaller_than_a_batch_stops_each_length_as_the_official_zero_loss_does(data_dir, tmp_path):
    # official: drop_last leaves no val batch, the loss is 0 / (0 + 1) = 0 every epoch, so the
    # first epoch sets the minimum and the length ends at the (patience + 1)-th epoch after it
    from t2mlab.data import build_items

    n_train, n_val = len(build_items(data_dir, "train")), len(build_items(data_dir, "val"))
    assert n_val < 32 <= n_train
    cfg = preset("smoke", ["train.vae_max_steps=0", "train.vae_max_steps_per_stage=0", "vae.batch_size=32",
                           "vae.max_sub_epoch=10", "vae.patience=1", "vae.curriculum_end=3", "train.log_every=1000"])
    with pytest.warns(UserWarning, match=r"the vae stage cannot validate: the val set has \d+ items of at least 8 "
                                         r"frames, fewer than one batch of 32; as in the official code its loss "
                                         r"then counts as 0") as seen:
        s = train_run(cfg, data_dir, tmp_path / "noval", stages=("autoencoder", "vae"), progress=False)["vae"]
    assert sum("the vae stage cannot validate" in str(w.message) for w in seen) == 1  # once, not per length
    # shown against this line, not torch.no_grad's wrapper around the stage's validate (t2mlab.errors.warn)
    assert all(w.filename == __file__ for w in seen if "cannot validate" in str(w.message))
    assert [(x["epochs"], x["end"], x["min_val"]) for x in s["lengths"]] == [(3, "early stop", 0.0)] * 2
    assert [x["steps"] for x in s["lengths"]] == [3 * (n_train // 32)] * 2
    assert not [r for r in read_losses(tmp_path / "noval" / "vae" / "losses.csv") if r["split"] == "val"]


def test_vae_stage_fine_tunes_the_decoder_at_a_tenth_of_the_lr_from_the_encoders_start_code(smoke_run):
    # official §5.4: one Adam per network, mov_dec at lr * 0.1, the encoder in no optimiser;
    # §4.1: the first "previous snippet" is the frozen encoder's code for 4 zero frames
    from t2mlab.models.snippet_autoencoder import start_code
    from t2mlab.train.autoencoder import load_autoencoder

    run, _ = smoke_run
    cfg = preset("smoke")
    state = load_checkpoint(run / "vae" / "checkpoint.pt")
    lrs = {k: [g["lr"] for g in o["param_groups"]] for k, o in state["optimizers"].items()}
    nets = ("text_encoder", "attention", "prior", "posterior", "generator")
    assert lrs == {**{k: [cfg.vae.lr] for k in nets}, "movement_decoder": [pytest.approx(cfg.vae.lr * 0.1)]}
    encoder, _ = load_autoencoder(cfg, run, "cpu")  # the autoencoder stage's own encoder
    expected = start_code(encoder)
    assert expected.abs().sum() > 0  # not the zero buffer the VAE is built with
    torch.testing.assert_close(state["models"]["vae"]["start_code"], expected)
    for k, w in state["models"]["movement_encoder"].items():  # frozen: still the stage's weights
        assert torch.equal(w, encoder.state_dict()[k]), k


def test_gradients_are_clipped_to_0_5_per_network_not_over_all_of_them():
    from t2mlab.train.loop import clip_per_network

    nets = {"a": torch.nn.Linear(3, 3), "b": torch.nn.Linear(3, 3)}
    for scale, net in zip((10.0, 0.01), nets.values()):
        for p in net.parameters():
            p.grad = torch.full_like(p, scale)
    small = [p.grad.clone() for p in nets["b"].parameters()]
    clip_per_network(nets, 0.5)
    norm = torch.linalg.vector_norm(torch.cat([p.grad.flatten() for p in nets["a"].parameters()]))
    assert norm.item() == pytest.approx(0.5, rel=1e-4)
    assert all(torch.equal(p.grad, q) for p, q in zip(nets["b"].parameters(), small))  # under the clip: untouched


def test_teacher_forcing_is_drawn_per_batch_with_p_tf_ratio(smoke_run):
    coins = [teacher_force_coin(0, step, 0.4)[0] for step in range(4000)]
    assert abs(np.mean(coins) - 0.4) < 0.03
    assert not any(teacher_force_coin(0, s, 0.0)[0] for s in range(200))
    assert all(teacher_force_coin(0, s, 1.0)[0] for s in range(200))
    run, _ = smoke_run  # the training used exactly these coins (smoke logs every step)
    rows = [r for r in read_losses(run / "vae" / "losses.csv") if r["split"] == "train"]
    assert [bool(r["teacher_force"]) for r in rows] == [teacher_force_coin(0, r["step"] - 1, 0.4)[0] for r in rows]


# smoke budgets: 3 autoencoder and 3 length steps, VAE 2 steps per curriculum length and 6 in all.
# Killed just after a checkpoint: mid-epoch (autoencoder 2, length 2, vae 3), and at a checkpoint
# taken on the last step of a budget, before that epoch's validation (autoencoder 3, length 3:
# the step budget; vae 2: a length's budget; vae 6: the total budget)
@pytest.mark.parametrize("stop_stage,stop_step,every", [
    ("autoencoder", 2, 2), ("length", 2, 2), ("vae", 3, 2),
    ("autoencoder", 3, 3), ("length", 3, 3), ("vae", 2, 2), ("vae", 6, 2),
])
def test_interrupted_run_resumes_to_bit_identical_weights(smoke_run, data_dir, tmp_path, stop_stage, stop_step,
                                                          every):
    ref_run, _ = smoke_run
    run = tmp_path / "interrupted"

    def hook(stage, step, losses):
        if stage == stop_stage and step == stop_step:
            raise StageStopped(f"simulated kill at {stage} step {step}")

    with pytest.raises(StageStopped):
        train_run(preset("smoke"), data_dir, run, progress=False, checkpoint_every=every, hook=hook)
    assert not (run / stop_stage / "DONE").exists() and (run / stop_stage / "checkpoint.pt").exists()
    resumed = train_run(preset("smoke"), data_dir, run, progress=False, checkpoint_every=every)
    assert not resumed[stop_stage].get("reused")
    for stage in ("autoencoder", "length", "vae"):
        _assert_same_weights(_weights(ref_run, stage), _weights(run, stage))
        assert (run / stage / "losses.csv").read_text() == (ref_run / stage / "losses.csv").read_text()
        done, ref_done = (json.loads((r / stage / "DONE").read_text()) for r in (run, ref_run))
        for key in ("steps", "epochs", "val", "lengths", "final_length", "reached_end", "final"):
            assert done.get(key) == ref_done.get(key), (stage, key)


def test_a_stage_resumed_with_another_thread_count_says_so_and_records_both(data_dir, tmp_path, monkeypatch):
    """The thread count changes the rounding: a resume with another one is allowed but not silent."""
    from t2mlab.train import loop

    current = {"n": 1}  # the thread count torch reports: 1 for the first run, 2 for the resume

    def hook(stage, step, losses):
        if stage == "autoencoder" and step == 2:
            raise StageStopped("killed")

    monkeypatch.setattr(loop.torch, "get_num_threads", lambda: current["n"])
    run = tmp_path / "r"
    with pytest.raises(StageStopped):
        train_run(preset("smoke"), data_dir, run, stages=("autoencoder",), progress=False, checkpoint_every=2,
                  hook=hook)
    current["n"] = 2
    with pytest.warns(UserWarning, match=r"the autoencoder stage of .* resumes at step 2 with 2 torch threads, but "
                                         r"it ran with 1 so far, .*; for those, resume with 1 thread \(--threads 1 where the "
                                         r"command has it, else OMP_NUM_THREADS=1\)"):
        train_run(preset("smoke"), data_dir, run, stages=("autoencoder",), progress=False, checkpoint_every=2)
    done = json.loads((run / "autoencoder" / "DONE").read_text())
    assert done["threads_during_training"] == [1, 2] and done["trained"]["torch_threads"] == 2


def test_bad_inputs_are_clear_errors(data_dir, tmp_path):
    with pytest.raises(T2MLabError, match="unknown stage"):
        train_run(preset("smoke"), data_dir, tmp_path / "r", stages=("decoder",), progress=False)
    with pytest.raises(T2MLabError, match="new_joint_vecs"):
        train_run(preset("smoke"), tmp_path, tmp_path / "r", progress=False)
    with pytest.raises(T2MLabError, match="w/o SnC"):
        train_run(preset("smoke", ["vae.snippets=false"]), data_dir, tmp_path / "r2", stages=("autoencoder",),
                  progress=False)
    with pytest.raises(T2MLabError, match="autoencoder"):
        train_run(preset("smoke"), data_dir, tmp_path / "r3", stages=("vae",), progress=False)


def test_without_snippets_all_stages_skip_the_autoencoder(data_dir, tmp_path):
    out = train_run(preset("smoke", ["vae.snippets=false"]), data_dir, tmp_path / "nosnc", progress=False)
    assert "skipped" in out["autoencoder"] and out["vae"]["steps"] == preset("smoke").train.vae_max_steps
    assert not (tmp_path / "nosnc" / "autoencoder").exists()


@pytest.mark.parametrize("item, flag", [("preset=paper", "--preset NAME"), ("data.path=/elsewhere", "--data DIR")])
def test_cli_train_refuses_set_keys_that_flags_own(data_dir, tmp_path, item, flag):
    with pytest.raises(T2MLabError, match=f"--set {re.escape(item)} is not a setting of the run; use {flag}"):
        cli_train(data_dir, tmp_path / "c", "smoke", None, [item], progress=False)
    assert not (tmp_path / "c").exists()


@pytest.mark.parametrize("item, message", [
    ("length.n_bins=1", "'length.n_bins' must be at least 50"),
    ("text.pos_dim=3", "'text.pos_dim' must be 15"),
    ("data.max_motion_length=36", r"'data.min_motion_len' \(40\) must not exceed data.max_motion_length \(36\)"),
])
def test_settings_that_would_train_nonsense_are_refused_before_training(data_dir, tmp_path, item, message):
    with pytest.raises(T2MLabError, match=message):
        cli_train(data_dir, tmp_path / "c", "smoke", None, [item], progress=False)
    assert not (tmp_path / "c").exists()


def test_cli_train_trains_one_stage_and_reports(data_dir, tmp_path, capsys):
    assert cli_train(data_dir, tmp_path / "c", "smoke", "length", ["train.length_max_steps=2"], progress=False) == 0
    out = capsys.readouterr().out
    assert "length: 2 steps" in out and (tmp_path / "c" / "length" / "DONE").is_file()
    assert not (tmp_path / "c" / "vae").exists()


def test_a_foreign_non_empty_out_folder_is_refused(data_dir, tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(T2MLabError, match="not a t2mlab run"):
        train_run(preset("smoke"), data_dir, tmp_path, progress=False)


def test_unbounded_budgets_end_each_stage_by_its_epochs(data_dir, tmp_path):
    cfg = preset("smoke", ["train.autoencoder_max_steps=0", "autoencoder.batch_size=1024", "autoencoder.epochs=1",
                           "train.length_max_steps=0", "length.batch_size=32", "length.epochs=2",
                           "train.vae_max_steps=0", "train.vae_max_steps_per_stage=0", "vae.batch_size=32",
                           "vae.max_sub_epoch=2", "vae.patience=5", "vae.curriculum_end=3", "train.log_every=1000"])
    with pytest.warns(UserWarning) as seen:  # the smoke corpus's val split is smaller than these batches
        s = train_run(cfg, data_dir, tmp_path / "epochs", progress=False)
    assert sorted(str(w.message).split(" stage")[0] for w in seen if "cannot validate" in str(w.message)) == \
        ["the autoencoder", "the length", "the vae"]
    from t2mlab.data import HumanML3DFolder, build_items
    from t2mlab.train.dataset import MotionWindowDataset, run_mean_std

    folder = HumanML3DFolder(data_dir)
    windows = len(MotionWindowDataset(folder, "train", *run_mean_std(folder, cfg), 24))
    n_items = len(build_items(data_dir, "train"))
    assert s["autoencoder"]["steps"] == windows // 1024 and s["autoencoder"]["epochs"] == 1
    assert s["length"]["steps"] == 2 * (n_items // 32)
    assert [x["steps"] for x in s["vae"]["lengths"]] == [2 * (n_items // 32)] * 2
    assert all(x["end"] == "max_sub_epoch" for x in s["vae"]["lengths"])


@pytest.mark.parametrize("snippets", [True, False])
def test_opt_in_bf16_trains_generates_and_evaluates_in_float32_outputs(smoke_run, data_dir, tmp_path, snippets):
    """train.precision=bf16 runs the VAE's matmuls in bfloat16: same stages, close but not equal losses."""
    from t2mlab.eval.protocol import MotionGenerator
    from t2mlab.generate import generate

    run, summaries = smoke_run
    overrides = [] if snippets else ["vae.snippets=false"]
    f32 = tmp_path / "f32"
    if snippets:  # reuse the module's float32 run; only the VAE stage differs
        f32 = run
    else:
        train_run(preset("smoke", overrides), data_dir, f32, progress=False)
    bf = tmp_path / "bf16"
    if snippets:
        shutil.copytree(run, bf, ignore=shutil.ignore_patterns("vae"))
    cfg = preset("smoke", overrides + ["train.precision=bf16"])
    train_run(cfg, data_dir, bf, progress=False)
    a = [r for r in read_losses(f32 / "vae" / "losses.csv") if r["split"] == "train"]
    b = [r for r in read_losses(bf / "vae" / "losses.csv") if r["split"] == "train"]
    assert [r["step"] for r in a] == [r["step"] for r in b]
    la, lb = np.array([r["loss"] for r in a]), np.array([r["loss"] for r in b])
    assert np.isfinite(lb).all()
    np.testing.assert_allclose(lb, la, rtol=0.01)  # same mathematics (measured: within 0.07 %) ...
    assert not np.array_equal(la, lb)  # ... different rounding
    assert from_json((bf / "config.json").read_text()).train.precision == "bf16"
    g = generate(bf, "a person walks forward", n=2, length=48)
    assert all(f.dtype == np.float32 and np.isfinite(f).all() for f in g.features)
    motion = MotionGenerator.from_run(bf).generate(*_caption_batch(bf), np.array([48, 40]), torch.Generator().manual_seed(0))
    assert motion.dtype == np.float32 and np.isfinite(motion).all()
    # free text and the evaluation decode alike, in the precision the decoder was trained in
    same = MotionGenerator.from_run(bf).generate(*_caption_batch(bf), np.array([48, 48]), torch.Generator().manual_seed(0))
    np.testing.assert_array_equal(np.stack(g.normalized), same[:, :48])


def _caption_batch(run):
    from t2mlab.generate import load_run
    from t2mlab.text.caption import encode_text

    r = load_run(run)
    enc = encode_text("a person walks forward", r.tagger, r.vectors, max_text_len=r.cfg.text.max_text_len)
    emb = np.repeat(enc.word_emb[None], 2, 0)
    pos = np.repeat(enc.pos_onehot[None], 2, 0)
    return emb, pos, np.array([enc.cap_len] * 2)


def test_unknown_precision_is_a_clear_error():
    with pytest.raises(T2MLabError, match="train.precision must be 'float32'"):
        preset("smoke", ["train.precision=fp16"])


def test_stage_hashes_follow_what_each_stage_reads():
    from t2mlab.train.runner import stage_hashes

    full = stage_hashes(preset("lab"), "fp")
    wo_pos = stage_hashes(preset("lab", ["text.pos_tags=false"]), "fp")
    bf16 = stage_hashes(preset("lab", ["train.precision=bf16"]), "fp")
    wo_att = stage_hashes(preset("lab", ["vae.attention=false"]), "fp")
    # text2length reads POS tags in every variant: w/o PoS shares it, but not the VAE
    assert wo_pos["length"] == full["length"] and wo_pos["vae"] != full["vae"]
    # bf16 is a different VAE, nothing else changes
    assert {k: v for k, v in bf16.items() if k != "vae"} == {k: v for k, v in full.items() if k != "vae"}
    assert bf16["vae"] != full["vae"]
    assert wo_att["autoencoder"] == full["autoencoder"] and wo_att["length"] == full["length"]
    assert stage_hashes(preset("lab"), "other")["assets"] != full["assets"]  # the data fingerprint counts


def test_checkpointed_rng_state_carries_the_cuda_generators_where_there_are_any(monkeypatch, tmp_path):
    from t2mlab.checkpoint import save_checkpoint
    from t2mlab.train.loop import rng_state, set_rng_state

    state = rng_state()
    assert ("cuda" in state) == torch.cuda.is_available()
    # on a CPU-only machine, the CUDA side is exercised with stand-ins for torch.cuda's functions
    fake = [torch.arange(16, dtype=torch.uint8), torch.arange(16, 32, dtype=torch.uint8)]
    restored = []
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 2)
    monkeypatch.setattr(torch.cuda, "get_rng_state_all", lambda: [t.clone() for t in fake])
    monkeypatch.setattr(torch.cuda, "set_rng_state_all", lambda states: restored.append(list(states)))
    state = rng_state()
    path = tmp_path / "ck.pt"
    save_checkpoint(path, {"rng": state}, None)  # checkpoint-safe: loads back with weights_only=True
    back = load_checkpoint(path)["rng"]
    set_rng_state(back)
    assert len(restored) == 1 and all(torch.equal(a, b) for a, b in zip(restored[0], fake))
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 1)  # another machine: not replayable, left alone
    set_rng_state(back)
    assert len(restored) == 1


def test_glove_vectors_cover_the_words_of_every_split_not_only_the_training_captions(data_dir, tmp_path):
    from t2mlab.train.runner import prepare_run
    from t2mlab.text.vectors import _caption_words

    cfg = preset("smoke")
    probe = prepare_run(cfg, data_dir, tmp_path / "probe")
    words = {s: {w for it in probe.split_items(s) for c in it.captions for w in _caption_words(c.tokens)}
             for s in ("train", "val", "test")}
    unseen = sorted((words["val"] | words["test"]) - words["train"])
    assert unseen, "the corpus should have words that only val/test captions use"
    rng = np.random.default_rng(0)
    glove = tmp_path / "glove.txt"  # a GloVe-format file with a vector for every word of every split
    dim = cfg.text.word_dim
    glove.write_text("".join(f"{w} {' '.join(f'{x:.4f}' for x in rng.normal(size=dim))}\n"
                             for w in sorted(set().union(*words.values()))))
    ctx = prepare_run(preset("smoke", [f"text.vectors=glove:{glove}"]), data_dir, tmp_path / "glove_run")
    for w in unseen[:5]:  # its own row from the file, not unk
        assert w in ctx.vectors and not np.array_equal(ctx.vectors.vector(w), ctx.vectors.vector("unk"))


def test_assets_rewritten_when_a_kill_came_are_rebuilt_not_trusted(data_dir, tmp_path, monkeypatch):
    import t2mlab.train.runner as TR

    run = tmp_path / "run"
    first = TR.prepare_run(preset("smoke"), data_dir, run)  # PPMI vectors; assets.json marks them
    glove = tmp_path / "glove.txt"
    rng = np.random.default_rng(0)
    glove.write_text("".join(f"{w} {' '.join(f'{x:.4f}' for x in rng.normal(size=preset('smoke').text.word_dim))}\n"
                             for w in first.vectors.words[3:]))
    real_write_json = TR.write_json

    def killed_before_the_marker(path, obj):
        if str(path).endswith("assets.json"):
            raise KeyboardInterrupt  # the GloVe vectors are written, their marker not yet
        real_write_json(path, obj)

    monkeypatch.setattr(TR, "write_json", killed_before_the_marker)
    with pytest.raises(KeyboardInterrupt):
        TR.prepare_run(preset("smoke", [f"text.vectors=glove:{glove}"]), data_dir, run)
    monkeypatch.setattr(TR, "write_json", real_write_json)
    assert not (run / "assets.json").exists()  # the old marker went before the first asset was rewritten
    again = TR.prepare_run(preset("smoke"), data_dir, run)  # the PPMI run again: rebuilt, not the GloVe table
    assert again.vectors.source == first.vectors.source
    np.testing.assert_array_equal(again.vectors.matrix, first.vectors.matrix)


def test_a_refused_config_leaves_no_half_made_run_and_an_existing_run_untouched(smoke_run, data_dir, tmp_path):
    # a VAE batch that no curriculum length can fill: refused after setting up, the new folder removed
    with pytest.raises(T2MLabError, match="would train 0 steps"):
        train_run(preset("smoke", ["vae.batch_size=100000"]), data_dir, tmp_path / "big", progress=False)
    assert not (tmp_path / "big").exists()
    with pytest.raises(T2MLabError, match="text.vectors points at"):
        train_run(preset("smoke", ["text.vectors=glove:/nonexistent/glove.txt"]), data_dir, tmp_path / "v",
                  progress=False)
    assert not (tmp_path / "v").exists()
    (tmp_path / "afile").write_text("x")
    with pytest.raises(T2MLabError, match=r"our_vab:.*afile needs the folder that holds our_vab_data.npy .* is a file"):
        train_run(preset("smoke", [f"text.vectors=our_vab:{tmp_path / 'afile'}"]), data_dir, tmp_path / "o",
                  progress=False)
    with pytest.raises(T2MLabError, match=r"glove:.* needs a GloVe text file, but .* is a folder"):
        train_run(preset("smoke", [f"text.vectors=glove:{tmp_path}"]), data_dir, tmp_path / "g", progress=False)
    assert not (tmp_path / "o").exists() and not (tmp_path / "g").exists()
    if torch.cuda.is_available():
        return  # the device checks below need a machine without CUDA
    run, _ = smoke_run
    before = (run / "config.json").read_text()
    with pytest.raises(T2MLabError, match="CUDA is not available"):
        train_run(preset("smoke", ["train.device=cuda"]), data_dir, run, progress=False)
    assert (run / "config.json").read_text() == before  # the finished run still evaluates as it was
    with pytest.raises(T2MLabError, match="CUDA is not available"):
        train_run(preset("smoke", ["train.device=cuda"]), data_dir, tmp_path / "c", progress=False)
    assert not (tmp_path / "c").exists()


def test_each_done_marker_records_how_its_stage_was_trained(smoke_run):
    run, _ = smoke_run
    for stage in ("autoencoder", "length", "vae"):
        trained = json.loads((run / stage / "DONE").read_text())["trained"]
        assert trained["code_revision"] and trained["torch_threads"] == torch.get_num_threads()
        assert "cpu_model" in trained["machine"] and trained["finished"]


def test_reopening_a_run_keeps_the_revision_that_created_it(data_dir, tmp_path, monkeypatch):
    import t2mlab.provenance as P
    from t2mlab.train.runner import prepare_run

    run = tmp_path / "run"
    monkeypatch.setattr(P, "code_revision", lambda: "aaaa")
    prepare_run(preset("smoke"), data_dir, run)
    first = json.loads((run / "provenance.json").read_text())
    assert first["code_revision"] == "aaaa" and first["created"] == {"code_revision": "aaaa",
                                                                     "written": first["written"]}
    monkeypatch.setattr(P, "code_revision", lambda: "bbbb")
    prepare_run(preset("smoke"), data_dir, run)
    again = json.loads((run / "provenance.json").read_text())
    assert again["code_revision"] == "bbbb" and again["created"] == first["created"]
    # a folder written before ``created`` existed: its recorded opening is taken as the first
    legacy = {k: v for k, v in again.items() if k != "created"}
    (run / "provenance.json").write_text(json.dumps(legacy))
    monkeypatch.setattr(P, "code_revision", lambda: "cccc")
    prepare_run(preset("smoke"), data_dir, run)
    assert json.loads((run / "provenance.json").read_text())["created"]["code_revision"] == "bbbb"


def test_code_revision_ignores_a_repository_that_does_not_hold_this_package(tmp_path, monkeypatch):
    import subprocess

    from t2mlab import provenance

    subprocess.run(["git", "init", "-q", str(tmp_path)], check=True)
    (tmp_path / "x.txt").write_text("x")
    git = ["git", "-C", str(tmp_path), "-c", "user.name=t", "-c", "user.email=t@t"]
    subprocess.run([*git, "add", "x.txt"], check=True)
    subprocess.run([*git, "commit", "-q", "-m", "another project"], check=True)  # a HEAD that is not ours
    monkeypatch.setattr(provenance, "_PACKAGE_ROOT", tmp_path / "site-packages")  # inside another project's repo
    (tmp_path / "site-packages").mkdir()
    assert provenance.code_revision().startswith("t2mlab-")


def test_code_revision_tells_uncommitted_edits_apart(tmp_path, monkeypatch):
    import subprocess

    from t2mlab import provenance

    pkg = tmp_path / "t2mlab"
    pkg.mkdir()
    (pkg / "model.py").write_text("SCALE = 1\n")
    (tmp_path / ".gitignore").write_text("__pycache__/\n")
    git = ["git", "-C", str(tmp_path), "-c", "user.name=t", "-c", "user.email=t@t"]
    subprocess.run(["git", "init", "-q", str(tmp_path)], check=True)
    subprocess.run([*git, "add", "."], check=True)
    subprocess.run([*git, "commit", "-q", "-m", "a checkout of t2mlab"], check=True)
    head = subprocess.run([*git, "rev-parse", "HEAD"], capture_output=True, text=True, check=True).stdout.strip()
    monkeypatch.setattr(provenance, "_PACKAGE_ROOT", tmp_path)
    assert provenance.code_revision() == head  # clean

    (pkg / "model.py").write_text("SCALE = 2\n")
    first = provenance.code_revision()
    (pkg / "model.py").write_text("SCALE = 3\n")
    second = provenance.code_revision()
    assert first.startswith(head + "+dirty.") and second.startswith(head + "+dirty.") and first != second
    (pkg / "model.py").write_text("SCALE = 2\n")
    assert provenance.code_revision() == first  # the same edit, the same revision

    (pkg / "model.py").write_text("SCALE = 1\n")
    (pkg / "__pycache__").mkdir()
    (pkg / "__pycache__" / "model.pyc").write_bytes(b"ignored")
    assert provenance.code_revision() == head  # ignored files do not count
    (pkg / "extra.py").write_text("A = 1\n")  # a new, untracked module does
    with_extra = provenance.code_revision()
    (pkg / "extra.py").write_text("A = 2\n")
    assert with_extra.startswith(head + "+dirty.") and provenance.code_revision() not in (with_extra, head)
    (tmp_path / "notes.txt").write_text("outside the package")  # files outside t2mlab/ do not count
    (pkg / "extra.py").unlink()
    assert provenance.code_revision() == head
    import os

    odd = pkg / os.fsdecode(b"bad\xff.py")  # a file name that is not UTF-8
    odd.write_text("B = 1\n")
    assert provenance.code_revision().startswith(head + "+dirty.")
    odd.unlink()
    subprocess.run([*git, "config", "diff.noprefix", "true"], check=True)  # a user's diff settings
    subprocess.run([*git, "config", "diff.renames", "copies"], check=True)
    (pkg / "model.py").write_text("SCALE = 2\n")
    assert provenance.code_revision() == first  # ... do not change the revision of the same edit


@pytest.mark.parametrize("stage, every", [("autoencoder", 3), ("vae", 2)])  # a checkpoint on the val row's step
def test_a_kill_after_a_validation_row_before_its_checkpoint_does_not_log_it_twice(smoke_run, data_dir, tmp_path,
                                                                                   monkeypatch, stage, every):
    from t2mlab.train import loop

    ref_run, _ = smoke_run
    real_add_val = loop.LossLog.add_val
    killed = []

    def add_val_then_die(self, step, epoch, length, values):
        real_add_val(self, step, epoch, length, values)  # the row reaches losses.csv ...
        if self.path.parent.name == stage and not killed:
            killed.append(step)
            raise StageStopped(f"killed after the validation row of step {step}")  # ... its checkpoint does not

    monkeypatch.setattr(loop.LossLog, "add_val", add_val_then_die)
    run = tmp_path / "r"
    with pytest.raises(StageStopped):
        train_run(preset("smoke"), data_dir, run, progress=False, checkpoint_every=every)
    monkeypatch.setattr(loop.LossLog, "add_val", real_add_val)
    train_run(preset("smoke"), data_dir, run, progress=False, checkpoint_every=every)
    assert killed
    assert (run / stage / "losses.csv").read_text() == (ref_run / stage / "losses.csv").read_text()
    _assert_same_weights(_weights(ref_run, stage), _weights(run, stage))


@pytest.mark.parametrize("stage", ["autoencoder", "vae"])
def test_a_kill_between_the_last_checkpoint_and_done_resumes_to_the_same_summary(smoke_run, data_dir, tmp_path,
                                                                                 monkeypatch, stage):
    import importlib

    from t2mlab.train import loop

    ref_run, _ = smoke_run
    module = importlib.import_module("t2mlab.train.vae" if stage == "vae" else "t2mlab.train.loop")
    real = loop.mark_done

    def die_before_done(run_dir, name, stage_hash, summary):
        if name == stage:
            raise StageStopped(f"killed before {name}/DONE")
        real(run_dir, name, stage_hash, summary)

    monkeypatch.setattr(module, "mark_done", die_before_done)
    run = tmp_path / "r"
    with pytest.raises(StageStopped):
        train_run(preset("smoke"), data_dir, run, progress=False)
    monkeypatch.setattr(module, "mark_done", real)
    train_run(preset("smoke"), data_dir, run, progress=False)  # resumes after the last step: trains nothing
    done, ref = (json.loads((r / stage / "DONE").read_text()) for r in (run, ref_run))
    assert done["final"] == ref["final"] is not None and done["steps"] == ref["steps"]
    assert done["sec_per_step"] is not None  # the step timer came back with the checkpoint


def test_stage_weights_that_do_not_fit_the_runs_config_are_one_clear_error(smoke_run, tmp_path):
    """A hand-edited config.json, or a stage folder copied from another run: generate and evaluate
    load the weights into the model the config builds, and a mismatch names the stage and the fix."""
    import json
    import shutil

    from t2mlab.checkpoint import load_config
    from t2mlab.train.length import load_length_estimator
    from t2mlab.train.vae import load_vae

    run, _ = smoke_run
    edited = tmp_path / "edited"
    shutil.copytree(run, edited)
    cfg = json.loads((edited / "config.json").read_text())
    cfg["vae"]["att_dim"] = 2 * cfg["vae"]["att_dim"]
    cfg["length"]["hidden"] = 2 * cfg["length"]["hidden"]
    (edited / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(T2MLabError, match=r"entry 'models/vae' of .*vae/checkpoint.pt does not fit TemporalVAE: "
                                          r"shape mismatches .*; the run's config.json does not describe the model "
                                          r"these vae weights were trained as .*restore the config.json"):
        load_vae(load_config(edited), edited)
    with pytest.raises(T2MLabError, match=r"length/checkpoint.pt does not fit .*retrain the stage: delete"):
        load_length_estimator(load_config(edited), edited)
    load_vae(load_config(run), run)  # the original still loads


def test_prepare_run_refuses_a_folder_it_cannot_write(data_dir):
    from t2mlab.train.runner import prepare_run

    with pytest.raises(T2MLabError, match="the run folder /proc/t2mlab-run .*not writable"):
        prepare_run(preset("smoke"), data_dir, "/proc/t2mlab-run")


def test_validation_noise_streams_never_repeat_across_epochs_even_with_many_batches():
    from t2mlab.train.loop import mix_seed
    from t2mlab.train.vae import STAGE, val_noise_id

    assert val_noise_id(3, 7) == 3007  # below 1000 batches: the ids every run so far has used
    ids = {mix_seed(0, STAGE, "val", val_noise_id(e, i)) for e in range(3) for i in range(2500)}
    assert len(ids) == 3 * 2500  # epoch e batch 1000+k no longer shares epoch e+1 batch k's stream
