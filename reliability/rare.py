"""Rare events: FORM and importance sampling around its design point.

The limit state ``g(inputs) -> array`` is negative where the system fails (for an
exceedance problem Y > y, ``g = y - Y``). Both methods work in the independent standard
normal space U of the joint distribution (the Nataf transform of
:class:`~reliability.Joint`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import special

from .distributions import Joint
from .results import ProbabilityEstimate, Result, lognormal_upper_bound

__all__ = ["form", "FORMResult", "design_points", "importance_sampling", "ISResult", "subset_simulation",
           "SubsetResult", "subset_tail", "SubsetCurve"]


@dataclass(frozen=True, kw_only=True)
class FORMResult(ProbabilityEstimate):
    """First-order reliability: beta, P = Phi(-beta), design point and sensitivity factors.

    A :class:`~reliability.results.ProbabilityEstimate` without a sampling error: ``cov``,
    ``ci_low`` and ``ci_high`` are NaN (FORM's error is its linearisation's). ``status``:
    "converged", "not converged", "no gradient" (flat at the start: beta and P NaN) or "mean
    fails" (the mean point already lies in the failure domain: beta < 0, P > 1/2).
    """

    SUCCESS = ("converged",)
    OMIT = ("design_point_u",)

    beta: float
    design_point_u: np.ndarray
    design_point: dict
    alpha: dict            # u*/beta per input: the share of each input in beta (sum of squares 1)
    iterations: int
    converged: bool
    #: the mean point (u = 0) already lies in the failure domain: beta < 0 and P > 1/2, a point where
    #: FORM's linearisation is no rare-event estimate (issue 13)
    mean_fails: bool = False
    cov: float = math.nan
    ci_low: float = math.nan
    ci_high: float = math.nan
    ci_method: str = "none: FORM's error is its linearisation's, not a sampling one"


def _form_result(beta, p, u, x, alpha, calls, *, it, converged, message, mean_fails) -> FORMResult:
    status = ("no gradient" if math.isnan(beta) else "mean fails" if mean_fails
              else "converged" if converged else "not converged")
    return FORMResult(beta=beta, probability=p, design_point_u=u, design_point=x, alpha=alpha, n_calls=calls,
                      iterations=it, converged=converged, message=message, mean_fails=mean_fails, status=status)


def form(g, joint: Joint, *, tol: float = 1e-8, max_iter: int = 200, step: float = 1e-6,
         max_step: float = 3.0, start=None) -> FORMResult:
    """Hasofer-Lind-Rackwitz-Fiessler iteration with forward-difference gradients.

    Each iteration evaluates g at the current point and at its d neighbours in one
    vectorised call. Exact (beta and P) when g is linear in U, e.g. R - S of normals.

    Honest where it cannot answer: a gradient that vanishes at the start gives beta and P NaN
    (not the P = 1/2 of a design point at the origin) with ``converged`` False; a mean point that
    already fails sets ``mean_fails`` and says so in ``message`` (beta < 0, P > 1/2). ``start``
    (a point in U, default the origin) is where the search begins (:func:`design_points` starts
    it from several).
    """
    d = joint.dimension
    names = joint.uncertain
    u = np.zeros(d) if start is None else np.asarray(start, dtype=float).copy()
    calls = 0
    converged = False
    message = f"not converged in {max_iter} iterations"
    for it in range(1, max_iter + 1):
        pts = np.vstack([u, u + step * np.eye(d)])
        vals = np.asarray(g(joint.from_normal(pts)), dtype=float)
        calls += d + 1
        if not np.all(np.isfinite(vals)):
            raise ValueError(f"limit state is not finite near u = {u.tolist()}")
        g0, grad = vals[0], (vals[1:] - vals[0]) / step
        norm2 = float(grad @ grad)
        if norm2 == 0:
            if it == 1 and start is None:   # flat at the mean: no direction to search, no beta to state
                x = joint.from_normal(u[None, :])
                return _form_result(math.nan, math.nan, u, {n: float(np.asarray(v).reshape(-1)[0])
                                                            for n, v in x.items()},
                                    {n: math.nan for n in names}, calls, it=it, converged=False,
                                    message=f"the limit state has no gradient at the mean point (step {step:g} "
                                    "in U): FORM cannot search; use sampling", mean_fails=bool(g0 <= 0))
            message = "the limit state has no gradient at the current point"
            break
        new = (grad @ u - g0) / norm2 * grad
        # Step control (strongly curved limit states overshoot): at most max_step in U,
        # halved until the limit state is finite there.
        move = new - u
        length = float(np.linalg.norm(move))
        if length > max_step:
            new = u + move * (max_step / length)
        for _ in range(30):
            test = np.asarray(g(joint.from_normal(new[None, :])), dtype=float)
            calls += 1
            if np.all(np.isfinite(test)):
                break
            new = u + 0.5 * (new - u)
        if np.linalg.norm(new - u) < tol * max(1.0, np.linalg.norm(new)):
            u = new
            converged = True
            message = f"converged in {it} iterations"
            break
        u = new
    beta = float(np.linalg.norm(u))
    g_origin = float(np.asarray(g(joint.from_normal(np.zeros((1, d)))))[0])
    calls += 1
    sign = 1.0 if g_origin > 0 else -1.0     # the origin fails: beta < 0, P > 1/2
    beta *= sign
    mean_fails = g_origin <= 0
    if mean_fails:
        message += (f"; the mean point already fails (g = {g_origin:.4g} <= 0): beta < 0 and P > 1/2, "
                    "not a rare event -- FORM's P is a rough figure here; use sampling")
    x = joint.from_normal(u[None, :])
    alpha = {n: float(u[k] / abs(beta)) if beta else 0.0 for k, n in enumerate(names)}
    return _form_result(beta, float(special.ndtr(-beta)), u, {n: float(np.asarray(v).reshape(-1)[0])
                        for n, v in x.items()}, alpha, calls, it=it, converged=converged, message=message,
                        mean_fails=bool(mean_fails))


def design_points(g, joint: Joint, *, radius: float = 2.0, max_starts: int = 41, angle: float = 0.9,
                  spread: float = 1.0, **kw) -> list[FORMResult]:
    """Design points of ``g`` found by FORM from the origin and from +/- ``radius`` along each
    axis of U (at most ``max_starts`` starts), distinct where the cosine of the angle between them
    is below ``angle``, kept where their beta is within ``spread`` of the smallest (the ones that
    carry the probability: each unit of beta beyond is a factor of ~10 less). Sorted by beta."""
    d = joint.dimension
    starts = [None] + [s * radius * np.eye(d)[i] for i in range(d) for s in (1.0, -1.0)]
    found = []
    for st in starts[:max_starts]:
        f = form(g, joint, start=st, **kw)
        if not (f.converged and math.isfinite(f.beta) and f.beta > 0):
            continue
        v = f.design_point_u / np.linalg.norm(f.design_point_u)
        if all(float(v @ (h.design_point_u / np.linalg.norm(h.design_point_u))) < angle for h in found):
            found.append(f)
    found.sort(key=lambda f: f.beta)
    return [f for f in found if f.beta <= found[0].beta + spread] if found else []


@dataclass(frozen=True, kw_only=True)
class ISResult(ProbabilityEstimate):
    """Importance sampling at a design point: a :class:`~reliability.results.ProbabilityEstimate`
    with its standard error and the check of its design points. ``status``: "complete",
    "untrusted" (``trusted`` False: ``warning`` says why) or "no failure" (no sample failed: P = 0
    with no finite upper bound)."""

    se: float
    ci_method: str = "normal (CLT) on the weighted indicator"
    #: whether the estimate can be trusted: False where several design points carry the failure
    #: (a density at one of them misses the others, and its interval is over-confident) or the
    #: FORM search failed; ``warning`` says why. None: not checked (``check=False``).
    trusted: bool | None = None
    warning: str = ""
    design_points_found: int | None = None

    @property
    def beta(self):
        return self.reliability_index


def _is_result(p, se, cov, lo, hi, calls, seed, *, trusted, warning, found_n, ci_method=None) -> ISResult:
    status = "untrusted" if trusted is False else ("no failure" if p == 0 else "complete")
    message = warning or (f"P = {p:.4g} (CoV {cov:.3g}) from {calls:,} model runs" if p else
                          f"no failure among the samples ({calls:,} model runs): no finite upper bound")
    extra = {"ci_method": ci_method} if ci_method else {}
    return ISResult(probability=p, se=se, cov=cov, ci_low=lo, ci_high=hi, n_calls=calls, seed=seed, trusted=trusted,
                    warning=warning, design_points_found=found_n, status=status, message=message, **extra)


def importance_sampling(g, joint: Joint, samples: int, *, seed: int, center=None, form_result=None,
                        block: int = 2**14, conf: float = 0.95, check: bool = False) -> ISResult:
    """Importance sampling with a unit normal density centred on the FORM design point.

    Weights phi(u)/phi(u - u*) = exp(-u.u* + |u*|^2/2); the coefficient of variation is
    that of the weighted indicator's mean. Blocks are seeded as in Monte Carlo.

    ``check=True`` first looks for other design points (:func:`design_points`: FORM from 2d + 1
    starts, its cost in ``n_calls``). Where failure has several (a series system), a density at
    one of them misses the others and states an interval that excludes the truth: the result then
    has ``trusted=False`` and a ``warning``, and its number must not be used as it stands.
    """
    trusted, warning, found_n, extra = None, "", None, 0
    if check and center is None:
        calls = [0]

        def counted(x):
            y = g(x)
            calls[0] += np.size(y)
            return y
        found = design_points(counted, joint)
        extra, found_n = calls[0], len(found)
        at_mean = float(np.asarray(counted(joint.from_normal(np.zeros((1, joint.dimension))))).reshape(-1)[0])
        if at_mean <= 0:
            trusted, warning = False, ("the mean point already fails (P > 1/2): not a rare event, and no design "
                                       "point to sample around -- use sampling")
        elif not found:
            trusted, warning = False, "FORM found no design point from any start: importance sampling is not anchored"
        elif len(found) > 1:
            trusted = False
            warning = (f"{len(found)} design points within one unit of beta (beta = "
                       + ", ".join(f"{f.beta:.3g}" for f in found)
                       + "): failure has several regions, a density at one misses the others -- "
                       "use subset simulation or sampling")
        else:
            trusted = True
        if found:
            form_result = found[0]
    if center is None:
        form_result = form_result or form(g, joint)
        center = form_result.design_point_u
    center = np.asarray(center, dtype=float)
    d = joint.dimension
    s1 = s2 = 0.0
    n = hits = 0
    for j in range(-(-samples // block)):
        m = min(block, samples - j * block)
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(j,)))
        u = rng.standard_normal((m, d)) + center
        w = np.exp(-u @ center + 0.5 * center @ center)
        fail = np.asarray(g(joint.from_normal(u)), dtype=float) <= 0
        v = w * fail
        hits += int(np.count_nonzero(fail))
        s1 += float(v.sum())
        s2 += float((v * v).sum())
        n += m
    p = s1 / n
    if hits == 0:
        # No sample failed: the estimate is 0 and its CLT interval would be [0, 0], which says
        # far more than the run knows. Without the weights of the failure region there is no
        # finite upper bound, so none is claimed.
        return _is_result(0.0, 0.0, math.inf, 0.0, math.inf, n + extra, seed, trusted=trusted,
                          warning=warning, found_n=found_n,
                          ci_method=f"none: no failure among {n} samples (no finite upper bound without the "
                                    "weights of the failure region)")
    var = max(s2 / n - p * p, 0.0) / n
    se = math.sqrt(var)
    z = float(special.ndtri(0.5 + conf / 2))
    return _is_result(p, se, se / p, max(p - z * se, 0.0), p + z * se, n + extra, seed, trusted=trusted,
                      warning=warning, found_n=found_n)


#: pCN's correlation: u' = rho u + sqrt(1 - rho^2) z (Papaioannou et al. 2015's default)
PCN_RHO = 0.8
#: the axes kernel's acceptance aimed at, by adapting its scale lambda between levels (Papaioannou
#: et al. 2015 recommend 0.44); the gain of that adaptation and lambda's range
AXES_ACCEPTANCE, AXES_GAIN, AXES_LAMBDA = 0.44, 2.0, (0.05, 20.0)
#: the smallest spread along an axis the axes kernel steps with (a collapsed direction still moves)
AXES_MIN_SPREAD = 0.05
#: the share of chains given to the kernel that mixed better at the previous level (the rest keep
#: the other one under watch); at the first conditional level each kernel has half
FAVOURED_SHARE = 0.8


#: how every subset estimate states its error (the CoV below and the lognormal interval on it)
SUBSET_COV_METHOD = "genealogical: contributions of every level grouped by their level-0 ancestor"
SUBSET_CI_METHOD = "lognormal, from the genealogical CoV (contributions grouped by level-0 ancestor)"


@dataclass(frozen=True, kw_only=True)
class SubsetResult(ProbabilityEstimate):
    """Subset simulation of one failure probability: a
    :class:`~reliability.results.ProbabilityEstimate` with the intermediate thresholds of g and a
    lognormal interval P exp(-/+ z sigma), sigma^2 = ln(1 + CoV^2); ``curve`` is the run's
    :class:`SubsetCurve` (of Y = -g)."""

    OMIT = ("curve",)

    levels: tuple               # intermediate thresholds of g
    curve: "SubsetCurve | None" = None
    ci_method: str = SUBSET_CI_METHOD
    cov_method: str = SUBSET_COV_METHOD

    @property
    def beta(self):
        return self.reliability_index


def _chain_gamma(ind):
    """Au & Beck's gamma_j from the indicator chains (n_chains, n_steps)."""
    nc, ns = ind.shape
    p = ind.mean()
    var = p * (1 - p)
    if ns < 2 or var == 0:
        return 0.0
    gamma = 0.0
    for k in range(1, ns):
        r = np.mean(ind[:, : ns - k] * ind[:, k:]) - p * p
        gamma += 2 * (1 - k / ns) * r / var
    return max(gamma, 0.0)


def _levels_plan(samples_per_level, p0):
    """(samples per level, chains, steps per chain): p0 N seeds, each grown into a chain of 1/p0 states."""
    n = int(samples_per_level)
    n_seed = int(round(p0 * n))
    if n_seed < 1 or n % n_seed:
        raise ValueError(f"p0 x samples_per_level must be a whole number dividing it ({p0} x {n})")
    return n, n_seed, n // n_seed


#: the largest float below 0: -g > _BELOW_ZERO is g <= 0 exactly, for every float g
_BELOW_ZERO = -5e-324


def subset_simulation(g, joint: Joint, samples_per_level: int, *, seed: int, p0: float = 0.1,
                      rho: float = PCN_RHO, max_levels: int = 40) -> SubsetResult:
    """P(g <= 0) by subset simulation (Au & Beck 2001): :func:`subset_tail` of Y = -g up to the
    level 0, read there. The same chains (:func:`subset_tail`) and the same genealogical CoV; the
    levels are the intermediate thresholds of g, ending at 0."""
    curve = subset_tail(lambda x: -np.asarray(g(x), dtype=float), joint, samples_per_level, seed=seed, p0=p0, rho=rho,
                        p_min=1e-300, level=_BELOW_ZERO, max_levels=max_levels)
    if curve.note.startswith("stopped after"):
        raise ValueError(f"subset simulation did not reach g <= 0 in {max_levels} levels")
    e = curve.exceedance(_BELOW_ZERO)
    prob, cov = e["probability"], e["cov"]
    levels = tuple(-t for t in curve.thresholds) + (0.0,)
    return SubsetResult(probability=float(prob), cov=cov, ci_low=e["ci_low"], ci_high=e["ci_high"], levels=levels,
                        n_calls=curve.n_calls, seed=seed, curve=curve,
                        message=f"P = {prob:.4g} (CoV {cov:.3g}) in {len(levels)} levels, {curve.n_calls:,} model runs")


# ---------------------------------------------------------------------- subset simulation of a tail
@dataclass(frozen=True, eq=False)
class SubsetCurve(Result):
    """The upper tail of one scalar output Y by subset simulation, down to ``p_min`` and below.

    Level 0 is plain Monte Carlo; level k holds ``n`` samples of Y conditional on Y >= b_k
    (``thresholds[k - 1]``), drawn by Markov chains from the level's seeds. P(Y >= b_k) is the
    product of the levels' shares ``shares[:k]`` (p0 each where Y is continuous; more where Y has an
    atom at b_k, which is then sampled through, not assumed away). ``values[k]`` has shape
    (chains, steps): Y along each chain of level k (level 0: (n, 1), independent); ``ancestors[k]``
    the same shape, the index of each state's level-0 ancestor, from which the CoV is estimated
    (:meth:`exceedance`). ``gammas`` are Au & Beck's chain factors, a diagnostic.
    """

    thresholds: tuple
    shares: tuple
    values: tuple
    gammas: tuple            # Au & Beck's chain factor of each level's share (level 0: 0)
    n: int
    n_calls: int
    seed: int
    p0: float
    note: str = ""
    ancestors: tuple = ()
    #: per conditional level: the share of chains moved in the seeds' principal axes (the rest pCN)
    kernels: tuple = ()

    OMIT = ("values", "note", "ancestors")
    status = "complete"
    cov_method = SUBSET_COV_METHOD

    @property
    def message(self) -> str:
        """One line: how deep the curve goes, at what cost (and the run's note, if any)."""
        deepest = float(np.prod(self.shares)) if self.shares else 1.0
        line = (f"upper tail down to P = {deepest:.3g} in {len(self.thresholds)} levels of {self.n:,} samples, "
                f"{self.n_calls:,} model runs")
        return f"{line}; {self.note}" if self.note else line

    def estimate(self, y, conf: float = 0.95) -> ProbabilityEstimate:
        """P(Y > y) as a :class:`~reliability.results.ProbabilityEstimate` (:meth:`exceedance`)."""
        e = self.exceedance(y, conf)
        return ProbabilityEstimate(probability=e["probability"], cov=e["cov"], ci_low=e["ci_low"],
                                   ci_high=e["ci_high"], n_calls=self.n_calls, seed=self.seed,
                                   ci_method=SUBSET_CI_METHOD if e["probability"] else
                                   "no exceedance in the deepest level: the bound of 0 in its effective samples",
                                   message=f"P(Y > {float(y):.6g}) read in subset level {e['subset_level']}",
                                   bound=e["upper_bound"])

    def to_frame(self, points: int = 200):
        """The curve on a grid of its own samples' values (at most ``points``): level, P, CoV, the
        interval, the one-sided bound and the subset level it was read in; where P > 0."""
        import pandas as pd  # on the call: a job that writes no table does not import it (issue 12)
        pool = np.unique(np.concatenate([v.ravel() for v in self.values]))
        grid = pool[np.unique(np.linspace(0, pool.size - 1, min(points, pool.size)).astype(int))]
        rows = [self.exceedance(v) for v in grid]
        return pd.DataFrame([r for r in rows if r["probability"] > 0])

    def _level(self, y):
        """The deepest level whose threshold is <= y (level 0 below the first)."""
        return int(np.searchsorted(np.asarray(self.thresholds), y, side="right"))

    def _trunk(self, k):
        """The genealogical contributions of levels 0 .. k-1 (their shares), per level-0 ancestor:
        sum over the level's states j of root e of (1[y_j >= b] - share) / (n share)."""
        cache = self.__dict__.setdefault("_trunks", {})
        if k not in cache:
            z = np.zeros(self.n)
            for j in range(k):
                hit = (self.values[j].ravel() >= self.thresholds[j]).astype(float)
                z += np.bincount(self.ancestors[j].ravel(), weights=hit - self.shares[j], minlength=self.n) / (
                    self.n * self.shares[j])
            cache[k] = z
        return cache[k]

    def _cov2(self, k, ind, pf):
        """The squared CoV of prod(shares[:k]) * pf, pf the mean of ``ind`` over level k.

        Linearised, the relative error of the product is the sum of the levels' relative errors,
        and each level's is a sum over its states; grouping every state by its level-0 ancestor
        (independent draws) gives independent terms whose sum of squares is the variance. It holds
        the correlation along each chain (Au & Beck's gamma) and, unlike Au & Beck's formula, that
        between levels which share ancestors (the estimators of sequential Monte Carlo: Chan & Lai
        2013, Lee & Whiteley 2018, and for adaptive levels Du & Guyader 2021). On plain Monte Carlo
        (k = 0) it is (1 - p) / (n p) exactly. Without ancestors (a curve built by hand) it falls back
        on Au & Beck's formula."""
        if not self.ancestors:
            cov2 = sum((1 - p) / (p * self.n) * (1 + g) for p, g in zip(self.shares[:k], self.gammas[:k]))
            return cov2 + (1 - pf) / (pf * self.n) * (1 + (0.0 if k == 0 else _chain_gamma(ind)))
        z = self._trunk(k) + np.bincount(self.ancestors[k].ravel(), weights=ind.ravel() - pf,
                                         minlength=self.n) / (self.n * pf)
        return float(z @ z)

    def exceedance(self, y, conf: float = 0.95) -> dict:
        """P(Y > y) with its coefficient of variation (:meth:`_cov2`: the contributions of every
        level grouped by their level-0 ancestor) and a lognormal interval P exp(-/+ z sigma),
        sigma^2 = ln(1 + CoV^2); ``upper_bound`` is the one-sided bound P exp(z' sigma) at ``conf``
        (z' = 1.645 at 95 %). Where no sample of the deepest level exceeds y the estimate is 0 and
        the bound that of 0 exceedances in that level's effective sample (n / (1 + gamma)
        independent draws)."""
        k = self._level(y)
        base = float(np.prod(self.shares[:k])) if k else 1.0
        vals = self.values[k]
        ind = (vals > y).astype(float)
        pf = float(ind.mean())
        z2 = float(special.ndtri(0.5 + conf / 2))
        if pf == 0:
            n_eff = self.n / (1 + (self.gammas[k - 1] if k else 0.0))
            upper = base * (1 - (1 - conf) ** (1 / n_eff))
            return {"level": float(y), "probability": 0.0, "cov": math.inf, "ci_low": 0.0,
                    "ci_high": base * (1 - ((1 - conf) / 2) ** (1 / n_eff)), "upper_bound": upper,
                    "subset_level": k}
        cov2 = self._cov2(k, ind, pf)
        p = base * pf
        s = math.sqrt(math.log1p(cov2))
        return {"level": float(y), "probability": p, "cov": math.sqrt(cov2), "ci_low": p * math.exp(-z2 * s),
                "ci_high": min(p * math.exp(z2 * s), 1.0),
                "upper_bound": lognormal_upper_bound(p, math.sqrt(cov2), conf), "subset_level": k}

    def quantile(self, p: float, conf: float = 0.95) -> dict:
        """The level y with P(Y > y) = p, read in the level whose share brackets p, and its
        interval by inverting the probability interval along the curve: the y where the upper
        end of P's interval falls to p and where its lower end does."""
        depth = len(self.thresholds)
        k = 0
        while k < depth and float(np.prod(self.shares[:k + 1])) >= p:
            k += 1
        base = float(np.prod(self.shares[:k])) if k else 1.0
        frac = p / base
        vals = np.sort(self.values[k].ravel())
        if frac * vals.size < 1:
            return {"p": p, "quantile": math.nan, "ci_low": math.nan, "ci_high": math.nan,
                    "note": f"beyond the deepest level (P >= {base / vals.size:.3g} resolved)"}
        y = float(np.quantile(vals, 1 - frac, method="inverted_cdf"))
        pool = np.unique(np.concatenate([np.sort(v.ravel()) for v in self.values[max(k - 1, 0):k + 2]]))
        pick = pool[np.unique(np.linspace(0, pool.size - 1, min(pool.size, 600)).astype(int))]
        ex = [self.exceedance(v, conf) for v in pick]
        lo_ok = [v for v, e in zip(pick, ex) if e["ci_low"] <= p]
        hi_ok = [v for v, e in zip(pick, ex) if e["ci_high"] >= p]
        return {"p": p, "quantile": y, "ci_low": float(min(lo_ok)) if lo_ok else -math.inf,
                "ci_high": float(max(hi_ok)) if hi_ok and max(hi_ok) < pool[-1] else math.inf}


def _axes(seeds, lam):
    """The principal axes of the seeds (eigenvectors of their covariance) and, along each, the
    step min(1, lam sigma_j) and the correlation sqrt(1 - step^2) of the axes kernel."""
    cov = np.atleast_2d(np.cov(seeds, rowvar=False))
    w, v = np.linalg.eigh(cov)
    step = np.minimum(1.0, lam * np.sqrt(np.maximum(w, AXES_MIN_SPREAD ** 2)))
    return v, step, np.sqrt(1.0 - step * step)


def _chains(evaluate, cu, cy, b, steps, rng, axes_chain, *, lam, rho=PCN_RHO):
    """Markov chains from the seeds (cu, cy) conditioned on Y >= b, ``steps`` steps each; one model
    call per step for all chains.

    Two kernels, each leaving the standard normal restricted to {Y >= b} invariant (a candidate is
    accepted if it stays in the subset): pCN, u' = rho u + sqrt(1 - rho^2) z (Papaioannou et al.
    2015), and the same move in the seeds' principal axes with a step min(1, lam sigma_j) along axis
    j -- short where the subset is thin (along the design direction), a fresh draw across it.
    ``axes_chain`` (bool per chain) says which chains use the axes kernel. Returns the states,
    the outputs and the axes kernel's acceptance rate (NaN without axes chains)."""
    s = math.sqrt(1 - rho * rho)
    n_seed, d = cu.shape
    use_axes = bool(axes_chain.any())
    if use_axes:
        v, step, rho_ax = _axes(cu, lam)
    cu, cy = cu.copy(), cy.copy()
    chain_u = np.empty((n_seed, steps, d))
    chain_y = np.empty((n_seed, steps))
    accepted_axes = 0
    for k in range(steps):
        z = rng.standard_normal(cu.shape)
        cand = rho * cu + s * z
        if use_axes:
            cand[axes_chain] = (rho_ax * (cu[axes_chain] @ v) + step * z[axes_chain]) @ v.T
        cand_y = evaluate(cand)
        accept = cand_y >= b
        accepted_axes += int(np.count_nonzero(accept[axes_chain]))
        cu = np.where(accept[:, None], cand, cu)
        cy = np.where(accept, cand_y, cy)
        chain_u[:, k], chain_y[:, k] = cu, cy
    rate = accepted_axes / (steps * np.count_nonzero(axes_chain)) if use_axes else math.nan
    return chain_u, chain_y, rate


def _finite_output(f, joint):
    """The output of ``f`` at points of U, refused where it is not finite (in no subset or all)."""
    def evaluate(u):
        y = np.asarray(f(joint.from_normal(u)), dtype=float)
        if not np.all(np.isfinite(y)):
            k = int(np.argmax(~np.isfinite(y)))
            at = {name: float(np.asarray(v).reshape(-1)[0]) for name, v in joint.from_normal(u[k:k + 1]).items()}
            raise ValueError(f"the output is {y[k]} at {at}: subset simulation needs it finite everywhere")
        return y
    return evaluate


def _next_kernels(hit, axes_chain, rate, lam):
    """The next level's axes scale (adapted toward the aimed acceptance) and share of axes chains
    (FAVOURED_SHARE if its chains' indicator of the next threshold, ``hit``, was less correlated)."""
    lam = float(np.clip(lam * math.exp(AXES_GAIN * (rate - AXES_ACCEPTANCE)), *AXES_LAMBDA))
    if axes_chain.all() or not axes_chain.any():     # one kernel ran: nothing to compare
        return lam, float(axes_chain.mean())
    axes_better = _chain_gamma(hit[axes_chain]) < _chain_gamma(hit[~axes_chain])
    return lam, FAVOURED_SHARE if axes_better else 1 - FAVOURED_SHARE


def subset_tail(f, joint: Joint, samples_per_level: int, *, seed: int, p0: float = 0.1, p_min: float = 1e-6,
                rho: float = PCN_RHO, max_levels: int = 40, level: float | None = None,
                progress: bool = False, axes: bool = True) -> SubsetCurve:
    """Subset simulation of the upper tail of the scalar output ``f(inputs)`` down to ``p_min``.

    Subset simulation (Au & Beck 2001) that keeps every level: one run gives the whole curve
    P(Y > y) from 1 down past ``p_min``, with a CoV at each y (:meth:`SubsetCurve.exceedance`).
    Each level keeps the p0 N samples with the largest Y as seeds of Markov chains of 1/p0 states
    (:func:`_chains`): pCN (correlation ``rho``), and pCN in the seeds' principal axes, whose scale
    is adapted between levels toward an acceptance of 0.44; at each level the kernel whose chains
    were less correlated at the previous one (Au & Beck's gamma) runs ``FAVOURED_SHARE`` of the
    chains (half each at the first). Every choice is
    made before the level's chains start, so each chain's kernel is fixed and leaves the
    conditional law invariant. The axes kernel is used only with at least 10 seeds per input
    dimension (the covariance it needs is otherwise not estimated), and not with ``axes=False``
    (pCN alone, the sampler of Papaioannou et al. 2015 as earlier versions ran it).

    Conditioning is on Y >= b, so an atom of Y (a value many samples share, such as a force at a
    brake plateau) is sampled through: the level's share is then the counted P(Y >= b | previous
    level), larger than p0. It stops as soon as the deepest level can answer from at least n p0 / 2
    of its states (half a level's seeds): the probability ``p_min`` (p_min >= P(deepest level) p0 /
    2) or P(Y > ``level``) (a share of at least p0 / 2 of the level above it); or where Y has an
    upper limit (every seed at the same value; ``note``). A further level would cost n runs to
    replace a share read from n p0 / 2 states or more by one read from n p0. A NaN or
    infinite output is an error (it would be neither inside nor outside a subset). ``progress``
    shows a bar over the levels.
    """
    if not (0 < p0 < 1):
        raise ValueError(f"p0 must lie within (0, 1), {p0!r} was given")
    if not (0 < p_min < 1):
        raise ValueError(f"p_min must lie within (0, 1), {p_min!r} was given")
    d = joint.dimension
    n, n_seed, steps = _levels_plan(samples_per_level, p0)
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    evaluate = _finite_output(f, joint)
    u = rng.standard_normal((n, d))
    y = evaluate(u)
    calls = n
    values, thresholds, shares, gammas = [y.reshape(n, 1)], [], [], [0.0]
    ancestors = [np.arange(n).reshape(n, 1)]
    kernels = []
    prob, note = 1.0, ""
    axes_ok = axes and n_seed >= 10 * d
    lam, axes_share = 1.0, (0.5 if axes_ok else 0.0)
    bar = None
    if progress:
        from tqdm.auto import tqdm
        bar = tqdm(total=max(1, math.ceil(math.log(2 * p_min / p0) / math.log(p0))), unit="level",
                   desc="subset simulation")
    for _ in range(max_levels):
        if p_min >= prob * p0 / 2 or level is not None and np.mean(y > level) >= p0 / 2:
            break                    # the target is read in this level, from at least n p0 / 2 of its states
        order = np.argsort(-y, kind="stable")
        b = float(y[order[n_seed - 1]])
        share = float(np.mean(y >= b))
        if thresholds and b <= thresholds[-1] or share >= 1.0:
            note = (f"the output reaches no higher than {b:.6g} (P(Y >= it) = {prob * share:.3g}): "
                    "an upper limit, the curve ends there")
            break
        thresholds.append(b)
        shares.append(share)
        prob *= share
        axes_chain = np.zeros(n_seed, dtype=bool)
        if axes_ok:                  # (pCN alone draws exactly the random numbers it always drew)
            axes_chain[rng.permutation(n_seed)[:int(round(axes_share * n_seed))]] = True
        kernels.append(float(axes_chain.mean()))
        seeds = order[:n_seed]
        chain_u, chain_y, rate = _chains(evaluate, u[seeds], y[seeds], b, steps, rng, axes_chain, lam=lam, rho=rho)
        calls += n_seed * steps
        ancestors.append(np.repeat(ancestors[-1].ravel()[seeds], steps).reshape(n_seed, steps))
        u, y = chain_u.reshape(n, d), chain_y.reshape(n)
        values.append(chain_y)
        # the chain factor of this level's share of the next threshold (Au & Beck's gamma; per kernel
        # in _next_kernels, which chooses the next level's kernels from it)
        nxt = float(np.sort(y)[::-1][n_seed - 1])
        hit = (chain_y >= nxt).astype(float)
        gammas.append(_chain_gamma(hit))
        if axes_ok:
            lam, axes_share = _next_kernels(hit, axes_chain, rate, lam)
        if bar:
            bar.update()
    else:
        note = f"stopped after {max_levels} levels"
    if bar:
        bar.close()
    return SubsetCurve(tuple(thresholds), tuple(shares), tuple(values), tuple(gammas[:len(shares)]), n, calls,
                       int(seed), float(p0), note, tuple(ancestors), tuple(kernels))
