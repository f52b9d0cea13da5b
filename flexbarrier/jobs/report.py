"""``report``: every job in one self-contained HTML file."""

from __future__ import annotations

import math
import os
import time
from pathlib import Path

from .. import __version__
from .._figure_rules import FIGURE_DPI
from ..documents import fixed, prob, quantity, sig
from ..study import Study
from .calibrate import _calibration
from .engine import _require_seed
from .options import RunOptions
from .records import RATING_CAVEAT, _target, input_label
from .select import select_targets
from .sensitivity import sensitivity
from .simulate import _simulate


def _cell(v) -> str:
    """A number in a report table: 4 significant figures, grouped, with no exponent between 10^-3
    and 10^9 (``.4g`` printed 20,689 kJ as "2.069e+04", issue 29); a probability below 10^-3 keeps
    its exponent."""
    return sig(v, 4)


#: Units of the scene's inputs as the report lists them (docs/inputs.md).
_UNITS = {"volume": "m^3", "density": "kg/m^3", "velocity": "m/s", "depth": "m", "width": "m", "discharge": "m^3/s",
          "basal_friction_angle": "deg", "ramp_friction_angle": "deg", "deposit_angle": "deg", "path_angle": "deg",
          "pressure_coefficient": "-", "barrier_height": "m", "barrier_width": "m", "wartmann_duration": "s",
          "earth_pressure_coefficient": "-", "time_step": "s", "duration": "s", "barrier_mass": "kg",
          "barrier_damping": "N s/m"}


def report(study: Study, out, *, catalogue=None, rating="mel", hazard=None, exposure=None,
           options: RunOptions | None = None, **settings) -> Path:
    """One self-contained HTML report (figures embedded) of simulate, sensitivity, calibrate
    and select (against ``rating``, MEL or SEL), with the inputs, seed, sample counts,
    accuracy and software version.

    Each part checkpoints into ``out/.checkpoint-<part>/`` (kept until the report is written, so
    that ``resume`` takes a finished part whole and continues the interrupted one with the numbers
    of an uninterrupted run); ``max_time`` [s] is the budget of the whole report, each part taking
    what the ones before it left (at least one block or two scrambles), and the report says which
    parts it stopped. With ``[risk]`` in the study (read from its file: a Study from ``Study.from_toml``)
    the report ends with the risk section (``hazard``/``exposure`` as for ``risk``). The page is
    ``flexbarrier/data/report.html`` filled in. How it runs:
    ``options`` (:class:`~flexbarrier.jobs.RunOptions`; its ``out`` is this ``out``), or its
    fields as keywords."""
    import shutil
    opts = RunOptions.of(options, settings)
    seed = _require_seed(study, opts.seed)
    if catalogue:   # read first: a bad catalogue must stop the report before any job writes
        from ..io import read_catalogue
        read_catalogue(catalogue)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    parts = _run_parts(study, opts.with_(seed=seed, out=out), catalogue=catalogue, rating=rating)
    risk_doc = _risk_part(study, opts.with_(seed=seed, out=out), catalogue, hazard, exposure, parts)
    body = _page(study, out, seed, rating, parts, risk_doc)
    path = out / "report.html"
    tmp = out / ".report.html.part"
    tmp.write_text(body, encoding="utf-8")
    os.replace(tmp, path)
    _summary(out, path, parts, rating, risk_doc)
    if not parts[-1]:     # nothing stopped: nothing left to resume
        for part in ("simulate", "sobol", "select", "risk"):
            shutil.rmtree(out / f".checkpoint-{part}", ignore_errors=True)
    return path


def _run_parts(study, opts, *, catalogue, rating):
    """The jobs of the report: (simulate, sensitivity, calibration, selection, what stopped)."""
    t0 = time.perf_counter()
    max_time = opts.max_time

    def left():   # what the parts before left of --max-time [s]
        return None if max_time is None else max(0.0, max_time - (time.perf_counter() - t0))
    opts = opts.with_(keep_checkpoint=True)
    sim, res, model = _simulate(study, opts.with_(max_time=left(), checkpoint=".checkpoint-simulate"),
                                catalogue=catalogue)
    # --samples is the budget of every part, the Sobol indices' included (issue 14, item 8)
    reps = study.settings.replicates
    sens = sensitivity(study, options=opts.with_(checkpoint=".checkpoint-sobol",
                                                 max_time=left() if reps >= 2 else None,
                                                 resume=opts.resume and reps >= 2,
                                                 yes=opts.yes or max_time is not None))
    targets = list(study.settings.target_probabilities or [1e-2, 1e-3])
    # the design factors are quantiles of the run simulate just made: read them off it
    cal = _calibration(study, model, res, [_target(t, None) for t in targets], t0, opts)
    sel = select_targets(study, targets, catalogue=catalogue, rating=rating,
                         options=opts.with_(max_time=left(), checkpoint=".checkpoint-select"))
    stops = [f"{name}: {d['stopped']['message']}" for name, d in (("curves", sim), ("Sobol indices", sens),
                                                                  ("selection", sel[0])) if d.get("stopped")]
    return sim, sens, cal, sel, stops


def _summary(out, path, parts, rating, risk_doc):
    """``report.json`` beside the page (issue 29: ``report --json`` printed only the path): the answer,
    the risk answer where there is one, what stopped, and the figures embedded in the page."""
    import json

    from ..io import write_text_atomic
    sim, sens, cal, sel, stops = parts
    doc = {"report": str(path), "answer": _answer(cal, sel, rating, sim),
           "risk_answer": None if risk_doc is None else risk_doc.text().splitlines()[0],
           "stopped": list(stops), "figures": sorted(str(p) for p in Path(out).glob("*.png"))}
    write_text_atomic(Path(out) / "report.json", json.dumps(doc, indent=1) + "\n")


def _risk_part(study, opts, catalogue, hazard, exposure, parts):
    """``risk`` on the study's file where it has ``[risk]`` (or a hazard is given); None otherwise."""
    source = getattr(study, "source", None)
    if not (study.risk or hazard):
        return None
    if source is None:
        from ..errors import SceneError
        raise SceneError("report", "a study with [risk] needs its file for the risk section: build it with "
                         "Study.from_toml")
    from .risk import risk
    spent = opts.max_time is not None and bool(parts[-1])     # the parts before stopped: no time is left
    doc = risk(source, hazard=hazard, catalogue=catalogue, exposure=exposure,
               options=opts.with_(checkpoint=".checkpoint-risk", keep_checkpoint=True,
                                  max_time=0.0 if spent else opts.max_time))
    if doc["stopped"]:
        parts[-1].append(f"risk: {doc['stopped']['message']}")
    return doc


def _risk_section(doc) -> str:
    """The risk section: the answer, the figure and a table of every candidate with units."""
    import html

    import pandas as pd
    if doc is None:
        return ""
    rows = []
    for d in doc["candidates"]:
        f = d["annual_rate"]["failure"]
        rows.append({"barrier": d["name"], "MEL [kJ]": d["energy_rating_kJ"], "height [m]": d["height_m"],
                     "failures a year [1/yr]": f["estimate"], "CI low [1/yr]": f["ci_low"],
                     "CI high [1/yr]": f["ci_high"],
                     f"P(fail) in {doc['service_life_years']:g} yr [-]": d["lifetime_probability_failure"]["estimate"],
                     "life-cycle cost [currency]": (d["life_cycle_cost"] or {}).get("estimate"),
                     "individual risk [1/yr]": (d["individual_risk_per_year"] or {}).get("estimate"),
                     "F-N": d["fn_verdict"] or "-", "feasible": "yes" if d["feasible"] else "no",
                     "why not": "; ".join(d["reasons"]) or "-"})
    table = pd.DataFrame(rows).to_html(index=False, float_format=_cell, border=0, classes="t",
                                       na_rep="-")
    first = doc.text().splitlines()[0]
    return (f"<h2>Risk per year at the site</h2><p><b>{html.escape(first)}</b></p>"
            f"<p>{doc['runs']:,} model runs over {len(doc['volumes_m3'])} volumes of the hazard curve "
            f"({html.escape(doc['hazard']['model'])}, tail '{html.escape(doc['tail'])}').</p>"
            f"RISK_PNG{table}<p class=\"caveat\">{html.escape(doc['caveat'])}</p>")


def _answer(cal, sel, rating, sim=None) -> str:
    """The answer first (issue 14, item 16): the design E_B and the selection at the first target,
    and where no barrier qualifies, why (issue 29)."""
    c0, s0 = cal[0], sel[0]
    hi = c0["design_energy_ci_kJ"][1]
    text = (f"At P = {prob(c0['target'])} the design E_B is {quantity(c0['design_energy_kJ'])} kJ "
            f"[{quantity(c0['design_energy_ci_kJ'][0])}, {quantity(hi) if math.isfinite(hi) else 'open'}] "
            f"(F = {c0['design_factor']:.2f} on the nominal {quantity(c0['nominal_energy_kJ'])} kJ); ")
    if not s0["selected"]:
        why = _why_none(s0, sim, c0)
        return text + "no barrier in the catalogue qualifies" + (f": {why}" if why else ".")
    b = s0["selected"]
    return text + (f"the smallest qualifying barrier is {b['name']} ({quantity(b['energy_rating_kJ'])} kJ "
                   f"{rating.upper()}, P(fail) upper bound {prob(b['upper_bound_95'])}).")


def _why_none(sel, sim, cal=None) -> str:
    """Why no barrier qualifies at ``sel``'s target (issue 29): the best candidate's likeliest failure
    mode, and what would meet the target against that mode, read off the same report's runs only
    (the simulate part's quantile of the height that overtops, the calibration's design E_B, the
    simulate part's design force at the target); nothing where those runs do not give it."""
    judged = [r for r in sel["candidates"] if r.get("by_mode")]
    if not judged:
        return ""
    best = min(judged, key=lambda r: r["probability"])
    modes = {m: v["probability"] for m, v in best["by_mode"].items() if v and m != "union"}
    if not modes or max(modes.values()) <= 0:
        return ""
    mode = max(modes, key=modes.get)
    p = sel["target"]
    text = f"{best['name']} fails mostly by {mode}: P = {prob(modes[mode])}"
    outputs = (sim or {}).get("outputs", {})
    if mode == "overtopping":
        name = f"{sel.get('overtopping_height') or 'energy'}_height_m"
        q = (outputs.get(name) or {}).get("quantiles", {}).get(f"{1 - p:g}")
        if q is not None:
            what = "energy height U0^2/2g" if name == "energy_height_m" else "run-up height"
            text += (f"; P(overtopping) is the target at a height of {fixed(q, 2)} m (the {1 - p:g} quantile of "
                     f"the {what} in this report's {sim['samples']:,} samples; the selection judges on the 95 % "
                     "upper bound, which needs a little more)")
    elif mode == "energy" and cal is not None and cal["target"] == p:
        text += f"; P(energy) is the target at a rating of {quantity(cal['design_energy_kJ'])} kJ (the design E_B)"
    elif mode == "force":
        at = [r for r in (sim or {}).get("at_targets") or [] if r["output"] == "design_force_kN" and r["target"] == p]
        if at:
            text += f"; P(force) is the target at a force capacity of {quantity(at[0]['value'])} kN"
    return text + "."


def _energy_tables(e):
    """The exceedance and quantile tables of E_B, with units in their headers."""
    import pandas as pd  # on use: a job that writes no table does not import it (issue 12)
    ex = pd.DataFrame(e["exceedance"])[["level", "probability", "ci_low", "ci_high", "upper_bound", "beta",
                                        "ci_method"]]
    # beta is -inf at P = 1 and +inf at P = 0: a dash says "not a reliability index" better (issue 14)
    ex["beta"] = [b if b is not None and math.isfinite(b) else float("nan") for b in ex["beta"]]
    ex = ex.rename(columns={"level": "E_B level [kJ]", "probability": "P(E_B > level) [-]", "ci_low": "CI low [-]",
                            "ci_high": "CI high [-]", "upper_bound": "upper bound 95 % [-]", "beta": "beta [-]",
                            "ci_method": "interval"})
    q = pd.DataFrame({"P(not exceeded) [-]": list(e["quantiles"]), "E_B [kJ]": list(e["quantiles"].values()),
                      "CI low [kJ]": [v[0] for v in e["quantile_ci"].values()],
                      "CI high [kJ]": [v[1] for v in e["quantile_ci"].values()],
                      "interpolation error [kJ]": list(e["quantile_interpolation_error"].values())})
    return ex, q


def _design_tables(cal, sel, rating):
    """The design-factor and selection tables."""
    import pandas as pd  # on use: a job that writes no table does not import it (issue 12)
    calt = pd.DataFrame([{"target P [-]": c["target"], "beta [-]": c["beta"],
                          "nominal E_B [kJ]": c["nominal_energy_kJ"],
                          "design E_B [kJ]": c["design_energy_kJ"], "F [-]": c["design_factor"],
                          "F CI low [-]": c["ci"][0], "F CI high [-]": c["ci"][1],
                          "velocity factor [-]": c["velocity_factor"]} for c in cal])
    nan = float("nan")
    selt = pd.DataFrame([{"target P [-]": s["target"], "selected": s["selected"]["name"] if s["selected"] else "none",
                          f"{rating.upper()} [kJ]": s["selected"]["energy_rating_kJ"] if s["selected"] else nan,
                          "P(fail) [-]": s["selected"]["probability"] if s["selected"] else nan,
                          "upper bound 95 % [-]": s["selected"]["upper_bound_95"] if s["selected"] else nan}
                         for s in sel])
    return calt, selt


def _input_tables(study):
    """The uncertain inputs and the scene (a table of its inputs with the units of docs/inputs.md)."""
    import json as _json

    import pandas as pd  # on use: a job that writes no table does not import it (issue 12)
    # (issue 29: names a reader knows and units on every column of numbers)
    inputs = pd.DataFrame([{"input": input_label(k), "unit": _UNITS.get(k, "-"),
                            **{kk.replace("_", " "): (str(vv) if isinstance(vv, list) else vv) for kk, vv in v.items()}}
                           for k, v in study.joint.describe().items()])

    def shown(v):
        if v is None:
            return "-"            # not given: a dash, not "None"
        if isinstance(v, (list, tuple)):
            return ", ".join(map(str, v))
        return _json.dumps(v, default=str) if isinstance(v, dict) else v
    scene = pd.DataFrame([{"input": input_label(k), "value": shown(v), "unit": _UNITS.get(k, "")}
                          for k, v in study.scene.echo().items()])
    return inputs, scene


def _diagnosed_paragraph(sim) -> str:
    """With ``mechanism_rule = "diagnosed"``: the blend's quantiles beside the maximum's (issue 15)."""
    import html
    rec = sim.get("mechanism_rule")
    if not rec:
        return ""
    mix = rec.get("energy_mixture_kJ") or rec["energy_diagnosed_kJ"]
    qd, qm = mix["quantiles"], sim["outputs"]["energy_kJ"]["quantiles"]
    p = rec["pileup_probability_mean"]
    err = rec.get("map_error") or {}
    text = (f"Diagnosed by the DEM's mechanism map (mechanism_rule = diagnosed; it misclassifies "
            f"{err.get('misclassified_leave_one_out', '?')} of its {err.get('runs', '?')} runs in leave-one-out): "
            f"each event pile-up with probability p, else run-up -- the mixture has a median of {qd['0.5']:,.0f} kJ "
            f"and a 99th percentile of {qd['0.99']:,.0f} kJ, beside "
            f"the maximum's {qm['0.5']:,.0f} and {qm['0.99']:,.0f} kJ; mean p(pile-up) "
            + ("-" if p is None else f"{p:.2f}") + f"; {rec['share_outside_map']:.1%} of the samples lie outside "
            "the map and take the maximum. The design values above are on the maximum.")
    return f"<p>{html.escape(text)}</p>"


def _page(study, out, seed, rating, parts, risk_doc=None) -> str:
    """The report's HTML: ``flexbarrier/data/report.html`` with every field filled in; ``parts``:
    what :func:`_run_parts` gives (simulate, sensitivity, calibration, selection, what stopped)."""
    sim, sens, cal, sel, stops = parts
    import base64
    import html
    from importlib import resources
    from string import Template

    import pandas as pd  # on use: a job that writes no table does not import it (issue 12)

    def img(name):
        # at its own size (pixels at the figures' 120 dpi as CSS inches), out of the 60em text column
        # when wider, within the window: max-width 100 % of the column scaled the three-panel
        # exceedance figure to 0.47, its 9 pt text to 4 pt (issue 29)
        raw = (out / name).read_bytes()
        width = int.from_bytes(raw[16:20], "big") * 96 // FIGURE_DPI     # the PNG's IHDR width
        data = base64.b64encode(raw).decode()
        return (f'<div class="fig"><img alt="{name}" src="data:image/png;base64,{data}" '
                f'style="width:{width}px;max-width:calc(100vw - 2em)"></div>')

    def table(df):
        return df.to_html(index=False, float_format=_cell, border=0, classes="t", na_rep="-")
    e = sim["outputs"]["energy_kJ"]
    ex, q = _energy_tables(e)
    calt, selt = _design_tables(cal, sel, rating)
    inputs, scene_rows = _input_tables(study)
    sobol = (pd.DataFrame([{"input": input_label(r["input"]),
                            "first-order S1 [-]": r["S1"], "S1 95 % half-width [-]": r["S1_conf"],
                            "total ST [-]": r["ST"], "ST 95 % half-width [-]": r["ST_conf"]}
                           for r in sens["indices"]])
             if sens["indices"] else pd.DataFrame({"note": [sens["summary"]]}))
    fields = {
        "title": html.escape(study.name or "flexbarrier study"), "answer": html.escape(_answer(cal, sel, rating, sim)),
        "stops": "".join(f'<p class="caveat">Stopped by --max-time -- {html.escape(s)}</p>' for s in stops),
        "version": __version__, "seed": seed, "samples": f"{sim['samples']:,}", "sampler": sim["sampler"],
        "sobol_runs": f"{sens.get('n_calls', 0):,}", "design_samples": f"{cal[0]['samples']:,}",
        "caveat": html.escape(RATING_CAVEAT), "mechanisms": ", ".join(study.scene.mechanisms),
        "held": study.scene.held, "inputs": table(inputs), "scene": table(scene_rows),
        "exceedance_png": img("exceedance.png"), "nominal": f"{sim['nominal_energy_kJ']:,.1f}",
        "mean": f"{e['mean']:,.1f}", "mean_se": f"{e['mean_se']:.3g}", "exceedance": table(ex), "quantiles": table(q),
        "sobol_png": img("sobol_energy_kJ.png") if sens["indices"] else "",
        "sobol_summary": html.escape(sens["summary"]), "sobol": table(sobol),
        "design_png": img("design_factor.png"), "design": table(calt),
        "judged_on": html.escape(sel[0]["judged_on"]), "level_kind": "service" if rating == "sel" else "maximum",
        "rating": rating.upper(), "selection_png": img("selection.png"), "selection": table(selt),
        "selection_messages": "".join(f'<p>{html.escape(" ".join(filter(None, (s["message"], _why_none(s, sim)))))}</p>'
                                      for s in sel if s.get("message")),
        "sobol_ci": html.escape(sens.get("ci_method", "-")),
        "diagnosed": _diagnosed_paragraph(sim),
        "risk": _risk_section(risk_doc).replace("RISK_PNG", img("risk.png") if risk_doc is not None else ""),
    }
    page = (resources.files("flexbarrier") / "data" / "report.html").read_text(encoding="utf-8")
    return Template(page).substitute(fields)
