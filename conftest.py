"""Repository-wide pytest settings: the deprecated module shims are not collected for doctests
(importing one warns, by design; tests/test_layers.py tests them), nor is the DEM engine's script,
which runs under the engine's own Python (tests/dem/test_dem.py runs it there)."""

from flexbarrier._deprecated import MOVED

collect_ignore = [old.replace(".", "/") + ".py" for old in MOVED] + ["flexbarrier/dem/yade_engine.py"]
