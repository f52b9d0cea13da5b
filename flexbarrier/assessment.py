"""Deterministic assessment of a scene: one row per requested mechanism, and the governing one."""

from __future__ import annotations

import math

import numpy as np

from . import model
from .model import FORCE_MECHANISMS, MECHANISMS, PILEUP_FORMS, Level, limit_names
from .model.stages import CREATED_TOLERANCE, HUBL_UNIT_FROUDE, hubl_capped
from .plausibility import scene_notes
from .scene import Scene

__all__ = ["assess", "assessment_record", "design_force"]

COLUMNS = ["mechanism", "title", "equations", "energy_kJ", "duration_s", "runup_height_m",
           "limited_by", "governing"]
DYNAMIC_COLUMNS = ["barrier_work_kJ", "barrier_work_share_of_flow_energy", "peak_force_kN", "max_deflection_m",
                   "capacity_exceeded", "energy_ledger_kJ"]
#: The design force of every mechanism (issue 16): always present, None where undefined.
FORCE_COLUMNS = ["design_force_kN", "design_force_basis", "static_force_kN", "earth_pressure_coefficient",
                 "deposit_height_m", "barrier_width_m", "design_load_case", "load_cases_kN", "overtopped_volume_m3"]
#: what each load case of the design force is (issue 26), for its basis sentence
LOAD_CASE_TEXT = {"front": "the impact force F_A of the front (eq. 6.3)",
                  "surge": "a surge on the partly filled barrier, F_A + F_s of what it holds when the surge arrives",
                  "full": "the static load of the retained deposit",
                  "overflow": "the full barrier overflowed: its static load, the overflowing layer's weight and "
                              "momentum"}


def design_force(scene: Scene, mechanism: str, level: Level, rec: dict | None, peak_force_kN: float | None = None,
                 capacity_exceeded: bool | None = None) -> dict:
    """The design force of one mechanism at the scene's level (issues 16, 26), with its basis.

    The largest of the load cases of :func:`flexbarrier.model.stages.load_cases` (front, surge,
    full, overflow; at the dynamic level front is the model's peak barrier force, full and overflow
    at its final deflection), named in ``design_load_case``; each case is in ``load_cases_kN``
    (None where it does not apply). The lumped mass and Wartmann & Salzmann give an energy only:
    None. The static load needs the barrier's width: without one (the discharge held, no
    ``[barrier] width``) only the front case exists, with a basis that says why. A run that
    exceeded the barrier's capacity gives no design force (None): the peak is then the locked-up
    net's reaction. ``rec`` is the mechanism's force record of the scene's
    :class:`~flexbarrier.model.Evaluation` (the study's model reads the same).
    """
    k = scene.earth_pressure_coefficient
    out = dict.fromkeys(FORCE_COLUMNS)
    if mechanism not in FORCE_MECHANISMS:
        out["design_force_basis"] = "none: an energy method, it gives no force"
        return out
    wb = scene.barrier_width
    rule = k if isinstance(k, str) else None          # K from the material (issue 26): the scene's value
    if rule is not None:
        k = None if rec is None else float(np.asarray(rec["earth_pressure_coefficient"]).reshape(-1)[0])
    out.update(earth_pressure_coefficient=k, barrier_width_m=wb)
    if (rule is not None or k > 0) and wb is not None:
        out["deposit_height_m"] = float(rec["deposit_height"])
        out["static_force_kN"] = float(rec["static_force"]) / 1e3
        why_static = f"static load 1/2 K rho g h^2 w_b with K = {k:.4g}" + (f" ('{rule}')" if rule else "")
    elif rule is not None or k > 0:
        why_static = "no static load: no barrier.width (the discharge is held and a flow width is not a barrier's)"
    else:
        why_static = "no static load (model.static_load = 'none')"
    if rec is None:     # run-up without a static load
        out["design_force_basis"] = why_static
        return out
    cases = {c: _none_if_nan(np.asarray(v).reshape(-1)[0] / 1e3) for c, v in rec["load_cases"].items()}
    out["load_cases_kN"] = cases
    out["overtopped_volume_m3"] = _none_if_nan(np.asarray(rec["overtopped_volume"]).reshape(-1)[0])
    if level.dynamic(mechanism) and capacity_exceeded:
        out["design_force_basis"] = (f"peak barrier force of the Section 7 model ({peak_force_kN:,.1f} kN): the "
                                     "barrier's capacity was exceeded, so this is the reaction of the locked-up net "
                                     "(a failure), not a force this barrier is designed for")
        return out
    case = str(np.asarray(rec["design_load_case"]).reshape(-1)[0])
    out["design_force_kN"] = _none_if_nan(np.asarray(rec["design_force"]).reshape(-1)[0] / 1e3)
    if out["design_force_kN"] is None:      # no load case: the run gave none (unfinished, or outside its domain)
        out["design_force_basis"] = ("the Section 7 run gave no force (the message says why)" if
                                     level.dynamic(mechanism) else "no load case could be computed")
        return out
    out["design_load_case"] = case or None
    text = LOAD_CASE_TEXT.get(case, "")
    if level.dynamic(mechanism) and case == "front":
        text = "peak barrier force of the Section 7 model" + ("" if out["static_force_kN"] is None
                                                              else ", static load included")
    elif case == "front" and scene.hydrograph is not None and level.name != "closed-form":
        text = "the impact force F_A, largest over the inflow"
    shown = ", ".join(f"{c} {v:,.1f}" for c, v in cases.items() if v is not None)
    if out["static_force_kN"] is None and case == "front":    # the one case there is: as before issue 26
        when = "largest over the inflow" if "largest" in text else "eq. 6.3"
        out["design_force_basis"] = text if level.dynamic(mechanism) else f"impact force F_A ({when}); {why_static}"
    else:
        out["design_force_basis"] = f"load case '{case}': {text} (of {shown} kN); {why_static}"
    return out


def _none_if_nan(x):
    x = float(x)
    return None if math.isnan(x) else x


class Assessment:
    """What :func:`assessment` computes, without pandas: ``rows`` (one dict per mechanism, in the
    scene's order, keys ``columns``) and ``attrs`` (as :func:`assess`'s frame). The CLI prints and
    shapes it directly, so `flexbarrier assess` does not import pandas (issue 12)."""

    def __init__(self, rows, columns, attrs):
        self.rows, self.columns, self.attrs = rows, columns, attrs

    def frame(self):
        """The pandas.DataFrame of :func:`assess`."""
        import pandas as pd  # here: `flexbarrier --help` and `flexbarrier assess` do not pay for it (issue 12)
        df = pd.DataFrame(self.rows, columns=self.columns)
        df.attrs.update(self.attrs)
        return df


def _dynamic_fields(ev, mechanism) -> dict:
    """The Section 7 run's fields of one dynamically modelled mechanism in ``assess``'s row: its work
    (and share of the flow's energy), peak force, deflection, capacity check and energy ledger."""
    run = ev.run()
    one = {q: float(np.asarray(run[f"{q}:{mechanism}"]).reshape(-1)[0])
           for q in ("barrier_work_kJ", "peak_force_kN", "max_deflection_m", "capacity_exceeded")}
    # against what the measurements divide by: 1/2 rho V U0^2
    one["barrier_work_share_of_flow_energy"] = one["barrier_work_kJ"] / float(ev.flow_energy_kJ())
    v = one["capacity_exceeded"]                 # NaN (not finished) is neither yes nor no
    one["capacity_exceeded"] = None if math.isnan(v) else bool(v)
    # where the energy went, term by term (issue 26)
    one["energy_ledger_kJ"] = {t: _none_if_nan(np.asarray(run[f"ledger_{t}_kJ:{mechanism}"]).reshape(-1)[0])
                               for t in model.LEDGER}
    return one


def _hubl_equals_lo(ev, scene) -> str | None:
    """At the dynamic level the impact is capped at the momentum flux joining the deposit (gamma_eff <=
    1, issue 26): below Fr = 3.82 Hübl's form is capped to it (``stages.hubl_capped``: at constant
    inflow; a hydrograph's rows move gamma_H), and equals Lo's at gamma >= 1 -- the two rows are
    then one model run (``stages.dynamic_runs`` runs it once), which the reader is told rather than
    left to find."""
    dyn = ev.plan.dynamic_mechanisms
    capped = hubl_capped(ev.inputs, ev.plan.level)     # the rule dynamic_runs acts on
    if not {"pile-up-lo2000", "pile-up-hubl2009"} <= set(dyn) or capped is None or not np.all(capped):
        return None
    fr = float(np.asarray(ev.froude_number()).reshape(-1)[0])
    gamma = float(scene.pressure_coefficient)
    same = "and so are the two rows" if gamma >= 1.0 else f"Lo's at gamma = {gamma:g} < 1 stays below it"
    return (f"at the dynamic level both pile-up forms push with the momentum flux of the debris joining the deposit "
            f"where theirs is larger; below Fr = {HUBL_UNIT_FROUDE:.2f} (here {fr:.2f}) Hübl's gamma_H = 5 Fr^-1.2 "
            f"= {5 * fr ** -1.2:.2f} > 1 is capped to it, {same}")


def assessment(scene: Scene, *, progress=None, threads: int = 1) -> Assessment:
    """The rows of :func:`assess`, as plain dicts (see there for the fields). At ``fidelity =
    "dem"`` one DEM run of the scene (``progress``: its callback) gives ``attrs["dem"]``."""
    level = Level.of(scene)
    if level.name == "dem":    # the [dem] table is checked before anything is computed
        from .dem import dem_spec
        dem_spec(scene, dict(scene.dem_table or {}))
    mmap = None
    if scene.mechanism_rule == "diagnosed":
        from .io import load_mechanism_map
        mmap = load_mechanism_map()
    ev = model.evaluate(model.plan(scene.inputs(), scene.mechanisms, level, mechanism_map=mmap), {})
    extras = ev.plan.dynamic_mechanisms
    rows = []
    for mech_id, r in ev.results.items():
        dyn = _dynamic_fields(ev, mech_id) if mech_id in extras else {}
        rows.append({**dyn,
            "mechanism": mech_id,
            "title": MECHANISMS[mech_id].title,
            "equations": MECHANISMS[mech_id].equations,
            "energy_kJ": float(np.asarray(r.energy).reshape(-1)[0]) / 1e3,
            "duration_s": _none_if_nan(np.asarray(r.duration).reshape(-1)[0]),
            "runup_height_m": None if r.runup_height is None else float(np.asarray(r.runup_height).reshape(-1)[0]),
            "limited_by": limit_names(np.asarray(r.limit).reshape(-1)[0]),
            **design_force(scene, mech_id, level, ev.forces[0].get(mech_id), dyn.get("peak_force_kN"),
                           dyn.get("capacity_exceeded")),
        })
    cols = COLUMNS[:-1] + (DYNAMIC_COLUMNS if extras else []) + FORCE_COLUMNS + ["governing"]
    for row in rows:
        for c in cols:
            row.setdefault(c, math.nan)
        row["governing"] = False
    energies = np.array([row["energy_kJ"] for row in rows], dtype=float)
    work = np.array([row["barrier_work_kJ"] for row in rows], dtype=float) if extras else np.zeros(len(rows))
    unfinished = [row["mechanism"] for row, e, w in zip(rows, energies, work)
                  if math.isnan(e) or (row["mechanism"] in extras and math.isnan(w))]
    if not np.isnan(energies).any():   # a NaN is not smaller than anything: no governing without all
        rows[int(np.argmax(energies))]["governing"] = True
    run = ev.run(0) if ev.plan.dynamic_mechanisms else None
    failed = [m for m in unfinished if run is not None and f"failed:{m}" in run
              and float(np.asarray(run[f"failed:{m}"]).reshape(-1)[0]) > 0]
    # outside the model's domain: the run finished but created more than the tolerance of its energy
    created = {m: float(np.asarray(run[f"created_share:{m}"]).reshape(-1)[0]) for m in unfinished
               if run is not None and f"created_share:{m}" in run
               and float(np.asarray(run[f"created_share:{m}"]).reshape(-1)[0]) > CREATED_TOLERANCE}
    attrs = {"unfinished": unfinished, "failed": failed, "created": created,
             "energy_height_m": float(ev.derived["energy_height_m"]),
             "held": scene.held, "fidelity": {**level.describe(), "reason": scene.fidelity_reason},
             "scene": scene.echo(), "warnings": [n.to_dict() for n in scene_notes(scene)]}
    same = _hubl_equals_lo(ev, scene)
    if same:
        attrs["fidelity"]["hubl_equals_lo"] = same
    if scene.hydrograph is not None:     # the energy height is of the hydrograph's own peak (issue 29)
        hv = scene.hydrograph
        k = int(np.argmax(hv.velocity))
        attrs["energy_height_basis"] = (f"the hydrograph's peak velocity, {float(hv.velocity[k]):.4g} m/s at "
                                        f"t = {float(hv.time[k]):g} s, its data row {k + 1}")
    if scene.mechanism_rule == "diagnosed":
        attrs["mechanism_rule"] = diagnosed(ev, {r["mechanism"]: r["energy_kJ"] for r in rows})
    if level.name == "dem":
        attrs["dem"] = dem_record(scene, progress=progress, threads=threads)
    return Assessment(rows, cols, attrs)


#: The fields of a DEM run that ``assess`` carries at the dem rung (the whole document is
#: ``flexbarrier dem --json``'s).
DEM_FIELDS = ("status", "diagnosed_mechanism", "criterion", "deposit_surface_angle_deg", "diagnosis_margin_deg",
              "deposit_depth_at_barrier_m", "fitted_bins", "diagnosis_status", "force_basis", "peak_force_kN",
              "final_force_kN", "force_filter", "max_deflection_m", "barrier_work_kJ", "retained_volume_m3",
              "overtopped_volume_m3", "front_velocity_m_s", "front_depth_m", "front_window", "particles",
              "material", "friction_angle_deg", "seed", "predictions", "provenance")


def dem_record(scene: Scene, *, progress=None, threads: int = 1) -> dict:
    """One DEM run of the scene's ``[dem]`` set-up (the dem rung, issue 15): the diagnosed
    mechanism and the barrier force the DEM measures, beside the closed forms' rows."""
    from . import dem
    doc = dem.run(scene, dict(scene.dem_table or {}), progress=progress, threads=threads)
    return {k: doc[k] for k in DEM_FIELDS}


def diagnosed(ev, energies: dict) -> dict:
    """``[model] mechanism_rule = "diagnosed"`` for one scene (issue 15), from its evaluation: the
    DEM's p(pile-up), its 90 % bootstrap band, and E_diag = p E_pile-up + (1 - p) E_run-up beside
    the maximum; outside the mechanism map's region p is None and E_diag the maximum, and the
    record says so."""
    mmap = ev.plan.mechanism_map
    x = ev.inputs
    args = (x["basal_friction_angle"], x["velocity"], x["depth"], x.get("path_angle", 0.0))
    p = float(ev.derived["pileup_probability"])
    lo, hi = (float(v) for v in mmap.band(*args))
    # a NaN energy (a mechanism not finished) stays NaN: neither it nor the blend is a number then
    maximum = float(np.max(list(energies.values())))
    e = float(ev.derived["energy_diagnosed_kJ"])
    rec = {"rule": "diagnosed", "pileup_probability": _none_if_nan(p), "pileup_probability_band_90": None
           if math.isnan(lo) else [lo, hi], "energy_diagnosed_kJ": e, "energy_maximum_kJ": maximum,
           "inputs": {"friction_angle_deg": float(args[0]), "froude_number": float(ev.froude_number()),
                      "path_angle_deg": float(args[3])},
           "region": mmap.region, "source": mmap.source, "map_error": mmap.error}
    row = model.peak_row(x, ev.plan.level)[2]
    if row is not None:       # the hydrograph's own peak, at a stated row (issue 29)
        rec["inputs"]["froude_basis"] = f"the hydrograph's peak velocity, its data row {row}"
    if not math.isnan(p):    # one event has one mechanism: the two energies it may have, and how likely each is
        pile = max(float(np.asarray(ev.energy_kJ(m)).reshape(-1)[0]) for m in PILEUP_FORMS if m in energies)
        rec["mixture"] = {"pile-up": {"probability": p, "energy_kJ": pile},
                          "run-up": {"probability": 1.0 - p, "energy_kJ": float(energies["run-up"])},
                          "note": "the event is one or the other; energy_diagnosed_kJ (their blend) is deprecated"}
    if math.isnan(p):
        r = mmap.region
        rec["message"] = ("outside the mechanism map (fitted on phi {0[0]:g}-{0[1]:g} deg, Fr {1[0]:.2g}-{1[1]:.2g}, "
                          "theta {2[0]:g}-{2[1]:g} deg, theta - phi >= {3:g} deg): the maximum of the mechanisms is "
                          "used").format(r["friction_angle_deg"], r["froude_number"], r["path_angle_deg"],
                                         r.get("path_minus_friction_deg_min", 0.0))
    return rec


def assess(scene: Scene) -> "pandas.DataFrame":  # noqa: F821 (pandas is imported on use)
    """Evaluate the mechanisms the scene asks for.

    Returns
    -------
    pandas.DataFrame
        One row per mechanism, in the scene's order, with ``energy_kJ``,
        ``duration_s`` (None for the lumped mass), ``runup_height_m`` (the deposit
        height of eq. 6.18 at the duration used; None where not applicable),
        ``limited_by`` (None, "volume", "lumped-mass" or "barrier-height") and a
        boolean ``governing`` (largest energy; the first on a tie). At the dynamic level
        the pile-up rows also carry ``barrier_work_kJ`` (the work the barrier absorbs in the
        Section 7 model), ``peak_force_kN``, ``max_deflection_m`` and ``capacity_exceeded``;
        ``energy_kJ`` stays the report's E_B, so that ``governing`` compares like with like.
        ``attrs`` holds ``energy_height_m`` (U0^2/2g), ``held``, ``fidelity`` (the level of
        the ladder used, and why) and the scene echo.

    Examples
    --------
    >>> from flexbarrier import Scene, assess
    >>> s = Scene(volume=300, density=1800, velocity=9, depth=0.5, discharge=13.5,
    ...           basal_friction_angle=11, deposit_angle=11, path_angle=0)
    >>> df = assess(s)
    >>> df.loc[df.governing, "mechanism"].item(), round(df.loc[df.governing, "energy_kJ"].item())
    ('pile-up-lo2000', 2322)
    """
    return assessment(scene).frame()


def _record(row: dict) -> dict:
    def clean(v):
        if v is None or (isinstance(v, float) and math.isnan(v)):
            return None
        return v.item() if hasattr(v, "item") else v
    keys = ["mechanism", "title", "equations", "energy_kJ", "duration_s", "runup_height_m", "limited_by"]
    keys += [k for k in DYNAMIC_COLUMNS if k in row and not _missing(row[k])]
    keys += FORCE_COLUMNS
    return {k: clean(row[k]) for k in keys}


def _missing(v):
    return v is None or (isinstance(v, float) and math.isnan(v))


def assessment_record(df) -> dict:
    """The JSON form of :func:`assess` (a DataFrame) or :func:`assessment`: mechanisms, governing
    record, energy height, scene."""
    rows = df.rows if isinstance(df, Assessment) else df.to_dict("records")
    mechanisms = [_record(row) for row in rows]
    gov = np.flatnonzero([bool(row["governing"]) for row in rows])
    forces = [m["design_force_kN"] for m in mechanisms]
    known = [i for i, f in enumerate(forces) if f is not None]
    out = {
        "mechanisms": mechanisms,
        "governing": mechanisms[int(gov[0])] if gov.size else None,
        "governing_force": mechanisms[max(known, key=lambda i: forces[i])] if known else None,
        "energy_height_m": df.attrs["energy_height_m"],
        "held": df.attrs["held"],
        "fidelity": df.attrs["fidelity"],
        "scene": df.attrs["scene"],
    }
    if "mechanism_rule" in df.attrs:
        out["mechanism_rule"] = df.attrs["mechanism_rule"]
    if "dem" in df.attrs:
        out["dem"] = df.attrs["dem"]
    if df.attrs.get("warnings"):
        out["warnings"] = df.attrs["warnings"]
    if df.attrs.get("energy_height_basis"):
        out["energy_height_basis"] = df.attrs["energy_height_basis"]
    if df.attrs.get("unfinished"):
        out["unfinished"] = list(df.attrs["unfinished"])
        failed = df.attrs.get("failed") or []
        created = df.attrs.get("created") or {}
        late = [m for m in df.attrs["unfinished"] if m not in failed and m not in created]
        why = ([f"{', '.join(late)} did not finish within model.duration = {df.attrs['scene']['duration']:g} s "
                "(raise model.duration)"] if late else []) + \
              ([f"{', '.join(failed)} could not be integrated on (the integrator failed, or the deposit chatters "
                "between sticking and sliding: a longer model.duration would not finish it; an extreme damping "
                "or mass?)"] if failed else []) + \
              ([f"{', '.join(created)} created {', '.join(f'{s:.1%}' for s in created.values())} of the energy "
                "in (the flow cannot pay for lifting the deposit it builds: outside the Section 7 model's domain, "
                "undefined; energy_ledger_kJ shows the shortfall)"] if created else [])
        out["message"] = "; ".join(why) + ": no governing mechanism"
    from .documents import AssessDocument  # here: `flexbarrier assess` without --json does not build the classes
    return AssessDocument(**out)
