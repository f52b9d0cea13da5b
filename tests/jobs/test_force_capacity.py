"""P(design force > capacity) in the probabilistic jobs (issue 16): the study model's design force
per sample, a catalogue's ``force_capacity_kN``, and what ``simulate`` and ``select`` say of it.

References: closed forms. The design force of Lo's pile-up with the discharge held and no barrier
width is F_A = gamma rho Q0 U0 (eq. 6.4a); with U0 and gamma lognormal it is lognormal, so
P(F_A > C) = 1 - Phi((ln C - ln(rho Q0) - mu)/sigma) with mu, sigma the sums of the logs' means and
variances. With a hydrograph, the largest F_A(t) of a sample whose velocity and depth scale the
columns is found independently, by scipy's bounded search on every segment of the scaled table.
"""

import copy
import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import optimize, stats

from flexbarrier import Study
from flexbarrier.cli import main
from flexbarrier.io import read_hydrograph, read_toml
from flexbarrier.physics.hydrograph import Hydrograph
from flexbarrier.physics.pileup import impact_force_hubl2009
from flexbarrier.physics.static import static_load

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "flexbarrier" / "examples"
PRODUCT = ROOT / "tests" / "data" / "study_product.toml"
RHO, Q0 = 1800.0, 13.5


def _lognormal_log_moments(mean, std):
    s2 = math.log1p((std / mean) ** 2)
    return math.log(mean) - s2 / 2, s2


def p_force_above(capacity_kN):
    """The closed form of P(gamma rho Q0 U0 > C) for study_product.toml's two lognormals."""
    mu_u, s2_u = _lognormal_log_moments(9.0, 1.35)
    mu_g, s2_g = _lognormal_log_moments(1.0, 0.3)
    z = (math.log(capacity_kN * 1e3 / (RHO * Q0)) - mu_u - mu_g) / math.sqrt(s2_u + s2_g)
    return float(stats.norm.sf(z))


def run(args, capsys):
    code = main(args)
    out, err = capsys.readouterr()
    return code, out, err


def test_study_model_design_force_closed_form():
    """Per sample the largest of issue 26's load cases, each by hand: front = gamma rho Q U (Lo); full
    = 1/2 K rho g H^2 w_b (the 300 m^3 wedge overfills 5 m: V_cap = 3 x 25 / (2 tan 11 deg) = 193 m^3);
    overflow = full + K rho g w_b H h0 + rho w_b h0 U^2 (h_ov = h0); the surge F_A + F_s(V_r) lies
    between F_A and F_A + full. Run-up: its full and overflow cases (no front or surge)."""
    d = read_toml(EXAMPLES / "a2.toml")
    d["debris"].pop("discharge")
    d["debris"]["width"] = 3.0     # held: the barrier's width too
    d.setdefault("barrier", {})["height"] = 5.0
    d["model"]["mechanisms"] = ["pile-up-lo2000", "run-up", "lumped-mass"]
    d["uncertain"] = {"velocity": {"distribution": "lognormal", "mean": 9.0, "std": 3.0},
                      "earth_pressure_coefficient": {"distribution": "uniform", "lower": 0.05, "upper": 1.0}}
    study = Study.from_dict(d)
    u = np.array([2.0, 9.0, 20.0, 30.0])
    k = np.array([1.0, 0.05, 0.5, 0.1])
    model = study.model()
    from flexbarrier.model import evaluate
    ev = evaluate(model.plan, {"velocity": u, "earth_pressure_coefficient": k})
    cases = ev.forces[0]["pile-up-lo2000"]["load_cases"]
    f_a = RHO * u * 0.5 * 3.0 * u                                   # gamma = 1, Q = U h w
    full = 0.5 * k * RHO * 9.81 * 5.0**2 * 3.0
    overflow = full + k * RHO * 9.81 * 3.0 * 5.0 * 0.5 + RHO * 3.0 * 0.5 * u**2
    np.testing.assert_allclose(cases["front"], f_a, rtol=1e-12)
    np.testing.assert_allclose(cases["full"], full, rtol=1e-12)
    np.testing.assert_allclose(cases["overflow"], overflow, rtol=1e-12)
    assert np.all((cases["surge"] >= f_a * (1 - 1e-12)) & (cases["surge"] <= (f_a + full) * (1 + 1e-12)))
    out = model({"velocity": u, "earth_pressure_coefficient": k})
    expected = np.max([f_a, cases["surge"], full, overflow], axis=0)
    assert np.allclose(out["design_force_kN:pile-up-lo2000"], expected / 1e3, rtol=1e-12)
    assert np.allclose(out["design_force_kN:run-up"], overflow / 1e3, rtol=1e-12)    # run-up: full < overflow
    assert "design_force_kN:lumped-mass" not in out          # an energy method gives no force
    assert np.allclose(full, static_load(300.0, RHO, 3.0, 11.0, 0.0, 5.0, k), rtol=1e-12)


def test_the_surge_on_a_partly_filled_barrier_at_a2():
    """Issue 26's hand computation at A.2 (closed forms, 5 m, width 3 m, K = 1): the lumped inflow
    lasts V/Q0 = 22.2 s, so before the last surge of T_s the barrier already holds more than it can
    (V_cap = 193 m^3) and the surge is F_A + F_s(V_cap) = 1800 x 13.5 x 9 + 1/2 x 1800 x 9.81 x 25 x 3
    = 218.7 + 662.2 = 880.9 kN; the overflow case adds 1800 x 9.81 x 3 x 5 x 0.5 + 1800 x 3 x 0.5 x 81
    = 132.4 + 218.7 kN to the full load."""
    d = read_toml(EXAMPLES / "a2.toml")
    d.setdefault("barrier", {}).update(height=5.0, width=3.0)
    d["model"]["mechanisms"] = ["pile-up-lo2000"]
    d["uncertain"] = {"velocity": {"distribution": "lognormal", "mean": 9.0, "std": 1.0}}
    from flexbarrier.model import evaluate
    ev = evaluate(Study.from_dict(d).model().plan, {"velocity": np.array([9.0])})
    rec = ev.forces[0]["pile-up-lo2000"]
    assert float(rec["load_cases"]["surge"][0]) / 1e3 == pytest.approx(218.7 + 662.175, rel=1e-12)
    assert float(rec["load_cases"]["overflow"][0]) / 1e3 == pytest.approx(662.175 + 132.4350 + 218.7, rel=1e-12)
    assert rec["design_load_case"][0] == "overflow"


def _largest_over_time(hy, force):
    best = 0.0
    for a, b in zip(hy.time[:-1], hy.time[1:]):
        r = optimize.minimize_scalar(lambda t: -float(force(*hy.at(t))), bounds=(a, b), method="bounded",
                                     options={"xatol": 1e-11})
        grid = np.linspace(a, b, 2001)
        best = max(best, -r.fun, float(np.max(force(*hy.at(grid)))))
    return best


@pytest.mark.parametrize("mechanism", ["pile-up-lo2000", "pile-up-hubl2009"])
def test_study_model_hydrograph_force_follows_the_scaled_columns(mechanism):
    """A sample at k_u x U_nominal and k_h x h_nominal gets the largest F_A(t) of the hydrograph
    with those columns scaled (discharge held): found here on the scaled table itself."""
    d = read_toml(EXAMPLES / "a2.toml")
    d["debris"].update(hydrograph=str(EXAMPLES / "surge.csv"), volume=100.0)
    d["model"].update(fidelity="time-marching", mechanisms=[mechanism], static_load="none")
    d["uncertain"] = {"velocity": {"distribution": "lognormal", "mean": 9.0, "std": 2.0},
                      "depth": {"distribution": "lognormal", "mean": 0.5, "std": 0.1}}
    study = Study.from_dict(d)
    hy = read_hydrograph(EXAMPLES / "surge.csv")
    for ku, kh in ((1.0, 1.0), (1.4, 0.7), (0.6, 1.3)):
        out = study.model()({"velocity": np.array([9.0 * ku]), "depth": np.array([0.5 * kh])})
        scaled = Hydrograph(hy.time, hy.velocity * ku, hy.depth * kh, discharge=hy.discharge)
        if mechanism == "pile-up-lo2000":
            ref = _largest_over_time(scaled, lambda u, h, q: RHO * q * u)
        else:
            ref = _largest_over_time(scaled, lambda u, h, q: impact_force_hubl2009(RHO, u, h, q / (u * h)))
        assert out["design_force_kN"][0] == pytest.approx(ref / 1e3, rel=1e-6)


def _catalogue(tmp_path, rows):
    f = tmp_path / "cat.csv"
    f.write_text("name,energy_rating_kJ,force_capacity_kN\n" + "\n".join(rows) + "\n")
    return str(f)


def test_select_and_simulate_give_p_force_above_capacity(tmp_path, capsys):
    cat = _catalogue(tmp_path, ["big-energy,1e9,300", "stiff,1e9,600", "no-force-rating,1e9,"])
    code, out, err = run(["select", str(PRODUCT), "--json", "--target", "1e-2", "--samples", "100000",
                          "--catalogue", cat], capsys)
    assert code == 0, err
    doc = json.loads(out)
    rows = {r["name"]: r for r in doc["candidates"]}
    for name, cap in (("big-energy", 300.0), ("stiff", 600.0)):
        r = rows[name]
        exact = p_force_above(cap)
        assert r["force_checked"] and r["force_capacity_kN"] == cap
        # 100,000 samples: the closed form inside a 4-sigma binomial band of the estimate
        assert abs(r["force_exceedance"] - exact) < 4 * math.sqrt(exact * (1 - exact) / 1e5)
        # the energy rating is never reached, so the failure is the force exceedance alone
        assert r["energy_exceedance"] == 0 and r["probability"] == r["force_exceedance"]
    assert rows["no-force-rating"]["force_checked"] is False and rows["no-force-rating"]["force_exceedance"] is None
    assert rows["no-force-rating"]["probability"] == 0
    assert "design force above the force capacity where the catalogue gives one" in doc["failure_event"]
    assert doc["selected"]["name"] == ("stiff" if p_force_above(600.0) < 1e-2 else "no-force-rating")

    code, out, err = run(["simulate", str(PRODUCT), "--json", "--samples", "100000", "--catalogue", cat], capsys)
    assert code == 0, err
    sim = json.loads(out)
    caps = {r["name"]: r for r in sim["force_capacity"]}
    assert set(caps) == {"big-energy", "stiff"}
    for name in caps:   # one seed, one sample set: the two jobs count the same exceedances
        assert caps[name]["probability"] == rows[name]["force_exceedance"]
    levels = [r["level"] for r in sim["outputs"]["design_force_kN"]["exceedance"]]
    assert levels == [300.0, 600.0]


def test_force_capacity_failure_adds_to_the_energy_failure(tmp_path, capsys):
    """P(energy or force) lies between the larger of the two and their sum."""
    cat = _catalogue(tmp_path, ["mid,5000,500"])
    code, out, err = run(["select", str(PRODUCT), "--json", "--target", "1e-2", "--samples", "50000",
                          "--catalogue", cat], capsys)
    assert code == 0, err
    r = json.loads(out)["candidates"][0]
    assert 0 < r["energy_exceedance"] and 0 < r["force_exceedance"]
    assert max(r["energy_exceedance"], r["force_exceedance"]) <= r["probability"]
    assert r["probability"] <= r["energy_exceedance"] + r["force_exceedance"] + 1e-12


def test_bad_force_capacity_is_one_line(tmp_path, capsys):
    cat = _catalogue(tmp_path, ["a,1000,-5"])
    code, out, err = run(["select", str(PRODUCT), "--target", "1e-2", "--catalogue", cat], capsys)
    assert code == 2 and "force_capacity_kN, row 2" in err and "> 0" in err and len(err.strip().splitlines()) == 1


def test_simulate_catalogue_with_sites_is_refused(tmp_path, capsys):
    sites = tmp_path / "sites.csv"
    sites.write_text("name,volume\nA,300\n")
    code, out, err = run(["simulate", str(PRODUCT), "--sites", str(sites), "--catalogue", "x.csv"], capsys)
    assert code == 2 and "--catalogue" in err and len(err.strip().splitlines()) == 1


def test_force_levels_from_analysis(tmp_path, capsys):
    d = copy.deepcopy(read_toml(PRODUCT))
    d["analysis"]["force_levels_kN"] = [250.0, 400.0]
    study = Study.from_dict(d)
    from flexbarrier.jobs import simulate
    doc = simulate(study, samples=20000)
    ex = doc["outputs"]["design_force_kN"]["exceedance"]
    assert [r["level"] for r in ex] == [250.0, 400.0]
    for r in ex:
        exact = p_force_above(r["level"])
        assert abs(r["probability"] - exact) < 4 * math.sqrt(exact * (1 - exact) / 2e4)


def test_dynamic_candidate_force_is_its_own_curve_peak():
    """At the dynamic level with a parametric curve each candidate carries its own curve: its force
    check is the peak force of solve_ivp's run against that curve (independent of the compiled core)."""
    from flexbarrier.io import Barrier
    from flexbarrier.physics.interaction import BarrierCurve, interaction_ivp
    d = read_toml(EXAMPLES / "a2.toml")
    d["barrier"] = dict(curve="brake", energy_rating_kJ=3000.0, max_deflection=6.0, mass=2000.0, damping=2e4,
                        width=3.0)
    d["model"].update(mechanisms=["pile-up-lo2000"], earth_pressure_coefficient=0.5)   # K = 0.5: 3000 kJ holds
    d["uncertain"] = {"velocity": {"distribution": "lognormal", "mean": 9.0, "std": 1.8}}
    study = Study.from_dict(d)
    cands = (Barrier("soft", 1000.0, None, force_capacity_kN=600.0),
             Barrier("hard", 8000.0, None, force_capacity_kN=600.0))
    m = study.model(cands)
    # (at 6 m/s the flow's kinetic energy cannot lift a 6 m wedge: since issue 26 such a sample
    # creates energy and is undefined, so the check is made where the flow pays for its deposit)
    u = np.array([9.0, 12.0])
    out = m({"velocity": u})
    for i, c in enumerate(cands):
        for j, uj in enumerate(u):
            r = interaction_ivp(dict(volume=300.0, density=RHO, velocity=uj, depth=0.5, discharge=Q0,
                                     basal_friction_angle=11.0, path_angle=0.0, pressure_coefficient=1.0,
                                     deposit_angle=11.0, barrier_width=3.0, earth_pressure_coefficient=0.5),
                                BarrierCurve.from_rating("brake", c.energy_rating_kJ, 6.0), barrier_mass=2000.0,
                                damping=2e4, t_max=600.0)
            peak = float(r.peak_force) / 1e3
            assert abs(peak - 600.0) > 1.0          # not at the threshold, where 1e-4 could flip it
            if r.capacity_exceeded:     # the locked-up net's reaction is no design force (issue 26):
                assert np.isnan(out[m.force_output(i)][j]) and out[m.failure_output(i)][j] == 1.0
            else:
                assert out[m.force_output(i)][j] == float(peak > 600.0)
    # the soft product locks up at 9 m/s (its capacity is passed, the force jumps), the hard one holds below
    # 600 kN; at 12 m/s the soft one holds (6.13 m at 9 m/s, 5.22 m at 12: the faster flow deflects the
    # net while its deposit is small, so the static load's work falls from 973 to 211 kJ, issue 26's
    # ledger)
    assert np.isnan(out[m.force_output(0)][0]) and list(out[m.failure_output(0)]) == [1.0, 0.0]
    assert list(out[m.force_output(1)]) == [0.0, 0.0]


def test_calibrate_the_design_force(capsys):
    """calibrate --output design_force_kN on the lognormal product: the design value is the closed-form
    quantile rho Q0 exp(mu + sigma z) (inside the estimate's 95 % interval), the nominal is Lo's
    F_A at U0 = 9 m/s, gamma = 1 (218.70 kN, Table B1 [E]), and, F_A being linear in U0 at fixed
    gamma, the velocity factor equals the design factor."""
    code, out, err = run(["calibrate", str(PRODUCT), "--json", "--target", "1e-2", "--samples", "100000",
                          "--output", "design_force_kN"], capsys)
    assert code == 0, err
    doc = json.loads(out)
    mu_u, s2_u = _lognormal_log_moments(9.0, 1.35)
    mu_g, s2_g = _lognormal_log_moments(1.0, 0.3)
    exact = RHO * Q0 * math.exp(mu_u + mu_g + math.sqrt(s2_u + s2_g) * stats.norm.isf(1e-2)) / 1e3
    assert doc["output"] == "design_force_kN" and doc["unit"] == "kN"
    assert doc["nominal_value"] == pytest.approx(218.70, rel=1e-12)
    assert doc["design_value_ci"][0] <= exact <= doc["design_value_ci"][1]
    assert doc["velocity_factor"] == pytest.approx(doc["design_factor"], rel=1e-6)
    assert "design_energy_kJ" not in doc          # an energy-named field never carries a force
    code, out, err = run(["calibrate", str(PRODUCT), "--target", "1e-2", "--samples", "1000",
                          "--output", "design_force_kN"], capsys)
    assert code == 0 and "design design_force_kN" in out and "kN" in out


def test_calibrate_refuses_an_output_the_model_does_not_give(capsys):
    code, out, err = run(["calibrate", str(PRODUCT), "--target", "1e-2", "--output", "max_deflection_m"], capsys)
    assert code == 2 and "--output" in err and "max_deflection_m" in err and "energy_kJ" in err
    assert len(err.strip().splitlines()) == 1


def test_dynamic_selection_says_it_rests_on_parametric_curves():
    """Issue 16: a selection on a dynamic result says when it rests on parametric curves and how far
    their assumed elastic fraction moves the answer. The 0.1 column is the curve the study model
    judged the candidate on (its own-curve deflection at the nominal inputs, to the core's 1e-4)."""
    from flexbarrier.io import Barrier
    from flexbarrier.jobs import select
    d = read_toml(EXAMPLES / "a2.toml")
    d["barrier"] = dict(curve="brake", energy_rating_kJ=3000.0, max_deflection=6.0, mass=2000.0, damping=2e4,
                        width=3.0)
    d["model"].update(mechanisms=["pile-up-lo2000"], earth_pressure_coefficient=0.5)
    d["uncertain"] = {"velocity": {"distribution": "lognormal", "mean": 9.0, "std": 1.8}}
    d["analysis"] = {"seed": 1}
    study = Study.from_dict(d)
    doc = select(study, target=0.5, samples=64, progress=False)
    basis = doc["curve_basis"]
    assert "not a product's own" in basis["curve"] and basis["capacity_m"] == 6.0
    cands = [Barrier(r["name"], r["energy_rating_kJ"], r["height_m"]) for r in doc["candidates"]]
    m = study.model(cands)
    nominal = m.raw({"velocity": np.array([9.0])})
    for i, row in enumerate(basis["by_elastic_fraction"]):
        d01 = nominal[f"max_deflection_m:pile-up-lo2000@{m.candidate_key(i)}"][0]
        assert row["nominal_max_deflection_m"]["0.1"] == pytest.approx(d01, rel=1e-4)
        spread = row["nominal_max_deflection_m"]
        # the assumption is carried through (since issue 26's static load, which falls as the net
        # deflects, it moves A.2's deflection by under 0.1 %: stated, not asserted large)
        assert spread["0.05"] != spread["0.2"]


def test_hubl_force_from_the_discharge_is_eq_6_3b():
    """impact_force_hubl2009_discharge (one exp) against eq. 6.3b with w = Q0/(U0 h0), 10^4 random flows."""
    from flexbarrier.physics.pileup import impact_force_hubl2009, impact_force_hubl2009_discharge
    rng = np.random.default_rng(7)
    u, h, q = rng.uniform(0.1, 30, 10**4), rng.uniform(0.01, 5, 10**4), rng.uniform(0.1, 500, 10**4)
    np.testing.assert_allclose(impact_force_hubl2009_discharge(RHO, u, h, q),
                               impact_force_hubl2009(RHO, u, h, q / (u * h)), rtol=1e-12)
    assert impact_force_hubl2009_discharge(RHO, 0.0, 0.5, 0.0) == 0.0
