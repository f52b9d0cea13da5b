"""Section 7 dynamic interaction: energy balance, rigid limit, the two integrators, events,
bad curves.

References: the energy identity of the model at gamma = 1 (module notes of
flexbarrier.interaction: every term integrated alongside the state); the report's quasi-static
balance F_B = F_A - F_D (Section 6.1, eqs. 6.3a and 6.6) for a very stiff barrier; the
solve_ivp solution for the fixed-step integrator.
"""

import math

import numpy as np
import pytest

from flexbarrier.interaction import BarrierCurve, BarrierCurveError, interaction_fixed_step, interaction_ivp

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
        assert np.interp(ts + 2.0, h["time_s"], h["barrier_force_kN"] * 1e3) < 0.01 * 218.7e3   # held by the deposit
    assert gaps[1] < 0.2 * gaps[0] and gaps[2] < 0.2 * gaps[1] and gaps[2] < 0.005 * 218.7e3
    # a rigid barrier does no work: the closed-form 2,322 kJ (6.13a) is a statement of conservatism
    assert works[2] < works[1] < works[0] and works[2] < 1e-4 * 2322e3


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
