r"""Which deposition mechanism occurs: the mechanism map of the DEM (Section 4; issue 15).

The report diagnosed the mechanism with a distinct-element model: debris of low friction piles up
against the barrier, frictional debris runs up a wedge at about its friction angle. The tool's
DEM rung (:mod:`flexbarrier.dem`) repeats that diagnosis over a sweep of the inputs that decide
it -- the friction angle :math:`\phi`, the front's Froude number :math:`Fr = U_0/\sqrt{g h_0}` and
the path angle :math:`\theta` -- and a logistic classifier fitted to the sweep
(``studies/geo309_section4/mechanism_map.py``) gives

.. math:: p(\text{pile-up}) = \frac{1}{1 + \exp[-(b_0 + b_1 \phi + b_2 Fr + b_3 \theta)]}

with ``[model] mechanism_rule = "diagnosed"`` the jobs report, beside the maximum of the report,

.. math:: E_{diag} = p\,E_{pile-up} + (1 - p)\,E_{run-up}

(:math:`E_{pile-up}` the larger of the pile-up forms asked for), with no extra random draw. The
classifier is data, read by :func:`flexbarrier.io.load_mechanism_map`; this module only evaluates
it (pure, vectorised). Outside the region it was fitted on it gives no probability (NaN) and the
blend falls back to the maximum.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["MechanismMap", "froude_number", "diagnosed_energy", "mixture_energy"]

G = 9.81


def froude_number(velocity, depth):
    """Froude number of the approaching front, U0 / sqrt(g h0) [-] (NaN where h0 <= 0).

    >>> round(float(froude_number(9.0, 0.5)), 3)
    4.064
    """
    u, h = np.asarray(velocity, dtype=float), np.asarray(depth, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(h > 0, u / np.sqrt(G * np.where(h > 0, h, 1.0)), np.nan)


@dataclass(frozen=True)
class MechanismMap:
    """A fitted logistic classifier p(pile-up | phi, Fr, theta) and the region it holds on.

    ``intercept`` and ``coef`` (per degree of friction, per unit of Froude number, per degree of
    path angle) are the fit; ``bootstrap`` an (n, 4) array of refits on resampled runs, for the
    band of p; ``region`` the box of the sweep: ``friction_angle_deg``, ``path_angle_deg``,
    ``froude_number`` as [low, high], and ``path_minus_friction_deg_min``.
    """

    intercept: float
    coef: tuple
    region: dict
    bootstrap: np.ndarray | None = None
    source: str = ""
    #: how well it classifies its own 64 runs: in sample and leave-one-out (issue 26)
    error: dict | None = None

    @classmethod
    def from_dict(cls, doc: dict) -> "MechanismMap":
        boot = doc.get("bootstrap")
        error = {k: doc[k] for k in ("runs", "runs_pile_up", "misclassified_at_0.5", "misclassified_leave_one_out")
                 if k in doc}
        return cls(float(doc["intercept"]), tuple(float(c) for c in doc["coef"]), dict(doc["region"]),
                   None if boot is None else np.asarray(boot, dtype=float), str(doc.get("source", "")), error or None)

    def inside(self, friction_angle, velocity, depth, path_angle):
        """True where (phi, Fr, theta) lies in the region the classifier was fitted on."""
        phi, theta = np.asarray(friction_angle, dtype=float), np.asarray(path_angle, dtype=float)
        fr = froude_number(velocity, depth)
        r = self.region
        ok = np.ones(np.broadcast(phi, theta, fr).shape, dtype=bool)
        for v, key in ((phi, "friction_angle_deg"), (theta, "path_angle_deg"), (fr, "froude_number")):
            lo, hi = r[key]
            ok &= (v >= lo) & (v <= hi)         # NaN compares False: outside
        return ok & (theta - phi >= r.get("path_minus_friction_deg_min", -np.inf))

    def _logit(self, b, phi, fr, theta):
        z = b[0] + b[1] * phi + b[2] * fr + b[3] * theta
        return 0.5 * (1.0 + np.tanh(0.5 * z))   # the logistic function, without overflow at |z| large

    def probability(self, friction_angle, velocity, depth, path_angle):
        """p(pile-up) where inside the region, NaN outside.

        >>> m = MechanismMap(0.0, (-1.0, 0.0, 0.0), {"friction_angle_deg": [0, 20], "path_angle_deg": [20, 40],
        ...                  "froude_number": [0, 10]})
        >>> [round(float(p), 3) for p in m.probability([0.0, 2.0, 30.0], 5.0, 1.0, 30.0)]
        [0.5, 0.119, nan]
        """
        phi, theta = np.asarray(friction_angle, dtype=float), np.asarray(path_angle, dtype=float)
        fr = froude_number(velocity, depth)
        p = self._logit((self.intercept, *self.coef), phi, fr, theta)
        return np.where(self.inside(phi, velocity, depth, theta), p, np.nan)

    def band(self, friction_angle, velocity, depth, path_angle, level=0.90):
        """The central ``level`` band of p over the bootstrap refits, as (low, high); NaN outside
        the region or without a bootstrap."""
        phi, theta = np.asarray(friction_angle, dtype=float), np.asarray(path_angle, dtype=float)
        fr = froude_number(velocity, depth)
        shape = np.broadcast(phi, theta, fr).shape
        if self.bootstrap is None or len(self.bootstrap) == 0:
            nan = np.full(shape, np.nan)
            return nan, nan
        b = self.bootstrap.T.reshape((4, -1) + (1,) * len(shape))
        ps = self._logit(b, phi, fr, theta)
        lo, hi = np.quantile(ps, [(1 - level) / 2, (1 + level) / 2], axis=0)
        inside = self.inside(phi, velocity, depth, theta)
        return np.where(inside, lo, np.nan), np.where(inside, hi, np.nan)


def mixture_energy(p, draw, pileup_energy, runup_energy, maximum):
    """An event's E_B under the diagnosed mechanism (issue 26): the pile-up energy where the event's
    own uniform ``draw`` falls below p = p(pile-up), the run-up energy otherwise, the ``maximum``
    outside the map (NaN p). A sample of the mixture P(E > e) = E[p 1(E_pu > e) + (1 - p) 1(E_ru > e)]:
    an energy some event has, where the blend p E_pu + (1 - p) E_ru is one none has.

    >>> [float(e) for e in mixture_energy(np.array([0.25, 0.25, np.nan]), np.array([0.1, 0.9, 0.5]),
    ...                                   400.0, 200.0, 500.0)]
    [400.0, 200.0, 500.0]
    """
    p = np.asarray(p, dtype=float)
    pick = np.where(np.asarray(draw, dtype=float) < p, np.asarray(pileup_energy, dtype=float),
                    np.asarray(runup_energy, dtype=float))
    return np.where(np.isnan(p), maximum, pick)


def diagnosed_energy(p, pileup_energy, runup_energy, maximum):
    """p E_pile-up + (1 - p) E_run-up where p is known, the ``maximum`` where it is not (NaN p:
    outside the mechanism map). Any NaN energy stays NaN.

    >>> [float(e) for e in diagnosed_energy(np.array([0.25, np.nan]), 400.0, 200.0, 400.0)]
    [250.0, 400.0]
    """
    p = np.asarray(p, dtype=float)
    blend = p * np.asarray(pileup_energy, dtype=float) + (1.0 - p) * np.asarray(runup_energy, dtype=float)
    return np.where(np.isnan(p), maximum, blend)
