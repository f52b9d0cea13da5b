"""Table B1 and B2 analytic rows (the time-marching rows are tested with the solver)."""

from flexbarrier import impact_force_lo2000, pileup_energy_rate


def test_table_b1_compaction_force():
    # Table B1 column [E]: F_A = rho Q0 U0 = 218.70 kN (eq. B.2).
    assert round(impact_force_lo2000(1800.0, 9.0, 13.5) / 1e3, 2) == 218.70


def test_table_b1_rate_matches_b3():
    # Eq. B.3: Delta E = (rho Q0 U0 - mu rho g Q0 t) U0 dt / 2 at gamma = 1 is eq. 6.10a x dt.
    import math
    mu = math.tan(math.radians(11.0))
    for t in (0.0, 1.0, 4.0):
        b3 = (1800 * 13.5 * 9 - mu * 1800 * 9.81 * 13.5 * t) * 9 / 2
        assert abs(pileup_energy_rate(t, 1800.0, 9.0, 13.5, 11.0) - b3) < 1e-9 * b3
