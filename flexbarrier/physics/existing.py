"""The report's "existing approaches" (Section 2): lumped mass and Wartmann & Salzmann.

References
----------
.. [1] Sun, H.W. & Law, R.P.H. (2015). A Preliminary Study on Impact of Landslide
   Debris on Flexible Barriers. GEO Report No. 309, Geotechnical Engineering Office,
   Hong Kong.
.. [2] Wartmann, S. & Salzmann, H. (2002). Debris flow and floating tree impacts on
   flexible barriers. Proc. Conf. Natural Terrain, Hong Kong.
"""

from __future__ import annotations

import numpy as np

from ._common import NO_LIMIT, VOLUME, MechanismResult, outside_flow_domain, scalar_or_array

__all__ = ["lumped_mass_energy", "lumped_mass", "wartmann_salzmann"]


def lumped_mass_energy(volume, density, velocity):
    r"""Kinetic energy of the whole active mass, eq. 2.1 of [1]_.

    Parameters
    ----------
    volume : array_like
        Total active volume of the landslide debris, V [m^3].
    density : array_like
        Bulk density of the debris, rho [kg/m^3].
    velocity : array_like
        Approach velocity, U [m/s].

    Returns
    -------
    float or ndarray
        :math:`E_B = \rho V U^2 / 2` [J]. This is also the upper bound that the
        report puts on every other mechanism (Section 6.1, below eq. 6.13).

    Examples
    --------
    Appendix A.1 of [1]_ (300 m^3 at 1800 kg/m^3 and 9 m/s):

    >>> round(lumped_mass_energy(300.0, 1800.0, 9.0) / 1e3)
    21870

    The report prints 12,150 kJ, having left the density out (docs/errata.md, E1).
    """
    volume, density, velocity = np.broadcast_arrays(volume, density, velocity)
    energy = 0.5 * density * volume * velocity**2  # Eq. (2.1) of [1]
    bad = outside_flow_domain(volume, density, velocity)
    return scalar_or_array(energy if bad is None else np.where(bad, np.nan, energy))


def lumped_mass(volume, density, velocity) -> MechanismResult:
    """Eq. 2.1 as a :class:`MechanismResult` (no duration, no run-up height)."""
    energy = np.asarray(lumped_mass_energy(volume, density, velocity))
    return MechanismResult(
        energy=scalar_or_array(energy),
        duration=scalar_or_array(np.full(energy.shape, np.nan)),
        runup_height=None,
        limit=scalar_or_array(np.zeros(energy.shape, dtype=np.int8)),
    )


def wartmann_salzmann(volume, density, velocity, discharge, duration=4.0) -> MechanismResult:
    r"""Energy of the debris passing the barrier during the interaction time, eq. 2.2.

    Parameters
    ----------
    volume : array_like
        Total active volume V [m^3]; it limits the interaction time to V/Q0 as
        eq. 6.12 limits the other mechanisms.
    density : array_like
        Bulk density rho [kg/m^3].
    velocity : array_like
        Approach velocity U [m/s].
    discharge : array_like
        Discharge rate Q [m^3/s], > 0.
    duration : array_like, default 4.0
        Duration of 'effective' interaction T_s [s]; Wartmann & Salzmann [2]_
        recommend 4 s.

    Returns
    -------
    MechanismResult
        ``energy`` :math:`\rho Q T U^2 / 2` [J] with :math:`T = \min(T_s, V/Q)`,
        ``duration`` T [s], ``runup_height`` None, ``limit`` 1 ("volume") where
        V/Q < T_s.

    Examples
    --------
    Appendix A.1 of [1]_: 1800 kg/m^3, 13.5 m^3/s, 4 s, 9 m/s gives 3936.6 kJ
    (printed as 3,936 kJ; docs/errata.md, E2).

    >>> r = wartmann_salzmann(300.0, 1800.0, 9.0, 13.5)
    >>> round(float(r.energy) / 1e3, 1), float(r.duration)
    (3936.6, 4.0)
    """
    volume, density, velocity, discharge, duration = np.broadcast_arrays(
        volume, density, velocity, discharge, duration
    )
    with np.errstate(divide="ignore"):
        volume_time = volume / discharge  # V/Q0, eq. 6.12 of [1]
    bad = outside_flow_domain(volume, density, velocity, discharge)
    if bad is not None:
        volume_time = np.where(bad, np.nan, volume_time)
    t = np.minimum(duration, volume_time)
    energy = 0.5 * density * discharge * t * velocity**2  # Eq. (2.2) of [1]
    limit = np.where(volume_time < duration, VOLUME, NO_LIMIT).astype(np.int8)
    return MechanismResult(
        scalar_or_array(energy), scalar_or_array(t), None, scalar_or_array(limit)
    )
