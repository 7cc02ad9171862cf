"""The OpenGL-free renderer: exact pixels, joints where the camera puts them, filmstrip layout."""

import hashlib
from types import SimpleNamespace

import numpy as np
import pytest

from t2mlab.errors import T2MLabError
from t2mlab.skeleton import forward_kinematics, get_skeleton
from t2mlab.viz.raster import (RasterCamera, caption_band, filmstrip, fit_camera, keyframe_indices, render_frame_raster, render_frames_raster,
                               render_panels_raster, split_width, wrap_caption)
from t2mlab.viz.style import PART_COLOURS, TRAJECTORY_COLOUR, joint_colours

WHITE = np.array([255, 255, 255], np.uint8)


def rest_pose(root=(0.0, 0.95, 0.0)) -> np.ndarray:
    """The t2m target skeleton in its rest pose (arms down, facing +Z). Shapes: -> (22, 3)"""
    quat = np.zeros((22, 4))
    quat[:, 0] = 1.0
    return forward_kinematics(quat, np.array(root), None, get_skeleton("t2m"))


def walking(T=40) -> np.ndarray:
    """The rest pose translated 3 m along +X over T frames. Shapes: -> (T, 22, 3)"""
    return rest_pose()[None] + np.linspace(0, 3.0, T)[:, None, None] * np.array([1.0, 0.0, 0.0])


def one_arm_out(T=12) -> np.ndarray:
    """The rest pose with the right arm held straight out sideways (the body's extent is far
    off the root, on one side), walking 1 m along +Z. Shapes: -> (T, 22, 3)"""
    pose = rest_pose()
    pose[19] = (-0.45, 1.16, 0.0)  # right elbow
    pose[21] = (-0.75, 1.16, 0.0)  # right wrist
    return pose[None] + np.linspace(0, 1.0, T)[:, None, None] * np.array([0.0, 0.0, 1.0])


def test_tiny_two_joint_figure_is_exactly_the_hand_computed_pixels():
    # A vertical 4 m bone seen orthographically head-on at 1 px/m in a 10x10 image centred on
    # the origin: rows 5 -/+ 2 => rows 3..7 of column 5, nothing else.
    skel = SimpleNamespace(parents=(-1, 0), bones=((0, 1),), body_part=lambda j: "spine")
    cam = RasterCamera(projection="orthographic", azimuth=0.0, elevation=0.0, target=(0.0, 0.0, 0.0), scale=1.0)
    img = render_frame_raster(np.array([[0.0, -2.0, 0.0], [0.0, 2.0, 0.0]]), skeleton=skel, camera=cam, size=(10, 10),
                              bone_width=1, joint_radius=0, ground=False)
    expected = np.full((10, 10, 3), 255, np.uint8)
    expected[3:8, 5] = PART_COLOURS["spine"]
    np.testing.assert_array_equal(img, expected)


def test_raster_output_of_the_rest_pose_is_byte_exact():
    cam = RasterCamera(azimuth=30, elevation=15, target=(0, 0.9, 0), scale=100)
    img = render_frame_raster(rest_pose(), camera=cam, size=(240, 320))
    assert img.shape == (240, 320, 3) and img.dtype == np.uint8
    assert hashlib.sha256(img.tobytes()).hexdigest() == "7af9aebced26a92b82ee8b6c5a6106096a1668d5193ef9115f412a0f54fb1353"
    np.testing.assert_array_equal(img, render_frame_raster(rest_pose(), camera=cam, size=(240, 320)))


@pytest.mark.parametrize("projection", ["orthographic", "perspective"])
def test_pixels_at_projected_joints_have_that_joints_colour(projection):
    pose = rest_pose()
    size = (240, 320)
    cam = fit_camera(pose, size, projection=projection, azimuth=60, elevation=10)
    img = render_frame_raster(pose, camera=cam, size=size, joint_radius=3)
    rows, cols, depth = cam.project(pose, size)
    jcol = (joint_colours(get_skeleton("t2m")).astype(float) * 0.7).astype(np.uint8)
    checked = 0
    for j in range(22):
        # Only joints with no nearer joint within the disc radius can be checked for colour.
        near = [k for k in range(22) if k != j and depth[k] <= depth[j] and np.hypot(rows[k] - rows[j], cols[k] - cols[j]) < 7]
        r, c = int(round(rows[j])), int(round(cols[j]))
        assert not np.array_equal(img[r, c], WHITE), f"joint {j} is not drawn"
        if not near:
            np.testing.assert_array_equal(img[r, c], jcol[j])
            checked += 1
    assert checked >= 10
    assert (img != 255).any(-1).mean() > 0.02  # not blank


def test_perspective_shrinks_with_distance_and_centres_the_target():
    cam = RasterCamera(projection="perspective", azimuth=0, elevation=0, target=(0, 1, 0), distance=4.0, fov=40)
    rows, cols, _ = cam.project(np.array([[0, 1, 0], [0, 2, 0], [0, 1, -4], [0, 2, -4]]), (200, 200))
    assert (rows[0], cols[0]) == (100.0, 100.0)
    near_len, far_len = rows[0] - rows[1], rows[2] - rows[3]
    assert near_len == pytest.approx(2 * far_len)  # twice as far => half as long


def test_front_view_puts_the_bodys_left_on_the_image_right():
    pose = rest_pose()
    cam = fit_camera(pose, (200, 200), azimuth=0, elevation=0)
    _, cols, _ = cam.project(pose, (200, 200))
    assert cols[20] > cols[0] > cols[21]  # left wrist right of the pelvis, right wrist left


def test_frames_follow_the_root_with_one_zoom():
    frames = render_frames_raster(walking(10), size=(80, 60), ground=False)
    assert frames.shape == (10, 80, 60, 3)
    centres = [np.nonzero((f != 255).any(-1))[1].mean() for f in frames]
    assert np.allclose(centres, centres[0], atol=1.0)  # the body stays centred as it walks 3 m


def test_filmstrip_tiles_one_row_per_motion_with_caption_bands(hml3d_fixture):
    feats = np.load(hml3d_fixture / "new_joint_vecs_012314.npy")
    strip = filmstrip([walking(40), feats], n_keyframes=4, tile_size=(60, 40), padding=2, captions=["walks", "tennis serve"])
    band = 22
    assert strip.shape == (2 * (band + 60 + 4), 4 * 40 + 5 * 2, 3) and strip.dtype == np.uint8  # montage shares padding
    for row in range(2):
        top = row * (band + 64) + band
        for k in range(4):
            tile = strip[top + 2 : top + 62, 2 + k * 42 : 2 + k * 42 + 40]
            assert (tile != 255).any(-1).mean() > 0.02, f"tile {row},{k} is blank"
        assert (strip[row * (band + 64) : top] < 128).any()  # caption text drawn


def test_filmstrip_without_captions_has_exact_grid_size_and_keyframes():
    strip = filmstrip(walking(31), n_keyframes=5, tile_size=(50, 30), padding=1)
    assert strip.shape == (52, 5 * 30 + 6, 3)
    assert keyframe_indices(31, 5).tolist() == [0, 8, 15, 22, 30]


def test_bad_inputs_raise_one_clear_error():
    with pytest.raises(T2MLabError, match="joints"):
        render_frame_raster(np.zeros((22, 2)))
    with pytest.raises(T2MLabError, match="NaN"):
        render_frame_raster(np.full((22, 3), np.nan))
    with pytest.raises(T2MLabError, match="one caption per motion"):
        filmstrip([walking(5)], 2, captions=["a", "b"])
    with pytest.raises(T2MLabError, match="projection"):
        RasterCamera(projection="fisheye")


LONG_CAPTION = "a person walks forward and waves the left hand, then turns around and walks back to where they started"


@pytest.mark.parametrize("width, n", [(640, 3), (641, 3), (640, 7), (100, 1)])
def test_side_by_side_panels_fill_exactly_the_requested_size(width, n):
    assert sum(split_width(width, n)) == width and max(split_width(width, n)) - min(split_width(width, n)) <= 1
    frames = render_panels_raster([walking(6)] * n, [LONG_CAPTION] + [""] * (n - 1), size=(96, width), frames=[0, 5])
    assert frames.shape == (2, 96, width, 3) and frames.dtype == np.uint8  # 640 / 3 used to give 639


@pytest.mark.parametrize("projection", ["orthographic", "perspective"])
@pytest.mark.parametrize("follow", [True, False])
def test_an_arm_held_out_to_one_side_stays_inside_every_panel(projection, follow):
    # The camera follows the root, but the body's extent is mostly on one side of it: framing the
    # body's bounding box and then centring on the root used to cut the hand off at the panel edge.
    def skeleton_on_border(img):  # (F, h, w, 3); no ground and no caption: what is not white or the root path is the body
        border = np.concatenate([img[:, 0], img[:, -1], img[:, :, 0], img[:, :, -1]], axis=1)  # (F, 2h + 2w, 3)
        return ((border != 255).any(-1) & (border != TRAJECTORY_COLOUR).any(-1)).any()

    H, W, n = 120, 240, 3
    frames = render_panels_raster([one_arm_out()] * n, size=(H, W), ground=False, follow=follow, projection=projection)
    edges = np.cumsum([0] + split_width(W, n))
    for a, b in zip(edges[:-1], edges[1:]):
        assert not skeleton_on_border(frames[:, :, a:b]), f"skeleton pixels on the edge of panel {a}:{b}"
        assert (frames[:, :, a:b] != 255).any(-1).mean() > 0.01  # and the figure is drawn, not zoomed away
    # the same holds for one motion and for render_frames_raster's following camera
    assert not skeleton_on_border(render_frames_raster(one_arm_out(), size=(H, 80), ground=False, projection=projection))


def test_panels_share_one_zoom_so_equal_motions_are_drawn_the_same_size():
    frames = render_panels_raster([one_arm_out(), walking(12)], size=(100, 200), frames=[0], ground=False)
    heights = [np.ptp(np.nonzero((frames[0, :, a : a + 100] != 255).any(-1))[0]) for a in (0, 100)]
    assert heights[0] == pytest.approx(heights[1], abs=2)  # same body height in both panels


def test_a_long_caption_is_wrapped_whole_within_the_width():
    from matplotlib.backends.backend_agg import RendererAgg
    from matplotlib.font_manager import FontProperties

    lines = wrap_caption(LONG_CAPTION, 213, fontsize=10)
    assert len(lines) >= 3 and " ".join(lines) == LONG_CAPTION  # every word, in order, none cut
    renderer = RendererAgg(1, 1, 100)
    assert all(renderer.get_text_width_height_descent(s, FontProperties(size=10), ismath=False)[0] <= 213 - 8 for s in lines)
    assert wrap_caption(LONG_CAPTION, 10_000) == [LONG_CAPTION]
    word = "supercalifragilisticexpialidocious"
    pieces = wrap_caption(word, 60)
    assert len(pieces) > 1 and "".join(pieces) == word  # a word wider than a line is split, not dropped
    cut = wrap_caption(LONG_CAPTION, 213, max_lines=2)
    assert len(cut) == 2 and cut[0] == lines[0] and cut[1].endswith("\u2026")


def test_one_caption_spans_all_panels_and_pushes_the_figures_down():
    H, W = 200, 600
    frames = render_panels_raster([walking(4)] * 3, [LONG_CAPTION, "", ""], size=(H, W), frames=[0], ground=False)
    lines = wrap_caption(LONG_CAPTION, W, fontsize=10)
    band = caption_band(lines, W, fontsize=10)
    np.testing.assert_array_equal(frames[0, : band.shape[0]], band)  # the caption across the whole width
    ink = np.nonzero((band < 128).any(-1))[1]
    assert ink.max() > W // 3 and ink.max() < W - 4  # it runs past the first panel and is not cut at the edge
    # below the band: the same figures as with no caption, in a drawing area shorter by the band
    below = render_panels_raster([walking(4)] * 3, size=(H - band.shape[0], W), frames=[0], ground=False)
    np.testing.assert_array_equal(frames[0, band.shape[0] :], below[0])


def test_different_captions_each_wrap_over_their_own_panel():
    W = 600
    captions = ["walks", LONG_CAPTION, "jumps"]
    frames = render_panels_raster([walking(4)] * 3, captions, size=(300, W), frames=[0], ground=False)
    widths = split_width(W, 3)
    n_lines = max(len(wrap_caption(c, w)) for c, w in zip(captions, widths))
    bands = np.concatenate([caption_band(wrap_caption(c, w), w, n_lines=n_lines) for c, w in zip(captions, widths)], axis=1)
    np.testing.assert_array_equal(frames[0, : bands.shape[0]], bands)
    assert n_lines >= 3


def test_side_by_side_rendering_is_deterministic():
    args = ([one_arm_out(), walking(8)], ["one arm out", "walks"])
    a = render_panels_raster(*args, size=(90, 161), frames=[0, 7])
    np.testing.assert_array_equal(a, render_panels_raster(*args, size=(90, 161), frames=[0, 7]))


def test_render_motion_raster_writes_the_window_size_for_several_motions(tmp_path):
    from PIL import Image

    from t2mlab.viz.render3d import render_motion

    render_motion([walking(6), one_arm_out(6), walking(6)], tmp_path / "three.png", caption=LONG_CAPTION, renderer="raster",
                  window_size=(640, 480))
    with Image.open(tmp_path / "three.png") as img:
        assert img.size == (640, 480)


def test_panels_refuse_pictures_too_small_to_hold_them():
    with pytest.raises(T2MLabError, match="cannot hold 4 panels"):
        split_width(7, 4)
    with pytest.raises(T2MLabError, match="one caption per motion"):
        render_panels_raster([walking(3)] * 2, ["a", "b", "c"], size=(60, 80))
    with pytest.raises(T2MLabError, match="frames must be indices"):
        render_panels_raster([walking(3)], size=(60, 80), frames=[3])
