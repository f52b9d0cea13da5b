"""The package's version, read from its installed metadata on first use (importlib.metadata costs
~40 ms to import: `flexbarrier --help` and `assess` do not need it, issue 12)."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("flexbarrier")
except PackageNotFoundError:  # pragma: no cover - a source tree that was never installed
    __version__ = "0+unknown"
