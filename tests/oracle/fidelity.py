"""ORACLE (issue 25): a frozen copy of ``flexbarrier/fidelity.py`` at ea3111e, importing only
``flexbarrier.physics``. It is what the model pipeline (``flexbarrier/model/``) is checked against
by tests/test_model_equivalence.py for the change's life. Do not edit it to follow the new code.

The fidelity ladder: evaluate a scene's mechanisms at the level it calls for.

The levels, cheapest first (the DEM is the costliest, but it is a different kind of model: it
stands beside the dynamic level, not above it in the report):

``closed-form``
    The closed forms of Sections 2 and 6 (:func:`flexbarrier.evaluate`); constant inflow.
``time-marching``
    Pile-up and run-up marched in time (Appendix B, :func:`flexbarrier.march`),
    with the scene's constant inflow or its hydrograph. The lumped-mass and Wartmann &
    Salzmann methods have no rate equation and stay closed-form.
``dem``
    The closed forms, and beside them the distinct-element model of Section 4
    (:mod:`flexbarrier.dem`, an optional engine): the diagnosed mechanism and the force the DEM
    measures on the barrier. A run costs a minute or more, so ``assess`` makes one and the
    probabilistic jobs go through a PCE of its forces fitted on a few runs (issue 15).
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

from flexbarrier.physics._common import G, MechanismResult
from flexbarrier.physics.mechanisms import MARCH_MECHANISMS, evaluate, flow_discharge
from flexbarrier.physics.pileup import (
    HUBL_DEPTH_EXPONENT,
    HUBL_VELOCITY_EXPONENT,
    impact_force_hubl2009_discharge,
    impact_force_lo2000,
)
from flexbarrier.physics.static import deposit_height, static_load

__all__ = ["Level", "evaluate_level", "design_forces", "FORCE_MECHANISMS"]

#: The mechanisms that give a force (issue 16): the pile-up forms (impact force and static
#: load) and the run-up (static load). The lumped mass and Wartmann & Salzmann give an energy only.
FORCE_MECHANISMS = ("pile-up-lo2000", "pile-up-hubl2009", "run-up")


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
        if mechanism not in MARCH_MECHANISMS or self.name in ("closed-form", "dem"):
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
        if self.name == "dem":
            d = {"level": "dem", "engine": "Yade (flexbarrier.dem; Section 4's set-up from the scene's [dem] table)",
                 "energy": "the report's E_B (closed forms); the DEM gives the mechanism and the barrier force"}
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
                from flexbarrier.physics.timemarch import T_MAX, march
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
    from flexbarrier.physics.interaction import interaction_batch
    form = "lo2000" if mechanism == "pile-up-lo2000" else "hubl2009"
    r = interaction_batch(inputs, curve, barrier_mass=level.barrier_mass, damping=level.damping,
                          max_step=level.max_step, t_max=level.duration, form=form, until="peak",
                          hydrograph=level.hydrograph, velocity_scale=ku, depth_scale=kh)
    # amended for issue 26 (the one change to the frozen code): a sample that created more than 1e-3
    # of its energy in is undefined, as the pipeline rules, so the numbers are compared everywhere else
    energy_in = r.kinetic_in + r.potential_released
    created = r.created / np.where(energy_in > 0, energy_in, 1.0)
    bad = ~r.history["done"] | (created > 1e-3)

    def nan(a):
        return np.where(bad, np.nan, a)
    # what the barrier could have been given: the kinetic energy that arrived, the static load's
    # work (the deposit's potential energy) and gravity's; more than that is energy from nothing,
    # a sample outside the model's domain (issue 14, item 5: Hübl's thrust at U0 -> 0)
    available = r.kinetic_in + r.static_work + np.maximum(r.gravity_work, 0.0)
    return {"barrier_work_kJ": nan(r.barrier_energy / 1e3), "peak_force_kN": nan(r.peak_force / 1e3),
            "max_deflection_m": nan(r.max_deflection),
            "capacity_exceeded": nan(np.asarray(r.capacity_exceeded, dtype=float)),
            "available_energy_kJ": nan(available / 1e3),
            "created_share": np.where(r.history["done"], created, np.nan),
            # amended for issue 26's load cases: the run's final static force and overtopped volume
            "static_force_kN": nan(r.static_force / 1e3), "overtopped_volume_m3": nan(r.overtopped_volume)}


def _hydrograph_force_peak(hydrograph, mechanism) -> float:
    """max over t of the impact-force shape of a hydrograph [N per unit density (and gamma)].

    F_A(t) is smooth between the hydrograph's rows: the best of a fine grid, then a ternary
    search in the grid cells on either side of it (unimodal there) to machine precision. The
    search depends on the hydrograph and the form only, so it is done once and kept on the
    hydrograph (as its cumulative volumes are), not again for every block of a Monte Carlo run.
    """
    cache = hydrograph.__dict__.setdefault("_force_peak", {})
    if mechanism not in cache:
        cache[mechanism] = _search_force_peak(hydrograph, mechanism)
    return cache[mechanism]


def _search_force_peak(hydrograph, mechanism) -> float:
    def shape(t):
        u, h, q = hydrograph.at(t)
        if mechanism == "pile-up-lo2000":
            return impact_force_lo2000(1.0, u, q, 1.0)
        return impact_force_hubl2009_discharge(1.0, u, h, q)

    at = lambda t: np.asarray(shape(t), dtype=float)  # noqa: E731
    t = np.linspace(0.0, hydrograph.duration, 64 * (len(hydrograph.time) - 1) + 1)
    k = int(np.argmax(at(t)))
    lo, hi = t[max(k - 1, 0)], t[min(k + 1, len(t) - 1)]
    for _ in range(100):
        m1, m2 = lo + (hi - lo) / 3, hi - (hi - lo) / 3
        if at(m1) < at(m2):
            lo = m1
        else:
            hi = m2
    return float(max(at(t).max(), at(0.5 * (lo + hi))))


def _impact_force(inputs, mechanism, level) -> np.ndarray:
    """F_A of eq. 6.3 per sample [N]: at constant inflow, or -- at the time-marching level with a
    hydrograph -- its largest value over the inflow. A sample's velocity and depth scale the
    hydrograph's columns by k_u, k_h (:func:`_scales`); both forms are power laws of u, h and q,
    so the largest force of a sample is its factor times the largest of the nominal shape."""
    rho = np.asarray(inputs["density"], dtype=float)
    if level.hydrograph is None or level.name == "closed-form":
        u, h = np.asarray(inputs["velocity"], dtype=float), np.asarray(inputs["depth"], dtype=float)
        q = flow_discharge(inputs)
        if mechanism == "pile-up-lo2000":
            return impact_force_lo2000(rho, u, q, inputs.get("pressure_coefficient", 1.0))
        return impact_force_hubl2009_discharge(rho, u, h, q)
    ku, kh = _scales(inputs, level)
    kq = ku * kh if level.hydrograph.held == "width" else 1.0
    peak = _hydrograph_force_peak(level.hydrograph, mechanism)
    if mechanism == "pile-up-lo2000":       # F = gamma rho q u
        factor = np.asarray(inputs.get("pressure_coefficient", 1.0), dtype=float) * ku * kq
    else:                                    # F = 5 g^0.6 rho h^0.6 u^-0.2 q (eq. 6.3b, w = q / (u h))
        factor = ku ** (HUBL_VELOCITY_EXPONENT - 1.0) * kh ** HUBL_DEPTH_EXPONENT * kq
    return rho * factor * peak


def _issue26_cases(inputs, mechanism, f_a, duration, run):
    """Amended for issue 26: the design force is the largest of its load cases, written again here
    from the issue's text (an independent check of ``flexbarrier.model.stages.load_cases``): at
    Delta = 0 the deposit is the wedge of a vertical face, h = min(sqrt(2 (V/w) c), H), c = tan(beta)
    + tan(alpha), beta the friction angle for pile-up, the deposit angle for run-up; V_cap = w H^2 / 2c.
    ``run`` (dynamic level): the run's peak force, static force, overtopped volume and capacity
    indicator; the cases of a run past capacity are NaN."""
    k = np.asarray(inputs.get("earth_pressure_coefficient", 0.0), dtype=float)
    wb = inputs.get("barrier_width", inputs.get("width"))
    rho, v = np.asarray(inputs["density"], dtype=float), np.asarray(inputs["volume"], dtype=float)
    hb = np.asarray(inputs.get("barrier_height", np.inf), dtype=float)
    w_layer = np.asarray(wb if wb is not None else 0.0, dtype=float)
    with np.errstate(invalid="ignore"):    # (inf x 0 without a barrier height: no overflow there)
        layer = (k * rho * G * w_layer * hb * inputs["depth"]
                 + rho * w_layer * inputs["depth"] * np.asarray(inputs["velocity"], dtype=float) ** 2)
    if run is not None:
        peak, static, over, cap = run
        ok = ~(np.asarray(cap) > 0)
        cases = [np.where(ok, peak, np.nan)]
        if wb is not None and np.any(k > 0):
            cases += [np.where(ok, static, np.nan), np.where(ok & (np.asarray(over) > 0), static + layer, np.nan)]
        return np.fmax.reduce(np.broadcast_arrays(*cases))
    beta = inputs["basal_friction_angle"] if mechanism != "run-up" else inputs.get(
        "deposit_angle", inputs["basal_friction_angle"])
    c = np.tan(np.deg2rad(beta)) + np.tan(np.deg2rad(inputs.get("path_angle", 0.0)))
    cases = [] if f_a is None else [np.asarray(f_a, dtype=float)]
    if wb is not None and np.any(k > 0):
        w = np.asarray(wb, dtype=float)
        v_cap = w * hb ** 2 / (2 * c)

        def load(vol):
            h = np.minimum(np.sqrt(2 * np.minimum(vol, v_cap) / w * c), hb)
            return np.where(k > 0, 0.5 * k * rho * G * h * h * w, 0.0)
        full = load(v)
        cases += [full, np.where(v > v_cap, full + layer, np.nan)]
        if f_a is not None:
            q = np.asarray(flow_discharge(inputs), dtype=float)
            cases.append(f_a + load(np.maximum(v - q * np.minimum(duration, v / q), 0.0)))
    return np.fmax.reduce(np.broadcast_arrays(*cases))


def design_forces(inputs: Mapping[str, np.ndarray], mechanisms, level: Level, peak_force=None, *,
                  durations=None, runs=None) -> dict:
    """The design force of each force-giving mechanism, per sample (issue 16) [N].

    Returns a dict mechanism -> dict of arrays: ``design_force`` (pile-up: the larger of the impact
    force F_A of eq. 6.3 -- at the time-marching level its largest value over the inflow -- and the
    static load; at the dynamic level ``peak_force[mechanism]``, the Section 7 model's peak, which
    carries the static load; run-up: the static load), ``impact_force`` (F_A where it is used, else
    NaN), ``static_force`` and ``deposit_height`` (NaN without a static load). The static load
    F_s = 1/2 K rho g h_dep^2 w_b needs the barrier's width (``barrier_width``, else a held flow
    ``width``): without it, or at K = 0, there is none, and a run-up then has no design force (its
    entry is left out). Mechanisms that give no force are left out.
    """
    k = np.asarray(inputs.get("earth_pressure_coefficient", 0.0), dtype=float)
    wb = inputs.get("barrier_width", inputs.get("width"))
    static = height = None
    if np.any(k > 0) and wb is not None:
        args = (inputs["volume"], wb, inputs.get("deposit_angle", inputs["basal_friction_angle"]),
                inputs.get("path_angle", 0.0), inputs.get("barrier_height", np.inf))
        height = np.where(k > 0, deposit_height(*args), np.nan)
        # 0 where K = 0 (no load), NaN where the deposit is outside the model's domain
        static = np.where(k > 0, static_load(args[0], inputs["density"], *args[1:], k), 0.0)
    out = {}
    for m in mechanisms:
        if m not in FORCE_MECHANISMS or (m == "run-up" and static is None):
            continue
        nan = np.full(np.shape(static) if static is not None else (), np.nan)
        rec = {"static_force": nan if static is None else np.where(k > 0, static, np.nan),
               "deposit_height": nan if height is None else height, "impact_force": nan}
        if m == "run-up":
            rec["design_force"] = _issue26_cases(inputs, m, None, None, None)
        elif level.dynamic(m):
            rec["design_force"] = _issue26_cases(inputs, m, None, None, runs[m])
        else:
            f_a = np.asarray(_impact_force(inputs, m, level), dtype=float)
            rec["impact_force"] = f_a
            rec["design_force"] = _issue26_cases(inputs, m, f_a, durations[m], None)
        out[m] = rec
    return out
