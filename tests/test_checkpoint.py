"""Safe checkpoints: atomic writes, config beside, weights-only loading, clear errors."""

import os

import pytest
import torch

from t2mlab.checkpoint import load_checkpoint, load_config, save_checkpoint
from t2mlab.config import preset
from t2mlab.errors import T2MLabError


def test_round_trip_keeps_tensors_state_dicts_and_plain_values(tmp_path):
    net = torch.nn.Linear(3, 2)
    state = {"model": net.state_dict(), "step": 7, "loss": [1.5, 0.5], "name": "ae",
             "rng": torch.get_rng_state(), "nested": {"a": None, "b": (1, 2)}}
    cfg = preset("smoke", ["vae.z_dim=6"])
    path = save_checkpoint(tmp_path / "run" / "latest.pt", state, cfg)
    back = load_checkpoint(path)
    assert back["step"] == 7 and back["loss"] == [1.5, 0.5] and back["name"] == "ae"
    for k, v in net.state_dict().items():
        assert torch.equal(back["model"][k], v)
    assert torch.equal(back["rng"], state["rng"])
    assert load_config(tmp_path / "run") == cfg  # config.json written beside


def test_save_leaves_no_temp_files_and_replaces_atomically(tmp_path):
    p = tmp_path / "ck.pt"
    save_checkpoint(p, {"x": torch.ones(2)}, None)
    save_checkpoint(p, {"x": torch.zeros(2)}, None)
    assert sorted(os.listdir(tmp_path)) == ["ck.pt"]
    assert torch.equal(load_checkpoint(p)["x"], torch.zeros(2))


def test_save_refuses_objects_weights_only_loading_cannot_read(tmp_path):
    with pytest.raises(T2MLabError, match="state.opt"):
        save_checkpoint(tmp_path / "ck.pt", {"opt": torch.optim.SGD(torch.nn.Linear(1, 1).parameters(), lr=1)}, None)
    assert not (tmp_path / "ck.pt").exists()


def test_missing_corrupt_and_unsafe_files_are_clear_errors(tmp_path):
    with pytest.raises(T2MLabError, match="does not exist"):
        load_checkpoint(tmp_path / "nope.pt")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint at all" * 5)
    with pytest.raises(T2MLabError, match="corrupt"):
        load_checkpoint(bad)
    good = tmp_path / "good.pt"
    torch.save({"x": torch.zeros(1000)}, good)
    trunc = tmp_path / "trunc.pt"
    trunc.write_bytes(good.read_bytes()[:1500])
    with pytest.raises(T2MLabError, match="corrupt"):
        load_checkpoint(trunc)
    unsafe = tmp_path / "unsafe.pt"
    torch.save({"obj": torch.nn.Linear(1, 1)}, unsafe)  # a pickled module, not a state dict
    with pytest.raises(T2MLabError, match="weights_only"):
        load_checkpoint(unsafe)
    with pytest.raises(T2MLabError, match="config.json"):
        load_config(tmp_path)


def test_written_files_follow_the_umask_not_mkstemps_private_mode(tmp_path):
    # checkpoints, config.json, word vectors and the tagger used to come out 0600 (mkstemp)
    import numpy as np

    from t2mlab.text.tagger import Tagger
    from t2mlab.text.vectors import WordVectors

    old = os.umask(0o022)
    try:
        save_checkpoint(tmp_path / "stage" / "checkpoint.pt", {"x": torch.zeros(2)}, preset("smoke"))
        WordVectors(["sos", "eos", "unk", "walk"], np.ones((4, 3), np.float32)).save(tmp_path, "vectors")
        Tagger.fit([("a man walks.", ["a/DET", "man/NOUN", "walk/VERB"])]).save(tmp_path / "tagger.json")
    finally:
        os.umask(old)
    for rel in ("stage/checkpoint.pt", "stage/config.json", "vectors.npy", "vectors.json", "tagger.json"):
        assert (tmp_path / rel).stat().st_mode & 0o777 == 0o644, rel


def test_garbage_stage_checkpoint_names_the_file_and_the_retrain_fix_without_unsafe_advice(tmp_path):
    from t2mlab.train.loop import load_stage

    (tmp_path / "vae").mkdir()
    (tmp_path / "vae" / "checkpoint.pt").write_text("garbage\n")  # `echo garbage > run/vae/checkpoint.pt`
    with pytest.raises(T2MLabError) as err:
        load_stage(tmp_path, "vae")
    msg = str(err.value)
    assert str(tmp_path / "vae" / "checkpoint.pt") in msg and "corrupt" in msg
    assert "--stage vae" in msg and f"delete {tmp_path / 'vae'}" in msg
    assert "\n" not in msg and "weights_only` set to `False" not in msg and "False" not in msg
    with pytest.raises(T2MLabError) as err:
        load_checkpoint(tmp_path / "vae" / "checkpoint.pt")
    assert "\n" not in str(err.value) and "False" not in str(err.value)
