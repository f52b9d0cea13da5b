"""The static load of the retained deposit (issue 16): its closed form, and the Section 7 model
at rest against it."""

import math

import numpy as np
import pytest

from flexbarrier import BarrierCurve, interaction_batch, interaction_ivp
from flexbarrier.physics.static import deposit_height, static_load

RHO, G = 1800.0, 9.81


def wedge_force(volume, width, angle_deg, height=math.inf, k=1.0):
    """Independent closed form: a wedge of cross-section h^2 / (2 tan(angle)) holds V / w_b, so
    h = sqrt(2 V tan(angle) / w_b), capped by the barrier height; the force is 1/2 K rho g h^2 w_b."""
    h = min(math.sqrt(2 * volume * math.tan(math.radians(angle_deg)) / width), height)
    return 0.5 * k * RHO * G * h * h * width


def test_closed_form_against_the_wedge():
    for v, w, a, hb, k in [(300, 3, 11, 5, 1.0), (300, 3, 11, math.inf, 0.5), (50, 8, 30, 2, 0.7),
                           (1e4, 20, 5, 6, 1.0)]:
        assert static_load(v, RHO, w, a, 0.0, hb, k) == pytest.approx(wedge_force(v, w, a, hb, k), rel=1e-12)
    # the path angle adds to the surface angle (the wedge of eq. 6.18)
    assert deposit_height(100, 2, 10, 5) == pytest.approx(deposit_height(100, 2, 15, 0), rel=1e-12)
    # vectorised, with NaN for a width that is not > 0
    h = deposit_height(np.array([300.0, 300.0]), np.array([3.0, 0.0]), 11.0)
    assert np.isfinite(h[0]) and np.isnan(h[1])


RIGID = BarrierCurve([0.0, 1.0], [0.0, 1e7])        # 10^7 N/m: a rigid wall, to within 0.1 m


@pytest.mark.parametrize("k", [1.0, 0.5])
def test_deposit_at_rest_behind_a_rigid_barrier_carries_the_static_load(k):
    """Frictionless base (mu = 0) and a level bed: at rest the barrier holds exactly the earth
    pressure of the wedge (K = 1 is the hydrostatic load at the bulk density)."""
    x = dict(volume=300.0, density=RHO, velocity=9.0, depth=0.5, width=3.0, basal_friction_angle=0.0,
             deposit_angle=11.0, path_angle=0.0, earth_pressure_coefficient=k)
    r = interaction_ivp(x, RIGID, barrier_mass=2000.0, damping=3e6, t_max=60.0, v_rest=1e-7)
    assert r.status == "at rest", r.message
    expected = wedge_force(300.0, 3.0, 11.0, k=k)
    assert r.static_force == pytest.approx(expected, rel=1e-9)
    assert float(RIGID(r.final_deflection)) == pytest.approx(expected, rel=1e-5)
    # the energy balance closes with the static load's work booked on its own
    assert r.static_work > 0 and abs(r.energy_residual) < 1e-5


def test_a_full_barrier_is_capped_at_its_height():
    """Issue 16: a full 5 m x 3 m barrier at K = 1 takes 1/2 rho g H^2 w_b = 662 kN."""
    x = dict(volume=300.0, density=RHO, velocity=9.0, depth=0.5, width=3.0, basal_friction_angle=0.0,
             deposit_angle=11.0, path_angle=0.0, earth_pressure_coefficient=1.0)
    r = interaction_ivp(x, RIGID, barrier_mass=2000.0, damping=3e6, t_max=60.0, v_rest=1e-7,
                        barrier_height=5.0)
    assert r.static_force == pytest.approx(0.5 * RHO * G * 25 * 3, rel=1e-9)
    assert float(RIGID(r.final_deflection)) == pytest.approx(0.5 * RHO * G * 25 * 3, rel=1e-5)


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
