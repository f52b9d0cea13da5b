"""Appendix A worked examples, pinned to the precision the report prints.

Where the printed number is a misprint, the test pins the derived value and names the
erratum of docs/errata.md; the printed value is quoted in the comment.
"""

import pytest

from flexbarrier import (
    Scene,
    assess,
    energy_height,
    lumped_mass_energy,
    pileup_hubl2009,
    pileup_lo2000,
    runup,
    wartmann_salzmann,
)


def test_a1_energy_height():
    # A.1 "Run-up height": H_D = U0^2/2g = 4.1 m (also A.2 "Run-up height").
    assert round(energy_height(9.0), 1) == 4.1


def test_a1_lumped_mass_erratum_e1():
    # A.1 prints E_B = 300 m^3 x (9 m/s)^2 / 2 = 12,150 kJ: the density is missing.
    # Eq. 2.1 with rho = 1.8 Mg/m^3 gives 21,870 kJ (erratum E1).
    assert round(lumped_mass_energy(300.0, 1800.0, 9.0) / 1e3) == 21870
    assert round(lumped_mass_energy(300.0, 1.0, 9.0) / 1e3) == 12  # the misprint: rho left out


def test_a1_wartmann_salzmann_erratum_e2():
    # A.1 prints 1.8 x 13.5 x 4 x 9^2 / 2 = 3,936 kJ; the product is 3,936.6 kJ, which
    # rounds to 3,937 kJ (erratum E2: truncated, not rounded).
    r = wartmann_salzmann(300.0, 1800.0, 9.0, 13.5, 4.0)
    assert round(r.energy / 1e3, 1) == 3936.6
    assert round(r.energy / 1e3) == 3937
    assert r.duration == 4.0 and r.limit == 0   # V/Q0 = 22.2 s does not bind


def test_a2_pileup_duration():
    # A.2 "Pile-up mechanism": T_s = 4.7 s (eq. 6.11a, labelled 6.11b: erratum E3);
    # Table B1 "Impact duration (s) 4.72".
    r = pileup_lo2000(300.0, 1800.0, 9.0, 13.5, 11.0, 0.0, 1.0)
    assert round(r.duration, 1) == 4.7
    assert round(r.duration, 2) == 4.72


def test_a2_pileup_energy_erratum_e5():
    # A.2 prints E_B = 2,323 kJ; eq. 6.13a gives 2,322.48 kJ, i.e. 2,322 kJ, which is
    # what Table B1 prints ("Impact energy (kJ) 2322"). Erratum E5.
    r = pileup_lo2000(300.0, 1800.0, 9.0, 13.5, 11.0, 0.0, 1.0)
    assert round(r.energy / 1e3) == 2322
    assert r.limit == 0


def test_a2_runup_with_ramp_friction():
    # A.2 "Run-up mechanism": T_s = 2.4 s (6.17), less than V/Q0 = 22.2 s; E_B = 799 kJ (6.19).
    r = runup(300.0, 1800.0, 9.0, 0.5, 13.5, 11.0, 0.0, 11.0)
    assert round(r.duration, 1) == 2.4
    assert round(r.energy / 1e3) == 799
    assert round(300.0 / 13.5, 1) == 22.2
    # A.2 "Run-up height": H_D = sqrt(2 x 9 x 0.5 x 2.4 x tan 11) = 2.0 m uses the rounded
    # 2.4 s; the unrounded T_s = 2.4357 s gives 2.064 m = 2.1 m (erratum E6).
    assert round(r.runup_height, 1) == 2.1


def test_a2_runup_without_ramp_friction():
    # A.2: T_s = 9.7 s (6.21), E_B = 3,196 kJ (6.20), H_D = 4.1 m (6.18);
    # Table B2: 9.74 s, 3196 kJ, 4.13 m.
    r = runup(300.0, 1800.0, 9.0, 0.5, 13.5, 11.0, 0.0, 0.0)
    assert round(r.duration, 1) == 9.7 and round(r.duration, 2) == 9.74
    assert round(r.energy / 1e3) == 3196
    assert round(r.runup_height, 1) == 4.1 and round(r.runup_height, 2) == 4.13


def test_a2_governing_is_pileup(a2):
    # A.2: "it would be prudent to adopt the higher value of calculated E_B (viz. 2,323 kJ ...)"
    # -- the pile-up (Lo) energy governs; its value is 2,322 kJ (erratum E5).
    df = assess(Scene(**a2))
    gov = df[df.governing].iloc[0]
    assert gov.mechanism == "pile-up-lo2000"
    assert round(gov.energy_kJ) == 2322
    assert round(df.attrs["energy_height_m"], 1) == 4.1


def test_section_61_duration_range():
    # Section 6.1: for phi = 8 to 35 deg, gamma = 1, U0 = 10 m/s, "T_s is found to vary
    # between 1.5 seconds and 7 seconds" with eq. 6.11a (to the one figure printed).
    fast = pileup_lo2000(1e9, 1800.0, 10.0, 1.0, 35.0)
    slow = pileup_lo2000(1e9, 1800.0, 10.0, 1.0, 8.0)
    assert round(fast.duration, 1) == 1.5
    assert round(slow.duration) == 7


def test_section_61_four_seconds():
    # Section 6.1: "U0 = 10 m/s and phi = 15 deg, T_s ~ 4 sec is obtained for gamma = 1
    # using Equation 6.11a" (3.80 s, ~4 s to the one figure printed).
    r = pileup_lo2000(1e9, 1800.0, 10.0, 1.0, 15.0)
    assert round(r.duration) == 4


def test_hubl_is_lo_with_froude_coefficient():
    # Eq. 6.3b = eq. 6.3a with gamma = 5 g^0.6 h0^0.6 U0^-1.2 (the bracket in 6.3b).
    from flexbarrier import hubl2009_coefficient, impact_force_hubl2009, impact_force_lo2000
    g_h = hubl2009_coefficient(9.0, 0.5)
    assert impact_force_hubl2009(1800.0, 9.0, 0.5, 3.0) == pytest.approx(
        impact_force_lo2000(1800.0, 9.0, 13.5, g_h), rel=1e-12)
    r_h = pileup_hubl2009(300.0, 1800.0, 9.0, 0.5, 13.5, 11.0)
    r_l = pileup_lo2000(300.0, 1800.0, 9.0, 13.5, 11.0, 0.0, g_h)
    assert r_h.energy == pytest.approx(r_l.energy, rel=1e-12)
    assert r_h.duration == pytest.approx(r_l.duration, rel=1e-12)
