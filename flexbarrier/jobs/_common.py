"""What every job shares: the run of the engine on a study's model, the rare-event routes,
output records, targets, provenance and the cost notice."""

from __future__ import annotations

import math
import platform
import sys
import time
import warnings
from pathlib import Path

import numpy as np
from scipy import special

from reliability import ModelError, monte_carlo

from .. import __version__
from ..errors import CostNotice, SceneError

RATING_CAVEAT = ("Ratings are kJ levels from rockfall (boulder) tests; GEO Report No. 309 "
                 "(Sections 3 and 8) warns that they need not carry over to debris impact.")


QUANTILES = (0.5, 0.9, 0.95, 0.99, 0.999)


def _provenance(t0, executor, workers, extra=None):
    import numpy
    import scipy
    d = {"wall_time_s": time.perf_counter() - t0, "flexbarrier": __version__, "numpy": numpy.__version__,
         "scipy": scipy.__version__, "python": platform.python_version(), "executor": executor,
         "workers": workers, "host": platform.node()}
    d.update(extra or {})
    return d


def _fidelity(study, model) -> dict:
    """The level of the ladder a job ran at, why, and what stood in for the model."""
    d = {**model.level.describe(), "reason": study.scene.fidelity_reason}
    if model.surrogates:
        d["surrogate"] = {k: p.summary() for k, p in model.surrogates.items()}
        # a corrected leave-one-out error >= 1 (relative to the variance) is no better than the mean
        blind = {k: float(v["corrected_loo_error"]) for k, v in d["surrogate"].items()
                 if float(v.get("corrected_loo_error", 0.0)) >= 1.0}
        if blind:
            d["surrogate_warning"] = (
                "no skill: the PCE of " + ", ".join(f"{k} (corrected leave-one-out error {e:.2g})"
                                                    for k, e in blind.items())
                + " predicts no better than the mean of its design runs; give more runs "
                  "([analysis] surrogate_samples) or use the direct model")
    if getattr(model, "dem", None) is not None:   # what the DEM's design runs cost (issue 15)
        d["dem_cost"] = model.dem.cost()
    return d


#: A run projected beyond this [s] needs --max-time or --yes (issue 14, item 15).
CONFIRM_ABOVE_S = 3600.0


def _announce_cost(job, runs, seconds_per_run, workers, model, threshold_s=120.0, upper=True, confirm=False):
    """Warn (CostNotice) when ``runs`` model runs are projected to take over ``threshold_s``.

    Monte Carlo jobs time their first block (``upper=False``: the cost per run at the block
    size the run uses). ``sensitivity`` has only its 256-sample probe; the marching and dynamic
    models pay a fixed cost per call (a Python step per time step), so a larger call costs less
    per run and that projection is an upper estimate; the closed forms are not announced from
    it (their probe is all fixed cost, and they run at well under a microsecond a sample).
    """
    if upper and model.level.name == "closed-form" and not model.surrogates:
        return
    projected = runs * seconds_per_run / max(1, workers)
    if projected <= threshold_s:
        return
    span = (f"{projected / 3600:.1f} h" if projected >= 3600 else
            f"{projected / 60:.0f} min" if projected >= 60 else f"{projected:.0f} s")
    hint = "--samples, --workers"
    if model.level.name == "dynamic" and not model.surrogates:
        hint += ' or [analysis] surrogate = "pce"'
    up = "up to " if upper else ""
    if confirm and projected > CONFIRM_ABOVE_S:
        raise SceneError("--yes", f"{job}: {runs:,} runs of the {model.level.name} model are projected to take "
                         f"{up}about {span} on {max(1, workers)} worker(s)",
                         hint=f"give --max-time S to cap it, --yes to run it whole, or cut it with {hint}")
    warnings.warn(CostNotice(f"{job}: {runs:,} runs of the {model.level.name} model at {up}"
                             f"{seconds_per_run * 1e3:.3g} ms each on {max(1, workers)} worker(s): {up}about "
                             f"{span}; {hint} cut it"), stacklevel=3)


class _Only:
    # (repr is the checkpoint's key: it names the model and the outputs, never a memory address)
    """A model that returns only the outputs a job reads (issue 12: the engine keeps moments, a
    histogram and counts of every output it is given; the others are not worth their bookkeeping)."""

    def __init__(self, model, names):
        self.model, self.names = model, tuple(names)
        self.level = model.level

    def __call__(self, x):
        y = self.model(x)
        return {k: y[k] for k in self.names if k in y}

    def __repr__(self):
        return f"_Only({self.model!r}, {self.names!r})"


def check_long_run(resume, out, max_time):
    """--resume needs --out (the checkpoint lives there); --max-time is a finite time >= 0."""
    if resume and out is None:
        raise SceneError("--resume", "needs --out DIR: the checkpoint lives in DIR/.checkpoint/")
    if max_time is not None and not (math.isfinite(max_time) and max_time >= 0):
        raise SceneError("--max-time", "must be a finite number of seconds >= 0", max_time)


def _run(study, model, samples, seed, levels, workers, executor, scheduler, progress, keep=None, *, out=None,
         resume=False, max_time=None, yes=False, checkpoint=".checkpoint", keep_checkpoint=False):
    """Monte Carlo of the study's model; ``keep``: the outputs the job reads (default: those with
    levels), the only ones the engine accumulates.

    With ``out`` every finished chunk is kept in ``out/<checkpoint>/`` (issue 14, item 15) and
    removed when the run completes; ``resume`` continues from it with the numbers of an
    uninterrupted run (without ``resume`` a stale checkpoint is cleared first). ``max_time``
    [s] stops at the first block boundary past it; the result records the samples used and
    equals a run of that many samples. ``keep_checkpoint`` leaves a completed run's checkpoint for
    the caller to remove (``report`` resumes its finished parts from theirs)."""
    import shutil
    samples = int(samples or study.settings.samples)
    store = None
    check_long_run(resume, out, max_time)
    if max_time is not None and study.settings.sampler not in ("mc", "lhs"):
        raise SceneError("--max-time", "needs [analysis] sampler 'mc' or 'lhs' (a QMC estimate needs whole "
                         "scrambles)", study.settings.sampler)
    if out is not None:
        store = Path(out) / checkpoint
        if not resume and store.exists():
            shutil.rmtree(store)
    run_model = _Only(model, list(levels) + [k for k in (keep or ()) if k not in levels])
    sampler = study.settings.sampler
    block = study.settings.block
    parallel = workers if executor != "local" else 1

    def announce(seconds, blocks):   # block 0, timed at the run's own block size
        # block 0 is done; the other blocks are shared out, so no more workers help than blocks remain
        busy = max(1, min(parallel, blocks - 1))
        _announce_cost("Monte Carlo", samples, seconds * blocks / samples, busy, model, upper=False,
                       confirm=not yes and max_time is None)

    try:
        # A NaN output is a sample outside the model's domain (at the closed forms), or still under
        # way at model.duration (above them, fidelity.py): counted and reported, never averaged in
        # (issue 14, item 5). An infinite one is a model error.
        res = monte_carlo(run_model, study.joint, samples, seed=seed, sampler=sampler, levels=levels,
                          block=block, workers=workers, executor=executor, scheduler=scheduler,
                          progress=progress, on_first_block=announce, undefined="count", store=store,
                          max_seconds=max_time)
    except ModelError as exc:
        raise SceneError("model", f"gives a non-finite output: {exc}") from None
    except ValueError as exc:
        if store is not None and "holds a run with other settings" in str(exc):
            raise SceneError("--resume", f"{store} holds a run with other settings (study, seed, --samples "
                             "or levels changed): run without --resume to start afresh") from None
        raise
    if store is not None and not keep_checkpoint and (res.stopped is None
                                                      or res.stopped["reason"] == "budget of calls spent"):
        shutil.rmtree(store, ignore_errors=True)      # complete: nothing left to resume
    return res


def stopped_record(res) -> dict | None:
    """What a run stopped by its time budget says of itself (None for a run that completed)."""
    if res.stopped is None or res.stopped["reason"] == "budget of calls spent":
        return None
    return {"reason": res.stopped["reason"], "samples": res.samples,
            "message": f"stopped by --max-time after {res.samples:,} samples: the result is that of "
                       f"--samples {res.samples}; --resume (with the same --out) continues it"}


def _method(study, method) -> str:
    """--method, else [analysis] method; one line for anything else."""
    from ..analysis import METHODS
    m = study.settings.method if method is None else method
    if m not in METHODS:
        raise SceneError("--method", "must be one of " + ", ".join(METHODS), m)
    return m


def _subset_run(study, model, output, seed, *, p_min, level=None, samples=None, workers=1, executor="local",
                progress=None):
    """Subset simulation of ``output``'s upper tail (issue 13): ``samples`` (default [analysis]
    subset_samples_per_level) per level, levels of share [analysis] subset_p0, down to ``p_min`` (or
    until the next threshold passes ``level``)."""
    from reliability import subset_tail
    if workers > 1 or executor != "local":
        raise SceneError("--method", "subset simulation runs its levels one after another, here: drop "
                         "--workers/--executor (or use --method sampling)", "subset")
    if study.joint.dimension == 0:
        raise SceneError("--method", "subset simulation needs at least one uncertain input", "subset")
    n = int(samples or study.settings.subset_samples_per_level)
    study.settings.check_subset(n=n)
    show = sys.stderr.isatty() if progress is None else progress

    def f(x):
        return np.asarray(model(x)[output], dtype=float)
    try:
        return subset_tail(f, study.joint, n, seed=seed, p0=study.settings.subset_p0, p_min=p_min, level=level,
                           progress=show)
    except ValueError as exc:
        raise SceneError("--method", f"subset simulation of {output}: {exc}",
                         hint="--method sampling counts undefined samples instead") from None


def _is_estimate(study, model, output, level, seed, *, samples=None, workers=1, executor="local") -> dict:
    """P(output > level) by importance sampling at the FORM design point (issue 13), checked two
    ways: a search for other design points, and a plain Monte Carlo pilot ([analysis]
    is_pilot_samples) whose interval, where it sees failures, must meet the estimate's. Either
    failing makes ``trusted`` False, and the jobs then do not act on the number."""
    from reliability import importance_sampling
    from reliability.montecarlo import _cp
    if workers > 1 or executor != "local":
        raise SceneError("--method", "importance sampling runs here: drop --workers/--executor", "is")
    if study.joint.dimension == 0:
        raise SceneError("--method", "importance sampling needs at least one uncertain input", "is")

    def g(x):
        return level - np.asarray(model(x)[output], dtype=float)
    n = int(samples or study.settings.is_samples)
    try:
        r = importance_sampling(g, study.joint, n, seed=seed, check=True)
    except ValueError as exc:
        raise SceneError("--method", f"importance sampling of {output}: {exc}",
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


def undefined_note(res, outputs, level) -> dict | None:
    """How many samples each output left undefined (NaN), and what that means, or None."""
    counts = {name: res.undefined(name) for name in outputs if name in res.outputs and res.undefined(name)}
    if not counts:
        return None
    why = ("outside the model's domain" if level.name == "closed-form" else
           f"still under way at model.duration = {level.duration:g} s (raise it to finish them)")
    worst = max(counts.values())
    return {"counts": counts, "share": worst / res.samples,
            "message": f"{worst:,} of {res.samples:,} samples undefined ({why}): not averaged in; every "
                       "probability's interval and bound holds them on either side of its level"}


def _require_seed(study, seed):
    seed = study.seed if seed is None else seed
    if seed is None:
        raise SceneError("analysis.seed", "is required (or give --seed): results depend on it")
    return int(seed)


def _output_record(res, name):
    m = res.moments(name)
    q = res.quantile_rows(name, QUANTILES)
    rec = {"mean": m["mean"], "mean_se": m["mean_se"], "std": m["std"], "undefined": m["undefined"],
           "quantiles": {f"{r['p']:g}": r["quantile"] for r in q},
           "quantile_ci": {f"{r['p']:g}": [r["ci_low"], r["ci_high"]] for r in q},
           "quantile_interpolation_error": {f"{r['p']:g}": r["interpolation_error"] for r in q}}
    keys = ("level", "probability", "ci_low", "ci_high", "upper_bound", "beta", "ci_method")
    rec["exceedance"] = [{k: r[k] for k in keys} for r in res.exceedance_rows(name)]
    return rec


def _nominal_outputs(study, model) -> dict:
    """The model's outputs at the nominal inputs (one run: which outputs exist, and their values)."""
    x = {k: np.asarray([v], dtype=float) for k, v in study.nominal().items() if k in study.joint.uncertain}
    return {k: float(np.asarray(v).reshape(-1)[0]) for k, v in model(x).items()}


def _check_output(output, available, flag="--output"):
    """One line when ``output`` is not a continuous output of this study's model."""
    names = [k for k in available if ":" not in k and k != "capacity_exceeded"]
    if output not in names:
        raise SceneError(flag, "must be an output of this study's model: " + ", ".join(names), output)


def _unit(output) -> str:
    return output.rsplit("_", 1)[-1] if output.rsplit("_", 1)[-1] in ("kJ", "kN", "m") else ""


def _target(target, beta, study=None):
    """(P, beta) from --target or --beta, else the study's first target probability."""
    if target is None and beta is None and study is not None:
        targets = list(study.settings.target_probabilities or [])
        target = targets[0] if targets else None
    if target is not None and beta is not None:
        raise SceneError("--target/--beta", "give a probability or a reliability index, not both")
    if beta is not None:
        target = float(special.ndtr(-beta))
    if target is None or not 0 < target < 1:
        raise SceneError("--target", "must lie within (0, 1)", target)
    return float(target), float(-special.ndtri(target))
