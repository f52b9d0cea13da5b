"""The ``[analysis]`` table of a study, validated once into :class:`AnalysisSettings`.

Every key a user may set is here, with its type, its rule and its default, each written once;
the jobs read the settings, never the raw table. A bad value is one
:class:`~flexbarrier.errors.SceneError` line naming the key, the rule and the value.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, fields
from typing import Any, Mapping

from reliability.errors import finite_number

from .errors import SceneError

__all__ = ["AnalysisSettings", "ANALYSIS_KEYS", "METHODS"]


def _whole(key, value, minimum):
    """A whole number >= minimum; 1e6 written as a float is accepted when it is whole."""
    if finite_number(value) is None or value != int(value) or value < minimum:
        raise SceneError(f"analysis.{key}", f"must be a whole number >= {minimum}", value)
    return int(value)


def _max_samples() -> int:
    from reliability.montecarlo import MAX_SAMPLES  # on use: reading a scene does not load the engine
    return MAX_SAMPLES


def _at_most(key, value, maximum):
    if value > maximum:
        raise SceneError(f"analysis.{key}", f"must be <= {maximum:.0e} (more is several runs on their own seeds)",
                         value)
    return value


def _numbers(key, value, rule, ok):
    if not isinstance(value, list) or not value:
        raise SceneError(f"analysis.{key}", "must be a non-empty list of numbers", value)
    for v in value:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not ok(v):
            raise SceneError(f"analysis.{key}", f"each value must be {rule}", v)
    return tuple(float(v) for v in value)


def _fraction(key, value):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value < 1:
        raise SceneError(f"analysis.{key}", "must be a number within (0, 1)", value)
    return float(value)


def _samplers():
    """The engine's samplers, imported when a study asks for one: `flexbarrier --help` and `assess`
    build the CLI from this module and must not pay for the engine's pandas and scipy (issue 12)."""
    from reliability.montecarlo import SAMPLERS
    return SAMPLERS


def _choice(key, value, choices):
    if value not in choices:
        raise SceneError(f"analysis.{key}", "must be one of " + ", ".join(repr(c) for c in choices), value)
    return value


#: key -> (default, parser of a given value). The default is what the jobs use when the key is absent.
_SCHEMA = {
    "samples": (10**5, lambda v: _at_most("samples", _whole("samples", v, 1), _max_samples())),
    "sampler": ("mc", lambda v: _choice("sampler", v, _samplers())),
    "seed": (None, lambda v: _whole("seed", v, 0)),
    "energy_levels_kJ": (None, lambda v: _numbers("energy_levels_kJ", v, "a finite number > 0 kJ",
                                                  lambda x: math.isfinite(x) and x > 0)),
    "force_levels_kN": (None, lambda v: _numbers("force_levels_kN", v, "a finite number > 0 kN",
                                                 lambda x: math.isfinite(x) and x > 0)),
    "target_probabilities": (None, lambda v: _numbers("target_probabilities", v, "within (0, 1)",
                                                      lambda x: 0 < x < 1)),
    "overtopping_height": ("energy", lambda v: _choice("overtopping_height", v, ("energy", "deposit"))),
    # 2^16 samples a block: the study's default (docs/decisions.md), beside the engine's own 2^14
    "block": (2**16, lambda v: _whole("block", v, 1)),
    "replicates": (10, lambda v: _whole("replicates", v, 2)),
    "sensitivity_samples": (2 * 10**6, lambda v: _whole("sensitivity_samples", v, 1)),
    "surrogate": (None, lambda v: _choice("surrogate", v, ("pce",))),
    "surrogate_samples": (256, lambda v: _whole("surrogate_samples", v, 2)),
    "surrogate_validation": (256, lambda v: _whole("surrogate_validation", v, 0)),
    # least squares on every term of a degree, or a sparse set chosen by LARS (scikit-learn)
    "surrogate_fit": ("ols", lambda v: _choice("surrogate_fit", v, ("ols", "lars"))),
    # rare events (issue 13): plain sampling (with `sampler`), or subset simulation of each output
    "method": ("sampling", lambda v: _choice("method", v, METHODS)),
    "subset_p0": (0.1, lambda v: _fraction("subset_p0", v)),
    "subset_samples_per_level": (10**4, lambda v: _whole("subset_samples_per_level", v, 10)),
    # the widest flow the study treats as channelised: a derived width beyond it is reported
    "max_flow_width_m": (100.0, lambda v: _numbers("max_flow_width_m", [v], "a finite number > 0 m",
                                                   lambda x: math.isfinite(x) and x > 0)[0]),
    # importance sampling: runs at the design point, and a plain Monte Carlo pilot to check it
    "is_samples": (4000, lambda v: _whole("is_samples", v, 100)),
    "is_pilot_samples": (10**4, lambda v: _whole("is_pilot_samples", v, 0)),
}
#: What `[analysis] method` and `--method` accept.
METHODS = ("sampling", "subset", "is")
ANALYSIS_KEYS = tuple(_SCHEMA)


@dataclass(frozen=True)
class AnalysisSettings:
    """The ``[analysis]`` settings of a study, validated (see the module's table for the rules)."""

    samples: int = _SCHEMA["samples"][0]
    sampler: str = _SCHEMA["sampler"][0]
    seed: int | None = _SCHEMA["seed"][0]
    energy_levels_kJ: tuple | None = _SCHEMA["energy_levels_kJ"][0]
    force_levels_kN: tuple | None = _SCHEMA["force_levels_kN"][0]
    target_probabilities: tuple | None = _SCHEMA["target_probabilities"][0]
    overtopping_height: str = _SCHEMA["overtopping_height"][0]
    block: int = _SCHEMA["block"][0]
    replicates: int = _SCHEMA["replicates"][0]
    sensitivity_samples: int = _SCHEMA["sensitivity_samples"][0]
    surrogate: str | None = _SCHEMA["surrogate"][0]
    surrogate_samples: int = _SCHEMA["surrogate_samples"][0]
    surrogate_validation: int = _SCHEMA["surrogate_validation"][0]
    surrogate_fit: str = _SCHEMA["surrogate_fit"][0]
    method: str = _SCHEMA["method"][0]
    subset_p0: float = _SCHEMA["subset_p0"][0]
    subset_samples_per_level: int = _SCHEMA["subset_samples_per_level"][0]
    max_flow_width_m: float = _SCHEMA["max_flow_width_m"][0]
    is_samples: int = _SCHEMA["is_samples"][0]
    is_pilot_samples: int = _SCHEMA["is_pilot_samples"][0]

    @classmethod
    def from_dict(cls, table: Mapping[str, Any] | None) -> "AnalysisSettings":
        """Validate an ``[analysis]`` table; unknown keys are refused with the nearest known one."""
        table = {} if table is None else table
        if not isinstance(table, Mapping):
            raise SceneError("analysis", "must be a table", table)
        kwargs = {}
        for key, value in table.items():
            if key not in _SCHEMA:
                close = difflib.get_close_matches(key, ANALYSIS_KEYS, n=1)
                hint = f"did you mean {close[0]!r}?" if close else "known: " + ", ".join(ANALYSIS_KEYS)
                raise SceneError(f"analysis.{key}", "unknown key", hint=hint)
            kwargs[key] = _SCHEMA[key][1](value)
        out = cls(**kwargs)
        out.check_subset()
        return out

    def check_subset(self, p0=None, n=None):
        """p0 x samples per level must be a whole number of chains that divides the level."""
        p0 = self.subset_p0 if p0 is None else p0
        n = self.subset_samples_per_level if n is None else n
        seeds = p0 * n
        if abs(seeds - round(seeds)) > 1e-9 * n or round(seeds) < 1 or n % round(seeds):
            raise SceneError("analysis.subset_p0", f"times subset_samples_per_level ({n}) must be a whole "
                             "number of chains that divides it", p0)

    def given(self) -> dict:
        """The settings that differ from their defaults."""
        return {f.name: getattr(self, f.name) for f in fields(self) if getattr(self, f.name) != f.default}
