"""The one error class for a user's mistake, shared by the engine and everything above it.

``reliability`` imports nothing of ``flexbarrier``; ``flexbarrier.errors`` subclasses
:class:`InputError`, so that a command line catches one class and prints one line.
"""

from __future__ import annotations

import math
from typing import Any

__all__ = ["InputError", "SpecError", "Notice", "finite_number"]


class InputError(ValueError):
    """A user error: one line naming the field, the rule and the value.

    Parameters
    ----------
    field_name : str
        Where the value came from (``debris.volume``, ``uncertain.velocity.std``, a column).
    rule : str
        The rule it breaks (``must be > 0 m^3``).
    value : object, optional
        The offending value, shown with ``repr``; ``None`` shows none.
    hint : str, optional
        How to put it right, in parentheses after the rest.
    """

    def __init__(self, field_name: str, rule: str, value: Any = None, hint: str | None = None):
        self.field = field_name
        self.rule = rule
        self.value = value
        self.hint = hint
        text = f"{field_name}: {rule}"
        if value is not None:
            text += f", got {shown_value(value)!r}"
        if hint:
            text += f" ({hint})"
        super().__init__(text)

    def __reduce__(self):   # picklable across worker processes with its fields
        return (type(self), (self.field, self.rule, self.value, self.hint))


def finite_number(value) -> float | None:
    """``value`` as a finite float, or None where it is not one (a bool, a string, NaN, inf, or an
    integer beyond a float's range: ``float(10**400)`` raises OverflowError). The one converter of
    every number a user gives (issue 28): each field's own check says the rule on None."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    try:
        x = float(value)
    except OverflowError:
        return None
    return x if math.isfinite(x) else None


def shown_value(value):
    """A value as an error shows it: an integer of hundreds of digits by its first ones and its length."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= 10**20:
        digits = str(abs(value))
        return f"{'-' if value < 0 else ''}{digits[:6]}...({len(digits)} digits)"
    return value


class SpecError(InputError):
    """A bad distribution, correlation or analysis specification."""


class Notice(UserWarning):
    """Something the user should know about a run that is not an error (a cost, an output left
    out): a command line prints it as one ``note:`` line."""
