"""Shared fixtures: the design events of GEO Report No. 309, Appendix A."""

import pytest

# Table A2 of the report (Table A1 is the same event without the site data).
A2 = dict(volume=300.0, density=1800.0, velocity=9.0, depth=0.5, discharge=13.5,
          basal_friction_angle=11.0, deposit_angle=11.0, path_angle=0.0)


@pytest.fixture
def a2():
    return dict(A2)


def require_yade():
    """Skip a DEM test where the optional engine (Debian's Yade) is absent -- and fail instead when
    CI=true, since CI installs it (.ci/run) and must run these tests."""
    import os

    from flexbarrier import dem
    from flexbarrier.errors import EngineMissing
    try:
        dem.engine()
    except EngineMissing:
        if os.environ.get("CI") == "true":
            pytest.fail("the DEM engine (Yade) is not installed, but CI=true: .ci/run installs it", pytrace=False)
        pytest.skip("Yade is not installed (apt-get install -y --no-install-recommends yade)")
