"""Statistics over replications: the paper's 95% intervals and Bayesian comparisons of variants.

- ``ci95`` is the official summary (``final_evaluations.py``, official-t2m-code.md 11.3):
  ``mean +- 1.96 * np.std(values) / sqrt(R)`` with the POPULATION std (ddof = 0), the way
  the paper's "+-" columns (20 replications of one trained model) were computed.
  ``t_interval`` is the Student-t interval ``mean +- t(0.975, n-1) * s / sqrt(n)`` with the
  sample std s. ``summarize`` applies them to tidy records and says which variation each
  interval covers: the official formula over the replications of one trained model (parity
  with the paper), the t interval over training seeds. The paper has no interval over
  retrainings; for the handful of seeds a grid affords, 1.96 and the population std would
  make it too narrow (1.44x with 6 seeds, 2.7x with 3), so here t2mlab deliberately differs
  from applying the official formula across seeds.
- ``compare_means`` (model A, one training seed) and ``compare_hierarchical`` (model B,
  several training seeds) give, for an ablation variant against the reference ``full``, the
  posterior of the difference of means, a 95% credible interval and P(variant is worse),
  sampled with emcee's affine-invariant ensemble sampler. ``compare_to_reference`` runs the
  right one for every variant found in tidy records.

- ``compare_paired`` (model P) is the paired form of A and B, for cells that share their
  training seeds and replication indices (an ablation grid: a variant's seed-s cell and the
  reference's seed-s cell share the stages the variant leaves alone, and replication r of
  every cell uses the same evaluation draws); ``compare_to_reference`` uses it whenever the
  variant and the reference have exactly the same (seed, replication) cells.

Model A: ``value[g, r] ~ Normal(mu_g, sigma_g)`` for the two groups g (variant, reference).
Model B: ``value[g, s, r] ~ Normal(theta[g, s], sigma_eval_g)``,
``theta[g, s] ~ Normal(mu_g, tau_g)``: tau_g is the spread between training seeds, sigma_eval_g
the evaluation noise between replications of one trained model. The seed effects theta are
integrated out in closed form (per seed, the replication mean is Normal(mu, tau^2 +
sigma^2 / n) and the within-seed scatter carries sigma alone), so emcee samples 6 numbers,
not 6 + number of seeds, and avoids the funnel a hierarchical model has when tau is small.
Model P: the same two levels for the PAIR (variant, reference) of seed s, replication r:
``(theta_v[s], theta_r[s]) ~ Normal2(mu, Sigma_tau)`` with seed correlation rho_tau, and
``(value_v[s, r], value_r[s, r]) ~ Normal2(theta[s], Sigma_eval)`` with evaluation correlation
rho_eval (one seed: no seed level). With both rho = 0 it is model B (or A); estimating them
lets seed and evaluation noise that the two cells share cancel in mu_v - mu_r, as in a paired
t-test, instead of being counted twice. rho ~ Uniform(-1, 1), sampled as atanh(rho).

Priors are weakly informative on the scale ``s0`` of the data (the std of all values of the
comparison): ``mu ~ Normal(mean of all values, 10 s0)``; ``sigma, tau ~ HalfCauchy(s0)``;
scales are sampled as logs (the log-Jacobian is added). All log-densities are written out
in closed form and evaluated for every walker at once (``vectorize=True``): scipy.stats per
call is several times slower.

Reproducibility: each fit takes an ``np.random.Generator`` (or int seed); it draws the
walkers' start and a 32-bit seed for emcee's own ``np.random.RandomState``, so one seed gives
bit-identical posterior samples.

Every result is a dataclass of plain floats, strings, lists and dicts (``to_dict()`` goes
straight to ``json.dumps``).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import emcee
import numpy as np

from t2mlab.errors import T2MLabError
from t2mlab.eval.metrics import _as_rng

RECORD_KEYS = ("variant", "seed", "replication", "metric", "value")
COVERS_REPLICATIONS = "evaluation replications"
COVERS_SEEDS = "training seeds"
COVERS_BOTH = "both"
INTERVAL_OFFICIAL = "official"  # 1.96 * population std / sqrt(n): the paper's, over replications
INTERVAL_T = "student-t"  # t(0.975, n - 1) * sample std / sqrt(n): over training seeds
INTERVALS = (INTERVAL_T, INTERVAL_OFFICIAL)
_LOG_2PI = math.log(2.0 * math.pi)


# ----------------------------------------------------------------------------- intervals


def _interval_values(values, name: str) -> np.ndarray:
    """``values`` as a flat float64 array of at least one finite number (``name`` is the caller, for errors)."""
    try:
        arr = np.asarray(values, dtype=np.float64).ravel()
    except (TypeError, ValueError):
        raise T2MLabError(f"{name} needs numbers, got {values!r:.80}; pass the values of one metric") from None
    if arr.size == 0:
        raise T2MLabError(f"{name} needs at least one value; pass the values of one metric")
    if not np.isfinite(arr).all():
        raise T2MLabError(f"{name} got NaN or inf among its values; drop or fix the failed replications first")
    return arr


def ci95(values, ddof: int = 0) -> tuple[float, float]:
    """(mean, half-width) of the 95% interval ``mean +- 1.96 std / sqrt(R)``, official-style.

    ``ddof=0`` (population std) is the official choice, kept for parity; ``ddof=1`` gives
    the textbook sample std (an interval about sqrt(R / (R - 1)) wider; 2.6% at R = 20).
    """
    arr = _interval_values(values, "ci95")
    if arr.size <= ddof:
        raise T2MLabError(f"ci95 with ddof={ddof} needs more than {ddof} values, got {arr.size}")
    return float(np.mean(arr)), float(1.96 * np.std(arr, ddof=ddof) / math.sqrt(arr.size))


def t_interval(values) -> tuple[float, float]:
    """(mean, half-width) of the Student-t 95% interval ``mean +- t(0.975, n - 1) * s / sqrt(n)``.

    ``s`` is the sample std (ddof = 1): the textbook interval for the mean of a few independent
    values, such as the per-seed means of an ablation cell. Needs at least two values.
    """
    from scipy.stats import t as student_t

    arr = _interval_values(values, "t_interval")
    if arr.size < 2:
        raise T2MLabError(f"t_interval needs at least two values, got {arr.size}; with one training seed use "
                          "ci95 over its replications")
    quantile = float(student_t.ppf(0.975, arr.size - 1))
    return float(np.mean(arr)), float(quantile * np.std(arr, ddof=1) / math.sqrt(arr.size))


def _check_records(records: Iterable[Mapping]) -> list[Mapping]:
    """The records as a list, each with the five keys, a finite value and no duplicate cell."""
    out, seen = [], set()
    for i, rec in enumerate(records):
        if not isinstance(rec, Mapping) or any(k not in rec for k in RECORD_KEYS):
            raise T2MLabError(f"record {i} must be a mapping with the keys {', '.join(RECORD_KEYS)}; got {rec!r}")
        value = rec["value"]
        is_number = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
        if not is_number or not math.isfinite(value):
            raise T2MLabError(
                f"record {i} has value {value!r}; "
                "every value must be a finite number (leave a metric out rather than write NaN)"
            )
        key = (rec["variant"], rec["seed"], rec["replication"], rec["metric"])
        if key in seen:
            raise T2MLabError(
                f"record {i} repeats (variant, seed, replication, metric) = {key}; "
                "remove the duplicate (a resumed run written twice?)"
            )
        seen.add(key)
        out.append(rec)
    return out


def _by_seed(records: list[Mapping], variant, metric) -> dict:
    """{seed: [values of its replications]} for one (variant, metric), seeds in first-seen order."""
    cells: dict = {}
    for rec in records:
        if rec["variant"] == variant and rec["metric"] == metric:
            cells.setdefault(rec["seed"], []).append(float(rec["value"]))
    return cells


def _by_seed_and_replication(records: list[Mapping], variant) -> dict:
    """{seed: {replication: value}} for one variant (records of ONE metric), seeds in first-seen order."""
    cells: dict = {}
    for rec in records:
        if rec["variant"] == variant:
            cells.setdefault(rec["seed"], {})[rec["replication"]] = float(rec["value"])
    return cells


def summarize(records: Iterable[Mapping], seeds_interval: str = INTERVAL_T) -> list[dict]:
    """Per (variant, metric) mean +- 95% half-width from tidy records, saying what it covers.

    - one training seed: the interval is over its replications ("evaluation replications"),
      exactly the paper's "+-" (``ci95``: 1.96 and the population std);
    - several seeds with one replication each: over the seeds ("training seeds");
    - several seeds with several replications: over the per-seed means of the replications
      ("both": the spread of seed means holds the seed variance plus evaluation noise / R).

    Over seeds the interval is ``seeds_interval``: ``"student-t"`` (the default,
    ``t_interval``) or ``"official"`` (``ci95`` applied across seeds, as t2mlab's tables did
    before 2026-12-17; too narrow for a few seeds). Returns dicts (variant, metric, mean,
    ci95, interval, n, n_seeds, n_records, covers) in the order in which variants and metrics
    first appear in ``records``; ``interval`` is ``"official"`` or ``"student-t"``.
    """
    if seeds_interval not in INTERVALS:
        raise T2MLabError(f"seeds_interval must be one of {', '.join(map(repr, INTERVALS))}, got "
                          f"{seeds_interval!r}; pick one of them.")
    recs = _check_records(records)
    if not recs:
        raise T2MLabError("summarize got no records; run the evaluation first")
    variants = list(dict.fromkeys(r["variant"] for r in recs))
    metrics = list(dict.fromkeys(r["metric"] for r in recs))
    rows = []
    for variant in variants:
        for metric in metrics:
            cells = _by_seed(recs, variant, metric)
            if not cells:
                continue
            if len(cells) == 1:
                values, covers, interval = next(iter(cells.values())), COVERS_REPLICATIONS, INTERVAL_OFFICIAL
            else:
                values = [float(np.mean(v)) for v in cells.values()]
                covers = COVERS_BOTH if max(len(v) for v in cells.values()) > 1 else COVERS_SEEDS
                interval = seeds_interval
            if len(values) < 2:  # one replication of one seed: a mean without an interval
                mean, half = float(np.mean(values)), None
            elif interval == INTERVAL_T:
                mean, half = t_interval(values)
            else:
                mean, half = ci95(values)
            rows.append(
                {
                    "variant": variant,
                    "metric": metric,
                    "mean": mean,
                    "ci95": half,
                    "interval": interval,
                    "n": len(values),
                    "n_seeds": len(cells),
                    "n_records": sum(len(v) for v in cells.values()),
                    "covers": covers,
                }
            )
    return rows


# ----------------------------------------------------------------------------- sampler plumbing


@dataclass(frozen=True)
class SamplerSettings:
    """emcee run settings. The defaults give about 3,000 effective samples per parameter here.

    ``moves="de"`` mixes differential-evolution moves (80%) with emcee's default stretch
    move (20%): on these posteriors it roughly halves the autocorrelation time of the
    stretch move alone (about 28 vs 70 steps for model B) at the same cost per step.
    """

    n_walkers: int = 32
    n_steps: int = 4000
    burn_in: int = 500
    thin: int = 1
    max_saved_samples: int = 4000  # posterior draws of the difference kept in the result (for plots)
    moves: str = "de"  # "de" (DE 0.8 + stretch 0.2) or "stretch" (emcee's default)

    def __post_init__(self):
        # each message names the setting and the fix; an ablation spec prefixes "[bayes]"
        if self.n_walkers < 16 or self.n_walkers % 2:
            raise T2MLabError(
                f"n_walkers must be even and at least 16 (twice the 8 parameters of model P), got "
                f"{self.n_walkers}; pick an even number of 16 or more."
            )
        if not 0 <= self.burn_in < self.n_steps:
            raise T2MLabError(f"burn_in = {self.burn_in} must be at least 0 and below n_steps = {self.n_steps}; "
                              "lower burn_in or raise n_steps.")
        if self.moves not in ("de", "stretch"):
            raise T2MLabError(f"moves must be 'de' or 'stretch', got {self.moves!r}; pick one of the two.")
        if self.thin < 1 or self.max_saved_samples < 1:
            raise T2MLabError(f"thin and max_saved_samples must be at least 1, got {self.thin} and "
                              f"{self.max_saved_samples}; set them to 1 or more.")


@dataclass
class Comparison:
    """Posterior comparison of one variant with the reference on one metric (JSON-ready)."""

    variant: str
    reference: str
    metric: str
    model: str  # "A: normal per variant", "B: hierarchical (seeds, replications)" or "P: paired ..."
    direction: str  # "higher is better", "lower is better" or "closer to <target> is better"
    n_values: dict  # {"variant": n, "reference": n}
    n_seeds: dict  # {"variant": n, "reference": n}
    delta_mean: float  # posterior mean of mu_variant - mu_reference
    delta_median: float
    delta_ci95: list  # [2.5%, 97.5%] credible interval of the difference
    p_worse: float  # posterior probability that the variant is worse than the reference
    params: dict  # {name: {"mean", "median", "ci95"}} for every sampled quantity (scales, not logs)
    diagnostics: dict  # acceptance fraction, autocorrelation times, ESS, run length, flags
    seconds: float  # wall time of the fit
    delta_samples: list = field(repr=False, default_factory=list)  # posterior draws of the difference

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def _direction(higher_is_better, target) -> str:
    if (higher_is_better is None) == (target is None):
        raise T2MLabError(
            "give exactly one of higher_is_better (True for R-precision, False for FID and MultiModal distance) "
            "or target (the real-motion value, for Diversity)"
        )
    if target is not None:
        if not math.isfinite(float(target)):
            raise T2MLabError(f"target must be a finite number, got {target!r}")
        return f"closer to {float(target):g} is better"
    return "higher is better" if higher_is_better else "lower is better"


def _p_worse(mu_v: np.ndarray, mu_r: np.ndarray, higher_is_better, target) -> float:
    if target is not None:
        return float(np.mean(np.abs(mu_v - target) > np.abs(mu_r - target)))
    delta = mu_v - mu_r
    return float(np.mean(delta < 0) if higher_is_better else np.mean(delta > 0))


def _summary(x: np.ndarray) -> dict:
    lo, hi = np.quantile(x, [0.025, 0.975])
    return {"mean": float(np.mean(x)), "median": float(np.median(x)), "ci95": [float(lo), float(hi)]}


def _log_half_cauchy_of_log(log_s: np.ndarray, scale: float) -> np.ndarray:
    """log HalfCauchy(s; scale) + log|ds/dlog_s|, for s = exp(log_s) sampled as a log."""
    s = np.exp(log_s)
    return math.log(2.0 / (math.pi * scale)) - np.log1p((s / scale) ** 2) + log_s


def _log_normal_prior(mu: np.ndarray, loc: float, scale: float) -> np.ndarray:
    return -0.5 * ((mu - loc) / scale) ** 2 - math.log(scale) - 0.5 * _LOG_2PI


def _loglik_normal(mu: np.ndarray, log_s: np.ndarray, n: int, ybar: float, ss: float) -> np.ndarray:
    """log prod_r Normal(y_r; mu, s) from the sufficient statistics n, mean and sum of squares.

    Shapes: mu, log_s (W,) -> (W,).
    """
    return -n * log_s - 0.5 * n * _LOG_2PI - 0.5 * (ss + n * (ybar - mu) ** 2) * np.exp(-2.0 * log_s)


def _loglik_hierarchical(mu, log_tau, log_sig, n: np.ndarray, ybar: np.ndarray, ssw: np.ndarray) -> np.ndarray:
    """log p(values | mu, tau, sigma_eval) of model B with the seed effects theta integrated out.

    For a seed with n replications y_r = theta + e_r: the within-seed scatter
    SSW = sum (y_r - ybar)^2 carries sigma alone, and ybar ~ Normal(mu, tau^2 + sigma^2 / n):
    ``log p = -(n-1)/2 log(2 pi sigma^2) - log(n)/2 - SSW / (2 sigma^2) + log Normal(ybar; mu, tau^2 + sigma^2/n)``.

    Shapes: mu, log_tau, log_sig (W,); n, ybar, ssw (S,) -> (W,).
    """
    mu, log_tau, log_sig = mu[:, None], log_tau[:, None], log_sig[:, None]  # (W, 1)
    var_e = np.exp(2.0 * log_sig)  # (W, 1) evaluation variance
    var_m = np.exp(2.0 * log_tau) + var_e / n  # (W, S) variance of a seed's replication mean
    within = -(n - 1) * (0.5 * _LOG_2PI + log_sig) - 0.5 * np.log(n) - 0.5 * ssw / var_e  # (W, S)
    between = -0.5 * (_LOG_2PI + np.log(var_m)) - 0.5 * (ybar - mu) ** 2 / var_m  # (W, S)
    return (within + between).sum(axis=1)  # (W,)


def _finite_or_none(x) -> float | None:
    """A float, or None where it is NaN/inf, so that ``json.dumps`` writes strict JSON."""
    x = float(x)
    return x if math.isfinite(x) else None


def _run_emcee(log_prob, start: np.ndarray, spread: np.ndarray, names: list[str], settings: SamplerSettings, rng):
    """Run emcee from a small ball (``start`` +- ``spread``, both (ndim,)) seeded from ``rng``.

    Returns (flat post-burn-in chain (draws, ndim), diagnostics dict, seconds).
    """
    t0 = time.perf_counter()
    W, ndim = settings.n_walkers, start.size
    p0 = start[None, :] + spread[None, :] * rng.standard_normal((W, ndim))  # (W, ndim)
    moves = [(emcee.moves.DEMove(), 0.8), (emcee.moves.StretchMove(), 0.2)] if settings.moves == "de" else None
    sampler = emcee.EnsembleSampler(W, ndim, log_prob, moves=moves, vectorize=True)
    # emcee draws every move from its own legacy RandomState: seed it from our Generator
    sampler.random_state = np.random.RandomState(int(rng.integers(2**32, dtype=np.uint64))).get_state()
    sampler.run_mcmc(p0, settings.n_steps)
    kept = settings.n_steps - settings.burn_in
    # tol=0 turns off emcee's own "chain too short" log message; the flag below says it instead
    tau = np.asarray(sampler.get_autocorr_time(discard=settings.burn_in, quiet=True, tol=0), dtype=float)
    acc = float(np.mean(sampler.acceptance_fraction))
    max_tau = float(np.nanmax(tau)) if np.isfinite(tau).any() else float("inf")
    warnings_ = []
    short = not (kept >= 50 * max_tau)  # emcee's rule of thumb: trust tau when the chain is > 50 tau
    if short:
        warnings_.append(
            f"not converged: the chain after burn-in ({kept} steps) is shorter than 50 autocorrelation times "
            f"({max_tau:.1f}, itself an underestimate from so short a chain), so the interval, P(worse) and ESS are "
            "unreliable; raise n_steps (several times over)"
        )
    if settings.burn_in < 3 * max_tau:
        warnings_.append(
            f"burn-in ({settings.burn_in} steps) is shorter than 3 autocorrelation times ({max_tau:.1f}); "
            "raise burn_in"
        )
    if not 0.15 <= acc <= 0.8:
        warnings_.append(f"mean acceptance fraction {acc:.2f} is outside 0.15-0.8; the posterior may be badly scaled")
    diagnostics = {
        "acceptance_fraction": acc,
        "autocorr_time": {n: _finite_or_none(t) for n, t in zip(names, tau)},
        "ess": {n: _finite_or_none(W * kept / t) for n, t in zip(names, tau)},
        "n_walkers": W,
        "n_steps": settings.n_steps,
        "burn_in": settings.burn_in,
        "thin": settings.thin,
        "moves": settings.moves,
        "short_chain": bool(short),
        "warnings": warnings_,
    }
    flat = sampler.get_chain(discard=settings.burn_in, thin=settings.thin, flat=True)  # (W * kept / thin, ndim)
    return flat, diagnostics, time.perf_counter() - t0


def _finish(flat, names, diagnostics, seconds, meta: dict, higher_is_better, target, settings) -> Comparison:
    """Summaries of the flat chain (draws, ndim) whose first two columns are mu_variant, mu_reference."""
    mu_v, mu_r = flat[:, 0], flat[:, 1]
    delta = mu_v - mu_r  # (draws,)
    params = {}
    for i, n in enumerate(names):  # report scales and correlations, not the logs / atanh that were sampled
        if n.startswith("log_"):
            params[n.removeprefix("log_")] = _summary(np.exp(flat[:, i]))
        elif n.startswith("atanh_"):
            params[n.removeprefix("atanh_")] = _summary(np.tanh(flat[:, i]))
        else:
            params[n] = _summary(flat[:, i])
    keep = delta
    if delta.size > settings.max_saved_samples:  # evenly spaced draws: deterministic, spans all walkers
        keep = delta[np.linspace(0, delta.size - 1, settings.max_saved_samples).round().astype(int)]
    d = _summary(delta)
    return Comparison(
        variant=str(meta["variant"]),
        reference=str(meta["reference"]),
        metric=str(meta["metric"]),
        model=meta["model"],
        direction=_direction(higher_is_better, target),
        n_values=meta["n_values"],
        n_seeds=meta["n_seeds"],
        delta_mean=d["mean"],
        delta_median=d["median"],
        delta_ci95=d["ci95"],
        p_worse=_p_worse(mu_v, mu_r, higher_is_better, None if target is None else float(target)),
        params=params,
        diagnostics=diagnostics,
        seconds=float(seconds),
        delta_samples=[float(x) for x in keep],
    )


def _as_values(x, name: str) -> np.ndarray:
    arr = np.asarray(x, dtype=np.float64).ravel()
    if arr.size < 2:
        raise T2MLabError(f"{name} needs at least 2 replications for a Bayesian comparison, got {arr.size}")
    if not np.isfinite(arr).all():
        raise T2MLabError(f"{name} contains NaN or inf; drop or fix the failed replications first")
    return arr


def _data_scale(all_values: np.ndarray, name: str) -> tuple[float, float]:
    loc, s0 = float(np.mean(all_values)), float(np.std(all_values))
    if not s0 > 0:
        raise T2MLabError(
            f"all values of {name} are identical, so there is no noise to model; "
            "report them directly instead of comparing"
        )
    return loc, s0


# ----------------------------------------------------------------------------- model A


def compare_means(
    values,
    reference_values,
    *,
    higher_is_better: bool | None = None,
    target: float | None = None,
    rng,
    settings: SamplerSettings = SamplerSettings(),
    variant: str = "variant",
    reference: str = "full",
    metric: str = "",
) -> Comparison:
    """Model A (one training seed per variant): posterior of mu_variant - mu_reference.

    ``values[r] ~ Normal(mu_v, sigma_v)``, ``reference_values[r] ~ Normal(mu_ref, sigma_ref)``
    (unequal noise allowed). ``p_worse`` is P(mu_v < mu_ref) when higher is better,
    P(mu_v > mu_ref) when lower is better, and P(|mu_v - target| > |mu_ref - target|) with a
    ``target`` (Diversity, "closer to real motions is better").

    Shapes: values (R1,), reference_values (R2,).
    """
    _direction(higher_is_better, target)
    y_v, y_r = _as_values(values, f"variant {variant!r}"), _as_values(reference_values, f"reference {reference!r}")
    for y, who in ((y_v, variant), (y_r, reference)):
        if np.ptp(y) == 0:
            raise T2MLabError(
                f"the values of {who!r} on {metric or 'this metric'} are all identical, "
                "so model A cannot estimate their noise; "
                "check that replications resample"
            )
    loc, s0 = _data_scale(np.concatenate([y_v, y_r]), f"{metric or 'this metric'}")
    # sufficient statistics: n, mean, sum of squared deviations
    stats = [(y.size, float(y.mean()), float(((y - y.mean()) ** 2).sum())) for y in (y_v, y_r)]

    def log_prob(theta):  # theta (W, 4): mu_v, mu_r, log_sigma_v, log_sigma_r
        lp = np.zeros(theta.shape[0])
        for g, (n, ybar, ss) in enumerate(stats):
            mu, log_s = theta[:, g], theta[:, 2 + g]
            lp += _loglik_normal(mu, log_s, n, ybar, ss)
            lp += _log_normal_prior(mu, loc, 10.0 * s0) + _log_half_cauchy_of_log(log_s, s0)
        return lp

    names = ["mu_variant", "mu_reference", "log_sigma_variant", "log_sigma_reference"]
    start = np.array([stats[0][1], stats[1][1], math.log(y_v.std()), math.log(y_r.std())])
    # walkers start in a ball a tenth of the posterior width wide (standard errors; 0.1 in log scale)
    spread = np.array([0.1 * y_v.std() / math.sqrt(y_v.size), 0.1 * y_r.std() / math.sqrt(y_r.size), 0.1, 0.1])
    flat, diag, secs = _run_emcee(log_prob, start, spread, names, settings, _as_rng(rng))
    meta = dict(variant=variant, reference=reference, metric=metric, model="A: normal per variant")
    meta.update(n_values={"variant": y_v.size, "reference": y_r.size}, n_seeds={"variant": 1, "reference": 1})
    return _finish(flat, names, diag, secs, meta, higher_is_better, target, settings)


# ----------------------------------------------------------------------------- model B


def _seed_groups(by_seed, name: str) -> list[np.ndarray]:
    """One (R_s,) float64 array per training seed, each non-empty and finite (models B and P)."""
    if isinstance(by_seed, np.ndarray) and by_seed.ndim == 2:
        by_seed = list(by_seed)
    if isinstance(by_seed, np.ndarray) or not isinstance(by_seed, Sequence) or len(by_seed) == 0:
        raise T2MLabError(
            f"{name} must be a non-empty list with one array of replication values per training seed (or an (S, R) array)"
        )
    groups = []
    for s, vals in enumerate(by_seed):
        arr = np.asarray(vals, dtype=np.float64).ravel()
        if arr.size == 0 or not np.isfinite(arr).all():
            raise T2MLabError(f"{name}, seed {s}: values must be a non-empty list of finite numbers")
        groups.append(arr)
    return groups


def _seed_stats(by_seed, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per seed: number of replications n_s, their mean, their squared-deviation sum; and all values."""
    groups = _seed_groups(by_seed, name)
    n = np.array([g.size for g in groups], dtype=np.float64)  # (S,)
    ybar = np.array([g.mean() for g in groups])  # (S,)
    ssw = np.array([((g - g.mean()) ** 2).sum() for g in groups])  # (S,)
    return n, ybar, ssw, np.concatenate(groups)


def compare_hierarchical(
    values_by_seed,
    reference_by_seed,
    *,
    higher_is_better: bool | None = None,
    target: float | None = None,
    rng,
    settings: SamplerSettings = SamplerSettings(),
    variant: str = "variant",
    reference: str = "full",
    metric: str = "",
) -> Comparison:
    """Model B (several training seeds): seed variance tau separated from evaluation noise sigma_eval.

    ``value[g, s, r] ~ Normal(theta[g, s], sigma_eval_g)``, ``theta[g, s] ~ Normal(mu_g, tau_g)``,
    theta integrated out exactly. ``params`` holds mu, tau and sigma_eval of both groups; the
    difference and ``p_worse`` are about mu_variant - mu_reference, the mean over training
    seeds, as for ``compare_means``.

    Shapes: values_by_seed and reference_by_seed: a list with one (R_s,) array per training
    seed, or an (S, R) array.
    """
    _direction(higher_is_better, target)
    groups = [
        _seed_stats(values_by_seed, f"variant {variant!r}"),
        _seed_stats(reference_by_seed, f"reference {reference!r}"),
    ]
    loc, s0 = _data_scale(np.concatenate([g[3] for g in groups]), f"{metric or 'this metric'}")
    notes = []
    for (n, _, ssw, _), who in zip(groups, (variant, reference)):
        if n.size < 2:
            notes.append(f"{who!r} has one training seed, so its tau is set by the prior alone")
        if n.max() < 2:
            notes.append(
                f"{who!r} has one replication per seed, so its tau and sigma_eval are not separable "
                "(only tau^2 + sigma_eval^2 is)"
            )
        elif ssw.sum() == 0:
            raise T2MLabError(
                f"the replications of {who!r} are identical within every seed, so the evaluation noise is zero; "
                "check that replications resample"
            )

    def log_prob(theta):  # theta (W, 6): mu_v, mu_r, log_tau_v, log_tau_r, log_sigma_v, log_sigma_r
        lp = np.zeros(theta.shape[0])
        for g, (n, ybar, ssw, _) in enumerate(groups):
            lp += _loglik_hierarchical(theta[:, g], theta[:, 2 + g], theta[:, 4 + g], n, ybar, ssw)
            lp += _log_normal_prior(theta[:, g], loc, 10.0 * s0)
            lp += _log_half_cauchy_of_log(theta[:, 2 + g], s0) + _log_half_cauchy_of_log(theta[:, 4 + g], s0)
        return lp

    start = []
    for n, ybar, ssw, _ in groups:
        dof = float((n - 1).sum())
        sig = math.sqrt(ssw.sum() / dof) if dof > 0 and ssw.sum() > 0 else 0.5 * s0
        tau = float(np.std(ybar)) if n.size > 1 and np.std(ybar) > 0 else 0.5 * s0
        start.append((float(ybar.mean()), math.log(tau), math.log(sig)))
    names = ["mu_variant", "mu_reference", "log_tau_variant", "log_tau_reference"]
    names += ["log_sigma_eval_variant", "log_sigma_eval_reference"]
    start_vec = np.array([start[0][0], start[1][0], start[0][1], start[1][1], start[0][2], start[1][2]])
    se = [0.1 * max(float(np.std(g[1])), 1e-3 * s0) / math.sqrt(g[1].size) for g in groups]  # tenth of a standard error
    spread = np.array([se[0], se[1], 0.1, 0.1, 0.1, 0.1])
    flat, diag, secs = _run_emcee(log_prob, start_vec, spread, names, settings, _as_rng(rng))
    diag["warnings"] = notes + diag["warnings"]
    meta = dict(variant=variant, reference=reference, metric=metric, model="B: hierarchical (seeds, replications)")
    meta["n_values"] = {"variant": int(groups[0][0].sum()), "reference": int(groups[1][0].sum())}
    meta["n_seeds"] = {"variant": int(groups[0][0].size), "reference": int(groups[1][0].size)}
    return _finish(flat, names, diag, secs, meta, higher_is_better, target, settings)


# ----------------------------------------------------------------------------- model P


def _log_uniform_rho_of_atanh(z: np.ndarray) -> np.ndarray:
    """log Uniform(rho; -1, 1) + log|drho/dz| for rho = tanh(z): log(1/2) + log(1 - tanh(z)^2)."""
    a = np.abs(z)
    return math.log(0.5) - 2.0 * (a + np.log1p(np.exp(-2.0 * a)) - math.log(2.0))


def _loglik_paired(mu, log_tau, z_tau, log_sig, z_sig, n: np.ndarray, ybar: np.ndarray,
                   wss: np.ndarray) -> np.ndarray:
    """log p(pairs | ...) of model P with the seed effects integrated out (bivariate model B).

    Per seed with n pairs y_r = theta + e_r (2-vectors): the within-seed scatter matrix
    W = sum (y_r - ybar)(y_r - ybar)^T carries Sigma_eval alone, and ybar ~ Normal2(mu,
    Sigma_tau + Sigma_eval / n):
    ``log p = -(n-1) log(2 pi) - (n-1)/2 log|Sigma_eval| - log n - tr(Sigma_eval^-1 W) / 2
    + log Normal2(ybar; mu, Sigma_tau + Sigma_eval / n)``. ``log_tau=None``: no seed level
    (one training seed; theta = mu).

    Shapes: mu, log_sig (W, 2); log_tau (W, 2) or None; z_tau (W,) or None; z_sig (W,);
    n (S,); ybar (S, 2); wss (S, 2, 2) -> (W,).
    """
    sv, sr = np.exp(log_sig[:, 0:1]), np.exp(log_sig[:, 1:2])  # (W, 1)
    ev, er, ec = sv**2, sr**2, np.tanh(z_sig)[:, None] * sv * sr  # Sigma_eval entries, (W, 1)
    det_e = ev * er - ec**2  # (W, 1)
    tr = (er * wss[:, 0, 0] - 2.0 * ec * wss[:, 0, 1] + ev * wss[:, 1, 1]) / det_e  # (W, S)
    within = -(n - 1) * (_LOG_2PI + 0.5 * np.log(det_e)) - np.log(n) - 0.5 * tr  # (W, S)
    a, c, b = ev / n, er / n, ec / n  # Sigma_eval / n, (W, S)
    if log_tau is not None:
        tv, tr_ = np.exp(log_tau[:, 0:1]), np.exp(log_tau[:, 1:2])
        a, c, b = a + tv**2, c + tr_**2, b + np.tanh(z_tau)[:, None] * tv * tr_
    det_m = a * c - b**2  # (W, S)
    d0, d1 = ybar[:, 0] - mu[:, 0:1], ybar[:, 1] - mu[:, 1:2]  # (W, S)
    quad = (c * d0**2 - 2.0 * b * d0 * d1 + a * d1**2) / det_m
    between = -_LOG_2PI - 0.5 * np.log(det_m) - 0.5 * quad  # (W, S)
    return (within + between).sum(axis=1)  # (W,)


def _pair_stats(values_by_seed, reference_by_seed, variant: str, reference: str):
    """Per seed: pair count n_s, bivariate mean (2,), scatter matrix (2, 2); and the pairs, one
    (R_s, 2) array per seed (column 0 the variant, 1 the reference)."""
    v_groups = _seed_groups(values_by_seed, f"variant {variant!r}")
    r_groups = _seed_groups(reference_by_seed, f"reference {reference!r}")
    if len(v_groups) != len(r_groups):
        raise T2MLabError(f"paired comparison needs the same training seeds: {variant!r} has {len(v_groups)}, "
                          f"{reference!r} {len(r_groups)}; compare unpaired (compare_hierarchical) instead")
    n, ybar, wss, pairs = [], [], [], []
    for s, (v, r) in enumerate(zip(v_groups, r_groups)):
        if v.size != r.size:
            raise T2MLabError(f"seed {s}: paired comparison needs one reference value per variant value, got "
                              f"{v.size} and {r.size}; compare unpaired (compare_hierarchical) instead")
        y = np.stack([v, r], axis=1)  # (R_s, 2)
        dev = y - y.mean(axis=0)
        n.append(v.size)
        ybar.append(y.mean(axis=0))
        wss.append(dev.T @ dev)
        pairs.append(y)
    return np.array(n, dtype=np.float64), np.array(ybar), np.array(wss), pairs


def compare_paired(
    values_by_seed,
    reference_by_seed,
    *,
    higher_is_better: bool | None = None,
    target: float | None = None,
    rng,
    settings: SamplerSettings = SamplerSettings(),
    variant: str = "variant",
    reference: str = "full",
    metric: str = "",
) -> Comparison:
    """Model P (paired cells): posterior of mu_variant - mu_reference when both were measured
    on the same training seeds and replications (element r of seed s of both lists is a pair).

    Several seeds: (theta_v, theta_r) per seed ~ Normal2(mu, Sigma_tau) (spreads tau_g and
    correlation rho_tau), pairs ~ Normal2(theta, Sigma_eval) (sigma_eval_g, rho_eval), 8
    parameters. One seed: pairs ~ Normal2(mu, Sigma_eval), 5 parameters. ``p_worse`` as for
    ``compare_means``.

    Shapes: values_by_seed and reference_by_seed: lists with one (R_s,) array per training
    seed, the same R_s in both, or (S, R) arrays.
    """
    _direction(higher_is_better, target)
    n, ybar, wss, pairs = _pair_stats(values_by_seed, reference_by_seed, variant, reference)
    flat_values = np.concatenate(pairs)  # (sum R_s, 2)
    loc, s0 = _data_scale(flat_values.ravel(), f"{metric or 'this metric'}")
    seeds = n.size
    if n.min() < 2 and seeds < 2:
        raise T2MLabError(f"{variant!r} and {reference!r} have one seed with one replication; a paired comparison "
                          "needs at least 2 pairs")
    notes = []
    if n.max() < 2:
        notes.append("one replication per seed, so tau and sigma_eval are not separable (only their sum is)")
    w = wss.sum(axis=0)  # pooled within-seed scatter (2, 2)
    for g, who in enumerate((variant, reference)):
        if n.max() >= 2 and max(np.ptp(y[:, g]) for y in pairs) == 0:
            raise T2MLabError(
                f"the replications of {who!r} are identical within every seed, so the evaluation noise is zero; "
                "check that replications resample"
            )
    diffs = flat_values[:, 0] - flat_values[:, 1]
    if np.all(diffs == 0):
        raise T2MLabError(f"{variant!r} and {reference!r} have identical values in every pair; "
                          "there is no difference to estimate")
    hier = seeds >= 2

    def unpack(theta):  # (W, ndim) -> the model's parameters
        if hier:  # mu_v, mu_r, log_tau_v, log_tau_r, atanh_rho_tau, log_sig_v, log_sig_r, atanh_rho_eval
            return theta[:, 0:2], theta[:, 2:4], theta[:, 4], theta[:, 5:7], theta[:, 7]
        return theta[:, 0:2], None, None, theta[:, 2:4], theta[:, 4]  # mu_v, mu_r, log_sig_v, log_sig_r, atanh

    def log_prob(theta):
        mu, log_tau, z_tau, log_sig, z_sig = unpack(theta)
        lp = _loglik_paired(mu, log_tau, z_tau, log_sig, z_sig, n, ybar, wss)
        for g in range(2):
            lp += _log_normal_prior(mu[:, g], loc, 10.0 * s0) + _log_half_cauchy_of_log(log_sig[:, g], s0)
            if hier:
                lp += _log_half_cauchy_of_log(log_tau[:, g], s0)
        lp += _log_uniform_rho_of_atanh(z_sig)
        if hier:
            lp += _log_uniform_rho_of_atanh(z_tau)
        return lp

    dof = float((n - 1).sum())
    if dof > 0:
        cov_e = w / dof
        sig = np.sqrt(np.maximum(np.diag(cov_e), (0.01 * s0) ** 2))
        rho_e = float(np.clip(cov_e[0, 1] / (sig[0] * sig[1]), -0.9, 0.9))
    else:
        sig, rho_e = np.full(2, 0.5 * s0), 0.0
    mu0 = ybar.mean(axis=0)
    if hier:
        tau = np.array([float(np.std(ybar[:, g])) or 0.5 * s0 for g in range(2)])
        c = float(np.mean((ybar[:, 0] - mu0[0]) * (ybar[:, 1] - mu0[1])))
        rho_t = float(np.clip(c / (tau[0] * tau[1]), -0.9, 0.9)) if tau.all() else 0.0
        names = ["mu_variant", "mu_reference", "log_tau_variant", "log_tau_reference", "atanh_rho_seeds",
                 "log_sigma_eval_variant", "log_sigma_eval_reference", "atanh_rho_eval"]
        start = np.array([mu0[0], mu0[1], math.log(tau[0]), math.log(tau[1]), math.atanh(rho_t),
                          math.log(sig[0]), math.log(sig[1]), math.atanh(rho_e)])
        se = np.maximum(tau, 1e-3 * s0) / math.sqrt(seeds)
    else:
        names = ["mu_variant", "mu_reference", "log_sigma_variant", "log_sigma_reference", "atanh_rho_eval"]
        start = np.array([mu0[0], mu0[1], math.log(sig[0]), math.log(sig[1]), math.atanh(rho_e)])
        se = sig / math.sqrt(n[0])
    spread = np.concatenate([0.1 * se, np.full(start.size - 2, 0.1)])
    flat, diag, secs = _run_emcee(log_prob, start, spread, names, settings, _as_rng(rng))
    diag["warnings"] = notes + diag["warnings"]
    model = ("P: paired hierarchical (seeds, replications)" if hier else "P: paired (one seed, replications)")
    meta = dict(variant=variant, reference=reference, metric=metric, model=model)
    meta["n_values"] = {"variant": int(n.sum()), "reference": int(n.sum())}
    meta["n_seeds"] = {"variant": seeds, "reference": seeds}
    return _finish(flat, names, diag, secs, meta, higher_is_better, target, settings)


# ----------------------------------------------------------------------------- from records


def compare_to_reference(
    records: Iterable[Mapping],
    metric: str,
    *,
    higher_is_better: bool | None = None,
    target: float | None = None,
    reference: str = "full",
    rng,
    settings: SamplerSettings = SamplerSettings(),
    paired: bool | None = None,
) -> list[Comparison]:
    """Compare every variant of ``records`` with ``reference`` on ``metric``.

    Model P (paired) when the variant and the reference have exactly the same (seed,
    replication) cells, as every cell of an ablation grid has; otherwise model A when both
    have a single training seed and model B when not. ``paired=False`` forces A/B, ``True``
    requires pairs. Variants are fitted in the order they first appear, drawing from one
    ``rng`` in turn (same records and seed, same results).
    """
    recs = [r for r in _check_records(records) if r["metric"] == metric]
    variants = list(dict.fromkeys(r["variant"] for r in recs))
    if reference not in variants:
        raise T2MLabError(
            f"no records of the reference variant {reference!r} on metric {metric!r}; "
            f"pass reference= one of {variants}"
        )
    rng = _as_rng(rng)
    ref_pairs = _by_seed_and_replication(recs, reference)
    ref_cells = {s: list(reps.values()) for s, reps in ref_pairs.items()}  # _by_seed's {seed: [values]}
    out = []
    for variant in variants:
        if variant == reference:
            continue
        pairs = _by_seed_and_replication(recs, variant)
        cells = {s: list(reps.values()) for s, reps in pairs.items()}
        kw = dict(higher_is_better=higher_is_better, target=target, rng=rng, settings=settings)
        kw.update(variant=variant, reference=reference, metric=metric)
        matched = pairs.keys() == ref_pairs.keys() and all(pairs[s].keys() == ref_pairs[s].keys() for s in pairs)
        if paired and not matched:
            raise T2MLabError(f"{variant!r} and {reference!r} do not have the same (seed, replication) cells on "
                              f"{metric!r}, so they cannot be compared paired; pass paired=None or False")
        if matched and paired is not False:
            seeds = list(ref_pairs)
            reps = {s: sorted(ref_pairs[s]) for s in seeds}
            out.append(compare_paired([[pairs[s][r] for r in reps[s]] for s in seeds],
                                      [[ref_pairs[s][r] for r in reps[s]] for s in seeds], **kw))
        elif len(cells) == 1 and len(ref_cells) == 1:
            out.append(compare_means(next(iter(cells.values())), next(iter(ref_cells.values())), **kw))
        else:
            out.append(compare_hierarchical(list(cells.values()), list(ref_cells.values()), **kw))
    return out
