"""Dataset statistics and feature normalisation, the HumanML3D / T2M way.

Facts implemented (humanml3d-representation.md §5; official-t2m-code.md §5.5, §8 items 1-2):

- ``Mean.npy`` is the per-dimension mean over ALL frames of ALL feature files (test and
  mirrored files included), skipping files that contain NaN (HumanML3D
  ``cal_mean_variance.ipynb``).
- ``Std.npy`` is the per-dimension population std (ddof 0), then **replaced by its mean
  within each of the 7 feature groups**: root rotation velocity [0], root linear velocity
  [1:3], root height [3], ric [4:4+3(J-1)], rot6d, local velocity, foot contacts.
- Training (text-to-motion ``Text2MotionDataset`` / ``MotionDatasetV2`` with ``is_train``)
  divides std[0:4] and the 4 contact dims by ``feat_bias = 5`` *in place*, and the train and
  val datasets share one array, so the released ``meta/std.npy`` carries these 8 dims
  divided by **25**. ``training_std`` reproduces that by default and names it.
- Normalisation is ``(x - mean) / std``.

Shapes: features (T, D) with D = 12 J - 1 (263 for J=22, 251 for J=21).
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from t2mlab.errors import T2MLabError

#: feature size -> joints (D = 4 + 3(J-1) + 6(J-1) + 3J + 4 = 12J - 1)
KNOWN_DIMS = {263: 22, 251: 21}
DATASET_DIMS = {"t2m": 263, "kit": 251}


def joints_for_dim(dim: int) -> int:
    """Number of joints J of a D-dimensional HumanML3D feature (D = 12 J - 1)."""
    if dim < 23 or (dim + 1) % 12:
        raise T2MLabError(f"feature size {dim} is not a HumanML3D size (12*J - 1: 263 for t2m, 251 for kit)")
    return (dim + 1) // 12


def feature_groups(dim: int) -> dict[str, slice]:
    """The 7 feature groups of a D-dim feature, in order, as slices of the last axis."""
    j = joints_for_dim(dim)
    ric_end = 4 + 3 * (j - 1)
    rot_end = 4 + 9 * (j - 1)
    vel_end = rot_end + 3 * j
    return {
        "root_rot_vel": slice(0, 1),
        "root_lin_vel": slice(1, 3),
        "root_y": slice(3, 4),
        "ric": slice(4, ric_end),
        "rot6d": slice(ric_end, rot_end),
        "local_vel": slice(rot_end, vel_end),
        "foot_contact": slice(vel_end, dim),
    }


def group_average(std: np.ndarray) -> np.ndarray:
    """Replace each dim of a (D,) std by the mean of its feature group (HumanML3D Std.npy)."""
    std = np.asarray(std, dtype=np.float64)
    if std.ndim != 1:
        raise T2MLabError(f"std must be a 1-d (D,) array, got shape {std.shape}")
    out = std.copy()
    for group in feature_groups(std.shape[0]).values():
        out[group] = std[group].mean()
    return out


def mean_std(feature_arrays: Iterable[np.ndarray], dim: int | str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Mean.npy and Std.npy of a set of (T, D) feature arrays, computed the HumanML3D way.

    ``dim`` is D, a dataset name (``"t2m"`` 263, ``"kit"`` 251) or None (taken from the first
    array). For a folder, as official, pass every file: ``mean_std(folder.features(i) for i in
    folder.ids())``.

    Frames of all arrays are pooled. An array containing NaN is skipped, as official; one
    containing inf is skipped too (official only tests NaN, but inf would make every
    statistic inf). Accumulation is in float64 with Chan's pairwise merge, so the result
    does not depend on holding all frames in memory; the official float32 ``np.mean`` on
    the concatenation agrees to float32 rounding. Returns float32 (D,) arrays.
    """
    if isinstance(dim, str):
        if dim not in DATASET_DIMS:
            raise T2MLabError(f"unknown dataset {dim!r}; use 't2m' (263 dims) or 'kit' (251 dims)")
        dim = DATASET_DIMS[dim]
    count = 0
    mean = None
    m2 = None
    for features in feature_arrays:
        x = np.asarray(features)
        if x.ndim != 2:
            raise T2MLabError(f"feature arrays must be (T, D), got shape {x.shape}")
        if dim is None:
            dim = x.shape[1]
        if x.shape[1] != dim:
            raise T2MLabError(f"feature array has {x.shape[1]} dims but the others have {dim}; mix of t2m and kit data?")
        if x.shape[0] == 0 or not np.isfinite(x).all():
            continue
        x = x.astype(np.float64)
        n = x.shape[0]
        x_mean = x.mean(axis=0)
        x_m2 = ((x - x_mean) ** 2).sum(axis=0)
        if mean is None:
            count, mean, m2 = n, x_mean, x_m2
            continue
        total = count + n
        delta = x_mean - mean
        mean = mean + delta * (n / total)
        m2 = m2 + x_m2 + delta**2 * (count * n / total)
        count = total
    if mean is None:
        raise T2MLabError("no finite, non-empty feature array to compute Mean/Std from; check the feature files")
    joints_for_dim(dim)  # validates the size before grouping
    std = np.sqrt(m2 / count)  # population std (ddof 0), as np.std
    return mean.astype(np.float32), group_average(std).astype(np.float32)


def training_std(std: np.ndarray, *, feat_bias: float = 5.0, official_double_division: bool = True) -> np.ndarray:
    """The std used for training: root (dims 0:4) and foot-contact (last 4) std divided.

    The official code intends ``std / feat_bias`` on those 8 dims, but the division is done
    in place on an array shared by the train and val datasets, so it happens twice and the
    released ``meta/std.npy`` has them divided by ``feat_bias**2 = 25``. That effective
    behaviour is the default (``official_double_division=True``), needed so the evaluator
    sees its training input distribution; pass False for the intended single division.
    The input is not modified. Shapes: std (D,) -> (D,).
    """
    std = np.asarray(std)
    if std.ndim != 1:
        raise T2MLabError(f"std must be a 1-d (D,) array, got shape {std.shape}")
    if not feat_bias > 0:
        raise T2MLabError(f"feat_bias must be > 0, got {feat_bias}")
    groups = feature_groups(std.shape[0])
    divisor = feat_bias**2 if official_double_division else feat_bias
    out = std.astype(np.float64)
    out[0:4] /= divisor  # root rot vel, root lin vel, root y
    out[groups["foot_contact"]] /= divisor
    return out.astype(std.dtype if std.dtype.kind == "f" else np.float32)


def _like(x, array: np.ndarray):
    # torch tensors get mean/std as tensors of their own dtype/device; numpy stays numpy.
    if hasattr(x, "new_tensor"):
        return x.new_tensor(array)
    return array


def _check(x, mean: np.ndarray, std: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    mean = np.asarray(mean)
    std = np.asarray(std)
    if mean.ndim != 1 or std.shape != mean.shape:
        raise T2MLabError(f"mean and std must both be (D,), got {mean.shape} and {std.shape}")
    if x.shape[-1] != mean.shape[0]:
        raise T2MLabError(f"features have {x.shape[-1]} dims but mean/std have {mean.shape[0]}; wrong dataset statistics?")
    if not (np.isfinite(std).all() and (std > 0).all()):
        raise T2MLabError("std has zero, negative or non-finite entries; recompute Mean/Std with mean_std()")
    return mean, std


def normalize(x, mean: np.ndarray, std: np.ndarray):
    """``(x - mean) / std`` over the last axis. Shapes: (..., D) -> (..., D); numpy or torch."""
    mean, std = _check(x, mean, std)
    return (x - _like(x, mean)) / _like(x, std)


def denormalize(x, mean: np.ndarray, std: np.ndarray):
    """``x * std + mean``, the inverse of ``normalize``. Shapes: (..., D) -> (..., D)."""
    mean, std = _check(x, mean, std)
    return x * _like(x, std) + _like(x, mean)
