r"""The compiled core of the Section 7 model: one scalar right-hand side, one inflow, one
stick-slip law of basal friction, shared by :func:`~flexbarrier.physics.interaction.interaction_ivp`
(``scipy.integrate.solve_ivp`` drives it) and :func:`~flexbarrier.physics.interaction.interaction_batch`
(an adaptive Dormand-Prince 5(4) integrator compiled here, one sample per loop iteration,
parallel over samples). Issue 12.

Everything here is compiled by numba (imported only when the dynamic model runs; compiled once
and cached on disk). The functions are scalar: a sample's parameters are one row ``p`` of
floats, indexed by the constants below; the barrier curve and the hydrograph are arrays shared
by the samples of a call.

Basal friction is set-valued (Coulomb with stick), with no regularisation band:

- sliding downstream (v > 0): F_D = min(mu cos(theta) m_d g, max(F_a + m_d g sin(theta), 0)),
  the resistance mobilised against the push and never more than it (docs/decisions.md);
- sliding upstream (v < 0): F_D = -mu cos(theta) m_d g, the full Coulomb resistance, downstream;
- stuck (v = 0): whatever holds the deposit, F_D = N_0 = F_a + F_s + m_d g sin(theta) - F_B,
  as long as -mu cos(theta) m_d g <= N_0 <= the sliding value; outside that interval the
  deposit slips in the direction of N_0.

So friction never does positive work (the band it replaces added 22.9 kJ at a 5 deg path angle,
issue 16), a deposit at rest stays at rest exactly, and the integration has no stiff band: the
mode (+1, 0, -1) is a state of the integration, switched at located events (v = 0 while sliding,
N_0 leaving its interval while stuck).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ._common import ARRIVED, CREATED, N_STATE, OVERTOPPED, OVERTOPPED_KE, SPILLED_PE, G

# --------------------------------------------------------------------------- the row of a sample
RHO, SIN_T, MU_C, VOLUME, GAMMA, MB, DAMP, KSTAT, WB, TAN_B, HB, U0, H0, HW, KU, KH, FORM, TAN_A = range(18)
N_PARAM = 18
#: ``arriving``: nothing arrives, debris arrives and joins the deposit, debris arrives at a full
#: barrier (the deposit follows the capacity: it grows only as fast as the capacity, the rest
#: overtops, and spills as a net springing back shrinks the space), or nothing arrives at a full
#: barrier (SPILLING: the deposit spills while the net springs back). Full is a state of the
#: integration, entered and left at located events, so the joining rate has no jump inside a step.
DONE, FILLING, FULL, SPILLING = 0, 1, 2, 3
#: ``held`` of the inflow: constant (the scene), a hydrograph holding the width, or the discharge
CONSTANT, HELD_WIDTH, HELD_DISCHARGE = 0, 1, 2
#: outcome of one sample
AT_REST, PAST_PEAK, CAPACITY, T_MAX, FAILED = 0, 1, 2, 3, 4
#: outputs per sample besides the state
PEAK_F, PEAK_D, WB_PEAK, CAP_T, T_END, STATUS, STEPS, MODE, WORK = range(9)
N_OUT = 9


@njit(cache=True, inline="always")
def _interp(t, xs, ys):
    """np.interp with 0 outside the table."""
    n = xs.shape[0]
    if t < xs[0] or t > xs[n - 1]:
        return 0.0
    lo, hi = 0, n - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if xs[mid] <= t:
            lo = mid
        else:
            hi = mid
    if xs[hi] == xs[lo]:
        return ys[lo]
    return ys[lo] + (ys[hi] - ys[lo]) * (t - xs[lo]) / (xs[hi] - xs[lo])


@njit(cache=True, inline="always")
def inflowing(arriving):
    """Whether debris still arrives (FILLING or FULL); DONE and SPILLING: nothing arrives."""
    return arriving == FILLING or arriving == FULL


@njit(cache=True, inline="always")
def inflow(t, p, held, ht, hu, hh, hx):
    """U0, h and the flow area h w arriving at time t (as ``interaction._Inflow``)."""
    if held == CONSTANT:
        return p[U0], p[H0], p[HW]
    u = _interp(t, ht, hu)
    h = _interp(t, ht, hh)
    x = _interp(t, ht, hx)
    if held == HELD_WIDTH:
        return p[KU] * u, p[KH] * h, p[KH] * h * x
    hw = x / u if u > 0 else 0.0
    return p[KU] * u, p[KH] * h, hw / p[KU]


@njit(cache=True, inline="always")
def _loading(x, cd, cf):
    n = cd.shape[0]
    if x >= cd[n - 1]:
        return cf[n - 1] + (cf[n - 1] - cf[n - 2]) / (cd[n - 1] - cd[n - 2]) * (x - cd[n - 1])
    if x <= cd[0]:
        return cf[0]
    for i in range(1, n):
        if x <= cd[i]:
            return cf[i - 1] + (cf[i] - cf[i - 1]) * (x - cd[i - 1]) / (cd[i] - cd[i - 1])
    return cf[n - 1]


@njit(cache=True, inline="always")
def barrier_force(delta, peak, cd, cf, ku):
    """F_B(Delta, Delta_p) of :class:`~flexbarrier.physics.interaction.BarrierCurve` (ku <= 0: none)."""
    if delta < 0:
        return 0.0
    f = _loading(delta, cd, cf)
    if ku > 0:
        pk = max(peak, delta)
        g = _loading(pk, cd, cf) - ku * (pk - delta)
        if g < f:
            f = g
    return max(f, 0.0)


@njit(cache=True, inline="always")
def _shape(vd, delta, p):
    """The level-topped deposit of volume vd at deflection delta (``physics.static``): its face
    height h_f (at most H_B), its toe l = sqrt(2A/c), the deflection it stands at (>= 0) and
    whether it is a level pool on the sloping bed; (0, 0, 0, False) with no deposit or rear slope."""
    tb, ta = p[TAN_B], p[TAN_A]
    c = tb + ta
    area = vd / p[WB]
    if not (area > 0) or not (c > 0):
        return 0.0, 0.0, 0.0, False
    d = max(delta, 0.0)
    toe = math.sqrt(2.0 * area / c)
    span = toe + d
    pool = ta * span * span >= c * toe * toe
    if pool:
        h = math.sqrt(2.0 * area * ta)           # a level pool on the sloping bed
    else:
        h = c * (tb * toe * toe + ta * span * span) / (c * span + math.sqrt(c * tb * d * (2.0 * toe + d)))
    return min(h, p[HB]), toe, d, pool


@njit(cache=True, inline="always")
def face_height(vd, delta, p):
    """h_f of the level-topped deposit of volume vd at deflection delta (``physics.static``)."""
    return _shape(vd, delta, p)[0]


@njit(cache=True, inline="always")
def capacity_volume(delta, p):
    """V_cap(Delta), the volume whose face height is H_B (``physics.static.retention_capacity``),
    and its derivative in Delta; (inf, 0) without a barrier height or width."""
    hb, wb = p[HB], p[WB]
    if not (wb > 0) or not (hb < math.inf):
        return math.inf, 0.0
    tb, ta = p[TAN_B], p[TAN_A]
    c = tb + ta
    if not (c > 0):
        return math.inf, 0.0
    d = max(delta, 0.0)
    root = math.sqrt(max(tb * d * (2.0 * hb - ta * d), 0.0))
    flat = delta < 0                                # the face upstream of its rest: the space is V_cap(0)
    toe = (hb - ta * d + root) / c
    if ta * (toe + d) ** 2 >= c * toe * toe or ta * d > 2.0 * hb:
        return wb * hb * hb / (2.0 * ta), 0.0       # a level pool: its depth is the barrier's
    if flat:
        slope = 0.0
    elif root > 0:
        slope = (-ta + tb * (hb - ta * d) / root) / c
    else:
        slope = math.inf
    return wb * 0.5 * c * toe * toe, wb * c * toe * slope


@njit(cache=True, inline="always")
def lift_potential(vd, delta, p):
    r"""dU/dV_d [J/m^3] at fixed deflection: the potential energy a unit of debris joining the
    deposit costs, or a unit of spilled deposit takes over the barrier.

    Adding dA per width to the level-topped deposit raises its top (z = H = h_f - Delta tan(alpha),
    above the undeflected face's foot) over its width and moves the toe upstream with the volume
    (l = sqrt(2A/c), dl/dA = 1/(c l)), which adds a strip along the rear slope from the toe
    (z_t = l tan(alpha)) to the top; the moments of the two give

        dU/dV_d = rho g (H - (H - z_t)^2 / (2 tan(beta) l))        (rho g H for a level pool),

    rho g h/2 for the wedge at Delta = 0. Checked against a difference quotient of
    ``physics.static.deposit_potential`` (tests/physics/test_static.py, over the geometry
    property test's ranges, and along solve_ivp's history)."""
    return _lift(_shape(vd, delta, p), p)


@njit(cache=True, inline="always")
def _lift(shape, p):
    """:func:`lift_potential` of a deposit shape (:func:`_shape`)."""
    h, toe, d, pool = shape
    if not (toe > 0):
        return 0.0
    ta = p[TAN_A]
    top = h - d * ta
    if pool:
        return p[RHO] * G * top
    return p[RHO] * G * (top - (top - toe * ta) ** 2 / (2.0 * p[TAN_B] * toe))


@njit(cache=True, inline="always")
def capacity_growth(y, p):
    """dV_cap/dt [m^3/s] of the state y, signed: the capacity is that of the deflection now, so
    it grows as the net deflects and shrinks as it springs back (a full deposit then spills over
    the top: the retained volume never exceeds V_cap(Delta), issue 26)."""
    if y[1] == 0:
        return 0.0
    rate = capacity_volume(y[0], p)[1]
    if rate == math.inf:
        return math.inf if y[1] > 0 else -math.inf
    return rate * y[1]


@njit(cache=True, inline="always")
def full_event(t, y, p, held, ht, hu, hh, hx):
    """> 0 once a full barrier's capacity grows faster than the debris arrives (it fills again)."""
    u0, h, hw = inflow(t, p, held, ht, hu, hh, hx)
    grow = capacity_growth(y, p)
    if grow == math.inf:
        return 1.0
    if grow == -math.inf:
        return -1.0
    return (grow - hw * max(u0 - y[1], 0.0)) / p[VOLUME]


@njit(cache=True, inline="always")
def fill_state(t, y, arriving, p, held, ht, hu, hh, hx):
    """FILLING or FULL after a located event (``y`` changed in place): full once the deposit reaches
    the capacity (of the deflection now), unless the capacity then grows faster than the debris
    arrives; filling again once it does."""
    if arriving == FILLING:
        cap = capacity_volume(y[0], p)[0]
        if y[2] >= cap * (1 - 1e-12) and full_event(t, y, p, held, ht, hu, hh, hx) < 0:
            y[2] = min(y[2], cap)
            return FULL
    elif arriving == FULL and full_event(t, y, p, held, ht, hu, hh, hx) >= 0:
        return FILLING
    return arriving


@njit(cache=True, inline="always")
def spill_state(y, arriving, mode, p):
    """DONE or SPILLING once the friction mode is known (nothing arriving): a deposit at the
    capacity spills while the net springs back (mode -1) and stops spilling once it is held or
    moves downstream (the capacity then grows away from it)."""
    if arriving == SPILLING and mode >= 0:
        return DONE
    if arriving == DONE and mode < 0:
        cap = capacity_volume(y[0], p)[0]
        if y[2] >= cap * (1 - 1e-12):
            y[2] = min(y[2], cap)
            return SPILLING
    return arriving


@njit(cache=True, inline="always")
def clip_to_capacity(y, p):
    """A full deposit follows the capacity by integrating dV_cap/dt, so it drifts off V_cap(Delta) by
    the integration's error; after each accepted step (and each stretch of solve_ivp) the drift
    above it is spilled, with its kinetic and potential energy, so that V_d <= V_cap(Delta) holds
    to rounding and the ledger still closes. ``y`` changed in place; True where it was."""
    cap = capacity_volume(y[0], p)[0]
    excess = y[2] - cap
    if excess > 0:
        y[2] = cap
        y[OVERTOPPED] += excess
        y[OVERTOPPED_KE] += 0.5 * p[RHO] * excess * y[1] * y[1]
        if p[KSTAT] > 0:
            y[SPILLED_PE] += lift_potential(cap, y[0], p) * excess
        return True
    return False


@njit(cache=True, inline="always")
def after_inflow(y, arriving):
    """The arriving state once the inflow is spent: SPILLING from a full barrier whose net springs
    back, else DONE (:func:`spill_state` settles it once the friction mode is known)."""
    return SPILLING if arriving == FULL and y[1] < 0 else DONE


@njit(cache=True, inline="always")
def static_force(shape, p):
    """F_s = -K dU/dDelta = 1/2 K rho g h_f^2 w_b of the retained volume's shape (:func:`_shape`,
    ``physics.static.static_load``)."""
    if p[KSTAT] <= 0:
        return 0.0
    h = shape[0]
    return 0.5 * p[KSTAT] * p[RHO] * G * h * h * p[WB]


@njit(cache=True, inline="always")
def forces(t, y, arriving, p, cd, cf, ku, held, ht, hu, hh, hx, hubl_c, hubl_a, hubl_b):
    """The terms of the balance at (t, y): F_a, F_s, F_g, F_B, the Coulomb limit and the
    downstream sliding value of F_D, the flow rates arriving at the face and joining the deposit
    (the rest overtops a full barrier), U0 and U_rel, the deposit's mass, the rate at which a
    full deposit spills as the net springs back [m^3/s], and the potential energy a unit of
    retained volume costs at this shape (dU/dV_d, :func:`lift_potential`; 0 without a static load).

    The impact force is that of the debris joining the deposit, at most its momentum flux
    rho q_join U_rel (issue 26: gamma_eff <= 1; the report's gamma and Hubl's form beyond it are the
    front-impact load case); with a static load gravity is in the deposit's potential energy, so
    the lumped body's m_d g sin(theta) is dropped (it stays for the report's model, K = 0)."""
    u0, h, hw = inflow(t, p, held, ht, hu, hh, hx)
    u_rel = max(u0 - y[1], 0.0)
    fa = 0.0
    qdot = 0.0
    join = 0.0
    spill = 0.0
    grow = 0.0
    if arriving == FULL or arriving == SPILLING:
        grow = capacity_growth(y, p)
        spill = max(-grow, 0.0)
    if inflowing(arriving):
        qdot = hw * u_rel
        join = qdot
        if arriving == FULL:
            join = max(min(qdot, grow), 0.0)
        if qdot > 0:
            # the form's force over the momentum flux arriving, rho q U_rel (qdot = h w U_rel > 0)
            if p[FORM] == 0.0:
                ratio = p[GAMMA]                                                   # eq. 6.3a
            elif h > 0 and u0 > 0:
                # eq. 6.3b: 5 Fr^-1.2 of the arriving flow, Fr = U0 / sqrt(g h) (a property of the flow,
                # as Hübl et al. fitted it; issue 26: below Fr 3.82 the dynamic form is then Lo's at
                # gamma = 1 for the whole run). It read Fr of U_rel, which exceeds U0 while the net
                # springs back: gamma_H then fell below 1 where the skip of stages.same_as_lo assumed
                # it capped (a 7e-11 difference found by tests/test_model_equivalence.py)
                ratio = hubl_c * h ** hubl_a * u0 ** (hubl_b - 2.0)
            else:
                ratio = 0.0
            # capped at 1 (the flux joining); both forms capped are then one expression, bit for bit
            fa = p[RHO] * join * u_rel * min(ratio, 1.0)
    md = p[RHO] * min(y[2], p[VOLUME])
    fg = md * G * p[SIN_T] if p[KSTAT] <= 0 else 0.0
    fs = 0.0
    dudv = 0.0
    if p[KSTAT] > 0:         # one deposit shape for the static load and the lift rate
        shape = _shape(min(y[2], p[VOLUME]), y[0], p)
        fs = static_force(shape, p)
        if join > 0 or spill > 0:
            # (the lift at the integrated volume: beyond V only inside a step that the inflow's end cuts)
            dudv = _lift(shape if y[2] <= p[VOLUME] else _shape(y[2], y[0], p), p)
    fb = barrier_force(y[0], y[3], cd, cf, ku)
    limit = p[MU_C] * md * G
    down = min(limit, max(fa + fg, 0.0))
    return fa, fs, fg, fb, limit, down, qdot, join, u0, u_rel, md, spill, dudv


@njit(cache=True)
def slip(t, y, arriving, p, cd, cf, ku, held, ht, hu, hh, hx, hubl_c, hubl_a, hubl_b):
    """The stick test at v = 0: (N_0 - sliding value, -limit - N_0); the deposit slips
    downstream where the first is > 0, upstream where the second is, and is held otherwise."""
    fa, fs, fg, fb, limit, down, qdot, join, u0, u_rel, md, spill, dudv = forces(
        t, y, arriving, p, cd, cf, ku, held, ht, hu, hh, hx, hubl_c, hubl_a, hubl_b)
    n0 = fa + fs + fg - fb
    return n0 - down, -limit - n0


@njit(cache=True)
def next_mode(t, y, arriving, p, cd, cf, ku, held, ht, hu, hh, hx, hubl_c, hubl_a, hubl_b):
    """+1 (slides downstream), -1 (upstream) or 0 (held) of a deposit at v = 0."""
    g_down, g_up = slip(t, y, arriving, p, cd, cf, ku, held, ht, hu, hh, hx, hubl_c, hubl_a, hubl_b)
    if g_down > 0:
        return 1
    if g_up > 0:
        return -1
    return 0


@njit(cache=True)
def rhs(t, y, mode, arriving, p, cd, cf, ku, held, ht, hu, hh, hx, hubl_c, hubl_a, hubl_b, dy):
    """dy/dt of the N_STATE states in friction mode ``mode`` (written into ``dy``)."""
    fa, fs, fg, fb, limit, down, qdot, join, u0, u_rel, md, spill, dudv = forces(
        t, y, arriving, p, cd, cf, ku, held, ht, hu, hh, hx, hubl_c, hubl_a, hubl_b)
    v = y[1] if mode != 0 else 0.0
    fc = p[DAMP] * v
    if mode > 0:
        fd = down
    elif mode < 0:
        fd = -limit
    else:
        fd = fa + fs + fg - fb          # held: whatever keeps it at rest
    dy[0] = v
    dy[1] = 0.0 if mode == 0 else (fa + fs - fd - fb - fc + fg) / (p[MB] + md)
    dy[2] = join - spill
    dy[3] = v if (y[0] >= y[3] and v > 0) else 0.0
    dy[4] = fb * v
    dy[5] = fc * v
    dy[6] = fd * v
    dy[7] = fg * v
    mdot = p[RHO] * join
    dy[8] = 0.5 * mdot * u0 * u0 - fa * v - 0.5 * mdot * v * v     # what the impact did not pass on
    # the lift of the joining debris, paid from that budget at each instant: what it cannot pay is
    # created (the report's model, K = 0, has no deposit potential)
    dy[CREATED] = max(dudv * join - dy[8], 0.0)
    dy[9] = 0.5 * p[RHO] * qdot * u0 * u0
    dy[10] = fs * v
    dy[ARRIVED] = qdot
    # over the top: the debris a full barrier cannot take (at U0), and what a springing-back net
    # spills (at the deposit's velocity, with its potential energy)
    dy[OVERTOPPED] = qdot - join + spill
    dy[OVERTOPPED_KE] = 0.5 * p[RHO] * ((qdot - join) * u0 * u0 + spill * v * v)
    # (the report's model, K = 0, has no deposit potential: gravity is on the lumped body)
    dy[SPILLED_PE] = dudv * spill


# --------------------------------------------------------------------------- Dormand-Prince 5(4)
_C = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0])
_A = np.array([
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [1 / 5, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3 / 40, 9 / 40, 0.0, 0.0, 0.0, 0.0],
    [44 / 45, -56 / 15, 32 / 9, 0.0, 0.0, 0.0],
    [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0.0, 0.0],
    [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656, 0.0],
    [35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84],
])
_B = np.array([35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84, 0.0])
_E = np.array([71 / 57600, 0.0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40])   # b - b*
#: The continuous extension of Dormand-Prince 5(4) (Hairer, Norsett & Wanner; the coefficients of
#: scipy's RK45.P): y(t + theta h) = y + h sum_j k_j sum_m _P[j, m] theta^(m + 1), 4th order, from the
#: seven stages a step already has (the seventh is f at its end).
_P = np.array([
    [1.0, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432],
    [0.0, 0.0, 0.0, 0.0],
    [0.0, 131558114200 / 32700410799, -68118460800 / 10900136933, 87487479700 / 32700410799],
    [0.0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072],
    [0.0, 127303824393 / 49829197408, -318862633887 / 49829197408, 701980252875 / 199316789632],
    [0.0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844],
    [0.0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423],
])


@njit(cache=True)
def _step(t, y, h, mode, arriving, p, cd, cf, ku, held, ht, hu, hh, hx, hubl_c, hubl_a, hubl_b,
          k, ytmp, ynew, rtol, atol, fresh):
    """One Dormand-Prince step of size h from (t, y): ynew, and the error norm (<= 1 accepts).

    ``fresh``: k[0] = f(t, y) is evaluated; else k[0] already holds it (the last stage of the step
    that ended at (t, y), or an earlier try from it: Dormand-Prince is "first same as last")."""
    if fresh:
        rhs(t, y, mode, arriving, p, cd, cf, ku, held, ht, hu, hh, hx, hubl_c, hubl_a, hubl_b, k[0])
    for s in range(1, 7):
        for i in range(N_STATE):
            acc = 0.0
            for j in range(s):
                acc += _A[s, j] * k[j, i]
            ytmp[i] = y[i] + h * acc
        rhs(t + _C[s] * h, ytmp, mode, arriving, p, cd, cf, ku, held, ht, hu, hh, hx, hubl_c, hubl_a, hubl_b,
            k[s])
    err = 0.0
    for i in range(N_STATE):
        acc = 0.0
        for j in range(7):
            acc += _B[j] * k[j, i]
        ynew[i] = y[i] + h * acc
        e = 0.0
        for j in range(7):
            e += _E[j] * k[j, i]
        sc = atol[i] + rtol * max(abs(y[i]), abs(ynew[i]))
        r = h * e / sc
        err += r * r
    return math.sqrt(err / N_STATE)


@njit(cache=True)
def _event(y, mode, arriving, t, p, cd, cf, ku, held, ht, hu, hh, hx, hubl_c, hubl_a, hubl_b, scale):
    """The largest of the active event functions, each made dimensionless: < 0 before every event.
    Arriving: V_d - V (the inflow is spent). Filling, or done: the deposit reaches the capacity.
    Full: the capacity outgrows the inflow. Sliding: -mode v (v reaches 0; spilling ends with it).
    Held: the stick test."""
    g = -math.inf
    if inflowing(arriving):
        g = (y[ARRIVED] - p[VOLUME]) / p[VOLUME]
    if arriving == FILLING or (arriving == DONE and mode < 0):   # it fills up, or springs back onto the deposit
        cap = capacity_volume(y[0], p)[0]
        if cap < math.inf:
            g = max(g, (y[2] - cap) / p[VOLUME])
    elif arriving == FULL:                         # the capacity outgrows the inflow: filling again
        g = max(g, full_event(t, y, p, held, ht, hu, hh, hx))

    if mode != 0:
        g = max(g, -mode * y[1] / scale[1])
    else:
        a, b = slip(t, y, arriving, p, cd, cf, ku, held, ht, hu, hh, hx, hubl_c, hubl_a, hubl_b)
        g = max(g, max(a, b) / scale[0])
    return g


@njit(cache=True)
def _dense(y, h, k, theta, out):
    """``out`` = the state at t + theta h on the step's continuous extension (:data:`_P`)."""
    t2 = theta * theta
    w0, w1, w2, w3 = theta, t2, t2 * theta, t2 * t2
    for i in range(N_STATE):
        acc = 0.0
        for j in range(7):
            acc += k[j, i] * (_P[j, 0] * w0 + _P[j, 1] * w1 + _P[j, 2] * w2 + _P[j, 3] * w3)
        out[i] = y[i] + h * acc


@njit(cache=True, inline="always")
def _illinois(t, y, h, lo, glo, hi, ghi, dense, mode, arriving, p, cd, cf, ku, held, ht, hu, hh, hx, hubl_c,
              hubl_a, hubl_b, k, ytmp, ynew, rtol, atol, scale):
    """Regula falsi (Illinois) on the step size for the event in (lo, hi] of the step h from (t, y),
    g(lo) <= 0 < g(hi): on the step's continuous extension (``dense``: ``k`` holds its stages, no
    new step) or on real steps. Returns (lo, glo, hi, the real steps taken)."""
    side = 0
    work = 0
    for _ in range(60):
        if hi - lo <= 1e-12 * max(1.0, t) + 1e-8 * h:
            break
        hm = (lo * ghi - hi * glo) / (ghi - glo) if ghi != glo else 0.5 * (lo + hi)
        if not (lo < hm < hi):
            hm = 0.5 * (lo + hi)
        if dense:
            _dense(y, h, k, hm / h, ytmp)
            state = ytmp
        else:
            work += 1
            _step(t, y, hm, mode, arriving, p, cd, cf, ku, held, ht, hu, hh, hx, hubl_c, hubl_a, hubl_b,
                  k, ytmp, ynew, rtol, atol, False)
            state = ynew
        gm = _event(state, mode, arriving, t + hm, p, cd, cf, ku, held, ht, hu, hh, hx, hubl_c, hubl_a, hubl_b,
                    scale)
        if gm > 0:
            hi, ghi = hm, gm
            if side == 1:
                glo *= 0.5
            side = 1
        else:
            lo, glo = hm, gm
            if side == -1:
                ghi *= 0.5
            side = -1
    return lo, glo, hi, work


@njit(cache=True, inline="always")
def _locate_event(t, y, h, g1, mode, arriving, p, cd, cf, ku, held, ht, hu, hh, hx, hubl_c, hubl_a, hubl_b,
                  k, ytmp, ynew, rtol, atol, scale):
    """The first event inside the step of size h from (t, y), whose end has g1 > 0. Located on the
    step's continuous extension (:func:`_illinois`), then stepped to once; where that state has not
    yet crossed (the interpolant's error), on real steps between there and h. Returns (the step to
    it, the steps tried); ``ynew`` holds the state there."""
    g0 = _event(y, mode, arriving, t, p, cd, cf, ku, held, ht, hu, hh, hx, hubl_c, hubl_a, hubl_b, scale)
    g0 = min(g0, 0.0)
    _, _, hi, _ = _illinois(t, y, h, 0.0, g0, h, g1, True, mode, arriving, p, cd, cf, ku, held, ht, hu, hh, hx,
                            hubl_c, hubl_a, hubl_b, k, ytmp, ynew, rtol, atol, scale)
    lo, glo = 0.0, g0
    if hi < h:
        _step(t, y, hi, mode, arriving, p, cd, cf, ku, held, ht, hu, hh, hx, hubl_c, hubl_a, hubl_b,
              k, ytmp, ynew, rtol, atol, False)
        g_hi = _event(ynew, mode, arriving, t + hi, p, cd, cf, ku, held, ht, hu, hh, hx, hubl_c, hubl_a, hubl_b,
                      scale)
        if g_hi > 0:
            return hi, 1
        lo, glo = hi, min(g_hi, 0.0)    # not crossed yet: the event lies in (hi, h] of the real steps
    _, _, hi, work = _illinois(t, y, h, lo, glo, h, g1, False, mode, arriving, p, cd, cf, ku, held, ht, hu, hh, hx,
                               hubl_c, hubl_a, hubl_b, k, ytmp, ynew, rtol, atol, scale)
    _step(t, y, hi, mode, arriving, p, cd, cf, ku, held, ht, hu, hh, hx, hubl_c, hubl_a, hubl_b,
          k, ytmp, ynew, rtol, atol, False)
    return hi, 1 + work


@njit(cache=True, inline="always")
def _attempt(t, y, h, mode, arriving, p, cd, cf, ku, held, ht, hu, hh, hx, hubl_c, hubl_a, hubl_b, k, ytmp, ynew,
             rtol, atol, scale, fresh):
    """One step of size h from (t, y), cut at the first event inside it (``fresh`` as for
    :func:`_step`). Returns (the error norm, whether an event ends the step, the step taken, the
    steps tried); ``ynew`` holds the state at its end (to be used only when the error norm is <= 1)."""
    err = _step(t, y, h, mode, arriving, p, cd, cf, ku, held, ht, hu, hh, hx, hubl_c, hubl_a, hubl_b,
                k, ytmp, ynew, rtol, atol, fresh)
    if not (err <= 1.0):
        return err, False, h, 1
    g1 = _event(ynew, mode, arriving, t + h, p, cd, cf, ku, held, ht, hu, hh, hx, hubl_c, hubl_a, hubl_b, scale)
    if g1 > 0:   # locate the first event by regula falsi (Illinois) on the step size
        h_acc, w = _locate_event(t, y, h, g1, mode, arriving, p, cd, cf, ku, held, ht, hu, hh, hx, hubl_c,
                                 hubl_a, hubl_b, k, ytmp, ynew, rtol, atol, scale)
        return err, True, h_acc, 1 + w
    return err, False, h, 1


@njit(cache=True, inline="always")
def _accept(y, ynew, k, fired, arriving, p):
    """y = ynew, a full deposit's drift above the capacity spilled (:func:`clip_to_capacity`);
    returns ``fresh`` for the next step (:func:`_step`). First same as last: a step's seventh stage
    is f(t + h, ynew) exactly (the seventh row of _A is _B), so it is the next step's first, unless
    an event cut the step (its stages are the locating step's) or the clip changed y."""
    for i in range(N_STATE):
        y[i] = ynew[i]
    if not fired:
        for i in range(N_STATE):
            k[0, i] = k[6, i]
    if (arriving == FULL or arriving == SPILLING) and clip_to_capacity(y, p):
        return True
    return fired


@njit(cache=True, inline="always")
def _record_peaks(t_old, t, d_old, y, out, cap, cd, cf, ku):
    """Keep the largest deflection (and the barrier's work there) and force of an accepted step;
    True when this step crossed the capacity first (its time interpolated into ``out[CAP_T]``)."""
    fb = barrier_force(y[0], y[3], cd, cf, ku)
    if y[0] > out[PEAK_D]:
        out[PEAK_D] = y[0]
        out[WB_PEAK] = y[4]
    if fb > out[PEAK_F]:
        out[PEAK_F] = fb
    if out[CAP_T] != out[CAP_T] and y[0] >= cap:
        out[CAP_T] = t_old + (t - t_old) * (cap - d_old) / (y[0] - d_old) if y[0] > d_old else t
        return True
    return False


@njit(cache=True, inline="always")
def _after_event(t, y, mode, arriving, p, cd, cf, ku, held, ht, hu, hh, hx, hubl_c, hubl_a, hubl_b):
    """What a located event changes: the inflow spent, the deposit stopped (v = 0), or a held
    deposit letting go. Returns (mode, arriving); ``y`` is changed in place."""
    if inflowing(arriving) and y[ARRIVED] >= p[VOLUME] * (1 - 1e-12):
        y[2] = min(y[2], p[VOLUME])
        y[ARRIVED] = p[VOLUME]
        arriving = after_inflow(y, arriving)
    else:
        arriving = fill_state(t, y, arriving, p, held, ht, hu, hh, hx)
    if mode != 0 and -mode * y[1] >= -1e-12:
        y[1] = 0.0
        mode = 0
    if mode == 0:
        mode = next_mode(t, y, arriving, p, cd, cf, ku, held, ht, hu, hh, hx, hubl_c, hubl_a, hubl_b)
    if not inflowing(arriving):
        arriving = spill_state(y, arriving, mode, p)
    return mode, arriving


@njit(cache=True, inline="always")
def _idle(p, held, ht, hu, hh, hx):
    """Nothing arrives (no approach velocity or flow area): no impact."""
    u0, h0, hw0 = inflow(0.0, p, held, ht, hu, hh, hx)
    if held == CONSTANT:
        return u0 <= 0 or hw0 <= 0 or h0 <= 0
    return p[KU] <= 0 or p[KH] <= 0


@njit(cache=True, inline="always")
def _inflow_ends(t, y, mode, arriving, p, cd, cf, ku, held, ht, hu, hh, hx, hubl_c, hubl_a, hubl_b):
    """Nothing arrives from t on: the retained volume is at most the volume. Returns the mode and
    the arriving state (DONE, or SPILLING from a full barrier springing back)."""
    y[2] = min(y[2], p[VOLUME])
    y[ARRIVED] = min(y[ARRIVED], p[VOLUME])
    arriving = after_inflow(y, arriving)
    if mode == 0:
        mode = next_mode(t, y, arriving, p, cd, cf, ku, held, ht, hu, hh, hx, hubl_c, hubl_a, hubl_b)
    return mode, spill_state(y, arriving, mode, p)


@njit(cache=True, inline="always")
def _settled(t, y, mode, arriving, until, v_rest, rest_time, p, cd, cf, ku, held, ht, hu, hh, hx, hubl_c,
             hubl_a, hubl_b, dy, fresh):
    """After an accepted step: PAST_PEAK (``until`` = 1 and past the peak with nothing arriving),
    AT_REST (nothing arriving, slow and staying slow), or -1 to go on; and whether ``dy`` is still
    to be evaluated. ``dy`` holds f(t, y) unless ``fresh`` (then it is evaluated where needed)."""
    if until == 1 and not inflowing(arriving) and y[1] <= 0:
        return PAST_PEAK, fresh
    if not inflowing(arriving) and mode != 0:
        # frictionless or slipping with nothing arriving: at rest once slow and staying slow
        if fresh:
            rhs(t, y, mode, arriving, p, cd, cf, ku, held, ht, hu, hh, hx, hubl_c, hubl_a, hubl_b, dy)
        if abs(y[1]) < v_rest and abs(dy[1]) * rest_time < v_rest:
            return (AT_REST if until == 0 else PAST_PEAK), False
        return -1, False
    return -1, fresh


@njit(cache=True, inline="always")
def _after_step(t, y, mode, arriving, fired, fresh, duration, until, v_rest, rest_time, p, cd, cf, ku, held, ht, hu,
                hh, hx, hubl_c, hubl_a, hubl_b, k):
    """What an accepted step changes: the event that ended it (the inflow spent, v = 0, or the held
    deposit let go), or the end of the hydrograph; then whether the sample is done. Returns (mode,
    arriving, PAST_PEAK or AT_REST when done, else -1, whether k[0] is to be evaluated); ``y`` is
    changed in place. ``fresh`` as for :func:`_step`: False when k[0] holds f(t, y) before it."""
    was_mode, was_arriving, was_state = mode, arriving, (y[0], y[1], y[2], y[3])
    if fired:
        was = mode
        mode, arriving = _after_event(t, y, mode, arriving, p, cd, cf, ku, held, ht, hu, hh, hx, hubl_c,
                                      hubl_a, hubl_b)
        if until == 1 and not inflowing(arriving) and was > 0 and mode <= 0:
            return mode, arriving, PAST_PEAK, True    # after inflow no energy enters: this peak is the largest
    elif inflowing(arriving) and t >= duration:
        mode, arriving = _inflow_ends(t, y, mode, arriving, p, cd, cf, ku, held, ht, hu, hh, hx, hubl_c, hubl_a,
                                      hubl_b)
    if mode != was_mode or arriving != was_arriving or (y[0], y[1], y[2], y[3]) != was_state:
        fresh = True     # (the right-hand side reads only these states)
    done, fresh = _settled(t, y, mode, arriving, until, v_rest, rest_time, p, cd, cf, ku, held, ht, hu, hh, hx,
                           hubl_c, hubl_a, hubl_b, k[0], fresh)
    return mode, arriving, done, fresh


@njit(cache=True)
def integrate(p, cd, cf, ku, cap, held, ht, hu, hh, hx, hubl_c, hubl_a, hubl_b, duration, t_max, max_step,
              rtol, atol, until, stop_at_capacity, v_rest, rest_time, max_steps, y, out):
    """One sample from t = 0 to rest, past its peak (``until`` = 1), capacity (when asked) or t_max.

    ``y`` (N_STATE) receives the final state, ``out`` (N_OUT) the peaks, times and outcome."""
    k, ytmp, ynew = np.zeros((7, N_STATE)), np.zeros(N_STATE), np.zeros(N_STATE)
    scale = np.array([max(p[RHO] * G * p[VOLUME], 1.0), 1e-3])      # newtons, m/s
    y[:] = 0.0
    out[:] = 0.0
    out[CAP_T] = math.nan
    t = 0.0
    arriving = FILLING
    if _idle(p, held, ht, hu, hh, hx):
        out[STATUS] = AT_REST            # nothing arrives: no impact
        return
    mode = next_mode(t, y, arriving, p, cd, cf, ku, held, ht, hu, hh, hx, hubl_c, hubl_a, hubl_b)
    h = min(1e-3, max_step)
    steps = 0
    work = 0
    status = T_MAX
    fresh = True                          # k[0] is to be evaluated (see _step)
    while t < t_max:
        if not inflowing(arriving) and mode == 0:
            status = AT_REST              # held with nothing arriving: at rest for good
            break
        end = t_max if not inflowing(arriving) else min(t_max, duration)
        h = min(h, max_step, end - t)
        if h <= 1e-14 * max(1.0, t):
            if inflowing(arriving) and t >= duration:    # the hydrograph has ended before the volume
                mode, arriving = _inflow_ends(t, y, mode, arriving, p, cd, cf, ku, held, ht, hu, hh, hx, hubl_c,
                                              hubl_a, hubl_b)
                h = min(1e-3, max_step)
                fresh = True
                continue
            if end < t_max or t < t_max * (1 - 1e-12):    # the step collapsed before the end: too stiff
                status = FAILED
            break
        err, fired, h_acc, tried = _attempt(t, y, h, mode, arriving, p, cd, cf, ku, held, ht, hu, hh, hx, hubl_c,
                                            hubl_a, hubl_b, k, ytmp, ynew, rtol, atol, scale, fresh)
        work += tried
        steps += 1
        if steps > max_steps:
            status = FAILED
            break
        if not (err <= 1.0):              # rejected (or NaN): smaller step; a retry from (t, y) keeps k[0]
            h, fresh = h * (max(0.2, 0.9 * err ** -0.2) if err == err else 0.2), False
            continue
        d_old, t_old, t = y[0], t, t + h_acc     # accept ynew at t + h_acc
        fresh = _accept(y, ynew, k, fired, arriving, p)
        if _record_peaks(t_old, t, d_old, y, out, cap, cd, cf, ku) and stop_at_capacity:
            status = CAPACITY
            break
        mode, arriving, done, fresh = _after_step(t, y, mode, arriving, fired, fresh, duration, until, v_rest,
                                                  rest_time, p, cd, cf, ku, held, ht, hu, hh, hx, hubl_c, hubl_a,
                                                  hubl_b, k)
        if done >= 0:
            status = done
            break
        # next step size from the error of the accepted one
        if not fired:
            h = h * min(5.0, max(0.2, 0.9 * err ** -0.2)) if err > 0 else h * 5.0
        else:   # a new stretch starts where the force balance has just changed: a step of the same order
            h = max(h_acc, 1e-6)
    out[T_END], out[STATUS], out[STEPS], out[MODE], out[WORK] = t, status, steps, mode, work


@njit(cache=True, parallel=True)
def integrate_batch(params, cd, cf, ku, cap, held, ht, hu, hh, hx, hubl_c, hubl_a, hubl_b, duration, t_max,
                    max_step, rtol, atol, until, stop_at_capacity, v_rest, rest_time, max_steps, y, out):
    """:func:`integrate` for every row of ``params``, in parallel."""
    for i in prange(params.shape[0]):
        integrate(params[i], cd, cf, ku, cap, held, ht, hu, hh, hx, hubl_c, hubl_a, hubl_b, duration, t_max,
                  max_step, rtol, atol, until, stop_at_capacity, v_rest, rest_time, max_steps, y[i], out[i])

