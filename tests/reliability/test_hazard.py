"""reliability.hazard against the published numbers of shared/risk/README.md and closed forms."""

import math

import numpy as np
import pytest
from scipy import integrate, special

from reliability.hazard import (
    HazardCurve,
    benefit_cost_ratio,
    classical_damage,
    hk_phi_verdict,
    interpolate_fragility,
    lognormal_capacity,
    net_present_value,
    openquake_occurrences,
    present_value_factor,
)

# shared/risk/README.md E1: OpenQuake risklib tests/scientific_test.py, ClassicalDamageTestCase.test_discrete
E1_POES = [0.999999999997518, 0.077404949, 0.015530587, 0.004201327, 0.001284191, 0.000389925, 0.000127992,
           0.000030350]
E1_FRAGILITY = [[0, .771, .95, .989, .997, .999, 1, 1], [0, .5, .861, .957, .985, .994, .997, .999],
                [0, .231, .636, .837, .924, .962, .981, .989], [0, .097, .414, .661, .806, .887, .933, .959]]
E1_EXPECTED = [1.0415184e-09, 1.4577245e-06, 1.9585762e-03, 6.9677521e-02, 9.2836244e-01]

# E2: the same file, test_continuous (28 levels 0.05 ... 1.4; PoEs in 50 yr; capacities' mean and std)
E2_POES = [0.5917765421, 0.2482053921, 0.1298604374, 0.07718928965, 0.04912904516, 0.03262871528, 0.02226628376,
           0.01553639696, 0.01101802934, 0.007905366815, 0.005741833876, 0.004199803178, 0.003088785556,
           0.00229291494, 0.001716474683, 0.001284555773, 0.0009583846496, 0.0007102377096, 0.0005201223961,
           0.0003899464723, 0.0002997724582, 0.0002287788496, 0.0001726083994, 0.0001279544769, 0.00009229282594,
           0.00006368651249, 0.00004249201524, 0.00003033694903]
E2_CAPACITIES = [(0.160, 0.104), (0.225, 0.158), (0.400, 0.300), (0.600, 0.480)]
E2_EXPECTED = [0.56652127, 0.12513401, 0.1709355, 0.06555033, 0.07185889]


def test_openquake_discrete_classical_damage():
    got = classical_damage(E1_POES, 50, E1_FRAGILITY, 100)
    np.testing.assert_allclose(got, E1_EXPECTED, atol=1e-5)        # OpenQuake's own tolerance
    # the README's independent re-computation, to its printed digits
    np.testing.assert_allclose(got, [1.04137e-09, 1.45759e-06, 1.95850e-03, 6.96764e-02, 9.28364e-01], rtol=5e-6)


def test_openquake_continuous_classical_damage():
    imls = 0.05 * np.arange(1, 29)
    fragility = [lognormal_capacity(m, s, imls) for m, s in E2_CAPACITIES]
    np.testing.assert_allclose(classical_damage(E2_POES, 50, fragility, 100), E2_EXPECTED, rtol=1e-7)


def test_openquake_occurrences_are_half_bins_at_the_ends():
    lam = np.array([1.0, 0.5, 0.2, 0.1])
    # pairwise means of [1, 1, .5, .2, .1, .1] = [1, .75, .35, .15, .1]; their differences
    np.testing.assert_allclose(openquake_occurrences(lam), [0.25, 0.4, 0.2, 0.05])
    assert math.isclose(openquake_occurrences(lam).sum(), lam[0] - lam[-1])


def test_benefit_cost_ratio_of_openquake_qa():
    # E4: qa_tests/bcr_test.py; from the rounded EALs the README computes 0.48300 (OpenQuake's delta 0.009)
    bcr = benefit_cost_ratio(0.009379, 0.006586, 0.1, 0.05, 40)
    assert bcr == pytest.approx(0.483091, abs=0.009)
    assert bcr == pytest.approx(0.48300, abs=5e-6)


def test_net_present_value_of_climada():
    # E5: climada/util/finance.py test_net_pres_val_pass: 23 years at 2 %, the first undiscounted
    assert net_present_value([6.512201157564418e9] * 23, 0.02) == pytest.approx(1.215049630691397e11, rel=1e-13)
    assert 6.512201157564418e9 * present_value_factor(0.02, 23, "annual") == pytest.approx(1.215049630691397e11,
                                                                                         rel=1e-13)
    # continuous: (1 - e^-rT)/r, and T at r = 0
    assert present_value_factor(0.05, 40, "continuous") == pytest.approx((1 - math.exp(-2)) / 0.05, rel=1e-15)
    assert present_value_factor(0.0, 30, "continuous") == 30 == present_value_factor(0.0, 30)


@pytest.mark.parametrize("n, f, verdict", [
    (1, 1e-3, "ALARP"), (1, 1.01e-3, "unacceptable"), (1, 0.99e-3, "ALARP"),       # on / above / below the top line
    (10, 1e-4, "ALARP"), (10, 1.01e-4, "unacceptable"), (10, 0.99e-4, "ALARP"),
    (1000, 1e-8, "ALARP"), (1000, 1.01e-8, "ALARP"), (1000, 0.99e-8, "acceptable"),   # on / above / below the low line
    (1, 1e-5, "ALARP"), (1, 0.99e-5, "acceptable"), (10, 1e-6, "ALARP"),
    (1000, 1e-6, "ALARP"), (1000, 1.01e-6, "unacceptable"),
    (1001, 1e-12, "unacceptable"),                                                   # past the cut-off at N = 1000
])
def test_hong_kong_fn_verdicts(n, f, verdict):
    # HKPSG Ch. 12 s. 4 (shared/risk/README.md 1(c)): F = 1e-3/N above unacceptable, 1e-5/N below acceptable
    assert hk_phi_verdict(n, f) == verdict


def test_fragility_interpolation_is_exact_for_a_lognormal():
    theta, beta = 300.0, 0.7
    nodes = np.geomspace(10, 3000, 16)
    p = special.ndtr(np.log(nodes / theta) / beta)
    v = np.geomspace(10, 3000, 1001)
    np.testing.assert_allclose(interpolate_fragility(nodes, p, v), special.ndtr(np.log(v / theta) / beta),
                               rtol=1e-12, atol=1e-15)
    # a zero at a node: linear in P on its segments
    q = p.copy()
    q[0] = 0.0
    got = interpolate_fragility(nodes, q, np.sqrt(nodes[:2].prod()))
    assert got == pytest.approx(0.5 * q[1], rel=1e-12)


@pytest.mark.parametrize("tail", ["last", "drop"])
def test_power_law_times_lognormal_matches_quad(tail):
    a, v0, v1, b, theta, beta = 0.3, 10.0, 5000.0, 0.9, 400.0, 0.6
    curve = HazardCurve.power_law(a, v0, v1, b, tail)
    nodes = np.geomspace(v0, v1, 16)
    pts, mass = curve.measure()
    lam = mass @ interpolate_fragility(nodes, special.ndtr(np.log(nodes / theta) / beta), pts)

    def density(v):          # -d lambda / dv of a (v/v0)^-b
        return a * b / v0 * (v / v0) ** (-b - 1) * special.ndtr(math.log(v / theta) / beta)
    ref = integrate.quad(lambda t: density(math.exp(t)) * math.exp(t), math.log(v0), math.log(v1),
                         epsabs=0, epsrel=1e-12, limit=200)[0]
    if tail == "last":
        ref += a * (v1 / v0) ** -b * special.ndtr(math.log(v1 / theta) / beta)
    assert lam == pytest.approx(ref, rel=1e-5)


def test_scenarios_and_table_curves():
    s = HazardCurve.scenarios([300.0, 100.0, 1000.0], [100.0, 10.0, 1000.0])
    pts, mass = s.measure()
    np.testing.assert_allclose(pts, [100, 300, 1000])
    np.testing.assert_allclose(mass, [0.1 - 0.01, 0.01 - 0.001, 0.001])      # each scenario stands for its band
    assert s.measure()[1].sum() == pytest.approx(0.1)
    t = HazardCurve(np.array([10.0, 1000.0]), np.array([1.0, 0.01]))
    assert t.rate(100.0) == pytest.approx(0.1, rel=1e-14)                    # log-log between rows
    assert np.isnan(t.rate(5.0))
    with pytest.raises(ValueError):
        HazardCurve(np.array([10.0, 20.0]), np.array([1.0, 1.0]))
