"""Deprecated location: this module moved to :mod:`flexbarrier.physics.interaction`."""

from ._deprecated import redirect

redirect(__name__)
