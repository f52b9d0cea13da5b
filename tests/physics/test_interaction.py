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
from flexbarrier.physics.interaction import BarrierCurve, interaction_batch, interaction_ivp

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


@pytest.mark.slow   # a stiff barrier: long solve_ivp
def test_rigid_limit_carries_the_impact_force():
    # As the barrier stiffens, its peak force tends to Lo's F_A = gamma rho Q0 U0 (6.3a: 218.70 kN,
    # Table B1 column [E]) -- the closed-form design force of the pile-up (issue 16) -- and the
    # work done on it to 0 (a rigid barrier absorbs nothing: the closed-form 2,322 kJ of 6.13a is a
    # statement of conservatism). The deposit, held by Coulomb friction, keeps that force locked in:
    # the report's F_B = F_A - F_D (6.6) is not a limit of an energy-consistent rigid block (see
    # docs/decisions.md, "Stick-slip friction").
    f_a = 1800 * 13.5 * 9.0
    gaps, works = [], []
    for k in (5e7, 5e8, 5e9):
        m_b = 2000.0
        r = interaction_ivp(A2, BarrierCurve([0.0, 1.0], [0.0, k], capacity=1.0), barrier_mass=m_b,
                            damping=1.4 * 2 * math.sqrt(k * m_b), t_max=30.0, max_step=0.01)
        gaps.append(abs(r.peak_force - f_a))
        works.append(r.barrier_energy)
        h = r.history
        held = np.interp(10.0, h["time_s"], h["barrier_force_kN"] * 1e3)
        assert held == pytest.approx(r.peak_force, rel=1e-3)       # locked in while the deposit grows
        assert r.status == "at rest" and abs(r.energy_residual) < 1e-6
    # the gap is the friction mobilised, at mu rho g Q0 = 46 kN/s, while the barrier responds, in a
    # time ~ c/k ~ sqrt(m/k): it shrinks as k^-1/2 (a factor 0.32 per decade)
    assert gaps[1] < 0.4 * gaps[0] and gaps[2] < 0.4 * gaps[1] and gaps[2] < 3e-3 * f_a
    assert works[2] < works[1] < works[0] and works[2] < 1e-4 * 2322e3


def test_friction_never_does_positive_work():
    # Issue 16: the regularised band added 22.9 kJ at a 5 deg path angle (int F_D v dt < 0). With the
    # stick-slip law, F_D v >= 0 at every instant, so its integral is >= 0 over any run; checked on
    # the history of runs that stop, rebound and slide (low and high friction, slopes).
    curve = BarrierCurve.from_rating("brake", 1000, 4.0)
    for phi, alpha in [(11.0, 5.0), (1.0, 0.0), (30.0, 20.0), (0.1, 10.0)]:
        r = interaction_ivp(dict(A2, basal_friction_angle=phi, path_angle=alpha), curve, barrier_mass=2000.0,
                            damping=2e4, t_max=200.0)
        assert r.friction_energy >= 0.0, (phi, alpha)
        assert abs(r.energy_residual) < 1e-6


def test_batch_matches_solve_ivp():
    rng = np.random.default_rng(2)
    n = 4
    x = dict(A2, velocity=rng.uniform(6, 12, n), basal_friction_angle=rng.uniform(8, 30, n),
             pressure_coefficient=rng.uniform(0.5, 2.5, n))
    curve = BarrierCurve.from_rating("brake", 2000, 5.0)
    fs = interaction_batch(x, curve, barrier_mass=2000.0, damping=2e4, t_max=40.0)
    for i in range(n):
        xi = {k: (v[i] if np.ndim(v) else v) for k, v in x.items()}
        ivp = interaction_ivp(xi, curve, barrier_mass=2000.0, damping=2e4, t_max=40.0)
        assert fs.peak_force[i] == pytest.approx(ivp.peak_force, rel=1e-4)
        assert fs.max_deflection[i] == pytest.approx(ivp.max_deflection, rel=1e-4)
        assert fs.barrier_energy[i] == pytest.approx(ivp.barrier_energy, rel=1e-4)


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
    # at 11 deg the deposit's friction (mu m_d g = 1,029 kN) holds the net's 175 kN: neither springs back
    assert plastic.final_deflection == pytest.approx(plastic.max_deflection, rel=1e-9)
    assert elastic.final_deflection == pytest.approx(elastic.max_deflection, rel=1e-9)
    assert abs(plastic.energy_residual) < 1e-6 and abs(elastic.energy_residual) < 1e-6
    assert plastic.residual_height == pytest.approx(math.sqrt(25.0 - plastic.final_deflection**2))
    # at 1 deg (mu m_d g = 92 kN) the net that unloads along its curve springs back further
    slick = dict(A2, basal_friction_angle=1.0)
    plastic = interaction_ivp(slick, BarrierCurve.from_rating("brake", 1000, 6.0), **kw)
    elastic = interaction_ivp(slick, BarrierCurve.from_rating("lockup", 1000, 6.0), **kw)
    assert plastic.final_deflection >= plastic.max_deflection - 0.6
    assert plastic.final_deflection > elastic.final_deflection + 0.1
    assert abs(plastic.energy_residual) < 1e-6 and abs(elastic.energy_residual) < 1e-6


def test_residual_height_geometry():
    # sqrt(H^2 - Delta^2): a panel of height H rotating about its foot (an upper bound: stated in its
    # docstring, issue 16); at Delta = H/2 it keeps sqrt(3)/2 = 87 % of H
    assert residual_height(5.0, 2.5) == pytest.approx(5.0 * math.sqrt(3) / 2)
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


def test_two_surges_batch_against_solve_ivp_and_energy_balance():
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
    fs = interaction_batch(x, curve, barrier_mass=2000.0, damping=2e4, t_max=80.0, hydrograph=hyd, until="peak")
    assert fs.barrier_energy[0] == pytest.approx(ivp.barrier_energy, rel=1e-4)
    assert fs.max_deflection[0] == pytest.approx(ivp.max_deflection, rel=1e-4)
    assert fs.peak_force[0] == pytest.approx(ivp.peak_force, rel=1e-4)


@pytest.mark.slow
def test_hubl_form_rigid_limit_and_integrators():
    # A stiff barrier carries Hübl's F_A = 5 rho g^0.6 w h^1.6 U^0.8 (6.3b; 203.29 kN at A.2)
    f_a = 5 * 1800 * 9.81**0.6 * 3.0 * 0.5**1.6 * 9.0**0.8
    k, m_b = 5e9, 2000.0
    r = interaction_ivp(A2, BarrierCurve([0.0, 1.0], [0.0, k], capacity=1.0), barrier_mass=m_b, form="hubl2009",
                        damping=1.4 * 2 * math.sqrt(k * m_b), t_max=20.0, max_step=0.01)
    # below F_A by the friction mobilised (46 kN/s) in the barrier's response time, as for Lo's form
    assert f_a * (1 - 3e-3) < r.peak_force < f_a
    # a brake barrier: the compiled core against solve_ivp
    curve = BarrierCurve.from_rating("brake", 2000, 5.0)
    ivp = interaction_ivp(A2, curve, barrier_mass=2000.0, damping=2e4, form="hubl2009", t_max=40.0)
    fs = interaction_batch(A2, curve, barrier_mass=2000.0, damping=2e4, form="hubl2009", t_max=40.0, until="peak")
    assert fs.barrier_energy[0] == pytest.approx(ivp.barrier_energy, rel=1e-4)
    assert fs.peak_force[0] == pytest.approx(ivp.peak_force, rel=1e-4)


def test_until_peak_gives_the_same_peaks_sooner():
    rng = np.random.default_rng(5)
    # low friction angles among them: those deposits rebound after the inflow, so rest comes later
    x = dict(A2, velocity=rng.uniform(6, 12, 6), basal_friction_angle=rng.uniform(0.5, 30, 6))
    curve = BarrierCurve.from_rating("brake", 2000, 5.0)
    kw = dict(barrier_mass=2000.0, damping=2e4, t_max=120.0)
    rest = interaction_batch(x, curve, **kw)
    peak = interaction_batch(x, curve, until="peak", **kw)
    np.testing.assert_array_equal(peak.max_deflection, rest.max_deflection)
    np.testing.assert_array_equal(peak.barrier_energy, rest.barrier_energy)
    assert np.all(peak.duration <= rest.duration) and peak.duration.sum() < rest.duration.sum()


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
    fs = interaction_batch(x, curve, barrier_mass=2000.0, damping=2e4, t_max=120.0, until="peak")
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
    fs = interaction_batch(x, curve, barrier_mass=2000.0, damping=2e4, t_max=600.0, until="peak")
    assert fs.status == "at rest"
    assert fs.barrier_energy[0] == 0.0 and fs.peak_force[0] == 0.0 and fs.max_deflection[0] == 0.0
    assert fs.barrier_energy[1] > 0 and fs.duration[0] == 0.0
    ivp = interaction_ivp({k: (v[0] if np.ndim(v) else v) for k, v in x.items()}, curve, barrier_mass=2000.0,
                          damping=2e4, t_max=600.0)
    assert ivp.status == "at rest" and ivp.barrier_energy == 0.0 and ivp.max_deflection == 0.0


def test_stiff_inflow_at_vanishing_velocity_is_integrated_right():
    # Hubl's force with the discharge held at U0 -> 0: the flow width Q0/(U0 h0) makes the inflow
    # terms stiff; RK4 at dt = 5 ms went unstable there (7.3 MJ of barrier work against solve_ivp's
    # 6.9 kJ at U0 = 1 mm/s). The adaptive core's error control follows them. Reference: solve_ivp.
    # Since issue 26 the force is capped at the momentum flux that arrives, so at U0 = 1 mm/s the
    # barrier's work is nanojoules and the deflection 10 micrometres: compared within ten times the
    # integrators' absolute tolerances (1e-3 J on energies, 1e-9 m on deflection, interaction._atol)
    # as well as relatively.
    x = dict(A2, velocity=np.array([1e-3, 1e-2, 9.0]))
    x.pop("width")
    x["discharge"] = 13.5
    curve = BarrierCurve.from_rating("brake", 3000, 6.0)
    b = interaction_batch(x, curve, barrier_mass=2000.0, damping=2e4, t_max=600.0, form="hubl2009", until="peak")
    assert b.history["done"].all()        # the fidelity level reads this to mark unfinished samples
    for i, u in enumerate(x["velocity"]):
        ivp = interaction_ivp(dict(x, velocity=float(u)), curve, barrier_mass=2000.0, damping=2e4, t_max=600.0,
                              form="hubl2009", method="LSODA")
        assert b.barrier_energy[i] == pytest.approx(ivp.barrier_energy, rel=1e-4, abs=1e-2)
        assert b.max_deflection[i] == pytest.approx(ivp.max_deflection, rel=1e-4, abs=1e-8)


@pytest.mark.parametrize("zeta", [0.05, 0.2])
def test_arrival_is_a_step_load(zeta):
    """Issue 16, stated: the full momentum flux F_A meets the empty barrier at t = 0 as a step. On a
    stiff barrier (period -> 0, so no deposit mass or friction builds up within it) the peak tends to
    the dynamic amplification of a step load on a damped oscillator, F_A (1 + exp(-pi zeta /
    sqrt(1 - zeta^2))) (closed form): 1.85 F_A at zeta = 0.05, where a front rising over more than a
    period would give about 1."""
    f_a = 1800 * 1.5 * 81.0                                  # rho h w U0^2 = 218.7 kN (6.3a)
    daf = 1 + math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    ratios = []
    for k in (5e8, 5e10):
        r = interaction_ivp(A2, BarrierCurve([0.0, 1.0], [0.0, k], capacity=1.0), barrier_mass=2000.0,
                            damping=2 * zeta * math.sqrt(k * 2000.0), t_max=0.2)   # the peak comes first
        ratios.append(r.peak_force / f_a)
    assert ratios[0] < ratios[1] < daf                     # the deposit's growth within a period shaves it
    assert ratios[1] == pytest.approx(daf, rel=5e-3)


def test_segment_limit_is_not_called_t_max(monkeypatch):
    """Review leftover: interaction_ivp gave up after 100,000 stick-slip segments and then said
    'still moving at t_max' even before t_max. With the limit forced to 2 segments it must say
    what happened."""
    import flexbarrier.physics.interaction as mod
    monkeypatch.setattr(mod, "MAX_SEGMENTS", 2)
    r = mod.interaction_ivp(dict(A2), BarrierCurve.from_rating("brake", 3000.0, 6.0), barrier_mass=2000.0,
                            damping=2e4, t_max=600.0)
    assert r.status == "segment limit" and "stick-slip segments" in r.message and "t_max reached" not in r.status


def test_a_segment_limit_in_the_fallback_is_not_reported_as_t_max():
    """A sample the LSODA fallback gave up on after MAX_SEGMENTS stick-slip segments is 'failed'
    in the batch, not 't_max reached' (more time would not finish it)."""
    from types import SimpleNamespace

    from flexbarrier.physics._common import N_STATE
    from flexbarrier.physics.interaction import _kernel, _put_ivp
    K = _kernel()
    y, out = np.zeros((1, N_STATE)), np.zeros((1, K.N_OUT))
    hist = {"velocity_m_s": [0.1], "deposit_volume_m3": [1.0], "barrier_energy_kJ": [1.0]}
    hist["state"] = np.zeros(N_STATE)
    r = SimpleNamespace(status="segment limit", history=hist, final_deflection=0.1, max_deflection=0.2,
                        damping_energy=0.0, friction_energy=0.0, gravity_work=0.0, merge_loss=0.0, kinetic_in=0.0,
                        static_work=0.0, peak_force=1.0, barrier_energy=1.0, time_capacity=np.nan, duration=5.0)
    _put_ivp(K, y, out, 0, r)
    assert int(out[0, K.STATUS]) == K.FAILED


def test_the_continuous_extension_ends_at_the_step_and_integrates_cubics_exactly():
    """The event location's interpolant (issue 12): Dormand-Prince's 4th-order continuous
    extension (Hairer, Norsett & Wanner II.6; scipy's RK45.P). At theta = 1 its weights are the
    step's b (the state it interpolates ends where the step does), and on y' = f(t) with f a cubic
    it gives the exact integral at every theta (closed form of the quadrature)."""
    from flexbarrier.physics import _kernel as K
    np.testing.assert_allclose(K._P.sum(axis=1), K._B, rtol=0, atol=1e-15)
    coeffs = np.array([0.7, -1.3, 2.1, 0.9])                       # f(t) = sum c_m t^m
    t0, h = 0.4, 0.25
    k = np.zeros((7, K.N_STATE))
    k[:, 0] = np.polyval(coeffs[::-1], t0 + K._C * h)              # the stages of y' = f(t)
    exact = np.polynomial.polynomial.Polynomial(coeffs).integ()
    out = np.zeros(K.N_STATE)
    for theta in (0.0, 0.13, 0.5, 0.87, 1.0):
        K._dense(np.zeros(K.N_STATE), h, k, theta, out)
        assert out[0] == pytest.approx(exact(t0 + theta * h) - exact(t0), rel=1e-13, abs=1e-15)


def test_a_batch_runs_in_bounded_calls_with_the_numbers_of_one(monkeypatch):
    """Issue 28: a numba call cannot be interrupted, so Ctrl-C waited for a whole block. The batch
    is split into calls of at most CALL_SAMPLES samples (Ctrl-C is seen between them); each sample
    is integrated on its own, so the numbers are those of one call, bit for bit."""
    from flexbarrier.physics import interaction
    K = interaction._kernel()
    rng = np.random.default_rng(4)
    x = dict(A2, velocity=rng.uniform(6, 12, 600), basal_friction_angle=rng.uniform(8, 30, 600))
    curve = BarrierCurve.from_rating("brake", 2000, 5.0)
    sizes, real = [], K.integrate_batch

    def counting(params, *args):
        sizes.append(params.shape[0])
        return real(params, *args)
    monkeypatch.setattr(K, "integrate_batch", counting)
    parts = interaction_batch(x, curve, barrier_mass=2000.0, damping=2e4, t_max=40.0, until="peak")
    assert sizes == [256, 256, 88]
    monkeypatch.setattr(interaction, "CALL_SAMPLES", 10**9)
    whole = interaction_batch(x, curve, barrier_mass=2000.0, damping=2e4, t_max=40.0, until="peak")
    assert sizes[-1] == 600
    for name in ("peak_force", "max_deflection", "barrier_energy", "created", "overtopped_volume"):
        np.testing.assert_array_equal(getattr(parts, name), getattr(whole, name), err_msg=name)
