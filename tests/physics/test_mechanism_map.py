"""The mechanism map (issue 15): the DEM's diagnosis, fitted into p(pile-up | phi, Fr, theta),
and ``[model] mechanism_rule = "diagnosed"`` in assess and simulate.

References: the logistic function and the blend E = p E_pile-up + (1 - p) E_run-up (closed forms,
written out here independently of the module); the committed sweep
(studies/geo309_section4/results/mechanism_map.csv, the DEM's own diagnoses) for the fit; the
report's Figure 4.2 (the viscous material piles up, the frictional one runs up) for its sense.
"""

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from flexbarrier.assessment import assessment, assessment_record
from flexbarrier.errors import SceneError
from flexbarrier.io import load_mechanism_map
from flexbarrier.physics.diagnosis import MechanismMap, diagnosed_energy, froude_number
from flexbarrier.scene import Scene

ROOT = Path(__file__).resolve().parents[2]
SWEEP = ROOT / "studies" / "geo309_section4" / "results" / "mechanism_map.csv"
MAP = json.loads((ROOT / "flexbarrier" / "data" / "mechanism_map.json").read_text())


def _logistic(z):
    return 1.0 / (1.0 + math.exp(-z))


def test_the_probability_is_the_logistic_of_the_committed_coefficients():
    m = load_mechanism_map()
    b0, (b1, b2, b3) = MAP["intercept"], MAP["coef"]
    phi, h, theta = 6.0, 0.5, 30.0
    u = float(np.mean(MAP["region"]["froude_number"])) * math.sqrt(9.81 * h)     # inside the region
    fr = u / math.sqrt(9.81 * h)
    assert float(froude_number(u, h)) == pytest.approx(fr, rel=1e-15)
    assert float(m.probability(phi, u, h, theta)) == pytest.approx(_logistic(b0 + b1 * phi + b2 * fr + b3 * theta),
                                                                   rel=1e-12)


def test_the_map_says_what_the_report_says_low_friction_piles_up_friction_runs_up():
    """Figure 4.2's two materials, on the report's 30 deg channel at a front of Fr ~ 1.2 (as the
    DEM measures for them): 0.1 deg piles up, 14 deg runs up."""
    m = load_mechanism_map()
    fr_mid = float(np.mean(MAP["region"]["froude_number"]))
    h = 1.0
    u = fr_mid * math.sqrt(9.81 * h)
    assert float(m.probability(0.1, u, h, 30.0)) > 0.5
    assert float(m.probability(14.0, u, h, 30.0)) < 0.5


def test_the_fit_reproduces_the_sweep_it_was_fitted_on():
    """The committed classifier against the committed DEM runs: the misclassified count it states
    is what it gives, and it is a minority."""
    df = pd.read_csv(SWEEP).dropna(subset=["froude_number", "diagnosed_mechanism"])
    m = load_mechanism_map()
    p = m.probability(df.friction_angle, df.front_velocity_m_s, df.front_depth_m, df.slope)
    # each run lies in the region it defines (its Froude range is the runs' own)
    assert np.isfinite(p).all()
    wrong = int(((p >= 0.5) != (df.diagnosed_mechanism == "pile-up")).sum())
    assert wrong == MAP["misclassified_at_0.5"]
    assert wrong <= 0.2 * len(df)
    assert MAP["runs"] == len(df)


def test_outside_the_region_there_is_no_probability():
    m = load_mechanism_map()
    r = MAP["region"]
    u, h = 5.0, 1.0
    assert np.isnan(m.probability(r["friction_angle_deg"][1] + 1.0, u, h, 39.0))      # phi beyond
    assert np.isnan(m.probability(5.0, u, h, 10.0))                                     # flatter path
    assert np.isnan(m.probability(5.0, 100.0 * u, h, 30.0))                             # Fr beyond
    assert np.isnan(m.probability(5.0, u, 0.0, 30.0))                                   # no depth: no Fr
    assert np.isnan(m.probability(np.nan, u, h, 30.0))
    lo, hi = m.band(5.0, 100.0 * u, h, 30.0)
    assert np.isnan(lo) and np.isnan(hi)


def test_the_band_brackets_the_fit_and_comes_from_the_bootstrap():
    m = load_mechanism_map()
    u = float(np.mean(MAP["region"]["froude_number"])) * math.sqrt(9.81)
    phis = np.array([0.5, 4.0, 8.0, 12.0, 20.0])
    lo, hi = m.band(phis, u, 1.0, 32.0)
    p = m.probability(phis, u, 1.0, 32.0)
    assert (lo <= hi).all() and (lo >= 0).all() and (hi <= 1).all()
    boot = np.asarray(MAP["bootstrap"])
    fr = u / math.sqrt(9.81)
    ps = 1 / (1 + np.exp(-(boot[:, :1] + boot[:, 1:2] * phis + boot[:, 2:3] * fr + boot[:, 3:4] * 32.0)))
    np.testing.assert_allclose(lo, np.quantile(ps, 0.05, axis=0), rtol=1e-12)
    np.testing.assert_allclose(hi, np.quantile(ps, 0.95, axis=0), rtol=1e-12)
    assert np.mean((lo <= p + 1e-9) & (p <= hi + 1e-9)) >= 0.8    # the fit lies in its own band (mostly)


def test_the_logistic_does_not_overflow_at_the_extremes():
    m = MechanismMap(0.0, (-1e3, 0.0, 0.0), {"friction_angle_deg": [-1e9, 1e9], "path_angle_deg": [-1e9, 1e9],
                                             "froude_number": [0.0, 1e9]})
    with np.errstate(all="raise"):
        p = m.probability(np.array([-1e6, 1e6]), 1.0, 1.0, 0.0)
    assert p.tolist() == [1.0, 0.0]


def test_the_blend_is_the_weighted_mean_and_the_maximum_outside():
    p = np.array([0.0, 0.3, 1.0, np.nan])
    e = diagnosed_energy(p, 1000.0, 400.0, np.array([1000.0, 1000.0, 1000.0, 1234.0]))
    np.testing.assert_allclose(e, [400.0, 0.3 * 1000 + 0.7 * 400, 1000.0, 1234.0], rtol=1e-15)
    assert np.isnan(diagnosed_energy(0.5, np.nan, 1.0, 1.0))     # a NaN energy stays NaN


# --------------------------------------------------------------------------- scenes and jobs
SLOPE_SCENE = dict(debris=dict(volume=300.0, density=1800.0, velocity=5.0, depth=0.5, width=2.0),
                   site=dict(basal_friction_angle=6.0, path_angle=30.0), barrier=dict(height=4.0, width=2.0),
                   model=dict(mechanisms=["pile-up-lo2000", "pile-up-hubl2009", "run-up"],
                              mechanism_rule="diagnosed"))


def test_assess_reports_the_diagnosed_energy_beside_the_maximum():
    s = Scene.from_dict(SLOPE_SCENE)
    a = assessment(s)
    rec = assessment_record(a)["mechanism_rule"]
    e = {r["mechanism"]: r["energy_kJ"] for r in a.rows}
    p = float(load_mechanism_map().probability(6.0, 5.0, 0.5, 30.0))
    assert not math.isnan(p)
    assert rec["pileup_probability"] == pytest.approx(p, rel=1e-12)
    pile = max(e["pile-up-lo2000"], e["pile-up-hubl2009"])
    assert rec["energy_diagnosed_kJ"] == pytest.approx(p * pile + (1 - p) * e["run-up"], rel=1e-12)
    assert rec["energy_maximum_kJ"] == max(e.values())
    lo, hi = rec["pileup_probability_band_90"]
    assert lo <= hi
    # the governing row is still the report's maximum: the diagnosis is beside it, not instead
    assert [r["mechanism"] for r in a.rows if r["governing"]] == [max(e, key=e.get)]


def test_assess_outside_the_map_says_so_and_uses_the_maximum():
    d = json.loads(json.dumps(SLOPE_SCENE))
    d["site"]["path_angle"] = 0.0     # Appendix A.2's flat approach: the DEM's debris would not run
    rec = assessment_record(assessment(Scene.from_dict(d)))["mechanism_rule"]
    assert rec["pileup_probability"] is None and rec["pileup_probability_band_90"] is None
    assert rec["energy_diagnosed_kJ"] == rec["energy_maximum_kJ"]
    assert "outside the mechanism map" in rec["message"]


def test_the_rule_defaults_to_the_reports_maximum_and_nothing_is_added():
    d = json.loads(json.dumps(SLOPE_SCENE))
    del d["model"]["mechanism_rule"]
    s = Scene.from_dict(d)
    assert s.mechanism_rule == "maximum"
    assert "mechanism_rule" not in assessment_record(assessment(s))


@pytest.mark.parametrize("model, message", [
    ({"mechanism_rule": "vote"}, "model.mechanism_rule: must be 'maximum' or 'diagnosed', got 'vote'"),
    ({"mechanism_rule": "diagnosed", "mechanisms": ["pile-up-lo2000", "lumped-mass"]},
     "model.mechanism_rule: 'diagnosed' weighs pile-up against run-up"),
    ({"mechanism_rule": "diagnosed", "mechanisms": ["run-up", "lumped-mass"]},
     "model.mechanism_rule: 'diagnosed' weighs pile-up against run-up"),
])
def test_bad_rules_are_refused_in_one_line(model, message):
    d = json.loads(json.dumps(SLOPE_SCENE))
    d["model"].update(model)
    with pytest.raises(SceneError) as e:
        Scene.from_dict(d)
    assert str(e.value).startswith(message)


def test_the_study_model_draws_each_events_mechanism():
    """issue 26: a diagnosed study samples one more input, mechanism_draw ~ U(0, 1), drawn last (the other
    inputs' samples are those of the study without it); energy_mixture_kJ is the pile-up energy where the
    draw is below p, the run-up energy otherwise, the maximum outside the map; the deprecated blend stays."""
    from flexbarrier.study import MECHANISM_DRAW, Study
    # phi above 20 deg lies outside the map on a 30 deg path (theta - phi >= 10 deg): both kinds of sample
    base = dict(SLOPE_SCENE, analysis=dict(samples=2000, seed=7),
                uncertain={"basal_friction_angle": {"distribution": "uniform", "lower": 1.0, "upper": 25.0},
                           "velocity": {"distribution": "uniform", "lower": 3.0, "upper": 7.0}})
    study = Study.from_dict(base)
    plain = json.loads(json.dumps(base))
    del plain["model"]["mechanism_rule"]
    ref = Study.from_dict(plain)
    assert study.joint.dimension == ref.joint.dimension + 1 and study.joint.uncertain[-1] == MECHANISM_DRAW
    x = study.joint.draw(np.random.default_rng(3), 500)
    x0 = ref.joint.draw(np.random.default_rng(3), 500)
    for k in ref.joint.uncertain:                                          # the same samples of the others
        np.testing.assert_array_equal(x[k], x0[k])
    y, y0 = study.model()(x), ref.model()(x0)
    np.testing.assert_array_equal(y["energy_kJ"], y0["energy_kJ"])     # the maximum is untouched
    m = load_mechanism_map()
    p = m.probability(x["basal_friction_angle"], x["velocity"], 0.5, 30.0)
    assert np.isfinite(p).any() and np.isnan(p).any()
    np.testing.assert_allclose(y["pileup_probability"], p, rtol=1e-12)
    pile = np.maximum(y["energy_kJ:pile-up-lo2000"], y["energy_kJ:pile-up-hubl2009"])
    want = np.where(np.isnan(p), y["energy_kJ"], np.where(x[MECHANISM_DRAW] < p, pile, y["energy_kJ:run-up"]))
    np.testing.assert_array_equal(y["energy_mixture_kJ"], want)
    blend = np.where(np.isnan(p), y["energy_kJ"], p * pile + (1 - p) * y["energy_kJ:run-up"])
    np.testing.assert_allclose(y["energy_diagnosed_kJ"], blend, rtol=1e-12)
    np.testing.assert_array_equal(y["outside_mechanism_map"], np.isnan(p).astype(float))


def test_simulate_carries_the_diagnosed_curve_and_counts_samples_outside(tmp_path):
    from flexbarrier.jobs import simulate
    from flexbarrier.study import Study
    d = dict(SLOPE_SCENE, analysis=dict(samples=4096, seed=7),
             uncertain={"basal_friction_angle": {"distribution": "uniform", "lower": 1.0, "upper": 30.0},
                        "velocity": {"distribution": "uniform", "lower": 4.0, "upper": 8.0}})
    doc = simulate(Study.from_dict(d), out=tmp_path)
    rec = doc["mechanism_rule"]
    assert rec["rule"] == "diagnosed"
    # outside: phi within 10 deg of the 30 deg path (phi > 20 of U(1, 30): 10/29), or a Froude
    # number U/sqrt(g 0.5) of U ~ U(4, 8) beyond the map's range; within a binomial error of 4096 draws
    lo, hi = (f * math.sqrt(9.81 * 0.5) for f in MAP["region"]["froude_number"])
    p_u = max(0.0, min(hi, 8.0) - max(lo, 4.0)) / 4.0
    share = 1.0 - (19.0 / 29.0) * p_u
    assert rec["share_outside_map"] == pytest.approx(share, abs=4 * math.sqrt(share * (1 - share) / 4096))
    assert rec["samples_outside_map"] > 0 and "outside the region" in rec["message"]
    e_diag = rec["energy_diagnosed_kJ"]["quantiles"]["0.99"]
    assert e_diag <= doc["outputs"]["energy_kJ"]["quantiles"]["0.99"] * (1 + 1e-9)
    table = pd.read_csv(tmp_path / "exceedance.csv")
    assert "energy_diagnosed_kJ" in set(table.output)


def test_simulate_with_the_diagnosed_rule_and_a_constant_force_writes_its_figure(tmp_path):
    """A full barrier's static load is one force in every sample: the force panel draws a step
    (a log axis of a curve that is zero everywhere once failed)."""
    from flexbarrier.jobs import simulate
    from flexbarrier.study import Study
    d = dict(SLOPE_SCENE, analysis=dict(samples=2048, seed=7),
             uncertain={"velocity": {"distribution": "uniform", "lower": 4.0, "upper": 8.0}})
    simulate(Study.from_dict(d), out=tmp_path)
    assert (tmp_path / "exceedance.png").stat().st_size > 10_000


def test_the_mixture_is_the_two_population_monte_carlo_and_calibrate_factors_it():
    """issue 26: P(E_mix > e) = E[p 1(E_pu > e) + (1 - p) 1(E_ru > e)]. The reference is that expectation
    computed directly on the same input samples (the two populations weighted by p, no draw); select's
    mixture exceedance at each rating must hold it within its 99.9 % normal band, and calibrate's design
    value of the mixture must be where the reference crosses the target."""
    from scipy.stats import norm

    from flexbarrier.jobs import calibrate, select
    from flexbarrier.study import Study
    n = 40000
    d = dict(SLOPE_SCENE, analysis=dict(samples=n, seed=7, block=n),
             uncertain={"basal_friction_angle": {"distribution": "uniform", "lower": 1.0, "upper": 19.0},
                        "velocity": {"distribution": "uniform", "lower": 4.0, "upper": 8.0}})
    study = Study.from_dict(d)
    doc = select(study, target=1e-2)
    mix = {r["level"]: r for r in doc["mechanism_rule"]["energy_mixture_kJ"]["exceedance"]}
    # the reference: the engine's block 0 of the same seed (one block of n), its inputs re-drawn here
    x = study.joint.draw(np.random.default_rng(np.random.SeedSequence(7, spawn_key=(0,))), n)
    y = study.model()(x)
    p = y["pileup_probability"]
    pile = np.maximum(y["energy_kJ:pile-up-lo2000"], y["energy_kJ:pile-up-hubl2009"])
    run_up = y["energy_kJ:run-up"]

    def reference(e):
        w = np.where(np.isnan(p), (y["energy_kJ"] > e).astype(float), p * (pile > e) + (1 - p) * (run_up > e))
        return float(w.mean())
    checked = 0
    for level, r in mix.items():
        ref = reference(level)
        se = math.sqrt(max(r["probability"] * (1 - r["probability"]), 1.0 / n) / n)
        assert abs(r["probability"] - ref) <= norm.ppf(0.9995) * se, (level, r["probability"], ref)
        checked += 0 < ref < 1
    assert checked >= 2
    cal = calibrate(study, target=1e-2, output="energy_mixture_kJ")
    lo, hi = cal["design_value_ci"]
    # the reference's own 1e-2 exceedance level, by bisection (the reference falls with e)
    a, b = float(np.nanmin(run_up)), float(np.nanmax(y["energy_kJ"]))
    for _ in range(60):
        a, b = ((a + b) / 2, b) if reference((a + b) / 2) > 1e-2 else (a, (a + b) / 2)
    assert lo <= (a + b) / 2 <= hi, (lo, (a + b) / 2, hi)
    assert cal["design_value"] <= calibrate(study, target=1e-2)["design_value"] * (1 + 1e-9)   # never above the max
    with pytest.warns(UserWarning, match="deprecated"):
        calibrate(study, target=1e-2, output="energy_diagnosed_kJ")


@pytest.mark.slow
def test_the_report_states_the_diagnosed_energy_beside_the_maximum(tmp_path):
    from flexbarrier.jobs import report, simulate
    from flexbarrier.study import Study
    d = dict(SLOPE_SCENE, analysis=dict(samples=20000, seed=7, replicates=2),
             uncertain={"basal_friction_angle": {"distribution": "uniform", "lower": 1.0, "upper": 19.0},
                        "velocity": {"distribution": "uniform", "lower": 4.0, "upper": 8.0}})
    html = report(Study.from_dict(d), tmp_path / "r", samples=20000).read_text()
    sim = simulate(Study.from_dict(d), samples=20000)       # the same seed: the same numbers
    q99 = sim["mechanism_rule"]["energy_mixture_kJ"]["quantiles"]["0.99"]
    assert "Diagnosed by the DEM" in html and f"99th percentile of {q99:,.0f} kJ" in html
    assert "leave-one-out" in html
