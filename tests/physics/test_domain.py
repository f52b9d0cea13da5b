"""Inputs outside the model's domain give NaN element-wise, never a number (issue 14, item 11:
volume -300 gave E_B = -73,356 kJ from the Python API)."""

import numpy as np
import pytest

from flexbarrier import MECHANISMS, evaluate

A2 = dict(volume=300.0, density=1800.0, velocity=9.0, depth=0.5, discharge=13.5, basal_friction_angle=11.0,
          ramp_friction_angle=11.0, deposit_angle=11.0, path_angle=0.0, pressure_coefficient=1.0,
          wartmann_duration=4.0)


@pytest.mark.parametrize("name, bad", [("volume", -300.0), ("density", 0.0), ("density", -1800.0),
                                       ("velocity", -9.0), ("discharge", -13.5), ("volume", np.nan)])
def test_an_element_outside_the_domain_is_nan_and_the_others_are_not(name, bad):
    x = dict(A2, **{name: np.array([A2[name], bad])})
    for m, r in evaluate(x, list(MECHANISMS)).items():
        if name not in MECHANISMS[m].inputs:      # the lumped mass does not read the discharge
            continue
        e = np.asarray(r.energy)
        assert np.isfinite(e[0]) and e[0] > 0, m
        assert np.isnan(e[1]), (m, e[1])
        if np.ndim(r.duration) and m != "lumped-mass":
            assert np.isnan(np.asarray(r.duration)[1]), m


def test_the_domain_check_costs_nothing_inside_it():
    from flexbarrier.physics._common import outside_flow_domain
    assert outside_flow_domain(np.ones(5), np.ones(5), np.zeros(5), np.ones(5)) is None
    assert outside_flow_domain(np.ones(5), np.ones(5), -np.ones(5), np.ones(5)).all()
