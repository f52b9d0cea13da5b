"""Time-marching solver: Tables B1/B2 row by row, convergence orders, hydrographs.

Reference values: tests/data/table_b1.csv and table_b2.csv are Tables B1 and B2 of the
report copied verbatim (lines cited in their headers), compared at the printed precision;
the closed forms of Section 6 (flexbarrier.pileup_lo2000, flexbarrier.physics.runup, themselves
checked against quad in test_closed_forms_vs_quad.py); and an independent solve_ivp
integration of the generalised rate equations for a non-constant hydrograph.
"""

import csv
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from flexbarrier import pileup_hubl2009, pileup_lo2000, runup, runup_impact_velocity
from flexbarrier.errors import HydrographError
from flexbarrier.io import read_hydrograph
from flexbarrier.physics.hydrograph import Hydrograph
from flexbarrier.physics.timemarch import march

DATA = Path(__file__).resolve().parents[1] / "data"
A2 = dict(volume=300.0, density=1800.0, velocity=9.0, depth=0.5, discharge=13.5,
          basal_friction_angle=11.0, deposit_angle=11.0, path_angle=0.0)
B2 = dict(A2, ramp_friction_angle=0.0)   # Table B2 is computed with ramp friction 0


def read_table(name):
    with open(DATA / name) as fh:
        rows = [r for r in csv.reader(line for line in fh if not line.startswith("#"))]
    return rows[0], rows[1:]


def assert_printed(value, printed, label):
    """value agrees with the printed string to its last printed digit."""
    decimals = len(printed.split(".")[1]) if "." in printed else 0
    assert abs(value - float(printed)) <= 0.5 * 10**-decimals + 1e-9, (label, value, printed)


def assert_table(r, name):
    """Every printed cell of a report table (time and columns; '--' is an empty cell, NaN here)."""
    header, rows = read_table(name)
    assert len(r.time) == len(rows)
    for k, row in enumerate(rows):
        for col, printed in zip(header, row):
            value = r.time[k] if col == "time_s" else r.columns[col][k]
            if printed == "--":
                assert math.isnan(value), (k, col)
            else:
                assert_printed(value, printed, (k, col))


def test_table_b1_rows():
    r = march(A2, "pile-up-lo2000", dt=0.2, t_max=7.0, scheme="report")
    assert_table(r, "table_b1.csv")
    # Table B1 [G]: 2321.81 kJ at 4.8 s (note [G] prints 4724 kJ: erratum E9)
    assert round(r.design_energy / 1e3, 2) == 2321.81 and round(r.duration, 2) == 4.8
    assert r.status == "complete"
    assert r.after_impact[: 25].sum() == 0 and r.after_impact[25:].all()   # rows after 4.8 s flagged


def test_table_b2_rows():
    r = march(B2, "run-up", dt=0.5, t_max=15.5, scheme="report")
    assert_table(r, "table_b2.csv")
    assert round(r.design_energy / 1e3) == 3466          # Table B2 final total, [F]
    # B2's analytic rows: 3196 kJ, 9.74 s, 4.13 m (eqs. 6.20, 6.21, 6.18)
    closed = runup(300.0, 1800.0, 9.0, 0.5, 13.5, 11.0, 0.0, 0.0)
    assert round(closed.energy / 1e3) == 3196 and round(closed.runup_height, 2) == 4.13


def test_b6_general_form_erratum_e11():
    # B.6 as printed: U_t^2 = U0^2 - 2 g h_t (1 + mu / tan(theta + alpha)). From 6.16 the factor
    # is (sin theta + mu cos theta) / sin(theta + alpha): the same at alpha = 0 only.
    t, U, h, th, mu_deg = 2.0, 9.0, 0.5, 11.0, 8.0
    mu = math.tan(math.radians(mu_deg))
    for alpha in (0.0, 10.0):
        c = math.radians(th + alpha)
        ht = math.sqrt(2 * U * h * math.tan(c) * t)
        printed = math.sqrt(U**2 - 2 * 9.81 * ht * (1 + mu / math.tan(c)))
        general = runup_impact_velocity(t, U, h, th, alpha, mu_deg)
        if alpha == 0.0:
            assert general == pytest.approx(printed, rel=1e-12)
        else:
            assert abs(general - printed) > 0.05
    # The march uses the general form: at alpha = 10 deg it ends at T_s of eq. 6.17.
    x = dict(A2, path_angle=10.0, ramp_friction_angle=mu_deg)
    r = march(x, "run-up", dt=0.05, t_max=20.0)
    closed = runup(300.0, 1800.0, 9.0, 0.5, 13.5, 11.0, 10.0, mu_deg)
    assert r.duration == pytest.approx(closed.duration, rel=1e-10)
    assert r.design_energy == pytest.approx(closed.energy, rel=1e-10)


@pytest.mark.parametrize("mech, closed", [
    ("pile-up-lo2000", lambda x: pileup_lo2000(x["volume"], 1800.0, 9.0, 13.5, 11.0, x["path_angle"])),
    ("pile-up-hubl2009", lambda x: pileup_hubl2009(x["volume"], 1800.0, 9.0, 0.5, 13.5, 11.0, x["path_angle"])),
])
@pytest.mark.parametrize("volume, path", [(300.0, 0.0), (40.0, 0.0), (300.0, 14.0)])
def test_default_scheme_exact_at_constant_inflow(mech, closed, volume, path):
    # The pile-up rate is linear in t at constant inflow: the clipped trapezoid with the
    # end of impact interpolated is exact, whatever the grid (incl. V/Q0 and steep channels).
    x = dict(A2, volume=volume, path_angle=path)
    ref = closed(x)
    for dt in (0.7, 0.13):
        r = march(x, mech, dt=dt, t_max=30.0)
        assert r.design_energy == pytest.approx(ref.energy, rel=1e-11)
        assert r.duration == pytest.approx(ref.duration, rel=1e-11)


def _errors(x, mech, scheme, dts, exact):
    return np.array([abs(march(x, mech, dt=dt, t_max=30.0, scheme=scheme).design_energy - exact)
                     for dt in dts])


@pytest.mark.slow   # fine time steps, a few seconds
def test_runup_convergence_orders():
    # Analysis: left sum of a rate ~ e0 - K sqrt(t): first order; trapezoid: the sqrt(t) at
    # t = 0 limits it to order 1.5; product integration: exact at constant inflow.
    exact = runup(300.0, 1800.0, 9.0, 0.5, 13.5, 11.0, 0.0, 0.0).energy
    dts = np.array([0.4, 0.2, 0.1, 0.05, 0.025])
    for scheme, order in (("report", 1.0), ("trapezoid", 1.5)):
        err = _errors(B2, "run-up", scheme, dts, exact)
        slope = np.polyfit(np.log(dts), np.log(err), 1)[0]
        assert slope == pytest.approx(order, abs=0.1), (scheme, slope, err)
    err = _errors(B2, "run-up", "product", dts, exact)
    assert np.all(err <= 1e-10 * exact)


def test_pileup_report_scheme_error_is_grid_placement():
    # Table B1's scheme evaluates B.4 on the grid, so its design energy misses E(T_s) by
    # e_A delta^2 / (2 T_s), delta = distance from T_s to the nearest grid point: order 2.
    ref = pileup_lo2000(300.0, 1800.0, 9.0, 13.5, 11.0)
    e_a = 0.5 * 1800.0 * 13.5 * 81.0
    for dt in (0.2, 0.3, 0.07):
        r = march(A2, "pile-up-lo2000", dt=dt, t_max=8.0, scheme="report")
        delta = np.min(np.abs(np.arange(0, 8.0 + dt / 2, dt) - ref.duration))
        assert ref.energy - r.design_energy == pytest.approx(e_a * delta**2 / (2 * ref.duration), rel=1e-8)


# ------------------------------------------------------------------ hydrographs
SURGE = Hydrograph(time=[0.0, 3.0, 8.0, 14.0], velocity=[4.0, 11.0, 7.0, 2.0],
                   depth=[0.2, 0.9, 0.6, 0.1], discharge=[1.0, 22.0, 12.0, 0.5])


def _reference(hyd, mech, volume, phi, theta, alpha, phi_r, gamma=1.0, rho=1800.0, wedge_width=None):
    """Independent solve_ivp of the generalised rate equations (module notes of timemarch); with
    ``wedge_width`` the run-up wedge holds V_a / w_b per unit width instead of int U h dt."""
    g = 9.81
    U = lambda t: np.interp(t, hyd.time, hyd.velocity)  # noqa: E731
    H = lambda t: np.interp(t, hyd.time, hyd.depth)  # noqa: E731
    Q = lambda t: np.interp(t, hyd.time, hyd.discharge)  # noqa: E731
    d = math.tan(math.radians(phi)) * math.cos(math.radians(alpha)) - math.sin(math.radians(alpha))
    c = math.radians(theta + alpha)
    s = math.sin(math.radians(theta)) + math.tan(math.radians(phi_r)) * math.cos(math.radians(theta))

    def rhs(t, y):
        va, area, _ = y
        u, h, q = U(t), H(t), Q(t)
        if mech == "run-up":
            ut2 = u * u - 2 * g * math.sqrt(max(2 * math.tan(c) * area, 0.0)) * s / math.sin(c)
            rate = 0.5 * rho * q * max(ut2, 0.0)
        else:
            gam = 5 * (g * h) ** 0.6 * u ** -1.2 if mech == "pile-up-hubl2009" else gamma
            rate = 0.5 * rho * q * u * u - d * rho * g * va * u / (2 * gam)
            rate = min(max(rate, 0.0), 0.5 * rho * q * u * u)
        return [q, u * h if wedge_width is None else q / wedge_width, rate]

    spent = lambda t, y: y[0] - volume  # noqa: E731
    spent.terminal = True
    y = [0.0, 0.0, 0.0]
    for t0, t1 in zip(hyd.time[:-1], hyd.time[1:]):   # restart at the rows: the inflow has kinks
        sol = solve_ivp(rhs, (t0, t1), y, method="DOP853", rtol=1e-12, atol=1e-8, events=spent)
        y = sol.y[:, -1]
        if sol.status == 1:
            break
    return y[2]


@pytest.mark.slow   # fine time steps, a few seconds
@pytest.mark.parametrize("mech", ["pile-up-lo2000", "pile-up-hubl2009", "run-up"])
@pytest.mark.parametrize("volume", [1e4, 120.0])       # hydrograph-limited, volume-limited
def test_surge_against_solve_ivp(mech, volume):
    x = dict(A2, volume=volume, basal_friction_angle=20.0, deposit_angle=14.0, path_angle=3.0,
             ramp_friction_angle=6.0)
    ref = _reference(SURGE, mech, min(volume, SURGE.total_volume), 20.0, 14.0, 3.0, 6.0)
    r = march(x, mech, dt=0.002, t_max=15.0, hydrograph=SURGE)
    # second order, error ~ 0.08 dt^2 relative here (measured: 2.0e-6 at dt = 0.005, 8e-8 at 0.001)
    assert r.design_energy == pytest.approx(ref, rel=1e-6)
    assert r.status == "complete"
    assert r.warnings and "differ by more than 1 %" in r.warnings[0]   # 1e4 and 120 vs 157 m^3


@pytest.mark.slow   # fine time steps, a few seconds
def test_held_discharge_wedge_fills_the_barrier_width(wb=2.0):
    """Issue 16: with the discharge held the surge's flow width Q/(U h) runs from 1.25 to 27 m; given
    the barrier's width the wedge holds V_a / w_b per unit width (reference: solve_ivp, same rule)."""
    x = dict(A2, volume=1e4, basal_friction_angle=20.0, deposit_angle=14.0, path_angle=3.0,
             ramp_friction_angle=6.0)
    ref = _reference(SURGE, "run-up", SURGE.total_volume, 20.0, 14.0, 3.0, 6.0, wedge_width=wb)
    r = march(dict(x, barrier_width=wb), "run-up", dt=0.002, t_max=15.0, hydrograph=SURGE)
    assert r.design_energy == pytest.approx(ref, rel=1e-6)
    # the deposit height at the end of the impact is the wedge of what has arrived by then over the
    # barrier's width (6.18 with V_a(T) / w_b)
    c = math.radians(17.0)
    va = float(SURGE.cumulative(r.duration)[0])
    assert r.runup_height == pytest.approx(math.sqrt(2 * math.tan(c) * va / wb), rel=1e-9)
    # and it differs from the flow-width wedge, which the scene without a barrier width keeps
    flow = march(x, "run-up", dt=0.01, t_max=15.0, hydrograph=SURGE)    # (error ~1e-5 at this step)
    assert flow.runup_height != pytest.approx(r.runup_height, rel=1e-3)
    assert flow.design_energy != pytest.approx(r.design_energy, rel=1e-3)
    # a barrier height that the wedge reaches stops the inflow there (eq. 6.22 with V_a / w_b)
    h_b = 0.5 * r.runup_height
    capped = march(dict(x, barrier_width=wb, barrier_height=h_b), "run-up", dt=0.01, t_max=15.0, hydrograph=SURGE)
    assert capped.runup_height == pytest.approx(h_b, rel=1e-9)


def test_no_volume_warning_when_they_agree():
    r = march(dict(A2, volume=SURGE.total_volume), "run-up", dt=0.05, t_max=15.0, hydrograph=SURGE)
    assert r.warnings == ()


def test_second_surge_is_not_lost():
    # Two surges: the deposit holds after the first (rate <= 0), the second adds energy again.
    two = Hydrograph(time=[0, 2, 4, 10, 12, 14], velocity=[9, 9, 0.5, 0.5, 14, 14],
                     depth=[0.5, 0.5, 0.05, 0.05, 0.8, 0.8], discharge=[13.5, 13.5, 0.1, 0.1, 30, 30])
    x = dict(A2, volume=1e4)
    r = march(x, "pile-up-lo2000", dt=0.01, t_max=14.0, hydrograph=two)
    first = march(x, "pile-up-lo2000", dt=0.01, t_max=9.0, hydrograph=two)
    assert r.design_energy > 1.2 * first.design_energy and r.duration > 10.0
    ref = _reference(two, "pile-up-lo2000", two.total_volume, 11.0, 11.0, 0.0, 11.0)
    assert r.design_energy == pytest.approx(ref, rel=1e-5)


def test_constant_hydrograph_reproduces_constant_inflow():
    flat = Hydrograph(time=[0.0, 50.0], velocity=[9.0, 9.0], depth=[0.5, 0.5], discharge=[13.5, 13.5])
    for mech in ("pile-up-lo2000", "pile-up-hubl2009", "run-up"):
        a = march(A2, mech, dt=0.1, t_max=30.0)
        b = march(A2, mech, dt=0.1, t_max=30.0, hydrograph=flat)
        assert b.design_energy == pytest.approx(a.design_energy, rel=1e-12)
        assert b.duration == pytest.approx(a.duration, rel=1e-12)
    # width held: same flow
    wide = Hydrograph(time=[0.0, 50.0], velocity=[9.0, 9.0], depth=[0.5, 0.5], width=[3.0, 3.0])
    c = march(A2, "run-up", dt=0.1, t_max=30.0, hydrograph=wide)
    assert c.design_energy == pytest.approx(march(A2, "run-up", dt=0.1, t_max=30.0).design_energy, rel=1e-12)


@pytest.mark.slow   # fine time steps, a few seconds
def test_smooth_hydrograph_second_order():
    # Default scheme on a non-constant inflow: second order (measured against a fine grid).
    t = np.linspace(0, 12, 25)
    smooth = Hydrograph(time=t, velocity=9 + 2 * np.sin(t / 3), depth=0.5 + 0.1 * np.cos(t / 4),
                        discharge=13.5 + 3 * np.sin(t / 5))
    x = dict(A2, volume=1e4, ramp_friction_angle=4.0)
    for mech in ("run-up", "pile-up-lo2000"):
        fine = march(x, mech, dt=0.0025, t_max=12.0, hydrograph=smooth).design_energy  # err / 400
        dts = np.array([0.4, 0.2, 0.1, 0.05])
        err = np.array([abs(march(x, mech, dt=dt, t_max=12.0, hydrograph=smooth).design_energy - fine)
                        for dt in dts])
        slope = np.polyfit(np.log(dts), np.log(err), 1)[0]
        assert slope > 1.8, (mech, slope, err)


def test_scaled_hydrograph_per_sample():
    # Uncertain velocity and depth scale the hydrograph; with width held Q scales with both.
    wide = Hydrograph(time=[0.0, 50.0], velocity=[9.0, 9.0], depth=[0.5, 0.5], width=[3.0, 3.0])
    ku, kh = np.array([0.8, 1.0, 1.3]), np.array([1.1, 1.0, 0.7])
    r = march(A2, "run-up", dt=0.05, t_max=60.0, hydrograph=wide, velocity_scale=ku, depth_scale=kh)
    closed = runup(300.0, 1800.0, 9.0 * ku, 0.5 * kh, 9.0 * ku * 0.5 * kh * 3.0, 11.0, 0.0, 11.0)
    np.testing.assert_allclose(r.design_energy, closed.energy, rtol=1e-10)
    assert r.columns == {} and r.after_impact is None       # no series kept for many samples


def test_t_max_reported_and_volume_conserved():
    r = march(A2, "pile-up-lo2000", dt=0.2, t_max=3.0)
    assert r.status == "t_max reached" and "increase t_max" in r.message and not r.success
    r = march(dict(A2, volume=40.0, path_angle=20.0), "pile-up-lo2000", dt=0.25, t_max=10.0)
    assert np.max(r.columns["deposit_volume_m3"]) == pytest.approx(40.0)   # never more than arrived
    assert r.columns["deposit_volume_m3"][-1] <= 40.0 + 1e-12


@pytest.mark.slow   # fine time steps, a few seconds
def test_vectorised_matches_loop():
    rng = np.random.default_rng(3)
    n = 20
    x = dict(A2, velocity=rng.uniform(3, 14, n), depth=rng.uniform(0.2, 1.5, n),
             basal_friction_angle=rng.uniform(5, 30, n))
    for mech in ("pile-up-hubl2009", "run-up"):
        rv = march(x, mech, dt=0.1, t_max=40.0)
        for i in range(n):
            xi = {k: (v[i] if np.ndim(v) else v) for k, v in x.items()}
            assert march(xi, mech, dt=0.1, t_max=40.0).design_energy == pytest.approx(rv.design_energy[i], rel=1e-13)


# ------------------------------------------------------------------ bad hydrographs
@pytest.mark.parametrize("body, message", [
    ("time_s,velocity,depth,discharge\n0,9,0.5,13\n2,9,0.5,13\n1,9,0.5,13\n", "must increase strictly (row 3)"),
    ("time_s,velocity,depth,discharge\n0,9,0.5,13\n2,9,-0.5,13\n", "hydrograph.depth: must be >= 0 (row 2), got -0.5"),
    ("time_s,velocity,discharge\n0,9,13\n2,9,13\n", "missing column 'depth'"),
    ("", "is empty"),
    ("time_s,velocity,depth,discharge\n", "has a header but no rows"),
    ("time_s,velocity,depth,width,discharge\n0,9,0.5,3,13\n", "exactly one of the columns"),
    ("time_s,velocity,depth,discharge\n0,9,abc,13\n", "depth, row 2: must be a number, got 'abc'"),
    ("time_s,velocity,depth,discharge,temp\n0,9,1,13,3\n", "column 'temp': unknown column"),
    ("time_s,velocity,depth,discharge\n1,9,0.5,13\n2,9,0.5,13\n", "must start at 0"),
    ("time_s,velocity,depth,discharge\n0,9,0.5,13\n", "needs at least two rows"),
])
def test_bad_hydrographs(tmp_path, body, message):
    f = tmp_path / "h.csv"
    f.write_text(body)
    with pytest.raises(HydrographError, match=None) as exc:
        read_hydrograph(f)
    assert message in str(exc.value) and "\n" not in str(exc.value)


def test_hydrograph_cumulative_exact():
    # Width held: Q = U h w is cubic between rows; Simpson's rule integrates it exactly.
    h = Hydrograph(time=[0.0, 2.0, 5.0], velocity=[1.0, 3.0, 2.0], depth=[0.5, 1.0, 0.2], width=[2.0, 4.0, 3.0])
    from scipy.integrate import quad
    for t in (0.7, 2.0, 4.1, 5.0, 9.0):
        vq, va = h.cumulative(t)
        f = lambda s: np.prod([np.interp(s, h.time, c) for c in (h.velocity, h.depth, h.width)])  # noqa: E731
        assert vq == pytest.approx(quad(f, 0, min(t, 5.0), points=[2.0], epsabs=0, epsrel=1e-13)[0], rel=1e-12)
    assert h.time_of(0, h.total_volume / 2) == pytest.approx(
        __import__("scipy.optimize").optimize.brentq(lambda s: h.cumulative(s)[0] - h.total_volume / 2, 0, 5),
        rel=1e-12)
