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
  per ``stage``, or else per ``split`` (train / val), when there is such a column);
* ``plot_metric_bars``: a metric table (``t2mlab.eval.stats.summarize`` rows: variant,
  metric, mean, ci95) as bars from zero with 95% intervals, one panel per metric (Table 4);
* ``plot_posterior_differences``: emcee posterior densities of ablation differences
  (variant minus reference), with their 95% credible intervals and zero marked.

Bad input (a wrong type, a missing file, no rows, an unknown metric / variant / column name,
NaN values) is one ``T2MLabError`` sentence saying what to pass instead.
"""

from __future__ import annotations

import csv
import math
import numbers
import os
import textwrap
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from t2mlab.errors import T2MLabError
from t2mlab.viz.style import check_fps

UNIT_LENGTH = 4  # frames per snippet code = per text2length class (official unit_length)
MAX_BINS = 400  # length-histogram bins at most: longer lengths get wider bins (whole multiples of unit_length)
FEW_POINTS = 30  # a loss curve with this many points or fewer is drawn with markers (one point shows too)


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


def _check_unit_length(unit_length: Any) -> int:
    """Frames per class / snippet: a whole number >= 1."""
    if isinstance(unit_length, bool) or not isinstance(unit_length, numbers.Real) or not np.isfinite(unit_length) \
            or unit_length < 1 or float(unit_length) != int(unit_length):
        raise T2MLabError(f"unit_length must be a whole number of frames >= 1 (officially 4), got {unit_length!r}.")
    return int(unit_length)


def _check_lengths(lengths: np.ndarray, name: str) -> np.ndarray:
    if lengths.min() < 0:
        raise T2MLabError(f"{name} holds a negative length ({lengths.min():g}); pass motion lengths in frames (>= 0).")
    return lengths


def _wrapped(text: str, fig_width: float, fontsize: float = 12.0) -> str:
    """``text`` broken between words so that it fits a figure ``fig_width`` inches wide (a title is not clipped)."""
    chars = max(20, int(fig_width * 72 / (0.6 * fontsize)))
    return "\n".join(textwrap.wrap(str(text), chars, break_long_words=True, break_on_hyphens=False)) or str(text)


def _names(given: Any, present: Sequence[str], what: str, alias: Mapping[str, str] | None = None) -> list[str]:
    """``given`` (one name or several) checked against the ``present`` ones; ``None``: all of them.
    ``alias`` maps another name of a present one to it (a variant's name to its label, a metric's
    label to its key)."""
    if given is None:
        return list(present)
    names = [given] if isinstance(given, str) else list(given)
    names = [(alias or {}).get(n, n) if n not in present else n for n in names]
    unknown = [str(n) for n in names if n not in present]
    if unknown:
        raise T2MLabError(f"unknown {what} {', '.join(map(repr, unknown))}; the table has "
                          f"{', '.join(map(repr, present))}.")
    if not names:
        raise T2MLabError(f"no {what}s selected; pass at least one of {', '.join(map(repr, present))}.")
    return names


def _metric_key(name: Any) -> str | None:
    """The ``t2mlab.eval.metrics`` key of a metric key ("fid") or display label ("FID"); None if neither."""
    from t2mlab.eval.metrics import DIRECTION, LABELS

    if not isinstance(name, str):
        return None
    if name in DIRECTION:
        return str(name)
    return next((k for k, label in LABELS.items() if label == name), None)


ARROWS = {1: "\u2191", -1: "\u2193", 0: "\u2192"}  # higher / lower / closer to the real motions is better


def variant_colours(names: Iterable[str]) -> dict[str, str]:
    """One matplotlib colour per variant, the same in every figure: the real motions and the
    registered Table 4 rows (by name or label: "full" / "Ours", "wo_snc" / "w/o SnC", ...) have
    fixed colours in the registry's order; any other variant takes the next free one."""
    from t2mlab.ablation.registry import VARIANTS
    from t2mlab.eval.metrics import GT_NAME

    fixed: dict[str, int] = {GT_NAME: 0, "Real motions": 0}
    for i, (key, v) in enumerate(VARIANTS.items(), start=1):
        fixed[key] = fixed[v.label] = i
    out, free = {}, len(VARIANTS) + 1
    for name in dict.fromkeys(names):
        if name not in fixed:
            fixed[name], free = free, free + 1
        out[name] = f"C{fixed[name] % 10}"
    return out


def _figure_and_axes(ax: Any, figsize: tuple[float, float]) -> tuple[Figure, Any, float]:
    """A new one-panel figure of ``figsize``, or the user's own ``ax`` (a panel of their figure,
    to combine plots into one paper figure) with its figure; and the panel's width in inches."""
    if ax is None:
        fig = _new_figure(figsize=figsize, layout="constrained")
        return fig, fig.add_subplot(1, 1, 1), figsize[0]
    from matplotlib.axes import Axes

    if not isinstance(ax, Axes):
        raise T2MLabError(f"ax must be a matplotlib Axes (e.g. fig.add_subplot(1, 2, 1)), got {type(ax).__name__}; "
                          "or leave it out for a new figure.")
    return ax.figure, ax, ax.figure.get_figwidth() * ax.get_position().width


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
    ax: Any = None,
) -> Figure:
    """text2length's p(length | caption) as bars, the empirical lengths as a step histogram.

    ``ax``: draw into this matplotlib Axes (a panel of your own figure) instead of a new figure;
    the Figure returned is then ``ax.figure``.

    ``probs`` is the softmax over the classes (class k = k * unit_length frames; logits, which
    have negative values, are softmaxed here; non-negative values that do not sum to 1, such
    as counts, are an error); ``empirical_lengths`` are frame counts, binned into the same
    classes (``length // unit_length``) and shown as a probability per class (of all of them:
    lengths past the last class are left out, and the legend says how many). The dashed line
    is the predicted mean length, each class at its centre (as the empirical lengths it holds are);
    a generated motion of class k has k * unit_length frames (official), so generations average
    about unit_length / 2 frames shorter than this line.

    Shapes: probs (K,) with K = 50 officially; empirical_lengths (N,)
    """
    p = _array(probs, "probs", ndim=1)
    unit_length = _check_unit_length(unit_length)
    fps = check_fps(fps)
    if p.min() >= 0 and abs(p.sum() - 1.0) > 1e-3:
        raise T2MLabError(f"probs has no negative values but sums to {p.sum():.4g}, not 1, so it is neither text2length's "
                          "softmax nor clearly its logits; pass the probabilities (summing to 1) or the logits "
                          "(non-negative logits: logits - logits.max()).")
    if p.min() < 0 or abs(p.sum() - 1.0) > 1e-3:
        p = np.exp(p - p.max())
        p /= p.sum()  # logits -> probabilities
    K = len(p)
    frames = np.arange(K) * unit_length  # (K,) class k = k snippets
    fig, ax, panel_width = _figure_and_axes(ax, (7.0, 3.4))
    ax.bar(frames, p, width=unit_length * 0.9, align="edge", color="#4c72b0", alpha=0.8, label="text2length p(length | text)")
    if empirical_lengths is not None:
        lengths = _check_lengths(_array(empirical_lengths, "empirical_lengths", ndim=1), "empirical_lengths")
        cls = (lengths // unit_length).astype(np.int64)
        beyond = int((cls >= K).sum())  # no class holds them: left out, not piled into the last class
        emp = np.bincount(cls[cls < K], minlength=K) / len(cls)  # (K,) probability per class, of all n clips
        note = f"; {beyond} of {K * unit_length}+ frames not shown" if beyond else ""
        ax.step(np.append(frames, K * unit_length), np.append(emp, emp[-1]), where="post", color="#dd8452", lw=2,
                label=f"empirical (n={len(lengths)}{note})")
    mean = float((p * (frames + unit_length / 2)).sum())  # class k holds raw lengths k*u .. k*u + u - 1: its centre
    ax.axvline(mean, color="#4c72b0", ls="--", lw=1, label=f"predicted mean, class centres: {mean:.0f} frames ({mean / fps:.1f} s)")
    ax.set_xlabel(f"motion length (frames; class = {unit_length} frames)")
    ax.set_ylabel("probability")
    ax.set_xlim(0, K * unit_length)
    ax.set_title(_wrapped(f"length distribution: {caption!r}" if caption else "length distribution", panel_width))
    ax.legend(fontsize=8)
    return fig


def plot_length_histogram(lengths: Any, *, unit_length: int = UNIT_LENGTH, max_length: int = 200, fps: float = 20.0, title: str | None = None,
                          ax: Any = None) -> Figure:
    """Histogram of motion lengths (frames) in bins of ``unit_length``, with a seconds axis.

    ``ax``: draw into this matplotlib Axes instead of a new figure (returned: ``ax.figure``).

    Lengths are frame counts (>= 0); where they reach so far that there would be more than
    ``MAX_BINS`` bins, the bins are a whole multiple of ``unit_length`` wide (the x label says so).

    Shapes: lengths (N,)
    """
    lengths = _check_lengths(_array(lengths, "lengths", ndim=1), "lengths")
    unit_length = _check_unit_length(unit_length)
    fps = check_fps(fps)
    # bins of unit_length frames, or of a whole multiple of it that keeps them to MAX_BINS (very long clips)
    width = unit_length * max(1, math.ceil((max(float(max_length), float(lengths.max())) + 1) / unit_length / MAX_BINS))
    top = max(max_length, int(math.ceil((lengths.max() + 1) / width)) * width)  # last bin holds the longest
    bins = np.arange(0, top + 1, width)  # edges 0, 4, ..., top
    fig, ax, panel_width = _figure_and_axes(ax, (7.0, 3.2))
    ax.hist(lengths, bins=bins, color="#55a868", edgecolor="white", linewidth=0.3)
    ax.set_xlabel("motion length (frames)" + (f"; bins of {width} frames" if width != unit_length else ""))
    ax.set_ylabel("clips")
    sec = ax.secondary_xaxis("top", functions=(lambda f: f / fps, lambda s: s * fps))
    sec.set_xlabel("seconds")
    ax.set_title(_wrapped(title or f"{len(lengths)} motions, median {np.median(lengths):.0f} frames", panel_width))
    return fig


def plot_word_attention(weights: Any, words: Sequence[str], *, caption: str | None = None, time_unit: str = "snippet", unit_length: int = UNIT_LENGTH,
                        ax: Any = None) -> Figure:
    """Words x time heatmap of the generator's attention weights (each column sums to ~1).

    ``ax``: draw into this matplotlib Axes (its colour bar beside it) instead of a new figure
    (returned: ``ax.figure``).

    ``weights`` is (L, T) (one caption of the official (B, L, T); >= 0, not logits); pass
    ``weights.T`` if you have (T, L). ``words`` is a list with one word per row (the
    generator's rows are sos, the tokens, eos). ``time_unit="snippet"`` labels the x axis in
    snippets (4 frames each). A long caption is wrapped onto several title lines.

    Shapes: weights (L, T), words (L,)
    """
    w = _array(weights, "weights", ndim=2)
    if w.min() < 0:
        raise T2MLabError(f"weights holds a negative value ({w.min():.3g}); attention weights are >= 0 (a softmax "
                          "over the words): pass them, not logits.")
    if isinstance(words, (str, bytes)) or not isinstance(words, Iterable):
        raise T2MLabError(f"words must be a list of the caption's words, one per row of weights, got "
                          f"{type(words).__name__}; e.g. ['sos', *tokens, 'eos'].")
    words = [str(x) for x in words]
    if w.shape[0] != len(words):
        hint = " (it looks transposed: pass weights.T)" if w.shape[1] == len(words) else ""
        raise T2MLabError(f"weights has {w.shape[0]} rows but there are {len(words)} words{hint}; pass (L, T) weights for L words.")
    L, T = w.shape
    size = (max(5.0, min(14.0, 0.18 * T + 2.5)), max(2.5, 0.32 * L + 1.2))
    fig, ax, panel_width = _figure_and_axes(ax, size)
    im = ax.imshow(w, aspect="auto", cmap="viridis", interpolation="nearest", vmin=0.0)
    ax.set_yticks(range(L), words)
    ax.set_xlabel(f"time ({time_unit}s" + (f", {unit_length} frames each)" if time_unit == "snippet" else ")"))
    ax.set_ylabel("word")
    fig.colorbar(im, ax=ax, label="attention weight")
    if caption:
        ax.set_title(_wrapped(caption, panel_width - 1.2))  # the colour bar takes about an inch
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
        try:
            sizes = {k: len(source[k]) for k in names}
        except TypeError:
            raise T2MLabError(f"{what.split()[0]} columns must be sequences of values, one per row; {hint}.") from None
        if len(set(sizes.values())) > 1:
            raise T2MLabError(f"{what.split()[0]} columns differ in length ({', '.join(f'{k}: {n}' for k, n in sizes.items())}); "
                              "pass columns of one length, one value per row.")
        n = next(iter(sizes.values())) if names else 0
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


STEP_COLUMNS = ("step", "iteration", "iter", "epoch", "global_step")
#: columns of a t2mlab losses.csv (``train.loop.LossLog``) that say where a row is, not what was lost
BOOKKEEPING_COLUMNS = STEP_COLUMNS + ("length", "split", "stage")


def plot_loss_curves(source: Any, *, x: str | None = None, columns: Sequence[str] | None = None, group: str | None = None,
                     logy: bool = False) -> Figure:
    """Training curves from a run's CSV: every loss column against the step column.

    ``source`` is a CSV path, a list of row dicts, or a dict of columns. ``x`` defaults to
    the first of step / iteration / iter / epoch present (else the row number); every other
    column that holds numbers is a curve, except the bookkeeping columns of a t2mlab
    ``losses.csv`` (step, epoch, the curriculum ``length``, ``split``; or only ``columns``).
    Rows are split into one panel per ``group`` value: by default the ``stage`` column, or
    else the ``split`` column (train / val: the validation rows are never joined into the
    training curve). Blank cells are skipped; a curve of few points gets markers. A stage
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
        x = next((c for c in STEP_COLUMNS if c in names), None)
    elif x not in names:
        raise T2MLabError(f"column {x!r} is not in the loss table; use one of {', '.join(names)}.")
    if group is None:
        group = next((c for c in ("stage", "split") if c in names), None)
    elif group not in names:
        raise T2MLabError(f"group column {group!r} is not in the loss table; use one of {', '.join(names)}, or leave "
                          "group out.")
    groups = [None] if group is None else list(dict.fromkeys(str(r[group]) for r in rows))
    if columns is None:
        candidates = [c for c in names if c not in (x, group) and c not in BOOKKEEPING_COLUMNS]
    else:
        candidates = [columns] if isinstance(columns, str) else list(columns)
    for c in candidates:
        if c not in names:
            raise T2MLabError(f"column {c!r} is not in the loss table; use one of {', '.join(names)}.")
    numeric = [c for c in candidates if any(math.isfinite(_to_float(r.get(c))) for r in rows)]
    if not numeric:
        raise T2MLabError(f"no numeric columns to plot among {', '.join(candidates) or 'the columns'}; check the CSV.")
    fig, axes = _panels(len(groups))
    for ax, g in zip(axes, groups):
        sub = rows if g is None else [r for r in rows if str(r[group]) == g]
        xs_all = np.array([_to_float(r[x]) for r in sub]) if x else np.arange(len(sub), dtype=float)
        for i, c in enumerate(numeric):
            ys = np.array([_to_float(r.get(c)) for r in sub])
            keep = np.isfinite(ys) & np.isfinite(xs_all)
            if logy:
                keep &= ys > 0
            if keep.any():
                few = int(keep.sum()) <= FEW_POINTS
                ax.plot(xs_all[keep], ys[keep], label=c, lw=1.2, color=f"C{i % 10}",  # a column's colour in every panel
                        marker="o" if few else None, ms=3)
        if logy:
            ax.set_yscale("log")
        ax.set_xlabel(x or "row")
        ax.set_ylabel("value" + (" (log scale)" if logy else ""))
        ax.set_title(f"{group} {g}" if g is not None else "training curves")
        if ax.lines:
            ax.legend(fontsize=7)
    if logy and not any(ax.lines for ax in axes):
        raise T2MLabError(f"no positive values in {', '.join(numeric)} to draw on a log axis; pass logy=False.")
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


def _metric_rows(table: Any) -> tuple[list[dict], list[dict]]:
    """Rows of a metric table from any of the forms ``plot_metric_bars`` takes, and the wide
    rows of an ablation's ``table.csv`` they came from (else [])."""
    hint = "pass the CSV of summarize rows (variant, metric, mean, ci95), or summarize(records)"
    if isinstance(table, (str, os.PathLike)) and Path(table).suffix.lower() in (".json", ".jsonl") and Path(table).is_file():
        from t2mlab.io import read_json

        path = Path(table)
        if path.suffix.lower() == ".jsonl":
            raise T2MLabError(f"{path} holds records (one value per line), not a metric table; pass its folder's "
                              "summary.json or table.csv, or summarize(records).")
        data = read_json(path, "metric table")
        if isinstance(data, Mapping) and isinstance(data.get("summary"), list):
            data = data["summary"]  # an evaluation's RESULTS.json
        if not isinstance(data, list):
            raise T2MLabError(f"{path} is not a list of summarize rows nor a RESULTS.json with a 'summary'; {hint}.")
        table = data
    _, rows = _read_csv(table, "metric CSV", hint)
    if rows and "metric" not in rows[0]:
        return _long_rows(rows), rows  # an ablation's table.csv: one row per variant, <metric> and <metric>_ci95
    return rows, []


def _cell_number(value: Any, what: str, allow_negative: bool = True) -> float:
    """A metric table's number: NaN for a blank cell (None, ""), an error for anything else that is not finite."""
    if value is None or (isinstance(value, str) and not value.strip()):
        return math.nan
    number = _to_float(value)
    if not math.isfinite(number):
        raise T2MLabError(f"{what} is {value!r}, not a finite number; leave the cell blank (None) where there is none.")
    if not allow_negative and number < 0:
        raise T2MLabError(f"{what} is {number:g}; an interval's half-width is >= 0.")
    return number


def plot_metric_bars(table: Any, *, metrics: Sequence[str] | None = None, variants: Sequence[str] | None = None,
                     reference: str | None = "full") -> Figure:
    """Bars of each variant's mean with its 95% interval, one panel per metric (Table 4).

    ``table`` is rows with keys variant, metric, mean and ci95 (or ci: the half-width; None
    means no interval, and none is drawn), as ``t2mlab.eval.stats.summarize`` returns (an
    ablation's ``summary.json``, also as a path, or an evaluation's ``RESULTS.json``), or a
    CSV path of them, or an ablation's wide ``table.csv``. ``metrics`` and ``variants`` pick
    and order panels and bars (a name or a list; unknown names are an error). Bars start at
    zero; a variant without a mean is marked "n/a". The ``reference`` variant's mean is drawn
    as a dashed line across its panel (an unknown reference other than the default "full" is
    an error). Panels are titled by the metric as given; the paper's metrics get a y label
    with their display name and arrow: ↑ higher, ↓ lower, → closer to the real motions is better.
    """
    from t2mlab.eval.metrics import DIRECTION, LABELS

    rows, wide = _metric_rows(table)
    if not rows:
        raise T2MLabError("the metric table is empty; run the evaluation or pass summarize(records).")
    if "value" in rows[0] and "mean" not in rows[0]:
        raise T2MLabError("these are records (one value each), not a metric table; pass "
                          "t2mlab.eval.stats.summarize(records).")
    for key in ("variant", "metric", "mean"):
        if key not in rows[0]:
            raise T2MLabError(f"metric rows need the key {key!r} (variant, metric, mean, ci95); got {', '.join(rows[0])}.")
    all_variants = list(dict.fromkeys(r["variant"] for r in rows))
    # a wide table.csv names its rows by label ("Ours"): variants may be given by name ("full") too
    label_of = {r["variant"]: r["method"] for r in wide if r.get("variant") and r.get("method")}
    reference = label_of.get(reference, reference)
    present = list(dict.fromkeys(r["metric"] for r in rows))
    # a metric by key ("fid") or by display label ("FID"), as in the posteriors
    metrics = _names(metrics, present, "metric", {label: key for key, label in LABELS.items() if key in present})
    variants = _names(variants, all_variants, "variant", label_of)
    if reference is not None and reference not in all_variants and reference != "full":
        raise T2MLabError(f"unknown reference {reference!r}; the table has {', '.join(map(repr, all_variants))} "
                          "(or pass reference=None for no reference line).")
    fig, axes = _panels(len(metrics), max_cols=3, size=(max(3.2, 0.55 * len(variants) + 1.6), 3.2))
    colours = list(variant_colours(variants).values())  # a variant keeps its colour in the posterior figure
    for ax, metric in zip(axes, metrics):
        cells = {r["variant"]: r for r in rows if r["metric"] == metric}
        means = np.array([_cell_number(cells[v]["mean"], f"the mean of {v!r} on {metric!r}") if v in cells else math.nan
                          for v in variants])
        cis = np.array([_cell_number(cells[v].get("ci95", cells[v].get("ci")), f"the ci95 of {v!r} on {metric!r}",
                                     allow_negative=False) if v in cells else math.nan for v in variants])
        pos = np.arange(len(variants))
        # bars from zero (their length is the value: no zoomed axis); no interval (None) is no error bar, not a 0-wide one
        ax.bar(pos, means, color=colours, yerr=np.where(np.isfinite(means), cis, math.nan), capsize=3, error_kw={"lw": 1})
        for i in np.flatnonzero(~np.isfinite(means)):
            ax.text(pos[i], 0.0, "n/a", ha="center", va="bottom", fontsize=8, color="0.35")
        if reference in cells and math.isfinite(_to_float(cells[reference]["mean"])):
            ax.axhline(_to_float(cells[reference]["mean"]), color="k", ls="--", lw=0.8)
        ax.set_xticks(pos, variants, rotation=30, ha="right", fontsize=8)
        ax.set_xlim(-0.6, len(variants) - 0.4)  # every variant's slot, a missing first or last one too
        ax.set_title(str(metric))  # the name as given: a panel is found by it
        key = _metric_key(metric)
        if key is not None:  # the paper's metrics: display name and which way is better
            ax.set_ylabel(f"{LABELS[key]} {ARROWS[DIRECTION[key]]}")
        if not np.isfinite(means).any():
            ax.set_ylim(0.0, 1.0)
    covers = sorted({str(r["covers"]) for r in rows if r.get("covers") and r["metric"] in metrics})
    over = f" (over {covers[0]})" if len(covers) == 1 else ""
    arrows = any(_metric_key(m) is not None for m in metrics)
    fig.suptitle(_wrapped(f"mean and 95% interval per variant{over}" + ("; \u2191 higher, \u2193 lower, \u2192 closer to "
                                                                      "the real motions is better" if arrows else ""),
                          fig.get_figwidth()))
    return fig


def _hdi_free_interval(samples: np.ndarray, mass: float) -> tuple[float, float]:
    lo = (1.0 - mass) / 2.0
    return float(np.quantile(samples, lo)), float(np.quantile(samples, 1.0 - lo))


PEAK_RATIO = 10.0  # posterior panels whose curves' peaks differ more than this draw each to its own peak


def _given_interval(d: Mapping, mass: float) -> tuple[float, float] | None:
    """The comparison's own 95% credible interval (``delta_ci95``, from its whole chain), when ``mass`` is 0.95."""
    ci = d.get("delta_ci95")
    if abs(mass - 0.95) > 1e-9 or ci is None:
        return None
    try:
        lo, hi = (float(v) for v in ci)
    except (TypeError, ValueError):
        return None
    return (lo, hi) if math.isfinite(lo) and math.isfinite(hi) and lo <= hi else None


def _better_side(metric: Any, direction: Any = None) -> str:
    """Which side of zero favours the variant: from the metric's key or label, or a comparison's ``direction``."""
    from t2mlab.eval.metrics import DIRECTION

    key = _metric_key(metric)
    sign = DIRECTION[key] if key is not None else {"higher is better": 1, "lower is better": -1}.get(str(direction), 0)
    return {1: " (variant better \u2192)", -1: " (\u2190 variant better)"}.get(sign, "")


def plot_posterior_differences(posteriors: Any, *, metric: str | None = None, reference: str = "full", mass: float = 0.95) -> Figure:
    """Posterior densities of (variant - reference) for each ablation variant.

    ``posteriors`` is ``{variant: samples}`` (1-d arrays of posterior draws of the
    difference; ``metric`` names the panel), a list of ``t2mlab.eval.stats.Comparison``
    objects / their ``to_dict()`` (using ``delta_samples``; one panel per metric; ``metric``,
    a metric key or label, keeps only that metric's panel), or an ablation results folder (its
    ``bayes.json`` and ``posterior-samples.npz``: the report's ``posteriors.png`` again). Each curve is a Gaussian KDE with its
    central ``mass`` credible interval shaded: for ``mass`` 0.95, a comparison's own ``delta_ci95``
    (from its whole chain, the interval ``bayes.json`` and ``report.md`` quote), else the
    quantiles of the draws given; zero (no difference) is a vertical line, and the axis label
    says which side is better for the variant. In a panel
    whose curves' peaks differ more than ``PEAK_RATIO`` times (one sharp posterior beside wide
    ones), each curve is scaled to its own peak, and the axis label says so. A comparison whose
    chain did not converge (``converged`` False, or ``diagnostics["short_chain"]``) is drawn
    dashed, "NOT CONVERGED" in its legend and its panel's title in red.
    """
    from scipy.stats import gaussian_kde

    from t2mlab.ablation.tables import converged

    if isinstance(mass, bool) or not isinstance(mass, numbers.Real) or not 0.0 < float(mass) < 1.0:
        raise T2MLabError(f"mass must be a probability between 0 and 1 (0.95 for 95% intervals), got {mass!r}.")
    mass = float(mass)
    panels: dict[str, dict[str, np.ndarray]] = {}
    intervals: dict[tuple[str, str], tuple[float, float]] = {}  # (panel, variant) -> the comparison's own interval
    sides: dict[str, str] = {}  # panel -> which side is better
    unconverged: set[tuple[str, str]] = set()  # (panel, variant) whose chain was too short: dashed, flagged
    if isinstance(posteriors, (str, os.PathLike)):
        from t2mlab.ablation.report import load_posteriors

        posteriors = load_posteriors(posteriors)
    if isinstance(posteriors, Mapping):
        name = metric or "difference"
        panels[name] = {str(k): _array(v, f"posteriors[{k!r}]", ndim=1) for k, v in posteriors.items()}
        sides[name] = _better_side(metric)
    elif isinstance(posteriors, Iterable) and not isinstance(posteriors, (str, bytes)):
        items = []
        for item in posteriors:
            d = item.to_dict() if hasattr(item, "to_dict") else item
            if not isinstance(d, Mapping):
                raise T2MLabError(f"posteriors must be {{variant: samples}} or a list of comparisons (dicts with variant "
                                  f"and delta_samples), got a list holding {type(item).__name__}.")
            if "variant" not in d:
                raise T2MLabError(f"a comparison has no 'variant' (its keys: {', '.join(map(str, d))}); pass "
                                  "compare_to_reference(...)'s result or load_posteriors(RESULTS).")
            items.append(d)
        if metric is not None:
            present = list(dict.fromkeys(str(d.get("metric")) for d in items if "metric" in d))
            items = [d for d in items if "metric" not in d or metric in (d.get("metric"), d.get("metric_key"))]
            if not items:
                raise T2MLabError(f"no comparison of metric {metric!r}; the comparisons have {', '.join(map(repr, present))}.")
        for d in items:
            if "delta_samples" not in d or not len(d["delta_samples"]):
                raise T2MLabError("a comparison has no delta_samples; rerun it with max_saved_samples > 0.")
            reference = d.get("reference", reference)
            panel = str(d.get("metric", metric or "difference"))
            variant = str(d["variant"])
            panels.setdefault(panel, {})[variant] = _array(d["delta_samples"], "delta_samples", ndim=1)
            sides.setdefault(panel, _better_side(d.get("metric_key", d.get("metric", metric)), d.get("direction")))
            given = _given_interval(d, mass)
            if given is not None:
                intervals[(panel, variant)] = given
            if not converged(d):
                unconverged.add((panel, variant))
    else:
        raise T2MLabError(f"posteriors must be {{variant: samples}} or a list of comparisons, got "
                          f"{type(posteriors).__name__}; pass compare_to_reference(...)'s result.")
    if not panels or not any(panels.values()):
        raise T2MLabError("no posterior samples given; pass {variant: samples} or a list of comparisons.")
    fig, axes = _panels(len(panels), max_cols=2, size=(5.2, 3.4))
    # one colour per variant across all panels, even where a panel lacks some, and the same as in
    # plot_metric_bars (variant_colours)
    colours = variant_colours(v for by_variant in panels.values() for v in by_variant)
    for ax, (name, by_variant) in zip(axes, panels.items()):
        curves = {}
        for variant, s in by_variant.items():
            span = max(float(s.max() - s.min()), 1e-12)
            grid = np.linspace(s.min() - 0.1 * span, s.max() + 0.1 * span, 256)
            if np.std(s) > 0 and len(s) > 1:
                dens = gaussian_kde(s)(grid)
            else:
                dens = np.where(np.abs(grid - s.mean()) <= span / 256, 1.0, 0.0)
            curves[variant] = (grid, dens, intervals.get((name, variant)) or _hdi_free_interval(s, mass))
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
        ax.set_xlabel(f"{name}: variant - {reference}{sides.get(name, '')}")
        ax.set_ylabel("posterior density, each curve scaled to its peak" if scaled else "posterior density",
                      fontsize=8 if scaled else None)
        if any(panel == name for panel, _ in unconverged):
            ax.set_title(f"{name}: chains too short, unreliable (dashed)", color="#b2182b")
        else:
            ax.set_title(name)
        # below the axes, where it covers no curve
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.2), frameon=False)
    return fig
