"""The inputs of ``flexbarrier risk`` (issue 27): the study's ``[risk]`` table, a site's hazard
curve (``HAZARD.csv`` or ``[risk.hazard]``) and the exposure below the barrier (``EXPOSURE.toml``).

Every defect is refused in one line that names the file, the row and the column, before any
model runs. What they mean is in docs/risk.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from reliability.errors import finite_number
from reliability.hazard import DISCOUNTING, HK_PHI, TAILS, HazardCurve

from .errors import SceneError

__all__ = ["RiskSettings", "Hazard", "Element", "read_hazard", "hazard_from_table", "read_exposure",
           "SCALED_COLUMNS"]

#: Scene inputs a hazard row may give per volume (from the site's mobility analysis).
SCALED_COLUMNS = ("velocity", "depth", "discharge", "width")

_KEYS = {"volumes": "number of log-spaced volumes of the fragility (default 16)",
         "allocation": "equal or rate (runs in proportion to each volume's rate)",
         "method": "sampling or subset (subset simulation of each volume's failure, the closed forms)",
         "tail": "last or drop", "scaling": "table or held", "discretisation": "fine or openquake",
         "target_annual_failure": "rate [1/yr]", "service_life_years": "years", "discount_rate": "per year",
         "discounting": "annual or continuous", "criteria": "hk-phi or user", "hazard": "table",
         "user_criteria": "table: unacceptable, acceptable, cutoff_N, individual_risk"}


def _number(where, value, rule, ok) -> float:
    """A TOML number through the one converter of every number a user gives (issue 28), then its rule."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SceneError(where, "must be a number", value)
    x = finite_number(value)
    if x is None:
        raise SceneError(where, "must be a finite number", value)
    if not ok(x):
        raise SceneError(where, f"must be {rule}", value)
    return x


def _choice(where, value, choices) -> str:
    if value not in choices:
        raise SceneError(where, "must be one of " + ", ".join(repr(c) for c in choices), value)
    return value


@dataclass(frozen=True)
class RiskSettings:
    """The ``[risk]`` table, validated (defaults in docs/risk.md)."""

    volumes: int = 16
    tail: str = "last"
    scaling: str | None = None          # None: "table" where the hazard gives scene columns, else "held"
    discretisation: str = "fine"
    allocation: str = "equal"
    method: str = "sampling"
    target_annual_failure: float | None = None
    service_life_years: float = 50.0
    discount_rate: float = 0.0
    discounting: str = "annual"
    criteria: str = "hk-phi"
    user_criteria: dict = field(default_factory=dict)
    hazard: dict | None = None

    @classmethod
    def from_dict(cls, data: Mapping[str, Any] | None) -> "RiskSettings":
        if not isinstance(data or {}, Mapping):       # (checked before dict(): `risk = 5` was a TypeError)
            raise SceneError("risk", "must be a table", data)
        data = dict(data or {})
        for k in data:
            if k not in _KEYS:
                from difflib import get_close_matches
                near = get_close_matches(k, _KEYS, n=1)
                raise SceneError(f"risk.{k}", "unknown key", hint=f"did you mean {near[0]!r}?" if near else
                                 "known: " + ", ".join(_KEYS))
        kw: dict[str, Any] = {}
        if "volumes" in data:
            n = _number("risk.volumes", data["volumes"], "a whole number >= 2", lambda x: x >= 2 and x == int(x))
            kw["volumes"] = int(n)
        for k, choices in (("tail", TAILS), ("scaling", ("table", "held")), ("discretisation", ("fine", "openquake")),
                           ("allocation", ("equal", "rate")), ("method", ("sampling", "subset")),
                           ("discounting", DISCOUNTING), ("criteria", ("hk-phi", "user"))):
            if k in data:
                kw[k] = _choice(f"risk.{k}", data[k], choices)
        if "target_annual_failure" in data:
            kw["target_annual_failure"] = _number("risk.target_annual_failure", data["target_annual_failure"],
                                                  "a rate in (0, 1) per year", lambda x: 0 < x < 1)
        if "service_life_years" in data:
            kw["service_life_years"] = _number("risk.service_life_years", data["service_life_years"],
                                               "a whole number of years >= 1", lambda x: x >= 1 and x == int(x))
        if "discount_rate" in data:
            kw["discount_rate"] = _number("risk.discount_rate", data["discount_rate"], "in [0, 1) per year",
                                          lambda x: 0 <= x < 1)
        if "hazard" in data:
            if not isinstance(data["hazard"], Mapping):
                raise SceneError("risk.hazard", "must be a table")
            kw["hazard"] = dict(data["hazard"])
        if "user_criteria" in data or kw.get("criteria") == "user":
            kw["user_criteria"] = _user_criteria(data.get("user_criteria"))
        return cls(**kw)

    def criteria_lines(self) -> dict:
        return dict(HK_PHI) if self.criteria == "hk-phi" else dict(self.user_criteria)


def _user_criteria(table) -> dict:
    if not isinstance(table, Mapping):
        raise SceneError("risk.user_criteria", "must be a table (unacceptable, acceptable, cutoff_N, individual_risk) "
                         "where criteria = 'user'", table)
    out = {}
    for k in HK_PHI:
        if k not in table:
            raise SceneError(f"risk.user_criteria.{k}", "is required")
        out[k] = _number(f"risk.user_criteria.{k}", table[k], "a finite number > 0", lambda x: x > 0)
    extra = sorted(set(table) - set(HK_PHI))
    if extra:
        raise SceneError(f"risk.user_criteria.{extra[0]}", "unknown key", hint="known: " + ", ".join(HK_PHI))
    if out["acceptable"] > out["unacceptable"]:
        raise SceneError("risk.user_criteria.acceptable", "must not be above the unacceptable line",
                         out["acceptable"])
    return out


@dataclass(frozen=True)
class Hazard:
    """A site's hazard curve, where it came from, and the scene inputs its rows give per volume
    (``columns``: name -> values at ``curve.volumes``, a table's rows only)."""

    curve: HazardCurve
    source: str
    columns: dict = field(default_factory=dict)

    def scaled(self, v) -> dict:
        """The scene inputs at volume ``v``: linear in ln v between rows (held at the ends)."""
        lv = np.log(self.curve.volumes)
        return {k: float(np.interp(math.log(v), lv, col)) for k, col in self.columns.items()}

    def describe(self) -> dict:
        c = self.curve
        d = {"model": c.kind, "source": self.source, "support_m3": list(c.support),
             "rate_at_min_per_year": float(c.rates[0]), "rate_above_max_per_year": float(c.rates[-1])}
        if c.kind == "power-law":
            d["parameters"] = {"rate_at_min": float(c.rates[0]), "v_min": c.support[0], "v_max": c.support[1],
                               "b": c.b}
        else:
            d["rows"] = [{"volume_m3": float(v), "annual_exceedance_rate": float(r),
                          **{k: float(col[i]) for k, col in self.columns.items()}}
                         for i, (v, r) in enumerate(zip(c.volumes, c.rates))]
        return d


def _checked_curve(name, volumes, rates, tail, kind="table", rows=None):
    """The curve of rows (``rows``: the file's row numbers), each rule named at its row."""
    rows = rows or list(range(1, len(volumes) + 1))
    for i in range(1, len(volumes)):
        if not volumes[i] > volumes[i - 1]:
            raise SceneError(f"{name}: volume_m3, row {rows[i]}", "must increase from row to row (rows in "
                             "increasing volume)", volumes[i])
        if kind != "scenarios" and not rates[i] < rates[i - 1]:
            raise SceneError(f"{name}: annual_exceedance_rate, row {rows[i]}", "must fall from row to row (the rate "
                             "of events >= a larger volume is smaller)", rates[i])
    if kind != "scenarios" and len(volumes) < 2:
        raise SceneError(name, "needs two rows at least (a single design event is model = 'scenarios')")
    return HazardCurve(np.array(volumes), np.array(rates), kind, tail)


def read_hazard(path, tail: str = "last") -> Hazard:
    """``HAZARD.csv``: ``volume_m3`` and ``annual_exceedance_rate`` (or ``return_period_years``),
    optional ``velocity``, ``depth``, ``discharge``/``width``."""
    from .io import number_cell, read_csv_rows, shown
    path = Path(path)
    rows = read_csv_rows(path, "has no rows (expected volume_m3, annual_exceedance_rate)")
    header = list(rows[0])
    known = ("volume_m3", "annual_exceedance_rate", "return_period_years", *SCALED_COLUMNS)
    for h in header:
        if h not in known:
            raise SceneError(f"{path.name}: column {shown(h)}", "unknown column", hint="known: " + ", ".join(known))
    if "volume_m3" not in header:
        raise SceneError(path.name, "missing column 'volume_m3'")
    given = [c for c in ("annual_exceedance_rate", "return_period_years") if c in header]
    if len(given) != 1:
        raise SceneError(path.name, "needs exactly one of the columns annual_exceedance_rate, return_period_years",
                         ", ".join(given) or None)
    if "discharge" in header and "width" in header:
        raise SceneError(f"{path.name}: column 'width'", "give discharge or width, not both (the other is derived)")

    def cell(r, k, i):
        return number_cell(r, k, path, i, required=True)
    lines = list(range(2, len(rows) + 2))
    vol = [cell(r, "volume_m3", i) for r, i in zip(rows, lines)]
    rate = [cell(r, given[0], i) for r, i in zip(rows, lines)]
    if given[0] == "return_period_years":
        for i in range(1, len(rate)):
            if not rate[i] > rate[i - 1]:
                raise SceneError(f"{path.name}: return_period_years, row {lines[i]}", "must rise from row to row "
                                 "(a larger volume is rarer)", rate[i])
        rate = [1.0 / t for t in rate]
    curve = _checked_curve(path.name, vol, rate, tail, rows=lines)
    cols = {k: np.array([cell(r, k, i) for r, i in zip(rows, lines)]) for k in SCALED_COLUMNS if k in header}
    return Hazard(curve, str(path), cols)


def hazard_from_table(table: Mapping, tail: str = "last") -> Hazard:
    """``[risk.hazard]``: ``model = "power-law"`` (rate_at_min, v_min, v_max, b), ``"scenarios"``
    (volume_m3 and return_period_years, one per design event) or ``"table"`` (volume_m3 and
    annual_exceedance_rate)."""
    t = dict(table)
    model = _choice("risk.hazard.model", t.pop("model", None), ("power-law", "scenarios", "table"))
    need = {"power-law": ("rate_at_min", "v_min", "v_max", "b"), "scenarios": ("volume_m3", "return_period_years"),
            "table": ("volume_m3", "annual_exceedance_rate")}[model]
    for k in t:
        if k not in need:
            raise SceneError(f"risk.hazard.{k}", "unknown key", hint=f"model = {model!r} takes " + ", ".join(need))
    for k in need:
        if k not in t:
            raise SceneError(f"risk.hazard.{k}", f"is required with model = {model!r}")
    if model == "power-law":
        p = {k: _number(f"risk.hazard.{k}", t[k], "a finite number > 0", lambda x: x > 0) for k in need}
        if not p["v_max"] > p["v_min"]:
            raise SceneError("risk.hazard.v_max", "must be above v_min", p["v_max"])
        return Hazard(HazardCurve.power_law(p["rate_at_min"], p["v_min"], p["v_max"], p["b"], tail), "[risk.hazard]")
    arrays = {}
    for k in need:
        v = t[k]
        if not isinstance(v, list) or not v:
            raise SceneError(f"risk.hazard.{k}", "must be a list of numbers", v)
        arrays[k] = [_number(f"risk.hazard.{k}[{i}]", x, "a finite number > 0", lambda x: x > 0) for i, x in
                     enumerate(v)]
    if len(set(map(len, arrays.values()))) != 1:
        raise SceneError(f"risk.hazard.{need[1]}", f"must have one value per volume ({len(arrays['volume_m3'])})",
                         len(arrays[need[1]]))
    if model == "scenarios":
        order = np.argsort(arrays["volume_m3"])
        vol = [arrays["volume_m3"][i] for i in order]
        per = [arrays["return_period_years"][i] for i in order]
        for i in range(1, len(vol)):
            if vol[i] == vol[i - 1]:
                raise SceneError(f"risk.hazard.volume_m3[{order[i]}]", "repeats another scenario's volume", vol[i])
            if not per[i] > per[i - 1]:
                raise SceneError(f"risk.hazard.return_period_years[{order[i]}]", "must be longer for a larger "
                                 "scenario (a larger volume is rarer)", per[i])
        return Hazard(HazardCurve.scenarios(vol, per, tail), "[risk.hazard] scenarios")
    curve = _checked_curve("risk.hazard", arrays["volume_m3"], arrays["annual_exceedance_rate"], tail)
    return Hazard(curve, "[risk.hazard]")


# ------------------------------------------------------------------------------ exposure

@dataclass(frozen=True)
class Element:
    """One exposed element below the barrier: how often debris that passes the barrier reaches it,
    and what it does there, each a function of the passed volume [m^3] (linear between rows, 0
    where nothing passes)."""

    name: str
    people: float
    presence: float
    value: float
    reach_v: np.ndarray
    reach_p: np.ndarray
    vul_v: np.ndarray
    fatality: np.ndarray
    loss_ratio: np.ndarray

    def _at(self, xs, ys, v):
        v = np.asarray(v, dtype=float)
        return np.where(v > 0, np.interp(v, xs, ys), 0.0)

    def reach(self, v):
        return self._at(self.reach_v, self.reach_p, v)

    def deaths(self, v):
        """Expected fatalities an event passing ``v`` causes here: people x presence x reach x fatality."""
        return self.people * self.presence * self.reach(v) * self._at(self.vul_v, self.fatality, v)

    def individual(self, v):
        """The most exposed person's chance of death in the event: presence x reach x fatality."""
        return self.presence * self.reach(v) * self._at(self.vul_v, self.fatality, v)

    def loss(self, v):
        return self.value * self.reach(v) * self._at(self.vul_v, self.loss_ratio, v)


def _curve(where, table, xs_key, ys_keys):
    if not isinstance(table, Mapping):
        raise SceneError(where, f"must be a table of {xs_key} and " + ", ".join(ys_keys), table)
    extra = sorted(set(table) - {xs_key, *ys_keys})
    if extra:
        raise SceneError(f"{where}.{extra[0]}", "unknown key", hint="known: " + ", ".join((xs_key, *ys_keys)))
    out = []
    for k in (xs_key, *ys_keys):
        v = table.get(k)
        if not isinstance(v, list) or not v:
            raise SceneError(f"{where}.{k}", "must be a list of numbers", v)
        rule = "a finite number >= 0" if k == xs_key else "in [0, 1]"
        ok = (lambda x: x >= 0) if k == xs_key else (lambda x: 0 <= x <= 1)
        arr = np.array([_number(f"{where}.{k}[{i}]", x, rule, ok) for i, x in enumerate(v)])
        if arr.size != len(table[xs_key]):
            raise SceneError(f"{where}.{k}", f"must have one value per {xs_key}", len(v))
        step = np.diff(arr)
        bad = np.flatnonzero(step <= 0 if k == xs_key else step < 0)
        if bad.size:
            raise SceneError(f"{where}.{k}[{bad[0] + 1}]", "must increase along the list" if k == xs_key else
                             "must not fall as the passed volume grows (the table must be monotone)", arr[bad[0] + 1])
        out.append(arr)
    return out


def read_exposure(path) -> list[Element]:
    """``EXPOSURE.toml``: ``[[element]]`` tables of ``name``, ``people``, ``presence``, ``value``,
    ``reach = {passed_volume_m3, probability}``, ``vulnerability = {passed_volume_m3, fatality, loss_ratio}``."""
    from .io import read_toml
    path = Path(path)
    data = read_toml(path)
    extra = sorted(set(data) - {"element", "name", "description"})
    if extra:
        raise SceneError(f"{path.name}: {extra[0]}", "unknown key", hint="an exposure file holds [[element]] tables")
    els = data.get("element")
    if not isinstance(els, list) or not els or not all(isinstance(e, Mapping) for e in els):
        raise SceneError(f"{path.name}: element", "must be one or more [[element]] tables")
    out = []
    for i, e in enumerate(els):
        where = f"{path.name}: element[{i}]"
        extra = sorted(set(e) - {"name", "people", "presence", "value", "reach", "vulnerability"})
        if extra:
            raise SceneError(f"{where}.{extra[0]}", "unknown key",
                             hint="known: name, people, presence, value, reach, vulnerability")
        name = e.get("name", f"element {i + 1}")
        if not isinstance(name, str) or not name.strip():
            raise SceneError(f"{where}.name", "must be a non-blank string", name)
        people = _number(f"{where}.people", e.get("people", 0), "a finite number >= 0", lambda x: x >= 0)
        presence = _number(f"{where}.presence", e.get("presence", 1.0), "a fraction of time in [0, 1]",
                           lambda x: 0 <= x <= 1)
        value = _number(f"{where}.value", e.get("value", 0), "a finite number >= 0", lambda x: x >= 0)
        if "reach" not in e or "vulnerability" not in e:
            raise SceneError(f"{where}.{'reach' if 'reach' not in e else 'vulnerability'}", "is required")
        rv, rp = _curve(f"{where}.reach", e["reach"], "passed_volume_m3", ("probability",))
        vv, fat, loss = _curve(f"{where}.vulnerability", e["vulnerability"], "passed_volume_m3",
                               ("fatality", "loss_ratio"))
        out.append(Element(name, people, presence, value, rv, rp, vv, fat, loss))
    return out
