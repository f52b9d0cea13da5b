"""The result family (issue 11): every computation hands back a frozen result with ``status``,
``message``, ``success``, ``to_dict()`` (JSON's types) and ``to_frame()``; FORM, importance
sampling and subset simulation give one probability type.

References: the closed form of a linear limit state of normals, g = R - S (beta = (mu_R - mu_S) /
sqrt(sigma_R^2 + sigma_S^2), FORM exact); the lognormal bound P exp(z sigma), sigma^2 = ln(1 +
CoV^2) of issue 13 with z from scipy.stats; the report's Table A2 event for the physics results.
"""

import dataclasses
import json
import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from flexbarrier import pileup_lo2000
from flexbarrier.cli import dumps
from flexbarrier.physics._common import MechanismResult
from flexbarrier.physics.interaction import BarrierCurve, InteractionResult, interaction_batch, interaction_ivp
from flexbarrier.physics.timemarch import MarchResult, march
from reliability import (
    FORMResult,
    ISResult,
    Joint,
    MCResult,
    ProbabilityEstimate,
    Result,
    SobolResult,
    SubsetCurve,
    SubsetResult,
    form,
    importance_sampling,
    monte_carlo,
    sobol,
    sobol_indices,
    subset_simulation,
    subset_tail,
)

RS = Joint({"R": {"distribution": "normal", "mean": 10.0, "std": 1.0},
            "S": {"distribution": "normal", "mean": 5.0, "std": 1.0}})
BETA_RS = 5.0 / math.sqrt(2.0)   # closed form of g = R - S


def g_rs(x):
    return x["R"] - x["S"]


def json_round_trip(result):
    """to_dict() through the CLI's writer (non-finite floats as null, no NaN in the file)."""
    return json.loads(dumps(result.to_dict()))


# Table A2 of GEO Report No. 309 (pile-up inputs)
A2 = dict(volume=300.0, density=1800.0, velocity=9.0, discharge=13.5, basal_friction_angle=11.0)


@pytest.mark.parametrize("cls", [MechanismResult, MarchResult, InteractionResult, MCResult, FORMResult, ISResult,
                                 SubsetResult, SubsetCurve, SobolResult])
def test_every_result_is_of_the_family(cls):
    assert issubclass(cls, Result)
    for name in ("status", "message", "success", "to_dict", "to_frame"):
        assert hasattr(cls, name) or name in {f.name for f in dataclasses.fields(cls)}, name


@pytest.mark.parametrize("cls", [FORMResult, ISResult, SubsetResult])
def test_one_probability_type(cls):
    assert issubclass(cls, ProbabilityEstimate)
    names = {f.name for f in dataclasses.fields(cls)}
    assert {"probability", "cov", "ci_low", "ci_high", "n_calls", "seed", "status", "message"} <= names


def test_form_on_a_linear_limit_state_is_exact_and_states_no_sampling_interval():
    r = form(g_rs, RS)
    assert r.status == "converged" and r.success
    assert r.beta == pytest.approx(BETA_RS, rel=1e-9)
    assert r.probability == pytest.approx(stats.norm.sf(BETA_RS), rel=1e-7)
    assert math.isnan(r.cov) and math.isnan(r.upper_bound)      # FORM has no sampling error to state
    d = json_round_trip(r)
    assert d["status"] == "converged" and d["success"] is True and d["cov"] is None
    assert "design_point_u" not in d and set(d["design_point"]) == {"R", "S"}


def test_form_that_cannot_answer_is_no_success():
    fails = form(lambda x: x["S"] - x["R"], RS)          # the mean point already fails
    assert fails.status == "mean fails" and not fails.success and fails.beta < 0
    flat = form(lambda x: np.ones_like(x["R"]), RS)     # no gradient at the mean point
    assert flat.status == "no gradient" and not flat.success and math.isnan(flat.probability)


def test_importance_sampling_bound_is_the_lognormal_one():
    r = importance_sampling(g_rs, RS, 20_000, seed=3)
    assert r.status == "complete" and r.success
    sigma = math.sqrt(math.log(1 + r.cov ** 2))
    assert r.upper_bound == pytest.approx(r.probability * math.exp(stats.norm.ppf(0.95) * sigma), rel=1e-12)
    assert json_round_trip(r)["upper_bound"] == pytest.approx(r.upper_bound, rel=1e-12)
    # the estimate holds the closed form within its stated interval (seed 3)
    assert r.ci_low <= stats.norm.sf(BETA_RS) <= r.ci_high


def test_importance_sampling_without_a_failure_claims_no_bound():
    # centred at the mean, far from the failure region (beta = 10 / sqrt(2) = 7.1: P ~ 1e-12)
    r = importance_sampling(lambda x: g_rs(x) + 5.0, RS, 1_000, seed=1, center=np.zeros(2))
    assert r.status == "no failure" and not r.success
    assert r.probability == 0 and r.upper_bound == math.inf


def test_subset_simulation_is_a_probability_estimate():
    r = subset_simulation(g_rs, RS, 2_000, seed=4)
    assert r.status == "complete" and r.success and r.ci_low < r.probability < r.ci_high
    assert json_round_trip(r)["levels"][-1] == 0.0


def test_subset_curve_reads_one_estimate_and_a_frame():
    c = subset_tail(lambda x: x["S"] - x["R"], RS, 2_000, seed=5, p_min=1e-4)
    e = c.estimate(0.0)
    assert isinstance(e, ProbabilityEstimate) and e.n_calls == c.n_calls
    assert e.probability == c.exceedance(0.0)["probability"]
    assert e.upper_bound == pytest.approx(c.exceedance(0.0)["upper_bound"], rel=1e-12)
    d = json_round_trip(c)
    assert "values" not in d and d["status"] == "complete" and d["n_calls"] == c.n_calls
    f = c.to_frame()
    assert isinstance(f, pd.DataFrame) and (f["probability"] > 0).all() and f["probability"].is_monotonic_decreasing


def test_mechanism_result_is_still_a_tuple_and_says_which_samples_are_undefined():
    r = pileup_lo2000(A2["volume"], A2["density"], np.array([9.0, np.nan, 6.0]), A2["discharge"],
                      A2["basal_friction_angle"])
    energy, duration, height, limit = r                      # unpacks as before
    assert energy is r.energy and height is None
    assert list(r.status) == ["complete", "undefined", "complete"] and not r.success
    assert "1 undefined" in r.message
    frame = r.to_frame()
    assert len(frame) == 3 and list(frame["status"]) == list(r.status)
    d = json_round_trip(r)
    assert d["energy"][1] is None and d["success"] is False and len(d["limited_by"]) == 3
    one = pileup_lo2000(**A2)
    assert one.status == "complete" and one.success


def test_march_result_frame_is_its_table():
    r = march(dict(A2, depth=0.5, deposit_angle=11.0, path_angle=0.0), "pile-up-lo2000", dt=0.2, t_max=7.0,
              scheme="report")
    f = r.to_frame()
    assert len(f) == r.time.size and f["time_s"].iloc[-1] == pytest.approx(7.0)
    d = json_round_trip(r)
    assert "columns" not in d and d["success"] == r.success


def test_interaction_batch_states_each_sample():
    curve = BarrierCurve.from_rating("brake", 2000, 5.0)
    x = dict(A2, depth=0.5, width=3.0, path_angle=0.0, pressure_coefficient=1.0, velocity=np.array([6.0, 9.0]))
    b = interaction_batch(x, curve, barrier_mass=2000.0, damping=2e4, t_max=40.0)
    assert len(b.sample_status) == 2 and set(b.sample_status) <= set(InteractionResult.SUCCESS)
    assert b.success
    d = json_round_trip(b)
    assert "history" not in d and d["sample_status"] == list(b.sample_status)
    assert len(b.to_frame()) == 2
    one = interaction_ivp({k: (v[1] if np.ndim(v) else v) for k, v in x.items()}, curve, barrier_mass=2000.0,
                          damping=2e4, t_max=0.5)
    assert one.status == "t_max reached" and not one.success


def test_monte_carlo_estimate_is_its_exceedance_row():
    res = monte_carlo(lambda x: {"y": x["S"] - x["R"]}, RS, 50_000, seed=2, levels={"y": [-2.0]})
    e = res.estimate("y", -2.0)
    row = res.exceedance_rows("y")[0]
    assert (e.probability, e.ci_low, e.ci_high, e.n_calls) == (row["probability"], row["ci_low"], row["ci_high"],
                                                                res.samples)
    assert res.status == "complete" and res.success
    assert len(res.to_frame()) == 1 and json_round_trip(res)["outputs"]["y"]["exceedance"][0]["level"] == -2.0
    with pytest.raises(ValueError, match="not one of the levels"):
        res.estimate("y", 1.0)


def test_monte_carlo_estimate_carries_its_own_bound_at_zero_hits():
    """Issue 25: the JSON row of a zero-hit level said 1 - 0.05^(1/N) where estimate().upper_bound
    said inf (the lognormal bound of P = 0 with an infinite CoV). The estimate now carries the
    bound its estimator computed: the exact one-sided Clopper-Pearson bound of 0 hits in N."""
    n = 20_000
    res = monte_carlo(lambda x: {"y": x["S"] - x["R"]}, RS, n, seed=2, levels={"y": [1e9, -2.0]})
    zero = res.estimate("y", 1e9)
    assert zero.probability == 0.0 and zero.upper_bound == pytest.approx(1 - 0.05 ** (1 / n), rel=1e-12)
    rows = {r["level"]: r for r in res.exceedance_rows("y")}
    assert zero.upper_bound == rows[1e9]["upper_bound"]
    hits = res.estimate("y", -2.0)
    k = rows[-2.0]["exceedances"]
    # with hits: the one-sided Clopper-Pearson bound at 95 %, the upper end of the 90 % two-sided interval
    assert hits.upper_bound == pytest.approx(stats.beta.ppf(0.95, k + 1, n - k), rel=1e-9)
    assert zero.to_dict()["upper_bound"] == zero.upper_bound and "bound" not in zero.to_dict()


def test_sobol_result_frame_is_the_indices_table():
    kw = dict(seed=7, replicates=4)
    res = sobol(lambda x: {"y": x["R"] + 2 * x["S"]}, "y", RS, 4 * 4 * 2**8, **kw)
    pd.testing.assert_frame_equal(res.to_frame(), sobol_indices(lambda x: {"y": x["R"] + 2 * x["S"]}, "y", RS,
                                                                4 * 4 * 2**8, **kw))
    # closed form of a linear model of independent inputs: S_i = a_i^2 var_i / sum (0.2 and 0.8)
    assert res.ST == pytest.approx([0.2, 0.8], abs=0.05)
    assert res.status == "complete" and "S" in res.message.split(";")[0]
    d = json_round_trip(res)
    assert d["inputs"] == ["R", "S"] and len(d["S1"]) == 2


def test_reliability_index_is_scipys_inverse_normal():
    from scipy import special

    from reliability.results import reliability_index
    ps = np.concatenate([np.logspace(-300, -1, 300), np.linspace(0.01, 0.99, 99)])
    ours = np.array([reliability_index(p) for p in ps])
    np.testing.assert_allclose(ours, -special.ndtri(ps), rtol=1e-14, atol=1e-15)
    assert reliability_index(0.0) == math.inf and reliability_index(1.0) == -math.inf
    assert math.isnan(reliability_index(math.nan))
