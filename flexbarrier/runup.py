"""Deprecated location: this module moved to :mod:`flexbarrier.physics.runup`."""

from ._deprecated import redirect

redirect(__name__)
