"""Hazard x fragility: the annual rate of a barrier's failure from a site's frequency-magnitude
curve (issue 27), and the conventions of risk around it (discounting, benefit/cost, F-N).

The computation is the "classical damage" integral of seismic risk with the debris volume as the
intensity measure:

    lambda_f = integral of P(fail | v) |d lambda(>= v)|  (+ lambda(>= v_max) P(fail | v_max), tail "last")

A hazard curve is a measure on volumes: :meth:`HazardCurve.measure` gives its points and masses
(rates per year) on a fine grid, on the coarse grid of the fragility's volumes, or as OpenQuake's
``classical_damage`` bins them (:func:`openquake_occurrences`). Pure numpy/scipy: no I/O.
The formulas are re-derived from their sources (docs/risk.md); the published numbers
are test oracles only (no OpenQuake or CLIMADA code is copied: they are AGPL and GPL).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import special

__all__ = ["HazardCurve", "interpolate_fragility", "openquake_occurrences", "classical_damage",
           "lognormal_capacity", "present_value_factor", "net_present_value", "benefit_cost_ratio",
           "fn_curve", "hk_phi_verdict", "TAILS", "DISCOUNTING", "HK_PHI"]

#: What happens to the rate of events larger than the curve's last volume.
TAILS = ("last", "drop")
#: The discounting conventions: "annual" (sum over t = 0..n-1, the first year undiscounted, as
#: CLIMADA's net present value) and "continuous" ((1 - e^-rT)/r, OpenQuake's benefit/cost ratio).
DISCOUNTING = ("annual", "continuous")


@dataclass(frozen=True)
class HazardCurve:
    """A site's frequency-magnitude relation: ``rates[i]`` events a year with a volume >= ``volumes[i]``.

    ``kind``: "table" (log-log interpolation between rows), "power-law" (rate_at_min (v/v_min)^-b,
    exact between the two ends) or "scenarios" (a step curve: the events of scenario i are those
    between it and the next, all at its volume). Nothing below ``volumes[0]`` is counted; the rate
    above the last volume is placed there (``tail = "last"``) or dropped (``"drop"``).
    """

    volumes: np.ndarray
    rates: np.ndarray
    kind: str = "table"
    tail: str = "last"
    b: float | None = None

    def __post_init__(self):
        v, r = np.asarray(self.volumes, dtype=float), np.asarray(self.rates, dtype=float)
        object.__setattr__(self, "volumes", v)
        object.__setattr__(self, "rates", r)
        if v.ndim != 1 or v.shape != r.shape or v.size < 1:
            raise ValueError("volumes and rates must be 1-D of one length >= 1")
        if not (np.all(np.isfinite(v)) and np.all(v > 0) and np.all(np.diff(v) > 0)):
            raise ValueError("volumes must be finite, > 0 and increasing")
        if not (np.all(np.isfinite(r)) and np.all(r > 0) and np.all(np.diff(r) < 0)):
            raise ValueError("rates must be finite, > 0 and strictly falling")
        if self.kind not in ("table", "power-law", "scenarios"):
            raise ValueError(f"kind must be table, power-law or scenarios, not {self.kind!r}")
        if self.kind != "scenarios" and v.size < 2:
            raise ValueError("a table or power-law curve needs two volumes at least")
        if self.tail not in TAILS:
            raise ValueError(f"tail must be one of {TAILS}, not {self.tail!r}")

    @classmethod
    def power_law(cls, rate_at_min: float, v_min: float, v_max: float, b: float, tail: str = "last"):
        """lambda(>= v) = rate_at_min (v / v_min)^-b on [v_min, v_max]."""
        if not (rate_at_min > 0 and 0 < v_min < v_max and b > 0):
            raise ValueError("power law: rate_at_min > 0, 0 < v_min < v_max and b > 0")
        return cls(np.array([v_min, v_max]), np.array([rate_at_min, rate_at_min * (v_max / v_min) ** -b]),
                   "power-law", tail, float(b))

    @classmethod
    def scenarios(cls, volumes, return_periods, tail: str = "last"):
        """Design events: lambda(>= v_i) = 1 / T_i, sorted by volume."""
        v, t = np.asarray(volumes, dtype=float), np.asarray(return_periods, dtype=float)
        order = np.argsort(v)
        return cls(v[order], 1.0 / t[order], "scenarios", tail)

    @property
    def support(self) -> tuple[float, float]:
        return float(self.volumes[0]), float(self.volumes[-1])

    @property
    def total_rate(self) -> float:
        """lambda(>= v_min): every event the curve counts (a year's events at the barrier)."""
        return float(self.rates[0]) if self.tail == "last" else float(self.rates[0] - self.rates[-1])

    def rate(self, v) -> np.ndarray:
        """lambda(>= v) on the support (log-log between rows; the scenarios' step; NaN outside)."""
        v = np.asarray(v, dtype=float)
        lo, hi = self.support
        inside = (v >= lo * (1 - 1e-12)) & (v <= hi * (1 + 1e-12))
        lv = np.log(np.clip(v, lo, hi))
        if self.kind == "power-law":
            out = self.rates[0] * np.exp(-self.b * (lv - np.log(lo)))
        elif self.kind == "table":
            out = np.exp(np.interp(lv, np.log(self.volumes), np.log(self.rates)))
        else:   # lambda(>= v) = lambda_i for v_{i-1} < v <= v_i
            idx = np.searchsorted(self.volumes, np.clip(v, lo, hi) * (1 - 1e-12), side="left")
            out = self.rates[np.minimum(idx, self.rates.size - 1)]
        return np.where(inside, out, np.nan)

    def measure(self, edges=None) -> tuple[np.ndarray, np.ndarray]:
        """Points and rate masses [1/yr] of the curve: each bin [e_k, e_k+1) carries
        lambda(e_k) - lambda(e_k+1) at its geometric midpoint, and the last volume the tail's
        lambda(>= v_max) (none with ``tail = "drop"``). ``edges`` (increasing, spanning the
        support) default to 4,096 log-spaced bins; the scenarios are atoms at their volumes."""
        tail = self.rates[-1] if self.tail == "last" else 0.0
        if self.kind == "scenarios":
            mass = np.append(-np.diff(self.rates), tail)
            return self.volumes.copy(), mass
        lo, hi = self.support
        e = np.geomspace(lo, hi, 4097) if edges is None else np.asarray(edges, dtype=float)
        lam = self.rate(e)
        points = np.sqrt(e[:-1] * e[1:])
        return np.append(points, hi), np.append(-np.diff(lam), tail)

    def coarse(self, nodes) -> np.ndarray:
        """The rate mass [1/yr] each of the fragility's ``nodes`` stands for: the bins between the
        geometric midpoints of neighbours (the first from v_min, the last to v_max with the tail)."""
        nodes = np.asarray(nodes, dtype=float)
        lo, hi = self.support
        if self.kind == "scenarios":   # each scenario's mass to its nearest node (in ln v)
            pts, mass = self.measure()
            out = np.zeros(nodes.size)
            np.add.at(out, np.abs(np.log(pts)[:, None] - np.log(nodes)[None, :]).argmin(axis=1), mass)
            return out
        mids = np.sqrt(nodes[:-1] * nodes[1:])
        e = np.concatenate([[lo], mids, [hi]])
        m = -np.diff(self.rate(e))
        if self.tail == "last":
            m[-1] += self.rates[-1]
        return m


def interpolate_fragility(nodes, p, v, probit=None) -> np.ndarray:
    """P(fail | v) between the fragility's ``nodes`` (increasing volumes) with values ``p``:
    linear in (ln v, Phi^-1(P)) -- exact for a lognormal fragility -- on segments whose two
    ends are ``probit`` (default: 0 < p < 1; a run gives 0 < k < n hits), else linear in P.
    ``p`` may carry leading axes (..., nodes); ``v`` is clipped to the nodes' span."""
    nodes, p, v = np.asarray(nodes, dtype=float), np.asarray(p, dtype=float), np.asarray(v, dtype=float)
    if nodes.size == 1:
        return np.broadcast_to(p[..., :1], p.shape[:-1] + v.shape).copy()
    probit = (p > 0) & (p < 1) if probit is None else np.asarray(probit, bool)
    ln_n, ln_v = np.log(nodes), np.log(np.clip(v, nodes[0], nodes[-1]))
    k = np.clip(np.searchsorted(ln_n, ln_v, side="right") - 1, 0, nodes.size - 2)
    t = (ln_v - ln_n[k]) / (ln_n[k + 1] - ln_n[k])
    p0, p1 = p[..., k], p[..., k + 1]
    both = probit[..., k] & probit[..., k + 1]
    with np.errstate(invalid="ignore", divide="ignore"):
        z0, z1 = special.ndtri(np.where(both, p0, 0.5)), special.ndtri(np.where(both, p1, 0.5))
        smooth = special.ndtr(z0 + t * (z1 - z0))
    return np.where(both, smooth, p0 + t * (p1 - p0))


# -------------------------------------------------------------- OpenQuake's classical damage

def openquake_occurrences(rates) -> np.ndarray:
    """OpenQuake's occurrence rate per intensity level: the pairwise differences of the pairwise
    means of [lambda_1, lambda_1, lambda_2, ..., lambda_n, lambda_n] (one per level; its ends carry
    half a bin each). docs/risk.md E1, step 2."""
    r = np.asarray(rates, dtype=float)
    padded = np.concatenate([r[:1], r, r[-1:]])
    means = 0.5 * (padded[:-1] + padded[1:])
    return -np.diff(means)


def classical_damage(poes, investigation_time, fragility, risk_investigation_time) -> np.ndarray:
    """Damage-state probabilities over ``risk_investigation_time`` from a hazard curve given as
    probabilities of exceedance ``poes`` in ``investigation_time`` at each intensity level, and
    ``fragility`` (states x levels) of P(state reached | level), states ordered by severity: the
    first is "no damage". OpenQuake's classical_damage as re-derived in docs/risk.md
    (E1, E2)."""
    lam = -np.log1p(-np.asarray(poes, dtype=float)) / investigation_time
    occ = openquake_occurrences(lam)
    reached = 1.0 - np.exp(-risk_investigation_time * (np.asarray(fragility, dtype=float) @ occ))
    return -np.diff(np.concatenate([[1.0], reached, [0.0]]))


def lognormal_capacity(mean, std, x) -> np.ndarray:
    """P(capacity <= x) of a lognormal capacity of given mean and std (OpenQuake's continuous
    fragility: sigma = sqrt(ln(1 + s^2/m^2)), median = m^2 / sqrt(s^2 + m^2))."""
    sigma = np.sqrt(np.log1p((std / mean) ** 2))
    median = mean**2 / np.sqrt(std**2 + mean**2)
    with np.errstate(divide="ignore"):
        return special.ndtr((np.log(np.asarray(x, dtype=float)) - np.log(median)) / sigma)


# -------------------------------------------------------------- money over time

def present_value_factor(rate: float, years: float, discounting: str = "annual") -> float:
    """What a constant yearly amount over ``years`` is worth today: sum_{t=0}^{n-1} (1+r)^-t
    ("annual", the first year undiscounted) or (1 - e^-rT)/r ("continuous"); ``years`` at r = 0."""
    if discounting not in DISCOUNTING:
        raise ValueError(f"discounting must be one of {DISCOUNTING}, not {discounting!r}")
    if rate == 0:
        return float(years)
    if discounting == "continuous":
        return float(-np.expm1(-rate * years) / rate)
    n = int(round(years))
    return float(np.sum((1.0 + rate) ** -np.arange(n)))


def net_present_value(values, rate: float) -> float:
    """sum_t values[t] / (1 + r)^t, t = 0, 1, ...: the first value undiscounted (CLIMADA's)."""
    v = np.asarray(values, dtype=float)
    return float(np.sum(v * (1.0 + rate) ** -np.arange(v.size)))


def benefit_cost_ratio(eal_before, eal_after, cost, rate, years) -> float:
    """(EAL_before - EAL_after) (1 - e^-rT) / (r C): the expected annual loss averted over the
    life, continuously discounted, per unit of cost (OpenQuake's ``bcr``)."""
    return float((eal_before - eal_after) * present_value_factor(rate, years, "continuous") / cost)


# -------------------------------------------------------------- societal risk

def fn_curve(n_levels, rate_at_least) -> np.ndarray:
    """Rows (N, F): F the rate [1/yr] of events with N or more fatalities, for N > 0 where F > 0."""
    n, f = np.asarray(n_levels, dtype=float), np.asarray(rate_at_least, dtype=float)
    keep = (n > 0) & (f > 0)
    return np.column_stack([n[keep], f[keep]])


#: Hong Kong's societal-risk criterion (HKPSG Ch. 12 s. 4, against which GEO Report 75 was
#: benchmarked): unacceptable above F = 1e-3 / N, acceptable below F = 1e-5 / N, ALARP between, and
#: N above 1,000 unacceptable (the vertical cut-off). docs/risk.md 1(c).
HK_PHI = {"unacceptable": 1e-3, "acceptable": 1e-5, "cutoff_N": 1000.0, "individual_risk": 1e-5}

#: A point within this relative distance of a line is on it (1e-3/10 is not 1e-4 in floating point).
_ON_LINE = 1e-9


def hk_phi_verdict(n, f, criteria=None) -> np.ndarray:
    """The verdict on each F-N point: "unacceptable" above the upper line F = a/N or past the
    cut-off N > N_max (with F > 0), "acceptable" below the lower line F = c/N, "ALARP" between --
    a point on a line is not above it. ``criteria``: :data:`HK_PHI`'s keys (a user's lines)."""
    c = HK_PHI if criteria is None else criteria
    n, f = np.asarray(n, dtype=float), np.asarray(f, dtype=float)
    fn = n * f
    above = fn > c["unacceptable"] * (1 + _ON_LINE)
    below = fn < c["acceptable"] * (1 - _ON_LINE)
    past = (n > c["cutoff_N"]) & (f > 0)
    return np.where(above | past, "unacceptable", np.where(below, "acceptable", "ALARP"))
