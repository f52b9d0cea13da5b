"""The barrier of Section 7: its force-deflection characteristic F_B = f(Delta, Delta_p) (eq. 7.1),
its residual height after an impact, and its period at first contact.

Pure numpy, no state: the scene layer reads :class:`BarrierCurve` (a scene's ``[barrier]`` curve)
without loading the dynamic model (:mod:`flexbarrier.physics.interaction`), which re-exports all
three names.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import BarrierCurveError

__all__ = ["BarrierCurve", "residual_height", "first_contact_period", "capacity_exceeded", "capacity_ratio"]

#: The one capacity rule (issue 25): a deflection within this relative tolerance of the capacity
#: has reached it (a run stopped *at* its capacity event lands on it to rounding).
CAPACITY_RTOL = 1e-9


def capacity_exceeded(deflection, capacity):
    """1.0 where the deflection has reached the capacity (to :data:`CAPACITY_RTOL`), 0.0 where not,
    NaN where the deflection is NaN (a run that did not finish is neither).

    >>> capacity_exceeded([0.5, 1.0 - 1e-12, float("nan")], 1.0).tolist()
    [0.0, 1.0, nan]
    """
    d = np.asarray(deflection, dtype=float)
    return np.where(np.isnan(d), np.nan, (d >= capacity * (1 - CAPACITY_RTOL)).astype(float))


def capacity_ratio(deflection, capacity):
    """Deflection over capacity as a margin's ratio: > 1 wherever :func:`capacity_exceeded` is 1
    (the capacity is shrunk by twice the rule's tolerance, so the two never disagree)."""
    return np.asarray(deflection, dtype=float) / (capacity * (1 - 2 * CAPACITY_RTOL))


@dataclass(frozen=True, eq=False)
class BarrierCurve:
    """Force-deflection characteristic F_B = f(Delta) of a barrier, piecewise linear (eq. 7.1).

    Parameters
    ----------
    deflection : array_like
        Deflections [m], starting at 0, strictly increasing.
    force : array_like
        Barrier reaction at those deflections [N], >= 0. Beyond the last point the curve
        continues with its last slope (lock-up).
    capacity : float, optional
        Deflection at which the barrier's capacity is exceeded [m] (default: the last point).
    unloading_stiffness : float, optional
        Slope [N/m] of unloading from the largest deflection reached so far, Delta_p: the
        force on unloading and reloading is min(f(Delta), f(Delta_p) - k_u (Delta_p - Delta)),
        never below 0 -- brake elements and stretched rings do not give back what they took.
        ``None`` (default) unloads along the curve itself (nonlinear elastic).
    """

    deflection: np.ndarray
    force: np.ndarray
    capacity: float | None = None
    name: str = "barrier"
    unloading_stiffness: float | None = None
    kind: str = "table"               # or the parametric family of :meth:`from_rating`

    def __post_init__(self):
        d = np.asarray(self.deflection, dtype=float)
        f = np.asarray(self.force, dtype=float)
        if d.ndim != 1 or f.shape != d.shape or d.size < 2:
            raise BarrierCurveError("barrier.curve", "needs at least two (deflection, force) points of equal length")
        if not (np.all(np.isfinite(d)) and np.all(np.isfinite(f))):
            raise BarrierCurveError("barrier.curve", "must be finite numbers")
        if d[0] != 0.0:
            raise BarrierCurveError("barrier.curve.deflection", "must start at 0 m", float(d[0]))
        if np.any(np.diff(d) <= 0):
            k = int(np.argmax(np.diff(d) <= 0)) + 1
            raise BarrierCurveError("barrier.curve.deflection", f"must increase strictly (point {k + 1})", float(d[k]))
        if np.any(f < 0):
            k = int(np.argmax(f < 0))
            raise BarrierCurveError("barrier.curve.force", f"must be >= 0 (point {k + 1})", float(f[k]))
        if np.any(np.diff(f) < 0):
            k = int(np.argmax(np.diff(f) < 0)) + 1
            raise BarrierCurveError("barrier.curve.force", f"must not decrease with deflection (point {k + 1})",
                                    float(f[k]), hint="a softening barrier has no unique response in this model")
        if f[-1] <= 0:
            raise BarrierCurveError("barrier.curve.force", "must rise above 0 somewhere", float(f[-1]))
        cap = float(d[-1]) if self.capacity is None else float(self.capacity)
        if not (math.isfinite(cap) and cap > 0):
            raise BarrierCurveError("barrier.curve.capacity", "must be > 0 m", cap)
        ku = self.unloading_stiffness
        if ku is not None:
            ku = float(ku)
            if not (math.isfinite(ku) and ku > 0):
                raise BarrierCurveError("barrier.unloading_stiffness", "must be > 0 N/m", ku)
        object.__setattr__(self, "deflection", d)
        object.__setattr__(self, "force", f)
        object.__setattr__(self, "capacity", cap)
        object.__setattr__(self, "unloading_stiffness", ku)

    @classmethod
    def from_rating(cls, kind: str, energy_rating_kJ: float, max_deflection: float, *,
                    elastic_fraction: float = 0.1, lockup_factor: float = 20.0) -> "BarrierCurve":
        """A parametric family whose area up to ``max_deflection`` is the energy rating.

        ``"elastic"``: F = k Delta, unloading along itself. ``"brake"``: elastic up to
        ``elastic_fraction`` of the maximum deflection, then a plateau (brake elements) to
        the maximum deflection, then lock-up with ``lockup_factor`` times the elastic
        stiffness; unloads plastically with the elastic stiffness. ``"lockup"``: the same
        loading curve, unloading along itself (the lock-up branch as a stiff spring).
        """
        e = float(energy_rating_kJ) * 1e3
        dm = float(max_deflection)
        if not (e > 0 and dm > 0):
            raise BarrierCurveError("barrier", "energy rating and maximum deflection must be > 0",
                                    (energy_rating_kJ, max_deflection))
        if kind == "elastic":
            k = 2 * e / dm**2
            return cls([0.0, dm], [0.0, k * dm], capacity=dm, name=f"elastic {energy_rating_kJ:g} kJ", kind=kind)
        if kind in ("brake", "lockup"):
            de = elastic_fraction * dm
            fp = e / (dm - de / 2)                        # area: fp de/2 + fp (dm - de) = e
            k = fp / de
            return cls([0.0, de, dm, dm * 1.05], [0.0, fp, fp, fp + lockup_factor * k * 0.05 * dm],
                       capacity=dm, name=f"{kind} {energy_rating_kJ:g} kJ",
                       unloading_stiffness=k if kind == "brake" else None, kind=kind)
        raise BarrierCurveError("barrier.curve", "must be 'elastic', 'brake' or 'lockup'", kind)

    def __call__(self, delta, peak=None):
        """F_B at deflection ``delta``; with ``peak`` (largest deflection so far) on unloading."""
        delta = np.asarray(delta, dtype=float)
        out = self._loading(delta)
        if peak is not None and self.unloading_stiffness is not None:
            peak = np.maximum(np.asarray(peak, dtype=float), delta)
            out = np.minimum(out, self._loading(peak) - self.unloading_stiffness * (peak - delta))
        # an upstream (negative) deflection: the net goes slack, no reaction
        return np.where(delta < 0, 0.0, np.maximum(out, 0.0))

    def _loading(self, delta):
        d, f = self.deflection, self.force
        slope_end = (f[-1] - f[-2]) / (d[-1] - d[-2])
        return np.where(delta > d[-1], f[-1] + slope_end * (delta - d[-1]), np.interp(delta, d, f))

    def energy(self, delta):
        """Area under the loading curve from 0 to delta [J] (exact for the piecewise-linear curve)."""
        delta = float(delta)
        x = np.union1d(self.deflection[self.deflection < delta], [0.0, delta])
        y = self._loading(x)
        return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(x)))


def residual_height(barrier_height, deflection):
    """Residual height of a barrier of height H deflected by Delta [m].

    A documented geometric model, not a result of the report: the net is taken as a panel of
    height H rotating about its foot, its top displaced downstream by the residual
    deflection, so h_r = sqrt(H^2 - Delta^2) (0 once Delta >= H). ETAG 027 declares the
    measured residual height of a kit after its MEL test; where a manufacturer gives it, use
    that instead.

    It is an upper bound, optimistic against a real net (issue 16): a rigid panel keeps its
    length, while a ring net also sags between its posts and its support ropes lengthen, so
    at the same top displacement a net stands lower. At a deflection of half its height the
    panel keeps 87 % (ETAG 027's best category, A, needs >= 50 % -- the model cannot tell A
    from B or C); it is not used for a category or any check.
    """
    h = np.asarray(barrier_height, dtype=float)
    d = np.maximum(np.asarray(deflection, dtype=float), 0.0)
    return np.sqrt(np.maximum(h * h - d * d, 0.0))


def first_contact_period(curve: "BarrierCurve", barrier_mass) -> np.ndarray:
    """T = 2 pi sqrt(m_b / k_0) [s]: the barrier's period at first contact (the deposit still empty),
    k_0 the first rising slope of its curve. The fixed step must resolve it (issue 16)."""
    slopes = np.diff(curve.force) / np.diff(curve.deflection)
    k0 = float(slopes[np.argmax(slopes > 0)])
    return 2.0 * np.pi * np.sqrt(np.asarray(barrier_mass, dtype=float) / k0)
