"""Section 7 dynamic interaction: energy balance, rigid limit, the two integrators, events,
bad curves.

References: the energy identity of the model at gamma = 1 (module notes of
flexbarrier.physics.interaction: every term integrated alongside the state); the report's quasi-static
balance F_B = F_A - F_D (Section 6.1, eqs. 6.3a and 6.6) for a very stiff barrier; the
solve_ivp solution for the fixed-step integrator.
"""

import math

import numpy as np
import pytest

from flexbarrier.errors import BarrierCurveError
from flexbarrier.physics.interaction import BarrierCurve, interaction_fixed_step, interaction_ivp

A2 = dict(volume=300.0, density=1800.0, velocity=9.0, depth=0.5, width=3.0, basal_friction_angle=11.0,
          path_angle=0.0, pressure_coefficient=1.0)


@pytest.mark.parametrize("path_angle, damping", [(0.0, 2e4), (5.0, 0.0), (15.0, 5e4)])
def test_energy_balance_closes_at_gamma_one(path_angle, damping):
    x = dict(A2, path_angle=path_angle)
    curve = BarrierCurve.from_rating("brake", 3000, 6.0)
    r = interaction_ivp(x, curve, barrier_mass=2000.0, damping=damping, t_max=200.0)
    # kinetic energy in = barrier + damping + friction + merge loss + kinetic left - gravity work
    assert abs(r.energy_residual) < 1e-7
    assert r.kinetic_in == pytest.approx(0.5 * 1800 * 300 * 81, rel=1e-6)   # all debris arrived: rho V U^2/2
    assert r.barrier_energy > 0 and r.merge_loss > 0


def test_rigid_limit_tends_to_quasi_static_balance():
    # As the barrier stiffens, F_B(t) -> F_A - F_D(t) = rho Q U - mu rho g Q t until T_s
    # (6.3a, 6.6). The gap is the friction released while the stiff barrier springs back at
    # v = dF_B/dt / k: it must shrink as k grows.
    mu = math.tan(math.radians(11.0))
    ts = 9.0 / (mu * 9.81)                                   # eq. 6.11a: 4.72 s
    probes = np.array([1.0, 2.0, 3.0, 4.0])
    quasi = 1800 * 13.5 * 9 - mu * 1800 * 9.81 * 13.5 * probes
    gaps, works = [], []
    for k in (5e7, 5e8, 5e9):
        m_b = 2000.0
        r = interaction_ivp(A2, BarrierCurve([0.0, 1.0], [0.0, k], capacity=1.0), barrier_mass=m_b,
                            damping=1.4 * 2 * math.sqrt(k * m_b), t_max=30.0, max_step=0.01)
        h = r.history
        f = np.interp(probes, h["time_s"], h["barrier_force_kN"] * 1e3)
        gaps.append(np.max(np.abs(f - quasi)))
        works.append(r.barrier_energy)
        if k >= 5e8:
            # held by the deposit after T_s. (A softer spring keeps part of its force locked in by
            # the deposit's friction and sheds it by creep in the regularisation band, at a rate
            # k / (mu N / v_reg + C): ~1/s at k = 5e7, so the check is made for the stiff ones.)
            assert np.interp(ts + 2.0, h["time_s"], h["barrier_force_kN"] * 1e3) < 0.01 * 218.7e3
    assert gaps[1] < 0.2 * gaps[0] and gaps[2] < 0.2 * gaps[1] and gaps[2] < 0.005 * 218.7e3
    # a rigid barrier does no work: the closed-form 2,322 kJ (6.13a) is a statement of conservatism
    assert works[2] < works[1] < works[0] and works[2] < 1e-4 * 2322e3


@pytest.mark.slow
def test_fixed_step_matches_solve_ivp():
    rng = np.random.default_rng(2)
    n = 4
    x = dict(A2, velocity=rng.uniform(6, 12, n), basal_friction_angle=rng.uniform(8, 30, n),
             pressure_coefficient=rng.uniform(0.5, 2.5, n))
    curve = BarrierCurve.from_rating("brake", 2000, 5.0)
    fs = interaction_fixed_step(x, curve, barrier_mass=2000.0, damping=2e4, dt=2e-3, t_max=40.0)
    for i in range(n):
        xi = {k: (v[i] if np.ndim(v) else v) for k, v in x.items()}
        ivp = interaction_ivp(xi, curve, barrier_mass=2000.0, damping=2e4, t_max=40.0)
        assert fs.peak_force[i] == pytest.approx(ivp.peak_force, rel=1e-4)
        assert fs.max_deflection[i] == pytest.approx(ivp.max_deflection, rel=1e-4)
        assert fs.barrier_energy[i] == pytest.approx(ivp.barrier_energy, rel=1e-3)


def test_capacity_exceeded_event():
    weak = BarrierCurve.from_rating("elastic", 50, 1.0)          # a 50 kJ elastic net
    r = interaction_ivp(A2, weak, barrier_mass=1000.0, damping=0.0, stop_at_capacity=True)
    assert r.status == "capacity exceeded" and r.capacity_exceeded and 0 < r.time_capacity < 5
    strong = BarrierCurve.from_rating("brake", 5000, 8.0)
    r2 = interaction_ivp(A2, strong, barrier_mass=2000.0, damping=2e4)
    assert not r2.capacity_exceeded and math.isnan(r2.time_capacity)


def test_parametric_curves_hold_the_rating():
    for kind in ("elastic", "brake", "lockup"):
        c = BarrierCurve.from_rating(kind, 1500, 4.0)
        assert c.energy(4.0) == pytest.approx(1.5e6, rel=1e-4)      # area to max deflection = rating


@pytest.mark.parametrize("d, f, message", [
    ([0.0, 2.0, 1.0], [0.0, 1e5, 2e5], "must increase strictly"),
    ([0.0, 1.0], [0.0, -5.0], "barrier.curve.force: must be >= 0 (point 2), got -5.0"),
    ([0.5, 1.0], [0.0, 1e5], "must start at 0 m"),
    ([0.0], [0.0], "at least two"),
])
def test_bad_curves_one_line(d, f, message):
    with pytest.raises(BarrierCurveError) as exc:
        BarrierCurve(d, f)
    assert message in str(exc.value) and "\n" not in str(exc.value)


# --------------------------------------------------------------------------- issue 6, part 2
from flexbarrier.physics.hydrograph import Hydrograph  # noqa: E402
from flexbarrier.physics.interaction import residual_height  # noqa: E402


def test_plastic_unloading_follows_the_elastic_slope():
    c = BarrierCurve.from_rating("brake", 1000, 4.0)          # elastic to 0.4 m, plateau to 4 m
    k = c.unloading_stiffness
    fp = c.force[1]
    assert k == pytest.approx(fp / 0.4)
    # loading: the curve; unloading from a peak of 3 m: fp - k (3 - Delta), floored at 0
    assert c(2.0, 2.0) == pytest.approx(fp)
    assert c(2.9, 3.0) == pytest.approx(fp - k * 0.1)
    assert c(1.0, 3.0) == 0.0
    # reloading below the peak climbs the same line, never above the loading curve
    assert c(0.2, 0.3) == pytest.approx(c(0.3) - k * 0.1)
    # the lock-up kind has the same loading curve and unloads along it
    lk = BarrierCurve.from_rating("lockup", 1000, 4.0)
    assert lk.unloading_stiffness is None and lk(1.0, 3.0) == pytest.approx(fp)


def test_plastic_barrier_keeps_its_deflection():
    # a 1000 kJ brake barrier reaches its plateau (elastic branch to 0.6 m) under A.2
    kw = dict(barrier_mass=2000.0, damping=2e4, t_max=200.0, barrier_height=5.0)
    plastic = interaction_ivp(A2, BarrierCurve.from_rating("brake", 1000, 6.0), **kw)
    elastic = interaction_ivp(A2, BarrierCurve.from_rating("lockup", 1000, 6.0), **kw)
    assert plastic.max_deflection > 0.6
    # identical loading up to the peak
    assert plastic.max_deflection == pytest.approx(elastic.max_deflection, rel=1e-6)
    assert plastic.barrier_energy == pytest.approx(elastic.barrier_energy, rel=1e-6)
    # unloading with the elastic stiffness gives back at most the elastic branch (0.6 m); the
    # net that unloads along its curve springs further back
    assert plastic.status == "at rest"
    assert plastic.final_deflection >= plastic.max_deflection - 0.6
    assert plastic.final_deflection > elastic.final_deflection
    assert abs(plastic.energy_residual) < 1e-6 and abs(elastic.energy_residual) < 1e-6
    assert plastic.residual_height == pytest.approx(math.sqrt(25.0 - plastic.final_deflection**2))


def test_residual_height_geometry():
    # sqrt(H^2 - Delta^2): a panel of height H rotating about its foot
    assert residual_height(5.0, 0.0) == 5.0
    assert residual_height(5.0, 3.0) == pytest.approx(4.0)
    assert residual_height(5.0, 7.0) == 0.0
    np.testing.assert_allclose(residual_height(5.0, np.array([-1.0, 4.0])), [5.0, 3.0])


def _constant_hydrograph(t_end, u=9.0, h=0.5, w=3.0):
    return Hydrograph(time=[0.0, t_end], velocity=[u, u], depth=[h, h], width=[w, w])


def test_constant_hydrograph_equals_constant_inflow():
    # a hydrograph holding the scene's U0, h0, w for longer than V/Q0 is the scene's inflow
    curve = BarrierCurve.from_rating("brake", 3000, 6.0)
    kw = dict(barrier_mass=2000.0, damping=2e4, t_max=60.0)
    a = interaction_ivp(A2, curve, **kw)
    b = interaction_ivp(A2, curve, hydrograph=_constant_hydrograph(60.0), **kw)
    assert b.max_deflection == pytest.approx(a.max_deflection, rel=1e-6)
    assert b.barrier_energy == pytest.approx(a.barrier_energy, rel=1e-6)
    # and per-sample velocity/depth factors scale it as the scene's values would
    c = interaction_ivp(dict(A2, velocity=10.8, depth=0.6), curve, **kw)
    d = interaction_ivp(A2, curve, hydrograph=_constant_hydrograph(60.0), velocity_scale=1.2, depth_scale=1.2, **kw)
    assert d.barrier_energy == pytest.approx(c.barrier_energy, rel=1e-6)


@pytest.mark.slow
def test_two_surges_fixed_step_against_solve_ivp_and_energy_balance():
    # two surges of 150 m^3 each, 20 s apart; gamma = 1 so the balance closes
    hyd = Hydrograph(time=[0, 1, 10, 11, 20, 21, 30, 31, 40], velocity=[0, 9, 9, 0, 0, 11, 11, 0, 0],
                     depth=[0, 0.5, 0.5, 0, 0, 0.5, 0.5, 0, 0], width=[3.0] * 9)
    curve = BarrierCurve.from_rating("brake", 3000, 6.0)
    x = dict(A2, volume=1e6)                   # the hydrograph, not the volume, ends the inflow
    ivp = interaction_ivp(x, curve, barrier_mass=2000.0, damping=2e4, t_max=80.0, hydrograph=hyd)
    assert ivp.status == "at rest" and abs(ivp.energy_residual) < 1e-6
    # the deposit takes the hydrograph's integral of Q dt, less what passed the barrier's rest
    # position but had not caught up with its deflected face, h w Delta at most (flux h w U_rel)
    taken = ivp.history["deposit_volume_m3"][-1]
    assert hyd.total_volume - 3.0 * 0.5 * ivp.max_deflection <= taken <= hyd.total_volume
    fs = interaction_fixed_step(x, curve, barrier_mass=2000.0, damping=2e4, dt=4e-3, t_max=80.0,
                                hydrograph=hyd, until="peak")
    assert fs.barrier_energy[0] == pytest.approx(ivp.barrier_energy, rel=1e-3)
    assert fs.max_deflection[0] == pytest.approx(ivp.max_deflection, rel=1e-3)
    assert fs.peak_force[0] == pytest.approx(ivp.peak_force, rel=1e-3)


@pytest.mark.slow
def test_hubl_form_rigid_limit_and_integrators():
    # A stiff barrier: F_B -> F_A - F_D with Hübl's F_A = 5 rho g^0.6 w h^1.6 U^0.8 (6.3b)
    # and F_D = mu rho g Q0 t (6.6), until the deposit holds.
    mu = math.tan(math.radians(11.0))
    f_a = 5 * 1800 * 9.81**0.6 * 3.0 * 0.5**1.6 * 9.0**0.8
    probes = np.array([1.0, 2.0])
    quasi = f_a - mu * 1800 * 9.81 * 13.5 * probes
    k, m_b = 5e9, 2000.0
    r = interaction_ivp(A2, BarrierCurve([0.0, 1.0], [0.0, k], capacity=1.0), barrier_mass=m_b, form="hubl2009",
                        damping=1.4 * 2 * math.sqrt(k * m_b), t_max=20.0, max_step=0.01)
    f = np.interp(probes, r.history["time_s"], r.history["barrier_force_kN"] * 1e3)
    np.testing.assert_allclose(f, quasi, rtol=5e-3)
    # the relative velocity enters: a soft barrier sees a smaller impact force than the stiff one
    curve = BarrierCurve.from_rating("brake", 2000, 5.0)
    ivp = interaction_ivp(A2, curve, barrier_mass=2000.0, damping=2e4, form="hubl2009", t_max=40.0)
    fs = interaction_fixed_step(A2, curve, barrier_mass=2000.0, damping=2e4, form="hubl2009", dt=2e-3, t_max=40.0,
                                until="peak")
    assert fs.barrier_energy[0] == pytest.approx(ivp.barrier_energy, rel=1e-3)
    assert fs.peak_force[0] == pytest.approx(ivp.peak_force, rel=1e-4)


@pytest.mark.slow
def test_until_peak_gives_the_same_peaks_sooner():
    rng = np.random.default_rng(5)
    x = dict(A2, velocity=rng.uniform(6, 12, 6), basal_friction_angle=rng.uniform(8, 30, 6))
    curve = BarrierCurve.from_rating("brake", 2000, 5.0)
    # dt below the friction band's RK4 limit 2.78 v_reg / (mu g) = 4.9 ms at 30 deg: at 10 ms the
    # stuck deposit chatters and creeps after the inflow (0.27 m against solve_ivp's 0.245 m)
    kw = dict(barrier_mass=2000.0, damping=2e4, dt=2e-3, t_max=60.0)
    rest = interaction_fixed_step(x, curve, **kw)
    peak = interaction_fixed_step(x, curve, until="peak", **kw)
    np.testing.assert_array_equal(peak.max_deflection, rest.max_deflection)
    np.testing.assert_array_equal(peak.barrier_energy, rest.barrier_energy)
    # (a sample can come to rest a step before its velocity changes sign, so compare the work)
    assert peak.duration.sum() < rest.duration.sum()


@pytest.mark.parametrize("kw, message", [
    (dict(barrier_mass=0.0, damping=0.0), "barrier.mass: must be > 0 kg"),
    (dict(barrier_mass=1000.0, damping=-1.0), "barrier.damping: must be >= 0"),
])
def test_bad_barrier_parameters_one_line(kw, message):
    with pytest.raises(BarrierCurveError) as exc:
        interaction_ivp(A2, BarrierCurve.from_rating("brake", 1000, 4.0), **kw)
    assert message in str(exc.value) and "\n" not in str(exc.value)


def test_softening_curve_refused():
    with pytest.raises(BarrierCurveError, match="must not decrease with deflection"):
        BarrierCurve([0.0, 1.0, 2.0], [0.0, 2e5, 1e5])


@pytest.mark.slow
def test_high_friction_sample_finishes_and_matches_solve_ivp():
    # phi = 31.7 deg: the stuck deposit's friction band is stiffer than RK4's stability bound at
    # dt = 5 ms; the sample must still finish, with the peaks of solve_ivp
    x = dict(A2, velocity=9.66, depth=0.568, width=13.5 / (9.66 * 0.568), basal_friction_angle=31.7,
             pressure_coefficient=0.741)
    curve = BarrierCurve.from_rating("brake", 3000, 6.0)
    fs = interaction_fixed_step(x, curve, barrier_mass=2000.0, damping=2e4, dt=5e-3, t_max=120.0, until="peak")
    assert fs.status == "at rest"
    ivp = interaction_ivp(x, curve, barrier_mass=2000.0, damping=2e4, t_max=120.0)
    assert fs.max_deflection[0] == pytest.approx(ivp.max_deflection, rel=1e-4)
    assert fs.barrier_energy[0] == pytest.approx(ivp.barrier_energy, rel=1e-3)


@pytest.mark.parametrize("held", ["width", "discharge"])
def test_no_approach_velocity_no_impact(held):
    # U0 = 0: no debris reaches the barrier, as in the closed forms (zero energy, force and
    # deflection), in both integrators -- and at once: a sample at U0 = 0 used to wait for a
    # volume that never arrives until t_max and came back unfinished (NaN at the fidelity level)
    x = dict(A2, velocity=np.array([0.0, 9.0]))
    if held == "discharge":
        x.pop("width")
        x["discharge"] = 13.5
    curve = BarrierCurve.from_rating("brake", 3000, 6.0)
    fs = interaction_fixed_step(x, curve, barrier_mass=2000.0, damping=2e4, dt=5e-3, t_max=600.0, until="peak")
    assert fs.status == "at rest"
    assert fs.barrier_energy[0] == 0.0 and fs.peak_force[0] == 0.0 and fs.max_deflection[0] == 0.0
    assert fs.barrier_energy[1] > 0 and fs.duration[0] == 0.0
    ivp = interaction_ivp({k: (v[0] if np.ndim(v) else v) for k, v in x.items()}, curve, barrier_mass=2000.0,
                          damping=2e4, t_max=600.0)
    assert ivp.status == "at rest" and ivp.barrier_energy == 0.0 and ivp.max_deflection == 0.0


@pytest.mark.slow
def test_unstable_fixed_step_samples_are_integrated_again():
    # Hubl's force with the discharge held at U0 -> 0: the flow width Q0/(U0 h0) makes the
    # inflow terms so stiff that RK4 at dt = 5 ms goes unstable. Reference: solve_ivp per sample.
    # Without the check the fixed step is off by orders of magnitude (so this test can fail).
    x = dict(A2, velocity=np.array([1e-3, 1e-2, 9.0]))
    x.pop("width")
    x["discharge"] = 13.5
    curve = BarrierCurve.from_rating("brake", 3000, 6.0)
    kw = dict(barrier_mass=2000.0, damping=2e4, dt=5e-3, t_max=600.0, form="hubl2009", until="peak")
    raw = interaction_fixed_step(x, curve, verify=False, **kw)
    fs = interaction_fixed_step(x, curve, **kw)
    assert "2 sample(s)" in fs.message and "solve_ivp" in fs.message
    assert fs.history["done"].all()        # the fidelity level reads this to mark unfinished samples
    for i, u in enumerate(x["velocity"]):
        ivp = interaction_ivp(dict(x, velocity=float(u)), curve, barrier_mass=2000.0, damping=2e4, t_max=600.0,
                              form="hubl2009")
        assert fs.barrier_energy[i] == pytest.approx(ivp.barrier_energy, rel=1e-3)
        assert fs.max_deflection[i] == pytest.approx(ivp.max_deflection, rel=1e-3)
    assert raw.barrier_energy[0] > 100 * fs.barrier_energy[0]        # what the check catches
    assert raw.barrier_energy[2] == fs.barrier_energy[2]              # a sound sample is left alone
