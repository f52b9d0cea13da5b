"""The probabilistic jobs on a study: simulate, sensitivity, calibrate, select.

Each returns a JSON-ready dict whose content depends only on the study and the seed, with
a separate ``provenance`` block; with ``out`` it also writes tables (CSV and Parquet) and
figures (PNG) -- through temporary files renamed into place, so a failed job leaves nothing
that looks complete.
"""

from __future__ import annotations

import math
import os
import platform
import sys
import threading
import time
import warnings
from contextlib import closing
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import special

from reliability import ModelError, monte_carlo
from reliability.executors import ordered_map, with_progress
from reliability.montecarlo import write_tables

from . import __version__
from .errors import CostNotice, SceneError
from .io import load_catalogue
from .study import Study

__all__ = ["CostNotice", "simulate", "sensitivity", "calibrate", "calibrate_targets", "select", "select_targets",
           "batch", "report", "confirm_tail", "RATING_CAVEAT"]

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
    return d


def _save_figure(fig, path: Path):
    tmp = path.with_name(f".{path.stem}.part.png")
    fig.savefig(tmp, dpi=120)
    os.replace(tmp, path)


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _preload_figures(out) -> None:
    """Import matplotlib in a background thread while a job computes its figure's numbers.

    The import costs about 0.65 s; numpy releases the GIL in its loops, so on a machine with
    a second core (or while worker processes run the model) it is hidden. The import lock
    makes the later ``_plt()`` wait for it if it is not finished; a failure here is left for
    that call to report.
    """
    if out is None or "matplotlib.pyplot" in sys.modules:
        return

    def load():
        try:
            _plt()
        except Exception:   # noqa: BLE001 -- reported by the real import in _plt()
            pass

    threading.Thread(target=load, name="preload-matplotlib", daemon=True).start()


def _plain_log_ticks(ax, x=True, y=True, minor_y=False):
    """Tick labels as plain numbers (1,000 and 1e-3) rather than mathtext powers of ten:
    easier to read off against ratings, and no mathtext parser to build (0.1 s).
    ``minor_y`` labels the minor ticks of y too (for an axis spanning less than a decade or two)."""
    from matplotlib import ticker

    def prob(v, _):
        return f"{v:g}" if v >= 1e-2 else f"{v:.0e}".replace("e-0", "e-")

    if x:
        ax.xaxis.set_major_formatter(ticker.FuncFormatter(lambda v, _: f"{v:,.0f}" if v >= 1 else f"{v:g}"))
        ax.xaxis.set_minor_formatter(ticker.NullFormatter())
    if y:
        ax.yaxis.set_major_formatter(ticker.FuncFormatter(prob))
        ax.yaxis.set_minor_formatter(ticker.FuncFormatter(prob) if minor_y else ticker.NullFormatter())


def _announce_cost(job, runs, seconds_per_run, workers, model, threshold_s=120.0, upper=True):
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
    warnings.warn(CostNotice(f"{job}: {runs:,} runs of the {model.level.name} model at {up}"
                             f"{seconds_per_run * 1e3:.3g} ms each on {max(1, workers)} worker(s): {up}about "
                             f"{span}; {hint} cut it"), stacklevel=3)


class _Only:
    """A model that returns only the outputs a job reads (issue 12: the engine keeps moments, a
    histogram and counts of every output it is given; the others are not worth their bookkeeping)."""

    def __init__(self, model, names):
        self.model, self.names = model, tuple(names)
        self.level = model.level

    def __call__(self, x):
        y = self.model(x)
        return {k: y[k] for k in self.names if k in y}


def _run(study, model, samples, seed, levels, workers, executor, scheduler, progress, keep=None):
    """Monte Carlo of the study's model; ``keep``: the outputs the job reads (default: those with
    levels), the only ones the engine accumulates."""
    samples = int(samples or study.settings.samples)
    run_model = _Only(model, list(levels) + [k for k in (keep or ()) if k not in levels])
    sampler = study.settings.sampler
    block = study.settings.block
    parallel = workers if executor != "local" else 1

    def announce(seconds, blocks):   # block 0, timed at the run's own block size
        # block 0 is done; the other blocks are shared out, so no more workers help than blocks remain
        busy = max(1, min(parallel, blocks - 1))
        _announce_cost("Monte Carlo", samples, seconds * blocks / samples, busy, model, upper=False)

    try:
        # A NaN output is a sample outside the model's domain (at the closed forms), or still under
        # way at model.duration (above them, fidelity.py): counted and reported, never averaged in
        # (issue 14, item 5). An infinite one is a model error.
        return monte_carlo(run_model, study.joint, samples, seed=seed, sampler=sampler, levels=levels,
                           block=block, workers=workers, executor=executor, scheduler=scheduler,
                           progress=progress, on_first_block=announce, undefined="count")
    except ModelError as exc:
        raise SceneError("model", f"gives a non-finite output: {exc}") from None


def _method(study, method) -> str:
    """--method, else [analysis] method; one line for anything else."""
    from .analysis import METHODS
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
    z = float(special.ndtri(0.95))
    return {"probability": r.probability, "cov": r.cov, "ci_low": r.ci_low, "ci_high": r.ci_high,
            "upper_bound": (min(r.probability + z * r.se, 1.0) if r.probability > 0 else math.inf),
            "model_runs": r.n_calls + n_pilot, "trusted": bool(trusted), "warning": warning,
            "design_points_found": r.design_points_found, "pilot": pilot}


def _subset_record(curve, levels, quantiles=QUANTILES) -> dict:
    """An output record of a subset run, shaped as :func:`_output_record`'s where it can be."""
    y0 = curve.values[0].ravel()       # level 0 is plain Monte Carlo: the body of the distribution
    qs = {f"{q:g}": curve.quantile(1 - q) for q in quantiles}
    rows = []
    for lv in levels:
        e = curve.exceedance(lv)
        rows.append({"level": float(lv), "probability": e["probability"], "ci_low": e["ci_low"],
                     "ci_high": e["ci_high"], "upper_bound": e["upper_bound"], "cov": e["cov"],
                     "beta": None if e["probability"] in (0.0, 1.0) else float(-special.ndtri(e["probability"])),
                     "ci_method": "subset simulation: lognormal interval from the Au & Beck CoV"})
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
    q = res.quantiles(name, QUANTILES)
    rec = {"mean": m["mean"], "mean_se": m["mean_se"], "std": m["std"], "undefined": m["undefined"],
           "quantiles": {f"{p:g}": v for p, v in zip(q.p, q["quantile"])},
           "quantile_ci": {f"{p:g}": [lo, hi] for p, lo, hi in zip(q.p, q.ci_low, q.ci_high)},
           "quantile_interpolation_error": {f"{p:g}": e for p, e in zip(q.p, q.interpolation_error)}}
    ex = res.exceedance(name)
    rec["exceedance"] = [{"level": r.level, "probability": r.probability, "ci_low": r.ci_low,
                          "ci_high": r.ci_high, "upper_bound": r.upper_bound, "beta": r.beta,
                          "ci_method": r.ci_method} for r in ex.itertuples()]
    return rec


def simulate(study: Study, *, samples=None, seed=None, workers=1, executor="local", scheduler=None,
             out=None, progress=None, catalogue=None, method=None) -> dict:
    """Exceedance curves of the governing E_B, the heights and the design force, with confidence
    bands; with a ``catalogue`` CSV, at its ratings (and its ``force_capacity_kN`` where given).
    ``method="subset"`` (or [analysis] method): subset simulation of each output's upper tail down
    to 10^-6 (or the smallest target probability), ``samples`` per level."""
    m = _method(study, method)
    if m == "is":
        raise SceneError("--method", "importance sampling gives one probability per level, each needing its "
                         "own design point: for curves use subset (calibrate and select take is)", "is")
    if m == "subset":
        return _simulate_subset(study, samples=samples, seed=seed, workers=workers, executor=executor,
                                out=out, progress=progress, catalogue=catalogue)
    return _simulate(study, samples=samples, seed=seed, workers=workers, executor=executor,
                     scheduler=scheduler, out=out, progress=progress, catalogue=catalogue)[0]


def _simulate_subset(study, *, samples, seed, workers, executor, out, progress, catalogue):
    from .io import read_catalogue
    t0 = time.perf_counter()
    seed = _require_seed(study, seed)
    products = [b for b in (read_catalogue(catalogue) if catalogue else load_catalogue()) if b.energy_rating_kJ]
    e_levels = list(study.settings.energy_levels_kJ or sorted({b.energy_rating_kJ for b in products}))
    capacities = [b for b in products if b.force_capacity_kN]
    f_levels = list(study.settings.force_levels_kN or sorted({b.force_capacity_kN for b in capacities})
                    or FORCE_LEVELS_KN)
    hb = study.scene.barrier_height
    h_levels = [hb] if hb else [2.0, 3.0, 4.0, 5.0, 6.0, 8.0]
    _preload_figures(out)
    model = study.job_model(seed=seed)
    probe = _nominal_outputs(study, model)
    levels = {"energy_kJ": e_levels, "energy_height_m": h_levels, "runup_height_m": h_levels,
              "design_force_kN": f_levels}
    outputs = [k for k in ("energy_kJ", "energy_height_m", "runup_height_m", "design_force_kN") if k in probe]
    if model.level.name == "dynamic":
        outputs.append("max_deflection_m")
        levels["max_deflection_m"] = [model.level.curve.capacity]
    p_min = min([1e-6] + list(study.settings.target_probabilities or []))
    curves, records = {}, {}
    for k, name in enumerate(outputs + [f"energy_kJ:{m}" for m in study.scene.mechanisms]):
        curves[name] = _subset_run(study, model, name, seed + k, p_min=p_min, samples=samples, workers=workers,
                                   executor=executor, progress=progress)
        records[name] = _subset_record(curves[name], levels.get(name.split(":")[0], e_levels))
    doc = {"study": study.name, "method": "subset", "samples": sum(r["model_runs"] for r in records.values()),
           "samples_per_level": curves["energy_kJ"].n, "seed": seed, "sampler": "subset simulation",
           "held": study.scene.held, "fidelity": _fidelity(study, model),
           "outputs": {n: records[n] for n in outputs},
           "mechanisms": {m: records[f"energy_kJ:{m}"] for m in study.scene.mechanisms},
           "nominal_energy_kJ": study.nominal_energy_kJ(), "caveat": RATING_CAVEAT, "inputs": study.echo(),
           "seeds": "output k of outputs + mechanisms runs on seed + k"}
    if "design_force_kN" in outputs:
        doc["force_capacity"] = [{"name": b.name, "height_m": b.height_m, "force_capacity_kN": b.force_capacity_kN,
                                  **{k: v for k, v in curves["design_force_kN"].exceedance(b.force_capacity_kN).items()
                                     if k in ("probability", "ci_low", "ci_high", "upper_bound", "cov")}}
                                 for b in capacities]
    if out is not None:
        out = Path(out)
        write_tables(out, {"exceedance": pd.DataFrame([dict(r, output=n) for n, rec in records.items()
                                                      for r in rec["exceedance"]])})
        _figure_subset(curves, study, products, out / "exceedance.png")
    doc["provenance"] = _provenance(t0, "local", 1)
    return doc


def _subset_frame(curve, points=200):
    """The curve of a subset run on a grid of its own samples' values: level, P and the interval."""
    pool = np.unique(np.concatenate([v.ravel() for v in curve.values]))
    grid = pool[np.unique(np.linspace(0, pool.size - 1, min(points, pool.size)).astype(int))]
    rows = [curve.exceedance(v) for v in grid]
    return pd.DataFrame([r for r in rows if r["probability"] > 0])


def _figure_subset(curves, study, catalogue, path):
    """P(E_B > level) and P(design force > level) from subset simulation, with 95 % intervals."""
    plt = _plt()
    force = "design_force_kN" in curves
    fig, axes = plt.subplots(1, 2 if force else 1, figsize=(11 if force else 6.5, 4.3), squeeze=False)
    fig.subplots_adjust(left=0.09, right=0.98, bottom=0.13, top=0.86, wspace=0.25)
    for ax, name, label, unit, lines in ((axes[0][0], "energy_kJ", "governing E_B", "kJ",
                                          [b.energy_rating_kJ for b in catalogue]),
                                         *(((axes[0][1], "design_force_kN", "design force", "kN",
                                             [b.force_capacity_kN for b in catalogue if b.force_capacity_kN]),)
                                           if force else ())):
        c = _subset_frame(curves[name])
        ax.loglog(c.level, c.probability, color="C0", label=f"{label} (subset simulation)")
        ax.fill_between(c.level, c.ci_low, c.ci_high, color="C0", alpha=0.25, label="95 % interval (Au & Beck CoV)")
        for v in lines:
            ax.axvline(v, color="0.6", lw=0.6)
        ax.set_xlabel(f"{label} [{unit}]" + (" (grey: catalogue ratings)" if lines else ""))
        ax.set_ylabel(f"P({label} > level)")
        _plain_log_ticks(ax)
        ax.legend(fontsize=7)
    runs = sum(c.n_calls for c in curves.values())
    fig.suptitle(f"{study.name or 'study'}: subset simulation, {runs:,} model runs\n{RATING_CAVEAT}", fontsize=7)
    _save_figure(fig, path)
    plt.close(fig)


#: Levels of P(design force > level) when neither [analysis] force_levels_kN nor a catalogue's
#: force_capacity_kN gives any [kN]: a 1-2-5 grid over the forces of the report's examples.
FORCE_LEVELS_KN = (100.0, 200.0, 500.0, 1000.0, 2000.0, 5000.0)


def _simulate(study, *, samples, seed, workers, executor, scheduler, out, progress, catalogue=None):
    """:func:`simulate`, also returning the Monte Carlo result and the model it ran (which
    :func:`report` reuses for the design factors instead of running them again)."""
    from .io import read_catalogue
    t0 = time.perf_counter()
    seed = _require_seed(study, seed)
    products = [b for b in (read_catalogue(catalogue) if catalogue else load_catalogue()) if b.energy_rating_kJ]
    e_levels = list(study.settings.energy_levels_kJ or sorted({b.energy_rating_kJ for b in products}))
    capacities = [b for b in products if b.force_capacity_kN]
    f_levels = list(study.settings.force_levels_kN or sorted({b.force_capacity_kN for b in capacities})
                    or FORCE_LEVELS_KN)
    hb = study.scene.barrier_height
    h_levels = [hb] if hb else [2.0, 3.0, 4.0, 5.0, 6.0, 8.0]
    _preload_figures(out)
    model = study.job_model(seed=seed)
    outputs = ["energy_kJ", "energy_height_m"] + (["runup_height_m"] if "run-up" in study.scene.mechanisms else [])
    levels = {"energy_kJ": e_levels, "energy_height_m": h_levels, "runup_height_m": h_levels}
    if model.level.name == "dynamic":   # the Section 7 model's own outputs, beside E_B
        outputs += ["barrier_work_kJ", "peak_force_kN", "max_deflection_m", "capacity_exceeded"]
        levels.update(barrier_work_kJ=e_levels, max_deflection_m=[model.level.curve.capacity],
                      capacity_exceeded=[0.5])
    probe = model({k: np.asarray([v], dtype=float) for k, v in study.nominal().items() if k in study.joint.uncertain})
    if "design_force_kN" in probe:   # a mechanism that gives a force (issue 16)
        outputs.append("design_force_kN")
        levels["design_force_kN"] = f_levels
    levels.update({f"energy_kJ:{m}": e_levels for m in study.scene.mechanisms})
    res = _run(study, model, samples, seed, levels, workers, executor, scheduler, progress, keep=outputs)
    doc = {"study": study.name, "method": "sampling", "samples": res.samples, "seed": seed,
           "sampler": res.plan.sampler, "held": study.scene.held, "fidelity": _fidelity(study, model),
           "outputs": {name: _output_record(res, name) for name in outputs},
           "mechanisms": {m: _output_record(res, f"energy_kJ:{m}") for m in study.scene.mechanisms},
           "nominal_energy_kJ": study.nominal_energy_kJ(), "caveat": RATING_CAVEAT,
           "inputs": study.echo()}
    note = undefined_note(res, outputs, model.level)
    if note:
        doc["undefined"] = note
    if "design_force_kN" in outputs:
        ex = res.exceedance("design_force_kN").set_index("level")
        doc["force_capacity"] = [
            {"name": b.name, "height_m": b.height_m, "force_capacity_kN": b.force_capacity_kN,
             **{k: float(ex.loc[b.force_capacity_kN, k]) for k in ("probability", "ci_low", "ci_high", "upper_bound")}}
            for b in capacities]
    if out is not None:
        out = Path(out)
        tables = {"exceedance": pd.concat([res.exceedance(n) for n in outputs + [f"energy_kJ:{m}" for m in study.scene.mechanisms]], ignore_index=True),
                  "quantiles": pd.concat([res.quantiles(n, QUANTILES) for n in outputs], ignore_index=True),
                  "curve_energy": res.curve("energy_kJ")}
        write_tables(out, tables)
        _figure_simulate(res, study, products, out / "exceedance.png")
    doc["provenance"] = _provenance(t0, executor, workers)
    return doc, res, model


def _figure_simulate(res, study, catalogue, path):
    plt = _plt()
    force = "design_force_kN" in res.outputs
    fig, axes = plt.subplots(1, 3 if force else 2, figsize=(15 if force else 11, 4.3))
    fig.subplots_adjust(left=0.06 if force else 0.07, right=0.98, bottom=0.13, top=0.88, wspace=0.25)
    ax = axes[0]
    c = res.curve("energy_kJ", points=400)
    eps = math.sqrt(math.log(2 / 0.05) / (2 * res.samples))   # DKW half-width of the whole curve
    ax.loglog(c.level, c.probability, color="C0", label="governing E_B")
    ax.fill_between(c.level, np.maximum(c.ci_low, 1e-12), c.ci_high, color="C0", alpha=0.25,
                    label=f"95 % pointwise (Wilson); whole curve +-{eps:.1e} (DKW)")
    for m in study.scene.mechanisms:
        cm = res.curve(f"energy_kJ:{m}", points=200)
        ax.loglog(cm.level, cm.probability, lw=0.8, ls="--", label=m)
    for b in catalogue:
        ax.axvline(b.energy_rating_kJ, color="0.6", lw=0.6)
        ax.text(b.energy_rating_kJ, 0.5, f" {b.energy_rating_kJ:g}", rotation=90, fontsize=6, color="0.4",
                va="center")
    if len(c):
        ax.set_xlim(max(float(c.level.min()), 10.0), float(c.level.max()) * 1.5)
    ax.set_ylim(max(1.0 / res.samples, 1e-7), 1.0)
    _plain_log_ticks(ax)
    ax.set_xlabel("impact energy E_B [kJ] (grey: ETAG 027 MEL classes)")
    ax.set_ylabel("P(E_B > level)")
    ax.legend(fontsize=7)
    ax.set_title(f"{study.name or 'study'}: {res.samples:,} samples, seed {res.plan.seed}", fontsize=9)
    ax = axes[1]
    for name, col in (("energy_height_m", "C1"), ("runup_height_m", "C2")):
        if name in res.outputs:
            ch = res.curve(name, points=300)
            ax.semilogy(ch.level, ch.probability, color=col, label=name)
    if study.scene.barrier_height:
        ax.axvline(study.scene.barrier_height, color="k", lw=1, label="barrier height")
    _plain_log_ticks(ax, x=False)
    ax.set_xlabel("height [m]")
    ax.set_ylabel("P(height > level)")
    ax.legend(fontsize=7)
    if force:
        ax = axes[2]
        cf = res.curve("design_force_kN", points=300)
        ax.semilogy(cf.level, cf.probability, color="C3", label="design force (largest over the mechanisms)")
        ax.fill_between(cf.level, np.maximum(cf.ci_low, 1e-12), cf.ci_high, color="C3", alpha=0.25,
                        label="95 % pointwise (Wilson)")
        for b in catalogue:
            if b.force_capacity_kN:
                ax.axvline(b.force_capacity_kN, color="0.4", lw=0.8, ls="--")
                ax.text(b.force_capacity_kN, 0.5, f" {b.name}", rotation=90, fontsize=6, color="0.3", va="center")
        ax.set_ylim(max(1.0 / res.samples, 1e-7), 1.0)
        _plain_log_ticks(ax, x=False)
        ax.set_xlabel("design force [kN] (dashed: catalogue force capacities)")
        ax.set_ylabel("P(design force > level)")
        ax.legend(fontsize=7)
    fig.suptitle(RATING_CAVEAT, fontsize=7, color="0.3")
    _save_figure(fig, path)
    plt.close(fig)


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


def sensitivity(study: Study, *, output="energy_kJ", samples=None, seed=None, out=None, replicates=None,
                workers=1, executor="local", scheduler=None, progress=None) -> dict:
    """First-order and total Sobol indices of one output, with intervals (the independent
    scrambles run on the executor given)."""
    t0 = time.perf_counter()
    seed = _require_seed(study, seed)
    if study.joint.dimension == 0:
        raise SceneError("uncertain", "sensitivity needs at least one uncertain input")
    if output == "runup_height_m" and "run-up" not in study.scene.mechanisms:
        raise SceneError("--output", "runup_height_m needs the run-up mechanism", output)
    # Sobol designs need far more runs than a curve: default 2 x 10^6 calls (about 2 s on the
    # closed forms, half-widths below 0.01 on the A.2 study; docs/performance.md)
    budget = int(samples or study.settings.sensitivity_samples)
    reps = int(study.settings.replicates if replicates is None else replicates)
    _preload_figures(out)
    model = study.job_model(seed=seed)
    t_probe = time.perf_counter()
    probe = model(study.joint.from_uniform(np.random.default_rng(seed).random((256, study.joint.dimension))))
    _check_output(output, probe)
    _announce_cost("sensitivity", budget, (time.perf_counter() - t_probe) / 256,
                   workers if executor != "local" else 1, model)
    doc = {"study": study.name, "output": output, "seed": seed, "fidelity": _fidelity(study, model)}
    if np.ptp(probe[output]) == 0:
        doc.update({"indices": [], "variance": 0.0,
                    "summary": f"{output} does not vary with the uncertain inputs: no sensitivity to report"})
        doc["provenance"] = _provenance(t0, "local", 1)    # nothing was run
        return doc
    from reliability import sobol_indices
    df = sobol_indices(model, output, study.joint, budget, seed=seed, replicates=reps, workers=workers,
                       executor=executor, scheduler=scheduler, progress=progress)
    doc["indices"] = [{"input": r.input, "S1": r.S1, "S1_conf": r.S1_conf, "ST": r.ST, "ST_conf": r.ST_conf}
                      for r in df.itertuples()]
    doc["ci_method"] = df.ci_method.iloc[0]
    doc["n_calls"] = int(df.n_calls.iloc[0])
    doc["base_N"] = int(df.base_N.iloc[0])
    doc["summary"] = _sensitivity_sentence(df, output)
    if out is not None:
        out = Path(out)
        write_tables(out, {f"sobol_{output}": df})
        plt = _plt()
        fig, ax = plt.subplots(figsize=(6, 3.5), constrained_layout=True)
        x = np.arange(len(df))
        ax.bar(x - 0.2, df.S1, 0.4, yerr=df.S1_conf, label="first order S1", capsize=3)
        ax.bar(x + 0.2, df.ST, 0.4, yerr=df.ST_conf, label="total ST", capsize=3)
        ax.set_xticks(x, df.input, rotation=20, fontsize=8)
        ax.set_ylabel("Sobol index")
        ax.set_title(f"Sensitivity of {output} ({doc['n_calls']:,} model runs, 95 % intervals)", fontsize=9)
        ax.legend(fontsize=8)
        _save_figure(fig, out / f"sobol_{output}.png")
        plt.close(fig)
    doc["provenance"] = _provenance(t0, executor, workers)
    return doc


def _sensitivity_sentence(df, output, too_wide=0.1) -> str:
    """Which input dominates, in plain words -- said only as far as the intervals allow."""
    ranked = df.sort_values("ST", ascending=False)
    top = ranked.iloc[0]
    wide = float(max(df.S1_conf.max(), df.ST_conf.max()))
    if wide > too_wide:
        return (f"the 95 % intervals (up to +-{wide:.2f}) are too wide to rank the inputs of {output}: "
                f"increase --samples (base N {int(df.base_N.iloc[0])})")
    if len(ranked) > 1:
        second = ranked.iloc[1]
        if top.ST - top.ST_conf <= second.ST + second.ST_conf:
            return (f"{top.input} and {second.input} matter most for {output} and cannot be told apart at "
                    f"this sample size (total indices {top.ST:.3f} +- {top.ST_conf:.3f} and "
                    f"{second.ST:.3f} +- {second.ST_conf:.3f})")
    share = f"{top.ST:.0%}" if top.ST <= 1 else "all"
    return (f"{top.input} dominates {output}: it accounts for {share} of its variance with its "
            f"interactions (total index {top.ST:.3f} +- {top.ST_conf:.3f}) and "
            f"{top.S1:.0%} on its own (first-order {top.S1:.3f} +- {top.S1_conf:.3f}).")


def confirm_tail(study: Study, output: str, level: float, *, surrogate_model, samples: int, seed: int,
                 surrogate_probability: float | None = None) -> dict:
    """Confirm a surrogate's tail probability P(output > level) by importance sampling of the model itself.

    FORM on the surrogate (cheap) finds the design point; ``samples`` runs of the direct
    model, drawn from a unit normal centred there, estimate the probability with its
    coefficient of variation and 95 % interval. ``surrogate_probability`` (e.g. from a Monte
    Carlo run on the surrogate) is compared with that interval.
    """
    from reliability import form, importance_sampling
    direct = study.model(surrogate_model.candidates)
    f = form(lambda x: level - np.asarray(surrogate_model(x)[output]), study.joint)
    t0 = time.perf_counter()
    isr = importance_sampling(lambda x: level - np.asarray(direct(x)[output]), study.joint, samples, seed=seed,
                              center=f.design_point_u, block=samples)
    doc = {"output": output, "level": float(level), "form_beta_on_surrogate": f.beta,
           "form_probability_on_surrogate": f.probability, "is_probability": isr.probability,
           "is_cov": isr.cov, "is_ci": [isr.ci_low, isr.ci_high], "is_model_runs": isr.n_calls,
           "is_wall_time_s": time.perf_counter() - t0}
    if isr.probability == 0:
        doc["note"] = (f"no sample of the direct model went beyond {level:g} around the design point: "
                       "the check can neither confirm nor refute the surrogate here")
    if surrogate_probability is not None:
        doc["surrogate_probability"] = float(surrogate_probability)
        doc["surrogate_within_is_ci"] = (None if isr.probability == 0
                                         else bool(isr.ci_low <= surrogate_probability <= isr.ci_high))
        doc["ratio_surrogate_to_is"] = (float(surrogate_probability) / isr.probability
                                        if isr.probability > 0 else math.inf)
    return doc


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


def calibrate(study: Study, *, target=None, beta=None, samples=None, seed=None, workers=1,
              executor="local", scheduler=None, progress=None, out=None, output="energy_kJ", method=None) -> dict:
    """Design factor F with P(Y > F Y_nominal) = target, and the partial factor on velocity, of the
    output Y (default the governing E_B; also ``design_force_kN``, ``max_deflection_m`` at the
    dynamic level, ``runup_height_m``...: any continuous output of the study's model)."""
    p, _ = _target(target, beta, study)
    return calibrate_targets(study, [p], samples=samples, seed=seed, workers=workers, executor=executor,
                             scheduler=scheduler, progress=progress, out=out, output=output, method=method)[0]


def calibrate_targets(study: Study, targets, *, samples=None, seed=None, workers=1, executor="local",
                      scheduler=None, progress=None, out=None, output="energy_kJ", method=None) -> list[dict]:
    """:func:`calibrate` for several targets from one Monte Carlo run (its quantiles), or one subset
    simulation of the output (``method="subset"``); with ``out``, the table ``calibration`` and
    the figure ``design_factor.png``."""
    t0 = time.perf_counter()
    pbs = [_target(t, None) for t in targets]
    seed = _require_seed(study, seed)
    _preload_figures(out)
    model = study.job_model(seed=seed)
    _check_output(output, _nominal_outputs(study, model))
    m = _method(study, method)
    if m == "subset":
        curve = _subset_run(study, model, output, seed, p_min=min(p for p, _ in pbs), samples=samples,
                            workers=workers, executor=executor, progress=progress)
        return _calibration_subset(study, model, curve, pbs, seed, t0, output)
    if m == "is":
        return [_calibration_is(study, model, output, p, b, seed + k, t0, samples=samples, workers=workers,
                                executor=executor) for k, (p, b) in enumerate(pbs)]
    res = _run(study, model, samples, seed, {}, workers, executor, scheduler, progress, keep=[output])
    return _calibration(study, model, res, pbs, seed, t0, executor, workers, out, output)


def _calibration(study, model, res, pbs, seed, t0, executor, workers, out, output="energy_kJ"):
    """The design factors of targets ``pbs`` read off a Monte Carlo result of the study's
    model (the quantiles of ``output``: any run of that model and seed will do)."""
    quantiles = res.quantiles(output, [1 - p for p, _ in pbs])
    nominal = _nominal_outputs(study, study.model())[output]
    kv = study.velocity_factors([float(q) for q in quantiles["quantile"]], output=output)   # one search
    fidelity, nominal_inputs = _fidelity(study, model), study.nominal()
    docs = []
    for (p, b), q, k_u in zip(pbs, quantiles.itertuples(), kv):
        design = float(q.quantile)
        named = ({"nominal_energy_kJ": nominal, "design_energy_kJ": design,
                  "design_energy_ci_kJ": [float(q.ci_low), float(q.ci_high)]} if output == "energy_kJ" else {})
        doc = {"study": study.name, "target": p, "beta": b, "method": "sampling", "samples": res.samples,
               "seed": seed, **named, "output": output, "unit": _unit(output), "nominal_value": nominal,
               "design_value": design, "design_value_ci": [float(q.ci_low), float(q.ci_high)],
               "design_factor": design / nominal,
               "ci": [float(q.ci_low) / nominal, float(q.ci_high) / nominal],
               "ci_method": q.ci_method, "interpolation_error_kJ": float(q.interpolation_error),
               "velocity_factor": float(k_u),
               "nominal": dict(nominal_inputs), "fidelity": dict(fidelity)}
        if not math.isfinite(doc["ci"][1]):
            doc["ci_note"] = ("the upper end of the interval is open (null): the samples cannot see that far "
                              "into the tail; increase --samples")
        if res.samples * p < 10:
            doc["warning"] = (f"only {res.samples * p:.1f} samples expected beyond the design value: "
                              "increase --samples for a meaningful factor")
        note = undefined_note(res, [output], model.level)
        if note:
            doc["undefined"] = note
        doc["provenance"] = _provenance(t0, executor, workers)
        docs.append(doc)
    if out is not None:
        out = Path(out)
        write_tables(out, {"calibration": pd.DataFrame([
            {"target": d["target"], "beta": d["beta"],
             **({"nominal_energy_kJ": d["nominal_energy_kJ"], "design_energy_kJ": d["design_energy_kJ"]}
                if output == "energy_kJ" else {}),
             "output": output, "unit": d["unit"], "nominal_value": d["nominal_value"],
             "design_value": d["design_value"], "design_factor": d["design_factor"],
             "ci_low": d["ci"][0], "ci_high": d["ci"][1], "ci_method": d["ci_method"],
             "velocity_factor": d["velocity_factor"], "samples": d["samples"], "seed": d["seed"]} for d in docs])})
        _figure_calibrate(res, study, docs, nominal, out / "design_factor.png", output)
    return docs


def _calibration_subset(study, model, curve, pbs, seed, t0, output):
    """The design factors of targets ``pbs`` read off a subset simulation of ``output``."""
    nominal = _nominal_outputs(study, study.model())[output]
    qs = [curve.quantile(p) for p, _ in pbs]
    kv = study.velocity_factors([q["quantile"] for q in qs], output=output)
    fidelity, nominal_inputs = _fidelity(study, model), study.nominal()
    docs = []
    for (p, b), q, k_u in zip(pbs, qs, kv):
        design = float(q["quantile"])
        ci = [float(q["ci_low"]), float(q["ci_high"])]
        named = ({"nominal_energy_kJ": nominal, "design_energy_kJ": design, "design_energy_ci_kJ": ci}
                 if output == "energy_kJ" else {})
        e = curve.exceedance(design)
        doc = {"study": study.name, "target": p, "beta": b, "method": "subset", "samples": curve.n_calls,
               "samples_per_level": curve.n, "seed": seed, **named, "output": output, "unit": _unit(output),
               "nominal_value": nominal, "design_value": design, "design_value_ci": ci,
               "design_factor": design / nominal, "ci": [ci[0] / nominal, ci[1] / nominal],
               "ci_method": "subset simulation: the probability's 95 % interval inverted along the curve",
               "probability_cov": e["cov"], "interpolation_error_kJ": None, "velocity_factor": float(k_u),
               "nominal": dict(nominal_inputs), "fidelity": dict(fidelity)}
        if "note" in q:
            doc["warning"] = f"the target lies {q['note']}: increase subset_samples_per_level"
        doc["provenance"] = _provenance(t0, "local", 1)
        docs.append(doc)
    return docs


def _calibration_is(study, model, output, p, b, seed, t0, *, samples, workers, executor):
    """The design value at target ``p`` by importance sampling: the level y* where FORM's beta is the
    target's (inverse FORM, bisection in log y), importance sampling there, and the estimate mapped
    to the target along FORM's local slope s = d ln P / d ln y: y = y* (p / P_IS)^(1/s)."""
    from reliability import form
    nominal = _nominal_outputs(study, study.model())[output]
    runs = [0]

    def beta(y):
        f = form(lambda x: y - np.asarray(model(x)[output], dtype=float), study.joint)
        runs[0] += f.n_calls
        return f.beta
    lo, hi = nominal, nominal * 2.0
    for _ in range(60):
        if beta(hi) >= b:
            break
        lo, hi = hi, hi * 2.0
    for _ in range(40):
        mid = math.sqrt(lo * hi)
        if beta(mid) < b:
            lo = mid
        else:
            hi = mid
        if hi / lo - 1 < 1e-6:
            break
    y_star = math.sqrt(lo * hi)
    h = 0.01
    slope = (math.log(special.ndtr(-beta(y_star * (1 + h)))) - math.log(special.ndtr(-beta(y_star / (1 + h))))) / (
        2 * math.log1p(h))
    e = _is_estimate(study, model, output, y_star, seed, samples=samples, workers=workers, executor=executor)
    runs[0] += e["model_runs"]

    def along(prob):
        return y_star * (p / prob) ** (1.0 / slope) if prob > 0 and slope < 0 else math.nan
    design = along(e["probability"])
    ci = [along(e["ci_low"]), along(e["ci_high"])]
    named = ({"nominal_energy_kJ": nominal, "design_energy_kJ": design, "design_energy_ci_kJ": ci}
             if output == "energy_kJ" else {})
    doc = {"study": study.name, "target": p, "beta": b, "method": "is", "samples": runs[0], "seed": seed, **named,
           "output": output, "unit": _unit(output), "nominal_value": nominal, "design_value": design,
           "design_value_ci": ci, "design_factor": design / nominal, "ci": [c / nominal for c in ci],
           "ci_method": "importance sampling at the inverse-FORM level, mapped to the target along FORM's slope",
           "probability_cov": e["cov"], "interpolation_error_kJ": None, "inverse_form_level": y_star,
           "is_probability_there": e["probability"], "trusted": e["trusted"],
           "velocity_factor": float(study.velocity_factors([design], output=output)[0]) if math.isfinite(design)
           else math.nan, "nominal": dict(study.nominal()), "fidelity": dict(_fidelity(study, model))}
    if not e["trusted"]:
        doc["warning"] = f"importance sampling cannot be trusted here ({e['warning']}): use --method subset"
    doc["provenance"] = _provenance(t0, "local", 1)
    return doc


#: How the calibrated outputs are named in figures.
_SYMBOL = {"energy_kJ": "E_B", "design_force_kN": "design force", "max_deflection_m": "deflection",
           "peak_force_kN": "peak force", "barrier_work_kJ": "barrier work", "runup_height_m": "run-up height",
           "energy_height_m": "energy height"}


def _figure_calibrate(res, study, docs, nominal, path, output="energy_kJ"):
    """P(Y > F Y_nominal) against F, with each target and the factor read off it."""
    plt = _plt()
    y, unit = _SYMBOL.get(output, output), _unit(output)
    fig, ax = plt.subplots(figsize=(6.5, 4.2), constrained_layout=True)
    c = res.curve(output, points=400)
    f = c.level / nominal
    ax.loglog(f, c.probability, color="C0", label=f"P({y} > F x nominal {y})")
    ax.fill_between(f, np.maximum(c.ci_low, 1e-12), c.ci_high, color="C0", alpha=0.25, label="95 % pointwise (Wilson)")
    for d in docs:
        ax.axhline(d["target"], color="0.6", lw=0.6)
        ax.errorbar([d["design_factor"]], [d["target"]], xerr=[[d["design_factor"] - d["ci"][0]],
                    [d["ci"][1] - d["design_factor"]]], fmt="o", color="C3", ms=4, capsize=3)
        ax.annotate(f" F = {d['design_factor']:.2f} at P = {d['target']:g}", (d["design_factor"], d["target"]),
                    fontsize=7, va="bottom")
    ax.axvline(1.0, color="k", lw=0.8, ls=":", label=f"nominal {y} = {nominal:,.3g} {unit}")
    if len(c):
        ax.set_xlim(max(float(f.min()), 1e-2), float(f.max()) * 1.5)
    ax.set_ylim(max(1.0 / res.samples, 1e-7), 1.0)
    _plain_log_ticks(ax)
    ax.set_xlabel(f"design factor F on the nominal {y} [-]")
    ax.set_ylabel(f"P({y} > F x nominal)")
    ax.legend(fontsize=7, loc="lower left")
    ax.set_title(f"{study.name or 'study'}: design factors ({res.samples:,} samples, seed {res.plan.seed})", fontsize=9)
    _save_figure(fig, path)
    plt.close(fig)


def select(study: Study, *, target=None, beta=None, catalogue=None, samples=None, seed=None, workers=1,
           executor="local", scheduler=None, progress=None, open_rating_kJ=None, rating="mel", out=None,
           method=None) -> dict:
    """The smallest-rated barrier whose failure probability (energy or overtopping) is <= target.

    ``rating="mel"`` compares the impact energy with each product's maximum energy level;
    ``"sel"`` with its service energy level, for a catalogue that declares one (``sel_kJ``).
    """
    p, _ = _target(target, beta, study)
    return select_targets(study, [p], catalogue=catalogue, samples=samples, seed=seed, workers=workers,
                          executor=executor, scheduler=scheduler, progress=progress,
                          open_rating_kJ=open_rating_kJ, rating=rating, out=out, method=method)[0]


def _rated(barriers, rating, open_rating_kJ, study):
    """The candidates with the rating compared (MEL or SEL) as ``energy_rating_kJ``, and the
    names of those left out for want of one."""
    from .io import Barrier
    if rating not in ("mel", "sel"):
        raise SceneError("--rating", "must be mel or sel", rating)
    if rating == "sel":
        if not any(c.sel_kJ for c in barriers):
            raise SceneError("--rating", "sel needs a catalogue with an sel_kJ column (the shipped ETAG 027 "
                             "table carries MEL only: its SEL row could not be checked against the document)")
        from .fidelity import Level
        level = Level.of(study.scene)
        if level.name == "dynamic" and level.curve is not None and level.curve.kind != "table":
            raise SceneError("--rating", "sel is not modelled at the dynamic level, where each candidate is "
                             "judged by its own curve's capacity (built from its MEL)")
    height = study.scene.barrier_height   # a product without a height gets the scene's
    usable, skipped = [], []
    for c in barriers:
        value = c.sel_kJ if rating == "sel" else c.energy_rating_kJ
        if value is None:
            if open_rating_kJ is None or (rating == "sel" and c.energy_rating_kJ is not None):
                skipped.append(c.name)   # an open-ended class is used only with a value the user gives
                continue
            value = float(open_rating_kJ)
        usable.append(Barrier(c.name, value, c.height_m if c.height_m is not None else height, c.source, c.sel_kJ,
                              c.force_capacity_kN))
    if not usable:
        raise SceneError("--catalogue", f"no barrier with an energy rating ({rating.upper()})")
    return usable, skipped


def select_targets(study: Study, targets, *, catalogue=None, samples=None, seed=None, workers=1,
                   executor="local", scheduler=None, progress=None, open_rating_kJ=None,
                   rating="mel", out=None, method=None) -> list[dict]:
    """:func:`select` for several targets from one Monte Carlo run of every candidate; with
    ``out``, the tables ``candidates`` and ``selection`` and the figure ``selection.png``."""
    from .io import read_catalogue
    t0 = time.perf_counter()
    pbs = [_target(t, None) for t in targets]
    seed = _require_seed(study, seed)
    _preload_figures(out)
    barriers = read_catalogue(catalogue) if catalogue else load_catalogue()
    usable, skipped = _rated(barriers, rating, open_rating_kJ, study)
    usable.sort(key=lambda c: (c.energy_rating_kJ, c.height_m or 0))
    model = study.job_model(usable, seed=seed)
    levels = {model.failure_output(i): [0.5] for i in range(len(usable))}
    levels["energy_kJ"] = [c.energy_rating_kJ for c in usable]
    probe = model({k: np.asarray([v], dtype=float) for k, v in study.nominal().items() if k in study.joint.uncertain})
    forced = [i for i in range(len(usable)) if model.force_output(i) in probe]
    levels.update({model.force_output(i): [0.5] for i in forced})
    m = _method(study, method)
    if m in ("subset", "is"):
        rows, runs = (_select_rows_subset if m == "subset" else _select_rows_is)(
            study, model, usable, forced, pbs, seed, samples, workers, executor, progress)
        note = None
        res = None
    else:
        res = _run(study, model, samples, seed, levels, workers, executor, scheduler, progress)
        rows = _select_rows(model, usable, forced, res)
        runs = res.samples
        note = undefined_note(res, [model.failure_output(i) for i in range(len(usable))], model.level)
    fidelity = _fidelity(study, model)
    checked = [r["overtopping_checked"] for r in rows]
    event = ("energy exceeded or overtopped" if all(checked) else
             "energy exceeded; overtopping not checked" if not any(checked) else
             "energy exceeded, or overtopped where the candidate has a height")
    if forced:   # the design force against the product's own force capacity (issue 16)
        event += (", or design force above the force capacity" if len(forced) == len(usable) else
                  ", or design force above the force capacity where the catalogue gives one")
    judged_on = f"one-sided 95 % upper bound of P({event})" + (
        "" if any(checked) else ": no barrier height (give [barrier] height or a catalogue height_m)")
    docs = _select_docs(study, rows, pbs, seed, runs, judged_on, event, rating, skipped, fidelity, note, t0,
                        executor, workers, out, method=m)
    basis = _curve_basis(study, model, usable)
    if basis:
        for d in docs:
            d["curve_basis"] = basis
    return docs


def _curve_basis(study, model, usable) -> dict | None:
    """At the dynamic level: which curve the candidates were judged on, and -- for the parametric
    curves built from each candidate's MEL -- how far the curve's assumed elastic fraction (0.1)
    moves each candidate's deflection at the nominal inputs (0.05 and 0.2 beside it; issue 16)."""
    if model.level.name != "dynamic":
        return None
    if model.parametric is None:
        return {"curve": "the scene's table curve: the scene's barrier only; candidates are judged by E_B "
                         "against their rating, as at the closed forms"}
    from .fidelity import evaluate_level
    from .physics.interaction import BarrierCurve
    kind, dmax = model.parametric
    x = model.inputs({k: np.asarray([v], dtype=float) for k, v in study.nominal().items()
                      if k in study.joint.uncertain})
    dyn = tuple(m for m in model.mechanisms if model.level.dynamic(m))
    rows = []
    for c in usable:
        d = {}
        for ef in (0.05, 0.1, 0.2):
            curve = BarrierCurve.from_rating(kind, c.energy_rating_kJ, dmax, elastic_fraction=ef)
            ex = evaluate_level(x, dyn, model.level, curve=curve, only_dynamic=True)[1]
            d[f"{ef:g}"] = max(float(np.asarray(ex[m]["max_deflection_m"]).reshape(-1)[0]) for m in dyn)
        rows.append({"name": c.name, "nominal_max_deflection_m": d})
    return {"curve": f"parametric '{kind}' curves built from each candidate's MEL (elastic fraction 0.1, "
                     f"capacity {dmax:g} m), not a product's own force-deflection curve",
            "capacity_m": dmax, "by_elastic_fraction": rows}


def _select_rows(model, usable, forced, res):
    """One row per candidate from a Monte Carlo run of the failure indicators."""
    rows = []
    energy_ex = res.exceedance("energy_kJ").set_index("level")
    for i, c in enumerate(usable):
        ex = res.exceedance(model.failure_output(i)).iloc[0]
        e = energy_ex.loc[c.energy_rating_kJ]
        e = e.iloc[0] if isinstance(e, pd.DataFrame) else e
        f = res.exceedance(model.force_output(i)).iloc[0] if i in forced else None
        rows.append({"name": c.name, "energy_rating_kJ": c.energy_rating_kJ, "height_m": c.height_m,
                     "probability": float(ex.probability), "ci_low": float(ex.ci_low),
                     "ci_high": float(ex.ci_high), "upper_bound_95": float(ex.upper_bound),
                     "energy_exceedance": float(e.probability),
                     "overtopping_checked": c.height_m is not None,
                     "force_capacity_kN": c.force_capacity_kN,
                     "force_exceedance": None if f is None else float(f.probability),
                     "force_checked": f is not None, "undefined": int(ex.undefined)})
    return rows


def _select_rows_subset(study, model, usable, forced, pbs, seed, samples, workers, executor, progress):
    """One row per candidate from a subset simulation of its margin (> 0 where it fails), and one
    of the governing E_B for the energy exceedance at every rating."""
    p_min = 0.1 * min(p for p, _ in pbs)
    kw = dict(samples=samples, workers=workers, executor=executor, progress=progress)
    energy = _subset_run(study, model, "energy_kJ", seed, p_min=p_min, **kw)
    rows, runs = [], energy.n_calls
    for i, c in enumerate(usable):
        curve = _subset_run(study, model, model.margin_output(i), seed + 1 + i, p_min=p_min, level=0.0, **kw)
        runs += curve.n_calls
        e = curve.exceedance(0.0)
        rows.append({"name": c.name, "energy_rating_kJ": c.energy_rating_kJ, "height_m": c.height_m,
                     "probability": e["probability"], "ci_low": e["ci_low"], "ci_high": e["ci_high"],
                     "upper_bound_95": e["upper_bound"], "cov": e["cov"], "model_runs": curve.n_calls,
                     "energy_exceedance": energy.exceedance(c.energy_rating_kJ)["probability"],
                     "overtopping_checked": c.height_m is not None,
                     "force_capacity_kN": c.force_capacity_kN, "force_exceedance": None,
                     "force_checked": i in forced, "undefined": 0})
    return rows, runs


def _select_rows_is(study, model, usable, forced, pbs, seed, samples, workers, executor, progress):
    """One row per candidate from importance sampling of its margin at its design point; a
    candidate whose estimate cannot be trusted (several design points, a pilot that disagrees)
    never qualifies."""
    rows, runs = [], 0
    for i, c in enumerate(usable):
        e = _is_estimate(study, model, model.margin_output(i), 0.0, seed + 1 + i, samples=samples, workers=workers,
                         executor=executor)
        runs += e["model_runs"]
        rows.append({"name": c.name, "energy_rating_kJ": c.energy_rating_kJ, "height_m": c.height_m,
                     "probability": e["probability"], "ci_low": e["ci_low"], "ci_high": e["ci_high"],
                     "upper_bound_95": e["upper_bound"], "cov": e["cov"], "model_runs": e["model_runs"],
                     "trusted": e["trusted"], "warning": e["warning"], "energy_exceedance": None,
                     "overtopping_checked": c.height_m is not None, "force_capacity_kN": c.force_capacity_kN,
                     "force_exceedance": None, "force_checked": i in forced, "undefined": 0})
    return rows, runs


def _select_docs(study, rows, pbs, seed, runs, judged_on, event, rating, skipped, fidelity, note, t0,
                 executor, workers, out, method="sampling"):
    """The selection of each target from the candidates' rows (the smallest that qualifies)."""
    docs = []
    for p, b in pbs:
        judged = [dict(r, qualifies=bool(r["upper_bound_95"] <= p and r.get("trusted", True) is not False))
                  for r in rows]
        chosen = next((r for r in judged if r["qualifies"]), None)
        doc = {"study": study.name, "target": p, "beta": b, "samples": runs, "seed": seed, "method": method,
               "selected": None if chosen is None else {k: chosen[k] for k in ("name", "energy_rating_kJ", "height_m", "probability", "upper_bound_95")},
               "candidates": judged, "judged_on": judged_on, "failure_event": event,
               "rating": rating.upper(), "skipped": skipped,
               **({"undefined": note} if note else {}),
               "overtopping_height": study.settings.overtopping_height,
               "fidelity": dict(fidelity), "caveat": RATING_CAVEAT}
        if chosen is None:
            doc["message"] = (f"no barrier in the catalogue reaches P <= {p:g}: the largest, "
                              f"{judged[-1]['name']}, has P = {judged[-1]['probability']:.3g} "
                              f"(upper bound {judged[-1]['upper_bound_95']:.3g})")
        doc["provenance"] = _provenance(t0, executor, workers)
        docs.append(doc)
    if out is not None:
        out = Path(out)
        write_tables(out, {"candidates": pd.DataFrame(rows).assign(rating=rating.upper()),
                            "selection": pd.DataFrame([{"target": d["target"], "beta": d["beta"],
                                                        "selected": d["selected"]["name"] if d["selected"] else None,
                                                        "rating": rating.upper()} for d in docs])})
        _figure_select(rows, docs, rating, runs, study, out / "selection.png")
    return docs


def _figure_select(rows, docs, rating, samples, study, path):
    """Each candidate's failure probability with its interval and upper bound, against the targets."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.2), constrained_layout=True)
    x = np.arange(len(rows))
    p = np.array([r["probability"] for r in rows])
    floor = 0.5 / samples                                  # where P = 0 is drawn on a log axis
    lo = np.array([max(r["ci_low"], floor) for r in rows])
    hi = np.array([max(r["ci_high"], floor) for r in rows])
    shown = np.maximum(p, floor)
    ax.errorbar(x, shown, yerr=[shown - lo, hi - shown], fmt="o", color="C0", capsize=3,
                label=f"P({docs[0]['failure_event']}), 95 % interval")
    ax.scatter(x, [max(r["upper_bound_95"], floor) for r in rows], marker="v", color="C3", zorder=3,
               label="one-sided 95 % upper bound (judged on)")
    for d in docs:
        ax.axhline(d["target"], color="0.5", lw=0.8, ls="--")
        label = d["selected"]["name"] if d["selected"] else "none qualifies"
        ax.annotate(f"target {d['target']:g}: {label}", (len(rows) - 1, d["target"]), fontsize=7,
                    ha="right", va="bottom")
    ax.set_yscale("log")
    span = max(float(hi.max()), max(d["target"] for d in docs)) / min(float(lo.min()), min(d["target"] for d in docs))
    _plain_log_ticks(ax, x=False, minor_y=span < 100)
    ax.set_xticks(x, [f"{r['name']}\n{r['energy_rating_kJ']:,.0f} kJ" + (f", {r['height_m']:g} m" if r["height_m"] else "")
                      for r in rows], rotation=30, ha="right", fontsize=7)
    ax.set_ylabel("failure probability")
    ax.set_title(f"{study.name or 'study'}: candidates against their {rating.upper()} ({samples:,} samples)", fontsize=9)
    ax.legend(fontsize=7, loc="lower left")
    fig.suptitle(RATING_CAVEAT, fontsize=6, color="0.3")
    _save_figure(fig, path)
    plt.close(fig)


def report(study: Study, out, *, samples=None, seed=None, workers=1, executor="local", scheduler=None,
           progress=None, catalogue=None, rating="mel") -> Path:
    """One self-contained HTML report (figures embedded) of simulate, sensitivity, calibrate
    and select (against ``rating``, MEL or SEL), with the inputs, seed, sample counts,
    accuracy and software version."""
    import base64
    import html
    import json as _json

    seed = _require_seed(study, seed)
    if catalogue:   # read first: a bad catalogue must stop the report before any job writes
        from .io import read_catalogue
        read_catalogue(catalogue)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    kw = dict(samples=samples, seed=seed, workers=workers, executor=executor, scheduler=scheduler)
    t0 = time.perf_counter()
    sim, res, model = _simulate(study, out=out, progress=progress, catalogue=catalogue, **kw)
    # --samples is the budget of every part, the Sobol indices' included (issue 14, item 8)
    sens = sensitivity(study, seed=seed, samples=samples, out=out, workers=workers, executor=executor,
                       scheduler=scheduler, progress=progress)
    targets = list(study.settings.target_probabilities or [1e-2, 1e-3])
    # the design factors are quantiles of the run simulate just made: read them off it
    cal = _calibration(study, model, res, [_target(t, None) for t in targets], seed, t0, executor, workers, out)
    sel = select_targets(study, targets, catalogue=catalogue, progress=progress, rating=rating, out=out, **kw)

    def img(name):
        data = base64.b64encode((out / name).read_bytes()).decode()
        return f'<img alt="{name}" src="data:image/png;base64,{data}" style="max-width:100%">'

    def table(df):
        return df.to_html(index=False, float_format=lambda v: f"{v:.4g}", border=0, classes="t", na_rep="-")

    e = sim["outputs"]["energy_kJ"]
    ex = pd.DataFrame(e["exceedance"])[["level", "probability", "ci_low", "ci_high", "upper_bound", "beta", "ci_method"]]
    q = pd.DataFrame({"p": list(e["quantiles"]), "E_B [kJ]": list(e["quantiles"].values()),
                      "ci_low": [v[0] for v in e["quantile_ci"].values()],
                      "ci_high": [v[1] for v in e["quantile_ci"].values()],
                      "interpolation error": list(e["quantile_interpolation_error"].values())})
    calt = pd.DataFrame([{"target P": c["target"], "beta": c["beta"], "nominal [kJ]": c["nominal_energy_kJ"],
                          "design [kJ]": c["design_energy_kJ"], "F": c["design_factor"], "F ci low": c["ci"][0],
                          "F ci high": c["ci"][1], "velocity factor": c["velocity_factor"]} for c in cal])
    selt = pd.DataFrame([{"target P": s["target"], "selected": s["selected"]["name"] if s["selected"] else "none",
                          f"{rating.upper()} [kJ]": s["selected"]["energy_rating_kJ"] if s["selected"] else float("nan"),
                          "P(fail)": s["selected"]["probability"] if s["selected"] else float("nan"),
                          "upper bound 95 %": s["selected"]["upper_bound_95"] if s["selected"] else float("nan")}
                         for s in sel])
    inputs = pd.DataFrame([{"input": k, **{kk: (str(vv) if isinstance(vv, list) else vv) for kk, vv in v.items()}}
                           for k, v in study.joint.describe().items()])
    sobol = pd.DataFrame(sens["indices"]) if sens["indices"] else pd.DataFrame({"note": [sens["summary"]]})
    title = html.escape(study.name or "flexbarrier study")
    body = f"""<!doctype html><html><head><meta charset="utf-8"><title>{title}</title>
<style>body{{font-family:sans-serif;max-width:60em;margin:2em auto;line-height:1.4}}
table.t{{border-collapse:collapse;font-size:0.85em}} table.t td,table.t th{{padding:2px 8px;border-bottom:1px solid #ddd;text-align:right}}
.caveat{{background:#fff4e0;padding:0.5em 1em;border-left:4px solid #e0a030}}</style></head><body>
<h1>{title}</h1>
<p>flexbarrier {__version__} &middot; method: GEO Report No. 309 (Sun &amp; Law, 2015) &middot; seed {seed} &middot;
{sim['samples']:,} samples ({sim['sampler']}) for the curves, {sens.get('n_calls', 0):,} model runs for the Sobol indices,
{cal[0]['samples']:,} per design factor and selection.</p>
<p class="caveat">{html.escape(RATING_CAVEAT)}</p>
<h2>Inputs</h2><p>Mechanisms: {', '.join(study.scene.mechanisms)}; {study.scene.held} held fixed.</p>
{table(inputs)}
<pre>{html.escape(_json.dumps(study.scene.echo(), indent=1, default=str))}</pre>
<h2>Impact energy: exceedance</h2>{img('exceedance.png')}
<p>Nominal E_B = {sim['nominal_energy_kJ']:,.1f} kJ; mean {e['mean']:,.1f} kJ (standard error {e['mean_se']:.3g}).</p>
{table(ex)}<h3>Quantiles</h3>{table(q)}
<h2>Sensitivity</h2>{img('sobol_energy_kJ.png') if sens['indices'] else ''}<p>{html.escape(sens['summary'])}</p>{table(sobol)}
<h2>Design factors</h2>{img('design_factor.png')}{table(calt)}
<h2>Barrier selection</h2><p>Judged on the {html.escape(sel[0]['judged_on'])}, the energy
compared with each barrier's {'service' if rating == 'sel' else 'maximum'} energy level ({rating.upper()}).</p>
{img('selection.png')}{table(selt)}
{''.join(f'<p>{html.escape(s["message"])}</p>' for s in sel if s.get('message'))}
<h2>Accuracy</h2><p>Exceedance: Clopper-Pearson 95 % intervals per level (the curve's simultaneous DKW band is drawn);
quantiles: distribution-free 95 % intervals plus one histogram bin of interpolation; Sobol indices: {html.escape(sens.get('ci_method', '-'))}.</p>
</body></html>"""
    path = out / "report.html"
    tmp = out / ".report.html.part"
    tmp.write_text(body, encoding="utf-8")
    os.replace(tmp, path)
    return path


def _site_study(base: dict, row: dict, index: int):
    """The study of one site: the base study's tables with the row's scene inputs in them.

    A row value for an input the study marks uncertain moves that distribution so that its
    mean is the site's value with the same coefficient of variation (mean/std families only).
    """
    from .scene import SCENE_KEYS
    from .study import Study
    where = {canon: (table, key) for table, keys in SCENE_KEYS.items() for key, canon in keys.items()}
    data = {k: (dict(v) if isinstance(v, dict) else v) for k, v in base.items()}
    data["uncertain"] = {k: dict(v) for k, v in (base.get("uncertain") or {}).items()}
    name = str(row.get("site", f"row {index}"))
    for col, value in row.items():
        if col == "site" or value in ("", None):
            continue
        if col not in where:
            raise SceneError(f"sites: column {col!r}", "is not a scene input", hint="e.g. volume, velocity, depth")
        try:
            value = float(value)
        except ValueError:
            raise SceneError(f"sites: {col}, {name}", "must be a number", value) from None
        table, key = where[col]
        data.setdefault(table, {})[key] = value
        spec = data["uncertain"].get(col)
        if spec is not None:
            if "mean" not in spec or "std" not in spec or spec.get("distribution") == "truncated-normal":
                raise SceneError(f"sites: {col}, {name}", "a site value can move only a mean/std distribution "
                                 "(normal, lognormal, gumbel) of the shared uncertainty spec")
            cov = spec["std"] / spec["mean"]
            spec["mean"], spec["std"] = value, abs(value * cov)
    data["name"] = name
    return name, Study.from_dict(data)


def _site_row(name, study, samples, seed):
    doc = simulate(study, samples=samples, seed=seed)
    e = doc["outputs"]["energy_kJ"]
    row = {"site": name, "nominal_energy_kJ": doc["nominal_energy_kJ"], "mean_energy_kJ": e["mean"],
           "mean_se_kJ": e["mean_se"], "std_energy_kJ": e["std"]}
    row.update({f"q{p}_kJ": v for p, v in e["quantiles"].items()})
    for r in e["exceedance"]:
        row[f"P(E>{r['level']:g}kJ)"] = r["probability"]
        row[f"P(E>{r['level']:g}kJ)_upper"] = r["ci_high"] if r["probability"] else r["upper_bound"]
    row["energy_height_q0.95_m"] = doc["outputs"]["energy_height_m"]["quantiles"]["0.95"]
    row["samples"] = doc["samples"]
    row["seed"] = seed
    return row


def batch(study_file, sites_csv, *, samples=None, seed=None, workers=1, executor="local", scheduler=None,
          out=None, progress=None) -> pd.DataFrame:
    """One results row per site of a CSV (columns named as scene inputs, optional ``site``),
    all sharing the study's uncertainty spec. Sites fan out over processes or Dask, with a
    progress bar over the sites (default: when stderr is a terminal)."""
    from .io import read_csv_rows, read_toml
    base = read_toml(study_file)
    rows = read_csv_rows(sites_csv, "has no sites")
    studies = [_site_study(base, r, i + 1) for i, r in enumerate(rows)]   # validate every site first
    seed = _require_seed(studies[0][1], seed)
    args = [(name, st, samples, seed) for name, st in studies]
    with closing(ordered_map(_site_row, args, workers=workers, executor=executor, scheduler=scheduler)) as runs:
        result = list(with_progress(runs, total=len(args), unit="site", desc="Sites", show=progress))
    table = pd.DataFrame(result)
    if out is not None:
        write_tables(Path(out), {"site_results": table})
    return table
