"""Official checkpoints load into t2mlab modules: written here in the released layout (keys
and shapes from official-checkpoint-keys.json, random values), loaded with weights_only=True
and strict=True, every tensor compared; mismatches are clear errors."""

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from t2mlab.errors import T2MLabError
from t2mlab.models import drop_contacts
from t2mlab.models.official import (FILES, generator_file, load_official_autoencoder,
                                    load_official_evaluator, load_official_generator,
                                    load_official_length_estimator, load_official_meta,
                                    load_official_models, official_config)

torch.set_num_threads(1)
KEYS_JSON = Path(__file__).resolve().parents[1].parent / "shared" / "design" / "official-checkpoint-keys.json"


def _sinusoid(n, d):
    pos = np.arange(n)[:, None]
    div = np.exp(np.arange(0, d, 2) * -(math.log(10000.0) / d))
    pe = np.zeros((n, d), np.float32)
    pe[:, 0::2], pe[:, 1::2] = np.sin(pos * div), np.cos(pos * div)
    return torch.from_numpy(pe)


def _adam_state():
    net = torch.nn.Linear(2, 2)
    opt = torch.optim.Adam(net.parameters(), lr=1e-4)
    net(torch.ones(1, 2)).sum().backward()
    opt.step()
    return opt.state_dict()


@pytest.fixture(scope="module")
def official_root(tmp_path_factory):
    """A checkpoints/t2m folder in the official layout with random official-shaped weights."""
    if not KEYS_JSON.is_file():
        pytest.skip(f"{KEYS_JSON} is absent (it sits beside the checkout in ../shared)")
    spec = json.loads(KEYS_JSON.read_text())
    g = torch.Generator().manual_seed(0)
    modules = {}
    for long_name, body in spec["modules"].items():
        sd = {}
        for key, shape in body["state_dict"].items():
            sd[key] = _sinusoid(*shape) if key.endswith("positional_encoder.pe") else torch.randn(*shape, generator=g) * 0.05
        modules[long_name.split(" ")[0]] = sd
    root = tmp_path_factory.mktemp("checkpoints") / "t2m"
    for rel, entries in spec["checkpoint_files"].items():
        if rel == "note":
            continue
        ckpt = {"ep": 344, "total_it": 12345}
        for key, module_name in entries.items():
            if key.startswith("opt_"):
                ckpt[key if key != "opt_*" else "opt_text_enc"] = _adam_state()
            else:
                ckpt[key] = modules[module_name]
        path = root / rel
        path.parent.mkdir(parents=True)
        torch.save(ckpt, path)
    meta = root / "Comp_v6_KLD01" / "meta"
    meta.mkdir()
    np.save(meta / "mean.npy", np.zeros(263, np.float32))
    np.save(meta / "std.npy", np.ones(263, np.float32))
    return root, modules


def _assert_loaded(module, expected):
    got = module.state_dict()
    assert got.keys() == expected.keys()
    for k, v in expected.items():
        assert torch.equal(got[k], v), k


def test_generator_checkpoint_loads_every_tensor_and_generates(official_root):
    root, mods = official_root
    vae, enc, dec = load_official_generator(root / generator_file("t2m"))
    for part, name in [(vae.text_encoder, "text_encoder"), (vae.attention, "attention"),
                       (vae.prior, "prior"), (vae.posterior, "posterior"),
                       (vae.generator, "generator"), (enc, "movement_encoder"), (dec, "movement_decoder")]:
        _assert_loaded(part, mods[name])
    with torch.no_grad():
        torch.testing.assert_close(vae.start_code, enc(drop_contacts(torch.zeros(1, 4, 263)))[0, 0])
    assert vae.attention_mask is False  # official behaviour: no padding mask
    word_emb, pos = torch.randn(1, 6, 300), torch.zeros(1, 6, 15)
    out = vae.generate(word_emb, pos, torch.tensor([6]), torch.tensor([40]),
                       generator=torch.Generator().manual_seed(0))
    assert out.codes.shape == (1, 10, 512) and out.att_weights.shape == (1, 6, 10)
    with torch.no_grad():
        assert dec(out.codes).shape == (1, 40, 263)


def test_autoencoder_length_and_evaluator_checkpoints_load(official_root):
    root, mods = official_root
    enc, dec = load_official_autoencoder(root / FILES["autoencoder"])
    _assert_loaded(enc, mods["movement_encoder"])
    _assert_loaded(dec, mods["movement_decoder"])
    est = load_official_length_estimator(root / FILES["length_estimator"])
    _assert_loaded(est, mods["length_estimator"])
    text, motion, ev_enc = load_official_evaluator(root / FILES["evaluator"])
    _assert_loaded(text, mods["evaluator_text"])
    _assert_loaded(motion, mods["evaluator_motion"])
    _assert_loaded(ev_enc, mods["movement_encoder"])


def test_load_official_models_reads_the_whole_folder_and_meta(official_root):
    root, _ = official_root
    models = load_official_models(root)
    assert set(models) == {"vae", "movement_encoder", "movement_decoder", "length_estimator",
                           "evaluator_text", "evaluator_motion", "evaluator_movement_encoder"}
    mean, std = load_official_meta(root)
    assert mean.shape == std.shape == (263,)
    with pytest.raises(T2MLabError, match="not a folder"):
        load_official_models(root / "nowhere")
    # a checkpoints/kit folder read as t2m (the default) names the dataset to pass
    kit = root.parent / "kit_layout"
    (kit / "Comp_v6_KLD005").mkdir(parents=True)
    with pytest.raises(T2MLabError, match=r"no Comp_v6_KLD01/ but Comp_v6_KLD005/, the kit generator; pass dataset='kit'"):
        load_official_models(kit)
    with pytest.raises(T2MLabError, match="must be 't2m' or 'kit'"):
        load_official_models(kit, dataset="humanml3d")


def test_renamed_or_reshaped_key_is_a_clear_error(official_root, tmp_path):
    root, _ = official_root
    ckpt = torch.load(root / FILES["length_estimator"], weights_only=True)
    sd = dict(ckpt["estimator"])
    sd["output.9.weight"] = torch.zeros(40, 128)  # 40 length bins instead of 50
    torch.save({"estimator": sd}, tmp_path / "shape.tar")
    with pytest.raises(T2MLabError, match=r"'estimator'.*output\.9\.weight \(40, 128\) vs \(50, 128\)"):
        load_official_length_estimator(tmp_path / "shape.tar")
    sd = dict(ckpt["estimator"])
    sd["gru.weight_ih"] = sd.pop("gru.weight_ih_l0")
    torch.save({"estimator": sd}, tmp_path / "name.tar")
    with pytest.raises(T2MLabError, match="missing keys.*gru.weight_ih_l0.*unexpected keys.*gru.weight_ih"):
        load_official_length_estimator(tmp_path / "name.tar")
    torch.save({"other": {}}, tmp_path / "entry.tar")
    with pytest.raises(T2MLabError, match="no 'estimator' entry"):
        load_official_length_estimator(tmp_path / "entry.tar")


def test_wrong_sizes_or_switches_are_refused(official_root):
    root, _ = official_root
    from t2mlab.config import apply_overrides, preset

    with pytest.raises(T2MLabError, match="shape mismatches"):
        load_official_length_estimator(root / FILES["length_estimator"], preset("smoke"))
    no_att = apply_overrides(official_config(), ["vae.attention=false"])
    with pytest.raises(T2MLabError, match="ablation switches"):
        load_official_generator(root / generator_file("t2m"), no_att)


def test_checkpoint_with_arbitrary_objects_is_not_unpickled(tmp_path):
    torch.save({"estimator": torch.nn.Linear(1, 1)}, tmp_path / "evil.tar")
    with pytest.raises(T2MLabError, match="weights_only"):
        load_official_length_estimator(tmp_path / "evil.tar")


def test_official_config_for_kit_uses_its_pose_size_and_curriculum():
    cfg = official_config("kit")
    assert cfg.data.dim_pose == 251 and cfg.vae.curriculum_start == 6
    assert cfg.generate.min_mov_length == 6 and cfg.vae.lambda_kld == 0.005
    assert generator_file("kit").startswith("Comp_v6_KLD005/")
