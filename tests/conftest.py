"""Shared fixtures: the design events of GEO Report No. 309, Appendix A; the DEM engine's presence;
the comparison of job JSON (golden files, resumed against uninterrupted runs)."""

import math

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


@pytest.fixture(scope="session")
def yade():
    """Use in a DEM test: skipped without Yade, failed without it under CI=true (:func:`require_yade`)."""
    require_yade()


#: Keys whose values depend on the machine or the moment, not on the inputs and the seed.
VOLATILE = {"provenance", "wall_time_s"}


def strip(obj):
    if isinstance(obj, dict):
        return {k: strip(v) for k, v in obj.items() if k not in VOLATILE}
    if isinstance(obj, list):
        return [strip(v) for v in obj]
    return obj


def differences(a, b, path="$"):
    """Paths at which two JSON values differ (floats to 1e-12 relative)."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = [f"{path}.{k}: only in {'golden' if k in a else 'new'}" for k in sorted(set(a) ^ set(b))]
        for k in sorted(set(a) & set(b)):
            out += differences(a[k], b[k], f"{path}.{k}")
        return out
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{path}: length {len(a)} != {len(b)}"]
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in differences(x, y, f"{path}[{i}]")]
    if isinstance(a, float) or isinstance(b, float):
        if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
            if math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-300) or (a != a and b != b):
                return []
        return [f"{path}: {a!r} != {b!r}"]
    return [] if a == b else [f"{path}: {a!r} != {b!r}"]


@pytest.fixture
def json_differences():
    """``f(a, b)``: the paths at which two job JSON documents differ, the volatile keys aside."""
    return lambda a, b: differences(strip(a), strip(b))
