"""The ``[uncertain.NAME]`` and ``[correlation]`` tables of a study file: which inputs may be
uncertain and in what support, each table's distribution checked against its input's rule, what
is uncertain checked against the scene (the held one of width and discharge, the DEM's
material), and the correlations between uncertain inputs."""

from __future__ import annotations

import math
from typing import Mapping

from reliability import SpecError, distribution
from reliability.errors import finite_number

from .scene import SceneError, where

#: Inputs a study may mark uncertain, with the interval their support must lie in.
UNCERTAIN_INPUTS = {
    "volume": (0.0, math.inf), "density": (500.0, 3000.0),
    "velocity": (0.0, math.inf), "depth": (0.0, math.inf),
    "width": (0.0, math.inf), "discharge": (0.0, math.inf),
    "basal_friction_angle": (0.0, 90.0), "ramp_friction_angle": (0.0, 90.0),
    "deposit_angle": (0.0, 90.0), "path_angle": (0.0, 90.0),
    "pressure_coefficient": (0.0, math.inf), "barrier_height": (0.0, math.inf),
    "barrier_width": (0.0, math.inf), "earth_pressure_coefficient": (0.0, 1.0),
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
        import difflib
        close = difflib.get_close_matches(name, list(UNCERTAIN_INPUTS), n=1)
        hint = f"did you mean {close[0]!r}?" if close else "known: " + ", ".join(UNCERTAIN_INPUTS)
        raise SceneError(f"uncertain.{name}", "unknown input", hint=hint)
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
    if "earth_pressure_coefficient" in unc and isinstance(scene.earth_pressure_coefficient, str):
        raise SceneError("uncertain.earth_pressure_coefficient", "model.earth_pressure_coefficient is a rule that "
                         "sets K per sample from the friction angle: give a number there, or leave K certain",
                         scene.earth_pressure_coefficient)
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
            if finite_number(rho) is None:
                raise SceneError(f"correlation.{a}.{b}", "must be a number within (-1, 1)", rho)
            if (b, a) in pairs:          # the later one was used and both echoed (issue 28)
                raise SceneError(f"correlation.{a}.{b}", f"gives the pair again (correlation.{b}.{a} = "
                                 f"{pairs[(b, a)]:g}): give each pair once", rho)
            pairs[(a, b)] = float(rho)
    return pairs


def _spec_error(exc: SpecError) -> SceneError:
    return SceneError(exc.field, exc.rule, exc.value, exc.hint)
