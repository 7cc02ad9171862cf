"""Wiring of the training stages: what the training step actually hands to the networks and losses.

A smoke run is trained with recorders around ``TemporalVAE.forward``, the length stage's
``cross_entropy`` and the stages' data loaders, so the arguments of every call can be checked
against the batch it came from and against the official facts (official-t2m-code.md):

- teacher forcing is one coin per batch (§5.2), and the coin the loss log shows is the one the
  VAE ran with; validation runs without teacher forcing, under no_grad, the networks still in
  train mode (§5.1, §8 item 8);
- time-to-arrival counts from the FULL cropped length ``m_len``, not the curriculum window of
  4L frames (§8 items 5, 12);
- the text2length label is ``m_len // unit_length`` (§1.2, §10: bin k = k snippets).
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import torch

from t2mlab.config import preset
from t2mlab.models.temporal_vae import TemporalVAE
from t2mlab.train import autoencoder as ae_stage
from t2mlab.train import length as length_stage
from t2mlab.train import read_losses, train_run
from t2mlab.train import vae as vae_stage
from t2mlab.train.vae import teacher_force_coin


def _recording_loader(real, current: dict, seen: list):
    """``make_loader`` whose batches are remembered (the batch being trained on is ``current['batch']``)."""

    def make(*args, **kwargs):
        loader = real(*args, **kwargs)

        def batches():
            for batch in loader:
                current["batch"] = batch
                seen.append(batch)
                yield batch
        return batches()

    return make


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    from t2mlab.data.synthetic import generate_corpus

    root = tmp_path_factory.mktemp("train_wiring")
    corpus = generate_corpus(root / "corpus", motions=40, seed=0, progress=False)
    cfg = preset("smoke", ["train.device=cpu"])
    run = root / "run"
    train_run(cfg, corpus, run, stages=("autoencoder",), progress=False)

    # ---- the length stage: every cross_entropy call with the batch it was computed on
    ce_calls, length_batches, current = [], [], {}
    real_ce = torch.nn.functional.cross_entropy

    def ce(logits, target, *args, **kwargs):
        ce_calls.append({"target": target.detach().cpu().clone(), "m_len": current["batch"]["m_len"].clone(),
                         "grad": torch.is_grad_enabled(), "reduction": kwargs.get("reduction", "mean"),
                         "n_bins": logits.shape[-1]})
        return real_ce(logits, target, *args, **kwargs)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(torch.nn.functional, "cross_entropy", ce)
        mp.setattr(length_stage, "make_loader", _recording_loader(length_stage.make_loader, current,
                                                                  length_batches))
        train_run(cfg, corpus, run, stages=("length",), progress=False)

    # ---- the VAE stage: every forward call with the batch it was computed on, and the logged coins
    vae_calls, vae_batches, current, logged = [], [], {}, {}
    real_forward = TemporalVAE.forward

    def forward(self, word_emb, pos_onehot, cap_len, codes, m_lens, teacher_force, generator=None):
        batch = current["batch"]
        vae_calls.append({"teacher_force": teacher_force, "m_lens": torch.as_tensor(m_lens).clone(),
                          "batch_m_len": batch["m_len"].clone(), "steps": codes.shape[1],
                          "window": batch["motion"].shape[1], "grad": torch.is_grad_enabled(),
                          "training": self.training})
        return real_forward(self, word_emb, pos_onehot, cap_len, codes, m_lens, teacher_force, generator)

    def hook(stage, step, last):
        if stage == "vae":
            logged[step - 1] = last["teacher_force"]  # the hook sees the step count after the step

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(TemporalVAE, "forward", forward)
        mp.setattr(vae_stage, "make_loader", _recording_loader(vae_stage.make_loader, current, vae_batches))
        summary = train_run(cfg, corpus, run, stages=("vae",), progress=False, hook=hook)["vae"]
    return {"cfg": cfg, "run": run, "ce": ce_calls, "length_batches": length_batches, "vae": vae_calls,
            "logged": logged, "summary": summary}


def _train_calls(rec):
    return [c for c in rec["vae"] if c["grad"]]


def _val_calls(rec):
    return [c for c in rec["vae"] if not c["grad"]]


def test_the_vae_runs_each_training_batch_with_the_coin_the_loss_log_shows(recorded):
    cfg = recorded["cfg"]
    train = _train_calls(recorded)
    assert len(train) == recorded["summary"]["steps"] == cfg.train.vae_max_steps
    logged = [recorded["logged"][s] for s in range(len(train))]
    coins = [teacher_force_coin(cfg.train.seed, s, cfg.vae.tf_ratio)[0] for s in range(len(train))]
    # the smoke seed throws both sides of the coin, so a constant argument cannot pass
    assert True in coins and False in coins
    assert [float(c) for c in coins] == logged  # one coin per batch, as logged ...
    assert [bool(c["teacher_force"]) for c in train] == coins  # ... and the one the VAE ran with
    # losses.csv (log_every = 1 in the smoke preset) carries the same per-batch coins
    rows = [r for r in read_losses(recorded["run"] / "vae" / "losses.csv") if r["split"] == "train"]
    assert [r["teacher_force"] for r in rows] == logged


def test_validation_runs_without_teacher_forcing_and_no_gradients_in_train_mode(recorded):
    val = _val_calls(recorded)
    assert val, "the smoke run's val split (4 items) should give one validation batch per epoch"
    assert all(c["teacher_force"] is False for c in val)
    # official: the networks stay in train mode during validation (they have no dropout)
    assert all(c["training"] for c in recorded["vae"])
    assert {c["steps"] for c in val} == {2, 3, 4}  # one validation per curriculum length


def test_time_to_arrival_counts_from_the_full_cropped_length_not_the_window(recorded):
    unit = recorded["cfg"].data.unit_length
    calls = recorded["vae"]
    assert {c["steps"] for c in _train_calls(recorded)} == {2, 3, 4}  # the smoke curriculum
    for c in calls:
        assert c["window"] == unit * c["steps"]  # the motion is cropped to the curriculum window ...
        assert torch.equal(c["m_lens"].long(), c["batch_m_len"].long())  # ... but TTA gets the full m_len
    # the full lengths are longer than the window (synthetic clips have 40+ frames, windows 8..16)
    longer = [bool((c["m_lens"] > unit * c["steps"]).any()) for c in calls]
    assert all(longer)


def test_the_length_label_is_m_len_over_the_unit(recorded):
    cfg = recorded["cfg"]
    unit = cfg.data.unit_length
    calls = recorded["ce"]
    assert len(calls) == len(recorded["length_batches"])  # one loss per batch, train and val
    train = [c for c in calls if c["grad"]]
    assert len(train) == cfg.train.length_max_steps
    assert [c for c in calls if not c["grad"]], "the smoke val split should give one validation batch"
    for c in calls:
        assert c["n_bins"] == cfg.length.n_bins
        np.testing.assert_array_equal(c["target"].numpy(), (c["m_len"] // unit).numpy())
        # the lengths are multiples of the unit (double coin), so the bin times the unit is the length
        np.testing.assert_array_equal(c["target"].numpy() * unit, c["m_len"].numpy())
    assert any(int(c["target"].max()) > 10 for c in calls)  # real lengths, not the 20-frame max_length


def test_the_autoencoder_trains_in_train_mode_in_every_epoch_after_validation(tmp_path):
    # run_epoch_stage sets train mode once per epoch, outside the timed steps; validate() leaves the
    # networks in eval mode, so from the second epoch on the 0.2 dropout depends on that reset
    from t2mlab.data.synthetic import generate_corpus
    from t2mlab.models.snippet_autoencoder import MovementConvEncoder

    corpus = generate_corpus(tmp_path / "corpus", motions=40, seed=0, progress=False)
    cfg = preset("smoke", ["train.device=cpu", "autoencoder.epochs=3", "train.autoencoder_max_steps=0"])
    calls = []
    real, real_loader = MovementConvEncoder.forward, ae_stage.make_loader

    def forward(self, x):
        calls.append((torch.is_grad_enabled(), self.training))
        return real(self, x)

    def two_batches(*args, **kwargs):  # short epochs (and validations): the modes are what is tested
        return itertools.islice(real_loader(*args, **kwargs), 2)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(MovementConvEncoder, "forward", forward)
        mp.setattr(ae_stage, "make_loader", two_batches)
        summary = train_run(cfg, corpus, tmp_path / "run", stages=("autoencoder",), progress=False)["autoencoder"]
    assert summary["epochs"] == 3 and summary["val"] is not None, summary
    train = [mode for grad, mode in calls if grad]
    val = [mode for grad, mode in calls if not grad]
    assert len(train) == summary["steps"] == 6 and len(val) == 6  # 2 + 2 batches in each of the 3 epochs
    assert all(train), "a training step ran in eval mode (dropout off) after a validation"
    assert not any(val)  # the autoencoder validates in eval mode (official)


def test_no_progress_writes_log_lines_a_batch_queue_can_show(capsys):
    # `train --no-progress` (progress="log"): plain lines instead of bars, at most every `every`
    # seconds, whenever the description changes (the curriculum length) and at the stage's end
    from t2mlab.train.loop import LogLines, progress_bar

    assert isinstance(progress_bar(10, "vae", "log"), LogLines)
    bar = LogLines(None, "vae L=2", every=3600.0)
    for _ in range(3):
        bar.update()
        bar.set_postfix(loss="0.5000", epoch=0)
    assert capsys.readouterr().err == ""  # nothing yet: the interval has not passed
    bar.set_description("vae L=3")  # a new curriculum length: the old one's line first
    bar.update()
    bar.close()
    lines = capsys.readouterr().err.splitlines()
    assert [line.split(" (")[0] for line in lines] == ["vae L=2: step 3, loss=0.5000, epoch=0",
                                                        "vae L=3: step 4, loss=0.5000, epoch=0"]
    assert all(line.endswith("steps/s)") for line in lines)
    every = LogLines(5, "autoencoder", every=0.0)  # an interval of 0: a line per step, with the total
    every.update()
    assert capsys.readouterr().err.startswith("autoencoder: step 1/5")


def test_the_train_command_without_progress_bars_logs_each_stage(tmp_path, capsys):
    from t2mlab.data.synthetic import generate_corpus
    from t2mlab.train.runner import cli_train

    corpus = generate_corpus(tmp_path / "corpus", motions=40, seed=0, progress=False)
    assert cli_train(corpus, tmp_path / "run", "smoke", progress="log") == 0
    err = capsys.readouterr().err
    for stage in ("autoencoder: step 3/3", "length: step 3/3", "vae L=2: step", "vae L=4: step 6/6"):
        assert stage in err, err
