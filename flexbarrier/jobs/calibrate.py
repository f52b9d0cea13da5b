"""``calibrate``: design factors on the nominal value of an output, and the partial factor on velocity."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
from scipy import special

from reliability.writers import write_tables

from ..documents import CalibrateDocument
from ..study import Study
from .engine import _provenance, _require_seed, _run, release, stopped_record
from .options import RunOptions
from .plots import _figure_calibrate, _preload_figures
from .rare_routes import _is_estimate, _method, _subset_run
from .records import _check_output, _fidelity, _nominal_outputs, _target, _unit, add_warnings, undefined_note


def calibrate(study: Study, *, target=None, beta=None, output="energy_kJ", method=None,
              options: RunOptions | None = None, **settings) -> CalibrateDocument:
    """Design factor F with P(Y > F Y_nominal) = target, and the partial factor on velocity, of the
    output Y (default the governing E_B; also ``design_force_kN``, ``max_deflection_m`` at the
    dynamic level, ``runup_height_m``...: any continuous output of the study's model). How it
    runs: ``options`` (:class:`~flexbarrier.jobs.RunOptions`), or its fields as keywords."""
    p, _ = _target(target, beta, study)
    return calibrate_targets(study, [p], output=output, method=method, options=RunOptions.of(options, settings))[0]


def calibrate_targets(study: Study, targets, *, output="energy_kJ", method=None, options: RunOptions | None = None,
                      **settings) -> list[CalibrateDocument]:
    """:func:`calibrate` for several targets from one Monte Carlo run (its quantiles), or one subset
    simulation of the output (``method="subset"``); with ``out``, the table ``calibration`` and
    the figure ``design_factor.png``."""
    opts = RunOptions.of(options, settings)
    t0 = time.perf_counter()
    pbs = [_target(t, None) for t in targets]
    seed = _require_seed(study, opts.seed)
    opts = opts.with_(seed=seed)
    _preload_figures(opts.out)
    model = study.job_model(seed=seed)
    _check_output(output, _nominal_outputs(study, model))
    if output == "energy_diagnosed_kJ":     # issue 26: the blend is an energy no event has
        import warnings

        from ..errors import Notice
        warnings.warn(Notice("calibrate --output energy_diagnosed_kJ is deprecated: the blend p E_pile-up + "
                             "(1 - p) E_run-up is an energy no event has; --output energy_mixture_kJ factors the "
                             "mixture (each event pile-up with probability p, else run-up)"), stacklevel=2)
    m = _method(study, method)
    if m == "subset":
        curve = _subset_run(study, model, output, seed, p_min=min(p for p, _ in pbs), opts=opts)
        return _calibration_subset(study, model, curve, pbs, seed, t0, output)
    if m == "is":
        return [_calibration_is(study, model, output, (p, b), seed + k, t0, opts=opts)
                for k, (p, b) in enumerate(pbs)]
    res = _run(study, model, {}, opts, keep=[output])
    docs = _calibration(study, model, res, pbs, t0, opts, output)
    release(opts)      # the checkpoint outlives the writes of the table and the figure
    return docs


def _calibration(study, model, res, pbs, t0, opts, output="energy_kJ"):
    """The design factors of targets ``pbs`` read off a Monte Carlo result of the study's
    model (the quantiles of ``output``: any run of that model and seed will do)."""
    import pandas as pd  # on use: a job that writes no table does not import it (issue 12)
    seed, out = opts.seed, opts.out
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
        if stopped_record(res):
            doc["stopped"] = stopped_record(res)
        doc["provenance"] = _provenance(t0, opts.executor, opts.workers)
        docs.append(CalibrateDocument(**add_warnings(doc, study, first_as_warning=True)))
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
        docs.append(CalibrateDocument(**add_warnings(doc, study, first_as_warning=True)))
    return docs


def _calibration_is(study, model, output, target, seed, t0, *, opts):
    """The design value at target ``p`` by importance sampling: the level y* where FORM's beta is the
    target's (inverse FORM, bisection in log y), importance sampling there, and the estimate mapped
    to the target along FORM's local slope s = d ln P / d ln y: y = y* (p / P_IS)^(1/s)."""
    from reliability import form
    p, b = target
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
    e = _is_estimate(study, model, output, y_star, seed, opts=opts)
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
    return CalibrateDocument(**add_warnings(doc, study, first_as_warning=True))
