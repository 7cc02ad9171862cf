"""load_posteriors on small hand-made results folders and on the committed reference run: a folder
with nothing compared says so, writer and reader agree on which comparisons have draws, draws that
are not the ones provenance.json records are refused, and the ablations README says which
committed cells share which trained stages."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from t2mlab.ablation.report import POSTERIOR_SAMPLES, _usable_draws, _write_posterior_samples, load_posteriors
from t2mlab.errors import T2MLabError
from t2mlab.provenance import file_sha256

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "ablations" / "results" / "table4"
LABELS = {"full": "Ours", "wo_att": "w/o Att", "wo_pos": "w/o PoS"}


def _comparison(variant: str, metric: str, draws) -> dict:
    return {"variant": variant, "reference": "full", "metric": metric, "delta_ci95": [-0.1, 0.1],
            "delta_samples": list(draws)}


def _folder(out: Path, comps: list[dict], *, provenance: bool = True) -> Path:
    """A results folder as write_report leaves it: bayes.json, the npz (when any draws) and provenance.json."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "bayes.json").write_text(json.dumps({"reference": "full", "labels": LABELS, "comparisons": [
        {k: v for k, v in c.items() if k != "delta_samples"} for c in comps]}))
    has = _write_posterior_samples(out / POSTERIOR_SAMPLES, comps)
    if provenance:
        names = ["bayes.json", *([POSTERIOR_SAMPLES] if has else [])]
        (out / "provenance.json").write_text(json.dumps({"outputs_sha256": {n: file_sha256(out / n) for n in names}}))
    return out


@pytest.mark.parametrize("comparisons", ["none", "all errored"])
@pytest.mark.parametrize("provenance", [True, False])
def test_a_folder_with_nothing_compared_says_so_not_that_its_report_is_old(tmp_path, comparisons, provenance):
    comps = [] if comparisons == "none" else [
        {"variant": "wo_att", "reference": "full", "metric": m, "error": "identical values"} for m in ("top1", "fid")]
    out = _folder(tmp_path / "out", comps, provenance=provenance)
    assert not (out / POSTERIOR_SAMPLES).exists()  # write_report keeps no npz for such a grid
    with pytest.raises(T2MLabError, match="has no comparison with posterior draws; a grid needs two variants") as err:
        load_posteriors(out)
    assert "2026-12-17" not in str(err.value)  # rewriting the report could never help


@pytest.mark.parametrize("draws", [[], [0.1, float("nan"), 0.2], [float("inf")], [[0.1, 0.2]]],
                         ids=["empty", "nan", "inf", "2-d"])
def test_a_fit_without_finite_draws_is_an_error_entry_so_writer_and_reader_agree(tmp_path, monkeypatch, draws):
    """A fit whose draws no figure can show is reported as an error, not left in bayes.json without its
    draws in the npz (which made write_report stop halfway, blaming "different reports")."""
    import types

    import t2mlab.eval.stats as stats
    from t2mlab.ablation.report import bayes_comparisons

    def fit(pair, metric, *, reference, **kwargs):  # stands in for emcee: wo_pos's fit keeps `draws`
        variant = next(r["variant"] for r in pair if r["variant"] != reference)
        kept = draws if variant == "wo_pos" else [0.01, -0.02, 0.03]
        return [types.SimpleNamespace(to_dict=lambda: _comparison(variant, metric, kept))]

    monkeypatch.setattr(stats, "compare_to_reference", fit)
    spec = types.SimpleNamespace(bayes={"n_walkers": 16, "n_steps": 100, "burn_in": 20, "seed": 0}, reference="full",
                                 variant_names=("full", "wo_att", "wo_pos"))
    records = [{"variant": v, "seed": 0, "replication": r, "metric": "top1", "value": 0.3 + 0.01 * r}
               for v in spec.variant_names for r in range(3)]
    comps = bayes_comparisons(records, spec)
    assert [c["variant"] for c in comps] == ["wo_att", "wo_pos"]
    assert "error" not in comps[0] and comps[1]["error"].startswith("no posterior to report: the fit kept")
    assert not _usable_draws(draws) and _usable_draws(comps[0]["delta_samples"]) and not _usable_draws(None)
    posteriors = load_posteriors(_folder(tmp_path / "out", comps))
    assert [(p["variant_name"], p["metric_key"]) for p in posteriors] == [("wo_att", "top1")]


def test_the_draws_must_be_the_ones_provenance_records(tmp_path):
    rng = np.random.default_rng(0)
    comps = [_comparison("wo_att", "top1", rng.normal(size=50)), _comparison("wo_pos", "top1", rng.normal(size=50))]
    out = _folder(tmp_path / "out", comps)
    posteriors = load_posteriors(out)
    assert [(p["variant"], p["metric"], p["reference"]) for p in posteriors] == [
        ("w/o Att", "R-precision top-1", "Ours"), ("w/o PoS", "R-precision top-1", "Ours")]
    np.testing.assert_array_equal(posteriors[0]["delta_samples"], comps[0]["delta_samples"])

    # another report's draws under the same names: readable and finite, but not this report's
    other = [dict(c, delta_samples=list(np.asarray(c["delta_samples"]) + 1.0)) for c in comps]
    _write_posterior_samples(out / POSTERIOR_SAMPLES, other)
    with pytest.raises(T2MLabError, match=r"posterior-samples.npz is not the file .*provenance.json records "
                                          r"\(its sha256 differs\).*rerun the report with `python -m t2mlab "
                                          r"ablate SPEC --out"):
        load_posteriors(out)
    # ... and the same for the labels beside the draws
    _write_posterior_samples(out / POSTERIOR_SAMPLES, comps)
    assert len(load_posteriors(out)) == 2
    bayes = json.loads((out / "bayes.json").read_text())
    (out / "bayes.json").write_text(json.dumps(dict(bayes, labels={**LABELS, "wo_att": "renamed"})))
    with pytest.raises(T2MLabError, match=r"bayes.json is not the file .*provenance.json records"):
        load_posteriors(out)
    # without provenance.json (a report being written) there is nothing to check against
    (out / "provenance.json").unlink()
    assert load_posteriors(out)[0]["variant"] == "renamed"


def test_the_committed_reference_results_load_and_match_their_provenance():
    recorded = json.loads((RESULTS / "provenance.json").read_text())["outputs_sha256"]
    assert {"bayes.json", POSTERIOR_SAMPLES} <= set(recorded)  # so load_posteriors checks them
    fitted = [c for c in json.loads((RESULTS / "bayes.json").read_text())["comparisons"] if "error" not in c]
    posteriors = load_posteriors(RESULTS)
    assert [(p["variant_name"], p["metric_key"]) for p in posteriors] == [(c["variant"], c["metric"]) for c in fitted]
    assert len(posteriors) == 35 and all(_usable_draws(p["delta_samples"]) for p in posteriors)


def test_the_ablations_readme_names_the_committed_cells_that_share_no_length_estimator():
    cells = json.loads((RESULTS / "provenance.json").read_text())["cells"]
    ref = {c["seed"]: c["stage_hashes"] for c in cells.values() if c["variant"] == "full"}

    def sharing(stage: str) -> set[tuple[str, int]]:
        return {(c["variant"], c["seed"]) for c in cells.values() if c["variant"] != "full"
                and stage in c["stages"] and c["stage_hashes"][stage] == ref[c["seed"]][stage]}

    used = {stage: {(c["variant"], c["seed"]) for c in cells.values()
                    if c["variant"] != "full" and stage in c["stages"]} for stage in ("autoencoder", "length", "vae")}
    assert sharing("autoencoder") == used["autoencoder"] and not any(v == "wo_snc" for v, _ in used["autoencoder"])
    assert not any(v == "real_length" for v, _ in used["length"])  # ground-truth lengths: no estimator
    assert used["length"] - sharing("length") == {("wo_pos", 0), ("wo_pos", 1)}
    assert {v for v, _ in sharing("vae")} == {"real_length"}
    readme = (ROOT / "ablations" / "README.md").read_text()
    for seed in (0, 1):
        assert f"`{cells[f'wo_pos-seed{seed}']['stage_hashes']['length'][:8]}…`" in readme
    assert "w/o PoS cells of seeds 0 and 1" in readme and "from seed 2 on w/o PoS uses the reference's" in readme


def _fitted(variant: str, metric: str, short: bool) -> dict:
    """A comparison as compare_to_reference(...).to_dict() writes it, its chain converged or not."""
    rng = np.random.default_rng(0)
    return {**_comparison(variant, metric, rng.normal(0.02, 0.01, 200)), "delta_mean": 0.02, "p_worse": 0.1,
            "model": "P: paired", "diagnostics": {"acceptance_fraction": 0.4, "autocorr_time": {"a": 4.3},
                                                  "ess": {"a": 148.0}, "n_steps": 60, "short_chain": short,
                                                  "warnings": ["not converged: ..."] if short else []}}


def test_comparisons_whose_chains_did_not_converge_are_flagged_everywhere(tmp_path):
    # audit: a smoke grid's 60-step chains gave intervals several times too narrow, reported as "ESS 148"
    from t2mlab.ablation.report import _bayes_markdown, convergence_warning, converged
    from t2mlab.ablation.tables import paper_comparison
    from t2mlab.viz.plots import plot_posterior_differences

    comps = [_fitted("wo_att", "top1", short=True), _fitted("wo_att", "fid", short=False)]
    assert [converged(c) for c in comps] == [False, True]
    assert converged({"variant": "wo_att", "metric": "top1", "error": "identical"})  # nothing fitted: no flag
    warning = convergence_warning(comps)
    assert warning.startswith("1 of 2 Bayesian comparisons did not converge (chains of 60 steps") and "n_steps" in warning
    assert convergence_warning(comps[1:]) is None
    rows = _bayes_markdown(comps, LABELS).splitlines()[2:]
    assert "⚠ [-0.1000, +0.1000]" in rows[0] and "148 (unreliable)" in rows[0]
    assert "⚠" not in rows[1] and "| 148 |" in rows[1]
    summary = [{"variant": v, "metric": "top1", "mean": m} for v, m in (("full", 0.30), ("wo_att", 0.27))]
    paper_rows, md = paper_comparison(summary, ["full", "wo_att"], LABELS, comparisons={("wo_att", "top1"): comps[0]})
    assert paper_rows[0]["ours_ci_converged"] is False and "⚠ [-10.0, +10.0] (mean +2.0)" in md
    posteriors = load_posteriors(_folder(tmp_path / "out", comps))
    assert [p["converged"] for p in posteriors] == [False, True]
    fig = plot_posterior_differences(posteriors)
    titles = [ax.get_title() for ax in fig.axes if ax.get_title()]
    assert titles == ["R-precision top-1: chains too short, unreliable (dashed)", "FID"]
    assert [line.get_linestyle() for line in fig.axes[0].get_lines()][0] == "--"
