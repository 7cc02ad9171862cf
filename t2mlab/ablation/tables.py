"""Table 4 from tidy records: Markdown, CSV and LaTeX in the paper's layout, and the paper comparison.

Layout of the paper's Tables 2 and 4: one row per method (the real motions first), the
columns R-precision top 1/2/3, FID, MultiModal distance, Diversity and MultiModality, each
cell ``mean ± 95% half-width``; the best method per column in bold, "best" following the
column's arrow (up: highest, down: lowest, right arrow for Diversity: closest to the real
motions). The real-motions row is a reference, never bold, and has no MultiModality.

Every table says which variation its intervals cover (``stats.summarize``'s ``covers``:
evaluation replications of one trained model, training seeds, or both), since an interval
over replications alone says nothing about how a retrained model would score.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping, Sequence

from t2mlab.ablation.registry import PAPER_TABLE2, PAPER_TABLE4, paper_value
from t2mlab.errors import T2MLabError
from t2mlab.eval.metrics import DIRECTION, GT_NAME, METRICS

COLUMNS = {"top1": "Top 1", "top2": "Top 2", "top3": "Top 3", "fid": "FID", "mm_dist": "MultiModal Dist",
           "diversity": "Diversity", "multimodality": "MultiModality"}
ARROWS = {1: "↑", -1: "↓", 0: "→"}
LATEX_ARROWS = {1: r"$\uparrow$", -1: r"$\downarrow$", 0: r"$\rightarrow$"}
GT_LABEL = "Real motions"


def _cells(summary: Sequence[Mapping]) -> dict:
    return {(r["variant"], r["metric"]): r for r in summary}


def best_variants(summary: Sequence[Mapping], variants: Sequence[str]) -> dict[str, set[str]]:
    """{metric: the variants with the best mean} (ties all win; the real motions never compete).

    Diversity's best is the mean closest to the real motions' (no real row: nobody is bold).
    """
    cells = _cells(summary)
    out = {}
    for metric in METRICS:
        means = {v: cells[(v, metric)]["mean"] for v in variants if (v, metric) in cells}
        if not means:
            continue
        d = DIRECTION[metric]
        if d == 0:
            if (GT_NAME, metric) not in cells:
                out[metric] = set()
                continue
            target = cells[(GT_NAME, metric)]["mean"]
            score = {v: -abs(m - target) for v, m in means.items()}
        else:
            score = {v: d * m for v, m in means.items()}
        top = max(score.values())
        out[metric] = {v for v, s in score.items() if math.isclose(s, top, rel_tol=0, abs_tol=1e-12)}
    return out


def _fmt(x: float, digits: int = 3) -> str:
    return f"{x:.{digits}f}"


_FORMULAS = {"official": "1.96·std/√n (population std, as the official code)",
             "student-t": "t·s/√n (Student-t with n−1 degrees of freedom, sample std s)"}


def covers_sentence(summary: Sequence[Mapping], variants: Sequence[str]) -> str:
    """One sentence saying what the intervals cover and how they are computed, from ``summarize``'s rows."""
    rows = [r for r in summary if r["variant"] in variants]
    if not rows:
        raise T2MLabError("the summary has no rows for the table's variants; run the grid first.")

    def what(kind: str, rows: list) -> str:
        seeds = ", ".join(map(str, sorted({r["n_seeds"] for r in rows})))
        reps = ", ".join(map(str, sorted({r["n_records"] // max(1, r["n_seeds"]) for r in rows})))
        return {"evaluation replications": f"the evaluation replications of one trained model per variant "
                                           f"({reps} replications)",
                "training seeds": f"the training seeds ({seeds} seeds, one replication each)",
                "both": f"the training seeds and their replications (the spread of {seeds} per-seed means of "
                        f"{reps} replications each)"}.get(kind, kind)

    groups: dict = {}  # (interval, covers) -> rows, in first-seen order
    for r in rows:
        groups.setdefault((r.get("interval", "official"), r["covers"]), []).append(r)
    parts = [f"{_FORMULAS.get(interval, interval)} over {what(kind, group)}"
             for (interval, kind), group in groups.items()]
    sentence = "± is the 95% interval " + "; and ".join(parts) + "."
    if any(interval == "student-t" for interval, _ in groups):
        sentence += (" The paper's 1.96·std/√n (population std) is for the replications of one trained model; "
                     "across a few training seeds it would be too narrow.")
    real = [r for r in summary if r["variant"] == GT_NAME]
    if real and {r["covers"] for r in real} != {kind for _, kind in groups}:
        # real motions need no training: their row comes from one cell's evaluation replications
        n = sorted({r["n_records"] for r in real})
        if n == [1]:
            sentence += (" The real-motions row comes from one evaluation replication of one cell, so it has "
                         "no ± (real motions do not depend on a training seed).")
        else:
            sentence += (f" The real-motions row's ± is {_FORMULAS['official']} over the "
                         f"{', '.join(map(str, n))} evaluation replications of one cell (real motions do not "
                         "depend on a training seed).")
    return sentence


def table_rows(summary: Sequence[Mapping], variants: Sequence[str], labels: Mapping[str, str],
               *, with_real: bool = True) -> list[dict]:
    """Rows of the table: {"variant", "label", "cells": {metric: (mean, ci or None) or None}, "bold": set}."""
    cells = _cells(summary)
    best = best_variants(summary, variants)
    order = ([GT_NAME] if with_real and any(k[0] == GT_NAME for k in cells) else []) + list(variants)
    rows = []
    for v in order:
        row = {"variant": v, "label": GT_LABEL if v == GT_NAME else labels.get(v, v), "cells": {}, "bold": set()}
        for m in METRICS:
            c = cells.get((v, m))
            row["cells"][m] = None if c is None else (c["mean"], c["ci95"])
            if v in best.get(m, set()):
                row["bold"].add(m)
        rows.append(row)
    return rows


def md_escape(text: str) -> str:
    """Text for a Markdown table cell: a ``|`` of a label would start another column."""
    return str(text).replace("\\", "\\\\").replace("|", "\\|")


def markdown_table(rows: Sequence[dict], caption: str | None = None) -> str:
    """The table as GitHub Markdown: ``**0.455** ± 0.003`` for a best cell, ``-`` when absent."""
    head = ["Method"] + [f"{COLUMNS[m]} {ARROWS[DIRECTION[m]]}" for m in METRICS]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join(["---"] + [":---:"] * len(METRICS)) + "|"]
    for r in rows:
        out = [md_escape(r["label"])]
        for m in METRICS:
            c = r["cells"][m]
            if c is None:
                out.append("-")
                continue
            mean = _fmt(c[0])
            mean = f"**{mean}**" if m in r["bold"] else mean
            out.append(mean if c[1] is None else f"{mean} ± {_fmt(c[1])}")
        lines.append("| " + " | ".join(out) + " |")
    if caption:
        lines += ["", caption]
    return "\n".join(lines) + "\n"


def csv_table(rows: Sequence[dict]) -> str:
    """The table as CSV: method, then ``<metric>`` and ``<metric>_ci95`` columns, and ``best`` flags."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["variant", "method"] + [c for m in METRICS for c in (m, f"{m}_ci95")] + ["best"])
    for r in rows:
        vals = []
        for m in METRICS:
            c = r["cells"][m]
            vals += ["", ""] if c is None else [repr(float(c[0])), "" if c[1] is None else repr(float(c[1]))]
        w.writerow([r["variant"], r["label"]] + vals + [" ".join(m for m in METRICS if m in r["bold"])])
    return buf.getvalue()


_TEX_UNICODE = (("√n", r"$\sqrt{n}$"), ("↑", r"$\uparrow$"), ("↓", r"$\downarrow$"), ("→", r"$\rightarrow$"),
                 ("±", r"$\pm$"), ("·", r"$\cdot$"), ("−", "-"), ("×", r"$\times$"), ("Δ", r"$\Delta$"))
_TEX_SPECIAL = str.maketrans({"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "_": r"\_", "#": r"\#",
                              "$": r"\$", "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}",
                              "^": r"\textasciicircum{}"})


def _tex_greek(ch: str) -> str | None:
    """A Greek letter as LaTeX math (λ -> $\\lambda$), or None."""
    import unicodedata

    name = unicodedata.name(ch, "")
    if name.endswith("LETTER OMICRON"):  # LaTeX has no \omicron: it is the Latin letter
        return "o" if "SMALL" in name else "O"
    if name == "GREEK SMALL LETTER FINAL SIGMA":
        return r"$\varsigma$"
    for case, prefix in (("small", "GREEK SMALL LETTER "), ("capital", "GREEK CAPITAL LETTER ")):
        if name.startswith(prefix) and " " not in name[len(prefix):]:
            word = name[len(prefix):].lower().replace("lamda", "lambda")
            if case == "capital":  # LaTeX has capitals only where they differ from Latin letters
                word = word.capitalize()
                if word not in {"Gamma", "Delta", "Theta", "Lambda", "Xi", "Pi", "Sigma", "Upsilon", "Phi", "Psi",
                                "Omega"}:
                    return None
            return rf"${chr(92)}{word}$"
    return None


def _tex_escape(text: str) -> str:
    """LaTeX-safe text for pdflatex: special characters escaped in one pass, the report's symbols and
    Greek letters as math; other non-ASCII text (accented letters) is left as UTF-8, which LaTeX reads."""
    text = text.translate(_TEX_SPECIAL)
    for a, b in _TEX_UNICODE:
        text = text.replace(a, b)
    return "".join(_tex_greek(ch) or ch if ord(ch) > 127 else ch for ch in text)


def _tex_num(x: float) -> str:
    s = _fmt(x)
    return s[1:] if s.startswith("0.") else s  # the paper writes .003 for the half-width


def latex_table(rows: Sequence[dict], caption: str | None = None, label: str = "tab:ablation") -> str:
    """The table as a LaTeX ``table`` (booktabs), cells as ``$0.455^{\\pm.003}$`` like the paper."""
    cols = "l" + "c" * len(METRICS)
    out = [r"\begin{table}[t]", r"\centering", rf"\begin{{tabular}}{{{cols}}}", r"\toprule",
           r"Methods & \multicolumn{3}{c}{R Precision" + LATEX_ARROWS[1] + "} & "
           + " & ".join(f"{COLUMNS[m]}{LATEX_ARROWS[DIRECTION[m]]}" for m in METRICS[3:]) + r" \\",
           r"\cmidrule(lr){2-4}",
           " & " + " & ".join(COLUMNS[m] for m in METRICS[:3]) + " & " * (len(METRICS) - 3) + r" \\",
           r"\midrule"]
    for r in rows:
        cells = []
        for m in METRICS:
            c = r["cells"][m]
            if c is None:
                cells.append("-")
                continue
            mean = _fmt(c[0])
            mean = rf"\mathbf{{{mean}}}" if m in r["bold"] else mean
            cells.append(f"${mean}$" if c[1] is None else f"${mean}^{{\\pm{_tex_num(c[1])}}}$")
        out.append(_tex_escape(r["label"]) + " & " + " & ".join(cells) + r" \\")
        if r["variant"] == GT_NAME:
            out.append(r"\midrule")
    out += [r"\bottomrule", r"\end{tabular}"]
    if caption:
        out.append(rf"\caption{{{_tex_escape(caption)}}}")
    out += [rf"\label{{{label}}}", r"\end{table}"]
    return "\n".join(out) + "\n"


def paper_table(rows: Sequence[dict]) -> str:
    """The paper's numbers for the same rows and columns (Table 4, completed from Table 2), Markdown."""
    paper_rows = []
    for r in rows:
        cells = {m: paper_value(r["variant"], m) for m in METRICS}
        if any(c is not None for c in cells.values()):
            paper_rows.append({"variant": r["variant"], "label": r["label"], "cells": cells, "bold": set()})
    if not paper_rows:
        return ""
    return markdown_table(paper_rows, "Paper: Guo et al. 2022, HumanML3D test set, Table 4 (R-precision, FID of "
                                      "the ablations) and Table 2 (all columns of Ours, Ours w/ real length and "
                                      "the real motions).")


def converged(comp: Mapping) -> bool:
    """Whether a Bayesian comparison's chain passed emcee's rule of thumb (after burn-in, > 50
    autocorrelation times): its ``converged`` flag (``report.load_posteriors``) or its
    ``diagnostics["short_chain"]`` (``bayes.json``); an error entry or an older bayes.json without
    the flag counts as converged."""
    if "converged" in comp:
        return bool(comp["converged"])
    return not bool((comp.get("diagnostics") or {}).get("short_chain", False))


def paper_comparison(summary: Sequence[Mapping], variants: Sequence[str], labels: Mapping[str, str],
                     reference: str = "full", comparisons: Mapping | None = None) -> tuple[list[dict], str]:
    """The drop in top-1 R-precision relative to ``reference``, ours beside the paper's.

    Returns (rows, Markdown). Each row: variant, label, ours (top-1 mean), ours_delta (variant
    minus reference, points of R-precision x 100), ours_relative (% of the reference),
    ours_ci (the Bayesian 95% credible interval of the difference when ``comparisons`` has
    it, else None) with ours_ci_mean (that posterior's mean, which the pairing and the seed
    model may pull away from ours_delta) and ours_ci_converged (False: marked ⚠), paper,
    paper_delta, paper_relative (None for a variant the paper lacks).
    """
    cells = _cells(summary)
    if (reference, "top1") not in cells:
        raise T2MLabError(f"no top-1 R-precision for the reference {reference!r}; run its cells first.")
    ref = cells[(reference, "top1")]["mean"]
    paper_ref = paper_value(reference, "top1")
    rows = []
    for v in variants:
        if v == reference or (v, "top1") not in cells:
            continue
        ours = cells[(v, "top1")]["mean"]
        p = paper_value(v, "top1")
        comp = (comparisons or {}).get((v, "top1"))
        ci = None if not comp or "delta_ci95" not in comp else [100 * x for x in comp["delta_ci95"]]
        row = {"variant": v, "label": labels.get(v, v), "ours": ours, "ours_delta": 100 * (ours - ref),
               "ours_relative": 100 * (ours - ref) / ref if ref else None, "ours_ci": ci,
               # the posterior's own mean (shrunk towards the pair's common effects) and whether its chain converged
               "ours_ci_mean": None if ci is None or comp.get("delta_mean") is None else 100 * comp["delta_mean"],
               "ours_ci_converged": None if ci is None else converged(comp),
               "paper": None if p is None else p[0],
               "paper_delta": None if p is None or paper_ref is None else 100 * (p[0] - paper_ref[0]),
               "paper_relative": None if p is None or paper_ref is None else 100 * (p[0] - paper_ref[0]) / paper_ref[0]}
        rows.append(row)

    def f(x, unit=""):
        return "-" if x is None else f"{x:+.1f}{unit}"

    lines = [f"| Variant | top-1 (ours) | Δ top-1 vs {md_escape(labels.get(reference, reference))}, points (ours) "
             "| 95% CrI | relative (ours) "
             "| top-1 (paper) | Δ top-1, points (paper) | relative (paper) |",
             "|---|:---:|:---:|:---:|:---:|:---:|:---:|:---:|"]
    for r in rows:
        ci = "-" if r["ours_ci"] is None else f"[{r['ours_ci'][0]:+.1f}, {r['ours_ci'][1]:+.1f}]"
        if r["ours_ci"] is not None and r.get("ours_ci_mean") is not None:
            ci += f" (mean {r['ours_ci_mean']:+.1f})"
        if r.get("ours_ci_converged") is False:
            ci = "⚠ " + ci  # its chain did not converge (report.md's Bayesian section says why)
        paper = "-" if r["paper"] is None else f"{r['paper']:.3f}"
        lines.append(f"| {md_escape(r['label'])} | {r['ours']:.3f} | {f(r['ours_delta'])} | {ci} "
                     f"| {f(r['ours_relative'], '%')} "
                     f"| {paper} | {f(r['paper_delta'])} | {f(r['paper_relative'], '%')} |")
    return rows, "\n".join(lines) + "\n"


__all__ = ["best_variants", "converged", "covers_sentence", "table_rows", "markdown_table", "csv_table", "latex_table",
           "paper_table", "paper_comparison", "md_escape", "COLUMNS", "GT_LABEL", "PAPER_TABLE2", "PAPER_TABLE4"]
