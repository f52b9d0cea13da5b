"""The stages of Evaluate that call the physics (issue 25): E_B per mechanism (closed form or
marched, the run-up once per distinct barrier height), the Section 7 model per pile-up form and
run, and the design forces (impact force F_A and the static load, the heights broadcast along
the variant axis).

A sample whose impact is still under way at the level's ``duration`` gets NaN (the Monte Carlo
engine stops there and names the inputs): a longer duration is the fix, never a silent value.
"""

from __future__ import annotations

import numpy as np

from ..physics._common import G, MechanismResult
from ..physics.barrier import capacity_exceeded, capacity_ratio
from ..physics.diagnosis import froude_number
from ..physics.mechanisms import MECHANISMS, evaluate, flow_discharge
from ..physics.pileup import (
    HUBL_DEPTH_EXPONENT,
    HUBL_VELOCITY_EXPONENT,
    impact_force_hubl2009_discharge,
    impact_force_lo2000,
)
from ..physics.static import deposit_height, rear_angle, retention_capacity, static_load

__all__ = ["scales", "stack_heights", "energies", "dynamic_run", "dynamic_runs", "hubl_capped", "same_as_lo",
           "impact_force", "static_forces"]


def scales(x, level):
    """k_u, k_h: a sample's velocity and depth over the hydrograph's nominal ones (1 without)."""
    if level.hydrograph is None:
        return 1.0, 1.0
    return (np.asarray(x["velocity"], dtype=float) / level.nominal_velocity,
            np.asarray(x["depth"], dtype=float) / level.nominal_depth)


def height_values(full, heights):
    """The barrier height of each distinct plan height (None: the inputs' own, fixed or sampled)."""
    return [full.get("barrier_height", np.inf) if h is None else h for h in heights]


def stack_heights(full, heights):
    """The barrier heights along a leading variant axis: shape (H, 1) where every height is one
    number, (H, n) where one is sampled; the inputs' own height where the plan has one height."""
    values = height_values(full, heights)
    if len(values) == 1:
        return values[0]
    arrays = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in values))
    stacked = np.stack(arrays)
    return stacked if stacked.ndim > 1 else stacked[:, None]


def _marched(full, mechanism, level, ku, kh) -> MechanismResult:
    from ..physics.timemarch import T_MAX, march  # here: an assessment at the closed forms does not load it
    r = march(full, mechanism, dt=level.time_step, t_max=level.duration, hydrograph=level.hydrograph,
              scheme=level.scheme, series=False, velocity_scale=ku, depth_scale=kh)
    bad = np.asarray(r.status) == T_MAX
    energy = np.where(bad, np.nan, r.design_energy)
    height = None if r.runup_height is None else np.where(bad, np.nan, r.runup_height)
    return MechanismResult(energy, np.asarray(r.duration), height, np.zeros(np.shape(energy), np.int8))


def energies(full, mechanisms, level, heights=(None,)) -> dict:
    """E_B of each mechanism (a :class:`~flexbarrier.MechanismResult`), in the order asked for.

    The closed forms in one :func:`~flexbarrier.evaluate` call, the barrier heights stacked along
    a leading axis (:func:`stack_heights`): a mechanism that reads the height (the run-up) comes
    out with that axis, the others without. Marched mechanisms (Appendix B) are stepped once, the
    run-up once per distinct height, and stacked the same way.
    """
    ku, kh = scales(full, level)
    closed = [m for m in mechanisms if not level.marched(m)]
    x = full if len(heights) == 1 else dict(full, barrier_height=stack_heights(full, heights))
    results = dict(evaluate(x, closed)) if closed else {}
    for m in mechanisms:
        if not level.marched(m):
            continue
        if len(heights) == 1 or not MECHANISMS[m].reads_height:
            results[m] = _marched(full, m, level, ku, kh)
            continue
        rows = [_marched(dict(full, barrier_height=h), m, level, ku, kh) for h in height_values(full, heights)]
        results[m] = MechanismResult(*(None if rows[0][j] is None else
                                       np.stack(np.broadcast_arrays(*(np.asarray(r[j]) for r in rows)))
                                       for j in range(4)))
    return {m: results[m] for m in mechanisms}


def dynamic_run(full, mechanism, level, curve, height=None) -> dict:
    """The Section 7 model of one pile-up form against ``curve`` at the barrier ``height`` (None:
    the inputs' own): its outputs, NaN where a sample did not finish."""
    from ..physics.interaction import interaction_batch
    ku, kh = scales(full, level)
    x = full if height is None else dict(full, barrier_height=height)
    r = interaction_batch(x, curve, barrier_mass=level.barrier_mass, damping=level.damping,
                          max_step=level.max_step, t_max=level.duration, form=MECHANISMS[mechanism].form,
                          until="peak", hydrograph=level.hydrograph, velocity_scale=ku, depth_scale=kh)
    energy_in = r.kinetic_in + r.potential_released
    with np.errstate(divide="ignore", invalid="ignore"):
        created = np.where(energy_in > 0, r.created / np.where(energy_in > 0, energy_in, 1.0), 0.0)
    # a sample that created more than CREATED_TOLERANCE of its energy in is outside the model's
    # domain (issue 26): undefined, counted, never judged
    bad = ~r.history["done"] | (created > CREATED_TOLERANCE)

    def nan(a):
        return np.where(bad, np.nan, a)
    out = {"barrier_work_kJ": nan(r.barrier_energy / 1e3), "peak_force_kN": nan(r.peak_force / 1e3),
           "max_deflection_m": nan(r.max_deflection),
           "capacity_exceeded": nan(np.asarray(r.capacity_exceeded, dtype=float)),
           "static_force_kN": nan(r.static_force / 1e3), "overtopped_volume_m3": nan(r.overtopped_volume),
           "created_share": np.where(r.history["done"], created, np.nan),
           # what the barrier could have been given: the kinetic energy in, the static load's work
           # and gravity's (kept for the deprecated evaluate_level; the ledger is the check now)
           "available_energy_kJ": nan((r.kinetic_in + r.static_work + np.maximum(r.gravity_work, 0.0)) / 1e3),
           # 1 where the run could not go on (the integrator failed, or the deposit chatters): no
           # longer model.duration would finish it, unlike a run still moving at the end
           "failed": (np.asarray(r.sample_status) == "failed").astype(float)}
    for term, value in energy_ledger(r).items():   # kept where the run created energy: it shows by how much
        out[f"ledger_{term}_kJ"] = np.where(r.history["done"], value / 1e3, np.nan)
    return out


#: Hübl's gamma_H = 5 Fr^-1.2 is 1 at Fr = 5^(1/1.2) = 3.82: below it the dynamic level caps both
#: pile-up forms to the momentum flux joining the deposit (issue 26)
HUBL_UNIT_FROUDE = 5.0 ** (1 / 1.2)


def hubl_capped(full, level):
    """Where Hübl's gamma_H = 5 Fr0^-1.2 >= 1 throughout a dynamic run, so that the compiled core caps
    his force to the momentum flux joining the deposit, rho q_join U_rel: a constant inflow with
    Fr0 <= 3.82 at the approach (the kernel's gamma_H is of the arriving flow's Froude number, constant
    for a constant inflow, whatever the net does). None with a hydrograph, whose rows move gamma_H with
    h(t) and U(t)."""
    if level.hydrograph is not None:
        return None
    u, h = (np.asarray(full[k], dtype=float) for k in ("velocity", "depth"))
    # a margin of 1e-9 below Fr 3.82 keeps the kernel's own rounding of gamma_H on the capped side
    return (froude_number(u, h) <= HUBL_UNIT_FROUDE * (1 - 1e-9)) & (u > 0) & (h > 0)


def same_as_lo(full, mechanisms, level):
    """Where the dynamic Hübl run is Lo's, bit for bit: both capped (:func:`hubl_capped`, and Lo's
    gamma >= 1), which the compiled core writes as one expression. None where the question does
    not arise (one form only, or a hydrograph)."""
    capped = hubl_capped(full, level)
    if not {"pile-up-lo2000", "pile-up-hubl2009"} <= set(mechanisms) or capped is None:
        return None
    return capped & (np.asarray(full.get("pressure_coefficient", 1.0), dtype=float) >= 1.0)


def dynamic_runs(full, mechanisms, level, curve, height=None) -> dict:
    """:func:`dynamic_run` of each pile-up form in ``mechanisms``; the Hübl run is not run again
    where it is Lo's (:func:`same_as_lo`): those samples take Lo's outputs, the others run."""
    same = same_as_lo(full, mechanisms, level)
    runs = {m: dynamic_run(full, m, level, curve, height) for m in mechanisms
            if m != "pile-up-hubl2009" or same is None or not np.any(same)}
    if "pile-up-hubl2009" not in runs and "pile-up-hubl2009" in mechanisms:
        runs["pile-up-hubl2009"] = _hubl_from_lo(runs["pile-up-lo2000"], same, full, level, curve, height)
    return {m: runs[m] for m in mechanisms}


def _hubl_from_lo(lo, same, full, level, curve, height) -> dict:
    """Hübl's outputs: Lo's where ``same``, its own run of the other samples."""
    n = np.shape(next(iter(lo.values())))
    same = np.broadcast_to(same, n)
    if same.all():
        return {k: np.array(v, copy=True) for k, v in lo.items()}
    rest = ~same

    def take(v):
        return v[rest] if np.shape(v) == n else v
    sub = dynamic_run({k: take(v) for k, v in full.items()}, "pile-up-hubl2009", level, curve,
                      None if height is None else take(height))
    out = {}
    for k, v in lo.items():
        a = np.array(v, dtype=float, copy=True)
        a[rest] = sub[k]
        out[k] = a
    return out


#: the share of a sample's energy in (kinetic energy arrived + potential released) that it may
#: create before it is undefined (issue 26)
CREATED_TOLERANCE = 1e-3
#: the energy ledger's terms, in the order of the identity (docs/inputs.md): what came in, then
#: where it went; ``created`` closes it
LEDGER = ("kinetic_arrived", "potential_released", "deposition_potential", "barrier_work", "static_load_work",
          "deposit_dissipation", "friction", "damping", "merge_loss", "overtopped_kinetic", "spilled_potential",
          "remaining_kinetic", "created")


def energy_ledger(r) -> dict:
    """The energy ledger of an :class:`~flexbarrier.physics.interaction.InteractionResult` [J]:
    kinetic_arrived + potential_released + created = barrier_work + deposit_dissipation + friction
    + damping + merge_loss + deposition_potential + overtopped_kinetic + spilled_potential
    + remaining_kinetic (static_load_work is the part of potential_released the static load passed to the barrier)."""
    return dict(zip(LEDGER, (r.kinetic_in, r.potential_released, r.deposition_potential, r.barrier_work,
                             r.static_work, r.deposit_dissipation, r.friction_energy, r.damping_energy,
                             r.merge_loss, r.overtopped_kinetic, r.spilled_potential, r.kinetic_left, r.created)))


def capacity(deflection, curve):
    """The capacity indicator and the margin's ratio of a deflection against a curve's capacity."""
    return capacity_exceeded(deflection, curve.capacity), capacity_ratio(deflection, curve.capacity)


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


def impact_force(inputs, mechanism, level) -> np.ndarray:
    """F_A of eq. 6.3 per sample [N]: at constant inflow, or -- at the time-marching level with a
    hydrograph -- its largest value over the inflow. A sample's velocity and depth scale the
    hydrograph's columns by k_u, k_h (:func:`scales`); both forms are power laws of u, h and q,
    so the largest force of a sample is its factor times the largest of the nominal shape."""
    rho = np.asarray(inputs["density"], dtype=float)
    if level.hydrograph is None or level.name == "closed-form":
        u, h = np.asarray(inputs["velocity"], dtype=float), np.asarray(inputs["depth"], dtype=float)
        q = flow_discharge(inputs)
        if mechanism == "pile-up-lo2000":
            return impact_force_lo2000(rho, u, q, inputs.get("pressure_coefficient", 1.0))
        return impact_force_hubl2009_discharge(rho, u, h, q)
    ku, kh = scales(inputs, level)
    kq = ku * kh if level.hydrograph.held == "width" else 1.0
    peak = _hydrograph_force_peak(level.hydrograph, mechanism)
    if mechanism == "pile-up-lo2000":       # F = gamma rho q u
        factor = np.asarray(inputs.get("pressure_coefficient", 1.0), dtype=float) * ku * kq
    else:                                    # F = 5 g^0.6 rho h^0.6 u^-0.2 q (eq. 6.3b, w = q / (u h))
        factor = ku ** (HUBL_VELOCITY_EXPONENT - 1.0) * kh ** HUBL_DEPTH_EXPONENT * kq
    return rho * factor * peak


#: the share of the event's volume a run must overtop for its overflow load case to apply
OVERFLOW_SHARE = 1e-6
#: the load cases of the design force (issue 26), in the order the sheet shows them
LOAD_CASES = ("front", "surge", "full", "overflow")


def load_cases(inputs, mechanism, height, impact, duration) -> dict:
    """The load cases of one mechanism at a barrier ``height`` [N], NaN where a case does not apply.

    front = F_A (the report's gamma, eq. 6.3); surge on a partly filled barrier (GEO Report 333's
    multi-phase loading) = F_A + F_s(V_r), V_r = min(V_cap, V - Q0 min(T_s, V/Q0)); full = F_s of
    the retained deposit, min(V, V_cap); overflow (DEBFLOW's filled and overtopped case; Volkwein
    et al. 2011) = full + K rho g w_b H_B h_ov + rho w_b h_ov U0^2 with h_ov = h0, where the event
    overfills the barrier. Run-up has no front or surge case. ``impact`` is F_A (None for run-up),
    ``duration`` the mechanism's T_s. Without a static load (no K or width) only front applies.
    """
    k = np.asarray(inputs.get("earth_pressure_coefficient", 0.0), dtype=float)
    wb = inputs.get("barrier_width", inputs.get("width"))
    v, rho = np.asarray(inputs["volume"], dtype=float), np.asarray(inputs["density"], dtype=float)
    hb = np.asarray(np.inf if height is None else height, dtype=float)
    shape = np.broadcast(v, hb, k, np.asarray(0.0 if impact is None else impact), np.asarray(inputs["velocity"]),
                         np.asarray(inputs["depth"]), np.asarray(duration)).shape
    nan = np.full(shape, np.nan)
    out = dict.fromkeys(LOAD_CASES, nan)
    if impact is not None:
        out["front"] = np.broadcast_to(np.asarray(impact, dtype=float), nan.shape)
    if wb is None or not np.any(k > 0):
        return out
    geometry = (wb, rear_angle(inputs, mechanism), inputs.get("path_angle", 0.0), hb)
    cap = np.asarray(retention_capacity(*geometry))

    def fs(volume):
        return np.where(k > 0, static_load(np.minimum(volume, cap), rho, geometry[0], *geometry[1:], k), 0.0)
    out["full"] = np.broadcast_to(fs(v), shape)
    if impact is not None:
        q = np.asarray(flow_discharge(inputs), dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            before = v - q * np.minimum(np.asarray(duration, dtype=float), v / q)
        out["surge"] = out["front"] + fs(np.maximum(np.where(np.isfinite(before), before, 0.0), 0.0))
    out["overflow"] = np.broadcast_to(np.where(v > cap, out["full"] + overflow_layer(inputs, hb), np.nan), shape)
    return out


def capacity_volume(inputs, mechanism, height):
    """The volume a barrier of ``height`` retains at Delta = 0, V_cap [m^3] (inf without a height, NaN
    without a barrier width)."""
    wb = inputs.get("barrier_width", inputs.get("width"))
    if wb is None:
        return np.full(np.shape(inputs["volume"]), np.nan)
    return retention_capacity(wb, rear_angle(inputs, mechanism), inputs.get("path_angle", 0.0),
                              np.inf if height is None else height)


def overtopped_volume(inputs, mechanism, height):
    """What a barrier of ``height`` cannot retain at Delta = 0: max(V - V_cap, 0) [m^3] (0 without a
    height, NaN without a barrier width)."""
    return np.maximum(np.asarray(inputs["volume"], dtype=float) - capacity_volume(inputs, mechanism, height), 0.0)


def overflow_layer(inputs, height):
    """What the layer overflowing a full barrier adds to its static load [N] (DEBFLOW's second load
    case; Volkwein et al. 2011): its weight on the net's face, K rho g w_b H_B h_ov, and its momentum,
    rho w_b h_ov U0^2, with h_ov = h0 the approaching flow depth."""
    k = np.asarray(inputs.get("earth_pressure_coefficient", 0.0), dtype=float)
    wb = np.asarray(inputs.get("barrier_width", inputs.get("width")), dtype=float)
    rho, h_ov = np.asarray(inputs["density"], dtype=float), np.asarray(inputs["depth"], dtype=float)
    hb = np.asarray(np.inf if height is None else height, dtype=float)
    return rho * wb * h_ov * (k * G * hb + np.asarray(inputs["velocity"], dtype=float) ** 2)


def dynamic_load_cases(full, run, mechanism, height) -> dict:
    """The dynamic level's load cases [N]: front = the run's peak barrier force, full and overflow
    at its final deflection (its own static force; the overflow layer where it overtopped); a run
    that exceeded the barrier's capacity gives no force to design for (NaN)."""
    k = np.asarray(full.get("earth_pressure_coefficient", 0.0), dtype=float)
    ok = ~(np.asarray(run[f"capacity_exceeded:{mechanism}"], dtype=float) > 0)
    cases = dict.fromkeys(LOAD_CASES, np.full(np.shape(ok), np.nan))
    cases["front"] = np.where(ok, np.asarray(run[f"peak_force_kN:{mechanism}"], dtype=float) * 1e3, np.nan)
    if full.get("barrier_width", full.get("width")) is None or not np.any(k > 0):
        return cases
    static = np.asarray(run[f"static_force_kN:{mechanism}"], dtype=float) * 1e3
    cases["full"] = np.where(ok, static, np.nan)
    # overflowed: a barrier with a height, past which more than a millionth of the event went (a
    # surrogate's prediction of "nothing" is a round-off, not an overflow)
    hb = np.asarray(np.inf if height is None else height, dtype=float)
    over = np.isfinite(hb) & (np.asarray(run[f"overtopped_volume_m3:{mechanism}"], dtype=float)
                              > OVERFLOW_SHARE * np.asarray(full["volume"], dtype=float))
    with np.errstate(invalid="ignore"):
        cases["overflow"] = np.where(ok & over, static + overflow_layer(full, height), np.nan)
    return cases


def design_load(cases) -> tuple:
    """The design force (the largest case that applies, NaN where none does) and its case's name."""
    stack = np.stack([np.asarray(cases[c], dtype=float) for c in LOAD_CASES])
    none = np.all(np.isnan(stack), axis=0)
    with np.errstate(invalid="ignore"):
        best = np.argmax(np.where(np.isnan(stack), -np.inf, stack), axis=0)
    force = np.where(none, np.nan, np.take_along_axis(stack, best[None], 0)[0])
    return force, np.where(none, "", np.asarray(LOAD_CASES, dtype=object)[best])


def static_forces(inputs, heights=(None,), mechanism="pile-up"):
    """The static load F_s = 1/2 K rho g h_dep^2 w_b and the deposit height h_dep per sample [N, m],
    at each distinct barrier height (a leading axis where the plan has more than one), or
    ``(None, None)`` where there is none: no barrier width (``barrier_width``, else a held flow
    ``width``), or K = 0 everywhere. Both are 0 (load) and NaN (height) where K = 0, NaN where the
    deposit is outside the model's domain."""
    k = np.asarray(inputs.get("earth_pressure_coefficient", 0.0), dtype=float)
    wb = inputs.get("barrier_width", inputs.get("width"))
    if not (np.any(k > 0) and wb is not None):
        return None, None
    hb = stack_heights(inputs, heights)
    args = (inputs["volume"], wb, rear_angle(inputs, mechanism), inputs.get("path_angle", 0.0), hb)
    height = np.where(k > 0, deposit_height(*args), np.nan)
    static = np.where(k > 0, static_load(args[0], inputs["density"], *args[1:], k), 0.0)
    return static, height
