"""Deprecated location: this module moved to :mod:`flexbarrier.assessment` (its name was the
name of the function :func:`flexbarrier.assess`; importing it still leaves that callable)."""

from ._deprecated import redirect

redirect(__name__)
