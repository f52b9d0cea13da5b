"""Plan -> Evaluate -> Judge -> named outputs: one batch of a study's model (issue 25).

:func:`run` is the one entry the study layer calls per batch: it evaluates the plan's physics
once (:func:`~flexbarrier.model.evaluate`), judges every candidate on that evaluation
(:func:`~flexbarrier.model.judge`), and names the outputs from the registry
(:mod:`flexbarrier.model.outputs`), every array broadcast to the batch's samples.
"""

from __future__ import annotations

import numpy as np

from ..physics.barrier import capacity_exceeded
from .evaluate import Evaluation, SurrogateDynamic, evaluate
from .judge import judge, largest
from .outputs import name
from .plan import Plan
from .stages import CREATED_TOLERANCE, LEDGER

__all__ = ["run", "named_outputs", "evaluate_level"]


def _dynamic_quantities(ev: Evaluation, direct: bool) -> dict:
    """The Section 7 model's work, peak force, deflection and capacity check of the scene's
    barrier, per mechanism and largest over them, and (direct runs) whether the barrier took more
    than was available."""
    dyn = ev.plan.dynamic_mechanisms
    run = ev.dynamic[0]
    out = {}
    for q in ("barrier_work_kJ", "peak_force_kN", "max_deflection_m"):
        for m in dyn:
            out[name(q, m)] = run[f"{q}:{m}"]
        out[q] = largest(run[f"{q}:{m}"] for m in dyn)
    for m in dyn:
        out[name("capacity_exceeded", m)] = run[f"capacity_exceeded:{m}"]
    out["capacity_exceeded"] = capacity_exceeded(out["max_deflection_m"], ev.plan.level.curve.capacity)
    if direct:   # deprecated (issue 26): 1 where the run created energy, a sample now undefined
        over = [np.where(np.isnan(run[f"created_share:{m}"]), np.nan,
                         (run[f"created_share:{m}"] > CREATED_TOLERANCE).astype(float)) for m in dyn]
        out["energy_from_nothing"] = largest(over)
        for m in dyn:
            out[name("overtopped_volume_m3", m)] = run[f"overtopped_volume_m3:{m}"]
            created = run[f"created_share:{m}"] > CREATED_TOLERANCE     # undefined: its ledger is not averaged in
            for t in LEDGER:
                out[name(f"ledger_{t}_kJ", m)] = np.where(created, np.nan, run[f"ledger_{t}_kJ:{m}"])
    return out


def named_outputs(ev: Evaluation, *, direct: bool = True, overtopped: bool = False) -> dict:
    """The named outputs of an evaluation: the scene's barrier, then each candidate's verdict
    (``overtopped``: with each candidate's ``overtopped_volume_m3:<key>``, what ``risk`` judges
    overtopping on)."""
    plan = ev.plan
    mechs = plan.mechanisms
    energies = {m: ev.energy_kJ(m) for m in mechs}
    out = {"energy_kJ": largest(energies[m] for m in mechs),
           "energy_height_m": ev.derived["energy_height_m"]}
    for m in mechs:
        out[name("energy_kJ", m)] = energies[m]
    if "run-up" in ev.results:
        out["runup_height_m"] = ev.runup_height_m()
    out.update((k, v) for k, v in ev.derived.items() if k != "energy_height_m")
    if plan.dynamic_mechanisms:   # the Section 7 model's own quantities, beside E_B (never maximised with it)
        out.update(_dynamic_quantities(ev, direct))
    forces = ev.design_forces_kN()
    for m, f in forces.items():
        out[name("design_force_kN", m)] = f
    if forces:
        out["design_force_kN"] = largest(forces.values())
    n = max(np.size(v) for v in out.values())
    out = {k: np.broadcast_to(v, (n,)) for k, v in out.items()}
    # the scene's governing energy is the judge's for a candidate at the scene's height
    known = {(plan.variant_height[0] if len(plan.heights) > 1 else 0, tuple(mechs)): out["energy_kJ"]}
    for v, verdict in zip(plan.candidates, judge(ev, known)):
        if verdict.force_exceeded is not None:
            out[name("force_exceeded", v.key)] = np.broadcast_to(verdict.force_exceeded, (n,))
        out[name("fail", v.key)] = np.broadcast_to(np.asarray(verdict.fail, dtype=float), (n,))
        out[name("margin", v.key)] = np.broadcast_to(verdict.margin, (n,))
        for mode in ("energy", "overtopping", "capacity"):    # which way it fails (select's by_mode)
            if verdict.modes.get(mode) is not None:
                out[name(f"fails_by_{mode}", v.key)] = np.broadcast_to(verdict.modes[mode], (n,))
        if overtopped:     # risk (issue 27): overtopping is the overtopped volume, and its limit state V / V_cap
            out[name("overtopped_volume_m3", v.key)] = np.broadcast_to(ev.overtopped_m3(v.index), (n,))
            ratios = [r for k, r in verdict.ratios.items() if k != "height"]
            if v.checks_height:
                ratios.append(ev.retention_ratio(v.index))
            out[name("risk_margin", v.key)] = np.broadcast_to(largest(ratios), (n,)) - 1.0
    return out


def run(plan: Plan, x, dynamic=None, *, overtopped: bool = False) -> dict:
    """One batch: the named outputs of ``plan`` at the sampled inputs ``x`` (``dynamic``: the
    Section 7 stage, :class:`~flexbarrier.model.DirectDynamic` by default; ``overtopped``: each
    candidate's overtopped volume beside its verdict)."""
    ev = evaluate(plan, x, dynamic)
    return named_outputs(ev, direct=not isinstance(dynamic, SurrogateDynamic), overtopped=overtopped)


def evaluate_level(inputs, mechanisms, level, *, curve=None, only_dynamic: bool = False, dynamic: bool = True):
    """Deprecated (issue 25): the model's stages, called one by one as ``fidelity.evaluate_level``
    did; use :func:`flexbarrier.model.plan` and :func:`flexbarrier.model.evaluate`.

    Returns ``(results, extras)`` as before: each mechanism's :class:`~flexbarrier.MechanismResult`
    (empty with ``only_dynamic``) and each dynamically modelled mechanism's Section 7 outputs
    against ``curve`` (the level's where None; empty with ``dynamic=False``).
    """
    import warnings

    from . import stages
    warnings.warn("flexbarrier.evaluate_level is deprecated: use flexbarrier.model.plan and "
                  "flexbarrier.model.evaluate (one Evaluation of every variant)", DeprecationWarning, stacklevel=2)
    results = {} if only_dynamic else stages.energies(inputs, list(mechanisms), level)
    extras = {m: stages.dynamic_run(inputs, m, level, level.curve if curve is None else curve)
              for m in mechanisms if dynamic and level.dynamic(m)}
    return results, extras
