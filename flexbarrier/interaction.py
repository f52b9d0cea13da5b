r"""Dynamic debris-barrier interaction, Section 7 of GEO Report No. 309 (eqs. 7.1-7.6).

The barrier and the deposit behind it move together downstream with deflection Delta and
velocity v; debris arriving at U0 meets the deposit face at the relative velocity
U_rel = U0 - v and joins it. With M = m_b + m_d the moving mass,

    M dv/dt = F_a - F_D - F_B(Delta) - C v + m_d g sin(theta)        (7.5, 7.6)
    dm_d/dt = rho h0 w U_rel  while debris remains                    (continuity, 6.5)

where F_a is the impact force of a pile-up form at the relative velocity (Lo 2000:
gamma rho h0 w U_rel^2, eq. 6.3a; Hübl et al. 2009: 5 rho g^0.6 w h0^1.6 U_rel^0.8, eq. 6.3b),
F_D = min(mu cos(theta) m_d g, F_a + m_d g sin(theta)) s(v) is the basal resistance of the
deposit, mobilised against the push of the arriving debris up to its Coulomb limit as in the
report's balance (6.1, 6.6) -- never more than the push, so it never pushes the barrier
upstream -- and released as the deposit moves upstream, s(v) = clip(1 + v/v_reg, 0, 1) with
v_reg = 0.01 m/s (a regularised Coulomb law), F_B = f(Delta) is the barrier's force-deflection characteristic (7.1) and
C v the viscous damping of the barrier and deposit (7.4). Gravity along the channel (theta the
path angle) drives the deposit downstream.

With gamma = 1 (Lo) the impact force is exactly the momentum flux of the arriving debris,
and the energy balance closes term by term:

    kinetic energy in = work on the barrier + damping + basal friction
                        + loss when arriving debris is brought to the barrier's speed
                        + kinetic energy left - work of gravity,

which the integrators track and :class:`InteractionResult` reports (``energy_residual``).

Two integrators: :func:`interaction_ivp` (``scipy.integrate.solve_ivp`` with events for
"capacity exceeded" and "debris at rest") for one sample, and :func:`interaction_fixed_step`
(classical Runge-Kutta on a fixed step, vectorised over samples) for Monte Carlo.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

from ._common import G, tan_deg
from .scene import SceneError

__all__ = ["BarrierCurve", "InteractionResult", "interaction_ivp", "interaction_fixed_step"]


class BarrierCurveError(SceneError):
    """A bad force-deflection curve: one line."""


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
    """

    deflection: np.ndarray
    force: np.ndarray
    capacity: float | None = None
    name: str = "barrier"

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
        cap = float(d[-1]) if self.capacity is None else float(self.capacity)
        if not cap > 0:
            raise BarrierCurveError("barrier.curve.capacity", "must be > 0 m", cap)
        object.__setattr__(self, "deflection", d)
        object.__setattr__(self, "force", f)
        object.__setattr__(self, "capacity", cap)

    @classmethod
    def from_rating(cls, kind: str, energy_rating_kJ: float, max_deflection: float, *,
                    elastic_fraction: float = 0.1, lockup_factor: float = 20.0) -> "BarrierCurve":
        """A parametric family whose area up to ``max_deflection`` is the energy rating.

        ``"elastic"``: F = k Delta. ``"brake"``: elastic up to ``elastic_fraction`` of the
        maximum deflection, then a plateau (brake elements) to the maximum deflection, then
        lock-up with ``lockup_factor`` times the elastic stiffness. ``"lockup"``: the same
        curve; kept as a separate name for barriers whose lock-up branch matters.
        """
        e = float(energy_rating_kJ) * 1e3
        dm = float(max_deflection)
        if not (e > 0 and dm > 0):
            raise BarrierCurveError("barrier", "energy rating and maximum deflection must be > 0",
                                    (energy_rating_kJ, max_deflection))
        if kind == "elastic":
            k = 2 * e / dm**2
            return cls([0.0, dm], [0.0, k * dm], capacity=dm, name=f"elastic {energy_rating_kJ:g} kJ")
        if kind in ("brake", "lockup"):
            de = elastic_fraction * dm
            fp = e / (dm - de / 2)                        # area: fp de/2 + fp (dm - de) = e
            k = fp / de
            return cls([0.0, de, dm, dm * 1.05], [0.0, fp, fp, fp + lockup_factor * k * 0.05 * dm],
                       capacity=dm, name=f"{kind} {energy_rating_kJ:g} kJ")
        raise BarrierCurveError("barrier.kind", "must be 'elastic', 'brake' or 'lockup'", kind)

    def __call__(self, delta):
        d, f = self.deflection, self.force
        delta = np.asarray(delta, dtype=float)
        slope_end = (f[-1] - f[-2]) / (d[-1] - d[-2])
        inside = np.interp(delta, d, f)
        beyond = f[-1] + slope_end * (delta - d[-1])
        out = np.where(delta > d[-1], beyond, inside)
        # an upstream (negative) deflection: the net goes slack, no reaction
        return np.where(delta < 0, 0.0, out)

    def energy(self, delta):
        """Area under the curve from 0 to delta [J]."""
        x = np.linspace(0.0, float(delta), 2001)
        y = self(x)
        return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(x)))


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
    energy_residual: np.ndarray       # the balance, relative to kinetic_in (0 at gamma = 1)
    capacity_exceeded: np.ndarray     # bool
    time_capacity: np.ndarray         # first time Delta >= capacity [s] (nan if never)
    duration: np.ndarray              # end of the integration [s]
    status: str
    message: str
    history: dict = field(default_factory=dict)


def _forces(inputs):
    """Per-sample constants of the model."""
    rho, h, w = inputs["density"], inputs["depth"], inputs["width"]
    theta = np.deg2rad(inputs.get("path_angle", 0.0))
    mu = tan_deg(inputs["basal_friction_angle"])
    return rho, h, w, mu * np.cos(theta), np.sin(theta)


def _rhs_factory(inputs, curve, barrier_mass, damping, form, v_reg):
    rho, h, w, mu_c, s_t = _forces(inputs)
    u0 = np.asarray(inputs["velocity"], dtype=float)
    volume = np.asarray(inputs["volume"], dtype=float)
    gamma = np.asarray(inputs.get("pressure_coefficient", 1.0), dtype=float)

    def impact(u_rel):
        if form == "lo2000":
            return gamma * rho * h * w * u_rel * u_rel                                  # eq. 6.3a
        return 5.0 * rho * G**0.6 * w * h**1.6 * np.power(u_rel, 0.8)                   # eq. 6.3b

    def rhs(y, inflow=None):
        delta, v, va = y[0], y[1], y[2]
        arriving = (va < volume) if inflow is None else inflow
        u_rel = np.maximum(u0 - v, 0.0)
        qdot = np.where(arriving, h * w * u_rel, 0.0)                # volume rate joining the deposit
        f_a = np.where(arriving, impact(u_rel), 0.0)
        md = rho * np.minimum(va, volume)
        f_b = curve(delta)
        f_c = damping * v
        f_g = md * G * s_t
        # Basal resistance mobilised against the push of the arriving debris and gravity, up to
        # mu cos(theta) m_d g (the report's F_D, 6.2/6.6), never more than that push (so it never
        # pushes the barrier upstream), and released smoothly when the deposit moves upstream
        # (so it does no negative work beyond the regularisation band v_reg).
        push = f_a + f_g
        f_d = np.minimum(mu_c * md * G, np.maximum(push, 0.0)) * np.clip(1.0 + v / v_reg, 0.0, 1.0)
        mass = barrier_mass + md
        dv = (f_a - f_d - f_b - f_c + f_g) / mass
        mdot = rho * qdot
        return np.stack([
            v, dv, qdot,
            f_b * v,                                  # work on the barrier
            f_c * v,                                  # damping
            f_d * v,                                  # basal friction
            f_g * v,                                  # gravity
            0.5 * mdot * u_rel * u_rel,               # merge loss
            0.5 * mdot * u0 * u0,                     # kinetic energy arriving
        ]), f_b
    return rhs, barrier_mass


def _result(y, t_end, curve, barrier_mass, rho, peak_f, peak_d, wb_at_peak, cap_time, status, message, history):
    md = rho * y[2]
    ke = 0.5 * (barrier_mass + md) * y[1] ** 2
    wb, wc, wf, wg, loss, kin = y[3], y[4], y[5], y[6], y[7], y[8]
    with np.errstate(divide="ignore", invalid="ignore"):
        resid = (kin - (wb + wc + wf - wg + loss + ke)) / np.where(kin > 0, kin, 1.0)
    exceeded = (np.asarray(peak_d) >= curve.capacity * (1 - 1e-9)) | ~np.isnan(np.asarray(cap_time, dtype=float))
    return InteractionResult(peak_f, peak_d, wb_at_peak, wc, wf, loss, wg, kin, ke, resid,
                             exceeded if np.ndim(exceeded) else bool(exceeded), cap_time, t_end, status,
                             message, history)


def interaction_ivp(inputs, curve: BarrierCurve, *, barrier_mass: float, damping: float,
                    form: str = "lo2000", t_max: float = 120.0, rtol: float = 1e-8, atol=None,
                    method: str = "LSODA", v_reg: float = 0.01, v_rest: float = 1e-3,
                    stop_at_capacity: bool = False, max_step: float = np.inf) -> InteractionResult:
    """One sample with ``solve_ivp``: events for capacity exceeded and debris at rest.

    ``inputs`` holds scalars: volume, density, velocity, depth, width, basal_friction_angle,
    path_angle, pressure_coefficient. The integration ends when all debris has arrived and the
    deposit has come to rest (v falls through 0), or at ``t_max`` (status says which).
    """
    x = {k: float(v) for k, v in inputs.items()}
    rhs, mb = _rhs_factory(x, curve, barrier_mass, damping, form, v_reg)
    volume = x["volume"]

    def capacity(t, y):
        return y[0] - curve.capacity
    capacity.terminal = bool(stop_at_capacity)
    capacity.direction = 1

    def spent(t, y):
        return y[2] - volume
    spent.terminal = True
    spent.direction = 1

    def at_rest(t, y):
        return abs(y[1]) - v_rest
    at_rest.terminal = True
    at_rest.direction = -1

    if atol is None:   # metres, m/s, m^3, then joules
        atol = np.array([1e-9, 1e-9, 1e-9] + [1e-3] * 6)
    opts = dict(method=method, rtol=rtol, atol=atol, max_step=max_step)
    # Phase 1, debris arriving, until it is spent; phase 2 without inflow, until at rest.
    # Splitting at the switch keeps the integrator off the discontinuity of the inflow.
    sol1 = solve_ivp(lambda t, y: rhs(y, True)[0], (0.0, t_max), np.zeros(9), events=[capacity, spent], **opts)
    if not sol1.success:
        raise RuntimeError(f"solve_ivp failed: {sol1.message}")
    parts, cap_times, rested = [sol1], list(sol1.t_events[0]), []
    halted = capacity.terminal and len(sol1.t_events[0]) > 0
    if len(sol1.t_events[1]) and not halted:
        y0 = sol1.y[:, -1].copy()
        y0[2] = volume
        if abs(y0[1]) <= v_rest:
            rested = [float(sol1.t[-1])]
        else:
            sol2 = solve_ivp(lambda t, y: rhs(y, False)[0], (sol1.t[-1], t_max), y0,
                             events=[capacity, at_rest], **opts)
            if not sol2.success:
                raise RuntimeError(f"solve_ivp failed: {sol2.message}")
            parts.append(sol2)
            cap_times += list(sol2.t_events[0])
            rested = list(sol2.t_events[1])
    t_all = np.concatenate([q.t for q in parts])
    y_all = np.concatenate([q.y for q in parts], axis=1)
    forces = curve(y_all[0])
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
               "barrier_energy_kJ": y_all[3] / 1e3}
    return _result(y_all[:, -1], float(t_all[-1]), curve, mb, x["density"], float(forces.max()),
                   float(y_all[0].max()), float(y_all[3][k]), cap_t, status, message, history)


def interaction_fixed_step(inputs, curve: BarrierCurve, *, barrier_mass, damping, dt: float, t_max: float,
                           form: str = "lo2000", v_reg: float = 0.01, v_rest: float = 1e-3) -> InteractionResult:
    """Classical Runge-Kutta on a fixed step, vectorised over samples (Monte Carlo).

    Samples whose deposit has come to rest after all debris arrived are frozen; memory holds
    O(samples), not the time history.
    """
    x = {k: np.asarray(v, dtype=float) for k, v in inputs.items()}
    n = np.broadcast(*x.values()).size
    x = {k: np.broadcast_to(v, (n,)).astype(float) for k, v in x.items()}
    mb = np.broadcast_to(np.asarray(barrier_mass, dtype=float), (n,))
    c = np.broadcast_to(np.asarray(damping, dtype=float), (n,))
    rhs, _ = _rhs_factory(x, curve, mb, c, form, v_reg)
    y = np.zeros((9, n))
    peak_f = np.zeros(n)
    peak_d = np.zeros(n)
    wb_peak = np.zeros(n)
    cap_t = np.full(n, np.nan)
    t_end = np.full(n, np.nan)
    done = np.zeros(n, bool)
    steps = int(np.ceil(t_max / dt - 1e-9))
    t = 0.0
    for _ in range(steps):
        k1, _f = rhs(y)
        k2, _ = rhs(y + 0.5 * dt * k1)
        k3, _ = rhs(y + 0.5 * dt * k2)
        k4, _ = rhs(y + dt * k3)
        new = y + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        new = np.where(done[None, :], y, new)
        t += dt
        f_b = curve(new[0])
        better = new[0] > peak_d
        wb_peak = np.where(better, new[3], wb_peak)
        peak_d = np.maximum(peak_d, new[0])
        peak_f = np.maximum(peak_f, f_b)
        crossed = np.isnan(cap_t) & (new[0] >= curve.capacity)
        cap_t = np.where(crossed, t, cap_t)
        rest = ~done & (new[2] >= x["volume"] * (1 - 1e-9)) & (np.abs(new[1]) < v_rest)
        t_end = np.where(rest, t, t_end)
        done |= rest
        y = new
        if done.all():
            break
    status = "at rest" if done.all() else "t_max reached"
    message = (f"all {n} samples came to rest" if done.all() else
               f"{int((~done).sum())} of {n} samples still moving at t_max = {t_max:g} s: increase t_max")
    t_end = np.where(np.isnan(t_end), t, t_end)
    return _result(y, t_end, curve, mb, x["density"], peak_f, peak_d, wb_peak, cap_t, status, message, {})
