"""Judge: each candidate barrier against an :class:`~flexbarrier.model.Evaluation` (issue 25).

Numpy only: it reads what Evaluate computed -- at the candidate's own height, curve and rating
-- and computes nothing of the physics. A candidate fails when any of its modes does:

``energy``
    E_B above its rating (MEL or SEL), over the mechanisms not judged dynamically;
``overtopping``
    the overtopping height (the energy height U0^2/2g, or the run-up deposit of eq. 6.18 where
    the study asks for it) above its height, where it gives one;
``capacity``
    at the dynamic level with its own curve, its pile-up deflection at the curve's capacity;
``force``
    the design force above its ``force_capacity_kN``, where it gives one.

Its margin is the largest demand over capacity, less 1: > 0 exactly where it fails (the limit
state of the rare-event routes), NaN where the sample is.
"""

from __future__ import annotations

import numpy as np

__all__ = ["Verdict", "judge", "judge_variant"]


class Verdict:
    """A candidate's failure indicator, margin, force indicator (None without a force capacity)
    and modes: ``energy`` and ``overtopping`` (bool per sample), ``capacity`` and ``force`` (0/1, NaN
    where the sample is undefined); ``fail`` is 1 where any mode is."""

    __slots__ = ("fail", "margin", "force_exceeded", "modes", "ratios")

    def __init__(self, fail, margin, force_exceeded, modes, ratios=None):
        self.fail, self.margin, self.force_exceeded, self.modes = fail, margin, force_exceeded, modes
        #: demand over capacity of each mode (``energy``, ``height``, ``capacity:<m>``, ``force``)
        self.ratios = ratios or {}


def largest(arrays):
    """The elementwise maximum of arrays that broadcast together (NaN where any is NaN), without
    stacking them into one array first (what ``np.max(..., axis=0)`` of a list does)."""
    it = iter(arrays)
    out = np.asarray(next(it))
    for a in it:
        out = np.maximum(out, a)
    return out


def judge_variant(ev, index: int, cache: dict | None = None) -> Verdict:
    """The verdict on variant ``index`` (a candidate, >= 1) of the evaluation ``ev``; ``cache``
    keeps the governing energy of each (barrier height, mechanisms judged) for the next candidate
    that shares them."""
    plan = ev.plan
    v = plan.variants[index]
    dyn = plan.dynamic_mechanisms
    # samples: the last axis of any energy (a leading one runs over barrier heights)
    n = max([np.size(ev.derived["energy_height_m"])]
            + [np.shape(ev.results[m].energy)[-1] if np.ndim(ev.results[m].energy) else 1 for m in plan.mechanisms])
    judged = tuple(m for m in plan.mechanisms if not (v.own_curve and m in dyn))
    key = (plan.variant_height[index] if len(plan.heights) > 1 else 0, judged)
    cache = {} if cache is None else cache
    if key not in cache:
        cache[key] = largest(ev.energy_kJ(m, index) for m in judged) if judged else np.zeros(n)
    energy = cache[key]
    h_deposit = ev.runup_height_m(index)
    height = ev.derived["energy_height_m"] if plan.overtopping == "energy" or h_deposit is None else h_deposit
    over = (height > v.height) if v.checks_height else np.zeros(n, bool)
    run = ev.run(index) if v.own_curve else None
    dyn_fail = largest(run[f"capacity_exceeded:{m}"] for m in dyn) if run is not None else np.zeros(n)
    exceeded = energy > v.rating
    with np.errstate(invalid="ignore"):
        modes = {"energy": np.where(np.isnan(energy), np.nan, exceeded.astype(float)),   # NaN stays NaN
                 "overtopping": np.where(np.isnan(height), np.nan, np.asarray(over, dtype=float))
                 if v.checks_height else None,
                 "capacity": np.asarray(dyn_fail, dtype=float) if run is not None else None}
    fail = (exceeded | over | (np.asarray(dyn_fail) > 0)).astype(float)
    ratios = {"energy": np.asarray(energy, dtype=float) / v.rating}
    if v.checks_height:
        ratios["height"] = np.asarray(height, dtype=float) / v.height
    if run is not None:   # a sample the dynamic model could not finish stays NaN
        fail = np.where(np.isnan(dyn_fail), np.nan, fail)
        ratios.update({f"capacity:{m}": np.asarray(run[f"capacity_ratio:{m}"], dtype=float) for m in dyn})
    over_force = None
    forces = ev.design_forces_kN(index)
    if v.force_capacity is not None and forces:
        force = largest(forces.values())
        over_force = np.where(np.isnan(force), np.nan, (force > v.force_capacity).astype(float))
        modes["force"] = over_force
        # no force to judge (a run past its capacity gives none, issue 26): a failure by another
        # mode stands, anything else is undefined
        fail = np.where(np.isnan(over_force), np.where(fail == 1.0, 1.0, np.nan), np.fmax(fail, over_force))
        ratios["force"] = force / v.force_capacity
    margin = np.broadcast_to(largest(ratios.values()), (n,)) - 1.0
    return Verdict(fail, margin, over_force, modes, ratios)


def judge(ev, cache: dict | None = None) -> list[Verdict]:
    """The verdict on every candidate of the evaluation's plan, in its order (``cache``: governing
    energies already known, as :func:`judge_variant` keys them)."""
    cache = {} if cache is None else cache
    return [judge_variant(ev, v.index, cache) for v in ev.plan.candidates]
