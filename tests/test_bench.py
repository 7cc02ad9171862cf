"""The bench's record schema, its comparison ratios and its FLOP arithmetic (speed is never asserted)."""

from __future__ import annotations

import json

import pytest
import torch

from t2mlab import bench
from t2mlab.errors import T2MLabError

TINY = bench.BenchPlan(names=("features", "corpus", "train_autoencoder", "train_length", "train_vae"),
                       presets=("smoke",), repeats=1, warmup=0, heavy_repeats=1, cheap_repeats=2,
                       baselines=True, flops=True, threads=1, quick=True)


@pytest.fixture(scope="module")
def tiny_report():
    threads = torch.get_num_threads()
    try:
        return bench.run_bench(TINY, log=None)
    finally:
        torch.set_num_threads(threads)


def test_tiny_run_has_one_record_per_requested_unit_with_the_schema_fields(tiny_report):
    recs = tiny_report["records"]
    assert [r["name"] for r in recs] == list(TINY.names)
    for r in recs:
        assert set(r) >= {"name", "preset", "batch", "seconds"}
        assert r["seconds"] > 0 and r["min_seconds"] <= r["seconds"]
        assert r["name"] in bench.NAMES
        json.dumps(r)  # plain JSON values only
    by = {r["name"]: r for r in recs}
    assert by["features"]["preset"] is None and by["features"]["batch"] == 1
    assert by["features"]["frames"] == 171
    assert {by[n]["preset"] for n in ("train_autoencoder", "train_length", "train_vae")} == {"smoke"}
    assert {by[n]["batch"] for n in ("train_autoencoder", "train_length", "train_vae")} == {32}
    assert by["features"]["official_seconds"] == pytest.approx(17.5e-3)


def test_vae_record_carries_its_same_run_baseline_and_flop_rate(tiny_report):
    vae = next(r for r in tiny_report["records"] if r["name"] == "train_vae")
    assert vae["speedup"] == pytest.approx(vae["baseline_seconds"] / vae["seconds"])
    assert vae["flops"] > 0
    assert vae["gflops"] == pytest.approx(vae["flops"] / vae["min_seconds"] / 1e9)
    peak = tiny_report["machine"]["matmul_peak"]
    assert vae["fraction_of_peak"] == pytest.approx(vae["gflops"] / peak["gflops"])
    assert "official_seconds" not in vae  # the quoted figure is for the paper size only


def test_the_report_records_the_code_revision_and_the_plan(tiny_report):
    assert tiny_report["code_revision"]
    assert list(tiny_report["plan"]["names"]) == list(TINY.names) and json.dumps(tiny_report["plan"])


def test_machine_record_names_cores_threads_and_torch_build(tiny_report):
    m = tiny_report["machine"]
    for key in ("cpu_count", "torch_threads", "torch", "mkl", "onednn", "cpu_capability", "load_average",
                "cpu_vendor", "bf16_units"):
        assert key in m
    assert m["float32_packing_backend"] in ("mkl", "onednn")
    assert m["matmul_peak"]["gflops"] > 0
    assert f"float32 packed GEMM: {m['float32_packing_backend']}" in bench.format_table(tiny_report)


def test_matmul_flop_count_and_rate_of_a_known_size():
    assert bench.matmul_flops(2, 3, 4) == 48
    assert bench.gflops(3e9, 1.5) == pytest.approx(2.0)
    a, b = torch.ones(8, 16), torch.ones(16, 4)
    assert bench.count_flops(lambda: a @ b) == 2 * 8 * 16 * 4
    # forward + backward of y = x W^T: one product forward, two backward (x has grad too)
    x = torch.ones(8, 16, requires_grad=True)
    w = torch.ones(4, 16, requires_grad=True)
    assert bench.count_flops(lambda: (x @ w.t()).sum().backward()) == 3 * 2 * 8 * 16 * 4
    peak = bench.matmul_peak(n=64, repeats=2)
    assert peak["gflops"] == pytest.approx(2 * 64**3 / peak["seconds"] / 1e9)


def test_two_peak_measurements_merge_library_by_library():
    def rec(gf, cpu):
        return {"seconds": 1.0 / gf, "gflops": gf, "gflops_per_cpu_second": cpu}

    a = bench._peak_of({"mm": rec(90.0, 50.0), "onednn": rec(100.0, 55.0)}, n=8, dtype="float32", threads=2)
    b = bench._peak_of({"mm": rec(95.0, 48.0), "onednn": rec(99.0, 60.0)}, n=8, dtype="float32", threads=2)
    m = bench._best_of_peaks(a, b)
    assert m["by_backend"]["mm"] == rec(95.0, 50.0) and m["by_backend"]["onednn"] == rec(100.0, 60.0)
    assert (m["backend"], m["gflops"], m["seconds"], m["gflops_per_cpu_second"]) == ("onednn", 100.0, 0.01, 60.0)
    assert (m["n"], m["threads"]) == (8, 2)


def test_matmul_peak_is_the_fastest_library_and_keeps_each_rate():
    from t2mlab.models import packed

    peak = bench.matmul_peak(n=64, repeats=2)
    rates = peak["by_backend"]
    assert "mm" in rates
    for kind in packed.BACKENDS:  # each packed library this build has is timed too
        assert (kind in rates) == packed.packing_available(torch.float32, kind)
    assert peak["backend"] == max(rates, key=lambda k: rates[k]["gflops"])
    assert peak["gflops"] == rates[peak["backend"]]["gflops"]
    assert peak["gflops_per_cpu_second"] == max(r["gflops_per_cpu_second"] for r in rates.values())
    for r in rates.values():
        assert r["gflops"] == pytest.approx(2 * 64**3 / r["seconds"] / 1e9)
    with pytest.raises(T2MLabError):
        bench.gflops(1.0, 0.0)


def _report(*records):
    return {"records": [dict(zip(("name", "preset", "batch", "seconds"), r[:4]), **(r[4] if len(r) > 4 else {}))
                        for r in records], "machine": {}}


def test_compare_gives_new_over_old_per_record_and_lists_unmatched(tmp_path):
    old = _report(("features", None, 1, 0.002), ("train_vae", "paper", 32, 2.0, {"baseline_seconds": 4.0}),
                  ("render", None, 1, 0.01))
    new = _report(("features", None, 1, 0.001), ("train_vae", "paper", 32, 2.5, {"baseline_seconds": 5.0}),
                  ("generate", "lab", 1, 0.03))
    rows = {(r["name"], r["preset"], r["batch"]): r for r in bench.compare_reports(new, old)}
    assert rows[("features", None, 1)]["ratio"] == pytest.approx(0.5)
    assert rows[("train_vae", "paper", 32)]["ratio"] == pytest.approx(1.25)
    assert rows[("train_vae", "paper", 32)]["baseline_ratio"] == pytest.approx(1.25)
    assert rows[("generate", "lab", 1)]["ratio"] is None and rows[("generate", "lab", 1)]["old_seconds"] is None
    assert rows[("render", None, 1)]["ratio"] is None and rows[("render", None, 1)]["new_seconds"] is None
    text = bench.format_comparison(list(rows.values()))
    assert "0.500" in text and "1.250" in text
    # the same through files
    (tmp_path / "old.json").write_text(json.dumps(old))
    assert bench.load_report(tmp_path / "old.json")["records"][0]["name"] == "features"


def test_bad_reports_and_paths_raise_one_clear_error(tmp_path):
    with pytest.raises(T2MLabError, match="records"):
        bench.compare_reports({"records": []}, {"machine": {}})
    (tmp_path / "x.json").write_text("[1, 2]")
    with pytest.raises(T2MLabError, match="not a bench report"):
        bench.load_report(tmp_path / "x.json")
    with pytest.raises(T2MLabError, match="does not exist"):
        bench.load_report(tmp_path / "missing.json")
    with pytest.raises(T2MLabError, match=".json"):
        bench.cli_bench(tmp_path / "bench.txt")
    with pytest.raises(T2MLabError, match="unknown bench records"):
        bench.run_bench(bench.BenchPlan(names=("nope",)), log=None)


def test_cli_writes_the_report_and_prints_the_comparison(tmp_path, monkeypatch, capsys):
    tiny = bench.BenchPlan(names=("features", "corpus"), presets=(), repeats=1, warmup=0, cheap_repeats=1,
                           flops=False, quick=True)
    monkeypatch.setattr(bench, "quick_plan", lambda: tiny)
    old = _report(("features", None, 1, 1.0), ("corpus", None, 1, 1.0))
    (tmp_path / "old.json").write_text(json.dumps(old))
    assert bench.cli_bench(tmp_path / "b.json", quick=True, compare=tmp_path / "old.json") == 0
    written = json.loads((tmp_path / "b.json").read_text())
    assert [r["name"] for r in written["records"]] == ["features", "corpus"]
    out = capsys.readouterr().out
    assert "new/old" in out and "features" in out


def test_a_killed_bench_resumes_with_the_records_it_had_measured(tmp_path, monkeypatch, capsys):
    tiny = bench.BenchPlan(names=("features", "corpus", "render"), presets=(), repeats=1, warmup=0,
                           cheap_repeats=1, flops=False, quick=True)
    monkeypatch.setattr(bench, "quick_plan", lambda: tiny)
    rate = {"seconds": 1.0, "gflops": 1.0, "gflops_per_cpu_second": 1.0}
    monkeypatch.setattr(bench, "matmul_peak", lambda repeats: bench._peak_of({"mm": rate}, n=8, dtype="float32",
                                                                             threads=1))
    def measured(name):
        return lambda *a, **k: bench._record(name, None, 1, [0.5, 0.5])

    fake = {name: measured(name) for name in ("features", "corpus", "render")}
    monkeypatch.setattr(bench, "bench_features", fake["features"])
    monkeypatch.setattr(bench, "bench_render", fake["render"])

    def killed(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(bench, "bench_corpus", killed)
    out = tmp_path / "b.json"
    with pytest.raises(KeyboardInterrupt):
        bench.cli_bench(out, quick=True)
    journal = tmp_path / "b.json.partial"
    assert not out.exists() and [r["name"] for r in json.loads(journal.read_text())["records"]] == ["features"]

    def not_again(*a, **k):
        raise AssertionError("a record the killed bench had measured was measured again")

    monkeypatch.setattr(bench, "bench_features", not_again)
    monkeypatch.setattr(bench, "bench_corpus", fake["corpus"])
    assert bench.cli_bench(out, quick=True) == 0
    report = json.loads(out.read_text())
    assert [r["name"] for r in report["records"]] == ["features", "corpus", "render"]
    assert report["resumed"]["records"] == [0] and not journal.exists()
    assert "kept from the killed bench" in capsys.readouterr().out

    # a journal of another plan (or code revision, or machine setup) is not taken for this one
    monkeypatch.setattr(bench, "bench_corpus", killed)
    monkeypatch.setattr(bench, "bench_features", fake["features"])
    with pytest.raises(KeyboardInterrupt):
        bench.cli_bench(out, quick=True)
    from dataclasses import replace

    monkeypatch.setattr(bench, "quick_plan", lambda: replace(tiny, cheap_repeats=2))
    monkeypatch.setattr(bench, "bench_corpus", fake["corpus"])
    calls = []
    monkeypatch.setattr(bench, "bench_features", lambda *a, **k: calls.append(1) or fake["features"]())
    assert bench.cli_bench(out, quick=True) == 0
    assert calls == [1] and "resumed" not in json.loads(out.read_text())
    assert "another plan" in capsys.readouterr().out


def test_variants_are_timed_in_turn_so_they_share_the_load():
    calls = []
    a, b, c = (lambda: calls.append("a")), (lambda: calls.append("b")), (lambda: calls.append("c"))
    ta, tb, tc = bench.time_alternating([a, b, c], repeats=2, warmup=1)
    assert calls == ["a", "b", "c"] * 3
    assert len(ta) == len(tb) == len(tc) == 2 and len(ta.cpu) == 2


def test_bf16_precision_is_opt_in_and_unknown_precisions_are_refused():
    from t2mlab.models.precision import precision_context

    with precision_context("float32"):
        assert not torch.is_autocast_enabled("cpu")
    with precision_context("bf16"):
        assert torch.is_autocast_enabled("cpu") and torch.get_autocast_dtype("cpu") == torch.bfloat16
    with pytest.raises(T2MLabError, match="precision"):
        precision_context("fp8")


def test_bf16_on_a_cpu_without_bf16_units_warns_once_that_it_is_emulated(monkeypatch):
    import warnings

    from t2mlab.models import precision

    real = precision.bf16_units()  # this machine's flags
    assert set(real) <= precision.BF16_FLAGS
    monkeypatch.setattr(precision, "_warned", {"emulated_bf16": False})
    monkeypatch.setattr(precision, "bf16_units", lambda: ("amx_bf16", "amx_tile"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a CPU with bf16 units: no warning
        with precision.precision_context("bf16"):
            pass
    monkeypatch.setattr(precision, "bf16_units", lambda: ())
    with pytest.warns(UserWarning, match=r"without bf16 matrix units .* use --set train.precision=float32"):
        with precision.precision_context("bf16"):
            pass
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # once per process, and never for float32
        with precision.precision_context("bf16"), precision.precision_context("float32"):
            pass


def test_bf16_vae_pass_stays_close_to_float32_and_returns_float32_gradients():
    from t2mlab.config import preset
    from t2mlab.models import build_temporal_vae
    from t2mlab.models.precision import precision_context

    cfg = preset("lab")
    torch.manual_seed(0)
    vae = build_temporal_vae(cfg)
    g = torch.Generator().manual_seed(1)
    B, S, L = 4, 6, 9
    we, pos = torch.randn(B, L, 300, generator=g), torch.zeros(B, L, 15)
    pos[..., 0] = 1
    cap, ml = torch.tensor([9, 5, 7, 9]), torch.full((B,), 4 * S)
    codes = torch.randn(B, S, cfg.autoencoder.latent, generator=g)
    out = {}
    for prec in ("float32", "bf16"):
        vae.zero_grad()
        with precision_context(prec):
            o = vae(we, pos, cap, codes, ml, False, generator=torch.Generator().manual_seed(2))
            loss = (o.codes.float() - codes).square().mean() + o.mu_pri.float().square().mean()
        loss.backward()
        grads = [p.grad for p in vae.parameters() if p.grad is not None]
        assert all(gr.dtype == torch.float32 for gr in grads)
        out[prec] = (float(loss.detach()), torch.cat([gr.flatten() for gr in grads]))
    assert out["bf16"][0] == pytest.approx(out["float32"][0], rel=2e-2)
    g32, g16 = out["float32"][1], out["bf16"][1]
    assert float((g16 - g32).norm() / g32.norm()) < 5e-2


def test_table_warns_when_threads_outnumber_a_loaded_machine():
    rep = _report(("features", None, 1, 0.002))
    rep["machine"] = {"load_average": [7.0, 7.0, 7.0], "cores_available": 2, "torch_threads": 2,
                      "matmul_peak": {"gflops": 100.0, "gflops_per_cpu_second": 120.0}}
    assert "try --threads 1" in bench.format_table(rep)
    rep["machine"]["torch_threads"] = 1
    assert "warning" not in bench.format_table(rep)


def test_unpacked_variant_records_packing_speedup_in_the_same_run():
    from t2mlab.config import preset

    rec = bench.bench_generate(preset("smoke"), "smoke", 2, repeats=1, warmup=0, baseline=False,
                               unpacked=True)
    assert rec["unpacked_seconds"] > 0
    assert rec["packing_speedup"] == pytest.approx(rec["unpacked_seconds"] / rec["seconds"])
    assert "packing x" in bench.format_record(rec)


def test_quick_plan_times_bf16_only_with_bf16_units(monkeypatch):
    from t2mlab.models import precision

    monkeypatch.setattr(precision, "bf16_units", lambda: ())
    assert not bench.quick_plan().bf16 and bench.full_plan().bf16
    monkeypatch.setattr(precision, "bf16_units", lambda: ("amx_bf16",))
    assert bench.quick_plan().bf16


def test_the_timed_vae_step_is_the_trainers_own_step(monkeypatch):
    """The bench builds its VAE step from train.vae's functions, so the two cannot drift apart."""
    from t2mlab.config import preset
    from t2mlab.models import build_temporal_vae
    from t2mlab.train import loop, vae

    seen = []
    losses, step = vae.vae_batch_losses, loop.optimisation_step
    monkeypatch.setattr(vae, "vae_batch_losses", lambda *a, **k: seen.append(("losses", k["plain"])) or losses(*a, **k))
    monkeypatch.setattr(bench, "optimisation_step", lambda *a, **k: seen.append(("update", len(a[1]))) or step(*a, **k))
    cfg = preset("smoke")
    for plain in (False, True):
        train_step, _ = bench.vae_step_functions(cfg, batch_size=4, steps=3, caption_len=6, plain=plain)
        train_step()
    n_opts = len(vae.vae_networks(build_temporal_vae(cfg))) + 1  # and the movement decoder's
    assert seen == [("losses", False), ("update", n_opts), ("losses", True), ("update", n_opts)]
    with pytest.raises(T2MLabError, match="train.precision"):
        bench.vae_step_functions(cfg, precision="fp8")


@pytest.mark.filterwarnings("ignore:train.precision=bf16 on a CPU without bf16")
def test_the_opt_in_bf16_step_and_batch_run():
    """The full bench times them at paper size; here at smoke size, one call each (it crashed once)."""
    from t2mlab.config import preset

    train_step, generate = bench.vae_step_functions(preset("smoke"), batch_size=2, steps=3, caption_len=5,
                                                    precision="bf16")
    train_step()
    generate()
