"""Intervals of a proportion: Clopper-Pearson's exact one (``_cp``) and Wilson's."""

from __future__ import annotations

import numpy as np
from scipy import special


def _cp(k, n, conf=0.95):
    a = (1 - conf) / 2
    # quantiles of the beta law (what scipy.stats.beta.ppf computes), without scipy.stats
    lo = 0.0 if k == 0 else float(special.betaincinv(k, n - k + 1, a))
    hi = 1.0 if k == n else float(special.betaincinv(k + 1, n - k, 1 - a))
    return lo, hi


def _wilson_p(p, n, conf=0.95):
    """Wilson interval of proportions p (arrays welcome) of n trials."""
    z = float(special.ndtri(0.5 + conf / 2))
    c = (p + z * z / (2 * n)) / (1 + z * z / n)
    h = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return np.maximum(c - h, 0.0), np.minimum(c + h, 1.0)


def _wilson(k, n, conf=0.95):
    lo, hi = _wilson_p(k / n, n, conf)
    return float(lo), float(hi)
