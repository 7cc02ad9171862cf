"""The command line's success paths: every flag reaches the library, and ``python -m t2mlab`` runs.

One 40-motion corpus, one smoke run trained *through the CLI* (with ``--set`` overrides) and one
smoke evaluator, shared by the module. Each test checks what a flag changes in the files the
command writes, so a handler that drops a flag (or an entry point that does nothing) fails here.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from t2mlab.cli import main
from t2mlab.config import preset
from t2mlab.representation import features_to_joints

ROOT = Path(__file__).resolve().parents[1]
TEXT = "a person walks forward and then turns left"
# overrides given to `train --set`: neither is the smoke preset's own value
SET = {"vae.z_dim": 6, "train.seed": 3}
# the test split of a 40-motion corpus has 12 items: the protocol sizes of tests/test_protocol.py
SMALL = ["--batch-size", "4", "--mm-num-samples", "5", "--diversity-times", "5"]


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    from t2mlab.data.synthetic import generate_corpus
    from t2mlab.eval.evaluator import train_evaluator

    root = tmp_path_factory.mktemp("cli_success")
    corpus = generate_corpus(root / "corpus", motions=40, seed=0, progress=False)
    run = root / "run"
    argv = ["train", "--data", str(corpus), "--out", str(run), "--preset", "smoke", "--threads", "1", "--no-progress"]
    for key, value in SET.items():
        argv += ["--set", f"{key}={value}"]
    assert main(argv) == 0
    ev = train_evaluator(preset("smoke"), corpus, root / "evaluators", progress=False)
    return {"corpus": Path(corpus), "run": run, "ev": ev, "root": root}


def _corpus_features(corpus: Path) -> np.ndarray:
    return np.load(sorted((corpus / "new_joint_vecs").glob("*.npy"))[0])


def test_python_dash_m_t2mlab_converts_features_to_joints_in_a_subprocess(setup, tmp_path):
    feats = _corpus_features(setup["corpus"])
    np.save(tmp_path / "feats.npy", feats)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])))
    proc = subprocess.run([sys.executable, "-m", "t2mlab", "joints", "feats.npy", "--out", "joints.npy"],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "wrote" in proc.stdout
    joints = np.load(tmp_path / "joints.npy")
    assert joints.shape == (len(feats), 22, 3)
    np.testing.assert_allclose(joints, features_to_joints(feats), rtol=0, atol=1e-6)
    # and a user's mistake is exit status 2 with one line, from the real entry point too
    bad = subprocess.run([sys.executable, "-m", "t2mlab", "joints", "missing.npy", "--out", "x.npy"],
                         cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and bad.stderr.startswith("error: ")


def test_train_set_overrides_reach_the_run_config(setup):
    cfg = json.loads((setup["run"] / "config.json").read_text())
    for key, value in SET.items():
        section, name = key.split(".")
        assert cfg[section][name] == value, key
    assert cfg["preset"] == "smoke"
    # the smoke preset itself still applies under the overrides
    assert cfg["vae"]["text_hidden"] == preset("smoke").vae.text_hidden


@pytest.mark.parametrize("n, length, frames", [(2, "48", 48), (3, "101", 100)])
def test_generate_writes_n_motions_of_the_given_length(setup, tmp_path, n, length, frames):
    out = tmp_path / "gen.npy"
    assert main(["generate", str(setup["run"]), TEXT, "-n", str(n), "--length", length, "--out", str(out)]) == 0
    assert np.load(tmp_path / "gen.npy").shape == (n, frames, 22, 3)
    assert np.load(tmp_path / "gen_features.npy").shape == (n, frames, 263)
    assert np.load(tmp_path / "gen_lengths.npy").tolist() == [frames] * n
    info = json.loads((tmp_path / "gen.json").read_text())
    assert info["lengths"] == [frames] * n and info["text"] == TEXT


def test_evaluate_runs_the_requested_number_of_replications(setup, tmp_path):
    out = tmp_path / "results.json"
    rc = main(["evaluate", str(setup["run"]), "--data", str(setup["corpus"]), "--out", str(out),
               "--evaluator", str(setup["ev"].path), "--replications", "2", "--workers", "1", "--no-progress",
               *SMALL, "--mm-num-repeats", "4", "--mm-times", "2"])
    assert rc == 0
    res = json.loads(out.read_text())
    assert len(res["replications"]) == 2
    assert {r["replication"] for r in res["records"]} == {0, 1}
    assert res["summary"] and all(row["n"] == 2 for row in res["summary"])
    prot = res["provenance"]["protocol"]
    assert (prot["batch_size"], prot["mm_num_samples"], prot["diversity_times"]) == (4, 5, 5)
    assert (prot["mm_num_repeats"], prot["mm_times"]) == (4, 2)  # every protocol size of a spec, on the command line


def test_joints_skeleton_kit_converts_kit_features(tmp_path, capsys):
    rng = np.random.default_rng(0)
    feats = (0.1 * rng.standard_normal((30, 251))).astype(np.float32)  # KIT-ML: 21 joints, 251-d
    np.save(tmp_path / "kit.npy", feats)
    assert main(["joints", str(tmp_path / "kit.npy"), "--skeleton", "kit", "--out", str(tmp_path / "j.npy")]) == 0
    joints = np.load(tmp_path / "j.npy")
    assert joints.shape == (30, 21, 3) and np.isfinite(joints).all()
    np.testing.assert_array_equal(joints, features_to_joints(feats, skeleton="kit"))
    assert "wrote" in capsys.readouterr().out
