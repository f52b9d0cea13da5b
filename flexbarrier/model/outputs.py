"""The outputs of a study's model: one registry of names, units, families and default levels
(issue 25). :class:`~flexbarrier.StudyModel` names its outputs from it, and the jobs, documents
and figures read labels, units and default levels from it rather than spelling names again.

A name is a base (``energy_kJ``), optionally with a mechanism (``energy_kJ:run-up``) or a
candidate's key (``fail:0:RX-050``, the key being "<position>:<catalogue name>").
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Output", "OUTPUTS", "GOVERNING", "spec", "name", "candidate_key", "continuous", "levels"]


@dataclass(frozen=True)
class Output:
    """One output of a study's model.

    ``family`` is what it measures: ``energy``, ``force``, ``height``, ``deflection``, ``width``,
    ``probability``, ``indicator`` (0/1 per sample) or ``margin``; ``per`` is what a name
    qualifies (``mechanism``, ``candidate`` or None); ``when`` says which studies have it.

    ``levels`` are the levels of its exceedance curve in a Monte Carlo job: a tuple where they do
    not depend on the study (an indicator's 0.5), else what they are read from -- ``"ratings"``
    (the energy levels: [analysis] energy_levels_kJ, else the catalogue's ratings), ``"heights"``
    (the scene's barrier height, else a grid), ``"forces"`` (force_levels_kN, else the
    catalogue's force capacities, else a 1-2-5 grid), ``"capacity"`` (the barrier curve's
    deflection capacity), ``"flow_width_limit"`` ([analysis] max_flow_width_m); None: no curve.
    ``curve`` says whether ``simulate`` reports its curve under ``outputs`` (the others it tracks
    for a record of their own: the domain, the mechanism map).
    """

    base: str
    label: str
    unit: str
    family: str
    when: str
    per: tuple = ()
    levels: tuple | str | None = None
    curve: bool = False


def _o(base, label, unit, family, when, per=(), levels=None, curve=False):
    return Output(base, label, unit, family, when, per, levels, curve)


_HALF = (0.5,)
#: In the order ``simulate`` writes its ``outputs``.
OUTPUTS: dict[str, Output] = {o.base: o for o in (
    _o("energy_kJ", "impact energy E_B (governing)", "kJ", "energy", "always", ("", "mechanism"), "ratings", True),
    _o("energy_height_m", "energy height U0^2/2g", "m", "height", "always", levels="heights", curve=True),
    _o("runup_height_m", "run-up deposit height (eq. 6.18)", "m", "height", "with the run-up mechanism",
       levels="heights", curve=True),
    _o("barrier_work_kJ", "work done on the barrier", "kJ", "energy", "the dynamic level", ("", "mechanism"),
       "ratings", True),
    _o("peak_force_kN", "peak barrier force", "kN", "force", "the dynamic level", ("", "mechanism"), curve=True),
    _o("max_deflection_m", "largest barrier deflection", "m", "deflection", "the dynamic level",
       ("", "mechanism"), "capacity", True),
    _o("capacity_exceeded", "barrier capacity exceeded", "-", "indicator", "the dynamic level",
       ("", "mechanism"), _HALF, True),
    _o("design_force_kN", "design force", "kN", "force", "where a mechanism gives a force", ("", "mechanism"),
       "forces", True),
    _o("dem_peak_force_kN", "DEM peak barrier force", "kN", "force", "the DEM rung (its PCE)", levels="forces",
       curve=True),
    _o("dem_final_force_kN", "DEM final barrier force", "kN", "force", "the DEM rung (its PCE)", levels="forces",
       curve=True),
    _o("flow_width_m", "flow width Q0/(U0 h0)", "m", "width", "the discharge held (a hydrograph: at its peak row)",
       levels="flow_width_limit"),
    _o("energy_from_nothing", "deprecated: the run created energy (such a sample is now undefined)", "-",
       "indicator", "the dynamic level, direct runs", levels=_HALF),
    _o("overtopped_volume_m3", "debris volume overtopping the barrier", "m^3", "volume",
       "the dynamic level, direct runs; per candidate in `risk`", ("mechanism", "candidate")),
    _o("energy_diagnosed_kJ", "deprecated: the blend p E_pile-up + (1 - p) E_run-up (an energy no event has; "
       "use energy_mixture_kJ)", "kJ", "energy", "mechanism_rule = 'diagnosed'", levels="ratings"),
    _o("energy_mixture_kJ", "E_B of the event's diagnosed mechanism: pile-up with probability p, else run-up", "kJ",
       "energy", "mechanism_rule = 'diagnosed', a study", levels="ratings"),
    _o("outside_mechanism_map", "outside the mechanism map", "-", "indicator", "mechanism_rule = 'diagnosed'",
       levels=_HALF),
    _o("pileup_probability", "probability of pile-up (mechanism map)", "-", "probability",
       "mechanism_rule = 'diagnosed'", levels=_HALF),
    _o("fail", "candidate fails", "-", "indicator", "a catalogue", ("candidate",), _HALF),
    _o("margin", "candidate's margin (> 0: fails)", "-", "margin", "a catalogue", ("candidate",)),
    _o("risk_margin", "candidate's margin with overtopping as V / V_cap (> 0: fails, risk's event)", "-", "margin",
       "`risk`", ("candidate",)),
    _o("force_exceeded", "design force above the candidate's force capacity", "-", "indicator",
       "a catalogue with force_capacity_kN", ("candidate",), _HALF),
    _o("fails_by_energy", "E_B above the candidate's rating", "-", "indicator", "a catalogue", ("candidate",),
       _HALF),
    _o("fails_by_overtopping", "the height above the candidate's", "-", "indicator",
       "a catalogue with heights", ("candidate",), _HALF),
    _o("fails_by_capacity", "the candidate's own curve past its capacity", "-", "indicator",
       "the dynamic level, a parametric curve", ("candidate",), _HALF),
    # the energy ledger's terms, per sample (issue 26; model.stages.LEDGER, the identity in docs/inputs.md)
    *(_o(f"ledger_{t}_kJ", f"energy ledger: {t.replace('_', ' ')}", "kJ", "energy", "the dynamic level, direct runs",
         ("mechanism",)) for t in ("kinetic_arrived", "potential_released", "deposition_potential", "barrier_work",
                                   "static_load_work", "deposit_dissipation", "friction", "damping", "merge_loss",
                                   "overtopped_kinetic", "spilled_potential", "remaining_kinetic", "created")),
)}

#: The governing impact energy: the output every job reports first and factors by default.
GOVERNING = "energy_kJ"


def continuous(names) -> list[str]:
    """The outputs among ``names`` a design value can be read off: unqualified, not a 0/1
    indicator (what ``calibrate --output`` and ``sensitivity --output`` take)."""
    return [k for k in names if ":" not in k and k in OUTPUTS and OUTPUTS[k].family != "indicator"
            and (not OUTPUTS[k].per or "" in OUTPUTS[k].per)]


def levels(names, sources: dict) -> dict:
    """The exceedance levels of each output among ``names`` that has them: the registry's tuple, or
    ``sources[kind]`` for the study-dependent kinds (``ratings``, ``heights``, ...); a
    mechanism's ``energy_kJ:<m>`` takes its base's levels. Names without levels are left out."""
    out = {}
    for k in names:
        o = OUTPUTS.get(k.partition(":")[0])
        if o is None or o.levels is None or (":" in k and o.base != GOVERNING):
            continue
        out[k] = list(o.levels) if isinstance(o.levels, tuple) else list(sources[o.levels])
    return out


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

