"""Subset simulation's chains and its stated error (issue 13): each kernel leaves the conditional law
invariant, the genealogical CoV is the right sum on hand-made curves, and on the A.2 study at the
closed forms it matches the real scatter over 100 seeds and its intervals cover the 10^9-sample Monte
Carlo reference of studies/rare_events.

References: a linear limit state s = a.u in standard normals, conditioned on s >= t, has s truncated
normal beyond t (mean phi(t)/Q(t), variance 1 + t m - m^2 with m that mean) and the part of u
orthogonal to a standard normal; plain Monte Carlo's CoV is sqrt((1 - p) / (n p)).
"""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import beta, truncnorm

from flexbarrier import Study
from reliability import Joint, subset_tail
from reliability.rare import SubsetCurve, _chains

ROOT = Path(__file__).resolve().parents[2]
A2 = ROOT / "studies" / "a2_probabilistic" / "a2_study.toml"
MC_REF = ROOT / "tests" / "data" / "a2_mc_1e9.csv"      # 10^9 samples, by studies/rare_events


@pytest.mark.parametrize("kernel", ["pCN", "axes"])
def test_each_kernel_keeps_the_conditional_law(kernel):
    """20,000 chains started from exact draws of u | a.u >= t (t = 3.5, a tilted design direction in
    4 dimensions) are still distributed so after 10 steps: the mean and variance of s = a.u are the
    truncated normal's, the orthogonal part's covariance is the identity (each within 5 standard
    errors). A kernel that forgot the standard normal (a plain random walk) would drift outwards."""
    rng = np.random.default_rng(7)
    a = np.array([0.97, -0.14, -0.2, 0.0])
    a /= np.linalg.norm(a)
    t, n = 3.5, 20_000
    s0 = truncnorm.rvs(t, np.inf, size=n, random_state=rng)
    w = rng.standard_normal((n, 4))
    u0 = s0[:, None] * a + (w - np.outer(w @ a, a))
    axes_chain = np.full(n, kernel == "axes")
    cu, cy, rate = _chains(lambda u: u @ a, u0, u0 @ a, t, 10, rng, axes_chain, lam=1.0)
    u, s = cu[:, -1], cy[:, -1]
    assert np.all(s >= t) and np.allclose(s, u @ a)
    m, v = truncnorm.stats(t, np.inf, moments="mv")
    sd_v = math.sqrt(float(np.mean((s - s.mean()) ** 4)) - s.var() ** 2)
    assert abs(s.mean() - m) < 5 * math.sqrt(v / n), (s.mean(), m)
    assert abs(s.var() - v) < 5 * sd_v / math.sqrt(n), (s.var(), v)
    orth = u - np.outer(s, a)
    basis = np.linalg.svd(np.eye(4) - np.outer(a, a))[0][:, :3]     # an orthonormal basis across a
    c = np.cov(orth @ basis, rowvar=False)
    assert np.all(np.abs(c - np.eye(3)) < 5 * math.sqrt(2 / n)), c
    assert (kernel == "axes") == math.isfinite(rate)
    # and the chains moved: most states differ from their start
    assert np.mean(np.any(cu[:, -1] != u0, axis=1)) > 0.5


def test_genealogical_cov_at_level_0_is_plain_monte_carlo():
    """Read in level 0 (independent samples) the CoV is the binomial one, exactly."""
    c = subset_tail(lambda x: x["a"], Joint({"a": {"distribution": "normal", "mean": 0.0, "std": 1.0}}), 10_000,
                    seed=3, p_min=0.2)
    assert len(c.thresholds) == 0
    e = c.exceedance(0.5)
    p = e["probability"]
    assert e["cov"] == pytest.approx(math.sqrt((1 - p) / (10_000 * p)), rel=1e-12)


def _hand_curve():
    """n = 4, p0 = 0.5: level 0 = (4, 3, 2, 1), threshold 3 (share 1/2, roots 0 and 1 seed the chains);
    level 1: root 0's chain (5, 5), root 1's (3.5, 6)."""
    return SubsetCurve(thresholds=(3.0,), shares=(0.5,), values=(np.array([[4.0], [3.0], [2.0], [1.0]]),
                                                                  np.array([[5.0, 5.0], [3.5, 6.0]])),
                       gammas=(0.0,), n=4, n_calls=8, seed=0, p0=0.5,
                       ancestors=(np.arange(4).reshape(4, 1), np.array([[0, 0], [1, 1]])))


def test_genealogical_cov_on_a_hand_made_curve():
    """P(Y > 4.5) = 1/2 x 3/4. Per level-0 root e, Z_e = sum over levels of
    sum_{states of e} (1[hit] - share) / (n share): level 0 gives (1/2, 1/2, -1/2, -1/2) / 2 =
    (1/4, 1/4, -1/4, -1/4); level 1 (hits 1, 1, 0, 1; share 3/4) gives root 0: (1/4 + 1/4) / 3 = 1/6,
    root 1: (-3/4 + 1/4) / 3 = -1/6. Z = (5/12, 1/12, -1/4, -1/4), CoV^2 = sum Z^2 = 11/36."""
    e = _hand_curve().exceedance(4.5)
    assert e["probability"] == pytest.approx(0.375, rel=1e-15)
    assert e["cov"] ** 2 == pytest.approx(11 / 36, rel=1e-12)


def test_without_ancestors_the_cov_is_au_and_beck():
    """A curve built without its genealogy states Au & Beck's CoV: here level 0 (1 - 1/2)/(4 x 1/2)
    plus level 1's (1 - 3/4)/(4 x 3/4) x (1 + gamma) with gamma from the two chains of (1, 1), (0, 1):
    r_1 = mean(1x1, 0x1) - (3/4)^2 = -1/16, gamma = 2 (1 - 1/2) r_1 / (3/16) = -1/3, floored at 0."""
    e = dataclasses.replace(_hand_curve(), ancestors=()).exceedance(4.5)
    assert e["cov"] ** 2 == pytest.approx(0.25 + 1 / 12, rel=1e-12)


def test_axes_kernel_needs_ten_seeds_per_dimension():
    """100 inputs and 500 seeds a level: pCN alone (no covariance of 100 x 100 from 500 points)."""
    joint = Joint({f"u{i}": {"distribution": "normal", "mean": 0.0, "std": 1.0} for i in range(100)})
    c = subset_tail(lambda x: sum(x[f"u{i}"] for i in range(100)) / 10.0, joint, 5000, seed=1, p_min=1e-3)
    assert c.kernels and set(c.kernels) == {0.0}
    c4 = subset_tail(lambda x: x["u0"] + x["u1"], Joint({f"u{i}": {"distribution": "normal", "mean": 0.0,
                                                                     "std": 1.0} for i in range(4)}),
                     5000, seed=1, p_min=1e-3)
    assert c4.kernels[0] == 0.5 and set(c4.kernels[1:]) <= {0.2, 0.8}


@pytest.mark.slow   # 100 subset runs of the A.2 study, ~10 s
def test_a2_stated_cov_is_the_scatter_and_intervals_cover_monte_carlo():
    """The A.2 study at the closed forms, P(E_B > 68,602 kJ) = 7.88e-7 by 10^9 Monte Carlo samples
    (788 exceedances, tests/data/a2_mc_1e9.csv from studies/rare_events; Clopper-Pearson 95 % interval
    +/- 7 %), estimated by 100 subset runs of
    10^4 a level (60,000 model runs each). The mean stated CoV is within 20 % of the scatter over the
    seeds (the scatter's own error at 100 seeds is about 7 %), the 95 % intervals cover the reference in
    at least 88 % of the seeds, and Au & Beck's CoV (no genealogy) states less than the genealogical
    one: it leaves out the correlation between levels."""
    mc = pd.read_csv(MC_REF, comment="#")
    ref = mc[mc.level_kJ.round() == 68602].iloc[0]
    p_ref = ref.exceedances / ref.samples
    p_high = beta.ppf(0.975, ref.exceedances + 1, ref.samples - ref.exceedances)
    study = Study.from_toml(A2)
    model = study.model()
    curves = [subset_tail(lambda x: np.asarray(model(x)["energy_kJ"], dtype=float), study.joint, 10_000, seed=s,
                          p_min=1e-6) for s in range(100)]
    e = [c.exceedance(ref.level_kJ) for c in curves]
    est = np.array([x["probability"] for x in e])
    cov = np.array([x["cov"] for x in e])
    scatter = est.std(ddof=1) / est.mean()
    assert abs(est.mean() / p_ref - 1) < 3 * scatter / 10 + (p_high / p_ref - 1)
    assert 0.8 < cov.mean() / scatter < 1.25, (cov.mean(), scatter)
    cover = np.mean([x["ci_low"] <= p_ref <= x["ci_high"] for x in e])
    assert cover >= 0.88, cover
    au_beck = np.mean([dataclasses.replace(c, ancestors=()).exceedance(ref.level_kJ)["cov"] for c in curves])
    assert au_beck < cov.mean()
    assert all(c.n_calls == 60_000 for c in curves)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10**6), p0=st.sampled_from([0.1, 0.2, 0.25, 0.5]), d=st.integers(1, 5),
       p_min=st.sampled_from([1e-2, 1e-4, 1e-6]))
def test_subset_tail_bookkeeping(seed, p0, d, p_min):
    """For any seed, level share, dimension and depth: one model run per state (n per level), the
    thresholds rise, every share is at least p0, the deepest level answers p_min from at least
    n p0 / 2 states, every state's ancestor is a level-0 index whose level-0 value it descends from
    (a state of level k lies above the thresholds of levels 1 .. k, so its ancestor above the first),
    and P(Y > y) falls with y with a finite CoV wherever it is positive."""
    joint = Joint({f"u{i}": {"distribution": "normal", "mean": 0.0, "std": 1.0} for i in range(d)})
    w = np.arange(1.0, d + 1)

    def f(x):
        return sum(w[i] * x[f"u{i}"] for i in range(d))
    n = 2000
    c = subset_tail(f, joint, n, seed=seed, p0=p0, p_min=p_min)
    k = len(c.thresholds)
    assert c.n_calls == n * (1 + k) and len(c.values) == len(c.ancestors) == k + 1 == len(c.kernels) + 1
    assert all(b2 > b1 for b1, b2 in zip(c.thresholds, c.thresholds[1:]))
    assert all(s >= p0 for s in c.shares)
    assert p_min >= float(np.prod(c.shares)) * p0 / 2
    level0 = c.values[0].ravel()
    for j in range(1, k + 1):
        a = c.ancestors[j].ravel()
        assert c.ancestors[j].shape == c.values[j].shape and np.all((0 <= a) & (a < n))
        assert np.all(level0[a] >= c.thresholds[0]) and np.all(c.values[j] >= c.thresholds[j - 1])
    ys = np.quantile(np.concatenate([v.ravel() for v in c.values]), np.linspace(0, 1, 15))
    ex = [c.exceedance(y) for y in ys]
    probs = [e["probability"] for e in ex]
    assert all(p2 <= p1 * (1 + 1e-12) for p1, p2 in zip(probs, probs[1:]))
    assert all(math.isfinite(e["cov"]) for e in ex if e["probability"] > 0)
