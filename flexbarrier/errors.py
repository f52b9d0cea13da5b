"""Errors and notices of ``flexbarrier``: every user error is a :class:`reliability.InputError`.

This module imports nothing of ``flexbarrier`` (every layer may import it) and only the
error base of ``reliability``.
"""

from __future__ import annotations

from reliability.errors import InputError, Notice

__all__ = ["InputError", "SceneError", "HydrographError", "BarrierCurveError", "Notice", "CostNotice",
           "TimeStepWarning", "EngineMissing"]


class SceneError(InputError):
    """A user error in a scene, a study or a file they name: one line naming the field, the rule
    and the value."""


class HydrographError(SceneError):
    """A defect in a hydrograph: one line naming the column, the rule and the value."""


class BarrierCurveError(SceneError):
    """A bad force-deflection curve: one line."""


class EngineMissing(InputError):
    """An optional engine (the DEM's Yade) is not installed: one line saying how to install it."""


class TimeStepWarning(UserWarning):
    """A fixed time step coarse against the barrier's period: the result may be off."""


class CostNotice(Notice):
    """A job is about to spend more than a minute or two: what it will cost and how to cut it
    (the command line prints it as one ``note:`` line)."""
