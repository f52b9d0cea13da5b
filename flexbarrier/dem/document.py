"""One DEM run of the Section 4 set-up and its document (``flexbarrier dem --json``): the engine's
raw output read back into forces, volumes, the front at the gauge and the diagnosed mechanism,
with the closed-form and dynamic predictions for the same measured front."""

from __future__ import annotations

import math
import shutil
import tempfile
from pathlib import Path

import numpy as np

from ..documents import DemDocument
from .diagnosis import _CRITERION, _lowpass, diagnose, honesty_fields, surface_angle
from .engine import _run_engine, engine
from .setup import dem_spec

#: What a DEM force rests on until ``dem --convergence`` says otherwise (issue 26: peak forces moved
#: 2-4x from 2,000 to 8,000 spheres).
NOT_CONVERGED = "not converged in particle number (flexbarrier dem --convergence checks it)"


def run(scene, table=None, *, material=None, particles=None, barrier="rigid", seed=None, out=None,
        time_limit=None, progress=None, threads=1) -> DemDocument:
    """Run the Section 4 set-up for ``scene``; the document of ``flexbarrier dem --json``."""
    spec = dem_spec(scene, table, material=material, particles=particles, barrier=barrier, seed=seed,
                    time_limit=time_limit)
    eng = engine()
    keep = out is not None
    out_dir = Path(out) if keep else Path(tempfile.mkdtemp(prefix="flexbarrier-dem-"))
    try:
        raw = _run_engine(eng, spec, out_dir / "engine", timeout=spec["wall_budget_s"] + 120.0, progress=progress,
                          threads=threads)
        series = np.loadtxt(out_dir / "engine" / "series.csv", delimiter=",", skiprows=1, ndmin=2)
    finally:
        if not keep:
            shutil.rmtree(out_dir, ignore_errors=True)
    return _document(scene, spec, raw, series)


def _document(scene, spec, raw, series) -> dict:
    rho, fs = spec["bulk_density"], spec["solid_fraction"]
    t, f = (series[:, 0], series[:, 1]) if len(series) else (np.zeros(0), np.zeros(0))
    smooth = _lowpass(t, f)
    angle = surface_angle(raw["profiles"].get("end", []), spec["slope_deg"], spec["radius"], spec["barrier_height"])
    mech = diagnose(angle, spec["friction_deg"])
    u0, h0 = raw["gauge"]["velocity_m_s"], raw["gauge"]["depth_m"]
    curve = spec["barrier"]["kind"] == "curve"

    def bulk(v):   # solid volume -> bulk volume at the scene's density (solid fraction)
        return v / fs

    doc = {
        "status": raw["status"], "seed": spec["seed"], "material": spec["material"],
        "friction_angle_deg": spec["friction_deg"], "damping_ratio": spec["damping_ratio"],
        "particles": spec["particles"], "diagnosed_mechanism": mech, "criterion": _CRITERION,
        "deposit_surface_angle_deg": None if not math.isfinite(angle) else angle,
        **honesty_fields(raw["profiles"].get("end", []), angle, spec["friction_deg"], spec["radius"],
                         spec["barrier_height"]),
        "force_basis": NOT_CONVERGED,
        "peak_force_kN": float(smooth.max() / 1e3) if len(smooth) else None,
        "final_force_kN": float(np.mean(f[t >= t[-1] - 0.05]) / 1e3) if len(f) else None,
        "force_filter": "moving mean over 0.05 s",
        "max_deflection_m": raw["max_deflection_m"] if curve else None,
        "final_deflection_m": raw["final_deflection_m"] if curve else None,
        "barrier_work_kJ": raw["barrier_work_J"] / 1e3 if curve else None,
        "released_volume_m3": bulk(raw["released_solid_volume_m3"]),
        "retained_volume_m3": bulk(raw["retained_solid_volume_m3"]),
        "overtopped_volume_m3": bulk(raw["overtopped_solid_volume_m3"]),
        "in_flight_volume_m3": bulk(raw["in_flight_solid_volume_m3"]),
        "lost_volume_m3": bulk(raw["lost_solid_volume_m3"]),
        "volume_basis": f"bulk, solid volume / solid fraction {fs:g} (the scene's density {rho:g} kg/m^3)",
        "retained_mass_kg": raw["retained_mass_kg"],
        "front_velocity_m_s": u0 if math.isfinite(u0) else None,
        "front_depth_m": h0 if math.isfinite(h0) else None,
        "front_window": (f"gauge {spec['gauge_from']:g}-{spec['gauge_to']:g} m upstream of the barrier, mean over "
                         f"{spec['gauge_window_s']:g} s from the front's arrival"),
        "setup": {k: spec[k] for k in ("slope_deg", "channel_width", "barrier_height", "approach_length", "radius",
                                       "particle_density", "contact_time", "local_damping")},
        "barrier": spec["barrier"]["kind"],
        "provenance": {"engine": raw.get("engine", "Yade"), "version": raw.get("version"),
                       "threads": raw.get("threads", 1), "wall_time_s": raw["wall_time_s"],
                       "cpu_s": raw["cpu_s"], "steps": raw["steps"], "simulated_s": raw["simulated_s"],
                       "particle_steps_per_s": spec["particles"] * raw["steps"] / max(raw["wall_time_s"], 1e-9)},
        "profiles": raw["profiles"],
        "force_history": {"time_s": t[:: max(1, len(t) // 400)].tolist(),
                          "force_kN": (smooth[:: max(1, len(t) // 400)] / 1e3).tolist()},
    }
    doc["predictions"] = _predictions(scene, spec, u0, h0)
    return DemDocument(**doc)


def _predictions(scene, spec, u0, h0) -> dict | None:
    """Lo's and Hübl's impact forces (6.3a, 6.3b) and the dynamic model's peak for the measured front."""
    if not (math.isfinite(u0) and math.isfinite(h0) and u0 > 0 and h0 > 0):
        return None
    from ..physics.interaction import BarrierCurve, interaction_ivp
    from ..physics.pileup import impact_force_hubl2009, impact_force_lo2000
    rho, w = spec["bulk_density"], spec["channel_width"]
    q = u0 * h0 * w
    out = {"basis": "the measured front (front_velocity_m_s, front_depth_m) over the channel width, bulk density",
           "lo2000_gamma1_kN": float(impact_force_lo2000(rho, u0, q)) / 1e3,
           "hubl2009_kN": float(impact_force_hubl2009(rho, u0, h0, w)) / 1e3}
    volume = spec["particles"] * 4 / 3 * math.pi * spec["radius"] ** 3 / spec["solid_fraction"]
    x = dict(volume=volume, density=rho, velocity=u0, depth=h0, width=w, path_angle=spec["slope_deg"],
             basal_friction_angle=max(spec["friction_deg"], 0.1), pressure_coefficient=1.0)
    if spec["barrier"]["kind"] == "curve":
        curve, mb, c = scene.barrier_curve, float(scene.barrier_mass), float(scene.barrier_damping or 0.0)
    else:   # a rigid wall: stiff enough to deflect millimetres, critically damped
        k, mb = 1e9, 2000.0
        curve, c = BarrierCurve([0.0, 1.0], [0.0, k], capacity=1.0, name="rigid"), 2 * math.sqrt(k * mb)
    try:
        r = interaction_ivp(x, curve, barrier_mass=mb, damping=c, t_max=600.0, method="LSODA")
        out["dynamic_peak_force_kN"] = r.peak_force / 1e3
        out["dynamic_max_deflection_m"] = None if spec["barrier"]["kind"] == "rigid" else r.max_deflection
        out["dynamic_note"] = "the Section 7 model, Lo's form, gamma = 1, no static load, the DEM's volume and slope"
    except Exception as exc:   # the comparison is an aside: say why it is missing, never fail the run
        out["dynamic_peak_force_kN"] = None
        out["dynamic_note"] = f"not computed: {exc}"
    return out


#: dem --convergence: the peak forces of the top two particle counts within this share of each other.
CONVERGED_WITHIN = 0.10


def convergence(scene, table=None, *, particles=None, progress=None, **kw) -> DemDocument:
    """The run at the chosen particle count N and at N/4 and N/2 (three counts a factor 2 apart): its
    document with ``convergence`` (the counts, their peak forces and diagnoses) and ``force_basis``
    saying whether the top two peak forces agree within 10 %."""
    spec_kw = {k: kw[k] for k in ("material", "barrier", "seed", "time_limit") if k in kw}
    n = int(particles) if particles else int(dem_spec(scene, table, **spec_kw)["particles"])
    counts = [max(n // 4, 1), max(n // 2, 1), n]
    lower = {k: v for k, v in kw.items() if k != "out"}     # only the full run keeps its engine files
    docs = [run(scene, table, particles=c, progress=progress, **lower) for c in counts[:-1]]
    docs.append(run(scene, table, particles=n, progress=progress, **kw))
    peaks = [d["peak_force_kN"] for d in docs]
    change = (abs(peaks[2] - peaks[1]) / abs(peaks[2]) if None not in peaks[1:] and peaks[2] else None)
    ok = change is not None and change < CONVERGED_WITHIN
    record = {"particles": counts, "peak_force_kN": peaks, "final_force_kN": [d["final_force_kN"] for d in docs],
              "diagnosed_mechanism": [d["diagnosed_mechanism"] for d in docs],
              "relative_change_top_two": change, "converged": ok,
              "rule": f"converged when the peak forces at N/2 and N differ by under {CONVERGED_WITHIN:.0%}"}
    basis = (f"converged in particle number (peak force {change:.1%} apart at {counts[1]:,} and {counts[2]:,})"
             if ok else "not converged in particle number (peak force "
             + ("not measured" if change is None else f"{change:.0%} apart") + f" at {counts[1]:,} and {counts[2]:,})")
    return DemDocument(**{**dict(docs[-1]), "convergence": record, "force_basis": basis})
