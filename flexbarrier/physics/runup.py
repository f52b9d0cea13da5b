"""Run-up deposition mechanism, Section 6.2 of GEO Report No. 309.

Arriving debris runs up a wedge of stationary deposit that grows by continuity
(6.15, 6.18), losing energy to height and ramp friction (6.14), so that the rate of
energy reaching the barrier falls as the square root of time (6.16):

    e_B(t) = e_0 - K sqrt(t),   e_0 = rho Q0 U0^2 / 2,
    K = rho g Q0 (sin(theta) + mu cos(theta)) / cos(theta + alpha)
        * sqrt(2 U0 h0 / tan(theta + alpha)).

The impact ends at T_s where e_B = 0 (6.17), at V/Q0 when the debris is spent (6.12,
6.17) or, for a barrier lower than the run-up, at T_f when the deposit reaches the
barrier height H_B (6.22). With T the earliest of these, the energy is the integral
of 6.16 up to T,

    E_B = e_0 T (1 - (2/3) sqrt(T / T_s)),

which is 6.19 (e_0 T_s / 3) when T_s binds, 6.23 when T_f does, and the V/Q0-limited
energy otherwise (the bound printed after 6.19 and 6.20 is off by cos^2(theta+alpha):
docs/errata.md, E7).

Angles: theta is ``deposit_angle`` (the inclination of the deposit surface), alpha is
``path_angle`` (the debris path behind the barrier), mu = tan(``ramp_friction_angle``),
the friction of the moving sheet on the ramp (0 gives 6.20, 6.21 and 6.24).

References
----------
.. [1] Sun, H.W. & Law, R.P.H. (2015). GEO Report No. 309, Hong Kong.
"""

from __future__ import annotations

import numpy as np

from ._common import (
    BARRIER_HEIGHT,
    NO_LIMIT,
    VOLUME,
    G,
    MechanismResult,
    fill_doc,
    finish,
    floats,
    prepare_flow,
    scalar_or_array,
    tan_deg,
)

__all__ = [
    "energy_height",
    "runup_loss_factor",
    "runup_deposit_height",
    "runup_energy_rate",
    "runup_impact_velocity",
    "runup",
]


def energy_height(velocity):
    r"""Maximum vertical run-up distance by conservation of energy, :math:`U_0^2/2g`.

    The height that Appendix A of [1]_ uses to size the barrier (A.1 and A.2:
    4.1 m at 9 m/s). Not the deposit height of eq. 6.18: the two differ whenever
    the ramp friction or the path angle is not zero (see :func:`runup`).

    >>> round(energy_height(9.0), 1)
    4.1
    """
    return scalar_or_array(np.square(velocity) / (2.0 * G))


def runup_loss_factor(deposit_angle, ramp_friction_angle):
    r"""Energy lost per unit rise and path length, :math:`\sin\theta + \mu\cos\theta` (6.14)."""
    theta = np.deg2rad(deposit_angle)
    return _loss(tan_deg(ramp_friction_angle), np.sin(theta), np.cos(theta))


def _loss(mu, sin_theta, cos_theta):
    """sin(theta) + mu cos(theta) (eq. 6.14): the one place it is written."""
    return sin_theta + mu * cos_theta  # Eq. (6.14) of [1]


def runup_deposit_height(t, velocity, depth, deposit_angle, path_angle=0.0):
    r"""Height of the run-up deposit at the barrier at time t, eqs. 6.18 and B.5.

    :math:`h_t = \sqrt{2 U_0 h_0 t \tan(\theta+\alpha)}` [m]: a triangular wedge
    holding the arrived volume U0 h0 t per unit width.
    """
    ramp = np.deg2rad(np.add(deposit_angle, path_angle))
    return scalar_or_array(np.sqrt(2.0 * np.multiply(velocity, depth) * np.asarray(t) * np.tan(ramp)))


def runup_impact_velocity(t, velocity, depth, deposit_angle, path_angle=0.0,
                          ramp_friction_angle=0.0):
    r"""Velocity of the debris reaching the barrier at time t, from eq. 6.16.

    :math:`U_t^2 = U_0^2 - 2 g h_t (\sin\theta + \mu\cos\theta) / \sin(\theta+\alpha)`,
    set to 0 once negative (the run-up has stopped). Eq. B.6 of [1]_ prints
    :math:`1 + \mu/\tan(\theta+\alpha)` for the last factor, which is the same only
    at alpha = 0 (docs/errata.md, E11).
    """
    ramp = np.deg2rad(np.add(deposit_angle, path_angle))
    height = runup_deposit_height(t, velocity, depth, deposit_angle, path_angle)
    with np.errstate(all="ignore"):
        u2 = np.square(velocity) - 2.0 * G * height * runup_loss_factor(
            deposit_angle, ramp_friction_angle) / np.sin(ramp)
    return scalar_or_array(np.sqrt(np.maximum(u2, 0.0)))


def runup_energy_rate(t, density, velocity, depth, discharge, deposit_angle,
                      path_angle=0.0, ramp_friction_angle=0.0):
    r"""Rate of energy reaching the barrier at time t, eq. 6.16 [W].

    :math:`e_B = e_0 - \rho g Q_0 (\sin\theta+\mu\cos\theta)\,
    \sqrt{2 U_0 h_0 t/\tan(\theta+\alpha)}\,/\cos(\theta+\alpha)`, negative after
    T_s (the function does not stop the impact; :func:`runup` does). Domain
    0 < theta + alpha < 90 deg.
    """
    ramp = np.deg2rad(np.add(deposit_angle, path_angle))
    e0 = 0.5 * np.multiply(density, discharge) * np.square(velocity)
    length = np.sqrt(2.0 * np.multiply(velocity, depth) * np.asarray(t) / np.tan(ramp))  # X, (6.15)
    loss = (G * np.multiply(density, discharge) * runup_loss_factor(deposit_angle, ramp_friction_angle)
            / np.cos(ramp) * length)
    return scalar_or_array(e0 - loss)  # Eq. (6.16) of [1]


@fill_doc
def runup(volume, density, velocity, depth, discharge, deposit_angle, path_angle,
          ramp_friction_angle, barrier_height=np.inf) -> MechanismResult:
    r"""Run-up mechanism: eqs. 6.16-6.19 (6.20/6.21 at mu = 0) and 6.22-6.24.

    Parameters
    ----------
    %(volume density velocity depth discharge)s
    deposit_angle : array_like
        Inclination theta of the deposit surface (the run-up ramp) [deg].
    path_angle : array_like
        Inclination alpha of the debris path behind the barrier [deg];
        0 <= theta + alpha < 90.
    ramp_friction_angle : array_like
        Friction angle of the moving debris on the ramp [deg]; 0 is the report's
        conservative simplification (6.20, 6.21, 6.24).
    barrier_height : array_like, default inf
        Effective barrier height H_B [m]; ``inf`` is a barrier taller than the run-up.

    Returns
    -------
    MechanismResult
        ``energy`` E_B [J]; ``duration`` T [s], the earliest of T_s (6.17), V/Q0
        and T_f (6.22); ``runup_height`` the deposit height of 6.18 at T [m]
        (equal to H_B when the barrier height binds); ``limit`` "volume" or
        "barrier-height" where that limit set T.

    Notes
    -----
    :math:`T_s = U_0^3 \sin(\theta+\alpha)\cos(\theta+\alpha) /
    (8 h_0 g^2 (\sin\theta + \mu\cos\theta)^2)` (6.17),
    :math:`T_f = H_B^2 / (2 U_0 h_0 \tan(\theta+\alpha))` (6.22),
    :math:`E_B = e_0 T (1 - \tfrac{2}{3}\sqrt{T/T_s})`, the integral of 6.16
    to T; it reduces to 6.19 at T = T_s and to 6.23 at T = T_f.

    Extremes, all finite: where sin(theta) + mu cos(theta) = 0 (theta = mu = 0)
    nothing slows the debris, T_s = inf and the volume binds (E_B = rho V U0^2/2);
    where theta + alpha = 0 with a loss factor > 0 the flat wedge stops the debris
    at once (T_s = 0, E_B = 0); at U0 = 0 there is no impact. E_B never exceeds
    rho V U0^2/2. The run-up height is neither bounded by nor bounds the energy
    height U0^2/2g when alpha > 0 (:func:`energy_height`).

    Examples
    --------
    Appendix A.2 of [1]_ with ramp friction 11 deg (2.4 s, 799 kJ, 2.0 m) and 0 deg
    (9.7 s, 3,196 kJ, 4.1 m):

    >>> r = runup(300.0, 1800.0, 9.0, 0.5, 13.5, 11.0, 0.0, 11.0)
    >>> round(float(r.duration), 1), round(float(r.energy) / 1e3), round(float(r.runup_height), 1)
    (2.4, 799, 2.1)
    >>> r = runup(300.0, 1800.0, 9.0, 0.5, 13.5, 11.0, 0.0, 0.0)
    >>> round(float(r.duration), 1), round(float(r.energy) / 1e3), round(float(r.runup_height), 1)
    (9.7, 3196, 4.1)

    (A.2 prints 2.0 m for the first height from the rounded T_s = 2.4 s; the
    unrounded T_s = 2.4357 s gives 2.064 m: docs/errata.md, E6.)
    """
    ramp = np.deg2rad(np.add(deposit_angle, path_angle))
    volume, density, velocity, depth, discharge = floats(volume, density, velocity, depth, discharge)
    return _runup(prepare_flow(volume, density, velocity, discharge), velocity, depth,
                  runup_loss_factor(deposit_angle, ramp_friction_angle),
                  np.sin(ramp), np.cos(ramp), np.tan(ramp),
                  np.asarray(barrier_height, dtype=float))


def _runup(flow, velocity, depth, loss, sin_ramp, cos_ramp, tan_ramp, barrier_height):
    """Kernel of :func:`runup` taking the flow, the loss factor and the ramp trigonometry."""
    tall = bool(np.all(np.isposinf(barrier_height)))  # no T_f to compute
    volume_time = flow.volume_time
    with np.errstate(all="ignore"):
        # 1 / eq. (6.17); where the loss factor is 0 (or its square underflows), T_s = inf
        # whatever the ramp: nothing slows the debris.
        loss2 = loss * loss
        inv_ts = (8.0 * G**2) * depth * loss2 / ((velocity * velocity * velocity) * (sin_ramp * cos_ramp))
        if np.count_nonzero(loss2) < np.size(loss2):
            inv_ts = np.where(loss2 == 0, 0.0, inv_ts)
        t_s = 1.0 / inv_ts
        t = np.minimum(t_s, volume_time)
        if not tall:
            t_f = barrier_height**2 / (2.0 * velocity * depth * tan_ramp)  # Eq. (6.22)
            t = np.minimum(t, t_f)
        # T / T_s <= 1; where T_s = 0 (inv_ts = inf) T = 0 too and 0 x inf = NaN, which
        # fmin resolves to 1 (np.where with scalars costs ten times more here).
        frac = np.fmin(1.0, t * inv_ts)
        # e0 T (1 - (2/3) sqrt(T/T_s)) with e0 T = (rho V U0^2/2) T / (V/Q0)
        energy = flow.lumped * (t / volume_time) * (1.0 - (2.0 / 3.0) * np.sqrt(frac))
        height = np.sqrt((2.0 * velocity * depth * tan_ramp) * t)  # Eq. (6.18) at T
    if tall:
        limit = (volume_time < t_s).view(np.int8) * np.int8(VOLUME)
    else:
        limit = np.where(t_f < np.minimum(t_s, volume_time), BARRIER_HEIGHT,
                         np.where(volume_time < np.minimum(t_s, t_f), VOLUME, NO_LIMIT))
        # The barrier-height case: at T_f the deposit is exactly H_B (6.22 inverts 6.18).
        height = np.where(limit == BARRIER_HEIGHT, barrier_height, height)
    if flow.still is not None:  # U0 = 0: no impact
        energy = np.where(flow.still, 0.0, energy)
        t = np.where(flow.still, 0.0, t)
        height = np.where(flow.still, 0.0, height)
        limit = np.where(flow.still, NO_LIMIT, limit)
    shape = np.broadcast_shapes(flow.shape, *(np.shape(a) for a in
                                              (depth, loss, sin_ramp, tan_ramp, barrier_height)))
    return MechanismResult(*finish(shape, energy, t, height, np.asarray(limit, dtype=np.int8)))
