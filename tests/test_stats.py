"""The replication summary (official 95% interval, Student-t over seeds) and the emcee comparisons of variants."""

import json
import math

import numpy as np
import pytest
from scipy.stats import multivariate_normal, norm

from t2mlab.errors import T2MLabError
from t2mlab.eval import stats as S

# small runs keep the file fast; tests that check diagnostics choose their own lengths
FAST = S.SamplerSettings(n_walkers=24, n_steps=1200, burn_in=300)

# ----------------------------------------------------------------------------- ci95 / summarize


def test_ci95_is_mean_and_1_96_population_std_over_sqrt_r():
    # values 1, 2, 3, 4: mean 2.5; population variance (2.25 + .25 + .25 + 2.25) / 4 = 1.25
    mean, half = S.ci95([1.0, 2.0, 3.0, 4.0])
    assert mean == 2.5
    assert half == pytest.approx(1.96 * math.sqrt(1.25) / 2)


def test_ci95_with_ddof_1_is_wider_by_sqrt_r_over_r_minus_1(rng):
    x = rng.normal(size=20)
    assert S.ci95(x, ddof=1)[1] == pytest.approx(S.ci95(x)[1] * math.sqrt(20 / 19))


def test_ci95_rejects_empty_and_non_finite_values():
    with pytest.raises(T2MLabError, match="at least one"):
        S.ci95([])
    with pytest.raises(T2MLabError, match="NaN"):
        S.ci95([1.0, float("nan")])


# t(0.975, df) from a printed table (df 1, 2, 5): the quantiles t_interval must use
T_975 = {1: 12.7062047, 2: 4.3026527, 5: 2.5705818}


def test_t_interval_is_mean_and_student_t_quantile_times_sample_std_over_sqrt_n():
    # values 1, 2, 3: mean 2, sample variance (1 + 0 + 1) / 2 = 1
    mean, half = S.t_interval([1.0, 2.0, 3.0])
    assert mean == 2.0
    assert half == pytest.approx(T_975[2] * 1.0 / math.sqrt(3), rel=1e-7)
    six = [0.27, 0.25, 0.29, 0.28, 0.26, 0.30]
    assert S.t_interval(six)[1] == pytest.approx(T_975[5] * np.std(six, ddof=1) / math.sqrt(6), rel=1e-7)
    # six seeds: 1.44x the official formula's width (t quantile and sample std together)
    assert S.t_interval(six)[1] / S.ci95(six)[1] == pytest.approx(T_975[5] / 1.96 * math.sqrt(6 / 5), rel=1e-7)


def test_t_interval_needs_two_finite_values():
    with pytest.raises(T2MLabError, match="at least two values.*ci95"):
        S.t_interval([0.3])
    with pytest.raises(T2MLabError, match="t_interval got NaN"):
        S.t_interval([0.3, float("inf")])
    with pytest.raises(T2MLabError, match="t_interval needs numbers"):
        S.t_interval(["a", "b"])


def _records(variant, metric, values_by_seed):
    return [
        {"variant": variant, "seed": s, "replication": r, "metric": metric, "value": float(v)}
        for s, vals in enumerate(values_by_seed)
        for r, v in enumerate(vals)
    ]


def test_summarize_says_which_variation_each_interval_covers():
    records = (
        _records("full", "top1", [[0.40, 0.42, 0.44]])  # one seed, 3 replications
        + _records("w/o SnC", "top1", [[0.30], [0.34]])  # 2 seeds, 1 replication each
        + _records("w/o Att", "top1", [[0.30, 0.32], [0.36, 0.38]])  # 2 seeds x 2 replications
    )
    rows = {r["variant"]: r for r in S.summarize(records)}
    assert [r["variant"] for r in S.summarize(records)] == ["full", "w/o SnC", "w/o Att"]  # first-seen order

    # one seed: the paper's interval over its replications
    assert (rows["full"]["covers"], rows["full"]["interval"]) == ("evaluation replications", "official")
    assert (rows["full"]["mean"], rows["full"]["ci95"]) == pytest.approx(S.ci95([0.40, 0.42, 0.44]))
    # several seeds: Student-t over the seeds (one degree of freedom here: a very wide interval)
    assert (rows["w/o SnC"]["covers"], rows["w/o SnC"]["interval"]) == ("training seeds", "student-t")
    assert rows["w/o SnC"]["mean"] == pytest.approx(0.32)
    assert rows["w/o SnC"]["ci95"] == pytest.approx(T_975[1] * np.std([0.30, 0.34], ddof=1) / math.sqrt(2))
    # both: the interval is over the per-seed means 0.31 and 0.37
    assert rows["w/o Att"]["covers"] == "both"
    assert (rows["w/o Att"]["mean"], rows["w/o Att"]["ci95"]) == pytest.approx(S.t_interval([0.31, 0.37]))
    assert (rows["w/o Att"]["n"], rows["w/o Att"]["n_seeds"], rows["w/o Att"]["n_records"]) == (2, 2, 4)
    json.dumps(S.summarize(records))  # plain JSON

    # the official formula across seeds on request (t2mlab's tables before the Student-t change)
    old = {r["variant"]: r for r in S.summarize(records, seeds_interval="official")}
    assert (old["w/o Att"]["mean"], old["w/o Att"]["ci95"]) == pytest.approx(S.ci95([0.31, 0.37]))
    assert old["w/o Att"]["interval"] == "official" and old["full"] == rows["full"]
    with pytest.raises(T2MLabError, match="seeds_interval must be one of 'student-t', 'official'"):
        S.summarize(records, seeds_interval="z")


def test_summarize_gives_no_interval_for_a_single_value():
    (row,) = S.summarize(_records("full", "fid", [[1.5]]))
    assert (row["mean"], row["ci95"], row["n"]) == (1.5, None, 1)


@pytest.mark.parametrize(
    "bad, message",
    [
        ({"variant": "full", "seed": 0, "replication": 0, "metric": "fid"}, "keys"),
        ({"variant": "full", "seed": 0, "replication": 0, "metric": "fid", "value": float("nan")}, "finite"),
        ({"variant": "full", "seed": 0, "replication": 1, "metric": "fid", "value": 1.0}, "duplicate"),
    ],
)
def test_summarize_rejects_bad_records(bad, message):
    good = {"variant": "full", "seed": 0, "replication": 1, "metric": "fid", "value": 1.0}
    with pytest.raises(T2MLabError, match=message):
        S.summarize([good, bad])


# ----------------------------------------------------------------------------- closed-form likelihoods


def test_closed_form_likelihoods_equal_the_explicit_densities(rng):
    mu, tau, sig = 0.41, 0.015, 0.007
    seeds = [rng.normal(0.4, 0.02, k) for k in (3, 5, 1, 4)]
    n = np.array([g.size for g in seeds], float)
    ybar = np.array([g.mean() for g in seeds])
    ssw = np.array([((g - g.mean()) ** 2).sum() for g in seeds])
    # model B with theta integrated out: each seed's values are jointly Normal(mu 1, sig^2 I + tau^2 1 1^T)
    explicit = sum(
        multivariate_normal(np.full(g.size, mu), sig**2 * np.eye(g.size) + tau**2 * np.ones((g.size, g.size))).logpdf(g)
        for g in seeds
    )
    got = S._loglik_hierarchical(np.array([mu]), np.log([tau]), np.log([sig]), n, ybar, ssw)
    assert got[0] == pytest.approx(explicit, rel=1e-12)
    y = seeds[1]
    got_a = S._loglik_normal(np.array([mu]), np.log([sig]), y.size, y.mean(), ((y - y.mean()) ** 2).sum())
    assert got_a[0] == pytest.approx(norm(mu, sig).logpdf(y).sum(), rel=1e-12)


# ----------------------------------------------------------------------------- model A


def test_model_a_recovers_a_known_difference_with_p_worse_near_one(rng):
    variant, full = rng.normal(0.40, 0.01, 20), rng.normal(0.45, 0.01, 20)
    c = S.compare_means(variant, full, higher_is_better=True, rng=0, settings=FAST, metric="top1")
    lo, hi = c.delta_ci95
    assert lo < -0.05 < hi and hi - lo < 0.02
    assert c.p_worse > 0.999
    assert c.model.startswith("A") and c.direction == "higher is better"
    # the same data read as a lower-is-better metric (FID): the variant is then better
    c_low = S.compare_means(variant, full, higher_is_better=False, rng=0, settings=FAST)
    assert c_low.p_worse < 0.001


def test_model_a_null_case_gives_p_worse_near_one_half(rng):
    variant = rng.normal(0.45, 0.01, 20)
    full = rng.permutation(variant)  # same values, so the posterior is symmetric in the two groups
    c = S.compare_means(variant, full, higher_is_better=True, rng=1, settings=FAST)
    assert 0.42 < c.p_worse < 0.58
    assert c.delta_ci95[0] < 0 < c.delta_ci95[1]


def test_model_a_with_a_target_judges_closeness(rng):
    # Diversity: real motions at 9.5; the variant (9.2) is closer than full (8.9), so not worse
    variant, full = rng.normal(9.2, 0.05, 20), rng.normal(8.9, 0.05, 20)
    c = S.compare_means(variant, full, target=9.5, rng=0, settings=FAST)
    assert c.p_worse < 0.001 and c.direction == "closer to 9.5 is better"
    with pytest.raises(T2MLabError, match="exactly one"):
        S.compare_means(variant, full, target=9.5, higher_is_better=True, rng=0)


def test_same_seed_gives_identical_posterior_samples(rng):
    variant, full = rng.normal(0.40, 0.01, 20), rng.normal(0.45, 0.01, 20)
    short = S.SamplerSettings(n_walkers=16, n_steps=600, burn_in=100)
    a = S.compare_means(variant, full, higher_is_better=True, rng=7, settings=short)
    b = S.compare_means(variant, full, higher_is_better=True, rng=np.random.default_rng(7), settings=short)
    c = S.compare_means(variant, full, higher_is_better=True, rng=8, settings=short)
    assert a.delta_samples == b.delta_samples and a.params == b.params
    assert a.delta_samples != c.delta_samples
    assert abs(a.delta_mean - c.delta_mean) < 0.002  # different chains, same posterior


def test_result_is_json_and_carries_sampler_diagnostics(rng):
    variant, full = rng.normal(0.40, 0.01, 20), rng.normal(0.45, 0.01, 20)
    settings = S.SamplerSettings(n_walkers=24, n_steps=2500, burn_in=400, max_saved_samples=1000)
    c = S.compare_means(variant, full, higher_is_better=True, rng=0, settings=settings)
    back = json.loads(json.dumps(c.to_dict()))
    assert back["p_worse"] == c.p_worse and len(back["delta_samples"]) == 1000
    d = c.diagnostics
    assert 0.15 < d["acceptance_fraction"] < 0.8
    taus = np.array(list(d["autocorr_time"].values()))
    assert np.isfinite(taus).all() and (taus > 1).all()
    kept = settings.n_steps - settings.burn_in
    for name, tau in d["autocorr_time"].items():
        assert d["ess"][name] == pytest.approx(24 * kept / tau)
    assert d["short_chain"] is False and d["warnings"] == []
    assert set(c.params) == {"mu_variant", "mu_reference", "sigma_variant", "sigma_reference"}
    assert c.params["sigma_variant"]["median"] == pytest.approx(0.01, rel=0.35)


def test_a_short_chain_is_flagged(rng):
    variant, full = rng.normal(0.40, 0.01, 20), rng.normal(0.45, 0.01, 20)
    c = S.compare_means(variant, full, higher_is_better=True, rng=0, settings=S.SamplerSettings(n_walkers=16, n_steps=120, burn_in=20))
    assert c.diagnostics["short_chain"] is True
    assert any("50 autocorrelation times" in w for w in c.diagnostics["warnings"])


def test_model_a_rejects_values_without_noise():
    with pytest.raises(T2MLabError, match="identical"):
        S.compare_means([0.5, 0.5, 0.5], [0.4, 0.41, 0.42], higher_is_better=True, rng=0)
    with pytest.raises(T2MLabError, match="at least 2"):
        S.compare_means([0.5], [0.4, 0.41], higher_is_better=True, rng=0)


# ----------------------------------------------------------------------------- model B


def _seeded_values(mu, tau, sigma, n_seeds, n_reps, rng):
    """Seed effects with exactly std tau (evenly spread normal quantiles), plus evaluation noise."""
    z = norm.ppf((np.arange(n_seeds) + 0.5) / n_seeds)
    theta = mu + tau * (z - z.mean()) / z.std()  # (S,)
    return theta[:, None] + rng.normal(0.0, sigma, (n_seeds, n_reps))  # (S, R)


def test_hierarchical_model_separates_seed_variance_from_evaluation_noise(rng):
    tau, sigma = 0.02, 0.005
    variant = _seeded_values(0.40, tau, sigma, 10, 8, rng)
    full = _seeded_values(0.45, tau, sigma, 10, 8, rng)
    c = S.compare_hierarchical(variant, full, higher_is_better=True, rng=0, settings=FAST)
    for g in ("variant", "reference"):
        assert 0.013 < c.params[f"tau_{g}"]["median"] < 0.03
        assert 0.004 < c.params[f"sigma_eval_{g}"]["median"] < 0.0062
    assert c.delta_ci95[0] < -0.05 < c.delta_ci95[1]
    assert c.p_worse > 0.99
    assert c.model.startswith("B") and c.n_seeds == {"variant": 10, "reference": 10}
    # the seed spread widens the interval well past what 80 replications alone would give
    assert c.delta_ci95[1] - c.delta_ci95[0] > 4 * 1.96 * sigma * math.sqrt(2 / 80)


def test_compare_to_reference_picks_the_model_by_the_number_of_seeds(rng):
    records = (
        _records("full", "fid", [rng.normal(1.0, 0.02, 10)])
        + _records("w/o Att", "fid", [rng.normal(1.8, 0.03, 10)])
        + _records("w/o PoS", "top1", [rng.normal(0.44, 0.01, 10)])  # another metric: ignored
    )
    (c,) = S.compare_to_reference(records, "fid", higher_is_better=False, rng=0, settings=FAST, paired=False)
    assert (c.variant, c.reference, c.metric) == ("w/o Att", "full", "fid")
    assert c.model.startswith("A") and c.p_worse > 0.999
    # the same (seed, replication) cells in both: paired by default
    (c,) = S.compare_to_reference(records, "fid", higher_is_better=False, rng=0, settings=FAST)
    assert c.model == "P: paired (one seed, replications)" and c.p_worse > 0.999
    # cells that do not match (a replication missing) cannot pair: model A, or an error if pairs are required
    short = [r for r in records if not (r["variant"] == "w/o Att" and r["replication"] == 9)]
    (c,) = S.compare_to_reference(short, "fid", higher_is_better=False, rng=0, settings=FAST)
    assert c.model.startswith("A")
    with pytest.raises(T2MLabError, match="same \\(seed, replication\\) cells"):
        S.compare_to_reference(short, "fid", higher_is_better=False, rng=0, settings=FAST, paired=True)

    multi = _records("full", "top1", _seeded_values(0.45, 0.01, 0.005, 3, 5, rng)) + _records(
        "w/o SnC", "top1", _seeded_values(0.37, 0.01, 0.005, 3, 5, rng)
    )
    (c,) = S.compare_to_reference(multi, "top1", higher_is_better=True, rng=0, settings=FAST, paired=False)
    assert c.model.startswith("B") and c.p_worse > 0.99
    (c,) = S.compare_to_reference(multi, "top1", higher_is_better=True, rng=0, settings=FAST)
    assert c.model == "P: paired hierarchical (seeds, replications)" and c.p_worse > 0.99
    with pytest.raises(T2MLabError, match="reference"):
        S.compare_to_reference(multi, "top1", higher_is_better=True, reference="ours", rng=0)


@pytest.mark.parametrize("kwargs,match", [
    ({"n_walkers": 13}, r"n_walkers must be even .*got 13; pick an even number of 16 or more\.$"),
    ({"n_walkers": 14}, r"got 14; pick an even number"),
    ({"n_steps": 100, "burn_in": 100}, r"burn_in = 100 must be .* below n_steps = 100; lower burn_in or raise n_steps\.$"),
    ({"burn_in": -1}, r"burn_in = -1 must be at least 0"),
    ({"moves": "walk"}, r"moves must be 'de' or 'stretch', got 'walk'; pick one of the two\.$"),
    ({"thin": 0}, r"thin and max_saved_samples must be at least 1, got 0 and 4000; set them to 1 or more\.$"),
])
def test_sampler_settings_name_the_bad_setting_and_the_fix(kwargs, match):
    with pytest.raises(T2MLabError, match=match):
        S.SamplerSettings(**kwargs)



# ----------------------------------------------------------------------------- model P


def test_paired_likelihood_equals_the_explicit_bivariate_density(rng):
    mu = np.array([0.41, 0.45])
    tau, rho_t = np.array([0.015, 0.02]), 0.6
    sig, rho_e = np.array([0.007, 0.005]), 0.3
    s_tau = np.array([[tau[0] ** 2, rho_t * tau[0] * tau[1]], [rho_t * tau[0] * tau[1], tau[1] ** 2]])
    s_e = np.array([[sig[0] ** 2, rho_e * sig[0] * sig[1]], [rho_e * sig[0] * sig[1], sig[1] ** 2]])
    seeds = [rng.normal(0.43, 0.02, (k, 2)) for k in (3, 5, 1, 4)]  # (R_s, 2) pairs per seed
    n = np.array([g.shape[0] for g in seeds], float)
    ybar = np.array([g.mean(0) for g in seeds])
    wss = np.array([(g - g.mean(0)).T @ (g - g.mean(0)) for g in seeds])
    # theta integrated out: a seed's 2R values (pairs stacked) are Normal(mu, I (x) S_e + 1 1^T (x) S_tau)
    def explicit(with_tau):
        total = 0.0
        for g in seeds:
            k = g.shape[0]
            cov = np.kron(np.eye(k), s_e) + (np.kron(np.ones((k, k)), s_tau) if with_tau else 0)
            mean = np.tile(mu, k) if with_tau else None
            if not with_tau:
                total += multivariate_normal(mu, s_e).logpdf(g).sum() if k > 1 else multivariate_normal(mu, s_e).logpdf(g[0])
            else:
                total += multivariate_normal(mean, cov).logpdf(g.ravel())
        return total
    args = (mu[None], np.log(tau)[None], np.array([np.arctanh(rho_t)]), np.log(sig)[None], np.array([np.arctanh(rho_e)]))
    got = S._loglik_paired(*args, n, ybar, wss)
    assert got[0] == pytest.approx(explicit(True), rel=1e-12)
    got_flat = S._loglik_paired(mu[None], None, None, np.log(sig)[None], np.array([np.arctanh(rho_e)]), n, ybar, wss)
    assert got_flat[0] == pytest.approx(explicit(False), rel=1e-12)
    # the uniform prior on rho, sampled as atanh(rho), integrates to one
    z = np.linspace(-20, 20, 200001)
    assert np.trapezoid(np.exp(S._log_uniform_rho_of_atanh(z)), z) == pytest.approx(1.0, abs=1e-6)


def _paired_cells(rng, delta, tau, rho_t, sigma, rho_e, n_seeds, n_reps):
    """(variant, reference) (S, R) values whose seed effects and evaluation noise correlate."""
    c_t = tau**2 * np.array([[1.0, rho_t], [rho_t, 1.0]])
    c_e = sigma**2 * np.array([[1.0, rho_e], [rho_e, 1.0]])
    theta = rng.multivariate_normal([0.45 + delta, 0.45], c_t, n_seeds)  # (S, 2)
    y = theta[:, None, :] + rng.multivariate_normal([0, 0], c_e, (n_seeds, n_reps))  # (S, R, 2)
    return y[..., 0], y[..., 1]


def test_paired_model_cancels_shared_seed_spread_that_model_b_counts_twice(rng):
    # six seeds whose spread (0.02) is shared by the two cells (rho 0.95); a true drop of 0.01
    v, r = _paired_cells(rng, -0.01, 0.02, 0.95, 0.004, 0.3, 6, 20)
    p = S.compare_paired(list(v), list(r), higher_is_better=True, rng=0, settings=FAST)
    b = S.compare_hierarchical(list(v), list(r), higher_is_better=True, rng=0, settings=FAST)
    width = lambda c: c.delta_ci95[1] - c.delta_ci95[0]
    assert width(p) < 0.5 * width(b)
    assert p.delta_ci95[0] < -0.01 < p.delta_ci95[1] and p.p_worse > 0.95
    assert p.params["rho_seeds"]["median"] > 0.6
    assert set(p.params) == {"mu_variant", "mu_reference", "tau_variant", "tau_reference", "rho_seeds",
                             "sigma_eval_variant", "sigma_eval_reference", "rho_eval"}
    # the paired seed-level interval is about that of the six per-seed differences
    d = (v - r).mean(1)
    assert width(p) == pytest.approx(2 * 2.571 * d.std(ddof=1) / math.sqrt(6), rel=0.6)


def test_paired_model_without_correlation_agrees_with_model_b(rng):
    v, r = _paired_cells(rng, -0.03, 0.01, 0.0, 0.005, 0.0, 6, 10)
    p = S.compare_paired(v, r, higher_is_better=True, rng=0, settings=FAST)
    b = S.compare_hierarchical(v, r, higher_is_better=True, rng=0, settings=FAST)
    assert p.delta_mean == pytest.approx(b.delta_mean, abs=0.004)
    assert p.delta_ci95[1] - p.delta_ci95[0] == pytest.approx(b.delta_ci95[1] - b.delta_ci95[0], rel=0.35)


def test_paired_one_seed_model_and_target(rng):
    # one seed, 20 replications sharing evaluation noise (rho 0.8): Diversity-like, target 9.5
    v, r = _paired_cells(rng, 0.2, 0.0, 0.0, 0.05, 0.8, 1, 20)
    v, r = v + 8.8, r + 8.8  # variant 9.45 (closer to 9.5), reference 9.25
    c = S.compare_paired(v, r, target=9.5, rng=0, settings=FAST)
    assert c.model == "P: paired (one seed, replications)" and c.p_worse < 0.01
    assert c.params["rho_eval"]["median"] > 0.5
    assert c.delta_ci95[0] < 0.2 < c.delta_ci95[1]


def test_paired_model_rejects_unmatched_or_degenerate_cells(rng):
    with pytest.raises(T2MLabError, match="same training seeds"):
        S.compare_paired([[0.1, 0.2]], [[0.1, 0.2], [0.3, 0.4]], higher_is_better=True, rng=0)
    with pytest.raises(T2MLabError, match="one reference value per variant value"):
        S.compare_paired([[0.1, 0.2, 0.3]], [[0.1, 0.2]], higher_is_better=True, rng=0)
    with pytest.raises(T2MLabError, match="identical values in every pair"):
        S.compare_paired([[0.1, 0.2, 0.3]], [[0.1, 0.2, 0.3]], higher_is_better=True, rng=0)
    with pytest.raises(T2MLabError, match="identical within every seed"):
        S.compare_paired([[0.1, 0.1, 0.1]], [[0.1, 0.2, 0.3]], higher_is_better=True, rng=0)
