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

__all__ = ["form", "FORMResult", "importance_sampling", "ISResult"]


@dataclass(frozen=True)
class FORMResult:
    """First-order reliability: beta, P = Phi(-beta), design point and sensitivity factors."""

    beta: float
    probability: float
    design_point_u: np.ndarray
    design_point: dict
    alpha: dict            # u*/beta per input: the share of each input in beta (sum of squares 1)
    n_calls: int
    iterations: int
    converged: bool
    message: str


def form(g, joint: Joint, *, tol: float = 1e-8, max_iter: int = 200, step: float = 1e-6,
         max_step: float = 3.0) -> FORMResult:
    """Hasofer-Lind-Rackwitz-Fiessler iteration with forward-difference gradients.

    Each iteration evaluates g at the current point and at its d neighbours in one
    vectorised call. Exact (beta and P) when g is linear in U, e.g. R - S of normals.
    """
    d = joint.dimension
    names = joint.uncertain
    u = np.zeros(d)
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
    x = joint.from_normal(u[None, :])
    alpha = {n: float(u[k] / abs(beta)) if beta else 0.0 for k, n in enumerate(names)}
    return FORMResult(beta, float(special.ndtr(-beta)), u, {n: float(np.asarray(v).reshape(-1)[0])
                      for n, v in x.items()}, alpha, calls, it, converged, message)


@dataclass(frozen=True)
class ISResult:
    probability: float
    se: float
    cov: float
    ci_low: float
    ci_high: float
    n_calls: int
    seed: int
    ci_method: str = "normal (CLT) on the weighted indicator"

    @property
    def beta(self):
        return float(-special.ndtri(self.probability)) if 0 < self.probability < 1 else math.inf


def importance_sampling(g, joint: Joint, samples: int, *, seed: int, center=None, form_result=None,
                        block: int = 2**14, conf: float = 0.95) -> ISResult:
    """Importance sampling with a unit normal density centred on the FORM design point.

    Weights phi(u)/phi(u - u*) = exp(-u.u* + |u*|^2/2); the coefficient of variation is
    that of the weighted indicator's mean. Blocks are seeded as in Monte Carlo.
    """
    if center is None:
        form_result = form_result or form(g, joint)
        center = form_result.design_point_u
    center = np.asarray(center, dtype=float)
    d = joint.dimension
    s1 = s2 = 0.0
    n = 0
    for j in range(-(-samples // block)):
        m = min(block, samples - j * block)
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(j,)))
        u = rng.standard_normal((m, d)) + center
        w = np.exp(-u @ center + 0.5 * center @ center)
        fail = np.asarray(g(joint.from_normal(u)), dtype=float) <= 0
        v = w * fail
        s1 += float(v.sum())
        s2 += float((v * v).sum())
        n += m
    p = s1 / n
    var = max(s2 / n - p * p, 0.0) / n
    se = math.sqrt(var)
    z = float(special.ndtri(0.5 + conf / 2))
    return ISResult(p, se, se / p if p > 0 else math.inf, max(p - z * se, 0.0), p + z * se, n, seed)
