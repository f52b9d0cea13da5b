"""The model pipeline keeps every number (issue 25).

``flexbarrier.model`` replaced ``fidelity.py`` and the model half of ``study.py``. Its outputs
are checked against a frozen copy of that code (``tests/oracle/``, importing only the physics):
over levels (closed form, marched with a hydrograph, dynamic with a table or a parametric curve),
mechanism subsets, the static load on and off, both mechanism rules, 0-3 candidates with and
without heights and force capacities, and 1-64 samples, every output equals the old one to
rtol 1e-12 (NaN where NaN) -- except where a candidate gives a height other than the scene's:
the old code judged its static load and its dynamic runs at the scene's height (the defect the
issue names), so such a candidate's outputs are checked against the old code run on the scene
built at that candidate's height instead.
"""

import copy
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from flexbarrier import model as pipeline
from flexbarrier.io import Barrier, load_mechanism_map
from flexbarrier.study import Study
from tests.oracle.study import StudyModel as OracleModel

EXAMPLES = Path(__file__).resolve().parents[1] / "flexbarrier" / "examples"
A2 = {"debris": dict(volume=300.0, density=1800.0, velocity=9.0, depth=0.5, discharge=13.5),
      "site": dict(basal_friction_angle=11.0, deposit_angle=11.0, path_angle=0.0)}
ALL = ["lumped-mass", "wartmann-salzmann", "pile-up-lo2000", "pile-up-hubl2009", "run-up"]
LEVELS = ["closed-form", "time-marching", "dynamic-table", "dynamic-parametric"]


def study(level, mechanisms, static, rule, scene_height, hold="discharge"):
    d = copy.deepcopy(A2)
    if hold == "width":
        d["debris"].pop("discharge")
        d["debris"]["width"] = 3.0
    d["model"] = {"mechanisms": mechanisms, "mechanism_rule": rule}
    d["barrier"] = {"width": 3.0}
    if scene_height is not None:
        d["barrier"]["height"] = scene_height
    if not static:
        d["model"]["static_load"] = "none"
    if level == "time-marching":
        d["debris"]["hydrograph"] = str(EXAMPLES / "surge.csv")
        d["model"].update(fidelity="time-marching", time_step=0.05)
    elif level == "dynamic-parametric":
        d["barrier"].update(curve="brake", energy_rating_kJ=3000.0, max_deflection=6.0, mass=2000.0, damping=2e4)
    elif level == "dynamic-table":
        d["barrier"].update(curve={"deflection_m": [0.0, 1.0, 4.0], "force_kN": [0.0, 300.0, 400.0]},
                            mass=2000.0, damping=2e4)
    d["uncertain"] = {"velocity": dict(distribution="lognormal", mean=9.0, std=2.5),
                      "basal_friction_angle": dict(distribution="uniform", lower=8.0, upper=30.0)}
    d["analysis"] = {"seed": 1}
    return Study.from_dict(d)


def oracle(model, candidates, fixed=None):
    return OracleModel(dict(model.fixed if fixed is None else fixed), model.mechanisms, model.overtopping,
                       tuple(candidates), model.level, mechanism_map=model.mechanism_map)


def assert_same(new, old, keys=None):
    for k in (old if keys is None else keys):
        np.testing.assert_allclose(np.asarray(new[k], dtype=float), np.asarray(old[k[0]] if isinstance(k, tuple)
                                                                                 else old[k], dtype=float),
                                   rtol=1e-12, atol=0, equal_nan=True, err_msg=str(k))


def check(s, candidates, x):
    model = s.model(candidates)
    new = model(x)
    old = oracle(model, candidates)(x)
    scene_h = model.fixed.get("barrier_height")
    # the scene's outputs, and the set of names, are the old ones (and the modes issue 29 added, each
    # candidate's fails_by_*, and issue 26's overtopped volume and energy ledger; and, with a hydrograph
    # holding the discharge, the flow width at its peak row, issue 29); every name is in the registry
    surge = model.level.hydrograph is not None
    assert [k for k in new if not k.startswith(("fails_by_", "overtopped_volume_m3", "ledger_"))
            and not (surge and k == "flow_width_m")] == list(old)
    for k in new:
        pipeline.spec(k)
    for i in range(len(candidates)):     # the union of the modes is the failure, wherever all are defined
        key = model.candidate_key(i)
        modes = [new[f"{m}:{key}"] for m in ("fails_by_energy", "fails_by_overtopping", "fails_by_capacity",
                                              "force_exceeded") if f"{m}:{key}" in new]
        union = np.max(modes, axis=0)
        ok = ~np.isnan(union)
        np.testing.assert_array_equal(union[ok], np.asarray(new[f"fail:{key}"])[ok])
    cand = ("fail:", "margin:", "force_exceeded:")
    level = model.level
    surge = level.hydrograph is not None
    if surge:
        # issue 29: with a hydrograph the energy height is of its own peak velocity, scaled as the
        # sample scales the hydrograph (the old code took the scene's U0): (k_u max U(t))^2 / 2g
        u = np.asarray(model.inputs(x)["velocity"], dtype=float) / level.nominal_velocity
        peak = u * float(np.max(level.hydrograph.velocity))
        np.testing.assert_allclose(new["energy_height_m"], peak**2 / (2 * 9.81), rtol=1e-12, atol=0)
    assert_same(new, old, [k for k in old if not k.startswith(cand) and not (surge and k == "energy_height_m")])
    for i, c in enumerate(candidates):
        names = [f"{p}{model.candidate_key(i)}" for p in cand if f"{p}{model.candidate_key(i)}" in old]
        if surge and c.height_m is not None:
            # overtopping is judged on that energy height: the mode says so, the failure holds it
            key = model.candidate_key(i)
            if model.overtopping == "energy":
                np.testing.assert_array_equal(new[f"fails_by_overtopping:{key}"],
                                              (np.asarray(new["energy_height_m"]) > c.height_m).astype(float))
            if f"force_exceeded:{key}" in new:     # the force check does not read the energy height
                alone = oracle(model, [c], dict(model.fixed, barrier_height=c.height_m))(x)
                np.testing.assert_allclose(new[f"force_exceeded:{key}"], alone[f"force_exceeded:0:{c.name}"],
                                           rtol=1e-12, atol=0, equal_nan=True)
            continue
        if c.height_m is None or c.height_m == scene_h:
            assert_same(new, old, names)
            continue
        # judged as itself: the old code on the scene built at this candidate's height
        alone = oracle(model, [c], dict(model.fixed, barrier_height=c.height_m))(x)
        for name in names:
            np.testing.assert_allclose(new[name], alone[name.replace(model.candidate_key(i), f"0:{c.name}")],
                                       rtol=1e-12, atol=0, equal_nan=True, err_msg=name)


candidate = st.builds(lambda r, h, f, k: Barrier(f"C{k}", r, h, force_capacity_kN=f),
                      st.sampled_from([500.0, 1000.0, 3000.0, 5000.0]), st.sampled_from([None, 3.0, 5.0, 6.0, 8.0]),
                      st.sampled_from([None, 300.0, 800.0, 5000.0]), st.integers(0, 9))


@st.composite
def cases(draw, levels):
    level = draw(st.sampled_from(levels))
    mech = draw(st.lists(st.sampled_from(ALL), min_size=1, max_size=5, unique=True))
    if level != "closed-form" and not any(m.startswith(("pile-up", "run-up")) for m in mech):
        mech.append("pile-up-lo2000")
    if level.startswith("dynamic") and not any(m.startswith("pile-up") for m in mech):
        mech.append("pile-up-hubl2009")
    mech = [m for m in ALL if m in mech]
    rule = "maximum"
    if "run-up" in mech and any(m.startswith("pile-up") for m in mech) and draw(st.booleans()):
        rule = "diagnosed"
    static = draw(st.booleans())
    scene_h = draw(st.sampled_from([None, 5.0]))
    hold = "width" if level == "closed-form" and draw(st.booleans()) else "discharge"
    cands = draw(st.lists(candidate, max_size=3))
    n = draw(st.integers(1, 64 if level in ("closed-form", "time-marching") else 8))
    seed = draw(st.integers(0, 2**16))
    return level, mech, static, rule, scene_h, hold, cands, n, seed


def _inputs(n, seed):
    rng = np.random.default_rng(seed)
    return {"velocity": rng.uniform(2.0, 14.0, n), "basal_friction_angle": rng.uniform(8.0, 30.0, n)}


@pytest.mark.slow
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cases(["closed-form", "time-marching"]))
def test_pipeline_equals_the_old_model_at_the_closed_forms_and_marched(case):
    level, mech, static, rule, scene_h, hold, cands, n, seed = case
    check(study(level, mech, static, rule, scene_h, hold), cands, _inputs(n, seed))


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cases(["closed-form", "time-marching"]))
def test_pipeline_equals_the_old_model_on_a_few_cases(case):
    """The edit-test loop's share of the test above (the full suite draws 60 cases)."""
    level, mech, static, rule, scene_h, hold, cands, n, seed = case
    check(study(level, mech, static, rule, scene_h, hold), cands, _inputs(n, seed))


@pytest.mark.slow
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cases(["dynamic-table", "dynamic-parametric"]))
def test_pipeline_equals_the_old_model_at_the_dynamic_level(case):
    level, mech, static, rule, scene_h, hold, cands, n, seed = case
    check(study(level, mech, static, rule, scene_h, hold), cands, _inputs(n, seed))


@pytest.mark.slow
def test_the_hubl_skip_is_exact_where_the_net_springs_back_during_the_inflow():
    """The case the property test above drew on 2026-12-25 (a table curve, no static load, U0 =
    rng(6)'s 1 sample): the net springs back while debris still arrives, U_rel > U0, and Hübl's
    coefficient of Fr(U_rel) fell below 1 where the skip (stages.same_as_lo) took Lo's run as Hübl's:
    7e-11 off the old model's own Hübl run. gamma_H of the arriving flow's Fr0 keeps it exact."""
    check(study("dynamic-table", ["lumped-mass", "wartmann-salzmann", "pile-up-lo2000", "pile-up-hubl2009"], False,
                "maximum", None, "discharge"), [], _inputs(1, 6))


def test_the_oracle_is_the_old_code_on_the_mechanism_map():
    """The diagnosed rule's outputs need the shipped mechanism map, which the oracle receives as an
    object: the same object as the new model's (a check that the comparison compares something)."""
    s = study("closed-form", ["pile-up-lo2000", "run-up"], True, "diagnosed", None)
    model = s.model()
    assert model.mechanism_map is not None and isinstance(model.mechanism_map, type(load_mechanism_map()))
    out = model(_inputs(16, 3))
    assert np.isfinite(out["energy_diagnosed_kJ"]).any()


def test_a_candidate_is_judged_with_its_own_height():
    """The regression of issue 25: on the A.2 flow with a 5 m scene barrier (hydrostatic static load,
    K = 1, 3 m barrier width), a 6 m candidate carries its own loads, not the scene's. Since issue 26
    the design force is the largest load case, here the overflow of a full barrier (300 m^3 exceeds
    both capacities, w H^2 / (2 tan 11 deg) = 193 and 278 m^3), by hand: 1/2 rho g H^2 w_b +
    rho g w_b H h0 + rho w_b h0 U0^2 = 662.2 + 132.4 + 218.7 = 1,013.3 kN at 5 m and
    953.5 + 158.9 + 218.7 = 1,331.2 kN at 6 m: with a 1,200 kN force capacity the 6 m candidate fails
    on force (the old code checked it against the scene's 5 m and passed it)."""
    d = copy.deepcopy(A2)
    d["barrier"] = {"height": 5.0, "width": 3.0}
    d["model"] = {"static_load": "hydrostatic"}
    d["uncertain"] = {"velocity": dict(distribution="lognormal", mean=9.0, std=1.8)}
    s = Study.from_dict(d)

    def overflow(h):
        return (0.5 * 1800 * 9.81 * h**2 * 3.0 + 1800 * 9.81 * 3.0 * h * 0.5 + 1800 * 3.0 * 0.5 * 81.0) / 1e3
    full, scene = overflow(6.0), overflow(5.0)
    assert round(full, 1) == 1331.2 and round(scene, 1) == 1013.3
    cands = [Barrier("low", 5000.0, 5.0, force_capacity_kN=1200.0),
             Barrier("tall", 5000.0, 6.0, force_capacity_kN=1200.0)]
    model = s.model(cands)
    x = {"velocity": np.array([9.0])}
    ev = pipeline.evaluate(model.plan, x)
    assert ev.design_forces_kN(1)["run-up"][0] == pytest.approx(scene, rel=1e-12)
    assert ev.design_forces_kN(2)["run-up"][0] == pytest.approx(full, rel=1e-12)
    verdicts = pipeline.judge(ev)
    assert [float(v.modes["force"][0]) for v in verdicts] == [0.0, 1.0]
    assert not verdicts[1].modes["energy"][0] and not verdicts[1].modes["overtopping"][0]
    out = model(x)
    assert out["force_exceeded:0:low"][0] == 0.0 and out["force_exceeded:1:tall"][0] == 1.0
    assert out["fail:1:tall"][0] == 1.0
    # the old code passed it: the check is against a real defect
    old = oracle(model, cands)(x)
    assert old["force_exceeded:1:tall"][0] == 0.0


def test_the_registry_refuses_what_no_model_gives():
    for bad in ("energy", "fail", "energy_height_m:run-up", "energy_kJ_total"):
        with pytest.raises(KeyError):
            pipeline.spec(bad)
    assert pipeline.spec("fail:0:RX-050").family == "indicator"
    assert pipeline.spec("design_force_kN:run-up").unit == "kN"


@pytest.mark.parametrize("level", ["closed-form", "time-marching", "dynamic-parametric"])
def test_the_deprecated_evaluate_level_answers_as_before(level):
    """``flexbarrier.evaluate_level`` (kept, deprecated) gives the old function's results and
    extras, its flags included (oracle: ea3111e's fidelity.evaluate_level)."""
    import warnings

    import flexbarrier
    from tests.oracle.fidelity import evaluate_level as old_evaluate_level
    s = study(level, ["lumped-mass", "pile-up-lo2000", "pile-up-hubl2009", "run-up"], True, "maximum", 5.0)
    model = s.model()
    x = dict(model.fixed, **_inputs(6, 11))
    dynamic = []
    for flags in ({}, {"only_dynamic": True}, {"dynamic": False}):
        with pytest.warns(DeprecationWarning, match="model.evaluate"):
            new_r, new_e = flexbarrier.evaluate_level(x, model.mechanisms, model.level, **flags)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            old_r, old_e = old_evaluate_level(x, model.mechanisms, model.level, **flags)
        assert list(new_r) == list(old_r) and list(new_e) == list(old_e)
        dynamic.append(bool(old_e))
        for m in old_r:
            for a, b in zip(new_r[m], old_r[m]):
                if b is not None:
                    np.testing.assert_allclose(a, b, rtol=1e-12, atol=0, equal_nan=True)
        for m in old_e:
            for k in old_e[m]:
                np.testing.assert_allclose(new_e[m][k], old_e[m][k], rtol=1e-12, atol=0, equal_nan=True)
    assert dynamic == ([True, True, False] if level == "dynamic-parametric" else [False] * 3)


def test_tied_defaults_follow_the_sampled_friction_once_a_batch():
    """The ramp friction (and a deposit angle) the scene defaulted to its basal friction (11 deg)
    follow the sampled basal friction, sample by sample, resolved in the plan's full inputs (issue
    25); a deposit angle the scene gives (A.2's 11 deg) stays the scene's."""
    s = study("closed-form", ["pile-up-lo2000", "run-up"], True, "maximum", 5.0)
    model = s.model()
    assert model.plan.ties == (("ramp_friction_angle", "basal_friction_angle"),)
    assert "ramp_friction_angle" not in model.fixed and model.fixed["deposit_angle"] == 11.0
    x = _inputs(5, 2)
    full = model.inputs(x)
    np.testing.assert_array_equal(full["ramp_friction_angle"], x["basal_friction_angle"])
    assert full["deposit_angle"] == 11.0
    d = copy.deepcopy(A2)
    del d["site"]["deposit_angle"]
    d["uncertain"] = {"basal_friction_angle": dict(distribution="uniform", lower=8.0, upper=30.0)}
    both = Study.from_dict(d).model()
    assert dict(both.plan.ties) == {"ramp_friction_angle": "basal_friction_angle",
                                    "deposit_angle": "basal_friction_angle"}
    np.testing.assert_array_equal(both.inputs(x)["deposit_angle"], x["basal_friction_angle"])
    # a tie whose source is not sampled is the scene's resolved value, fixed
    d = copy.deepcopy(A2)
    d["uncertain"] = {"velocity": dict(distribution="lognormal", mean=9.0, std=2.5)}
    fixed_model = Study.from_dict(d).model()
    assert fixed_model.plan.ties == () and fixed_model.fixed["ramp_friction_angle"] == 11.0
