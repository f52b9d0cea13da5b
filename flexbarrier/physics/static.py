r"""The static load of the debris retained behind a barrier (issue 16; not in the report's 7.5).

The report's balance of forces (7.5) has the impact force of the arriving debris, the basal
resistance of the deposit and the barrier's reaction, but not the pressure of the deposit
itself. Measurements say that pressure governs the load on a full barrier: the total force is
hydrostatic on a full barrier in a small-scale flume (Huo et al. 2025, V6 of
``shared/validation``), it builds up during the impact (Song et al. 2019, V4), and the report
(Sections 3, 6.1) notes that for most of an impact the load is "contributed mainly by static
pressure of the deposit". Here the deposit is a wedge against the barrier:

    h_dep = min( sqrt(2 (V_d / w_b) tan(theta_d + alpha)), H_B )         (wedge, as eq. 6.18)
    F_s   = 1/2 K rho g h_dep^2 w_b                                       (earth pressure)

with V_d the retained volume, w_b the barrier width, theta_d the deposit surface angle (from the
horizontal, rising toward the barrier), alpha the path angle, H_B the barrier height and K the
earth-pressure coefficient (K = 1: hydrostatic at the bulk density). The wedge is the run-up
deposit of eq. 6.18 with the retained volume in place of U0 h0 T w; below the cap,
F_s = K rho g V_d tan(theta_d + alpha) whatever the width.

Examples
--------
A full 5 m x 3 m barrier at K = 1 (the A.2 event, issue 16): 1/2 x 1800 x 9.81 x 5^2 x 3.

>>> round(static_load(300.0, 1800.0, 3.0, 11.0, 0.0, 5.0, 1.0) / 1e3, 1)
662.2
"""

from __future__ import annotations

import numpy as np

from ._common import G, scalar_or_array, tan_deg

__all__ = ["deposit_height", "static_load", "STATIC_LOADS"]

#: ``[model] static_load``: how the retained deposit loads the barrier.
STATIC_LOADS = ("earth", "hydrostatic", "none")


def deposit_height(volume, width, deposit_angle, path_angle=0.0, barrier_height=np.inf):
    r"""Height against the barrier of a wedge of retained debris [m].

    Parameters
    ----------
    volume : array_like
        Retained volume V_d [m^3], >= 0.
    width : array_like
        Barrier width w_b [m], > 0.
    deposit_angle : array_like
        Inclination of the deposit surface from the horizontal, rising toward the barrier [deg].
    path_angle : array_like, default 0
        Inclination of the channel bed behind the barrier, alpha [deg].
    barrier_height : array_like, default inf
        The deposit cannot stand higher than the barrier [m]; what would stand higher overtops.

    Returns
    -------
    float or ndarray
        :math:`h = \min(\sqrt{2 (V_d/w_b) \tan(\theta_d + \alpha)}, H_B)` [m]; NaN where the
        width is not > 0 or the volume is negative.

    Examples
    --------
    The A.2 volume against a 3 m wide barrier, wedge at 11 deg: 6.24 m, so a 5 m barrier is full.

    >>> round(deposit_height(300.0, 3.0, 11.0), 2), deposit_height(300.0, 3.0, 11.0, 0.0, 5.0)
    (6.24, 5.0)
    """
    v, w = np.asarray(volume, dtype=float), np.asarray(width, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        h = np.sqrt(2.0 * v / w * tan_deg(np.add(deposit_angle, path_angle)))
        h = np.minimum(h, barrier_height)
        h = np.where((w > 0) & (v >= 0), h, np.nan)
    return scalar_or_array(h)


def static_load(volume, density, width, deposit_angle, path_angle=0.0, barrier_height=np.inf,
                earth_pressure_coefficient=1.0):
    r"""Earth pressure of the retained deposit on the barrier, F_s = 1/2 K rho g h^2 w_b [N].

    Parameters
    ----------
    volume, width, deposit_angle, path_angle, barrier_height : array_like
        As for :func:`deposit_height`.
    density : array_like
        Bulk density rho [kg/m^3].
    earth_pressure_coefficient : array_like, default 1
        K [-]: 1 is hydrostatic at the bulk density (V6); docs/decisions.md gives the range.

    Returns
    -------
    float or ndarray
        F_s [N] (NaN where :func:`deposit_height` is NaN).

    Examples
    --------
    Half the hydrostatic load at K = 0.5 (issue 16: 331 kN):

    >>> round(static_load(300.0, 1800.0, 3.0, 11.0, 0.0, 5.0, 0.5) / 1e3, 1)
    331.1
    """
    h = np.asarray(deposit_height(volume, width, deposit_angle, path_angle, barrier_height))
    return scalar_or_array(0.5 * np.multiply(earth_pressure_coefficient, density) * G * h * h
                           * np.asarray(width, dtype=float))
