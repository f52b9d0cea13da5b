"""The JSON of every command, in one place (issue 11): one frozen document class per command.

Each job builds its document and returns it (issue 25): a read-only mapping over its
``to_dict()`` -- ``doc["selected"]`` and ``dict(doc)`` work as on the dict the jobs returned
before -- with ``to_frame()`` (its main table) and ``text()`` (what the CLI prints without
``--json``); the CLI prints one or the other, and writes the JSON. The fields below are the
top-level keys of the JSON, in the order they are written; a field left at :data:`ABSENT` is
not written (a key that only some runs have -- ``stopped``, ``undefined``, ``warning``...),
while ``None`` is written as ``null`` (a value that is not known, e.g. no barrier selected).
Nested records are described where they are made (the ``flexbarrier.jobs`` helpers named in
each field's comment).

The documents are members of the result family (:class:`reliability.results.Result`): each has a
``status`` ("complete"; "stopped" where a time budget or a stopping target ended the run) and a
``message``, read from its own fields -- the JSON carries them already (``stopped``,
``warning``, ``message``), so ``to_dict()`` does not repeat them.

A key added to a job's JSON without being declared here fails that job (the constructor
refuses unknown keys): the schema cannot drift from this file. Contract: keys are added, never
renamed or dropped without a deprecation (CONTRIBUTING.md, CHANGELOG.md).
"""

from __future__ import annotations

import math
from abc import abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, fields
from functools import cached_property

from reliability.results import Result, jsonable

__all__ = ["ABSENT", "dumps", "Document", "AssessDocument", "MarchDocument", "SimulateDocument", "SensitivityDocument",
           "CalibrateDocument", "SelectDocument", "DemDocument", "RiskDocument", "DOCUMENTS"]


def _json_default(o):
    if hasattr(o, "item"):
        return o.item()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def _finite(obj):
    """Replace non-finite floats by None so the JSON is standard."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, Mapping):    # a dict, or a job's document (a mapping over its JSON)
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    return obj


def dumps(obj) -> str:
    """The JSON the commands print and write: standard JSON (a non-finite number is null)."""
    import json
    return json.dumps(_finite(obj), indent=2, default=_json_default, allow_nan=False)


class _Absent:
    """The value of a key a document leaves out (distinct from None, which is written as null)."""

    __slots__ = ()

    def __repr__(self):
        return "ABSENT"

    def __bool__(self):
        return False


ABSENT = _Absent()


class _Keys:
    """``Document.keys()`` on the class: every top-level key the JSON may have, in order;
    ``doc.keys()`` on a document: the keys it has (a mapping's own)."""

    def __get__(self, doc, cls):
        if doc is None:
            return lambda: [f.name for f in fields(cls)]
        return doc._json.keys


class Document(Result, Mapping):
    """Base of the command documents: ``to_dict()`` is the command's JSON, key for key, and the
    document reads as that dict (a read-only :class:`~collections.abc.Mapping`)."""

    SUCCESS = ("complete", "stopped")
    keys = _Keys()

    def to_dict(self) -> dict:
        return {f.name: jsonable(v) for f in fields(self) if (v := getattr(self, f.name)) is not ABSENT}

    @cached_property
    def _json(self) -> dict:
        return self.to_dict()

    def __getitem__(self, key):
        return self._json[key]

    def __iter__(self):
        return iter(self._json)

    def __len__(self):
        return len(self._json)

    def __eq__(self, other):
        return dict(self) == dict(other) if isinstance(other, Mapping) else NotImplemented

    __hash__ = None

    def notes(self) -> list[str]:
        """The document's one-line notes (undefined samples, the model's domain, a stopped run, a
        surrogate or mechanism-map warning), as the CLI prints them after the text."""
        found = [w["message"] for w in self.get("warnings") or []
                 if w.get("key") != "calibrate"]      # calibrate's own is its text's warning line
        found += [(self.get("undefined") or {}).get("message"), (self.get("domain") or {}).get("message"),
                 (self.get("stopped") or {}).get("message"),
                 (self.get("fidelity") or {}).get("surrogate_warning"),
                 (self.get("mechanism_rule") or {}).get("message")]
        return [f"note: {m}" for m in found if m]

    def text(self, title: str | None = None, **how) -> str:
        """What ``flexbarrier <command>`` prints without ``--json`` (``title``: the study's name or
        file, by default the document's own), its notes after it."""
        return "\n".join([self._text(title or self._title(), **how), *self.notes()])

    def _title(self) -> str:
        return self.get("study") or "study"

    @abstractmethod
    def _text(self, title: str, **how) -> str:
        """The document's text without its notes (every command's document has one)."""


class _Stated:
    """``status`` and ``message`` of a document read off its ``stopped`` and ``warning`` fields."""

    __slots__ = ()

    @property
    def status(self) -> str:
        return "stopped" if getattr(self, "stopped", ABSENT) else "complete"

    @property
    def message(self) -> str:
        stopped = getattr(self, "stopped", ABSENT)
        return (stopped or {}).get("message", "") or getattr(self, "warning", None) or ""


# ---------------------------------------------------------------------- the documents' text
#: How the rare-event methods are named in the jobs' text.
METHOD_NAMES = {"subset": "subset simulation", "is": "importance sampling"}


def _bound(x, spec=".3f") -> str:
    """An interval's end; an infinite one is open (the samples cannot see that far)."""
    if x is None or not math.isfinite(x):
        return "open"
    return quantity(x) if spec == "quantity" else (sig(x) if spec == "sig" else format(x, spec))


def sig(x, digits: int = 4) -> str:
    """``x`` to ``digits`` significant figures, grouped, without an exponent between 1e-3 and 1e9
    (``.4g`` printed 20,000 kJ as "2e+04", issue 29)."""
    if x is None or not math.isfinite(x):
        return "open" if x is not None and x > 0 else str(x)
    if x == 0:
        return "0"
    mag = math.floor(math.log10(abs(x)))
    if -3 <= mag < 9:
        return f"{x:,.{max(digits - 1 - mag, 0)}f}"
    return f"{x:.{digits - 1}e}"


def plain(x, digits: int = 4) -> str:
    """``x`` as a calculation writes its substitutions: :func:`sig` (``digits`` significant figures,
    the whole integer part above them) without its trailing zeros (0.5, 13.5, 15,000,000, 1,111,111;
    ``.4g`` printed 1.5e+07 and 1.111e+06); inf and nan as such (V/Q0 = 300 / 0 = inf s)."""
    if x is None or not math.isfinite(x):
        return str(x) if x is None else f"{x:g}"
    mantissa, e, exponent = sig(x, digits).partition("e")
    if "." in mantissa:
        mantissa = mantissa.rstrip("0").rstrip(".")
    return mantissa + e + exponent


def fixed(x, decimals: int) -> str:
    """``x`` grouped at the source's ``decimals`` (2,322.5 kJ as Appendix A prints it), with more
    where fewer would leave under 3 significant figures (0.79 kJ is "0.790", not "0.8")."""
    if x is None or not math.isfinite(x):
        return "open" if x is not None and x > 0 else str(x)
    if x != 0:
        decimals = max(decimals, 2 - math.floor(math.log10(abs(x))))
    return f"{x:,.{decimals}f}"


def quantity(x) -> str:
    """An engineering quantity as the texts print it (issue 29): to the unit, grouped, at 1,000 and
    above (E_B to the kJ, forces to the kN), else 3 significant figures (0.79 kJ is not "1 kJ")."""
    if x is None or not math.isfinite(x):
        return "open" if x is not None and x > 0 else str(x)
    if abs(x) >= 1000:
        return f"{x:,.0f}"
    return sig(x, 3)


def prob(x, digits: int = 3) -> str:
    """A probability as the texts print it (issue 29): ``digits`` significant figures, in scientific
    notation below 10^-3 (4.80e-05, not 0.000048), fixed above (0.293); 0 and 1 as such."""
    if x is None or not math.isfinite(x):
        return str(x)
    if x == 0 or x == 1:
        return f"{x:.0f}"
    if abs(x) < 1e-3:
        return f"{x:.{digits - 1}e}"
    return f"{x:.{digits}g}"


def prob_interval(p, lo, hi) -> tuple:
    """``p`` and its interval [lo, hi] by :func:`prob`, at 3 significant figures, or more (up to 6)
    where fewer would print two different numbers alike (0.99965 [0.99951, 0.99978] is "0.9996
    [0.9995, 0.9998]", not "1.00 [1.00, 1.00]"). Rounding to significant figures is monotone, so
    the printed estimate is never outside its printed interval."""
    values = (p, lo, hi)
    for digits in range(3, 7):
        out = tuple(prob(v, digits) for v in values)
        if all(out[i] != out[j] for i, j in ((0, 1), (0, 2), (1, 2)) if values[i] != values[j]):
            break
    return out


def _text_table(header, rows) -> str:
    """Columns right-justified and joined by one space (as pandas' ``to_string(index=False)``)."""
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(header)]
    return "\n".join(" ".join(c.rjust(w) for c, w in zip(line, widths)) for line in [header, *rows])


def _assess_table(doc) -> str:
    """The mechanisms' table of ``flexbarrier assess``, the governing one starred."""
    rows_in = doc["mechanisms"]
    extra = [c for c in ("barrier_work_kJ", "peak_force_kN", "max_deflection_m", "capacity_exceeded")
             if any(c in r for r in rows_in)]
    gov = (doc.get("governing") or {}).get("mechanism")

    def fmt(v, decimals):
        return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else fixed(v, decimals)
    header = [" ", "mechanism", "energy_kJ", "duration_s", "runup_height_m", "limited_by", "design_force_kN",
              *extra]
    rows = []
    for r in rows_in:
        line = ["*" if r["mechanism"] == gov else "", r["mechanism"], fmt(r["energy_kJ"], 1),
                fmt(r["duration_s"], 2), fmt(r["runup_height_m"], 2),
                r["limited_by"] if isinstance(r["limited_by"], str) else "-", fmt(r["design_force_kN"], 1)]
        line += [fmt(r.get(c), 2) for c in extra[:3]]
        if "capacity_exceeded" in extra:
            v = r.get("capacity_exceeded")
            line.append("-" if not isinstance(v, bool) else ("yes" if v else "no"))
        rows.append(line)
    return _text_table(header, rows)


def _ledger_line(mechanism, led) -> str:
    """One mechanism's energy ledger (issue 26): what came in, where it went, what was created."""
    def kj(t):
        v = led.get(t)
        return "-" if v is None else quantity(v)
    went = ("barrier_work", "deposit_dissipation", "friction", "damping", "merge_loss", "deposition_potential",
            "overtopped_kinetic", "spilled_potential", "remaining_kinetic")
    return (f"energy ledger, {mechanism} [kJ]: in {kj('kinetic_arrived')} kinetic + {kj('potential_released')} "
            "potential released; to " + ", ".join(f"{t.replace('_', ' ')} {kj(t)}" for t in went)
            + f"; created {kj('created')}")


def _assess_text(doc, title) -> str:
    sc = doc["scene"]
    q0 = sc["discharge"] if sc.get("discharge") is not None else sc["velocity"] * sc["depth"] * sc["width"]
    lines = [f"{title}: {doc['held']} held, Q0 = {plain(q0, 6)} m^3/s",
             f"fidelity: {sc['fidelity']} ({sc['fidelity_reason']})"]
    if sc["defaults"]:
        lines.append("defaults used: " + ", ".join(f"{d} = {sc[d]}" for d in sc["defaults"]))
    lines += ["", _assess_table(doc), ""]
    if doc.get("unfinished"):
        lines.append(f"governing: none -- {doc['message']}")
    else:
        gov = doc["governing"]
        lines.append(f"governing (*): {gov['mechanism']}, E_B = {fixed(gov['energy_kJ'], 1)} kJ")
    g = doc.get("governing_force")
    lines.append(f"governing force: {g['mechanism']}, {fixed(g['design_force_kN'], 1)} kN ({g['design_force_basis']})"
                 if g else f"design force: none ({doc['mechanisms'][0]['design_force_basis']})")
    for r in doc["mechanisms"]:
        led = r.get("energy_ledger_kJ")
        if isinstance(led, dict):
            lines.append(_ledger_line(r["mechanism"], led))
    d = doc.get("mechanism_rule")
    if d and d["pileup_probability"] is None:
        lines.append(f"diagnosed mechanism: none -- {d['message']}")
    elif d:
        p_, lo, hi = prob_interval(d["pileup_probability"], *(d["pileup_probability_band_90"] or (math.nan,) * 2))
        mix = d.get("mixture")
        err = d.get("map_error") or {}
        either = (f"the event piles up ({fixed(mix['pile-up']['energy_kJ'], 1)} kJ) or runs up "
                  f"({fixed(mix['run-up']['energy_kJ'], 1)} kJ)" if mix
                  else f"E_diag = {fixed(d['energy_diagnosed_kJ'], 1)} kJ")
        lines.append(f"diagnosed (DEM mechanism map, {err.get('misclassified_leave_one_out', '?')} of "
                     f"{err.get('runs', '?')} runs misclassified in leave-one-out): p(pile-up) = "
                     f"{p_} [90 %: {lo}, {hi}]: {either}; the maximum "
                     f"{fixed(d['energy_maximum_kJ'], 1)} kJ")
    d = doc.get("dem")
    if d:
        lines.append(f"DEM (Section 4, {d['particles']:,} particles, {d['provenance']['wall_time_s']:.0f} s): "
                     f"{d['diagnosed_mechanism'] or 'no deposit to judge'}; barrier force peak "
                     f"{quantity(d['peak_force_kN'])} kN, at the end {quantity(d['final_force_kN'])} kN; "
                     f"status {d['status']}")
    lines.append(f"energy height U0^2/2g = {fixed(doc['energy_height_m'], 2)} m"
                 + (f" ({doc['energy_height_basis']})" if doc.get("energy_height_basis") else ""))
    return "\n".join(lines)


def _simulate_text(doc, title) -> str:
    e = doc["outputs"]["energy_kJ"]
    subset = doc.get("method") == "subset"
    how = (f"subset simulation, {doc['samples']:,} model runs ({doc['samples_per_level']:,} per level)" if subset
           else f"{doc['samples']:,} samples")
    band = "[95 % interval, CoV]" if subset else "[95 % Clopper-Pearson]"

    def ex_line(r, unit):
        # the estimate and its interval by one rule (".3g" printed 0.9997 in [1, 1], issue 29); with no
        # sample beyond the level, the two-sided interval's end and the one-sided bound, each named
        p_, lo, hi = prob_interval(r["probability"], r["ci_low"], r["ci_high"])
        cov = f"  CoV {r['cov']:.2f}" if subset and math.isfinite(r["cov"]) else ""
        return (f"  {r['level']:>8,.0f} {unit}  {p_}  [{lo}, {hi}]{cov}"
                + (f"  (none exceeded: P <= {prob(r['upper_bound'])} one-sided 95 %)" if r["probability"] == 0
                   else ""))
    lines = [f"{title}: {how}, seed {doc['seed']}, {doc['held']} held",
             f"governing E_B: mean {quantity(e['mean'])} kJ (s.e. {sig(e['mean_se'], 2)}), std {quantity(e['std'])} "
             f"kJ; nominal {fixed(doc['nominal_energy_kJ'], 1)} kJ",
             "quantiles [kJ]: " + ", ".join(f"{p}: {quantity(v)}" for p, v in e["quantiles"].items()),
             "", f"P(E_B > level)  {band}"]
    lines += [ex_line(r, "kJ") for r in e["exceedance"]]
    if doc.get("at_targets"):
        lines += ["", "design values at the study's targets (95 % interval):"]
        for r in doc["at_targets"]:
            what = "E_B" if r["output"] == "energy_kJ" else "design force"
            lines.append(f"  P = {prob(r['target'])}: {what} {quantity(r['value'])} {r['unit']} "
                         f"[{_bound(r['ci_low'], 'quantity')}, {_bound(r['ci_high'], 'quantity')}]")
    f = doc["outputs"].get("design_force_kN")
    cap = doc["outputs"].get("capacity_exceeded")
    if f is not None and cap is not None and cap["exceedance"]:   # said first (issue 26)
        r = cap["exceedance"][0]
        p_, lo, hi = prob_interval(r["probability"], r["ci_low"], r["ci_high"])
        lines += ["", f"capacity exceeded in {p_} of samples [{lo}, "
                      f"{hi}]: those have no design force (a locked-up net's reaction is a failure, "
                      "not a load to design for)"]
    for m, rec in (doc.get("energy_ledger_kJ") or {}).items():   # where the energy went, on average (issue 26)
        means = {t: (v["mean"] if rec["samples"] else None) for t, v in rec["terms"].items()}
        lines.append(_ledger_line(m, means).replace("energy ledger,", f"mean energy ledger over {rec['samples']:,} "
                                                    "defined samples,", 1))
    if f is not None:
        lines += ["", f"design force: mean {quantity(f['mean'])} kN (s.e. {sig(f['mean_se'], 2)}); quantiles [kN]: "
                  + ", ".join(f"{p}: {quantity(v)}" for p, v in f["quantiles"].items())]
        named = {r["force_capacity_kN"]: r["name"] for r in doc.get("force_capacity", [])}
        lines.append(f"P(design force > level)  {band}")
        for r in f["exceedance"]:
            who = f"  ({named[r['level']]}'s force capacity)" if r["level"] in named else ""
            lines.append(ex_line(r, "kN") + who)
    return "\n".join(lines + ["", doc["caveat"]])


def _own_warnings(doc) -> list:
    """The job's own warnings (the plausibility notes are printed as notes)."""
    if doc.get("warnings"):
        return [w for w in doc["warnings"] if w.get("key") == "calibrate"]
    return [{"message": doc["warning"]}] if doc.get("warning") else []


def _sensitivity_text(doc, title) -> str:
    lines = [f"{title}: Sobol indices of {doc['output']}"]
    if doc["indices"]:
        lines.append(f"({doc['n_calls']:,} model runs, base N {doc['base_N']}, {doc['ci_method']})")
        lines.append(f"{'input':24s} {'S1':>14s} {'ST':>14s}")
        for r in doc["indices"]:
            lines.append(f"{r['input']:24s} {r['S1']:6.3f} +- {r['S1_conf']:5.3f} "
                         f"{r['ST']:6.3f} +- {r['ST_conf']:5.3f}")
    return "\n".join(lines + ["", doc["summary"]])


def _calibrate_text(doc, title) -> str:
    y = "E_B" if doc["output"] == "energy_kJ" else doc["output"]
    unit = doc["unit"]
    runs = (f"{METHOD_NAMES[doc['method']]}, {doc['samples']:,} model runs" if doc.get("method") in METHOD_NAMES
            else f"{doc['samples']:,} samples")
    return (f"{title}: target P = {prob(doc['target'])} (beta = {doc['beta']:.3f}), {runs}\n"
            f"nominal {y} {quantity(doc['nominal_value'])} {unit}; design {y} {quantity(doc['design_value'])} {unit} "
            f"[{quantity(doc['design_value_ci'][0])}, {_bound(doc['design_value_ci'][1], 'quantity')}]\n"
            f"design factor F = {doc['design_factor']:.3f} [{doc['ci'][0]:.3f}, {_bound(doc['ci'][1])}]; "
            f"velocity factor k = {doc['velocity_factor']:.3f}"
            + "".join(f"\nwarning: {w['message']}" for w in _own_warnings(doc)))


def _select_text(doc, title) -> str:
    how = (f" ({METHOD_NAMES[doc['method']]}, {doc['samples']:,} model runs)" if doc.get("method") in METHOD_NAMES
           else f" ({doc['samples']:,} samples)")
    lines = [f"{title}: target P = {prob(doc['target'])}, judged on {doc['judged_on']}{how}",
             f"{'barrier':24s} {doc['rating'] + ' kJ':>8s} {'H m':>5s} {'P(fail)':>10s} {'upper 95%':>10s}  "
             f"{'mostly by':12s}"]
    for r in doc["candidates"]:
        h = fixed(r["height_m"], 1) if r["height_m"] else "-"
        lines.append(f"{r['name']:24s} {quantity(r['energy_rating_kJ']):>8s} {h:>5s} {prob(r['probability']):>10s} "
                     f"{prob(r['upper_bound_95']):>10s}  {_mostly(r):12s}"
                     f"{'  <- selected' if doc['selected'] and r['name'] == doc['selected']['name'] else ''}")
    lines.append("")
    if doc["skipped"]:
        how = "open-ended: --open-rating KJ gives one" if doc["rating"] == "MEL" else "not declared in the catalogue"
        lines.append(f"left out (no {doc['rating']} value; {how}): {', '.join(doc['skipped'])}")
    lines.append(f"selected: {doc['selected']['name']}" if doc["selected"] else doc["message"])
    return "\n".join(lines + [doc["caveat"]])


def _mostly(row) -> str:
    """The failure mode with the largest probability, with it (issue 29: why a barrier fails)."""
    modes = {m: v["probability"] for m, v in (row.get("by_mode") or {}).items() if v and m != "union"}
    if not modes or max(modes.values()) == 0:
        return "-"
    m = max(modes, key=modes.get)
    return f"{m} {prob(modes[m])}"


#: The columns of the march's rows, per mechanism (those of the report's Tables B1/B2).
_MARCH_COLUMNS = {
    "pile-up-lo2000": ["deposit_volume_m3", "deposit_mass_kg", "basal_resistance_kN", "impact_force_kN",
                       "energy_kJ", "design_energy_kJ"],
    "run-up": ["deposit_height_m", "deposit_length_m", "impact_velocity_m_s", "energy_step_kJ", "energy_kJ"],
}
_MARCH_COLUMNS["pile-up-hubl2009"] = _MARCH_COLUMNS["pile-up-lo2000"]


def _march_frame(result):
    import pandas as pd  # on use (issue 12)
    cols = [c for c in _MARCH_COLUMNS[result.mechanism] if c in result.columns]
    if result.mechanism == "run-up" and "energy_step_kJ" not in result.columns:
        cols.insert(3, "energy_rate_kW")
    df = pd.DataFrame({"time_s": result.time, **{c: result.columns[c] for c in cols}})
    df["after_impact"] = result.after_impact
    return df


def _march_text(doc, title, source=None) -> str:
    """The march's rows as Tables B1/B2 print them (masses to the kg, the rest to 2 decimals)."""
    import pandas as pd  # on use (issue 12)
    shown = pd.DataFrame(doc["rows"])
    for c in shown.columns:
        if c.endswith("_kg"):
            shown[c] = [f"{v:.0f}" for v in shown[c]]
        elif c != "after_impact":
            shown[c] = ["--" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.2f}"
                        for v in shown[c]]
    shown["after_impact"] = ["after" if v else "" for v in shown["after_impact"]]
    src = source or ("the hydrograph" if doc["inflow"] == "hydrograph" else "constant inflow")
    return "\n".join([f"{title}: {doc['mechanism']}, {src}, scheme {doc['scheme']}, dt = {doc['dt_s']:g} s", "",
                      shown.to_string(index=False), "",
                      f"design energy {doc['design_energy_kJ']:,.2f} kJ at t = {doc['duration_s']:.3f} s"
                      + (f", run-up height {doc['runup_height_m']:.2f} m" if doc["runup_height_m"] is not None
                         else ""),
                      f"status: {doc['status']} ({doc['message']})"])


def _dem_text(doc, title) -> str:
    mech = doc["diagnosed_mechanism"] or "none (no deposit to judge)"
    ang = doc["deposit_surface_angle_deg"]
    shown = "n/a" if ang is None else f"{ang:+.1f}"
    u, h = doc["front_velocity_m_s"], doc["front_depth_m"]
    status = doc.get("diagnosis_status")
    if status == "marginal":
        m, d = doc["diagnosis_margin_deg"], doc["deposit_depth_at_barrier_m"]
        where = "no surface could be fitted" if m is None else f"{m:+.1f} deg from the criterion's line"
        mech += (f" -- MARGINAL: {where}, the deposit "
                 f"{'n/a' if d is None else f'{d:.2f} m'} deep at the barrier, its surface fitted over "
                 f"{doc['fitted_bins']} bins of 0.5 m (within 2 deg, under 3 particle diameters deep or under 5 "
                 "bins long is too close to tell)")
    lines = [f"diagnosed mechanism: {mech} (deposit surface {shown} deg from the horizontal; {doc['criterion']})",
             f"status: {doc['status']}; {doc['particles']} particles of {doc['material']} debris, seed {doc['seed']}, "
             f"{doc['provenance']['wall_time_s']:.0f} s of wall time",
             f"front at the gauge: U = {u if u is None else round(u, 2)} m/s, h = {h if h is None else round(h, 2)} m",
             f"barrier force: peak {quantity(doc['peak_force_kN'])} kN, at the end "
             f"{quantity(doc['final_force_kN'])} kN ({doc['force_filter']}); {doc['force_basis']}"]
    pr = doc.get("predictions")
    if pr:
        dyn = pr.get("dynamic_peak_force_kN")
        lines.append(f"for the same front: Lo (gamma 1) {quantity(pr['lo2000_gamma1_kN'])} kN, "
                     f"Hubl {quantity(pr['hubl2009_kN'])} kN, dynamic model "
                     f"{'n/a' if dyn is None else quantity(dyn) + ' kN'}")
    lines.append(f"volumes (bulk): released {fixed(doc['released_volume_m3'], 1)} m^3, "
                 f"retained {fixed(doc['retained_volume_m3'], 1)}, overtopped {fixed(doc['overtopped_volume_m3'], 1)}, "
                 f"in flight {fixed(doc['in_flight_volume_m3'], 1)}")
    if doc["max_deflection_m"] is not None:
        lines.append(f"barrier: max deflection {doc['max_deflection_m']:.3f} m, "
                     f"work {quantity(doc['barrier_work_kJ'])} kJ")
    return "\n".join(lines)


def _frame(rows):
    import pandas as pd  # on use (issue 12)
    return pd.DataFrame(rows)


@dataclass(frozen=True, kw_only=True, eq=False)
class AssessDocument(Document):
    """``flexbarrier assess --json``: the deterministic assessment of one scene."""

    SUCCESS = ("complete",)

    mechanisms: list           # one record per mechanism (flexbarrier.assessment._record): energy_kJ, duration_s, ...
    governing: dict | None     # the mechanism record with the largest E_B (null where one is NaN)
    governing_force: dict | None  # the mechanism record with the largest design force (null: none known)
    energy_height_m: float     # U0^2 / 2g [m] (with a hydrograph, of its peak velocity)
    held: list                 # the flow quantities the scene holds (the others are derived)
    fidelity: dict             # the level run and why (Level.describe)
    scene: dict                # the scene's inputs as read
    mechanism_rule: dict = ABSENT   # [model] mechanism_rule = "diagnosed" (flexbarrier.assessment.diagnosed)
    dem: dict = ABSENT              # fidelity = "dem": one DEM run's record (flexbarrier.assessment.DEM_FIELDS)
    unfinished: list = ABSENT       # mechanisms whose dynamic run did not finish within model.duration
    energy_height_basis: str = ABSENT   # with a hydrograph: the row whose velocity the energy height is of
    message: str = ABSENT           # why there is no governing mechanism
    warnings: list = ABSENT     # implausible values, each {key, value, rule, message} (flexbarrier.plausibility)

    @property
    def status(self) -> str:
        return "unfinished" if self.unfinished else "complete"

    def _title(self) -> str:
        return f"Scene {self['scene'].get('name')!r}"

    def _text(self, title: str) -> str:
        return _assess_text(self, title)

    def notes(self) -> list[str]:
        """Its implausible values and what the dynamic level says of its two pile-up forms (the rest --
        the mechanism rule, the DEM run -- is in its text)."""
        same = (self.get("fidelity") or {}).get("hubl_equals_lo")
        return [f"note: {w['message']}" for w in self.get("warnings") or []] + ([f"note: {same}"] if same else [])

    def to_frame(self):
        """One row per mechanism: E_B, duration, run-up height, design force..."""
        return _frame(self["mechanisms"])


@dataclass(frozen=True, kw_only=True, eq=False)
class MarchDocument(Document):
    """``flexbarrier march --json``: the time-marching solution of Appendix B, row by row."""

    SUCCESS = ("complete",)

    mechanism: str
    scheme: str
    dt_s: float
    t_max_s: float
    rows: list                 # one record per time step (the columns of the report's Tables B1/B2)
    design_energy_kJ: float
    duration_s: float
    runup_height_m: float | None
    status: str                # "complete" or "t_max reached"
    message: str
    warnings: list
    inflow: str                # "constant" or "hydrograph"

    @classmethod
    def of(cls, result, hydrograph: bool) -> "MarchDocument":
        """The document of a :func:`~flexbarrier.march` result kept with its rows (``series=True``)."""
        rows = [{k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in rec.items()}
                for rec in _march_frame(result).to_dict(orient="records")]
        return cls(mechanism=result.mechanism, scheme=result.scheme, dt_s=result.dt, t_max_s=result.t_max,
                   rows=rows, design_energy_kJ=result.design_energy / 1e3, duration_s=result.duration,
                   runup_height_m=result.runup_height, status=result.status, message=result.message,
                   warnings=list(result.warnings), inflow="hydrograph" if hydrograph else "constant")

    def _title(self) -> str:
        return "march"

    def _text(self, title: str, source: str | None = None) -> str:
        """``source``: how to name the inflow (e.g. its file)."""
        return _march_text(self, title, source)

    def notes(self) -> list[str]:
        """None: the march's warnings go to stderr as they arise."""
        return []

    def to_frame(self):
        """The march's rows (the columns of the report's Tables B1/B2)."""
        return _frame(self["rows"])


@dataclass(frozen=True, kw_only=True, eq=False)
class SimulateDocument(_Stated, Document):
    """``flexbarrier simulate --json``: exceedance curves of E_B, the heights and the design force."""

    study: str
    method: str                # "sampling" or "subset"
    samples: int               # model runs
    samples_per_level: int = ABSENT   # method "subset"
    seed: int
    sampler: str
    held: list
    fidelity: dict             # flexbarrier.jobs.records._fidelity (+ surrogate_tail_check)
    outputs: dict              # per output: flexbarrier.jobs.records._output_record / rare_routes._subset_record
    mechanisms: dict           # per mechanism: the record of its E_B
    nominal_energy_kJ: float
    caveat: str
    inputs: dict               # the study's uncertain inputs, echoed
    seeds: str = ABSENT        # method "subset": which seed each output ran on
    undefined: dict = ABSENT   # samples with a NaN output (flexbarrier.jobs.undefined_note)
    stopped: dict = ABSENT     # the run ended early (flexbarrier.jobs.engine.stopped_record)
    domain: dict = ABSENT      # samples outside the model's domain (flexbarrier.jobs.simulate._domain)
    mechanism_rule: dict = ABSENT   # [model] mechanism_rule = "diagnosed"
    at_targets: list = ABSENT       # the design values at the study's target probabilities (jobs.simulate._at_targets)
    force_capacity: list = ABSENT   # P(design force > each catalogue force capacity)
    energy_ledger_kJ: dict = ABSENT   # the dynamic level: each ledger term's mean per mechanism (issue 26)
    warnings: list = ABSENT     # implausible values, each {key, value, rule, message} (flexbarrier.plausibility)
    provenance: dict

    def to_frame(self):
        """The exceedance rows of every output: output, level, probability, interval."""
        return _frame([{"output": name, **r} for name, rec in self["outputs"].items() for r in rec["exceedance"]])

    def _text(self, title: str) -> str:
        return _simulate_text(self, title)


@dataclass(frozen=True, kw_only=True, eq=False)
class SensitivityDocument(_Stated, Document):
    """``flexbarrier sensitivity --json``: Sobol indices of one output."""

    study: str
    output: str
    seed: int
    fidelity: dict
    indices: list              # one record per input: input, S1, S1_conf, ST, ST_conf
    variance: float = ABSENT   # 0.0 where the output does not vary (then nothing else was run)
    ci_method: str = ABSENT
    n_calls: int = ABSENT
    base_N: int = ABSENT
    summary: str
    stopped: dict = ABSENT
    warnings: list = ABSENT     # implausible values, each {key, value, rule, message} (flexbarrier.plausibility)
    provenance: dict

    def to_frame(self):
        """The Sobol indices: input, S1, S1_conf, ST, ST_conf."""
        return _frame(self["indices"])

    def _text(self, title: str) -> str:
        return _sensitivity_text(self, title)


@dataclass(frozen=True, kw_only=True, eq=False)
class CalibrateDocument(_Stated, Document):
    """``flexbarrier calibrate --json``: the design factor at one target probability."""

    study: str
    target: float              # P(Y > design value)
    beta: float | None         # the reliability index asked for (null: a probability was given)
    method: str                # "sampling", "subset" or "is"
    samples: int               # model runs
    samples_per_level: int = ABSENT
    seed: int
    nominal_energy_kJ: float = ABSENT     # output energy_kJ only
    design_energy_kJ: float = ABSENT
    design_energy_ci_kJ: list = ABSENT
    output: str
    unit: str
    nominal_value: float
    design_value: float
    design_value_ci: list
    design_factor: float       # design value / nominal value
    ci: list                   # the design factor's interval
    ci_method: str
    probability_cov: float = ABSENT       # methods subset and is
    interpolation_error_kJ: float | None
    inverse_form_level: float = ABSENT    # method is
    is_probability_there: float = ABSENT  # method is
    trusted: bool | None = ABSENT         # method is
    velocity_factor: float     # the partial factor on velocity that gives the design value
    nominal: dict
    fidelity: dict
    ci_note: str = ABSENT
    warning: str = ABSENT       # deprecated: the first entry of warnings
    warnings: list = ABSENT     # implausible values, each {key, value, rule, message} (flexbarrier.plausibility)
    undefined: dict = ABSENT
    stopped: dict = ABSENT
    provenance: dict

    def to_frame(self):
        """One row: the target, the design value and factor, the velocity factor."""
        return _frame([{k: v for k, v in self.items() if not isinstance(v, (dict, list))}])

    def _text(self, title: str) -> str:
        return _calibrate_text(self, title)


@dataclass(frozen=True, kw_only=True, eq=False)
class SelectDocument(Document):
    """``flexbarrier select --json``: the smallest catalogue barrier that meets one target."""

    SUCCESS = ("complete", "stopped", "none qualifies")   # "none qualifies" is an answer found

    study: str
    target: float
    beta: float | None
    samples: int
    seed: int
    method: str
    selected: dict | None      # null: no barrier qualifies (``message`` says which came closest)
    candidates: list           # one record per candidate (flexbarrier.jobs.select._row)
    judged_on: str | dict
    failure_event: str
    rating: str
    skipped: list
    undefined: dict = ABSENT
    overtopping_height: str
    fidelity: dict
    caveat: str
    message: str = ABSENT
    curve_basis: dict = ABSENT      # the dynamic level: which barrier curve each candidate was judged with
    stopped: dict = ABSENT
    mechanism_rule: dict = ABSENT   # [model] mechanism_rule = "diagnosed"
    warnings: list = ABSENT     # implausible values, each {key, value, rule, message} (flexbarrier.plausibility)
    provenance: dict

    @property
    def status(self) -> str:
        if self.selected is None:
            return "none qualifies"
        return "stopped" if self.stopped else "complete"

    def to_frame(self):
        """One row per candidate: its rating, height, P(fail) and bound, whether it qualifies."""
        return _frame(self["candidates"])

    def _text(self, title: str) -> str:
        return _select_text(self, title)


@dataclass(frozen=True, kw_only=True, eq=False)
class DemDocument(Document):
    """``flexbarrier dem --json`` (and ``dem.json``): one DEM run of the Section 4 set-up."""

    SUCCESS = ("finished",)

    status: str                # the engine's: "finished", "wall-time budget spent", "t_end reached before rest"
    seed: int
    material: str
    friction_angle_deg: float
    damping_ratio: float
    particles: int
    diagnosed_mechanism: str | None   # "pile-up" / "run-up" (flexbarrier.dem.diagnose); null: no deposit
    criterion: str
    deposit_surface_angle_deg: float | None
    diagnosis_margin_deg: float | None        # theta_s + max(3, phi/2): > 0 pile-up side (issue 26)
    deposit_depth_at_barrier_m: float | None
    fitted_bins: int                          # 0.5 m bins the surface is fitted through
    diagnosis_status: str | None              # "clear" / "marginal" (near the line, or a thin deposit)
    force_basis: str                          # converged in particle number or not (dem --convergence)
    peak_force_kN: float | None
    final_force_kN: float | None
    force_filter: str
    max_deflection_m: float | None    # a barrier curve only
    final_deflection_m: float | None
    barrier_work_kJ: float | None
    released_volume_m3: float         # bulk volumes (volume_basis)
    retained_volume_m3: float
    overtopped_volume_m3: float
    in_flight_volume_m3: float
    lost_volume_m3: float
    volume_basis: str
    retained_mass_kg: float
    front_velocity_m_s: float | None
    front_depth_m: float | None
    front_window: str
    setup: dict
    barrier: str
    provenance: dict
    profiles: dict
    force_history: dict
    predictions: dict | None = ABSENT   # the closed forms' and the dynamic model's forces for the measured front
    convergence: dict = ABSENT          # dem --convergence: peak force at three particle counts

    @property
    def message(self) -> str:
        mech = self.diagnosed_mechanism or "no deposit to judge"
        return f"{self.status}: {mech}, {self.particles} particles, seed {self.seed}"

    def to_frame(self):
        """The force on the barrier over time (time_s, force_kN; filtered, thinned)."""
        return _frame(self["force_history"])

    def _text(self, title: str) -> str:
        return _dem_text(self, title)


#: The document class of each command that prints JSON.
@dataclass(frozen=True, kw_only=True, eq=False)
class RiskDocument(Document):
    """``flexbarrier risk --json``: each barrier's annual failure rate, costs and risk at a site."""

    SUCCESS = ("complete", "stopped", "none feasible")

    study: str
    hazard: dict
    tail: str
    scaling: str
    volumes_m3: list
    runs: int
    samples_per_volume: int
    allocation: str
    seed: int
    fidelity: dict
    discretisation: dict
    target_annual_failure: float | None
    service_life_years: float
    discounting: str
    discount_rate: float
    candidates: list
    selected: dict | None
    selection_basis: str
    risk_targeted_rating_kJ: float | None
    criteria: dict
    skipped: list
    warnings: list
    stopped: dict | None
    caveat: str
    provenance: dict

    @property
    def status(self) -> str:
        if self.selected is None:
            return "none feasible"
        return "stopped" if self.stopped else "complete"

    def notes(self) -> list[str]:
        return [f"note: {w['message']}" for w in self.get("warnings") or []] + (
            [f"note: {self['stopped']['message']}"] if self.get("stopped") else [])

    def to_frame(self):
        """One row per candidate: its annual failure rate with its interval, return period, costs."""
        return _frame([{"name": d["name"], "energy_rating_kJ": d["energy_rating_kJ"], "height_m": d["height_m"],
                        "failure_rate_per_year": d["annual_rate"]["failure"]["estimate"],
                        "failure_rate_ci_low": d["annual_rate"]["failure"]["ci_low"],
                        "failure_rate_ci_high": d["annual_rate"]["failure"]["ci_high"],
                        "return_period_failure_years": d["return_period_failure_years"]["estimate"],
                        "life_cycle_cost": (d["life_cycle_cost"] or {}).get("estimate"),
                        "feasible": d["feasible"]} for d in self["candidates"]])

    def _text(self, title: str) -> str:
        return _risk_text(self, title)


def _triple(r) -> str:
    """An estimate with its 95 % interval by one rule (:func:`prob_interval`: a probability or a
    rate per year, scientific below 1e-3, the estimate never outside its printed interval)."""
    p_, lo, hi = prob_interval(r["estimate"], r["ci_low"], r["ci_high"])
    return f"{p_} [{lo}, {hi}]"


def _once_in(f) -> str:
    """'fails once in T years [T_low, T_high]' from an annual rate's interval."""
    if f["estimate"] <= 0:
        return ("never failed in the samples" + (f" (at most once in {sig(1.0 / f['ci_high'], 3)} years, 95 %)"
                                                 if f["ci_high"] > 0 else ""))
    hi = sig(1.0 / f["ci_low"], 3) if f["ci_low"] > 0 else "open"
    return f"fails once in {sig(1.0 / f['estimate'], 3)} years [{sig(1.0 / f['ci_high'], 3)}, {hi}]"


def _risk_text(doc, title) -> str:
    by_key = {d["key"]: d for d in doc["candidates"]}
    sel = doc["selected"]
    life = doc["service_life_years"]
    if sel is not None:
        d = by_key[sel["key"]]
        f = d["annual_rate"]["failure"]
        first = f"at this site, {d['name']} {_once_in(f)}"
        if d["life_cycle_cost"] is not None:
            first += f"; cheapest over {life:g} years: {d['name']} ({sig(d['life_cycle_cost']['estimate'], 3)})"
        else:
            first += f"; selected: {d['name']}, the {sel['basis']}"
    else:
        first = "at this site, no candidate meets the criteria (reasons below)"
    each = {"equal": "samples at each of", "rate": "samples a volume on average, in proportion to its rate, over",
            "subset": "runs a volume and candidate on average (subset simulation), over"}[doc["allocation"]]
    lines = [first, f"{title}: {doc['runs']:,} model runs ({doc['samples_per_volume']:,} {each} "
                    f"{len(doc['volumes_m3'])} volumes, {plain(doc['volumes_m3'][0], 6)} to "
                    f"{plain(doc['volumes_m3'][-1], 6)} m^3), seed {doc['seed']}, {doc['fidelity']['level']} level",
             f"{'barrier':24s} {'MEL kJ':>8s} {'H m':>5s} {'failures/yr':>11s} {'95 % interval':>21s} "
             f"{'P(fail) in ' + format(life, 'g') + ' yr [95 %]':>26s} {'life-cycle cost [95 %]':>28s}  feasible"]
    for d in doc["candidates"]:
        f = d["annual_rate"]["failure"]
        h = fixed(d["height_m"], 1) if d["height_m"] else "-"
        c = d["life_cycle_cost"]
        rate = prob_interval(f["estimate"], f["ci_low"], f["ci_high"])
        lcc = f"{sig(c['estimate'], 4)} [{sig(c['ci_low'], 4)}, {sig(c['ci_high'], 4)}]" if c else "-"
        lines.append(f"{d['name']:24s} {quantity(d['energy_rating_kJ']):>8s} {h:>5s} {rate[0]:>11s} "
                     f"[{rate[1]:>9s}, {rate[2]:>9s}] {_triple(d['lifetime_probability_failure']):>26s} "
                     f"{lcc:>28s}  {'yes' if d['feasible'] else 'no'}"
                     f"{'  <- selected' if sel and d['key'] == sel['key'] else ''}")
    lines.append("")
    for d in doc["candidates"]:
        if d["reasons"]:
            lines.append(f"{d['name']}: " + "; ".join(d["reasons"]))
        top = max(d["deaggregation"], key=lambda r: r["rate_per_year"])
        if top["rate_per_year"] > 0:
            lines.append(f"{d['name']}: failures mostly from {plain(top['volume_low_m3'], 3)}-"
                         f"{plain(top['volume_high_m3'], 3)} m^3 ({100 * top['share']:.0f} % of its rate)")
    if doc["target_annual_failure"] is not None:
        r = doc["risk_targeted_rating_kJ"]
        lines.append(f"risk-targeted rating (failures <= {prob(doc['target_annual_failure'])}/yr on the 95 % bound): "
                     + (f"{quantity(r)} kJ" if r is not None else "none in the catalogue"))
    return "\n".join(lines + [doc["caveat"]])


DOCUMENTS = {"assess": AssessDocument, "march": MarchDocument, "simulate": SimulateDocument,
             "sensitivity": SensitivityDocument, "calibrate": CalibrateDocument, "select": SelectDocument,
             "dem": DemDocument, "risk": RiskDocument}
