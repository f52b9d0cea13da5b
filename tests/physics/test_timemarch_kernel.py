"""The compiled time-marching core (flexbarrier/physics/_march_kernel.py, issue 12) against the
numpy stepper it replaces for Monte Carlo runs, and the hydrograph's inverse cumulative against
an independent root finder.

The numpy stepper (``march(..., series=True)``, which keeps every row) and the compiled one
(``series=False``) do the same arithmetic, one vectorised over samples and one sample per loop
iteration; they must agree to rounding on every mechanism, scheme and inflow, including the
samples whose inflow stops inside a step and the ones still under way at t_max.
"""

import numpy as np
import pytest
from scipy.optimize import brentq

from flexbarrier import Hydrograph, march

SURGE = Hydrograph(time=[0.0, 3.0, 8.0, 30.0], velocity=[6.0, 11.0, 8.0, 3.0],
                   depth=[0.3, 0.9, 0.6, 0.3], discharge=[5.0, 22.0, 14.0, 2.0])
#: a width-held hydrograph whose velocity falls to zero at a row and whose last row is empty
WIDTH = Hydrograph(time=[0.0, 3.0, 8.0, 30.0, 31.0], velocity=[6.0, 11.0, 0.0, 3.0, 0.0],
                   depth=[0.3, 0.9, 0.6, 0.3, 0.0], width=[5.0, 22.0, 14.0, 2.0, 0.0])


def _samples(n=300, seed=0):
    rng = np.random.default_rng(seed)
    return dict(volume=rng.uniform(50.0, 1e4, n), density=1800.0, velocity=rng.lognormal(np.log(9.0), 0.3, n),
                depth=rng.lognormal(np.log(0.5), 0.3, n), discharge=rng.uniform(3.0, 30.0, n),
                basal_friction_angle=rng.uniform(2.0, 35.0, n), path_angle=rng.uniform(0.0, 20.0, n),
                deposit_angle=rng.uniform(0.0, 30.0, n), pressure_coefficient=rng.uniform(0.5, 3.0, n),
                barrier_height=rng.uniform(2.0, 8.0, n))


@pytest.mark.parametrize("inflow", [None, SURGE, WIDTH], ids=["constant", "discharge-held", "width-held"])
@pytest.mark.parametrize("scheme", ["product", "trapezoid", "report"])
@pytest.mark.parametrize("mechanism", ["pile-up-lo2000", "pile-up-hubl2009", "run-up"])
def test_compiled_march_agrees_with_the_numpy_stepper(mechanism, scheme, inflow):
    x = _samples()
    kw = {} if inflow is None else dict(hydrograph=inflow, velocity_scale=x["velocity"] / 9.0,
                                        depth_scale=x["depth"] / 0.5)
    fast = march(x, mechanism, dt=0.1, t_max=25.0, scheme=scheme, series=False, **kw)
    rows = march(x, mechanism, dt=0.1, t_max=25.0, scheme=scheme, series=True, **kw)
    np.testing.assert_allclose(fast.design_energy, rows.design_energy, rtol=1e-12, atol=0)
    np.testing.assert_allclose(fast.duration, rows.duration, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(fast.status, rows.status)
    if mechanism == "run-up":
        np.testing.assert_allclose(fast.runup_height, rows.runup_height, rtol=1e-12)
    # the comparison is not empty: some samples stop inside a step, some are under way at t_max
    assert np.any(rows.design_energy > 0)
    if inflow is None and mechanism != "run-up":
        assert np.any(fast.status != "complete") and np.any(fast.status == "complete")


def test_compiled_march_reproduces_table_b1():
    # Table B1 of GEO Report No. 309 (pile-up, dt = 0.2 s, A.2's scene): 2321.81 kJ at 4.8 s;
    # two copies of the scene so that the compiled path (no rows) is taken.
    a2 = dict(volume=[300.0, 300.0], density=1800, velocity=9, depth=0.5, discharge=13.5,
              basal_friction_angle=11, path_angle=0)
    r = march(a2, "pile-up-lo2000", dt=0.2, t_max=7, scheme="report")
    assert r.columns == {}
    np.testing.assert_allclose(np.round(r.design_energy / 1e3, 2), 2321.81)
    np.testing.assert_allclose(r.duration, 4.8, rtol=1e-12)


@pytest.mark.parametrize("series", [False, True])
def test_a_nan_volume_gives_nan_energy_not_a_number(series):
    x = dict(volume=[np.nan, 300.0], density=1800, velocity=9, depth=0.5, discharge=13.5,
             basal_friction_angle=11, path_angle=0)
    r = march(x, "pile-up-lo2000", dt=0.2, t_max=7, series=series)
    assert np.isnan(r.design_energy[0]) and np.isnan(r.duration[0])
    assert r.design_energy[1] > 0


@pytest.mark.parametrize("hyd", [SURGE, WIDTH], ids=["discharge-held", "width-held"])
@pytest.mark.parametrize("which", [0, 1])
def test_time_of_inverts_the_cumulative_like_brentq(hyd, which):
    total = hyd.cumulative(hyd.duration)[which]
    targets = np.linspace(0.0, total, 41)[1:-1]
    got = hyd.time_of(which, targets)
    # independent: Brent's method on the exact cumulative, to 1e-14 s
    want = [brentq(lambda t, y=y: hyd.cumulative(t)[which] - y, 0.0, hyd.duration, xtol=1e-14, rtol=1e-15)
            for y in targets]
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    assert np.all(hyd.time_of(which, [0.0, -1.0]) == 0.0)
    assert np.isinf(hyd.time_of(which, 1.01 * total)[0])


def test_the_compiled_march_runs_in_bounded_calls_with_the_numbers_of_one(monkeypatch):
    """Issue 28: Ctrl-C is seen only between numba calls, so a batch marches in calls of at most
    CALL_SAMPLES samples; the samples are independent, so the numbers are one call's, bit for bit."""
    from flexbarrier.physics import _common, timemarch
    K = _common.compiled("_march_kernel")
    x = _samples(n=300)
    sizes, real = [], K.march_batch

    def counting(*args):
        sizes.append(args[3].shape[0])
        return real(*args)
    monkeypatch.setattr(K, "march_batch", counting)
    monkeypatch.setattr(timemarch, "CALL_SAMPLES", 128)
    parts = march(x, "pile-up-hubl2009", dt=0.1, t_max=25.0, series=False, hydrograph=SURGE,
                  velocity_scale=x["velocity"] / 9.0, depth_scale=x["depth"] / 0.5)
    assert sizes == [128, 128, 44]
    monkeypatch.setattr(timemarch, "CALL_SAMPLES", 10**9)
    whole = march(x, "pile-up-hubl2009", dt=0.1, t_max=25.0, series=False, hydrograph=SURGE,
                  velocity_scale=x["velocity"] / 9.0, depth_scale=x["depth"] / 0.5)
    np.testing.assert_array_equal(parts.design_energy, whole.design_energy)
    np.testing.assert_array_equal(parts.duration, whole.duration)
