"""Self-check of honesty: rerun an estimator with k seeds and compare its reported standard
error with the scatter it actually has."""

from __future__ import annotations

import math
from typing import Callable

import numpy as np
import pandas as pd
from scipy import stats

__all__ = ["replicate"]


def replicate(estimator: Callable[[int], tuple[float, float]], seeds, *, reference: float | None = None,
              conf: float = 0.95) -> dict:
    """Run ``estimator(seed) -> (estimate, reported_se)`` for each seed.

    Returns the runs as a DataFrame and a summary: the observed standard deviation of the
    estimates (with a chi-square interval), the mean reported standard error, their ratio
    (about 1 for an honest estimator; > 1 means the reported errors are too small), and, with
    a reference value, the coverage of estimate +- z se.
    """
    rows = [dict(zip(("estimate", "reported_se"), estimator(int(s))), seed=int(s)) for s in seeds]
    df = pd.DataFrame(rows)
    k = len(df)
    sd = float(df.estimate.std(ddof=1))
    lo = sd * math.sqrt((k - 1) / stats.chi2.ppf(0.5 + conf / 2, k - 1))
    hi = sd * math.sqrt((k - 1) / stats.chi2.ppf(0.5 - conf / 2, k - 1))
    se = float(df.reported_se.mean())
    summary = {"runs": k, "mean_estimate": float(df.estimate.mean()), "observed_std": sd,
               "observed_std_ci": [lo, hi], "mean_reported_se": se, "ratio": sd / se if se else math.inf,
               "honest": bool(lo <= se <= hi)}
    if reference is not None:
        z = float(stats.norm.ppf(0.5 + conf / 2))
        summary["coverage"] = float(np.mean(np.abs(df.estimate - reference) <= z * df.reported_se))
    return {"runs": df, "summary": summary}
