"""Bad input to the bench, the ablation spec reader and the pictures: one clear sentence, nothing lost."""

from __future__ import annotations

import json
import time
from types import SimpleNamespace

import numpy as np
import pytest

from t2mlab import bench
from t2mlab.ablation import load_spec
from t2mlab.cli import main
from t2mlab.errors import T2MLabError
from t2mlab.skeleton import forward_kinematics, get_skeleton
from t2mlab.viz import raster
from t2mlab.viz.bvh import bvh_to_joints, read_bvh, write_bvh
from t2mlab.viz.plots import plot_loss_curves, plot_metric_bars, plot_posterior_differences
from t2mlab.viz.render3d import SkeletonScene, cli_render, render_motion

MAX_LINES = 100  # style.MAX_GRID_LINES: ground-grid lines per axis at most


def walking(T=8, metres=1.0) -> np.ndarray:
    """The t2m rest pose walking ``metres`` along +X. Shapes: -> (T, 22, 3)"""
    quat = np.zeros((T, 22, 4))
    quat[..., 0] = 1.0
    root = np.stack([np.linspace(0, metres, T), np.full(T, 0.95), np.zeros(T)], -1)
    return forward_kinematics(quat, root, None, get_skeleton("t2m"), official_chains=False)


def _one_line_error(argv, capsys) -> str:
    assert main([str(a) for a in argv]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and err.count("\n") == 0, err
    return err


# ----------------------------------------------------------------------------- 1. bench --compare


def test_compare_with_a_json_that_is_not_a_bench_report_fails_before_any_measurement(tmp_path, monkeypatch, capsys):
    results = {"records": [{"model": "run", "variant": "run", "seed": 0, "replication": 0, "metric": "fid", "value": 1.0}],
               "summary": []}  # an evaluate RESULTS.json
    (tmp_path / "RESULTS.json").write_text(json.dumps(results))

    def measured(*_a, **_k):
        raise AssertionError("the bench ran before the --compare file was checked")

    monkeypatch.setattr(bench, "run_bench", measured)
    with pytest.raises(T2MLabError, match=r"RESULTS\.json is not a bench report \(its records have no name/seconds\); "
                                          r"pass a BENCH\.json written by `python -m t2mlab bench`"):
        bench.cli_bench(tmp_path / "o" / "b.json", quick=True, compare=tmp_path / "RESULTS.json")
    err = _one_line_error(["bench", "--quick", "--out", tmp_path / "o" / "b.json", "--compare", tmp_path / "RESULTS.json"],
                          capsys)
    assert "not a bench report" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["RESULTS.json"]  # nothing written


@pytest.mark.parametrize("record", [
    {"seconds": 1.0},  # no name
    {"name": "features"},  # no seconds
    {"name": "features", "seconds": "fast"},
    {"name": "features", "seconds": True},
    {"name": 3, "seconds": 1.0},
    {"name": "features", "seconds": 1.0, "batch": "32"},
    {"name": "features", "seconds": 1.0, "batch": 1.5},
    {"name": "features", "seconds": 1.0, "preset": 7},
    {"name": "features", "seconds": 1.0, "baseline_seconds": "x"},
    "features",
])
def test_records_without_a_name_and_seconds_are_not_a_bench_report(tmp_path, record):
    (tmp_path / "x.json").write_text(json.dumps({"records": [record]}))
    with pytest.raises(T2MLabError, match="not a bench report"):
        bench.load_report(tmp_path / "x.json")
    good = {"records": [{"name": "features", "preset": None, "batch": 1, "seconds": 0.01}]}
    with pytest.raises(T2MLabError, match="records have no name/seconds"):
        bench.compare_reports(good, {"records": [record]})


def test_a_real_bench_report_still_loads_and_compares(tmp_path):
    rep = {"records": [{"name": "features", "preset": None, "batch": 1, "seconds": 0.02},
                       {"name": "train_vae", "preset": "paper", "batch": 32, "seconds": 2, "baseline_seconds": 4.0}]}
    (tmp_path / "old.json").write_text(json.dumps(rep))
    rows = bench.compare_reports(rep, bench.load_report(tmp_path / "old.json"))
    assert [r["ratio"] for r in rows] == [1.0, 1.0]


# ----------------------------------------------------------------------------- 2. text files that are not UTF-8


@pytest.mark.parametrize("content", [b"\xff\xfep\x00r\x00e\x00s\x00e\x00t\x00", b"\x93NUMPY\x01\x00v\x00{'descr': '<f8'}"])
def test_a_spec_that_is_not_utf8_text_is_one_clear_error(tmp_path, capsys, content):
    spec = tmp_path / "latin.toml"
    spec.write_bytes(content)
    with pytest.raises(T2MLabError, match=r"latin\.toml is not UTF-8 text .*save it as UTF-8 text, see "
                                          r"ablations/quick\.toml for the format"):
        load_spec(spec)
    from t2mlab.ablation.__main__ import main as ablate

    assert ablate([str(spec)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and err.count("\n") == 0 and "latin.toml" in err


def test_a_spec_in_utf8_with_non_ascii_text_still_loads(tmp_path):
    spec = tmp_path / "g.toml"
    spec.write_bytes('preset = "smoke"\nvariants = ["full"]\ndescription = "Ablation über z — café"\n'.encode("utf-8"))
    assert load_spec(spec).description == "Ablation über z — café"


@pytest.mark.parametrize("content", [b"\x93NUMPY\x01\x00v\x00{'descr': '<f8'}\x00\x00", b"\xff\xfeH\x00I\x00"])
def test_a_binary_or_non_utf8_file_is_not_a_bvh_text_file(tmp_path, content):
    path = tmp_path / "m.bvh"
    path.write_bytes(content)
    for read in (read_bvh, bvh_to_joints):
        with pytest.raises(T2MLabError, match=r"m\.bvh is not a BVH text file"):
            read(path)
    (tmp_path / "d.bvh").mkdir()
    with pytest.raises(T2MLabError, match="is a folder"):
        read_bvh(tmp_path / "d.bvh")


# ----------------------------------------------------------------------------- 3. bvh_to_joints scale


@pytest.mark.parametrize("scale", [0, 0.0, float("nan"), float("inf"), -1.0, -100, True, "100"])
def test_bvh_to_joints_refuses_a_scale_that_is_not_positive_and_finite(tmp_path, scale):
    write_bvh(walking(), tmp_path / "m.bvh", source="ik", scale=100.0)
    with pytest.raises(T2MLabError, match=r"scale must be a finite positive number \(1 for metres, 100 for a file in "
                                          r"centimetres\); got"):
        bvh_to_joints(tmp_path / "m.bvh", scale=scale)
    assert np.isfinite(bvh_to_joints(tmp_path / "m.bvh", scale=100.0)).all()


# ----------------------------------------------------------------------------- 4. absurd extents


@pytest.mark.parametrize("factor", [1e30, 1e9])
def test_joints_far_beyond_metres_are_refused_before_drawing(tmp_path, capsys, factor):
    np.save(tmp_path / "J.npy", walking() * factor)
    start = time.perf_counter()
    err = _one_line_error(["render", tmp_path / "J.npy", "--out", tmp_path / "o.png", "--renderer", "raster"], capsys)
    assert "m from the origin" in err and "metres" in err, err
    with pytest.raises(T2MLabError, match="from the origin"):
        raster.render_frames_raster(walking() * factor)
    assert time.perf_counter() - start < 5.0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["J.npy"]


def test_grid_step_is_the_fine_step_for_an_ordinary_floor_and_coarser_for_a_huge_one():
    from t2mlab.viz.style import MAX_GRID_LINES, grid_step

    assert MAX_GRID_LINES == MAX_LINES
    assert grid_step(5.0) == 0.5 and grid_step(50.0) == 0.5  # ordinary views keep the 0.5 m grid
    assert grid_step(51.0) == 1.0 and grid_step(2e30) * MAX_GRID_LINES >= 2e30


def test_the_ground_grid_has_a_bounded_number_of_lines_however_wide_the_view(monkeypatch):
    drawn = []
    monkeypatch.setattr(raster, "_thick_segment", lambda img, *a: drawn.append(a))
    pose = walking(1)[0]
    # a camera zoomed out to 1e-27 px/m sees a floor 1e30 m wide: it used to ask numpy for 1e30 grid lines
    cam = raster.RasterCamera(target=(0.0, 0.9, 0.0), scale=1e-27)
    img = raster.render_frame_raster(pose, camera=cam, size=(48, 64))
    assert img.shape == (48, 64, 3)
    assert 0 < len(drawn) <= 2 * (MAX_LINES + 3) * 8 + 21
    # a long walk framed whole (200 m) draws a coarser grid, not 1800 lines
    drawn.clear()
    raster.render_frames_raster(walking(4, metres=200.0), size=(48, 64), frames=[0], follow=False)
    assert 0 < len(drawn) <= 2 * (MAX_LINES + 3) * 8 + 21 + 3


def test_the_pyvista_floor_grid_is_bounded_too():
    pv = pytest.importorskip("pyvista")
    meshes = []
    scene = SimpleNamespace(plotter=SimpleNamespace(add_mesh=lambda mesh, **kw: meshes.append(mesh)))
    SkeletonScene._add_ground(scene, pv, walking(4, metres=5e3))
    grid = meshes[-1]
    assert grid.n_lines <= 2 * (MAX_LINES + 2)
    meshes.clear()
    SkeletonScene._add_ground(scene, pv, walking(4, metres=1.0))
    assert meshes[-1].n_lines == 11 + 9  # an ordinary walk keeps its 0.5 m grid: -2 .. 3 m in x, -2 .. 2 m in z


# ----------------------------------------------------------------------------- 5. --fps with a .png


def test_fps_with_a_png_is_refused_like_frame_with_a_gif(tmp_path, capsys):
    np.save(tmp_path / "m.npy", walking(4))
    with pytest.raises(T2MLabError, match=r"--fps sets the playback rate of a \.gif, \.mp4 or \.bvh, but x\.png is one "
                                          r"still frame; drop --fps or write a \.gif or \.mp4"):
        cli_render(tmp_path / "m.npy", tmp_path / "x.png", renderer="raster", fps=5)
    with pytest.raises(T2MLabError, match=r"fps=5 sets the playback rate of a \.gif or \.mp4, but y\.png"):
        render_motion(walking(4), tmp_path / "y.png", renderer="raster", fps=5)
    err = _one_line_error(["render", tmp_path / "m.npy", "--out", tmp_path / "x.png", "--fps", "5", "--renderer", "raster"],
                          capsys)
    assert "--fps" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.npy"]
    # where fps applies it is still taken, and a .png without it still renders
    assert cli_render(tmp_path / "m.npy", tmp_path / "x.bvh", fps=5) == 0
    assert "Frame Time: 0.2" in (tmp_path / "x.bvh").read_text()
    assert cli_render(tmp_path / "m.npy", tmp_path / "x.png", renderer="raster") == 0


# ----------------------------------------------------------------------------- 6. a folder as the loss CSV


def _run(tmp_path):
    run = tmp_path / "RUN"
    for stage in ("autoencoder", "length"):
        (run / stage).mkdir(parents=True)
        (run / stage / "losses.csv").write_text("step,epoch,length,split,loss\n1,0,,train,2.0\n2,0,,train,1.5\n")
    return run


def test_a_run_folder_as_the_loss_csv_names_the_stage_csvs_to_pass(tmp_path):
    run = _run(tmp_path)
    with pytest.raises(T2MLabError, match=r"RUN is a folder, not a CSV file; pass RUN/<stage>/losses\.csv") as err:
        plot_loss_curves(run)
    assert str(run / "autoencoder" / "losses.csv") in str(err.value) and "does not exist" not in str(err.value)
    (tmp_path / "empty").mkdir()
    with pytest.raises(T2MLabError, match=r"empty is a folder, not a CSV file; pass RUN/<stage>/losses\.csv\.$"):
        plot_loss_curves(tmp_path / "empty")


def test_a_stage_folder_stands_for_its_losses_csv(tmp_path):
    run = _run(tmp_path)
    fig = plot_loss_curves(run / "length")
    loss = [line for line in fig.axes[0].lines if line.get_label() == "loss"]
    assert len(loss) == 1 and list(loss[0].get_ydata()) == [2.0, 1.5]


def test_a_binary_file_as_the_loss_csv_is_one_clear_error(tmp_path):
    (tmp_path / "losses.csv").write_bytes(b"\x93NUMPY\x01\x00v\x00\xff\xfe")
    with pytest.raises(T2MLabError, match=r"losses\.csv is not UTF-8 text"):
        plot_loss_curves(tmp_path / "losses.csv")


def test_render_motion_checks_its_output_path_before_drawing():
    for out, message in ((None, "the picture needs a file name, got None"),
                         ("/proc/t2mlab.png", "the picture /proc/t2mlab.png cannot be written")):
        with pytest.raises(T2MLabError, match=message):
            render_motion(walking(), out, renderer="raster")


@pytest.mark.parametrize("bad", [None, 3])
def test_tables_and_motions_of_the_wrong_kind_are_one_clear_error(bad):
    with pytest.raises(T2MLabError, match=r"loss data must be a CSV path, rows \(dicts\) or a dict of columns"):
        plot_loss_curves(bad)
    with pytest.raises(T2MLabError, match="metric data must be a CSV path"):
        plot_metric_bars(bad)
    with pytest.raises(T2MLabError, match=r"posteriors must be \{variant: samples\} or a list of comparisons"):
        plot_posterior_differences(bad)
    with pytest.raises(T2MLabError, match="motions must be one motion array or a list of them"):
        raster.filmstrip(bad)
