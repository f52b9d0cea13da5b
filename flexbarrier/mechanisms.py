"""Deprecated location: this module moved to :mod:`flexbarrier.physics.mechanisms`."""

from ._deprecated import redirect

redirect(__name__)
