"""Ablation specs and the variant registry: every spec error is one clear sentence; every variant is covered."""

from pathlib import Path

import pytest

from t2mlab.ablation import VARIANTS, load_spec, parse_spec
from t2mlab.ablation.registry import PAPER_TABLE2, PAPER_TABLE4, get_variant, paper_value
from t2mlab.errors import T2MLabError

ROOT = Path(__file__).resolve().parents[1]
SPECS = ROOT / "ablations"


def _spec(**extra):
    raw = {"preset": "smoke", "variants": ["full", "wo_snc"]}
    raw.update(extra)
    return raw


def test_smoke_spec_runs_every_registered_variant():
    spec = load_spec(SPECS / "smoke.toml")
    assert set(VARIANTS) <= set(spec.variant_names), "a registered variant has no smoke run"
    assert spec.preset == "smoke" and spec.reference == "full"


def test_table4_and_quick_specs_have_the_papers_rows_at_their_sizes():
    t4, quick = load_spec(SPECS / "table4.toml"), load_spec(SPECS / "quick.toml")
    rows = ["full", "wo_snc", "wo_att", "wo_pos", "wo_poe", "real_length"]
    assert t4.variant_names == rows and quick.variant_names == rows
    assert t4.preset == "lab" and t4.replications == 20 and t4.data_motions is None  # default corpus size
    assert t4.protocol == {"batch_size": 32, "mm_num_samples": 100, "mm_num_repeats": 30, "mm_times": 10,
                           "diversity_times": 300}  # the official protocol sizes
    assert quick.data_motions < 1000 and quick.replications < t4.replications
    assert [v.label for v in t4.variants] == ["Ours", "w/o SnC", "w/o Att", "w/o PoS", "w/o PoE", "Ours w/ real length"]


def test_bf16_spec_is_table4s_seed0_ours_beside_the_same_model_in_bf16():
    import json

    from t2mlab.config import config_hash, to_json

    t4, b = load_spec(SPECS / "table4.toml"), load_spec(SPECS / "bf16.toml")
    assert b.variant_names == ["full", "bf16"] and b.reference == "full" and list(b.training_seeds) == [0]
    # the same cell as table4's "Ours", seed 0 (the README compares the two), evaluated the same way
    assert config_hash(b.cell_config("full", 0)) == config_hash(t4.cell_config("full", 0))
    assert b.eval_options() == t4.eval_options() and b.replications == t4.replications
    full, bf16 = (json.loads(to_json(b.cell_config(v, 0))) for v in ("full", "bf16"))
    assert {k: v for k, v in full.items() if not isinstance(v, dict)} == \
        {k: v for k, v in bf16.items() if not isinstance(v, dict)}  # the preset name
    changed = {(sec, k) for sec, part in full.items() if isinstance(part, dict)
               for k in part if part[k] != bf16[sec][k]}
    assert changed == {("train", "precision")} and bf16["train"]["precision"] == "bf16"


@pytest.mark.parametrize("name,field,value", [
    ("full", None, None), ("wo_snc", "vae.snippets", False), ("wo_att", "vae.attention", False),
    ("wo_pos", "text.pos_tags", False), ("wo_poe", "vae.tta_encoding", False),
    ("real_length", "generate.length_estimator", False),
])
def test_each_registered_variant_flips_exactly_its_switch(name, field, value):
    spec = parse_spec(_spec(variants=list(VARIANTS)))
    cfg, full = spec.cell_config(name, 3), spec.cell_config("full", 3)
    switches = {"vae.snippets": cfg.vae.snippets, "vae.attention": cfg.vae.attention,
                "text.pos_tags": cfg.text.pos_tags, "vae.tta_encoding": cfg.vae.tta_encoding,
                "generate.length_estimator": cfg.generate.length_estimator}
    assert switches == {k: (value if k == field else True) for k in switches}
    assert cfg.train.seed == 3 and cfg.preset == "smoke" and cfg.vae.z_dim == full.vae.z_dim


def test_new_variants_and_common_overrides_are_applied_in_order():
    spec = parse_spec(_spec(overrides=["vae.z_dim=6"], variants=["full", {"name": "z9", "label": "z = 9",
                                                                         "overrides": ["vae.z_dim=9"]}]))
    assert spec.cell_config("full", 0).vae.z_dim == 6
    assert spec.cell_config("z9", 0).vae.z_dim == 9  # the variant's override wins over the common one
    assert spec.variant("z9").label == "z = 9" and not spec.variant("z9").registered


def _error(raw) -> str:
    with pytest.raises(T2MLabError) as info:
        parse_spec(raw, "grid.toml")
    msg = str(info.value)
    assert msg.startswith("grid.toml: ") and msg.count("\n") == 0
    return msg


@pytest.mark.parametrize("raw,words", [
    (_spec(replication=3), ["unknown key 'replication'", "replications"]),
    (_spec(variants=["full", "wo_xyz"]), ["unknown variant 'wo_xyz'", "wo_snc"]),
    (_spec(variants=["full", {"name": "bad", "overrides": ["vae.zdim=3"]}]), ["variant 'bad'", "vae.zdim"]),
    (_spec(overrides=["vae.z_dim=many"]), ["common overrides", "vae.z_dim"]),
    (_spec(overrides=["train.seed=4"]), ["train.seed", "training_seeds"]),
    (_spec(preset="huge"), ["unknown preset 'huge'"]),
    (_spec(training_seeds=[0, 0]), ["repeats a seed"]),
    (_spec(training_seeds=[]), ["training_seeds"]),
    (_spec(replications=0), ["replications", "at least 1"]),
    (_spec(reference="wo_att"), ["reference 'wo_att'"]),
    (_spec(variants=["full", "full"]), ["appears twice"]),
    (_spec(data={"motion": 40}), ["unknown key 'motion' in [data]"]),
    (_spec(protocol={"batchsize": 4}), ["unknown key 'batchsize' in [protocol]"]),
    (_spec(variants=[{"name": "a b", "overrides": []}]), ["needs a name"]),
    ({"preset": "smoke"}, ["no variants"]),
    # a registered variant with overrides would be set beside the paper's figure of another model
    (_spec(variants=["full", {"name": "wo_att", "overrides": ["vae.lambda_kld=0.001"]}]),
     ["'wo_att' is registered", "takes no overrides", "a name of its own"]),
    # what every cell must share: the test set and the evaluator
    (_spec(variants=["full", {"name": "evx", "overrides": ["evaluator.coemb=16"]}]),
     ["'evx' may not set evaluator.coemb", "common overrides"]),
    (_spec(variants=["full", {"name": "long", "overrides": ["data.min_motion_len=60"]}]),
     ["'long' may not set data.min_motion_len", "same test set"]),
    # rows are told apart by their labels, in the tables and on the figures
    (_spec(variants=["full", {"name": "a", "label": "KLD", "overrides": ["vae.lambda_kld=0.1"]},
                     {"name": "b", "label": "kld ", "overrides": ["vae.z_dim=8"]}]),
     ["'a' and 'b' have the same label"]),
    (_spec(variants=["full", {"name": "c", "label": "Real motions", "overrides": ["vae.z_dim=8"]}]),
     ["names the real motions' row"]),
    # the same model twice, and a key given two values
    (_spec(variants=["full", {"name": "same", "overrides": ["vae.attention=true"]}]),
     ["'full' and 'same' train and evaluate the same model"]),
    (_spec(variants=["full", {"name": "logs", "overrides": ["train.log_every=7"]}]),  # changes no stage
     ["'full' and 'logs' train and evaluate the same model"]),
    (_spec(variants=["full", {"name": "ev", "overrides": ["train.evaluator_max_steps=999"]}]),
     ["'ev' may not set train.evaluator_max_steps", "one evaluator"]),
    (_spec(variants=["full", {"name": "both", "overrides": ["vae.attention=false", "vae.attention=true"]}]),
     ["'both' sets vae.attention twice"]),
])
def test_spec_mistakes_are_one_sentence_errors_naming_the_problem(raw, words):
    msg = _error(raw)
    for w in words:
        assert w in msg, msg


def test_bad_toml_and_missing_files_are_clear_errors(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("preset = \n")
    with pytest.raises(T2MLabError, match="not valid TOML"):
        load_spec(bad)
    with pytest.raises(T2MLabError, match="does not exist"):
        load_spec(tmp_path / "missing.toml")


def test_out_is_relative_to_the_spec_file_and_the_hash_ignores_where_it_writes(tmp_path):
    f = tmp_path / "g.toml"
    f.write_text('preset = "smoke"\nvariants = ["full"]\nout = "res"\n')
    spec = load_spec(f)
    assert spec.out == tmp_path / "res" and spec.name == "g"
    f.write_text('preset = "smoke"\nvariants = ["full"]\nout = "elsewhere"\nworkers = 2\n')
    assert load_spec(f).spec_hash() == spec.spec_hash()
    f.write_text('preset = "smoke"\nvariants = ["full"]\nreplications = 5\n')
    assert load_spec(f).spec_hash() != spec.spec_hash()


def test_paper_constants_are_the_papers_table4_and_table2():
    assert set(PAPER_TABLE4) == {"full", "wo_snc", "wo_att", "wo_pos", "wo_poe"}
    assert PAPER_TABLE4["full"]["top1"] == PAPER_TABLE2["full"]["top1"] == (0.455, 0.003)
    assert paper_value("wo_snc", "top1") == (0.370, 0.002) and paper_value("real_length", "fid") == (1.067, 0.002)
    assert paper_value("wo_snc", "diversity") is None  # Table 4 has R-precision and FID only
    with pytest.raises(T2MLabError, match="registered variants are"):
        get_variant("wo_everything")


def test_the_command_line_reports_a_bad_spec_in_one_line_with_status_2(tmp_path, capsys):
    from t2mlab.ablation.__main__ import main

    bad = tmp_path / "grid.toml"
    bad.write_text('preset = "smoke"\nvariants = ["full", "wo_typo"]\n')
    assert main([str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "unknown variant 'wo_typo'" in err


def _toml(tmp_path, text):
    f = tmp_path / "grid.toml"
    f.write_text('preset = "smoke"\nvariants = ["full", "wo_snc"]\n' + text)
    return f


@pytest.mark.parametrize("text,match", [
    # the corpus generator's own bounds, named by the spec key (ablate has no --motions flag)
    ("[data]\nmotions = 12\n", r"grid\.toml: \[data\] motions must be an integer of at least 20, got 12"),
    # read by the report after every cell: checked when the spec is loaded, with its section
    ("[data]\nmotions = 40\n[protocol]\nbatch_size = 4\nmm_num_samples = 5\nmm_num_repeats = 4\nmm_times = 2\n"
     "diversity_times = 5\n[bayes]\nn_steps = 10\nburn_in = 20\n",
     r"grid\.toml: \[bayes\] burn_in = 20 must be at least 0 and below n_steps = 10; lower burn_in or raise n_steps\.$"),
    ("training_seeds = [0, 4294967296]\n", r"grid\.toml: seeds must be below 2\*\*32, got 4294967296"),
    ("eval_seed = 4294967296\n", r"grid\.toml: seeds must be below 2\*\*32"),
    ("[bayes]\nn_walkers = 13\n", r"grid\.toml: \[bayes\] n_walkers must be even .*, got 13; pick an even number of 16 or more\.$"),
    # the official sizes on a 40-motion corpus (12 test items): every unmet size and both fixes, at load
    ("[data]\nmotions = 40\n", r"grid\.toml: \[protocol\]: the test split of the embedded corpus of 40 motions has "
                               r"12 items.*batch_size=32.*mm_num_samples=100.*diversity_times=300.*"
                               r"\[data\] motions = 1064.*\[protocol\] batch_size = 12"),
])
def test_spec_values_are_checked_when_the_spec_is_loaded_naming_file_and_section(tmp_path, text, match):
    with pytest.raises(T2MLabError, match=match):
        load_spec(_toml(tmp_path, text))


def test_a_data_path_that_is_not_a_dataset_is_one_error_at_load(tmp_path, capsys):
    from t2mlab.ablation.__main__ import main

    (tmp_path / "empty").mkdir()
    f = _toml(tmp_path, '[data]\npath = "empty"\n')
    with pytest.raises(T2MLabError, match=r"grid\.toml: \[data\] path: .*empty has no new_joint_vecs"):
        load_spec(f)
    assert main([str(f)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "[data] path" in err


def test_ablate_rejects_zero_threads_as_train_and_bench_do(tmp_path, capsys, monkeypatch):
    from t2mlab.ablation import runner
    from t2mlab.ablation.__main__ import main

    monkeypatch.setattr(runner, "make_plan", lambda *a, **k: pytest.fail("planned before checking --threads"))
    assert main([str(SPECS / "smoke.toml"), "--threads", "0"]) == 2
    assert "--threads must be at least 1, got 0" in capsys.readouterr().err


@pytest.mark.parametrize("args, env, message", [
    (["--out", "AFILE"], None, "the results folder (--out or the spec's out) AFILE is an existing file"),
    (["--out", "AFILE/r"], None, "the results folder (--out or the spec's out) AFILE/r cannot be created"),
    (["--out", "r", "--work", "AFILE/w"], None, "the work folder (--work or the spec's work) AFILE/w cannot be created"),
    (["--out", "r"], "AFILE", "the cache folder T2MLAB_CACHE=AFILE AFILE is an existing file"),
])
def test_ablate_checks_its_folders_and_the_cache_before_any_work(tmp_path, capsys, monkeypatch, args, env, message):
    from t2mlab.ablation import runner
    from t2mlab.ablation.__main__ import main

    monkeypatch.chdir(tmp_path)
    (tmp_path / "AFILE").write_text("x")
    if env:
        monkeypatch.setenv("T2MLAB_CACHE", env)
    monkeypatch.setattr(runner, "make_plan", lambda *a, **k: pytest.fail("planned before checking the folders"))
    assert main([str(SPECS / "smoke.toml"), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and message in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["AFILE"]  # nothing created


def test_a_spec_for_kit_without_a_kit_data_folder_is_refused_when_it_is_read():
    with pytest.raises(T2MLabError, match=r"\[data\]: the spec's config has data.dataset=kit, but without a \[data\] "
                                          r"path it uses the embedded corpus"):
        parse_spec(_spec(overrides=["data.dataset=kit"]))


def test_the_module_docstrings_example_spec_is_valid_toml():
    """The layout in ablation.spec's docstring parses (its variants line once mixed a key and [[variants]])."""
    import tomllib

    from t2mlab.ablation import spec as S

    doc = S.__doc__
    block = doc[doc.index("Layout::") + len("Layout::"):doc.index("\nA new variant")]
    raw = tomllib.loads("\n".join(line[4:] for line in block.splitlines()))
    assert raw["variants"][2] == {"name": "z64", "label": "z = 64", "overrides": ["vae.z_dim=64"]}
