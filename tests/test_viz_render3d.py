"""PyVista rendering off-screen (skipped, with the reason, where no OpenGL context can be made),
the command-line entry point's checks, and the clear error when OpenGL is missing."""

import numpy as np
import pytest
from PIL import Image

from t2mlab.errors import T2MLabError
from t2mlab.skeleton import forward_kinematics, get_skeleton
from t2mlab.viz import render3d
from t2mlab.viz.bvh import bvh_to_joints
from t2mlab.viz.render3d import cli_render, opengl_status, render_motion

GL_OK, GL_REASON = opengl_status()
needs_gl = pytest.mark.skipif(not GL_OK, reason=f"no OpenGL context for off-screen VTK: {GL_REASON}")


def walking(T=12) -> np.ndarray:
    """The t2m rest pose moving 1 m along +Z, swinging its left arm. Shapes: -> (T, 22, 3)"""
    quat = np.zeros((T, 22, 4))
    quat[..., 0] = 1.0
    swing = np.linspace(-0.8, 0.8, T)
    quat[:, 16] = np.stack([np.cos(swing / 2), np.sin(swing / 2), 0 * swing, 0 * swing], -1)  # about +X
    root = np.stack([np.zeros(T), np.full(T, 0.95), np.linspace(0, 1, T)], -1)
    return forward_kinematics(quat, root, None, get_skeleton("t2m"), official_chains=False)


def _side_pixels(img: np.ndarray, side: str) -> np.ndarray:
    """Mask of shaded pixels of the body's left (blues) or right (reds / oranges) side."""
    r, b = img[..., 0].astype(int), img[..., 2].astype(int)
    return (b - r > 60) if side == "left" else (r - b > 60)


@needs_gl
def test_png_is_640x480_and_shows_both_sides_of_the_body(tmp_path):
    info = render_motion(walking(), tmp_path / "m.png", caption="a person walks forward")
    img = np.asarray(Image.open(tmp_path / "m.png").convert("RGB"))
    assert img.shape == (480, 640, 3) and info["frames"] == 1
    left, right = _side_pixels(img, "left"), _side_pixels(img, "right")
    assert left.sum() > 500 and right.sum() > 500
    # The followed skeleton stands near the image centre, and its limbs span most of its height.
    cols = np.nonzero(left | right)[1]
    rows = np.nonzero(left | right)[0]
    assert 220 < cols.mean() < 420 and rows.max() - rows.min() > 150


@needs_gl
def test_gif_has_one_frame_per_motion_frame_at_20_fps(tmp_path):
    info = render_motion(walking(12), tmp_path / "m.gif", window_size=(320, 240))
    with Image.open(tmp_path / "m.gif") as gif:
        assert gif.n_frames == 12 == info["frames"]
        assert gif.size == (320, 240)
        assert gif.info["duration"] == 50  # ms: 20 fps
        gif.seek(0)
        first = np.asarray(gif.convert("RGB")).copy()
        gif.seek(11)
        last = np.asarray(gif.convert("RGB"))
    assert np.abs(first.astype(int) - last).sum() > 0  # the arm swings


@needs_gl
def test_mp4_frame_count(tmp_path):
    import imageio.v3 as iio

    info = render_motion(walking(10), tmp_path / "m.mp4", window_size=(320, 240))
    frames = list(iio.imiter(tmp_path / "m.mp4", plugin="FFMPEG"))
    assert len(frames) == 10 == info["frames"] and frames[0].shape == (240, 320, 3)


@needs_gl
def test_side_by_side_motions_each_get_a_panel(tmp_path):
    still = np.repeat(walking(1), 5, axis=0)
    render_motion([walking(5), still], tmp_path / "pair.png", caption=["real", "generated"], frame=4, window_size=(640, 480))
    img = np.asarray(Image.open(tmp_path / "pair.png").convert("RGB"))
    assert _side_pixels(img[:, :320], "left").sum() > 200 and _side_pixels(img[:, 320:], "left").sum() > 200


def test_raster_renderer_writes_a_gif_without_opengl(tmp_path):
    info = render_motion(walking(6), tmp_path / "r.gif", renderer="raster", window_size=(160, 120))
    with Image.open(tmp_path / "r.gif") as gif:
        assert gif.n_frames == 6 == info["frames"] and gif.size == (160, 120)


def test_cli_render_rejects_other_shapes_suffixes_and_missing_files(tmp_path):
    bad = tmp_path / "bad.npy"
    np.save(bad, np.zeros((10, 7)))
    with pytest.raises(T2MLabError, match=r"joints \(T, 22, 3\) or features \(T, 263\)"):
        cli_render(bad, tmp_path / "x.png")
    with pytest.raises(T2MLabError, match=r"\.png, \.gif, \.mp4 or \.bvh"):
        cli_render(bad, tmp_path / "x.jpg")
    with pytest.raises(T2MLabError, match="does not exist"):
        cli_render(tmp_path / "missing.npy", tmp_path / "x.png")
    joints = tmp_path / "walk.npy"
    np.save(joints, walking(5))
    assert cli_render(joints, tmp_path / "walk.gif", renderer="raster") == 0
    assert len(bvh_to_joints(tmp_path / "walk.bvh")) == 5 if cli_render(joints, tmp_path / "walk.bvh") == 0 else False


def test_cli_render_names_the_kit_shapes_and_prints_a_kit_bvh_residual_in_millimetres(tmp_path, capsys):
    # a KIT-ML motion in millimetres (as KIT-ML ships them) whose root children bend (a residual)
    kit = get_skeleton("kit")
    T = 10
    quat = np.zeros((T, 21, 4))
    quat[..., 0] = 1.0
    bend = np.linspace(0.0, 0.6, T)
    quat[:, 1] = np.stack([np.cos(bend / 2), 0 * bend, 0 * bend, np.sin(bend / 2)], -1)  # BP leans (about +Z)
    root = np.stack([np.zeros(T), np.full(T, 0.9), np.linspace(0, 1, T)], -1)
    metres = forward_kinematics(quat, root, kit.raw_offsets * 0.2, kit, official_chains=False)
    np.save(tmp_path / "kit.npy", metres * 1000.0)
    from t2mlab.viz.bvh import write_bvh

    residual = write_bvh(metres, tmp_path / "m.bvh", skeleton="kit", offsets="mean")["residual_m"]
    assert residual > 1e-3
    assert cli_render(tmp_path / "kit.npy", tmp_path / "kit.bvh") == 0
    out = capsys.readouterr().out
    assert f"largest rigid-fit residual {residual * 1000:.2f} mm" in out  # not 1000 times that
    assert "millimetres written as metres" in out and "Frame Time: 0.08000000" in (tmp_path / "kit.bvh").read_text()
    bad = tmp_path / "bad.npy"
    np.save(bad, np.zeros((10, 7)))
    with pytest.raises(T2MLabError, match=r"joints \(T, 21, 3\) or features \(T, 251\) \(KIT-ML\)"):
        cli_render(bad, tmp_path / "x.png")


def test_cli_render_accepts_features(tmp_path, hml3d_fixture):
    feats = hml3d_fixture / "new_joint_vecs_012314.npy"
    assert cli_render(feats, tmp_path / "clip.bvh") == 0 and (tmp_path / "clip.bvh").read_text().startswith("HIERARCHY")
    short = tmp_path / "short.npy"
    np.save(short, np.load(feats)[:8])
    assert cli_render(short, tmp_path / "short.gif", renderer="raster") == 0


def test_missing_opengl_gives_one_sentence_naming_the_package_and_the_raster_renderer(monkeypatch, tmp_path):
    monkeypatch.setattr(render3d, "_GL_STATUS", (False, "eglInitialize failed"))
    with pytest.raises(T2MLabError) as err:
        render_motion(walking(3), tmp_path / "m.png")
    msg = str(err.value)
    assert "apt-get install libegl1" in msg and "t2mlab.viz.raster" in msg and "eglInitialize failed" in msg


def _executed_notebook(tmp_path, *sources):
    """A notebook of code cells run in a real kernel, with a 6-frame walk saved as ``m.npy``."""
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    np.save(tmp_path / "m.npy", walking(6))
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell(src.replace("MOTION_NPY", repr(str(tmp_path / "m.npy")))) for src in sources]
    nbclient.NotebookClient(nb, timeout=120, kernel_name="python3").execute()
    return nb


@pytest.mark.slow
@needs_gl
def test_executed_notebook_keeps_a_png_of_the_scene_and_of_a_figure(tmp_path):
    nb = _executed_notebook(
        tmp_path,
        "import numpy as np\nfrom t2mlab.viz import show_motion, plot_length_histogram\n"
        "motion = np.load(MOTION_NPY)\nshow_motion(motion, 'a person walks', jupyter_backend='static')",
        "plot_length_histogram(np.arange(40, 196))",
    )
    for cell in nb.cells:
        assert any("image/png" in out.get("data", {}) for out in cell.outputs), cell.source


@pytest.mark.slow
@needs_gl
def test_interactive_jupyter_backend_shows_a_live_widget_not_a_picture(tmp_path):
    nb = _executed_notebook(
        tmp_path,
        "import numpy as np\nfrom t2mlab.viz import show_motion\n"
        "motion = np.load(MOTION_NPY)\nshow_motion(motion, 'a person walks', jupyter_backend='trame')",
    )
    views = [out for out in nb.cells[0].outputs if "application/vnd.jupyter.widget-view+json" in out.get("data", {})]
    assert views, f"the trame backend produced no interactive widget: {nb.cells[0].outputs}"


def _batch(tmp_path, lengths=(5, 3)):
    """A batch as ``generate`` writes it: joints (n, T, 22, 3) holding the last pose, and OUT_lengths.npy."""
    T = max(lengths)
    joints = np.stack([np.concatenate([walking(L), np.repeat(walking(L)[-1:], T - L, 0)]) for L in lengths])
    np.save(tmp_path / "walk.npy", joints.astype(np.float32))
    np.save(tmp_path / "walk_lengths.npy", np.array(lengths, dtype=np.int64))
    (tmp_path / "walk.json").write_text("{}")  # a hand-made set's record: no checksums to compare
    return tmp_path / "walk.npy"


def test_cli_render_draws_a_generate_batch_side_by_side_cropped_to_its_lengths(tmp_path, monkeypatch):
    seen = {}
    monkeypatch.setattr(render3d, "render_motion", lambda m, out, cap, **kw: seen.update(m=m, kw=kw)
                        or {"path": str(out), "frames": 1, "seconds": 1.0, "frames_per_second": 1.0})
    path = _batch(tmp_path)
    assert cli_render(path, tmp_path / "b.gif", renderer="raster") == 0
    assert [len(m) for m in seen["m"]] == [5, 3]  # cropped, not the padded 5 and 5
    assert cli_render(path, tmp_path / "one.png", renderer="raster", index=1) == 0
    assert seen["m"].shape == (3, 22, 3)
    with pytest.raises(T2MLabError, match="--index K"):
        cli_render(path, tmp_path / "b.bvh")
    assert cli_render(path, tmp_path / "b.bvh", index=1) == 0 and len(bvh_to_joints(tmp_path / "b.bvh")) == 3
    with pytest.raises(T2MLabError, match="outside the batch"):
        cli_render(path, tmp_path / "b.png", index=2)


def test_a_batch_without_its_lengths_file_is_drawn_whole_with_a_warning(tmp_path, monkeypatch):
    seen = {}
    monkeypatch.setattr(render3d, "render_motion", lambda m, out, cap, **kw: seen.update(m=m)
                        or {"path": str(out), "frames": 1, "seconds": 1.0, "frames_per_second": 1.0})
    path = _batch(tmp_path)
    (tmp_path / path.name.replace(".npy", "_lengths.npy")).unlink()
    with pytest.warns(UserWarning, match="no lengths file beside it .* padding included"):
        assert cli_render(path, tmp_path / "b.gif", renderer="raster") == 0
    assert [len(m) for m in seen["m"]] == [5, 5]


def test_cli_render_batch_really_renders(tmp_path):
    info_path = tmp_path / "b.gif"
    assert cli_render(_batch(tmp_path), info_path, renderer="raster") == 0
    assert Image.open(info_path).n_frames == 5


@pytest.mark.parametrize("fps", [float("nan"), 1e-9, float("inf"), 0, -5, 1000, "20", True])
@pytest.mark.parametrize("suffix", [".gif", ".bvh"])
def test_bad_fps_is_a_clear_error_and_writes_nothing(tmp_path, fps, suffix):
    np.save(tmp_path / "m.npy", walking(4))
    with pytest.raises(T2MLabError, match="fps"):
        cli_render(tmp_path / "m.npy", tmp_path / f"x{suffix}", renderer="raster", fps=fps)
    if suffix == ".gif":
        with pytest.raises(T2MLabError, match="fps"):
            render_motion(walking(4), tmp_path / "y.gif", renderer="raster", fps=fps)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.npy"]


def test_mocap_rates_suit_bvh_and_mp4_but_a_gif_stops_at_100_fps(tmp_path):
    np.save(tmp_path / "m.npy", walking(4))
    assert cli_render(tmp_path / "m.npy", tmp_path / "x.bvh", fps=120) == 0
    assert "Frame Time: 0.008333" in (tmp_path / "x.bvh").read_text()
    with pytest.raises(T2MLabError, match="outside 0.1 to 100 frames per second for a GIF"):
        cli_render(tmp_path / "m.npy", tmp_path / "x.gif", renderer="raster", fps=120)


def test_options_that_do_not_apply_to_the_output_are_errors(tmp_path):
    np.save(tmp_path / "m.npy", walking(4))
    with pytest.raises(T2MLabError, match="--frame picks the one frame of a .png"):
        cli_render(tmp_path / "m.npy", tmp_path / "x.gif", renderer="raster", frame=2)
    with pytest.raises(T2MLabError, match="frame=2 picks the one frame of a .png"):
        render_motion(walking(4), tmp_path / "x.mp4", renderer="raster", frame=2)
    with pytest.raises(T2MLabError, match="no place for a caption"):
        cli_render(tmp_path / "m.npy", tmp_path / "x.bvh", caption="a walk")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.npy"]


def test_frame_help_says_what_the_code_draws():
    from t2mlab.cli import build_parser

    render = build_parser()._subparsers._group_actions[0].choices["render"]
    help_text = render.format_help()
    assert "middle" in help_text and "keyframe" not in help_text
