"""Table 4 formatting and statistics on hand-made records: bold follows each column's arrow,
intervals say what they cover, the paper comparison uses the paper's numbers, the Bayesian
comparison pairs a grid's cells (one seed or several) and falls back to models A / B for
cells that do not match."""

import csv
import io

import numpy as np
import pytest

from t2mlab.ablation import parse_spec
from t2mlab.ablation.report import bayes_comparisons
from t2mlab.ablation.tables import (
    best_variants, covers_sentence, csv_table, latex_table, markdown_table, paper_comparison, table_rows,
)
from t2mlab.eval.protocol import GT_NAME, METRICS
from t2mlab.eval.stats import summarize

LABELS = {"full": "Ours", "wo_snc": "w/o SnC", "wo_att": "w/o Att"}
# means per variant: full best on R-precision, wo_att best (lowest) FID, wo_snc closest Diversity
MEANS = {
    GT_NAME: {"top1": 0.5, "top2": 0.7, "top3": 0.8, "fid": 0.01, "mm_dist": 3.0, "diversity": 9.5},
    "full": {"top1": 0.45, "top2": 0.63, "top3": 0.73, "fid": 1.1, "mm_dist": 3.3, "diversity": 9.0, "multimodality": 2.2},
    "wo_snc": {"top1": 0.37, "top2": 0.54, "top3": 0.64, "fid": 1.2, "mm_dist": 3.6, "diversity": 9.6, "multimodality": 2.5},
    "wo_att": {"top1": 0.40, "top2": 0.57, "top3": 0.67, "fid": 0.9, "mm_dist": 3.5, "diversity": 8.0, "multimodality": 1.0},
}


def _records(seeds=(0,), reps=6, noise=0.01, seed_spread=0.0):
    rng = np.random.default_rng(0)
    out = []
    for variant, means in MEANS.items():
        for s in (seeds if variant != GT_NAME else seeds[:1]):
            shift = seed_spread * rng.standard_normal()
            for r in range(reps):
                for m, mu in means.items():
                    out.append({"variant": variant, "seed": s, "replication": r, "metric": m,
                                "value": float(mu + shift + noise * rng.standard_normal())})
    return out


@pytest.fixture(scope="module")
def summary():
    return summarize(_records())


def test_best_is_direction_aware_and_diversity_best_is_closest_to_real(summary):
    best = best_variants(summary, ["full", "wo_snc", "wo_att"])
    assert best["top1"] == best["top2"] == best["top3"] == {"full"}
    assert best["fid"] == {"wo_att"} and best["mm_dist"] == {"full"}
    assert best["diversity"] == {"wo_snc"}  # 9.6 is 0.1 from the real 9.5; 9.0 is 0.5 away
    assert best["multimodality"] == {"wo_snc"}


def test_markdown_bolds_the_best_never_the_real_row_and_states_the_interval(summary):
    rows = table_rows(summary, ["full", "wo_snc", "wo_att"], LABELS)
    assert [r["label"] for r in rows] == ["Real motions", "Ours", "w/o SnC", "w/o Att"]
    md = markdown_table(rows, covers_sentence(summary, ["full", "wo_snc", "wo_att"]))
    lines = md.splitlines()
    real = next(line for line in lines if line.startswith("| Real motions"))
    assert "**" not in real and real.rstrip().endswith("| - |")  # no MultiModality for real motions
    ours = next(line for line in lines if line.startswith("| Ours"))
    cells = [c.strip() for c in ours.strip("|").split("|")]
    assert cells[1].startswith("**0.45") and " ± " in cells[1]
    assert "evaluation replications of one trained model per variant (6 replications)" in md


def test_covers_sentence_distinguishes_replications_seeds_and_both():
    assert "training seeds (3 seeds, one replication each)" in covers_sentence(
        summarize(_records(seeds=(0, 1, 2), reps=1)), ["full"])
    both = covers_sentence(summarize(_records(seeds=(0, 1), reps=4)), ["full"])
    assert "training seeds and their replications" in both and "2 per-seed means of 4 replications" in both
    # the real-motions row comes from one cell, so its interval covers replications only: said apart
    # over seeds the interval is Student-t, and the sentence says so and why
    assert both.startswith("± is the 95% interval t·s/√n (Student-t with n−1 degrees of freedom, sample std s) "
                           "over the training seeds")
    assert "1.96·std/√n (population std) is for the replications of one trained model" in both
    # the real-motions row comes from one cell, so its interval covers replications only: said apart
    assert both.endswith("The real-motions row's ± is 1.96·std/√n (population std, as the official code) over "
                         "the 4 evaluation replications of one cell (real motions do not depend on a training "
                         "seed).")
    one = covers_sentence(summarize(_records(seeds=(0,), reps=4)), ["full"])
    assert one.startswith("± is the 95% interval 1.96·std/√n (population std, as the official code) over the "
                          "evaluation replications")
    assert "real-motions row" not in one and "Student-t" not in one  # the paper's setting: nothing to add
    # one replication of several seeds: the real motions have one value and no ±
    single = covers_sentence(summarize(_records(seeds=(0, 1, 2), reps=1)), ["full"])
    assert single.endswith("The real-motions row comes from one evaluation replication of one cell, so it has no ± "
                           "(real motions do not depend on a training seed).")


def test_csv_round_trips_the_numbers_and_latex_uses_the_papers_notation(summary):
    rows = table_rows(summary, ["full", "wo_snc", "wo_att"], LABELS)
    parsed = list(csv.DictReader(io.StringIO(csv_table(rows))))
    full = next(r for r in parsed if r["variant"] == "full")
    cell = next(s for s in summary if s["variant"] == "full" and s["metric"] == "top1")
    assert float(full["top1"]) == cell["mean"] and float(full["top1_ci95"]) == cell["ci95"]
    assert set(full["best"].split()) == {"top1", "top2", "top3", "mm_dist"}
    tex = latex_table(rows, "a caption with 95% and w/o_x; " + covers_sentence(summary, ["full"]) + " ↑ ↓ →")
    assert tex.isascii()  # pdflatex-safe: the arrows, ± and √ of the caption became math
    assert r"\mathbf{0.450}" in tex or r"\mathbf{0.449}" in tex or r"\mathbf{0.451}" in tex
    assert r"^{\pm." in tex and r"\%" in tex and r"w/o\_x" in tex
    assert tex.count(r"\\") == 2 + len(rows)  # two header lines and one line per row


def test_paper_comparison_puts_our_drop_beside_the_papers():
    summary = summarize(_records())
    rows, md = paper_comparison(summary, ["full", "wo_snc", "wo_att"], LABELS)
    snc = next(r for r in rows if r["variant"] == "wo_snc")
    assert snc["paper_delta"] == pytest.approx(100 * (0.370 - 0.455))  # Table 4: -8.5 points
    assert snc["ours_delta"] == pytest.approx(100 * (snc["ours"] - next(
        s["mean"] for s in summary if s["variant"] == "full" and s["metric"] == "top1")))
    assert "| w/o SnC |" in md and "-8.5" in md


def test_user_labels_cannot_break_the_markdown_or_latex_tables(summary):
    labels = {**LABELS, "wo_att": r"KLD|0.1 ~ x^2 λ {a}\b"}
    rows = table_rows(summary, ["full", "wo_snc", "wo_att"], labels)
    md = markdown_table(rows)
    line = next(l for l in md.splitlines() if l.startswith("| KLD"))
    assert line.replace("\\|", "").count("|") == len(METRICS) + 2  # the label's bar is escaped, no extra column
    tex = latex_table(rows, "caption")
    assert tex.isascii()
    assert (r"KLD|0.1 \textasciitilde{} x\textasciicircum{}2 $\lambda$ \{a\}\textbackslash{}b" in tex), tex
    _, cmp_md = paper_comparison(summary, ["full", "wo_snc", "wo_att"], labels)
    assert "| KLD\\|0.1" in cmp_md


def test_the_paper_comparison_names_the_reference_it_subtracts(summary):
    rows, md = paper_comparison(summary, ["full", "wo_snc", "wo_att"], LABELS, reference="wo_att")
    assert "Δ top-1 vs w/o Att" in md and "vs Ours" not in md
    assert {r["variant"] for r in rows} == {"full", "wo_snc"}
    assert all(r["paper_delta"] is not None for r in rows)  # w/o Att is in the paper too


def test_bayes_pairs_a_grids_cells_with_one_seed_and_with_several():
    spec = parse_spec({"preset": "smoke", "variants": ["full", "wo_snc", "wo_att"], "training_seeds": [0],
                       "bayes": {"n_walkers": 16, "n_steps": 80, "burn_in": 30}})
    comps = bayes_comparisons(_records(), spec)
    assert len(comps) == 2 * len(METRICS)
    snc = {c["metric"]: c for c in comps if c["variant"] == "wo_snc"}
    assert all(c["model"] == "P: paired (one seed, replications)" for c in comps)  # a grid's cells pair up
    assert snc["top1"]["p_worse"] > 0.99 and snc["top1"]["delta_ci95"][1] < 0  # 8 points worse, noise 0.01
    assert snc["fid"]["p_worse"] > 0.99  # higher FID is worse
    assert snc["diversity"]["p_worse"] < 0.01  # closer to the real 9.5 than full's 9.0: not worse
    assert {"acceptance_fraction", "autocorr_time", "ess"} <= set(snc["top1"]["diagnostics"])
    spec2 = parse_spec({"preset": "smoke", "variants": ["full", "wo_snc"], "training_seeds": [0, 1, 2],
                        "bayes": {"n_walkers": 16, "n_steps": 80, "burn_in": 30}})
    comps2 = bayes_comparisons(_records(seeds=(0, 1, 2), reps=4, seed_spread=0.005), spec2)
    assert all(c["model"] == "P: paired hierarchical (seeds, replications)" for c in comps2)
    assert comps2[0]["n_seeds"] == {"variant": 3, "reference": 3}
    assert {"tau_variant", "sigma_eval_variant", "rho_seeds", "rho_eval"} <= set(comps2[0]["params"])
    # a cell with a replication missing cannot pair: the unpaired models take over
    recs = [r for r in _records(seeds=(0, 1, 2), reps=4, seed_spread=0.005)
            if not (r["variant"] == "wo_snc" and r["seed"] == 2 and r["replication"] == 3)]
    assert all(c["model"].startswith("B") for c in bayes_comparisons(recs, spec2))
    one = [r for r in _records() if not (r["variant"] == "wo_snc" and r["replication"] == 5)]
    assert all(c["model"].startswith("A") for c in bayes_comparisons(one, spec) if c["variant"] == "wo_snc")


def test_a_degenerate_metric_is_reported_not_fatal():
    recs = [r if r["metric"] != "top1" else dict(r, value=0.25) for r in _records()]
    spec = parse_spec({"preset": "smoke", "variants": ["full", "wo_snc"],
                       "bayes": {"n_walkers": 16, "n_steps": 60, "burn_in": 20}})
    comps = {c["metric"]: c for c in bayes_comparisons(recs, spec)}
    assert "identical" in comps["top1"]["error"] and "delta_ci95" in comps["top2"]


def test_tables_and_the_report_module_import_without_torch():
    """Redrawing a table from summary rows needs numpy, not torch: the metric names, directions and the
    real-motions key live in ``eval.metrics``, which the protocol re-exports."""
    import subprocess
    import sys

    code = "import sys, t2mlab.ablation.tables, t2mlab.ablation.report; print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
    from t2mlab.eval import metrics, protocol

    assert (protocol.METRICS, protocol.DIRECTION, protocol.GT_NAME) == (metrics.METRICS, metrics.DIRECTION,
                                                                       metrics.GT_NAME)
