"""Run configuration: presets, dotted overrides with type checks, JSON round trip, hash."""

import json
import re

import pytest

from t2mlab.config import (PRESETS, RunConfig, apply_overrides, config_hash, from_json, preset,
                           resolve_device, to_json, valid_keys)
from t2mlab.errors import T2MLabError


def test_paper_preset_carries_the_official_defaults():
    cfg = preset("paper")
    assert cfg == RunConfig(preset="paper")
    assert (cfg.vae.text_hidden, cfg.vae.att_dim, cfg.vae.z_dim, cfg.vae.dec_hidden) == (512, 512, 128, 1024)
    assert (cfg.vae.lambda_kld, cfg.vae.lr, cfg.vae.dec_lr_scale, cfg.vae.tf_ratio) == (0.01, 2e-4, 0.1, 0.4)
    assert (cfg.vae.curriculum_start, cfg.vae.curriculum_end, cfg.vae.patience) == (10, 49, 3)
    assert (cfg.autoencoder.window, cfg.autoencoder.lambda_sparsity, cfg.autoencoder.latent) == (24, 0.001, 512)
    assert cfg.data.dim_pose == 263 and cfg.data.effective_feat_bias == 25.0
    assert cfg.evaluator.margin == 10.0 and cfg.generate.min_mov_length == 10
    assert all([cfg.vae.snippets, cfg.vae.attention, cfg.vae.tta_encoding, cfg.text.pos_tags,
                cfg.generate.length_estimator, cfg.vae.attention_mask, cfg.text.official_flip])


def test_setting_the_dataset_brings_its_official_constants_unless_set_or_changed_by_the_preset():
    # official-t2m-code.md §0: KIT keeps clips of 24 frames and up, starts the curriculum at 6
    # snippets, resamples lengths below 6 snippets and was released with lambda_kld 0.005
    kit = preset("paper", ["data.dataset=kit"])
    assert (kit.data.dim_pose, kit.data.min_motion_len, kit.vae.curriculum_start) == (251, 24, 6)
    assert (kit.generate.min_mov_length, kit.vae.lambda_kld) == (6, 0.005)
    assert apply_overrides(kit, ["data.dataset=t2m"]) == preset("paper")  # and back
    mine = preset("paper", ["vae.lambda_kld=0.02", "data.dataset=kit", "data.min_motion_len=30"])
    assert (mine.vae.lambda_kld, mine.data.min_motion_len, mine.vae.curriculum_start) == (0.02, 30, 6)
    smoke = preset("smoke", ["data.dataset=kit"])  # the smoke curriculum (2..4) is the preset's own
    assert (smoke.vae.curriculum_start, smoke.vae.curriculum_end, smoke.data.min_motion_len) == (2, 4, 24)
    assert preset("lab", ["data.dataset=t2m"]) == preset("lab")


def test_the_evaluator_batch_is_the_official_readme_value_at_paper_size_and_32_in_lab():
    # train_tex_mot_match.py --batch_size 8 (official README; the option default is 32)
    assert preset("paper").evaluator.batch_size == 8 and preset("lab").evaluator.batch_size == 32


def test_presets_only_change_sizes_and_budgets_not_switches():
    smoke, lab, paper = (preset(p) for p in PRESETS)
    assert smoke.vae.dec_hidden < lab.vae.dec_hidden < paper.vae.dec_hidden
    for cfg in (smoke, lab):
        assert cfg.vae.snippets == cfg.vae.attention == cfg.vae.tta_encoding == cfg.text.pos_tags is True
        assert cfg.train.vae_max_steps > 0  # bounded time
    with pytest.raises(T2MLabError, match="unknown preset"):
        preset("huge")


def test_dotted_overrides_parse_by_field_type():
    cfg = apply_overrides(preset("smoke"), ["vae.z_dim=64", "vae.attention=false",
                                            "vae.lambda_kld=5e-3", "text.vectors=glove:/tmp/g.txt",
                                            "text.pos_tags=0", "train.device=cpu"])
    assert cfg.vae.z_dim == 64 and cfg.vae.attention is False and cfg.vae.lambda_kld == 0.005
    assert cfg.text.vectors == "glove:/tmp/g.txt" and cfg.text.pos_tags is False
    assert preset("smoke").vae.z_dim == 4  # frozen: the original is unchanged


def test_unknown_key_error_names_the_key_and_lists_valid_ones():
    with pytest.raises(T2MLabError) as err:
        apply_overrides(preset("smoke"), ["vae.zdim=3"])
    msg = str(err.value)
    assert "'vae.zdim'" in msg and "vae.z_dim" in msg and "vae.attention" in msg
    with pytest.raises(T2MLabError, match="valid sections"):
        apply_overrides(preset("smoke"), ["model.z_dim=3"])
    with pytest.raises(T2MLabError, match="section.key=value"):
        apply_overrides(preset("smoke"), ["vae.z_dim"])


def test_overrides_take_a_list_one_string_or_none_and_refuse_anything_else():
    assert preset("smoke", "vae.z_dim=8").vae.z_dim == 8  # one string is one override, not its letters
    assert preset("smoke", None) == preset("smoke") == apply_overrides(preset("smoke"), None)
    assert preset("smoke", (x for x in ["vae.z_dim=8"])).vae.z_dim == 8
    with pytest.raises(T2MLabError, match=r"overrides must be a list .* got int"):
        apply_overrides(preset("smoke"), 5)


@pytest.mark.parametrize("item", ["vae.z_dim=3.5", "vae.z_dim=abc", "vae.attention=maybe",
                                  "vae.lambda_kld=big", "vae.z_dim=true"])
def test_wrong_type_error_names_the_key(item):
    with pytest.raises(T2MLabError, match=item.split("=")[0].replace(".", r"\.")):
        apply_overrides(preset("smoke"), [item])


@pytest.mark.parametrize("item", ["vae.tf_ratio=1.5", "vae.z_dim=0", "data.dataset=amass",
                                  "text.vectors=word2vec", "train.device=tpu",
                                  "vae.curriculum_start=60", "data.unit_length=2"])
def test_invalid_values_are_rejected(item):
    with pytest.raises(T2MLabError):
        apply_overrides(preset("smoke"), [item])


@pytest.mark.parametrize("name", PRESETS)
def test_json_round_trip_is_exact_and_hash_stable(name):
    cfg = preset(name, ["vae.attention=false"])
    again = from_json(to_json(cfg))
    assert again == cfg
    assert config_hash(again) == config_hash(cfg)
    assert config_hash(cfg) != config_hash(preset(name))
    assert len(config_hash(cfg)) == 12


def test_hash_is_a_fixed_function_of_the_values():
    # the hash must not depend on the process (no id(), no set ordering)
    assert config_hash(preset("paper")) == config_hash(RunConfig())


def test_json_with_unknown_or_mistyped_key_is_a_clear_error():
    raw = json.loads(to_json(preset("smoke")))
    raw["vae"]["zz"] = 1
    with pytest.raises(T2MLabError, match="vae.zz"):
        from_json(json.dumps(raw))
    raw = json.loads(to_json(preset("smoke")))
    raw["vae"]["z_dim"] = "sixty"
    with pytest.raises(T2MLabError, match="vae.z_dim"):
        from_json(json.dumps(raw))
    raw = json.loads(to_json(preset("smoke")))
    raw["extra"] = {}
    with pytest.raises(T2MLabError, match="extra"):
        from_json(json.dumps(raw))
    with pytest.raises(T2MLabError, match="not valid JSON"):
        from_json("{nope")


def test_partial_json_fills_defaults():
    cfg = from_json('{"preset": "paper", "vae": {"z_dim": 64}}')
    assert cfg.vae.z_dim == 64 and cfg.vae.dec_hidden == 1024


def test_valid_keys_cover_the_four_ablation_switches():
    keys = set(valid_keys())
    assert {"vae.snippets", "vae.attention", "text.pos_tags", "vae.tta_encoding",
            "generate.length_estimator"} <= keys


def test_device_auto_resolves_to_an_available_device():
    import torch

    assert resolve_device(preset("smoke")) == ("cuda" if torch.cuda.is_available() else "cpu")
    if not torch.cuda.is_available():
        with pytest.raises(T2MLabError, match="CUDA"):
            resolve_device(preset("smoke", ["train.device=cuda"]))


@pytest.mark.parametrize("item", ["vae.lr=nan", "vae.lr=-1", "autoencoder.lr=inf", "length.lr=0",
                                  "evaluator.lr=-1e-4", "train.seed=-1", "train.autoencoder_max_steps=-5",
                                  "train.vae_max_steps=-1", "vae.batch_size=0", "length.batch_size=-3",
                                  "vae.clip=nan", "length.clip=-1", "vae.lambda_kld=inf",
                                  "autoencoder.lambda_smooth=-0.1", "vae.tf_ratio=nan", "vae.tf_ratio=-0.1",
                                  "evaluator.margin=nan", "autoencoder.dropout=1", "data.feat_bias=inf",
                                  "vae.max_sub_epoch=0", "vae.patience=-1", "generate.resample=-1",
                                  "preset=banana", "data.max_motion_len=10"])
def test_out_of_range_values_are_one_sentence_errors_naming_the_key(item):
    # each of these used to train stages and then fail inside torch/numpy, or train silently wrong
    key = item.split("=")[0]
    with pytest.raises(T2MLabError) as err:
        apply_overrides(preset("smoke"), [item])
    msg = str(err.value)
    assert key in msg and "\n" not in msg


def test_presets_and_shared_overrides_still_validate_with_unchanged_hashes():
    from t2mlab.config import NOTEBOOK_SMOKE_EVAL_OVERRIDES, NOTEBOOK_SMOKE_OVERRIDES

    assert config_hash(preset("smoke")) == "d7463f1f2c63"
    assert config_hash(preset("lab")) == "0da9f5a01950"
    preset("smoke", list(NOTEBOOK_SMOKE_OVERRIDES) + list(NOTEBOOK_SMOKE_EVAL_OVERRIDES))
    for name in PRESETS:
        preset(name, ["data.dataset=kit"])
    # the boundaries that mean something stay allowed: no clip, no KL term, unbounded budgets
    preset("smoke", ["vae.clip=0", "vae.lambda_kld=0", "train.vae_max_steps=0", "vae.tf_ratio=1", "vae.patience=0"])


def test_a_minimum_length_below_the_datasets_initial_20_frames_is_refused():
    with pytest.raises(T2MLabError, match=r"data.min_motion_len' must be at least 20 .* got 12; use 20 or more"):
        preset("smoke", ["data.min_motion_len=12"])
    assert preset("smoke", ["data.min_motion_len=20"]).data.min_motion_len == 20


def test_a_seed_of_2_to_the_32_or_more_is_refused_not_aliased():
    with pytest.raises(T2MLabError, match=r"'train.seed' must be an integer in \[0, 2\*\*32\), got 4294967296"):
        preset("smoke", ["train.seed=4294967296"])
    assert preset("smoke", ["train.seed=4294967295"]).train.seed == 2**32 - 1


CROSS_CHECKED = {"data.unit_length", "data.max_motion_length", "data.min_motion_len", "data.max_motion_len",
                 "autoencoder.dropout", "vae.pe_max_len", "vae.tf_ratio", "vae.curriculum_start",
                 "vae.curriculum_end", "train.seed"}  # validated by their own rules in config.validate


def test_every_numeric_key_has_a_range_check_that_names_it():
    from t2mlab import config as C

    cfg = preset("paper")
    groups = {"POSITIVE": (0, "must be positive"), "RATES": (0, "must be a finite number > 0"),
              "WEIGHTS": (-1, "must be a finite number >= 0"), "AT_LEAST_ONE": (0, "must be an integer >= 1"),
              "NOT_NEGATIVE": (-1, "must be an integer >= 0")}
    grouped = set()
    for name, (bad, words) in groups.items():
        for key in getattr(C, name):
            grouped.add(key)
            with pytest.raises(T2MLabError, match=rf"config key '{re.escape(key)}' {re.escape(words)}"):
                preset("paper", [f"{key}={bad}"])
    numeric = {k for k in valid_keys() if k != "preset"
               and type(getattr(getattr(cfg, k.split(".")[0]), k.split(".")[1])) in (int, float)}
    assert numeric - grouped == CROSS_CHECKED  # a new numeric field needs a check (or a rule of its own)


def test_the_length_bins_bound_follows_the_longest_clip_kept_not_the_padding():
    # labels are m_len // 4 for clips shorter than data.max_motion_len (200): 50 classes whatever the padding
    assert preset("lab", ["data.max_motion_length=200"]).length.n_bins == 50
    with pytest.raises(T2MLabError, match="'length.n_bins' must be at least 50"):
        preset("lab", ["length.n_bins=49"])
    assert preset("lab", ["data.max_motion_len=100", "length.n_bins=25"]).length.n_bins == 25
