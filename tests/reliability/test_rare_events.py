"""Rare events for the user (issue 13): subset simulation of a whole upper tail, and the
``--method subset`` route of ``simulate``, ``calibrate`` and ``select``.

References (closed forms): a product of lognormals is lognormal, so P(Y > y) = Phi(-(ln y - mu)/sigma)
with mu, sigma the sums of the logs' means and variances; a linear limit state in d standard normals,
Y = sum(u_i)/sqrt(d), is standard normal (P(Y > 4.7534) = 1e-6); a series system of two standard
normals, Y = max(u0, u1), has P(Y > y) = 1 - Phi(y)^2 (two design points). The lognormal-product study
(tests/data/study_product.toml) has E_B = rho Q0 gamma U0^3 / (4 tan(phi) g) (eq. 6.13a with V/Q0 not
binding), lognormal with ln E = ln c + ln gamma + 3 ln U0.
"""

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import norm

from flexbarrier.cli import main
from reliability import Joint, subset_tail

ROOT = Path(__file__).resolve().parents[2]
PRODUCT = ROOT / "tests" / "data" / "study_product.toml"
A2 = ROOT / "studies" / "a2_probabilistic" / "a2_study.toml"


def _log_moments(mean, std):
    s2 = math.log1p((std / mean) ** 2)
    return math.log(mean) - s2 / 2, s2


LN = {"a": {"distribution": "lognormal", "mean": 1.0, "std": 0.3},
      "b": {"distribution": "lognormal", "mean": 2.0, "std": 0.4}}
_MA, _SA = _log_moments(1.0, 0.3)
_MB, _SB = _log_moments(2.0, 0.4)


def ln_product(x):
    return x["a"] * x["b"]


def ln_product_sf(y):
    return float(norm.sf((math.log(y) - _MA - _MB) / math.sqrt(_SA + _SB)))


def run(args, capsys):
    try:
        code = main(args)
    except SystemExit as exc:      # argparse's own one-line refusal of a bad choice
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def test_subset_tail_one_seed_reads_the_whole_curve():
    """One run gives P(Y > y) from the body to 1e-6, each inside its stated interval here, and the
    quantile at 1e-5 inside its inverted interval. Levels 0-5 (60,000 model runs): 10^-6 is read in
    level 5 (P = p0^5 = 1e-5) from about a tenth of its states; a sixth would not be needed."""
    c = subset_tail(ln_product, Joint(LN), 10_000, seed=2, p_min=1e-6)
    assert c.n_calls == 60_000 and len(c.thresholds) == 5
    for p in (0.3, 1e-2, 1e-4, 1e-6):
        y = math.exp(_MA + _MB + math.sqrt(_SA + _SB) * norm.isf(p))
        e = c.exceedance(y)
        assert e["ci_low"] <= p <= e["ci_high"], (p, e)
    q = c.quantile(1e-5)
    exact = math.exp(_MA + _MB + math.sqrt(_SA + _SB) * norm.isf(1e-5))
    assert q["ci_low"] <= exact <= q["ci_high"]


@pytest.mark.slow
@pytest.mark.parametrize("case", ["lognormal product", "linear, 100 dimensions", "series, two design points"])
def test_subset_tail_intervals_over_60_seeds(case):
    """The estimator is unbiased to within its O(1/N) bias, its stated CoV is its real scatter, and
    its 95 % interval covers the closed form in about 95 % of seeds (60 seeds; bounds allow for their
    own sampling error). Subset simulation's product of m level estimates is biased by their
    correlation, at most sum_{i<j} delta_i delta_j <= (m - 1) / 2 delta^2 (Au & Beck 2001; the
    inequality by Cauchy-Schwarz), here under 1 % at 1e-2 and a few % at 1e-6."""
    if case == "lognormal product":
        joint, f, sf = Joint(LN), ln_product, ln_product_sf
        levels = [math.exp(_MA + _MB + math.sqrt(_SA + _SB) * norm.isf(p)) for p in (1e-2, 1e-4, 1e-6)]
    elif case == "series, two design points":
        # Y = max(u0, u1): P(Y > y) = 1 - Phi(y)^2, failure at two design points (y, 0) and (0, y)
        joint = Joint({f"u{i}": {"distribution": "normal", "mean": 0.0, "std": 1.0} for i in range(2)})

        def f(x):
            return np.maximum(x["u0"], x["u1"])

        def sf(y):
            return float(-np.expm1(2 * norm.logcdf(y)))
        levels = [norm.isf(p / 2) for p in (1e-2, 1e-4, 1e-6)]
    else:
        joint = Joint({f"u{i}": {"distribution": "normal", "mean": 0.0, "std": 1.0} for i in range(100)})

        def f(x):
            return sum(x[f"u{i}"] for i in range(100)) / 10.0
        sf = norm.sf
        levels = [norm.isf(p) for p in (1e-2, 1e-4, 1e-6)]
    seeds = range(60)
    curves = [subset_tail(f, joint, 5000, seed=s, p_min=1e-6) for s in seeds]
    for y in levels:
        p = sf(y)
        ex = [c.exceedance(y) for c in curves]
        est = np.array([e["probability"] for e in ex])
        cov = np.array([e["cov"] for e in ex])
        cover = np.mean([e["ci_low"] <= p <= e["ci_high"] for e in ex])
        scatter = est.std(ddof=1) / est.mean()
        m = np.mean([e["subset_level"] for e in ex]) + 1     # factors in the product
        bias = (m - 1) / 2 * np.mean(cov) ** 2
        assert abs(est.mean() / p - 1) < 3 * scatter / math.sqrt(60) + bias, (y, est.mean() / p, bias)
        assert 0.7 < np.mean(cov) / scatter < 1.4, (y, np.mean(cov), scatter)
        assert cover >= 0.85, (y, cover)


def product_study_quantile(p):
    """E_B with P(E_B > it) = p in study_product.toml: c gamma U0^3 with c = rho Q0 / (4 tan(phi) g),
    ln E normal with mean ln c + mu_g + 3 mu_u and variance s2_g + 9 s2_u (kJ)."""
    mu_u, s2_u = _log_moments(9.0, 1.35)
    mu_g, s2_g = _log_moments(1.0, 0.3)
    c = 1800.0 * 13.5 / (4 * math.tan(math.radians(11.0)) * 9.81) / 1e3
    return c * math.exp(mu_g + 3 * mu_u + math.sqrt(s2_g + 9 * s2_u) * norm.isf(p))


def test_calibrate_subset_at_1e5_against_the_closed_form(capsys):
    code, out, err = run(["calibrate", str(PRODUCT), "--json", "--method", "subset", "--target", "1e-5"], capsys)
    assert code == 0, err
    doc = json.loads(out)
    exact = product_study_quantile(1e-5)
    assert doc["method"] == "subset" and doc["samples"] <= 10**5
    assert doc["design_value_ci"][0] <= exact <= doc["design_value_ci"][1]
    assert doc["design_energy_kJ"] == doc["design_value"] and 0 < doc["probability_cov"] < 0.2
    assert doc["nominal_energy_kJ"] == pytest.approx(2322.48, abs=0.01)      # A.2, eq. 6.13a


def test_select_subset_agrees_with_monte_carlo(capsys):
    """At a target plain Monte Carlo reaches (0.2), both methods choose the same class and each
    candidate's probability agrees within the two estimates' combined error."""
    code, out, err = run(["select", str(A2), "--json", "--method", "subset", "--target", "0.2", "--samples", "5000"],
                         capsys)
    assert code == 0, err
    sub = json.loads(out)
    code, out, err = run(["select", str(A2), "--json", "--target", "0.2", "--samples", "200000"], capsys)
    mc = json.loads(out)
    assert sub["method"] == "subset" and sub["selected"]["name"] == mc["selected"]["name"]
    for a, b in zip(sub["candidates"], mc["candidates"]):
        assert a["name"] == b["name"]
        if 0 < b["probability"] < 1:
            se = math.hypot(a["cov"] * a["probability"], math.sqrt(b["probability"] * (1 - b["probability"]) / 2e5))
            assert abs(a["probability"] - b["probability"]) < 4.5 * se, (a["name"], a["probability"], b["probability"])


@pytest.mark.slow   # eight subset runs
def test_simulate_subset_reaches_1e6(tmp_path, capsys):
    code, out, err = run(["simulate", str(PRODUCT), "--json", "--method", "subset", "--samples", "2000",
                          "--out", str(tmp_path)], capsys)
    assert code == 0, err
    doc = json.loads(out)
    e = doc["outputs"]["energy_kJ"]
    # 10^-6 is read in level 5 (p0^5 = 1e-5), from about a tenth of its states
    assert e["method"] == "subset" and e["levels"] == 5 and doc["samples"] == sum(
        r["model_runs"] for r in [*doc["outputs"].values(), *doc["mechanisms"].values()])
    assert all(math.isfinite(r["cov"]) for r in e["exceedance"])
    assert (tmp_path / "exceedance.png").exists() and (tmp_path / "exceedance.csv").exists()


@pytest.mark.parametrize("args, field", [
    (["--method", "subset", "--workers", "2"], "--method"),
    (["--method", "mcmc"], "--method"),
])
def test_bad_method_combinations_are_one_line(args, field, capsys):
    code, out, err = run(["calibrate", str(PRODUCT), "--target", "1e-3", *args], capsys)
    assert code == 2 and field in err and len(err.strip().splitlines()) == 1


def test_subset_p0_must_divide_the_level(tmp_path, capsys):
    text = PRODUCT.read_text().replace("[analysis]", "[analysis]\nmethod = \"subset\"\nsubset_p0 = 0.3", 1)
    f = tmp_path / "s.toml"
    f.write_text(text)
    code, out, err = run(["calibrate", str(f), "--target", "1e-3"], capsys)
    assert code == 2 and "analysis.subset_p0" in err and "divides" in err and len(err.strip().splitlines()) == 1


# ------------------------------------------------------------------ FORM's honesty (issue 13)
RS = Joint({"R": {"distribution": "normal", "mean": 200, "std": 20},
            "S": {"distribution": "normal", "mean": 150, "std": 10}})


def test_form_says_when_the_mean_point_fails():
    """g = S - R fails at the mean (150 - 200 < 0): the exact answer is P = Phi(+2.236) = 0.987
    (beta = -2.236, closed form of a linear state in normals); FORM may state it, but must say the
    mean already fails instead of a clean 'converged'."""
    from reliability import form
    f = form(lambda x: x["S"] - x["R"], RS)
    assert f.mean_fails and "already fails" in f.message
    assert f.beta == pytest.approx(-math.sqrt(5.0), abs=1e-6) and f.probability == pytest.approx(norm.cdf(math.sqrt(5)))
    g = form(lambda x: x["R"] - x["S"], RS)
    assert not g.mean_fails and "already fails" not in g.message


def test_form_with_a_flat_start_states_no_beta():
    """g = 4 - max(r, 1), r = |u|, is flat around the mean (its gradient there is exactly 0); the old
    answer was beta = 0, P = 0.5 (the exact P(r > 4) = exp(-8) = 3.4e-4, chi-square with 2 degrees
    of freedom)."""
    from reliability import form
    j = Joint({"a": {"distribution": "normal", "mean": 0, "std": 1},
               "b": {"distribution": "normal", "mean": 0, "std": 1}})
    f = form(lambda x: 4 - np.maximum(np.hypot(x["a"], x["b"]), 1.0), j)
    assert math.isnan(f.beta) and math.isnan(f.probability) and not f.converged
    assert "no gradient at the mean" in f.message


@pytest.mark.parametrize("budget, d", [(10_000, 3), (50_000, 4), (200_000, 6), (2_000_000, 4), (7_777, 2),
                                       (123_456, 8), (1_000_000, 10)])
def test_replicated_sobol_spends_the_budget(budget, d):
    """Issue 13: 10 scrambles of N = 2^m spent as little as 62.5 % of the budget; the plan must
    spend >= 95 % with at least 10 scrambles (N (d + 2) calls each, SALib's design without
    second-order terms), and never more than the budget."""
    from reliability.sensitivity import replicate_plan
    n, r = replicate_plan(budget, d, 10)
    spent = n * r * (d + 2)
    assert r >= 10 and n & (n - 1) == 0 and 0.95 * budget <= spent <= budget, (n, r, spent / budget)


def test_sobol_indices_spend_the_budget_they_are_given():
    from reliability import sobol_indices
    j = Joint({f"x{i}": {"distribution": "uniform", "lower": 0.0, "upper": 1.0} for i in range(3)})
    df = sobol_indices(lambda x: {"y": x["x0"] + 2 * x["x1"] + 0.5 * x["x2"]}, "y", j, 10_000, seed=1, replicates=10,
                       progress=False)
    assert 9_500 <= int(df.n_calls.iloc[0]) <= 10_000 and int(df.replicates.iloc[0]) >= 10
    # additive model: S_i = ST_i = a_i^2 / sum(a^2) (closed form for uniform inputs of equal variance)
    share = np.array([1.0, 4.0, 0.25]) / 5.25
    assert np.allclose(df.S1, share, atol=4 * df.S1_conf.max() + 0.01)


# ------------------------------------------------------------------ importance sampling's check (issue 13)
N2 = Joint({"u1": {"distribution": "normal", "mean": 0, "std": 1},
            "u2": {"distribution": "normal", "mean": 0, "std": 1}})


def _series(x):
    """Two failure regions, u1 > 3 and u1 < -3: P = 2 Phi(-3) = 2.70e-3 (closed form)."""
    return np.minimum(3.0 - x["u1"], 3.0 + x["u1"])


@pytest.mark.slow
def test_importance_sampling_flags_two_design_points_over_50_seeds():
    """At one design point IS finds half the probability, with an interval that excludes the truth in
    most seeds; the check must find both points and say the number cannot be trusted -- every seed."""
    from reliability import importance_sampling
    exact = 2 * norm.sf(3.0)
    covered = 0
    for seed in range(50):
        r = importance_sampling(_series, N2, 2000, seed=seed, check=True)
        assert r.trusted is False and r.design_points_found == 2 and "design points" in r.warning
        covered += r.ci_low <= exact <= r.ci_high
        assert r.probability == pytest.approx(exact / 2, rel=0.25)     # what one point sees
    assert covered / 50 < 0.2


@pytest.mark.slow
@pytest.mark.parametrize("case", ["lognormal product", "linear, 100 dimensions"])
def test_importance_sampling_intervals_over_50_seeds(case):
    """One design point: the check trusts it, the estimate is unbiased, its stated CoV is its scatter,
    and the 95 % interval covers the closed form in about 95 % of seeds."""
    from reliability import design_points, importance_sampling
    if case == "lognormal product":
        joint = Joint(LN)
        y = math.exp(_MA + _MB + math.sqrt(_SA + _SB) * norm.isf(1e-5))

        def g(x):
            return y - ln_product(x)
        p = 1e-5
    else:
        joint = Joint({f"u{i}": {"distribution": "normal", "mean": 0.0, "std": 1.0} for i in range(100)})
        b = norm.isf(1e-6)

        def g(x):
            return b - sum(x[f"u{i}"] for i in range(100)) / 10.0
        p = 1e-6
    found = design_points(g, joint, max_starts=5)
    assert len(found) == 1
    est, covs, cover = [], [], 0
    for seed in range(50):
        r = importance_sampling(g, joint, 2000, seed=seed, form_result=found[0])
        est.append(r.probability)
        covs.append(r.cov)
        cover += r.ci_low <= p <= r.ci_high
    est = np.array(est)
    scatter = est.std(ddof=1) / est.mean()
    assert abs(est.mean() / p - 1) < 3 * scatter / math.sqrt(50)
    assert 0.7 < np.mean(covs) / scatter < 1.4
    assert cover / 50 >= 0.86
    r = importance_sampling(g, joint, 2000, seed=0, check=True) if case == "lognormal product" else None
    assert r is None or (r.trusted is True and r.design_points_found == 1)


def test_importance_sampling_check_one_seed():
    """The fast twin of the 50-seed checks (edit-test loop): the series system is flagged."""
    from reliability import importance_sampling
    r = importance_sampling(_series, N2, 1000, seed=3, check=True)
    assert r.trusted is False and r.design_points_found == 2


# ------------------------------------------------------------------ --method is (issue 13)
def test_calibrate_is_at_1e5_against_the_closed_form(capsys):
    """Inverse FORM is exact on the lognormal product (linear in log space), so its level is the
    closed-form quantile; importance sampling there and the mapping along FORM's slope must keep the
    closed form inside the stated interval."""
    code, out, err = run(["calibrate", str(PRODUCT), "--json", "--method", "is", "--target", "1e-5"], capsys)
    assert code == 0, err
    doc = json.loads(out)
    exact = product_study_quantile(1e-5)
    assert doc["method"] == "is" and doc["trusted"] is True
    assert doc["inverse_form_level"] == pytest.approx(exact, rel=1e-5)
    assert doc["design_value_ci"][0] <= exact <= doc["design_value_ci"][1]


@pytest.mark.slow   # eight candidates, each a multi-start FORM search
def test_select_is_never_acts_on_an_untrusted_estimate(capsys):
    """On the A.2 study the small classes fail at the mean (P > 1/2): importance sampling says it
    cannot be trusted there, and such a candidate never qualifies; where it can (class 7, P = 0.14),
    it agrees with 2 x 10^5 Monte Carlo samples."""
    code, out, err = run(["select", str(A2), "--json", "--method", "is", "--target", "0.2"], capsys)
    assert code == 0, err
    doc = json.loads(out)
    rows = {r["name"]: r for r in doc["candidates"]}
    assert not rows["ETAG 027 class 1"]["trusted"] and "mean point already fails" in rows["ETAG 027 class 1"]["warning"]
    assert all(not r["qualifies"] for r in doc["candidates"] if not r["trusted"])
    code, out, err = run(["select", str(A2), "--json", "--target", "0.2", "--samples", "200000"], capsys)
    mc = {r["name"]: r for r in json.loads(out)["candidates"]}
    r, m = rows["ETAG 027 class 7"], mc["ETAG 027 class 7"]
    assert r["trusted"] and abs(r["probability"] - m["probability"]) < 4 * math.hypot(
        r["cov"] * r["probability"], math.sqrt(m["probability"] * (1 - m["probability"]) / 2e5))
    assert doc["selected"]["name"] == json.loads(out)["selected"]["name"]
    # judged on the one-sided bound of issue 13: P exp(1.645 sigma), sigma^2 = ln(1 + CoV^2)
    sigma = math.sqrt(math.log1p(r["cov"] ** 2))
    assert r["upper_bound_95"] == pytest.approx(r["probability"] * math.exp(1.6448536269514722 * sigma), rel=1e-9)


def test_simulate_refuses_is_in_one_line(capsys):
    code, out, err = run(["simulate", str(PRODUCT), "--method", "is"], capsys)
    assert code == 2 and "subset" in err and len(err.strip().splitlines()) == 1


@pytest.mark.slow
def test_subset_on_undefined_samples_is_one_line(capsys):
    """A dynamic study whose slow samples are still under way at model.duration
    (tests/data/knife_edge_dynamic.toml): subset simulation cannot place a NaN inside or outside a
    subset, so it refuses in one line naming the output, the input point and the way out (the
    message's own construction once raised an IndexError here)."""
    code, out, err = run(["simulate", str(ROOT / "tests" / "data" / "knife_edge_dynamic.toml"), "--method", "subset",
                          "--samples", "1000"], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert "subset simulation of" in err and "nan at {'velocity'" in err
    assert "--method sampling" in err
