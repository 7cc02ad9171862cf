"""3D skeleton rendering with PyVista: PNG / GIF / MP4 off-screen, and interactive in Jupyter.

A ``SkeletonScene`` holds ONE plotter for a whole animation (building a plotter costs far
more than a frame): joints are spheres and bones are tubes coloured by body part and side
(``style.PART_COLOURS``), all in one mesh per skeleton whose points (and normals) are moved
per frame with numpy, so VTK draws one actor, not J + B; a ground plane with a 0.5 m grid,
the root trajectory drawn on the floor, a camera that follows the (smoothed) root, and the
caption as the title. MSAA is off by default: on a software renderer (Mesa llvmpipe) it
costs more than everything else together (~47 ms vs ~13 ms a frame at 640x480 here). Several motions go side by
side in subplots (real beside generated, or several samples of one text, as in the paper's
Figure 1).

Headless machines (see architecture.md, "Environment facts"): VTK renders through EGL with
Mesa; ``configure_offscreen`` sets ``VTK_DEFAULT_OPENGL_WINDOW=vtkEGLRenderWindow`` (only if
unset or empty -- an empty value crashes VTK) and ``PYVISTA_OFF_SCREEN=true``. Whether an
OpenGL context can be made is probed once in a subprocess (a failing context can abort the
process rather than raise); when it cannot, ``require_opengl`` raises a ``T2MLabError``
naming the Debian packages to install and pointing to ``t2mlab.viz.raster``.
In notebooks executed by the tests use the ``static`` Jupyter backend (it leaves a PNG).
"""

from __future__ import annotations

import copy
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path
from typing import Any, Iterator, Sequence

import numpy as np

from t2mlab.errors import T2MLabError
from t2mlab.viz.style import GROUND_COLOUR, TRAJECTORY_COLOUR, as_joints, atomic_output, bone_colours, check_fps, grid_step, joint_colours, resolve_skeleton, skeleton_bones

OUTPUT_SUFFIXES = (".png", ".gif", ".mp4")
APT_HINT = "sudo apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri"
_GL_STATUS: tuple[bool, str] | None = None


def configure_offscreen() -> None:
    """Environment for off-screen VTK on a headless Linux machine (no-op where a display exists)."""
    if sys.platform.startswith("linux") and not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        if not os.environ.get("VTK_DEFAULT_OPENGL_WINDOW"):  # unset OR empty: empty crashes VTK
            os.environ["VTK_DEFAULT_OPENGL_WINDOW"] = "vtkEGLRenderWindow"
        os.environ.setdefault("PYVISTA_OFF_SCREEN", "true")


_PROBE = """
import pyvista as pv
pl = pv.Plotter(off_screen=True, window_size=(64, 48))
pl.add_mesh(pv.Sphere())
img = pl.screenshot(return_img=True)
pl.close()
print("T2MLAB_GL_OK" if img is not None and img.shape == (48, 64, 3) and img.std() > 0 else "T2MLAB_GL_BLANK")
"""


def opengl_status(refresh: bool = False) -> tuple[bool, str]:
    """``(True, "")`` if VTK can render off-screen here, else ``(False, reason)``; cached."""
    global _GL_STATUS
    if _GL_STATUS is not None and not refresh:
        return _GL_STATUS
    configure_offscreen()
    try:
        proc = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True, timeout=120, env=os.environ.copy())
        out = proc.stdout + proc.stderr
        if "T2MLAB_GL_OK" in proc.stdout:
            _GL_STATUS = (True, "")
        else:
            lines = [ln for ln in out.strip().splitlines() if ln.strip()]
            _GL_STATUS = (False, (lines[-1] if lines else f"exit status {proc.returncode}")[:200])
    except (OSError, subprocess.TimeoutExpired) as err:
        _GL_STATUS = (False, f"probe failed: {err}")
    return _GL_STATUS


def require_opengl() -> None:
    """Raise a ``T2MLabError`` that says what to install if no OpenGL context can be made."""
    ok, reason = opengl_status()
    if not ok:
        raise T2MLabError(
            f"no OpenGL context can be made for off-screen rendering ({reason}); install Mesa's EGL with "
            f"`{APT_HINT}` (or OSMesa: `sudo apt-get install libosmesa6` and VTK_DEFAULT_OPENGL_WINDOW=vtkOSOpenGLRenderWindow), "
            "or use the OpenGL-free renderer t2mlab.viz.raster (render_frames_raster, filmstrip; renderer='raster')."
        )


def _bone_frames(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotations (columns x, y, z with z along the bone) and lengths of the segments a -> b.

    Shapes: a (B, 3), b (B, 3) -> R (B, 3, 3), length (B,)
    """
    d = b - a  # (B, 3)
    length = np.linalg.norm(d, axis=-1)  # (B,)
    z = np.where(length[:, None] > 1e-9, d / np.maximum(length, 1e-9)[:, None], [0.0, 1.0, 0.0])  # (B, 3)
    helper = np.where(np.abs(z[:, :1]) < 0.9, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])  # (B, 3) not parallel to z
    x = np.cross(helper, z)
    x /= np.linalg.norm(x, axis=-1, keepdims=True)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=-1), length  # (B, 3, 3), (B,)


class _StickMesh:
    """All joint spheres and bone tubes of one skeleton as ONE mesh whose points move per frame.

    One actor instead of J + B actors: VTK's per-actor overhead dominated the frame time.
    Normals are carried along (rotated with each tube), so shading stays smooth.
    """

    def __init__(self, pv, num_joints: int, bones, jcol, bcol, joint_radius, bone_radius, resolution):
        sphere = pv.Sphere(radius=joint_radius, theta_resolution=resolution, phi_resolution=resolution).triangulate().compute_normals()
        tube = pv.Cylinder(center=(0, 0, 0.5), direction=(0, 0, 1), radius=bone_radius, height=1.0, resolution=resolution, capping=False)
        tube = tube.triangulate().compute_normals()
        self.bones = np.asarray(bones, dtype=int)  # (B, 2)
        self.s_pts, self.s_nrm = np.asarray(sphere.points, float), np.asarray(sphere.point_normals, float)  # (ns, 3)
        self.t_pts, self.t_nrm = np.asarray(tube.points, float), np.asarray(tube.point_normals, float)  # (nc, 3)
        ns, nc, J, B = len(self.s_pts), len(self.t_pts), num_joints, len(self.bones)
        s_tri = np.asarray(sphere.faces).reshape(-1, 4)[:, 1:]  # (fs, 3)
        t_tri = np.asarray(tube.faces).reshape(-1, 4)[:, 1:]  # (fc, 3)
        tris = [s_tri + k * ns for k in range(J)] + [t_tri + J * ns + k * nc for k in range(B)]
        tris = np.concatenate(tris)  # (F, 3)
        faces = np.column_stack([np.full(len(tris), 3), tris]).ravel()
        self.mesh = pv.PolyData(np.zeros((J * ns + B * nc, 3)), faces=faces)
        rgb = np.concatenate([np.repeat(np.asarray(jcol, np.uint8), ns, 0), np.repeat(np.asarray(bcol, np.uint8), nc, 0)])
        self.mesh.point_data["rgb"] = rgb  # (N, 3) uint8 colours, one per point
        self.mesh.point_data["Normals"] = np.zeros((len(rgb), 3))
        self.mesh.point_data.active_normals_name = "Normals"

    def set_pose(self, pose: np.ndarray) -> None:
        """Shapes: pose (J, 3)"""
        sph = (self.s_pts[None] + pose[:, None]).reshape(-1, 3)  # (J*ns, 3)
        R, length = _bone_frames(pose[self.bones[:, 0]], pose[self.bones[:, 1]])  # (B, 3, 3), (B,)
        scaled = self.t_pts[None] * np.stack([np.ones_like(length), np.ones_like(length), np.maximum(length, 1e-6)], -1)[:, None]  # (B, nc, 3)
        tub = np.einsum("bij,bnj->bni", R, scaled) + pose[self.bones[:, 0]][:, None]  # (B, nc, 3)
        tub_n = np.einsum("bij,nj->bni", R, self.t_nrm)  # (B, nc, 3) radial normals rotate with the tube
        self.mesh.points = np.concatenate([sph, tub.reshape(-1, 3)])
        self.mesh.point_data["Normals"] = np.concatenate([np.tile(self.s_nrm, (len(pose), 1)), tub_n.reshape(-1, 3)])
        self.mesh.point_data.active_normals_name = "Normals"


def _smooth(path: np.ndarray, sigma: float) -> np.ndarray:
    from scipy.ndimage import gaussian_filter1d

    return gaussian_filter1d(path, sigma, axis=0, mode="nearest") if sigma > 0 and len(path) > 1 else path


class SkeletonScene:
    """One plotter showing one or several motions (side by side); ``show_frame(t)`` poses them.

    Shapes: motions [(T, J, 3)] * M (different T allowed: a short motion holds its last pose)
    """

    def __init__(
        self,
        motions: Sequence[np.ndarray],
        captions: Sequence[str | None] | None = None,
        *,
        skeleton: Any = None,
        window_size: tuple[int, int] = (640, 480),
        off_screen: bool = True,
        follow: bool = True,
        azimuth: float = 35.0,
        elevation: float = 15.0,
        distance: float = 4.0,
        joint_radius: float = 0.035,
        bone_radius: float = 0.022,
        resolution: int = 12,
        multi_samples: int = 0,
    ):
        if off_screen:
            require_opengl()
        import pyvista as pv

        self.motions = [np.asarray(m, dtype=np.float64) for m in motions]
        self.skel = resolve_skeleton(skeleton, self.motions[0].shape[1])
        self.bones = skeleton_bones(self.skel)
        n = len(self.motions)
        captions = list(captions) if captions is not None else [None] * n
        self.num_frames = max(len(m) for m in self.motions)
        self.follow = follow
        az, el = np.radians(azimuth), np.radians(elevation)
        self._cam_offset = distance * np.array([np.cos(el) * np.sin(az), np.sin(el), np.cos(el) * np.cos(az)])
        theme = copy.deepcopy(pv.global_theme)  # never touch the user's global theme
        # MSAA is by far the largest cost of a software (llvmpipe) frame: 8 samples take ~40 ms
        # of a ~47 ms frame at 640x480. The default is 0; pass multi_samples=4 for smoother edges.
        theme.multi_samples = int(multi_samples)
        self.plotter = pv.Plotter(off_screen=off_screen, window_size=list(window_size), shape=(1, n), border=False, theme=theme)
        jcol, bcol = (joint_colours(self.skel).astype(float) * 0.8).astype(np.uint8), bone_colours(self.skel)
        self._sticks: list[_StickMesh] = []
        self._cam_path: list[np.ndarray] = []
        for i, motion in enumerate(self.motions):
            self.plotter.subplot(0, i)
            self.plotter.set_background("white")
            self._add_ground(pv, motion)
            root = motion[:, 0, :]  # (T, 3)
            floor_path = np.column_stack([root[:, 0], np.full(len(root), 0.004), root[:, 2]])  # (T, 3)
            if len(floor_path) > 1:
                self.plotter.add_mesh(pv.lines_from_points(floor_path), color=np.array(TRAJECTORY_COLOUR) / 255.0, line_width=3)
            sticks = _StickMesh(pv, motion.shape[1], self.bones, jcol, bcol, joint_radius, bone_radius, resolution)
            sticks.set_pose(motion[0])
            self.plotter.add_mesh(sticks.mesh, scalars="rgb", rgb=True, interpolation="gouraud", show_scalar_bar=False)
            self._sticks.append(sticks)
            if captions[i]:
                self.plotter.add_text(textwrap.fill(str(captions[i]), width=max(20, 60 // n)), position="upper_edge", font_size=max(8, 14 - 2 * n), color="black")
            # The camera follows the root, smoothed (sigma 5 frames) so it does not shake with the steps.
            cam_target = np.column_stack([root[:, 0], np.full(len(root), 0.9), root[:, 2]])
            self._cam_path.append(_smooth(cam_target, 5.0) if follow else np.repeat(cam_target.mean(0, keepdims=True), len(root), 0))
            cam = self.plotter.renderer.camera
            cam.view_angle = 30.0
        self.show_frame(0)

    def _add_ground(self, pv, motion: np.ndarray) -> None:
        root = motion[:, 0, :]
        lo, hi = root[:, [0, 2]].min(0) - 2.0, root[:, [0, 2]].max(0) + 2.0
        step = grid_step(float((hi - lo).max()), 0.5)  # at most MAX_GRID_LINES lines per axis, however far it goes
        lo, hi = np.floor(lo / step) * step, np.ceil(hi / step) * step
        centre, size = (lo + hi) / 2.0, hi - lo
        plane = pv.Plane(center=(centre[0], 0.0, centre[1]), direction=(0, 1, 0), i_size=size[1], j_size=size[0], i_resolution=1, j_resolution=1)
        self.plotter.add_mesh(plane, color=(0.94, 0.94, 0.94), ambient=0.3)
        xs, zs = np.arange(lo[0], hi[0] + 1e-9, step), np.arange(lo[1], hi[1] + 1e-9, step)
        pts, lines = [], []
        for x in xs:
            pts += [(x, 0.002, lo[1]), (x, 0.002, hi[1])]
        for z in zs:
            pts += [(lo[0], 0.002, z), (hi[0], 0.002, z)]
        for k in range(len(pts) // 2):
            lines += [2, 2 * k, 2 * k + 1]
        grid = pv.PolyData(np.array(pts, dtype=float), lines=np.array(lines))
        self.plotter.add_mesh(grid, color=np.array(GROUND_COLOUR) / 255.0 * 0.8, line_width=1)

    def show_frame(self, t: int) -> None:
        """Pose every skeleton at frame ``t`` (clamped to each motion's length) and move the cameras."""
        for i, motion in enumerate(self.motions):
            f = min(int(t), len(motion) - 1)
            pose = motion[f]  # (J, 3)
            self._sticks[i].set_pose(pose)
            focal = self._cam_path[i][f]
            cam = self.plotter.renderers[i].camera
            cam.focal_point = tuple(focal)
            cam.position = tuple(focal + self._cam_offset)
            cam.up = (0.0, 1.0, 0.0)
            self.plotter.renderers[i].reset_camera_clipping_range()

    def screenshot(self) -> np.ndarray:
        """The current picture. Shapes: -> (H, W, 3) uint8"""
        self.plotter.render()
        return np.asarray(self.plotter.screenshot(return_img=True))[..., :3]

    def frames(self, indices: Sequence[int] | None = None) -> Iterator[np.ndarray]:
        """Yield the picture of each frame in ``indices`` (default: all), reusing the plotter."""
        for t in range(self.num_frames) if indices is None else indices:
            self.show_frame(t)
            yield self.screenshot()

    def close(self) -> None:
        self.plotter.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _prepare(motion: Any, caption: Any, skeleton: Any) -> tuple[list[np.ndarray], list[str | None]]:
    if isinstance(motion, (list, tuple)):
        motions = [as_joints(m, skeleton, what=f"motion[{i}]") for i, m in enumerate(motion)]
    else:
        motions = [as_joints(motion, skeleton)]
    if not motions:
        raise T2MLabError("motion is an empty list; pass one motion (T, 22, 3) or a list of motions.")
    if caption is None or isinstance(caption, str):
        captions = [caption] * len(motions) if len(motions) == 1 else [caption] + [None] * (len(motions) - 1)
    else:
        captions = list(caption)
        if len(captions) != len(motions):
            raise T2MLabError(f"got {len(captions)} captions for {len(motions)} motions; pass one caption per motion.")
    return motions, captions


def _check_out(out: Any) -> Path:
    """The picture's path, checked before any rendering: a .png/.gif/.mp4 file name (not None, not a
    folder) in a folder that can be written (``io.check_output_file``)."""
    from t2mlab.io import check_output_file

    return check_output_file(out, "the picture", OUTPUT_SUFFIXES)


def _write_frames(out: Path, frames: Iterator[np.ndarray], fps: float) -> int:
    """Write a PNG (first frame only), GIF or MP4 from an iterator of RGB frames; returns the count."""
    suffix = out.suffix.lower()
    n = 0
    with atomic_output(out) as tmp:
        if suffix == ".png":
            import imageio.v3 as iio

            iio.imwrite(tmp, next(iter(frames)), extension=".png")
            return 1
        if suffix == ".gif":
            from PIL import Image

            # Quantise each frame as it arrives (a palette image is 3x smaller than RGB), so a
            # long clip does not hold every full frame in memory; GIF delays are in ms.
            pal = [Image.fromarray(f).quantize(colors=128, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE) for f in frames]
            n = len(pal)
            pal[0].save(tmp, format="GIF", save_all=True, append_images=pal[1:], duration=int(round(1000.0 / fps)), loop=0, disposal=1)
            return n
        import imageio.v2 as iio2

        # MP4 (H.264, yuv420p for players); 640x480 is a multiple of the 16-pixel macro block.
        with iio2.get_writer(tmp, format="FFMPEG", fps=float(fps), codec="libx264", pixelformat="yuv420p", quality=7, macro_block_size=16) as writer:
            for f in frames:
                writer.append_data(f)
                n += 1
    return n


def _check_options(out: Path, renderer: str, frame, fps, *, cli: bool = False) -> float | None:
    """The options of ``render_motion`` and ``cli_render`` against the output, before any work;
    returns ``fps`` checked (``check_fps``) or None. ``cli`` names them as command-line flags."""
    if fps is not None:
        fps = check_fps(fps, "--fps" if cli else "fps", out=out)
    if renderer not in ("raster", "pyvista"):
        raise T2MLabError(f"unknown renderer {renderer!r}; use 'pyvista' or 'raster'.")
    if frame is not None and out.suffix.lower() != ".png":
        flag, drop = ("--frame", "--frame") if cli else (f"frame={frame}", "frame")
        raise T2MLabError(f"{flag} picks the one frame of a .png, but {out.name} holds every frame; drop {drop} or "
                          "write a .png.")
    if fps is not None and out.suffix.lower() == ".png":
        flag, drop, kinds = ("--fps", "--fps", ".gif, .mp4 or .bvh") if cli else (f"fps={fps:g}", "fps", ".gif or .mp4")
        raise T2MLabError(f"{flag} sets the playback rate of a {kinds}, but {out.name} is one still frame; drop {drop} "
                          "or write a .gif or .mp4.")
    return fps


def render_motion(
    motion: Any,
    out: str | os.PathLike,
    caption: str | Sequence[str] | None = None,
    *,
    skeleton: Any = None,
    fps: float | None = None,
    window_size: tuple[int, int] = (640, 480),
    frame: int | None = None,
    renderer: str = "pyvista",
    follow: bool = True,
    **scene_kwargs: Any,
) -> dict:
    """Render a motion (or several side by side) to ``out`` (.png, .gif or .mp4), off-screen.

    ``motion`` is joints (T, 22, 3) / (T, 21, 3), features (T, 263) / (T, 251) (decoded with
    ``features_to_joints``; KIT-ML's millimetres are shown in metres), or a list of those (side
    by side, one caption each). A PNG shows
    frame ``frame`` (default: the middle one; a GIF or MP4 has every frame, so ``frame`` is an
    error there). ``fps`` (0.1 to 500; a GIF at most 100) defaults to the skeleton's (20 for HumanML3D,
    12.5 for KIT-ML);
    a PNG has no playback rate, so ``fps`` is an error there too.
    ``renderer="raster"`` uses ``t2mlab.viz.raster`` (no OpenGL needed).
    Returns ``{"path", "frames", "seconds", "frames_per_second"}`` (output frames per
    second of wall time, rendering plus encoding).

    Shapes: motion (T, J, 3) | (T, D) | list of them
    """
    out = _check_out(out)
    fps = _check_options(out, renderer, frame, fps)
    motions, captions = _prepare(motion, caption, skeleton)
    skel = resolve_skeleton(skeleton, motions[0].shape[1])
    fps = float(fps if fps is not None else getattr(skel, "fps", 20.0))
    num_frames = max(len(m) for m in motions)
    if out.suffix.lower() == ".png":
        if frame is not None and (isinstance(frame, bool) or not float(frame).is_integer()):
            raise T2MLabError(f"frame {frame!r} is not a whole frame number; pick one from 0 to {num_frames - 1}.")
        indices = [num_frames // 2 if frame is None else int(frame)]
        if not 0 <= indices[0] < num_frames:
            raise T2MLabError(f"frame {frame} is outside the motion (0..{num_frames - 1}); pick a frame inside it.")
    else:
        indices = list(range(num_frames))
    start = time.perf_counter()
    if renderer == "raster":
        from t2mlab.viz.raster import render_panels_raster

        H, W = int(window_size[1]), int(window_size[0])
        # Exactly window_size: panels that add up to W, the caption wrapped on a band above them.
        frames = iter(render_panels_raster(motions, captions, skeleton=skeleton, size=(H, W), frames=indices, follow=follow,
                                           bone_width=max(3.0, H / 96), joint_radius=max(2.5, H / 120)))
        n = _write_frames(out, frames, fps)
    elif renderer == "pyvista":
        with SkeletonScene(motions, captions, skeleton=skeleton, window_size=window_size, follow=follow, **scene_kwargs) as scene:
            n = _write_frames(out, scene.frames(indices), fps)
    else:
        raise T2MLabError(f"unknown renderer {renderer!r}; use 'pyvista' or 'raster'.")
    seconds = time.perf_counter() - start
    return {"path": str(out), "frames": n, "seconds": seconds, "frames_per_second": n / max(seconds, 1e-9)}


def show_motion(
    motion: Any,
    caption: str | Sequence[str] | None = None,
    *,
    skeleton: Any = None,
    frame: int = 0,
    jupyter_backend: str | None = None,
    window_size: tuple[int, int] = (640, 480),
    **scene_kwargs: Any,
):
    """Show a motion in Jupyter: a frame slider with an interactive backend, a PNG with ``static``.

    ``jupyter_backend=None`` picks ``static`` when the interactive backend (trame) is not
    installed or ``T2MLAB_SMOKE=1`` (notebooks executed by the tests), else PyVista's default.
    """
    motions, captions = _prepare(motion, caption, skeleton)
    if jupyter_backend is None:
        try:
            import trame  # noqa: F401  (PyVista's interactive backends need it)

            interactive = os.environ.get("T2MLAB_SMOKE") != "1"
        except ImportError:
            interactive = False
        jupyter_backend = None if interactive else "static"
    require_opengl()  # in Jupyter VTK renders server-side, off-screen, in every backend
    scene = SkeletonScene(motions, captions, skeleton=skeleton, window_size=window_size, off_screen=True, **scene_kwargs)
    scene.show_frame(frame)
    if jupyter_backend != "static":
        scene.plotter.add_slider_widget(lambda v: scene.show_frame(int(round(v))), rng=[0, scene.num_frames - 1], value=frame, title="frame", fmt="%.0f")
    return scene.plotter.show(jupyter_backend=jupyter_backend)


def cli_render(
    motion_path: str | os.PathLike,
    out: str | os.PathLike,
    *,
    caption: str | None = None,
    renderer: str = "pyvista",
    fps: float | None = None,
    frame: int | None = None,
    index: int | None = None,
) -> int:
    """``python -m t2mlab render MOTION.npy --out OUT.(png|gif|mp4|bvh)``: render a saved motion.

    Accepts joints (T, 22, 3) / (T, 21, 3) or features (T, 263) / (T, 251), or a batch of them
    as ``generate`` writes (n, T, J, 3) / (n, T, D): the motions go side by side, each cropped
    to its length when ``OUT_lengths.npy`` is beside the file; ``index`` picks one. An ``.bvh``
    output exports one motion with ``t2mlab.viz.bvh.write_bvh`` instead of rendering it.
    Options that do not apply to the output (``frame`` except for .png, ``fps`` for .png,
    ``caption`` for .bvh) are errors. Every option and the output path are checked before loading the motion.
    """
    from t2mlab.io import check_output_file, load_npy, pick_motions

    out = check_output_file(out, "--out", OUTPUT_SUFFIXES + (".bvh",))
    bvh = out.suffix.lower() == ".bvh"
    fps = _check_options(out, renderer, frame, fps, cli=True)
    if caption is not None and bvh:
        raise T2MLabError("a .bvh file has no place for a caption; drop --caption or render to .png, .gif or .mp4.")
    motion = load_npy(motion_path, "motion")
    shape = tuple(motion.shape)
    kind = 3 if shape[-2:] in ((22, 3), (21, 3)) else 2 if shape and shape[-1] in (263, 251) else 0
    if kind == 0 or len(shape) not in (kind, kind + 1):
        raise T2MLabError(
            f"{motion_path} holds an array of shape {shape}; render needs joints (T, 22, 3) or features (T, 263) "
            "(HumanML3D), joints (T, 21, 3) or features (T, 251) (KIT-ML), or a batch of them (n, T, J, 3) / (n, T, D) "
            "as generate writes."
        )
    motions = pick_motions(motion, motion_path, kind, index, what="render")
    if bvh:
        if len(motions) > 1:
            raise T2MLabError(f"{motion_path} holds {len(motions)} motions but a .bvh file holds one; pick one with "
                              f"--index K (0 to {len(motions) - 1}).")
        from t2mlab.viz.bvh import write_bvh

        kit = shape[-1] == 251 or (kind == 3 and shape[-2] == 21)
        # KIT has no shipped target skeleton: its BVH uses the clip's mean bone lengths (IK).
        info = write_bvh(motions[0], out, skeleton="kit" if kit else "t2m", fps=fps, **({"source": "ik", "offsets": "mean"} if kit else {}))
        units = " (the motion's millimetres written as metres)" if info.get("input_units") == "mm" else ""
        print(f"wrote {info['path']}: {info['frames']} frames from {info['source']}{units} (largest rigid-fit residual "
              f"{info['residual_m'] * 1000:.2f} mm)")
        return 0
    info = render_motion(motions if len(motions) > 1 else motions[0], out, caption, fps=fps, frame=frame, renderer=renderer)
    print(f"wrote {info['path']}: {len(motions)} motion(s), {info['frames']} frame(s) in {info['seconds']:.2f} s "
          f"({info['frames_per_second']:.1f} frames/s)")
    return 0
