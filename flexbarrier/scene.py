"""A scene: one site assessment -- the design event, the site, the barrier, and what is asked.

A scene file is TOML with the tables ``[debris]``, ``[site]``, ``[barrier]`` and
``[model]``; every key is a canonical input of DESIGN.md. The scene is validated on
construction: a bad value raises :class:`SceneError` with one line naming the field,
the rule and the value.
"""

from __future__ import annotations

import difflib
import math
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Mapping

from .mechanisms import DEFAULT_MECHANISMS, MECHANISMS, required_inputs

__all__ = ["Scene", "SceneError", "SCENE_KEYS"]


class SceneError(ValueError):
    """A user error in a scene or study: one line naming the field, the rule and the value."""

    def __init__(self, field_name: str, rule: str, value: Any = None, hint: str | None = None):
        self.field = field_name
        self.rule = rule
        self.value = value
        text = f"{field_name}: {rule}"
        if value is not None:
            text += f", got {value!r}"
        if hint:
            text += f" ({hint})"
        super().__init__(text)


#: Scene file layout: table -> key -> canonical name.
SCENE_KEYS: dict[str, dict[str, str]] = {
    "debris": {k: k for k in ("volume", "density", "velocity", "depth", "width", "discharge")},
    "site": {k: k for k in ("basal_friction_angle", "ramp_friction_angle", "deposit_angle",
                            "path_angle")},
    "barrier": {"height": "barrier_height"},
    "model": {k: k for k in ("pressure_coefficient", "mechanisms", "wartmann_duration")},
}
_WHERE = {canon: f"{table}.{key}" for table, keys in SCENE_KEYS.items() for key, canon in keys.items()}
_ALLOWED_TOP = set(SCENE_KEYS) | {"name", "description"}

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
    value = float(value)
    if not math.isfinite(value):
        raise SceneError(where(name), "must be finite", value)
    return value


@dataclass(frozen=True)
class Scene:
    """One site assessment, validated on construction.

    Parameters are the canonical inputs of DESIGN.md, in SI units and degrees.
    Give ``width`` or ``discharge`` (both only if Q0 = U0 h0 w within 1 %): the one
    given is held fixed and the other derived. ``ramp_friction_angle`` and
    ``deposit_angle`` default to ``basal_friction_angle`` (DESIGN.md; Appendix A.2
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
    pressure_coefficient: float | None = None
    mechanisms: tuple[str, ...] | None = None
    wartmann_duration: float | None = None
    name: str = ""
    defaults: tuple[str, ...] = field(default=(), compare=False)

    # ---------------------------------------------------------------- construction
    def __post_init__(self):
        set_ = object.__setattr__
        defaults: list[str] = []
        for required in ("volume", "density", "velocity", "depth"):
            if getattr(self, required) is None:
                raise SceneError(where(required), "is required")
        for f in fields(self):
            if f.name in ("mechanisms", "name", "defaults"):
                continue
            value = getattr(self, f.name)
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

        for name, default in (("pressure_coefficient", 1.0), ("wartmann_duration", 4.0)):
            if getattr(self, name) is None:
                set_(self, name, default)
                defaults.append(name)
            elif getattr(self, name) <= 0:
                raise SceneError(where(name), "must be > 0", getattr(self, name))
        if self.barrier_height is not None and self.barrier_height <= 0:
            raise SceneError(where("barrier_height"), "must be > 0", self.barrier_height)
        used = required_inputs(mech) | {"mechanisms"}
        set_(self, "defaults", tuple(d for d in defaults if d in used))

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
    def from_dict(cls, data: Mapping[str, Any]) -> "Scene":
        """Build a scene from the nested tables of a scene file (unknown keys refused)."""
        if not isinstance(data, Mapping):
            raise SceneError("scene", "must be a table of tables", type(data).__name__)
        kwargs: dict[str, Any] = {}
        for table, content in data.items():
            if table not in _ALLOWED_TOP:
                raise _unknown(table, _ALLOWED_TOP, "")
            if table in ("name", "description"):
                if table == "name":
                    kwargs["name"] = str(content)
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
        return cls(**kwargs)

    @classmethod
    def from_toml(cls, path) -> "Scene":
        """Read and validate a scene file; file and syntax errors become :class:`SceneError`."""
        return cls.from_dict(read_toml(path))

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

    def inputs(self) -> dict[str, float]:
        """Canonical inputs for :func:`flexbarrier.evaluate`, tied defaults resolved.

        Holds ``discharge`` or ``width`` as the scene does, so that a study that
        overrides velocity or depth derives the other one per sample.
        """
        x = {"volume": self.volume, "density": self.density, "velocity": self.velocity,
             "depth": self.depth, "path_angle": self.path_angle,
             "pressure_coefficient": self.pressure_coefficient,
             "wartmann_duration": self.wartmann_duration,
             "barrier_height": math.inf if self.barrier_height is None else self.barrier_height}
        x[self.held] = getattr(self, self.held)
        for name in ("basal_friction_angle", "ramp_friction_angle", "deposit_angle"):
            if getattr(self, name) is not None:
                x[name] = getattr(self, name)
        return x

    def echo(self) -> dict[str, Any]:
        """Every input as used, with the derived flow quantity and the defaults named."""
        out = {f.name: getattr(self, f.name) for f in fields(self) if f.name not in ("defaults",)}
        out["mechanisms"] = list(self.mechanisms)
        out["width"] = self.flow_width if self.velocity > 0 else self.width
        out["discharge"] = self.flow_discharge
        out["held"] = self.held
        out["defaults"] = list(self.defaults)
        return out


def read_toml(path) -> dict:
    """Read a TOML file; a missing file or a syntax error is a :class:`SceneError`."""
    path = Path(path)
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise SceneError(str(path), "file not found") from None
    except IsADirectoryError:
        raise SceneError(str(path), "is a directory, not a TOML file") from None
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(str(path), f"invalid TOML: {exc}") from None
    except UnicodeDecodeError:
        raise SceneError(str(path), "is not a UTF-8 text file") from None
