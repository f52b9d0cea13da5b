"""Shared constants and array helpers for the physics modules.

Nothing here holds state: the constants are the report's (g = 9.81 m/s^2, as used
throughout Appendix A and Tables B1/B2), and the helpers only shape arrays.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

#: Gravitational acceleration used by GEO Report No. 309 (Tables B1, B2) [m/s^2].
G = 9.81

#: Codes of the limit that bound a result, as stored in ``MechanismResult.limit``.
#: Index 0 means no limit bound. The strings are the ``limited_by`` vocabulary of
#: DESIGN.md.
LIMITS: tuple[str | None, ...] = (None, "volume", "lumped-mass", "barrier-height")
NO_LIMIT, VOLUME, LUMPED_MASS, BARRIER_HEIGHT = 0, 1, 2, 3


class MechanismResult(NamedTuple):
    """Outcome of one deposition mechanism, element-wise over the samples.

    Attributes
    ----------
    energy : float or ndarray
        Impact energy to be absorbed by the barrier, E_B [J].
    duration : float or ndarray
        Impact duration actually used (after every limit) [s]. NaN for the
        lumped-mass model, which has none.
    runup_height : float or ndarray or None
        Height of the run-up deposit, eq. 6.18, at the duration actually used [m];
        ``None`` for mechanisms that have no run-up deposit.
    limit : int or ndarray of int8
        Which limit bound the result: an index into :data:`LIMITS`.
    """

    energy: np.ndarray
    duration: np.ndarray
    runup_height: np.ndarray | None
    limit: np.ndarray


def limit_names(limit) -> np.ndarray | str | None:
    """Translate limit codes into the ``limited_by`` strings of :data:`LIMITS`."""
    codes = np.asarray(limit)
    if codes.ndim == 0:
        return LIMITS[int(codes)]
    return np.array(LIMITS, dtype=object)[codes]


def tan_deg(angle):
    """tan of an angle in degrees, exact at 0."""
    return np.tan(np.deg2rad(angle))


def scalar_or_array(x):
    """A 0-d result becomes a Python float (or int, for limit codes); arrays pass through."""
    x = np.asarray(x)
    return x.item() if x.ndim == 0 else x
