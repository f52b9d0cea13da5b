"""Repository-wide pytest settings: the deprecated module shims are not collected for doctests
(importing one warns, by design; tests/test_layers.py tests them)."""

from flexbarrier._deprecated import MOVED

collect_ignore = [old.replace(".", "/") + ".py" for old in MOVED]
