"""The ablation runner on the smoke spec: every registered variant gets records, shared stages are
trained once, a rerun recomputes nothing, and after a real ``kill -9`` a rerun finishes only the
unfinished cells and gives the same numbers as an uninterrupted run."""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from t2mlab.ablation import VARIANTS, load_spec
from t2mlab.ablation.report import collect_records, length_distributions, write_report
from t2mlab.ablation.runner import make_plan, run_ablation
from t2mlab.errors import T2MLabError
from t2mlab.eval.protocol import GT_NAME, METRICS

ROOT = Path(__file__).resolve().parents[1]
SMOKE = ROOT / "ablations" / "smoke.toml"
OUTPUTS = ("records.jsonl", "summary.json", "table.md", "table.csv", "table.tex", "bayes.json",
           "posterior-samples.npz", "paper.json", "provenance.json", "report.md", "metrics.png", "posteriors.png",
           "length_all.png")


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    """One uninterrupted run of the smoke spec in a private cache (threads=1: the kill test's setting)."""
    root = tmp_path_factory.mktemp("ablate")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("T2MLAB_CACHE", str(root / "cache"))
        spec = load_spec(SMOKE)
        outcome = run_ablation(spec, out=root / "out", work=root / "work", workers=1, threads=1, progress=False)
        yield {"root": root, "spec": spec, "outcome": outcome, "out": root / "out", "work": root / "work"}


def _values(records) -> list[tuple]:
    return sorted((r["variant"], r["seed"], r["replication"], r["metric"], r["value"]) for r in records)


def test_every_registered_variant_has_smoke_records_for_every_metric(clean):
    assert not clean["outcome"].failed
    records = [json.loads(line) for line in (clean["out"] / "records.jsonl").read_text().splitlines()]
    reps = clean["spec"].replications
    for name in VARIANTS:
        mine = [r for r in records if r["variant"] == name]
        assert {r["metric"] for r in mine} == set(METRICS), name
        assert len(mine) == reps * len(METRICS)
    gt = [r for r in records if r["variant"] == GT_NAME]
    assert len(gt) == reps * (len(METRICS) - 1)  # real motions have no MultiModality
    for r in records:  # provenance on every record
        assert len(r["config_hash"]) == 12 and len(r["data_fingerprint"]) == 64 and len(r["evaluator_checksum"]) == 64
        assert r["code_revision"] and r["cell"].endswith("-seed0")
    assert len({r["evaluator_checksum"] for r in records}) == 1  # one evaluator for every variant


def test_stages_are_shared_where_the_variant_leaves_them_untouched(clean):
    plan = make_plan(clean["spec"], out=clean["out"], work=clean["work"])
    kinds = [t.kind for t in plan.tasks.values()]
    # one evaluator; one autoencoder for all snippet variants; 5 VAEs (real_length reuses full's);
    # one length estimator: it reads POS tags in every variant, so w/o PoS shares it
    assert kinds.count("evaluator") == 1 and kinds.count("autoencoder") == 1 and kinds.count("vae") == 5
    assert kinds.count("length") == 1 and kinds.count("cell") == len(VARIANTS)
    cells = {v: plan.cells[(v, 0)]["run_dir"] for v in VARIANTS}
    real = {v: {s: os.path.realpath(cells[v] / s) for s in ("autoencoder", "length", "vae") if (cells[v] / s).exists()}
            for v in VARIANTS}
    assert real["real_length"]["vae"] == real["full"]["vae"]
    assert "length" not in real["real_length"] and "autoencoder" not in real["wo_snc"]
    assert len({real[v]["autoencoder"] for v in VARIANTS if v != "wo_snc"}) == 1
    assert len({real[v]["vae"] for v in VARIANTS}) == 5
    assert real["wo_pos"]["length"] == real["full"]["length"]


def test_a_rerun_recomputes_nothing_and_a_changed_protocol_redoes_only_the_cells(clean):
    files = sorted((clean["out"] / "cells").glob("*.json"))
    assert len(files) == len(VARIANTS)
    before = {f.name: f.stat().st_mtime_ns for f in files}
    again = run_ablation(clean["spec"], out=clean["out"], work=clean["work"], workers=1, threads=1,
                         progress=False, report=False)
    assert again.ran == [] and {f.name: f.stat().st_mtime_ns for f in files} == before
    changed = dataclasses.replace(clean["spec"], replications=clean["spec"].replications + 1)
    plan = make_plan(changed, out=clean["out"], work=clean["work"])
    assert sorted(t.kind for t in plan.pending()) == ["cell"] * len(VARIANTS)  # trained stages are reused
    n = clean["spec"].replications
    assert set(plan.recomputed.values()) == {f"the protocol (replications {n} -> {n + 1})"}  # said in the log
    assert len(plan.recomputed) == len(VARIANTS)


def test_stored_cells_need_no_stage_when_the_work_folder_and_cache_are_gone(clean, tmp_path):
    """Committed results on a fresh machine: only a new seed's stages (and the evaluator) are pending."""
    out = tmp_path / "out"
    shutil.copytree(clean["out"] / "cells", out / "cells")
    data = clean["outcome"].plan.data
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("T2MLAB_CACHE", str(tmp_path / "cache"))  # no evaluator, no stages
        same = make_plan(clean["spec"], out=out, work=tmp_path / "work", data=data)
        assert same.pending() == [] and {t.kind for t in same.not_needed()} == {"evaluator", "autoencoder",
                                                                                   "length", "vae"}
        again = run_ablation(clean["spec"], out=out, work=tmp_path / "work", workers=1, threads=1,
                             progress=False, report=False)
        assert again.ran == [] and not (tmp_path / "work").exists()
        assert "not needed (their cells are stored)" in (out / "runner.log").read_text()
        more = make_plan(dataclasses.replace(clean["spec"], training_seeds=(0, 1)), out=out,
                         work=tmp_path / "work", data=data)
    new_cells = [info["task"] for (_, seed), info in more.cells.items() if seed == 1]
    wanted = set(new_cells) | {d for k in new_cells for d in more.tasks[k].deps}
    wanted |= {d for k in list(wanted) for d in more.tasks[k].deps}  # the VAE's autoencoder
    assert {t.key for t in more.pending()} == wanted and "evaluator" in wanted
    seed0 = {d for (_, seed), info in more.cells.items() if seed == 0 for d in more.tasks[info["task"]].deps}
    assert seed0 - {"evaluator"} and not (seed0 - {"evaluator"}) & wanted
    assert all(not more.tasks[k].needed for k in seed0 - {"evaluator"})


def _as_if_from_another_cpu(cells: Path, spec, fake: str) -> None:
    """Rewrite stored cells as the same corpus generated on another CPU would have left them:
    another data fingerprint, and the cell key (and evaluator key) that go with it."""
    from t2mlab.ablation.runner import cell_key
    from t2mlab.eval.evaluator import evaluator_config_part, evaluator_key

    part = evaluator_config_part(spec.base_config())
    for path in cells.glob("*.json"):
        cell = json.loads(path.read_text())
        cell["provenance"]["data_fingerprint"] = fake
        cell["key"] = cell_key(cell["config_hash"], spec, evaluator_key(fake, part), fake)
        path.write_text(json.dumps(cell))


def test_stored_cells_of_the_embedded_corpus_from_another_cpu_are_reused_never_mixed(clean, tmp_path):
    """The embedded corpus generated on another CPU has another fingerprint (rounding): its
    stored cells rewrite the report here, but new cells beside them are refused with the fix."""
    out, fake = tmp_path / "out", "f" * 64
    shutil.copytree(clean["out"] / "cells", out / "cells")
    _as_if_from_another_cpu(out / "cells", clean["spec"], fake)
    data = clean["outcome"].plan.data
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("T2MLAB_CACHE", str(tmp_path / "cache"))  # no evaluator, no stages
        plan = make_plan(clean["spec"], out=out, work=tmp_path / "work", data=data)
        assert plan.pending() == [] and set(plan.foreign) == {f"{v}-seed0" for v in VARIANTS}
        assert set(plan.foreign.values()) == {fake}
        again = run_ablation(clean["spec"], out=out, work=tmp_path / "work", workers=1, threads=1, progress=False)
        assert again.ran == [] and not again.failed
        assert "as another CPU generated it (data fingerprint ffffffffffff" in (out / "runner.log").read_text()
        prov = json.loads((out / "provenance.json").read_text())
        assert prov["cells_data_fingerprints"] == [fake] and set(prov["cells_from_another_cpu"]) == set(plan.foreign)
        assert "as another CPU generated it" in (out / "report.md").read_text()
        assert _values(collect_records(plan)[0]) == _values(collect_records(clean["outcome"].plan)[0])
        # one more seed would be evaluated with this machine's corpus and evaluator: refused, with the fix
        with pytest.raises(T2MLabError, match=r"must not mix the two; compute the whole grid here with --out"):
            make_plan(dataclasses.replace(clean["spec"], training_seeds=(0, 1)), out=out, work=tmp_path / "work",
                      data=data)
        # a dataset that is not the embedded corpus: another fingerprint is other data, nothing is reused
        (tmp_path / "mydata").symlink_to(data, target_is_directory=True)
        other = make_plan(clean["spec"], out=out, work=tmp_path / "work", data=tmp_path / "mydata")
        assert other.foreign == {} and len([t for t in other.pending() if t.kind == "cell"]) == len(VARIANTS)


def test_report_outputs_exist_and_the_table_has_every_row(clean):
    for name in OUTPUTS:
        assert (clean["out"] / name).is_file(), name
    md = (clean["out"] / "table.md").read_text()
    for label in ["Real motions"] + [v.label for v in VARIANTS.values()]:
        assert f"| {label} |" in md
    assert "evaluation replications" in md
    bayes = json.loads((clean["out"] / "bayes.json").read_text())["comparisons"]
    assert {c["variant"] for c in bayes} == set(VARIANTS) - {"full"}
    fitted = [c for c in bayes if "error" not in c]
    assert fitted and all("acceptance_fraction" in c["diagnostics"] and 0 <= c["p_worse"] <= 1 for c in fitted)
    report = (clean["out"] / "report.md").read_text()
    assert "## Bayesian comparison" in report and "## Drop in top-1 R-precision" in report
    assert (clean["out"] / "metrics.png").read_bytes()[:4] == b"\x89PNG"


def test_a_report_stopped_midway_is_never_taken_for_a_whole_one(clean, tmp_path, monkeypatch):
    import t2mlab.ablation.report as R
    from t2mlab.provenance import file_sha256

    out = tmp_path / "out"
    shutil.copytree(clean["out"], out)
    plan = make_plan(clean["spec"], out=out, work=clean["work"])

    def stopped(*args, **kwargs):
        raise KeyboardInterrupt  # Ctrl-C during the emcee fits: the tables are new, bayes.json is not

    monkeypatch.setattr(R, "bayes_comparisons", stopped)
    with pytest.raises(KeyboardInterrupt):
        write_report(plan)
    assert not (out / "report.md").exists() and not (out / "provenance.json").exists()
    monkeypatch.undo()
    # a smaller grid into the same folder: no figure of the bigger one is left behind
    only_full = dataclasses.replace(clean["spec"], variants=tuple(v for v in clean["spec"].variants if v.name == "full"))
    result = write_report(make_plan(only_full, out=out, work=clean["work"]))
    assert "posteriors.png" not in result["figures"] and not (out / "posteriors.png").exists()
    assert not (out / "posterior-samples.npz").exists()  # nothing was compared: no draws of the bigger grid
    from t2mlab.ablation.report import load_posteriors

    with pytest.raises(T2MLabError, match="no comparison with posterior draws; a grid needs two variants"):
        load_posteriors(out)  # not "rewrite the report", which would give the same folder again
    prov = json.loads((out / "provenance.json").read_text())
    # and the cells it leaves out are named, not silently kept
    assert prov["cells_not_reported"] == sorted(f"{v}-seed0" for v in VARIANTS if v != "full")
    assert f"not in this report: {len(VARIANTS) - 1} stored cells" in (out / "report.md").read_text()
    assert set(prov["outputs_sha256"]) >= {"table.md", "bayes.json", "metrics.png"}
    assert all(file_sha256(out / name) == sha for name, sha in prov["outputs_sha256"].items())


def test_a_results_folder_of_another_spec_is_refused_not_overwritten(clean, tmp_path):
    out = tmp_path / "out"
    shutil.copytree(clean["out"], out)
    before = {f.name: f.read_bytes() for f in (out / "cells").glob("*.json")}
    other = dataclasses.replace(clean["spec"], name="other")  # the same grid under another name, too
    with pytest.raises(T2MLabError, match=r"holds the results of another spec \('smoke' \(6 cells\).*its own results"):
        run_ablation(other, out=out, work=clean["work"], workers=1, threads=1, progress=False)
    assert {f.name: f.read_bytes() for f in (out / "cells").glob("*.json")} == before
    assert make_plan(clean["spec"], out=out, work=clean["work"]).pending() == []  # its own spec: as before


def test_a_report_is_retracted_as_soon_as_its_cells_are_to_change(clean, tmp_path, monkeypatch):
    import t2mlab.ablation.runner as RN

    out = tmp_path / "out"
    shutil.copytree(clean["out"], out)

    # nothing to compute: the report stays
    run_ablation(clean["spec"], out=out, work=clean["work"], workers=1, threads=1, progress=False, report=False)
    assert (out / "report.md").is_file() and (out / "provenance.json").is_file()

    def killed(*args, **kwargs):
        raise KeyboardInterrupt  # Ctrl-C while the first changed cell evaluates

    monkeypatch.setattr(RN, "_schedule", killed)
    changed = dataclasses.replace(clean["spec"], protocol={**clean["spec"].protocol, "mm_times": 3})
    with pytest.raises(KeyboardInterrupt):
        run_ablation(changed, out=out, work=clean["work"], workers=1, threads=1, progress=False)
    assert not (out / "report.md").exists() and not (out / "provenance.json").exists()


def test_the_report_names_its_reference_and_what_each_length_plot_compares_with(clean, tmp_path):
    out = tmp_path / "out"
    shutil.copytree(clean["out"], out)
    spec = dataclasses.replace(clean["spec"], reference="wo_att")
    write_report(make_plan(spec, out=out, work=clean["work"]))
    report = (out / "report.md").read_text()
    assert "relative to w/o Att" in report and "Δ top-1 vs w/o Att" in report and "(dashed: w/o Att)" in report
    assert "Ours" not in report.split("## Drop in top-1")[1].split("\n")[0]
    plots = json.loads((out / "provenance.json").read_text())["length_plots"]
    for p in plots:  # the smoke corpus's 12 test clips: never "the 20 ... most similar"
        assert p["n_empirical"] <= 12 and "20" not in p["empirical_is"], p


def test_the_library_replots_a_grids_metrics_from_its_table_or_summary(clean):
    import matplotlib.pyplot as plt

    from t2mlab.viz.plots import plot_metric_bars

    for source in (clean["out"] / "table.csv", json.loads((clean["out"] / "summary.json").read_text())):
        fig = plot_metric_bars(source)
        titles = [ax.get_title() for ax in fig.axes if ax.get_title()]
        assert titles == list(METRICS), titles
        labels = [t.get_text() for t in fig.axes[0].get_xticklabels()]
        assert len(labels) == len(VARIANTS) + 1  # every variant and the real motions
        assert any(line.get_linestyle() == "--" for line in fig.axes[0].lines)  # the reference ("full") drawn
        plt.close(fig)


def test_the_library_redraws_the_posteriors_from_a_results_folder(clean, tmp_path):
    import matplotlib.pyplot as plt
    import numpy as np

    from t2mlab.ablation.report import load_posteriors
    from t2mlab.eval.metrics import LABELS
    from t2mlab.viz.plots import plot_posterior_differences

    out = clean["out"]
    bayes = json.loads((out / "bayes.json").read_text())
    assert bayes["labels"] == {v.name: v.label for v in clean["spec"].variants}
    fitted = [c for c in bayes["comparisons"] if "error" not in c]
    posteriors = load_posteriors(out)
    assert [(p["variant"], p["metric"]) for p in posteriors] == [(bayes["labels"][c["variant"]], LABELS[c["metric"]])
                                                                 for c in fitted]
    with np.load(out / "posterior-samples.npz", allow_pickle=False) as npz:
        assert sorted(npz.files) == sorted(f"{c['variant']}/{c['metric']}" for c in fitted)
    for p, c in zip(posteriors, fitted):
        assert (p["variant_name"], p["metric_key"]) == (c["variant"], c["metric"])  # to select panels by
        assert p["reference"] == "Ours" and 100 <= len(p["delta_samples"]) <= 1000
        lo, hi = c["delta_ci95"]  # from the whole chain; the kept draws are a thinned subset of it
        assert lo <= float(np.median(p["delta_samples"])) <= hi
    fig = plot_posterior_differences(out)
    # one panel per metric; the smoke spec's 60-step chains never converge, which each title says
    assert [ax.get_title() for ax in fig.axes if ax.get_title()] == [
        f"{m}: chains too short, unreliable (dashed)" for m in dict.fromkeys(p["metric"] for p in posteriors)]
    legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert all(any(text.startswith(f"{p['variant']}: 95% [") for text in legend)
               for p in posteriors if p["metric"] == posteriors[0]["metric"])
    plt.close(fig)

    # a folder without the draws (a report written before they were kept), or with damaged or foreign ones
    old = tmp_path / "old"
    shutil.copytree(out, old)
    (old / "posterior-samples.npz").unlink()
    with pytest.raises(T2MLabError, match="has no posterior-samples.npz.*python -m t2mlab ablate SPEC --out"):
        load_posteriors(old)
    (old / "posterior-samples.npz").write_bytes(b"PK\x03\x04 not a zip")
    with pytest.raises(T2MLabError, match="is not a readable npz of posterior draws"):
        plot_posterior_differences(old)
    first = fitted[0]
    np.savez(old / "posterior-samples.npz", other=np.zeros(3))
    with pytest.raises(T2MLabError, match=f"lacks finite draws for {first['variant']}/{first['metric']}"):
        load_posteriors(old)
    with pytest.raises(T2MLabError, match="is not a folder"):
        load_posteriors(old / "bayes.json")


def test_a_report_stopped_before_its_draws_are_saved_never_pairs_old_draws_with_new_labels(clean, tmp_path,
                                                                                           monkeypatch):
    import t2mlab.ablation.report as R

    out = tmp_path / "out"
    shutil.copytree(clean["out"], out)
    relabelled = dataclasses.replace(clean["spec"], variants=tuple(
        dataclasses.replace(v, label=f"{v.label} (new)") if v.name == "wo_att" else v for v in clean["spec"].variants))

    def stopped(*args, **kwargs):
        raise KeyboardInterrupt  # Ctrl-C after bayes.json, before posterior-samples.npz

    monkeypatch.setattr(R, "_write_posterior_samples", stopped)
    with pytest.raises(KeyboardInterrupt):
        write_report(make_plan(relabelled, out=out, work=clean["work"]))
    assert "w/o Att (new)" in (out / "bayes.json").read_text()
    assert not (out / "posterior-samples.npz").exists()  # the old draws went before the new labels came
    with pytest.raises(T2MLabError, match="no provenance.json: its report was stopped midway.*python -m t2mlab "
                                          "ablate SPEC --out"):
        R.load_posteriors(out)


def test_a_comparison_without_finite_draws_is_reported_as_such_and_the_others_drawn(clean, tmp_path, monkeypatch):
    import numpy as np

    import t2mlab.eval.stats as stats
    from t2mlab.ablation.report import load_posteriors

    out = tmp_path / "out"
    shutil.copytree(clean["out"], out)
    fit = stats.compare_to_reference
    broken = {("wo_att", "top1"): [], ("wo_poe", "fid"): [float("nan")] * 10}

    def sometimes_no_draws(pair, metric, **kwargs):
        comps = fit(pair, metric, **kwargs)
        for c in comps:
            if (c.variant, metric) in broken:
                c.delta_samples = broken[(c.variant, metric)]
        return comps

    monkeypatch.setattr(stats, "compare_to_reference", sometimes_no_draws)
    result = write_report(make_plan(clean["spec"], out=out, work=clean["work"]))  # not stopped halfway
    assert "posteriors.png" in result["figures"] and (out / "provenance.json").is_file()
    comps = {(c["variant"], c["metric"]): c for c in json.loads((out / "bayes.json").read_text())["comparisons"]}
    assert comps[("wo_att", "top1")]["error"] == ("no posterior to report: the fit kept 0 draws of the "
                                                  "difference, 0 of them not finite")
    assert comps[("wo_poe", "fid")]["error"].endswith("kept 10 draws of the difference, 10 of them not finite")
    fitted = [k for k, c in comps.items() if "error" not in c]
    assert [(p["variant_name"], p["metric_key"]) for p in load_posteriors(out)] == fitted
    with np.load(out / "posterior-samples.npz", allow_pickle=False) as npz:
        assert sorted(npz.files) == sorted(f"{v}/{m}" for v, m in fitted)
    assert "no posterior to report" in (out / "report.md").read_text()


def test_length_plots_come_from_the_stored_cells_not_the_cache(clean, tmp_path):
    """Each cell with a length estimator stores text2length's distributions; the report plots the
    reference cell's, so the plots are the same on a machine whose cache and work folder are empty."""
    ref = json.loads((clean["out"] / "cells" / "full-seed0.json").read_text())["text2length"]
    n = clean["spec"].plots["length_captions"]
    assert ref["n_captions"] == n and len(ref["entries"]) == n + 1  # n test captions and the mean
    for entry in ref["entries"]:
        assert entry["run"] == "full-seed0" and len(entry["empirical"]) > 0
        assert abs(sum(entry["probs"]) - 1) < 1e-5 and min(entry["probs"]) >= 0
    assert "text2length" not in json.loads((clean["out"] / "cells" / "real_length-seed0.json").read_text())
    plots = json.loads((clean["out"] / "provenance.json").read_text())["length_plots"]
    assert [p["source"] for p in plots] == ["cell file"] * len(ref["entries"])
    assert [p["caption"] for p in plots] == [e["caption"] for e in ref["entries"]]

    out = tmp_path / "out"
    shutil.copytree(clean["out"] / "cells", out / "cells")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("T2MLAB_CACHE", str(tmp_path / "cache"))
        plan = make_plan(clean["spec"], out=out, work=tmp_path / "work", data=clean["outcome"].plan.data)
        assert not any((info["run_dir"] / "length").exists() for info in plan.cells.values())
        write_report(plan)
    again = json.loads((out / "provenance.json").read_text())["length_plots"]
    assert again == plots
    for name in [p["file"] for p in plots]:  # the same figures, byte for byte
        assert (out / name).read_bytes() == (clean["out"] / name).read_bytes(), name
    # cells written before the distributions were stored: the report computes them from a run folder
    old = tmp_path / "old"
    shutil.copytree(clean["out"] / "cells", old / "cells")
    for f in (old / "cells").glob("*.json"):
        cell = json.loads(f.read_text())
        cell.pop("text2length", None)
        f.write_text(json.dumps(cell))
    plan = make_plan(clean["spec"], out=old, work=clean["work"], data=clean["outcome"].plan.data)
    assert length_distributions(plan, n) == (ref["entries"], "run folder")  # deterministic: same entries


def test_length_plots_give_seconds_at_the_datasets_frame_rate(clean, tmp_path, monkeypatch):
    """A KIT-ML grid (12.5 fps) must not label its length plots in HumanML3D's 20 fps seconds."""
    from t2mlab.data.humanml3d import HumanML3DFolder
    from t2mlab.viz import plots

    seen, real_plot = [], plots.plot_length_distribution

    def spy(*args, **kwargs):
        seen.append(kwargs.get("fps"))
        return real_plot(*args, **kwargs)

    out = tmp_path / "out"
    shutil.copytree(clean["out"] / "cells", out / "cells")
    monkeypatch.setattr(plots, "plot_length_distribution", spy)
    monkeypatch.setattr(HumanML3DFolder, "fps", property(lambda self: 12.5))
    write_report(make_plan(clean["spec"], out=out, work=clean["work"], data=clean["outcome"].plan.data))
    assert seen and set(seen) == {12.5}


def test_a_kit_grids_report_says_the_papers_ablation_is_on_humanml3d(clean, tmp_path, monkeypatch):
    """The paper's Table 4 is HumanML3D's; set beside a KIT-ML grid it is a direction, not a target."""
    import dataclasses

    out = tmp_path / "out"
    shutil.copytree(clean["out"] / "cells", out / "cells")
    plan = make_plan(clean["spec"], out=out, work=clean["work"], data=clean["outcome"].plan.data)
    write_report(plan)
    assert "Table 4) is on the HumanML3D test set only" not in (out / "report.md").read_text()
    cfg = clean["spec"].base_config()
    kit = dataclasses.replace(cfg, data=dataclasses.replace(cfg.data, dataset="kit"))
    monkeypatch.setattr(type(plan.spec), "base_config", lambda self: kit)
    write_report(plan)
    assert "Table 4) is on the HumanML3D test set only; this grid is on KIT-ML" in (out / "report.md").read_text()
    assert "KIT-ML" in json.loads((out / "paper.json").read_text())["note"]


def _say_scored_by(cells_dir: Path, checksum: str, only: str | None = None) -> None:
    for f in cells_dir.glob("*.json"):
        if only is None or f.stem == only:
            cell = json.loads(f.read_text())
            cell["provenance"]["evaluator_checksum"] = checksum
            f.write_text(json.dumps(cell))


def test_new_cells_are_never_scored_by_another_evaluator_than_the_stored_cells(clean, tmp_path, monkeypatch):
    """The evaluator cache key names its config and data, not the thread count or CPU it was trained
    with: on an empty cache the same key can hold other weights. New cells beside stored ones are
    refused then, before any training when the cached evaluator already differs."""
    from t2mlab.ablation.runner import run_task
    from t2mlab.eval import protocol

    monkeypatch.setenv("T2MLAB_CACHE", str(clean["root"] / "cache"))
    out = tmp_path / "out"
    shutil.copytree(clean["out"] / "cells", out / "cells")
    _say_scored_by(out / "cells", "f" * 64)  # as if another evaluator had scored them
    more = dataclasses.replace(clean["spec"], training_seeds=(0, 1))
    with pytest.raises(T2MLabError, match=r"stored cells in .* were scored with evaluator ffffffffffff \(\d+ cells, "
                                          r"e\.g\. .*, but the evaluator here .* is [0-9a-f]{12}, trained with another "
                                          r"torch thread count, CPU or code.*--out ANOTHER_FOLDER"):
        make_plan(more, out=out, work=clean["work"])

    # an evaluator trained in this run (the plan could not compare it) is checked by each new cell
    fresh = make_plan(clean["spec"], out=tmp_path / "fresh", work=clean["work"])
    task = next(t for t in fresh.tasks.values() if t.kind == "cell" and not t.done)
    task.payload["stored_evaluators"] = {"f" * 64: ["full-seed0"]}

    def not_reached(*args, **kwargs):
        raise AssertionError("the cell was evaluated with another evaluator than its stored neighbours")

    monkeypatch.setattr(protocol, "evaluate", not_reached)
    with pytest.raises(T2MLabError, match="were scored with evaluator ffffffffffff"):
        run_task(task.payload, threads=1)
    ok = dict(task.payload, stored_evaluators={fresh_checksum(clean): ["full-seed0"]})
    with pytest.raises(AssertionError, match="evaluated with another evaluator"):  # the same evaluator passes
        run_task(ok, threads=1)


def test_an_evaluator_trained_in_the_run_is_compared_before_any_stage_trains(clean, tmp_path, monkeypatch):
    """On an empty evaluator cache the plan cannot compare the evaluator; the runner does so as soon
    as the evaluator task finishes, before the new cells' stages train (hours at lab size)."""
    from t2mlab.ablation import runner

    cache = tmp_path / "cache"
    shutil.copytree(clean["root"] / "cache", cache, ignore=shutil.ignore_patterns("evaluators"))
    monkeypatch.setenv("T2MLAB_CACHE", str(cache))
    out = tmp_path / "out"
    shutil.copytree(clean["out"] / "cells", out / "cells")
    monkeypatch.setattr(runner, "_train_evaluator", lambda p, progress: {"checksum": "0" * 64, "path": "elsewhere"})
    monkeypatch.setattr(runner, "_train_stage", lambda p, progress: pytest.fail(f"stage {p['kind']} trained"))
    more = dataclasses.replace(clean["spec"], training_seeds=(0, 1))
    with pytest.raises(T2MLabError, match=r"were scored with evaluator [0-9a-f]{12} .* the evaluator here .* is "
                                          r"000000000000"):
        run_ablation(more, out=out, work=clean["work"], workers=1, threads=1, progress=False)
    assert "stopped: stored cells" in (out / "runner.log").read_text()


def fresh_checksum(clean) -> str:
    return json.loads((clean["out"] / "cells" / "full-seed0.json").read_text())["provenance"]["evaluator_checksum"]


def test_a_report_of_cells_scored_by_two_evaluators_says_so(clean, tmp_path, monkeypatch):
    monkeypatch.setenv("T2MLAB_CACHE", str(clean["root"] / "cache"))
    out = tmp_path / "out"
    shutil.copytree(clean["out"] / "cells", out / "cells")
    _say_scored_by(out / "cells", "e" * 64, only="wo_att-seed0")  # stored before the runner refused mixing
    write_report(make_plan(clean["spec"], out=out, work=clean["work"]))
    report = (out / "report.md").read_text()
    assert "**2 different evaluators**" in report and "`eeeeeeeeeeee`" in report
    prov = json.loads((out / "provenance.json").read_text())
    assert prov["evaluator_checksums"] == sorted({"e" * 64, fresh_checksum(clean)})
    assert prov["out"] == str(out.resolve()) != prov["spec"].get("out")  # the folder it is in, not the spec's
    assert "(one for every variant)" in (clean["out"] / "report.md").read_text()


def test_cell_run_folders_of_two_datasets_are_two_folders(clean, tmp_path):
    data = clean["outcome"].plan.data
    other = tmp_path / "other"
    shutil.copytree(data, other)
    first = sorted((other / "texts").glob("*.txt"))[0]
    first.write_text(first.read_text().replace("a ", "the ", 1))  # another corpus: another fingerprint
    a = make_plan(clean["spec"], out=tmp_path / "a", work=clean["work"], data=data)
    b = make_plan(clean["spec"], out=tmp_path / "b", work=clean["work"], data=other)
    assert a.fingerprint != b.fingerprint
    for cell in a.cells:
        assert a.cells[cell]["run_dir"] != b.cells[cell]["run_dir"]
        assert a.cells[cell]["run_dir"].name.endswith(a.fingerprint[:8])


def test_a_spec_for_another_dataset_than_its_data_is_refused_before_any_work(clean, monkeypatch, tmp_path):
    from t2mlab.ablation import runner

    monkeypatch.setattr("t2mlab.paths.embedded_corpus", lambda *a, **k: pytest.fail("the corpus was generated"))
    kit = dataclasses.replace(clean["spec"], overrides=(*clean["spec"].overrides, "data.dataset=kit"))
    with pytest.raises(T2MLabError, match=r"data.dataset=kit, but without a \[data\] path it uses the embedded "
                                          r"corpus, which is in HumanML3D's \(t2m\) format"):
        runner.resolve_data(kit)
    on_t2m = dataclasses.replace(kit, data_path=str(clean["outcome"].plan.data))
    with pytest.raises(T2MLabError, match=r"its \[data\] path .* holds t2m motions; put \"data.dataset=t2m\""):
        make_plan(on_t2m, out=tmp_path / "o", work=tmp_path / "w")


def _children(pid: int) -> list[int]:
    kids = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                kids.append(int(entry.name))
    return kids


def _alive(pid: int) -> bool:
    try:
        state = (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc to find the worker processes")
@pytest.mark.slow
def test_kill_9_then_rerun_finishes_only_unfinished_cells_with_the_same_numbers(clean, tmp_path):
    out, work = tmp_path / "out", tmp_path / "work"
    env = dict(os.environ, T2MLAB_CACHE=str(clean["root"] / "cache"), OMP_NUM_THREADS="1")
    cmd = [sys.executable, "-m", "t2mlab.ablation", str(SMOKE), "--out", str(out), "--work", str(work),
           "--workers", "2", "--threads", "1", "--no-progress"]
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    try:
        while len(list((out / "cells").glob("*.json"))) < 2:
            assert proc.poll() is None, "the runner ended before it could be killed"
            assert time.monotonic() < deadline, "no two cells finished in time"
            time.sleep(0.05)
        workers = _children(proc.pid)
        proc.send_signal(signal.SIGKILL)  # kill -9 of the runner, mid-grid
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
    assert workers, "the runner had no worker processes"
    t0 = time.monotonic()
    while any(_alive(w) for w in workers) and time.monotonic() - t0 < 10:
        time.sleep(0.1)
    assert not any(_alive(w) for w in workers), "orphaned workers kept running after the runner was killed"

    finished = {f.name: f.stat().st_mtime_ns for f in (out / "cells").glob("*.json")}
    assert 2 <= len(finished) < len(VARIANTS) + 1
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("T2MLAB_CACHE", str(clean["root"] / "cache"))
        spec = clean["spec"]
        resumed = run_ablation(spec, out=out, work=work, workers=1, threads=1, progress=False, report=False)
        assert not resumed.failed
        redone = {k.split(":", 1)[1] + ".json" for k in resumed.ran if k.startswith("cell:")}
        assert not redone & set(finished), "a finished cell was recomputed"
        assert redone | set(finished) == {f"{v}-seed0.json" for v in VARIANTS}
        assert {n: (out / "cells" / n).stat().st_mtime_ns for n in finished} == finished
        assert not list((out / "cells").glob("*.partial"))  # every evaluation journal is gone once its cell is saved
        starts = (out / "runner.log").read_text().count
        assert all(starts(f"start cell:{n[:-5]}\n") == 1 for n in finished)
        records, _ = collect_records(make_plan(spec, out=out, work=work))
        clean_records, _ = collect_records(make_plan(spec, out=clean["out"], work=clean["work"]))
    assert _values(records) == _values(clean_records)


def _forget_kept_evaluations(work: Path) -> None:
    from t2mlab.ablation.runner import KEPT_JOURNAL

    for kept in work.glob(f"cells/*/{KEPT_JOURNAL}"):
        kept.unlink()


def test_more_replications_compute_only_the_new_ones_with_the_same_numbers_for_the_old(clean, tmp_path):
    from t2mlab.eval import protocol as P

    full = tuple(v for v in clean["spec"].variants if v.name == "full")
    R = clean["spec"].replications
    more = dataclasses.replace(clean["spec"], variants=full, replications=R + 2)
    out = tmp_path / "out"
    real_replication, ran = P._replication, []

    def counting(S, r, rs):
        ran.append(r)
        return real_replication(S, r, rs)

    fewer = dataclasses.replace(more, replications=R)
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("T2MLAB_CACHE", str(clean["root"] / "cache"))
        # the R replications (kept in the cell's run folder by the clean run, or made here if another
        # test removed them); then R + 2
        run_ablation(fewer, out=tmp_path / "first", work=clean["work"], workers=1, threads=1, progress=False,
                     report=False)
        mp.setattr(P, "_replication", counting)
        run_ablation(more, out=out, work=clean["work"], workers=1, threads=1, progress=False, report=False)
    assert ran == [R, R + 1]  # the first R replications were kept in the cell's run folder
    cell = json.loads((out / "cells" / "full-seed0.json").read_text())
    stored = json.loads((clean["out"] / "cells" / "full-seed0.json").read_text())
    assert [r for r in cell["records"] if r["replication"] < R] == stored["records"]
    assert f"{R} of {R + 2} replications kept from an earlier evaluation" in (out / "runner.log").read_text()


def test_a_cell_that_stopped_mid_evaluation_runs_only_its_missing_replications(clean, tmp_path):
    from t2mlab.eval import protocol as P

    spec = dataclasses.replace(clean["spec"], variants=tuple(v for v in clean["spec"].variants if v.name == "full"))
    real_replication, ran = P._replication, []

    def failing_at(stop):
        def replication(S, r, rs):
            if r == stop:
                raise RuntimeError("stopped mid-evaluation")
            ran.append(r)
            return real_replication(S, r, rs)
        return replication

    out = tmp_path / "out"
    _forget_kept_evaluations(clean["work"])  # else every replication would come from the clean run's
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("T2MLAB_CACHE", str(clean["root"] / "cache"))
        mp.setattr(P, "_replication", failing_at(2))
        first = run_ablation(spec, out=out, work=clean["work"], workers=1, threads=1, progress=False, report=False)
        assert first.failed and ran == [0, 1]
        assert (out / "cells" / "full-seed0.json.partial").is_file() and not (out / "cells" / "full-seed0.json").exists()
        ran.clear()
        mp.setattr(P, "_replication", failing_at(None))
        again = run_ablation(spec, out=out, work=clean["work"], workers=1, threads=1, progress=False, report=False)
    assert not again.failed and ran == [2]
    assert not list((out / "cells").glob("*.partial"))
    cell = json.loads((out / "cells" / "full-seed0.json").read_text())
    stored = json.loads((clean["out"] / "cells" / "full-seed0.json").read_text())
    assert cell["records"] == stored["records"]  # the same numbers as the uninterrupted grid
    assert "done cell:full-seed0 (" in (log := (out / "runner.log").read_text())
    assert "2 of 3 replications kept from an earlier evaluation" in log  # said, not only in the provenance


def test_several_training_seeds_reuse_the_stored_stages_and_switch_to_the_paired_hierarchical_model(clean, tmp_path):
    spec = dataclasses.replace(clean["spec"], variants=tuple(v for v in clean["spec"].variants
                                                            if v.name in ("full", "real_length")),
                               training_seeds=(0, 1), replications=2)
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("T2MLAB_CACHE", str(clean["root"] / "cache"))
        outcome = run_ablation(spec, out=tmp_path / "out", work=clean["work"], workers=1, threads=1, progress=False)
    assert not outcome.failed
    # seed 0's stages come from the first grid's store; only seed 1 trains (autoencoder, length, one VAE)
    assert sorted(k.split("-")[0] for k in outcome.ran if not k.startswith("cell:")) == ["autoencoder", "length", "vae"]
    assert sum(k.startswith("cell:") for k in outcome.ran) == 4
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert {r["covers"] for r in summary if r["variant"] != GT_NAME} == {"both"}
    assert "training seeds and their replications" in (tmp_path / "out" / "table.md").read_text()
    bayes = json.loads((tmp_path / "out" / "bayes.json").read_text())["comparisons"]
    fitted = [c for c in bayes if "error" not in c]
    assert fitted and all(c["model"] == "P: paired hierarchical (seeds, replications)"
                          and c["n_seeds"] == {"variant": 2, "reference": 2} for c in fitted)
    prov = json.loads((tmp_path / "out" / "provenance.json").read_text())
    assert prov["real_rows_identical_across_cells"]  # common random numbers: one real-motions row


def test_a_worker_prints_warnings_as_one_line_like_the_command_line():
    code = ("import os, warnings\n"
            "from t2mlab.ablation.runner import _worker_init\n"
            "_worker_init(1, os.getppid())\n"
            "warnings.warn('the vae stage cannot validate')\n")
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert proc.returncode == 0 and proc.stderr == "warning: the vae stage cannot validate\n"
