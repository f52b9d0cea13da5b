"""``simulate``: exceedance curves of E_B, the heights and the design force, with intervals."""

from __future__ import annotations

import time
from pathlib import Path

from reliability.writers import write_tables

from ..documents import SimulateDocument
from ..errors import SceneError
from ..io import load_catalogue
from ..model.outputs import OUTPUTS
from ..model.outputs import levels as output_levels
from ..study import Study
from .engine import _provenance, _require_seed, _run, release, stopped_record
from .options import RunOptions
from .plots import _figure_simulate, _figure_subset, _preload_figures
from .rare_routes import _method, _subset_record, _subset_run
from .records import (
    CREATED,
    QUANTILES,
    RATING_CAVEAT,
    _fidelity,
    _nominal_outputs,
    _output_record,
    add_warnings,
    created_count,
    undefined_note,
)


def simulate(study: Study, *, catalogue=None, method=None, options: RunOptions | None = None,
             **settings) -> SimulateDocument:
    """Exceedance curves of the governing E_B, the heights and the design force, with confidence
    bands; with a ``catalogue`` CSV, at its ratings (and its ``force_capacity_kN`` where given).
    ``method="subset"`` (or [analysis] method): subset simulation of each output's upper tail down
    to 10^-6 (or the smallest target probability), ``samples`` per level. How it runs:
    ``options`` (:class:`~flexbarrier.jobs.RunOptions`), or its fields as keywords."""
    opts = RunOptions.of(options, settings)
    m = _method(study, method)
    if m == "is":
        raise SceneError("method", "importance sampling gives one probability per level, each needing its "
                         "own design point: for curves use subset (calibrate and select take is)", "is")
    if m == "subset":
        return _simulate_subset(study, opts, catalogue=catalogue)
    doc = _simulate(study, opts, catalogue=catalogue)[0]
    release(opts)
    return doc


def _levels(study, catalogue):
    """The products (with an energy rating), those with a force capacity, and the levels of the
    energy, force and height curves: [analysis] where given, else the catalogue's, else defaults."""
    from ..io import read_catalogue
    products = [b for b in (read_catalogue(catalogue) if catalogue else load_catalogue()) if b.energy_rating_kJ]
    capacities = [b for b in products if b.force_capacity_kN]
    e_levels = list(study.settings.energy_levels_kJ or sorted({b.energy_rating_kJ for b in products}))
    f_levels = list(study.settings.force_levels_kN or sorted({b.force_capacity_kN for b in capacities})
                    or FORCE_LEVELS_KN)
    hb = study.scene.barrier_height
    return products, capacities, e_levels, f_levels, [hb] if hb else [2.0, 3.0, 4.0, 5.0, 6.0, 8.0]


def _at_targets(study, outputs, quantile) -> list:
    """The design value of the governing E_B (and of the design force, where the model gives one)
    at each of the study's target probabilities, with its 95 % interval: the answer most users run
    ``simulate`` for (issue 29). ``quantile(name, p)`` is the run's P(Y > y) = p inverted."""
    from ..model.outputs import GOVERNING, OUTPUTS
    rows = []
    for p in study.settings.target_probabilities or []:
        for name in (GOVERNING, "design_force_kN"):
            if name in outputs:
                q = quantile(name, float(p))
                rows.append({"target": float(p), "output": name, "unit": OUTPUTS[name].unit,
                             "value": float(q["quantile"]), "ci_low": float(q["ci_low"]),
                             "ci_high": float(q["ci_high"])})
    return rows


def _level_sources(study, model, e_levels, f_levels, h_levels) -> dict:
    """What the registry's study-dependent levels are read from (model.outputs.levels)."""
    return {"ratings": e_levels, "heights": h_levels, "forces": f_levels,
            "capacity": [model.level.curve.capacity] if model.level.name == "dynamic" else [],
            "flow_width_limit": [study.settings.max_flow_width_m]}


#: The outputs whose tail ``simulate --method subset`` runs (one subset simulation each).
SUBSET_OUTPUTS = ("energy_kJ", "energy_height_m", "runup_height_m", "design_force_kN", "max_deflection_m")


def _simulate_subset(study, opts, *, catalogue):
    import pandas as pd  # on use: a job that writes no table does not import it (issue 12)
    t0 = time.perf_counter()
    seed = _require_seed(study, opts.seed)
    out = opts.out
    products, capacities, e_levels, f_levels, h_levels = _levels(study, catalogue)
    _preload_figures(out)
    model = study.job_model(seed=seed)
    probe = _nominal_outputs(study, model)
    levels = output_levels(probe, _level_sources(study, model, e_levels, f_levels, h_levels))
    # a subset run a tail: the energies' and heights' curves, the design force's and the deflection's
    outputs = [k for k in SUBSET_OUTPUTS if k in probe]
    p_min = min([1e-6] + list(study.settings.target_probabilities or []))
    curves, records = {}, {}
    for k, name in enumerate(outputs + [f"energy_kJ:{m}" for m in study.scene.mechanisms]):
        curves[name] = _subset_run(study, model, name, seed + k, p_min=p_min, opts=opts)
        records[name] = _subset_record(curves[name], levels.get(name.split(":")[0], e_levels))
    doc = {"study": study.name, "method": "subset", "samples": sum(r["model_runs"] for r in records.values()),
           "samples_per_level": curves["energy_kJ"].n, "seed": seed, "sampler": "subset simulation",
           "held": study.scene.held, "fidelity": _fidelity(study, model),
           "outputs": {n: records[n] for n in outputs},
           "mechanisms": {m: records[f"energy_kJ:{m}"] for m in study.scene.mechanisms},
           "nominal_energy_kJ": study.nominal_energy_kJ(), "caveat": RATING_CAVEAT, "inputs": study.echo(),
           "seeds": "output k of outputs + mechanisms runs on seed + k"}
    targets = _at_targets(study, outputs, lambda name, p: curves[name].quantile(p))
    if targets:
        doc["at_targets"] = targets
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
    return SimulateDocument(**add_warnings(doc, study))


#: Levels of P(design force > level) when neither [analysis] force_levels_kN nor a catalogue's
#: force_capacity_kN gives any [kN]: a 1-2-5 grid over the forces of the report's examples.
FORCE_LEVELS_KN = (100.0, 200.0, 500.0, 1000.0, 2000.0, 5000.0)


def _width_domain(res, limit) -> dict:
    """How many samples' derived flow width Q0/(U0 h0) exceeds ``limit`` (issue 14, item 5)."""
    ex = res.exceedance_rows("flow_width_m")[0]
    median, q99 = (r["quantile"] for r in res.quantile_rows("flow_width_m", (0.5, 0.99)))
    k = int(ex["exceedances"])
    rec = {"flow_width_limit_m": float(limit), "samples_beyond": k, "share": float(ex["probability"]),
           "flow_width_median_m": float(median), "flow_width_q99_m": float(q99),
           "flow_width_max_m": float(res.moments("flow_width_m")["max"])}
    if k:
        rec["message"] = (f"{k:,} of {res.samples:,} samples ({ex['probability']:.2%}) derive a flow width "
                          f"Q0/(U0 h0) above {limit:g} m (the largest {rec['flow_width_max_m']:.3g} m): the held "
                          "discharge squeezed through a slow, shallow flow -- outside the channelised flows the "
                          "report treats; they are in the results (raise [analysis] max_flow_width_m to accept them)")
    return rec


def _ledger_record(res, names) -> dict:
    """Per dynamically modelled mechanism, each ledger term's mean over the samples that are defined
    (a sample that created energy is undefined: not averaged in), with its standard error, and the
    samples behind them (issue 26: the ledger as a job output)."""
    out = {}
    for name in names:
        term, m = name[len("ledger_"):].rsplit("_kJ:", 1)
        mo = res.moments(name)
        rec = out.setdefault(m, {"samples": res.samples - res.undefined(name), "terms": {}})
        rec["terms"][term] = {"mean": mo["mean"], "mean_se": mo["mean_se"]}
    return out


def diagnosed_record(res, settings=None) -> dict:
    """The diagnosed mechanism rule's part of a job's JSON (issue 15): E_diag's curve beside the
    maximum's, the mean p(pile-up) over the samples inside the mechanism map, and how many fell
    outside it (and took the maximum)."""
    ex = res.exceedance_rows("outside_mechanism_map")[0]
    k = int(ex["exceedances"])
    p = res.moments("pileup_probability")
    from ..io import load_mechanism_map
    rec = {"rule": "diagnosed", "basis": ("energy_mixture_kJ: each sampled event has one mechanism, pile-up with "
                                          "probability p = p(pile-up | phi, Fr, theta) of the DEM's mechanism map "
                                          "(flexbarrier/data/mechanism_map.json; the input mechanism_draw), else "
                                          "run-up: P(E > e) = E[p 1(E_pile-up > e) + (1 - p) 1(E_run-up > e)]; "
                                          "E_pile-up the larger pile-up form asked for; the maximum where the "
                                          "sample lies outside the map's region"),
           "energy_mixture_kJ": (_output_record(res, "energy_mixture_kJ") if "energy_mixture_kJ" in res.outputs
                                 else None),
           "map_error": load_mechanism_map().error, "map_region": load_mechanism_map().region,
           "energy_diagnosed_kJ": _output_record(res, "energy_diagnosed_kJ"),
           "energy_diagnosed_note": ("deprecated: the blend p E_pile-up + (1 - p) E_run-up is an energy no event has "
                                     "(10-15 % below the mixture's upper percentiles); use energy_mixture_kJ"),
           "pileup_probability_mean": p["mean"] if res.samples > k else None,
           "samples_outside_map": k, "share_outside_map": float(ex["probability"])}
    if k:
        rec["message"] = (f"{k:,} of {res.samples:,} samples ({ex['probability']:.2%}) lie outside the region the "
                          "mechanism map was fitted on: they take the maximum of the mechanisms")
    return rec


def _write(out, res, study, outputs, products):
    """The tables (exceedance, quantiles, the E_B curve) and the figure of a simulate run."""
    import pandas as pd  # on use: a job that writes no table does not import it (issue 12)
    curves = outputs + [f"energy_kJ:{m}" for m in study.scene.mechanisms] + (
        [k for k in ("energy_mixture_kJ", "energy_diagnosed_kJ") if k in res.outputs])
    tables = {"exceedance": pd.concat([res.exceedance(n) for n in curves], ignore_index=True),
              "quantiles": pd.concat([res.quantiles(n, QUANTILES) for n in outputs], ignore_index=True),
              "curve_energy": res.curve("energy_kJ")}
    write_tables(out, tables)
    _figure_simulate(res, study, products, out / "exceedance.png")


def _domain(res, max_flow_width_m) -> dict | None:
    """Samples outside the model's domain (issue 14, item 5): a derived flow width beyond the
    limit, and at the dynamic level the samples whose energy ledger created energy (issue 26); None if
    neither applies."""
    domain = _width_domain(res, max_flow_width_m) if "flow_width_m" in res.outputs else None
    if "energy_from_nothing" not in res.outputs:
        return domain
    k = created_count(res)
    rec = {"samples_taking_more_than_arrived": k,
           "share": float(res.exceedance_rows("energy_from_nothing")[0]["probability"])}
    domain = domain or {}
    domain["energy"] = rec
    if k:   # (the key's name is kept: the samples the ledger finds creating energy, issue 26)
        rec["message"] = f"{k:,} of {res.samples:,} samples {CREATED}: undefined, counted, never judged"
        domain["message"] = " ".join(filter(None, (domain.get("message"), rec["message"])))
    return domain


#: direct runs of the dynamic model that check a surrogate's capacity probability (issue 12):
#: ~1 s at the compiled model's 0.4-0.8 ms a sample; IS around the surrogate's design point where
#: the probability is too small for them to see
TAIL_CHECK_RUNS, TAIL_CHECK_IS_RUNS = 2000, 400


def surrogate_tail_check(study, model, res, seed) -> dict:
    """The surrogate's P(max deflection > capacity) against the direct dynamic model (issue 12).

    Plain Monte Carlo of ``TAIL_CHECK_RUNS`` direct runs (fresh draws) where the surrogate says
    P >= 10/TAIL_CHECK_RUNS; below that, importance sampling of the direct model around the
    surrogate's FORM design point (:func:`confirm_tail`). ``agrees``: the surrogate's estimate lies
    inside the direct 95 % interval; None (not a yes or no) where no direct run near the design point
    went beyond the level."""
    from reliability import monte_carlo

    from .sensitivity import confirm_tail
    cap = float(model.level.curve.capacity)
    p_sur = float(res.exceedance_rows("max_deflection_m")[0]["probability"])
    t0 = time.perf_counter()
    if p_sur >= 10.0 / TAIL_CHECK_RUNS:
        direct = study.model(model.candidates)
        mc = monte_carlo(direct, study.joint, TAIL_CHECK_RUNS, seed=seed + 7919, block=TAIL_CHECK_RUNS,
                         levels={"max_deflection_m": [cap]}, progress=False, undefined="count")
        ex = mc.exceedance_rows("max_deflection_m")[0]
        p, lo, hi, runs, method = ex["probability"], ex["ci_low"], ex["ci_high"], mc.samples, "Monte Carlo"
    else:
        c = confirm_tail(study, "max_deflection_m", cap, surrogate_model=model, samples=TAIL_CHECK_IS_RUNS,
                         seed=seed + 7919)
        p, (lo, hi), runs = c["is_probability"], c["is_ci"], c["is_model_runs"]
        method = "importance sampling at the surrogate's FORM point"
    agrees = bool(lo <= p_sur <= hi) if p > 0 or p_sur > 0 else True
    if method != "Monte Carlo" and p == 0:
        agrees = None        # no direct run went beyond the level near the design point: inconclusive
    rec = {"output": "max_deflection_m", "level": cap, "event": "capacity exceeded",
           "surrogate_probability": p_sur, "direct_probability": float(p), "direct_ci": [float(lo), float(hi)],
           "direct_method": method, "direct_model_runs": int(runs), "wall_time_s": time.perf_counter() - t0,
           "agrees": agrees}
    if agrees is None:
        rec["message"] = c["note"]
    elif not agrees:
        rec["message"] = (f"the surrogate's P(capacity exceeded) = {p_sur:.3g} lies outside the direct model's "
                          f"95 % interval [{lo:.3g}, {hi:.3g}] ({int(runs):,} direct runs): use the direct model "
                          "(drop [analysis] surrogate) for the tail")
    return rec


def _add_tail_check(fidelity: dict, check: dict) -> None:
    """Put the surrogate's tail check into the job's ``fidelity`` record; a disagreement joins its
    ``surrogate_warning`` (the CLI's ``note:`` line)."""
    fidelity["surrogate_tail_check"] = check
    if check["agrees"] is False:
        fidelity["surrogate_warning"] = " ".join(filter(None, (fidelity.get("surrogate_warning"), check["message"])))


def _simulate(study, opts: RunOptions, *, catalogue=None):
    """:func:`simulate`, also returning the Monte Carlo result and the model it ran (which
    :func:`report` reuses for the design factors instead of running them again)."""
    t0 = time.perf_counter()
    seed = _require_seed(study, opts.seed)
    opts, out = opts.with_(seed=seed), opts.out
    products, capacities, e_levels, f_levels, h_levels = _levels(study, catalogue)
    _preload_figures(out)
    model = study.job_model(seed=seed)
    probe = _nominal_outputs(study, model)
    # the outputs with a curve, and the levels of every output the model gives: from the registry
    outputs = [k for k, o in OUTPUTS.items() if o.curve and k in probe]
    levels = output_levels(probe, _level_sources(study, model, e_levels, f_levels, h_levels))
    ledger = [k for k in probe if k.startswith("ledger_")]      # the dynamic level's, direct runs (issue 26)
    res = _run(study, model, levels, opts, keep=outputs + ledger)
    doc = {"study": study.name, "method": "sampling", "samples": res.samples, "seed": seed,
           "sampler": res.plan.sampler, "held": study.scene.held, "fidelity": _fidelity(study, model),
           "outputs": {name: _output_record(res, name) for name in outputs},
           "mechanisms": {m: _output_record(res, f"energy_kJ:{m}") for m in study.scene.mechanisms},
           "nominal_energy_kJ": study.nominal_energy_kJ(), "caveat": RATING_CAVEAT,
           "inputs": study.echo()}
    if model.level.name == "dynamic" and model.surrogates:
        _add_tail_check(doc["fidelity"], surrogate_tail_check(study, model, res, seed))
    note = undefined_note(res, outputs, model.level)
    if note:
        doc["undefined"] = note
    if stopped_record(res):
        doc["stopped"] = stopped_record(res)
    domain = _domain(res, study.settings.max_flow_width_m)
    if domain is not None:
        doc["domain"] = domain
    if "energy_diagnosed_kJ" in res.outputs:
        doc["mechanism_rule"] = diagnosed_record(res, study.settings)
    if ledger:
        doc["energy_ledger_kJ"] = _ledger_record(res, ledger)
    targets = _at_targets(study, outputs, lambda name, p: res.quantile_rows(name, [1 - p])[0])
    if targets:
        doc["at_targets"] = targets
    if "design_force_kN" in outputs:
        ex = {r["level"]: r for r in res.exceedance_rows("design_force_kN")}
        doc["force_capacity"] = [
            {"name": b.name, "height_m": b.height_m, "force_capacity_kN": b.force_capacity_kN,
             **{k: float(ex[float(b.force_capacity_kN)][k])
                for k in ("probability", "ci_low", "ci_high", "upper_bound")}}
            for b in capacities]
    if out is not None:
        _write(Path(out), res, study, outputs, products)
    doc["provenance"] = _provenance(t0, opts.executor, opts.workers)
    return SimulateDocument(**add_warnings(doc, study)), res, model
