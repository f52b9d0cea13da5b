"""Uncertain inputs: named distributions in physical space, and their joint distribution.

Every distribution is given by parameters of the variable itself (mean and standard deviation
of the variable, not of its logarithm), named explicitly, and is backed by a frozen
``scipy.stats`` distribution. A bad specification raises :class:`SpecError`, one line naming
the field, the rule and the value.

The scipy law is built on first use only: importing ``scipy.stats`` costs about 0.7 s, and
the marginals a study uses most (normal, lognormal, uniform, triangular, fixed) have their
moments, support and inverse CDF in closed form here, so a Monte Carlo job on them never
imports it (docs/performance.md).

Correlation is a Gaussian copula (Nataf): the inputs are X_i = F_i^-1(Phi(Z_i)) with Z standard
normal of correlation R_Z. ``kind="rank"`` takes Spearman rank correlations (R_Z = 2 sin(pi
rho / 6), exact for the copula); ``kind="linear"`` takes Pearson correlations of the X
themselves and solves the Nataf integral for R_Z (closed form for two lognormals, Gauss-Hermite
quadrature otherwise).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Mapping

import numpy as np
from scipy import special

from .errors import SpecError, finite_number

__all__ = ["SpecError", "Distribution", "distribution", "Joint", "PARAMETERS"]

EULER_GAMMA = 0.5772156649015329


#: Parameters each distribution takes, in physical space.
PARAMETERS = {
    "normal": ("mean", "std"),
    "lognormal": ("mean", "std"),
    "uniform": ("lower", "upper"),
    "triangular": ("lower", "mode", "upper"),
    "truncated-normal": ("mean", "std", "lower", "upper"),
    "gumbel": ("mean", "std"),
    "beta": ("alpha", "beta", "lower", "upper"),
    "fixed": ("value",),
}
_ALIASES = {"truncnormal": "truncated-normal", "truncated_normal": "truncated-normal",
            "gumbel-max": "gumbel", "constant": "fixed"}


@dataclass(frozen=True)
class Distribution:
    """One uncertain input: its kind and parameters (physical space); ``frozen`` is its
    scipy.stats law, built when first needed."""

    kind: str
    params: tuple

    @property
    def fixed(self) -> bool:
        return self.kind == "fixed"

    @cached_property
    def _p(self) -> dict:
        return dict(self.params)

    @cached_property
    def _lognormal(self) -> tuple[float, float]:
        """(sigma, median) of a lognormal given by the mean and std of the variable."""
        mean, std = self._p["mean"], self._p["std"]
        s2 = math.log1p((std / mean) ** 2)
        return math.sqrt(s2), mean * math.exp(-0.5 * s2)

    @cached_property
    def frozen(self):
        """The frozen ``scipy.stats`` law (None for a fixed value)."""
        from scipy import stats
        p, kind = self._p, self.kind
        if kind == "normal":
            return stats.norm(p["mean"], p["std"])
        if kind == "lognormal":
            sigma, median = self._lognormal
            return stats.lognorm(s=sigma, scale=median)
        if kind == "uniform":
            return stats.uniform(p["lower"], p["upper"] - p["lower"])
        if kind == "triangular":
            width = p["upper"] - p["lower"]
            return stats.triang((p["mode"] - p["lower"]) / width, loc=p["lower"], scale=width)
        if kind == "truncated-normal":
            a, b = (p["lower"] - p["mean"]) / p["std"], (p["upper"] - p["mean"]) / p["std"]
            return stats.truncnorm(a, b, loc=p["mean"], scale=p["std"])
        if kind == "gumbel":  # of maxima; mean and std of the variable
            scale = p["std"] * math.sqrt(6.0) / math.pi
            return stats.gumbel_r(loc=p["mean"] - EULER_GAMMA * scale, scale=scale)
        if kind == "beta":
            return stats.beta(p["alpha"], p["beta"], loc=p["lower"], scale=p["upper"] - p["lower"])
        return None

    @property
    def native(self) -> str:
        """The variate this marginal maps most cheaply: ``"normal"`` (normal, lognormal) or
        ``"uniform"`` (every other law, through its inverse CDF)."""
        return "normal" if self.kind in ("normal", "lognormal") else "uniform"

    def ppf(self, u):
        """The inverse CDF at probabilities u (closed form where there is one)."""
        p = self._p
        if self.fixed:
            return np.full(np.shape(u), p["value"])
        if self.kind == "uniform":
            return p["lower"] + (p["upper"] - p["lower"]) * np.asarray(u, dtype=float)
        if self.kind == "triangular":   # scipy's generic ppf is several times slower
            a, c, b = p["lower"], p["mode"], p["upper"]
            u = np.asarray(u, dtype=float)
            fc = (c - a) / (b - a)
            return np.where(u < fc, a + np.sqrt(u * (b - a) * (c - a)),
                            b - np.sqrt((1.0 - u) * (b - a) * (b - c)))
        if self.kind in ("normal", "lognormal"):
            return self.from_normal(special.ndtri(u))
        return self.frozen.ppf(u)

    def cdf(self, x):
        return self.frozen.cdf(x)

    def from_normal(self, z):
        """The variable at standard normal z (x = F^-1(Phi(z))), directly for normal and lognormal."""
        if self.kind == "normal":
            return self._p["mean"] + self._p["std"] * z
        if self.kind == "lognormal":
            sigma, median = self._lognormal
            return median * np.exp(sigma * z)
        if self.kind in ("fixed", "uniform", "triangular"):
            return self.ppf(special.ndtr(z))
        # the upper half through the survival function: ppf(ndtr(z)) loses digits as ndtr(z)
        # tends to 1 (2e-9 relative at z = 6 for a Gumbel), which FORM and IS points reach
        z = np.asarray(z, dtype=float)
        up = z > 0
        x = np.empty_like(z)
        x[~up] = self.frozen.ppf(special.ndtr(z[~up]))
        x[up] = self.frozen.isf(special.ndtr(-z[up]))
        return x[()] if x.ndim == 0 else x

    @property
    def mean(self) -> float:
        p = self._p
        if self.kind == "fixed":
            return p["value"]
        if self.kind in ("normal", "lognormal", "gumbel"):
            return p["mean"]
        if self.kind == "uniform":
            return 0.5 * (p["lower"] + p["upper"])
        if self.kind == "triangular":
            return (p["lower"] + p["mode"] + p["upper"]) / 3.0
        return float(self.frozen.mean())

    @property
    def std(self) -> float:
        p = self._p
        if self.kind == "fixed":
            return 0.0
        if self.kind in ("normal", "lognormal", "gumbel"):
            return p["std"]
        if self.kind == "uniform":
            return (p["upper"] - p["lower"]) / math.sqrt(12.0)
        if self.kind == "triangular":
            a, c, b = p["lower"], p["mode"], p["upper"]
            return math.sqrt((a * a + b * b + c * c - a * b - a * c - b * c) / 18.0)
        return float(self.frozen.std())

    @property
    def support(self) -> tuple[float, float]:
        p = self._p
        if self.kind == "fixed":
            return (p["value"],) * 2
        if self.kind in ("normal", "gumbel"):
            return (-math.inf, math.inf)
        if self.kind == "lognormal":
            return (0.0, math.inf)
        if self.kind in ("uniform", "triangular", "truncated-normal", "beta"):
            return (p["lower"], p["upper"])
        return tuple(float(v) for v in self.frozen.support())

    def describe(self) -> dict:
        """The parameters as given and the moments they imply (echoed back to the user)."""
        return {"distribution": self.kind, **dict(self.params), "implied_mean": self.mean,
                "implied_std": self.std, "support": list(self.support)}


def _num(name, key, value):
    x = finite_number(value)
    if x is None:
        raise SpecError(f"{name}.{key}", "must be a finite number", value)
    return x


def distribution(spec: Mapping, name: str = "input") -> Distribution:
    """Build a :class:`Distribution` from ``{"distribution": kind, <parameters>}``.

    >>> d = distribution({"distribution": "lognormal", "mean": 9.0, "std": 1.8})
    >>> round(d.mean, 12), round(d.std, 12)
    (9.0, 1.8)
    """
    if not isinstance(spec, Mapping):
        raise SpecError(name, "must be a table with a 'distribution' key", spec)
    kind = spec.get("distribution")
    if kind is None:
        raise SpecError(f"{name}.distribution", "is required", hint="one of " + ", ".join(PARAMETERS))
    kind = _ALIASES.get(str(kind).lower(), str(kind).lower())
    if kind not in PARAMETERS:
        raise SpecError(f"{name}.distribution", "unknown distribution", spec.get("distribution"),
                        "one of " + ", ".join(PARAMETERS))
    keys = PARAMETERS[kind]
    extra = set(spec) - set(keys) - {"distribution"}
    if extra:
        raise SpecError(f"{name}.{sorted(extra)[0]}", f"not a parameter of {kind}",
                        hint=f"{kind} takes " + ", ".join(keys))
    missing = [k for k in keys if k not in spec]
    if missing:
        raise SpecError(f"{name}.{missing[0]}", f"is required for {kind}",
                        hint=f"{kind} takes " + ", ".join(keys))
    p = {k: _num(name, k, spec[k]) for k in keys}

    def need(cond, key, rule):
        if not cond:
            raise SpecError(f"{name}.{key}", rule, p[key])

    if kind in ("normal", "lognormal", "gumbel", "truncated-normal"):
        need(p["std"] > 0, "std", "must be > 0")
    if kind == "lognormal":
        need(p["mean"] > 0, "mean", "must be > 0 for a lognormal")
    if kind in ("uniform", "triangular", "truncated-normal", "beta"):
        need(p["upper"] > p["lower"], "upper", "must be > lower")
    if kind == "triangular":
        need(p["lower"] <= p["mode"] <= p["upper"], "mode", "must be within [lower, upper]")
    if kind == "beta":
        need(p["alpha"] > 0, "alpha", "must be > 0")
        need(p["beta"] > 0, "beta", "must be > 0")
    return Distribution(kind, tuple(p.items()))


# ---------------------------------------------------------------------- correlation
_GH_X, _GH_W = np.polynomial.hermite_e.hermegauss(48)
_GH_W = _GH_W / _GH_W.sum()


def _nataf_linear(d1: Distribution, d2: Distribution, rho_x: float) -> float:
    """Gaussian correlation giving Pearson correlation rho_x between X1 and X2 (Nataf)."""
    if d1.kind == d2.kind == "lognormal":
        c1, c2 = d1.std / d1.mean, d2.std / d2.mean
        return math.log1p(rho_x * c1 * c2) / math.sqrt(math.log1p(c1 * c1) * math.log1p(c2 * c2))
    z1 = _GH_X[:, None]
    clip = lambda z: np.clip(special.ndtr(z), 1e-300, 1.0 - 2.0**-53)  # noqa: E731  (finite ppf)
    x1 = d1.ppf(clip(z1))
    m1, s1, m2, s2 = d1.mean, d1.std, d2.mean, d2.std

    def pearson(rz):
        z2 = rz * z1 + math.sqrt(max(1.0 - rz * rz, 0.0)) * _GH_X[None, :]
        x2 = d2.ppf(clip(z2))
        return float(np.sum(_GH_W[:, None] * _GH_W[None, :] * (x1 - m1) * (x2 - m2))) / (s1 * s2)

    lo, hi = pearson(-0.999999), pearson(0.999999)
    if not lo <= rho_x <= hi:
        raise SpecError("correlation", f"{rho_x:g} is not reachable for these two marginals "
                        f"(between {lo:.3f} and {hi:.3f})")
    from scipy import optimize
    return optimize.brentq(lambda r: pearson(r) - rho_x, -0.999999, 0.999999, xtol=1e-12)


class Joint:
    """Independent or Gaussian-copula-correlated inputs, sampled from uniforms.

    Parameters
    ----------
    marginals : mapping of str to Distribution or spec dict
    correlation : mapping of (name, name) to float, or None
        Pairwise correlations; unlisted pairs are 0.
    kind : {"linear", "rank"}
        Pearson correlation of the variables themselves (Nataf), or Spearman rank correlation.
    """

    def __init__(self, marginals: Mapping, correlation: Mapping | None = None, kind: str = "linear"):
        self.marginals = {n: d if isinstance(d, Distribution) else distribution(d, n)
                          for n, d in marginals.items()}
        self.names = list(self.marginals)
        self.uncertain = [n for n in self.names if not self.marginals[n].fixed]
        if kind not in ("linear", "rank"):
            raise SpecError("correlation.kind", "must be 'linear' or 'rank'", kind)
        self.kind = kind
        d = len(self.uncertain)
        rz = np.eye(d)
        self.correlation = {}
        for (a, b), rho in (correlation or {}).items():
            for n in (a, b):
                if n not in self.uncertain:
                    raise SpecError(f"correlation.{a}.{b}", f"{n!r} is not an uncertain input")
            if a == b or not -1.0 < float(rho) < 1.0:
                raise SpecError(f"correlation.{a}.{b}", "must be within (-1, 1) between two inputs", rho)
            i, j = self.uncertain.index(a), self.uncertain.index(b)
            if kind == "rank":
                r = 2.0 * math.sin(math.pi * float(rho) / 6.0)
            else:
                r = _nataf_linear(self.marginals[a], self.marginals[b], float(rho))
            rz[i, j] = rz[j, i] = r
            self.correlation[(a, b)] = float(rho)
        try:
            self._chol = np.linalg.cholesky(rz)
        except np.linalg.LinAlgError:
            raise SpecError("correlation", "the matrix is not positive definite") from None
        self.gaussian_correlation = rz
        self.correlated = bool(np.any(rz != np.eye(d)))

    @property
    def dimension(self) -> int:
        return len(self.uncertain)

    def from_normal(self, z: np.ndarray) -> dict[str, np.ndarray]:
        """Independent standard normals (n, d) -> physical inputs (the Nataf transform)."""
        zc = z @ self._chol.T if self.correlated else z
        out = {}
        for k, n in enumerate(self.uncertain):
            out[n] = self.marginals[n].from_normal(zc[:, k])
        for n in self.names:
            if n not in out:
                out[n] = self.marginals[n].params[0][1]
        return out

    def draw(self, rng: np.random.Generator, size: int) -> dict[str, np.ndarray]:
        """``size`` independent samples of the inputs from ``rng``.

        Correlated inputs come from correlated standard normals (Nataf). Independent ones are
        drawn one input after another, each from its cheapest variate: a standard normal for
        a normal or lognormal input, a uniform through the inverse CDF for any other (a
        uniform costs a third of a normal here, and skips the normal CDF: 4.5 ns against
        14 + 17 ns per triangular sample; docs/decisions.md).
        """
        if self.correlated:
            return self.from_normal(rng.standard_normal((self.dimension, size)).T)
        out = {}
        for n in self.uncertain:
            m = self.marginals[n]
            out[n] = m.from_normal(rng.standard_normal(size)) if m.native == "normal" else m.ppf(rng.random(size))
        for n in self.names:
            out.setdefault(n, self.marginals[n].params[0][1])
        return out

    def from_uniform(self, u: np.ndarray) -> dict[str, np.ndarray]:
        """Independent uniforms (n, d) -> physical inputs."""
        if not self.correlated:
            out = {n: self.marginals[n].ppf(u[:, k]) for k, n in enumerate(self.uncertain)}
            for n in self.names:
                out.setdefault(n, self.marginals[n].params[0][1])
            return out
        return self.from_normal(special.ndtri(u))

    def to_normal(self, x: Mapping[str, np.ndarray]) -> np.ndarray:
        """Physical inputs -> independent standard normals (inverse Nataf)."""
        zc = np.column_stack([special.ndtri(self.marginals[n].cdf(np.asarray(x[n])))
                              for n in self.uncertain])
        return np.linalg.solve(self._chol, zc.T).T if self.correlated else zc

    def describe(self) -> dict:
        return {n: d.describe() for n, d in self.marginals.items()}
