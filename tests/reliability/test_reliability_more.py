"""Adaptive stopping, PCE surrogates, subset simulation and the honesty checks.

References: Ishigami indices (a = 7, b = 0.1), Sobol G-function indices
V_i = 1/(3(1 + a_i)^2), S_i = V_i / (prod(1 + V_j) - 1), ST_i = V_i prod_{j != i}(1 + V_j) /
(prod(1 + V_j) - 1); lognormal products: S_i = c_i^2 / (prod(1 + c_j^2) - 1), ST_i = 1 -
(prod_{j != i}(1 + c_j^2) - 1) / (prod(1 + c_j^2) - 1) (c = coefficient of variation);
exceedance of lognormal products from ln Y normal.
"""

import math

import numpy as np
import pytest
from scipy.stats import norm
from test_reliability import ISHIGAMI, LN, ishigami, ln_params, product

from reliability import (
    Joint,
    Stop,
    fit_pce,
    importance_sampling,
    monte_carlo,
    replicate,
    sobol_indices,
    subset_simulation,
)

UNIFORM3 = Joint({f"x{i}": {"distribution": "uniform", "lower": -math.pi, "upper": math.pi} for i in (1, 2, 3)})
G_A = np.array([0.0, 1.0, 4.5, 9.0, 99.0, 99.0])


def gfun(x):
    y = 1.0
    for i, ai in enumerate(G_A):
        y = y * (np.abs(4 * x[f"x{i}"] - 2) + ai) / (1 + ai)
    return {"y": y}


def g_exact():
    v = 1 / (3 * (1 + G_A) ** 2)
    d = np.prod(1 + v) - 1
    return v / d, v * np.prod(1 + v) / (1 + v) / d


def product_sobol():
    c2 = np.array([0.3, 0.2]) ** 2
    d = np.prod(1 + c2) - 1
    return c2 / d, 1 - (np.prod(1 + c2) / (1 + c2) - 1) / d


def test_adaptive_stop_on_probability_target():
    j = Joint(LN)
    kw = dict(seed=2, levels={"y": [10.0]}, block=500, stop=Stop("y", rel_se=0.05, level=10.0))
    a = monte_carlo(product, j, 10**6, chunk_blocks=1, **kw)
    b = monte_carlo(product, j, 10**6, chunk_blocks=16, **kw)
    assert a.stopped["reason"] == "target reached" and a.samples < 20_000
    ex = a.exceedance("y").iloc[0]
    assert ex.se / ex.probability <= 0.05
    assert a.to_dict() == b.to_dict()                        # stops at the same block
    c = monte_carlo(product, j, 5000, seed=2, levels={"y": [10.0]}, block=500,
                    stop=Stop("y", rel_se=0.001, level=10.0))
    assert c.stopped["reason"] == "budget of calls spent" and c.samples == 5000


def test_adaptive_stop_on_quantile_target():
    r = monte_carlo(product, Joint(LN), 10**6, seed=3, block=1000, stop=Stop("y", rel_se=0.002, quantile=0.95))
    assert r.stopped["reason"] == "target reached"
    q = r.quantiles("y", [0.95]).iloc[0]
    mu, s = ln_params()
    assert q.ci_low - q.interpolation_error <= math.exp(mu + s * norm.ppf(0.95)) <= q.ci_high + q.interpolation_error


def test_pce_basis_matches_chaospy():
    import chaospy

    from reliability.surrogate import _basis
    idx = np.asarray(chaospy.glexindex(start=0, stop=4, dimensions=2, graded=True, reverse=True, cross_truncation=1.0))
    expansion = chaospy.generate_expansion(3, chaospy.J(chaospy.Uniform(-1, 1), chaospy.Normal(0, 1)), normed=True)
    xi = np.random.default_rng(0).uniform(-1, 1, (50, 2))
    np.testing.assert_allclose(_basis(xi, ("uniform", "normal"), idx), expansion(*xi.T).T, atol=1e-12)


def test_pce_ishigami_indices_from_coefficients():
    p = fit_pce(ishigami, "y", UNIFORM3, seed=1, samples=1024)
    s = p.sobol()
    assert p.corrected_loo_error < 1e-4 and p.q2 > 0.9999
    for key in ("S1", "ST"):
        np.testing.assert_allclose([s[key][f"x{i}"] for i in (1, 2, 3)], ISHIGAMI[key], atol=2e-4)
    assert p.mean == pytest.approx(3.5, abs=1e-4)                 # E[Ishigami] = a/2
    # evaluating the surrogate as a model
    x = UNIFORM3.from_uniform(np.random.default_rng(5).random((2000, 3)))
    assert np.max(np.abs(p(x)["y"] - ishigami(x)["y"])) < 0.05


def test_pce_and_salib_agree_on_g_function():
    jg = Joint({f"x{i}": {"distribution": "uniform", "lower": 0.0, "upper": 1.0} for i in range(6)})
    s1, st = g_exact()
    p = fit_pce(gfun, "y", jg, seed=2, samples=2048, max_order=6)
    ps = p.sobol()
    # the kink |4x - 2| slows the PCE: it states it (LOO ~ 3 %) and its indices are that good
    assert p.corrected_loo_error < 0.05
    np.testing.assert_allclose([ps["S1"][f"x{i}"] for i in range(6)], s1, atol=0.02)
    np.testing.assert_allclose([ps["ST"][f"x{i}"] for i in range(6)], st, atol=0.02)
    sal = sobol_indices(gfun, "y", jg, 8 * 2**13, seed=2)
    assert np.all(np.abs(sal.S1 - s1) <= 3 * sal.S1_conf + 1e-3)
    assert np.all(np.abs(sal.ST - st) <= 3 * sal.ST_conf + 1e-3)
    assert np.all(np.abs(sal.S1.to_numpy() - [ps["S1"][f"x{i}"] for i in range(6)]) < 0.03)


def test_lognormal_product_sobol_closed_form_both_ways():
    s1, st = product_sobol()
    j = Joint(LN)
    p = fit_pce(product, "y", j, seed=3, samples=256)
    ps = p.sobol()
    np.testing.assert_allclose([ps["S1"]["a"], ps["S1"]["b"]], s1, atol=2e-3)
    np.testing.assert_allclose([ps["ST"]["a"], ps["ST"]["b"]], st, atol=2e-3)
    sal = sobol_indices(product, "y", j, 4 * 2**14, seed=3)
    assert np.all(np.abs(sal.S1 - s1) <= 3 * sal.S1_conf + 1e-3)
    assert np.all(np.abs(sal.ST - st) <= 3 * sal.ST_conf + 1e-3)


@pytest.mark.slow   # many replicates
def test_sobol_replicate_intervals_cover():
    # Two-sided 95 % t intervals over 10 scrambles, on 40 independent studies: the exact
    # first-order index of x1 must fall inside at least ~85 % (chance below that < 1e-2).
    hits = 0
    for seed in range(40):
        r = sobol_indices(ishigami, "y", UNIFORM3, 10 * 5 * 2**8, seed=100 + seed, replicates=10)
        row = r.set_index("input").loc["x1"]
        hits += abs(row.S1 - ISHIGAMI["S1"][0]) <= row.S1_conf
    assert hits / 40 >= 0.85


def test_rqmc_intervals_cover():
    mu, s = ln_params()
    exact = norm.sf((math.log(9.0) - mu) / s)
    hits = 0
    for seed in range(60):
        ex = monte_carlo(product, Joint(LN), 10 * 2**9, seed=seed, sampler="sobol", levels={"y": [9.0]})
        e = ex.exceedance("y").iloc[0]
        hits += e.ci_low <= exact <= e.ci_high
    assert hits / 60 >= 0.85


def test_importance_sampling_reported_error_is_honest():
    mu, s = ln_params()
    level = math.exp(mu + s * norm.isf(1e-5))
    g = lambda x: level - product(x)["y"]  # noqa: E731
    from reliability import form
    f = form(g, Joint(LN))

    def est(seed):
        r = importance_sampling(g, Joint(LN), 2000, seed=seed, form_result=f)
        return r.probability, r.se

    check = replicate(est, range(40), reference=1e-5)
    assert check["summary"]["honest"], check["summary"]
    assert check["summary"]["coverage"] >= 0.85


def test_subset_simulation_cov_confirmed_by_replication():
    mu, s = ln_params()
    level = math.exp(mu + s * norm.isf(1e-4))
    g = lambda x: level - product(x)["y"]  # noqa: E731

    def est(seed):
        r = subset_simulation(g, Joint(LN), 2000, seed=seed)
        return r.probability, r.cov * r.probability

    check = replicate(est, range(30))
    summary = check["summary"]
    # the stated (genealogical) CoV is a linearised estimate from one run: over 30 seeds the observed
    # scatter must be within a factor 1.6 of it
    assert 1 / 1.6 <= summary["ratio"] <= 1.6, summary
    assert abs(summary["mean_estimate"] - 1e-4) <= 3 * summary["observed_std"] / math.sqrt(30)


def test_speed_accuracy_report(tmp_path):
    from reliability.speed_accuracy import plot_speed_accuracy, speed_accuracy
    mu, s = ln_params()
    level = math.exp(mu + s * norm.isf(1e-3))
    df = speed_accuracy(product, Joint(LN), "y", level, 1e-3, [2**10, 2**13], seed=1)
    assert set(df.estimator) == {"mc", "lhs", "sobol", "importance", "subset"}
    assert (df.n_calls > 0).all() and (df.seconds > 0).all() and (df.stated_se > 0).all()
    imp = df[df.estimator == "importance"]
    assert (imp.relative_error <= 4 * imp.stated_relative_se).all()   # within its own error
    plot_speed_accuracy(df, tmp_path / "sa.png")
    assert (tmp_path / "sa.png").stat().st_size > 10_000


R_S = {
    "normal": (Joint({"R": {"distribution": "normal", "mean": 200, "std": 20},
                      "S": {"distribution": "normal", "mean": 150, "std": 10}}), 1.267366e-2),
    "lognormal": (Joint({"R": {"distribution": "lognormal", "mean": 500, "std": 50},
                         "S": {"distribution": "lognormal", "mean": 300, "std": 60}}), 8.902280e-3),
}


def _margin(x):
    return {"m": x["S"] - x["R"]}          # failure: m > 0


@pytest.mark.parametrize("case", ["normal", "lognormal"])
@pytest.mark.parametrize("sampler", ["mc", "lhs", "sobol", "halton"])
def test_limit_states_every_sampler_within_its_error(case, sampler):
    joint, exact = R_S[case]
    r = monte_carlo(_margin, joint, 10 * 2**14, seed=21, sampler=sampler, levels={"m": [0.0]})
    ex = r.exceedance("m").iloc[0]
    assert ex.ci_low <= exact <= ex.ci_high, (sampler, ex)


@pytest.mark.parametrize("case", ["normal", "lognormal"])
def test_limit_states_rare_event_methods(case):
    joint, exact = R_S[case]
    g = lambda x: x["R"] - x["S"]  # noqa: E731
    isr = importance_sampling(g, joint, 5000, seed=5)
    assert abs(isr.probability - exact) <= 3 * isr.se
    sus = subset_simulation(g, joint, 2000, seed=5)
    assert abs(sus.probability - exact) <= 3 * sus.cov * sus.probability


@pytest.mark.parametrize("p_target", [1e-5, 1e-6])
def test_subset_simulation_rare_lognormal_product(p_target):
    mu, s = ln_params()
    level = math.exp(mu + s * norm.isf(p_target))
    g = lambda x: level - product(x)["y"]  # noqa: E731
    r = subset_simulation(g, Joint(LN), 4000, seed=12)
    assert abs(r.probability - p_target) <= 3 * r.cov * r.probability
    assert r.n_calls <= 4000 * 7


def test_lhs_lognormal_product():
    mu, s = ln_params()
    r = monte_carlo(product, Joint(LN), 2 * 10**5, seed=13, sampler="lhs", levels={"y": [10.0]})
    ex = r.exceedance("y").iloc[0]
    assert ex.ci_low <= norm.sf((math.log(10) - mu) / s) <= ex.ci_high


# --------------------------------------------------------------------------- issue 13: honest statements
def test_qmc_with_no_exceedance_states_a_one_sided_bound_not_certainty():
    # Y = x1 on U(-pi, pi): P(Y > 4) = 0 exactly. Plain MC states the Clopper-Pearson interval of 0
    # in N, [0, 1 - 0.025^(1/N)], and the one-sided bound 1 - 0.05^(1/N); randomised QMC used to
    # state [0, 0], i.e. that P = 0 for certain.
    for sampler in ("mc", "sobol"):
        r = monte_carlo(lambda x: {"y": x["x1"]}, UNIFORM3, 2**12, seed=3, sampler=sampler, levels={"y": [4.0]})
        row = r.exceedance("y").iloc[0]
        n = r.samples            # what was spent (QMC rounds each scramble down to a power of two)
        assert row.probability == 0.0 and row.ci_low == 0.0
        assert row.ci_high == pytest.approx(1 - 0.025 ** (1 / n), rel=1e-9)        # two-sided 95 %
        assert row.upper_bound == pytest.approx(1 - 0.05 ** (1 / n), rel=1e-12)


def test_uniforms_stay_strictly_inside_the_unit_interval():
    from reliability.montecarlo import block_uniforms, open_unit
    u = open_unit(np.array([0.0, 1e-300, 0.5, 1.0]))
    assert np.all((u > 0) & (u < 1)) and u[1] == 1e-300 and u[2] == 0.5
    assert np.isfinite(norm.ppf(u)).all()                      # the inverse CDF stays finite
    for sampler in ("mc", "lhs", "sobol", "halton"):
        x = block_uniforms(sampler, 64, seed=1, block=0, size=256)
        assert np.all((x > 0) & (x < 1)), sampler


@pytest.mark.parametrize("samples", [2560, 4096, 10**4, 65536, 10**5, 10**6, 3 * 10**6])
def test_qmc_scrambles_fill_the_budget(samples):
    # issue 13: ten scrambles of a power of two spent as little as 62.5 % of the budget
    from reliability.montecarlo import _plan
    for sampler in ("sobol", "halton"):
        plan = _plan(sampler, samples, 1, 4, 2**14, 10)
        per = plan.samples // plan.replicates
        assert plan.replicates >= 10 and per & (per - 1) == 0          # >= 10 scrambles of 2^m points
        assert 0.95 * samples <= plan.samples <= samples
        assert sum(b[3] for b in plan.blocks) == plan.samples


# ------------------------------------------------------------------ undefined samples (issue 14, item 5)
UNIT = Joint({"x": {"distribution": "uniform", "lower": 0.0, "upper": 1.0}})


def _nan_above(x):
    """Y = x where x <= 0.9, undefined (NaN) above: 10 % of the samples."""
    v = np.asarray(x["x"], dtype=float)
    return {"y": np.where(v > 0.9, np.nan, v)}


def test_undefined_samples_stop_the_run_by_default():
    from reliability import ModelError
    with pytest.raises(ModelError, match="'y' is nan"):
        monte_carlo(_nan_above, UNIT, 4096, seed=1)


@pytest.mark.parametrize("sampler", ["mc", "sobol"])
def test_undefined_samples_are_counted_never_averaged_in(sampler):
    """Closed forms: if the undefined 10 % lay above 0.5, P(Y > 0.5) = 0.5; if below, 0.4. Both must
    lie inside the stated interval, the point estimate is the defined samples' share (0.4 / 0.9),
    the mean that of the defined ones (0.45), and the median's interval holds 0.4 and 0.5 (the
    medians with the undefined ones all below or all above)."""
    r = monte_carlo(_nan_above, UNIT, 40960, seed=3, sampler=sampler, levels={"y": [0.5]}, undefined="count")
    n = r.samples
    assert n == 40960 if sampler == "mc" else n >= 0.95 * 40960
    u = r.undefined("y")
    assert abs(u / n - 0.1) < 4 * math.sqrt(0.09 / n)
    ex = r.exceedance("y").iloc[0]
    assert ex.undefined == u and ex.probability == pytest.approx(ex.exceedances / (n - u), rel=1e-12)
    assert abs(ex.probability - 0.4 / 0.9) < 4 * math.sqrt(0.25 / n)
    assert ex.ci_low < 0.4 < 0.5 < ex.ci_high and ex.upper_bound > 0.5
    m = r.moments("y")
    assert m["undefined"] == u and m["n_calls"] == n and abs(m["mean"] - 0.45) < 0.01
    q = r.quantiles("y", (0.5,)).iloc[0]
    assert abs(q["quantile"] - 0.45) < 0.01 and q.ci_low < 0.4 + 0.01 and q.ci_high > 0.5 - 0.01
    # without undefined samples the statements are the usual ones (same seed, same numbers)
    r0 = monte_carlo(lambda x: {"y": np.asarray(x["x"], float)}, UNIT, 40960, seed=3, sampler=sampler,
                     levels={"y": [0.5]}, undefined="count")
    r1 = monte_carlo(lambda x: {"y": np.asarray(x["x"], float)}, UNIT, 40960, seed=3, sampler=sampler,
                     levels={"y": [0.5]})
    assert r0.exceedance("y").equals(r1.exceedance("y")) and r0.undefined("y") == 0


def test_an_infinite_output_still_stops_a_counting_run():
    from reliability import ModelError
    with pytest.raises(ModelError, match="inf"):
        monte_carlo(lambda x: {"y": np.where(np.asarray(x["x"]) > 0.5, np.inf, 1.0)}, UNIT, 1024, seed=1,
                    undefined="count")


@pytest.mark.slow
def test_sparse_pce_beats_least_squares_at_a_small_budget():
    """Issue 13: at 256 runs the least-squares PCE of the Sobol G-function stops at degree 2 and is
    off by 0.05 in S1; hybrid LARS (scikit-learn) reaches a higher degree on a sparse set of terms
    and is several times closer (closed-form indices, module docstring), with its hold-out Q^2
    stated beside the (optimistic) LOO of the refit."""
    jg = Joint({f"x{i}": {"distribution": "uniform", "lower": 0.0, "upper": 1.0} for i in range(6)})
    s1, st = g_exact()
    err = {}
    for sparse in (False, True):
        p = fit_pce(gfun, "y", jg, seed=2, samples=256, max_order=6, sparse=sparse)
        ps = p.sobol()
        err[sparse] = np.abs(np.array([ps["S1"][f"x{i}"] for i in range(6)]) - s1).max()
        if sparse:
            assert p.summary()["fit"] == "lars" and p.order > 2 and p.indices.shape[0] < 256
            assert p.q2 > 0.9 and 1 - p.q2 > p.loo_error       # the refit's LOO is optimistic
    assert err[True] < 0.03 and err[True] < 0.5 * err[False], err
