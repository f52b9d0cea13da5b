"""Pile-up deposition mechanism, Section 6.1 of GEO Report No. 309.

The approaching debris (discharge Q0, velocity U0) presses with a constant force F_A
(eq. 6.3/6.4) on a deposit that grows as V_D = Q0 t (6.5) and whose net basal
resistance F_D = (mu cos(theta) - sin(theta)) rho g Q0 t (6.6) rises with it. The
barrier takes the rate of energy (6.10)

    e_k(t) = (F_A - F_D) Delta_t = e_A (1 - t / T_s),   e_A = rho Q0 U0^2 / 2,

until F_D reaches F_A at T_s (6.11), so that E_B = e_A T_s / 2 (6.13). Both pressure
forms are one formula: the Hübl et al. (2009) force 6.3b is the Lo (2000) force 6.3a
with the Froude-dependent coefficient gamma_H = 5 Fr^-1.2 (:func:`hubl2009_coefficient`).

Limits (Section 6.1): the duration never exceeds V/Q0 (6.12) -- when it binds the
energy is the integral of 6.10 up to V/Q0, not the uncapped closed form -- and the
energy never exceeds the lumped mass rho V U0^2 / 2. Where mu cos(theta) - sin(theta)
<= 0 the deposit never holds: the impact lasts until the debris is spent (V/Q0) and
the lumped mass bounds the energy.

Angles: ``path_angle`` is the report's theta in eqs. 6.2-6.13, the inclination of the
channel bed behind the barrier (0 deg in Appendix A.2 and Table B1).

References
----------
.. [1] Sun, H.W. & Law, R.P.H. (2015). GEO Report No. 309, Hong Kong.
.. [2] Lo, D.O.K. (2000). Review of Natural Terrain Landslide Debris-resisting
   Barrier Design. GEO Report No. 104, Hong Kong.
.. [3] Hübl, J., Suda, J., Proske, D., Kaitna, R. & Scheidl, C. (2009). Debris flow
   impact estimation. Proc. 11th Int. Symp. on Water Management and Hydraulic
   Engineering, Ohrid, 137-148.
"""

from __future__ import annotations

import numpy as np

from ._common import (
    LUMPED_MASS,
    NO_LIMIT,
    VOLUME,
    G,
    MechanismResult,
    fill_doc,
    finish,
    prepare_flow,
    scalar_or_array,
    tan_deg,
)
from ._common import floats as _floats

# _pileup adds the booleans (V/Q0 < T_s) + (no net resistance) to make these codes.
if (VOLUME, LUMPED_MASS) != (1, 2):  # pragma: no cover
    raise ImportError("pile-up limit codes must be VOLUME = 1, LUMPED_MASS = 2")

__all__ = [
    "net_resistance_factor",
    "impact_force_lo2000",
    "impact_force_hubl2009",
    "impact_force_hubl2009_discharge",
    "hubl2009_coefficient",
    "hubl2009_pressure",
    "pileup_energy_rate",
    "pileup_lo2000",
    "pileup_hubl2009",
]


def net_resistance_factor(basal_friction_angle, path_angle):
    r"""Net basal resistance per unit deposit weight, :math:`\mu\cos\theta - \sin\theta`.

    Eq. 6.2 of [1]_ divided by :math:`\rho g V_D`. Zero or negative on a channel
    steeper than the friction angle: the deposit gives no net resistance.

    Parameters
    ----------
    basal_friction_angle : array_like
        Friction angle phi of the deposit on the channel bed [deg]; mu = tan(phi).
    path_angle : array_like
        Inclination theta of the channel bed behind the barrier [deg].
    """
    return _net_resistance(tan_deg(basal_friction_angle), np.deg2rad(path_angle))


def _net_resistance(mu, theta):
    """mu cos(theta) - sin(theta) of a friction coefficient and an angle in radians (eq. 6.2);
    the one place the expression is written (the solvers pass a tan they have computed)."""
    return mu * np.cos(theta) - np.sin(theta)  # Eq. (6.2) of [1]


def hubl2009_pressure(density, velocity, depth):
    r"""Force per unit flow area of the Hübl et al. (2009) form, :math:`5 \rho (g h_0)^{0.6} U_0^{0.8}` [Pa].

    Eq. 6.3b of [1]_ divided by the flow area h0 w: finite (zero) at U0 = 0, where the
    equivalent coefficient :func:`hubl2009_coefficient` is infinite. The Section 7 model applies
    it to the relative velocity of the arriving debris.

    >>> round(hubl2009_pressure(1800.0, 9.0, 0.5) / 1e3, 2)   # A.2: 203.29 kN over 1.5 m^2
    135.53
    """
    return scalar_or_array(np.asarray(density, dtype=float) * _hubl_depth_term(depth)
                           * np.power(velocity, HUBL_VELOCITY_EXPONENT))  # Eq. (6.3b) of [1], per unit h0 w


@fill_doc
def impact_force_lo2000(density, velocity, discharge, pressure_coefficient=1.0):
    r"""Compaction force of the approaching debris, Lo (2000) form, eq. 6.4a (= 6.3a).

    Parameters
    ----------
    %(density velocity discharge)s
    pressure_coefficient : array_like, default 1.0
        Dynamic pressure coefficient gamma [-].

    Returns
    -------
    float or ndarray
        :math:`F_A = \gamma \rho Q_0 U_0 = \gamma \rho h_0 w U_0^2` [N].

    Examples
    --------
    Table B1 of [1]_, column [E]: 218.70 kN.

    >>> round(impact_force_lo2000(1800.0, 9.0, 13.5) / 1e3, 2)
    218.7
    """
    return scalar_or_array(
        np.multiply(pressure_coefficient, np.multiply(density, np.multiply(discharge, velocity)))
    )  # Eq. (6.4a) of [1]


def hubl2009_coefficient(velocity, depth):
    r"""Pressure coefficient equivalent to the Hübl et al. (2009) force, :math:`5\,Fr^{-1.2}`.

    Eq. 6.3b of [1]_ is eq. 6.3a with :math:`\gamma = 5 g^{0.6} h_0^{0.6} U_0^{-1.2}`
    (the bracket in 6.3b), i.e. :math:`5 Fr^{-1.2}` with :math:`Fr = U_0/\sqrt{g h_0}`.

    Parameters
    ----------
    velocity : array_like
        Approach velocity U0 [m/s]; infinite coefficient at U0 = 0.
    depth : array_like
        Approach flow depth h0 [m].
    """
    with np.errstate(divide="ignore"):
        return scalar_or_array(_hubl_depth_term(depth) * np.asarray(velocity, dtype=float) ** -1.2)


#: Eq. 6.3b of [1] as F = HUBL_FACTOR rho h0 w h0^HUBL_DEPTH_EXPONENT U0^HUBL_VELOCITY_EXPONENT:
#: the one place its constants are written (the compiled dynamic core takes them from here).
HUBL_DEPTH_EXPONENT = 0.6
HUBL_VELOCITY_EXPONENT = 0.8
HUBL_FACTOR = 5.0 * G ** HUBL_DEPTH_EXPONENT  # 5 g^0.6, Eq. (6.3b) of [1]


def _hubl_depth_term(depth):
    """5 (g h0)^0.6, the depth factor of eq. 6.3b."""
    return HUBL_FACTOR * np.asarray(depth, dtype=float) ** HUBL_DEPTH_EXPONENT  # Eq. (6.3b) of [1]


@fill_doc
def impact_force_hubl2009(density, velocity, depth, width):
    r"""Compaction force of the approaching debris, Hübl et al. (2009) form, eq. 6.3b.

    Parameters
    ----------
    %(density velocity depth width)s

    Returns
    -------
    float or ndarray
        :math:`F_A = 5 \rho g^{0.6} w h_0^{1.6} U_0^{0.8}` [N], equal to eq. 6.4b,
        :math:`5 \rho g^{0.6} w^{0.2} h_0^{0.8} Q_0^{0.8}`, when Q0 = U0 h0 w.

    Examples
    --------
    Appendix A.2 event (9 m/s, 0.5 m, w = 13.5 / 4.5 = 3 m): 0.9295 of the Lo force.

    >>> round(impact_force_hubl2009(1800.0, 9.0, 0.5, 3.0) / 1e3, 1)
    203.3
    """
    return scalar_or_array(np.asarray(hubl2009_pressure(density, velocity, depth))
                           * np.multiply(width, depth))  # Eq. (6.3b) of [1]


def impact_force_hubl2009_discharge(density, velocity, depth, discharge):
    r"""Eq. 6.3b written with the discharge, :math:`F_A = 5 g^{0.6} \rho Q_0 h_0^{0.6} U_0^{-0.2}` [N].

    The same force as :func:`impact_force_hubl2009` with w = Q0 / (U0 h0), in one exp and two
    logs (numpy's fractional powers cost several times more): what the probabilistic jobs evaluate
    per sample. 0 where U0 or h0 is 0 (no flow).

    >>> round(impact_force_hubl2009_discharge(1800.0, 9.0, 0.5, 13.5) / 1e3, 1)   # A.2, as above
    203.3
    """
    u, h = np.asarray(velocity, dtype=float), np.asarray(depth, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        f = (HUBL_FACTOR * np.multiply(density, discharge)
             * np.exp(HUBL_DEPTH_EXPONENT * np.log(h) + (HUBL_VELOCITY_EXPONENT - 1.0) * np.log(u)))  # Eq. (6.3b)
    return scalar_or_array(np.where((u > 0) & (h > 0), f, 0.0))


def pileup_energy_rate(t, density, velocity, discharge, basal_friction_angle,
                       path_angle=0.0, pressure_coefficient=1.0):
    r"""Rate of energy taken by the barrier at time t, eq. 6.10a.

    :math:`e_k = (\gamma\rho Q_0 U_0 - (\mu\cos\theta-\sin\theta)\rho g Q_0 t)\,U_0/(2\gamma)`
    [W]. For the Hübl form pass ``pressure_coefficient=hubl2009_coefficient(U0, h0)``
    (this is eq. 6.10b). Negative after T_s: the function does not stop the impact;
    :func:`pileup_lo2000` and :func:`pileup_hubl2009` do.
    """
    rate_a = 0.5 * np.multiply(density, discharge) * np.square(velocity)  # e_A, eq. (6.7)
    resistance = (net_resistance_factor(basal_friction_angle, path_angle) * G * np.asarray(discharge)
                  * np.asarray(t) * density)
    delta = np.asarray(velocity) / (2.0 * np.asarray(pressure_coefficient))  # Eq. (6.8a)
    return scalar_or_array(rate_a - resistance * delta)  # Eq. (6.10a) of [1]


def _pileup(flow, inv_duration):
    """Energy of 6.10 integrated to min(T_s, V/Q0), capped at the lumped mass.

    ``inv_duration`` is 1/T_s from eq. 6.11 (<= 0 where the deposit never holds).
    With y = (V/Q0)/T_s the duration is T = (V/Q0)/max(1, y) and the energy
    E = e_A T (1 - min(1, y)/2) = (rho V U0^2/2) (1 - min(1, y)/2) / max(1, y):
    this is e_A T_s/2 (6.13) when T_s binds and the integral of e_A(1 - t/T_s) to
    V/Q0 when the volume does. It needs no division by T_s, so T_s = inf
    (mu cos(theta) = sin(theta)) and T_s = 0 are exact. Where y < 0 the integral
    exceeds rho V U0^2/2, the lumped mass, which bounds it.
    """
    with np.errstate(all="ignore"):
        y = inv_duration * flow.volume_time
        stretch = np.maximum(1.0, y)
        t = flow.volume_time / stretch
        energy = flow.lumped * (1.0 - 0.5 * np.minimum(1.0, y)) / stretch
        # Bounded by the lumped mass; fmin also resolves 0 x inf (U0^2 underflowing where
        # y overflows to -inf) to the bound.
        energy = np.fmin(energy, flow.lumped)
    # Codes: VOLUME (1) where V/Q0 < T_s, LUMPED_MASS (2) where y < 0 (no net resistance).
    limit = (y < 1.0).view(np.int8) + (y < 0.0).view(np.int8)
    if flow.still is not None:  # U0 = 0: no impact at all (documented in the public functions)
        energy = np.where(flow.still, 0.0, energy)
        t = np.where(flow.still, 0.0, t)
        limit = np.where(flow.still, NO_LIMIT, limit).astype(np.int8)
    shape = np.broadcast_shapes(flow.shape, np.shape(inv_duration))
    return MechanismResult(*finish(shape, energy, t, None, limit))


def _pileup_lo2000(flow, velocity, resistance, pressure_coefficient):
    """Kernel of :func:`pileup_lo2000` taking the flow and mu cos(theta) - sin(theta) precomputed."""
    with np.errstate(all="ignore"):
        inv_duration = resistance * (G / pressure_coefficient) / velocity  # 1 / eq. (6.11a)
    return _pileup(flow, inv_duration)


def _pileup_hubl2009(flow, velocity, depth, resistance):
    """Kernel of :func:`pileup_hubl2009` taking the flow and mu cos(theta) - sin(theta) precomputed."""
    with np.errstate(all="ignore"):
        # 1 / eq. (6.11b): (mu cos - sin) g^0.4 U0^0.2 / (5 h0^0.6), as one power
        # (U0/h0^3)^0.2 taken through exp/log, which numpy vectorises faster than pow.
        inv_duration = resistance * (G**0.4 / 5.0) * np.exp(0.2 * np.log(velocity / (depth * depth * depth)))
    return _pileup(flow, inv_duration)


@fill_doc
def pileup_lo2000(volume, density, velocity, discharge, basal_friction_angle,
                  path_angle=0.0, pressure_coefficient=1.0) -> MechanismResult:
    r"""Pile-up mechanism with the Lo (2000) impact force: eqs. 6.11a, 6.12, 6.13a.

    Parameters
    ----------
    %(volume density velocity discharge)s
    basal_friction_angle : array_like
        Friction angle phi of the deposit on the channel bed [deg], mu = tan(phi).
    path_angle : array_like, default 0.0
        Inclination theta of the channel bed behind the barrier [deg].
    pressure_coefficient : array_like, default 1.0
        Dynamic pressure coefficient gamma [-], > 0.

    Returns
    -------
    MechanismResult
        ``energy`` E_B [J], ``duration`` T [s], ``runup_height`` None and ``limit``
        ("volume" where V/Q0 < T_s, "lumped-mass" where the energy reached
        rho V U0^2/2, which happens only where mu cos(theta) - sin(theta) < 0).

    Notes
    -----
    :math:`T_s = \gamma U_0 / ((\mu\cos\theta - \sin\theta) g)` (6.11a),
    :math:`T = \min(T_s, V/Q_0)` (6.12),
    :math:`E_B = \int_0^T e_k\,dt`, which is
    :math:`\gamma\rho Q_0 U_0^3 / (4(\mu\cos\theta-\sin\theta) g)` (6.13a) when
    :math:`T = T_s`, and never more than :math:`\rho V U_0^2/2`.

    Where :math:`\mu\cos\theta - \sin\theta \le 0` the result is finite:
    T = V/Q0 and E_B = rho V U0^2/2. At U0 = 0 there is no impact: E_B = 0, T = 0.
    All results are finite for V, rho, Q0, gamma > 0 and U0 >= 0.

    Examples
    --------
    Appendix A.2 of [1]_ (T_s = 4.7 s, E_B = 2,322 kJ; the report prints 2,323 kJ,
    docs/errata.md, E5; Table B1 prints 4.72 s and 2322 kJ):

    >>> r = pileup_lo2000(300.0, 1800.0, 9.0, 13.5, 11.0, 0.0)
    >>> round(float(r.duration), 2), round(float(r.energy) / 1e3)
    (4.72, 2322)
    """
    volume, density, velocity, discharge = _floats(volume, density, velocity, discharge)
    return _pileup_lo2000(prepare_flow(volume, density, velocity, discharge), velocity,
                          net_resistance_factor(basal_friction_angle, path_angle),
                          np.asarray(pressure_coefficient, dtype=float))


@fill_doc
def pileup_hubl2009(volume, density, velocity, depth, discharge, basal_friction_angle,
                    path_angle=0.0) -> MechanismResult:
    r"""Pile-up mechanism with the Hübl et al. (2009) impact force: 6.11b, 6.12, 6.13b.

    Parameters
    ----------
    %(volume density velocity depth discharge)s
    basal_friction_angle : array_like
        Friction angle phi of the deposit on the channel bed [deg].
    path_angle : array_like, default 0.0
        Inclination theta of the channel bed behind the barrier [deg].

    Returns
    -------
    MechanismResult
        As :func:`pileup_lo2000`.

    Notes
    -----
    :math:`T_s = 5 h_0^{0.6} / ((\mu\cos\theta-\sin\theta) g^{0.4} U_0^{0.2})` (6.11b);
    :math:`E_B = 5\rho Q_0 h_0^{0.6} U_0^{1.8} / (4(\mu\cos\theta-\sin\theta) g^{0.4})`
    (6.13b) when T_s binds; the limits are those of :func:`pileup_lo2000`. The
    width enters only through Q0 = U0 h0 w.

    Examples
    --------
    Appendix A.2 event: gamma_H = 5 Fr^-1.2 = 0.9295, so 0.9295 x 2322.5 kJ.

    >>> r = pileup_hubl2009(300.0, 1800.0, 9.0, 0.5, 13.5, 11.0, 0.0)
    >>> round(float(r.duration), 2), round(float(r.energy) / 1e3, 1)
    (4.39, 2158.8)
    """
    volume, density, velocity, depth, discharge = _floats(volume, density, velocity, depth, discharge)
    return _pileup_hubl2009(prepare_flow(volume, density, velocity, discharge), velocity, depth,
                            net_resistance_factor(basal_friction_angle, path_angle))
