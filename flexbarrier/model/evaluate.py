"""Evaluate: one batch of samples through the physics, once (issue 25).

:func:`evaluate` runs every stage a :class:`~flexbarrier.model.Plan` asks for -- E_B per
mechanism (closed form or marched; the run-up once per distinct barrier height), the Section 7
model per pile-up form and run (or its surrogates' prediction: a stage implementation, chosen by
the caller), the design forces per mechanism and variant, and the derived quantities (energy
height, diagnosed mechanism, flow width) -- into one frozen :class:`Evaluation`. Nothing here
judges a barrier (:mod:`flexbarrier.model.judge` does) or names an output
(:mod:`flexbarrier.model.outputs`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..physics.diagnosis import diagnosed_energy, froude_number, mixture_energy
from ..physics.existing import lumped_mass_energy
from ..physics.mechanisms import FORCE_MECHANISMS, MECHANISMS, PILEUP_FORMS
from ..physics.runup import energy_height
from ..physics.static import earth_pressure_coefficient
from . import stages
from .judge import largest
from .plan import Plan

__all__ = ["Evaluation", "evaluate", "DirectDynamic", "SurrogateDynamic", "raw_names"]

#: The Section 7 outputs of the scene's run, and of a candidate's run (what a surrogate is fitted to)
SCENE_RUN = ("barrier_work_kJ", "peak_force_kN", "max_deflection_m", "static_force_kN", "overtopped_volume_m3")
CANDIDATE_RUN = ("max_deflection_m", "peak_force_kN", "static_force_kN", "overtopped_volume_m3")
#: what a direct run of the scene's barrier adds: the energy ledger (issue 26) and its checks
CHECKS = ("created_share", "failed") + tuple(f"ledger_{t}_kJ" for t in stages.LEDGER)


def raw_names(plan: Plan) -> list[str]:
    """The smooth outputs of the dynamic model a plan runs (what a surrogate is fitted to): per
    run and pile-up form, ``<quantity>:<mechanism><suffix>``."""
    dyn = plan.dynamic_mechanisms
    names = [f"{q}:{m}" for m in dyn for q in SCENE_RUN]
    names += [f"{q}:{m}{r.suffix}" for r in plan.runs[1:] for m in dyn for q in CANDIDATE_RUN]
    return names


class DirectDynamic:
    """The Section 7 model itself, one :func:`~flexbarrier.interaction_batch` per pile-up form and
    run; with ``energy_check`` also the energy that was available to the barrier of the scene's
    run's energy ledger (:data:`CHECKS`)."""

    def __init__(self, energy_check: bool = True):
        self.energy_check = energy_check

    def __call__(self, plan: Plan, full) -> dict:
        out = {}
        dyn = plan.dynamic_mechanisms
        for j, r in enumerate(plan.runs):
            runs = stages.dynamic_runs(full, dyn, plan.level, r.curve, r.height)
            quantities = SCENE_RUN + (CHECKS if self.energy_check else ()) if j == 0 \
                else CANDIDATE_RUN
            for m in dyn:
                for q in quantities:
                    out[f"{q}:{m}{r.suffix}"] = runs[m][q]
        return out


class SurrogateDynamic:
    """The dynamic model's surrogates (``name -> fitted model``, each ``p(x)[p.output]``) in its
    place: their predictions at the sampled inputs they were fitted over."""

    def __init__(self, surrogates: dict):
        self.surrogates = surrogates

    def __call__(self, plan: Plan, full) -> dict:
        first = next(iter(self.surrogates.values()))
        x = {k: np.asarray(full[k], dtype=float) for k in first.joint.uncertain}
        return {k: np.asarray(p(x)[p.output]) for k, p in self.surrogates.items()}


@dataclass(frozen=True, eq=False)
class Evaluation:
    """One batch, evaluated: arrays per sample, and along a leading variant axis where a quantity
    depends on the barrier (read them through the methods, which take the variant's index).

    ``results``: mechanism -> :class:`~flexbarrier.MechanismResult` (the height-reading run-up
    with a leading axis over ``plan.heights`` where there is more than one); ``dynamic``: per
    Section 7 run of ``plan.runs`` a dict ``<quantity>:<mechanism>`` -> array, with the capacity
    indicator ``capacity_exceeded:<m>`` and the margin's ``capacity_ratio:<m>`` against the run's
    curve; ``forces``: per variant None (not asked for) or mechanism -> dict of ``design_force``,
    ``impact_force``, ``static_force`` [N] and ``deposit_height`` [m]; ``derived``: the energy
    height, and where the plan has them the diagnosed mechanism's, flow width and DEM outputs.
    """

    plan: Plan
    inputs: dict
    results: dict
    dynamic: tuple
    forces: tuple
    derived: dict
    raw: dict
    #: the forces in kN, per record of ``forces`` (variants at one height share theirs)
    _kN: dict = field(default_factory=dict, repr=False)

    def _row(self, a, variant, mechanism=None):
        if len(self.plan.heights) == 1 or (mechanism is not None and not MECHANISMS[mechanism].reads_height):
            return a
        return np.asarray(a)[self.plan.variant_height[variant]]

    def energy_kJ(self, mechanism: str, variant: int = 0) -> np.ndarray:
        """E_B of a mechanism at a variant's barrier [kJ]."""
        return self._row(np.asarray(self.results[mechanism].energy), variant, mechanism) / 1e3

    def runup_height_m(self, variant: int = 0):
        """The run-up's deposit height of eq. 6.18 at a variant's barrier [m] (None without run-up)."""
        r = self.results.get("run-up")
        return None if r is None else np.asarray(self._row(np.asarray(r.runup_height), variant, "run-up"))

    def run(self, variant: int = 0) -> dict | None:
        """The Section 7 outputs of a variant's run (None where it needs none)."""
        j = self.plan.variant_run[variant] if self.plan.variant_run else -1
        return None if j < 0 else self.dynamic[j]

    def flow_energy_kJ(self) -> np.ndarray:
        """The flow's whole kinetic energy 1/2 rho V U0^2 [kJ] (what measured barrier work shares
        are divided by; eq. 2.1's lumped mass)."""
        x = self.inputs
        return np.asarray(lumped_mass_energy(x["volume"], x["density"], x["velocity"])) / 1e3

    def froude_number(self) -> np.ndarray:
        """U0 / sqrt(g h0) of the approaching front [-] (the mechanism map's and Hübl's); with a
        hydrograph at its peak-velocity row (:func:`peak_row`)."""
        u, h, _ = peak_row(self.inputs, self.plan.level)
        return np.asarray(froude_number(u, h))

    def design_forces_kN(self, variant: int = 0) -> dict:
        """Design force of each force-giving mechanism at a variant's barrier [kN]."""
        f = self.forces[variant]
        if f is None:
            return {}
        if id(f) not in self._kN:
            self._kN[id(f)] = {m: np.asarray(r["design_force"]) / 1e3 for m, r in f.items()}
        return dict(self._kN[id(f)])

    def retention_ratio(self, variant: int = 0) -> np.ndarray:
        """V / V_cap(H) at a variant's height, largest over the mechanisms that leave a deposit: > 1
        exactly where the closed forms' overtopped volume is > 0 (``risk``'s continuous limit state)."""
        plan = self.plan
        heights = stages.stack_heights(self.inputs, plan.heights)
        height = heights[plan.variant_height[variant]] if len(plan.heights) > 1 else heights
        v = np.asarray(self.inputs["volume"], dtype=float)
        out = [v / stages.capacity_volume(self.inputs, m, height) for m in plan.mechanisms if m in FORCE_MECHANISMS]
        return largest(out) if out else np.zeros(np.shape(v))

    def overtopped_m3(self, variant: int = 0) -> np.ndarray:
        """The debris volume a variant's barrier cannot retain [m^3], largest over the mechanisms
        that leave a deposit (issue 27: its overtopping is this > 0, not the energy height): its
        Section 7 run's where it has one, else max(V - V_cap(H), 0) at its height (0 without one)."""
        f = self.forces[variant]
        if f:
            return largest(np.asarray(r["overtopped_volume"], dtype=float) for r in f.values())
        plan = self.plan
        heights = stages.stack_heights(self.inputs, plan.heights)
        height = heights[plan.variant_height[variant]] if len(plan.heights) > 1 else heights
        run = self.run(variant)
        vols = [np.asarray(run[f"overtopped_volume_m3:{m}"], dtype=float)
                if run is not None and f"overtopped_volume_m3:{m}" in run else stages.overtopped_volume(self.inputs, m,
                                                                                                         height)
                for m in plan.mechanisms if m in FORCE_MECHANISMS]
        return largest(vols) if vols else np.zeros(np.shape(self.inputs["volume"]))


_DIRECT = DirectDynamic()


def _runs(plan, raw) -> tuple:
    dyn = plan.dynamic_mechanisms
    out = []
    for j, r in enumerate(plan.runs):
        d = {}
        for m in dyn:
            for q in SCENE_RUN + CHECKS if j == 0 else CANDIDATE_RUN:
                if f"{q}:{m}{r.suffix}" in raw:
                    d[f"{q}:{m}"] = raw[f"{q}:{m}{r.suffix}"]
            d[f"capacity_exceeded:{m}"], d[f"capacity_ratio:{m}"] = stages.capacity(d[f"max_deflection_m:{m}"], r.curve)
        out.append(d)
    return tuple(out)


def _forces(plan, full, results, dynamic) -> tuple:
    """Per variant (those that are judged on a force, and the scene's) the design forces: one
    record per distinct (barrier height, Section 7 run), shared by the variants that have it."""
    k = np.asarray(full.get("earth_pressure_coefficient", 0.0), dtype=float)
    statics = {m: stages.static_forces(full, plan.heights, m) for m in plan.mechanisms if m in FORCE_MECHANISMS}
    stacked = len(plan.heights) > 1
    heights = stages.stack_heights(full, plan.heights)
    impact, shared = {}, {}
    out = []
    for v in plan.variants:
        if v.index > 0 and v.force_capacity is None:
            out.append(None)
            continue
        row = plan.variant_height[v.index]
        key = (row, plan.variant_run[v.index] if plan.variant_run else -1)
        if key in shared:             # a variant at the same height and run as one before: its forces
            out.append(shared[key])
            continue
        height = heights[row] if stacked else heights
        recs = {}
        for m, (static_all, height_all) in statics.items():
            static = None if static_all is None else (static_all[row] if stacked else static_all)
            if m == "run-up" and static is None:
                continue
            dep = None if height_all is None else (height_all[row] if stacked else height_all)
            nan = np.full(np.shape(static) if static is not None else (), np.nan)
            rec = {"static_force": nan if static is None else np.where(k > 0, static, np.nan),
                   "earth_pressure_coefficient": k,
                   "deposit_height": nan if dep is None else dep, "impact_force": nan}
            if plan.level.dynamic(m):
                run = dynamic[plan.variant_run[v.index]]
                rec["load_cases"] = stages.dynamic_load_cases(full, run, m, height)
                rec["overtopped_volume"] = np.asarray(run[f"overtopped_volume_m3:{m}"], dtype=float)
            else:
                f_a = None
                if m != "run-up":
                    if m not in impact:
                        impact[m] = np.asarray(stages.impact_force(full, m, plan.level), dtype=float)
                    rec["impact_force"] = f_a = impact[m]
                duration = np.asarray(results[m].duration)
                if stacked and MECHANISMS[m].reads_height:     # run-up's T_s has the heights' axis
                    duration = duration[row]
                rec["load_cases"] = stages.load_cases(full, m, height, f_a, duration)
                rec["overtopped_volume"] = stages.overtopped_volume(full, m, height)
            rec["design_force"], rec["design_load_case"] = stages.design_load(rec["load_cases"])
            recs[m] = rec
        shared[key] = recs
        out.append(recs)
    return tuple(out)


def _derived(plan, full, results, stage) -> dict:
    d = {"energy_height_m": np.asarray(energy_height(peak_velocity(full, plan.level)))}
    if plan.mechanism_map is not None:
        energies = {m: np.asarray(results[m].energy)[0] / 1e3 if (len(plan.heights) > 1 and
                                                                 MECHANISMS[m].reads_height)
                    else np.asarray(results[m].energy) / 1e3 for m in plan.mechanisms}
        mmap = plan.mechanism_map
        u, h, _ = peak_row(full, plan.level)          # a hydrograph's own peak, not the scene's U0 (issue 29)
        p = mmap.probability(full["basal_friction_angle"], u, h, full.get("path_angle", 0.0))
        pile = np.max([energies[m] for m in PILEUP_FORMS if m in energies], axis=0)
        maximum = np.max([energies[m] for m in plan.mechanisms], axis=0)
        d.update(pileup_probability=p, outside_mechanism_map=np.isnan(p).astype(float),
                 energy_diagnosed_kJ=diagnosed_energy(p, pile, energies["run-up"], maximum))
        if "mechanism_draw" in full:     # a study's sample: the event's own mechanism (issue 26)
            d["energy_mixture_kJ"] = mixture_energy(p, full["mechanism_draw"], pile, energies["run-up"], maximum)
    if plan.dem is not None and isinstance(stage, SurrogateDynamic):   # the DEM's forces, beside E_B
        d.update(stage(plan, full))
    if "discharge" in full and "width" not in full:
        d["flow_width_m"] = flow_width(full, plan.level)
    return d


def peak_row(full, level):
    """U, h and the row [1-based, None without a hydrograph] of the approach a sample is judged at:
    its U0, h0, or with a hydrograph the row of its peak velocity, scaled as the sample scales
    the hydrograph (issue 29: the mechanism map's Froude number and the flow width were the
    scene's 9 m/s where the surge peaks at 11 m/s)."""
    if level.hydrograph is None:
        return full["velocity"], full["depth"], None
    ku, kh = stages.scales(full, level)
    hy = level.hydrograph
    k = int(np.argmax(hy.velocity))
    return ku * float(hy.velocity[k]), kh * float(hy.depth[k]), k + 1


def peak_velocity(full, level):
    """The approach velocity the energy height is of: the scene's (the sample's) U0, or with a
    hydrograph its own peak, max_t U(t), scaled as the sample scales the hydrograph (issue 29: a
    surge peaking at 11 m/s was judged on the scene's 9 m/s, 4.13 m against 6.17 m)."""
    return peak_row(full, level)[0]


def flow_width(full, level=None):
    """The flow width the held discharge implies, Q0 / (U0 h0): a sample whose width runs to
    kilometres has left the channelised flows the report treats (issue 14, item 5). With a
    hydrograph that holds the discharge, Q / (U h) at its peak-velocity row (:func:`peak_row`; a
    width-held hydrograph gives its widths). Kept finite (at most the largest float; 0 without a
    flow) so that the engine can count it."""
    if level is not None and level.hydrograph is not None:
        hy = level.hydrograph
        if hy.held == "width":
            return np.asarray(0.0 * np.asarray(full["velocity"], dtype=float) + float(np.max(hy.width)))
        u, h, k = peak_row(full, level)
        uh = np.asarray(u, dtype=float) * np.asarray(h, dtype=float)
        q = np.broadcast_to(float(hy.discharge[k - 1]), np.shape(uh))
    else:
        uh = np.asarray(full["velocity"], dtype=float) * np.asarray(full["depth"], dtype=float)
        q = np.asarray(full["discharge"], dtype=float)
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        w = np.where(uh > 0, q / uh, np.where(q > 0, np.inf, 0.0))
    return np.minimum(w, np.finfo(float).max)


def full_inputs(plan: Plan, x) -> dict:
    """The plan's fixed inputs with the sampled ``x`` over them, each tied default following its
    sampled source sample by sample (:func:`~flexbarrier.model.plan.untie`)."""
    full = dict(plan.fixed)
    full.update(x)
    for tied, source in plan.ties:
        if tied not in full and source in full:
            full[tied] = full[source]
    rule = full.get("earth_pressure_coefficient")
    if isinstance(rule, str):      # K from the material, per sample (issue 26): at rest, or Coulomb's active
        full["earth_pressure_coefficient"] = np.asarray(earth_pressure_coefficient(
            rule, full["basal_friction_angle"], full.get("deposit_angle")), dtype=float)
    return full


def evaluate(plan: Plan, x, dynamic: Any = None) -> Evaluation:
    """Evaluate a batch: the plan's fixed inputs with the sampled ``x`` over them.

    ``dynamic`` is the Section 7 stage: :class:`DirectDynamic` (default) or
    :class:`SurrogateDynamic`; it is called only where the plan has a dynamic mechanism (and, at
    the DEM rung, for the DEM's forces).
    """
    full = full_inputs(plan, x)
    stage = _DIRECT if dynamic is None else dynamic
    results = stages.energies(full, plan.mechanisms, plan.level, plan.heights)
    raw = stage(plan, full) if plan.dynamic_mechanisms else {}
    runs = _runs(plan, raw)
    forces = _forces(plan, full, results, runs)
    return Evaluation(plan, full, results, runs, forces, _derived(plan, full, results, stage), raw)
