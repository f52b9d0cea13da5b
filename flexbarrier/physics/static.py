r"""The static load of the debris retained behind a barrier (issues 16, 26; not in the report's 7.5).

The report's balance of forces (7.5) has the impact force of the arriving debris, the basal
resistance of the deposit and the barrier's reaction, but not the pressure of the deposit
itself. Measurements say that pressure governs the load on a full barrier (Huo et al. 2025, V6
of ``shared/validation``; Song et al. 2019, V4; the report's Sections 3 and 6.1). Here it is the
virtual work of the deposit's potential energy (issue 26), so that a barrier that deflects is
paid only what the deposit releases.

The deposit, per unit width (area A = V_d / w_b), in a vertical section with x horizontal and
downstream, the undeflected barrier face at x = 0 and the bed z = -x tan(alpha) (alpha the path
angle, the bed rising upstream):

- the bed;
- a vertical face at the barrier's deflection Delta (measured horizontally);
- a rear slope rising toward the barrier at beta from the horizontal, from a toe fixed where a
  wedge of the same volume would put it at Delta = 0: l = sqrt(2 A / c), c = tan(alpha) + tan(beta),
  so that the potential energy U(V_d, Delta) is a function of the state;
- a level top at the face height h_f(V_d, Delta) <= H_B, which re-levels as the space grows.

At Delta = 0 the deposit is the wedge h = sqrt(2 A c) (eq. 6.18's wedge on a level bed, where
c = tan(beta)); as the face moves, with the volume fixed,

    h_f = c (tan(beta) l^2 + tan(alpha) (l + Delta)^2) / (c (l + Delta) + sqrt(c tan(beta) Delta (2 l + Delta)))

(on a level bed: h_f = tan(beta) (L - sqrt(L^2 - 2 A / tan(beta))), L = l + Delta), until the top
meets the bed before the rear slope, when the deposit is a level pool on the sloping bed and
h_f = sqrt(2 A tan(alpha)) no longer falls. The static load is minus K times the derivative of
U = rho g w_b int z dA at fixed volume, which for a level-topped deposit against a vertical face
is exactly

    F_s = 1/2 K rho g h_f^2 w_b                                            (virtual work)

K is the share of the released potential energy paid to the barrier; 1 - K is dissipated inside
the deposit. What cannot stand below the barrier's top overtops: the retention capacity
V_cap(Delta) is the volume whose face height is H_B (193 m^3 at A.2's 5 m x 3 m barrier, 11 deg).

Examples
--------
A full 5 m x 3 m barrier at K = 1 (the A.2 event, issue 16): 1/2 x 1800 x 9.81 x 5^2 x 3.

>>> round(static_load(300.0, 1800.0, 3.0, 11.0, 0.0, 5.0, 1.0) / 1e3, 1)
662.2

The same deposit once the net has deflected 0.5 m: the face height falls and so does the load.

>>> round(static_load(193.0, 1800.0, 3.0, 11.0, 0.0, 5.0, 1.0, deflection=0.5) / 1e3, 1)
446.9
"""

from __future__ import annotations

import numpy as np

from ._common import G, scalar_or_array, tan_deg

__all__ = ["deposit_height", "static_load", "retention_capacity", "deposit_potential",
           "earth_pressure_coefficient", "polygon_area", "rear_angle", "STATIC_LOADS", "EARTH_PRESSURE_RULES"]

#: ``[model] static_load``: how the retained deposit loads the barrier.
STATIC_LOADS = ("earth", "hydrostatic", "none")
#: ``[model] earth_pressure_coefficient`` given by name: K from the material, per sample.
EARTH_PRESSURE_RULES = ("at-rest", "active")


def _slopes(deposit_angle, path_angle):
    """tan(beta), tan(alpha) and c = their sum, as float arrays."""
    tb = np.asarray(tan_deg(deposit_angle), dtype=float)
    ta = np.asarray(tan_deg(path_angle), dtype=float)
    return tb, ta, tb + ta


def _face_height(area, delta, tb, ta, c):
    """h_f of the level-topped deposit of ``area`` per unit width at deflection ``delta``, uncapped."""
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        toe = np.sqrt(2.0 * area / c)
        span = toe + delta
        level = c * (tb * toe ** 2 + ta * span ** 2) / (c * span + np.sqrt(c * tb * delta * (2.0 * toe + delta)))
        pool = np.sqrt(2.0 * area * ta)
        h = np.where(ta * span ** 2 >= c * toe ** 2, pool, level)
        return np.where((area > 0) & (c > 0), h, 0.0)      # c = 0: a level pool on a level bed spreads


def _capacity_area(height, delta, tb, ta, c):
    """The area per unit width whose face height is ``height`` at deflection ``delta``."""
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        toe = (height - ta * delta + np.sqrt(np.maximum(tb * delta * (2.0 * height - ta * delta), 0.0))) / c
        level = 0.5 * c * toe ** 2
        pool = np.where(ta > 0, height ** 2 / (2.0 * ta), np.inf)
        is_pool = (ta * (toe + delta) ** 2 >= c * toe ** 2) | (ta * delta > 2.0 * height)
        return np.where(is_pool, pool, np.where(c > 0, level, np.inf))


def retention_capacity(width, deposit_angle, path_angle=0.0, barrier_height=np.inf, deflection=0.0):
    r"""The volume the barrier retains before debris overtops it, V_cap(Delta) [m^3].

    The volume of the deposit (module docstring) whose face height is the barrier height, at the
    barrier's deflection; infinite without a barrier height. At Delta = 0 it is the wedge
    :math:`w_b H_B^2 / (2 (\tan\beta + \tan\alpha))`.

    Examples
    --------
    A.2's 5 m x 3 m barrier with the deposit at 11 deg (issue 26: "holds 193 m^3"):

    >>> round(retention_capacity(3.0, 11.0, 0.0, 5.0), 1)
    192.9
    """
    tb, ta, c = _slopes(deposit_angle, path_angle)
    hb = np.asarray(barrier_height, dtype=float)
    area = np.where(np.isfinite(hb), _capacity_area(np.where(np.isfinite(hb), hb, 1.0), np.asarray(
        deflection, dtype=float), tb, ta, c), np.inf)
    w = np.asarray(width, dtype=float)
    return scalar_or_array(np.where(w > 0, w * area, np.nan))


def deposit_height(volume, width, deposit_angle, path_angle=0.0, barrier_height=np.inf, deflection=0.0):
    r"""Height of the retained deposit against the barrier face, h_f [m].

    Parameters
    ----------
    volume : array_like
        Retained volume V_d [m^3], >= 0; what exceeds :func:`retention_capacity` overtops.
    width : array_like
        Barrier width w_b [m], > 0.
    deposit_angle : array_like
        Inclination of the deposit's rear slope from the horizontal, rising toward the barrier,
        beta [deg] (run-up: the deposit angle of eq. 6.18; pile-up: the friction angle).
    path_angle : array_like, default 0
        Inclination of the channel bed behind the barrier, alpha [deg].
    barrier_height : array_like, default inf
        The deposit cannot stand higher than the barrier [m].
    deflection : array_like, default 0
        The barrier's deflection Delta [m], horizontal: the face has moved downstream by it.

    Returns
    -------
    float or ndarray
        h_f [m]: at Delta = 0, :math:`\min(\sqrt{2 (V_d/w_b)(\tan\beta + \tan\alpha)}, H_B)`;
        NaN where the width is not > 0, the volume or the deflection is negative, or the
        deposit has no rear slope (beta + alpha <= 0 with beta < 0).

    Examples
    --------
    The A.2 volume against a 3 m wide barrier, wedge at 11 deg: 6.24 m, so a 5 m barrier is full.

    >>> round(deposit_height(300.0, 3.0, 11.0), 2), deposit_height(300.0, 3.0, 11.0, 0.0, 5.0)
    (6.24, 5.0)
    """
    v, w, d = (np.asarray(a, dtype=float) for a in (volume, width, deflection))
    hb = np.asarray(barrier_height, dtype=float)
    tb, ta, c = _slopes(deposit_angle, path_angle)
    with np.errstate(divide="ignore", invalid="ignore"):
        h = np.minimum(_face_height(v / w, d, tb, ta, c), hb)
        ok = (w > 0) & (v >= 0) & (d >= 0) & (c >= 0) & (tb >= 0)
        h = np.where(ok, h, np.nan)
    return scalar_or_array(h)


def static_load(volume, density, width, deposit_angle, path_angle=0.0, barrier_height=np.inf,
                earth_pressure_coefficient=1.0, *, deflection=0.0):
    r"""Static load of the retained deposit on the barrier, F_s = 1/2 K rho g h_f^2 w_b [N].

    Parameters
    ----------
    volume, width, deposit_angle, path_angle, barrier_height, deflection : array_like
        As for :func:`deposit_height`.
    density : array_like
        Bulk density rho [kg/m^3].
    earth_pressure_coefficient : array_like, default 1
        K [-] in [0, 1]: the share of the potential energy the deposit releases as the barrier
        deflects that its load passes to the barrier (1: hydrostatic at the bulk density).

    Returns
    -------
    float or ndarray
        F_s [N] (NaN where :func:`deposit_height` is NaN); :math:`-K \partial U/\partial\Delta` at
        fixed volume, U of :func:`deposit_potential`.

    Examples
    --------
    Half the hydrostatic load at K = 0.5 (issue 16: 331 kN):

    >>> round(static_load(300.0, 1800.0, 3.0, 11.0, 0.0, 5.0, 0.5) / 1e3, 1)
    331.1
    """
    h = np.asarray(deposit_height(volume, width, deposit_angle, path_angle, barrier_height, deflection))
    return scalar_or_array(0.5 * np.multiply(earth_pressure_coefficient, density) * G * h * h
                           * np.asarray(width, dtype=float))


def _polygon(volume, width, deposit_angle, path_angle, barrier_height, deflection):
    """The deposit's vertices per unit width (toe or pool edge, face bottom, face top, where the top
    meets the rear slope), as four pairs of arrays (x, z), and its area per width."""
    v, w, d = (np.asarray(a, dtype=float) for a in (volume, width, deflection))
    tb, ta, c = _slopes(deposit_angle, path_angle)
    area = np.minimum(v / w, np.asarray(retention_capacity(1.0, deposit_angle, path_angle, barrier_height, d)))
    h = np.minimum(_face_height(area, d, tb, ta, c), np.asarray(barrier_height, dtype=float))
    toe = np.sqrt(2.0 * area / c)
    top = h - d * ta
    pool = ta * (toe + d) ** 2 >= c * toe ** 2
    xs = [np.where(pool, -top / ta, -toe), d, d, np.where(pool, d, -toe + (top - toe * ta) / tb)]
    zs = [np.where(pool, top, toe * ta), -d * ta, top, top]
    return xs, zs, area


def deposit_potential(volume, density, width, deposit_angle, path_angle=0.0, barrier_height=np.inf,
                      deflection=0.0):
    r"""Potential energy of the retained deposit, U = rho g w_b int z dA [J], from its polygon.

    z is measured from the bed at the undeflected face (x = 0). The polygon (toe, face bottom,
    face top, where the level top meets the rear slope -- or, for a level pool, where it meets
    the bed) is built from :func:`deposit_height`; its first moment is the shoelace sum, so
    that :func:`polygon_area` checks the face height independently (the polygon's area is the
    volume per width) and this function gives the energy ledger's potential terms. The volume
    beyond :func:`retention_capacity` is not in the deposit.

    Examples
    --------
    A wedge of height h has its centroid at h/3: 150 m^3 at 11 deg on a 3 m width.

    >>> h = deposit_height(150.0, 3.0, 11.0)
    >>> round(deposit_potential(150.0, 1800.0, 3.0, 11.0) / (1800 * 9.81 * 150.0 * h / 3), 12)
    1.0
    """
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        xs, zs, area = _polygon(volume, width, deposit_angle, path_angle, barrier_height, deflection)
        moment = sum((zs[i] + zs[(i + 1) % 4]) * (xs[i] * zs[(i + 1) % 4] - xs[(i + 1) % 4] * zs[i])
                     for i in range(4)) / 6.0
        u = np.multiply(density, G) * np.asarray(width, dtype=float) * np.where(area > 0, moment, 0.0)
    return scalar_or_array(u)


def polygon_area(volume, width, deposit_angle, path_angle=0.0, barrier_height=np.inf, deflection=0.0):
    """The shoelace area per unit width of :func:`deposit_potential`'s polygon [m^2]: equal to the
    retained volume per width (up to the capacity) wherever the face height is right."""
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        xs, zs, area = _polygon(volume, width, deposit_angle, path_angle, barrier_height, deflection)
        total = sum(xs[i] * zs[(i + 1) % 4] - xs[(i + 1) % 4] * zs[i] for i in range(4))
    return scalar_or_array(np.where(area > 0, 0.5 * total, 0.0))


def rear_angle(inputs, mechanism="pile-up"):
    """The deposit's rear slope beta [deg] from a mapping of inputs: the friction angle for a
    pile-up deposit (as the DEM runs show one; the report gives it no geometry), the run-up
    deposit's angle of eq. 6.18 (``deposit_angle``, default the friction angle) for run-up."""
    if mechanism == "run-up":
        return inputs.get("deposit_angle", inputs["basal_friction_angle"])
    return inputs["basal_friction_angle"]


def earth_pressure_coefficient(rule, friction_angle, deposit_angle=None):
    r"""K per sample: a number, ``"at-rest"`` (Jaky: 1 - sin phi) or ``"active"`` (Coulomb).

    ``"active"`` is Coulomb's K_a for a vertical face, no wall friction (delta = 0) and the
    deposit surface falling away from the face at theta_d (``deposit_angle``, default phi):

    .. math:: K_a = \frac{\cos^2\phi}{\left(1 + \sqrt{\sin\phi\,\sin(\phi + \theta_d)/\cos\theta_d}\right)^2}

    with phi the basal friction angle standing in for the internal friction angle (issue 26).

    Examples
    --------
    Issue 26's range of K_a with theta_d tied to phi: 0.60 at 11 deg, 0.21 at 35 deg.

    >>> [round(earth_pressure_coefficient("active", p), 2) for p in (11.0, 35.0)]
    [0.6, 0.2]
    >>> round(earth_pressure_coefficient("at-rest", 30.0), 3)
    0.5
    """
    if not isinstance(rule, str):
        return rule
    phi = np.deg2rad(np.asarray(friction_angle, dtype=float))
    if rule == "at-rest":
        return scalar_or_array(1.0 - np.sin(phi))
    if rule != "active":
        raise ValueError(f"earth_pressure_coefficient: must be a number or one of {EARTH_PRESSURE_RULES}, "
                         f"{rule!r} was given")
    theta = phi if deposit_angle is None else np.deg2rad(np.asarray(deposit_angle, dtype=float))
    with np.errstate(invalid="ignore"):
        root = np.sqrt(np.sin(phi) * np.sin(phi + theta) / np.cos(theta))
    return scalar_or_array(np.cos(phi) ** 2 / (1.0 + root) ** 2)
