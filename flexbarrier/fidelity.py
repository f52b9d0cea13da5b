"""The fidelity ladder: evaluate a scene's mechanisms at the level it calls for.

Three levels, cheapest first:

``closed-form``
    The closed forms of Sections 2 and 6 (:func:`flexbarrier.evaluate`); constant inflow.
``time-marching``
    Pile-up and run-up marched in time (Appendix B, :func:`flexbarrier.march`),
    with the scene's constant inflow or its hydrograph. The lumped-mass and Wartmann &
    Salzmann methods have no rate equation and stay closed-form.
``dynamic``
    The pile-up mechanisms also through the Section 7 balance of forces against the scene's
    barrier curve (:func:`flexbarrier.interaction_fixed_step`): the work done on the barrier
    (``barrier_work_kJ``), its peak force, deflection and capacity check, beside -- never
    instead of -- the report's E_B, which stays the closed form (marched with a hydrograph: the
    march reproduces the closed form exactly at constant inflow) so that energies compare like
    with like at every level (issue 16).

With a hydrograph, the scene's velocity and depth are the nominal values of the hydrograph: a
sample's velocity and depth scale the hydrograph's columns by sample / nominal (so a study can
make the flow uncertain without a hydrograph per sample).

A sample whose impact is still under way at the level's ``duration`` gets NaN (the Monte Carlo
engine stops there and names the inputs): a longer duration is the fix, never a silent value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from .physics._common import MechanismResult
from .physics.mechanisms import evaluate
from .physics.timemarch import MARCH_MECHANISMS, T_MAX, march

__all__ = ["Level", "evaluate_level"]


@dataclass(frozen=True, eq=False)
class Level:
    """A rung of the ladder with what it needs (picklable; no file handles)."""

    name: str = "closed-form"
    time_step: float | None = None
    duration: float | None = None
    hydrograph: Any = None
    nominal_velocity: float | None = None
    nominal_depth: float | None = None
    curve: Any = None
    barrier_mass: float | None = None
    damping: float = 0.0
    scheme: str = "product"
    #: the dynamic model's largest step: the scene's time_step where it gives one, else none (the
    #: compiled core is adaptive; its error control sets the step, issue 12)
    max_step: float = math.inf

    @classmethod
    def of(cls, scene) -> "Level":
        given = "time_step" not in scene.defaults and scene.time_step is not None
        return cls(scene.fidelity, scene.time_step, scene.duration, scene.hydrograph, scene.velocity,
                   scene.depth, scene.barrier_curve, scene.barrier_mass, scene.barrier_damping or 0.0,
                   max_step=scene.time_step if given else math.inf)

    def marched(self, mechanism: str) -> bool:
        if mechanism not in MARCH_MECHANISMS or self.name == "closed-form":
            return False
        if self.name == "dynamic":   # marched only to follow a hydrograph (else exact as closed form)
            return self.hydrograph is not None
        return True

    def dynamic(self, mechanism: str) -> bool:
        return self.name == "dynamic" and mechanism.startswith("pile-up")

    def describe(self) -> dict:
        d = {"level": self.name}
        if self.name != "closed-form":
            d.update(time_step_s=self.time_step, duration_s=self.duration,
                     hydrograph=self.hydrograph is not None)
        if self.name == "dynamic":
            d.update(barrier_curve=self.curve.name, barrier_mass_kg=self.barrier_mass, damping_N_s_m=self.damping,
                     dynamic_integrator="adaptive Dormand-Prince 5(4), rtol 1e-7",
                     dynamic_max_step_s=None if math.isinf(self.max_step) else self.max_step)
        return d


def _scales(x, level):
    if level.hydrograph is None:
        return 1.0, 1.0
    return (np.asarray(x["velocity"], dtype=float) / level.nominal_velocity,
            np.asarray(x["depth"], dtype=float) / level.nominal_depth)


def evaluate_level(inputs: Mapping[str, np.ndarray], mechanisms, level: Level, *, curve=None,
                   only_dynamic: bool = False, dynamic: bool = True):
    """Per mechanism a :class:`~flexbarrier.MechanismResult`, and the dynamic extras.

    Returns ``(results, extras)``: ``results`` maps each mechanism to its result in the
    scene's order -- always the report's E_B (closed form, or marched with a hydrograph), the
    one quantity every level can compare; ``extras`` maps each dynamically modelled mechanism to
    a dict of ``barrier_work_kJ`` (the work done on the barrier up to its largest deflection: a
    different quantity, never compared with E_B), ``peak_force_kN``, ``max_deflection_m`` and
    ``capacity_exceeded`` (0/1). ``curve`` overrides the level's barrier curve (a candidate
    barrier's own). ``only_dynamic`` skips the E_B (``results`` is empty), ``dynamic=False``
    the Section 7 model (``extras`` is empty): a caller that has the one from elsewhere (a
    surrogate) does not pay for it twice.
    """
    results, extras = {}, {}
    ku, kh = _scales(inputs, level)
    if not only_dynamic:
        closed = [m for m in mechanisms if not level.marched(m)]
        results = dict(evaluate(inputs, closed)) if closed else {}
        for m in mechanisms:
            if level.marched(m):
                r = march(inputs, m, dt=level.time_step, t_max=level.duration, hydrograph=level.hydrograph,
                          scheme=level.scheme, series=False, velocity_scale=ku, depth_scale=kh)
                bad = np.asarray(r.status) == T_MAX
                energy = np.where(bad, np.nan, r.design_energy)
                height = None if r.runup_height is None else np.where(bad, np.nan, r.runup_height)
                results[m] = MechanismResult(energy, np.asarray(r.duration), height,
                                             np.zeros(np.shape(energy), np.int8))
    for m in mechanisms:
        if dynamic and level.dynamic(m):
            extras[m] = _dynamic(inputs, m, level, curve if curve is not None else level.curve, ku, kh)
    return ({} if only_dynamic else {m: results[m] for m in mechanisms}), extras


def _dynamic(inputs, mechanism, level, curve, ku, kh) -> dict:
    """The Section 7 model of one pile-up form: its outputs, NaN where a sample did not finish."""
    from .physics.interaction import interaction_batch
    form = "lo2000" if mechanism == "pile-up-lo2000" else "hubl2009"
    r = interaction_batch(inputs, curve, barrier_mass=level.barrier_mass, damping=level.damping,
                          max_step=level.max_step, t_max=level.duration, form=form, until="peak",
                          hydrograph=level.hydrograph, velocity_scale=ku, depth_scale=kh)
    bad = ~r.history["done"]

    def nan(a):
        return np.where(bad, np.nan, a)
    return {"barrier_work_kJ": nan(r.barrier_energy / 1e3), "peak_force_kN": nan(r.peak_force / 1e3),
            "max_deflection_m": nan(r.max_deflection),
            "capacity_exceeded": nan(np.asarray(r.capacity_exceeded, dtype=float))}
