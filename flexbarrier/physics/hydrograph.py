"""Inflow hydrographs: the approaching flow at the barrier as a function of time.

A hydrograph is what a debris mobility model exports at the barrier location: rows of
``time_s``, ``velocity``, ``depth`` and either ``width`` or ``discharge``. Between rows
each column is interpolated linearly; after the last row there is no inflow. Where the
width is given, Q0 = U0 h0 w is a cubic between rows; where the discharge is given it is
linear and the width is derived. The cumulative volumes that the time-marching solver
needs (the arrived volume and the arrived volume per unit width) are integrated exactly,
with Simpson's rule on each segment (exact for polynomials of degree three).

:class:`Hydrograph` is pure numpy; :func:`flexbarrier.io.read_hydrograph` reads one from a
file and turns every defect into one :class:`~flexbarrier.errors.HydrographError` line.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import HydrographError

__all__ = ["Hydrograph", "HydrographError"]


def _simpson(f, a, b):
    """Simpson's rule on [a, b] (exact for cubics); f is vectorised."""
    return (b - a) / 6.0 * (f(a) + 4.0 * f(0.5 * (a + b)) + f(b))


@dataclass(frozen=True, eq=False)
class Hydrograph:
    """Inflow rows at the barrier (SI units), validated on construction.

    Parameters
    ----------
    time : array_like
        Times of the rows [s], strictly increasing, starting at 0 (the arrival of the front).
    velocity, depth : array_like
        Approach velocity [m/s] and flow depth [m] at those times, >= 0.
    width, discharge : array_like, optional
        Flow width [m] or discharge [m^3/s], >= 0; give exactly one.
    """

    time: np.ndarray
    velocity: np.ndarray
    depth: np.ndarray
    width: np.ndarray | None = None
    discharge: np.ndarray | None = None

    def __post_init__(self):
        cols = {}
        for name in ("time", "velocity", "depth", "width", "discharge"):
            value = getattr(self, name)
            if value is None:
                continue
            arr = np.asarray(value, dtype=float)
            if arr.ndim != 1:
                raise HydrographError(f"hydrograph.{name}", "must be one column of numbers")
            arr = arr.copy()
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)
            cols[name] = arr
        if (self.width is None) == (self.discharge is None):
            raise HydrographError("hydrograph", "give a width or a discharge column (exactly one)")
        n = len(self.time)
        if n < 2:
            raise HydrographError("hydrograph", "needs at least two rows", n)
        for name, arr in cols.items():
            if len(arr) != n:
                raise HydrographError(f"hydrograph.{name}", f"must have {n} rows", len(arr))
            bad = ~np.isfinite(arr)
            if bad.any():
                raise HydrographError(f"hydrograph.{name}", f"must be finite (row {int(np.argmax(bad)) + 1})",
                                      float(arr[bad][0]))
            if name != "time" and (arr < 0).any():
                k = int(np.argmax(arr < 0))
                raise HydrographError(f"hydrograph.{name}", f"must be >= 0 (row {k + 1})", float(arr[k]))
        if self.time[0] != 0.0:
            raise HydrographError("hydrograph.time_s", "must start at 0 (the arrival of the front)",
                                  float(self.time[0]))
        step = np.diff(self.time)
        if (step <= 0).any():
            k = int(np.argmax(step <= 0))
            raise HydrographError("hydrograph.time_s", f"must increase strictly (row {k + 2})",
                                  float(self.time[k + 1]))

    # ------------------------------------------------------------------ evaluation
    @property
    def held(self) -> str:
        return "width" if self.width is not None else "discharge"

    @property
    def duration(self) -> float:
        """Time of the last row [s]; no inflow after it."""
        return float(self.time[-1])

    def _interp(self, column, t):
        return np.interp(t, self.time, column, left=0.0, right=0.0)

    def at(self, t):
        """Velocity, depth and discharge at time(s) t; zero after the last row."""
        t = np.asarray(t, dtype=float)
        inside = t <= self.time[-1]
        u = np.where(inside, self._interp(self.velocity, t), 0.0)
        h = np.where(inside, self._interp(self.depth, t), 0.0)
        if self.discharge is not None:
            q = np.where(inside, self._interp(self.discharge, t), 0.0)
        else:
            q = u * h * np.where(inside, self._interp(self.width, t), 0.0)
        return u, h, q

    def _flux(self, t):
        u, h, q = self.at(t)
        return q, u * h

    def _segment_integrals(self):
        a, b = self.time[:-1], self.time[1:]
        q = _simpson(lambda t: self._flux(t)[0], a, b)
        uh = _simpson(lambda t: self._flux(t)[1], a, b)
        return (np.concatenate([[0.0], np.cumsum(q)]), np.concatenate([[0.0], np.cumsum(uh)]))

    def cumulative(self, t):
        """Arrived volume [m^3] and arrived volume per unit width [m^2] by time(s) t (exact)."""
        t = np.asarray(t, dtype=float)
        return self._one(0, t)[0], self._one(1, t)[0]

    @property
    def total_volume(self) -> float:
        """Integral of Q0 over the whole hydrograph [m^3]."""
        return float(self.cumulative(self.time[-1])[0])

    def _one(self, which, t):
        """cumulative[which] at times t and its rate (the flux Q or U h at t), by one Simpson rule."""
        if not hasattr(self, "_cum"):
            object.__setattr__(self, "_cum", self._segment_integrals())
        t = np.minimum(t, self.time[-1])
        k = np.clip(np.searchsorted(self.time, t, side="right") - 1, 0, len(self.time) - 2)
        a = self.time[k]
        fa, fm, fb = (self._flux(s)[which] for s in (a, 0.5 * (a + t), t))
        return self._cum[which][k] + (t - a) / 6.0 * (fa + 4.0 * fm + fb), fb

    def _table(self, which):
        """cumulative[which] on a fine grid of the hydrograph's duration (computed once), the
        brackets of :meth:`time_of`."""
        name = f"_table{which}"
        if not hasattr(self, name):
            grid = np.unique(np.concatenate([np.linspace(0.0, self.duration, 2049), self.time]))
            object.__setattr__(self, name, (grid, self.cumulative(grid)[which]))
        return getattr(self, name)

    def time_of(self, which: int, target, *, scale=1.0):
        """Earliest time at which ``scale`` x cumulative[which] reaches ``target`` (inf if never).

        ``which`` is 0 for the volume, 1 for the volume per unit width. Vectorised over
        ``target`` and ``scale``: the bracket from a table of the cumulative on a fine grid, then
        Newton's method safeguarded by bisection inside it (the cumulative is a polynomial of
        degree <= 4 in each row, its derivative the flux): the cumulative at the time found is the
        target to ~1e-12 relative; where the flux vanishes (the cumulative flat) the time itself is
        less sharp, without effect on what arrives.
        """
        target = np.atleast_1d(np.asarray(target, dtype=float) / np.asarray(scale, dtype=float))
        grid, table = self._table(which)
        k = np.searchsorted(table, target, side="left")  # first grid time with cumulative >= target
        never = k >= len(table)
        k = np.clip(k, 1, len(table) - 1)
        lo, hi = grid[k - 1], grid[k]
        with np.errstate(all="ignore"):
            c_lo, c_hi = table[k - 1], table[k]
            t = np.where(c_hi > c_lo, lo + (hi - lo) * (target - c_lo) / (c_hi - c_lo), hi)
            for _ in range(10):
                c, flux = self._one(which, t)
                below = c < target
                lo, hi = np.where(below, t, lo), np.where(below, hi, t)
                newton = t - (c - target) / flux
                t = np.where(np.isfinite(newton) & (newton >= lo) & (newton <= hi), newton, 0.5 * (lo + hi))
        return np.where(never, np.inf, np.where(target <= 0, 0.0, t))

    def __eq__(self, other):
        if not isinstance(other, Hydrograph):
            return NotImplemented
        return all(
            (a is None and b is None) or (a is not None and b is not None and np.array_equal(a, b))
            for a, b in ((self.time, other.time), (self.velocity, other.velocity),
                         (self.depth, other.depth), (self.width, other.width),
                         (self.discharge, other.discharge)))

    __hash__ = None
