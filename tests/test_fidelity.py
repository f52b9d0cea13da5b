"""The fidelity ladder: which level a scene calls for, and that each level agrees with the one
below it where it must.

References: Appendix B's time-marching reproduces the closed forms at constant inflow (the
product scheme is exact there, docs/timemarch.md); the dynamic level is the Section 7 model of
flexbarrier.physics.interaction, checked against solve_ivp in tests/physics/test_interaction.py.
"""

import copy

import numpy as np
import pytest

from flexbarrier import Scene
from flexbarrier.assessment import assess
from flexbarrier.errors import SceneError
from flexbarrier.physics.interaction import BarrierCurve, interaction_ivp
from flexbarrier.study import Study

EXAMPLES = __import__("pathlib").Path(__file__).resolve().parents[1] / "flexbarrier" / "examples"
A2 = {"debris": dict(volume=300.0, density=1800.0, velocity=9.0, depth=0.5, discharge=13.5),
      "site": dict(basal_friction_angle=11.0), "model": dict(mechanisms=["pile-up-lo2000", "run-up"])}
BARRIER = dict(curve="brake", energy_rating_kJ=3000.0, max_deflection=6.0, mass=2000.0, damping=2e4, width=3.0)


def scene(**tables):
    d = copy.deepcopy(A2)
    for k, v in tables.items():
        d.setdefault(k, {}).update(v)
    return Scene.from_dict(d)


def test_auto_picks_the_cheapest_level_the_inputs_call_for():
    assert scene().fidelity == "closed-form"
    s = scene(debris=dict(hydrograph=str(EXAMPLES / "surge.csv")))
    assert s.fidelity == "time-marching" and "hydrograph" in s.fidelity_reason
    s = scene(barrier=BARRIER)
    assert s.fidelity == "dynamic" and "barrier curve" in s.fidelity_reason and s.time_step == 0.005
    # a curve with no pile-up mechanism: nothing to model dynamically, and it says so
    s = scene(barrier=BARRIER, model=dict(mechanisms=["run-up"]))
    assert s.fidelity == "closed-form" and "not used" in s.fidelity_reason


@pytest.mark.parametrize("tables, message", [
    (dict(model=dict(fidelity="closed-form"), debris=dict(hydrograph=str(EXAMPLES / "surge.csv"))),
     "model.fidelity: 'closed-form' cannot follow the hydrograph"),
    (dict(model=dict(fidelity="dynamic")), "model.fidelity: 'dynamic' needs a barrier curve"),
    (dict(model=dict(fidelity="exact")), "model.fidelity: must be"),
    (dict(barrier=dict(curve="brake", energy_rating_kJ=3000.0, max_deflection=6.0)), "barrier.mass: is required"),
    (dict(barrier=dict(curve="brake", max_deflection=6.0, mass=1.0)), "barrier.energy_rating_kJ: is required"),
    (dict(barrier=dict(curve={"deflection_m": [0, 1, 0.5], "force_kN": [0, 1, 2]}, mass=1.0)),
     "barrier.curve.deflection: must increase strictly"),
    (dict(barrier=dict(curve={"deflection_m": [0, 1], "force": [0, 1]}, mass=1.0)), "barrier.curve.force: unknown key"),
    (dict(barrier=BARRIER, model=dict(time_step=0.0)), "model.time_step: must be > 0 s"),
    # issue 14, item 2: 20,000 m^3 at 13.5 m^3/s arrive for 1,481 s; a 600 s run cut it off
    (dict(barrier=BARRIER, debris=dict(volume=2e4), model=dict(duration=600.0)),
     "model.duration: must outlast the inflow (1481 s, V/Q0)"),
])
def test_bad_ladder_inputs_one_line(tables, message):
    with pytest.raises(SceneError) as exc:
        scene(**tables)
    assert message in str(exc.value) and "\n" not in str(exc.value)


def test_time_marching_at_constant_inflow_is_the_closed_form():
    closed = assess(scene()).set_index("mechanism").energy_kJ
    marched = assess(scene(model=dict(fidelity="time-marching"))).set_index("mechanism").energy_kJ
    np.testing.assert_allclose(marched.to_numpy(), closed.to_numpy(), rtol=1e-9)


def test_table_curve_from_the_scene_file_in_kN():
    s = scene(barrier=dict(curve={"deflection_m": [0.0, 0.5, 4.0], "force_kN": [0.0, 400.0, 400.0],
                                  "unloading_stiffness_kN_m": 800.0}, mass=1500.0, width=3.0))
    c = s.barrier_curve
    assert c.kind == "table" and c.force[-1] == 4e5 and c.unloading_stiffness == 8e5 and c.capacity == 4.0


@pytest.mark.slow
def test_dynamic_study_model_is_the_interaction_model():
    # the study's dynamic output is the barrier work of solve_ivp on the same inputs (to 1e-4, the
    # compiled core's agreement with it)
    study = Study.from_dict(dict(copy.deepcopy(A2), barrier=BARRIER, uncertain={
        "velocity": dict(distribution="lognormal", mean=9.0, std=1.8)}, analysis=dict(seed=1)))
    m = study.model()
    u = np.array([7.0, 9.0, 11.0])
    out = m({"velocity": u})
    # (with the scene's default static load: K = 1, the barrier's 3 m width, the deposit at 11 deg)
    for i, ui in enumerate(u):
        r = interaction_ivp(dict(volume=300.0, density=1800.0, velocity=ui, depth=0.5, discharge=13.5,
                                 basal_friction_angle=11.0, path_angle=0.0, pressure_coefficient=1.0,
                                 deposit_angle=11.0, barrier_width=3.0, earth_pressure_coefficient=1.0),
                            BarrierCurve.from_rating("brake", 3000.0, 6.0), barrier_mass=2000.0, damping=2e4,
                            t_max=600.0)
        if r.created > 1e-3 * (r.kinetic_in + r.potential_released):
            # 7 m/s: lifting the last debris onto the 6 m wedge costs more than it brings, at those
            # instants (3.9 % of the energy in, judged instant by instant): undefined, never judged
            assert ui == 7.0 and np.isnan(out["barrier_work_kJ:pile-up-lo2000"][i])
            continue
        assert out["barrier_work_kJ:pile-up-lo2000"][i] == pytest.approx(r.barrier_energy / 1e3, rel=1e-4)
        assert out["max_deflection_m"][i] == pytest.approx(r.max_deflection, rel=1e-4)
    # E_B stays the report's at the dynamic level (issue 16: like with like): the closed form,
    # E = gamma rho Q0 U0^3 / (4 mu g) for pile-up (eq. 6.13a, V/Q0 not binding at these U0)
    closed = 1800.0 * 13.5 * u**3 / (4 * np.tan(np.radians(11.0)) * 9.81) / 1e3
    np.testing.assert_allclose(out["energy_kJ:pile-up-lo2000"], closed, rtol=1e-12)
    np.testing.assert_allclose(out["energy_kJ"], np.maximum(out["energy_kJ:pile-up-lo2000"], out["energy_kJ:run-up"]))
    assert not np.allclose(out["energy_kJ:pile-up-lo2000"], out["barrier_work_kJ:pile-up-lo2000"])


def test_surrogate_refused_below_the_dynamic_level():
    study = Study.from_dict(dict(copy.deepcopy(A2), uncertain={
        "velocity": dict(distribution="lognormal", mean=9.0, std=1.8)}, analysis=dict(seed=1, surrogate="pce")))
    with pytest.raises(SceneError, match="a surrogate pays only at the dynamic level"):
        study.job_model(seed=1)


@pytest.mark.slow
def test_surrogate_of_a_one_input_dynamic_study_is_accurate():
    # one uncertain input: a PCE of the log of the barrier work follows it closely; checked on
    # direct runs at points off the design. The report's model (no static load): with K = 1 the
    # 3000 kJ barrier locks up at some velocities and not others, a kink no smooth PCE follows.
    study = Study.from_dict(dict(copy.deepcopy(A2), barrier=BARRIER, model=dict(A2["model"], static_load="none"),
                                 uncertain={
        "velocity": dict(distribution="lognormal", mean=9.0, std=0.9)}, analysis=dict(seed=1)))
    sur = study.surrogate_model(seed=4, samples=32, validation=16)
    direct = study.model()
    u = {"velocity": np.array([7.3, 8.6, 10.2])}
    np.testing.assert_allclose(sur(u)["barrier_work_kJ:pile-up-lo2000"], direct(u)["barrier_work_kJ:pile-up-lo2000"],
                               rtol=0.02)
    summary = sur.surrogates["barrier_work_kJ:pile-up-lo2000"].summary()
    assert summary["q2_holdout"] > 0.99 and "log" in summary["fitted_to"] and summary["fit"] == "ols"
    # [analysis] surrogate_fit = "lars": the sparse fit, held to the same direct runs (issue 13)
    lars = Study.from_dict(dict(copy.deepcopy(A2), barrier=BARRIER, model=dict(A2["model"], static_load="none"),
                                uncertain={"velocity": dict(distribution="lognormal", mean=9.0, std=0.9)},
                                analysis=dict(seed=1, surrogate_fit="lars"))).surrogate_model(seed=4, samples=32,
                                                                                              validation=16)
    assert lars.surrogates["barrier_work_kJ:pile-up-lo2000"].summary()["fit"] == "lars"
    np.testing.assert_allclose(lars(u)["barrier_work_kJ:pile-up-lo2000"], direct(u)["barrier_work_kJ:pile-up-lo2000"],
                               rtol=0.02)


@pytest.mark.slow
def test_jobs_run_at_every_level_and_say_which(tmp_path):
    from flexbarrier import jobs
    base = dict(copy.deepcopy(A2), uncertain={"velocity": dict(distribution="lognormal", mean=9.0, std=1.8)},
                analysis=dict(seed=5))
    closed = jobs.simulate(Study.from_dict(base), samples=400)
    tm = jobs.simulate(Study.from_dict(dict(base, model=dict(A2["model"], fidelity="time-marching"))), samples=400)
    assert closed["fidelity"]["level"] == "closed-form" and tm["fidelity"]["level"] == "time-marching"
    # the same samples through the exact march: the same numbers (constant inflow)
    assert tm["outputs"]["energy_kJ"]["mean"] == pytest.approx(closed["outputs"]["energy_kJ"]["mean"], rel=1e-9)
    dyn = Study.from_dict(dict(copy.deepcopy(base), barrier=BARRIER))
    doc = jobs.simulate(dyn, samples=64)
    assert doc["fidelity"]["level"] == "dynamic" and doc["fidelity"]["barrier_curve"] == "brake 3000 kJ"
    assert doc["mechanisms"]["pile-up-lo2000"]["mean"] > 0 and doc["nominal_energy_kJ"] > 0


@pytest.mark.slow
def test_cli_assess_says_the_level(capsys):
    from flexbarrier.cli import main
    assert main(["assess", str(EXAMPLES / "a2_dynamic.toml"), "--json"]) == 0
    import json
    doc = json.loads(capsys.readouterr().out)
    assert doc["fidelity"]["level"] == "dynamic" and doc["fidelity"]["reason"].startswith("auto:")
    lo = next(m for m in doc["mechanisms"] if m["mechanism"] == "pile-up-lo2000")
    # issue 26: the static load of the deposit (662 kN at no deflection, K = 1) falls as the net
    # deflects, down to the 3000 kJ curve's brake plateau (its curve: 3000 kJ over 0.6-6 m); the net
    # holds on the plateau short of its 6 m capacity
    from flexbarrier import BarrierCurve
    plateau = float(BarrierCurve.from_rating("brake", 3000.0, 6.0)(3.0)) / 1e3
    assert lo["capacity_exceeded"] is False and lo["max_deflection_m"] < 6
    assert lo["peak_force_kN"] == pytest.approx(plateau, rel=1e-9)


def test_study_file_hydrograph_is_relative_to_the_study_file(tmp_path, monkeypatch):
    import shutil
    shutil.copy(EXAMPLES / "surge.csv", tmp_path / "surge.csv")
    (tmp_path / "study.toml").write_text(
        '[debris]\nvolume = 100.0\ndensity = 1800.0\nvelocity = 9.0\ndepth = 0.5\ndischarge = 13.5\n'
        'hydrograph = "surge.csv"\n[site]\nbasal_friction_angle = 11.0\n'
        '[uncertain.velocity]\ndistribution = "lognormal"\nmean = 9.0\nstd = 1.8\n[analysis]\nseed = 1\n')
    monkeypatch.chdir(EXAMPLES.parent)          # not the study's folder
    study = Study.from_toml(tmp_path / "study.toml")
    assert study.scene.fidelity == "time-marching" and study.scene.hydrograph is not None


@pytest.mark.slow
def test_sensitivity_at_the_dynamic_level():
    # Lo's pile-up only, velocity fixed: the barrier work depends on gamma and not at all on the
    # ramp friction (read by run-up alone), so the ramp's indices are exactly 0 (Saltelli's S1
    # and Jansen's ST of an input the output does not read) and gamma carries all the variance
    import warnings

    from flexbarrier import jobs
    from flexbarrier.errors import CostNotice
    d = dict(copy.deepcopy(A2), barrier=BARRIER, uncertain={
        "pressure_coefficient": dict(distribution="triangular", lower=0.5, mode=1.0, upper=3.0),
        "ramp_friction_angle": dict(distribution="uniform", lower=8.0, upper=20.0)}, analysis=dict(seed=1))
    d["model"] = dict(d["model"], mechanisms=["pile-up-lo2000"])
    study = Study.from_dict(d)
    with warnings.catch_warnings():
        warnings.simplefilter("error", CostNotice)
        # the default budget (2 x 10^6 direct dynamic runs) is announced before it is spent
        with pytest.raises(CostNotice, match=r"sensitivity: 2,000,000 runs of the dynamic model .* surrogate"):
            jobs.sensitivity(study)
        doc = jobs.sensitivity(study, samples=64, replicates=2)
    assert doc["fidelity"]["level"] == "dynamic" and doc["n_calls"] == 64
    idx = {r["input"]: r for r in doc["indices"]}
    assert idx["ramp_friction_angle"]["S1"] == 0.0 and idx["ramp_friction_angle"]["ST"] == 0.0
    g = idx["pressure_coefficient"]
    assert abs(g["ST"] - 1.0) <= g["ST_conf"] + 1e-9 and abs(g["S1"] - 1.0) <= g["S1_conf"] + 1e-9


@pytest.mark.slow
def test_velocity_factor_at_the_dynamic_level():
    # k with E_B(k U0) = the design energy, found on the dynamic model: checked by running the
    # dynamic model at k U0 (an independent call), for two targets found in one search. It used
    # to be NaN there (the model returned NaN at U0 = 0, the bottom of the bracket).
    study = Study.from_dict(dict(copy.deepcopy(A2), barrier=BARRIER, uncertain={
        "velocity": dict(distribution="lognormal", mean=9.0, std=1.8)}, analysis=dict(seed=1)))
    nominal = study.nominal_energy_kJ()
    design = np.array([2.0, 10.0]) * nominal
    ks = study.velocity_factors(design)
    assert np.all(np.isfinite(ks)) and np.all(ks > 1)
    e = study.model()({"velocity": ks * 9.0})["energy_kJ"]
    np.testing.assert_allclose(e, design, rtol=1e-6)


def test_default_duration_outlasts_the_inflow():
    """Issue 14, item 2: the default model.duration is 600 s or twice the inflow time V/Q0,
    whichever is longer (20,000 m^3 / 13.5 m^3/s = 1,481.5 s)."""
    s = scene(barrier=BARRIER, debris=dict(volume=2e4))
    assert s.duration == pytest.approx(2 * 2e4 / 13.5) and "duration" in s.defaults
    assert scene(barrier=BARRIER).duration == 600.0


def test_an_unfinished_mechanism_is_neither_governing_nor_a_yes(monkeypatch):
    """Issue 14, item 2: NaN energy picked by argmax and bool(NaN) printed 'capacity exceeded: yes'.
    The level's evaluation is made to return what an unfinished run returns (NaN energy and a NaN
    capacity indicator for pile-up), and assess itself must not turn it into a governing row or a yes."""
    import dataclasses

    from flexbarrier import model
    from flexbarrier.assessment import assessment_record
    from flexbarrier.physics._common import MechanismResult
    real = model.evaluate

    def unfinished(*args, **kwargs):
        ev = real(*args, **kwargs)
        results = dict(ev.results)
        r = results["pile-up-lo2000"]
        results["pile-up-lo2000"] = MechanismResult(np.full_like(np.asarray(r.energy, dtype=float), np.nan),
                                                    r.duration, r.runup_height, r.limit)
        run = dict(ev.dynamic[0], **{"capacity_exceeded:pile-up-lo2000": np.array([np.nan])})
        return dataclasses.replace(ev, results=results, dynamic=(run,) + ev.dynamic[1:])
    monkeypatch.setattr(model, "evaluate", unfinished)
    df = assess(scene(barrier=BARRIER))
    assert not df["governing"].any()
    rec = assessment_record(df)
    assert rec["governing"] is None and rec["unfinished"] == ["pile-up-lo2000"]
    assert "raise model.duration" in rec["message"]
    assert "capacity_exceeded" not in rec["mechanisms"][0]
