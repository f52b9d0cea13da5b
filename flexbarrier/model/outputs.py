"""The outputs of a study's model: one registry of names, units, families and default levels
(issue 25). :class:`~flexbarrier.StudyModel` names its outputs from it, and the jobs, documents
and figures read labels, units and default levels from it rather than spelling names again.

A name is a base (``energy_kJ``), optionally with a mechanism (``energy_kJ:run-up``) or a
candidate's key (``fail:0:RX-050``, the key being "<position>:<catalogue name>").
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Output", "OUTPUTS", "spec", "name", "candidate_key"]


@dataclass(frozen=True)
class Output:
    """One output of a study's model.

    ``family`` is what it measures: ``energy``, ``force``, ``height``, ``deflection``, ``width``,
    ``probability``, ``indicator`` (0/1 per sample) or ``margin``; ``per`` is what a name
    qualifies (``mechanism``, ``candidate`` or None); ``levels`` the default levels of an
    exceedance curve where they do not depend on the study (an indicator's 0.5); ``when`` says
    which studies have it.
    """

    base: str
    label: str
    unit: str
    family: str
    when: str
    per: tuple = ()
    levels: tuple | None = None


def _o(base, label, unit, family, when, per=(), levels=None):
    return Output(base, label, unit, family, when, per, levels)


_HALF = (0.5,)
OUTPUTS: dict[str, Output] = {o.base: o for o in (
    _o("energy_kJ", "impact energy E_B (governing)", "kJ", "energy", "always", ("", "mechanism")),
    _o("energy_height_m", "energy height U0^2/2g", "m", "height", "always"),
    _o("runup_height_m", "run-up deposit height (eq. 6.18)", "m", "height", "with the run-up mechanism"),
    _o("design_force_kN", "design force", "kN", "force", "where a mechanism gives a force", ("", "mechanism")),
    _o("flow_width_m", "flow width Q0/(U0 h0)", "m", "width", "the discharge held, no hydrograph"),
    _o("pileup_probability", "probability of pile-up (mechanism map)", "-", "probability",
       "mechanism_rule = 'diagnosed'"),
    _o("outside_mechanism_map", "outside the mechanism map", "-", "indicator", "mechanism_rule = 'diagnosed'",
       levels=_HALF),
    _o("energy_diagnosed_kJ", "diagnosed impact energy p E_pile-up + (1 - p) E_run-up", "kJ", "energy",
       "mechanism_rule = 'diagnosed'"),
    _o("barrier_work_kJ", "work done on the barrier", "kJ", "energy", "the dynamic level", ("", "mechanism")),
    _o("peak_force_kN", "peak barrier force", "kN", "force", "the dynamic level", ("", "mechanism")),
    _o("max_deflection_m", "largest barrier deflection", "m", "deflection", "the dynamic level",
       ("", "mechanism")),
    _o("capacity_exceeded", "barrier capacity exceeded", "-", "indicator", "the dynamic level",
       ("", "mechanism"), _HALF),
    _o("energy_from_nothing", "barrier took more energy than was available", "-", "indicator",
       "the dynamic level, direct runs", levels=_HALF),
    _o("dem_peak_force_kN", "DEM peak barrier force", "kN", "force", "the DEM rung (its PCE)"),
    _o("dem_final_force_kN", "DEM final barrier force", "kN", "force", "the DEM rung (its PCE)"),
    _o("fail", "candidate fails", "-", "indicator", "a catalogue", ("candidate",), _HALF),
    _o("margin", "candidate's margin (> 0: fails)", "-", "margin", "a catalogue", ("candidate",)),
    _o("force_exceeded", "design force above the candidate's force capacity", "-", "indicator",
       "a catalogue with force_capacity_kN", ("candidate",), _HALF),
)}


def candidate_key(index: int, candidate_name: str) -> str:
    """The key of a candidate in output names: its position and name, so that one product listed
    at two heights (the same name twice) gives two outputs, not one."""
    return f"{index}:{candidate_name}"


def name(base: str, qualifier: str | None = None) -> str:
    """The output name of ``base`` (a key of :data:`OUTPUTS`), qualified by a mechanism or a
    candidate key; refuses a base that is not registered, or a qualifier it does not take."""
    o = OUTPUTS[base]
    if qualifier is None:
        if o.per and "" not in o.per:
            raise ValueError(f"output {base!r} needs a {o.per[0]}")
        return base
    if not [p for p in o.per if p]:
        raise ValueError(f"output {base!r} takes no qualifier ({qualifier!r})")
    return f"{base}:{qualifier}"


def spec(output_name: str) -> Output:
    """The registry entry of an output name (``KeyError`` for a name no model gives)."""
    base, _, rest = output_name.partition(":")
    o = OUTPUTS[base]
    if rest and not [p for p in o.per if p]:
        raise KeyError(output_name)
    if not rest and o.per and "" not in o.per:
        raise KeyError(output_name)
    return o

