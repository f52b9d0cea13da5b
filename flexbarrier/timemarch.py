"""Deprecated location: this module moved to :mod:`flexbarrier.physics.timemarch`."""

from ._deprecated import redirect

redirect(__name__)
