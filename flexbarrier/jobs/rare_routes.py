"""The rare-event routes of the jobs (issue 13): which method a job runs, subset simulation of an
output's upper tail, importance sampling at the FORM design point with its checks, and the output
record of a subset run."""

from __future__ import annotations

import math
import sys

import numpy as np
from scipy import special

from ..errors import SceneError
from .options import RunOptions
from .records import QUANTILES

_DEFAULT = RunOptions()


def _no_long_run(opts: RunOptions, method: str) -> None:
    """max_time and resume work between Monte Carlo blocks: a rare-event method has none to stop
    or resume at, and said nothing when given them (issue 28)."""
    for name, given in (("max_time", opts.max_time is not None), ("resume", opts.resume)):
        if given:
            raise SceneError(name, f"is not honoured by {method} (it has no block boundary to stop or resume "
                             "at): drop it, or use method 'sampling'")


def _method(study, method) -> str:
    """--method, else [analysis] method; one line for anything else."""
    from ..analysis import METHODS
    m = study.settings.method if method is None else method
    if m not in METHODS:
        raise SceneError("method", "must be one of " + ", ".join(METHODS), m)
    return m


def _subset_run(study, model, output, seed, *, p_min, level=None, opts: RunOptions = _DEFAULT):
    """Subset simulation of ``output``'s upper tail (issue 13): ``opts.samples`` (default [analysis]
    subset_samples_per_level) per level, levels of share [analysis] subset_p0, down to ``p_min`` (or
    until the next threshold passes ``level``)."""
    from reliability import subset_tail
    samples, progress = opts.samples, opts.progress
    _no_long_run(opts, "subset simulation")
    if opts.workers > 1 or opts.executor != "local":
        raise SceneError("method", "subset simulation runs its levels one after another, here: drop "
                         "--workers/--executor (or use --method sampling)", "subset")
    if study.joint.dimension == 0:
        raise SceneError("method", "subset simulation needs at least one uncertain input", "subset")
    n = int(samples or study.settings.subset_samples_per_level)
    study.settings.check_subset(n=n)
    show = sys.stderr.isatty() if progress is None else progress

    def f(x):
        return np.asarray(model(x)[output], dtype=float)
    try:
        return subset_tail(f, study.joint, n, seed=seed, p0=study.settings.subset_p0, p_min=p_min, level=level,
                           progress=show)
    except ValueError as exc:
        raise SceneError("method", f"subset simulation of {output}: {exc}",
                         hint="--method sampling counts undefined samples instead") from None


def _is_estimate(study, model, output, level, seed, *, opts: RunOptions = _DEFAULT) -> dict:
    """P(output > level) by importance sampling at the FORM design point (issue 13), checked two
    ways: a search for other design points, and a plain Monte Carlo pilot ([analysis]
    is_pilot_samples) whose interval, where it sees failures, must meet the estimate's. Either
    failing makes ``trusted`` False, and the jobs then do not act on the number."""
    from reliability import importance_sampling
    from reliability.intervals import _cp
    samples = opts.samples
    _no_long_run(opts, "importance sampling")
    if opts.workers > 1 or opts.executor != "local":
        raise SceneError("method", "importance sampling runs here: drop --workers/--executor", "is")
    if study.joint.dimension == 0:
        raise SceneError("method", "importance sampling needs at least one uncertain input", "is")

    def g(x):
        return level - np.asarray(model(x)[output], dtype=float)
    n = int(samples or study.settings.is_samples)
    try:
        r = importance_sampling(g, study.joint, n, seed=seed, check=True)
    except ValueError as exc:
        raise SceneError("method", f"importance sampling of {output}: {exc}",
                         hint="--method sampling counts undefined samples instead") from None
    trusted, warning = r.trusted, r.warning
    n_pilot = int(study.settings.is_pilot_samples)
    pilot = None
    if n_pilot:
        x = study.joint.draw(np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(7,))), n_pilot)
        fails = int(np.count_nonzero(g(x) <= 0))
        lo, hi = _cp(fails, n_pilot)
        pilot = {"samples": n_pilot, "failures": fails, "ci": [lo, hi]}
        if fails and (r.ci_low > hi or r.ci_high < lo):
            trusted = False
            warning = (warning + "; " if warning else "") + (
                f"a plain Monte Carlo pilot ({fails} in {n_pilot:,}: [{lo:.3g}, {hi:.3g}]) disagrees with it")
    return {"probability": r.probability, "cov": r.cov, "ci_low": r.ci_low, "ci_high": r.ci_high,
            "upper_bound": r.upper_bound,   # P exp(1.645 sigma), sigma^2 = ln(1 + CoV^2): one definition
            "model_runs": r.n_calls + n_pilot, "trusted": bool(trusted), "warning": warning,
            "design_points_found": r.design_points_found, "pilot": pilot}


def _subset_record(curve, levels, quantiles=QUANTILES) -> dict:
    """An output record of a subset run, shaped as :func:`_output_record`'s where it can be."""
    from reliability.rare import SUBSET_CI_METHOD
    y0 = curve.values[0].ravel()       # level 0 is plain Monte Carlo: the body of the distribution
    qs = {f"{q:g}": curve.quantile(1 - q) for q in quantiles}
    rows = []
    for lv in levels:
        e = curve.exceedance(lv)
        rows.append({"level": float(lv), "probability": e["probability"], "ci_low": e["ci_low"],
                     "ci_high": e["ci_high"], "upper_bound": e["upper_bound"], "cov": e["cov"],
                     "beta": None if e["probability"] in (0.0, 1.0) else float(-special.ndtri(e["probability"])),
                     "ci_method": "subset simulation: " + SUBSET_CI_METHOD})
    return {"method": "subset", "model_runs": curve.n_calls, "samples_per_level": curve.n, "p0": curve.p0,
            "levels": len(curve.thresholds), "mean": float(y0.mean()),
            "mean_se": float(y0.std(ddof=1) / math.sqrt(y0.size)), "std": float(y0.std(ddof=1)), "undefined": 0,
            "quantiles": {k: v["quantile"] for k, v in qs.items()},
            "quantile_ci": {k: [v["ci_low"], v["ci_high"]] for k, v in qs.items()},
            "exceedance": rows, "note": curve.note}
