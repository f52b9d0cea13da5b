"""One family of results (issue 11): what every computation of the tool hands back.

Every result -- a mechanism's energies, a time-march, the dynamic interaction, a Monte Carlo
run, FORM, importance sampling, subset simulation, Sobol indices -- is a frozen object with

- ``status``: what happened, in the computation's own words ("complete", "at rest",
  "t_max reached", "not converged", ...); an array of them where the result holds samples;
- ``message``: one line a person can read;
- ``success``: True when every ``status`` is one of the class's :attr:`Result.SUCCESS`;
- ``to_dict()``: the result in JSON's types (numpy arrays and scalars as lists and numbers,
  nested results as their own ``to_dict()``; non-finite floats kept -- the writers turn them
  into ``null``), the same keys as the attributes;
- ``to_frame()``: a pandas DataFrame (pandas imported on the call, never before): one row per
  sample where the result holds arrays over samples, else one row.

The probabilities of FORM, importance sampling and subset simulation are one type,
:class:`ProbabilityEstimate`: probability, coefficient of variation, interval, one-sided upper
bound, model runs, seed, status and message, whatever the method.

This module imports numpy only, so that the physics (below the engine in the layers) can use it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, is_dataclass

import numpy as np

__all__ = ["Result", "ProbabilityEstimate", "frame", "jsonable", "lognormal_upper_bound", "reliability_index"]


def jsonable(x):
    """``x`` in JSON's types: numpy scalars and arrays as Python numbers and lists, tuples as
    lists, mappings with string keys, results as their ``to_dict()``. Non-finite floats are kept
    (a writer states them as ``null``)."""
    if isinstance(x, Result):
        return x.to_dict()
    if isinstance(x, np.ndarray):
        return [jsonable(v) for v in x.tolist()] if x.dtype == object else x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    return x


def frame(columns: dict, rows: int | None = None):
    """A pandas DataFrame of ``columns`` (pandas imported on the call, here, so that the physics
    -- numpy only -- can give a table without importing it)."""
    import pandas as pd  # on the call: a job that writes no table does not import it (issue 12)
    return pd.DataFrame(columns, index=None if rows is None else range(rows))


def reliability_index(p: float) -> float:
    """beta = -Phi^-1(p): +inf for p = 0 (never -- or 0 -- for no failure), -inf for p = 1, NaN for
    NaN. (``statistics.NormalDist``, Wichura's AS 241: within 1e-15 of scipy's ``ndtri`` from 1e-300
    to 0.99, and no scipy on the physics' import path.)"""
    from statistics import NormalDist
    if math.isnan(p):
        return math.nan
    return math.inf if p <= 0 else (-math.inf if p >= 1 else -NormalDist().inv_cdf(p))


def lognormal_upper_bound(probability: float, cov: float, conf: float = 0.95) -> float:
    """The one-sided upper bound P exp(z sigma), sigma^2 = ln(1 + CoV^2), z = Phi^-1(conf)
    (1.645 at 95 %): the bound of issue 13 for importance sampling and subset simulation.
    +inf where the CoV is (no finite bound is known), NaN where P or the CoV is (FORM states
    none)."""
    from statistics import NormalDist
    if math.isnan(probability) or math.isnan(cov):
        return math.nan
    if math.isinf(cov):
        return math.inf
    z = NormalDist().inv_cdf(conf)
    return min(probability * math.exp(z * math.sqrt(math.log1p(cov * cov))), 1.0)


class Result:
    """Base of every result object (a mixin: the subclasses are frozen dataclasses, or the
    NamedTuple :class:`~flexbarrier.MechanismResult`).

    Subclasses have a ``status`` and a ``message`` (fields or properties) and may set
    :attr:`SUCCESS` (the statuses that count as done) and :attr:`OMIT` (attributes that
    :meth:`to_dict` leaves out: bulky series, the objects a result was computed from).
    """

    __slots__ = ()
    #: statuses that mean the computation did all that was asked of it
    SUCCESS: tuple = ("complete",)
    #: attributes left out of :meth:`to_dict` and :meth:`to_frame`
    OMIT: tuple = ()

    @property
    def success(self) -> bool:
        """True when every status is one of :attr:`SUCCESS` (False for an empty one)."""
        status = np.asarray(self.status, dtype=object).reshape(-1)
        return bool(status.size) and all(s in self.SUCCESS for s in status)

    def _names(self) -> list[str]:
        if is_dataclass(self):
            names = [f.name for f in fields(self)]
        else:
            names = list(self._fields)
        names += [n for n in ("status", "message") if n not in names]
        return [n for n in names if n not in self.OMIT]

    def to_dict(self) -> dict:
        """The result's attributes (and ``success``) in JSON's types; see :func:`jsonable`."""
        out = {n: jsonable(getattr(self, n)) for n in self._names()}
        out["success"] = self.success
        return out

    def to_frame(self):
        """A DataFrame: one row per sample when the result holds 1-d arrays over samples (its
        scalars repeated on every row), else one row of its scalar attributes. Attributes that
        are neither (mappings, 2-d series) are left to :meth:`to_dict`."""
        columns, n = {}, None
        for name in self._names():
            value = getattr(self, name)
            if isinstance(value, np.ndarray) and value.ndim == 1:
                if n is None:
                    n = value.size
                if value.size == n:
                    columns[name] = value
            elif value is None or isinstance(value, (bool, int, float, str, np.generic)) \
                    or (isinstance(value, np.ndarray) and value.ndim == 0):
                columns[name] = jsonable(value)
        columns["success"] = self.success
        return frame(columns, n if n is not None else 1)


@dataclass(frozen=True, kw_only=True)
class ProbabilityEstimate(Result):
    """A probability and how well it is known, by any method.

    Attributes
    ----------
    probability : float
        The estimate of P.
    cov : float
        Its stated coefficient of variation (+inf where none can be stated, NaN for FORM, whose
        error is its linearisation's, not a sampling one).
    ci_low, ci_high : float
        The two-sided interval at the confidence it was computed with.
    n_calls : int
        Model evaluations made, the searches for design points included.
    seed : int or None
        The seed of the sampling (None for FORM).
    ci_method : str
        How the interval was made.
    status, message : str
        "complete" where the estimate stands as stated; otherwise the method's reason.
    bound : float or None
        The one-sided 95 % upper bound the estimator computed itself, where it has one (Monte
        Carlo: Clopper-Pearson's, 1 - 0.05^(1/N) at zero hits; subset simulation: the bound of
        its deepest level); None: :func:`lognormal_upper_bound` of the estimate and its CoV.
    """

    probability: float
    cov: float
    ci_low: float
    ci_high: float
    n_calls: int
    seed: int | None = None
    ci_method: str = ""
    status: str = "complete"
    message: str = ""
    bound: float | None = None

    @property
    def upper_bound(self) -> float:
        """The one-sided 95 % upper bound: the estimator's own (``bound``), else
        :func:`lognormal_upper_bound` of the estimate and its CoV."""
        return lognormal_upper_bound(self.probability, self.cov) if self.bound is None else self.bound

    @property
    def reliability_index(self) -> float:
        """beta = -Phi^-1(P) (:func:`reliability_index`)."""
        return reliability_index(self.probability)

    def to_dict(self) -> dict:
        out = super().to_dict()
        out.pop("bound", None)       # it is the upper_bound below where given
        out["upper_bound"] = self.upper_bound
        return out
