"""The study layer: a scene made probabilistic, and the jobs engineers run on it.

This is the one module that knows both ``flexbarrier`` (the physics, the scene) and
``reliability`` (the engine). A study file is a scene file plus ``[uncertain.NAME]`` tables
(a distribution in physical space for any scene input), an optional ``[correlation]`` table
and ``[analysis]`` settings. The rules of docs/inputs.md hold: whichever of width and discharge the
scene gives is held (both given are refused when velocity or depth is uncertain), tied
defaults follow a sampled friction angle, the governing energy is the largest over the
mechanisms asked for, nominal values are the scene's or the distribution's mean, and
overtopping is judged on the energy height U0^2/2g unless the study asks for the deposit
height of eq. 6.18.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from reliability import Joint, SpecError, distribution

from .analysis import AnalysisSettings
from .fidelity import Level, design_forces, evaluate_level
from .io import Barrier, load_catalogue, load_mechanism_map, read_catalogue, read_csv_rows, read_toml
from .physics.barrier import BarrierCurve
from .physics.diagnosis import diagnosed_energy
from .physics.runup import energy_height
from .scene import PILEUP_FORMS, Scene, SceneError, where

__all__ = ["Study", "StudyModel", "UNCERTAIN_INPUTS"]
# Barrier, load_catalogue, read_catalogue and read_csv_rows moved to flexbarrier.io; the names
# stay importable from here for the scripts that took them from this module.
_MOVED = (Barrier, load_catalogue, read_catalogue, read_csv_rows)

#: Inputs a study may mark uncertain, with the interval their support must lie in.
UNCERTAIN_INPUTS = {
    "volume": (0.0, math.inf), "density": (500.0, 3000.0),
    "velocity": (0.0, math.inf), "depth": (0.0, math.inf),
    "width": (0.0, math.inf), "discharge": (0.0, math.inf),
    "basal_friction_angle": (0.0, 90.0), "ramp_friction_angle": (0.0, 90.0),
    "deposit_angle": (0.0, 90.0), "path_angle": (0.0, 90.0),
    "pressure_coefficient": (0.0, math.inf), "barrier_height": (0.0, math.inf),
    "barrier_width": (0.0, math.inf), "earth_pressure_coefficient": (0.0, 5.0),
    "wartmann_duration": (0.0, math.inf),
}


def _support_ok(name, dist):
    """The distribution's support lies inside the field's rule (an end point itself has
    probability zero, so a lognormal's support [0, inf) suits a field that must be > 0)."""
    lo, hi = UNCERTAIN_INPUTS[name]
    s_lo, s_hi = dist.support
    return s_lo >= lo and s_hi <= hi


def _rule_text(name):
    lo, hi = UNCERTAIN_INPUTS[name]
    return f"[{lo:g}, {hi:g}]"


def _marginal(name, spec):
    """The distribution of ``[uncertain.NAME]``, checked against the input's rule."""
    if name not in UNCERTAIN_INPUTS:
        known = ", ".join(UNCERTAIN_INPUTS)
        raise SceneError(f"uncertain.{name}", "unknown input", hint=f"known: {known}")
    try:
        dist = distribution(spec, f"uncertain.{name}")
    except SpecError as exc:
        raise _spec_error(exc) from None
    if not _support_ok(name, dist):
        hint = None
        if dist.kind == "normal":
            hint = "a normal distribution reaches outside it; use lognormal or truncated-normal"
        raise SceneError(f"uncertain.{name}", f"support must lie within {_rule_text(name)} "
                         f"(the rule of {where(name)})", f"{dist.kind} with support {list(dist.support)}",
                         hint=hint)
    return dist


def _check_uncertain(scene, unc):
    """What is uncertain fits the scene: the held one of width and discharge, the DEM's material."""
    if {"width", "discharge"} & set(unc) and scene.width is not None and scene.discharge is not None:
        raise SceneError("uncertain", "the scene gives both width and discharge: give one, so that "
                         "it is clear which is held")
    if scene.width is not None and scene.discharge is not None and {"velocity", "depth"} & set(unc):
        raise SceneError("debris.discharge", "width and discharge are both given while velocity or depth "
                         "is uncertain: give the one to hold fixed")
    if scene.fidelity == "dem":      # the [dem] table, as `flexbarrier dem` checks it (no engine needed)
        from .dem import dem_spec
        dem_spec(scene, dict(scene.dem_table or {}))
        material = (scene.dem_table or {}).get("material", "viscous")
        if "basal_friction_angle" in unc and material != "custom":
            raise SceneError("uncertain.basal_friction_angle", "at model.fidelity = 'dem' a sampled friction angle "
                             "sets the DEM's material: it needs [dem] material = 'custom' (with damping_ratio)",
                             material)
    if "width" in unc and scene.held == "discharge":
        raise SceneError("uncertain.width", "the scene holds the discharge; make the discharge uncertain "
                         "or give the width in the scene")
    if "discharge" in unc and scene.held == "width":
        raise SceneError("uncertain.discharge", "the scene holds the width; make the width uncertain "
                         "or give the discharge in the scene")


def _pairs(corr, marginals) -> dict:
    """The correlations of ``[correlation.A] B = rho``, between inputs marked uncertain."""
    pairs = {}
    for a, inner in corr.items():
        if a == "kind":
            continue
        if not isinstance(inner, Mapping):
            raise SceneError(f"correlation.{a}", "must be a table of correlations, e.g. [correlation.velocity] "
                             "depth = 0.5")
        for b, rho in inner.items():
            for n in (a, b):
                if n not in marginals:
                    raise SceneError(f"correlation.{a}.{b}", f"{n!r} is not marked uncertain")
            if isinstance(rho, bool) or not isinstance(rho, (int, float)) or not math.isfinite(rho):
                raise SceneError(f"correlation.{a}.{b}", "must be a number within (-1, 1)", rho)
            pairs[(a, b)] = float(rho)
    return pairs


def _spec_error(exc: SpecError) -> SceneError:
    return SceneError(exc.field, exc.rule, exc.value, exc.hint)


@dataclass(frozen=True, eq=False)
class StudyModel:
    """The vectorised model of a study: sampled inputs in, barrier outputs out (picklable).

    Outputs: ``energy_kJ`` (governing E_B), ``energy_height_m`` (U0^2/2g), ``runup_height_m``
    (deposit height of eq. 6.18, where run-up is asked for), ``energy_kJ:<mechanism>`` for each
    mechanism, and for each candidate barrier of ``candidates`` the failure indicator
    ``fail:<i>:<name>`` (energy above the rating or overtopped, as one event; see
    :meth:`failure_output`).

    ``energy_kJ`` is the report's E_B at every level. At the dynamic level
    (:mod:`flexbarrier.fidelity`) also ``barrier_work_kJ``, ``peak_force_kN``,
    ``max_deflection_m`` and ``capacity_exceeded`` (largest over the pile-up mechanisms, and
    per mechanism with ``:<mechanism>``), never maximised with an E_B. A candidate is judged
    with its own barrier curve where the scene's curve is parametric (same kind and maximum
    deflection, its own rating): its pile-up fails when its capacity is exceeded, its other
    mechanisms when their E_B exceeds its rating. With a table curve the scene's barrier is
    the only one modelled, and candidates are judged as at the closed-form level (E_B against
    rating): the scene barrier's work says nothing about another product.

    Also (issues 14, 16): ``design_force_kN`` (largest over the mechanisms that give a force) and
    ``design_force_kN:<mechanism>`` (:func:`flexbarrier.fidelity.design_forces`, as ``assess``);
    per candidate with a ``force_capacity_kN`` the indicator ``force_exceeded:<i>:<name>`` (part of
    its failure), and for every candidate its margin ``margin:<i>:<name>`` (> 0 where it fails; the
    limit state of the rare-event routes); with the discharge held, ``flow_width_m`` = Q0/(U0 h0),
    the width it implies (reported where it leaves the channelised flows).

    With ``mechanism_map`` (``[model] mechanism_rule = "diagnosed"``; issue 15), also
    ``pileup_probability`` (the DEM's p(pile-up | phi, Fr, theta); NaN outside the map's region),
    ``energy_diagnosed_kJ`` = p E_pile-up + (1 - p) E_run-up (E_pile-up the larger pile-up form
    asked for; the maximum where p is NaN) and ``outside_mechanism_map`` (1 where it fell back).
    No random draw is added: the seeds and dimensions of a study do not change.

    ``surrogates`` maps the smooth dynamic outputs (see :meth:`dynamic_outputs`) to fitted
    PCEs that stand in for the dynamic model; maxima, limits and capacity indicators are
    applied to their predictions afterwards.
    """

    fixed: dict
    mechanisms: tuple
    overtopping: str = "energy"
    candidates: tuple = ()
    level: Level = field(default_factory=Level)
    surrogates: dict | None = None
    mechanism_map: Any = None
    #: the DEM rung (:class:`flexbarrier.dem.DemRung`) at ``fidelity = "dem"``: its forces come
    #: from ``surrogates`` fitted on a few of its runs (issue 15)
    dem: Any = None

    def inputs(self, x: Mapping[str, np.ndarray]) -> dict:
        full = dict(self.fixed)
        full.update(x)
        return full

    # ----------------------------------------------------------------- dynamic parts
    @property
    def parametric(self) -> tuple | None:
        """(kind, maximum deflection) of the scene's barrier curve at the dynamic level when it
        is parametric (each candidate then gets a curve of its own); None otherwise."""
        curve = self.level.curve
        if self.level.name != "dynamic" or curve is None or curve.kind == "table":
            return None
        return curve.kind, curve.capacity

    def _own_curves(self):
        if self.parametric is None:
            return {}
        kind, dmax = self.parametric
        return {self.candidate_key(i): BarrierCurve.from_rating(kind, c.energy_rating_kJ, dmax)
                for i, c in enumerate(self.candidates) if c.energy_rating_kJ}

    def candidate_key(self, index: int) -> str:
        """The key of candidate ``index`` in output names: its position and its name, so that one
        product listed at two heights (the same name twice) gives two outputs, not one."""
        return f"{index}:{self.candidates[index].name}"

    def failure_output(self, index: int) -> str:
        """The output that indicates failure of candidate ``index`` (energy or overtopping)."""
        return f"fail:{self.candidate_key(index)}"

    def force_output(self, index: int) -> str:
        """The output that indicates a design force above candidate ``index``'s ``force_capacity_kN``
        (present where the catalogue gives one and the scene gives a force; part of its failure)."""
        return f"force_exceeded:{self.candidate_key(index)}"

    def dynamic_outputs(self) -> list[str]:
        """Names of the smooth outputs of the dynamic model (what a surrogate is fitted to); at
        the DEM rung, the DEM's forces."""
        if self.dem is not None:
            from .dem import DEM_OUTPUTS
            return list(DEM_OUTPUTS)
        dyn = [m for m in self.mechanisms if self.level.dynamic(m)]
        names = [f"{q}:{m}" for m in dyn for q in ("barrier_work_kJ", "peak_force_kN", "max_deflection_m")]
        names += [f"{q}:{m}@{c}" for c in self._own_curves() for m in dyn
                  for q in ("max_deflection_m", "peak_force_kN")]
        return names

    def _dynamic_raw(self, full, energy_check=False) -> dict:
        """The dynamic model itself: the smooth outputs of :meth:`dynamic_outputs` (and, with
        ``energy_check``, the energy that was available to the barrier, ``available_energy_kJ:<m>``)."""
        out = {}
        dyn = tuple(m for m in self.mechanisms if self.level.dynamic(m))
        _, extras = evaluate_level(full, dyn, self.level, only_dynamic=True)
        for m in dyn:
            for q in ("barrier_work_kJ", "peak_force_kN", "max_deflection_m") + (
                    ("available_energy_kJ",) if energy_check else ()):
                out[f"{q}:{m}"] = extras[m][q]
        for name, curve in self._own_curves().items():
            _, ex = evaluate_level(full, dyn, self.level, curve=curve, only_dynamic=True)
            for m in dyn:
                for q in ("max_deflection_m", "peak_force_kN"):
                    out[f"{q}:{m}@{name}"] = ex[m][q]
        return out

    def raw(self, x) -> dict:
        """The smooth dynamic outputs at sampled inputs (for fitting surrogates)."""
        if self.dem is not None:
            return self.dem(x)
        return self._dynamic_raw(self.inputs(x))

    def _dynamic(self, full):
        if self.surrogates:
            x = {k: np.asarray(full[k], dtype=float) for k in next(iter(self.surrogates.values())).joint.uncertain}
            return {k: np.asarray(p(x)[p.output]) for k, p in self.surrogates.items()}
        return self._dynamic_raw(full, energy_check=True)

    # ----------------------------------------------------------------- the model
    def __call__(self, x):
        full = self.inputs(x)
        # E_B of every mechanism, at every level the report's (closed form, or marched)
        results = evaluate_level(full, self.mechanisms, self.level, dynamic=False)[0]
        dyn = [m for m in self.mechanisms if self.level.dynamic(m)]
        raw = self._dynamic(full) if dyn else {}
        energies = {m: np.asarray(results[m].energy) / 1e3 for m in self.mechanisms}
        out = {"energy_kJ": np.asarray(np.max([energies[m] for m in self.mechanisms], axis=0)),
               "energy_height_m": np.asarray(energy_height(full["velocity"]))}
        for m in self.mechanisms:
            out[f"energy_kJ:{m}"] = energies[m]
        if "run-up" in results:
            out["runup_height_m"] = np.asarray(results["run-up"].runup_height)
        if self.mechanism_map is not None:
            out.update(_diagnosed(self.mechanism_map, full, energies, out["energy_kJ"]))
        if self.dem is not None and self.surrogates:   # the DEM's forces, beside the closed forms'
            out.update(self._dynamic(full))
        if "discharge" in full and "width" not in full and self.level.hydrograph is None:
            out["flow_width_m"] = _flow_width(full)
        if dyn:   # the Section 7 model's own quantities, beside E_B (never maximised with it)
            out.update(self._dynamic_quantities(dyn, raw))
        forces = self._design_forces(full, dyn, raw)
        for m, f in forces.items():
            out[f"design_force_kN:{m}"] = f
        if forces:
            out["design_force_kN"] = np.max(np.broadcast_arrays(*forces.values()), axis=0)
        n = max(np.size(v) for v in out.values())
        out = {k: np.broadcast_to(v, (n,)) for k, v in out.items()}
        own = self._own_curves()
        for i, c in enumerate(self.candidates):
            out.update(self._judge(i, c, full, out, raw, dyn, forces, own, n))
        return out

    def _dynamic_quantities(self, dyn, raw) -> dict:
        """The Section 7 model's work, peak force, deflection and capacity check, per mechanism and
        largest over them, and (direct runs) whether the barrier took more than was available."""
        out = {}
        cap = self.level.curve.capacity
        for q in ("barrier_work_kJ", "peak_force_kN", "max_deflection_m"):
            for m in dyn:
                out[f"{q}:{m}"] = raw[f"{q}:{m}"]
            out[q] = np.max([raw[f"{q}:{m}"] for m in dyn], axis=0)
        for m in dyn:
            out[f"capacity_exceeded:{m}"] = _exceeded(raw[f"max_deflection_m:{m}"], cap)
        out["capacity_exceeded"] = _exceeded(out["max_deflection_m"], cap)
        if not self.surrogates:   # 1 where the barrier took more than was available (NaN: unfinished)
            over = [np.where(np.isnan(raw[f"barrier_work_kJ:{m}"]), np.nan,
                             (raw[f"barrier_work_kJ:{m}"] > raw[f"available_energy_kJ:{m}"] * (1 + 1e-6)
                              + 1e-9).astype(float)) for m in dyn]
            out["energy_from_nothing"] = np.max(over, axis=0)
        return out

    def _judge(self, i, c, full, out, raw, dyn, forces, own, n) -> dict:
        """Candidate ``i``'s failure indicator, margin and (with a force capacity) force indicator.

        With its own curve a candidate's pile-up is judged by the dynamic model (capacity
        exceeded), its other mechanisms by E_B against its rating; without one (a table curve is
        the scene's barrier alone) every mechanism by E_B against the rating, as at the
        closed-form level: a barrier work is never compared with a rating."""
        key = self.candidate_key(i)
        judged = [m for m in self.mechanisms if not (key in own and m in dyn)]
        if c.height_m is not None and "run-up" in judged:
            # only the run-up reads the barrier height (6.19/6.22-6.24): it alone is evaluated
            # again, with this candidate's height
            ru = evaluate_level(dict(full, barrier_height=c.height_m), ("run-up",), self.level)[0]["run-up"]
            h_deposit = np.asarray(ru.runup_height)
            others = [np.asarray(ru.energy) / 1e3] + [out[f"energy_kJ:{m}"] for m in judged if m != "run-up"]
        else:
            h_deposit = out.get("runup_height_m")
            others = [out[f"energy_kJ:{m}"] for m in judged]
        if key in own:
            dmax = self.parametric[1]
            dyn_fail = np.max([_exceeded(raw[f"max_deflection_m:{m}@{key}"], dmax) for m in dyn], axis=0)
        else:
            dyn_fail = np.zeros(n)
        energy = np.max(others, axis=0) if others else np.zeros(n)
        height = out["energy_height_m"] if self.overtopping == "energy" or h_deposit is None else h_deposit
        over = (height > c.height_m) if c.height_m is not None else np.zeros(n, bool)
        fail = ((energy > c.energy_rating_kJ) | over | (np.asarray(dyn_fail) > 0)).astype(float)
        # the margin: the largest demand over capacity, less 1 -- > 0 exactly where the candidate
        # fails (a continuous limit state for subset simulation; NaN where the sample is)
        ratios = [np.asarray(energy, dtype=float) / c.energy_rating_kJ]
        if c.height_m is not None:
            ratios.append(np.asarray(height, dtype=float) / c.height_m)
        if key in own:   # a sample the dynamic model could not finish stays NaN
            fail = np.where(np.isnan(dyn_fail), np.nan, fail)
            dmax = self.parametric[1] * (1 - 2e-9)     # _exceeded's d >= capacity (1 - 1e-9)
            ratios += [np.asarray(raw[f"max_deflection_m:{m}@{key}"], dtype=float) / dmax for m in dyn]
        res = {}
        if c.force_capacity_kN is not None and forces:
            own_forces = self._design_forces(full, dyn, raw, at=key) if key in own else forces
            force = np.max(np.broadcast_arrays(*own_forces.values()), axis=0)
            over_force = np.where(np.isnan(force), np.nan, (force > c.force_capacity_kN).astype(float))
            res[self.force_output(i)] = np.broadcast_to(over_force, (n,))
            fail = np.where(np.isnan(over_force), np.nan, np.fmax(fail, over_force))
            ratios.append(force / c.force_capacity_kN)
        res[self.failure_output(i)] = np.broadcast_to(np.asarray(fail, dtype=float), (n,))
        res[self.margin_output(i)] = np.broadcast_to(np.max(np.broadcast_arrays(*ratios), axis=0) - 1.0, (n,))
        return res

    def margin_output(self, index: int) -> str:
        """The continuous limit state of candidate ``index``: max(E/E_rating, H/H_B, deflection /
        capacity, F/F_capacity) - 1, > 0 where it fails (what ``select --method subset`` samples)."""
        return f"margin:{self.candidate_key(index)}"

    def _design_forces(self, full, dyn, raw, at=None) -> dict:
        """``design_force_kN`` of each force-giving mechanism (:func:`flexbarrier.fidelity.design_forces`);
        at the dynamic level the peak of the scene's curve, or of candidate ``at``'s own."""
        tail = "" if at is None else f"@{at}"
        peaks = {m: np.asarray(raw[f"peak_force_kN:{m}{tail}"]) * 1e3 for m in dyn}
        return {m: np.asarray(r["design_force"]) / 1e3
                for m, r in design_forces(full, self.mechanisms, self.level, peaks).items()}


class _Memo:
    """One run of the dynamic model per design, shared by the PCEs of all its outputs."""

    def __init__(self, f):
        self.f, self.cache = f, {}

    def __call__(self, x):
        key = tuple((k, np.asarray(v).tobytes()) for k, v in sorted(x.items()))
        if key not in self.cache:
            self.cache[key] = self.f(x)
        return self.cache[key]


class _Log:
    """The logarithm of a positive output: energies, forces and deflections span decades and
    grow like powers of the velocity, which a polynomial in the log follows far better."""

    def __init__(self, f, name):
        self.f, self.name = f, name

    def __call__(self, x):
        y = np.asarray(self.f(x)[self.name], dtype=float)
        return {self.name: np.log(np.maximum(y, 1e-300))}


@dataclass(frozen=True, eq=False)
class _LogPCE:
    """exp of a PCE of the log; its error statements are of the log (relative errors)."""

    pce: Any

    @property
    def joint(self):
        return self.pce.joint

    @property
    def output(self):
        return self.pce.output

    def __call__(self, x):
        return {self.output: np.exp(self.pce(x)[self.output])}

    def summary(self) -> dict:
        return {**self.pce.summary(), "fitted_to": "log of the output (errors are of the log)"}


def _diagnosed(mmap, full, energies, maximum) -> dict:
    """The outputs of the diagnosed mechanism rule (see :class:`StudyModel`)."""
    p = mmap.probability(full["basal_friction_angle"], full["velocity"], full["depth"], full.get("path_angle", 0.0))
    pile = np.max([energies[m] for m in PILEUP_FORMS if m in energies], axis=0)
    return {"pileup_probability": p, "outside_mechanism_map": np.isnan(p).astype(float),
            "energy_diagnosed_kJ": diagnosed_energy(p, pile, energies["run-up"], maximum)}


def _flow_width(full):
    """The flow width the held discharge implies, Q0 / (U0 h0): a sample whose width runs to
    kilometres has left the channelised flows the report treats (issue 14, item 5). Kept finite
    (at most the largest float; 0 without a flow) so that the engine can count it."""
    uh = np.asarray(full["velocity"], dtype=float) * np.asarray(full["depth"], dtype=float)
    q = np.asarray(full["discharge"], dtype=float)
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        w = np.where(uh > 0, q / uh, np.where(q > 0, np.inf, 0.0))
    return np.minimum(w, np.finfo(float).max)


def _exceeded(deflection, capacity):
    d = np.asarray(deflection, dtype=float)
    return np.where(np.isnan(d), np.nan, (d >= capacity * (1 - 1e-9)).astype(float))


@dataclass(frozen=True, eq=False)
class Study:
    """A scene with uncertain inputs, validated on construction."""

    scene: Scene
    uncertain: dict
    joint: Joint
    analysis: dict = field(default_factory=dict)     # the table as given (echoed in outputs)
    name: str = ""
    settings: AnalysisSettings = field(default_factory=AnalysisSettings)   # the table, validated

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], base=None) -> "Study":
        """``base``: the folder a hydrograph file name is relative to (see Scene.from_dict)."""
        data = dict(data)
        unc = data.pop("uncertain", {}) or {}
        corr = data.pop("correlation", {}) or {}
        analysis = data.pop("analysis", {}) or {}
        if not isinstance(unc, Mapping):
            raise SceneError("uncertain", "must be tables [uncertain.NAME]")
        if not isinstance(corr, Mapping):
            raise SceneError("correlation", "must be a table of tables, e.g. [correlation.velocity] depth = 0.5")
        settings = AnalysisSettings.from_dict(analysis)
        scene = Scene.from_dict(data, base=base)
        marginals = {name: _marginal(name, spec) for name, spec in unc.items()}
        _check_uncertain(scene, unc)
        try:
            joint = Joint(marginals, _pairs(corr, marginals), kind=corr.get("kind", "linear"))
        except SpecError as exc:
            raise _spec_error(exc) from None
        if settings.overtopping_height == "deposit" and "run-up" not in scene.mechanisms:
            raise SceneError("analysis.overtopping_height", "'deposit' needs the run-up mechanism")
        return cls(scene, dict(unc), joint, dict(analysis), str(data.get("name", "")), settings)

    @classmethod
    def from_toml(cls, path) -> "Study":
        return cls.from_dict(read_toml(path), base=Path(path).parent)

    # ----------------------------------------------------------------- views
    def nominal(self) -> dict:
        """Nominal inputs (design factors): the scene's value where given, else the mean."""
        x = self.scene.inputs()
        for n, d in self.joint.marginals.items():
            given = getattr(self.scene, n, None)
            x[n] = given if given is not None and n not in self.scene.defaults else d.mean
        return x

    def model(self, candidates=()) -> StudyModel:
        fixed = {k: v for k, v in self.scene.inputs().items() if k not in self.joint.uncertain}
        # a tied default must follow the sampled input, not stay at the scene's copy of it
        for tied, source in (("ramp_friction_angle", "basal_friction_angle"),
                             ("deposit_angle", "basal_friction_angle"), ("barrier_width", "width")):
            if tied in self.scene.defaults and source in self.joint.uncertain:
                fixed.pop(tied, None)
        mmap = load_mechanism_map() if self.scene.mechanism_rule == "diagnosed" else None
        rung = None
        if self.scene.fidelity == "dem":
            from .dem import DemRung
            rung = DemRung(self.scene, dict(self.scene.dem_table or {}))
        return StudyModel(fixed, self.scene.mechanisms, self.settings.overtopping_height,
                          tuple(candidates), Level.of(self.scene), mechanism_map=mmap, dem=rung)

    def job_model(self, candidates=(), *, seed: int) -> StudyModel:
        """The model a job runs: :meth:`model`, or its PCE stand-in where the study asks for one."""
        if self.settings.surrogate == "pce":
            return self.surrogate_model(candidates, seed=seed)
        if self.scene.fidelity == "dem":
            raise SceneError("analysis.surrogate", "is required at model.fidelity = 'dem': a DEM run takes a minute "
                             "or more, so the probabilistic jobs use a PCE of its forces fitted on a few runs",
                             None, hint="set [analysis] surrogate = 'pce' (surrogate_samples DEM runs, default 16)")
        return self.model(candidates)

    def surrogate_model(self, candidates=(), *, seed: int, samples=None, validation=None) -> StudyModel:
        """:meth:`model` with PCEs fitted to its smooth dynamic outputs (Section 7 level only).

        One design of ``samples`` dynamic runs (a scrambled Sobol design; default
        ``[analysis] surrogate_samples`` or 256) serves every output, and ``validation``
        independent runs (default 256) give each PCE's hold-out Q^2; the corrected
        leave-one-out error picks the degree. ``[analysis] surrogate_fit = "lars"`` fits a sparse
        PCE instead (hybrid LARS, scikit-learn). Their summaries are in ``model.surrogates``.
        """
        from reliability import fit_pce
        base = self.model(candidates)
        if base.level.name == "dem":
            return self._dem_surrogate(base, seed, samples, validation)
        if base.level.name != "dynamic":
            raise SceneError("analysis.surrogate", "a surrogate pays only at the dynamic level: the closed forms "
                             "and the time-marching solver are cheaper than a PCE (docs/performance.md)",
                             base.level.name)
        if self.joint.dimension == 0:
            raise SceneError("analysis.surrogate", "needs at least one uncertain input")
        samples = int(samples or self.settings.surrogate_samples)
        validation = int(self.settings.surrogate_validation if validation is None else validation)
        memo = _Memo(base.raw)
        sparse = self.settings.surrogate_fit == "lars"     # [analysis] surrogate_fit (issue 13)
        pces = {name: _LogPCE(fit_pce(_Log(memo, name), name, self.joint, seed=seed, samples=samples,
                                      validation=validation, sparse=sparse))
                for name in base.dynamic_outputs()}
        return dataclasses.replace(base, surrogates=pces)

    def _dem_surrogate(self, base, seed, samples, validation) -> StudyModel:
        """PCEs of the DEM's forces over the study's uncertain inputs, fitted on ``samples`` DEM
        runs (default 16) and checked on ``validation`` more (default 0: each costs a run)."""
        from reliability import fit_pce
        if self.joint.dimension == 0:
            raise SceneError("analysis.surrogate", "needs at least one uncertain input")
        given = self.analysis
        samples = int(samples or (self.settings.surrogate_samples if "surrogate_samples" in given else 16))
        validation = int(validation if validation is not None else
                         (self.settings.surrogate_validation if "surrogate_validation" in given else 0))
        # the PCE spans only the inputs a DEM run reads (velocity, density, a custom material's
        # friction): the others leave its forces unchanged, and a design over them would spend
        # the few runs there are on directions without a response
        from .dem import DEM_SAMPLED
        read = [n for n in self.joint.uncertain if n in DEM_SAMPLED]
        if not read:
            raise SceneError("uncertain", "at model.fidelity = 'dem' a probabilistic job needs one of "
                             + ", ".join(DEM_SAMPLED) + " uncertain: the DEM reads no other input")
        sub = Joint({n: self.joint.marginals[n] for n in read},
                    {k: v for k, v in self.joint.correlation.items() if set(k) <= set(read)}, kind=self.joint.kind)
        memo = _Memo(base.raw)
        try:
            pces = {name: _LogPCE(fit_pce(_Log(memo, name), name, sub, seed=seed, samples=samples,
                                          validation=validation, max_order=3))
                    for name in base.dynamic_outputs()}
        except ValueError as exc:
            if "not finite" not in str(exc):
                raise SceneError("analysis.surrogate_samples", str(exc), samples) from None
            # a run that measured no force (nothing reached the barrier)
            raise SceneError("model", f"a DEM run of the PCE design gave no barrier force ({exc}); the DEM "
                             "rung cannot be fitted here", hint="check [dem] (approach, duration) with "
                             "`flexbarrier dem` at the study's extreme inputs") from None
        return dataclasses.replace(base, surrogates=pces)

    @property
    def seed(self):
        return self.settings.seed

    def nominal_energy_kJ(self) -> float:
        m = self.model()
        nominal = {k: np.asarray([v], dtype=float) for k, v in self.nominal().items()
                   if k in self.joint.uncertain}
        return float(m(nominal)["energy_kJ"][0])

    def velocity_factor(self, design_energy_kJ: float) -> float:
        """k such that E_B(k U_nominal, others nominal) = design energy (see :meth:`velocity_factors`)."""
        return float(self.velocity_factors([design_energy_kJ])[0])

    def velocity_factors(self, design_energies_kJ, *, rtol: float = 1e-7, points: int = 65,
                         output: str = "energy_kJ") -> np.ndarray:
        """The partial factor k on velocity alone for each design energy: the smallest k with
        E_B(k U_nominal, others nominal) = E_design (NaN where no k up to 1024 reaches it).
        ``output`` names another output of the model to do the same for (a design force, a deflection).

        Vectorised over k and over the design energies: one model call evaluates a grid of k
        for every target at once (a geometric grid from 1/16 to 1024 to bracket the first
        crossing, then ``points`` evenly spaced points inside each bracket per round until it
        is narrower than ``rtol`` k), and a secant step in the final bracket. At the dynamic
        level one call costs about as much as one sample (its fixed cost per time step
        dominates), so this takes a handful of calls where a scalar root finder took dozens.
        """
        m = self.model()
        nominal = self.nominal()
        base = {k: float(v) for k, v in nominal.items() if k in self.joint.uncertain}
        u0 = nominal["velocity"]
        design = np.atleast_1d(np.asarray(design_energies_kJ, dtype=float))

        def energy(ks):   # ks: (targets, points) -> E_B at each k
            flat = ks.ravel()
            x = {k: np.full(flat.size, v) for k, v in base.items()}
            x["velocity"] = flat * u0
            return np.asarray(m(x)[output], dtype=float).reshape(ks.shape)

        grid = np.concatenate([[0.0], 2.0 ** np.linspace(-4.0, 10.0, 57)])
        e = energy(grid[None, :])[0]
        reached = np.isfinite(e)[None, :] & (e[None, :] >= design[:, None])
        out = np.full(design.size, np.nan)
        ok = reached.any(axis=1) & ~reached[:, 0]          # reached, and not already at k = 0
        if not ok.any():
            return out
        i = np.argmax(reached[ok], axis=1)
        lo, hi = grid[i - 1], grid[i]
        e_lo, e_hi = e[i - 1], e[i]
        d = design[ok]
        while np.any(hi - lo > rtol * hi):
            ks = lo[:, None] + (hi - lo)[:, None] * np.linspace(0.0, 1.0, points)[None, :]
            ek = energy(ks)
            above = np.isfinite(ek) & (ek >= d[:, None])
            above[:, -1] = True
            j = np.maximum(np.argmax(above, axis=1), 1)
            rows = np.arange(d.size)
            lo, hi = ks[rows, j - 1], ks[rows, j]
            e_lo, e_hi = ek[rows, j - 1], ek[rows, j]
        with np.errstate(divide="ignore", invalid="ignore"):
            secant = lo + (d - e_lo) * (hi - lo) / (e_hi - e_lo)
        out[ok] = np.where(np.isfinite(secant) & (secant >= lo) & (secant <= hi), secant, hi)
        return out

    def echo(self) -> dict:
        return {"scene": self.scene.echo(), "uncertain": self.joint.describe(),
                "correlation": {f"{a}~{b}": r for (a, b), r in self.joint.correlation.items()},
                "nominal": self.nominal(), "analysis": self.analysis}

