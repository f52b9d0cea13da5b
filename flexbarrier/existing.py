"""Deprecated location: this module moved to :mod:`flexbarrier.physics.existing`."""

from ._deprecated import redirect

redirect(__name__)
