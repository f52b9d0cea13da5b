r"""Dynamic debris-barrier interaction, Section 7 of GEO Report No. 309 (eqs. 7.1-7.6).

The barrier and the deposit behind it move together downstream with deflection Delta and
velocity v; debris arriving at U0 meets the deposit face at the relative velocity
U_rel = U0 - v and joins it. With M = m_b + m_d the moving mass,

    M dv/dt = F_a + F_s - F_D - F_B(Delta) - C v + m_d g sin(theta)   (7.5, 7.6, and F_s)
    dm_d/dt = rho h0 w U_rel  while debris remains                    (continuity, 6.5)

where F_a is the impact force of a pile-up form at the relative velocity (Lo 2000:
gamma rho h0 w U_rel^2, eq. 6.3a; Hübl et al. 2009: 5 rho g^0.6 w h0^1.6 U_rel^0.8, eq. 6.3b),
F_D is the basal resistance of the deposit, a Coulomb law with stick (no regularisation band since
issue 12; ``physics._kernel`` states it): sliding downstream it is the resistance mobilised against
the push of the arriving debris and gravity, min(mu cos(theta) m_d g, F_a + m_d g sin(theta)), as in
the report's balance (6.1, 6.6) -- never more than the push; sliding upstream, on the barrier's
rebound, the full mu cos(theta) m_d g acting downstream; at v = 0 whatever holds the deposit, within
those two. So friction only ever dissipates, and a deposit held with nothing arriving is at rest.
F_B = f(Delta, Delta_p) is the barrier's
force-deflection characteristic (7.1), loading along the curve and, for brake elements,
unloading plastically from the largest deflection so far Delta_p, and
C v the viscous damping of the barrier and deposit (7.4). Gravity along the channel (theta the
path angle) drives the deposit downstream. F_s is the static load of the retained deposit
(:func:`flexbarrier.physics.static.static_load`, not in the report's 7.5): the earth pressure
1/2 K rho g h_dep^2 w_b of the wedge of debris retained so far, which the basal friction does
not hold back (it acts on the barrier whatever the base does); its work is paid from the
deposit's potential energy and booked as its own term. With K = 0 (the default here) the model
is the report's.

With gamma = 1 (Lo) the impact force is exactly the momentum flux of the arriving debris,
and the energy balance closes term by term:

    kinetic energy in + work of the static load
                      = work on the barrier + damping + basal friction
                        + loss when arriving debris is brought to the barrier's speed
                        + kinetic energy left - work of gravity,

which the integrators track and :class:`InteractionResult` reports (``energy_residual``).

Two drivers of one compiled right-hand side (``physics._kernel``): :func:`interaction_ivp`
(``scipy.integrate.solve_ivp``, one sample, its history kept, the friction mode switched at located
events) and :func:`interaction_batch` (an adaptive Dormand-Prince 5(4) step compiled with numba,
one sample per loop iteration, parallel over samples) for Monte Carlo; they agree to 1e-4.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from reliability.results import Result, jsonable

from ..errors import BarrierCurveError
from ._common import (
    CREATED,
    N_STATE,
    OVERTOPPED,
    OVERTOPPED_KE,
    SPILLED_PE,
    G,
    compiled,
    first_call_notice,
    in_calls,
    numba_threads,
    tan_deg,
)
from .barrier import BarrierCurve, capacity_exceeded, first_contact_period, residual_height
from .static import deposit_potential, rear_angle, static_load

__all__ = ["BarrierCurve", "InteractionResult", "interaction_ivp", "interaction_batch",
           "residual_height", "first_contact_period"]


@dataclass(frozen=True, eq=False)
class InteractionResult(Result):
    """Outcome of the dynamic interaction (arrays for the fixed-step integrator).

    ``status``: "at rest", "past its peak" (both: the barrier took all it will take),
    "capacity exceeded" (the barrier's answer, found), "t_max reached" or "failed" (the
    computation did not finish: no ``success``); for a batch, the summary of
    :attr:`sample_status`. ``history`` (the time series, or the batch's per-sample codes and step
    counts) is left out of ``to_dict()``.
    """

    SUCCESS = ("at rest", "past its peak", "capacity exceeded")
    OMIT = ("history",)

    peak_force: np.ndarray            # max F_B [N]
    max_deflection: np.ndarray        # max Delta [m]
    barrier_energy: np.ndarray        # work done on the barrier, int F_B v dt, at its peak [J]
    damping_energy: np.ndarray        # int C v^2 dt [J]
    friction_energy: np.ndarray       # int F_D v dt [J]
    merge_loss: np.ndarray            # what the merge of arriving debris dissipated (after lifting it) [J]
    gravity_work: np.ndarray          # int m_d g sin(theta) v dt (the report's model, K = 0) [J]
    kinetic_in: np.ndarray            # int rho q U0^2 / 2 dt, all that arrived [J]
    kinetic_left: np.ndarray          # (m_b + m_d) v^2 / 2 at the end [J]
    static_work: np.ndarray           # int F_s v dt = K x the potential released by the deflection [J]
    static_force: np.ndarray          # F_s at the end [N] (0 without a static load)
    energy_residual: np.ndarray       # the ledger's numerical closure, relative to the energy in
    capacity_exceeded: np.ndarray     # bool
    time_capacity: np.ndarray         # first time Delta >= capacity [s] (nan if never)
    duration: np.ndarray              # end of the integration [s]
    final_deflection: np.ndarray      # Delta at the end [m]
    residual_height: np.ndarray       # residual_height(barrier_height, final_deflection) [m] (nan without a height)
    barrier_work: np.ndarray          # int F_B v dt to the end [J]
    potential_released: np.ndarray    # the deposit's potential released as the barrier deflects [J]
    deposition_potential: np.ndarray  # int dU/dV_d dV_d: lifting the debris into the deposit [J]
    deposit_dissipation: np.ndarray   # (1 - K) x the potential released: dissipated inside the deposit [J]
    created: np.ndarray               # energy the model made from nothing, instant by instant (>= 0) [J]
    overtopped_volume: np.ndarray     # inflow beyond the retention capacity, and what a springing-back net
    #                                   spilled [m^3] (nan: no barrier width)
    overtopped_kinetic: np.ndarray    # the kinetic energy it took over the barrier [J]
    spilled_potential: np.ndarray     # the potential energy of the deposit a springing-back net spilled [J]
    status: str
    message: str
    history: dict = field(default_factory=dict)

    @property
    def sample_status(self):
        """The status of each sample (array of str) for a batch; the status itself for one run."""
        code = self.history.get("status_code") if isinstance(self.history, dict) else None
        if code is None:
            return self.status
        return np.array([_STATUS[c] for c in range(len(_STATUS))], dtype=object)[np.asarray(code)]

    @property
    def success(self) -> bool:
        status = np.asarray(self.sample_status, dtype=object).reshape(-1)
        return bool(status.size) and all(s in self.SUCCESS for s in status)

    def to_dict(self) -> dict:
        out = super().to_dict()
        if "status_code" in (self.history or {}):
            out["sample_status"] = jsonable(self.sample_status)
        return out


def _barrier_width(inputs):
    """The barrier's own width, or the flow width where that is given (held), never a derived one."""
    wb = inputs.get("barrier_width", inputs.get("width"))
    if wb is None:
        raise BarrierCurveError("barrier.width", "is required for the static load of the retained deposit "
                                "(a derived flow width is not a barrier width)")
    return wb


class _Deposit:
    """The retained deposit's geometry in a run (``physics.static``): its static load and
    potential energy at (V_d, Delta); the pile-up deposit's rear slope is at the friction angle."""

    def __init__(self, inputs):
        self.k = np.asarray(inputs.get("earth_pressure_coefficient", 0.0), dtype=float)
        # a static load needs the barrier's own width; without one the geometry (overtopping) uses
        # the flow width where that is held, else there is none
        self.width = _barrier_width(inputs) if np.any(self.k > 0) else inputs.get("barrier_width", inputs.get("width"))
        self.args = (rear_angle(inputs), inputs.get("path_angle", 0.0), inputs.get("barrier_height", np.inf))
        self.rho, self.volume = inputs["density"], inputs["volume"]

    def load(self, vd, delta):
        if not np.any(self.k > 0):
            return np.zeros_like(np.asarray(vd, dtype=float))
        return static_load(np.minimum(vd, self.volume), self.rho, self.width, *self.args, self.k,
                           deflection=np.maximum(delta, 0.0))

    def potential(self, vd, delta):
        """U(V_d, Delta) [J]; 0 for the report's model (K = 0), whose deposit has no potential."""
        if not np.any(self.k > 0):
            return np.zeros_like(np.asarray(vd, dtype=float))
        return np.where(self.k > 0, deposit_potential(np.minimum(vd, self.volume), self.rho, self.width, *self.args,
                                                      deflection=np.maximum(delta, 0.0)), 0.0)


#: interaction_ivp integrates one stretch of one friction mode at a time; it gives up after this
#: many stretches (a deposit chattering between stick and slip) and says so.
MAX_SEGMENTS = 100_000
#: Without friction to hold it, the deposit is at rest when |v| < v_rest and |dv/dt| x REST_TIME
#: < v_rest: slow, and still slow a second later (velocity alone fired at the turning points of an
#: oscillation, issue 16). With friction, "held with nothing arriving" is rest, exactly [s].
REST_TIME = 1.0
#: steps after which the compiled core gives a sample up as stiff (A.2 takes about 60); solve_ivp's
#: LSODA takes it over (the Hubl force with the discharge held at U0 -> 0, issue 12)
MAX_STEPS = 200_000
#: samples per call of the compiled core (``_common.in_calls``): about 0.1 s of work at A.2's 0.3 ms a
#: sample, so that Ctrl-C is seen between calls (a sample at MAX_STEPS takes about a second itself)
CALL_SAMPLES = 256
_STATUS = {0: "at rest", 1: "past its peak", 2: "capacity exceeded", 3: "t_max reached", 4: "failed"}


def _result(y, t_end, curve, barrier_mass, rho, barrier_height, *, peak, status, message, history, deposit):
    """The result of a run: ``peak`` is (the peak force, the largest deflection, the barrier's work
    there, the time capacity was reached or NaN); the energy ledger from the final state ``y``."""
    peak_f, peak_d, wb_at_peak, cap_time = peak
    md = rho * y[2]
    ke = 0.5 * (barrier_mass + md) * y[1] ** 2
    wb, wc, wf, wg, budget, kin, ws = y[4], y[5], y[6], y[7], y[8], y[9], y[10]
    k = deposit.k
    with np.errstate(divide="ignore", invalid="ignore"):
        on = k > 0
        released = np.where(on, ws / np.where(on, k, 1.0), wg)
        dissipated = np.where(on, (1.0 - k) * released, 0.0)
        lifted = np.where(on, deposit.potential(y[2], y[0]) + released, 0.0)
        spilled = y[SPILLED_PE]     # what the deposit spilled took away of the lift
        # created instant by instant (the kernel's state): where the lift outran the budget; the merge
        # loss is the rest of the budget, int max(budget rate - lift rate, 0) dt
        created = np.maximum(y[CREATED], 0.0)
        merge = budget - lifted - spilled + created
        energy_in = kin + released
        out = wb + dissipated + wf + wc + merge + lifted + spilled + y[OVERTOPPED_KE] + ke
        resid = (energy_in + created - out) / np.where(energy_in > 0, energy_in, 1.0)
    unknown = (deposit.width is None) & np.isfinite(np.asarray(np.inf if barrier_height is None else barrier_height))
    over = np.where(unknown, np.nan, y[OVERTOPPED])
    exceeded = (capacity_exceeded(peak_d, curve.capacity) > 0) | ~np.isnan(np.asarray(cap_time, dtype=float))
    h_res = residual_height(np.nan if barrier_height is None else barrier_height, y[0])
    return InteractionResult(peak_f, peak_d, wb_at_peak, wc, wf, merge, wg, kin, ke, ws, deposit.load(y[2], y[0]),
                             resid, exceeded if np.ndim(exceeded) else bool(exceeded), cap_time, t_end,
                             y[0], h_res if np.ndim(h_res) else float(h_res), wb, released, lifted, dissipated,
                             created, over, y[OVERTOPPED_KE], spilled, status, message, history)


def _check(barrier_mass, damping, t_max):
    if not np.all(np.asarray(barrier_mass) > 0):
        raise BarrierCurveError("barrier.mass", "must be > 0 kg (the deposit starts empty)", barrier_mass)
    if not np.all(np.asarray(damping) >= 0):
        raise BarrierCurveError("barrier.damping", "must be >= 0 N s/m", damping)
    if not (math.isfinite(t_max) and t_max > 0):
        raise BarrierCurveError("model.duration", "must be > 0 s", t_max)


def _kernel():
    """The compiled core of the dynamic model (numba imported on first use)."""
    return compiled("_kernel")


@dataclass(frozen=True)
class _Setup:
    """What the compiled core takes: one row of parameters per sample, and the arrays shared by
    the samples of a call (the barrier curve and the hydrograph)."""

    params: np.ndarray
    shared: tuple          # cd, cf, ku, held, ht, hu, hh, hx, hubl_c, hubl_a, hubl_b
    capacity: float
    duration: float
    idle: np.ndarray
    deposit: _Deposit      # the retained deposit's geometry (its load and potential for the ledger)


def _setup(x, n, curve, barrier_mass, damping, form, *, hydrograph, velocity_scale, depth_scale) -> _Setup:
    """Pack the inputs ``x`` (arrays of n, or scalars with n = 0) into the core's rows."""
    K = _kernel()
    from .pileup import HUBL_DEPTH_EXPONENT, HUBL_FACTOR, HUBL_VELOCITY_EXPONENT
    if form not in ("lo2000", "hubl2009"):
        raise ValueError(f"form must be 'lo2000' or 'hubl2009', {form!r} was given")
    shape = (max(n, 1),)

    def col(a):
        return np.broadcast_to(np.asarray(a, dtype=float), shape)
    p = np.zeros(shape + (K.N_PARAM,))
    theta = np.deg2rad(col(x.get("path_angle", 0.0)))
    p[:, K.RHO] = col(x["density"])
    p[:, K.SIN_T] = np.sin(theta)
    p[:, K.MU_C] = tan_deg(col(x["basal_friction_angle"])) * np.cos(theta)
    p[:, K.VOLUME] = col(x["volume"])
    p[:, K.GAMMA] = col(x.get("pressure_coefficient", 1.0))
    p[:, K.MB] = col(barrier_mass)
    p[:, K.DAMP] = col(damping)
    deposit = _Deposit(x)
    if deposit.width is not None:    # the deposit's geometry: its static load, and what overtops a full barrier
        p[:, K.KSTAT] = col(deposit.k)
        p[:, K.WB] = col(deposit.width)
        p[:, K.TAN_B] = tan_deg(col(deposit.args[0]))
        p[:, K.TAN_A] = np.tan(theta)
    p[:, K.HB] = col(x.get("barrier_height", np.inf))
    p[:, K.FORM] = 0.0 if form == "lo2000" else 1.0
    if hydrograph is None:
        u0, h = col(x["velocity"]), col(x["depth"])
        if "width" in x:
            hw = h * col(x["width"])
        else:   # the held discharge: flow area Q0 / U0 (no flow at U0 = 0)
            q = col(x["discharge"])
            hw = np.where(u0 > 0, q / np.where(u0 > 0, u0, 1.0), 0.0)
        p[:, K.U0], p[:, K.H0], p[:, K.HW] = u0, h, hw
        idle = (u0 <= 0) | (hw <= 0) | (h <= 0)
        held, duration = K.CONSTANT, math.inf
        ht = hu = hh = hx = np.zeros(2)
    else:
        p[:, K.KU], p[:, K.KH] = col(velocity_scale), col(depth_scale)
        idle = (p[:, K.KU] <= 0) | (p[:, K.KH] <= 0)
        hy = hydrograph
        held = K.HELD_WIDTH if hy.held == "width" else K.HELD_DISCHARGE
        duration = hy.duration
        ht, hu, hh = (np.ascontiguousarray(a, dtype=float) for a in (hy.time, hy.velocity, hy.depth))
        hx = np.ascontiguousarray(hy.width if hy.held == "width" else hy.discharge, dtype=float)
    ku = curve.unloading_stiffness or 0.0
    shared = (curve.deflection, curve.force, float(ku), held, ht, hu, hh, hx,
              float(HUBL_FACTOR), float(HUBL_DEPTH_EXPONENT), float(HUBL_VELOCITY_EXPONENT))
    return _Setup(p, shared, float(curve.capacity), float(duration), idle, deposit)


def _atol(atol):
    if atol is None:   # metres, m/s, m^3, m, then joules; then m^3, m^3 and joules, joules, joules
        return np.array([1e-9, 1e-9, 1e-9, 1e-9] + [1e-3] * 7 + [1e-9, 1e-9, 1e-3, 1e-3, 1e-3])
    return np.broadcast_to(np.asarray(atol, dtype=float), (N_STATE,)).copy()


def interaction_ivp(inputs, curve: BarrierCurve, *, barrier_mass: float, damping: float,
                    form: str = "lo2000", t_max: float = 120.0, rtol: float = 1e-8, atol=None,
                    method: str = "DOP853", v_reg=None, v_rest: float = 1e-3,
                    stop_at_capacity: bool = False, max_step: float = np.inf, hydrograph=None,
                    velocity_scale: float = 1.0, depth_scale: float = 1.0,
                    barrier_height: float | None = None) -> InteractionResult:
    """One sample with ``solve_ivp``, its history kept: the reference for :func:`interaction_batch`.

    ``inputs`` holds scalars: volume, density, velocity, depth, width (or discharge),
    basal_friction_angle, path_angle, pressure_coefficient (and earth_pressure_coefficient,
    barrier_width, deposit_angle for the static load); with a ``hydrograph`` the inflow comes
    from it (velocity and depth scaled by ``velocity_scale``, ``depth_scale``). The right-hand
    side and the stick-slip law are the compiled core's (``physics._kernel``); ``solve_ivp``
    integrates each stretch of one friction mode and locates its end (the deposit stops or lets
    go, the inflow is spent, capacity is exceeded) as an event. The integration ends when nothing
    arrives and the deposit is held (or, without friction, is slow and staying slow), or at
    ``t_max`` (status says which). ``v_reg`` is accepted and ignored: friction has no
    regularisation band since issue 12. ``method`` is solve_ivp's: DOP853 (default) is explicit;
    for a stiff inflow (Hübl's force with the discharge held at U0 -> 0) pass ``"LSODA"``, which
    :func:`interaction_batch` also falls back to there.
    """
    _check(barrier_mass, damping, t_max)
    x = {k: float(v) for k, v in inputs.items() if v is not None and np.ndim(v) == 0}
    if barrier_height is not None:
        x["barrier_height"] = float(barrier_height)
    zero = {"time_s": np.zeros(1), "deflection_m": np.zeros(1), "velocity_m_s": np.zeros(1),
            "deposit_volume_m3": np.zeros(1), "barrier_force_kN": np.zeros(1), "barrier_energy_kJ": np.zeros(1),
            "static_work_kJ": np.zeros(1), "state": np.zeros(N_STATE)}
    s = _setup(x, 0, curve, barrier_mass, damping, form, hydrograph=hydrograph, velocity_scale=velocity_scale,
               depth_scale=depth_scale)
    if bool(s.idle[0]):
        return _result(np.zeros(N_STATE), 0.0, curve, barrier_mass, x["density"], barrier_height,
                       peak=(0.0, 0.0, 0.0, np.nan), status="at rest",
                       message="no debris arrives (no approach velocity or flow area): no impact", history=zero,
                       deposit=s.deposit)
    opts = dict(method=method, rtol=rtol, atol=_atol(atol), max_step=max_step)
    if hydrograph is not None:   # keep steps inside the hydrograph's rows, whose kinks it must see
        opts["max_step"] = min(max_step, float(np.min(np.diff(hydrograph.time))))
    t, y, status, t_all, y_all, cap_times = _ivp_segments(_kernel(), s, x, t_max, opts, v_rest, stop_at_capacity)
    forces = curve(y_all[0], y_all[3])
    k = int(np.argmax(y_all[0]))
    cap_t = float(cap_times[0]) if cap_times else np.nan
    message = _ivp_message(status, t, cap_t, t_max)
    history = {"time_s": t_all, "deflection_m": y_all[0], "velocity_m_s": y_all[1],
               "deposit_volume_m3": y_all[2], "barrier_force_kN": forces / 1e3,
               "barrier_energy_kJ": y_all[4] / 1e3, "static_work_kJ": y_all[10] / 1e3, "state": y.copy()}
    return _result(y, t, curve, barrier_mass, x["density"], barrier_height,
                   peak=(float(forces.max()), float(y_all[0].max()), float(y_all[4][k]), cap_t), status=status,
                   message=message, history=history, deposit=s.deposit)


def _ivp_segments(K, s, x, t_max, opts, v_rest, stop_at_capacity):
    """``solve_ivp`` over stretches of one friction mode each, until rest, capacity or t_max.

    Returns the last time and state, the status, and the history: times, states (one column per
    time) and the times capacity was exceeded."""
    from scipy.integrate import solve_ivp  # here: scipy.integrate (and scipy.optimize) cost ~0.1 s to import
    p, sh = s.params[0], s.shared
    volume = x["volume"]
    scale_f = max(x["density"] * G * volume, 1.0)
    t, y, arriving = 0.0, np.zeros(N_STATE), K.FILLING
    mode = K.next_mode(t, y, arriving, p, *sh)
    ts, ys, cap_times, status = [np.zeros(1)], [y[:, None].copy()], [], "t_max reached"
    stalled = 0
    dy = np.empty(N_STATE)
    for _ in range(MAX_SEGMENTS):
        if not K.inflowing(arriving) and mode == 0:
            status = "at rest"
            break
        if not K.inflowing(arriving):   # slow and staying slow already: the at-rest event fires only on a crossing
            K.rhs(t, y, mode, arriving, p, *sh, dy)
            if max(abs(y[1]), abs(dy[1]) * REST_TIME) < v_rest:
                status = "at rest"
                break
        if t >= t_max:
            break
        hold = stalled >= 2
        if hold:
            # at the stick boundary to round-off (N_0 = the sliding value) the events fire where they
            # start; held for a microsecond, the forces move off it
            mode, stalled = 0, 0
        md, arr = mode, arriving

        def f(t_, y_, md=md, arr=arr):
            dy = np.empty(N_STATE)
            K.rhs(t_, y_, md, arr, p, *sh, dy)
            return dy

        events = _segment_events(K, p, sh, f, md, arr, capacity_m=s.capacity, volume=volume, scale_f=scale_f,
                                 v_rest=v_rest, stop_at_capacity=stop_at_capacity)
        end = min(t_max, s.duration) if K.inflowing(arr) else t_max
        if hold:
            events, end = events[:1], min(end, t + 1e-6)
        with warnings.catch_warnings():     # LSODA's own complaints: the status below says it
            warnings.simplefilter("ignore", UserWarning)
            sol = solve_ivp(f, (t, end), y, events=events, **opts)
        if not sol.success:       # e.g. a damping of 1e15 N s/m: a sample the model cannot integrate
            status = "failed"     # (a RuntimeError ended the whole job before, issue 28)
            break
        ts.append(sol.t[1:])
        ys.append(sol.y[:, 1:])
        cap_times += list(sol.t_events[0])
        stalled = stalled + 1 if float(sol.t[-1]) <= t + 1e-12 * max(1.0, t) else 0
        t, y = _stretch_end(K, sol, arr, p, ys[-1])
        fired = [ev.__name__ for ev, te in zip(events, sol.t_events) if len(te) and ev.terminal
                 and te[-1] >= t - 1e-12 * max(1.0, t)]
        final, mode, arriving = _after_segment(K, fired, t, y, mode, arr, s, volume)
        if final:
            status = final
            break
        if not fired and not hold and not (K.inflowing(arr) and t >= s.duration):
            break                                   # reached t_max
    else:
        status = "segment limit"
    return t, y, status, np.concatenate(ts), np.concatenate(ys, axis=1), cap_times


def _stretch_end(K, sol, arriving, p, stretch):
    """The time and state at the end of a stretch; a full deposit's drift above V_cap(Delta) is
    spilled there (``_kernel.clip_to_capacity``), in the state and in the stretch's last column."""
    t, y = float(sol.t[-1]), sol.y[:, -1].copy()
    if arriving == K.FULL or arriving == K.SPILLING:
        K.clip_to_capacity(y, p)
        if stretch.shape[1]:
            stretch[:, -1] = y
    return t, y


def _after_segment(K, fired, t, y, mode, arriving, s, volume):
    """What the events that ended a stretch change: (the final status or None, the friction mode,
    whether debris still arrives); the state ``y`` is changed in place."""
    if "capacity" in fired:
        return "capacity exceeded", mode, arriving
    if "at_rest" in fired:
        return "at rest", mode, arriving
    p, sh = s.params[0], s.shared
    if "spent" in fired or (K.inflowing(arriving) and not fired and t >= s.duration):
        arriving = K.after_inflow(y, arriving)
        y[2], y[K.ARRIVED] = min(y[2], volume), min(y[K.ARRIVED], volume)
    elif "fills" in fired or "refills" in fired:
        arriving = K.fill_state(t, y, arriving, p, sh[3], *sh[4:8])
    if "stops" in fired:
        y[1] = 0.0
        mode = 0
    if "lets_go" in fired:   # located where the stick test crosses 0: slip the way it points
        g_down, g_up = K.slip(t, y, arriving, p, *sh)
        mode = 1 if g_down >= g_up else -1
    elif mode == 0 and ("stops" in fired or not K.inflowing(arriving)):
        mode = K.next_mode(t, y, arriving, p, *sh)
    if not K.inflowing(arriving):   # a full deposit spills while the net springs back
        arriving = K.spill_state(y, arriving, mode, p)
    return None, mode, arriving


def _segment_events(K, p, sh, f, md, arr, *, capacity_m, volume, scale_f, v_rest, stop_at_capacity):
    """The events that end one stretch of a friction mode: capacity (first: the one kept while the
    stick boundary is held), the inflow spent, the deposit stopping or letting go, and rest."""
    def capacity(t_, y_):
        return y_[0] - capacity_m
    capacity.terminal, capacity.direction = bool(stop_at_capacity), 1
    events = [capacity]
    if K.inflowing(arr):
        def spent(t_, y_):
            return (y_[K.ARRIVED] - volume) / volume
        spent.terminal, spent.direction = True, 1
        events.append(spent)
    if (arr == K.FILLING or (arr == K.DONE and md < 0)) and np.isfinite(K.capacity_volume(0.0, p)[0]):
        def fills(t_, y_):   # the deposit reaches the capacity (of the deflection now)
            return (y_[2] - K.capacity_volume(y_[0], p)[0]) / volume
        fills.terminal, fills.direction = True, 1
        events.append(fills)
    elif arr == K.FULL:
        def refills(t_, y_):
            return K.full_event(t_, y_, p, sh[3], *sh[4:8])
        refills.terminal, refills.direction = True, 1
        events.append(refills)
    if md != 0:
        def stops(t_, y_):
            return y_[1]
        stops.terminal, stops.direction = True, -md
        events.append(stops)
    else:
        def lets_go(t_, y_):
            return max(K.slip(t_, y_, arr, p, *sh)) / scale_f
        lets_go.terminal, lets_go.direction = True, 1
        events.append(lets_go)
    if not K.inflowing(arr) and md != 0:
        def at_rest(t_, y_):   # slow and staying slow: |v| and |dv/dt| x 1 s both below v_rest
            return max(abs(y_[1]), abs(f(t_, y_)[1]) * REST_TIME) - v_rest
        at_rest.terminal, at_rest.direction = True, -1
        events.append(at_rest)
    return events


def _ivp_message(status, t, cap_t, t_max) -> str:
    if status == "at rest":
        return f"the deposit came to rest at t = {t:.3f} s"
    if status == "capacity exceeded":
        return f"capacity exceeded at t = {cap_t:.3f} s"
    if status == "segment limit":   # (not t_max: the friction mode changed MAX_SEGMENTS times first)
        return (f"gave up at t = {t:.3f} s after {MAX_SEGMENTS:,} stick-slip segments, before t_max = "
                f"{t_max:g} s: the deposit chatters between sticking and sliding")
    if status == "failed":
        return (f"the integrator failed at t = {t:.3f} s (stiffness beyond LSODA's reach: an extreme damping "
                "or mass?)")
    return f"still moving at t_max = {t_max:g} s: increase t_max"


def _batch_message(n, done, chatter, counts, until) -> str:
    """What became of a batch: all finished, or how many did not and why (t_max, or chatter)."""
    word = "came to rest" if until == "rest" else "passed their peak deflection or came to rest"
    if done.all():
        return f"all {n} samples {word}"
    late = int((~done).sum()) - chatter
    return (f"{int((~done).sum())} of {n} samples did not finish ({counts})"
            + (": increase t_max" if late else "")
            + (f"; {chatter} gave up after {MAX_SEGMENTS:,} stick-slip segments (the deposit chatters between "
               "sticking and sliding: more time would not finish them)" if chatter else ""))


def _put_ivp(K, y, out, i, r):
    """Sample ``i``'s final state and outputs, in the compiled core's layout, from solve_ivp's result."""
    y[i] = r.history["state"]
    out[i, K.PEAK_F], out[i, K.PEAK_D], out[i, K.WB_PEAK] = r.peak_force, r.max_deflection, r.barrier_energy
    out[i, K.CAP_T], out[i, K.T_END] = r.time_capacity, r.duration
    # a segment limit is not t_max: more time would not finish it (the deposit chatters)
    out[i, K.STATUS] = {"at rest": K.AT_REST, "capacity exceeded": K.CAPACITY,
                        "segment limit": K.FAILED, "failed": K.FAILED}.get(r.status, K.T_MAX)


def interaction_batch(inputs, curve: BarrierCurve, *, barrier_mass, damping, t_max: float,
                      form: str = "lo2000", until: str = "rest", max_step: float = np.inf,
                      rtol: float = 1e-7, atol=None, v_rest: float = 1e-3, stop_at_capacity: bool = False,
                      hydrograph=None, velocity_scale=1.0, depth_scale=1.0, barrier_height=None,
                      threads: int | None = None) -> InteractionResult:
    """Every sample of ``inputs`` (arrays, broadcast together) with the compiled core, in parallel.

    Each sample is integrated on its own by an adaptive Dormand-Prince 5(4) step with error
    control (``rtol``, ``atol``; ``max_step`` the largest step), its events located by regula
    falsi, as :func:`interaction_ivp` does one sample with ``solve_ivp``; the two agree to 1e-4
    in barrier work, peak force and deflection (tests/physics/test_interaction.py). ``until="rest"``
    runs to rest; ``until="peak"`` stops a sample once nothing arrives and its deflection has
    passed its peak (after inflow no energy enters, so the first peak is the largest; the peak
    outputs are final, the residual height is not). Memory holds O(samples), no history.
    ``threads`` caps numba's threads for this call (default: all; one inside a worker process,
    whose pool is the parallelism).
    """
    if until not in ("rest", "peak"):
        raise ValueError(f"until must be 'rest' or 'peak', {until!r} was given")
    _check(barrier_mass, damping, t_max)
    if not (max_step > 0):
        raise BarrierCurveError("model.time_step", "must be > 0 s", max_step)
    x = {k: np.asarray(v, dtype=float) for k, v in inputs.items() if v is not None}
    if barrier_height is not None:
        x["barrier_height"] = np.asarray(barrier_height, dtype=float)
    n = np.broadcast(*x.values(), np.asarray(velocity_scale), np.asarray(depth_scale),
                     np.asarray(barrier_mass), np.asarray(damping)).size
    x = {k: np.broadcast_to(v, (n,)) for k, v in x.items()}
    mb = np.broadcast_to(np.asarray(barrier_mass, dtype=float), (n,))
    s = _setup(x, n, curve, mb, damping, form, hydrograph=hydrograph, velocity_scale=velocity_scale,
               depth_scale=depth_scale)
    K = _kernel()
    y = np.zeros((n, N_STATE))
    out = np.zeros((n, K.N_OUT))
    args = (*s.shared[:3], s.capacity, *s.shared[3:], s.duration, float(t_max), float(max_step),
            float(rtol), _atol(atol), 1 if until == "peak" else 0, bool(stop_at_capacity), float(v_rest),
            REST_TIME, MAX_STEPS)
    # (one thread or many: the prange loop compiles to code 2.4x faster per sample than the
    # same loop without it, measured; so there is no serial twin)
    with numba_threads(threads), first_call_notice("dynamic model (Section 7)"):
        for part in in_calls(n, CALL_SAMPLES):
            K.integrate_batch(s.params[part], *args, y[part], out[part])
    stiff = np.flatnonzero(out[:, K.STATUS].astype(int) == K.FAILED)
    for i in stiff:   # too stiff for the explicit step: solve_ivp's LSODA, on the same right-hand side
        xi = {k: float(v[i]) for k, v in x.items()}
        r = interaction_ivp(xi, curve, barrier_mass=float(mb[i]), damping=float(np.broadcast_to(damping, (n,))[i]),
                            form=form, t_max=t_max, method="LSODA", rtol=1e-8, v_rest=v_rest,
                            stop_at_capacity=stop_at_capacity, max_step=max_step, hydrograph=hydrograph,
                            velocity_scale=float(np.broadcast_to(velocity_scale, (n,))[i]),
                            depth_scale=float(np.broadcast_to(depth_scale, (n,))[i]))
        _put_ivp(K, y, out, i, r)
    code = out[:, K.STATUS].astype(int)
    done = (code == K.AT_REST) | (code == K.PAST_PEAK) | (code == K.CAPACITY)
    counts = {_STATUS[c]: int((code == c).sum()) for c in np.unique(code)}
    status = "at rest" if done.all() else ("failed" if (code == K.FAILED).any() else "t_max reached")
    message = _batch_message(n, done, int((code == K.FAILED).sum()), counts, until)
    if stiff.size:
        message += (f"; {stiff.size} sample(s) too stiff for the explicit step (more than {MAX_STEPS:,} steps, or "
                    "a step that collapsed) were integrated with solve_ivp's LSODA")
    return _result(y.T, out[:, K.T_END], curve, mb, x["density"], barrier_height,
                   peak=(out[:, K.PEAK_F], out[:, K.PEAK_D], out[:, K.WB_PEAK], out[:, K.CAP_T]), status=status,
                   message=message, history={"done": done, "status_code": code,
                                             "steps": out[:, K.STEPS].astype(np.int64),
                                             "step_evaluations": out[:, K.WORK].astype(np.int64)}, deposit=s.deposit)
