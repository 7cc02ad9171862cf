"""The five T2M metrics on cases a reader can check by hand (official-t2m-code.md 11.3)."""

import warnings

import numpy as np
import pytest

from t2mlab.errors import T2MLabError
from t2mlab.eval import metrics as M

# ----------------------------------------------------------------------------- distances


def test_distance_matrix_is_the_official_formula_and_equals_direct_norms(rng):
    a, b = rng.normal(size=(7, 5)), rng.normal(size=(4, 5))
    official = np.sqrt(-2 * a @ b.T + np.sum(a**2, axis=1, keepdims=True) + np.sum(b**2, axis=1))
    direct = np.linalg.norm(a[:, None] - b[None], axis=2)
    D = M.euclidean_distance_matrix(a, b)
    assert D.shape == (7, 4)
    np.testing.assert_allclose(D, official, rtol=1e-12)
    np.testing.assert_allclose(D, direct, rtol=1e-10)


def test_distance_of_a_row_to_itself_is_zero_not_nan(rng):
    # the official formula can go slightly negative here and return NaN; we clamp to 0
    a = rng.normal(size=(50, 512)) * 10
    D = M.euclidean_distance_matrix(a, a)
    assert np.isfinite(D).all() and (D >= 0).all()
    assert np.abs(np.diagonal(D)).max() < 1e-5


# ----------------------------------------------------------------------------- R-precision


def test_r_precision_is_one_for_every_k_when_matched_pairs_coincide_and_others_are_far():
    text = 10.0 * np.eye(8)  # distinct texts sqrt(200) apart
    motion = text.copy()  # each motion sits on its own text
    for rank in ("motions", "texts"):
        np.testing.assert_array_equal(M.r_precision(text, motion, 3, rank=rank), [1.0, 1.0, 1.0])


def test_r_precision_3x3_hand_example():
    # 1-d embeddings. texts 0, 10, 20; motions 1, 22, 40.
    # text 0 : distances to motions (1, 22, 40)  -> own motion first        -> hit at k >= 1
    # text 10: distances (9, 12, 30)             -> own motion (12) second  -> hit at k >= 2
    # text 20: distances (19, 2, 20)             -> own motion (20) third   -> hit at k = 3
    text = np.array([[0.0], [10.0], [20.0]])
    motion = np.array([[1.0], [22.0], [40.0]])
    np.testing.assert_allclose(M.r_precision(text, motion, 3), [1 / 3, 2 / 3, 1.0])


def test_rank_texts_and_rank_motions_differ_on_a_hub_example():
    # texts 0 and 5, motions 1 and 100: motion 1 is the nearest motion of BOTH texts (a hub).
    # ranking motions per text (official): text 0 -> motion 1 (hit), text 5 -> motion 1 (miss): 1/2
    # ranking texts per motion (paper prose): motion 1 -> text 0 (hit), motion 100 -> text 5 (hit): 1
    text = np.array([[0.0], [5.0]])
    motion = np.array([[1.0], [100.0]])
    np.testing.assert_allclose(M.r_precision(text, motion, 2, rank="motions"), [0.5, 1.0])
    np.testing.assert_allclose(M.r_precision(text, motion, 2, rank="texts"), [1.0, 1.0])


def test_ties_are_broken_in_favour_of_the_lower_index():
    # all distances equal: stable argsort lists candidates 0, 1, 2, ... for every row, so row i
    # is a hit at k exactly when i < k
    same = np.ones((4, 3))
    np.testing.assert_allclose(M.r_precision(same, same, 3), [0.25, 0.5, 0.75])


def test_pooled_r_precision_drops_the_last_partial_pool():
    n_good, n_bad = 64, 6  # two full pools of 32, then 6 rows that would all miss
    text = 10.0 * np.eye(n_good + n_bad)
    motion = text.copy()
    motion[n_good:] = text[n_good:][::-1]  # the last 6 rows are paired with the wrong motions
    assert M.r_precision(text, motion, 1)[0] < 1.0
    np.testing.assert_array_equal(M.r_precision_pooled(text, motion, 32, 3, rng=None), [1.0, 1.0, 1.0])
    assert M.matching_score_pooled(text, motion, 32) == 0.0
    assert M.matching_score(text, motion) > 0.0


def test_pooled_r_precision_is_summed_hits_over_all_size_on_the_shuffled_pools(rng):
    text = rng.normal(size=(100, 6))
    motion = text + 0.8 * rng.normal(size=(100, 6))
    order = np.random.default_rng(5).permutation(100)[:96].reshape(3, 32)
    expected_hits = sum(M.r_precision(text[i], motion[i], 3) * 32 for i in order)
    expected_mm = sum(np.linalg.norm(text[i] - motion[i], axis=1).sum() for i in order) / 96
    r, mm = M.matching_metrics_pooled(text, motion, 32, 3, rng=5)
    np.testing.assert_allclose(r, expected_hits / 96)
    np.testing.assert_allclose(mm, expected_mm)
    np.testing.assert_allclose(M.r_precision_pooled(text, motion, rng=5), r)
    np.testing.assert_allclose(M.matching_score_pooled(text, motion, rng=5), mm)


def test_pooled_r_precision_of_unrelated_embeddings_is_at_chance_k_over_32(rng):
    text, motion = rng.normal(size=(3200, 8)), rng.normal(size=(3200, 8))
    r = M.r_precision_pooled(text, motion, 32, 3, rng=rng)
    np.testing.assert_allclose(r, np.array([1, 2, 3]) / 32, atol=0.012)


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda: M.r_precision(np.zeros((4, 2)), np.zeros((5, 2))), "same"),
        (lambda: M.r_precision(np.zeros((4, 2)), np.zeros((4, 2)), top_k=5), "top_k"),
        (lambda: M.r_precision(np.zeros((4, 2)), np.zeros((4, 2)), rank="captions"), "rank"),
        (lambda: M.r_precision(np.full((4, 2), np.nan), np.zeros((4, 2))), "NaN"),
        (lambda: M.r_precision(np.zeros(4), np.zeros(4)), "axes"),
        (lambda: M.r_precision_pooled(np.zeros((20, 2)), np.zeros((20, 2)), 32), "pool"),
        (lambda: M.matching_score(np.zeros((3, 2)), np.array([[0, 0], [1, np.inf], [0, 0]])), "NaN"),
    ],
)
def test_bad_inputs_raise_one_sentence_t2mlab_error(call, message):
    with pytest.raises(T2MLabError, match=message):
        call()


# ----------------------------------------------------------------------------- MultiModal distance


def test_matching_score_hand_example():
    text = np.array([[0.0, 0.0], [1.0, 1.0]])
    motion = np.array([[3.0, 4.0], [1.0, 1.0]])  # distances 5 and 0
    assert M.matching_score(text, motion) == pytest.approx(2.5)


# ----------------------------------------------------------------------------- FID


def test_fid_of_a_set_with_itself_is_zero(rng):
    emb = rng.normal(size=(500, 16)) @ rng.normal(size=(16, 16))
    mu, sigma = M.activation_statistics(emb)
    assert mu.shape == (16,) and sigma.shape == (16, 16)
    np.testing.assert_allclose(sigma, np.cov(emb, rowvar=False))  # unbiased, like the official code
    assert abs(M.frechet_distance(mu, sigma, mu, sigma)) < 1e-8 * np.trace(sigma)


def test_fid_of_diagonal_gaussians_is_mean_gap_plus_std_gaps():
    # closed form for diagonal covariances: |mu1 - mu2|^2 + sum_i (s1_i - s2_i)^2 with stds s
    mu1, std1 = np.array([0.0, 0.0, 0.0]), np.array([1.0, 2.0, 3.0])
    mu2, std2 = np.array([1.0, 2.0, 2.0]), np.array([2.0, 2.0, 1.0])
    # (1 + 4 + 4) + ((1-2)^2 + (2-2)^2 + (3-1)^2) = 9 + 5
    assert M.frechet_distance(mu1, np.diag(std1**2), mu2, np.diag(std2**2)) == pytest.approx(14.0)


def test_fid_is_invariant_to_a_rotation_of_the_embedding_space(rng):
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    mu1, mu2 = np.zeros(3), np.array([1.0, 2.0, 2.0])
    s1, s2 = np.diag([1.0, 4.0, 9.0]), np.diag([4.0, 4.0, 1.0])
    rotated = M.frechet_distance(q @ mu1, q @ s1 @ q.T, q @ mu2, q @ s2 @ q.T)
    assert rotated == pytest.approx(14.0, rel=1e-9)


def test_fid_of_rank_deficient_covariances_is_finite_and_silent(rng):
    # 10 embeddings in 32 dims: singular covariances, the case the official eps handling exists for
    a, b = rng.normal(size=(10, 32)), rng.normal(size=(10, 32))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # neither scipy's disp deprecation nor LinAlgWarning escapes
        fid = M.frechet_distance(*M.activation_statistics(a), *M.activation_statistics(b))
    assert np.isfinite(fid) and fid > 0


def test_fid_retries_with_eps_on_the_diagonal_when_sqrtm_is_not_finite(monkeypatch):
    calls = []
    real_sqrtm = M._sqrtm

    def flaky_sqrtm(a):
        calls.append(a)
        return np.full_like(a, np.nan) if len(calls) == 1 else real_sqrtm(a)

    monkeypatch.setattr(M, "_sqrtm", flaky_sqrtm)
    s1, s2, eps = np.diag([1.0, 4.0]), np.diag([4.0, 1.0]), 1e-2
    fid = M.frechet_distance(np.zeros(2), s1, np.zeros(2), s2, eps=eps)
    np.testing.assert_allclose(calls[1], (s1 + eps * np.eye(2)) @ (s2 + eps * np.eye(2)))
    # the traces keep the original covariances (official): 5 + 5 - 2 * 2 sqrt(1.01 * 4.01)
    assert fid == pytest.approx(10.0 - 4.0 * np.sqrt(1.01 * 4.01))


def test_fid_rejects_a_large_imaginary_part():
    # a "covariance" with a negative eigenvalue has an imaginary square root (i on the diagonal)
    with pytest.raises(T2MLabError, match="imaginary"):
        M.frechet_distance(np.zeros(2), np.diag([-1.0, 1.0]), np.zeros(2), np.eye(2))


def test_fid_rejects_mismatched_sizes():
    with pytest.raises(T2MLabError, match="one H"):
        M.frechet_distance(np.zeros(2), np.eye(2), np.zeros(3), np.eye(3))


# ----------------------------------------------------------------------------- Diversity


def _simplex(n: int, side: float) -> np.ndarray:
    return side / np.sqrt(2.0) * np.eye(n)  # n points, every pair `side` apart


def test_diversity_on_a_regular_simplex_counts_distinct_pairs():
    # every distinct pair is d apart and a pair (i, i) gives 0, so diversity * times / d is the
    # number of distinct pairs; two independent draws coincide with probability 1/N
    N, times, d = 40, 20, 3.0
    values = np.array([M.diversity(_simplex(N, d), times, rng=seed) for seed in range(200)])
    counts = values * times / d
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-9)
    assert values.max() <= d + 1e-12
    assert values.mean() == pytest.approx(d * (1 - 1 / N), abs=0.03)


def test_diversity_is_reproducible_from_a_seed_and_scales_with_the_embeddings(rng):
    emb = rng.normal(size=(400, 8))
    a = M.diversity(emb, rng=np.random.default_rng(3))
    assert a == M.diversity(emb, rng=3)
    assert M.diversity(2.5 * emb + 7.0, rng=3) == pytest.approx(2.5 * a)


def test_diversity_needs_more_embeddings_than_times():
    with pytest.raises(T2MLabError, match="more than times=300"):
        M.diversity(np.zeros((300, 4)), rng=0)
    with pytest.raises(T2MLabError, match="rng"):
        M.diversity(np.zeros((301, 4)), rng=None)


# ----------------------------------------------------------------------------- MultiModality


def test_multimodality_is_zero_when_every_text_gets_identical_samples(rng):
    per_text = rng.normal(size=(100, 1, 16))
    emb = np.repeat(per_text, 30, axis=1)  # (100, 30, 16)
    assert M.multimodality(emb, 10, rng=0) == 0.0


def test_multimodality_ignores_how_far_apart_the_texts_are(rng):
    emb = rng.normal(size=(20, 30, 4))
    moved = emb + 100.0 * rng.normal(size=(20, 1, 4))  # move each text's samples together
    assert M.multimodality(moved, 10, rng=1) == pytest.approx(M.multimodality(emb, 10, rng=1))


def test_multimodality_on_a_simplex_per_text():
    K, d = 30, 2.0
    emb = np.stack([_simplex(K, d), _simplex(K, d) + 5.0])  # (2, K, K)
    values = np.array([M.multimodality(emb, 10, rng=s) for s in range(300)])
    assert values.max() <= d + 1e-12
    assert values.mean() == pytest.approx(d * (1 - 1 / K), abs=0.03)


def test_multimodality_needs_three_axes_and_more_samples_than_times():
    with pytest.raises(T2MLabError, match="3 axes"):
        M.multimodality(np.zeros((30, 4)), rng=0)
    with pytest.raises(T2MLabError, match="more than times=10"):
        M.multimodality(np.zeros((5, 10, 4)), rng=0)


def test_older_scipy_sqrtm_api_is_called_with_disp_false(monkeypatch):
    # scipy < 1.16 returns (sqrtm, error estimate) with disp=False; the wrapper keeps [0]
    calls = []

    def old_sqrtm(a, disp=True):
        calls.append(disp)
        return np.diag(np.sqrt(np.diagonal(a))), 0.0

    monkeypatch.setattr(M, "_SQRTM_HAS_NO_DISP", False)
    monkeypatch.setattr(M.scipy.linalg, "sqrtm", old_sqrtm)
    assert M.frechet_distance(np.zeros(2), np.diag([1.0, 4.0]), np.zeros(2), np.diag([4.0, 1.0])) == pytest.approx(2.0)
    assert calls == [False]


def test_protocol_constants_are_the_official_ones():
    assert (M.POOL_SIZE, M.TOP_K, M.DIVERSITY_TIMES, M.MM_NUM_TIMES) == (32, 3, 300, 10)
