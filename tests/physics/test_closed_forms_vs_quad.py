"""Each closed form against scipy.integrate.quad of the rate equation it comes from.

Pile-up: E_B = integral of eq. 6.10 from 0 to T; run-up: integral of eq. 6.16. The
durations are found independently, as the root of the rate (brentq) or V/Q0 or the
time at which eq. 6.18 reaches H_B.
"""

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq

from flexbarrier import (
    hubl2009_coefficient,
    pileup_energy_rate,
    pileup_hubl2009,
    pileup_lo2000,
    runup,
    runup_deposit_height,
    runup_energy_rate,
)
from flexbarrier.physics._common import BARRIER_HEIGHT, LUMPED_MASS, NO_LIMIT, VOLUME

RHO = 1800.0


def _pileup_reference(V, U, Q, phi, theta, gamma):
    rate = lambda t: pileup_energy_rate(t, RHO, U, Q, phi, theta, gamma)  # noqa: E731
    volume_time = V / Q
    if rate(volume_time) > 0:
        t_end = volume_time
    else:
        t_end = brentq(rate, 0.0, volume_time, xtol=1e-14, rtol=1e-14)
    energy = quad(rate, 0.0, t_end, epsabs=0, epsrel=1e-12)[0]
    return t_end, min(energy, 0.5 * RHO * V * U**2)


@pytest.mark.parametrize("V, U, Q, phi, theta, gamma, limit", [
    (300.0, 9.0, 13.5, 11.0, 0.0, 1.0, NO_LIMIT),     # A.2
    (300.0, 9.0, 13.5, 11.0, 5.0, 2.0, NO_LIMIT),     # inclined channel, gamma = 2
    (40.0, 9.0, 13.5, 11.0, 0.0, 1.0, VOLUME),        # V/Q0 = 2.96 s < T_s = 4.72 s
    (300.0, 12.0, 30.0, 20.0, 10.0, 3.0, VOLUME),
    (300.0, 9.0, 13.5, 11.0, 15.0, 1.0, LUMPED_MASS),  # steeper than phi: no net resistance
])
def test_pileup_lo_against_quad(V, U, Q, phi, theta, gamma, limit):
    r = pileup_lo2000(V, RHO, U, Q, phi, theta, gamma)
    t_end, energy = _pileup_reference(V, U, Q, phi, theta, gamma)
    assert r.duration == pytest.approx(t_end, rel=1e-10)
    assert r.energy == pytest.approx(energy, rel=1e-10)
    assert r.limit == limit


@pytest.mark.parametrize("V, U, h, Q, phi, theta", [
    (300.0, 9.0, 0.5, 13.5, 11.0, 0.0),
    (30.0, 9.0, 0.5, 13.5, 11.0, 0.0),   # volume binds
    (300.0, 4.0, 1.5, 20.0, 25.0, 8.0),
])
def test_pileup_hubl_against_quad(V, U, h, Q, phi, theta):
    # Eq. 6.10b is 6.10a with gamma = 5 Fr^-1.2.
    r = pileup_hubl2009(V, RHO, U, h, Q, phi, theta)
    t_end, energy = _pileup_reference(V, U, Q, phi, theta, hubl2009_coefficient(U, h))
    assert r.duration == pytest.approx(t_end, rel=1e-10)
    assert r.energy == pytest.approx(energy, rel=1e-10)


def test_pileup_closed_form_613a():
    # Uncapped: E_B = gamma rho Q0 U0^3 / (4 (mu cos - sin) g), eq. 6.13a, written out.
    V, U, Q, phi, theta, gamma = 1e6, 7.0, 10.0, 20.0, 5.0, 1.5
    d = math.tan(math.radians(phi)) * math.cos(math.radians(theta)) - math.sin(math.radians(theta))
    expected = gamma * RHO * Q * U**3 / (4 * d * 9.81)
    assert pileup_lo2000(V, RHO, U, Q, phi, theta, gamma).energy == pytest.approx(expected, rel=1e-12)


def test_pileup_closed_form_613b():
    V, U, h, Q, phi, theta = 1e6, 7.0, 0.8, 10.0, 20.0, 5.0
    d = math.tan(math.radians(phi)) * math.cos(math.radians(theta)) - math.sin(math.radians(theta))
    expected = 5 * RHO * Q * h**0.6 * U**1.8 / (4 * d * 9.81**0.4)   # eq. 6.13b
    ts = 5 * h**0.6 / (d * 9.81**0.4 * U**0.2)                      # eq. 6.11b
    r = pileup_hubl2009(V, RHO, U, h, Q, phi, theta)
    assert r.energy == pytest.approx(expected, rel=1e-12)
    assert r.duration == pytest.approx(ts, rel=1e-12)


def _runup_reference(V, U, h, Q, theta, alpha, phi_r, hb):
    rate = lambda t: runup_energy_rate(t, RHO, U, h, Q, theta, alpha, phi_r)  # noqa: E731
    candidates = [V / Q]
    if math.isfinite(hb):
        candidates.append(brentq(lambda t: runup_deposit_height(t, U, h, theta, alpha) - hb,
                                 0.0, 1e6, xtol=1e-14, rtol=1e-14))
    t_end = min(candidates)
    if rate(t_end) < 0:
        t_end = brentq(rate, 0.0, t_end, xtol=1e-14, rtol=1e-14)
    # The rate behaves as e0 - K sqrt(t): substitute t = s^2 so quad sees a smooth integrand.
    energy = quad(lambda s: 2 * s * rate(s * s), 0.0, math.sqrt(t_end), epsabs=0, epsrel=1e-12)[0]
    return t_end, energy


@pytest.mark.parametrize("V, U, h, Q, theta, alpha, phi_r, hb, limit", [
    (300.0, 9.0, 0.5, 13.5, 11.0, 0.0, 11.0, math.inf, NO_LIMIT),   # A.2, 6.19
    (300.0, 9.0, 0.5, 13.5, 11.0, 0.0, 0.0, math.inf, NO_LIMIT),    # A.2, 6.20
    (300.0, 9.0, 0.5, 13.5, 11.0, 10.0, 5.0, math.inf, NO_LIMIT),   # alpha > 0
    (100.0, 9.0, 0.5, 13.5, 11.0, 0.0, 0.0, math.inf, VOLUME),      # V/Q0 = 7.4 s < 9.74 s
    (150.0, 12.0, 0.4, 15.0, 8.0, 12.0, 3.0, math.inf, VOLUME),
    (300.0, 9.0, 0.5, 13.5, 11.0, 0.0, 0.0, 3.0, BARRIER_HEIGHT),   # H_B = 3 m < H_D = 4.13 m
    (300.0, 9.0, 0.5, 13.5, 11.0, 10.0, 11.0, 1.5, BARRIER_HEIGHT),
])
def test_runup_against_quad(V, U, h, Q, theta, alpha, phi_r, hb, limit):
    r = runup(V, RHO, U, h, Q, theta, alpha, phi_r, hb)
    t_end, energy = _runup_reference(V, U, h, Q, theta, alpha, phi_r, hb)
    assert r.duration == pytest.approx(t_end, rel=1e-9)
    assert r.energy == pytest.approx(energy, rel=1e-9)
    assert r.limit == limit
    assert r.runup_height == pytest.approx(runup_deposit_height(t_end, U, h, theta, alpha), rel=1e-9)


def test_runup_closed_forms_623_624():
    # Barrier lower than the run-up: eq. 6.23 written out, and 6.24 at mu = 0.
    V, U, h, Q, theta, alpha, hb = 1e6, 9.0, 0.5, 13.5, 11.0, 4.0, 2.0
    c = math.radians(theta + alpha)
    for phi_r in (0.0, 9.0):
        mu = math.tan(math.radians(phi_r))
        s = math.sin(math.radians(theta)) + mu * math.cos(math.radians(theta))
        e623 = (RHO * Q * U * hb**2 / (4 * h * math.tan(c))
                - RHO * 9.81 * Q * hb**3 / (3 * h * U * math.tan(c) * math.sin(c)) * s)
        r = runup(V, RHO, U, h, Q, theta, alpha, phi_r, hb)
        assert r.energy == pytest.approx(e623, rel=1e-12)
        assert r.duration == pytest.approx(hb**2 / (2 * U * h * math.tan(c)), rel=1e-12)  # 6.22
        if phi_r == 0.0:
            e624 = RHO * Q * hb**2 / (h * math.tan(c)) * (
                U / 4 - 9.81 * hb * math.sin(math.radians(theta)) / (3 * U * math.sin(c)))
            assert r.energy == pytest.approx(e624, rel=1e-12)


def test_runup_volume_bound_erratum_e7():
    # The bound printed after eq. 6.19 is rho V U0^2/2 - s rho g sin(c)/3 sqrt(8 h0 U0 V^3 /
    # (Q0 tan^3 c)); the integral of 6.16 to V/Q0 has 1/(cos c sqrt(tan c)) where the print
    # has sin c / tan^1.5 c: the print is off by cos^2(c) in the second term (erratum E7).
    V, U, h, Q, theta, alpha, phi_r = 60.0, 9.0, 0.5, 13.5, 11.0, 15.0, 11.0
    c = math.radians(theta + alpha)
    s = math.sin(math.radians(theta)) + math.tan(math.radians(phi_r)) * math.cos(math.radians(theta))
    r = runup(V, RHO, U, h, Q, theta, alpha, phi_r)
    assert r.limit == VOLUME
    _, integral = _runup_reference(V, U, h, Q, theta, alpha, phi_r, math.inf)
    printed = RHO * V * U**2 / 2 - s * RHO * 9.81 * math.sin(c) / 3 * math.sqrt(
        8 * h * U * V**3 / (Q * math.tan(c) ** 3))
    derived = RHO * V * U**2 / 2 - (2 / 3) * s * RHO * 9.81 / math.cos(c) * math.sqrt(
        2 * U * h * V**3 / (Q * math.tan(c)))
    assert r.energy == pytest.approx(integral, rel=1e-10)
    assert derived == pytest.approx(integral, rel=1e-10)
    assert abs(printed - integral) > 0.05 * integral       # the misprint is visibly off
    loss_printed = RHO * V * U**2 / 2 - printed
    loss_true = RHO * V * U**2 / 2 - integral
    assert loss_printed == pytest.approx(loss_true * math.cos(c) ** 2, rel=1e-10)


def test_vectorised_equals_scalar():
    rng = np.random.default_rng(1)
    n = 50
    V, U, h = rng.uniform(20, 500, n), rng.uniform(0.5, 15, n), rng.uniform(0.2, 2, n)
    Q, phi, th = rng.uniform(2, 40, n), rng.uniform(5, 35, n), rng.uniform(0, 20, n)
    al, hb = rng.uniform(0, 20, n), rng.uniform(1, 8, n)
    rv = runup(V, RHO, U, h, Q, th, al, phi, hb)
    pv = pileup_lo2000(V, RHO, U, Q, phi, al, 1.3)
    for i in range(n):
        rs = runup(V[i], RHO, U[i], h[i], Q[i], th[i], al[i], phi[i], hb[i])
        ps = pileup_lo2000(V[i], RHO, U[i], Q[i], phi[i], al[i], 1.3)
        assert isinstance(rs.energy, float) and isinstance(ps.duration, float)
        assert rv.energy[i] == rs.energy and rv.duration[i] == rs.duration
        assert pv.energy[i] == ps.energy and rv.limit[i] == rs.limit
