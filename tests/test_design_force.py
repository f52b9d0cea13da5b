"""The design force of every mechanism at every level (issue 16's table), on the A.2 event.

References: F_A of Lo (2000) at A.2 is 218.70 kN (Table B1 of the report, column [E]); the Hübl
force 203.3 kN (eq. 6.3b with w = 13.5 / (9 x 0.5) = 3 m); a full 5 m x 3 m barrier at K = 1
takes 1/2 rho g H^2 w_b = 662.2 kN; below the cap the wedge gives K rho g V tan(theta)."""

import copy
import math
from pathlib import Path

import numpy as np
import pytest

from flexbarrier import Scene, assess
from flexbarrier.assessment import assessment_record
from flexbarrier.io import read_hydrograph, read_toml

EXAMPLES = Path(__file__).resolve().parents[1] / "flexbarrier" / "examples"
A2 = read_toml(EXAMPLES / "a2.toml")                                 # Table A2 of the report
BARRIER = {k: v for k, v in read_toml(EXAMPLES / "a2_dynamic.toml")["barrier"].items() if k != "height"}

RHO, G = 1800.0, 9.81
FULL = 0.5 * RHO * G * 5.0**2 * 3.0 / 1e3              # kN
ALL = ["lumped-mass", "wartmann-salzmann", "pile-up-lo2000", "pile-up-hubl2009", "run-up"]


def scene(**tables):
    d = copy.deepcopy(A2)
    d["model"]["mechanisms"] = ALL
    for k, v in tables.items():
        d.setdefault(k, {}).update(v)
    return Scene.from_dict(d)


class _Row(dict):
    __getattr__ = dict.__getitem__


def forces(s):
    """The JSON records of assess, by mechanism (None where a value does not apply)."""
    return {m["mechanism"]: _Row(m) for m in assessment_record(assess(s))["mechanisms"]}


def test_closed_form_full_barrier():
    """A 5 m x 3 m barrier at K = 1 (issue 26's load cases, by hand): the 300 m^3 event overfills it
    (V_cap = 193 m^3), so the overflow case governs every force mechanism: the full barrier's
    1/2 rho g H^2 w_b plus the overflowing layer (h_ov = h0 = 0.5 m), K rho g w_b H h_ov + rho w_b h_ov U0^2."""
    overflow = FULL + (RHO * G * 3.0 * 5.0 * 0.5 + RHO * 3.0 * 0.5 * 81.0) / 1e3
    f = forces(scene(barrier=dict(height=5.0, width=3.0)))
    for m in ("pile-up-lo2000", "pile-up-hubl2009", "run-up"):
        assert f[m].design_force_kN == pytest.approx(overflow, rel=1e-12) and f[m].design_load_case == "overflow"
        assert f[m].load_cases_kN["full"] == pytest.approx(FULL, rel=1e-12)
    assert f["pile-up-lo2000"].load_cases_kN["front"] == pytest.approx(218.70, rel=1e-4)   # rho Q U, eq. 6.3a
    assert f["run-up"].load_cases_kN["front"] is None and f["run-up"].load_cases_kN["surge"] is None
    assert f["run-up"].deposit_height_m == 5.0 and f["run-up"].static_force_kN == pytest.approx(FULL, rel=1e-12)
    for m in ("lumped-mass", "wartmann-salzmann"):
        assert f[m].design_force_kN is None and f[m].static_force_kN is None


def test_closed_form_surge_governs_a_part_full_barrier():
    # K = 0.1 against a 10 m barrier: h = sqrt(2 x 100 x tan 11) = 6.24 m, below the cap (V_cap =
    # 3 x 100 / (2 tan 11) = 772 m^3: nothing overflows); F_s = 0.1 rho g V tan(11 deg) = 103.0 kN.
    # The surge meets the deposit of V - Q0 T_s: F_A + 0.1 rho g (V - Q0 T_s) tan(11 deg) > F_A.
    tan11 = math.tan(math.radians(11.0))
    static = 0.1 * RHO * G * 300.0 * tan11 / 1e3
    f = forces(scene(barrier=dict(height=10.0, width=3.0), model=dict(earth_pressure_coefficient=0.1)))
    assert f["run-up"].design_force_kN == pytest.approx(static, rel=1e-12) and f["run-up"].design_load_case == "full"
    for m, f_a in (("pile-up-lo2000", 218.70), ("pile-up-hubl2009", 203.3)):
        surge = f_a + 0.1 * RHO * G * (300.0 - 13.5 * f[m].duration_s) * tan11 / 1e3
        assert f[m].design_force_kN == pytest.approx(surge, rel=1e-3) and f[m].design_load_case == "surge"
        assert f[m].load_cases_kN["overflow"] is None
    assert "surge on the partly filled barrier" in f["pile-up-lo2000"].design_force_basis


def test_without_a_barrier_width_the_static_load_is_not_invented():
    f = forces(scene())           # the discharge is held; no [barrier] width
    assert f["pile-up-lo2000"].design_force_kN == pytest.approx(218.70, rel=1e-4)
    assert f["run-up"].design_force_kN is None and "no barrier.width" in f["run-up"].design_force_basis
    rec = assessment_record(assess(scene()))
    assert rec["governing_force"]["mechanism"] == "pile-up-lo2000"
    for m in rec["mechanisms"]:   # the fields are always present
        assert {"design_force_kN", "design_force_basis", "static_force_kN", "earth_pressure_coefficient",
                "design_load_case", "load_cases_kN",
                "deposit_height_m", "barrier_width_m"} <= set(m)


def test_time_marching_constant_inflow_equals_closed_form():
    closed = forces(scene(barrier=dict(height=5.0, width=3.0), model=dict(earth_pressure_coefficient=0.1)))
    marched = forces(scene(barrier=dict(height=5.0, width=3.0),
                           model=dict(earth_pressure_coefficient=0.1, fidelity="time-marching")))
    for m in ALL:
        assert marched[m].design_force_kN == closed[m].design_force_kN


def test_time_marching_hydrograph_takes_the_largest_impact_force():
    """Reference: the largest gamma rho Q(t) U(t) over the surge, each segment maximised by scipy
    (Q and U are linear between rows, so their product is a quadratic)."""
    from scipy.optimize import minimize_scalar
    hy = read_hydrograph(EXAMPLES / "surge.csv")
    best = 0.0
    for a, b in zip(hy.time[:-1], hy.time[1:]):
        r = minimize_scalar(lambda t: -float(np.prod(hy.at(t)[::2])), bounds=(a, b), method="bounded",
                            options={"xatol": 1e-10})
        best = max(best, -r.fun, *(float(np.prod(hy.at(t)[::2])) for t in (a, b)))
    s = scene(debris=dict(hydrograph=str(EXAMPLES / "surge.csv"), volume=100.0),
              model=dict(earth_pressure_coefficient=0.01), barrier=dict(width=3.0))
    f = forces(s)
    assert f["pile-up-lo2000"].load_cases_kN["front"] == pytest.approx(RHO * best / 1e3, rel=1e-4)
    assert f["pile-up-lo2000"].design_force_kN >= f["pile-up-lo2000"].load_cases_kN["front"]


@pytest.mark.slow
def test_dynamic_design_force_is_the_peak_barrier_force():
    s = scene(barrier=dict(BARRIER, height=5.0), model=dict(mechanisms=["pile-up-lo2000", "run-up"],
                                                            earth_pressure_coefficient=0.5))
    f = forces(s)
    lo = f["pile-up-lo2000"]
    # issue 26: front = the peak barrier force; the run overtops its 5 m barrier, so the full load is
    # the static load of what it retains at its final (largest: until the peak) deflection,
    # physics.static's closed form, and overflow adds the layer's K rho g w_b H h0 + rho w_b h0 U0^2
    from flexbarrier.physics.static import static_load
    retained = 300.0 - lo.overtopped_volume_m3
    full = static_load(retained, RHO, 3.0, 11.0, 0.0, 5.0, 0.5, deflection=lo.max_deflection_m) / 1e3
    layer = (0.5 * RHO * G * 3.0 * 5.0 * 0.5 + RHO * 3.0 * 0.5 * 81.0) / 1e3
    assert lo.overtopped_volume_m3 > 0 and full == pytest.approx(0.5 * FULL, rel=1e-4)   # nearly full: h_f ~ H
    assert lo.load_cases_kN["front"] == lo.peak_force_kN and lo.peak_force_kN > 0.5 * FULL
    # (the retained volume this test can see is 300 - overtopped, the volume balance's integration
    # at the batch's rtol 1e-7; the model's load is of the retained state itself: they agree to the
    # balance's error, 1.4e-9 on CI's build of the kernel, so 1e-7 -- 1e-9 held on one machine only)
    assert lo.load_cases_kN["full"] == pytest.approx(full, rel=1e-7)
    assert lo.load_cases_kN["overflow"] == pytest.approx(full + layer, rel=1e-7)
    assert lo.design_force_kN == pytest.approx(max(lo.peak_force_kN, full + layer), rel=1e-7)
    assert lo.design_load_case == "overflow"
    assert f["run-up"].design_force_kN == pytest.approx(0.5 * FULL + layer, rel=1e-12)


@pytest.mark.slow
def test_barrier_work_is_stated_against_the_flow_energy():
    """Issue 16: the measured shares (2.5 % in the centrifuge, < 10 % in flumes) divide the barrier's
    work by the flow's kinetic energy 1/2 rho V U0^2 (21,870 kJ at A.2), not by E_B; the report's
    model without a static load gives 0.17 % at A.2 (the issue's own number)."""
    s = scene(barrier=dict(BARRIER, height=5.0), model=dict(mechanisms=["pile-up-lo2000"], static_load="none"))
    lo = forces(s)["pile-up-lo2000"]
    assert lo.barrier_work_share_of_flow_energy == pytest.approx(lo.barrier_work_kJ / 21870.0, rel=1e-12)
    assert round(100 * lo.barrier_work_share_of_flow_energy, 2) == 0.17


@pytest.mark.slow
def test_a_locked_up_barrier_has_no_design_force_to_offer():
    """A barrier driven past its capacity offers only the reaction of a failed net, and the basis must
    say so. Since issue 26 the static load falls as the net deflects, so A.2's 3000 kJ barrier holds
    (2.7 m); a 1000 kJ curve of the same 6 m (plateau 1000 kJ / 5.7 m = 175 kN, below the
    662 kN of the full deposit) is driven through; at 3000 kJ and K = 0.5 the basis is the plain peak."""
    failed = forces(scene(barrier=dict(BARRIER, height=5.0, energy_rating_kJ=1000.0),
                          model=dict(mechanisms=["pile-up-lo2000"])))
    assert failed["pile-up-lo2000"].capacity_exceeded is True
    assert "capacity was exceeded" in failed["pile-up-lo2000"].design_force_basis
    held = forces(scene(barrier=dict(BARRIER, height=5.0), model=dict(mechanisms=["pile-up-lo2000"],
                                                                     earth_pressure_coefficient=0.5)))
    assert held["pile-up-lo2000"].capacity_exceeded is False
    assert "capacity was exceeded" not in held["pile-up-lo2000"].design_force_basis


def test_overtopped_volume_and_ledger_in_assess():
    """Issue 26: at a 5 m x 3 m barrier A.2's run-up wedge (11 deg) holds 3 x 25 / (2 tan 11 deg) =
    192.9 m^3 of its 300 m^3, so 107.1 m^3 overtops (closed form, Delta = 0); a mechanism without a
    deposit geometry has none. At the dynamic level each pile-up form carries its energy ledger,
    whose terms close: in + created = out, to 1e-6 of what came in."""
    f = forces(scene(barrier=dict(height=5.0, width=3.0)))
    assert f["run-up"].overtopped_volume_m3 == pytest.approx(300.0 - 75.0 / (2 * math.tan(math.radians(11.0))),
                                                             rel=1e-12)
    assert f["lumped-mass"].overtopped_volume_m3 is None
    lo = forces(scene(barrier=dict(BARRIER, height=5.0), model=dict(mechanisms=["pile-up-lo2000"])))["pile-up-lo2000"]
    led = lo.energy_ledger_kJ
    came = led["kinetic_arrived"] + led["potential_released"]
    went = sum(led[t] for t in ("barrier_work", "deposit_dissipation", "friction", "damping", "merge_loss",
                                "deposition_potential", "overtopped_kinetic", "spilled_potential",
                               "remaining_kinetic"))
    assert abs(came + led["created"] - went) < 1e-6 * came
    assert led["kinetic_arrived"] == pytest.approx(0.5 * RHO * 300.0 * 81.0 / 1e3, rel=1e-9)   # 1/2 rho V U0^2
    assert led["static_load_work"] == pytest.approx(led["potential_released"], rel=1e-12)       # K = 1


def test_k_from_the_material_per_sample():
    """Issue 26: `earth_pressure_coefficient = "at-rest"` is Jaky's 1 - sin(phi), `"active"` Coulomb's
    K_a (vertical face, no wall friction, the surface falling away at the deposit angle), per sample of
    the sampled friction angle; a rule cannot also be uncertain, and another name is refused in one line."""
    from flexbarrier.errors import SceneError
    from flexbarrier.model import evaluate
    from flexbarrier.study import Study
    phi = np.array([11.0, 20.0, 35.0])
    for rule, k_of in (("at-rest", lambda p: 1 - np.sin(np.radians(p))),
                       ("active", lambda p: np.cos(np.radians(p)) ** 2 / (1 + np.sqrt(
                           np.sin(np.radians(p)) * np.sin(np.radians(2 * p)) / np.cos(np.radians(p)))) ** 2)):
        d = copy.deepcopy(A2)
        d["site"].pop("deposit_angle", None)
        d["barrier"] = {"width": 3.0}
        d["model"] = {"earth_pressure_coefficient": rule, "mechanisms": ["run-up"]}
        d["uncertain"] = {"basal_friction_angle": dict(distribution="uniform", lower=8.0, upper=35.0)}
        study = Study.from_dict(d)
        ev = evaluate(study.model().plan, {"basal_friction_angle": phi})
        rec = ev.forces[0]["run-up"]
        np.testing.assert_allclose(rec["earth_pressure_coefficient"], k_of(phi), rtol=1e-12)
        # the run-up wedge at the deposit angle (tied to phi): h = sqrt(2 (V / w) tan(phi)) on a level bed
        h = np.sqrt(2 * 100.0 * np.tan(np.radians(phi)))
        np.testing.assert_allclose(rec["load_cases"]["full"], k_of(phi) * 0.5 * RHO * G * h**2 * 3.0, rtol=1e-12)
        d["uncertain"]["earth_pressure_coefficient"] = dict(distribution="uniform", lower=0.5, upper=1.0)
        with pytest.raises(SceneError, match="uncertain.earth_pressure_coefficient: model.earth_pressure_coefficient "
                                             "is a rule"):
            Study.from_dict(d)
    with pytest.raises(SceneError, match="one of 'at-rest', 'active', got 'passive'"):
        scene(model=dict(earth_pressure_coefficient="passive"))


def _slow_flow(velocity, depth):
    d = copy.deepcopy(A2)
    d["debris"].update(velocity=velocity, depth=depth, width=3.0)
    d["debris"].pop("discharge")
    d["model"] = {"fidelity": "dynamic", "pressure_coefficient": 1.0,
                  "mechanisms": ["pile-up-lo2000", "pile-up-hubl2009"]}
    d["barrier"] = dict(BARRIER)
    return Scene.from_dict(d)


def test_a_run_that_creates_energy_says_so_and_shows_its_ledger():
    # A.2's 300 m^3 at 6 m/s, 0.5 m deep, 3 m wide, no barrier height: lifting 540 t into a 6.2 m wedge
    # costs more than its 9,720 kJ of kinetic energy (1/2 x 540,000 kg x 36 m^2/s^2) can pay
    doc = assessment_record(assess(_slow_flow(6.0, 0.5)))
    assert "created" in doc["message"] and "did not finish" not in doc["message"]
    led = doc["mechanisms"][0]["energy_ledger_kJ"]
    assert led["kinetic_arrived"] == pytest.approx(0.5 * 300 * RHO * 36 / 1e3, rel=1e-6)
    into = led["kinetic_arrived"] + led["potential_released"]
    out = sum(led[k] for k in ("barrier_work", "deposit_dissipation", "friction", "damping", "merge_loss",
                               "deposition_potential", "overtopped_kinetic", "spilled_potential",
                               "remaining_kinetic"))
    assert led["created"] == pytest.approx(out - into, rel=1e-6) and led["created"] > 1e-3 * into
    assert doc["mechanisms"][0]["design_force_kN"] is None


def test_below_froude_3_82_the_dynamic_hubl_run_is_said_to_equal_lo():
    # gamma_H = 5 Fr^-1.2 > 1 below Fr = 5^(1/1.2) = 3.82: capped at the joining momentum flux like Lo's gamma = 1
    slow = assessment_record(assess(_slow_flow(9.0, 1.0)))           # Fr = 9 / sqrt(9.81) = 2.87
    note = slow["fidelity"]["hubl_equals_lo"]
    assert "2.87" in note and f"{5 * (9 / math.sqrt(9.81)) ** -1.2:.2f}" in note
    a, b = slow["mechanisms"]
    assert a["barrier_work_kJ"] == pytest.approx(b["barrier_work_kJ"], rel=1e-9)
    assert a["peak_force_kN"] == pytest.approx(b["peak_force_kN"], rel=1e-9)
    fast = assessment_record(assess(_slow_flow(9.0, 0.5)))           # Fr = 4.06: Hubl's gamma_H < 1, its own run
    assert "hubl_equals_lo" not in fast["fidelity"]


def test_the_dynamic_hubl_run_is_not_run_again_where_it_is_lo_s(monkeypatch):
    """Issue 26: "say so rather than run it twice". Where gamma >= 1 and Fr0 <= 3.82 (constant inflow)
    the compiled core caps both forms to rho q_join U_rel by one expression, so Hübl's run is Lo's bit
    for bit: ``dynamic_runs`` takes Lo's outputs there and runs Hübl on the other samples only. The
    reference is Hübl's own run of every sample (``dynamic_run``), compared with array_equal."""
    from flexbarrier import model
    from flexbarrier.model import Level, stages
    scene = _slow_flow(9.0, 1.0)
    level = Level.of(scene)
    plan = model.plan(scene.inputs(), scene.mechanisms, level)
    u = np.array([9.0, 6.0, 14.0, 11.0, 9.0, 5.0])      # Fr at 1 m: 2.87, 1.92, 4.47, 3.51, 2.87, 1.60
    gamma = np.array([1.0, 1.5, 1.0, 1.0, 0.8, 1.0])     # the fifth: Lo at gamma 0.8 is not capped
    full = dict(plan.fixed, velocity=u, pressure_coefficient=gamma)
    own = stages.dynamic_run(full, "pile-up-hubl2009", level, level.curve)
    seen = []
    real = stages.dynamic_run

    def counting(full_, mechanism, *args, **kw):
        seen.append((mechanism, np.size(full_["velocity"])))
        return real(full_, mechanism, *args, **kw)
    monkeypatch.setattr(stages, "dynamic_run", counting)
    runs = stages.dynamic_runs(full, ["pile-up-hubl2009", "pile-up-lo2000"], level, level.curve)
    assert list(runs) == ["pile-up-hubl2009", "pile-up-lo2000"]
    assert seen == [("pile-up-lo2000", 6), ("pile-up-hubl2009", 2)]       # Fr 4.47 and gamma 0.8
    for k, v in own.items():
        np.testing.assert_array_equal(runs["pile-up-hubl2009"][k], v, err_msg=k)
    same = stages.same_as_lo(full, ["pile-up-lo2000", "pile-up-hubl2009"], level)
    assert same.tolist() == [True, True, False, True, False, True]


def test_simulate_carries_the_mean_ledger_which_closes():
    """issue 26: the ledger as a job output -- each term's mean over the defined samples; the identity
    holds for each sample, so for the means: in (kinetic + potential) + created = what went out."""
    from flexbarrier import Study
    from flexbarrier.jobs import simulate
    study = Study.from_toml(Path(__file__).resolve().parent / "data" / "knife_edge_dynamic.toml")
    doc = simulate(study, samples=256)
    rec = doc["energy_ledger_kJ"]["pile-up-lo2000"]
    t = {k: v["mean"] for k, v in rec["terms"].items()}
    # the samples a ledger is averaged over are those whose barrier work is defined (the same runs)
    undefined = (doc.get("undefined") or {}).get("counts", {}).get("barrier_work_kJ", 0)
    assert 0 < rec["samples"] == 256 - undefined
    went = sum(t[k] for k in ("barrier_work", "deposit_dissipation", "friction", "damping", "merge_loss",
                              "deposition_potential", "overtopped_kinetic", "spilled_potential",
                              "remaining_kinetic"))
    assert t["kinetic_arrived"] + t["potential_released"] + t["created"] == pytest.approx(went, rel=1e-6)
    assert t["created"] <= 1e-3 * (t["kinetic_arrived"] + t["potential_released"])   # the defined samples only
