"""The Section 4 set-up of a DEM run: the materials of Table 4.1, the ``[dem]`` table's keys and
defaults, its checks (:func:`dem_spec`), the barrier the engine models, the release length, and
the contact law's restitution."""

from __future__ import annotations

import math

from ..errors import SceneError

#: Table 4.1 of the report: inter-particle (= interface) friction [deg] and viscous damping ratio
MATERIALS = {"viscous": (0.1, 0.4), "frictional": (14.0, 0.2)}


#: ``[dem]`` keys and their defaults: the report's Section 4 set-up (Table 4.1) where it gives one
DEM_DEFAULTS = {
    "material": "viscous",           # or "frictional", or "custom" with friction_angle and damping_ratio
    "friction_angle": None,          # [deg], custom material; default: the scene's basal friction angle
    "damping_ratio": None,           # [-], custom material
    "particles": 8000,               # Table 4.1: 8,000 balls
    "particle_radius": 0.135,        # [m], Table 4.1
    "particle_density": None,        # [kg/m^3]; default: the scene's bulk density / solid_fraction
    "solid_fraction": 0.6,           # [-], bulk density = particle density x solid fraction
    "slope": 30.0,                   # [deg], the approach channel
    "approach_length": None,         # [m], release front to barrier; default: to reach the scene's velocity
    "channel_width": None,           # [m]; default: the scene's barrier width, else 4 m
    "barrier_height": None,          # [m]; default: the scene's, else 6 m
    "contact_time": 0.010,           # [s]: k_n ~ 1e6 N/m between two balls (Table 4.1)
    "local_damping": 0.05,           # Table 4.1
    "duration": 20.0,                # [s] simulated at most
    "time_limit": 600.0,             # [s] of wall time at most
    "seed": 309,
}


def no_tension_restitution(damping_ratio: float) -> float:
    """Restitution of the linear spring-dashpot contact whose force is cut at zero (no tension), as
    Yade's ViscElMat does: an independent integration of m x'' + c x' + k x = 0 from x = 0, x' = 1
    until k x + c x' = 0 (the reference of the contact-law test)."""
    from scipy.integrate import solve_ivp
    z = float(damping_ratio)

    def zero_force(t, y):
        return y[0] + 2 * z * y[1]
    zero_force.terminal, zero_force.direction = True, -1
    s = solve_ivp(lambda t, y: [y[1], -(y[0] + 2 * z * y[1])], (0, 10), [0.0, 1.0], events=[zero_force],
                  rtol=1e-12, atol=1e-14, first_step=1e-9)
    return float(-s.y[1, -1])


def _number(table, key, lo=None, hi=None, strict_lo=True):
    v = table[key]
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise SceneError(f"dem.{key}", "must be a finite number", v)
    if lo is not None and (v <= lo if strict_lo else v < lo):
        raise SceneError(f"dem.{key}", f"must be {'>' if strict_lo else '>='} {lo}", v)
    if hi is not None and v > hi:
        raise SceneError(f"dem.{key}", f"must be <= {hi}", v)
    return float(v)


def dem_spec(scene, table: dict | None = None, *, material=None, particles=None, barrier="rigid", seed=None,
             time_limit=None) -> dict:
    """The engine's spec for ``scene`` and its ``[dem]`` table (CLI options override the table)."""
    table = dict(table or {})
    unknown = sorted(set(table) - set(DEM_DEFAULTS))
    if unknown:
        raise SceneError(f"dem.{unknown[0]}", f"is not a [dem] key (keys: {', '.join(DEM_DEFAULTS)})", None)
    t = dict(DEM_DEFAULTS, **table)
    if material is not None:
        t["material"] = material
    if particles is not None:
        t["particles"] = particles
    if seed is not None:
        t["seed"] = seed
    if time_limit is not None:
        t["time_limit"] = time_limit
    if t["material"] not in (*MATERIALS, "custom"):
        raise SceneError("dem.material", "must be 'viscous', 'frictional' or 'custom'", t["material"])
    if t["material"] == "custom":
        if t["friction_angle"] is None and getattr(scene, "basal_friction_angle", None) is not None:
            t["friction_angle"] = float(scene.basal_friction_angle)     # the scene's debris, unless told
        if t["friction_angle"] is None or t["damping_ratio"] is None:
            raise SceneError("dem.material", "'custom' needs dem.damping_ratio, and dem.friction_angle where the "
                             "scene gives no site.basal_friction_angle", "custom")
        phi = _number(t, "friction_angle", 0.0, 60.0, strict_lo=False)
        beta = _number(t, "damping_ratio", 0.0, 0.95, strict_lo=False)
    else:
        phi, beta = MATERIALS[t["material"]]
    n = t["particles"]
    if isinstance(n, bool) or not isinstance(n, int) or not 2 <= n <= 200_000:
        raise SceneError("dem.particles", "must be a whole number from 2 to 200,000", n)
    if isinstance(t["seed"], bool) or not isinstance(t["seed"], int) or t["seed"] < 0:
        raise SceneError("dem.seed", "must be a whole number >= 0", t["seed"])
    r = _number(t, "particle_radius", 0.0, 5.0)
    fs = _number(t, "solid_fraction", 0.0, 0.74)
    slope = _number(t, "slope", 0.0, 60.0)
    rho_bulk = float(scene.density)
    rho_s = _number(t, "particle_density", 0.0) or rho_bulk / fs
    width = _number(t, "channel_width", 0.0) or float(getattr(scene, "barrier_width", None) or 4.0)
    hb = _number(t, "barrier_height", 0.0) or float(scene.barrier_height or 6.0)
    tc = _number(t, "contact_time", 0.0, 1.0)
    bar = _barrier_spec(scene, barrier)
    length = _number(t, "approach_length", 0.0)
    if length is None:
        length = _release_length(float(scene.velocity), slope, phi)
    layers = max(2, min(12, int(round(n * (2.2 * r) ** 3 / (width * 8.0 * (2.2 * r))))))
    return {"mode": "chute", "seed": int(t["seed"]), "particles": int(n), "radius": r, "particle_density": rho_s,
            "solid_fraction": fs, "bulk_density": rho_bulk, "friction_deg": phi, "damping_ratio": beta,
            "material": t["material"], "local_damping": _number(t, "local_damping", 0.0, 1.0, strict_lo=False),
            "contact_time": tc, "slope_deg": slope, "channel_width": width, "barrier_height": hb,
            "approach_length": length, "runout_length": 6.0, "release_layers": layers,
            "t_end": _number(t, "duration", 0.0), "wall_budget_s": _number(t, "time_limit", 0.0),
            "barrier": bar, "gauge_from": 3.0, "gauge_to": 1.0, "gauge_window_s": 0.3, "gauge_min_particles": 10,
            "record_s": 0.005, "coarse_every": 20, "profile_length": 15.0, "rest_speed": 0.2, "settle_s": 3.0,
            "snapshot_after_impact_s": [0.5, 1.5, 3.0]}


def _barrier_spec(scene, barrier) -> dict:
    """The engine's barrier: a rigid wall, or a wall on the scene's force-deflection curve."""
    if barrier not in ("rigid", "curve"):
        raise SceneError("dem.barrier", "must be 'rigid' or 'curve'", barrier)
    bar = {"kind": barrier}
    if barrier == "curve":
        curve = getattr(scene, "barrier_curve", None)
        if curve is None or scene.barrier_mass is None:
            raise SceneError("barrier.curve", "is required by --barrier curve (with barrier.mass)", None)
        bar.update(curve={"deflection": curve.deflection.tolist(), "force": curve.force.tolist(),
                          "unloading_stiffness": curve.unloading_stiffness},
                   mass=float(scene.barrier_mass), damping=float(scene.barrier_damping or 0.0))
    return bar


def _release_length(velocity, slope, phi) -> float:
    """Release front to barrier [m]: where a block sliding on the bed from rest reaches the scene's
    velocity, U0^2 / (2 g (sin a - tan phi cos a)), within [2, 60] m (the front of a spreading mass
    runs ahead of that, so the measured front is what is reported)."""
    a = math.radians(slope)
    acc = 9.81 * (math.sin(a) - math.tan(math.radians(phi)) * math.cos(a))
    if acc <= 0:
        raise SceneError("dem.slope", f"must exceed the friction angle ({phi:g} deg) for the debris to run", slope)
    return min(max(velocity ** 2 / (2 * acc), 2.0), 60.0)
