"""Plan: what one study's model evaluates, resolved once per study and candidate list (issue 25).

A :class:`Plan` holds the rung of the fidelity ladder (:class:`Level`), the mechanisms, the
fixed inputs (tied defaults resolved, except those that follow a sampled input: those are
resolved per sample by :func:`flexbarrier.model.evaluate`), and the **variants** of the barrier:
variant 0 is the scene's barrier, variants 1..N the catalogue candidates, each with its own
height, rating, force capacity and -- at the dynamic level with a parametric curve -- its own
barrier curve, built here once. Everything a variant needs from the physics is then asked for
once per batch: the run-up once per distinct barrier height, the Section 7 model once per
pile-up form and distinct (curve, height) pair.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from ..physics.barrier import BarrierCurve
from ..physics.mechanisms import MECHANISMS

__all__ = ["Level", "Variant", "DynamicRun", "Plan", "plan", "TIES", "untie"]

#: The tied defaults of docs/inputs.md: (the default, the input it follows).
TIES = (("ramp_friction_angle", "basal_friction_angle"), ("deposit_angle", "basal_friction_angle"),
        ("barrier_width", "width"))


def untie(fixed, defaults, sampled) -> tuple[dict, tuple]:
    """The fixed inputs without each tied default whose source is sampled, and those ties: a
    default the scene resolved from its own value must follow the sampled one instead, per sample
    (:func:`flexbarrier.model.evaluate` resolves them, once a batch)."""
    ties = tuple((tied, source) for tied, source in TIES if tied in defaults and source in sampled)
    return {k: v for k, v in fixed.items() if k not in {t for t, _ in ties}}, ties


@dataclass(frozen=True, eq=False)
class Level:
    """A rung of the ladder with what it needs (picklable; no file handles).

    The levels, cheapest first (the DEM is the costliest, but it is a different kind of model:
    it stands beside the dynamic level, not above it in the report):

    ``closed-form``
        The closed forms of Sections 2 and 6 (:func:`flexbarrier.evaluate`); constant inflow.
    ``time-marching``
        Pile-up and run-up marched in time (Appendix B, :func:`flexbarrier.march`), with the
        scene's constant inflow or its hydrograph. The lumped-mass and Wartmann & Salzmann
        methods have no rate equation and stay closed-form.
    ``dem``
        The closed forms, and beside them the distinct-element model of Section 4
        (:mod:`flexbarrier.dem`, an optional engine): the diagnosed mechanism and the force the
        DEM measures on the barrier (the probabilistic jobs go through a PCE of its forces).
    ``dynamic``
        The pile-up mechanisms also through the Section 7 balance of forces against a barrier
        curve (:func:`flexbarrier.interaction_batch`): the work done on the barrier, its peak
        force, deflection and capacity check, beside -- never instead of -- the report's E_B,
        which stays the closed form (marched with a hydrograph).

    With a hydrograph, the scene's velocity and depth are the nominal values of the hydrograph:
    a sample's velocity and depth scale the hydrograph's columns by sample / nominal.
    """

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
        """Whether the mechanism's E_B comes from Appendix B's march at this level."""
        if not MECHANISMS[mechanism].marchable or self.name in ("closed-form", "dem"):
            return False
        if self.name == "dynamic":   # marched only to follow a hydrograph (else exact as closed form)
            return self.hydrograph is not None
        return True

    def dynamic(self, mechanism: str) -> bool:
        """Whether the Section 7 model follows the mechanism at this level (the pile-up forms)."""
        return self.name == "dynamic" and MECHANISMS[mechanism].pileup

    def describe(self) -> dict:
        d = {"level": self.name}
        if self.name != "closed-form":
            d.update(time_step_s=self.time_step, duration_s=self.duration,
                     hydrograph=self.hydrograph is not None)
        if self.name == "dem":
            d = {"level": "dem", "engine": "Yade (flexbarrier.dem; Section 4's set-up from the scene's [dem] table)",
                 "energy": "the report's E_B (closed forms); the DEM gives the mechanism and the barrier force"}
        if self.name == "dynamic":
            d.update(barrier_curve=self.curve.name, barrier_mass_kg=self.barrier_mass, damping_N_s_m=self.damping,
                     dynamic_integrator="adaptive Dormand-Prince 5(4), rtol 1e-7",
                     dynamic_max_step_s=None if math.isinf(self.max_step) else self.max_step)
        return d


@dataclass(frozen=True, eq=False)
class Variant:
    """One barrier the model judges: the scene's (index 0) or a catalogue candidate.

    ``height``: the barrier height the physics uses for this variant [m] (None: the scene's,
    fixed or sampled); ``checks_height``: whether overtopping is judged (the candidate gives a
    height); ``curve``: its own barrier curve at the dynamic level (None: the scene's);
    ``rating`` (kJ) and ``force_capacity`` (kN) what it is judged against.
    """

    index: int
    key: str
    name: str
    height: float | None = None
    checks_height: bool = False
    curve: Any = None
    rating: float | None = None
    force_capacity: float | None = None

    @property
    def own_curve(self) -> bool:
        return self.curve is not None


@dataclass(frozen=True, eq=False)
class DynamicRun:
    """One Section 7 run per pile-up form: a barrier curve at a barrier height (None: the scene's).
    ``suffix`` names its raw outputs (``""`` for the scene's barrier, ``"@<key>"`` for the
    candidate it was first asked for)."""

    curve: Any
    height: float | None
    suffix: str


@dataclass(frozen=True, eq=False)
class Plan:
    """Everything a batch of samples is evaluated with (see the module docstring; picklable)."""

    fixed: dict
    mechanisms: tuple
    level: Level = field(default_factory=Level)
    variants: tuple = ()
    overtopping: str = "energy"
    mechanism_map: Any = None
    dem: Any = None
    #: the distinct barrier heights the physics is evaluated at (None: the scene's), and the
    #: index into it of each variant
    heights: tuple = (None,)
    variant_height: tuple = (0,)
    #: the Section 7 runs, and the index into them of each variant (-1: none needed)
    runs: tuple = ()
    variant_run: tuple = ()
    #: tied defaults resolved per sample: (default, the sampled input it follows)
    ties: tuple = ()

    @property
    def dynamic_mechanisms(self) -> tuple:
        return tuple(m for m in self.mechanisms if self.level.dynamic(m))

    @property
    def candidates(self) -> tuple:
        return self.variants[1:]

    @property
    def parametric(self) -> tuple | None:
        """(kind, maximum deflection) of the scene's barrier curve at the dynamic level when it is
        parametric (each candidate then gets a curve of its own); None otherwise."""
        curve = self.level.curve
        if self.level.name != "dynamic" or curve is None or curve.kind == "table":
            return None
        return curve.kind, curve.capacity


def _scene_height(fixed):
    """The scene's barrier height as a plan key: its fixed value, or None where it is sampled."""
    h = fixed.get("barrier_height")
    return None if h is None else float(h)


def plan(fixed, mechanisms, level: Level, candidates=(), *, overtopping="energy", mechanism_map=None,
         dem=None, elastic_fraction=None, ties=()) -> Plan:
    """The :class:`Plan` of a study: ``candidates`` are catalogue products (``name``,
    ``energy_rating_kJ``, ``height_m``, ``force_capacity_kN``), judged each as itself; at the
    dynamic level with a parametric scene curve each gets a curve of its own from its rating
    (:meth:`~flexbarrier.BarrierCurve.from_rating`, at ``elastic_fraction`` where given)."""
    mechanisms = tuple(mechanisms)
    level_curve = level.curve
    parametric = (level.name == "dynamic" and level_curve is not None and level_curve.kind != "table")
    dynamic = any(level.dynamic(m) for m in mechanisms)
    curves = {}            # one curve per (kind, rating, capacity): equal products share it
    variants = [Variant(0, "", "scene", None, False, None, None, None)]
    for i, c in enumerate(candidates):
        curve = None
        if parametric and c.energy_rating_kJ:
            spec = (level_curve.kind, float(c.energy_rating_kJ), float(level_curve.capacity))
            if spec not in curves:
                extra = {} if elastic_fraction is None else {"elastic_fraction": elastic_fraction}
                curves[spec] = BarrierCurve.from_rating(*spec, **extra)
            curve = curves[spec]
        h = None if c.height_m is None else float(c.height_m)
        variants.append(Variant(i + 1, f"{i}:{c.name}", c.name, h, h is not None, curve,
                                c.energy_rating_kJ, c.force_capacity_kN))
    scene_h = _scene_height(fixed)

    def height_key(v):
        return scene_h if v.height is None else v.height
    heights, variant_height = [scene_h], []
    for v in variants:
        k = height_key(v)
        if k not in heights:
            heights.append(k)
        variant_height.append(heights.index(k))
    runs, variant_run, seen = [], [], {}
    for v in variants:
        needs = dynamic and (v.index == 0 or v.own_curve or v.force_capacity is not None)
        if not needs:
            variant_run.append(-1)
            continue
        curve = v.curve if v.own_curve else level_curve
        spec = (id(curve), height_key(v))
        if spec not in seen:
            seen[spec] = len(runs)
            runs.append(DynamicRun(curve, v.height if v.height != scene_h else None,
                                   "" if v.index == 0 else f"@{v.key}"))
        variant_run.append(seen[spec])
    return Plan(dict(fixed), mechanisms, level, tuple(variants), overtopping, mechanism_map, dem,
                tuple(heights), tuple(variant_height), tuple(runs), tuple(variant_run), tuple(ties))
