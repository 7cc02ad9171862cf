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


# ----------------------------------------------------------------------------- audit of the figures (paper / lab meeting)
def _drawn(fig: Figure):
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)  # Agg, no pyplot: positions of titles and legends are known after a draw
    canvas.draw()
    return canvas.get_renderer()


def _inside_figure(fig: Figure, artist) -> bool:
    box, page = artist.get_window_extent(_drawn(fig)), fig.bbox
    return box.x0 >= page.x0 - 1 and box.x1 <= page.x1 + 1 and box.y0 >= page.y0 - 1 and box.y1 <= page.y1 + 1


def _summary(means: dict, metric="mm_dist", ci=0.02):
    return [{"variant": v, "metric": metric, "mean": m, "ci95": ci} for v, m in means.items()]


def test_metric_bars_start_at_zero_so_their_lengths_are_the_values():
    # a zoomed axis made 3.62 vs 3.46 look like a factor of four between two bars
    ax = plot_metric_bars(_summary({"real motions": 3.62, "run": 3.46})).axes[0]
    assert ax.get_ylim()[0] <= 0.0
    # an interval reaching below zero is shown whole
    ax = plot_metric_bars(_summary({"real motions": 0.056, "run": 0.05}, metric="top1", ci=0.077)).axes[0]
    assert ax.get_ylim()[0] <= 0.056 - 0.077


def test_a_missing_mean_is_marked_n_a_and_a_missing_interval_draws_no_error_bar():
    from matplotlib.container import ErrorbarContainer

    rows = [{"variant": "real motions", "metric": "fid", "mean": 0.01, "ci95": None},  # one replication: no interval
            {"variant": "run", "metric": "fid", "mean": 4.1, "ci95": 0.1},
            {"variant": "run", "metric": "multimodality", "mean": 0.09, "ci95": 0.001}]  # no real-motions cell
    fig = plot_metric_bars(rows)
    fid, mm = fig.axes
    err = next(c for c in fid.containers if isinstance(c, ErrorbarContainer))
    drawn = [seg for seg in err.lines[2][0].get_segments() if len(seg)]
    assert len(drawn) == 1 and drawn[0][1][1] - drawn[0][0][1] == pytest.approx(0.2)  # run's; none for the real motions
    assert [t.get_text() for t in mm.texts] == ["n/a"]
    assert not np.isfinite(_bars(mm)[0].get_height())  # not a bar of height 0
    assert mm.get_xlim()[0] < -0.4  # the missing first slot is inside the axes


def test_metric_panels_say_which_way_is_better():
    rows = [r for m in ("top1", "fid", "diversity") for r in _summary({"full": 1.0, "wo_att": 2.0}, metric=m)]
    fig = plot_metric_bars(rows)
    assert [ax.get_title() for ax in fig.axes] == ["top1", "fid", "diversity"]  # the names as given
    assert [ax.get_ylabel() for ax in fig.axes] == ["R-precision top-1 \u2191", "FID \u2193", "Diversity \u2192"]
    assert "\u2193 lower" in fig.get_suptitle()
    assert "over evaluation replications" in plot_metric_bars([dict(r, covers="evaluation replications")
                                                               for r in rows]).get_suptitle()


def test_metric_bars_refuse_unknown_names_and_bad_numbers_in_one_sentence():
    rows = _summary({"full": 1.0, "wo_att": 2.0}, metric="fid") + _summary({"full": 3.0, "wo_att": 4.0}, metric="top1")
    with pytest.raises(T2MLabError, match=r"unknown metric 'Fid score'; the table has 'fid', 'top1'"):
        plot_metric_bars(rows, metrics=["Fid score"])
    assert [ax.get_title() for ax in plot_metric_bars(rows, metrics=["FID"]).axes] == ["fid"]  # a label picks its key
    with pytest.raises(T2MLabError, match=r"unknown variant 'ful'"):
        plot_metric_bars(rows, variants=["ful"])
    with pytest.raises(T2MLabError, match=r"unknown reference 'Ours'"):
        plot_metric_bars(rows, reference="Ours")
    assert len(plot_metric_bars(rows, metrics="fid").axes) == 1  # one name, not its letters
    assert not [line for line in plot_metric_bars(rows, reference=None).axes[0].lines if line.get_linestyle() == "--"]
    for bad, message in (({"mean": float("nan")}, "is nan, not a finite number"), ({"mean": "abc"}, "not a finite"),
                         ({"ci95": -0.5}, "half-width is >= 0"), ({"ci95": float("inf")}, "not a finite number")):
        with pytest.raises(T2MLabError, match=message):
            plot_metric_bars([dict(rows[0], **bad)] + rows[1:])
    with pytest.raises(T2MLabError, match=r"these are records \(one value each\), not a metric table; pass t2mlab.eval.stats.summarize\(records\)"):
        plot_metric_bars([{"variant": "full", "metric": "fid", "value": 1.0}])
    with pytest.raises(T2MLabError, match="columns differ in length"):
        plot_metric_bars({"variant": ["full", "wo_att"], "metric": ["fid"], "mean": [1.0, 2.0]})


def test_metric_bars_read_a_summary_json_and_an_evaluations_results_json(tmp_path):
    import json

    rows = _summary({"real motions": 0.5, "run": 0.1}, metric="top1")
    (tmp_path / "summary.json").write_text(json.dumps(rows))
    (tmp_path / "RESULTS.json").write_text(json.dumps({"provenance": {}, "records": [], "summary": rows}))
    (tmp_path / "records.jsonl").write_text(json.dumps({"variant": "run", "metric": "top1", "value": 0.1}) + "\n")
    for name in ("summary.json", "RESULTS.json"):
        ax = plot_metric_bars(tmp_path / name).axes[0]
        assert [b.get_height() for b in _bars(ax)] == [0.5, 0.1]
    with pytest.raises(T2MLabError, match="holds records"):
        plot_metric_bars(tmp_path / "records.jsonl")


def test_posterior_intervals_are_the_comparisons_own_not_the_thinned_draws(rng):
    # bayes.json and report.md quote delta_ci95 from the whole chain; the legend must show the same interval
    draws = rng.normal(16.0, 7.0, 1000)
    comp = {"variant": "w/o SnC", "reference": "Ours", "metric": "FID", "metric_key": "fid",
            "delta_samples": draws, "delta_ci95": [1.1866, 30.9175]}
    ax = plot_posterior_differences([comp]).axes[0]
    label = ax.lines[0].get_label()
    assert label == "w/o SnC: 95% [1.19, 30.9]", label
    shaded = ax.collections[0].get_paths()[0].vertices[:, 0]
    assert shaded.min() >= 1.1866 and shaded.max() <= 30.9175
    # another mass: the quantiles of the draws, which is what the legend then says
    lo, hi = np.quantile(draws, [0.05, 0.95])
    assert plot_posterior_differences([comp], mass=0.9).axes[0].lines[0].get_label() == f"w/o SnC: 90% [{lo:.3g}, {hi:.3g}]"


def test_posterior_axes_say_which_side_favours_the_variant_and_legends_cover_no_curve(rng):
    comps = [{"variant": v, "reference": "Ours", "metric": label, "metric_key": key, "delta_samples": rng.normal(m, 0.01, 500)}
             for key, label in (("top1", "R-precision top-1"), ("fid", "FID"), ("diversity", "Diversity"))
             for v, m in (("w/o Att", -0.1), ("w/o PoE", 0.05))]
    fig = plot_posterior_differences(comps)
    top1, fid, div = fig.axes
    assert top1.get_xlabel() == "R-precision top-1: variant - Ours (variant better \u2192)"
    assert fid.get_xlabel() == "FID: variant - Ours (\u2190 variant better)"
    assert div.get_xlabel() == "Diversity: variant - Ours"  # closer to the real motions: no side of zero is better
    assert plot_posterior_differences({"a": rng.normal(0, 1, 100)}, metric="fid").axes[0].get_xlabel().endswith(
        "(\u2190 variant better)")
    renderer = _drawn(fig)
    for ax in fig.axes:
        assert ax.get_legend().get_window_extent(renderer).y1 <= ax.get_window_extent(renderer).y0  # below the plot
        assert _inside_figure(fig, ax.get_legend())


def test_posterior_inputs_of_the_wrong_kind_are_one_clear_error(rng):
    samples = rng.normal(0, 1, 100)
    for mass in (0, 1, 2, -0.5, "0.95", True):
        with pytest.raises(T2MLabError, match="mass must be a probability between 0 and 1"):
            plot_posterior_differences({"a": samples}, mass=mass)
    for bad in (["a"], [samples]):
        with pytest.raises(T2MLabError, match="a list of comparisons .* got a list holding"):
            plot_posterior_differences(bad)
    with pytest.raises(T2MLabError, match="a comparison has no 'variant'"):
        plot_posterior_differences([{"delta_samples": samples}])
    comps = [{"variant": "w/o Att", "metric": m, "metric_key": k, "delta_samples": samples}
             for m, k in (("R-precision top-1", "top1"), ("FID", "fid"))]
    assert [ax.get_title() for ax in plot_posterior_differences(comps, metric="top1").axes] == ["R-precision top-1"]
    assert [ax.get_title() for ax in plot_posterior_differences(comps, metric="FID").axes] == ["FID"]
    with pytest.raises(T2MLabError, match=r"no comparison of metric 'mm'; the comparisons have 'R-precision top-1', 'FID'"):
        plot_posterior_differences(comps, metric="mm")


def _loss_log(path):
    """A losses.csv as t2mlab's trainer writes it (train.loop.LossLog): train rows and validation rows interleaved."""
    path.write_text("step,epoch,length,split,loss,rec_mot,teacher_force\n"
                    "1,0,2,train,0.84,0.37,0\n2,0,2,train,0.77,0.36,0\n2,0,2,val,0.43,0.18,\n"
                    "3,1,3,train,2.06,0.53,0\n4,1,3,train,1.02,0.47,1\n4,1,3,val,0.53,0.24,\n")
    return path


def test_loss_curves_of_a_run_keep_validation_apart_and_draw_no_bookkeeping(tmp_path):
    fig = plot_loss_curves(_loss_log(tmp_path / "losses.csv"))
    assert [ax.get_title() for ax in fig.axes] == ["split train", "split val"]
    train, val = fig.axes
    loss = {ax.get_title(): next(line for line in ax.lines if line.get_label() == "loss") for ax in fig.axes}
    assert list(loss["split train"].get_ydata()) == [0.84, 0.77, 2.06, 1.02]  # no drop to the validation values
    assert list(loss["split val"].get_xdata()) == [2.0, 4.0]
    assert sorted(line.get_label() for line in train.lines) == ["loss", "rec_mot", "teacher_force"]  # no epoch, length
    assert all(line.get_marker() == "o" for line in val.lines)  # two points: markers, a single point shows too
    colour = {ax.get_title(): {line.get_label(): line.get_color() for line in ax.lines} for ax in fig.axes}
    assert colour["split train"]["rec_mot"] == colour["split val"]["rec_mot"]  # a column keeps its colour
    # an explicit group is still honoured; a group column that is not there is an error, not one mixed panel
    assert len(plot_loss_curves(tmp_path / "losses.csv", group="epoch").axes) == 2
    with pytest.raises(T2MLabError, match="group column 'stage' is not in the loss table"):
        plot_loss_curves(tmp_path / "losses.csv", group="stage")


def test_loss_curves_refuse_ragged_columns_and_an_empty_log_axis():
    with pytest.raises(T2MLabError, match=r"loss columns differ in length \(step: 3, loss: 1\)"):
        plot_loss_curves({"step": [1, 2, 3], "loss": [1.0]})
    fig = plot_loss_curves({"step": [1, 2], "loss": [2.0, 1.0], "kl": [3.0, 4.0]}, columns="loss")  # one name
    assert [line.get_label() for line in fig.axes[0].lines] == ["loss"]
    with pytest.raises(T2MLabError, match="no positive values in loss to draw on a log axis"):
        plot_loss_curves({"step": [1, 2], "loss": [-1.0, -2.0]}, logy=True)


def test_length_distribution_refuses_counts_and_bad_units_and_piles_nothing_into_the_last_class():
    with pytest.raises(T2MLabError, match="no negative values but sums to 1225, not 1"):
        plot_length_distribution(np.arange(50.0))  # counts: softmaxed they would show one spike at class 49
    probs = np.full(50, 0.02)
    for kwargs, message in (({"unit_length": 0}, "unit_length must be a whole number"),
                            ({"unit_length": "4"}, "unit_length must be a whole number"),
                            ({"unit_length": 2.5}, "unit_length must be a whole number"),
                            ({"fps": 0}, "fps 0 is outside"), ({"fps": float("nan")}, "fps nan is outside")):
        with pytest.raises(T2MLabError, match=message):
            plot_length_distribution(probs, **kwargs)
    with pytest.raises(T2MLabError, match="empirical_lengths holds a negative length"):
        plot_length_distribution(probs, [-40, 80])
    ax = plot_length_distribution(probs, [80, 250, 300, 199]).axes[0]
    step = next(line for line in ax.lines if line.get_linestyle() == "-")
    assert step.get_ydata()[-2] == pytest.approx(0.25)  # class 49 holds 199 only, not 250 and 300 too
    assert "2 of 200+ frames not shown" in step.get_label()


def test_long_captions_wrap_inside_the_figure():
    caption = "a person walks forward and then waves with the left hand while turning around slowly " * 2
    fig = plot_length_distribution(np.full(50, 0.02), caption=caption)
    assert _inside_figure(fig, fig.axes[0].title) and "\n" in fig.axes[0].get_title()
    fig = plot_word_attention(np.full((3, 10), 1 / 3), ["sos", "walk", "eos"], caption=caption)
    assert _inside_figure(fig, fig.axes[0].title)
    fig = plot_length_histogram(np.arange(40, 196), title=caption)
    assert _inside_figure(fig, fig.axes[0].title)


def test_length_histogram_of_very_long_clips_gets_wider_bins_not_millions():
    import time

    t0 = time.perf_counter()
    ax = plot_length_histogram(np.array([40, 120, 1e7])).axes[0]  # a unit mistake (ms, not frames) hung it
    assert time.perf_counter() - t0 < 10 and len(_bars(ax)) <= 400
    assert sum(b.get_height() for b in _bars(ax)) == 3 and "bins of" in ax.get_xlabel()
    with pytest.raises(T2MLabError, match="lengths holds a negative length"):
        plot_length_histogram([-4, 40])
    with pytest.raises(T2MLabError, match="unit_length must be a whole number"):
        plot_length_histogram([40], unit_length=0)
    with pytest.raises(T2MLabError, match="fps 0 is outside"):
        plot_length_histogram([40], fps=0)


def test_word_attention_refuses_a_caption_string_for_words_and_negative_weights():
    w = np.full((3, 5), 1 / 3)
    for words in ("abc", None, 3):
        with pytest.raises(T2MLabError, match="words must be a list of the caption's words"):
            plot_word_attention(w, words)
    with pytest.raises(T2MLabError, match="weights holds a negative value"):
        plot_word_attention(w - 0.5, ["a", "b", "c"])


def test_every_figure_saves_as_png_pdf_and_svg_without_pyplot(tmp_path, rng):
    import matplotlib.pyplot as plt

    figs = [plot_length_distribution(np.full(50, 0.02), [80, 120]), plot_length_histogram([40, 80]),
            plot_word_attention(np.full((2, 4), 0.5), ["a", "b"]), plot_loss_curves({"step": [1, 2], "loss": [2.0, 1.0]}),
            plot_metric_bars(_summary({"full": 1.0})), plot_posterior_differences({"a": rng.normal(0, 1, 50)})]
    for i, fig in enumerate(figs):
        assert isinstance(fig, Figure)
        for ext in ("png", "pdf", "svg"):
            fig.savefig(tmp_path / f"{i}.{ext}")
            assert (tmp_path / f"{i}.{ext}").stat().st_size > 0
    assert plt.get_fignums() == []


def test_a_variant_has_one_colour_in_the_bars_and_the_posteriors(rng):
    """A report's metrics.png and posteriors.png: w/o SnC is the same colour in both, whatever
    other rows each figure has (the posteriors have neither the real motions nor the reference)."""
    from matplotlib.colors import to_rgba

    from t2mlab.viz.plots import variant_colours

    rows = [{"variant": v, "metric": "top1", "mean": m, "ci95": 0.01}
            for v, m in (("Real motions", 0.5), ("Ours", 0.3), ("w/o SnC", 0.2), ("z = 64", 0.25))]
    bars = plot_metric_bars(rows, reference="Ours").axes[0].patches
    post = plot_posterior_differences({"w/o SnC": rng.normal(-0.1, 0.02, 500), "z = 64": rng.normal(0, 0.02, 500)},
                                      metric="top1").axes[0]
    drawn = {line.get_label().split(":")[0]: to_rgba(line.get_color()) for line in post.lines if line.get_label()[0] != "_"}
    assert to_rgba(bars[2].get_facecolor()) == drawn["w/o SnC"] and to_rgba(bars[3].get_facecolor()) == drawn["z = 64"]
    # registered rows by name or label share a colour; others take the next free ones in order
    assert variant_colours(["wo_snc"]) == {"wo_snc": variant_colours(["w/o SnC"])["w/o SnC"]}
    assert variant_colours(["a", "b"]) == {"a": "C7", "b": "C8"}


def test_a_wide_table_csv_takes_variant_names_and_metric_labels(tmp_path):
    """The committed table.csv names rows by label; names ("full") and labels ("FID") both pick."""
    from pathlib import Path

    table = Path(__file__).resolve().parents[1] / "ablations" / "results" / "table4" / "table.csv"
    if not table.is_file():
        pytest.skip(f"{table} is absent")
    by_name = plot_metric_bars(table, variants=["full", "wo_snc"], metrics=["FID", "top1"], reference="full")
    by_label = plot_metric_bars(table, variants=["Ours", "w/o SnC"], metrics=["fid", "top1"], reference="Ours")
    for a, b in zip(by_name.axes, by_label.axes):
        assert a.get_title() == b.get_title() and [p.get_height() for p in _bars(a)] == [p.get_height() for p in _bars(b)]
    assert [ax.get_title() for ax in by_name.axes] == ["fid", "top1"] and len(_bars(by_name.axes[0])) == 2


def test_single_panel_plots_draw_into_a_users_axes_for_one_paper_figure(rng):
    fig = Figure(figsize=(12, 3.5), layout="constrained")
    left, middle, right = (fig.add_subplot(1, 3, k) for k in (1, 2, 3))
    probs = np.full(50, 1 / 50)
    assert plot_length_distribution(probs, rng.integers(40, 196, 100), ax=left) is fig
    assert plot_length_histogram(rng.integers(40, 196, 100), ax=middle) is fig
    assert plot_word_attention(rng.dirichlet(np.ones(4), 10).T, ["sos", "a", "man", "eos"], ax=right,
                               caption="a man") is fig
    assert len(_bars(left)) == 50 and middle.patches and any(isinstance(im, AxesImage) for im in right.images)
    assert len(fig.axes) > 3  # the three panels, the histogram's seconds axis and the colour bar
    _renders(fig)
    with pytest.raises(T2MLabError, match="ax must be a matplotlib Axes"):
        plot_length_histogram([50, 60], ax=fig)
