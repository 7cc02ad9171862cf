"""The report of a finished grid: tidy records, Table 4, Bayesian comparisons, figures, report.md.

Reads only the per-cell result files (``RESULTS/cells/*.json``; each cell with a length
estimator stores the text2length distributions the length plots show), so it can be rebuilt
at any time (``write_report(make_plan(spec))``), on any machine. Cells written before the
distributions were stored fall back to a run folder for them. Everything is written
atomically into RESULTS:

    records.jsonl     one tidy record per line: variant, label, seed (training), replication,
                      eval_seed, metric, value + config_hash, data_fingerprint,
                      evaluator_checksum, code_revision, cell
    summary.json      stats.summarize rows (mean, ci95, interval, n, n_seeds, covers) per variant and metric
    table.md/.csv/.tex  the paper's layout (ablation.tables)
    bayes.json        for every variant and metric: posterior of (variant - reference), 95% credible
                      interval, P(worse), sampler diagnostics (emcee; model P, paired, for a
                      grid's matching cells; A or B only for cells that do not pair), and the
                      variants' labels
    posterior-samples.npz  the posterior draws of each difference (``<variant>/<metric>``, float64),
                      so ``plot_posterior_differences(RESULTS)`` redraws posteriors.png
    paper.json        the paper comparison rows (drop in top-1 R-precision, ours vs the paper)
    provenance.json   spec, data, evaluator, code revision, each cell's config hash and file
    metrics.png, posteriors.png, length_*.png   figures
    report.md         all of the above for a reader

The real-motions row comes from the reference variant's first cell: every cell is evaluated
with the same protocol seed and evaluator, so its ground-truth passes (and numbers) are the
same in every cell (``provenance.json`` records whether they were).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from t2mlab.ablation.spec import cell_name
from t2mlab.ablation.tables import (
    converged, covers_sentence, csv_table, latex_table, markdown_table, md_escape, paper_comparison, paper_table, table_rows,
)
from t2mlab.errors import T2MLabError
from t2mlab.eval.metrics import DIRECTION, GT_NAME, LABELS, METRICS
from t2mlab.io import atomic_path, read_json, write_json, write_text

def _save_figure(fig, path: Path, dpi: int = 110) -> None:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=dpi)


# ----------------------------------------------------------------------------- records
def collect_records(plan) -> tuple[list[dict], dict]:
    """Tidy records of every cell (spec order) and the cells' provenance; errors if a cell is missing."""
    spec = plan.spec
    records, cells, gt_by_cell = [], {}, {}
    first_ref = (spec.reference, spec.training_seeds[0])
    for (variant, seed), info in plan.cells.items():
        if not info["file"].is_file():
            raise T2MLabError(f"cell {cell_name(variant, seed)} has no result file {info['file']}; "
                              "rerun the ablation to finish it.")
        cell = read_json(info["file"], "cell result")
        prov = cell["provenance"]
        extra = {"config_hash": cell["config_hash"], "data_fingerprint": prov["data_fingerprint"],
                 "evaluator_checksum": prov["evaluator_checksum"], "code_revision": prov["code_revision"],
                 "cell": cell_name(variant, seed)}
        mine = []
        for r in cell["records"]:
            rec = {"variant": variant if r["model"] != GT_NAME else GT_NAME,
                   "label": cell["label"] if r["model"] != GT_NAME else "Real motions",
                   "seed": seed, "replication": r["replication"], "eval_seed": r["eval_seed"],
                   "metric": r["metric"], "value": r["value"], **extra}
            (gt_by_cell.setdefault((variant, seed), []) if r["model"] == GT_NAME else mine).append(rec)
        records += mine
        cells[cell_name(variant, seed)] = {
            "variant": variant, "seed": seed, "file": str(info["file"]), "config_hash": cell["config_hash"],
            "key": cell["key"], "run_dir": prov.get("run_dir"), "stage_hashes": prov.get("stage_hashes"),
            "eval_seconds": prov.get("eval_seconds"), "stages": prov.get("stages"),
            "length_protocol": prov["models"][variant]["length_protocol"],
        }
    gt = gt_by_cell.get(first_ref) or next(iter(gt_by_cell.values()), [])
    sig = {k: sorted((r["replication"], r["metric"], r["value"]) for r in v) for k, v in gt_by_cell.items()}
    identical = len({json.dumps(s) for s in sig.values()}) <= 1
    return gt + records, {"cells": cells, "real_rows_identical": identical}


# ----------------------------------------------------------------------------- statistics
POSTERIOR_SAMPLES = "posterior-samples.npz"


def _usable_draws(samples) -> bool:
    """Whether ``samples`` are posterior draws a figure can be drawn from: one non-empty row of finite numbers.

    The one test of the writer and the reader: a comparison whose draws fail it becomes an
    ``error`` entry (``bayes_comparisons``), so bayes.json compares exactly the pairs whose
    draws ``posterior-samples.npz`` holds.
    """
    if samples is None:
        return False
    x = np.asarray(samples, dtype=np.float64)
    return x.ndim == 1 and x.size > 0 and bool(np.isfinite(x).all())


def _write_posterior_samples(path: Path, comps: list[dict]) -> bool:
    """Save every comparison's ``delta_samples`` as ``<variant>/<metric>`` in one npz; False if none has any."""
    arrays = {f"{c['variant']}/{c['metric']}": np.asarray(c["delta_samples"], dtype=np.float64)
              for c in comps if "error" not in c and _usable_draws(c.get("delta_samples"))}
    if not arrays:
        Path(path).unlink(missing_ok=True)
        return False
    with atomic_path(path, suffix=".npz") as tmp:
        np.savez_compressed(tmp, **arrays)
    return True


def _check_against_provenance(out: Path, names: tuple[str, ...]) -> None:
    """Raise if ``provenance.json`` records a sha256 for one of ``names`` that the file no longer has.

    Without provenance.json (a report being written, or one stopped midway) there is nothing to check.
    """
    from t2mlab.provenance import file_sha256

    prov_path = out / "provenance.json"
    if not prov_path.is_file():
        return
    recorded = read_json(prov_path, "ablation provenance").get("outputs_sha256") or {}
    for name in names:
        if name in recorded and file_sha256(out / name) != recorded[name]:
            raise T2MLabError(f"{out / name} is not the file {prov_path} records (its sha256 differs), so the "
                              f"posterior draws and their labels may come from different reports; rerun the "
                              f"report with `python -m t2mlab ablate SPEC --out {out}`.")


def load_posteriors(results) -> list[dict]:
    """The posterior draws of (variant - reference) of a results folder, labelled as its ``posteriors.png``.

    Reads ``bayes.json`` and ``posterior-samples.npz`` (no pickles), checked against the sha256
    that ``provenance.json`` records for them when it is there; returns one dict per compared
    (variant, metric), as ``plot_posterior_differences`` takes them: ``variant`` and ``reference``
    are the spec's labels ("w/o Att", "Ours") and ``metric`` the display name
    (``eval.metrics.LABELS``: "R-precision top-1"), with ``delta_samples`` and ``delta_ci95``;
    ``variant_name`` and ``metric_key`` ("wo_att", "top1") are there to select panels by.
    """
    import zipfile

    out = Path(results)
    if not out.is_dir():
        raise T2MLabError(f"{out} is not a folder; pass an ablation results folder (the spec's out).")
    bayes = read_json(out / "bayes.json", "ablation Bayesian comparisons")
    compared = [c for c in bayes.get("comparisons", []) if "error" not in c]
    if not compared:  # write_report keeps no npz then: its absence says nothing about the report's age
        raise T2MLabError(f"{out / 'bayes.json'} has no comparison with posterior draws; a grid needs two "
                          "variants with two or more replications or seeds to compare.")
    path = out / POSTERIOR_SAMPLES
    if not path.is_file():
        if not (out / "provenance.json").is_file():
            raise T2MLabError(f"{out} has no {POSTERIOR_SAMPLES} and no provenance.json: its report was stopped "
                              f"midway (or its cells changed since); rerun the report with `python -m t2mlab "
                              f"ablate SPEC --out {out}`.")
        raise T2MLabError(f"{out} has no {POSTERIOR_SAMPLES} (reports before 2026-12-17 kept only the summaries "
                          f"in bayes.json); rewrite the report from the stored cells with `python -m t2mlab "
                          f"ablate SPEC --out {out}`.")
    try:
        with np.load(path, allow_pickle=False) as npz:
            arrays = {k: np.asarray(npz[k], dtype=np.float64) for k in npz.files}
    except (OSError, ValueError, KeyError, zipfile.BadZipFile) as err:
        raise T2MLabError(f"{path} is not a readable npz of posterior draws ({err}); rewrite the report with "
                          f"`python -m t2mlab ablate SPEC --out {out}`.") from None
    labels = bayes.get("labels") or {}
    reference = bayes.get("reference", "full")
    posteriors = []
    for c in compared:
        key = f"{c['variant']}/{c['metric']}"
        if not _usable_draws(arrays.get(key)):
            raise T2MLabError(f"{path} lacks finite draws for {key}, which bayes.json compares; the two files "
                              f"are from different reports: rewrite it with `python -m t2mlab ablate SPEC --out "
                              f"{out}`.")
        posteriors.append({"variant": labels.get(c["variant"], c["variant"]), "metric": LABELS.get(c["metric"],
                           c["metric"]), "reference": labels.get(reference, reference),
                           "delta_samples": arrays[key], "delta_ci95": c.get("delta_ci95"),
                           "variant_name": c["variant"], "metric_key": c["metric"], "converged": converged(c)})
    _check_against_provenance(out, ("bayes.json", POSTERIOR_SAMPLES))
    return posteriors


def bayes_comparisons(records: list[dict], spec) -> list[dict]:
    """Each variant against the reference on each metric (``stats.compare_to_reference``).

    A pair that cannot be compared (identical values, one replication) gets an ``error``
    entry instead, so one degenerate metric never hides the others; so does a fit that kept no
    finite posterior draws (``_usable_draws``), which posterior-samples.npz could not hold.
    Every pair draws from its own generator ``default_rng([bayes.seed, variant index, metric index])``, so a result does
    not depend on which other pairs were fitted.
    """
    from t2mlab.eval.stats import SamplerSettings, compare_to_reference

    b = spec.bayes
    settings = SamplerSettings(n_walkers=b["n_walkers"], n_steps=b["n_steps"], burn_in=b["burn_in"],
                               max_saved_samples=1000)
    gt = {m: np.mean([r["value"] for r in records if r["variant"] == GT_NAME and r["metric"] == m])
          for m in METRICS if any(r["variant"] == GT_NAME and r["metric"] == m for r in records)}
    out = []
    for vi, v in enumerate(spec.variant_names):
        if v == spec.reference:
            continue
        for mi, m in enumerate(METRICS):
            pair = [r for r in records if r["variant"] in (v, spec.reference) and r["metric"] == m]
            if not any(r["variant"] == v for r in pair):
                continue
            kw = {"target": float(gt[m])} if DIRECTION[m] == 0 and m in gt else {"higher_is_better": DIRECTION[m] >= 0}
            try:
                comp = compare_to_reference(pair, m, reference=spec.reference, settings=settings,
                                            rng=np.random.default_rng([b["seed"], vi, mi]), **kw)[0].to_dict()
            except T2MLabError as err:
                comp = {"variant": v, "reference": spec.reference, "metric": m, "error": str(err)}
            if "error" not in comp and not _usable_draws(comp.get("delta_samples")):
                # never in bayes.json without its draws in posterior-samples.npz (load_posteriors)
                kept = comp.get("delta_samples")
                draws = np.asarray([] if kept is None else kept, dtype=np.float64).ravel()
                comp = {"variant": v, "reference": spec.reference, "metric": m,
                        "error": f"no posterior to report: the fit kept {draws.size} draws of the difference, "
                                 f"{int((~np.isfinite(draws)).sum())} of them not finite"}
            out.append(comp)
    return out


def _bayes_markdown(comps: list[dict], labels: dict) -> str:
    lines = ["| Variant | Metric | Δ mean (variant − ref) | 95% credible interval | P(worse) | model "
             "| acceptance | max τ | min ESS | notes |",
             "|---|---|:---:|:---:|:---:|---|:---:|:---:|:---:|---|"]
    for c in comps:
        label = md_escape(labels.get(c["variant"], c["variant"]))
        if "error" in c:
            lines.append(f"| {label} | {LABELS[c['metric']]} | - | - | - | - | - | - | - | {md_escape(c['error'])} |")
            continue
        d = c["diagnostics"]
        taus = [t for t in d["autocorr_time"].values() if t is not None]
        ess = [e for e in d["ess"].values() if e is not None]
        lo, hi = c["delta_ci95"]
        notes = md_escape("; ".join(d.get("warnings", [])) or "ok")
        flag = "⚠ " if not converged(c) else ""
        ess_text = f"{min(ess) if ess else float('nan'):.0f}" + (" (unreliable)" if flag else "")
        lines.append(f"| {label} | {LABELS[c['metric']]} | {flag}{c['delta_mean']:+.4f} | {flag}[{lo:+.4f}, {hi:+.4f}] "
                     f"| {flag}{c['p_worse']:.3f} | {c['model'].split(':')[0]} | {d['acceptance_fraction']:.2f} "
                     f"| {max(taus) if taus else float('nan'):.1f} | {ess_text} | {notes} |")
    return "\n".join(lines) + "\n"


def convergence_warning(comps: list[dict]) -> str | None:
    """One sentence for the report, the figure's reader and the command line when chains are too short."""
    short = [c for c in comps if "error" not in c and not converged(c)]
    if not short:
        return None
    n_steps = (short[0].get("diagnostics") or {}).get("n_steps")
    return (f"{len(short)} of {sum('error' not in c for c in comps)} Bayesian comparisons did not converge (chains "
            f"of {n_steps} steps, shorter than 50 autocorrelation times after burn-in), so their credible intervals, "
            "P(worse) and ESS (marked ⚠) are unreliable; raise [bayes] n_steps several times over (table4.toml uses "
            "12000) and rerun the same command: only the report is redone")


# ----------------------------------------------------------------------------- length plots
def text2length_entries(cfg, run_dir, data, n_captions: int, run: str) -> list[dict]:
    """text2length's p(length | caption) for ``n_captions`` test captions (short to long) and overall.

    JSON-ready, so a cell stores it with its results (``"text2length"`` in the cell file) and the
    report's length plots never depend on what the cache still holds. Each entry: caption,
    probs (n_bins floats), empirical lengths (frames) of the test clips with the same caption --
    or, when fewer than 5 share it, of the 20 clips whose captions share the most words -- the
    clip's own length, and ``run`` (``variant-seedN``). The last entry is the mean distribution
    over every test caption against all test lengths. Empty when n_captions is 0 or there is no
    test split.
    """
    import torch

    from t2mlab.data.items import items_for
    from t2mlab.text.caption import encode_caption
    from t2mlab.text.vectors import WordVectors
    from t2mlab.train.length import load_length_estimator

    if n_captions <= 0:
        return []
    d = cfg.data
    items = items_for(Path(data), "test", d)
    if not items:
        return []
    vectors = WordVectors.load(run_dir, "vectors")
    est = load_length_estimator(cfg, run_dir, "cpu")
    caps = [it.captions[0] for it in items]
    enc = [encode_caption(c.tokens, vectors, max_text_len=cfg.text.max_text_len) for c in caps]
    with torch.inference_mode():
        logits = est(torch.from_numpy(np.stack([e[0] for e in enc])).float(),
                     torch.from_numpy(np.stack([e[1] for e in enc])).float(),
                     torch.tensor([e[2] for e in enc]))  # (N, n_bins)
        probs = torch.softmax(logits, dim=-1).double().numpy()
    lengths = np.array([it.length for it in items])
    words = [set(t.split("/")[0] for t in c.tokens) for c in caps]
    order = np.argsort(lengths, kind="stable")
    picks = order[np.linspace(0, len(order) - 1, min(n_captions, len(order))).round().astype(int)]
    out = []
    for i in dict.fromkeys(int(p) for p in picks):
        same = [j for j, c in enumerate(caps) if c.text == caps[i].text]
        how = "clips with this caption"
        if len(same) < 5:
            sim = [len(words[i] & w) / max(1, len(words[i] | w)) for w in words]
            same = list(np.argsort(-np.array(sim), kind="stable")[:20])
            how = (f"the {len(same)} test clips with the most similar captions" if len(same) < len(caps) else
                   f"all {len(caps)} test clips (too few to pick similar captions from)")
        out.append({"caption": caps[i].text, "probs": probs[i].tolist(), "empirical": lengths[same].tolist(),
                    "own_length": int(lengths[i]), "empirical_is": how, "run": run})
    out.append({"caption": "all test captions (mean prediction)", "probs": probs.mean(axis=0).tolist(),
                "empirical": lengths.tolist(), "own_length": None, "empirical_is": "all test clips", "run": run})
    return out


def _reference_first(plan):
    """Cells with a length estimator, the reference variant's first, each in seed order."""
    order = sorted(plan.cells.items(), key=lambda kv: (kv[0][0] != plan.spec.reference, kv[0][1]))
    return [(v, s, info) for (v, s), info in order if info["cfg"].generate.length_estimator]


def length_distributions(plan, n_captions: int) -> tuple[list[dict], str | None]:
    """The entries of ``text2length_entries`` for the report's plots, and where they came from.

    From the stored results when they hold them: the first cell (reference variant first, then
    seed order) whose file has ``text2length`` for ``n_captions`` captions -- ``"cell file"``.
    Cells written before t2mlab stored them (or with another ``length_captions``) fall back to
    computing them from the first such cell whose run folder still has its length estimator --
    ``"run folder"`` -- which depends on what the cache holds. ``([], None)`` if neither exists.
    """
    if n_captions <= 0:
        return [], None
    cells = _reference_first(plan)
    for _, _, info in cells:
        stored = read_json(info["file"], "cell result").get("text2length") if info["file"].is_file() else None
        if stored and stored["n_captions"] == n_captions:
            return stored["entries"], "cell file"
    for variant, seed, info in cells:
        if (info["run_dir"] / "length" / "DONE").is_file():
            return text2length_entries(info["cfg"], info["run_dir"], plan.data, n_captions,
                                       f"{variant}-seed{seed}"), "run folder"
    return [], None


# ----------------------------------------------------------------------------- the report
VOUCHING = ("report.md", "provenance.json")  # written last; present only for a whole, current report


def retract_report(out) -> None:
    """Delete ``report.md`` and ``provenance.json``: done before the report is rewritten and before any
    cell of the folder changes, so a folder whose cells moved on never shows the old report as current
    (the other outputs stay until the next report replaces them)."""
    for name in VOUCHING:
        (Path(out) / name).unlink(missing_ok=True)


def write_report(plan, *, progress: bool = False) -> dict:
    """Write every output of a finished grid into ``plan.out``; returns paths and the Markdown table.

    ``report.md`` and ``provenance.json`` (with the sha256 of every other output) are deleted
    first and written last, so a report stopped midway is never taken for a whole one (the
    rerun rewrites it); figures of an earlier report that this one does not draw are removed.
    """
    from t2mlab.eval.stats import summarize
    from t2mlab.provenance import code_revision, file_sha256
    from t2mlab.viz.plots import plot_length_distribution, plot_metric_bars, plot_posterior_differences

    spec, out = plan.spec, Path(plan.out)
    out.mkdir(parents=True, exist_ok=True)
    retract_report(out)
    records, cell_prov = collect_records(plan)
    labels = {v.name: v.label for v in spec.variants}
    write_text(out / "records.jsonl", "".join(json.dumps(r, sort_keys=True) + "\n" for r in records))
    summary = summarize([{k: r[k] for k in ("variant", "seed", "replication", "metric", "value")} for r in records])
    write_json(out / "summary.json", summary)

    rows = table_rows(summary, spec.variant_names, labels)
    covers = covers_sentence(summary, spec.variant_names)
    caption = (f"{spec.name}: {spec.preset} preset on {plan.data.name}; best in bold (↑ highest, ↓ lowest, "
               f"→ closest to the real motions). {covers}")
    md = markdown_table(rows, caption)
    write_text(out / "table.md", md)
    write_text(out / "table.csv", csv_table(rows))
    write_text(out / "table.tex", latex_table(rows, caption, label=f"tab:{spec.name}"))

    comps = bayes_comparisons(records, spec)
    # the old draws go first: a report stopped before the new ones are saved never pairs them with new labels
    (out / POSTERIOR_SAMPLES).unlink(missing_ok=True)
    write_json(out / "bayes.json", {"reference": spec.reference, "settings": spec.bayes, "labels": labels,
                                    "comparisons": [{k: v for k, v in c.items() if k != "delta_samples"}
                                                    for c in comps]})
    has_samples = _write_posterior_samples(out / POSTERIOR_SAMPLES, comps)
    by_pair = {(c["variant"], c["metric"]): c for c in comps if "error" not in c}
    paper_rows, paper_md = paper_comparison(summary, spec.variant_names, labels, spec.reference, by_pair)
    # the paper's Table 4 is HumanML3D's; a grid on KIT-ML can compare directions with it, not numbers
    other_dataset = spec.base_config().data.dataset != "t2m"
    paper_note = ("The paper's ablation (Table 4) is on the HumanML3D test set only; this grid is on KIT-ML, so "
                  "set its changes beside the paper's for their direction and size, not as numbers to match (the "
                  "paper's KIT-ML results are its Table 3: real motions top-1 0.424, FID 0.031; T2M 0.361, FID "
                  "3.022).") if other_dataset else None
    write_json(out / "paper.json", {"rows": paper_rows, "note": "top-1 R-precision differences in points (x100)"
                                    + (f"; {paper_note}" if paper_note else "")})

    figures, dpi = [], spec.plots["dpi"]
    label_rows = [dict(r, variant=labels.get(r["variant"], "Real motions" if r["variant"] == GT_NAME else r["variant"]))
                  for r in summary]
    fig = plot_metric_bars(label_rows, metrics=list(METRICS), reference=labels[spec.reference])
    _save_figure(fig, out / "metrics.png", dpi)
    ref_label = labels[spec.reference]  # "Ours" for the paper's reference, the spec's label otherwise
    figures.append(("metrics.png", f"mean and 95% interval of every metric per variant (dashed: {ref_label})"))
    if has_samples:  # drawn from the saved files, so plot_posterior_differences(out) redraws this very figure
        _save_figure(plot_posterior_differences(load_posteriors(out)), out / "posteriors.png", dpi)
        figures.append(("posteriors.png", f"posterior densities of (variant − {ref_label}), 95% credible intervals "
                                          "shaded"))
    lengths, lengths_from = length_distributions(plan, spec.plots["length_captions"])
    from t2mlab.data.humanml3d import HumanML3DFolder

    fps = HumanML3DFolder(plan.data).fps  # seconds on the plot: KIT-ML runs at 12.5 fps, HumanML3D at 20
    length_info = []
    for i, entry in enumerate(lengths):
        name = "length_all.png" if entry["own_length"] is None else f"length_{i}.png"
        fig = plot_length_distribution(np.asarray(entry["probs"]), np.asarray(entry["empirical"]),
                                       caption=entry["caption"],
                                       unit_length=plan.cells[next(iter(plan.cells))]["cfg"].data.unit_length,
                                       fps=fps)
        _save_figure(fig, out / name, dpi)
        own = "" if entry["own_length"] is None else f" (its clip: {entry['own_length']} frames)"
        figures.append((name, f"text2length for {entry['caption']!r}{own} vs {entry['empirical_is']}"))
        length_info.append({"file": name, "caption": entry["caption"], "own_length": entry["own_length"],
                            "empirical_is": entry["empirical_is"], "n_empirical": int(len(entry["empirical"])),
                            "run": entry["run"], "source": lengths_from})

    reported = {Path(info["file"]).name for info in plan.cells.values()}
    left_out = sorted(f.stem for f in (out / "cells").glob("*.json") if f.name not in reported)
    first = next(iter(cell_prov["cells"].values()))
    first_file = read_json(first["file"], "cell result")
    provenance = {
        "spec": spec.to_dict(), "spec_hash": spec.spec_hash(), "data": str(plan.data),
        "data_fingerprint": plan.fingerprint, "evaluator_checksum": first_file["provenance"]["evaluator_checksum"],
        # more than one only for cells stored before the runner refused to mix evaluators
        "evaluator_checksums": sorted({r["evaluator_checksum"] for r in records}),
        "evaluator": first_file["provenance"]["evaluator"], "code_revision_report": code_revision(),
        "code_revisions_cells": sorted({r["code_revision"] for r in records}), "work": str(Path(plan.work).resolve()),
        "out": str(Path(plan.out).resolve()),  # where this report is (the spec's out unless --out moved it)
        "real_rows_identical_across_cells": cell_prov["real_rows_identical"], "cells": cell_prov["cells"],
        # the fingerprints the cells were computed on (another CPU's copy of the embedded corpus: plan.foreign)
        "cells_data_fingerprints": sorted({r["data_fingerprint"] for r in records if r.get("data_fingerprint")}),
        "cells_from_another_cpu": dict(plan.foreign),
        "cells_not_reported": left_out,  # stored cells of variants or seeds the spec no longer lists
        "length_plots": length_info, "written": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    drawn = {name for name, _ in figures}
    for stale in [*out.glob("length_*.png"), out / "posteriors.png"]:  # an earlier report's, not redrawn
        if stale.name not in drawn:
            stale.unlink(missing_ok=True)
    provenance["outputs_sha256"] = {name: file_sha256(out / name) for name in
                                    ["records.jsonl", "summary.json", "table.md", "table.csv", "table.tex",
                                     "bayes.json", *([POSTERIOR_SAMPLES] if has_samples else []), "paper.json",
                                     *sorted(drawn)]}
    write_json(out / "provenance.json", provenance)

    n_cells = len(plan.cells)
    parts = [f"# Ablation {spec.name}", "", spec.description or "", "",
             f"- preset `{spec.preset}`, data `{plan.data}` (fingerprint `{plan.fingerprint[:12]}`)",
             f"- variants: {', '.join(f'{labels[v]} (`{v}`)' for v in spec.variant_names)}; training seeds "
             f"{list(spec.training_seeds)}; {spec.replications} evaluation replications per cell ({n_cells} cells)",
             (f"- evaluator `{provenance['evaluator_checksum'][:12]}` (one for every variant); code "
              f"{', '.join(provenance['code_revisions_cells'])}" if len(provenance["evaluator_checksums"]) == 1 else
              f"- **{len(provenance['evaluator_checksums'])} different evaluators** "
              f"({', '.join(f'`{c[:12]}`' for c in provenance['evaluator_checksums'])}) scored these cells, so "
              "their numbers are not comparable across evaluators (see records.jsonl's evaluator_checksum); code "
              f"{', '.join(provenance['code_revisions_cells'])}"),
             *([f"- the cells were computed on this corpus as another CPU generated it (data fingerprint "
                f"{', '.join(f'`{f[:12]}`' for f in sorted(set(plan.foreign.values())))}; this machine's copy: "
                f"`{plan.fingerprint[:12]}`, the same motions and captions rounded differently) and are reported "
                "as they were computed"] if plan.foreign else []),
             *([f"- not in this report: {len(left_out)} stored cells of variants or seeds the spec no longer "
                f"lists ({', '.join(left_out[:6])}{', ...' if len(left_out) > 6 else ''}; in `cells/`)"]
               if left_out else []), "",
             "## Table", "", md, "", "## The paper's numbers", "", *([paper_note, ""] if paper_note else []),
             paper_table(rows),
             f"## Drop in top-1 R-precision relative to {ref_label}: ours vs the paper", "",
             "Points of R-precision (×100); the credible interval is the Bayesian one of the difference, with "
             "its posterior mean (the paired model's estimate, which can differ from the raw difference of "
             "the means beside it).", "",
             paper_md, "",
             f"## Bayesian comparison with {labels[spec.reference]}", "",
             "Posterior of mean(variant) − mean(reference) per metric (emcee; model P, paired: the variant's "
             "and the reference's cells of one training seed and one replication index form a pair, with seed "
             "spreads τ and evaluation noise σ per row and their correlations ρ between the two rows, so what "
             "the pair shares cancels in the difference; unpaired cells: model A, a normal per variant, one "
             "training seed; model B, hierarchical, τ separated from σ). "
             "P(worse) follows each column's direction (Diversity: farther from the real motions). "
             "Diagnostics: mean acceptance fraction, the largest integrated autocorrelation time τ and the "
             "smallest effective sample size.", "",
             *([f"**Warning: {warning}.**", ""] if (warning := convergence_warning(comps)) else []),
             _bayes_markdown(comps, labels), "",
             "## Figures", ""]
    parts += [f"- `{name}`: {what}" for name, what in figures]
    parts += ["", f"![metrics](metrics.png)", ""]
    if any(n == "posteriors.png" for n, _ in figures):
        parts += ["![posteriors](posteriors.png)", ""]
    parts += [f"![{n}]({n})" for n, _ in figures if n.startswith("length_")]
    parts += ["", "## Cells", "", "| cell | config hash | length protocol | evaluation s |", "|---|---|---|---:|"]
    for name, c in cell_prov["cells"].items():
        secs = c.get("eval_seconds")
        parts.append(f"| {name} | `{c['config_hash']}` | {c['length_protocol']} | "
                     f"{'-' if secs is None else f'{secs:.0f}'} |")
    write_text(out / "report.md", "\n".join(parts) + "\n")
    return {"out": str(out), "table_markdown": md, "summary": summary, "comparisons": comps,
            "paper": paper_rows, "figures": [n for n, _ in figures], "records": len(records),
            "warning": convergence_warning(comps)}


__all__ = ["write_report", "retract_report", "collect_records", "bayes_comparisons", "length_distributions",
           "text2length_entries", "load_posteriors", "converged", "convergence_warning", "POSTERIOR_SAMPLES"]
