"""Property tests over wide parameter ranges (hypothesis).

Invariants that follow from the report's equations: every public mechanism gives
finite, non-negative energy never above the lumped mass rho V U0^2/2 (Section 6.1),
energy non-decreasing in U0, and no jump across mu cos(theta) - sin(theta) = 0 or
across H_B = H_D.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flexbarrier import (
    lumped_mass_energy,
    pileup_hubl2009,
    pileup_lo2000,
    runup,
    wartmann_salzmann,
)

volume = st.floats(1e-3, 1e7)
density = st.floats(500.0, 3000.0)
velocity = st.floats(0.0, 100.0)
positive_velocity = st.floats(1e-3, 100.0)
depth = st.floats(1e-3, 20.0)
discharge = st.floats(1e-3, 1e5)
friction = st.floats(0.0, 89.0)
gamma = st.floats(0.1, 10.0)
hb = st.one_of(st.just(math.inf), st.floats(1e-2, 100.0))

SETTINGS = settings(max_examples=300, deadline=None)


def _all(V, rho, U, h, Q, phi, th, al, phr, g, H):
    return [
        pileup_lo2000(V, rho, U, Q, phi, al, g),
        pileup_hubl2009(V, rho, U, h, Q, phi, al),
        runup(V, rho, U, h, Q, th, al, phr, H),
        wartmann_salzmann(V, rho, U, Q),
    ]


@SETTINGS
@given(volume, density, velocity, depth, discharge, friction, st.floats(0.0, 89.0),
       st.floats(0.0, 89.0), friction, gamma, hb)
def test_finite_nonnegative_and_below_lumped_mass(V, rho, U, h, Q, phi, th, al, phr, g, H):
    if th + al >= 90.0:
        al = 89.9 - th
    bound = lumped_mass_energy(V, rho, U)
    for r in _all(V, rho, U, h, Q, phi, th, al, phr, g, H):
        assert math.isfinite(r.energy) and math.isfinite(r.duration)
        assert 0.0 <= r.energy <= bound * (1 + 1e-12)
        assert 0.0 <= r.duration <= V / Q * (1 + 1e-12) or U == 0.0
        if r.runup_height is not None:
            assert math.isfinite(r.runup_height) and r.runup_height >= 0.0
            assert r.runup_height <= H * (1 + 1e-12)


@SETTINGS
@given(volume, density, positive_velocity, st.floats(1.0001, 3.0), depth, discharge, friction,
       st.floats(0.0, 60.0), st.floats(0.0, 29.0), friction, gamma, hb)
def test_energy_nondecreasing_in_velocity(V, rho, U, ratio, h, Q, phi, th, al, phr, g, H):
    # Discharge held: U0 enters e_A, T_s and the run-up losses; every branch grows with U0.
    low = _all(V, rho, U, h, Q, phi, th, al, phr, g, H)
    high = _all(V, rho, U * ratio, h, Q, phi, th, al, phr, g, H)
    for a, b in zip(low, high):
        assert b.energy >= a.energy * (1 - 1e-12)


@SETTINGS
@given(volume, density, positive_velocity, st.floats(1.0001, 3.0), depth, st.floats(0.1, 100.0),
       friction, st.floats(0.0, 60.0), st.floats(0.0, 29.0), friction, gamma)
def test_energy_nondecreasing_in_velocity_width_held(V, rho, U, ratio, h, w, phi, th, al, phr, g):
    # Width held: Q0 = U0 h0 w grows with U0 too (E ~ U^4 pile-up, U^6 run-up).
    low = _all(V, rho, U, h, U * h * w, phi, th, al, phr, g, math.inf)
    high = _all(V, rho, U * ratio, h, U * ratio * h * w, phi, th, al, phr, g, math.inf)
    for a, b in zip(low, high):
        assert b.energy >= a.energy * (1 - 1e-12)


@SETTINGS
@given(volume, density, positive_velocity, depth, discharge, st.floats(1.0, 60.0), gamma)
def test_pileup_continuous_across_zero_net_resistance(V, rho, U, h, Q, phi, g):
    # mu cos(theta) - sin(theta) = 0 at theta = phi. Above it the energy is the lumped mass;
    # below it E = lumped (1 - y/2) with y ~ (phi - theta) g V / (Q gamma U cos phi) -> 0, so
    # the gap must shrink linearly with the distance to phi, down to the rounding of
    # mu cos(theta) - sin(theta) itself (a few ulp, amplified by g V / (Q gamma U)).
    lumped = lumped_mass_energy(V, rho, U)
    for f, coeff in ((lambda th: pileup_lo2000(V, rho, U, Q, phi, th, g).energy, g),
                     (lambda th: pileup_hubl2009(V, rho, U, h, Q, phi, th).energy,
                      5 * (9.81 * h) ** 0.6 * U ** -1.2)):
        k = 9.81 * (V / Q) / (coeff * U)                     # dy / d(angle) [1/rad], roughly
        noise = lumped * 1e-15 * k + 1e-12 * lumped
        assert abs(f(phi + 1e-6) - lumped) <= noise            # no net resistance: the cap
        far = min(1e-4, math.degrees(0.1 / k))                # keep y <= 0.1: the linear regime
        gap_far, gap_near = (lumped - f(phi - far), lumped - f(phi - far / 100))
        assert -noise <= gap_near <= 0.02 * gap_far + noise   # linear approach from below


@SETTINGS
@given(volume, density, positive_velocity, depth, discharge, st.floats(1.0, 45.0),
       st.floats(0.0, 40.0), friction, st.floats(1e-9, 1e-6))
def test_runup_continuous_across_barrier_height(V, rho, U, h, Q, th, al, phr, eps):
    tall = runup(V, rho, U, h, Q, th, al, phr)
    hd = tall.runup_height
    if not hd > 0:
        return
    below = runup(V, rho, U, h, Q, th, al, phr, hd * (1 - eps))
    above = runup(V, rho, U, h, Q, th, al, phr, hd * (1 + eps))
    for r in (below, above):
        assert r.energy == pytest.approx(tall.energy, rel=1e-5, abs=1e-300)
        assert r.duration == pytest.approx(tall.duration, rel=1e-5, abs=1e-300)


def test_extremes_are_finite_and_documented():
    V, rho, Q = 300.0, 1800.0, 13.5
    # U0 -> 0: the energy vanishes, continuously.
    for U in (0.0, 1e-300, 1e-12):
        for r in (pileup_lo2000(V, rho, U, Q, 11.0), pileup_hubl2009(V, rho, U, 0.5, Q, 11.0),
                  runup(V, rho, U, 0.5, Q, 11.0, 0.0, 11.0)):
            assert r.energy == pytest.approx(0.0, abs=1e-6) and math.isfinite(r.duration)
    # h0 -> 0 (at fixed Q0): run-up T_s ~ 1/h0 grows until the volume binds; E -> lumped mass.
    r = runup(V, rho, 9.0, 1e-12, Q, 11.0, 0.0, 11.0)
    assert r.limit == 1 and r.energy == pytest.approx(lumped_mass_energy(V, rho, 9.0), rel=1e-4)
    # Hübl pile-up: gamma_H = 5 Fr^-1.2 ~ h0^0.6, so E_B (T_s binding) scales as h0^0.6 -> 0.
    thin, a2 = (pileup_hubl2009(V, rho, 9.0, d, Q, 11.0).energy for d in (1e-12, 0.5))
    assert thin == pytest.approx(a2 * (1e-12 / 0.5) ** 0.6, rel=1e-9)
    # theta -> 0 with mu = 0 (and alpha = 0): nothing slows the debris, E -> lumped mass.
    lm = lumped_mass_energy(V, rho, 9.0)
    for th in (0.0, 1e-12, 1e-6):
        r = runup(V, rho, 9.0, 0.5, Q, th, 0.0, 0.0)
        assert math.isfinite(r.energy) and r.energy == pytest.approx(lm, rel=1e-2)
    # theta = alpha = 0 with mu > 0: a flat wedge stops the debris at once.
    assert runup(V, rho, 9.0, 0.5, Q, 0.0, 0.0, 11.0).energy == 0.0
    # Very large U0: finite, volume-limited, below the lumped mass.
    for r in (pileup_lo2000(V, rho, 1e8, Q, 11.0), runup(V, rho, 1e8, 0.5, Q, 11.0, 0.0, 11.0),
              pileup_hubl2009(V, rho, 1e8, 0.5, Q, 11.0)):
        assert math.isfinite(r.energy) and r.energy <= lumped_mass_energy(V, rho, 1e8)


def test_arrays_of_a_million_samples():
    rng = np.random.default_rng(7)
    n = 10**6
    U = rng.uniform(0, 20, n)
    phi = rng.uniform(0, 40, n)
    for r in (pileup_lo2000(300.0, 1800.0, U, 13.5, phi, 5.0),
              pileup_hubl2009(300.0, 1800.0, U, 0.5, 13.5, phi, 5.0),
              runup(300.0, 1800.0, U, 0.5, 13.5, phi, 5.0, phi, 3.0)):
        assert r.energy.shape == (n,) and np.isfinite(r.energy).all()
        assert np.isfinite(r.duration).all() and r.limit.dtype == np.int8


def test_a_slow_first_call_of_a_compiled_core_is_said_once():
    """issue 29: the first run compiled silently for about 40 s. A first call still running after the
    threshold gives one Notice; a quick one and any later call give none. (No race on a loaded
    machine: the slow call waits until the notice has been given, at most 10 s.)"""
    import time
    import warnings

    from flexbarrier.physics._common import _ENTERED, first_call_notice
    from reliability.errors import Notice
    _ENTERED.discard("test core")
    _ENTERED.discard("quick core")

    def notices():
        return [str(w.message) for w in got if issubclass(w.category, Notice)]
    with warnings.catch_warnings(record=True) as got:
        warnings.simplefilter("always")
        with first_call_notice("test core", after_s=0.0):
            deadline = time.monotonic() + 10.0
            while not notices() and time.monotonic() < deadline:
                time.sleep(0.01)
        with first_call_notice("test core", after_s=0.0):
            time.sleep(0.05)
        with first_call_notice("quick core", after_s=5.0):
            pass
    said = notices()
    assert len(said) == 1 and said[0].startswith("compiling the test core")


def test_the_compile_notice_never_raises_in_its_thread():
    """Under a warnings filter of "error" (pytest's filterwarnings = error here) the notice, given from
    a timer thread, raised there -- an unhandled thread exception that failed whichever test first
    compiled the kernel. It is dropped instead; and it names no line of threading.py."""
    import threading
    import time
    import warnings

    from flexbarrier.physics._common import _ENTERED, first_call_notice
    _ENTERED.discard("strict core")
    raised = []
    old_hook = threading.excepthook
    threading.excepthook = lambda args: raised.append(args.exc_value)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            with first_call_notice("strict core", after_s=0.0):
                time.sleep(0.2)
    finally:
        threading.excepthook = old_hook
    assert raised == []
    with warnings.catch_warnings(record=True) as got:
        warnings.simplefilter("always")
        _ENTERED.discard("strict core")
        with first_call_notice("strict core", after_s=0.0):
            deadline = time.monotonic() + 10.0
            while not got and time.monotonic() < deadline:
                time.sleep(0.01)
    assert got and got[0].filename == "flexbarrier" and "threading" not in got[0].filename
