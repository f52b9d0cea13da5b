"""Deprecated location: this module moved to :mod:`flexbarrier.physics.hydrograph`."""

from ._deprecated import redirect

redirect(__name__)
