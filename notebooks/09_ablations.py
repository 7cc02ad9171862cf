# %% [markdown]
# # 09 Ablations: a small grid, Table 4 with intervals, the Bayesian comparison and the paper
# We run a small ablation grid with the runner's Python API, rebuild its Table 4 intervals by hand from the tidy records, read the Bayesian comparison of each variant with the full model, and set the result beside the paper's Table 4.

# %% [markdown]
# The paper's Table 4 removes one component at a time: the snippet codes (w/o SnC), the word
# attention (w/o Att), the POS tags (w/o PoS), the time-to-arrival encoding (w/o PoE). "Ours
# w/ real length", "Ours" evaluated with the ground-truth lengths instead of text2length, is a
# row of the paper's Table 2; t2mlab's Table 4 adds it as a sixth row. In t2mlab each row is a
# **variant**: a name, the paper's label and config overrides (the switches of
# `t2mlab.config`, seen in [06](06_temporal_vae.ipynb)). A **grid spec** (`ablations/*.toml`)
# names the variants, the preset, training seeds and evaluation replications; the runner trains
# what each variant needs once, evaluates every cell with the protocol of
# [08](08_evaluation.ipynb), and writes a report.

# %%
import json
from pathlib import Path

import numpy as np
from IPython.core.pylabtools import select_figure_formats
from IPython.display import Markdown, display
from scipy.stats import t as student_t

from t2mlab.ablation import VARIANTS, load_spec, make_plan, parse_spec, run_ablation
from t2mlab.ablation.registry import PAPER_TABLE4
from t2mlab.ablation.report import load_posteriors
from t2mlab.ablation.tables import converged, covers_sentence, markdown_table, paper_comparison, paper_table, table_rows
from t2mlab.config import NOTEBOOK_SMOKE_EVAL_OVERRIDES
from t2mlab.eval.stats import ci95, summarize, t_interval
from t2mlab.paths import cache_dir
from t2mlab.viz.plots import plot_metric_bars, plot_posterior_differences

select_figure_formats(get_ipython(), {"png"})  # show matplotlib Figures inline (no pyplot, any backend)

# %%
import os
SMOKE = os.environ.get("T2MLAB_SMOKE") == "1"   # the tests set this; same code, smaller numbers
PRESET = "smoke" if SMOKE else "lab"
MOTIONS = 60 if SMOKE else None                 # None = the default corpus size
# smoke: a 4-row grid at smoke size, 3 replications (about 30 s); without the switch the notebook
# reads the committed reference results of ablations/table4.toml if they exist, else it runs
# ablations/quick.toml (the six rows at demo size: about 4-5 minutes, 4 min 20 s measured).
# Times: the project's 2-core Intel Xeon; its 2-core AMD EPYC (Zen 2) takes about 2-3x as long
# (quick.toml: 9 min 17 s there).
# The evaluator settings are those of 08_evaluation, so both notebooks share one trained evaluator.
EVAL_OVERRIDES = list(NOTEBOOK_SMOKE_EVAL_OVERRIDES)
REFERENCE_RESULTS = Path("../ablations/results/table4")

# %% [markdown]
# ## 1. The variants

# %%
display(Markdown("| name | label | overrides | meaning |\n|---|---|---|---|\n" + "\n".join(
    f"| `{v.name}` | {v.label} | `{', '.join(v.overrides) or '-'}` | {v.meaning} |" for v in VARIANTS.values())))
assert VARIANTS["full"].overrides == () and set(PAPER_TABLE4) <= set(VARIANTS)

# %% [markdown]
# ## 2. A small grid
#
# A spec can be a TOML file or the same dictionary in Python (`parse_spec`). Smoke mode: four
# rows at the `smoke` preset on the 60-motion corpus, 3 replications, protocol pools of 8
# (the test split has 18 clips, so two pools of 8: top-1 moves in steps of 1/16 and chance is
# 1/8), a short emcee chain. The results go to a cache folder, never into the repository.

# %%
if SMOKE:
    spec = parse_spec({
        "name": "notebook09", "description": "09_ablations smoke grid (numbers mean nothing at this size)",
        "preset": "smoke", "overrides": ["train.device=cpu"] + EVAL_OVERRIDES,
        "training_seeds": [0], "replications": 3, "eval_seed": 0, "workers": 1, "reference": "full",
        "variants": ["full", "wo_att", "wo_poe", "real_length"],
        "data": {"motions": MOTIONS, "seed": 0},
        "protocol": {"batch_size": 8, "mm_num_samples": 8, "mm_num_repeats": 6, "mm_times": 3, "diversity_times": 15},
        "bayes": {"n_walkers": 16, "n_steps": 300, "burn_in": 100, "seed": 0},
        "plots": {"length_captions": 1, "dpi": 40},
    })
    OUT = cache_dir() / "ablation_results" / f"notebook09-{spec.spec_hash()}"
elif (REFERENCE_RESULTS / "summary.json").is_file():
    spec, OUT = load_spec("../ablations/table4.toml"), REFERENCE_RESULTS      # committed results: nothing to run
else:
    spec = load_spec("../ablations/quick.toml")
    OUT = cache_dir() / "ablation_results" / "quick"
print(f"spec {spec.name}: preset {spec.preset}, variants {spec.variant_names}, seeds {list(spec.training_seeds)}, "
      f"{spec.replications} replications")

# %% [markdown]
# **The plan.** Each training stage is keyed by a hash of exactly the config fields it
# depends on, so variants that leave a stage alone share it: every row here shares one
# snippet autoencoder and one text2length, and "w/ real length" reuses the full model's VAE
# (it only changes the evaluation).

# %%
plan = make_plan(spec, out=OUT)
kinds = {}
for task in plan.tasks.values():
    kinds.setdefault(task.kind, []).append(task.key)
for kind, keys in kinds.items():
    print(f"{kind:12s} {len(keys)}: {', '.join(k[:22] for k in keys)}")
n_seeds, names = len(spec.training_seeds), spec.variant_names
assert len(kinds["cell"]) == len(names) * n_seeds                 # a cell per (variant, training seed)
assert len(kinds["autoencoder"]) == n_seeds                       # shared by every row of a seed
assert len(kinds["vae"]) == (len(names) - ("real_length" in names and "full" in names)) * n_seeds

# %% [markdown]
# **Run it.** `run_ablation` resumes by default: a finished stage or cell (marked by a file
# written last, atomically) is never redone, so a second run of this cell takes seconds.
# `threads=1` keeps torch on one thread: on a shared 2-core machine two threads per task can
# be several times *slower*.

# %%
if OUT == REFERENCE_RESULTS:
    summary = json.loads((OUT / "summary.json").read_text())
    records = [json.loads(line) for line in (OUT / "records.jsonl").read_text().splitlines() if line]
    comparisons = json.loads((OUT / "bayes.json").read_text())["comparisons"]
    print("loaded the committed reference results of", OUT)
else:
    outcome = run_ablation(spec, out=OUT, threads=1, progress=not SMOKE, quiet=SMOKE)
    assert not outcome.failed, outcome.failed
    summary, comparisons = outcome.report["summary"], outcome.report["comparisons"]
    records = [json.loads(line) for line in (OUT / "records.jsonl").read_text().splitlines() if line]
    print(f"{len(outcome.ran)} tasks run, {len(outcome.reused)} reused, {outcome.seconds:.0f} s; report in {OUT}")

# %% [markdown]
# ## 3. Table 4 with intervals
#
# `records.jsonl` has one tidy record per (variant, training seed, replication, metric).
# The paper's "±" is `1.96 · std / sqrt(R)` with the **population** std (the official
# `final_evaluations.py`), over the R = 20 replications of one trained model. By hand, for
# the full model: with one training seed the values are its replications, and t2mlab uses
# exactly that formula. With several seeds the values are one mean per seed (the interval
# then covers retraining, which is what a reader of an ablation table wants to know), and
# a handful of seeds is too few for 1.96 and the population std: t2mlab uses the Student-t
# interval `t(0.975, n−1) · s / sqrt(n)` with the sample std s (`stats.t_interval`). The
# paper has no interval over retrainings, so this is our choice, not a departure from it.

# %%
full = [r for r in records if r["variant"] == "full" and r["metric"] == "top1"]
seeds = sorted({r["seed"] for r in full})
per_seed = {s: np.array([r["value"] for r in full if r["seed"] == s]) for s in seeds}
values = per_seed[seeds[0]] if len(seeds) == 1 else np.array([v.mean() for v in per_seed.values()])
n, mean = len(values), values.mean()
official = 1.96 * np.sqrt(((values - mean) ** 2).mean()) / np.sqrt(n)            # ddof = 0
np.testing.assert_allclose(ci95(values), (mean, official))
if len(seeds) == 1:
    half = official
else:
    s = np.sqrt(((values - mean) ** 2).sum() / (n - 1))                            # ddof = 1
    half = student_t.ppf(0.975, n - 1) * s / np.sqrt(n)
    np.testing.assert_allclose(t_interval(values), (mean, half))
row = next(r for r in summary if r["variant"] == "full" and r["metric"] == "top1")
np.testing.assert_allclose([mean, half], [row["mean"], row["ci95"]], rtol=1e-9)
what = f"{n} replications" if len(seeds) == 1 else f"{len(seeds)} training seeds"
print(f"Ours, top-1 R-precision over {what}: {mean:.3f} ± {half:.3f} ({row['covers']}, {row['interval']})")
if len(seeds) > 1:
    print(f"  the official formula across the seeds would say ± {official:.3f} ({half / official:.2f}x narrower)")
for s, v in per_seed.items():
    m, h = ci95(v)
    print(f"  seed {s}: {m:.3f} ± {h:.3f} over {len(v)} replications")

# %%
labels = {v.name: v.label for v in spec.variants}
rows = table_rows(summary, spec.variant_names, labels)
display(Markdown(markdown_table(rows, f"{spec.name} ({spec.preset} preset); best in bold. "
                                      + covers_sentence(summary, spec.variant_names))))  # what ± covers

# %%
fig = plot_metric_bars([dict(r, variant=labels.get(r["variant"], r["variant"])) for r in summary],
                       metrics=["top1", "top3", "fid", "diversity"], reference="Ours")
fig                                                               # y labels: each metric with its arrow

# %% [markdown]
# The dashed line in each panel is "Ours". In smoke mode the real motions' top-1 is 2 of 16
# texts in every replication (an evaluator at chance, 1/8), hence its "± 0.000". With one
# trained model per variant (the smoke grid), these intervals cover **evaluation noise only**
# (replications of the protocol on the same weights), not the spread between training runs;
# `training_seeds = [0, 1, 2]` adds that, and the comparison below adds a seed level to its
# model. The reference run has six seeds: compare the per-seed intervals above with the
# interval over seeds.
#
# ## 4. The Bayesian comparison
#
# "Is w/o Att worse than Ours?" Intervals that overlap do not answer it. For each variant and
# metric the report samples (emcee) the posterior of `mean(variant) − mean(Ours)` and reports
# its 95% credible interval and **P(worse)**: the share of posterior draws in which the
# variant's mean is worse than Ours' in the metric's direction (lower top-1, higher FID; for
# Diversity, farther from the real motions): 0.5 is no evidence either way, and the 95%
# interval leaves out 0 only when P(worse) is above 0.975 (or below 0.025: credibly better).
# The model is **paired**: a variant's cell and Ours' cell of the same training seed share
# every stage the variant leaves alone (the autoencoder, the length estimator; "w/ real
# length" is the very same model), and replication r of both uses the same evaluation draws.
# Model P (`stats.compare_paired`) gives each row a seed spread τ and an evaluation noise σ,
# and the two rows correlations ρ at both levels, with weakly informative priors; what a pair
# shares then cancels in the difference instead of being counted twice. A closed-form
# cross-check: with a flat prior, the mean of the paired differences (per replication with one
# training seed, per seed with several) has a scaled Student-t posterior,
# `dbar + s/sqrt(n) · t(n−1)`.

# %%
def paired_t_difference(variant, metric, reference="full", n=40000, seed=0):
    """Flat-prior t posterior (2.5, 50, 97.5 %) of the mean of the paired differences variant - reference."""
    rng = np.random.default_rng(seed)
    pairs = {}
    for r in records:
        if r["metric"] == metric and r["variant"] in (variant, reference):
            pairs.setdefault(r["seed"], {}).setdefault(r["replication"], {})[r["variant"]] = r["value"]
    per_seed = [[p[variant] - p[reference] for p in reps.values()] for reps in pairs.values()]
    d = np.array(per_seed[0] if len(per_seed) == 1 else [np.mean(x) for x in per_seed])  # (R,) or (S,)
    delta = d.mean() + d.std(ddof=1) / np.sqrt(len(d)) * rng.standard_t(len(d) - 1, n)
    return np.percentile(delta, [2.5, 50, 97.5])


ok = [c for c in comparisons if "error" not in c]
for c in comparisons:
    if "error" in c and c["metric"] in ("top1", "fid"):
        print(f"{c['variant']} {c['metric']}: not compared ({c['error']})")
print(f"{'variant':12s} {'metric':9s} {'emcee 95% CrI':>22s}  {'P(worse)':>8s}  {'paired t 95%':>22s}  chain")
for c in ok:
    if c["metric"] not in ("top1", "fid"):
        continue
    lo, med, hi = paired_t_difference(c["variant"], c["metric"])
    print(f"{c['variant']:12s} {c['metric']:9s} [{c['delta_ci95'][0]:+8.3f}, {c['delta_ci95'][1]:+8.3f}]  "
          f"{c['p_worse']:8.2f}  [{lo:+8.3f}, {hi:+8.3f}]  {'converged' if converged(c) else 'TOO SHORT'}")
    assert c["delta_ci95"][0] <= hi and lo <= c["delta_ci95"][1]      # the two intervals overlap

# %% [markdown]
# With 3 replications (smoke mode) both intervals are rough, and either can be the wider: the
# flat-prior t has 2 degrees of freedom (heavy tails), while emcee must also estimate the two
# rows' noise and their correlation from three pairs, and its weakly informative priors can
# leave that wide (in the smoke grid its FID intervals are several times the t ones). The
# smoke chain (300 steps, 100 of them burn-in) is also far too short: "TOO SHORT" in the last
# column, dashed curves and "NOT CONVERGED" in the figure below, and "⚠" in the paper
# comparison of section 5 all mean the same thing: after burn-in the chain is shorter than 50
# autocorrelation times (emcee's rule of thumb), so its interval and P(worse) are unreliable
# (`ablations/table4.toml` runs 12000 steps). A pair whose values are identical in every
# replication cannot be fitted and is listed above with the reason: a variant that changes
# nothing the metric sees, or, in the smoke grid, two near-chance models whose top-1 can only
# take a few values (multiples of 1/16) and happen to take the same ones. With six training
# seeds (the reference run) the t cross-check works on the six per-seed differences; it is a
# little narrower than the emcee interval, which must also estimate the two rows' seed spreads
# and their correlation from six pairs (w/o PoS, top-1: t [−0.072, −0.001], emcee [−0.076,
# +0.003]). An unpaired t that pooled every replication would ignore the seed spread and be
# far narrower: the overconfidence that the hierarchical model exists to avoid.
#
# The figure shows the posterior density of every top-1 difference: a kernel density estimate
# of the draws the report keeps (`posterior-samples.npz`, 1000 per difference), shaded over the
# 95% credible interval printed above; zero is marked.

# %%
with_samples = [dict(c, variant=labels.get(c["variant"], c["variant"]), reference="Ours")
                for c in ok if c.get("delta_samples") and c["metric"] == "top1"]
if not with_samples:  # bayes.json keeps the summaries; the draws are in the folder's posterior-samples.npz
    with_samples = [p for p in load_posteriors(OUT) if p["metric_key"] == "top1"]
display(plot_posterior_differences(with_samples, metric="top1", reference="Ours"))

# %% [markdown]
# ## 5. The paper's Table 4
#
# Our numbers are not the paper's: the embedded corpus is not HumanML3D, the `lab` models
# train for minutes (in smoke mode, seconds). What can be compared is the **direction and size of each
# drop** relative to "Ours", in points of top-1 R-precision:

# %%
display(Markdown(paper_table(rows)))
by_pair = {(c["variant"], c["metric"]): c for c in ok}
paper_rows, paper_md = paper_comparison(summary, spec.variant_names, labels, spec.reference, by_pair)
display(Markdown(paper_md))
assert all(r["paper_delta"] is None or r["paper_delta"] < 0 for r in paper_rows if r["variant"] in PAPER_TABLE4)

# %% [markdown]
# In the paper every ablation lowers top-1 (w/o SnC the most, −8.5 points; w/o Att −5.9; PoS
# and PoE about −1); a smoke grid cannot show that, and its credible intervals say so. The
# reference run (this notebook without `T2MLAB_SMOKE`; the README discusses it) does show the
# two tiers on average over its six seeds: about −10 and −12 points without snippet codes or
# attention, −3.6 and −2.8 without POS tags or the positional encoding (the POS drop is not
# credible: two seeds show almost none, −0.6 and −0.1 points), with w/o Att the worst row in
# four of the six seeds where the paper has w/o SnC. How long the real thing takes on the
# project's 2-core Intel Xeon (ablations/README.md): `ablations/quick.toml` (six rows at demo
# size, 5 replications) about 4-5 minutes (9-10 on the 2-core AMD EPYC);
# `ablations/table4.toml` (`lab` size, default corpus, 20 replications, official protocol
# sizes) about an hour per training seed (six: 5 h 32 min), with `python -m t2mlab ablate
# ablations/table4.toml --workers 2`; a GPU or a Slurm cluster (`--executor slurm`) shortens
# it.
#
# ## Summary
#
# * A variant is a label plus config overrides; a grid spec (TOML or dict) names variants,
#   seeds and replications; `run_ablation` trains shared stages once, evaluates every cell
#   and writes `table.md`, `summary.json`, `bayes.json`, `report.md` and figures.
# * The "±" of Table 4 is 1.96 · population std / sqrt(R) over one model's replications (the
#   paper's) and a Student-t interval over training seeds, both rebuilt here from `records.jsonl`.
# * The Bayesian comparison gives a credible interval and P(worse) for each difference (to be
#   trusted only when its chain is long enough: not in smoke mode); a closed-form t posterior
#   overlaps it.
# * The paper comparison sets our drops in top-1 beside the paper's.
#
# ## Exercises
#
# 1. Add `"wo_snc"` and `"wo_pos"` to the smoke spec's variants: which stages does the plan
#    add, and which are shared?
# 2. Set `"training_seeds": [0, 1]`: how do the intervals change, and which Bayesian model
#    does the report use now? (Two seeds leave the Student-t interval one degree of freedom,
#    t = 12.7: how much wider is it than the official formula's, and why is that honest?)
# 3. Add a variant of your own: `{"name": "z2", "label": "z = 2", "overrides": ["vae.z_dim=2"]}`.
# 4. Raise `replications` to 10: how much narrower do the intervals get (expect about
#    sqrt(10/3))? Only the 7 new replications of each cell run: each cell's run folder keeps
#    the ones it has evaluated (`runner.log` in the results folder says how many were kept).
# 5. Run `ablations/quick.toml` (`python -m t2mlab ablate ablations/quick.toml`: about 4-5
#    minutes on the Xeon, 9-10 on the AMD EPYC) and compare its drops with the paper's.
