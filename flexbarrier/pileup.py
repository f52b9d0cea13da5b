"""Deprecated location: this module moved to :mod:`flexbarrier.physics.pileup`."""

from ._deprecated import redirect

redirect(__name__)
