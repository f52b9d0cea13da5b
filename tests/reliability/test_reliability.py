"""The uncertainty engine on problems with exact answers (all seeds fixed).

Reference values: closed forms of lognormal products (ln Y is normal), the limit states of
the issue (R - S normal: beta = 50/sqrt(500) = 2.2360680, P = 1.267366e-2; R, S lognormal:
beta = 2.369658, P = 8.902280e-3), Dakota's logratio problem (P(X1/X2 <= r) =
Phi(ln r / 0.5492229)), and the Ishigami indices (a = 7, b = 0.1; Sobol & Levitan 1999).
Tolerances are the estimators' own stated errors.
"""

import math

import numpy as np
import pandas as pd
import pytest
from scipy.stats import norm

from reliability import (
    Joint,
    ModelError,
    SpecError,
    distribution,
    form,
    importance_sampling,
    monte_carlo,
    sobol_indices,
)

LN = {"a": {"distribution": "lognormal", "mean": 1.0, "std": 0.3},
      "b": {"distribution": "lognormal", "mean": 2.0, "std": 0.4},
      "c": {"distribution": "fixed", "value": 3.0}}


def product(x):
    return {"y": x["a"] * x["b"] * x["c"]}


def ln_params():
    s2 = [math.log1p(0.09), math.log1p(0.04)]
    return -s2[0] / 2 + math.log(2) - s2[1] / 2 + math.log(3), math.sqrt(sum(s2))


@pytest.mark.parametrize("spec, mean, std", [
    ({"distribution": "normal", "mean": 3.0, "std": 0.5}, 3.0, 0.5),
    ({"distribution": "lognormal", "mean": 9.0, "std": 1.8}, 9.0, 1.8),
    ({"distribution": "uniform", "lower": 8.0, "upper": 35.0}, 21.5, 27.0 / math.sqrt(12)),
    ({"distribution": "triangular", "lower": 0.5, "mode": 1.0, "upper": 3.0}, 1.5,
     math.sqrt((0.25 + 1 + 9 - 0.5 - 1.5 - 3) / 18)),
    ({"distribution": "gumbel", "mean": 10.0, "std": 2.0}, 10.0, 2.0),
    ({"distribution": "beta", "alpha": 2.0, "beta": 3.0, "lower": 0.0, "upper": 10.0}, 4.0,
     10 * math.sqrt(6 / (25 * 6))),
    ({"distribution": "fixed", "value": 4.2}, 4.2, 0.0),
])
def test_distribution_moments_in_physical_space(spec, mean, std):
    # closed-form moments of each family (mean/std are those of the variable itself)
    d = distribution(spec)
    assert d.mean == pytest.approx(mean, rel=1e-12) and d.std == pytest.approx(std, rel=1e-12)


KINDS = [
    {"distribution": "normal", "mean": 3.0, "std": 0.5},
    {"distribution": "lognormal", "mean": 9.0, "std": 1.8},
    {"distribution": "uniform", "lower": 8.0, "upper": 35.0},
    {"distribution": "triangular", "lower": 8.0, "mode": 11.0, "upper": 35.0},
    {"distribution": "truncated-normal", "mean": 1.0, "std": 2.0, "lower": 0.0, "upper": 4.0},
    {"distribution": "gumbel", "mean": 10.0, "std": 2.0},
    {"distribution": "beta", "alpha": 2.0, "beta": 3.0, "lower": 0.0, "upper": 10.0},
]


@pytest.mark.parametrize("spec", KINDS, ids=[k["distribution"] for k in KINDS])
def test_closed_forms_agree_with_scipy_stats(spec):
    # the closed-form moments, support and inverse CDF used without scipy.stats, against the
    # frozen scipy.stats law of the same parameters (an independent implementation)
    d = distribution(spec)
    law = d.frozen
    assert d.mean == pytest.approx(float(law.mean()), rel=1e-12)
    assert d.std == pytest.approx(float(law.std()), rel=1e-12)
    assert d.support == tuple(float(v) for v in law.support())
    u = np.linspace(1e-9, 1 - 1e-9, 2001)
    np.testing.assert_allclose(d.ppf(u), law.ppf(u), rtol=1e-9, atol=0)
    # the reference through the lower tail for z < 0 and the upper one for z > 0 (ppf(cdf(6))
    # loses digits to 1 - 1e-9); the normal's x = 3 - 6 x 0.5 = 0 needs an absolute tolerance
    z = np.linspace(-6, 6, 101)
    ref = np.where(z < 0, law.ppf(norm.cdf(z)), law.isf(norm.sf(z)))
    np.testing.assert_allclose(d.from_normal(z), ref, rtol=1e-9, atol=1e-12)


def test_plain_mc_draws_each_marginal_from_its_own_law():
    # Joint.draw takes normals for normal/lognormal inputs and uniforms for the others: each
    # column must still follow its marginal (Kolmogorov-Smirnov, fixed seed), and the columns
    # must be independent of one another (rank correlations near 0: se 1/sqrt(n))
    from scipy.stats import kstest, spearmanr
    joint = Joint({f"x{i}": k for i, k in enumerate(KINDS)})
    n = 20_000
    x = joint.draw(np.random.default_rng(11), n)
    for i, d in enumerate(joint.marginals.values()):
        assert kstest(x[f"x{i}"], d.cdf).pvalue > 1e-3, d.kind
    rho = spearmanr(np.column_stack([x[f"x{i}"] for i in range(len(KINDS))])).statistic
    off = rho[~np.eye(len(KINDS), dtype=bool)]
    assert np.max(np.abs(off)) < 4.5 / math.sqrt(n)       # 21 pairs, 4.5 se each


def test_truncated_normal_takes_parent_parameters():
    d = distribution({"distribution": "truncated-normal", "mean": 0.0, "std": 1.0, "lower": 0.0, "upper": 50.0})
    assert d.mean == pytest.approx(math.sqrt(2 / math.pi), rel=1e-12)   # half-normal mean
    assert d.support == (0.0, 50.0)


@pytest.mark.parametrize("spec, message", [
    ({"distribution": "lognormal", "mean": -1.0, "std": 1.0}, "U.mean: must be > 0 for a lognormal, got -1.0"),
    ({"distribution": "normal", "mean": 1.0}, "U.std: is required for normal"),
    ({"distribution": "normal", "mean": 1.0, "std": 0.0}, "U.std: must be > 0, got 0.0"),
    ({"distribution": "weibull", "k": 2}, "U.distribution: unknown distribution, got 'weibull'"),
    ({"distribution": "uniform", "lower": 2.0, "upper": 1.0}, "U.upper: must be > lower, got 1.0"),
    ({"distribution": "normal", "mean": 1.0, "std": 1.0, "mu": 3}, "U.mu: not a parameter of normal"),
    ({"distribution": "normal", "mean": "x", "std": 1.0}, "U.mean: must be a finite number, got 'x'"),
])
def test_bad_specs_one_line(spec, message):
    with pytest.raises(SpecError) as exc:
        distribution(spec, "U")
    assert message in str(exc.value) and "\n" not in str(exc.value)


def test_lognormal_product_against_closed_forms():
    mu, s = ln_params()
    levels = [6.0, 10.0, 20.0]
    r = monte_carlo(product, Joint(LN), 10**6, seed=11, levels={"y": levels})
    ex = r.exceedance("y")
    exact = norm.sf((np.log(levels) - mu) / s)
    assert np.all((ex.ci_low <= exact) & (exact <= ex.ci_high)), (ex, exact)
    q = r.quantiles("y", [0.05, 0.5, 0.95])
    qe = np.exp(mu + s * norm.ppf(q.p))
    assert np.all((q.ci_low - q.interpolation_error <= qe) & (qe <= q.ci_high + q.interpolation_error))
    m = r.moments("y")
    assert m["mean_ci_low"] <= 6.0 <= m["mean_ci_high"]          # E[abc] = 1 x 2 x 3
    assert m["n_calls"] == 10**6 and ex.n_calls.eq(10**6).all()


def test_rqmc_replicate_interval():
    mu, s = ln_params()
    r = monte_carlo(product, Joint(LN), 10 * 2**13, seed=5, sampler="sobol", levels={"y": [10.0]})
    ex = r.exceedance("y").iloc[0]
    assert r.samples == 10 * 2**13 and "10 scrambles" in ex.ci_method
    assert ex.ci_low <= norm.sf((math.log(10) - mu) / s) <= ex.ci_high


def test_zero_exceedances_give_a_bound_not_zero():
    r = monte_carlo(product, Joint(LN), 10**4, seed=1, levels={"y": [1e3]})
    ex = r.exceedance("y").iloc[0]
    assert ex.exceedances == 0 and ex.probability == 0
    assert ex.upper_bound == pytest.approx(1 - 0.05 ** (1e-4), rel=1e-12)   # exact one-sided 95 %
    assert ex.upper_bound == pytest.approx(3e-4, rel=0.01)                  # about 3/N
    assert ex.beta == math.inf and math.isfinite(ex.beta_lower_bound) and ex.beta_lower_bound > 3


def test_same_seed_same_numbers_across_chunking_and_workers():
    # chunks of 10^3 and 10^5 samples (blocks of 10^3), one process and two
    j = Joint(LN)
    kw = dict(seed=7, levels={"y": [8.0]}, block=1000)
    a = monte_carlo(product, j, 200_000, chunk_blocks=1, **kw).to_dict()
    b = monte_carlo(product, j, 200_000, chunk_blocks=100, **kw).to_dict()
    c = monte_carlo(product, j, 200_000, chunk_blocks=5, workers=2, executor="processes", **kw).to_dict()
    assert a == b == c
    d = monte_carlo(product, j, 200_000, seed=8, levels={"y": [8.0]}, block=1000).to_dict()
    assert d != a


def test_dask_local_cluster_same_numbers():
    from distributed import Client, LocalCluster
    j = Joint(LN)
    kw = dict(seed=7, levels={"y": [8.0]}, block=1000, chunk_blocks=10)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        a = monte_carlo(product, j, 30_000, executor="dask", scheduler=client, **kw).to_dict()
    assert a == monte_carlo(product, j, 30_000, **kw).to_dict()


class Interrupt(Exception):
    pass


class Flaky:
    """A model that stops the run after a number of calls, as a Ctrl-C or a lost worker would."""

    def __init__(self, fail_after):
        self.calls, self.fail_after = 0, fail_after
        self.__qualname__ = "product"

    def __call__(self, x):
        self.calls += 1
        if self.calls > self.fail_after:
            raise Interrupt
        return product(x)


def test_resume_gives_the_uninterrupted_result(tmp_path):
    j = Joint(LN)
    kw = dict(seed=3, levels={"y": [8.0]}, block=1000, chunk_blocks=2)
    full = monte_carlo(product, j, 20_000, **kw).to_dict()
    with pytest.raises(Interrupt):
        monte_carlo(Flaky(9), j, 20_000, store=tmp_path, **kw)        # dies half-way
    kept = sorted(tmp_path.glob("chunk-*.npz"))
    assert 0 < len(kept) < 10 and not list(tmp_path.glob("*.part"))
    resumed = monte_carlo(Flaky(10**6), j, 20_000, store=tmp_path, **kw)
    assert resumed.provenance["resumed_chunks"] == len(kept)
    assert resumed.to_dict() == full


class Counting:
    def __init__(self):
        self.calls = 0
        self.__qualname__ = "product"

    def __call__(self, x):
        self.calls += 1
        return product(x)


def test_block_zero_is_evaluated_once():
    """Issue 14, item 10: block 0 was evaluated twice (once to lay the histogram grid), so a run
    of one block cost two; the numbers are those of a run that evaluates each block once."""
    j = Joint(LN)
    for samples, blocks in ((500, 1), (3_500, 4)):
        m = Counting()
        res = monte_carlo(m, j, samples, seed=3, levels={"y": [8.0]}, block=1000)
        assert m.calls == blocks
        assert res.to_dict() == monte_carlo(product, j, samples, seed=3, levels={"y": [8.0]}, block=1000,
                                            chunk_blocks=1).to_dict()


def test_nan_output_stops_with_the_inputs():
    def bad(x):
        y = x["a"] * 1.0
        y[3] = np.nan
        return {"y": y}
    with pytest.raises(ModelError, match=r"model output 'y' is nan at \{'a': "):
        monte_carlo(bad, Joint(LN), 1000, seed=1)


def test_confidence_intervals_cover():
    # Over 200 seeds the 95 % Clopper-Pearson interval must hold the exact P at least ~95 %
    # of the time (it is conservative); with 200 trials, below 0.91 has chance < 1e-3.
    mu, s = ln_params()
    exact = norm.sf((math.log(9.0) - mu) / s)
    hits = 0
    for seed in range(200):
        ex = monte_carlo(product, Joint(LN), 4000, seed=seed, levels={"y": [9.0]}).exceedance("y").iloc[0]
        hits += ex.ci_low <= exact <= ex.ci_high
    assert hits / 200 >= 0.91


def test_form_exact_on_normal_r_minus_s():
    j = Joint({"R": {"distribution": "normal", "mean": 200, "std": 20},
               "S": {"distribution": "normal", "mean": 150, "std": 10}})
    f = form(lambda x: x["R"] - x["S"], j)
    assert f.converged and f.beta == pytest.approx(2.2360680, abs=1e-7)
    assert f.probability == pytest.approx(1.267366e-2, rel=1e-6)
    assert f.alpha["R"] ** 2 + f.alpha["S"] ** 2 == pytest.approx(1.0)


def test_lognormal_r_minus_s_sampling_within_stated_error():
    j = Joint({"R": {"distribution": "lognormal", "mean": 500, "std": 50},
               "S": {"distribution": "lognormal", "mean": 300, "std": 60}})
    g = lambda x: x["R"] - x["S"]  # noqa: E731
    exact = 8.902280e-3
    isr = importance_sampling(g, j, 20_000, seed=2)
    assert abs(isr.probability - exact) <= 3 * isr.se
    mc = monte_carlo(lambda x: {"m": x["S"] - x["R"]}, j, 200_000, seed=4, levels={"m": [0.0]})
    ex = mc.exceedance("m").iloc[0]
    assert ex.ci_low <= exact <= ex.ci_high


@pytest.mark.parametrize("p_target", [1e-5, 1e-6])
def test_importance_sampling_rare_lognormal_product(p_target):
    mu, s = ln_params()
    level = math.exp(mu + s * norm.isf(p_target))        # P(Y > level) = p_target exactly
    g = lambda x: level - product(x)["y"]  # noqa: E731
    isr = importance_sampling(g, Joint(LN), 10_000, seed=9)
    assert isr.cov < 0.10 and abs(isr.probability - p_target) <= 3 * isr.se


def test_importance_sampling_without_a_failure_claims_no_bound():
    # a limit state that cannot fail (Y = abc > 0 always): the CLT interval would be [0, 0]
    g = lambda x: product(x)["y"]  # noqa: E731
    isr = importance_sampling(g, Joint(LN), 2_000, seed=3, center=np.zeros(2))
    assert isr.probability == 0.0 and isr.ci_low == 0.0 and isr.ci_high == math.inf
    assert "no failure among 2000 samples" in isr.ci_method


def test_logratio_correlated_nataf():
    # Dakota's logratio: X1, X2 lognormal (mean 1, std 0.5), correlation 0.3 between X1 and X2
    # themselves; 0.3241 between their logarithms; P(X1/X2 <= r) = Phi(ln r / 0.5492229).
    spec = {"distribution": "lognormal", "mean": 1.0, "std": 0.5}
    j = Joint({"x1": spec, "x2": spec}, correlation={("x1", "x2"): 0.3})
    assert j.gaussian_correlation[0, 1] == pytest.approx(0.3241, abs=5e-5)
    r = monte_carlo(lambda x: {"ratio": x["x1"] / x["x2"]}, j, 400_000, seed=6, levels={"ratio": [0.5, 2.0]})
    ex = r.exceedance("ratio")
    exact = 1 - norm.cdf(np.log([0.5, 2.0]) / 0.5492229)
    assert np.all((ex.ci_low <= exact) & (exact <= ex.ci_high))
    f = form(lambda x: x["x1"] / x["x2"] - 0.5, j)           # P(X1/X2 <= 0.5): linear in ln
    assert f.probability == pytest.approx(norm.cdf(math.log(0.5) / 0.5492229), rel=1e-6)


def test_nataf_numerical_matches_closed_form():
    from reliability.distributions import _nataf_linear
    a = distribution({"distribution": "lognormal", "mean": 1.0, "std": 0.5})
    b = distribution({"distribution": "normal", "mean": 0.0, "std": 1.0})
    # normal-normal: R_Z = rho; lognormal-normal: rho_z = rho sqrt(ln(1 + c^2)) / c (closed form)
    assert _nataf_linear(b, b, 0.4) == pytest.approx(0.4, abs=1e-9)
    assert _nataf_linear(a, b, 0.4) == pytest.approx(0.4 * 0.5 / math.sqrt(math.log1p(0.25)), rel=1e-8)


ISHIGAMI = {"S1": [0.3139, 0.4424, 0.0], "ST": [0.5576, 0.4424, 0.2437]}


def ishigami(x, a=7.0, b=0.1):
    return {"y": np.sin(x["x1"]) + a * np.sin(x["x2"]) ** 2 + b * x["x3"] ** 4 * np.sin(x["x1"])}


def test_ishigami_sobol_through_salib():
    j = Joint({f"x{i}": {"distribution": "uniform", "lower": -math.pi, "upper": math.pi} for i in (1, 2, 3)})
    res = sobol_indices(ishigami, "y", j, 5 * 2**14, seed=3)
    assert res.base_N.iloc[0] == 2**14 and res.n_calls.iloc[0] == 5 * 2**14
    for key in ("S1", "ST"):
        err = np.abs(res[key].to_numpy() - ISHIGAMI[key])
        assert np.all(err <= 3 * res[f"{key}_conf"].to_numpy() + 5e-4), (key, res)
    rep = sobol_indices(ishigami, "y", j, 10 * 5 * 2**11, seed=4, replicates=10)
    for key in ("S1", "ST"):
        err = np.abs(rep[key].to_numpy() - ISHIGAMI[key])
        assert np.all(err <= 3 * rep[f"{key}_conf"].to_numpy() + 5e-4), (key, rep)


def test_results_save_csv_and_parquet(tmp_path):
    r = monte_carlo(product, Joint(LN), 5000, seed=1, levels={"y": [8.0]})
    written = r.save(tmp_path)
    names = {p.name for p in written}
    assert {"moments.csv", "exceedance.csv", "quantiles.csv"} <= names
    assert pd.read_csv(tmp_path / "exceedance.csv").probability.between(0, 1).all()
