"""Quaternion / continuous-6D helpers: known values, conventions, dtype and torch parity."""

import numpy as np
import pytest
import torch

from t2mlab import quaternion as Q


def _unit_quats(rng, n):
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def test_qrot_is_the_active_rotation_of_the_hamilton_product(rng):
    q, r = _unit_quats(rng, 50), _unit_quats(rng, 50)
    v = rng.normal(size=(50, 3))
    # rotating by q r is rotating by r then by q
    np.testing.assert_allclose(Q.qrot(Q.qmul(q, r), v), Q.qrot(q, Q.qrot(r, v)), atol=1e-12)
    np.testing.assert_allclose(Q.qrot(Q.qinv(q), Q.qrot(q, v)), v, atol=1e-12)
    # a quarter turn about +Y takes +Z to +X
    np.testing.assert_allclose(Q.qrot(Q.quat_about_y(np.pi / 2), np.array([0.0, 0.0, 1.0])), [1, 0, 0], atol=1e-15)
    # matrices agree with qrot
    np.testing.assert_allclose((Q.quat_to_matrix(q) @ v[..., None])[..., 0], Q.qrot(q, v), atol=1e-12)


def test_qbetween_is_shortest_arc_with_nonnegative_w(rng):
    a, b = rng.normal(size=(200, 3)), rng.normal(size=(200, 3))
    q = Q.qbetween(a, b)
    assert (q[:, 0] >= 0).all()
    unit_b = b / np.linalg.norm(b, axis=1, keepdims=True)
    np.testing.assert_allclose(Q.qrot(q, a / np.linalg.norm(a, axis=1, keepdims=True)), unit_b, atol=1e-12)
    # shortest arc: the rotation axis is perpendicular to both (no twist)
    np.testing.assert_allclose((q[:, 1:] * a).sum(-1), 0, atol=1e-12)


def test_qbetween_of_opposite_vectors_is_a_finite_half_turn():
    a = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])
    q = Q.qbetween(a, -a)  # the official code gives NaN here
    assert np.isfinite(q).all()
    np.testing.assert_allclose(Q.qrot(q, a), -a, atol=1e-12)


def test_cont6d_is_the_first_two_columns_and_gram_schmidt_inverts_it(rng):
    m = Q.quat_to_matrix(_unit_quats(rng, 20))
    c = Q.matrix_to_cont6d(m)
    np.testing.assert_array_equal(c[:, :3], m[:, :, 0])
    np.testing.assert_array_equal(c[:, 3:], m[:, :, 1])
    np.testing.assert_allclose(Q.cont6d_to_matrix(c), m, atol=1e-12)
    # a perturbed 6D vector still gives a proper rotation
    r = Q.cont6d_to_matrix(c + 0.1 * rng.normal(size=c.shape))
    np.testing.assert_allclose(r @ np.swapaxes(r, -1, -2), np.broadcast_to(np.eye(3), r.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(r), 1, atol=1e-12)


def test_matrix_to_quat_inverts_quat_to_matrix_for_all_angles(rng):
    q = _unit_quats(rng, 500)
    q[:3] = [[0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]  # half turns (w = 0)
    q *= np.where(q[:, :1] < 0, -1, 1)
    np.testing.assert_allclose(Q.matrix_to_quat(Q.quat_to_matrix(q)), q, atol=1e-9)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_dtype_is_kept_and_torch_matches_numpy(rng, dtype):
    q, v = _unit_quats(rng, 30).astype(dtype), rng.normal(size=(30, 3)).astype(dtype)
    tq, tv = torch.from_numpy(q), torch.from_numpy(v)
    for fn, args, targs in [
        (Q.qmul, (q, q[::-1]), (tq, tq.flip(0))),
        (Q.qrot, (q, v), (tq, tv)),
        (Q.qbetween, (v, v[::-1]), (tv, tv.flip(0))),
        (Q.quat_to_cont6d, (q,), (tq,)),
        (Q.cont6d_to_matrix, (Q.quat_to_cont6d(q),), (Q.quat_to_cont6d(tq),)),
    ]:
        out, tout = fn(*args), fn(*targs)
        assert out.dtype == dtype and tout.dtype == tq.dtype
        np.testing.assert_allclose(tout.numpy(), out, atol=1e-6 if dtype == np.float32 else 1e-12)
