"""Repository-wide pytest settings: the DEM engine's script is not collected for doctests (it runs
under the engine's own Python; tests/dem/test_dem.py runs it there)."""

collect_ignore = ["flexbarrier/dem/yade_engine.py"]
