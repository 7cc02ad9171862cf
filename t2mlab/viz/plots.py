"""The matplotlib figures the notebooks and the ablation report need.

Every function returns a ``matplotlib.figure.Figure`` built without ``pyplot`` (no global
state, works under the Agg backend, shows inline in Jupyter, saves with ``fig.savefig``):

* ``plot_length_distribution``: text2length's predicted distribution for a caption (Sec. 3.2
  of the paper; the official estimator has 50 classes, class k = k snippets = 4k frames)
  against the empirical lengths of clips with that caption / of the dataset;
* ``plot_length_histogram``: the dataset's motion-length histogram (frames and seconds);
* ``plot_word_attention``: the generator's word attention (Sec. 3.3; official shape
  (B, L_text, T)) as a words x time heatmap;
* ``plot_loss_curves``: training losses from a run's CSV (any numeric columns; one panel
  per ``stage`` when there is such a column);
* ``plot_metric_bars``: a metric table (``t2mlab.eval.stats.summarize`` rows: variant,
  metric, mean, ci95) as bars with 95% intervals, one panel per metric (Table 4);
* ``plot_posterior_differences``: emcee posterior densities of ablation differences
  (variant minus reference), with their 95% credible intervals and zero marked.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from t2mlab.errors import T2MLabError

UNIT_LENGTH = 4  # frames per snippet code = per text2length class (official unit_length)


_IPYTHON_READY = False


def _new_figure(**kwargs: Any) -> Figure:
    """A pyplot-free Figure that also shows as a PNG when it is a notebook cell's result.

    IPython only knows how to draw Figures once pyplot's inline backend is set up; without
    pyplot a returned Figure would print as text, so its PNG formatter is registered here.
    """
    global _IPYTHON_READY
    if not _IPYTHON_READY:
        try:
            from IPython import get_ipython
            from IPython.core.pylabtools import select_figure_formats

            shell = get_ipython()
            if shell is not None and hasattr(shell, "display_formatter"):
                select_figure_formats(shell, {"png"})
        except Exception:  # not in IPython, or an IPython without pylabtools: nothing to register
            pass
        _IPYTHON_READY = True
    return Figure(**kwargs)


def _array(x: Any, name: str, ndim: int | None = None) -> np.ndarray:
    if hasattr(x, "detach"):
        x = x.detach().cpu().numpy()
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        raise T2MLabError(f"{name} must be numeric; got {type(x).__name__}.") from None
    if ndim is not None and a.ndim != ndim:
        raise T2MLabError(f"{name} must be a {ndim}-d array; got shape {a.shape}.")
    if a.size == 0:
        raise T2MLabError(f"{name} is empty; pass at least one value.")
    if not np.isfinite(a).all():
        raise T2MLabError(f"{name} contains NaN or inf; pass finite values.")
    return a


def _panels(n: int, max_cols: int = 3, size: tuple[float, float] = (4.2, 3.2)) -> tuple[Figure, list]:
    cols = min(n, max_cols)
    rows = math.ceil(n / cols)
    fig = _new_figure(figsize=(size[0] * cols, size[1] * rows), layout="constrained")
    axes = [fig.add_subplot(rows, cols, i + 1) for i in range(n)]
    return fig, axes


def plot_length_distribution(
    probs: Any,
    empirical_lengths: Any = None,
    *,
    caption: str | None = None,
    unit_length: int = UNIT_LENGTH,
    fps: float = 20.0,
) -> Figure:
    """text2length's p(length | caption) as bars, the empirical lengths as a step histogram.

    ``probs`` is the softmax over the classes (class k = k * unit_length frames; logits are
    softmaxed here if they do not sum to 1); ``empirical_lengths`` are frame counts, binned
    into the same classes (``length // unit_length``) and shown as a probability per class.

    Shapes: probs (K,) with K = 50 officially; empirical_lengths (N,)
    """
    p = _array(probs, "probs", ndim=1)
    if p.min() < 0 or abs(p.sum() - 1.0) > 1e-3:
        p = np.exp(p - p.max())
        p /= p.sum()  # logits -> probabilities
    K = len(p)
    frames = np.arange(K) * unit_length  # (K,) class k = k snippets
    fig = _new_figure(figsize=(7.0, 3.4), layout="constrained")
    ax = fig.add_subplot(1, 1, 1)
    ax.bar(frames, p, width=unit_length * 0.9, align="edge", color="#4c72b0", alpha=0.8, label="text2length p(length | text)")
    if empirical_lengths is not None:
        lengths = _array(empirical_lengths, "empirical_lengths", ndim=1)
        cls = np.clip(lengths // unit_length, 0, K - 1).astype(int)
        emp = np.bincount(cls, minlength=K) / len(cls)  # (K,) probability per class
        ax.step(np.append(frames, K * unit_length), np.append(emp, emp[-1]), where="post", color="#dd8452", lw=2, label=f"empirical (n={len(lengths)})")
    mean = float((p * (frames + unit_length / 2)).sum())
    ax.axvline(mean, color="#4c72b0", ls="--", lw=1, label=f"predicted mean {mean:.0f} frames ({mean / fps:.1f} s)")
    ax.set_xlabel(f"motion length (frames; class = {unit_length} frames)")
    ax.set_ylabel("probability")
    ax.set_xlim(0, K * unit_length)
    ax.set_title(f"length distribution: {caption!r}" if caption else "length distribution")
    ax.legend(fontsize=8)
    return fig


def plot_length_histogram(lengths: Any, *, unit_length: int = UNIT_LENGTH, max_length: int = 200, fps: float = 20.0, title: str | None = None) -> Figure:
    """Histogram of motion lengths (frames) in bins of ``unit_length``, with a seconds axis.

    Shapes: lengths (N,)
    """
    lengths = _array(lengths, "lengths", ndim=1)
    top = max(max_length, int(math.ceil((lengths.max() + 1) / unit_length)) * unit_length)  # last bin holds the longest
    bins = np.arange(0, top + 1, unit_length)  # edges 0, 4, ..., top
    fig = _new_figure(figsize=(7.0, 3.2), layout="constrained")
    ax = fig.add_subplot(1, 1, 1)
    ax.hist(lengths, bins=bins, color="#55a868", edgecolor="white", linewidth=0.3)
    ax.set_xlabel("motion length (frames)")
    ax.set_ylabel("clips")
    sec = ax.secondary_xaxis("top", functions=(lambda f: f / fps, lambda s: s * fps))
    sec.set_xlabel("seconds")
    ax.set_title(title or f"{len(lengths)} motions, median {np.median(lengths):.0f} frames")
    return fig


def plot_word_attention(weights: Any, words: Sequence[str], *, caption: str | None = None, time_unit: str = "snippet", unit_length: int = UNIT_LENGTH) -> Figure:
    """Words x time heatmap of the generator's attention weights (each column sums to ~1).

    ``weights`` is (L, T) (one caption of the official (B, L, T)); pass ``weights.T`` if you
    have (T, L). ``time_unit="snippet"`` labels the x axis in snippets (4 frames each).

    Shapes: weights (L, T), words (L,)
    """
    w = _array(weights, "weights", ndim=2)
    words = [str(x) for x in words]
    if w.shape[0] != len(words):
        hint = " (it looks transposed: pass weights.T)" if w.shape[1] == len(words) else ""
        raise T2MLabError(f"weights has {w.shape[0]} rows but there are {len(words)} words{hint}; pass (L, T) weights for L words.")
    L, T = w.shape
    fig = _new_figure(figsize=(max(5.0, min(14.0, 0.18 * T + 2.5)), max(2.5, 0.32 * L + 1.2)), layout="constrained")
    ax = fig.add_subplot(1, 1, 1)
    im = ax.imshow(w, aspect="auto", cmap="viridis", interpolation="nearest", vmin=0.0)
    ax.set_yticks(range(L), words)
    ax.set_xlabel(f"time ({time_unit}s" + (f", {unit_length} frames each)" if time_unit == "snippet" else ")"))
    ax.set_ylabel("word")
    fig.colorbar(im, ax=ax, label="attention weight")
    if caption:
        ax.set_title(caption)
    return fig


def _read_csv(source: Any, what: str = "loss CSV", hint: str = "pass RUN/<stage>/losses.csv") -> tuple[list[str], list[dict]]:
    if isinstance(source, (str, os.PathLike)):
        path = Path(source)
        if path.is_dir():
            raise T2MLabError(f"{what} {path} is a folder, not a CSV file; {hint}.")
        if not path.is_file():
            raise T2MLabError(f"{what} {path} does not exist; check the run folder.")
        try:
            with open(path, newline="", encoding="utf-8") as f:
                reader = csv.DictReader(f)
                rows = list(reader)
                return list(reader.fieldnames or []), rows
        except UnicodeDecodeError:
            raise T2MLabError(f"{what} {path} is not UTF-8 text (a binary file?); {hint}.") from None
    if isinstance(source, Mapping):  # columns: name -> values
        names = list(source)
        n = len(next(iter(source.values()))) if names else 0
        return names, [{k: source[k][i] for k in names} for i in range(n)]
    try:
        rows = [dict(r) for r in source]
    except (TypeError, ValueError):
        raise T2MLabError(f"{what.split()[0]} data must be a CSV path, rows (dicts) or a dict of columns, got "
                          f"{type(source).__name__}; {hint}.") from None
    return (list(rows[0]) if rows else []), rows


def _to_float(v: Any) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def plot_loss_curves(source: Any, *, x: str | None = None, columns: Sequence[str] | None = None, group: str = "stage", logy: bool = False) -> Figure:
    """Training curves from a run's CSV: every numeric column against the step column.

    ``source`` is a CSV path, a list of row dicts, or a dict of columns. ``x`` defaults to
    the first of step / iteration / iter / epoch present (else the row number); every other
    column that holds numbers is a curve (or only ``columns``). With a ``group`` column
    (default "stage"), each group gets its own panel. Blank cells are skipped. A stage
    folder (``RUN/<stage>``, holding ``losses.csv``) stands for its ``losses.csv``; a run
    folder is an error naming its stages' CSVs.
    """
    if isinstance(source, (str, os.PathLike)) and Path(source).is_dir():
        folder = Path(source)
        if (folder / "losses.csv").is_file():
            source = folder / "losses.csv"
        else:
            found = sorted(str(p) for p in folder.glob("*/losses.csv"))
            which = f" ({', '.join(found)})" if found else ""
            raise T2MLabError(f"loss CSV {folder} is a folder, not a CSV file; pass RUN/<stage>/losses.csv{which}.")
    names, rows = _read_csv(source)
    if not rows:
        raise T2MLabError("the loss table has no rows; train for at least one logging step first.")
    if x is None:
        x = next((c for c in ("step", "iteration", "iter", "epoch", "global_step") if c in names), None)
    elif x not in names:
        raise T2MLabError(f"column {x!r} is not in the loss table; use one of {', '.join(names)}.")
    groups = [None]
    if group in names:
        groups = list(dict.fromkeys(str(r[group]) for r in rows))
    candidates = [c for c in names if c not in (x, group)] if columns is None else list(columns)
    for c in candidates:
        if c not in names:
            raise T2MLabError(f"column {c!r} is not in the loss table; use one of {', '.join(names)}.")
    numeric = [c for c in candidates if any(math.isfinite(_to_float(r.get(c))) for r in rows)]
    if not numeric:
        raise T2MLabError(f"no numeric columns to plot among {', '.join(candidates)}; check the CSV.")
    fig, axes = _panels(len(groups))
    for ax, g in zip(axes, groups):
        sub = rows if g is None else [r for r in rows if str(r[group]) == g]
        xs_all = np.array([_to_float(r[x]) for r in sub]) if x else np.arange(len(sub), dtype=float)
        for c in numeric:
            ys = np.array([_to_float(r.get(c)) for r in sub])
            keep = np.isfinite(ys) & np.isfinite(xs_all)
            if logy:
                keep &= ys > 0
            if keep.any():
                ax.plot(xs_all[keep], ys[keep], label=c, lw=1.2)
        if logy:
            ax.set_yscale("log")
        ax.set_xlabel(x or "row")
        ax.set_ylabel("value")
        ax.set_title(f"{group} {g}" if g is not None else "training curves")
        if ax.lines:
            ax.legend(fontsize=7)
    return fig


def _long_rows(wide: list[dict]) -> list[dict]:
    """Rows of the wide table an ablation writes (``table.csv``: variant, method, ``<metric>``,
    ``<metric>_ci95`` ...) as summarize-style rows (variant, metric, mean, ci95); the method
    (label) names the variant. Rows without such columns are returned unchanged."""
    keys = list(wide[0])
    metrics = [k[: -len("_ci95")] for k in keys if k.endswith("_ci95") and k[: -len("_ci95")] in keys]
    if not metrics:
        return wide
    out = []
    for r in wide:
        name = r.get("method") or r.get("variant")
        for m in metrics:
            if r.get(m) not in (None, ""):
                out.append({"variant": name, "metric": m, "mean": r[m], "ci95": r.get(f"{m}_ci95") or None})
    return out


def plot_metric_bars(table: Any, *, metrics: Sequence[str] | None = None, variants: Sequence[str] | None = None, reference: str | None = "full") -> Figure:
    """Bars of each variant's mean with its 95% interval, one panel per metric (Table 4).

    ``table`` is rows with keys variant, metric, mean and ci95 (or ci: the half-width; None
    means no interval), as ``t2mlab.eval.stats.summarize`` returns (an ablation's
    ``summary.json``), or a CSV path of them, or an ablation's wide ``table.csv``.
    The ``reference`` variant's mean is drawn as a dashed line across its panel.
    """
    _, rows = _read_csv(table, "metric CSV", "pass the CSV of summarize rows (variant, metric, mean, ci95), or "
                        "summarize(records)")
    if rows and "metric" not in rows[0]:
        wide = rows
        rows = _long_rows(wide)  # an ablation's table.csv: one row per variant, <metric> and <metric>_ci95
        # its rows are named by label ("Ours"): the reference may be given by variant name ("full")
        reference = next((r.get("method") for r in wide if r.get("variant") == reference and r.get("method")),
                         reference)
    if not rows:
        raise T2MLabError("the metric table is empty; run the evaluation or pass summarize(records).")
    for key in ("variant", "metric", "mean"):
        if key not in rows[0]:
            raise T2MLabError(f"metric rows need the key {key!r} (variant, metric, mean, ci95); got {', '.join(rows[0])}.")
    metrics = list(dict.fromkeys(r["metric"] for r in rows)) if metrics is None else list(metrics)
    variants = list(dict.fromkeys(r["variant"] for r in rows)) if variants is None else list(variants)
    fig, axes = _panels(len(metrics), max_cols=3, size=(max(3.2, 0.55 * len(variants) + 1.6), 3.2))
    colours = [f"C{i % 10}" for i in range(len(variants))]
    for ax, metric in zip(axes, metrics):
        cells = {r["variant"]: r for r in rows if r["metric"] == metric}
        means = np.array([_to_float(cells[v]["mean"]) if v in cells else math.nan for v in variants])
        cis = np.array([_to_float(cells[v].get("ci95", cells[v].get("ci"))) if v in cells else math.nan for v in variants])
        pos = np.arange(len(variants))
        ax.bar(pos, np.nan_to_num(means), color=colours, yerr=np.where(np.isfinite(cis), cis, 0.0), capsize=3, error_kw={"lw": 1})
        if reference in cells:
            ax.axhline(_to_float(cells[reference]["mean"]), color="k", ls="--", lw=0.8)
        ax.set_xticks(pos, variants, rotation=30, ha="right", fontsize=8)
        ax.set_title(metric)
        finite = means[np.isfinite(means)]
        if finite.size and finite.min() > 0:  # zoom on the differences, as the paper's table reads
            lo = float(np.nanmin(means - np.nan_to_num(cis)))
            hi = float(np.nanmax(means + np.nan_to_num(cis)))
            pad = 0.15 * (hi - lo) if hi > lo else 0.1 * abs(hi) + 1e-9
            ax.set_ylim(max(0.0, lo - pad), hi + pad)
    fig.suptitle("mean and 95% interval per variant")
    return fig


def _hdi_free_interval(samples: np.ndarray, mass: float) -> tuple[float, float]:
    lo = (1.0 - mass) / 2.0
    return float(np.quantile(samples, lo)), float(np.quantile(samples, 1.0 - lo))


PEAK_RATIO = 10.0  # posterior panels whose curves' peaks differ more than this draw each to its own peak


def plot_posterior_differences(posteriors: Any, *, metric: str | None = None, reference: str = "full", mass: float = 0.95) -> Figure:
    """Posterior densities of (variant - reference) for each ablation variant.

    ``posteriors`` is ``{variant: samples}`` (1-d arrays of posterior draws of the
    difference), a list of ``t2mlab.eval.stats.Comparison`` objects / their ``to_dict()``
    (using ``delta_samples``; one panel per metric), or an ablation results folder (its
    ``bayes.json`` and ``posterior-samples.npz``: the report's ``posteriors.png`` again). Each curve is a Gaussian KDE with its
    central ``mass`` credible interval shaded; zero (no difference) is a vertical line. In a panel
    whose curves' peaks differ more than ``PEAK_RATIO`` times (one sharp posterior beside wide
    ones), each curve is scaled to its own peak, and the axis label says so. A comparison whose
    chain did not converge (``converged`` False, or ``diagnostics["short_chain"]``) is drawn
    dashed, "NOT CONVERGED" in its legend and its panel's title in red.
    """
    from scipy.stats import gaussian_kde

    from t2mlab.ablation.tables import converged

    panels: dict[str, dict[str, np.ndarray]] = {}
    unconverged: set[tuple[str, str]] = set()  # (panel, variant) whose chain was too short: dashed, flagged
    if isinstance(posteriors, (str, os.PathLike)):
        from t2mlab.ablation.report import load_posteriors

        posteriors = load_posteriors(posteriors)
    if isinstance(posteriors, Mapping):
        panels[metric or "difference"] = {str(k): _array(v, f"posteriors[{k!r}]", ndim=1) for k, v in posteriors.items()}
    elif isinstance(posteriors, Iterable) and not isinstance(posteriors, (str, bytes)):
        for item in posteriors:
            d = item.to_dict() if hasattr(item, "to_dict") else dict(item)
            if "delta_samples" not in d or not len(d["delta_samples"]):
                raise T2MLabError("a comparison has no delta_samples; rerun it with max_saved_samples > 0.")
            reference = d.get("reference", reference)
            panel = str(d.get("metric", metric or "difference"))
            panels.setdefault(panel, {})[str(d["variant"])] = _array(d["delta_samples"], "delta_samples", ndim=1)
            if not converged(d):
                unconverged.add((panel, str(d["variant"])))
    else:
        raise T2MLabError(f"posteriors must be {{variant: samples}} or a list of comparisons, got "
                          f"{type(posteriors).__name__}; pass compare_to_reference(...)'s result.")
    if not panels or not any(panels.values()):
        raise T2MLabError("no posterior samples given; pass {variant: samples} or a list of comparisons.")
    fig, axes = _panels(len(panels), max_cols=2, size=(5.2, 3.4))
    # one colour per variant across all panels (first appearance order), even where a panel lacks some
    order = list(dict.fromkeys(v for by_variant in panels.values() for v in by_variant))
    colours = {v: f"C{i % 10}" for i, v in enumerate(order)}
    for ax, (name, by_variant) in zip(axes, panels.items()):
        curves = {}
        for variant, s in by_variant.items():
            span = max(float(s.max() - s.min()), 1e-12)
            grid = np.linspace(s.min() - 0.1 * span, s.max() + 0.1 * span, 256)
            if np.std(s) > 0 and len(s) > 1:
                dens = gaussian_kde(s)(grid)
            else:
                dens = np.where(np.abs(grid - s.mean()) <= span / 256, 1.0, 0.0)
            curves[variant] = (grid, dens, _hdi_free_interval(s, mass))
        peaks = [float(d.max()) for _, d, _ in curves.values()]
        # one sharp posterior would flatten the others to the axis: then each curve is drawn to its own peak
        scaled = len(peaks) > 1 and min(peaks) > 0 and max(peaks) / min(peaks) > PEAK_RATIO
        for variant, (grid, dens, (lo, hi)) in curves.items():
            colour = colours[variant]
            if scaled:
                dens = dens / dens.max()
            short = (name, variant) in unconverged
            ax.plot(grid, dens, color=colour, ls="--" if short else "-",
                    label=f"{variant}: {100 * mass:.0f}% [{lo:.3g}, {hi:.3g}]" + (" NOT CONVERGED" if short else ""))
            inside = (grid >= lo) & (grid <= hi)
            ax.fill_between(grid[inside], dens[inside], color=colour, alpha=0.2)
        ax.axvline(0.0, color="k", lw=0.8)
        ax.set_xlabel(f"{name}: variant - {reference}")
        ax.set_ylabel("posterior density, each curve scaled to its peak" if scaled else "posterior density",
                      fontsize=8 if scaled else None)
        if any(panel == name for panel, _ in unconverged):
            ax.set_title(f"{name}: chains too short, unreliable (dashed)", color="#b2182b")
        else:
            ax.set_title(name)
        ax.legend(fontsize=7)
    return fig
