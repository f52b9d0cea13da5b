r"""Dynamic debris-barrier interaction, Section 7 of GEO Report No. 309 (eqs. 7.1-7.6).

The barrier and the deposit behind it move together downstream with deflection Delta and
velocity v; debris arriving at U0 meets the deposit face at the relative velocity
U_rel = U0 - v and joins it. With M = m_b + m_d the moving mass,

    M dv/dt = F_a + F_s - F_D - F_B(Delta) - C v + m_d g sin(theta)   (7.5, 7.6, and F_s)
    dm_d/dt = rho h0 w U_rel  while debris remains                    (continuity, 6.5)

where F_a is the impact force of a pile-up form at the relative velocity (Lo 2000:
gamma rho h0 w U_rel^2, eq. 6.3a; Hübl et al. 2009: 5 rho g^0.6 w h0^1.6 U_rel^0.8, eq. 6.3b),
F_D = min(mu cos(theta) m_d g, F_a + m_d g sin(theta)) s(v) is the basal resistance of the
deposit, mobilised against the push of the arriving debris up to its Coulomb limit as in the
report's balance (6.1, 6.6) -- never more than the push, so it never pushes the barrier
upstream -- and released as the deposit moves upstream, s(v) = clip(1 + v/v_reg, 0, 1) with
v_reg = 0.01 m/s (a regularised Coulomb law); moving upstream, on the barrier's rebound, the
deposit meets the full Coulomb resistance mu cos(theta) m_d g acting downstream (ramped in over
the same band), so friction only ever dissipates. F_B = f(Delta, Delta_p) is the barrier's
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

Two integrators: :func:`interaction_ivp` (``scipy.integrate.solve_ivp`` with events for
"capacity exceeded" and "debris at rest") for one sample, and :func:`interaction_fixed_step`
(classical Runge-Kutta on a fixed step, vectorised over samples) for Monte Carlo.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from ..errors import BarrierCurveError, TimeStepWarning
from ._common import G, tan_deg
from .pileup import hubl2009_pressure
from .static import static_load

__all__ = ["BarrierCurve", "InteractionResult", "interaction_ivp", "interaction_fixed_step", "residual_height",
           "first_contact_period"]


@dataclass(frozen=True, eq=False)
class BarrierCurve:
    """Force-deflection characteristic F_B = f(Delta) of a barrier, piecewise linear (eq. 7.1).

    Parameters
    ----------
    deflection : array_like
        Deflections [m], starting at 0, strictly increasing.
    force : array_like
        Barrier reaction at those deflections [N], >= 0. Beyond the last point the curve
        continues with its last slope (lock-up).
    capacity : float, optional
        Deflection at which the barrier's capacity is exceeded [m] (default: the last point).
    unloading_stiffness : float, optional
        Slope [N/m] of unloading from the largest deflection reached so far, Delta_p: the
        force on unloading and reloading is min(f(Delta), f(Delta_p) - k_u (Delta_p - Delta)),
        never below 0 -- brake elements and stretched rings do not give back what they took.
        ``None`` (default) unloads along the curve itself (nonlinear elastic).
    """

    deflection: np.ndarray
    force: np.ndarray
    capacity: float | None = None
    name: str = "barrier"
    unloading_stiffness: float | None = None
    kind: str = "table"               # or the parametric family of :meth:`from_rating`

    def __post_init__(self):
        d = np.asarray(self.deflection, dtype=float)
        f = np.asarray(self.force, dtype=float)
        if d.ndim != 1 or f.shape != d.shape or d.size < 2:
            raise BarrierCurveError("barrier.curve", "needs at least two (deflection, force) points of equal length")
        if not (np.all(np.isfinite(d)) and np.all(np.isfinite(f))):
            raise BarrierCurveError("barrier.curve", "must be finite numbers")
        if d[0] != 0.0:
            raise BarrierCurveError("barrier.curve.deflection", "must start at 0 m", float(d[0]))
        if np.any(np.diff(d) <= 0):
            k = int(np.argmax(np.diff(d) <= 0)) + 1
            raise BarrierCurveError("barrier.curve.deflection", f"must increase strictly (point {k + 1})", float(d[k]))
        if np.any(f < 0):
            k = int(np.argmax(f < 0))
            raise BarrierCurveError("barrier.curve.force", f"must be >= 0 (point {k + 1})", float(f[k]))
        if np.any(np.diff(f) < 0):
            k = int(np.argmax(np.diff(f) < 0)) + 1
            raise BarrierCurveError("barrier.curve.force", f"must not decrease with deflection (point {k + 1})",
                                    float(f[k]), hint="a softening barrier has no unique response in this model")
        if f[-1] <= 0:
            raise BarrierCurveError("barrier.curve.force", "must rise above 0 somewhere", float(f[-1]))
        cap = float(d[-1]) if self.capacity is None else float(self.capacity)
        if not (math.isfinite(cap) and cap > 0):
            raise BarrierCurveError("barrier.curve.capacity", "must be > 0 m", cap)
        ku = self.unloading_stiffness
        if ku is not None:
            ku = float(ku)
            if not (math.isfinite(ku) and ku > 0):
                raise BarrierCurveError("barrier.unloading_stiffness", "must be > 0 N/m", ku)
        object.__setattr__(self, "deflection", d)
        object.__setattr__(self, "force", f)
        object.__setattr__(self, "capacity", cap)
        object.__setattr__(self, "unloading_stiffness", ku)

    @classmethod
    def from_rating(cls, kind: str, energy_rating_kJ: float, max_deflection: float, *,
                    elastic_fraction: float = 0.1, lockup_factor: float = 20.0) -> "BarrierCurve":
        """A parametric family whose area up to ``max_deflection`` is the energy rating.

        ``"elastic"``: F = k Delta, unloading along itself. ``"brake"``: elastic up to
        ``elastic_fraction`` of the maximum deflection, then a plateau (brake elements) to
        the maximum deflection, then lock-up with ``lockup_factor`` times the elastic
        stiffness; unloads plastically with the elastic stiffness. ``"lockup"``: the same
        loading curve, unloading along itself (the lock-up branch as a stiff spring).
        """
        e = float(energy_rating_kJ) * 1e3
        dm = float(max_deflection)
        if not (e > 0 and dm > 0):
            raise BarrierCurveError("barrier", "energy rating and maximum deflection must be > 0",
                                    (energy_rating_kJ, max_deflection))
        if kind == "elastic":
            k = 2 * e / dm**2
            return cls([0.0, dm], [0.0, k * dm], capacity=dm, name=f"elastic {energy_rating_kJ:g} kJ", kind=kind)
        if kind in ("brake", "lockup"):
            de = elastic_fraction * dm
            fp = e / (dm - de / 2)                        # area: fp de/2 + fp (dm - de) = e
            k = fp / de
            return cls([0.0, de, dm, dm * 1.05], [0.0, fp, fp, fp + lockup_factor * k * 0.05 * dm],
                       capacity=dm, name=f"{kind} {energy_rating_kJ:g} kJ",
                       unloading_stiffness=k if kind == "brake" else None, kind=kind)
        raise BarrierCurveError("barrier.curve", "must be 'elastic', 'brake' or 'lockup'", kind)

    def __call__(self, delta, peak=None):
        """F_B at deflection ``delta``; with ``peak`` (largest deflection so far) on unloading."""
        delta = np.asarray(delta, dtype=float)
        out = self._loading(delta)
        if peak is not None and self.unloading_stiffness is not None:
            peak = np.maximum(np.asarray(peak, dtype=float), delta)
            out = np.minimum(out, self._loading(peak) - self.unloading_stiffness * (peak - delta))
        # an upstream (negative) deflection: the net goes slack, no reaction
        return np.where(delta < 0, 0.0, np.maximum(out, 0.0))

    def _loading(self, delta):
        d, f = self.deflection, self.force
        slope_end = (f[-1] - f[-2]) / (d[-1] - d[-2])
        return np.where(delta > d[-1], f[-1] + slope_end * (delta - d[-1]), np.interp(delta, d, f))

    def energy(self, delta):
        """Area under the loading curve from 0 to delta [J] (exact for the piecewise-linear curve)."""
        delta = float(delta)
        x = np.union1d(self.deflection[self.deflection < delta], [0.0, delta])
        y = self._loading(x)
        return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(x)))


def residual_height(barrier_height, deflection):
    """Residual height of a barrier of height H deflected by Delta [m].

    A documented geometric model, not a result of the report: the net is taken as a panel of
    height H rotating about its foot, its top displaced downstream by the residual
    deflection, so h_r = sqrt(H^2 - Delta^2) (0 once Delta >= H). ETAG 027 declares the
    measured residual height of a kit after its MEL test; where a manufacturer gives it, use
    that instead.
    """
    h = np.asarray(barrier_height, dtype=float)
    d = np.maximum(np.asarray(deflection, dtype=float), 0.0)
    return np.sqrt(np.maximum(h * h - d * d, 0.0))


@dataclass(frozen=True, eq=False)
class InteractionResult:
    """Outcome of the dynamic interaction (arrays for the fixed-step integrator)."""

    peak_force: np.ndarray            # max F_B [N]
    max_deflection: np.ndarray        # max Delta [m]
    barrier_energy: np.ndarray        # work done on the barrier, int F_B v dt, at its peak [J]
    damping_energy: np.ndarray        # int C v^2 dt [J]
    friction_energy: np.ndarray       # int F_D v dt [J]
    merge_loss: np.ndarray            # int rho h w U_rel^3 / 2 dt: bringing debris to v [J]
    gravity_work: np.ndarray          # int m_d g sin(theta) v dt [J]
    kinetic_in: np.ndarray            # int rho h w U_rel U0^2 / 2 dt [J]
    kinetic_left: np.ndarray          # (m_b + m_d) v^2 / 2 at the end [J]
    static_work: np.ndarray           # int F_s v dt, paid from the deposit's potential energy [J]
    static_force: np.ndarray          # F_s at the end [N] (0 without a static load)
    energy_residual: np.ndarray       # the balance, relative to kinetic_in (0 at gamma = 1)
    capacity_exceeded: np.ndarray     # bool
    time_capacity: np.ndarray         # first time Delta >= capacity [s] (nan if never)
    duration: np.ndarray              # end of the integration [s]
    final_deflection: np.ndarray      # Delta at the end [m]
    residual_height: np.ndarray       # residual_height(barrier_height, final_deflection) [m] (nan without a height)
    status: str
    message: str
    history: dict = field(default_factory=dict)


class _Inflow:
    """Debris arriving at the barrier: constant (the scene) or from a hydrograph.

    ``at(t)`` gives the approach velocity U0, the depth h and the flow area h w per sample.
    With a hydrograph, per-sample factors on velocity and depth scale it as in
    :func:`flexbarrier.timemarch.march` (the discharge scales with both where the hydrograph
    holds the width, and the width follows where it holds the discharge).
    """

    def __init__(self, x, n, hydrograph=None, velocity_scale=1.0, depth_scale=1.0):
        self.hydrograph = hydrograph
        if hydrograph is None:
            u0 = np.asarray(x["velocity"], dtype=float)
            h = np.asarray(x["depth"], dtype=float)
            if "width" in x:
                hw = h * np.asarray(x["width"], dtype=float)
            else:   # the held discharge: flow area Q0 / U0 (no flow at U0 = 0)
                q = np.asarray(x["discharge"], dtype=float)
                hw = np.where(u0 > 0, q / np.where(u0 > 0, u0, 1.0), 0.0)
            self.u0, self.h, self.hw = (np.broadcast_to(a, (n,)) if n else a for a in (u0, h, hw))
            self.duration = math.inf
        else:
            shape = (n,) if n else ()
            self.ku = np.broadcast_to(np.asarray(velocity_scale, dtype=float), shape)
            self.kh = np.broadcast_to(np.asarray(depth_scale, dtype=float), shape)
            self.duration = hydrograph.duration

    def idle(self):
        """Samples to which no debris ever arrives (U0 = 0, or no flow area): no impact, as
        at U0 = 0 in the closed forms. Integrating them would wait for a volume that never
        comes until t_max."""
        if self.hydrograph is None:
            return (self.u0 <= 0) | (self.hw <= 0) | (self.h <= 0)
        return (self.ku <= 0) | (self.kh <= 0)

    def at(self, t):
        if self.hydrograph is None:
            return self.u0, self.h, self.hw
        hy = self.hydrograph
        u, h, q = hy.at(t)
        if hy.held == "width":
            hw = h * np.interp(t, hy.time, hy.width, right=0.0)
        else:
            hw = np.where(u > 0, q / np.where(u > 0, u, 1.0), 0.0)
        return self.ku * u, self.kh * h, (self.kh * hw if hy.held == "width" else hw / self.ku)


def _rhs_factory(inputs, curve, barrier_mass, damping, form, v_reg, inflow, static):
    rho = inputs["density"]
    theta = np.deg2rad(inputs.get("path_angle", 0.0))
    mu_c = tan_deg(inputs["basal_friction_angle"]) * np.cos(theta)
    s_t = np.sin(theta)
    volume = inputs["volume"]
    gamma = np.asarray(inputs.get("pressure_coefficient", 1.0), dtype=float)

    def impact(u_rel, h, hw):
        if form == "lo2000":
            return gamma * rho * hw * u_rel * u_rel                                      # eq. 6.3a
        return hw * hubl2009_pressure(rho, u_rel, h)                                      # eq. 6.3b

    def rhs(t, y, arriving=None):
        delta, v, va, peak = y[0], y[1], y[2], y[3]
        u0, h, hw = inflow.at(t)
        on = (va < volume) if arriving is None else arriving
        u_rel = np.maximum(u0 - v, 0.0)
        qdot = np.where(on, hw * u_rel, 0.0)                         # volume rate joining the deposit
        f_a = np.where(on, impact(u_rel, h, hw), 0.0)
        md = rho * np.minimum(va, volume)
        f_b = curve(delta, peak)
        f_c = damping * v
        f_g = md * G * s_t
        f_s = static(va) if static is not None else 0.0
        # Basal resistance mobilised against the push of the arriving debris and gravity, up to
        # mu cos(theta) m_d g (the report's F_D, 6.2/6.6), never more than that push (so it never
        # pushes the barrier upstream), released smoothly as the deposit starts to move upstream.
        # Moving upstream (on the barrier's rebound) the deposit meets the full Coulomb
        # resistance, acting downstream: friction always opposes sliding, so it only dissipates.
        push = f_a + f_g
        limit = mu_c * md * G
        f_d = (np.minimum(limit, np.maximum(push, 0.0)) * np.clip(1.0 + v / v_reg, 0.0, 1.0)
               - limit * np.clip(-v / v_reg, 0.0, 1.0))
        dv = (f_a + f_s - f_d - f_b - f_c + f_g) / (barrier_mass + md)
        mdot = rho * qdot
        return np.stack([
            v, dv, qdot,
            np.where((delta >= peak) & (v > 0), v, 0.0),   # largest deflection so far
            f_b * v,                                  # work on the barrier
            f_c * v,                                  # damping
            f_d * v,                                  # basal friction
            f_g * v,                                  # gravity
            0.5 * mdot * u_rel * u_rel,               # merge loss
            0.5 * mdot * u0 * u0,                     # kinetic energy arriving
            np.broadcast_to(f_s * v, np.shape(v)),    # work of the static load
        ])
    return rhs


def _static_terms(inputs):
    """F_s(V_d) of the scene's static load (the retained volume capped at the volume, so that a
    fixed step's overshoot of the last inflow adds nothing), or None where K is 0 everywhere."""
    k = np.asarray(inputs.get("earth_pressure_coefficient", 0.0), dtype=float)
    if not np.any(k > 0):
        return None
    # the barrier's own width, or the flow width where that is given (held), never a derived one
    wb = inputs.get("barrier_width", inputs.get("width"))
    if wb is None:
        raise BarrierCurveError("barrier.width", "is required for the static load of the retained deposit "
                                "(a derived flow width is not a barrier width)")
    rho = inputs["density"]
    theta_d = inputs.get("deposit_angle", inputs["basal_friction_angle"])
    alpha = inputs.get("path_angle", 0.0)
    hb = inputs.get("barrier_height", np.inf)
    volume = inputs["volume"]
    return lambda vd: static_load(np.minimum(vd, volume), rho, wb, theta_d, alpha, hb, k)


def first_contact_period(curve: "BarrierCurve", barrier_mass) -> np.ndarray:
    """T = 2 pi sqrt(m_b / k_0) [s]: the barrier's period at first contact (the deposit still empty),
    k_0 the first rising slope of its curve. The fixed step must resolve it (issue 16)."""
    slopes = np.diff(curve.force) / np.diff(curve.deflection)
    k0 = float(slopes[np.argmax(slopes > 0)])
    return 2.0 * np.pi * np.sqrt(np.asarray(barrier_mass, dtype=float) / k0)


_N_STATE = 11
#: The deposit is at rest when |v| < v_rest and |dv/dt| x REST_TIME < v_rest: slow, and still slow
#: a second later. Velocity alone fired at the turning points of an oscillation and when the
#: inflow stopped with the barrier out of balance (issue 16) [s].
REST_TIME = 1.0


def _result(y, t_end, curve, barrier_mass, rho, barrier_height, peak_f, peak_d, wb_at_peak, cap_time,
            status, message, history, static=None):
    md = rho * y[2]
    static_force = static(y[2]) if static is not None else np.zeros_like(y[2])
    ke = 0.5 * (barrier_mass + md) * y[1] ** 2
    wb, wc, wf, wg, loss, kin, ws = y[4], y[5], y[6], y[7], y[8], y[9], y[10]
    with np.errstate(divide="ignore", invalid="ignore"):
        resid = (kin + ws - (wb + wc + wf - wg + loss + ke)) / np.where(kin > 0, kin, 1.0)
    exceeded = (np.asarray(peak_d) >= curve.capacity * (1 - 1e-9)) | ~np.isnan(np.asarray(cap_time, dtype=float))
    h_res = residual_height(np.nan if barrier_height is None else barrier_height, y[0])
    return InteractionResult(peak_f, peak_d, wb_at_peak, wc, wf, loss, wg, kin, ke, ws, static_force, resid,
                             exceeded if np.ndim(exceeded) else bool(exceeded), cap_time, t_end,
                             y[0], h_res if np.ndim(h_res) else float(h_res), status, message, history)


def _check_time_step(dt, period):
    """The fixed step must resolve the barrier's period T at first contact (issue 16: dt = 0.04 s
    against T = 0.30 s at A.2 gave +46 % barrier work without a word): refused above T/pi, where
    classical RK4 on the undamped oscillator is near its stability limit, and warned above T/20."""
    if dt > period / np.pi:
        raise BarrierCurveError("model.time_step", f"must be <= T/pi = {period / np.pi:.3g} s to follow the "
                                f"barrier (period T = 2 pi sqrt(m_b/k0) = {period:.3g} s at first contact)", dt)
    if dt > period / 20:
        warnings.warn(TimeStepWarning(f"model.time_step = {dt:g} s is more than T/20 = {period / 20:.3g} s of the "
                                      f"barrier's period at first contact ({period:.3g} s): barrier work and peak "
                                      "force may be off by tens of per cent"), stacklevel=3)


def _check(barrier_mass, damping, t_max):
    if not np.all(np.asarray(barrier_mass) > 0):
        raise BarrierCurveError("barrier.mass", "must be > 0 kg (the deposit starts empty)", barrier_mass)
    if not np.all(np.asarray(damping) >= 0):
        raise BarrierCurveError("barrier.damping", "must be >= 0 N s/m", damping)
    if not (math.isfinite(t_max) and t_max > 0):
        raise BarrierCurveError("model.duration", "must be > 0 s", t_max)


def interaction_ivp(inputs, curve: BarrierCurve, *, barrier_mass: float, damping: float,
                    form: str = "lo2000", t_max: float = 120.0, rtol: float = 1e-8, atol=None,
                    method: str = "LSODA", v_reg: float = 0.01, v_rest: float = 1e-3,
                    stop_at_capacity: bool = False, max_step: float = np.inf, hydrograph=None,
                    velocity_scale: float = 1.0, depth_scale: float = 1.0,
                    barrier_height: float | None = None) -> InteractionResult:
    """One sample with ``solve_ivp``: events for capacity exceeded and debris at rest.

    ``inputs`` holds scalars: volume, density, velocity, depth, width (or discharge),
    basal_friction_angle, path_angle, pressure_coefficient; with a ``hydrograph`` the inflow
    comes from it (velocity and depth scaled by ``velocity_scale``, ``depth_scale``). The
    integration ends when all debris has arrived (or the hydrograph has ended) and the
    deposit has come to rest (|v| falls below ``v_rest``), or at ``t_max`` (status says which).
    """
    _check(barrier_mass, damping, t_max)
    x = {k: float(v) for k, v in inputs.items() if v is not None and np.ndim(v) == 0}
    if barrier_height is not None:
        x["barrier_height"] = float(barrier_height)
    inflow = _Inflow(x, 0, hydrograph, velocity_scale, depth_scale)
    static = _static_terms(x)
    rhs = _rhs_factory(x, curve, barrier_mass, damping, form, v_reg, inflow, static)
    volume = x["volume"]
    if bool(inflow.idle()):
        return _result(np.zeros(_N_STATE), 0.0, curve, barrier_mass, x["density"], barrier_height, 0.0, 0.0,
                       0.0, np.nan, "at rest", "no debris arrives (no approach velocity or flow area): no impact",
                       {"time_s": np.zeros(1), "deflection_m": np.zeros(1), "velocity_m_s": np.zeros(1),
                        "deposit_volume_m3": np.zeros(1), "barrier_force_kN": np.zeros(1),
                        "barrier_energy_kJ": np.zeros(1)}, static)

    def capacity(t, y):
        return y[0] - curve.capacity
    capacity.terminal = bool(stop_at_capacity)
    capacity.direction = 1

    def spent(t, y):
        return y[2] - volume
    spent.terminal = True
    spent.direction = 1

    def at_rest(t, y):   # slow and staying slow: |v| and |dv/dt| x 1 s both below v_rest
        return max(abs(y[1]), abs(rhs(t, y, False)[1]) * REST_TIME) - v_rest
    at_rest.terminal = True
    at_rest.direction = -1

    if atol is None:   # metres, m/s, m^3, m, then joules
        atol = np.array([1e-9, 1e-9, 1e-9, 1e-9] + [1e-3] * (_N_STATE - 4))
    opts = dict(method=method, rtol=rtol, atol=atol, max_step=max_step)
    if hydrograph is not None:   # keep steps inside the hydrograph's rows, whose kinks it must see
        opts["max_step"] = min(max_step, float(np.min(np.diff(hydrograph.time))))
    # Phase 1, debris arriving, until it is spent (or the hydrograph ends); phase 2 without
    # inflow, until at rest. Splitting at the switch keeps the integrator off its discontinuity.
    from scipy.integrate import solve_ivp  # here: scipy.integrate (and scipy.optimize) cost ~0.1 s to import
    t1 = min(t_max, inflow.duration)
    sol1 = solve_ivp(lambda t, y: rhs(t, y, True), (0.0, t1), np.zeros(_N_STATE),
                     events=[capacity, spent], **opts)
    if not sol1.success:
        raise RuntimeError(f"solve_ivp failed: {sol1.message}")
    parts, cap_times, rested = [sol1], list(sol1.t_events[0]), []
    halted = capacity.terminal and len(sol1.t_events[0]) > 0
    if (len(sol1.t_events[1]) or sol1.t[-1] < t_max) and not halted:
        y0 = sol1.y[:, -1].copy()
        y0[2] = min(y0[2], volume)
        opts["max_step"] = max_step
        t2 = float(sol1.t[-1])
        # Slow when the inflow stops is not at rest: the impact force has just gone and the
        # barrier is out of balance (issue 16: 617 kN kept against an equilibrium of 414 kN).
        if at_rest(t2, y0) <= 0:
            rested = [t2]
        elif t2 < t_max:
            sol2 = solve_ivp(lambda t, y: rhs(t, y, False), (t2, t_max), y0,
                             events=[capacity, at_rest], **opts)
            if not sol2.success:
                raise RuntimeError(f"solve_ivp failed: {sol2.message}")
            parts.append(sol2)
            cap_times += list(sol2.t_events[0])
            rested = list(sol2.t_events[1])
    t_all = np.concatenate([q.t for q in parts])
    y_all = np.concatenate([q.y for q in parts], axis=1)
    forces = curve(y_all[0], y_all[3])
    k = int(np.argmax(y_all[0]))
    cap_t = float(cap_times[0]) if cap_times else np.nan
    if rested:
        status, message = "at rest", f"the deposit came to rest at t = {rested[0]:.3f} s"
    elif halted:
        status, message = "capacity exceeded", f"capacity exceeded at t = {cap_t:.3f} s"
    else:
        status, message = "t_max reached", f"still moving at t_max = {t_max:g} s: increase t_max"
    history = {"time_s": t_all, "deflection_m": y_all[0], "velocity_m_s": y_all[1],
               "deposit_volume_m3": y_all[2], "barrier_force_kN": forces / 1e3,
               "barrier_energy_kJ": y_all[4] / 1e3}
    return _result(y_all[:, -1], float(t_all[-1]), curve, barrier_mass, x["density"], barrier_height,
                   float(forces.max()), float(y_all[0].max()), float(y_all[4][k]), cap_t, status, message,
                   history, static)


def interaction_fixed_step(inputs, curve: BarrierCurve, *, barrier_mass, damping, dt: float, t_max: float,
                           form: str = "lo2000", v_reg: float = 0.01, v_rest: float = 1e-3,
                           until: str = "rest", hydrograph=None, velocity_scale=1.0, depth_scale=1.0,
                           barrier_height=None, verify: bool = True) -> InteractionResult:
    """Classical Runge-Kutta on a fixed step, vectorised over samples (Monte Carlo).

    A sample is frozen once all its debris has arrived (or the hydrograph has ended) and its
    deposit is at rest (``until="rest"``) or its deflection has passed its peak, v <= 0
    (``until="peak"``: after inflow no energy enters, so the first peak is the largest; the
    peak outputs are final, the residual height is not). Memory holds O(samples), not the time
    history.

    With ``verify`` (default), a sample whose barrier work exceeds the kinetic energy that
    arrived plus the work of gravity -- which the stable solution does only at extreme inflow,
    e.g. U0 -> 0 with the discharge held, where the flow width Q0/(U0 h0) and the impact
    force's stiffness grow without limit and the fixed step goes unstable (1,000 times the
    true barrier work at U0 = 1 mm/s) -- is integrated again with :func:`interaction_ivp`, and
    the message says how many were.
    """
    if until not in ("rest", "peak"):
        raise ValueError(f"until must be 'rest' or 'peak', {until!r} was given")
    _check(barrier_mass, damping, t_max)
    if not (math.isfinite(dt) and dt > 0):
        raise BarrierCurveError("model.time_step", "must be > 0 s", dt)
    x = {k: np.asarray(v, dtype=float) for k, v in inputs.items() if v is not None}
    if barrier_height is not None:
        x["barrier_height"] = np.asarray(barrier_height, dtype=float)
    n = np.broadcast(*x.values(), np.asarray(velocity_scale), np.asarray(depth_scale)).size
    x = {k: np.broadcast_to(v, (n,)).astype(float) for k, v in x.items()}
    mb = np.broadcast_to(np.asarray(barrier_mass, dtype=float), (n,))
    c = np.broadcast_to(np.asarray(damping, dtype=float), (n,))
    period = float(np.min(first_contact_period(curve, mb)))
    _check_time_step(dt, period)
    inflow = _Inflow(x, n, hydrograph, velocity_scale, depth_scale)
    static = _static_terms(x)
    rhs = _rhs_factory(x, curve, mb, c, form, v_reg, inflow, static)
    dv_dt = np.zeros(n)
    y = np.zeros((_N_STATE, n))
    peak_f = np.zeros(n)
    peak_d = np.zeros(n)
    wb_peak = np.zeros(n)
    cap_t = np.full(n, np.nan)
    done = np.broadcast_to(inflow.idle(), (n,)).copy()     # nothing arrives: at rest from t = 0
    t_end = np.where(done, 0.0, np.nan)
    steps = int(np.ceil(t_max / dt - 1e-9)) if not done.all() else 0
    volume = x["volume"]
    t = 0.0
    for _ in range(steps):
        k1 = rhs(t, y)
        k2 = rhs(t + 0.5 * dt, y + 0.5 * dt * k1)
        k3 = rhs(t + 0.5 * dt, y + 0.5 * dt * k2)
        k4 = rhs(t + dt, y + dt * k3)
        new = y + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        new = np.where(done[None, :], y, new)
        t += dt
        f_b = curve(new[0], new[3])
        better = new[0] > peak_d
        wb_peak = np.where(better, new[4], wb_peak)
        peak_d = np.maximum(peak_d, new[0])
        peak_f = np.maximum(peak_f, f_b)
        crossed = np.isnan(cap_t) & (new[0] >= curve.capacity)
        cap_t = np.where(crossed, t, cap_t)
        arrived = (new[2] >= volume * (1 - 1e-9)) | (t >= inflow.duration)
        dv_dt = (new[1] - y[1]) / dt
        # (with friction high enough the stuck deposit chatters at micro-m/s around v = 0: the
        # band's stiffness 2 mu g / v_reg exceeds RK4's stability bound 2.78/dt, bounded by the
        # clip; so "past the peak" also counts a deposit that creeps slower than v_rest)
        stop = np.abs(new[1]) < v_rest
        if until == "peak":
            stop |= new[1] <= 0
        else:   # slow and staying slow (a turning point or the end of the inflow is not rest)
            stop &= np.abs(dv_dt) * REST_TIME < v_rest
        rest = ~done & arrived & stop
        t_end = np.where(rest, t, t_end)
        done |= rest
        y = new
        if done.all():
            break
    word = "came to rest" if until == "rest" else "passed their peak deflection"
    status = "at rest" if done.all() else "t_max reached"
    message = (f"all {n} samples {word}" if done.all() else
               f"{int((~done).sum())} of {n} samples still moving at t_max = {t_max:g} s: increase t_max")
    t_end = np.where(np.isnan(t_end), t, t_end)
    res = _result(y, t_end, curve, mb, x["density"], barrier_height, peak_f, peak_d, wb_peak, cap_t,
                  status, message, {"done": done}, static)
    if verify:
        supplied = res.kinetic_in + np.maximum(res.gravity_work, 0.0) + np.maximum(res.static_work, 0.0)
        suspect = np.flatnonzero(res.barrier_energy > supplied)
        if suspect.size:
            res = _redo_with_ivp(res, suspect, x, curve, mb, c, form, v_reg, v_rest, t_max, hydrograph,
                                 velocity_scale, depth_scale, barrier_height, n)
    return res


def _redo_with_ivp(res, idx, x, curve, mb, c, form, v_reg, v_rest, t_max, hydrograph, velocity_scale,
                   depth_scale, barrier_height, n):
    """The fixed-step result with samples ``idx`` replaced by their solve_ivp solutions."""
    fields = {f: np.array(getattr(res, f), copy=True) for f in res.__dataclass_fields__
              if isinstance(getattr(res, f), np.ndarray) and np.shape(getattr(res, f)) == (n,)}
    ku = np.broadcast_to(np.asarray(velocity_scale, dtype=float), (n,))
    kh = np.broadcast_to(np.asarray(depth_scale, dtype=float), (n,))
    hb = None if barrier_height is None else np.broadcast_to(np.asarray(barrier_height, dtype=float), (n,))
    done = np.array(res.history["done"], copy=True)
    for i in idx:
        r = interaction_ivp({k: float(v[i]) for k, v in x.items()}, curve, barrier_mass=float(mb[i]),
                            damping=float(c[i]), form=form, t_max=t_max, v_reg=v_reg, v_rest=v_rest,
                            hydrograph=hydrograph, velocity_scale=float(ku[i]), depth_scale=float(kh[i]),
                            barrier_height=None if hb is None else float(hb[i]))
        for f, arr in fields.items():
            arr[i] = getattr(r, f)
        done[i] = r.status != "t_max reached"     # finished or not by the solution that replaced it
    message = res.message + (f"; {idx.size} sample(s) whose fixed-step barrier work exceeded the energy "
                             "that arrived were integrated again with solve_ivp")
    return dataclasses.replace(res, **fields, message=message, history=dict(res.history, done=done))
