"""A renderer without OpenGL: stick figures drawn with ``skimage.draw``, and keyframe filmstrips.

For thumbnails, tests and machines where no OpenGL context can be made (``render3d`` needs
one). It projects joints with an orthographic or a pinhole camera, draws the ground grid,
bones (filled quads) and joints (discs) far-to-near, with no anti-aliasing, so the output is
deterministic pixel for pixel for a given numpy. ``filmstrip`` lays keyframes of one or more
motions out with ``skimage.util.montage``, one motion per row, like the keyframe strips of
the paper's Figures 4 and 6 (Sec. 5.1, 5.3).

Camera convention (HumanML3D is Y up, metres, and a clip's first frame faces +Z with its
left side at +X): ``azimuth`` turns the camera about +Y, 0 puts it on the +Z axis looking
at the body's front (so the body's left appears on the image's right), 90 on +X (a side
view of the left side); ``elevation`` raises it above the floor.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Sequence

import numpy as np
from skimage import draw
from skimage.util import montage

from t2mlab.errors import T2MLabError
from t2mlab.viz.style import GROUND_COLOUR, TRAJECTORY_COLOUR, as_joints, bone_colours, grid_step, joint_colours, resolve_skeleton, skeleton_bones

_NEAR = 0.05  # metres: perspective points closer than this to the camera are not drawn


@dataclass(frozen=True)
class RasterCamera:
    """Where the picture is taken from; ``project`` maps world points to pixel rows/cols."""

    projection: str = "orthographic"  # or "perspective"
    azimuth: float = 30.0  # degrees about +Y; 0 = in front of a +Z-facing body
    elevation: float = 15.0  # degrees above the horizon
    target: tuple[float, float, float] = (0.0, 0.9, 0.0)  # world point at the image centre
    scale: float = 100.0  # orthographic: pixels per metre
    distance: float = 4.0  # perspective: metres from camera to target
    fov: float = 40.0  # perspective: vertical field of view, degrees

    def __post_init__(self):
        if self.projection not in ("orthographic", "perspective"):
            raise T2MLabError(f"unknown projection {self.projection!r}; use 'orthographic' or 'perspective'.")

    def basis(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Unit (right, up, forward) vectors of the camera in world coordinates."""
        az, el = np.radians(self.azimuth), np.radians(self.elevation)
        forward = -np.array([np.cos(el) * np.sin(az), np.sin(el), np.cos(el) * np.cos(az)])
        right = np.cross(forward, [0.0, 1.0, 0.0])
        right /= np.linalg.norm(right)
        up = np.cross(right, forward)
        return right, up, forward

    def project(self, points: np.ndarray, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pixel (row, col) floats and depth along the view of world points.

        Shapes: points (N, 3) -> rows (N,), cols (N,), depth (N,)
        """
        H, W = size
        right, up, forward = self.basis()
        rel = np.asarray(points, dtype=np.float64) - np.asarray(self.target, dtype=np.float64)  # (N, 3)
        if self.projection == "orthographic":
            u, v, depth = rel @ right * self.scale, rel @ up * self.scale, rel @ forward
        else:
            rel = rel + forward * self.distance  # relative to the camera centre
            depth = rel @ forward
            focal = (H / 2.0) / np.tan(np.radians(self.fov) / 2.0)
            safe = np.where(depth > _NEAR, depth, np.nan)  # behind the camera -> NaN, dropped later
            u, v = focal * (rel @ right) / safe, focal * (rel @ up) / safe
        return H / 2.0 - v, W / 2.0 + u, depth


def fit_camera(
    joints: np.ndarray,
    size: tuple[int, int] = (240, 320),
    *,
    projection: str = "orthographic",
    azimuth: float = 30.0,
    elevation: float = 15.0,
    margin: float = 0.1,
    fov: float = 40.0,
) -> RasterCamera:
    """A camera that frames every point of ``joints`` with a ``margin`` (fraction of the image).

    Shapes: joints (..., 3)
    """
    pts = np.asarray(joints, dtype=np.float64).reshape(-1, 3)  # (N, 3)
    lo, hi = pts.min(0), pts.max(0)
    target = tuple(float(x) for x in (lo + hi) / 2.0)
    H, W = size
    cam = RasterCamera(projection="orthographic", azimuth=azimuth, elevation=elevation, target=target, scale=1.0)
    rows, cols, _ = cam.project(pts, size)
    half_u = max(float(np.abs(cols - W / 2.0).max()), 1e-3)  # metres, at scale 1
    half_v = max(float(np.abs(rows - H / 2.0).max()), 1e-3)
    scale = (1.0 - margin) * min((W / 2.0) / half_u, (H / 2.0) / half_v)
    if projection == "orthographic":
        return replace(cam, scale=scale)
    # Perspective: back off until the orthographic frame's half-height fills the field of view.
    half_height_m = (H / 2.0) / scale
    distance = half_height_m / np.tan(np.radians(fov) / 2.0) + float(np.linalg.norm(hi - lo)) / 2.0
    return replace(cam, projection="perspective", distance=float(distance), fov=fov)


def follow_cameras(
    motion: np.ndarray,
    size: tuple[int, int] = (240, 320),
    *,
    frames: Sequence[int] | None = None,
    scale: float | None = None,
    **camera_kwargs: Any,
) -> list[RasterCamera]:
    """One camera per frame, all with the same zoom, each centred on that frame's root (x, z).

    The zoom (``scale``) defaults to the largest that fits the body in every listed frame.

    Shapes: motion (T, J, 3)
    """
    motion = np.asarray(motion, dtype=np.float64)
    frames = list(range(len(motion))) if frames is None else [int(f) for f in frames]
    y_mid = float(motion[frames, :, 1].min() + motion[frames, :, 1].max()) / 2.0
    cams = []
    for f in frames:
        centred = motion[f] - np.array([motion[f, 0, 0], 0.0, motion[f, 0, 2]])  # (J, 3) root at x=z=0
        # Fit the body together with a vertical extent shared by all frames (stable floor line).
        extent = np.concatenate([centred, [[0.0, motion[frames, :, 1].min(), 0.0], [0.0, motion[frames, :, 1].max(), 0.0]]])
        cams.append(fit_camera(extent, size, **camera_kwargs))
    zoom = min(c.scale for c in cams) if scale is None else float(scale)
    out = []
    for f, c in zip(frames, cams):
        target = (float(motion[f, 0, 0]), y_mid, float(motion[f, 0, 2]))
        out.append(replace(c, target=target, scale=zoom, distance=max(x.distance for x in cams)))
    return out


def _thick_segment(img, r0, c0, r1, c1, width, colour):
    H, W = img.shape[:2]
    if width <= 1:
        rr, cc = draw.line(int(round(r0)), int(round(c0)), int(round(r1)), int(round(c1)))
        keep = (rr >= 0) & (rr < H) & (cc >= 0) & (cc < W)
        img[rr[keep], cc[keep]] = colour
        return
    d = np.array([r1 - r0, c1 - c0])
    n = np.linalg.norm(d)
    perp = np.array([-d[1], d[0]]) / n * (width / 2.0) if n > 1e-9 else np.array([width / 2.0, 0.0])
    quad_r = np.array([r0 + perp[0], r1 + perp[0], r1 - perp[0], r0 - perp[0]])
    quad_c = np.array([c0 + perp[1], c1 + perp[1], c1 - perp[1], c0 - perp[1]])
    rr, cc = draw.polygon(quad_r, quad_c, shape=(H, W))
    img[rr, cc] = colour


def _draw_ground(img, camera: RasterCamera, step: float, half_span: float):
    H, W = img.shape[:2]
    step = grid_step(2 * half_span, step)  # at most MAX_GRID_LINES (+2) lines per axis, however wide the view
    cx, cz = camera.target[0], camera.target[2]
    x0, z0 = np.floor((cx - half_span) / step) * step, np.floor((cz - half_span) / step) * step
    ticks_x = x0 + step * np.arange(int(np.ceil(2 * half_span / step)) + 2)
    ticks_z = z0 + step * np.arange(int(np.ceil(2 * half_span / step)) + 2)
    segs = [((x, 0.0, ticks_z[0]), (x, 0.0, ticks_z[-1])) for x in ticks_x]
    segs += [((ticks_x[0], 0.0, z), (ticks_x[-1], 0.0, z)) for z in ticks_z]
    for a, b in segs:
        # Split each grid line so perspective can drop only the pieces behind the camera.
        pts = np.linspace(a, b, 9)  # (9, 3)
        rows, cols, depth = camera.project(pts, (H, W))
        for i in range(len(pts) - 1):
            seg = np.array([rows[i], cols[i], rows[i + 1], cols[i + 1]])
            if not np.isfinite(seg).all() or np.abs(seg).max() > 10 * (H + W):
                continue
            _thick_segment(img, *seg, 1, GROUND_COLOUR)


def render_frame_raster(
    joints_frame: np.ndarray,
    *,
    skeleton: Any = None,
    camera: RasterCamera | None = None,
    size: tuple[int, int] = (240, 320),
    bone_width: float = 3.0,
    joint_radius: float = 2.5,
    background: tuple[int, int, int] = (255, 255, 255),
    ground: bool = True,
    grid_step: float = 0.5,
    trajectory: np.ndarray | None = None,
) -> np.ndarray:
    """One pose as an RGB image: ground grid, bones coloured by body part and side, joints.

    ``camera=None`` fits an orthographic camera to the pose. ``trajectory`` (N, 3), if given,
    is drawn on the floor (for example the root path of the whole motion).

    Shapes: joints_frame (J, 3) -> (H, W, 3) uint8
    """
    joints = as_joints(joints_frame, skeleton, what="joints_frame", allow_frame=True)
    if joints.shape[0] != 1:
        raise T2MLabError(f"joints_frame must be one pose (J, 3); got {joints.shape[0]} frames, so pick one with motion[t].")
    pose = joints[0]  # (J, 3)
    H, W = int(size[0]), int(size[1])
    if H < 2 or W < 2:
        raise T2MLabError(f"size must be at least (2, 2) pixels (H, W); got {size}.")
    skel = resolve_skeleton(skeleton, pose.shape[0])
    camera = fit_camera(pose, (H, W)) if camera is None else camera
    img = np.empty((H, W, 3), dtype=np.uint8)
    img[:] = np.asarray(background, dtype=np.uint8)
    if ground:
        half_span = (max(H, W) / camera.scale) if camera.projection == "orthographic" else 4.0
        _draw_ground(img, camera, grid_step, half_span)
    if trajectory is not None:
        traj = np.asarray(trajectory, dtype=np.float64).reshape(-1, 3) * [1.0, 0.0, 1.0]  # on the floor
        rows, cols, _ = camera.project(traj, (H, W))
        for i in range(len(traj) - 1):
            seg = np.array([rows[i], cols[i], rows[i + 1], cols[i + 1]])
            if np.isfinite(seg).all():
                _thick_segment(img, *seg, 1, TRAJECTORY_COLOUR)

    rows, cols, depth = camera.project(pose, (H, W))  # (J,) each
    bones = skeleton_bones(skel)
    bcol = bone_colours(skel)
    # Painter's algorithm: far bones first (larger depth = farther from the camera).
    order = sorted(range(len(bones)), key=lambda i: -(depth[bones[i][0]] + depth[bones[i][1]]))
    for i in order:
        a, b = bones[i]
        seg = np.array([rows[a], cols[a], rows[b], cols[b]])
        if np.isfinite(seg).all():
            _thick_segment(img, *seg, bone_width, bcol[i])
    jcol = (joint_colours(skel).astype(np.float64) * 0.7).astype(np.uint8)  # joints a shade darker
    if joint_radius > 0:
        for j in np.argsort(-depth, kind="stable"):
            if np.isfinite(rows[j]) and np.isfinite(cols[j]):
                rr, cc = draw.disk((rows[j], cols[j]), joint_radius, shape=(H, W))
                img[rr, cc] = jcol[j]
    return img


def render_frames_raster(
    motion: np.ndarray,
    *,
    skeleton: Any = None,
    size: tuple[int, int] = (240, 320),
    frames: Sequence[int] | None = None,
    follow: bool = True,
    **kwargs: Any,
) -> np.ndarray:
    """Every (or the listed) frame of a motion, with a camera that follows the root.

    ``follow=False`` uses one fixed camera framing the whole motion. Extra keyword arguments
    go to ``render_frame_raster`` (``bone_width``, ``ground``...) and camera options
    (``projection``, ``azimuth``, ``elevation``) to the camera.

    Shapes: motion (T, J, 3) or (T, D) -> (F, H, W, 3) uint8
    """
    motion = as_joints(motion, skeleton)
    frames = list(range(len(motion))) if frames is None else [int(f) for f in frames]
    if not frames or min(frames) < 0 or max(frames) >= len(motion):
        raise T2MLabError(f"frames must be indices in 0..{len(motion) - 1}; got {frames[:5]}...")
    cam_keys = ("projection", "azimuth", "elevation", "margin", "fov")
    cam_kwargs = {k: kwargs.pop(k) for k in cam_keys if k in kwargs}
    if follow:
        cams = follow_cameras(motion, size, frames=frames, **cam_kwargs)
    else:
        cams = [fit_camera(motion, size, **cam_kwargs)] * len(frames)
    traj = motion[:, 0, :]  # (T, 3) root path
    return np.stack(
        [render_frame_raster(motion[f], skeleton=skeleton, camera=c, size=size, trajectory=traj, **kwargs) for f, c in zip(frames, cams)]
    )  # (F, H, W, 3)


def keyframe_indices(num_frames: int, n_keyframes: int) -> np.ndarray:
    """``n_keyframes`` evenly spaced frame indices from first to last. Shapes: -> (n_keyframes,)"""
    if n_keyframes < 1:
        raise T2MLabError(f"n_keyframes must be at least 1; got {n_keyframes}.")
    return np.unique(np.round(np.linspace(0, num_frames - 1, n_keyframes)).astype(int))


def text_band(text: str, width: int, height: int = 22, fontsize: float = 10.0) -> np.ndarray:
    """A white strip with ``text`` written on it (matplotlib's Agg rasteriser; skimage has no text).

    Shapes: -> (height, width, 3) uint8
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width / 100.0, height / 100.0), dpi=100)
    canvas = FigureCanvasAgg(fig)
    fig.patch.set_facecolor("white")
    fig.text(0.005, 0.5, text, ha="left", va="center", fontsize=fontsize, clip_on=True)
    canvas.draw()
    band = np.asarray(canvas.buffer_rgba())[..., :3]  # (h, w, 3)
    return np.ascontiguousarray(band[:height, :width])


def filmstrip(
    motions: Any,
    n_keyframes: int = 6,
    captions: Sequence[str] | str | None = None,
    *,
    skeleton: Any = None,
    tile_size: tuple[int, int] = (160, 120),
    padding: int = 2,
    shared_zoom: bool = True,
    **kwargs: Any,
) -> np.ndarray:
    """Keyframes of one or several motions, one motion per row (the paper's Figs. 4 and 6).

    ``motions`` is one motion or a list of them, each joints (T, J, 3) or features (T, D);
    the rows may have different lengths. Each tile's camera follows the root, with one zoom
    for all rows (``shared_zoom``) so sizes compare. ``captions`` (one per row) are written
    on a band above each row. Extra keyword arguments go to ``render_frame_raster`` and
    the camera (``azimuth``, ``elevation``, ``projection``...).

    Shapes: motions [(T, J, 3)] * M -> (H, W, 3) uint8, W = n_keyframes * tile W + (n_keyframes + 1) * padding
    """
    if isinstance(motions, np.ndarray) or hasattr(motions, "detach"):
        motions = [motions]
    if not isinstance(motions, (list, tuple)):
        raise T2MLabError(f"motions must be one motion array or a list of them, got {type(motions).__name__}; "
                          "pass joints (T, J, 3) or features (T, D).")
    motions = [as_joints(m, skeleton, what=f"motions[{i}]") for i, m in enumerate(motions)]
    if not motions:
        raise T2MLabError("motions is empty; pass one motion (T, J, 3) or a list of motions.")
    if isinstance(captions, str):
        captions = [captions]
    if captions is not None and len(captions) != len(motions):
        raise T2MLabError(f"got {len(captions)} captions for {len(motions)} motions; pass one caption per motion (or none).")
    H, W = int(tile_size[0]), int(tile_size[1])
    cam_keys = ("projection", "azimuth", "elevation", "margin", "fov")
    cam_kwargs = {k: kwargs.pop(k) for k in cam_keys if k in kwargs}
    keys = [keyframe_indices(len(m), n_keyframes) for m in motions]
    cams = [follow_cameras(m, (H, W), frames=k, **cam_kwargs) for m, k in zip(motions, keys)]
    if shared_zoom:
        zoom = min(c.scale for row in cams for c in row)
        dist = max(c.distance for row in cams for c in row)
        cams = [[replace(c, scale=zoom, distance=dist) for c in row] for row in cams]
    n_cols = max(len(k) for k in keys)
    rows = []
    for i, (m, k, row_cams) in enumerate(zip(motions, keys, cams)):
        tiles = [render_frame_raster(m[f], skeleton=skeleton, camera=c, size=(H, W), trajectory=m[:, 0], **kwargs) for f, c in zip(k, row_cams)]
        tiles += [np.full((H, W, 3), 255, np.uint8)] * (n_cols - len(tiles))  # short motions: blank tiles
        row = montage(np.stack(tiles), grid_shape=(1, n_cols), padding_width=padding, fill=(255, 255, 255), channel_axis=-1)  # (H + 2p, nW + (n+1)p, 3)
        row = row.astype(np.uint8)
        if captions is not None:
            row = np.concatenate([text_band(str(captions[i]), row.shape[1]), row], axis=0)
        rows.append(row)
    return np.concatenate(rows, axis=0)  # (H_total, W_total, 3)
