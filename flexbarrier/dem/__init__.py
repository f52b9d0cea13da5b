r"""Section 4 of GEO Report No. 309 with a real DEM engine (issue 15): which mechanism occurs.

The report's PFC3D model released "viscous" debris (0.1 deg friction, viscous damping 0.4) and
"frictional" debris (14 deg, 0.2) down a channel onto a barrier: the first piled up against it,
the second ran up a wedge at about its friction angle. :func:`run` builds that set-up from a
scene and a ``[dem]`` table, runs Yade headless on it (``yade_engine.py``, a self-contained
script under the engine's own Python, talking to this package by JSON files), and reads back the
approach front at a gauge, the force on the barrier over time, the deflection and work of a
barrier on the scene's curve, the retained and overtopped volumes, the deposit's surface angle
and the **diagnosed mechanism**, with the closed-form and dynamic predictions for the same
measured front beside them.

The engine is optional: Debian's ``yade`` package (``apt-get install -y --no-install-recommends
yade``). Without it :func:`engine` raises :class:`~flexbarrier.errors.EngineMissing` with that
line.

Diagnosis (a stated criterion on the deposit's shape): with theta_s the deposit surface angle
from the horizontal, positive rising toward the barrier, fitted over the deposit behind it below
85 % of the barrier height (a full barrier caps the deposit at its crest), the
mechanism is **run-up** when theta_s < -max(3 deg, phi/2) -- the surface falls toward the barrier
as a wedge standing at a good part of its friction angle phi, up which later debris runs -- and
**pile-up** otherwise (a pool, level to within that margin). Where there is no deposit to fit the
diagnosis is null.
"""

from __future__ import annotations

import glob
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..documents import DemDocument
from ..errors import EngineMissing, SceneError

__all__ = ["MATERIALS", "DEM_DEFAULTS", "DEM_OUTPUTS", "DemRung", "engine", "dem_spec", "run", "diagnose",
           "rediagnose", "surface_angle", "collision_restitution", "no_tension_restitution"]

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

_CRITERION = ("run-up when the deposit surface (fitted below 85 % of the barrier height) falls toward the "
              "barrier by more than max(3 deg, phi/2) from the horizontal (a wedge at about its friction angle); "
              "pile-up otherwise (a level pool)")


@dataclass(frozen=True)
class Engine:
    python: str
    pythonpath: str
    version: str = "Yade"


def engine() -> Engine:
    """Debian's Yade as a library under its own Python (no prompt or XML-RPC server is opened:
    those are the ``yade`` launcher's), or :class:`EngineMissing`."""
    launcher = shutil.which("yade")
    hint = "install it with: apt-get install -y --no-install-recommends yade"
    if launcher is None:
        raise EngineMissing("dem.engine", "Yade is not installed", None, hint=hint)
    with open(launcher, "rb") as fh:
        first = fh.readline().decode(errors="replace").strip()
    python = first[2:].strip() if first.startswith("#!") else "/usr/bin/python3"
    found = sorted(glob.glob("/usr/lib/*/yade*/py/yade/__init__.py"))
    if not found:
        raise EngineMissing("dem.engine", "Yade's Python package was not found", launcher, hint=hint)
    return Engine(python, str(Path(found[0]).parents[1]))


def _run_engine(eng: Engine, spec: dict, out_dir: Path, timeout: float, progress=None, threads: int = 1) -> dict:
    out_dir = Path(out_dir).resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    spec_path = out_dir / "spec.json"
    spec_path.write_text(json.dumps(spec, indent=1))
    env = dict(os.environ, PYTHONPATH=eng.pythonpath, OMP_NUM_THREADS=str(threads))
    script = Path(__file__).with_name("yade_engine.py")
    log = out_dir / "engine.log"          # the engine's stderr goes to a file: a pipe could fill and stall it
    with open(log, "w") as err_fh, subprocess.Popen([eng.python, str(script), str(spec_path), str(out_dir)],
                                                    stdout=subprocess.PIPE, stderr=err_fh, text=True, env=env,
                                                    cwd=out_dir) as proc:
        try:
            for line in proc.stdout:
                if line.startswith("PROGRESS") and progress is not None:
                    _, now, total = line.split()
                    progress(float(now), float(total))
            proc.wait(timeout=timeout)
        except BaseException:
            proc.kill()
            raise
    err = log.read_text(errors="replace")
    result = out_dir / "result.json"
    if proc.returncode != 0 or not result.exists():
        last = [ln for ln in err.strip().splitlines() if ln.strip()][-1:] or ["no message"]
        raise RuntimeError(f"the DEM engine failed (exit {proc.returncode}): {last[0]}")
    return json.loads(result.read_text())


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


def collision_restitution(damping_ratio: float, *, contact_time: float = 0.01, radius: float = 0.135,
                          density: float = 1800.0, steps_per_contact: int = 500) -> dict:
    """Two equal spheres head-on in the engine: measured and nominal restitution."""
    eng = engine()
    with tempfile.TemporaryDirectory() as tmp:
        return _run_engine(eng, {"mode": "collision", "damping_ratio": damping_ratio, "contact_time": contact_time,
                                 "particle_density": density, "radius": radius,
                                 "steps_per_contact": steps_per_contact}, Path(tmp), timeout=120)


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


def surface_angle(profile, slope_deg, radius, barrier_height=math.inf):
    """Deposit surface angle from the horizontal [deg], positive rising toward the barrier: a line
    through the occupied bins of a profile given in the channel's frame (x down the bed, height
    normal to it), turned into the horizontal frame. Bins standing above 85 % of the barrier height
    are left out: a full barrier caps the deposit at its crest whatever the mechanism (a level pool
    brimming over a 4 m wall fitted with its crest read -4.4 deg). NaN with fewer than three bins."""
    p = np.array([row for row in profile if 2.5 * radius < row[1] <= 0.85 * barrier_height],
                 dtype=float).reshape(-1, 2)
    if len(p) < 3:
        return math.nan
    a = math.radians(slope_deg)
    x_h = p[:, 0] * math.cos(a) + p[:, 1] * math.sin(a)
    y_h = -p[:, 0] * math.sin(a) + p[:, 1] * math.cos(a)
    return math.degrees(math.atan(np.polyfit(x_h, y_h, 1)[0]))


def diagnose(angle_deg, friction_deg):
    """``"run-up"``, ``"pile-up"`` or None (no deposit to judge) by the criterion of this module."""
    if angle_deg is None or not math.isfinite(angle_deg):
        return None
    return "run-up" if angle_deg < -max(3.0, 0.5 * friction_deg) else "pile-up"


def _lowpass(t, f, window=0.05):
    """Moving mean of f over ``window`` seconds (the force is recorded every 5 ms)."""
    if len(f) == 0:
        return f
    dt = float(np.median(np.diff(t))) if len(t) > 1 else window
    k = max(1, int(round(window / dt)))
    return np.convolve(f, np.ones(k) / k, mode="same") if len(f) >= k else f


def run(scene, table=None, *, material=None, particles=None, barrier="rigid", seed=None, out=None,
        time_limit=None, progress=None, threads=1) -> dict:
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


def rediagnose(doc: dict) -> dict:
    """The document with its surface angle and mechanism recomputed from its own final profile (for
    documents saved before a change of the criterion's fit)."""
    st = doc["setup"]
    angle = surface_angle(doc["profiles"].get("end", []), st["slope_deg"], st["radius"], st["barrier_height"])
    # a plain dict, not a DemDocument: a document saved by an older version may hold other keys
    return dict(doc, deposit_surface_angle_deg=None if not math.isfinite(angle) else angle,
                diagnosed_mechanism=diagnose(angle, doc["friction_angle_deg"]), criterion=_CRITERION)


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
    return DemDocument(**doc).to_dict()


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


def main_progress(total_label="simulated s"):
    """A tqdm progress callback for the CLI (stderr)."""
    from tqdm import tqdm
    bar = {"b": None}

    def update(now, total):
        if bar["b"] is None:
            bar["b"] = tqdm(total=round(total, 2), unit=total_label, file=sys.stderr, leave=False,
                            bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} s simulated [{elapsed}<{remaining}]")
        bar["b"].n = min(round(now, 2), bar["b"].total)
        bar["b"].refresh()

    def close():
        if bar["b"] is not None:
            bar["b"].close()
    update.close = close
    return update


#: The smooth outputs of the DEM rung (what the probabilistic jobs fit a PCE to), and the
#: diagnosis (1 pile-up, 0 run-up, NaN none) that is counted over the design, never fitted.
DEM_OUTPUTS = ("dem_peak_force_kN", "dem_final_force_kN")
#: The scene inputs a DEM run reads from a sample: the front's velocity (the release point is
#: where a sliding block reaches it), the bulk density (the particle density is it / the solid
#: fraction) and, with ``[dem] material = "custom"``, the friction angle of the material.
DEM_SAMPLED = ("velocity", "density", "basal_friction_angle")


@dataclass(frozen=True, eq=False)
class DemRung:
    """The DEM as a model of sampled inputs (the ``dem`` rung, issue 15): one engine run per
    sample, every run on the same seed (common random numbers: the response to an input is not
    buried under the packing's noise). ``runs`` keeps each run's wall time, so that a job can
    state what the DEM cost. Made for a design of tens of runs, never for a Monte Carlo."""

    scene: object
    table: dict
    threads: int = 1
    progress: bool = True
    runs: list = field(default_factory=list)

    def __call__(self, x) -> dict:
        sampled = {k: np.asarray(v, dtype=float).reshape(-1) for k, v in x.items() if k in DEM_SAMPLED}
        n = max([len(v) for v in sampled.values()] + [1])
        out = {k: np.full(n, np.nan) for k in (*DEM_OUTPUTS, "dem_pileup")}
        bar = None
        if self.progress:
            from tqdm import tqdm
            bar = tqdm(total=n, unit="DEM run", file=sys.stderr, leave=False)
        try:
            for i in range(n):
                row = {k: float(v[i]) for k, v in sampled.items()}
                table = dict(self.table)
                if "basal_friction_angle" in row:
                    table["friction_angle"] = row.pop("basal_friction_angle")
                t0 = time.perf_counter()
                doc = run(replace(self.scene, **row) if row else self.scene, table, threads=self.threads)
                self.runs.append({"inputs": {k: float(v[i]) for k, v in sampled.items()}, "status": doc["status"],
                                  "diagnosed_mechanism": doc["diagnosed_mechanism"],
                                  "wall_time_s": time.perf_counter() - t0})
                out["dem_peak_force_kN"][i] = doc["peak_force_kN"]
                out["dem_final_force_kN"][i] = doc["final_force_kN"]
                mech = doc["diagnosed_mechanism"]
                out["dem_pileup"][i] = np.nan if mech is None else float(mech == "pile-up")
                if bar is not None:
                    bar.update()
        finally:
            if bar is not None:
                bar.close()
        return out

    def cost(self) -> dict:
        """What the DEM runs made so far cost, and what they diagnosed."""
        wall = [r["wall_time_s"] for r in self.runs]
        mech = [r["diagnosed_mechanism"] for r in self.runs]
        return {"runs": len(wall), "wall_time_s": float(sum(wall)), "basis": "engine start-up included",
                "wall_time_per_run_s": float(np.mean(wall)) if wall else None,
                "threads": self.threads, "particles": int(dem_spec(self.scene, self.table)["particles"]),
                "diagnosed": {"pile-up": mech.count("pile-up"), "run-up": mech.count("run-up"),
                              "none": mech.count(None)},
                "unfinished": sum(r["status"] != "finished" for r in self.runs)}
