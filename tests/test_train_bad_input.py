"""Bad input to training: broken data, a diverging loss, an impossible batch, lost or damaged run files.

Each is one ``T2MLabError`` sentence naming the problem and the fix (or, for a clip the
official loader would skip, a visible warning), never a NaN model marked done.
"""

from __future__ import annotations

import re
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest
import torch

from t2mlab.config import preset
from t2mlab.errors import T2MLabError
from t2mlab.train import StageStopped, train_run


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    from t2mlab.data.synthetic import generate_corpus

    root = tmp_path_factory.mktemp("corpus40")
    generate_corpus(root, motions=40, seed=0, progress=False)
    return root


@pytest.fixture()
def data(corpus, tmp_path):
    """A private copy of the corpus that a test may damage."""
    return shutil.copytree(corpus, tmp_path / "data")


def _train_ids(data):
    return [line.strip() for line in (data / "train.txt").read_text().splitlines() if line.strip()]


def test_nan_features_stop_training_with_the_file_and_data_check(data, tmp_path):
    # audit: NaN in column 5 of every train clip trained a NaN model, "run folder ready", rc 0
    for motion_id in _train_ids(data):
        path = data / "new_joint_vecs" / f"{motion_id}.npy"
        x = np.load(path)
        x[:, 5] = np.nan
        np.save(path, x)
    with pytest.raises(T2MLabError) as err:
        train_run(preset("smoke"), data, tmp_path / "run", progress=False)
    msg = str(err.value)
    assert "new_joint_vecs" in msg and "NaN or inf" in msg and "NaN model" in msg and "data check" in msg
    assert not (tmp_path / "run" / "autoencoder" / "DONE").exists()


def test_nan_frames_reaching_a_dataset_stop_it_with_the_file_and_column(data):
    # the safety net behind build_items' check: a file changed after its items were built
    from t2mlab.data import HumanML3DFolder
    from t2mlab.train.dataset import MotionWindowDataset

    folder = HumanML3DFolder(data)
    ds = MotionWindowDataset(folder, "train", np.zeros(263, np.float32), np.ones(263, np.float32), window=8)
    victim = ds.ids[0]
    path = data / "new_joint_vecs" / f"{victim}.npy"
    x = np.load(path)
    x[:, 5] = np.nan
    np.save(path, x)
    with pytest.raises(T2MLabError, match=r"holds non-finite feature values .* column 5"):
        ds[0]


def test_a_truncated_clip_is_skipped_with_a_warning_naming_it(data, tmp_path):
    victim = _train_ids(data)[0]
    path = data / "new_joint_vecs" / f"{victim}.npy"
    path.write_bytes(path.read_bytes()[:400])  # cut short: the header promises more rows
    with pytest.warns(UserWarning) as caught:
        train_run(preset("smoke"), data, tmp_path / "run", stages=("autoencoder",), progress=False)
    messages = [str(w.message) for w in caught]
    # the run's item list (build_items) and the autoencoder's windows each say what they skipped
    assert any(re.search(rf"MotionWindowDataset skipped 1 ids .*first: {victim}", m) for m in messages)
    assert any(re.search(rf"build_items skipped 1 ids .*first: {victim}", m) for m in messages)


@pytest.mark.parametrize("stage", ["autoencoder", "vae"])
def test_a_non_finite_loss_stops_the_stage_without_done(corpus, tmp_path, monkeypatch, stage):
    import t2mlab.train.autoencoder as ae_mod
    import t2mlab.train.vae as vae_mod

    run = tmp_path / "run"
    if stage == "vae":
        train_run(preset("smoke"), corpus, run, stages=("autoencoder",), progress=False)
        real = vae_mod.vae_losses
        monkeypatch.setattr(vae_mod, "vae_losses", lambda *a, **k: {n: x * np.inf for n, x in real(*a, **k).items()})
    else:
        real = ae_mod.autoencoder_loss
        monkeypatch.setattr(ae_mod, "autoencoder_loss",
                            lambda *a, **k: {n: x * torch.tensor(np.nan) for n, x in real(*a, **k).items()})
    with pytest.raises(T2MLabError) as err:
        train_run(preset("smoke"), corpus, run, stages=(stage,), progress=False)
    msg = str(err.value)
    assert f"{stage} training loss became" in msg and f"{stage}.lr" in msg and "step 1" in msg
    assert not (run / stage / "DONE").exists()


def test_a_vae_batch_larger_than_every_curriculum_length_is_an_error_not_an_untrained_done(corpus, tmp_path):
    # audit: vae.batch_size=100000 gave "vae: 0 steps", vae/DONE, and generate used an untrained VAE
    run = tmp_path / "run"
    train_run(preset("smoke"), corpus, run, stages=("autoencoder",), progress=False)
    with pytest.raises(T2MLabError) as err:
        train_run(preset("smoke", ["vae.batch_size=100000"]), corpus, run, stages=("vae",), progress=False)
    msg = str(err.value)
    assert "vae.batch_size=100000" in msg and "items" in msg and "0 steps" in msg
    assert not (run / "vae").exists()
    fresh = tmp_path / "fresh"  # all stages asked for: refused before the first one trains
    with pytest.raises(T2MLabError, match="vae.batch_size=100000"):
        train_run(preset("smoke", ["vae.batch_size=100000"]), corpus, fresh, progress=False)
    assert not (fresh / "autoencoder").exists() and not (fresh / "length").exists()


def test_a_done_marker_without_its_checkpoint_retrains_the_stage(corpus, tmp_path):
    # audit: rm run/vae/checkpoint.pt -> train said "vae: reused" and generate stayed broken
    run = tmp_path / "run"
    train_run(preset("smoke"), corpus, run, stages=("autoencoder", "vae"), progress=False)
    (run / "vae" / "checkpoint.pt").unlink()
    with pytest.warns(UserWarning, match="checkpoint.pt is missing"):
        again = train_run(preset("smoke"), corpus, run, stages=("autoencoder", "vae"), progress=False)
    assert again["autoencoder"]["reused"] and not again["vae"].get("reused")
    assert again["vae"]["steps"] == preset("smoke").train.vae_max_steps
    assert (run / "vae" / "checkpoint.pt").is_file()
    # interrupted after its first checkpoint, the retrain must resume, not pass for finished
    (run / "vae" / "checkpoint.pt").unlink()

    def stop(stage, step, losses):
        if stage == "vae" and step == 2:
            raise StageStopped("simulated kill")

    with pytest.warns(UserWarning, match="stale marker was removed") as caught, pytest.raises(StageStopped):
        train_run(preset("smoke"), corpus, run, stages=("autoencoder", "vae"), progress=False, checkpoint_every=1,
                  hook=stop)
    assert len([w for w in caught if "stale marker" in str(w.message)]) == 1  # one warning, not one per check
    assert not (run / "vae" / "DONE").exists() and (run / "vae" / "checkpoint.pt").is_file()
    resumed = train_run(preset("smoke"), corpus, run, stages=("autoencoder", "vae"), progress=False)
    assert not resumed["vae"].get("reused") and resumed["vae"]["steps"] == preset("smoke").train.vae_max_steps


def test_generate_reads_a_run_without_changing_it(trained, tmp_path):
    # audit: with vae/checkpoint.pt gone, generate deleted vae/DONE and warned "(it trains again)"
    from t2mlab.generate import generate

    run = shutil.copytree(trained, tmp_path / "run")
    (run / "vae" / "checkpoint.pt").unlink()
    before = sorted(p.relative_to(run) for p in run.rglob("*"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no "stale marker removed" warning either
        with pytest.raises(T2MLabError, match=r"marks its temporal VAE finished \(vae/DONE\) but .*checkpoint.pt is "
                           r"missing .*put the checkpoint back, or retrain the stage"):
            generate(run, "a person walks forward", n=1, length=48)
    assert sorted(p.relative_to(run) for p in run.rglob("*")) == before


@pytest.fixture(scope="module")
def trained(corpus, tmp_path_factory):
    run = tmp_path_factory.mktemp("runs") / "smoke"
    train_run(preset("smoke"), corpus, run, progress=False)
    return run


@pytest.mark.parametrize("damage,match", [
    (lambda run: np.save(run / "meta" / "std.npy", np.ones(10, np.float32)), r"shape \(10,\), expected \(263,\)"),
    (lambda run: np.save(run / "meta" / "mean.npy", np.full(263, np.nan, np.float32)), "non-finite"),
    (lambda run: np.save(run / "meta" / "std.npy", np.zeros(263, np.float32)), "non-positive"),
    (lambda run: (run / "vectors.json").write_text("[]"), "word vectors .* damaged"),
    (lambda run: (run / "meta" / "mean.npy").write_bytes(b"garbage"), "not a readable .npy file"),
    (lambda run: (run / "tagger.json").write_text("{ cut sho"), "tagger file .* is not valid JSON"),
    (lambda run: (run / "vectors.json").unlink(), "no saved word vectors"),  # train rebuilds a missing one
])
def test_damaged_run_files_are_one_sentence_errors_for_generate_and_train(trained, corpus, tmp_path, damage, match):
    from t2mlab.generate import load_run

    run = shutil.copytree(trained, tmp_path / "run")
    damage(run)
    with pytest.raises(T2MLabError, match=match) as err:
        load_run(run)
    assert "\n" not in str(err.value)
    # the fix a user can follow: the exact train command (this run's data folder and preset), not an API call
    assert f"delete {run / 'assets.json'} and rerun `python -m t2mlab train --data {Path(corpus).resolve()} " \
           f"--out {run} --preset smoke`" in str(err.value), str(err.value)
    assert ".save" not in str(err.value) and "numpy" not in str(err.value)
    if match == "no saved word vectors":  # a missing asset: `train` rebuilds it (and keeps the stages)
        again = train_run(preset("smoke"), corpus, run, progress=False)
        assert all(s.get("reused") for s in again.values()) and load_run(run) is not None
        return
    with pytest.raises(T2MLabError, match=match):
        train_run(preset("smoke"), corpus, run, progress=False)


def test_deleting_assets_json_rebuilds_damaged_meta_stats_as_the_error_says(trained, corpus, tmp_path):
    run = shutil.copytree(trained, tmp_path / "run")
    good, vectors = np.load(run / "meta" / "std.npy"), (run / "vectors.npy").read_bytes()
    np.save(run / "meta" / "std.npy", np.ones(10, np.float32))
    with pytest.raises(T2MLabError, match="assets.json"):
        train_run(preset("smoke"), corpus, run, progress=False)
    (run / "assets.json").unlink()
    again = train_run(preset("smoke"), corpus, run, progress=False)
    assert all(s["reused"] for s in again.values())
    np.testing.assert_array_equal(np.load(run / "meta" / "std.npy"), good)
    assert (run / "vectors.npy").read_bytes() == vectors  # the rebuild is deterministic: stages stay valid


@pytest.mark.parametrize("damage", [lambda b: b"garbage\n", lambda b: b[: len(b) // 2]])
def test_a_damaged_checkpoint_beside_done_is_not_reused(corpus, tmp_path, damage):
    # audit: `echo garbage > run/vae/checkpoint.pt` then train said "vae: reused"
    run = tmp_path / "run"
    train_run(preset("smoke"), corpus, run, stages=("autoencoder",), progress=False)
    ckpt = run / "autoencoder" / "checkpoint.pt"
    ckpt.write_bytes(damage(ckpt.read_bytes()))
    with pytest.raises(T2MLabError, match=r"checkpoint.pt is damaged .*cannot be reused; retrain the stage: delete"):
        train_run(preset("smoke"), corpus, run, stages=("autoencoder",), progress=False)


def test_reading_a_loss_log_names_what_is_wrong(tmp_path):
    from t2mlab.train.loop import read_losses

    stage = tmp_path / "run" / "vae"
    stage.mkdir(parents=True)
    (stage / "losses.csv").write_text("step,epoch,split,loss\n1,0,train,0.5\n2,0,train,abc\n")
    with pytest.raises(T2MLabError, match=r"losses.csv line 3: column 'loss' holds 'abc', not a number"):
        read_losses(stage / "losses.csv")
    with pytest.raises(T2MLabError, match=r"is a folder, not a loss log; pass .*vae/losses.csv"):
        read_losses(stage)
    with pytest.raises(T2MLabError, match=r"is a folder, not a loss log; pass RUN/<stage>/losses.csv"):
        read_losses(tmp_path / "run")
    (stage / "losses.csv").write_bytes(b"\xff\xfe\x00binary")
    with pytest.raises(T2MLabError, match="not a text loss log"):
        read_losses(stage / "losses.csv")


def test_a_damaged_config_json_is_named(tmp_path):
    from t2mlab.checkpoint import load_config

    (tmp_path / "config.json").write_text("{ not json")
    with pytest.raises(T2MLabError, match=r"config.json is not valid JSON .*rerunning `python -m t2mlab train "
                       r"--data DIR --out \S+` with the same --preset/--set flags"):
        load_config(tmp_path)
    (tmp_path / "config.json").write_bytes(b"\xff\xfe\x00")
    with pytest.raises(T2MLabError, match=r"config.json is not a text config"):
        load_config(tmp_path)
    # the run's provenance.json still names the data folder: the fix is the exact command
    (tmp_path / "provenance.json").write_text('{"data": "/data/my corpus"}')
    with pytest.raises(T2MLabError, match=r"--data '/data/my corpus' --out "):
        load_config(tmp_path)


def test_train_command_reads_the_data_folder_and_preset_of_a_run(tmp_path):
    from t2mlab.checkpoint import train_command

    assert train_command(tmp_path / "nothing") == (f"`python -m t2mlab train --data DIR --out {tmp_path / 'nothing'}` "
                                                   "with the same --preset/--set flags as before")
    (tmp_path / "config.json").write_text('{"preset": "lab", "data": {"path": "/d/synth"}}')
    assert train_command(tmp_path, "vae") == (f"`python -m t2mlab train --data /d/synth --out {tmp_path} --preset lab "
                                              "--stage vae` with the same --set flags as before")
