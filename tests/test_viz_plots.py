"""Each plot returns a matplotlib Figure with the expected axes and artists for realistic inputs."""

import io

import numpy as np
import pytest
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure
from matplotlib.image import AxesImage
from matplotlib.patches import Rectangle

from t2mlab.errors import T2MLabError
from t2mlab.viz.plots import (
    plot_length_distribution,
    plot_length_histogram,
    plot_loss_curves,
    plot_metric_bars,
    plot_posterior_differences,
    plot_word_attention,
)


def _renders(fig: Figure) -> None:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=40)  # Agg, no pyplot
    assert buf.getvalue()[:8] == b"\x89PNG\r\n\x1a\n"


def _bars(ax):
    return [p for p in ax.patches if isinstance(p, Rectangle)]


def test_length_distribution_has_50_class_bars_and_the_empirical_step(rng):
    logits = -0.5 * ((np.arange(50) - 20) / 5.0) ** 2  # text2length logits peaking at 80 frames
    lengths = rng.integers(40, 197, size=300)
    fig = plot_length_distribution(logits, lengths, caption="a person walks forward")
    assert isinstance(fig, Figure) and len(fig.axes) == 1
    ax = fig.axes[0]
    bars = _bars(ax)
    assert len(bars) == 50
    probs = np.array([b.get_height() for b in bars])
    assert probs.sum() == pytest.approx(1.0) and np.argmax(probs) == 20  # softmaxed, peak kept
    assert bars[20].get_x() == pytest.approx(80.0)  # class k starts at 4k frames
    assert len(ax.lines) == 2  # empirical step + predicted mean
    _renders(fig)


def test_length_histogram_uses_4_frame_bins_and_a_seconds_axis(rng):
    lengths = rng.integers(40, 200, size=500)
    fig = plot_length_histogram(lengths)
    ax = fig.axes[0]
    assert len(_bars(ax)) == 50  # 0..200 in bins of 4
    assert sum(b.get_height() for b in _bars(ax)) == 500
    assert ax.child_axes and ax.child_axes[0].get_xlabel() == "seconds"
    _renders(fig)


def test_word_attention_heatmap_is_words_by_time(rng):
    words = ["a", "person", "walks", "forward", "and", "waves"]
    w = rng.dirichlet(np.ones(6), size=49).T  # (L, T): each time step's weights sum to 1
    fig = plot_word_attention(w, words, caption="a person walks forward and waves")
    ax = fig.axes[0]
    images = [c for c in ax.get_children() if isinstance(c, AxesImage)]
    assert len(images) == 1 and images[0].get_array().shape == (6, 49)
    assert [t.get_text() for t in ax.get_yticklabels()] == words
    assert len(fig.axes) == 2  # heatmap + colour bar
    with pytest.raises(T2MLabError, match="transposed"):
        plot_word_attention(w.T, words)
    _renders(fig)


def test_loss_curves_one_panel_per_stage_one_line_per_numeric_column(tmp_path):
    csv_path = tmp_path / "losses.csv"
    lines = ["step,stage,loss,rec,kld,lr"]
    for s in range(20):
        lines.append(f"{s},autoencoder,{1 / (s + 1)},{0.5 / (s + 1)},,1e-4")
    for s in range(20, 40):
        lines.append(f"{s},generator,{2 / (s + 1)},{1 / (s + 1)},{0.01 * s},1e-4")
    csv_path.write_text("\n".join(lines) + "\n")
    fig = plot_loss_curves(csv_path, logy=True)
    assert len(fig.axes) == 2
    ae, gen = fig.axes
    assert sorted(line.get_label() for line in ae.lines) == ["loss", "lr", "rec"]  # blank kld skipped
    assert sorted(line.get_label() for line in gen.lines) == ["kld", "loss", "lr", "rec"]
    assert gen.lines[0].get_xdata()[0] == 20
    fig2 = plot_loss_curves({"epoch": [0, 1, 2], "loss": [3.0, 2.0, 1.5]})
    assert len(fig2.axes) == 1 and len(fig2.axes[0].lines) == 1
    with pytest.raises(T2MLabError, match="does not exist"):
        plot_loss_curves(tmp_path / "missing.csv")
    _renders(fig)


def test_metric_bars_one_panel_per_metric_with_intervals():
    variants = ["full", "w/o SnC", "w/o Att", "w/o PoS", "w/o PoE", "w/ real length"]
    rows = []
    for i, v in enumerate(variants):
        rows.append({"variant": v, "metric": "R-precision top-3", "mean": 0.7 - 0.03 * i, "ci95": 0.004})
        rows.append({"variant": v, "metric": "FID", "mean": 1.0 + 0.5 * i, "ci95": 0.05})
        rows.append({"variant": v, "metric": "Diversity", "mean": 9.2, "ci95": None})
    fig = plot_metric_bars(rows)
    assert len(fig.axes) == 3
    for ax in fig.axes:
        assert len(_bars(ax)) == len(variants)
        assert len([line for line in ax.lines if line.get_linestyle() == "--"]) == 1  # the reference's line
        assert [t.get_text() for t in ax.get_xticklabels()] == variants
    from matplotlib.container import BarContainer, ErrorbarContainer

    bar = next(c for c in fig.axes[1].containers if isinstance(c, BarContainer))
    err = next(c for c in fig.axes[1].containers if isinstance(c, ErrorbarContainer))
    seg = err.lines[2][0].get_segments()  # one vertical interval per variant
    assert len(seg) == len(variants)
    assert seg[2][1][1] - seg[2][0][1] == pytest.approx(2 * 0.05)  # FID of w/o Att: mean +- ci95
    assert bar.patches[2].get_height() == pytest.approx(2.0)
    _renders(fig)


def test_posterior_densities_one_curve_per_variant_and_zero_marked(rng):
    post = {"w/o SnC": rng.normal(-0.06, 0.01, 2000), "w/o PoE": rng.normal(-0.01, 0.01, 2000)}
    fig = plot_posterior_differences(post, metric="R-precision top-3")
    ax = fig.axes[0]
    curves = [line for line in ax.lines if len(line.get_xdata()) == 256]
    assert len(curves) == 2
    peak = curves[0].get_xdata()[np.argmax(curves[0].get_ydata())]
    assert peak == pytest.approx(-0.06, abs=0.01)
    assert any(list(line.get_xdata()) == [0.0, 0.0] for line in ax.lines)  # zero difference marked
    assert len([c for c in ax.collections if isinstance(c, PolyCollection)]) == 2  # 95% intervals
    comparisons = [
        {"variant": "w/o Att", "reference": "full", "metric": "FID", "delta_samples": list(rng.normal(1, 0.2, 500))},
        {"variant": "w/o Att", "reference": "full", "metric": "MM-Dist", "delta_samples": list(rng.normal(0.3, 0.1, 500))},
    ]
    assert len(plot_posterior_differences(comparisons).axes) == 2
    # a variant keeps its colour in every panel, also where another variant is missing
    comparisons += [
        {"variant": "w/o PoS", "reference": "full", "metric": "FID", "delta_samples": list(rng.normal(0.1, 0.1, 500))},
    ]
    comparisons = [comparisons[2], comparisons[0], comparisons[1]]  # FID: PoS then Att; MM-Dist: Att only
    fig2 = plot_posterior_differences(comparisons)
    colour = {ax.get_title(): {line.get_label().split(":")[0]: line.get_color() for line in ax.lines
                               if len(line.get_xdata()) == 256} for ax in fig2.axes}
    assert colour["FID"]["w/o Att"] == colour["MM-Dist"]["w/o Att"] != colour["FID"]["w/o PoS"]
    _renders(fig)
    assert fig.axes[0].get_ylabel() == "posterior density"  # comparable widths: true densities


def test_a_sharp_posterior_beside_wide_ones_does_not_flatten_them(rng):
    post = {"sharp": rng.normal(0.5, 0.001, 2000), "wide": rng.normal(-0.2, 0.1, 2000)}
    ax = plot_posterior_differences(post, metric="MM-Dist").axes[0]
    curves = {line.get_label().split(":")[0]: line for line in ax.lines if len(line.get_xdata()) == 256}
    assert {k: max(v.get_ydata()) for k, v in curves.items()} == {"sharp": pytest.approx(1.0),
                                                                 "wide": pytest.approx(1.0)}
    assert "scaled to its peak" in ax.get_ylabel()
