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
from .results import ProbabilityEstimate, Result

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


def _form_result(beta, p, u, x, alpha, calls, it, converged, message, mean_fails) -> FORMResult:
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
                                    {n: math.nan for n in names}, calls, it, False,
                                    f"the limit state has no gradient at the mean point (step {step:g} in U): "
                                    "FORM cannot search; use sampling", bool(g0 <= 0))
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
                        for n, v in x.items()}, alpha, calls, it, converged, message, bool(mean_fails))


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


def _is_result(p, se, cov, lo, hi, calls, seed, trusted, warning, found_n, ci_method=None) -> ISResult:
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
        return _is_result(0.0, 0.0, math.inf, 0.0, math.inf, n + extra, seed, trusted, warning, found_n,
                          f"none: no failure among {n} samples (no finite upper bound without the "
                          "weights of the failure region)")
    var = max(s2 / n - p * p, 0.0) / n
    se = math.sqrt(var)
    z = float(special.ndtri(0.5 + conf / 2))
    return _is_result(p, se, se / p, max(p - z * se, 0.0), p + z * se, n + extra, seed, trusted, warning, found_n)


@dataclass(frozen=True, kw_only=True)
class SubsetResult(ProbabilityEstimate):
    """Subset simulation of one failure probability: a
    :class:`~reliability.results.ProbabilityEstimate` with the intermediate thresholds of g and a
    lognormal interval P exp(-/+ z sigma), sigma^2 = ln(1 + CoV^2)."""

    levels: tuple               # intermediate thresholds of g
    ci_method: str = "lognormal, from the Au & Beck (2001) CoV"
    cov_method: str = "Au & Beck (2001), chain correlation estimated from the chains"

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


def subset_simulation(g, joint: Joint, samples_per_level: int, *, seed: int, p0: float = 0.1,
                      rho: float = 0.8, max_levels: int = 20) -> SubsetResult:
    """Subset simulation (Au & Beck 2001) with conditional sampling in standard normal space.

    Each level keeps the p0 N samples with the smallest g as seeds of Markov chains whose
    proposal u' = rho u + sqrt(1 - rho^2) z leaves the standard normal invariant (Papaioannou
    et al. 2015); a proposal is accepted if it stays in the current subset. The coefficient
    of variation is Au & Beck's, with the correlation of the chains estimated from them.
    """
    d = joint.dimension
    n, n_seed, steps = _levels_plan(samples_per_level, p0)
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    u = rng.standard_normal((n, d))
    gv = np.asarray(g(joint.from_normal(u)), dtype=float)
    calls = n
    thresholds = []
    prob, cov2 = 1.0, 0.0
    gamma = 0.0                      # level 0: independent samples
    for _ in range(max_levels):
        order = np.argsort(gv)
        b = gv[order[n_seed - 1]]
        if b <= 0:                   # the last level: count the failures among these samples
            pf = float(np.mean(gv <= 0))
            prob *= pf
            cov2 += (1 - pf) / (pf * n) * (1 + gamma)
            thresholds.append(0.0)
            break
        thresholds.append(float(b))
        prob *= p0
        cov2 += (1 - p0) / (p0 * n) * (1 + gamma)
        cu, cg = u[order[:n_seed]].copy(), gv[order[:n_seed]].copy()
        chain_u = np.empty((n_seed, steps, d))
        chain_g = np.empty((n_seed, steps))
        s = math.sqrt(1 - rho * rho)
        for k in range(steps):
            cand = rho * cu + s * rng.standard_normal(cu.shape)
            cand_g = np.asarray(g(joint.from_normal(cand)), dtype=float)
            calls += n_seed
            accept = cand_g <= b
            cu = np.where(accept[:, None], cand, cu)
            cg = np.where(accept, cand_g, cg)
            chain_u[:, k], chain_g[:, k] = cu, cg
        u, gv = chain_u.reshape(n, d), chain_g.reshape(n)
        # correlation along the chains of the next level's indicator (Au & Beck's gamma)
        nxt = max(float(np.sort(gv)[n_seed - 1]), 0.0)
        gamma = _chain_gamma((chain_g <= nxt).astype(float))
    else:
        raise ValueError(f"subset simulation did not reach g <= 0 in {max_levels} levels")
    cov = math.sqrt(cov2)
    z = float(special.ndtri(0.975))
    sigma = math.sqrt(math.log1p(cov2))
    return SubsetResult(probability=float(prob), cov=cov, ci_low=prob * math.exp(-z * sigma),
                        ci_high=min(prob * math.exp(z * sigma), 1.0), levels=tuple(thresholds), n_calls=calls,
                        seed=seed, message=f"P = {prob:.4g} (CoV {cov:.3g}) in {len(thresholds)} levels, "
                                           f"{calls:,} model runs")


# ---------------------------------------------------------------------- subset simulation of a tail
@dataclass(frozen=True, eq=False)
class SubsetCurve(Result):
    """The upper tail of one scalar output Y by subset simulation, down to ``p_min`` and below.

    Level 0 is plain Monte Carlo; level k holds ``n`` samples of Y conditional on Y >= b_k
    (``thresholds[k - 1]``), drawn by Markov chains from the level's seeds. P(Y >= b_k) is the
    product of the levels' shares ``shares[:k]`` (p0 each where Y is continuous; more where Y has an
    atom at b_k, which is then sampled through, not assumed away). ``values[k]`` has shape
    (chains, steps): Y along each chain of level k (level 0: (n, 1), independent).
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

    OMIT = ("values", "note")
    status = "complete"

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
                                   ci_method="lognormal, from the Au & Beck (2001) CoV" if e["probability"] else
                                   "no exceedance in the deepest level: the bound of 0 in its effective samples",
                                   message=f"P(Y > {float(y):.6g}) read in subset level {e['subset_level']}")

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

    def exceedance(self, y, conf: float = 0.95) -> dict:
        """P(Y > y) with its coefficient of variation (Au & Beck 2001, the chains' correlation
        estimated from them) and a lognormal interval P exp(-/+ z sigma), sigma^2 = ln(1 + CoV^2);
        ``upper_bound`` is the one-sided bound P exp(z' sigma) at ``conf`` (z' = 1.645 at 95 %).
        Where no sample of the deepest level exceeds y the estimate is 0 and the bound that of 0
        exceedances in that level's effective sample (n / (1 + gamma) independent draws)."""
        k = self._level(y)
        base = float(np.prod(self.shares[:k])) if k else 1.0
        cov2 = sum((1 - p) / (p * self.n) * (1 + g) for p, g in zip(self.shares[:k], self.gammas[:k]))
        vals = self.values[k]
        ind = (vals > y).astype(float)
        pf = float(ind.mean())
        gamma = 0.0 if k == 0 else _chain_gamma(ind)
        z2 = float(special.ndtri(0.5 + conf / 2))
        z1 = float(special.ndtri(conf))
        if pf == 0:
            n_eff = self.n / (1 + (self.gammas[k - 1] if k else 0.0))
            upper = base * (1 - (1 - conf) ** (1 / n_eff))
            return {"level": float(y), "probability": 0.0, "cov": math.inf, "ci_low": 0.0,
                    "ci_high": base * (1 - ((1 - conf) / 2) ** (1 / n_eff)), "upper_bound": upper,
                    "subset_level": k}
        cov2 += (1 - pf) / (pf * self.n) * (1 + gamma)
        p = base * pf
        s = math.sqrt(math.log1p(cov2))
        return {"level": float(y), "probability": p, "cov": math.sqrt(cov2), "ci_low": p * math.exp(-z2 * s),
                "ci_high": min(p * math.exp(z2 * s), 1.0), "upper_bound": min(p * math.exp(z1 * s), 1.0),
                "subset_level": k}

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


def _chains(evaluate, cu, cy, b, steps, rho, rng):
    """Markov chains from the seeds (cu, cy) conditioned on Y >= b: ``steps`` steps of the
    conditional sampler (rho, sqrt(1 - rho^2)) each; the states and outputs of every step."""
    s = math.sqrt(1 - rho * rho)
    n_seed, d = cu.shape
    cu, cy = cu.copy(), cy.copy()
    chain_u = np.empty((n_seed, steps, d))
    chain_y = np.empty((n_seed, steps))
    for k in range(steps):
        cand = rho * cu + s * rng.standard_normal(cu.shape)
        cand_y = evaluate(cand)
        accept = cand_y >= b
        cu = np.where(accept[:, None], cand, cu)
        cy = np.where(accept, cand_y, cy)
        chain_u[:, k], chain_y[:, k] = cu, cy
    return chain_u, chain_y


def subset_tail(f, joint: Joint, samples_per_level: int, *, seed: int, p0: float = 0.1, p_min: float = 1e-6,
                rho: float = 0.8, max_levels: int = 40, level: float | None = None,
                progress: bool = False) -> SubsetCurve:
    """Subset simulation of the upper tail of the scalar output ``f(inputs)`` down to ``p_min``.

    As :func:`subset_simulation` (Au & Beck 2001; the conditional sampler of Papaioannou et al.
    2015), but it keeps every level: one run gives the whole curve P(Y > y) from 1 down past
    ``p_min``, with a CoV at each y. Conditioning is on Y >= b, so an atom of Y (a value many
    samples share, such as a force at a brake plateau) is sampled through: the level's share is
    then the counted P(Y >= b | previous level), larger than p0. It stops when the product of the
    shares reaches ``p_min``, where the next threshold would pass ``level`` (P(Y > level) is then
    read in the deepest level, where it is at least p0), or where Y has an upper limit (every
    seed at the same value; ``note``). A NaN or infinite output is an error (it would be neither
    inside nor outside a subset). ``progress`` shows a bar over the levels.
    """
    if not (0 < p0 < 1):
        raise ValueError(f"p0 must lie within (0, 1), {p0!r} was given")
    if not (0 < p_min < 1):
        raise ValueError(f"p_min must lie within (0, 1), {p_min!r} was given")
    d = joint.dimension
    n, n_seed, steps = _levels_plan(samples_per_level, p0)
    rng = np.random.default_rng(np.random.SeedSequence(seed))

    def evaluate(u):
        y = np.asarray(f(joint.from_normal(u)), dtype=float)
        if not np.all(np.isfinite(y)):
            k = int(np.argmax(~np.isfinite(y)))
            at = {name: float(np.asarray(v).reshape(-1)[k]) for name, v in joint.from_normal(u[k:k + 1]).items()}
            raise ValueError(f"the output is {y[k]} at {at}: subset simulation needs it finite everywhere")
        return y

    u = rng.standard_normal((n, d))
    y = evaluate(u)
    calls = n
    values, thresholds, shares, gammas = [y.reshape(n, 1)], [], [], [0.0]
    prob, note = 1.0, ""
    bar = None
    if progress:
        from tqdm.auto import tqdm
        bar = tqdm(total=max(1, math.ceil(math.log(p_min) / math.log(p0))), unit="level", desc="subset simulation")
    for _ in range(max_levels):
        if prob <= p_min:
            break
        order = np.argsort(-y, kind="stable")
        b = float(y[order[n_seed - 1]])
        share = float(np.mean(y >= b))
        if level is not None and b > level:
            break
        if thresholds and b <= thresholds[-1] or share >= 1.0:
            note = (f"the output reaches no higher than {b:.6g} (P(Y >= it) = {prob * share:.3g}): "
                    "an upper limit, the curve ends there")
            break
        thresholds.append(b)
        shares.append(share)
        prob *= share
        chain_u, chain_y = _chains(evaluate, u[order[:n_seed]], y[order[:n_seed]], b, steps, rho, rng)
        calls += n_seed * steps
        u, y = chain_u.reshape(n, d), chain_y.reshape(n)
        values.append(chain_y)
        # the chain factor of this level's share of the next threshold (Au & Beck's gamma)
        nxt = float(np.sort(y)[::-1][n_seed - 1])
        gammas.append(_chain_gamma((chain_y >= nxt).astype(float)))
        if bar:
            bar.update()
    else:
        note = f"stopped after {max_levels} levels"
    if bar:
        bar.close()
    return SubsetCurve(tuple(thresholds), tuple(shares), tuple(values), tuple(gammas[:len(shares)]), n, calls,
                       int(seed), float(p0), note)
