"""Every one of the 16 ablation-switch combinations trains a VAE step and generates finite motions."""

from __future__ import annotations

import itertools
import shutil

import numpy as np
import pytest

from t2mlab.checkpoint import load_checkpoint
from t2mlab.config import from_json, preset
from t2mlab.train import train_run


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    """A smoke run with the autoencoder and the shared assets (the VAE is retrained per case)."""
    from t2mlab.data.synthetic import generate_corpus

    root = tmp_path_factory.mktemp("corpus40")
    generate_corpus(root, motions=40, seed=0, progress=False)
    run = tmp_path_factory.mktemp("runs") / "smoke"
    train_run(preset("smoke"), root, run, stages=("autoencoder",), progress=False)
    return run, None


def _weights(run, stage):
    return load_checkpoint(run / stage / "checkpoint.pt")["models"]


SWITCHES = list(itertools.product([True, False], repeat=4))


@pytest.mark.parametrize("snippets,attention,pos_tags,tta", SWITCHES,
                         ids=[f"snc{int(a)}-att{int(b)}-pos{int(c)}-poe{int(d)}" for a, b, c, d in SWITCHES])
def test_every_ablation_trains_a_step_and_generates(smoke_run, tmp_path, snippets, attention, pos_tags, tta):
    from t2mlab.generate import generate

    base, _ = smoke_run
    run = tmp_path / "abl"
    shutil.copytree(base, run, ignore=shutil.ignore_patterns("vae", "length"))  # reuse assets and autoencoder
    cfg = preset("smoke", [f"vae.snippets={snippets}", f"vae.attention={attention}", f"text.pos_tags={pos_tags}",
                           f"vae.tta_encoding={tta}", "train.vae_max_steps=1"])
    data = from_json((base / "config.json").read_text()).data.path
    s = train_run(cfg, data, run, stages=("vae",), progress=False)["vae"]
    assert s["steps"] == 1 and np.isfinite(s["final"]["loss"])
    assert ("movement_decoder" in _weights(run, "vae")) == snippets  # w/o SnC: no autoencoder at all
    g = generate(run, "a person walks forward", n=2, length=48, seed=0)
    assert [f.shape for f in g.features] == [(48, 263)] * 2 and [j.shape for j in g.joints] == [(48, 22, 3)] * 2
    assert all(np.isfinite(f).all() for f in g.features) and all(np.isfinite(j).all() for j in g.joints)
    assert (g.attention[0] is None) == (not attention)
