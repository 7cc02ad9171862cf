"""The OpenGL-free renderer: exact pixels, joints where the camera puts them, filmstrip layout."""

import hashlib
from types import SimpleNamespace

import numpy as np
import pytest

from t2mlab.errors import T2MLabError
from t2mlab.skeleton import forward_kinematics, get_skeleton
from t2mlab.viz.raster import RasterCamera, filmstrip, fit_camera, keyframe_indices, render_frame_raster, render_frames_raster
from t2mlab.viz.style import PART_COLOURS, joint_colours

WHITE = np.array([255, 255, 255], np.uint8)


def rest_pose(root=(0.0, 0.95, 0.0)) -> np.ndarray:
    """The t2m target skeleton in its rest pose (arms down, facing +Z). Shapes: -> (22, 3)"""
    quat = np.zeros((22, 4))
    quat[:, 0] = 1.0
    return forward_kinematics(quat, np.array(root), None, get_skeleton("t2m"))


def walking(T=40) -> np.ndarray:
    """The rest pose translated 3 m along +X over T frames. Shapes: -> (T, 22, 3)"""
    return rest_pose()[None] + np.linspace(0, 3.0, T)[:, None, None] * np.array([1.0, 0.0, 0.0])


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
