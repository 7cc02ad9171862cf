"""Shared look of every skeleton picture: which joints are bones, and their colours.

Both renderers (``raster`` and ``render3d``) colour a bone by the body part of its child
joint (``Skeleton.body_part``: spine, left/right leg, left/right arm), so the left side is
always blue and the right side red, legs a shade darker than arms, as in most motion
papers' stick figures. Nothing here is from the paper; it is presentation only.

It also holds the boundary checks for a motion handed to a picture function: an array of
joints (T, J, 3) or (J, 3), or HumanML3D features (T, D), which are decoded to joints
with ``t2mlab.representation.features_to_joints``; and ``atomic_output``, the temp-file-
then-``os.replace`` writer every picture and BVH file goes through.
"""

from __future__ import annotations

import math
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from t2mlab.errors import T2MLabError
from t2mlab.io import atomic_path
from t2mlab.skeleton import in_millimetres

# RGB, 0..255. Left = blues, right = reds/oranges, spine = dark grey.
PART_COLOURS: dict[str, tuple[int, int, int]] = {
    "spine": (70, 70, 70),
    "left_leg": (31, 100, 180),
    "left_arm": (60, 160, 220),
    "right_leg": (200, 40, 40),
    "right_arm": (240, 130, 30),
}
GROUND_COLOUR = (200, 200, 200)
MAX_REACH_M = 1e4  # metres from the origin no joint of a real motion comes near (they stay within ~100 m)
MAX_GRID_LINES = 100  # ground-grid lines per axis at most: a wider floor gets a coarser step
TRAJECTORY_COLOUR = (120, 120, 120)


MIN_FPS, MAX_FPS = 0.1, 500.0  # playback rates; 120-240 fps are ordinary mocap rates for BVH and MP4
MAX_GIF_FPS = 100.0  # GIF frame delays are whole hundredths of a second: 100 fps is the fastest


def check_fps(fps: Any, what: str = "fps", out=None) -> float:
    """A playback frame rate: a finite number from ``MIN_FPS`` (0.1) to ``MAX_FPS`` (500), or to
    ``MAX_GIF_FPS`` (100) when ``out`` is a .gif; clear errors."""
    import numbers

    if isinstance(fps, bool) or not isinstance(fps, numbers.Real):
        raise T2MLabError(f"{what} must be a number of frames per second, got {fps!r}; the data's own rate is 20 (KIT-ML 12.5).")
    value = float(fps)
    top = MAX_GIF_FPS if out is not None and str(out).lower().endswith(".gif") else MAX_FPS
    if not np.isfinite(value) or not MIN_FPS <= value <= top:
        kind = " for a GIF" if top == MAX_GIF_FPS else ""
        raise T2MLabError(f"{what} {value:g} is outside {MIN_FPS:g} to {top:g} frames per second{kind}; give a rate in that "
                          "range (the data's own rate is 20, KIT-ML 12.5).")
    return value


def grid_step(span: float, step: float = 0.5) -> float:
    """The ground grid's spacing for a floor ``span`` metres wide: ``step``, or a whole multiple
    of it that keeps the lines per axis at ``MAX_GRID_LINES`` or fewer (a huge floor would
    otherwise draw millions of lines)."""
    return step * max(1, math.ceil(float(span) / step / MAX_GRID_LINES))


def resolve_skeleton(skeleton: Any = None, num_joints: int | None = None):
    """A ``Skeleton`` from a name, a Skeleton, or ``None`` (guessed from the joint count)."""
    from t2mlab.skeleton import get_skeleton

    if skeleton is None:
        if num_joints == 21:
            return get_skeleton("kit")
        return get_skeleton("t2m")
    if isinstance(skeleton, str):
        return get_skeleton(skeleton)
    return skeleton  # a Skeleton, or any object with parents / bones / body_part (tests)


def skeleton_bones(skel) -> list[tuple[int, int]]:
    """``(parent, child)`` pairs, from ``skel.bones`` or else from ``skel.parents``."""
    bones = getattr(skel, "bones", None)
    if bones is not None:
        return [tuple(b) for b in bones]
    return [(int(p), j) for j, p in enumerate(skel.parents) if p >= 0]


def joint_colours(skel) -> np.ndarray:
    """One RGB colour per joint, by body part. Shapes: -> (J, 3) uint8"""
    n = len(skel.parents)
    parts = [skel.body_part(j) if hasattr(skel, "body_part") else "spine" for j in range(n)]
    return np.array([PART_COLOURS.get(p, PART_COLOURS["spine"]) for p in parts], dtype=np.uint8)  # (J, 3)


def bone_colours(skel) -> np.ndarray:
    """One RGB colour per bone of ``skeleton_bones`` (the child joint's part). Shapes: -> (n_bones, 3)"""
    jc = joint_colours(skel)
    return np.array([jc[c] for _, c in skeleton_bones(skel)], dtype=np.uint8)


def as_joints(motion: Any, skeleton: Any = None, *, what: str = "motion", allow_frame: bool = False) -> np.ndarray:
    """Joint positions (T, J, 3) float64 from joints or HumanML3D features, checked.

    Accepts (T, J, 3) joints, (J, 3) one frame when ``allow_frame`` (returned as (1, J, 3)),
    or (T, D) features with D = 263 (t2m) or 251 (kit), decoded by
    ``t2mlab.representation.features_to_joints`` (pass DE-normalised features: multiply a
    model's output by Std and add Mean first). Joints more than ``skeleton.MM_THRESHOLD`` units tall
    are taken to be millimetres and returned in metres; a joint more than ``MAX_REACH_M``
    (10 km) from the origin is an error (wrong units).

    Shapes: motion (T, J, 3) | (T, D) | (J, 3) -> (T, J, 3)
    """
    if hasattr(motion, "detach"):  # a torch tensor
        motion = motion.detach().cpu().numpy()
    try:
        arr = np.asarray(motion, dtype=np.float64)
    except (TypeError, ValueError):
        raise T2MLabError(f"{what} must be a numeric array of joints (T, J, 3) or features (T, 263); got {type(motion).__name__}.") from None
    if arr.ndim == 2 and arr.shape[1] in (263, 251):
        name = "t2m" if arr.shape[1] == 263 else "kit"
        if skeleton is None:
            skeleton = name
        if arr.shape[0] < 2:
            raise T2MLabError(f"{what} has {arr.shape[0]} feature frame(s); pass at least 2 frames of features (T, {arr.shape[1]}).")
        if not np.isfinite(arr).all():
            raise T2MLabError(f"{what} contains NaN or inf; pass finite features.")
        from t2mlab.representation import features_to_joints

        arr = np.asarray(features_to_joints(arr.astype(np.float32), skeleton=skeleton), dtype=np.float64)  # (T, J, 3)
    elif arr.ndim == 2 and arr.shape[1] == 3 and allow_frame:
        arr = arr[None]  # (1, J, 3)
    if arr.ndim != 3 or arr.shape[-1] != 3 or (arr.shape[1] not in (21, 22) and skeleton is None):
        raise T2MLabError(
            f"{what} must be joints (T, 22, 3) / (T, 21, 3) or features (T, 263) / (T, 251); got shape {arr.shape}."
        )
    if arr.shape[0] == 0:
        raise T2MLabError(f"{what} has no frames; pass at least one frame.")
    if not np.isfinite(arr).all():
        raise T2MLabError(f"{what} contains NaN or inf; pass finite joint positions.")
    millimetres = in_millimetres(arr)
    if millimetres:
        # A body more than 20 units tall is not in metres: take millimetres (as MMM / KIT-ML
        # exports commonly are) so cameras, grids and radii made for metres still fit.
        arr = arr / 1000.0
    reach = float(np.abs(arr).max())
    if reach > MAX_REACH_M:
        read = " (read as millimetres)" if millimetres else ""
        raise T2MLabError(f"{what} has a joint {reach:.3g} m from the origin{read}, which no real motion does; pass "
                          f"joints in metres (millimetres are divided by 1000 automatically) within {MAX_REACH_M:g} m.")
    skel = resolve_skeleton(skeleton, arr.shape[1])
    if arr.shape[1] != len(skel.parents):
        raise T2MLabError(
            f"{what} has {arr.shape[1]} joints but skeleton {getattr(skel, 'name', '?')!r} has {len(skel.parents)}; pass the matching skeleton."
        )
    return arr


@contextmanager
def atomic_output(path: Path) -> Iterator[Path]:
    """``t2mlab.io.atomic_path`` with a temporary file that keeps ``path``'s suffix (ffmpeg
    and the GIF writer choose the container from it)."""
    with atomic_path(path, suffix=Path(path).suffix) as tmp:
        yield tmp
