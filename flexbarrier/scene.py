"""A scene: one site assessment -- the design event, the site, the barrier, and what is asked.

A scene file is TOML with the tables ``[debris]``, ``[site]``, ``[barrier]`` and
``[model]``; every key is a canonical input of docs/inputs.md. The scene is validated on
construction: a bad value raises :class:`SceneError` with one line naming the field,
the rule and the value.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Mapping

from reliability.errors import finite_number

from .errors import CostNotice, SceneError
from .io import read_hydrograph, read_toml
from .physics.barrier import BarrierCurve
from .physics.mechanisms import DEFAULT_MECHANISMS, MARCH_MECHANISMS, MECHANISMS, required_inputs
from .physics.static import EARTH_PRESSURE_RULES, STATIC_LOADS

__all__ = ["Scene", "SceneError", "CostNotice", "SCENE_KEYS", "FIDELITY_LEVELS"]

#: The fidelity ladder, cheapest first (docs/decisions.md, "Fidelity ladder").
FIDELITY_LEVELS = ("closed-form", "time-marching", "dynamic", "dem")
_DEFAULT_TIME_STEP = {"time-marching": 0.05, "dynamic": 0.005}
_DEFAULT_DURATION = 600.0


#: Scene file layout: table -> key -> canonical name.
SCENE_KEYS: dict[str, dict[str, str]] = {
    "debris": {k: k for k in ("volume", "density", "velocity", "depth", "width", "discharge",
                              "hydrograph")},
    "site": {k: k for k in ("basal_friction_angle", "ramp_friction_angle", "deposit_angle",
                            "path_angle")},
    "barrier": {"height": "barrier_height", "width": "barrier_width", "curve": "barrier_curve",
                "mass": "barrier_mass", "damping": "barrier_damping", "energy_rating_kJ": "barrier_rating_kJ",
                "max_deflection": "barrier_max_deflection"},
    "model": {k: k for k in ("pressure_coefficient", "mechanisms", "wartmann_duration", "fidelity",
                             "time_step", "duration", "static_load", "earth_pressure_coefficient",
                             "mechanism_rule")},
}
_OBJECT_FIELDS = ("mechanisms", "name", "defaults", "hydrograph", "barrier_curve", "fidelity",
                  "fidelity_reason", "static_load", "mechanism_rule", "dem_table")
#: ``[model] mechanism_rule``: the report's maximum over the mechanisms, or the DEM's diagnosis
#: (the mechanism map, flexbarrier.physics.diagnosis) reported beside it (issue 15).
MECHANISM_RULES = ("maximum", "diagnosed")
#: The pile-up forms whose larger E_B the diagnosed rule weighs by p(pile-up).
PILEUP_FORMS = ("pile-up-lo2000", "pile-up-hubl2009")
#: Default earth-pressure coefficient K of the retained deposit: hydrostatic at the bulk density,
#: the load measured on a full barrier (docs/decisions.md, "Static load").
DEFAULT_EARTH_PRESSURE = 1.0
#: Largest K accepted (issue 26): K is the share of the retained deposit's released potential energy
#: that its static load passes to the barrier, 1 - K being dissipated inside the deposit; above 1
#: the load would do work that nothing pays for (up to 5 was accepted, Rankine's passive value).
MAX_EARTH_PRESSURE = 1.0
_WHERE = {canon: f"{table}.{key}" for table, keys in SCENE_KEYS.items() for key, canon in keys.items()}
_ALLOWED_TOP = set(SCENE_KEYS) | {"name", "description", "dem"}

_PILEUP_OR_RUNUP = {"pile-up-lo2000", "pile-up-hubl2009", "run-up"}


def where(name: str) -> str:
    """The scene-file location (``table.key``) of a canonical input name."""
    return _WHERE.get(name, name)


def _unknown(name: str, allowed, context: str) -> SceneError:
    close = difflib.get_close_matches(name, list(allowed), n=1)
    hint = f"did you mean {close[0]!r}?" if close else "known: " + ", ".join(sorted(allowed))
    return SceneError(f"{context}{name}", "unknown key", hint=hint)


def _number(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SceneError(where(name), "must be a number", value)
    x = finite_number(value)
    if x is None:
        raise SceneError(where(name), "must be finite", value)
    return x


#: The most time steps a scene's model.time_step may give over model.duration (as ``flexbarrier
#: march`` refuses more for --dt over --t-max).
MAX_STEPS = 10**7


@dataclass(frozen=True)
class Scene:
    """One site assessment, validated on construction.

    Parameters are the canonical inputs of docs/inputs.md, in SI units and degrees.
    Give ``width`` or ``discharge`` (both only if Q0 = U0 h0 w within 1 %): the one
    given is held fixed and the other derived. ``ramp_friction_angle`` and
    ``deposit_angle`` default to ``basal_friction_angle`` (docs/inputs.md; Appendix A.2
    takes theta and the ramp friction equal to the friction angle of the debris
    mobility analysis); ``path_angle`` defaults to 0 (Appendix B.1). Defaults are
    listed in :attr:`defaults`.
    """

    volume: float
    density: float
    velocity: float
    depth: float
    width: float | None = None
    discharge: float | None = None
    basal_friction_angle: float | None = None
    ramp_friction_angle: float | None = None
    deposit_angle: float | None = None
    path_angle: float | None = None
    barrier_height: float | None = None
    barrier_width: float | None = None
    pressure_coefficient: float | None = None
    mechanisms: tuple[str, ...] | None = None
    wartmann_duration: float | None = None
    hydrograph: Any = None
    barrier_curve: Any = None
    barrier_mass: float | None = None
    barrier_damping: float | None = None
    fidelity: str | None = None
    time_step: float | None = None
    duration: float | None = None
    static_load: str | None = None
    earth_pressure_coefficient: float | str | None = None   # K, or a rule: 'at-rest', 'active'
    mechanism_rule: str | None = None
    #: the scene file's ``[dem]`` table (the DEM rung's set-up; validated where fidelity = "dem")
    dem_table: Any = field(default=None, compare=False)
    name: str = ""
    defaults: tuple[str, ...] = field(default=(), compare=False)
    fidelity_reason: str = field(default="", compare=False)

    # ---------------------------------------------------------------- construction
    def __post_init__(self):
        set_ = object.__setattr__
        defaults: list[str] = []
        for required in ("volume", "density", "velocity", "depth"):
            if getattr(self, required) is None:
                raise SceneError(where(required), "is required")
        for f in fields(self):
            if f.name in _OBJECT_FIELDS:
                continue
            value = getattr(self, f.name)
            if f.name == "earth_pressure_coefficient" and isinstance(value, str):
                continue       # a rule by name ("at-rest", "active"): checked with the static load
            if value is not None:
                set_(self, f.name, _number(f.name, value))

        mech = self.mechanisms
        if mech is None:
            mech = DEFAULT_MECHANISMS
            defaults.append("mechanisms")
        if isinstance(mech, str) or not all(isinstance(m, str) for m in mech):
            raise SceneError(where("mechanisms"), "must be a list of mechanism ids", mech)
        mech = tuple(mech)
        if not mech:
            raise SceneError(where("mechanisms"), "must name at least one mechanism", list(mech))
        for m in mech:
            if m not in MECHANISMS:
                close = difflib.get_close_matches(m, list(MECHANISMS), n=1)
                hint = f"did you mean {close[0]!r}?" if close else "known: " + ", ".join(MECHANISMS)
                raise SceneError(where("mechanisms"), "unknown mechanism id", m, hint)
        if len(set(mech)) != len(mech):
            raise SceneError(where("mechanisms"), "must not repeat a mechanism", list(mech))
        set_(self, "mechanisms", mech)

        self._check_flow()
        self._check_angles(mech, defaults)
        self._check_rule(mech, defaults)

        for name, default in (("pressure_coefficient", 1.0), ("wartmann_duration", 4.0)):
            if getattr(self, name) is None:
                set_(self, name, default)
                defaults.append(name)
            elif getattr(self, name) <= 0:
                raise SceneError(where(name), "must be > 0", getattr(self, name))
        if self.barrier_height is not None and self.barrier_height <= 0:
            raise SceneError(where("barrier_height"), "must be > 0", self.barrier_height)
        # inputs that only some rungs read are checked wherever they are given: a negative mass is
        # a mistake in the file even where the closed forms do not read it
        for name, rule, bad in (("barrier_mass", "must be > 0 kg", lambda v: v <= 0),
                                ("barrier_damping", "must be >= 0 N s/m", lambda v: v < 0),
                                ("time_step", "must be > 0 s", lambda v: v <= 0),
                                ("duration", "must be > 0 s", lambda v: v <= 0)):
            value = getattr(self, name)
            if value is not None and bad(value):
                raise SceneError(where(name), rule, value)
        self._check_fidelity(mech, defaults)
        self._check_static(defaults)
        used = required_inputs(mech) | {"mechanisms", "fidelity", "time_step", "duration", "barrier_damping",
                                        "static_load", "earth_pressure_coefficient", "barrier_width"}
        set_(self, "defaults", tuple(d for d in defaults if d in used))

    def _check_rule(self, mech, defaults):
        """``[model] mechanism_rule``: 'maximum' (the default) or 'diagnosed' (needs run-up and a
        pile-up form to weigh; the map reads phi, Fr and theta, and says where it does not hold)."""
        rule = self.mechanism_rule
        if rule is None:
            object.__setattr__(self, "mechanism_rule", "maximum")   # the report's rule: not listed as a default
            return
        if rule not in MECHANISM_RULES:
            raise SceneError("model.mechanism_rule", "must be 'maximum' or 'diagnosed'", rule)
        if rule == "diagnosed" and ("run-up" not in mech or not any(m in PILEUP_FORMS for m in mech)):
            raise SceneError("model.mechanism_rule", "'diagnosed' weighs pile-up against run-up: model.mechanisms "
                             "must ask for run-up and pile-up-lo2000 or pile-up-hubl2009", list(mech))

    def _check_fidelity(self, mech, defaults):
        """Pick the level of the ladder the scene calls for, or check the one it asks for."""
        set_ = object.__setattr__
        if self.hydrograph is not None and not hasattr(self.hydrograph, "cumulative"):
            raise SceneError("debris.hydrograph", "must be a hydrograph CSV file name", self.hydrograph)
        if self.barrier_curve is not None and not isinstance(self.barrier_curve, BarrierCurve):
            raise SceneError("barrier.curve", "must be a force-deflection table or 'elastic', 'brake', 'lockup'",
                             self.barrier_curve)
        asked = self.fidelity
        if asked is not None and asked not in FIDELITY_LEVELS + ("auto",):
            raise SceneError("model.fidelity", "must be 'closed-form', 'time-marching', 'dynamic', 'dem' or 'auto'",
                             asked)
        pileup = [m for m in mech if m.startswith("pile-up")]
        if asked in (None, "auto"):
            level, why = self._auto_level(pileup)
            if asked is None:
                defaults.append("fidelity")
        else:
            level, why = asked, "asked for (model.fidelity)"
            self._check_asked(level, mech, pileup)
            if level != "dynamic" and self.barrier_curve is not None:
                why += "; the barrier curve is not used at this level"
        set_(self, "fidelity", level)
        set_(self, "fidelity_reason", why)
        if level == "dynamic":
            if self.barrier_mass is None:
                raise SceneError("barrier.mass", "is required by the dynamic model (kg of net, ropes and posts "
                                 "that move with the deposit)")
            if self.barrier_damping is None:
                set_(self, "barrier_damping", 0.0)
                defaults.append("barrier_damping")
        if level == "dem":
            self._check_dem()
        if level not in ("closed-form", "dem"):
            self._check_times(level, defaults)

    def _auto_level(self, pileup):
        """The level a scene calls for, and why (``model.fidelity`` absent or 'auto')."""
        if self.barrier_curve is not None and pileup:
            level, why = "dynamic", "the scene gives a barrier curve (barrier.curve)"
        elif self.hydrograph is not None:
            level, why = "time-marching", "the scene gives a hydrograph (debris.hydrograph)"
        else:
            level, why = "closed-form", "the scene gives neither a hydrograph nor a barrier curve"
        if self.barrier_curve is not None and not pileup:
            why += "; its barrier curve is not used: the dynamic model is of the pile-up mechanisms"
        return level, f"auto: {why}"

    def _check_asked(self, level, mech, pileup):
        """The level asked for can model this scene."""
        if level == "closed-form" and self.hydrograph is not None:
            raise SceneError("model.fidelity", "'closed-form' cannot follow the hydrograph of "
                             "debris.hydrograph", level, hint="use 'time-marching' or leave it to the tool")
        if level == "dem" and self.hydrograph is not None:
            raise SceneError("model.fidelity", "'dem' releases one block of debris onto the barrier; it does not "
                             "follow debris.hydrograph", level, hint="use 'time-marching' or 'dynamic'")
        if level == "dynamic" and self.barrier_curve is None:
            raise SceneError("model.fidelity", "'dynamic' needs a barrier curve (barrier.curve)", level)
        if level == "dynamic" and not pileup:
            raise SceneError("model.fidelity", "'dynamic' models the pile-up mechanisms (Section 7); "
                             "model.mechanisms asks for none", level)
        if level == "time-marching" and not any(m in MARCH_MECHANISMS for m in mech):
            raise SceneError("model.fidelity", "'time-marching' marches pile-up and run-up; "
                             "model.mechanisms asks for neither", level)

    def _check_times(self, level, defaults):
        """The time step and duration of the marching and dynamic levels (defaults where not given)."""
        set_ = object.__setattr__
        if self.time_step is None:
            set_(self, "time_step", _DEFAULT_TIME_STEP[level])
            defaults.append("time_step")
        inflow = self.inflow_time
        if self.duration is None:
            # long enough for the whole inflow and the motion after it, whatever the volume
            set_(self, "duration", max(_DEFAULT_DURATION, 2.0 * inflow))
            defaults.append("duration")
        if self.duration <= inflow:
            raise SceneError("model.duration", f"must outlast the inflow ({inflow:.4g} s, "
                             + ("the hydrograph's last row)" if self.hydrograph is not None else
                                "V/Q0)") + ", or the impact is cut off while debris still arrives",
                             self.duration, hint=f"raise it above {inflow:.4g} s, or leave it out")
        if self.time_step >= self.duration:
            raise SceneError("model.time_step", "must be smaller than model.duration", self.time_step)
        if self.duration / self.time_step > MAX_STEPS:     # 1e-9 s asked march for 4.4 TiB (issue 28)
            raise SceneError("model.time_step", f"gives more than {MAX_STEPS:.0e} steps to model.duration = "
                             f"{self.duration:g} s", self.time_step,
                             hint="a larger time step, or a shorter duration")

    def _check_dem(self):
        """The ``[dem]`` table of the DEM rung (issue 15) is a table; its keys are checked by
        :func:`flexbarrier.dem.dem_spec` (a layer above this one) in ``assess``, ``dem`` and
        :class:`~flexbarrier.study.Study`, before the engine is looked for."""
        if self.dem_table is not None and not isinstance(self.dem_table, Mapping):
            raise SceneError("dem", "must be a table", self.dem_table)

    def _check_static(self, defaults):
        """The static load of the retained deposit (issue 16): its form, K and the barrier width."""
        set_ = object.__setattr__
        kind = self.static_load
        if kind is None:
            kind = "earth"
            defaults.append("static_load")
        if kind not in STATIC_LOADS:
            raise SceneError("model.static_load", "must be " + ", ".join(repr(k) for k in STATIC_LOADS), kind)
        set_(self, "static_load", kind)
        k = self.earth_pressure_coefficient
        if kind == "earth":
            if k is None:
                k = DEFAULT_EARTH_PRESSURE
                defaults.append("earth_pressure_coefficient")
            elif isinstance(k, str):
                if k not in EARTH_PRESSURE_RULES:
                    raise SceneError("model.earth_pressure_coefficient", "must be a number within (0, "
                                     f"{MAX_EARTH_PRESSURE:g}] or one of " + ", ".join(map(repr, EARTH_PRESSURE_RULES)),
                                     k)
            elif not 0.0 < k <= MAX_EARTH_PRESSURE:
                raise SceneError("model.earth_pressure_coefficient", f"must be within (0, {MAX_EARTH_PRESSURE:g}] "
                                 "(the share of the deposit's potential energy its load passes to the barrier)", k)
        elif k is not None:
            raise SceneError("model.earth_pressure_coefficient", f"is for static_load = 'earth' "
                             f"('{kind}' sets it: {'1' if kind == 'hydrostatic' else '0'})", k)
        else:
            k = 1.0 if kind == "hydrostatic" else 0.0
        set_(self, "earth_pressure_coefficient", k)
        if self.barrier_width is not None and self.barrier_width <= 0:
            raise SceneError("barrier.width", "must be > 0 m", self.barrier_width)
        if self.barrier_width is None and self.width is not None:
            set_(self, "barrier_width", self.width)     # the flow width given is the barrier's
            defaults.append("barrier_width")
        if self.fidelity == "dynamic" and k > 0 and self.barrier_width is None:
            raise SceneError("barrier.width", "is required for the static load of the retained deposit when "
                             "the discharge is held (a derived flow width is not a barrier width)",
                             hint="give [barrier] width in m, or model.static_load = 'none'")

    def _check_flow(self):
        if self.volume <= 0:
            raise SceneError(where("volume"), "must be > 0 m^3", self.volume)
        if not 500.0 <= self.density <= 3000.0:
            hint = None
            if 0.5 <= self.density <= 3.0:
                hint = f"the report writes Mg/m^3: {self.density:g} Mg/m^3 = {self.density * 1000:g} kg/m^3"
            raise SceneError(where("density"), "must be within 500-3000 kg/m^3", self.density, hint)
        if self.velocity < 0:
            raise SceneError(where("velocity"), "must be >= 0 m/s", self.velocity)
        if self.depth <= 0:
            raise SceneError(where("depth"), "must be > 0 m", self.depth)
        if self.width is None and self.discharge is None:
            raise SceneError("debris.width", "give debris.width or debris.discharge")
        for name in ("width", "discharge"):
            value = getattr(self, name)
            if value is not None and value <= 0:
                raise SceneError(where(name), "must be > 0", value)
        if self.width is not None and self.discharge is not None:
            implied = self.velocity * self.depth * self.width
            if abs(implied - self.discharge) > 0.01 * self.discharge:
                raise SceneError(
                    "debris.discharge", "must equal velocity x depth x width within 1 %",
                    self.discharge, f"velocity x depth x width = {implied:g} m^3/s")
        if self.width is None and self.velocity == 0:
            raise SceneError(where("velocity"), "must be > 0 when the discharge is held "
                             "(a discharge cannot arrive at zero velocity)", self.velocity)
        # the model's domain in floating point: the energies grow as U0^2 to U0^5, the inflow time as
        # V / Q0; beyond a float's range they were null energies with exit 0 (issue 28, T05)
        u, v, h = self.velocity, self.volume, self.depth
        uh = u * h
        terms = (0.5 * self.density * v * u * u, self.density * u * u * u * u * u / h,
                 v / uh if uh > 0 else (math.inf if u > 0 else 0.0), uh * (self.width or 0.0))
        if self.hydrograph is not None:     # its own peak enters the march and the energy height (H10)
            up = float(max(self.hydrograph.velocity))
            hp = max(float(max(self.hydrograph.depth)), 1e-300)
            e5 = self.density * up * up * up * up * (up / hp)     # products, not **: inf, never OverflowError
            if not (math.isfinite(0.5 * self.density * v * up * up) and math.isfinite(e5)):
                raise SceneError(where("hydrograph"), "has a velocity whose energies leave a float's range "
                                 "(1/2 rho V U^2, rho U^5 / h)", up)
        if not all(math.isfinite(t) for t in terms):
            name = "velocity" if math.isfinite(terms[2]) and math.isfinite(terms[3]) else "depth"
            raise SceneError(where(name), "with the other flow values gives energies or times beyond a float's "
                             "range (1/2 rho V U0^2, rho U0^5 / h0, V / (U0 h0))", getattr(self, name))

    def _check_angles(self, mech, defaults):
        set_ = object.__setattr__
        needs_friction = [m for m in mech if m in _PILEUP_OR_RUNUP]
        if needs_friction and self.basal_friction_angle is None:
            raise SceneError(where("basal_friction_angle"),
                             f"required by mechanism {needs_friction[0]!r}")
        if self.path_angle is None:
            set_(self, "path_angle", 0.0)
            defaults.append("path_angle")
        for name in ("ramp_friction_angle", "deposit_angle"):
            if getattr(self, name) is None and self.basal_friction_angle is not None:
                set_(self, name, self.basal_friction_angle)
                defaults.append(name)
        for name in ("basal_friction_angle", "ramp_friction_angle", "deposit_angle", "path_angle"):
            value = getattr(self, name)
            if value is not None and not 0.0 <= value < 90.0:
                raise SceneError(where(name), "must be within [0, 90) degrees", value)
        if "run-up" in mech and self.deposit_angle + self.path_angle >= 90.0:
            raise SceneError("site.deposit_angle", "deposit_angle + path_angle must be < 90 degrees",
                             self.deposit_angle + self.path_angle)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], base=None) -> "Scene":
        """Build a scene from the nested tables of a scene file (unknown keys refused).

        ``base`` is the folder that a hydrograph file name is relative to (the scene
        file's folder when read with :meth:`from_toml`; the working folder otherwise).
        """
        if not isinstance(data, Mapping):
            raise SceneError("scene", "must be a table of tables", type(data).__name__)
        kwargs: dict[str, Any] = {}
        for table, content in data.items():
            if table not in _ALLOWED_TOP:
                raise _unknown(table, _ALLOWED_TOP, "")
            if table == "dem":          # the DEM's table: validated by `flexbarrier dem` and the dem rung
                kwargs["dem_table"] = content
                continue
            if table in ("name", "description"):
                if not isinstance(content, str):     # [name] written as a table named the study "{'first': 'x'}"
                    raise SceneError(table, "must be a string", content)
                if table == "name":
                    kwargs["name"] = content
                continue
            if not isinstance(content, Mapping):
                raise SceneError(table, "must be a table", content)
            for key, value in content.items():
                if key not in SCENE_KEYS[table]:
                    raise _unknown(key, SCENE_KEYS[table], f"{table}.")
                kwargs[SCENE_KEYS[table][key]] = value
        for required in ("volume", "density", "velocity", "depth"):
            if required not in kwargs:
                raise SceneError(where(required), "is required")
        if isinstance(kwargs.get("hydrograph"), str):
            path = Path(kwargs["hydrograph"])
            kwargs["hydrograph"] = read_hydrograph(path if base is None or path.is_absolute() else Path(base) / path)
        rating, dmax = kwargs.pop("barrier_rating_kJ", None), kwargs.pop("barrier_max_deflection", None)
        if "barrier_curve" in kwargs or rating is not None or dmax is not None:
            kwargs["barrier_curve"] = _barrier_curve(kwargs.get("barrier_curve"), rating, dmax)
        return cls(**kwargs)

    @classmethod
    def from_toml(cls, path) -> "Scene":
        """Read and validate a scene file; file and syntax errors become :class:`SceneError`."""
        return cls.from_dict(read_toml(path), base=Path(path).parent)

    # ---------------------------------------------------------------- views
    @property
    def held(self) -> str:
        """Which of width and discharge is held fixed ("discharge" when both are given)."""
        return "discharge" if self.discharge is not None else "width"

    @property
    def flow_discharge(self) -> float:
        """Q0 [m^3/s], given or derived."""
        return self.discharge if self.discharge is not None else self.velocity * self.depth * self.width

    @property
    def flow_width(self) -> float:
        """w [m], given or derived as Q0 / (U0 h0)."""
        return self.width if self.width is not None else self.discharge / (self.velocity * self.depth)

    @property
    def inflow_time(self) -> float:
        """How long debris arrives [s]: the hydrograph's last row, or V/Q0 at constant inflow."""
        if self.hydrograph is not None:
            return float(self.hydrograph.duration)
        return self.volume / self.flow_discharge if self.flow_discharge > 0 else 0.0

    def inputs(self) -> dict[str, float]:
        """Canonical inputs for :func:`flexbarrier.evaluate`, tied defaults resolved.

        Holds ``discharge`` or ``width`` as the scene does, so that a study that
        overrides velocity or depth derives the other one per sample.
        """
        x = {"volume": self.volume, "density": self.density, "velocity": self.velocity,
             "depth": self.depth, "path_angle": self.path_angle,
             "pressure_coefficient": self.pressure_coefficient,
             "wartmann_duration": self.wartmann_duration,
             "barrier_height": math.inf if self.barrier_height is None else self.barrier_height,
             "earth_pressure_coefficient": self.earth_pressure_coefficient}
        if self.barrier_width is not None:
            x["barrier_width"] = self.barrier_width
        x[self.held] = getattr(self, self.held)
        for name in ("basal_friction_angle", "ramp_friction_angle", "deposit_angle"):
            if getattr(self, name) is not None:
                x[name] = getattr(self, name)
        return x

    def echo(self) -> dict[str, Any]:
        """Every input as used, with the derived flow quantity and the defaults named."""
        out = {f.name: getattr(self, f.name) for f in fields(self)
               if f.name not in ("defaults", "hydrograph", "barrier_curve", "dem_table")}
        if self.fidelity == "dem":
            out["dem"] = dict(self.dem_table or {})
        out["mechanisms"] = list(self.mechanisms)
        if self.hydrograph is not None:
            out["hydrograph"] = {"rows": len(self.hydrograph.time), "duration_s": self.hydrograph.duration,
                                 "volume_m3": self.hydrograph.total_volume, "held": self.hydrograph.held}
        if self.barrier_curve is not None:
            c = self.barrier_curve
            out["barrier_curve"] = {"name": c.name, "kind": c.kind, "deflection_m": c.deflection.tolist(),
                                    "force_kN": (c.force / 1e3).tolist(), "capacity_m": c.capacity,
                                    "unloading": "elastic" if c.unloading_stiffness is None else "plastic",
                                    "energy_to_capacity_kJ": c.energy(c.capacity) / 1e3}
        out["width"] = self.flow_width if self.velocity > 0 else self.width
        out["discharge"] = self.flow_discharge
        out["held"] = self.held
        out["defaults"] = list(self.defaults)
        return out


_CURVE_KEYS = ("deflection_m", "force_kN", "capacity_m", "unloading_stiffness_kN_m")


def _barrier_curve(curve, rating, max_deflection):
    """``barrier.curve``: a table of points, or a parametric kind with a rating and a deflection."""
    if isinstance(curve, BarrierCurve):
        return curve
    if isinstance(curve, Mapping):
        for key in curve:
            if key not in _CURVE_KEYS:
                raise _unknown(key, _CURVE_KEYS, "barrier.curve.")
        for need in ("deflection_m", "force_kN"):
            if need not in curve:
                raise SceneError(f"barrier.curve.{need}", "is required (a list of numbers)")
        for key in ("energy_rating_kJ", "max_deflection"):
            if (rating if key == "energy_rating_kJ" else max_deflection) is not None:
                raise SceneError(f"barrier.{key}", "is for a parametric curve ('elastic', 'brake', 'lockup'); "
                                 "a table of points carries its own")
        def numbers(key):
            v = curve[key]
            if not isinstance(v, list) or not all(isinstance(a, (int, float)) and not isinstance(a, bool) for a in v):
                raise SceneError(f"barrier.curve.{key}", "must be a list of numbers", v)
            return [float(a) for a in v]
        ku = curve.get("unloading_stiffness_kN_m")
        cap = curve.get("capacity_m")
        for key, v in (("capacity_m", cap), ("unloading_stiffness_kN_m", ku)):
            if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float))):
                raise SceneError(f"barrier.curve.{key}", "must be a number", v)
        return BarrierCurve(numbers("deflection_m"), [1e3 * f for f in numbers("force_kN")], capacity=cap,
                            name="barrier.curve", unloading_stiffness=None if ku is None else 1e3 * float(ku))
    if curve is None:
        raise SceneError("barrier.curve", "is required with barrier.energy_rating_kJ and barrier.max_deflection "
                         "('elastic', 'brake' or 'lockup', or a table of points)")
    if not isinstance(curve, str):
        raise SceneError("barrier.curve", "must be 'elastic', 'brake', 'lockup' or a table of points", curve)
    for key, v in (("energy_rating_kJ", rating), ("max_deflection", max_deflection)):
        if v is None:
            raise SceneError(f"barrier.{key}", f"is required by the parametric curve {curve!r}")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not v > 0:
            raise SceneError(f"barrier.{key}", "must be a finite number > 0", v)
    return BarrierCurve.from_rating(curve, float(rating), float(max_deflection))
