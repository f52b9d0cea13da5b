"""``select``: the smallest catalogue barrier whose failure probability meets a target."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from reliability.writers import write_tables

from ..documents import SelectDocument, prob
from ..errors import SceneError
from ..io import load_catalogue
from ..study import Study
from . import engine, rare_routes, records
from .options import RunOptions
from .plots import _figure_select, _preload_figures
from .simulate import diagnosed_record


def select(study: Study, *, target=None, beta=None, catalogue=None, open_rating_kJ=None, rating="mel",
           method=None, options: RunOptions | None = None, **settings) -> SelectDocument:
    """The smallest-rated barrier whose failure probability (energy or overtopping) is <= target.

    ``rating="mel"`` compares the impact energy with each product's maximum energy level;
    ``"sel"`` with its service energy level, for a catalogue that declares one (``sel_kJ``).
    How it runs: ``options`` (:class:`~flexbarrier.jobs.RunOptions`), or its fields as keywords.
    """
    p, _ = records._target(target, beta, study)
    return select_targets(study, [p], catalogue=catalogue, open_rating_kJ=open_rating_kJ, rating=rating,
                          method=method, options=RunOptions.of(options, settings))[0]


def _rated(barriers, rating, open_rating_kJ, study):
    """The candidates with the rating compared (MEL or SEL) as ``energy_rating_kJ``, and the
    names of those left out for want of one."""
    from ..io import Barrier
    if rating not in ("mel", "sel"):
        raise SceneError("rating", "must be mel or sel", rating)
    if rating == "sel":
        if not any(c.sel_kJ for c in barriers):
            raise SceneError("rating", "sel needs a catalogue with an sel_kJ column (the shipped ETAG 027 "
                             "table carries MEL only: its SEL row could not be checked against the document)")
        if study.model().parametric is not None:
            raise SceneError("rating", "sel is not modelled at the dynamic level, where each candidate is "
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
                              c.force_capacity_kN, c.costs))
    if not usable:
        raise SceneError("catalogue", f"no barrier with an energy rating ({rating.upper()})")
    return usable, skipped


def select_targets(study: Study, targets, *, catalogue=None, open_rating_kJ=None, rating="mel", method=None,
                   options: RunOptions | None = None, **settings) -> list[SelectDocument]:
    """:func:`select` for several targets from one Monte Carlo run of every candidate; with
    ``out``, the tables ``candidates`` and ``selection`` and the figure ``selection.png``."""
    from ..io import read_catalogue
    opts = RunOptions.of(options, settings)
    t0 = time.perf_counter()
    pbs = [records._target(t, None) for t in targets]
    seed = engine._require_seed(study, opts.seed)
    opts = opts.with_(seed=seed)
    _preload_figures(opts.out)
    barriers = read_catalogue(catalogue) if catalogue else load_catalogue()
    usable, skipped = _rated(barriers, rating, open_rating_kJ, study)
    usable.sort(key=lambda c: (c.energy_rating_kJ, c.height_m or 0))
    model = study.job_model(usable, seed=seed)
    levels = {model.failure_output(i): [0.5] for i in range(len(usable))}
    levels["energy_kJ"] = [c.energy_rating_kJ for c in usable]
    probe = records._nominal_outputs(study, model)
    forced = [i for i in range(len(usable)) if model.force_output(i) in probe]
    levels.update({model.force_output(i): [0.5] for i in forced})
    levels.update({k: [0.5] for i in range(len(usable)) for k in _mode_outputs(model, i).values() if k in probe})
    if "energy_diagnosed_kJ" in probe:   # [model] mechanism_rule = "diagnosed": P(E_diag > rating) beside
        levels.update(energy_diagnosed_kJ=[c.energy_rating_kJ for c in usable], outside_mechanism_map=[0.5],
                      pileup_probability=[0.5])
        if "energy_mixture_kJ" in probe:
            levels["energy_mixture_kJ"] = [c.energy_rating_kJ for c in usable]
    m = rare_routes._method(study, method)
    if m in ("subset", "is"):
        rows, runs = (_select_rows_subset if m == "subset" else _select_rows_is)(
            study, model, usable, forced, pbs, opts)
        note = None
        res = None
    else:
        res = engine._run(study, model, levels, opts)
        rows = _select_rows(model, usable, forced, res)
        runs = res.samples
        note = records.undefined_note(res, [model.failure_output(i) for i in range(len(usable))], model.level)
    fidelity = records._fidelity(study, model)
    checked = [r["overtopping_checked"] for r in rows]
    event = ("energy exceeded or overtopped" if all(checked) else
             "energy exceeded; overtopping not checked" if not any(checked) else
             "energy exceeded, or overtopped where the candidate has a height")
    if forced:   # the design force against the product's own force capacity (issue 16)
        event += (", or design force above the force capacity" if len(forced) == len(usable) else
                  ", or design force above the force capacity where the catalogue gives one")
    judged_on = f"one-sided 95 % upper bound of P({event})" + (
        "" if any(checked) else ": no barrier height (give [barrier] height or a catalogue height_m)")
    judgement = {"judged_on": judged_on, "failure_event": event, "rating": rating, "skipped": skipped,
                 "fidelity": fidelity, "undefined": note}
    docs = _select_docs(study, rows, pbs, runs, judgement, opts, t0, method=m)
    basis = _curve_basis(study, model, usable)
    for d in docs:
        if basis:
            d["curve_basis"] = basis
        if res is not None and engine.stopped_record(res):
            d["stopped"] = engine.stopped_record(res)
        if res is not None and "energy_diagnosed_kJ" in res.outputs:
            # the blend's exceedance at each candidate's rating, beside the selection on the maximum
            d["mechanism_rule"] = diagnosed_record(res)
    out = [SelectDocument(**records.add_warnings(d, study)) for d in docs]
    engine.release(opts)      # the checkpoint outlives the writes of the tables and the figure
    return out


def _curve_basis(study, model, usable) -> dict | None:
    """At the dynamic level: which curve the candidates were judged on, and -- for the parametric
    curves built from each candidate's MEL -- how far the curve's assumed elastic fraction (0.1)
    moves each candidate's deflection at the nominal inputs (0.05 and 0.2 beside it; issue 16)."""
    if model.level.name != "dynamic":
        return None
    if model.parametric is None:
        return {"curve": "the scene's table curve: the scene's barrier only; candidates are judged by E_B "
                         "against their rating, as at the closed forms"}
    from .. import model as pipeline
    kind, dmax = model.parametric
    x = {k: np.asarray([v], dtype=float) for k, v in study.nominal().items() if k in study.joint.uncertain}
    dyn = model.plan.dynamic_mechanisms
    evs = {ef: pipeline.evaluate(pipeline.plan(model.fixed, model.mechanisms, model.level, usable, elastic_fraction=ef),
                                 x) for ef in (0.05, 0.1, 0.2)}
    rows = []
    for i, c in enumerate(usable):
        d = {f"{ef:g}": max(float(np.asarray(ev.run(i + 1)[f"max_deflection_m:{m}"]).reshape(-1)[0]) for m in dyn)
             for ef, ev in evs.items()}
        rows.append({"name": c.name, "nominal_max_deflection_m": d})
    return {"curve": f"parametric '{kind}' curves built from each candidate's MEL (elastic fraction 0.1, "
                     f"capacity {dmax:g} m), not a product's own force-deflection curve",
            "capacity_m": dmax, "by_elastic_fraction": rows}


def _row(c, i, forced, est, **extra):
    """A candidate's row: its product, the estimate ``est`` of P(fail) (probability, ci_low, ci_high,
    upper_bound) and what was checked; ``extra`` carries what the method adds (cov, runs, trust)."""
    return {"name": c.name, "energy_rating_kJ": c.energy_rating_kJ, "height_m": c.height_m,
            "probability": float(est["probability"]), "ci_low": float(est["ci_low"]),
            "ci_high": float(est["ci_high"]), "upper_bound_95": float(est["upper_bound"]),
            "overtopping_checked": c.height_m is not None, "force_capacity_kN": c.force_capacity_kN,
            "force_exceedance": None, "force_checked": i in forced, "undefined": 0,
            "by_mode": None, **extra}   # by_mode: the sampling method's (a rare-event run is of the union)


#: The ways a candidate fails, and the output that indicates each (issue 29: "RX-25000 P(fail)
#: 0.0386" said nothing of it being nearly all overtopping).
MODES = ("energy", "overtopping", "force", "capacity")


def _mode_outputs(model, i) -> dict:
    key = model.candidate_key(i)
    return {m: (model.force_output(i) if m == "force" else f"fails_by_{m}:{key}") for m in MODES}


def _by_mode(model, i, res) -> dict:
    """P of each of candidate ``i``'s failure modes and of their union (its P(fail)), each with its
    95 % interval, from the same samples; None for a mode it is not judged on."""
    keys = ("probability", "ci_low", "ci_high")
    out = {}
    for mode, name in _mode_outputs(model, i).items():
        rows = res.exceedance_rows(name) if name in res.outputs else []
        out[mode] = {k: float(rows[0][k]) for k in keys} if rows else None
    union = res.exceedance_rows(model.failure_output(i))[0]
    out["union"] = {k: float(union[k]) for k in keys}
    return out


def _select_rows(model, usable, forced, res):
    """One row per candidate from a Monte Carlo run of the failure indicators."""
    import pandas as pd  # on use: a job that writes no table does not import it (issue 12)
    rows = []
    energy_ex = res.exceedance("energy_kJ").set_index("level")
    for i, c in enumerate(usable):
        ex = res.exceedance(model.failure_output(i)).iloc[0]
        e = energy_ex.loc[c.energy_rating_kJ]
        e = e.iloc[0] if isinstance(e, pd.DataFrame) else e
        f = res.exceedance(model.force_output(i)).iloc[0] if i in forced else None
        rows.append(_row(c, i, forced, ex, energy_exceedance=float(e.probability),
                         force_exceedance=None if f is None else float(f.probability), undefined=int(ex.undefined),
                         by_mode=_by_mode(model, i, res)))
    return rows


def _select_rows_subset(study, model, usable, forced, pbs, opts):
    """One row per candidate from a subset simulation of its margin (> 0 where it fails), and one
    of the governing E_B for the energy exceedance at every rating."""
    p_min, seed = 0.1 * min(p for p, _ in pbs), opts.seed
    kw = dict(opts=opts)
    energy = rare_routes._subset_run(study, model, "energy_kJ", seed, p_min=p_min, **kw)
    rows, runs = [], energy.n_calls
    for i, c in enumerate(usable):
        curve = rare_routes._subset_run(study, model, model.margin_output(i), seed + 1 + i, p_min=p_min, level=0.0,
                                        **kw)
        runs += curve.n_calls
        e = curve.exceedance(0.0)
        rows.append(_row(c, i, forced, e, cov=e["cov"], model_runs=curve.n_calls,
                         energy_exceedance=energy.exceedance(c.energy_rating_kJ)["probability"]))
    return rows, runs


def _select_rows_is(study, model, usable, forced, pbs, opts):
    """One row per candidate from importance sampling of its margin at its design point; a
    candidate whose estimate cannot be trusted (several design points, a pilot that disagrees)
    never qualifies."""
    rows, runs = [], 0
    for i, c in enumerate(usable):
        e = rare_routes._is_estimate(study, model, model.margin_output(i), 0.0, opts.seed + 1 + i, opts=opts)
        runs += e["model_runs"]
        rows.append(_row(c, i, forced, e, cov=e["cov"], model_runs=e["model_runs"], trusted=e["trusted"],
                         warning=e["warning"], energy_exceedance=None))
    return rows, runs


def _select_docs(study, rows, pbs, runs, judgement, opts, t0, method="sampling"):
    """The selection of each target from the candidates' rows (the smallest that qualifies);
    ``judgement``: what they were judged on (judged_on, failure_event, rating, skipped, fidelity,
    and the note of undefined samples)."""
    import pandas as pd  # on use: a job that writes no table does not import it (issue 12)
    seed, out, rating, note = opts.seed, opts.out, judgement["rating"], judgement["undefined"]
    docs = []
    for p, b in pbs:
        judged = [dict(r, qualifies=bool(r["upper_bound_95"] <= p and r.get("trusted", True) is not False))
                  for r in rows]
        chosen = next((r for r in judged if r["qualifies"]), None)
        doc = {"study": study.name, "target": p, "beta": b, "samples": runs, "seed": seed, "method": method,
               "selected": None if chosen is None else {k: chosen[k] for k in ("name", "energy_rating_kJ", "height_m",
                                                                               "probability", "upper_bound_95")},
               "candidates": judged, "judged_on": judgement["judged_on"],
               "failure_event": judgement["failure_event"], "rating": rating.upper(), "skipped": judgement["skipped"],
               **({"undefined": note} if note else {}),
               "overtopping_height": study.settings.overtopping_height,
               "fidelity": dict(judgement["fidelity"]), "caveat": records.RATING_CAVEAT}
        if chosen is None:
            doc["message"] = (f"no barrier in the catalogue reaches P <= {prob(p)}: the largest, "
                              f"{judged[-1]['name']}, has P = {prob(judged[-1]['probability'])} "
                              f"(upper bound {prob(judged[-1]['upper_bound_95'])})")
        doc["provenance"] = engine._provenance(t0, opts.executor, opts.workers)
        docs.append(doc)
    if out is not None:
        out = Path(out)
        flat = [{**{k: v for k, v in r.items() if k != "by_mode"},
                 **{f"p_{m}": ((r["by_mode"] or {}).get(m) or {}).get("probability") for m in (*MODES, "union")}}
                for r in rows]
        write_tables(out, {"candidates": pd.DataFrame(flat).assign(rating=rating.upper()),
                            "selection": pd.DataFrame([{"target": d["target"], "beta": d["beta"],
                                                        "selected": d["selected"]["name"] if d["selected"] else None,
                                                        "rating": rating.upper()} for d in docs])})
        _figure_select(rows, docs, rating, runs, study, out / "selection.png")
    return docs
