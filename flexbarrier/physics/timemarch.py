r"""Time-marching solution of the pile-up and run-up rate equations (Appendix B).

Appendix B of GEO Report No. 309 marches the rate equations of Section 6 in time steps and
notes that the scheme "can be easily adapted to incorporate output from debris mobility
models such that variations in approaching velocity (U0) and the flow depth (h0) and width
(w) can be accommodated". :func:`march` is that adaptation: it marches one mechanism over an
explicit grid ``t_k = k dt`` up to ``t_max``, with constant inflow from the inputs or a
time-varying inflow from a :class:`Hydrograph`. A run that keeps the table columns (one scene,
Tables B1/B2) is stepped by numpy, vectorised over samples and looping over time; a Monte Carlo
run (no columns) by the same arithmetic compiled, one sample per loop iteration, parallel over
samples, each sample stopping once it can take no more energy (``_march_kernel``).

Generalised rate equations (constant inflow gives back Section 6 exactly)
-------------------------------------------------------------------------
Let U(t), h(t), Q(t) be the inflow at the barrier, V_a(t) = \int_0^t Q the arrived volume and
A(t) = \int_0^t U h the arrived volume per unit width. Inflow stops at t_stop, the earliest of
the time the debris is spent (V_a = V, with V the smaller of the scene volume and the
hydrograph's \int Q dt), the end of the hydrograph and, for run-up, the time the deposit
reaches the barrier height (eq. 6.22).

Pile-up (B.1-B.4, from 6.5-6.10). The deposit holds what has arrived, V_D(t) = V_a(t)
(6.5 with Q0 t replaced by its integral; volume is conserved), so F_D = (mu cos theta -
sin theta) rho g V_a(t) (6.6). The impact force is F_A = gamma rho Q U (6.4a; Hübl: gamma =
5 Fr^-1.2 evaluated with U(t), h(t)), and the virtual displacement rate is Delta = U/(2 gamma)
(6.8). The rate of energy taken by the barrier is

    r(t) = (F_A - F_D) Delta = rho Q U^2 / 2 - (mu cos theta - sin theta) rho g V_a U / (2 gamma),

which is eq. 6.10 at constant inflow. The barrier takes energy while r > 0; when the
deposit holds (r <= 0) it takes none, and a later surge that makes r > 0 again adds to it.

Run-up (B.5-B.7, from 6.15-6.16). The wedge holds the arrived volume per unit width:
h_t = sqrt(2 tan(theta + alpha) A(t)) (6.18/B.5 with U0 h0 t replaced by A(t)). Where a
hydrograph holds the discharge (its flow width Q/(U h) changes from row to row) and the barrier's
width w_b is given, the wedge fills the channel at the barrier: A(t) = V_a(t) / w_b (issue 16;
without w_b it stays int U h dt, as wide as the flow at each instant). The velocity
of the debris reaching the barrier follows from 6.16,

    U_t^2 = U(t)^2 - 2 g h_t (sin theta + mu cos theta) / sin(theta + alpha),

(B.6 as printed holds only for alpha = 0: docs/errata.md, E11), and the rate is
r(t) = rho Q U_t^2 / 2 where U_t^2 > 0 (B.7), 0 where the debris stops on the ramp.

Schemes
-------
``"report"``
    Reproduces Tables B1 and B2. Pile-up: the trapezoid sum of the unclipped rate, which for
    constant inflow is the integrated energy B.4 at the grid points (the rate is linear), so
    the running energy falls after T_s as in Table B1; the design energy is its largest
    value. Run-up: the left-endpoint sum of B.7 (first order), with the deposit height
    column held at the height where U_t = 0 once the impact has ended, as in Table B2.
``"trapezoid"``
    Trapezoid rule on the rate clipped at zero, the end of impact located by linear
    interpolation of the rate inside its step. Exact for pile-up at constant inflow (its
    rate is linear); order 1.5 for run-up, whose rate behaves like sqrt(t) near t = 0.
``"product"`` (default)
    As ``"trapezoid"`` for pile-up. For run-up the rate is written
    a(t) - psi(t) sqrt(t) with a = rho Q U^2/2 and psi smooth; a and psi are interpolated
    linearly in each step and the sqrt(t) factor is integrated exactly (product
    integration), with the end of impact found by Newton's method on the same model: exact
    at constant inflow, second order for smooth hydrographs.

Results
-------
:func:`march` returns a frozen :class:`MarchResult` with the time grid, the table columns
(Tables B1/B2 under readable names) when asked, the design energy (the largest running
energy), the impact duration (the time at which it was reached), the run-up height at that
time, and a status per sample: ``"complete"``, or ``"t_max reached"`` where the impact was
still under way at ``t_max`` (never silent).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from reliability.results import Result, frame

from ._common import G, compiled, first_call_notice, in_calls, numba_threads
from .hydrograph import Hydrograph
from .mechanisms import MARCH_MECHANISMS, SCHEMES, flow_discharge
from .pileup import hubl2009_coefficient, net_resistance_factor
from .runup import runup_loss_factor

__all__ = ["march", "MarchResult", "SCHEMES", "MARCH_MECHANISMS"]


COMPLETE, T_MAX = "complete", "t_max reached"
#: samples per call of the compiled march (``_common.in_calls``): about 0.1-0.3 s of work at the
#: ladder's 38 us a sample, so that Ctrl-C is seen between calls
CALL_SAMPLES = 4096


@dataclass(frozen=True, eq=False)
class MarchResult(Result):
    """Outcome of :func:`march`.

    Attributes
    ----------
    mechanism, scheme : str
    dt, t_max : float
        Time step and end of the grid [s].
    time : ndarray, shape (n_steps + 1,)
        The grid t_k = k dt [s].
    columns : dict of str to ndarray
        Table columns, each of shape (n_steps + 1,) for one sample or (n_samples,
        n_steps + 1); empty unless the series were asked for. Energies in kJ, forces in kN.
    design_energy : float or ndarray
        Largest running energy [J].
    duration : float or ndarray
        Time at which the design energy was reached: the end of impact [s].
    runup_height : float or ndarray or None
        Run-up: deposit height at the end of impact (6.18 generalised) [m].
    after_impact : ndarray of bool or None
        Rows after the end of impact (flagged; they do not change the design energy);
        None when the series were not kept.
    status : str or ndarray of str
        "complete", or "t_max reached" where the impact had not ended at t_max.
    message : str
        One line summarising the status.
    warnings : tuple of str
        E.g. the scene volume and the hydrograph volume differ by more than 1 %.
    """

    mechanism: str
    scheme: str
    dt: float
    t_max: float
    time: np.ndarray
    columns: dict
    design_energy: np.ndarray
    duration: np.ndarray
    runup_height: np.ndarray | None
    after_impact: np.ndarray
    status: np.ndarray
    message: str
    warnings: tuple = field(default=())

    SUCCESS = (COMPLETE,)
    OMIT = ("columns", "after_impact")

    def to_frame(self):
        """With the series: the table, one row per time step (time [s] and every column). Without:
        one row per sample (:meth:`reliability.results.Result.to_frame`)."""
        if not self.columns or np.ndim(next(iter(self.columns.values()))) != 1:
            return super().to_frame()
        extra = {} if self.after_impact is None else {"after_impact": self.after_impact}
        return frame({"time_s": self.time, **self.columns, **extra})


# ---------------------------------------------------------------------- inflow providers
class _Inflow:
    """Inflow per sample as a base history times per-sample factors.

    Every inflow here is separable: U(t) = k_U u_b(t), h(t) = k_h h_b(t), Q(t) = k_Q q_b(t),
    so V_a(t) = k_Q v_b(t) and A(t) = k_U k_h a_b(t). Constant inflow is the base history
    u_b = h_b = q_b = 1 (v_b = a_b = t) with the factors U0, h0, Q0; a hydrograph is its rows
    with the factors of a probabilistic study (its sampled velocity and depth over the
    nominal ones; Q scales with both where the width is held). Because the base history is
    shared by all samples it is evaluated once per grid time, and each step costs a few
    operations per sample.
    """

    def __init__(self, ku, kh, kq, hydrograph: Hydrograph | None = None, wedge_width=None):
        self.ku, self.kh, self.kq = ku, kh, kq
        self.kuh = ku * kh
        # The wedge's volume per unit width A(t): int U h dt (per unit *flow* width), or, where the
        # hydrograph holds the discharge and the barrier's width w_b is given, V_a(t) / w_b -- the
        # debris fills the channel at the barrier, not the width of the flow at each instant
        # (issue 16). A = k_A base[A_INDEX]: a_b scaled by k_U k_h, or v_b scaled by k_Q / w_b.
        if wedge_width is None:
            self.ka, self.a_index = self.kuh, 4
        else:
            self.ka, self.a_index = kq / np.asarray(wedge_width, dtype=float), 3
        self.hyd = hydrograph
        self.constant = hydrograph is None
        self.duration = np.inf if hydrograph is None else hydrograph.duration
        self._grid = {}

    def prepare(self, grid):
        if self.hyd is not None:
            u, h, q = self.hyd.at(grid)
            vq, va = self.hyd.cumulative(grid)
            self._grid = {float(t): (u[k], h[k], q[k], vq[k], va[k]) for k, t in enumerate(grid)}

    def base(self, t):
        """(u_b, h_b, q_b, v_b, a_b) at time(s) t, after the last row zero (cumulative held)."""
        if self.hyd is None:
            one = np.ones_like(t) if np.ndim(t) else 1.0
            return one, one, one, t, t
        if np.ndim(t) == 0 and float(t) in self._grid:
            return self._grid[float(t)]
        u, h, q = self.hyd.at(t)
        return (u, h, q) + tuple(self.hyd.cumulative(t))

    def time_of(self, which, target):
        """Earliest time at which V_a (which = 0) or A (which = 1) reaches target."""
        scale = self.kq if which == 0 else self.ka
        if self.hyd is None:
            with np.errstate(divide="ignore", invalid="ignore"):
                return np.where(target <= 0, 0.0, target / scale)
        return self.hyd.time_of(0 if which == 0 or self.a_index == 3 else 1, target, scale=scale)

    def cumulative(self, t, t_stop):
        """V_a and A at min(t, t_stop): nothing arrives after the inflow stops."""
        b = self.base(t) if np.all(t_stop >= t) else self.base(np.minimum(t, t_stop))
        return self.kq * b[3], self.ka * b[self.a_index]

    def rates(self, t):
        u, h, q, _, _ = self.base(t)
        return self.ku * u, self.kh * h, self.kq * q


# ---------------------------------------------------------------------- integration helpers
def _positive_linear(a, b, length):
    """Integral over a step of the positive part of the line from a to b, and where it ends.

    Returns (area, end) with ``end`` the fraction of the step at which the positive part
    ends (1 if it lasts to the end of the step; 0 if there is none). Only the samples whose
    sign changes inside the step need more than a trapezoid (np.where with scalar branches
    costs ten arithmetic operations here, so the common case avoids it).
    """
    ap, bp = np.maximum(a, 0.0), np.maximum(b, 0.0)
    area = 0.5 * (ap + bp)                     # exact where a and b have the same sign
    end = (b > 0).astype(float)
    cross = (a > 0) != (b > 0)
    if np.any(cross):
        i = np.flatnonzero(cross)
        ai, bi = a[i], b[i]
        area[i] = (bp[i] ** 2 - ap[i] ** 2) / (2.0 * (bi - ai))
        end[i] = np.where(ai > 0, ai / (ai - bi), 1.0)
    return area * length, end


def _sqrt_moments(t0, t1):
    """Exact integrals of sqrt(t) and t sqrt(t) over [t0, t1]."""
    s0, s1 = np.sqrt(t0), np.sqrt(t1)
    return (2.0 / 3.0) * (t1 * s1 - t0 * s0), 0.4 * (t1 * t1 * s1 - t0 * t0 * s0)


def _product_step(a0, p0, a1, p1, t0, t1):
    """Integral of max(0, a(t) - psi(t) sqrt(t)) with a, psi linear on [t0, t1].

    ``t0`` is a scalar, ``t1`` a scalar or one end per sample. Returns (area, t_end) with
    t_end the end of the positive part (t0 if there is none). Where the sign changes inside
    the step the crossing is found by Newton's method on the same model, for those samples
    only; the others need the exact moments of sqrt(t), which are scalars when t1 is.
    """
    length = t1 - t0
    with np.errstate(all="ignore"):
        inv = np.where(length > 0, 1.0 / length, 0.0)
        dp = (p1 - p0) * inv
    fa = a0 - p0 * np.sqrt(t0)
    fb = a1 - p1 * np.sqrt(t1)
    m1, m2 = _sqrt_moments(t0, t1)
    # whole step positive: trapezoid of a (linear, exact) minus the exact psi sqrt(t) part,
    # psi = p0 + dp (t - t0): its integral is p0 m1 + dp (m2 - t0 m1). Masks by arithmetic
    # (np.where with scalar branches costs ten operations here).
    ga, gb = fa > 0, fb > 0
    area = (0.5 * (a0 + a1) * length - (p0 * m1 + dp * (m2 - t0 * m1))) * (ga & gb)
    end = t0 + (t1 - t0) * (area > 0)
    cross = ga ^ gb
    if np.any(cross):
        i = np.flatnonzero(cross)
        tb = np.broadcast_to(t1, cross.shape)[i]
        a_i, p_i, fa_i, fb_i = a0[i], p0[i], fa[i], fb[i]
        da_i = (np.broadcast_to(a1, cross.shape)[i] - a_i) / (tb - t0)
        dp_i = np.broadcast_to(dp, cross.shape)[i]
        f = lambda t: a_i + da_i * (t - t0) - (p_i + dp_i * (t - t0)) * np.sqrt(t)  # noqa: E731
        tc = t0 + (tb - t0) * fa_i / (fa_i - fb_i)
        with np.errstate(all="ignore"):
            for _ in range(12):
                st = np.sqrt(tc)
                df = da_i - dp_i * st - (p_i + dp_i * (tc - t0)) / (2.0 * st)
                tc = np.clip(tc - np.where(np.isfinite(df) & (df != 0), f(tc) / df, 0.0), t0, tb)
        down = fa_i > 0                    # positive, then negative: the part ends at tc
        lo, hi = np.where(down, t0, tc), np.where(down, tc, tb)
        c1, c2 = _sqrt_moments(lo, hi)
        int_a = (a_i - da_i * t0) * (hi - lo) + 0.5 * da_i * (hi * hi - lo * lo)
        sub = np.maximum(int_a - ((p_i - dp_i * t0) * c1 + dp_i * c2), 0.0)
        area[i] = sub
        end[i] = np.where(sub > 0, hi, t0)
    return np.maximum(area, 0.0), end


# ---------------------------------------------------------------------- the solver
def march(inputs: Mapping[str, np.ndarray], mechanism: str, *, dt: float, t_max: float,
          hydrograph: Hydrograph | None = None, scheme: str = "product", series: bool | None = None,
          velocity_scale=1.0, depth_scale=1.0) -> MarchResult:
    """March one mechanism's rate equation in time.

    Parameters
    ----------
    inputs : mapping of str to array_like
        Canonical inputs as for :func:`flexbarrier.evaluate` (scalars or one value per
        sample). With a hydrograph the inflow comes from it and ``velocity``, ``depth``,
        ``discharge``/``width`` of the inputs are not used.
    mechanism : {"pile-up-lo2000", "pile-up-hubl2009", "run-up"}
    dt, t_max : float
        Time step and end of the grid [s] (keywords; the grid is k dt up to t_max).
    hydrograph : Hydrograph, optional
        Time-varying inflow; after its last row there is none.
    scheme : {"product", "trapezoid", "report"}
        See the module notes.
    series : bool, optional
        Keep the table columns. Default: only for a single sample, so that Monte Carlo
        runs hold O(n_samples) memory, not O(n_samples x n_steps).
    velocity_scale, depth_scale : array_like, default 1
        Per-sample factors on the hydrograph's velocity and depth (a probabilistic study's
        sampled value over the nominal one); the discharge scales with them where the
        hydrograph holds the width.

    Returns
    -------
    MarchResult

    Examples
    --------
    Table B1 of GEO Report No. 309 (pile-up, dt = 0.2 s): design energy 2321.81 kJ at 4.8 s.

    >>> a2 = dict(volume=300, density=1800, velocity=9, depth=0.5, discharge=13.5,
    ...           basal_friction_angle=11, path_angle=0)
    >>> r = march(a2, "pile-up-lo2000", dt=0.2, t_max=7, scheme="report")
    >>> round(r.design_energy / 1e3, 2), round(r.duration, 1), r.status
    (2321.81, 4.8, 'complete')
    """
    if mechanism not in MARCH_MECHANISMS:
        raise ValueError(f"mechanism must be one of {', '.join(MARCH_MECHANISMS)}, {mechanism!r} was given")
    if scheme not in SCHEMES:
        raise ValueError(f"scheme must be one of {', '.join(SCHEMES)}, {scheme!r} was given")
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be > 0, {dt!r} was given")
    if not (np.isfinite(t_max) and t_max > 0):
        raise ValueError(f"t_max must be > 0, {t_max!r} was given")
    n_steps = int(np.ceil(t_max / dt - 1e-9))
    time = np.arange(n_steps + 1) * float(dt)

    p, inflow, volume, shape, warnings = _march_inputs(inputs, mechanism, time, hydrograph, velocity_scale,
                                                       depth_scale)
    scalar_input = shape == ()

    kernel, t_stop = _kernel_and_stop(mechanism, inflow, p, scheme, volume)

    keep = scalar_input if series is None else series
    if keep:
        design, t_design, rate, columns, after = _march_rows(kernel, mechanism, scheme, time, t_stop, dt)
    else:
        design, t_design, rate = _march_compiled(kernel, mechanism, scheme, time, t_stop)
        columns, after = {}, None
    unknown = np.isnan(t_stop)               # e.g. a NaN volume: no energy can be stated
    if np.any(unknown):
        design, t_design = np.where(unknown, np.nan, design), np.where(unknown, np.nan, t_design)
    active = (rate > 0) & (time[-1] < t_stop)
    status = np.where(active, T_MAX, COMPLETE)
    message = _march_message(int(np.count_nonzero(active)), t_stop.size, t_max)
    height_out = kernel.height_at(t_design, t_stop) if mechanism == "run-up" else None
    return _march_result(shape, mechanism, scheme, dt, t_max, time, columns, after, design=design,
                         t_design=t_design, height_out=height_out, status=status, message=message, warnings=warnings)


def _march_rows(kernel, mechanism, scheme, time, t_stop, dt):
    """The numpy stepper (vectorised over samples, looping over time), keeping every row: the
    tables of one scene (Tables B1, B2). Returns the design energy, its time, the last rate, the
    columns and the after-impact flags."""
    n = t_stop.size
    energy, design, t_design = np.zeros(n), np.zeros(n), np.zeros(n)
    state = kernel.start(t_stop)
    rows = [kernel.row(0.0, t_stop, energy, state)]
    for k in range(time.size - 1):
        t0, t1 = time[k], time[k + 1]
        area, end, area_report = kernel.step(state, t0, t1, t_stop)
        if scheme == "report" and mechanism != "run-up":
            energy += area_report            # unclipped: the running energy of Table B1
            better = energy > design
            design = np.where(better, energy, design)
            t_design = np.where(better, t1, t_design)
        else:
            energy += area
            design = energy
            t_design = np.where(area > 0, end, t_design)
        rows.append(kernel.row(t1, t_stop, energy, state))
    after = time[None, :] > t_design[:, None] + 1e-9 * dt
    return design, t_design, state["rate"], kernel.columns(rows), after


def _march_compiled(kernel, mechanism, scheme, time, t_stop):
    """The same march compiled (``_march_kernel``), one sample per loop iteration, parallel over
    samples (one thread inside a worker process), each stopping once it can take no more energy;
    no rows. Returns the design energy, its time and the last rate."""
    K = compiled("_march_kernel")
    alpha, beta = kernel._time(time)             # the base history, once per grid time
    n = t_stop.size
    alpha, beta = (np.ascontiguousarray(np.broadcast_to(v, time.shape), dtype=float) for v in (alpha, beta))
    at_stop = np.where(np.isfinite(t_stop) & (t_stop > 0), t_stop, 0.0)   # used only where it stops in a step
    full = lambda v: np.ascontiguousarray(np.broadcast_to(v, (n,)), dtype=float)  # noqa: E731
    if mechanism == "run-up":          # the rate's two parts where the inflow stops; no net resistance
        (stop_a, stop_b), d, code = kernel.parts_on(at_stop), 0.0, K.RUNUP
    else:                              # the rate where the inflow stops; D of eq. 6.2
        (stop_a, stop_b), d, code = (kernel.rate_on(at_stop), 0.0), kernel.d, K.PILEUP
    out = K.zeros(n)
    scheme_code = {"product": K.PRODUCT, "trapezoid": K.TRAPEZOID, "report": K.REPORT}[scheme]
    rows = [full(v) for v in (kernel.P, kernel.R, t_stop, stop_a, stop_b, d)]
    with numba_threads(), first_call_notice("time-marching solver (Appendix B)"):
        for part in in_calls(n, CALL_SAMPLES):    # bounded calls: Ctrl-C is seen between them
            K.march_batch(code, scheme_code, bool(kernel.inflow.constant), *(r[part] for r in rows), alpha, beta,
                          time, out[part])
    return out[:, K.DESIGN], out[:, K.T_DESIGN], out[:, K.RATE]


def _march_result(shape, mechanism, scheme, dt, t_max, time, columns, after, *, design, t_design, height_out, status,
                  message, warnings) -> MarchResult:
    """The march's flat per-sample arrays in the inputs' shape (scalars for scalar input)."""
    scalar_input = shape == ()

    def out(a):
        a = np.asarray(a)
        return a.reshape(-1)[0].item() if scalar_input else a.reshape(shape)

    if scalar_input:
        columns = {k: v[0] for k, v in columns.items()}
        after = None if after is None else after[0]
    else:
        columns = {k: v.reshape(shape + v.shape[-1:]) for k, v in columns.items()}
        after = None if after is None else after.reshape(shape + after.shape[-1:])
    return MarchResult(
        mechanism=mechanism, scheme=scheme, dt=float(dt), t_max=float(t_max), time=time,
        columns=columns, design_energy=out(design), duration=out(t_design),
        runup_height=None if height_out is None else out(height_out),
        after_impact=after, status=out(status) if scalar_input else status.reshape(shape),
        message=message, warnings=tuple(warnings))


def _kernel_and_stop(mechanism, inflow, p, scheme, volume):
    """The mechanism's stepper, and when the inflow stops: the debris spent, the hydrograph ended,
    or (run-up) the barrier filled."""
    t_stop = np.minimum(inflow.time_of(0, volume), inflow.duration)
    if mechanism != "run-up":
        return _PileUp(inflow, p, mechanism, scheme), t_stop
    kernel = _RunUp(inflow, p, scheme)
    height = p["barrier_height"]
    if np.any(np.isfinite(height)):
        with np.errstate(divide="ignore", invalid="ignore"):
            t_fill = inflow.time_of(1, height**2 / (2.0 * kernel.tan_c))
        t_stop = np.minimum(t_stop, np.where(np.isfinite(height), t_fill, np.inf))
    return kernel, t_stop


def _march_message(n_bad, n, t_max) -> str:
    if n_bad == 0:
        return f"impact ended before t_max = {t_max:g} s"
    if n == 1:
        return f"the impact was still under way at t_max = {t_max:g} s: increase t_max"
    return f"{n_bad} of {n} samples were still under way at t_max = {t_max:g} s: increase t_max"


def _march_inputs(inputs, mechanism, time, hydrograph, velocity_scale, depth_scale):
    """The per-sample parameters (flat arrays), the inflow on the grid ``time``, the volume that
    arrives, the samples' shape and any warnings, for :func:`march`."""
    x = dict(inputs)
    for tied in ("ramp_friction_angle", "deposit_angle"):
        if x.get(tied) is None:
            x[tied] = x.get("basal_friction_angle")
    names = ["volume", "density", "basal_friction_angle", "path_angle"]
    if mechanism == "pile-up-lo2000":
        names.append("pressure_coefficient")
    if mechanism == "run-up":
        names += ["deposit_angle", "ramp_friction_angle", "barrier_height"]
    defaults = {"path_angle": 0.0, "pressure_coefficient": 1.0, "barrier_height": np.inf}
    p = {k: np.asarray(x.get(k, defaults.get(k)), dtype=float) for k in names}
    if hydrograph is None:
        flow = {"u": np.asarray(x["velocity"], dtype=float), "h": np.asarray(x["depth"], dtype=float),
                "q": np.asarray(flow_discharge(x), dtype=float)}
    else:
        flow = {"u": np.asarray(velocity_scale, dtype=float), "h": np.asarray(depth_scale, dtype=float)}
        if mechanism == "run-up" and hydrograph.held == "discharge" and x.get("barrier_width") is not None:
            flow["wb"] = np.asarray(x["barrier_width"], dtype=float)    # the wedge's width (see _Inflow)
    shape = np.broadcast_shapes(*(np.shape(a) for a in list(p.values()) + list(flow.values())))
    flat = lambda a: np.broadcast_to(a, shape).astype(float).reshape(-1)  # noqa: E731
    p = {k: flat(v) for k, v in p.items()}
    flow = {k: flat(v) for k, v in flow.items()}
    warnings = []
    if hydrograph is None:
        inflow = _Inflow(flow["u"], flow["h"], flow["q"])
        volume = p["volume"]
    else:
        kuh = flow["u"] * flow["h"]
        inflow = _Inflow(flow["u"], flow["h"], kuh if hydrograph.held == "width" else np.ones_like(kuh),
                         hydrograph, wedge_width=flow.get("wb"))
        inflow.prepare(time)
        hyd_volume = hydrograph.total_volume * inflow.kq
        volume = np.minimum(p["volume"], hyd_volume)
        differs = np.abs(p["volume"] - hyd_volume) > 0.01 * np.maximum(p["volume"], hyd_volume)
        if np.any(differs):
            k = int(np.argmax(differs))
            warnings.append(
                f"the scene volume and the hydrograph's integral of Q dt differ by more than 1 % "
                f"({p['volume'][k]:g} m^3 against {hyd_volume[k]:g} m^3); the smaller is used")
    return p, inflow, volume, shape, warnings


class _PileUp:
    """Pile-up rate r = rho Q U^2/2 - D rho g V_a U / (2 gamma), capped at rho Q U^2/2.

    Separable: r = P alpha(t) - R beta(t), alpha = q_b u_b^2, beta = u_b v_b / gamma_b,
    with the per-sample factors P = rho k_Q k_U^2 / 2 and R = D rho g k_U k_Q / (2 gamma_s);
    gamma = gamma_s gamma_b(t) (Lo: the coefficient; Hübl: 5 (g h)^0.6 U^-1.2, which
    separates into k_h^0.6 k_U^-1.2 and 5 (g h_b)^0.6 u_b^-1.2).
    """

    def __init__(self, inflow, p, mechanism, scheme):
        self.inflow, self.rho, self.scheme = inflow, p["density"], scheme
        self.d = net_resistance_factor(p["basal_friction_angle"], p["path_angle"])  # eq. 6.2
        self.hubl = mechanism == "pile-up-hubl2009"
        ku, kh, kq = inflow.ku, inflow.kh, inflow.kq
        with np.errstate(all="ignore"):
            self.gamma_s = kh**0.6 * ku**-1.2 if self.hubl else p["pressure_coefficient"]
            self.P = 0.5 * self.rho * kq * ku * ku                                 # e_A, eq. 6.7
            self.R = np.where(ku > 0, self.d * self.rho * G * ku * kq / (2.0 * self.gamma_s), 0.0)

    def _gamma_b(self, u, h):
        if not self.hubl:
            return 1.0
        with np.errstate(all="ignore"):
            return hubl2009_coefficient(u, h)

    def _time(self, t):
        u, h, q, v, _ = self.inflow.base(t)
        with np.errstate(all="ignore"):
            beta = np.where(u > 0, u * v / self._gamma_b(u, h), 0.0)
        return q * u * u, beta

    def rate_on(self, t, idx=slice(None)):
        """Rate with the inflow on at time t (scalar, or per sample with idx) -- eq. 6.10."""
        alpha, beta = self._time(t)
        a = self.P[idx] * alpha
        return np.minimum(a - self.R[idx] * beta, a)      # never more than the arriving e_A

    def start(self, t_stop):
        return {"rate": np.where(t_stop > 0, self.rate_on(0.0), 0.0)}

    def step(self, s, t0, t1, t_stop):
        ra = s["rate"]
        rb = np.broadcast_to(self.rate_on(t1), ra.shape).copy()
        length = np.full_like(ra, t1 - t0)
        cut = (t_stop < t1) & (t_stop > t0)
        if np.any(cut):                       # the inflow stops inside this step
            i = np.flatnonzero(cut)
            rb[i] = self.rate_on(t_stop[i], i)
            length[i] = t_stop[i] - t0
        gone = t_stop <= t0
        if np.any(gone):
            length[gone] = 0.0
        area, frac = _positive_linear(ra, rb, length)
        report = 0.5 * (ra + rb) * length     # B.3 summed: B.4 at the grid points
        s["rate"] = np.where(t1 < t_stop, rb, 0.0)
        return area, t0 + frac * length, report

    def row(self, t, t_stop, energy, s):
        u, h, q = self.inflow.rates(t)
        va = self.inflow.cumulative(t, t_stop)[0]
        u_b, h_b = self.inflow.base(t)[:2]
        with np.errstate(all="ignore"):
            gamma = self.gamma_s * self._gamma_b(u_b, h_b)
            f_a = np.where((t <= t_stop) & (u > 0), gamma * self.rho * q * u, 0.0)   # eq. 6.4a / 6.3b
        f_d = self.d * self.rho * G * va                                  # eq. 6.6 with V_a(t)
        return va, va * self.rho, f_d, f_a, energy.copy(), s["rate"].copy()

    def columns(self, rows):
        va, mass, f_d, f_a, energy, rate = (np.stack(np.broadcast_arrays(*c), axis=-1) for c in zip(*rows))
        if self.scheme == "report":
            # [G] of Table B1: shown from the row where the basal resistance reaches the
            # compaction force, then fixed at the largest running energy.
            reached = np.maximum.accumulate(f_d >= f_a, axis=-1)
            design = np.where(reached, np.maximum.accumulate(energy, axis=-1), np.nan)
        else:
            design = energy
        return {"deposit_volume_m3": va, "deposit_mass_kg": mass, "basal_resistance_kN": f_d / 1e3,
                "impact_force_kN": f_a / 1e3, "energy_kJ": energy / 1e3,
                "design_energy_kJ": design / 1e3, "energy_rate_kW": rate / 1e3}


class _RunUp:
    """Run-up rate r = rho Q U_t^2 / 2 with U_t from eq. 6.16, as a(t) - psi(t) sqrt(t).

    Separable: a = P alpha(t), alpha = q_b u_b^2, P = rho k_Q k_U^2 / 2, and
    psi = rho Q k h_t / (2 sqrt t) = R beta(t), beta = q_b sqrt(a_b / t),
    R = rho k k_Q sqrt(2 tan(c) k_U k_h) / 2, with k = 2 g (sin theta + mu cos theta)/sin c.
    """

    def __init__(self, inflow, p, scheme):
        self.inflow, self.rho, self.scheme = inflow, p["density"], scheme
        c = np.deg2rad(p["deposit_angle"] + p["path_angle"])
        self.tan_c, self.sin_c = np.tan(c), np.sin(c)
        loss = runup_loss_factor(p["deposit_angle"], p["ramp_friction_angle"])   # eq. 6.14
        with np.errstate(divide="ignore", invalid="ignore"):
            self.k = np.where(loss == 0, 0.0, 2.0 * G * loss / self.sin_c)  # U_t^2 = U^2 - k h_t
        ku, kq = inflow.ku, inflow.kq
        self.P = 0.5 * self.rho * kq * ku * ku
        with np.errstate(all="ignore"):
            self.R = np.where(self.k == 0, 0.0,
                              0.5 * self.rho * self.k * kq * np.sqrt(2.0 * self.tan_c * inflow.ka))

    def _time(self, t):
        b = self.inflow.base(t)
        u, h, q, a = b[0], b[1], b[2], b[self.inflow.a_index]
        rate0 = u * h if self.inflow.a_index == 4 else q      # d(base of A)/dt: a/t at t -> 0
        with np.errstate(all="ignore"):
            ratio = rate0 if (np.ndim(t) == 0 and t == 0) else np.where(t > 0, a / t, rate0)
        return q * u * u, q * np.sqrt(ratio)

    def parts_on(self, t, idx=slice(None)):
        alpha, beta = self._time(t)
        return self.P[idx] * alpha, self.R[idx] * beta

    def height(self, t, t_stop):
        return np.sqrt(2.0 * self.tan_c * self.inflow.cumulative(t, t_stop)[1])   # B.5 with A(t)

    def height_at(self, t, t_stop):
        ht = self.height(t, t_stop)
        if self.scheme == "report":  # held where U_t = 0, as in Table B2
            u = self.inflow.rates(t)[0]
            with np.errstate(all="ignore"):
                ht = np.fmin(ht, u * u / self.k)
        return ht

    def start(self, t_stop):
        a, psi = (np.broadcast_to(v, t_stop.shape) for v in self.parts_on(0.0))
        on = t_stop > 0
        return {"a": np.where(on, a, 0.0), "psi": np.where(on, psi, 0.0), "rate": np.where(on, a, 0.0)}

    def step(self, s, t0, t1, t_stop):
        a1, p1 = (np.broadcast_to(v, s["a"].shape) for v in self.parts_on(t1))
        rb = a1 - p1 * np.sqrt(t1)            # signed rate: its zero is the end of impact
        ra = s["rate"]
        if self.scheme == "report":
            area, end = np.maximum(ra, 0.0) * (t1 - t0), np.where(ra > 0, t1, t0)  # B.7 left sum
        elif self.scheme == "trapezoid":
            area, frac = _positive_linear(ra, rb, t1 - t0)
            end = t0 + frac * (t1 - t0)
        else:
            area, end = _product_step(s["a"], s["psi"], a1, p1, t0, t1)
        cut = (t_stop < t1) & (t_stop > t0)
        if np.any(cut):                       # the inflow stops inside this step: redo those
            i = np.flatnonzero(cut)
            b = t_stop[i]
            ai, pi = self.parts_on(b, i)
            if self.scheme == "report":
                area[i] = np.maximum(ra[i], 0.0) * (b - t0)
                end[i] = np.where(ra[i] > 0, b, t0)
            elif self.scheme == "trapezoid":
                sub, frac = _positive_linear(ra[i], ai - pi * np.sqrt(b), b - t0)
                area[i], end[i] = sub, t0 + frac * (b - t0)
            else:
                area[i], end[i] = _product_step(s["a"][i], s["psi"][i], ai, pi, t0, b)
        gone = t_stop <= t0
        if np.any(gone):
            area = np.where(gone, 0.0, area)
        live = t1 < t_stop
        if np.all(live):
            s["a"], s["psi"], s["rate"] = a1, p1, rb
        else:
            s["a"], s["psi"] = np.where(live, a1, 0.0), np.where(live, p1, 0.0)
            s["rate"] = np.where(live, rb, 0.0)
        return area, end, area

    def row(self, t, t_stop, energy, s):
        u, h, q = self.inflow.rates(t)
        ht = self.height(t, t_stop)
        if self.scheme == "report":
            with np.errstate(all="ignore"):
                ht = np.fmin(ht, u * u / self.k)                 # held where U_t = 0 (Table B2)
        ut = np.sqrt(np.maximum(u * u - self.k * ht, 0.0))
        ut = np.where(s["rate"] > 0, ut, 0.0)
        return ht, ut, energy.copy(), np.maximum(s["rate"], 0.0)

    def columns(self, rows):
        ht, ut, energy, rate = (np.stack(np.broadcast_arrays(*c), axis=-1) for c in zip(*rows))
        with np.errstate(divide="ignore", invalid="ignore"):
            length = ht / self.tan_c[:, None]
        cols = {"deposit_height_m": ht, "deposit_length_m": length, "impact_velocity_m_s": ut,
                "energy_rate_kW": rate / 1e3}
        if self.scheme == "report":
            # Table B2: [E] the energy of the step that starts at the row, [F] the sum of
            # [E] up to and including the row.
            step = np.concatenate([np.diff(energy, axis=-1), np.zeros_like(energy[..., :1])], axis=-1)
            cols["energy_step_kJ"] = step / 1e3
            cols["energy_kJ"] = np.cumsum(step, axis=-1) / 1e3
        else:
            cols["energy_kJ"] = energy / 1e3
        return cols
