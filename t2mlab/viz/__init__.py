"""Pictures of motions and results: 3D renders, raster filmstrips, BVH export, plots.

| module | what |
|---|---|
| ``raster`` | OpenGL-free stick figures with ``skimage.draw``; keyframe ``filmstrip`` (paper Figs. 4, 6) |
| ``render3d`` | PyVista renders: ``render_motion`` to PNG / GIF / MP4 off-screen, ``show_motion`` in Jupyter |
| ``bvh`` | ``write_bvh`` on the HumanML3D skeleton, ``read_bvh`` / ``bvh_to_joints`` to check it |
| ``plots`` | matplotlib figures: lengths, word attention, loss curves, metric bars, posteriors |
| ``style`` | colours by body part and side, the motion-shape checks shared by the renderers |

Names are imported lazily (``from t2mlab.viz import filmstrip`` loads only ``raster``), so
importing the package does not load VTK or matplotlib.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "RasterCamera": "raster",
    "fit_camera": "raster",
    "follow_cameras": "raster",
    "render_frame_raster": "raster",
    "render_frames_raster": "raster",
    "render_panels_raster": "raster",
    "wrap_caption": "raster",
    "filmstrip": "raster",
    "keyframe_indices": "raster",
    "SkeletonScene": "render3d",
    "render_motion": "render3d",
    "show_motion": "render3d",
    "cli_render": "render3d",
    "opengl_status": "render3d",
    "require_opengl": "render3d",
    "configure_offscreen": "render3d",
    "write_bvh": "bvh",
    "read_bvh": "bvh",
    "bvh_forward_kinematics": "bvh",
    "bvh_to_joints": "bvh",
    "plot_length_distribution": "plots",
    "plot_length_histogram": "plots",
    "plot_word_attention": "plots",
    "plot_loss_curves": "plots",
    "plot_metric_bars": "plots",
    "plot_posterior_differences": "plots",
    "variant_colours": "plots",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        module = importlib.import_module(f"t2mlab.viz.{_EXPORTS[name]}")
        return getattr(module, name)
    raise AttributeError(f"module 't2mlab.viz' has no attribute {name!r}")


def __dir__():
    return __all__
