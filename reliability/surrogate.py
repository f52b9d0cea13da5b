"""Polynomial chaos surrogates, with their own error statements.

The expansion is on an orthonormal basis of standardised inputs (the germ): each uncertain
input is x_i = T_i(xi_i) with xi_i standard normal (Hermite basis) for normal and lognormal
marginals and uniform on [-1, 1] (Legendre basis) for the others; correlated inputs all use
the normal germ through the Nataf transform. The multi-indices come from
``chaospy.glexindex`` (total degree); the basis is evaluated with numpy's Vandermonde
matrices of the two families, normalised -- chaospy's own evaluation gives the same numbers
(a test checks) but takes about two minutes for 165 terms on 10^6 points, against well
under a second here.

Fitting is least squares on a scrambled Sobol design. The result states its leave-one-out
error (exact, from the hat matrix), the corrected LOO of Chapelle et al. (2002), and the
hold-out Q^2 on an independent sample; mean, variance and Sobol indices come from the
coefficients. ``order=None`` picks the degree with the smallest corrected LOO error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import chaospy
import numpy as np
from numpy.polynomial import hermite_e, legendre
from scipy import special
from scipy.stats import qmc

from .distributions import Joint

__all__ = ["PCE", "fit_pce"]

_NORMAL_GERM = ("normal", "lognormal")


def _germ_kinds(joint: Joint):
    if joint.correlated:
        return ["normal"] * joint.dimension
    return ["normal" if joint.marginals[n].kind in _NORMAL_GERM else "uniform" for n in joint.uncertain]


def _tables(xi, kinds, order):
    """Orthonormal univariate polynomials of degree 0..order at the germ points, per input."""
    out = []
    for k, kind in enumerate(kinds):
        if kind == "normal":
            v = hermite_e.hermevander(xi[:, k], order)
            v = v / np.sqrt(special.factorial(np.arange(order + 1)))
        else:
            v = legendre.legvander(xi[:, k], order) * np.sqrt(2 * np.arange(order + 1) + 1)
        out.append(v)
    return out


def _basis(xi, kinds, indices):
    tabs = _tables(xi, kinds, int(indices.max()))
    psi = np.ones((xi.shape[0], indices.shape[0]))
    for k, tab in enumerate(tabs):
        psi *= tab[:, indices[:, k]]
    return psi


@dataclass(frozen=True, eq=False)
class PCE:
    """A fitted polynomial chaos expansion of one output."""

    joint: Joint
    output: str
    kinds: tuple
    indices: np.ndarray        # (n_terms, d) multi-indices
    coefficients: np.ndarray   # (n_terms,)
    order: int
    n_train: int
    loo_error: float           # mean squared LOO residual / variance of the training outputs
    corrected_loo_error: float
    q2: float                  # 1 - hold-out MSE / hold-out variance
    n_validation: int
    seed: int
    #: "ols" (least squares on every term of the degree) or "lars" (a sparse set of terms chosen by
    #: least-angle regression with cross-validation, then least squares on them: hybrid LARS)
    method: str = "ols"

    # --------------------------------------------------------------- germ <-> inputs
    def germ_to_inputs(self, xi):
        if all(k == "normal" for k in self.kinds):
            return self.joint.from_normal(xi)
        u = np.empty_like(xi)
        for k, kind in enumerate(self.kinds):
            u[:, k] = special.ndtr(xi[:, k]) if kind == "normal" else 0.5 * (xi[:, k] + 1.0)
        return self.joint.from_uniform(u)

    def inputs_to_germ(self, x):
        if all(k == "normal" for k in self.kinds):
            return self.joint.to_normal(x)
        cols = []
        for k, n in enumerate(self.joint.uncertain):
            u = self.joint.marginals[n].cdf(np.asarray(x[n], dtype=float))
            cols.append(special.ndtri(u) if self.kinds[k] == "normal" else 2.0 * u - 1.0)
        return np.column_stack(cols)

    # --------------------------------------------------------------- use
    def predict_germ(self, xi, chunk: int = 8192):
        """Evaluate at germ points without forming the (n x terms) basis matrix.

        Per chunk: the univariate tables (d x (order + 1) columns, cache-sized), then the sum
        over terms of c_k times a product of d columns, with the products of the leading
        inputs shared between the terms that have them (terms come in graded order).
        """
        out = np.empty(xi.shape[0])
        order = int(self.indices.max())
        d = self.indices.shape[1]
        for s in range(0, xi.shape[0], chunk):
            tabs = [t.T.copy() for t in _tables(xi[s:s + chunk], self.kinds, order)]  # (order+1, m)
            acc = np.zeros(min(chunk, xi.shape[0] - s))
            prefix = {}
            for c, alpha in zip(self.coefficients, self.indices):
                key = tuple(alpha[:-1])
                if key not in prefix:
                    v = tabs[0][alpha[0]]
                    for k in range(1, d - 1):
                        v = v * tabs[k][alpha[k]]
                    prefix[key] = v if d > 1 else np.ones_like(acc)
                acc += c * (prefix[key] * tabs[d - 1][alpha[-1]] if d > 1 else tabs[0][alpha[0]])
            out[s:s + chunk] = acc
        return out

    def __call__(self, inputs):
        """The surrogate as a model: ``{output: prediction}`` at physical inputs."""
        return {self.output: self.predict_germ(self.inputs_to_germ(inputs))}

    @property
    def mean(self) -> float:
        return float(self.coefficients[0])

    @property
    def variance(self) -> float:
        return float(np.sum(self.coefficients[1:] ** 2))

    def sobol(self) -> dict:
        """First-order and total indices from the coefficients (no sampling)."""
        c2 = self.coefficients**2
        var = c2[1:].sum()
        active = self.indices > 0
        only = active & (active.sum(axis=1, keepdims=True) == 1)
        s1 = {n: float(c2[only[:, k]].sum() / var) for k, n in enumerate(self.joint.uncertain)}
        st = {n: float(c2[active[:, k]].sum() / var) for k, n in enumerate(self.joint.uncertain)}
        return {"S1": s1, "ST": st}

    def summary(self) -> dict:
        return {"output": self.output, "order": self.order, "terms": int(self.indices.shape[0]),
                "n_train": self.n_train, "loo_error": self.loo_error,
                "corrected_loo_error": self.corrected_loo_error, "q2_holdout": self.q2,
                "n_validation": self.n_validation, "mean": self.mean, "std": math.sqrt(self.variance),
                "n_calls": self.n_train + self.n_validation, "seed": self.seed, "fit": self.method}


def _design(d, n, seed, kinds):
    """Scrambled Sobol points (n a power of two) or a Latin hypercube, mapped to the germ."""
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    if n & (n - 1) == 0:
        u = qmc.Sobol(d, scramble=True, rng=rng).random(n)
    else:
        u = qmc.LatinHypercube(d, rng=rng).random(n)
    u = np.clip(u, 1e-12, 1 - 1e-12)
    xi = np.empty_like(u)
    for k, kind in enumerate(kinds):
        xi[:, k] = special.ndtri(u[:, k]) if kind == "normal" else 2.0 * u[:, k] - 1.0
    return xi


def _lstsq(psi, y):
    q, r = np.linalg.qr(psi)
    coef = np.linalg.solve(r, q.T @ y)
    h = np.sum(q * q, axis=1)
    resid = y - psi @ coef
    var = float(np.var(y)) or 1.0
    loo = float(np.mean((resid / (1.0 - h)) ** 2)) / var
    n, p = psi.shape
    rinv = np.linalg.inv(r)
    corr = n / (n - p) * (1.0 + np.trace(rinv @ rinv.T)) if n > p else math.inf   # T(P, N), Chapelle et al.
    return coef, loo, loo * corr


def _lars_support(psi, y, seed):
    """Terms kept by least-angle regression (scikit-learn's LassoLarsCV, 5-fold cross-validation of
    the path), the constant always: the sparse step of hybrid LARS (Blatman & Sudret 2011)."""
    try:
        from sklearn.linear_model import LassoLarsCV
        from sklearn.model_selection import KFold
    except ImportError:
        raise ImportError("a sparse PCE needs scikit-learn: pip install 'flexbarrier[sparse]'") from None
    fit = LassoLarsCV(fit_intercept=False, cv=KFold(5, shuffle=True, random_state=seed % 2**31),
                      max_n_alphas=1000).fit(psi, y)
    keep = np.flatnonzero(fit.coef_ != 0)
    return np.union1d([0], keep)


def fit_pce(model, output: str, joint: Joint, *, seed: int, samples: int = 512, order: int | None = None,
            max_order: int = 12, validation: int = 1000, sparse: bool = False) -> PCE:
    """Fit a PCE of ``model``'s ``output`` on ``samples`` runs (a scrambled Sobol design).

    ``order=None`` tries total degrees 1..max_order (keeping terms below samples/2) and keeps
    the one with the smallest corrected LOO error. ``validation`` more runs, on an
    independent design, give the hold-out Q^2.

    ``sparse=True`` (needs scikit-learn): hybrid LARS -- at each degree, least-angle regression
    with 5-fold cross-validation picks the terms among all of that degree (as many as 4 x the
    samples: more terms than runs is the point), least squares refits them, and the degree with
    the smallest LOO error of the refit is kept. That LOO is optimistic (the terms were chosen on
    the same runs), so the hold-out Q^2 beside it is the statement to trust.
    """
    d = joint.dimension
    kinds = tuple(_germ_kinds(joint))
    xi = _design(d, samples, seed, kinds)
    probe = PCE(joint, output, kinds, np.zeros((1, d), int), np.zeros(1), 0, 0, 0, 0, 0, 0, seed)
    y = np.asarray(model(probe.germ_to_inputs(xi))[output], dtype=float)
    if not np.all(np.isfinite(y)):
        bad = int(np.count_nonzero(~np.isfinite(y)))
        raise ValueError(f"model output {output!r} is not finite on the PCE design: undefined in {bad} of {y.size} "
                         "design runs (samples outside the model's domain), which a PCE cannot be fitted across; "
                         "use the direct model")
    best = None
    cap = 4 * samples if sparse else samples // 2
    for p_order in ([order] if order is not None else range(1, max_order + 1)):
        idx = np.asarray(chaospy.glexindex(start=0, stop=p_order + 1, dimensions=d, graded=True,
                                           reverse=True, cross_truncation=1.0))
        if order is None and idx.shape[0] > cap:
            break
        psi = _basis(xi, kinds, idx)
        if sparse:
            keep = _lars_support(psi, y, seed)
            if keep.size >= samples - 1:
                continue
            idx, psi = idx[keep], psi[:, keep]
        coef, loo, cloo = _lstsq(psi, y)
        score = loo if sparse else cloo
        if best is None or score < best[5]:
            best = (p_order, idx, coef, cloo, loo, score)
    if best is None:
        raise ValueError(f"{samples} samples are too few for a PCE in {d} inputs")
    p_order, idx, coef, cloo, loo, _ = best
    q2, nv = float("nan"), 0
    if validation:
        xv = _design(d, validation, int(np.random.SeedSequence(seed, spawn_key=(1,)).generate_state(1)[0]), kinds)
        yv = np.asarray(model(probe.germ_to_inputs(xv))[output], dtype=float)
        pred = _basis(xv, kinds, idx) @ coef
        mse, var = float(np.mean((yv - pred) ** 2)), float(np.var(yv))
        # a constant output (nothing overtops, say) is predicted exactly or not at all
        q2 = 1.0 - mse / var if var > 0 else (1.0 if mse <= 1e-24 * max(float(np.mean(yv ** 2)), 1.0) else -np.inf)
        nv = validation
    return PCE(joint, output, kinds, idx, coef, p_order, samples, loo, cloo, q2, nv, seed,
               "lars" if sparse else "ols")
