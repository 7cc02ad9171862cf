"""The five T2M metrics as pure functions of evaluator embeddings (paper section 5.1.1).

Everything is computed from the co-embeddings of the contrastive text and motion encoders;
the embeddings are not L2-normalised and every distance is a raw Euclidean distance, as in
the official ``utils/metrics.py`` (official-t2m-code.md section 11.3):

- **R-precision** (top 1/2/3): within a pool of 32 matched pairs, rank the candidates by
  distance and count a hit at k when the matched one is among the first k. The official code
  ranks *motions for each text*; the paper's prose ranks *texts for each motion*
  (``rank="texts"``). The protocol shuffles, cuts pools of 32, drops the last partial pool and
  divides the summed hits by 32 * n_pools (``r_precision_pooled``).
- **MultiModal distance** ("matching score" in the official code): mean distance between
  each text and its own motion, ``sum(trace(D)) / all_size`` over the same pools.
- **FID**: Frechet distance between Gaussians fitted to two embedding sets, with the official
  handling of near-singular covariance products.
- **Diversity**: mean distance between two independent random index sets of 300 embeddings.
- **MultiModality**: the same within the 30 motions generated for each of 100 texts, with 10
  pairs.

Deliberate differences from the official code, each said again where it lives: squared
distances that rounding makes slightly negative are clamped to 0 (the official code returns
NaN there); arithmetic is float64 (the official embeddings are float32); ties in a ranking
are broken by ``argsort(kind="stable")``; FID raises instead of returning NaN when the
covariance product has no finite square root even after adding eps.

Shapes: B items (texts or motions; rows of the two arrays are matched pairs), H the
evaluator's co-embedding size (512 at paper size), K motions generated per text for
MultiModality (``mm_num_repeats = 30``; a letter local to this module).
"""

from __future__ import annotations

import re
import warnings

import numpy as np
import scipy
import scipy.linalg

from t2mlab.errors import T2MLabError

GT_NAME = "real motions"
#: metric keys in the order of the paper's Tables 2-4, and their column names
METRICS = ("top1", "top2", "top3", "fid", "mm_dist", "diversity", "multimodality")
LABELS = {"top1": "R-precision top-1", "top2": "top-2", "top3": "top-3", "fid": "FID",
          "mm_dist": "MultiModal dist", "diversity": "Diversity", "multimodality": "MultiModality"}
#: better direction per metric: +1 higher, -1 lower, 0 closer to the real motions
DIRECTION = {"top1": 1, "top2": 1, "top3": 1, "fid": -1, "mm_dist": -1, "diversity": 0, "multimodality": 1}

#: protocol constants of the official ``final_evaluations.py`` (official-t2m-code.md 11.2)
POOL_SIZE = 32
TOP_K = 3
DIVERSITY_TIMES = 300
MM_NUM_TIMES = 10

# scipy 1.16 deprecated sqrtm's `disp` (it warns, and from 1.20 the error estimate is gone):
# call it the new way there and the official way (`disp=False`, keep [0]) on older scipy.
_SCIPY_VERSION = tuple(int(p) for p in re.match(r"(\d+)\.(\d+)", scipy.__version__).groups())
_SQRTM_HAS_NO_DISP = _SCIPY_VERSION >= (1, 16)

RngLike = np.random.Generator | int


# ----------------------------------------------------------------------------- validation


def _as_array(x, name: str, ndim: int) -> np.ndarray:
    """``x`` as a finite float64 array with ``ndim`` axes and no empty axis, or T2MLabError."""
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise T2MLabError(f"{name} must be a numeric array (numpy, or a detached CPU tensor): {exc}") from None
    if arr.ndim != ndim:
        raise T2MLabError(f"{name} must have {ndim} axes, got shape {arr.shape}")
    if 0 in arr.shape:
        raise T2MLabError(f"{name} is empty (shape {arr.shape}); pass at least one embedding")
    if not np.isfinite(arr).all():
        raise T2MLabError(f"{name} contains NaN or inf; check the evaluator's inputs (padding, lengths, normalisation)")
    return arr


def _as_pair(text_emb, motion_emb) -> tuple[np.ndarray, np.ndarray]:
    text = _as_array(text_emb, "text_emb", 2)
    motion = _as_array(motion_emb, "motion_emb", 2)
    if text.shape != motion.shape:
        raise T2MLabError(
            f"text_emb {text.shape} and motion_emb {motion.shape} must have the same (B, H) shape, "
            "row i of each being a matched pair"
        )
    return text, motion


def _as_rng(rng, name: str = "rng") -> np.random.Generator:
    if isinstance(rng, np.random.Generator):
        return rng
    if isinstance(rng, (int, np.integer)) and not isinstance(rng, bool):
        return np.random.default_rng(int(rng))
    raise T2MLabError(f"{name} must be an np.random.Generator or an int seed, got {type(rng).__name__}")


def _check_top_k(top_k: int, pool: int) -> int:
    if not isinstance(top_k, (int, np.integer)) or isinstance(top_k, bool) or not 1 <= top_k <= pool:
        raise T2MLabError(f"top_k must be an integer between 1 and the pool size {pool}, got {top_k!r}")
    return int(top_k)


# ----------------------------------------------------------------------------- distances


def euclidean_distance_matrix(a, b) -> np.ndarray:
    """All Euclidean distances between the rows of ``a`` and of ``b``, the official way.

    ``D[i, j] = sqrt(-2 a_i.b_j + |a_i|^2 + |b_j|^2)`` (official ``euclidean_distance_matrix``).
    Rounding can make the bracket slightly negative when a_i == b_j; the official code then
    returns NaN, here it is clamped to 0 (the only difference).

    Shapes: a (B1, H), b (B2, H) -> (B1, B2).
    """
    a = _as_array(a, "a", 2)
    b = _as_array(b, "b", 2)
    if a.shape[1] != b.shape[1]:
        raise T2MLabError(f"a {a.shape} and b {b.shape} must have the same embedding size H")
    d1 = -2.0 * a @ b.T  # (B1, B2)
    d2 = np.sum(a * a, axis=1, keepdims=True)  # (B1, 1)
    d3 = np.sum(b * b, axis=1)  # (B2,)
    return np.sqrt(np.maximum(d1 + d2 + d3, 0.0))  # (B1, B2); clamp: see docstring


def _matched_distances(text: np.ndarray, motion: np.ndarray) -> np.ndarray:
    """The diagonal of ``euclidean_distance_matrix(text, motion)`` without the B x B matrix."""
    dot = np.einsum("bh,bh->b", text, motion)  # (B,)
    sq = -2.0 * dot + np.einsum("bh,bh->b", text, text) + np.einsum("bh,bh->b", motion, motion)  # (B,)
    return np.sqrt(np.maximum(sq, 0.0))  # (B,)


# ----------------------------------------------------------------------------- R-precision


def _hits_at_k(dist: np.ndarray, top_k: int) -> np.ndarray:
    """Rows of ``dist`` whose own column is among the first k, counted for k = 1..top_k.

    ``kind="stable"`` breaks a tie in favour of the lower column index, so the matched
    candidate i wins a tie against j > i and loses it to j < i. The official code uses
    numpy's default (introsort, which promises no order among ties); with real-valued
    embeddings exact ties practically never happen, so the two agree.
    """
    B = dist.shape[0]
    order = np.argsort(dist, axis=1, kind="stable")[:, :top_k]  # (B, top_k) nearest candidates
    hit = order == np.arange(B)[:, None]  # (B, top_k) True at the matched candidate's rank
    return np.cumsum(hit, axis=1).astype(bool).sum(axis=0).astype(np.float64)  # (top_k,) hits at <= k


def r_precision(text_emb, motion_emb, top_k: int = TOP_K, *, rank: str = "motions") -> np.ndarray:
    """Fraction of matched pairs retrieved within the first k, for k = 1..top_k, in ONE pool.

    ``rank="motions"`` (default, the official code): for each text, rank all motions of the
    pool by distance; a hit at k when its own motion is among the first k.
    ``rank="texts"`` (the paper's prose): for each motion, rank the texts instead. The two
    differ when a few embeddings sit close to many others ("hubs").

    Shapes: text_emb (B, H), motion_emb (B, H), row i of each a matched pair -> (top_k,).
    """
    text, motion = _as_pair(text_emb, motion_emb)
    top_k = _check_top_k(top_k, text.shape[0])
    dist = euclidean_distance_matrix(text, motion)  # (B, B) row: text, column: motion
    if rank == "texts":
        dist = dist.T  # (B, B) row: motion, column: text
    elif rank != "motions":
        raise T2MLabError(f"rank must be 'motions' (official code) or 'texts' (paper prose), got {rank!r}")
    return _hits_at_k(dist, top_k) / text.shape[0]


def _pools(n: int, pool_size: int, rng) -> np.ndarray:
    """Row indices cut into full pools: shuffled if ``rng`` is given, last partial pool dropped."""
    if not isinstance(pool_size, (int, np.integer)) or pool_size < 1:
        raise T2MLabError(f"pool_size must be a positive integer (the protocol uses 32), got {pool_size!r}")
    n_pools = n // pool_size
    if n_pools == 0:
        raise T2MLabError(f"{n} pairs do not fill one pool of {pool_size}; pass more pairs or a smaller pool_size")
    order = np.arange(n) if rng is None else _as_rng(rng).permutation(n)
    return order[: n_pools * pool_size].reshape(n_pools, pool_size)  # (n_pools, pool_size); drop_last=True


def matching_metrics_pooled(
    text_emb, motion_emb, pool_size: int = POOL_SIZE, top_k: int = TOP_K, rng=None, *, rank: str = "motions"
) -> tuple[np.ndarray, float]:
    """R-precision and MultiModal distance over pools of ``pool_size``, in one pass like the protocol.

    The official matching pass iterates a shuffled loader with batch 32 and ``drop_last``;
    here ``rng`` (Generator or int seed; None keeps the given order) shuffles the rows, the
    rows are cut into full pools, hits are summed over pools and divided by
    ``all_size = pool_size * n_pools``; the MultiModal distance is
    ``sum over pools of trace(D) / all_size`` on the same pools.

    Shapes: text_emb (B, H), motion_emb (B, H) -> ((top_k,), scalar).
    """
    text, motion = _as_pair(text_emb, motion_emb)
    pools = _pools(text.shape[0], pool_size, rng)  # (n_pools, pool_size)
    top_k = _check_top_k(top_k, pool_size)
    hits = np.zeros(top_k)
    trace_sum = 0.0
    for idx in pools:
        hits += r_precision(text[idx], motion[idx], top_k, rank=rank) * pool_size
        trace_sum += float(_matched_distances(text[idx], motion[idx]).sum())
    all_size = pools.size
    return hits / all_size, trace_sum / all_size


def r_precision_pooled(
    text_emb, motion_emb, pool_size: int = POOL_SIZE, top_k: int = TOP_K, rng=None, *, rank: str = "motions"
) -> np.ndarray:
    """The protocol's R-precision: shuffle, pools of 32, last partial pool dropped, hits / all_size.

    Shapes: text_emb (B, H), motion_emb (B, H) -> (top_k,).
    """
    return matching_metrics_pooled(text_emb, motion_emb, pool_size, top_k, rng, rank=rank)[0]


def matching_score(text_emb, motion_emb) -> float:
    """MultiModal distance: the mean Euclidean distance between each text and its own motion.

    Uses every row (no pools); ``matching_score_pooled`` gives the protocol's value, which
    leaves out the rows of the dropped last partial pool.

    Shapes: text_emb (B, H), motion_emb (B, H) -> scalar.
    """
    text, motion = _as_pair(text_emb, motion_emb)
    return float(_matched_distances(text, motion).mean())


def matching_score_pooled(text_emb, motion_emb, pool_size: int = POOL_SIZE, rng=None) -> float:
    """The protocol's MultiModal distance, ``sum(trace(D)) / all_size`` over full pools.

    With the same ``rng`` seed it uses the same pools as ``r_precision_pooled``; to get both
    from one shuffle, call ``matching_metrics_pooled``.

    Shapes: text_emb (B, H), motion_emb (B, H) -> scalar.
    """
    return matching_metrics_pooled(text_emb, motion_emb, pool_size, 1, rng)[1]


# ----------------------------------------------------------------------------- FID


def activation_statistics(emb) -> tuple[np.ndarray, np.ndarray]:
    """Mean and unbiased covariance of a set of embeddings (official ``calculate_activation_statistics``).

    Shapes: emb (B, H) -> mu (H,), sigma (H, H).
    """
    emb = _as_array(emb, "emb", 2)
    if emb.shape[0] < 2:
        raise T2MLabError(f"activation statistics need at least 2 embeddings for a covariance, got {emb.shape[0]}")
    return np.mean(emb, axis=0), np.cov(emb, rowvar=False).reshape(emb.shape[1], emb.shape[1])  # (H,), (H, H)


def _sqrtm(a: np.ndarray) -> np.ndarray:
    """``scipy.linalg.sqrtm`` without warnings on either scipy API.

    The official ``sqrtm(..., disp=False)`` prints nothing for a singular product; newer
    scipy warns (LinAlgWarning) instead, silenced here for the same quiet behaviour -- the
    caller checks the result for finiteness and imaginary parts as the official code does.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", scipy.linalg.LinAlgWarning)
        if _SQRTM_HAS_NO_DISP:
            return scipy.linalg.sqrtm(a)
        return scipy.linalg.sqrtm(a, disp=False)[0]


def frechet_distance(mu1, sigma1, mu2, sigma2, eps: float = 1e-6) -> float:
    """Frechet distance between N(mu1, sigma1) and N(mu2, sigma2): FID on evaluator embeddings.

    ``|mu1 - mu2|^2 + Tr(sigma1) + Tr(sigma2) - 2 Tr(sqrtm(sigma1 sigma2))``, as the official
    ``calculate_frechet_distance``: when the square root is not finite, it is retaken of
    ``(sigma1 + eps I)(sigma2 + eps I)`` (the traces keep the original covariances); a small
    imaginary part from rounding is dropped, and one above 1e-3 on the diagonal is an error.
    If even the eps retry is not finite this raises (the official code would return NaN).

    Shapes: mu1, mu2 (H,), sigma1, sigma2 (H, H) -> scalar.
    """
    mu1 = _as_array(mu1, "mu1", 1)
    mu2 = _as_array(mu2, "mu2", 1)
    sigma1 = _as_array(sigma1, "sigma1", 2)
    sigma2 = _as_array(sigma2, "sigma2", 2)
    H = mu1.shape[0]
    if mu2.shape != (H,) or sigma1.shape != (H, H) or sigma2.shape != (H, H):
        raise T2MLabError(
            "FID needs mu1, mu2 of shape (H,) and sigma1, sigma2 of shape (H, H) with one H; "
            f"got {mu1.shape}, {mu2.shape}, {sigma1.shape}, {sigma2.shape}"
        )
    diff = mu1 - mu2  # (H,)
    covmean = _sqrtm(sigma1 @ sigma2)  # (H, H), possibly complex
    if not np.isfinite(covmean).all():
        # official handling of a singular product: retry with eps added to both diagonals
        offset = np.eye(H) * eps
        covmean = _sqrtm((sigma1 + offset) @ (sigma2 + offset))
        if not np.isfinite(covmean).all():
            raise T2MLabError(
                f"the covariance product has no finite square root even with eps={eps} added; "
                "the embeddings are degenerate, so pass more, distinct embeddings or a larger eps"
            )
    if np.iscomplexobj(covmean):
        imag = np.max(np.abs(np.diagonal(covmean).imag))
        if imag > 1e-3:
            raise T2MLabError(
                f"sqrtm(sigma1 @ sigma2) has an imaginary diagonal component of {imag:.3g} (> 1e-3); "
                "the covariances are not positive semi-definite, so pass covariances from activation_statistics"
            )
        covmean = covmean.real
    return float(diff @ diff + np.trace(sigma1) + np.trace(sigma2) - 2.0 * np.trace(covmean))


# ----------------------------------------------------------------------------- Diversity


def diversity(emb, times: int = DIVERSITY_TIMES, *, rng: RngLike) -> float:
    """Mean distance between ``times`` random pairs of embeddings (official ``calculate_diversity``).

    Two index sets of ``times`` are drawn, each without replacement but independently of
    each other, so a pair can be (i, i) and contribute 0 (kept for parity). Like the
    official ``assert``, it needs strictly more than ``times`` embeddings.

    Shapes: emb (B, H) -> scalar.
    """
    emb = _as_array(emb, "emb", 2)
    rng = _as_rng(rng)
    B = emb.shape[0]
    if not isinstance(times, (int, np.integer)) or times < 1:
        raise T2MLabError(f"times must be a positive integer (the protocol uses 300), got {times!r}")
    if B <= times:
        raise T2MLabError(
            f"diversity needs more than times={times} embeddings, got {B}; "
            "pass more motions or a smaller times"
        )
    first = rng.choice(B, times, replace=False)  # (times,)
    second = rng.choice(B, times, replace=False)  # (times,) independent of first
    return float(np.linalg.norm(emb[first] - emb[second], axis=1).mean())


def multimodality(emb, times: int = MM_NUM_TIMES, *, rng: RngLike) -> float:
    """Mean distance between ``times`` random pairs of motions generated for the SAME text.

    As the official ``calculate_multimodality``: two independent index sets of ``times`` are
    drawn from the K samples (each without replacement; one pair of index sets shared by all
    texts), and the distances are averaged over texts x pairs. It needs K > times, the same
    strict check as diversity (the protocol has K = 30, times = 10).

    Shapes: emb (B, K, H) -> scalar.
    """
    emb = _as_array(emb, "emb", 3)
    rng = _as_rng(rng)
    K = emb.shape[1]
    if not isinstance(times, (int, np.integer)) or times < 1:
        raise T2MLabError(f"times must be a positive integer (the protocol uses 10), got {times!r}")
    if K <= times:
        raise T2MLabError(
            f"multimodality needs more than times={times} samples per text, got K={K}; "
            "generate more samples or pass a smaller times"
        )
    first = rng.choice(K, times, replace=False)  # (times,)
    second = rng.choice(K, times, replace=False)  # (times,)
    dist = np.linalg.norm(emb[:, first] - emb[:, second], axis=2)  # (B, times)
    return float(dist.mean())
