"""The static load of the retained deposit (issue 16): its closed form, and the Section 7 model
at rest against it."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from flexbarrier import BarrierCurve, interaction_batch, interaction_ivp
from flexbarrier.physics.static import (
    deposit_height,
    deposit_potential,
    earth_pressure_coefficient,
    polygon_area,
    retention_capacity,
    static_load,
)

RHO, G = 1800.0, 9.81


def wedge_force(volume, width, angle_deg, height=math.inf, k=1.0, path_deg=0.0):
    """Independent closed form at Delta = 0: a wedge between a bed falling at alpha downstream, a
    vertical face and a surface rising at beta toward it has area h^2 / (2 (tan beta + tan alpha))
    (its toe is h / (tan beta + tan alpha) upstream), so h = sqrt(2 V (tan beta + tan alpha) / w_b),
    capped by the barrier height; the force on the face is 1/2 K rho g h^2 w_b."""
    c = math.tan(math.radians(angle_deg)) + math.tan(math.radians(path_deg))
    h = min(math.sqrt(2 * volume * c / width), height)
    return 0.5 * k * RHO * G * h * h * width


def test_closed_form_against_the_wedge():
    for v, w, a, hb, k, alpha in [(300, 3, 11, 5, 1.0, 0), (300, 3, 11, math.inf, 0.5, 0), (50, 8, 30, 2, 0.7, 0),
                                  (1e4, 20, 5, 6, 1.0, 0), (100, 2, 10, math.inf, 1.0, 5), (40, 2, 25, 4, 0.3, 12)]:
        assert static_load(v, RHO, w, a, alpha, hb, k) == pytest.approx(wedge_force(v, w, a, hb, k, alpha), rel=1e-12)
    # vectorised, with NaN for a width that is not > 0
    h = deposit_height(np.array([300.0, 300.0]), np.array([3.0, 0.0]), 11.0)
    assert np.isfinite(h[0]) and np.isnan(h[1])
    # a level pool on a level bed spreads: no height, no load
    assert deposit_height(300.0, 3.0, 0.0) == 0.0 and static_load(300.0, RHO, 3.0, 0.0) == 0.0


# the issue's ranges: rear slope 2-35 deg, path 0-20 deg, deflection 0-10 m, 1-1000 m^3
GEOMETRY = st.tuples(st.floats(1.0, 1000.0), st.floats(1.0, 20.0), st.floats(2.0, 35.0), st.floats(0.0, 20.0),
                     st.floats(0.0, 10.0))


@settings(max_examples=200, deadline=None)
@given(GEOMETRY)
def test_the_polygon_holds_the_volume_and_its_potential_pays_the_load(case):
    """The face height is checked against the deposit's polygon (shoelace area = V_d / w_b), and
    the load against the polygon's potential: F_s = -dU/dDelta at fixed volume (a central
    difference of U, an independent computation of the virtual work)."""
    v, w, beta, alpha, d = case
    assert polygon_area(v, w, beta, alpha, np.inf, d) == pytest.approx(v / w, rel=1e-9)
    # a step relative to Delta: near Delta = 0 the face height goes as sqrt(Delta), whose central
    # difference has a relative error of order (e / Delta)^2
    e = 1e-4 * d
    if d > 1e-4:
        du = (deposit_potential(v, RHO, w, beta, alpha, np.inf, d + e)
              - deposit_potential(v, RHO, w, beta, alpha, np.inf, d - e)) / (2 * e)
        assert -du == pytest.approx(static_load(v, RHO, w, beta, alpha, np.inf, 1.0, deflection=d), rel=1e-5)


@settings(max_examples=100, deadline=None)
@given(GEOMETRY, st.floats(2.0, 8.0))
def test_the_load_never_rises_as_the_net_deflects(case, hb):
    """At fixed volume and K, F_s does not rise with Delta (issue 26), and on a level bed, where
    the rear slope holds the deposit, it falls; the integral of F_s over Delta is the polygon's
    potential released, to 1e-6 (scipy's quad against U at the two ends)."""
    v, w, beta, alpha, d = case
    v = min(v, retention_capacity(w, beta, alpha, hb))
    grid = np.linspace(0.0, max(d, 0.1), 4001)
    f = static_load(v, RHO, w, beta, alpha, hb, 1.0, deflection=grid)
    assert np.all(np.diff(f) <= 1e-9 * f[0])
    if alpha == 0.0:
        assert f[-1] < f[0]
    work = quad(lambda x: static_load(v, RHO, w, beta, alpha, hb, 1.0, deflection=x), 0.0, grid[-1],
                epsrel=1e-10, limit=200)[0]
    released = (deposit_potential(v, RHO, w, beta, alpha, hb, grid[0])
                - deposit_potential(v, RHO, w, beta, alpha, hb, grid[-1]))
    assert work == pytest.approx(released, rel=1e-6, abs=1e-6 * f[0] * grid[-1])


def test_a_level_pool_on_a_sloping_bed_keeps_its_load():
    """A level pool (no rear slope, beta = 0) on a 10 deg bed: the face moves down the bed, the
    pool keeps its depth sqrt(2 A tan(alpha)) and its load (issue 26)."""
    f = static_load(100.0, RHO, 2.0, 0.0, 10.0, np.inf, 1.0, deflection=np.array([0.0, 0.5, 3.0]))
    h = math.sqrt(2 * 50.0 * math.tan(math.radians(10.0)))
    np.testing.assert_allclose(f, 0.5 * RHO * G * h * h * 2.0, rtol=1e-12)


def test_the_capacity_of_a5m_barrier_at_a2():
    """Issue 26: at a 5 m x 3 m barrier A.2's wedge (11 deg) holds 3 x 25 / (2 tan 11 deg) = 193 m^3;
    as the net deflects the level-topped deposit holds more, and at that capacity the face is 5 m."""
    assert retention_capacity(3.0, 11.0, 0.0, 5.0) == pytest.approx(3 * 25 / (2 * math.tan(math.radians(11))),
                                                                     rel=1e-12)
    for alpha in (0.0, 8.0):
        d = np.array([0.0, 0.1, 1.0, 5.0, 30.0])
        cap = retention_capacity(3.0, 11.0, alpha, 5.0, d)
        assert np.all(np.diff(cap) >= 0)
        np.testing.assert_allclose(deposit_height(cap, 3.0, 11.0, alpha, np.inf, d), 5.0, rtol=1e-9)


def test_the_active_coefficient_keeps_the_load_level_with_phi():
    """Issue 26: with K Coulomb's active coefficient and the deposit angle tied to phi, F_s at a
    fixed volume changes by at most 30 % from phi 11 to 35 deg (K = 1: 3.6x)."""
    phi = np.linspace(11.0, 35.0, 25)
    k = earth_pressure_coefficient("active", phi)
    f = static_load(300.0, RHO, 3.0, phi, 0.0, np.inf, k)
    assert f.max() / f.min() <= 1.3
    f1 = static_load(300.0, RHO, 3.0, phi, 0.0, np.inf, 1.0)
    assert f1[-1] / f1[0] > 3.5
    # Coulomb's K_a with a level surface is Rankine's tan^2(45 - phi/2) (closed form)
    assert earth_pressure_coefficient("active", 30.0, 0.0) == pytest.approx(math.tan(math.radians(30)) ** 2,
                                                                             rel=1e-12)


RIGID = BarrierCurve([0.0, 1.0], [0.0, 1e7])        # 10^7 N/m: a rigid wall, to within 0.1 m


@pytest.mark.parametrize("k", [1.0, 0.5])
def test_deposit_at_rest_behind_a_rigid_barrier_carries_the_static_load(k):
    """A level bed: at rest the barrier holds the earth pressure of the deposit at its final
    deflection, and at most the basal friction's hold beyond it (the deposit is stuck with
    nothing arriving: F_s <= F_B <= F_s + mu m_d g); the ledger closes."""
    x = dict(volume=100.0, density=RHO, velocity=9.0, depth=0.5, width=3.0, basal_friction_angle=11.0,
             path_angle=0.0, earth_pressure_coefficient=k)
    r = interaction_ivp(x, RIGID, barrier_mass=2000.0, damping=3e6, t_max=60.0, v_rest=1e-7)
    assert r.status == "at rest", r.message
    expected = static_load(100.0, RHO, 3.0, 11.0, 0.0, np.inf, k, deflection=r.final_deflection)
    assert r.static_force == pytest.approx(expected, rel=1e-9)
    hold = math.tan(math.radians(11.0)) * RHO * 100.0 * G
    assert expected * (1 - 1e-6) <= float(RIGID(r.final_deflection)) <= expected + hold
    assert r.static_work > 0 and abs(r.energy_residual) < 1e-6 and r.created == 0.0
    assert r.overtopped_volume == 0.0


def test_a_full_barrier_is_capped_at_its_height_and_the_rest_overtops():
    """Issue 26: a full 5 m x 3 m barrier takes 1/2 rho g H^2 w_b = 662 kN at K = 1; what it cannot
    retain overtops, is counted, and leaves the retained volume at the capacity."""
    x = dict(volume=300.0, density=RHO, velocity=9.0, depth=0.5, width=3.0, basal_friction_angle=11.0,
             path_angle=0.0, earth_pressure_coefficient=1.0)
    r = interaction_ivp(x, RIGID, barrier_mass=2000.0, damping=3e6, t_max=60.0, v_rest=1e-7,
                        barrier_height=5.0)
    assert r.static_force == pytest.approx(0.5 * RHO * G * 25 * 3, rel=1e-6)
    retained = r.history["deposit_volume_m3"][-1]
    assert retained == pytest.approx(retention_capacity(3.0, 11.0, 0.0, 5.0, r.final_deflection), rel=1e-6)
    assert r.overtopped_volume == pytest.approx(300.0 - retained, rel=1e-9)
    assert r.overtopped_kinetic == pytest.approx(0.5 * RHO * r.overtopped_volume * 81.0, rel=1e-3)
    assert abs(r.energy_residual) < 1e-6


def test_a_net_that_springs_back_spills_what_it_can_no_longer_hold():
    """Issue 26: "the retained mass never exceeds V_cap(Delta)". A soft elastic net behind a low
    barrier (2.67 m) fills, then springs back while full: the deposit spills over the top. Checked
    against code the kernel does not share: along solve_ivp's history V_d <= V_cap(Delta) of
    ``physics.static``; the volume that left is arrived - retained; the spilled potential is the
    quadrature of dU/dV_d (a difference of ``physics.static.deposit_potential``, the numpy polygon)
    over the volume lost on the history's own steps; the ledger closes with it; the compiled batch
    agrees. (Before, the capacity was the largest deflection's: this run ended holding 104.8 m^3
    against a capacity of 84.0 m^3 at its final deflection, 21.9 m^3 overtopped instead of 45.2.)"""
    x = dict(volume=126.709, density=RHO, velocity=6.92, depth=1.514, width=3.0, basal_friction_angle=5.222,
             path_angle=4.852, pressure_coefficient=1.0, earth_pressure_coefficient=0.287)
    hb, curve = 2.67, BarrierCurve.from_rating("elastic", 3000, 6.0)
    r = interaction_ivp(x, curve, barrier_mass=2000.0, damping=2e4, t_max=200.0, barrier_height=hb)
    assert r.status == "at rest" and not r.capacity_exceeded
    h = r.history
    d, vd = np.maximum(h["deflection_m"], 0.0), h["deposit_volume_m3"]
    cap = retention_capacity(3.0, 5.222, 4.852, hb, deflection=d)
    # inside a stretch of solve_ivp the deposit follows the capacity by integrating dV_cap/dt, so to
    # its tolerance (rtol 1e-8); the drift above it is spilled at each stretch's end
    assert np.all(vd <= cap * (1 + 10 * 1e-8))
    assert r.overtopped_volume == pytest.approx(126.709 - vd[-1], rel=1e-9)
    lost = np.diff(vd) < 0
    assert lost.sum() > 3                                     # it spilled, on several stretches
    mid_v, mid_d = 0.5 * (vd[1:] + vd[:-1]), 0.5 * (d[1:] + d[:-1])
    e = 1e-4 * mid_v
    du_dv = (deposit_potential(mid_v, RHO, 3.0, 5.222, 4.852, hb, deflection=mid_d)
             - deposit_potential(mid_v - e, RHO, 3.0, 5.222, 4.852, hb, deflection=mid_d)) / e
    quadrature = float(np.sum(np.where(lost, -np.diff(vd) * du_dv, 0.0)))
    assert r.spilled_potential == pytest.approx(quadrature, rel=1e-3) and r.spilled_potential > 0.1 * 1e6
    assert abs(r.energy_residual) < 1e-8 and r.created == 0.0
    b = interaction_batch(x, curve, barrier_mass=2000.0, damping=2e4, t_max=200.0, barrier_height=hb)
    assert float(b.spilled_potential[0]) == pytest.approx(r.spilled_potential, rel=1e-3)
    assert float(b.overtopped_volume[0]) == pytest.approx(r.overtopped_volume, rel=1e-5)
    # the compiled core spills the drift after every accepted step; V - overtopped carries the volume
    # balance's integration error (rtol 1e-7), so to 1e-6 (before: 104.8 m^3 held in 84.0)
    retained = 126.709 - float(b.overtopped_volume[0])
    final = retention_capacity(3.0, 5.222, 4.852, hb, deflection=max(float(b.final_deflection[0]), 0.0))
    assert retained <= final * (1 + 1e-6)


def test_created_energy_is_judged_instant_by_instant():
    """A heat already dissipated cannot pay for a later lift. Lifting the joining debris into the
    deposit costs dU/dV_d per m^3; the impact leaves 1/2 rho U_rel^2 of it (gamma_eff = 1): where the
    first is larger, energy is created then, whatever the run's total. This scene's merge loss over
    the whole run is 35x its creation (the whole-run rule, used until this round, saw none); created
    is the quadrature of max(dU/dV_d - 1/2 rho U_rel^2, 0) over the volume joined on solve_ivp's
    history, dU/dV_d a difference of ``physics.static.deposit_potential`` (code the kernel does not
    share); and it is over 1e-3 of the energy in, so the jobs leave the sample undefined."""
    x = dict(volume=102.0, density=RHO, velocity=7.897, depth=0.5, width=3.0, basal_friction_angle=10.342,
             path_angle=9.13, pressure_coefficient=1.0, earth_pressure_coefficient=0.674)
    curve, hb = BarrierCurve.from_rating("brake", 3000, 6.0), 4.28
    r = interaction_ivp(x, curve, barrier_mass=2000.0, damping=2e4, t_max=600.0, barrier_height=hb)
    assert r.status == "at rest" and abs(r.energy_residual) < 1e-8
    energy_in = r.kinetic_in + r.potential_released
    assert r.merge_loss > 10 * r.created and r.created > 1e-3 * energy_in
    h = r.history
    d, v, vd = np.maximum(h["deflection_m"], 0.0), h["velocity_m_s"], h["deposit_volume_m3"]
    joined = np.diff(vd)
    mid_v, mid_d, mid_u = 0.5 * (vd[1:] + vd[:-1]), 0.5 * (d[1:] + d[:-1]), 0.5 * (v[1:] + v[:-1])
    e = 1e-4 * mid_v
    du_dv = (deposit_potential(mid_v, RHO, 3.0, 10.342, 9.13, hb, deflection=mid_d)
             - deposit_potential(mid_v - e, RHO, 3.0, 10.342, 9.13, hb, deflection=mid_d)) / e
    short = du_dv - 0.5 * RHO * np.maximum(7.897 - mid_u, 0.0) ** 2
    quadrature = float(np.sum(np.where((joined > 0) & (short > 0), short * joined, 0.0)))
    assert r.created == pytest.approx(quadrature, rel=1e-3)
    b = interaction_batch(x, curve, barrier_mass=2000.0, damping=2e4, t_max=600.0, barrier_height=hb)
    assert float(b.created[0]) == pytest.approx(r.created, rel=1e-3)


def test_without_k_the_model_is_the_reports():
    x = dict(volume=300.0, density=RHO, velocity=9.0, depth=0.5, discharge=13.5, basal_friction_angle=11.0,
             path_angle=0.0)
    curve = BarrierCurve.from_rating("brake", 3000, 6.0)
    r = interaction_ivp(x, curve, barrier_mass=2000.0, damping=2e4)
    assert r.static_work == 0 and r.static_force == 0
    with pytest.raises(ValueError, match="barrier.width: is required"):
        interaction_ivp(dict(x, earth_pressure_coefficient=1.0), curve, barrier_mass=2000.0, damping=2e4)


def test_batch_agrees_with_solve_ivp_with_a_static_load():
    """The compiled core against solve_ivp on the same right-hand side, to issue 12's 1e-4."""
    x = dict(volume=300.0, density=RHO, velocity=9.0, depth=0.5, discharge=13.5, basal_friction_angle=11.0,
             deposit_angle=11.0, path_angle=0.0, barrier_width=3.0, earth_pressure_coefficient=0.5)
    curve = BarrierCurve.from_rating("brake", 3000, 6.0)
    ref = interaction_ivp(x, curve, barrier_mass=2000.0, damping=2e4, barrier_height=5.0)
    b = interaction_batch(x, curve, barrier_mass=2000.0, damping=2e4, t_max=120.0, barrier_height=5.0)
    for f in ("peak_force", "max_deflection", "barrier_energy", "static_work", "static_force"):
        assert float(getattr(b, f)[0]) == pytest.approx(float(getattr(ref, f)), rel=1e-4), f


def test_the_largest_step_does_not_change_the_answer():
    """Issue 16 found dt = 0.04 s (T/8 of the barrier's 0.30 s period at A.2) gave +46 % barrier work
    with the fixed-step integrator. The adaptive core takes time_step as its largest step only, and
    its error control holds the answer whatever that is."""
    x = dict(volume=300.0, density=RHO, velocity=9.0, depth=0.5, discharge=13.5, basal_friction_angle=11.0,
             path_angle=0.0)
    curve = BarrierCurve.from_rating("brake", 3000, 6.0)
    ref = interaction_ivp(x, curve, barrier_mass=2000.0, damping=2e4)
    for dt in (0.04, 0.1, np.inf):
        b = interaction_batch(x, curve, barrier_mass=2000.0, damping=2e4, t_max=60.0, max_step=dt)
        assert float(b.barrier_energy[0]) == pytest.approx(ref.barrier_energy, rel=1e-4), dt


@settings(max_examples=200, deadline=None)
@given(GEOMETRY, st.floats(2.0, 8.0))
def test_the_compiled_core_has_the_same_deposit(case, hb):
    """The compiled core's scalar face height and capacity (physics._kernel) are the vectorised
    functions of physics.static, to round-off: one geometry, written twice only because numba's
    scalar loop cannot call the array code."""
    from flexbarrier.physics.interaction import _kernel
    K = _kernel()
    v, w, beta, alpha, d = case
    p = np.zeros(K.N_PARAM)
    p[K.WB], p[K.TAN_B], p[K.TAN_A], p[K.HB] = w, math.tan(math.radians(beta)), math.tan(math.radians(alpha)), hb
    assert K.face_height(v, d, p) == pytest.approx(deposit_height(v, w, beta, alpha, hb, d), rel=1e-12, abs=1e-12)
    assert K.capacity_volume(d, p)[0] == pytest.approx(retention_capacity(w, beta, alpha, hb, d), rel=1e-12)
    # the lift rate dU/dV_d of the kernel's closed form against a second-order backward difference of
    # physics.static's polygon potential (code the kernel does not share), below the capacity
    p[K.RHO] = RHO
    vd = min(v, 0.99 * K.capacity_volume(d, p)[0])
    e = 1e-4 * vd
    u = [deposit_potential(vd - k * e, RHO, w, beta, alpha, hb, deflection=d) for k in range(3)]
    assert K.lift_potential(vd, d, p) == pytest.approx((3 * u[0] - 4 * u[1] + u[2]) / (2 * e), rel=1e-6)


def test_the_static_load_s_work_is_the_potential_released_during_the_inflow():
    """Issue 26: along interaction_ivp's history, while debris still arrives, the static load's work
    (a state of the integration) is a quadrature of F_s(V_d(t), Delta(t)) over the deflection, the
    closed form of physics.static evaluated on the history (trapezoid rule on its dense steps)."""
    x = dict(volume=300.0, density=RHO, velocity=9.0, depth=0.5, discharge=13.5, basal_friction_angle=11.0,
             path_angle=0.0, barrier_width=3.0, earth_pressure_coefficient=1.0)
    r = interaction_ivp(x, BarrierCurve.from_rating("brake", 3000, 6.0), barrier_mass=2000.0, damping=2e4,
                        barrier_height=5.0, max_step=0.01)
    h = r.history
    inflow = h["time_s"] <= 300.0 / 13.5          # V / Q0: the inflow lasts 22.2 s
    d, vd = h["deflection_m"][inflow], h["deposit_volume_m3"][inflow]
    fs = static_load(vd, RHO, 3.0, 11.0, 0.0, 5.0, 1.0, deflection=np.maximum(d, 0.0))
    work = float(np.sum(0.5 * (fs[1:] + fs[:-1]) * np.diff(d)))
    assert h["static_work_kJ"][inflow][-1] * 1e3 == pytest.approx(work, rel=1e-3)
    assert work > 0


LEDGER_CASE = st.tuples(st.floats(0.5, 20.0), st.floats(2.0, 35.0), st.floats(0.0, 20.0), st.floats(0.0, 1.0),
                        st.floats(0.5, 3.0), st.sampled_from(["lo2000", "hubl2009"]),
                        st.sampled_from(["brake", "elastic"]), st.floats(2.0, 8.0), st.floats(1.0, 1000.0))


@pytest.mark.slow
@settings(max_examples=60, deadline=None)
@given(LEDGER_CASE)
def test_the_ledger_closes_over_the_issue_s_ranges(case):
    """Issue 26's ranges (U 0.5-20 m/s, phi 2-35 deg, path 0-20 deg, K 0-1, gamma 0.5-3, both pile-up
    forms, brake and elastic curves, 2-8 m barriers, 1-1,000 m^3): every finished sample's ledger closes
    to 1e-6 of its energy in (energy_residual, from states integrated one by one), created energy is
    never negative, and the retained volume never exceeds the capacity at the final deflection (a net
    that springs back spills what it can no longer hold). (The issue's created <= 1e-6 cannot hold: a
    slow flow cannot pay for lifting its deposit -- decisions.md.)"""
    u, phi, alpha, k, gamma, form, kind, hb, v = case
    x = dict(volume=v, density=RHO, velocity=u, depth=0.5, width=3.0, basal_friction_angle=phi, path_angle=alpha,
             pressure_coefficient=gamma, earth_pressure_coefficient=k)
    r = interaction_batch(x, BarrierCurve.from_rating(kind, 3000, 6.0), barrier_mass=2000.0, damping=2e4,
                          t_max=600.0, form=form, barrier_height=hb)
    if not r.history["done"][0]:
        return
    assert abs(float(r.energy_residual[0])) < 1e-6
    assert float(r.created[0]) >= 0.0
    retained = v - float(r.overtopped_volume[0])
    final = max(float(r.final_deflection[0]), 0.0)
    # (V - overtopped carries the volume balance's integration error, rtol 1e-7: 1e-6 of it)
    assert retained <= retention_capacity(3.0, phi, alpha, hb, final) * (1 + 1e-6) + 1e-9
