"""A renderer without OpenGL: stick figures drawn with ``skimage.draw``, and keyframe filmstrips.

For thumbnails, tests and machines where no OpenGL context can be made (``render3d`` needs
one). It projects joints with an orthographic or a pinhole camera, draws the ground grid,
bones (filled quads) and joints (discs) far-to-near, with no anti-aliasing, so the output is
deterministic pixel for pixel for a given numpy. ``filmstrip`` lays keyframes of one or more
motions out with ``skimage.util.montage``, one motion per row, like the keyframe strips of
the paper's Figures 4 and 6 (Sec. 5.1, 5.3). ``render_panels_raster`` puts several motions
side by side in a picture of exactly the size asked for (what ``render_motion`` and
``generate -n K`` draw), each panel framed so every joint of every frame stays inside it,
under captions wrapped over as many lines as they need.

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


#: keyword arguments of render_frames_raster / render_panels_raster that go to the camera, not the frame
CAMERA_KEYS = ("projection", "azimuth", "elevation", "margin", "fov", "pad_px")


def _zoom_to_fit(
    rel: np.ndarray,
    camera: RasterCamera,
    size: tuple[int, int],
    margin: float = 0.1,
    pad_px: float = 0.0,
) -> float:
    """The zoom at which points ``rel`` (world offsets from the target) all land inside the image.

    Orthographic: the largest ``scale`` (pixels per metre); perspective: the smallest
    ``distance`` (metres) at ``camera.fov``. ``margin`` is a fraction of each half-image kept
    free on every side, ``pad_px`` a further border in pixels (for joint discs and bone widths).

    Shapes: rel (N, 3)
    """
    H, W = size
    right, up, forward = camera.basis()
    u, v, z = np.abs(rel @ right), np.abs(rel @ up), rel @ forward  # (N,) each, metres
    half_w = max((1.0 - margin) * W / 2.0 - pad_px, 0.5)  # pixels the body may reach from the centre
    half_h = max((1.0 - margin) * H / 2.0 - pad_px, 0.5)
    if camera.projection == "orthographic":
        return float(min(half_w / max(u.max(), 1e-3), half_h / max(v.max(), 1e-3)))
    # Perspective: a point at depth (z + d) lands focal * u / (z + d) px from the centre, so it is
    # inside when d >= focal * u / half_w - z; the nearest point must also stay in front of the camera.
    focal = (H / 2.0) / np.tan(np.radians(camera.fov) / 2.0)
    need = np.maximum(np.maximum(focal * u / half_w, focal * v / half_h), 2 * _NEAR) - z  # (N,)
    return float(max(need.max(), 2 * _NEAR))


def _with_zoom(camera: RasterCamera, zoom: float) -> RasterCamera:
    """``camera`` with ``zoom`` as its scale (orthographic) or distance (perspective)."""
    return replace(camera, scale=zoom) if camera.projection == "orthographic" else replace(camera, distance=zoom)


def fit_camera(
    joints: np.ndarray,
    size: tuple[int, int] = (240, 320),
    *,
    projection: str = "orthographic",
    azimuth: float = 30.0,
    elevation: float = 15.0,
    margin: float = 0.1,
    fov: float = 40.0,
    pad_px: float = 0.0,
) -> RasterCamera:
    """A camera that frames every point of ``joints`` with a ``margin`` (fraction of the image).

    The target is the centre of the points' bounding box; the zoom is the closest at which
    every point is inside the image, ``margin`` (and ``pad_px`` pixels) away from its edges.

    Shapes: joints (..., 3)
    """
    pts = np.asarray(joints, dtype=np.float64).reshape(-1, 3)  # (N, 3)
    lo, hi = pts.min(0), pts.max(0)
    target = tuple(float(x) for x in (lo + hi) / 2.0)
    cam = RasterCamera(projection=projection, azimuth=azimuth, elevation=elevation, target=target, fov=fov)
    return _with_zoom(cam, _zoom_to_fit(pts - np.asarray(target), cam, size, margin, pad_px))


def follow_cameras(
    motion: np.ndarray,
    size: tuple[int, int] = (240, 320),
    *,
    frames: Sequence[int] | None = None,
    scale: float | None = None,
    **camera_kwargs: Any,
) -> list[RasterCamera]:
    """One camera per frame, all with the same zoom, each centred on that frame's root (x, z).

    Every camera looks at (root x, middle height of the motion, root z). The zoom (``scale``
    for orthographic, ``distance`` for perspective) defaults to the closest that keeps every
    joint of every listed frame inside the image, measured from that frame's own target, so
    an arm held out to one side of the root is not cut off. ``camera_kwargs``: ``projection``,
    ``azimuth``, ``elevation``, ``margin``, ``fov``, ``pad_px`` (as ``fit_camera``).

    Shapes: motion (T, J, 3)
    """
    motion = np.asarray(motion, dtype=np.float64)
    frames = list(range(len(motion))) if frames is None else [int(f) for f in frames]
    fit_keys = ("margin", "pad_px")
    fit_kwargs = {k: camera_kwargs.pop(k) for k in fit_keys if k in camera_kwargs}
    shown = motion[frames]  # (F, J, 3)
    y_mid = float(shown[:, :, 1].min() + shown[:, :, 1].max()) / 2.0  # one height for all: a stable floor line
    targets = np.column_stack([shown[:, 0, 0], np.full(len(frames), y_mid), shown[:, 0, 2]])  # (F, 3)
    base = RasterCamera(**camera_kwargs)
    if scale is None or base.projection == "perspective":
        rel = (shown - targets[:, None, :]).reshape(-1, 3)  # (F * J, 3) every joint from its frame's target
        base = _with_zoom(base, _zoom_to_fit(rel, base, size, **fit_kwargs))
    if scale is not None:
        base = replace(base, scale=float(scale))
    return [replace(base, target=tuple(float(x) for x in t)) for t in targets]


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
    (``projection``, ``azimuth``, ``elevation``, ``margin``, ``pad_px``) to the camera.
    Several motions side by side: ``render_panels_raster``.

    Shapes: motion (T, J, 3) or (T, D) -> (F, H, W, 3) uint8
    """
    motion = as_joints(motion, skeleton)
    frames = list(range(len(motion))) if frames is None else [int(f) for f in frames]
    if not frames or min(frames) < 0 or max(frames) >= len(motion):
        raise T2MLabError(f"frames must be indices in 0..{len(motion) - 1}; got {frames[:5]}...")
    cam_kwargs = {k: kwargs.pop(k) for k in CAMERA_KEYS if k in kwargs}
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


_CAPTION_PAD = 4  # pixels of white around a caption's text
_LINE_SPACING = 1.3  # line height as a multiple of the font size


def _text_width(renderer, text: str, fontsize: float) -> float:
    from matplotlib.font_manager import FontProperties

    return renderer.get_text_width_height_descent(text, FontProperties(size=fontsize), ismath=False)[0]


def wrap_caption(text: str, width: int, fontsize: float = 10.0, max_lines: int | None = None) -> list[str]:
    """``text`` broken into lines that each fit ``width`` pixels at ``fontsize`` points (100 dpi).

    Lines break between words (runs of whitespace count as one space); a word wider than a
    whole line is split between characters. ``" ".join(lines)`` gives back the words, unless
    there are more than ``max_lines`` lines: then the last one kept ends in an ellipsis.
    """
    from matplotlib.backends.backend_agg import RendererAgg

    renderer = RendererAgg(1, 1, 100)
    room = max(float(width) - 2 * _CAPTION_PAD, 1.0)
    fits = lambda s: _text_width(renderer, s, fontsize) <= room  # noqa: E731
    lines: list[str] = []
    line = ""
    for word in str(text).split():
        if fits(f"{line} {word}" if line else word):
            line = f"{line} {word}" if line else word
            continue
        if line:
            lines.append(line)
        while not fits(word) and len(word) > 1:  # too wide on its own: the longest piece that fits
            k = max((i for i in range(1, len(word)) if fits(word[:i])), default=1)
            lines.append(word[:k])
            word = word[k:]
        line = word
    lines = lines + [line] if line else lines
    if max_lines is not None and len(lines) > max(int(max_lines), 1):
        lines = lines[: max(int(max_lines), 1)]
        last = lines[-1]
        while " " in last and not fits(last + " \u2026"):  # drop whole words first
            last = last.rsplit(" ", 1)[0]
        while last and not fits(last + " \u2026"):
            last = last[:-1]
        lines[-1] = last.rstrip() + " \u2026"  # more text than room: say so
    return lines


def _line_height(fontsize: float) -> int:
    return int(np.ceil(fontsize * 100.0 / 72.0 * _LINE_SPACING))  # points -> pixels at 100 dpi


def caption_band(lines: Sequence[str], width: int, fontsize: float = 10.0, n_lines: int | None = None) -> np.ndarray:
    """A white band with ``lines`` written one under another, left-aligned (matplotlib's Agg).

    ``n_lines`` (at least ``len(lines)``) sets the band's height so that bands of captions
    with different line counts line up. Shapes: -> (n_lines * line height + 2 * pad, width, 3) uint8
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    n_lines = max(len(lines), 1) if n_lines is None else max(int(n_lines), len(lines))
    line_h = _line_height(fontsize)
    height, width = n_lines * line_h + 2 * _CAPTION_PAD, int(width)
    # Half a pixel more than needed so that inches * dpi never rounds down, then crop.
    fig = Figure(figsize=((width + 0.5) / 100.0, (height + 0.5) / 100.0), dpi=100)
    canvas = FigureCanvasAgg(fig)
    fig.patch.set_facecolor("white")
    fig_w, fig_h = canvas.get_width_height()
    for i, text in enumerate(lines):
        y = _CAPTION_PAD + (i + 0.5) * line_h  # pixels from the top
        fig.text(_CAPTION_PAD / fig_w, 1.0 - y / fig_h, text, ha="left", va="center", fontsize=fontsize, parse_math=False)
    canvas.draw()
    band = np.asarray(canvas.buffer_rgba())[..., :3]  # (h, w, 3)
    return np.ascontiguousarray(band[:height, :width])


def split_width(width: int, n: int) -> list[int]:
    """``width`` pixels cut into ``n`` panel widths that add up to it exactly (the first
    ``width % n`` panels are one pixel wider)."""
    width, n = int(width), int(n)
    if n < 1 or width < 2 * n:
        raise T2MLabError(f"a picture {width} px wide cannot hold {n} panels of at least 2 px; make it wider or show fewer motions.")
    return [width // n + (1 if i < width % n else 0) for i in range(n)]


def _caption_layout(captions: Sequence[str | None] | str | None, n: int) -> list[str] | None:
    """One caption across the whole picture (``[text]``), one per panel (n texts), or None.

    A single caption, or one given for the first panel only (how ``render_motion`` passes
    a caption shared by several samples), or the same one for every panel, spans the whole
    width; captions that differ go over their own panels.
    """
    if captions is None:
        return None
    if isinstance(captions, str):
        return [captions] if captions.strip() else None
    texts = [" ".join(str(c).split()) if c is not None else "" for c in captions]
    if len(texts) != n:
        raise T2MLabError(f"got {len(texts)} captions for {n} motions; pass one caption per motion (or one string for all).")
    given = [t for t in texts if t]
    if not given:
        return None
    if (texts[0] and len(given) == 1) or (len(given) == n and len(set(given)) == 1):
        return [given[0]]
    return texts


def render_panels_raster(
    motions: Any,
    captions: Sequence[str | None] | str | None = None,
    *,
    skeleton: Any = None,
    size: tuple[int, int] = (480, 640),
    frames: Sequence[int] | None = None,
    follow: bool = True,
    shared_zoom: bool = True,
    fontsize: float | None = None,
    **kwargs: Any,
) -> np.ndarray:
    """Several motions side by side, exactly ``size`` pixels, with their captions wrapped above.

    The width is split into panels whose widths add up to ``size[1]`` (``split_width``). A
    caption is wrapped over as many lines as it needs (at most half the picture's height; a
    longer one ends in an ellipsis) on a band across the whole width, or, when the panels
    have different captions, one band per panel; the drawing area is what is left below.
    Each panel's camera follows its root (``follow=False``: one fixed camera on the whole
    motion) and is zoomed so that every joint of every frame shown stays inside the panel,
    with one zoom for all panels (``shared_zoom``) so sizes compare. ``frames`` index the
    longest motion (default: all its frames); a shorter one holds its last pose. Extra keyword
    arguments go to ``render_frame_raster`` and the camera (``azimuth``, ``margin``...).

    Shapes: motions [(T, J, 3) | (T, D)] * M -> (F, H, W, 3) uint8, (H, W) = size
    """
    if isinstance(motions, np.ndarray) or hasattr(motions, "detach"):
        motions = [motions]
    if not isinstance(motions, (list, tuple)) or not motions:
        raise T2MLabError("motions must be one motion array or a non-empty list of them; pass joints (T, J, 3) or features (T, D).")
    motions = [as_joints(m, skeleton, what=f"motions[{i}]") for i, m in enumerate(motions)]
    H, W = int(size[0]), int(size[1])
    widths = split_width(W, len(motions))
    if H < 2:
        raise T2MLabError(f"size must be at least 2 pixels high (H, W); got {size}.")
    longest = max(len(m) for m in motions)
    frames = list(range(longest)) if frames is None else [int(f) for f in frames]
    if not frames or min(frames) < 0 or max(frames) >= longest:
        raise T2MLabError(f"frames must be indices in 0..{longest - 1}; got {frames[:5]}...")

    # Captions first: the drawing area is what they leave.
    fontsize = max(10.0, H / 48.0) if fontsize is None else float(fontsize)
    layout = _caption_layout(captions, len(motions))
    bands: list[np.ndarray] = []
    if layout is not None:
        band_widths = [W] if len(layout) == 1 else widths
        max_lines = max(1, (H // 2 - 2 * _CAPTION_PAD) // _line_height(fontsize))  # at most half the height
        wrapped = [wrap_caption(t, w, fontsize, max_lines) for t, w in zip(layout, band_widths)]
        n_lines = max(len(lines) for lines in wrapped)
        bands = [caption_band(lines, w, fontsize, n_lines) for lines, w in zip(wrapped, band_widths)]
    band_h = bands[0].shape[0] if bands else 0
    Hd = H - band_h  # (H - band) x W_i panels
    if Hd < 2:
        raise T2MLabError(f"a picture {H} px high has no room below its caption; make it taller or drop the caption.")

    cam_kwargs = {k: kwargs.pop(k) for k in CAMERA_KEYS if k in kwargs}
    cam_kwargs.setdefault("pad_px", kwargs.get("joint_radius", 2.5) + kwargs.get("bone_width", 3.0) / 2.0 + 1.0)  # discs too
    shown = [[min(f, len(m) - 1) for f in frames] for m in motions]
    cams = []
    for m, k, w in zip(motions, shown, widths):
        if follow:
            cams.append(follow_cameras(m, (Hd, w), frames=k, **cam_kwargs))
        else:
            cams.append([fit_camera(m, (Hd, w), **cam_kwargs)] * len(k))
    if shared_zoom:
        zoom = min(c.scale for row in cams for c in row)
        dist = max(c.distance for row in cams for c in row)
        cams = [[replace(c, scale=zoom, distance=dist) for c in row] for row in cams]

    out = np.empty((len(frames), H, W, 3), dtype=np.uint8)  # (F, H, W, 3)
    if bands:
        out[:, :band_h] = np.concatenate(bands, axis=1)[None]  # (band_h, W, 3) on every frame
    left = 0
    for m, k, row_cams, w in zip(motions, shown, cams, widths):
        traj = m[:, 0, :]  # (T, 3) root path
        for i, (f, c) in enumerate(zip(k, row_cams)):
            out[i, band_h:, left : left + w] = render_frame_raster(m[f], skeleton=skeleton, camera=c, size=(Hd, w), trajectory=traj, **kwargs)
        left += w
    return out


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
