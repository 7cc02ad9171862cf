"""Quaternion and continuous-6D rotation helpers for the HumanML3D representation.

This is the small set of rotation maths the HumanML3D feature extraction (Guo et al.,
CVPR 2022, Sec. 3 / supplementary "pose representation") needs, written from the fact
sheet ``humanml3d-representation.md`` Sec. 1:

* quaternions are ``(w, x, y, z)`` with the Hamilton product; ``qrot(q, v)`` is the active
  rotation ``q v q^-1`` (the official ``common/quaternion.py`` formula
  ``v + 2 (w (u x v) + u x (u x v))``);
* ``qbetween(a, b)`` is the shortest-arc rotation taking ``a`` to ``b``, built as
  ``[|a||b| + a.b, a x b]`` and normalised, so ``w >= 0`` always (this is what makes the
  official heading wrap when the forward vector passes -Z; see ``representation.py``);
* continuous 6D ("cont6d", Zhou et al. 2019) is the **first two columns** of the rotation
  matrix, ``(R00, R10, R20, R01, R11, R21)``; ``cont6d_to_matrix`` is the official
  Gram-Schmidt ``x = n(c[0:3])``, ``z = n(x x c[3:6])``, ``y = z x x``, columns ``[x y z]``.

Every function takes numpy arrays *or* torch tensors and returns the same kind, with the
dtype it was given (float32 stays float32, float64 stays float64); leading dimensions
broadcast.  The official ``*_np`` helpers always compute in float32; callers that want that
behaviour cast first (``representation.joints_to_features`` has a float32 path that does).

Shapes: quaternions ``(..., 4)``, vectors ``(..., 3)``, matrices ``(..., 3, 3)``,
cont6d ``(..., 6)``.
"""

from __future__ import annotations

import sys
from typing import Any

import numpy as np

Array = Any  # numpy.ndarray or torch.Tensor


def _is_torch(x: Array) -> bool:
    # torch is only imported by callers that pass tensors, so never import it here.
    torch = sys.modules.get("torch")
    return torch is not None and isinstance(x, torch.Tensor)


def _stack(xs: list, like: Array) -> Array:
    """Stack along a new last axis, broadcasting (numpy: fills a preallocated array, which
    is several times faster than ``np.stack`` for the small arrays used here)."""
    if _is_torch(like):
        import torch

        return torch.stack(torch.broadcast_tensors(*xs), dim=-1)
    xs = [np.asarray(x) for x in xs]
    shape = xs[0].shape
    if any(x.shape != shape for x in xs):
        shape = np.broadcast_shapes(*(x.shape for x in xs))
    out = np.empty(shape + (len(xs),), dtype=np.result_type(*xs))
    for i, x in enumerate(xs):
        out[..., i] = x
    return out


def _sum_last(x: Array) -> Array:
    """Sum over a short last axis.  numpy's ``sum(-1)`` over 3 or 4 elements is ~5x slower
    than adding the components, and the sequential order gives the same rounding."""
    if _is_torch(x):
        return x.sum(-1)
    acc = x[..., 0]
    for i in range(1, x.shape[-1]):
        acc = acc + x[..., i]
    return acc


def _sqrt(x: Array) -> Array:
    if _is_torch(x):
        import torch

        return torch.sqrt(x)
    return np.sqrt(x)


def _where(cond: Array, a: Array, b: Array) -> Array:
    if _is_torch(cond):
        import torch

        return torch.where(cond, a, b)
    return np.where(cond, a, b)


def cross(a: Array, b: Array) -> Array:
    """Cross product over the LAST axis (the official code's ``torch.cross`` without ``dim``
    picks the first axis of size 3 instead, which breaks 3-frame clips; we do not copy that).

    Shapes: a (..., 3), b (..., 3) -> (..., 3)
    """
    ax, ay, az = a[..., 0], a[..., 1], a[..., 2]
    bx, by, bz = b[..., 0], b[..., 1], b[..., 2]
    return _stack([ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx], a)


def dot(a: Array, b: Array) -> Array:
    """Inner product over the last axis, keeping it.  Shapes: (..., K), (..., K) -> (..., 1)"""
    return _sum_last(a * b)[..., None]


def normalize(v: Array) -> Array:
    """``v / |v|`` over the last axis (NaN for a zero vector, like the official code)."""
    return v / _sqrt(_sum_last(v * v))[..., None]


def qnormalize(q: Array) -> Array:
    """Unit quaternion.  Shapes: (..., 4) -> (..., 4)"""
    return normalize(q)


def qmul(q: Array, r: Array) -> Array:
    """Hamilton product ``q r`` (apply ``r`` first, then ``q``).

    Shapes: q (..., 4), r (..., 4) -> (..., 4)   (leading dims broadcast)
    """
    q0, q1, q2, q3 = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    r0, r1, r2, r3 = r[..., 0], r[..., 1], r[..., 2], r[..., 3]
    # Same term order as the official outer-product form, so float32 rounding is alike.
    w = r0 * q0 - r1 * q1 - r2 * q2 - r3 * q3
    x = r0 * q1 + r1 * q0 - r2 * q3 + r3 * q2
    y = r0 * q2 + r1 * q3 + r2 * q0 - r3 * q1
    z = r0 * q3 - r1 * q2 + r2 * q1 + r3 * q0
    return _stack([w, x, y, z], q)


def qinv(q: Array) -> Array:
    """Conjugate (the inverse of a unit quaternion, as the official ``qinv``).

    Shapes: (..., 4) -> (..., 4)
    """
    if _is_torch(q):
        import torch

        sign = torch.tensor([1.0, -1.0, -1.0, -1.0], dtype=q.dtype, device=q.device)
    else:
        sign = np.array([1.0, -1.0, -1.0, -1.0], dtype=q.dtype)
    return q * sign


def qrot(q: Array, v: Array) -> Array:
    """Rotate vectors by unit quaternions: ``q v q^-1``.

    Shapes: q (..., 4), v (..., 3) -> (..., 3)   (leading dims broadcast)
    """
    qvec = q[..., 1:]
    uv = cross(qvec, v)
    uuv = cross(qvec, uv)
    return v + 2 * (q[..., :1] * uv + uuv)


def qbetween(a: Array, b: Array) -> Array:
    """Shortest-arc unit quaternion taking direction ``a`` to direction ``b``; ``w >= 0``.

    Built as ``[|a||b| + a.b, a x b]`` then normalised (official ``qbetween``).  The official
    result is NaN for exactly opposite vectors; here that case (only) returns the 180-degree
    turn about ``a x e`` for the first world axis ``e`` not parallel to ``a`` -- a deliberate
    difference so synthetic poses with a bone exactly reversed stay finite.

    Shapes: a (..., 3), b (..., 3) -> (..., 4)
    """
    v = cross(a, b)
    w = _sqrt(_sum_last(a * a) * _sum_last(b * b))[..., None] + dot(a, b)
    q = _stack([w[..., 0], v[..., 0], v[..., 1], v[..., 2]], v)
    n2 = _sum_last(q * q)[..., None]
    bad = n2 <= 0
    if bool(bad.any()):
        # 180 degrees about an axis perpendicular to a: axis = a x e, e = x or z.
        a = a + 0 * v  # broadcast to the output shape
        ex = a * 0
        ex[..., 0] = 1
        ez = a * 0
        ez[..., 2] = 1
        ax = cross(a, ex)
        ax2 = (ax * ax).sum(-1)[..., None]
        ax = _where(ax2 > 1e-12 * (a * a).sum(-1)[..., None], ax, cross(a, ez))
        flip = _stack([ax[..., 0] * 0, ax[..., 0], ax[..., 1], ax[..., 2]], ax)
        q = _where(bad, flip, q)
        n2 = _sum_last(q * q)[..., None]
    return q / _sqrt(n2)


def quat_about_y(angle: Array) -> Array:
    """Rotation by ``angle`` radians about +Y: ``(cos(a/2), 0, sin(a/2), 0)``.

    Shapes: (...) -> (..., 4)
    """
    if _is_torch(angle):
        import torch

        c, s = torch.cos(angle / 2), torch.sin(angle / 2)
    else:
        angle = np.asarray(angle)
        c, s = np.cos(angle / 2), np.sin(angle / 2)
    return _stack([c, s * 0, s, s * 0], c)


def quat_to_matrix(q: Array) -> Array:
    """Rotation matrix of a quaternion (official ``quaternion_to_matrix``; ``2/|q|^2`` scaling,
    so a non-unit quaternion is treated as its normalised self).

    Shapes: (..., 4) -> (..., 3, 3)
    """
    r, i, j, k = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    two_s = 2.0 / _sum_last(q * q)
    rows = [
        1 - two_s * (j * j + k * k), two_s * (i * j - k * r), two_s * (i * k + j * r),
        two_s * (i * j + k * r), 1 - two_s * (i * i + k * k), two_s * (j * k - i * r),
        two_s * (i * k - j * r), two_s * (j * k + i * r), 1 - two_s * (i * i + j * j),
    ]
    m = _stack(rows, q)  # (..., 9)
    return m.reshape(tuple(m.shape[:-1]) + (3, 3))  # (..., 3, 3)


def matrix_to_quat(m: Array) -> Array:
    """Unit quaternion (``w >= 0``) of a rotation matrix, numerically safe for any angle.

    Not part of the official pipeline (it never converts back); provided for exporters.

    Shapes: (..., 3, 3) -> (..., 4)
    """
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    # Four candidate |components| from the diagonal; pick the largest to divide by.
    cands = [1 + m00 + m11 + m22, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22]
    c = _stack(cands, m00)  # (..., 4)
    if _is_torch(m):
        best = c.argmax(-1)
    else:
        best = np.argmax(c, axis=-1)
    c = c * (c > 0)
    s = _sqrt(c) * 0.5  # |w|, |x|, |y|, |z| candidates
    w0, x0, y0, z0 = s[..., 0], s[..., 1], s[..., 2], s[..., 3]
    d21, d02, d10 = m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]
    s21, s02, s10 = m[..., 2, 1] + m[..., 1, 2], m[..., 0, 2] + m[..., 2, 0], m[..., 1, 0] + m[..., 0, 1]
    eps = 1e-30
    qa = _stack([w0, d21 / (4 * w0 + eps), d02 / (4 * w0 + eps), d10 / (4 * w0 + eps)], m00)
    qb = _stack([d21 / (4 * x0 + eps), x0, s10 / (4 * x0 + eps), s02 / (4 * x0 + eps)], m00)
    qc = _stack([d02 / (4 * y0 + eps), s10 / (4 * y0 + eps), y0, s21 / (4 * y0 + eps)], m00)
    qd = _stack([d10 / (4 * z0 + eps), s02 / (4 * z0 + eps), s21 / (4 * z0 + eps), z0], m00)
    b = best[..., None]
    q = _where(b == 0, qa, _where(b == 1, qb, _where(b == 2, qc, qd)))
    q = q * _where(q[..., :1] < 0, -1.0 + 0 * q[..., :1], 1.0 + 0 * q[..., :1])
    return qnormalize(q)


def matrix_to_cont6d(m: Array) -> Array:
    """Continuous 6D: the first two COLUMNS of the matrix, ``(R00,R10,R20, R01,R11,R21)``.

    Shapes: (..., 3, 3) -> (..., 6)
    """
    if _is_torch(m):
        import torch

        return torch.cat([m[..., :, 0], m[..., :, 1]], dim=-1)
    return np.concatenate([m[..., :, 0], m[..., :, 1]], axis=-1)


def quat_to_cont6d(q: Array) -> Array:
    """Continuous 6D of a quaternion (official ``quaternion_to_cont6d``).

    Shapes: (..., 4) -> (..., 6)
    """
    return matrix_to_cont6d(quat_to_matrix(q))


def cont6d_to_matrix(c: Array) -> Array:
    """Rotation matrix from continuous 6D with the official Gram-Schmidt order.

    ``x = n(c[0:3])``, ``z = n(x x c[3:6])``, ``y = z x x``; the columns are ``[x y z]``.

    Shapes: (..., 6) -> (..., 3, 3)
    """
    x = normalize(c[..., 0:3])
    z = normalize(cross(x, c[..., 3:6]))
    y = cross(z, x)
    if _is_torch(c):
        import torch

        return torch.stack([x, y, z], dim=-1)  # (..., 3, 3) columns x, y, z
    return np.stack([x, y, z], axis=-1)  # (..., 3, 3) columns x, y, z
