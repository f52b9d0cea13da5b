"""The engine side of ``flexbarrier dem``: a self-contained Yade script (issue 15).

It runs under the engine's own Python (Debian's Yade: /usr/bin/python3.11 with its own numpy),
never imports flexbarrier, and talks to it by files only:

    python3 yade_engine.py SPEC.json OUT_DIR

SPEC.json says what to build (``mode`` "chute": debris released on an inclined channel onto a
barrier, after Section 4 of GEO Report No. 309; ``mode`` "collision": two spheres, to check the
contact law). OUT_DIR receives ``result.json`` (written last, atomically) and, for a chute,
``series.csv``. Progress goes to stdout as ``PROGRESS <simulated s> <of s>`` lines.

Frame: x down the channel, z normal to its bed, gravity rotated by the slope; the barrier's
upstream face stands at ``x_b`` across the channel. Contacts are Yade's linear spring-dashpot
(ViscElMat) set by a contact time and a restitution, so k_n ~ 1e6 N/m for the report's balls
(Table 4.1); base and side walls share the particles' material, as in the report.
"""

import json
import math
import os
import sys
import time

import numpy as np
from yade import utils
from yade.minieigenHP import Vector3
from yade.wrapper import (
    Bo1_Box_Aabb,
    Bo1_Facet_Aabb,
    Bo1_Sphere_Aabb,
    ForceResetter,
    Ig2_Box_Sphere_ScGeom,
    Ig2_Facet_Sphere_ScGeom,
    Ig2_Sphere_Sphere_ScGeom,
    InsertionSortCollider,
    InteractionLoop,
    Ip2_ViscElMat_ViscElMat_ViscElPhys,
    Law2_ScGeom_ViscElPhys_Basic,
    NewtonIntegrator,
    O,
    PyRunner,
    ViscElMat,
)


def restitution(damping_ratio):
    """Coefficient of restitution of a linear spring-dashpot contact of damping ratio beta."""
    b = damping_ratio
    return math.exp(-math.pi * b / math.sqrt(1.0 - b * b))


def engines(gravity, local_damping, extra=()):
    return ([ForceResetter(),
             InsertionSortCollider([Bo1_Sphere_Aabb(), Bo1_Facet_Aabb(), Bo1_Box_Aabb()]),
             InteractionLoop([Ig2_Sphere_Sphere_ScGeom(), Ig2_Facet_Sphere_ScGeom(), Ig2_Box_Sphere_ScGeom()],
                             [Ip2_ViscElMat_ViscElMat_ViscElPhys()], [Law2_ScGeom_ViscElPhys_Basic()])]
            + list(extra) + [NewtonIntegrator(damping=local_damping, gravity=gravity)])


def collision(spec):
    """Two equal spheres head-on at +-v, no gravity, no local damping: the measured restitution."""
    e = restitution(spec["damping_ratio"])
    mat = O.materials.append(ViscElMat(tc=spec["contact_time"], en=e, et=e, frictionAngle=0.0,
                                       density=spec["particle_density"]))
    r, v = spec["radius"], 1.0
    a = O.bodies.append(utils.sphere((-1.5 * r, 0, 0), r, material=mat))
    b = O.bodies.append(utils.sphere((1.5 * r, 0, 0), r, material=mat))
    O.bodies[a].state.vel = Vector3(v, 0, 0)
    O.bodies[b].state.vel = Vector3(-v, 0, 0)
    O.engines = engines(Vector3(0, 0, 0), 0.0)
    O.dt = spec["contact_time"] / spec.get("steps_per_contact", 50)
    O.run(int((r + 4 * spec["contact_time"]) / O.dt), True)
    after = O.bodies[b].state.vel[0] - O.bodies[a].state.vel[0]
    return {"status": "finished", "restitution": after / (2 * v), "expected_restitution": e}


class Barrier:
    """The barrier: a fixed wall, or a wall on the scene's force-deflection curve, moved along x by
    its own equation of motion m_b a = F_debris - F_B(Delta, Delta_p) - C v + m_b g_x (a kinematic
    body: Yade integrates the spheres, this integrates the wall)."""

    def __init__(self, spec, body, g_x):
        self.body, self.spec, self.g_x = body, spec, g_x
        self.x0 = O.bodies[body].state.pos[0]
        self.peak = 0.0
        self.work = 0.0
        curve = spec.get("curve")
        self.d = np.asarray(curve["deflection"], dtype=float) if curve else None
        self.f = np.asarray(curve["force"], dtype=float) if curve else None
        self.ku = float(curve.get("unloading_stiffness") or 0.0) if curve else 0.0

    def deflection(self):
        return O.bodies[self.body].state.pos[0] - self.x0

    def _loading(self, x):
        d, f = self.d, self.f
        if x >= d[-1]:
            return f[-1] + (f[-1] - f[-2]) / (d[-1] - d[-2]) * (x - d[-1])
        return float(np.interp(x, d, f))

    def force(self, x, peak):
        if x < 0:
            return 0.0
        out = self._loading(x)
        if self.ku > 0:
            pk = max(peak, x)
            out = min(out, self._loading(pk) - self.ku * (pk - x))
        return max(out, 0.0)

    def step(self):
        b = O.bodies[self.body]
        x, v = self.deflection(), b.state.vel[0]
        self.peak = max(self.peak, x)
        fb = self.force(x, self.peak)
        a = (O.forces.f(self.body)[0] - fb - self.spec["damping"] * v) / self.spec["mass"] + self.g_x
        b.state.vel = Vector3(v + a * O.dt, 0, 0)
        self.work += fb * v * O.dt


def _release(spec, mat, rng):
    """The release block: a jittered lattice at 2.2 r spacing, radii r x U(0.9, 1.1). Returns the
    bodies' ids, radii, masses and the block's length (its front at x = block length)."""
    r, w = spec["radius"], spec["channel_width"]
    a = 2.2 * r
    ny = max(1, int((w - 2 * r) // a))
    nz = max(1, int(spec["release_layers"]))
    n = int(spec["particles"])
    nx = int(math.ceil(n / (ny * nz)))
    ids = []
    for k in range(n):
        i, rem = divmod(k, ny * nz)
        j, m = divmod(rem, nz)
        c = np.array([r + a / 2 + i * a, r + a / 2 + j * a, r + a / 2 + m * a]) + rng.uniform(-0.05, 0.05, 3) * r
        ids.append(O.bodies.append(utils.sphere(tuple(c), r * rng.uniform(0.9, 1.1), material=mat)))
    radii = np.array([O.bodies[i].shape.radius for i in ids])
    masses = np.array([O.bodies[i].state.mass for i in ids])
    return ids, radii, masses, nx * a + r


def _channel(spec, mat, x_b, x_end):
    """The bed, the side walls and the back wall (facets), and the barrier's wall (a box) at x_b.
    Returns the wall's id."""
    w, hb = spec["channel_width"], spec["barrier_height"]
    side = hb + 2.0

    def quad(p1, p2, p3, p4):
        return [utils.facet((p1, p2, p3), material=mat, fixed=True, wire=True),
                utils.facet((p1, p3, p4), material=mat, fixed=True, wire=True)]
    O.bodies.append(quad((-1, 0, 0), (x_end, 0, 0), (x_end, w, 0), (-1, w, 0))
                    + quad((-1, 0, 0), (x_end, 0, 0), (x_end, 0, side), (-1, 0, side))
                    + quad((-1, w, 0), (x_end, w, 0), (x_end, w, side), (-1, w, side))
                    + quad((-1, 0, 0), (-1, w, 0), (-1, w, side), (-1, 0, side)))
    t_wall = 0.2
    return O.bodies.append(utils.box(center=(x_b + t_wall / 2, w / 2, hb / 2),
                                     extents=(t_wall / 2, w / 2 - 0.01, hb / 2),
                                     material=mat, fixed=True, wire=True))


def _profile(pos, face, spec):
    """The deposit's surface behind the barrier face: (x, 95th percentile of z + r) per 0.5 m bin."""
    r = spec["radius"]
    edges = np.arange(face - spec["profile_length"], face + 1e-9, 0.5)
    prof = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        s = (pos[:, 0] >= lo) & (pos[:, 0] < hi)
        prof.append((0.5 * (lo + hi), float(np.percentile(pos[s, 2], 95) + r) if s.sum() >= 3 else 0.0))
    return prof


class _Run:
    """The spheres of a chute run and what is measured of them every coarse period."""

    def __init__(self, spec, ids, masses, x_b, barrier):
        self.spec, self.ids, self.masses, self.x_b, self.barrier = spec, ids, masses, x_b, barrier
        self.gauge = (x_b - spec["gauge_from"], x_b - spec["gauge_to"])
        self.coarse, self.snapshots = [], {}
        self.t_hit, self.ke_peak = math.nan, 0.0
        self.snap_times = list(spec["snapshot_after_impact_s"])

    def positions(self):
        bodies = [O.bodies[i].state for i in self.ids]
        return np.array([b.pos for b in bodies]), np.array([b.vel for b in bodies])

    def measure(self):
        """One coarse record (time, spheres in the gauge, their mean velocity and depth, the kinetic
        energy upstream of the barrier, the front); True once everything behind the barrier is at rest."""
        spec, r = self.spec, self.spec["radius"]
        pos, vel = self.positions()
        inwin = (pos[:, 0] > self.gauge[0]) & (pos[:, 0] < self.gauge[1])
        k = int(inwin.sum())
        u = float(vel[inwin, 0].mean()) if k else 0.0
        h = float(np.percentile(pos[inwin, 2], 95) + r) if k >= 5 else 0.0
        behind = pos[:, 0] <= self.x_b + self.barrier.deflection()   # what overtops falls on, for ever
        ke = float(0.5 * np.sum(self.masses[behind] * np.sum(vel[behind] ** 2, axis=1)))
        front = float(pos[:, 0].max())
        self.coarse.append((O.time, k, u, h, ke, front))
        self.ke_peak = max(self.ke_peak, ke)
        if math.isnan(self.t_hit) and front >= self.x_b - 2 * r:
            self.t_hit = O.time
        if math.isnan(self.t_hit):
            return False
        while self.snap_times and O.time >= self.t_hit + self.snap_times[0]:
            self.snapshots[f"{self.snap_times.pop(0):g}"] = _profile(pos, self.x_b + self.barrier.deflection(), spec)
        slowest = float(np.sqrt(np.max(np.sum(vel[behind] ** 2, axis=1)))) if behind.any() else 0.0
        return O.time > self.t_hit + spec["settle_s"] and slowest < spec["rest_speed"]

    def gauge_front(self):
        """The approach front at the gauge: from its arrival there, over the stated window."""
        spec = self.spec
        C = np.array(self.coarse) if self.coarse else np.zeros((0, 6))
        arrive = np.flatnonzero(C[:, 1] >= spec["gauge_min_particles"]) if len(C) else np.array([], int)
        if not arrive.size:
            return math.nan, math.nan, math.nan
        t_a = C[arrive[0], 0]
        sel = (C[:, 0] >= t_a) & (C[:, 0] <= t_a + spec["gauge_window_s"]) & (C[:, 1] >= spec["gauge_min_particles"])
        return t_a, float(C[sel, 2].mean()), float(C[sel, 3].mean())


def _march(spec, run, every):
    """Run Yade to rest, to t_end or to the wall-time budget. Returns (status, wall s, CPU s)."""
    t_end, budget = spec["t_end"], spec["wall_budget_s"]
    t0, c0 = time.time(), time.process_time()
    status = "finished"
    while O.time < t_end:
        O.run(every * spec["coarse_every"], True)
        if run.measure():
            break                          # at rest: every sphere behind the barrier is slow
        print(f"PROGRESS {O.time:.3f} {t_end:.3f}", flush=True)
        if time.time() - t0 > budget:
            status = "wall-time budget spent"
            break
    wall, cpu = time.time() - t0, time.process_time() - c0
    if status == "finished" and O.time >= t_end - 0.5 * O.dt:
        status = "t_end reached before rest"
    return status, wall, cpu


def _fate(spec, pos, vel, face):
    """Masks of the spheres past the barrier, lost from the channel, retained at rest behind it,
    and still in flight."""
    r, w = spec["radius"], spec["channel_width"]
    speed = np.sqrt(np.sum(vel * vel, axis=1))
    over = pos[:, 0] > face                       # past the barrier (over it, or beyond the floor's end)
    lost = ~over & ((pos[:, 1] < -2 * r) | (pos[:, 1] > w + 2 * r) | (pos[:, 2] < -2 * r) | (pos[:, 0] < -2.0))
    retained = ~lost & ~over & (speed < spec["rest_speed"]) & (pos[:, 0] > face - spec["profile_length"])
    return over, lost, retained, ~lost & ~over & ~retained


def chute(spec, out_dir):
    """Debris released on an inclined channel onto a barrier (Section 4): build, run, measure."""
    rng = np.random.default_rng(spec["seed"])
    alpha = math.radians(spec["slope_deg"])
    g = 9.81
    gravity = Vector3(g * math.sin(alpha), 0, -g * math.cos(alpha))
    e = restitution(spec["damping_ratio"])
    mat = O.materials.append(ViscElMat(tc=spec["contact_time"], en=e, et=e,
                                       frictionAngle=math.radians(spec["friction_deg"]),
                                       density=spec["particle_density"]))
    ids, radii, masses, block = _release(spec, mat, rng)
    x_b = block + spec["approach_length"]
    bid = _channel(spec, mat, x_b, x_b + spec["runout_length"])
    barrier = Barrier(spec["barrier"], bid, gravity[0])
    O.dt = spec["contact_time"] / 10.0
    every = max(1, int(round(spec["record_s"] / O.dt)))
    fine = []

    def record_force():
        fine.append((O.time, O.forces.f(bid)[0], barrier.deflection()))
    # PyRunner commands run in __main__'s namespace: the callables are put there
    import __main__
    __main__.BARRIER, __main__.RECORD = barrier, record_force
    extra = [PyRunner(command="BARRIER.step()", iterPeriod=1)] if spec["barrier"]["kind"] == "curve" else []
    O.engines = engines(gravity, spec["local_damping"], extra) + [PyRunner(command="RECORD()", iterPeriod=every)]

    run = _Run(spec, ids, masses, x_b, barrier)
    status, wall, cpu = _march(spec, run, every)
    pos, vel = run.positions()
    face = x_b + barrier.deflection()
    over, lost, retained, flight = _fate(spec, pos, vel, face)
    vol = 4.0 / 3.0 * math.pi * radii ** 3
    run.snapshots["end"] = _profile(pos, face, spec)
    t_a, u0, h0 = run.gauge_front()
    F = np.array(fine)
    np.savetxt(os.path.join(out_dir, "series.csv"), F, delimiter=",", header="time_s,barrier_force_N,deflection_m",
               comments="")
    return {
        "status": status, "simulated_s": O.time, "steps": O.iter, "dt_s": O.dt, "wall_time_s": wall, "cpu_s": cpu,
        "particles": len(ids), "t_first_impact_s": run.t_hit, "barrier_x_m": x_b, "block_length_m": block,
        "released_solid_volume_m3": float(vol.sum()), "released_mass_kg": float(masses.sum()),
        "retained_solid_volume_m3": float(vol[retained].sum()), "overtopped_solid_volume_m3": float(vol[over].sum()),
        "in_flight_solid_volume_m3": float(vol[flight].sum()), "lost_solid_volume_m3": float(vol[lost].sum()),
        "counts": {"retained": int(retained.sum()), "overtopped": int(over.sum()), "in_flight": int(flight.sum()),
                   "lost": int(lost.sum())},
        "retained_mass_kg": float(masses[retained].sum()),
        "gauge": {"from_barrier_m": [spec["gauge_from"], spec["gauge_to"]], "t_arrival_s": t_a,
                  "window_s": spec["gauge_window_s"], "velocity_m_s": u0, "depth_m": h0},
        "max_deflection_m": float(F[:, 2].max()) if len(F) else 0.0, "final_deflection_m": barrier.deflection(),
        "barrier_work_J": barrier.work, "kinetic_energy_peak_J": run.ke_peak,
        "profiles": run.snapshots, "coarse": [list(map(float, row)) for row in run.coarse],
        "engine": "Yade", "threads": int(os.environ.get("OMP_NUM_THREADS", "1")),
    }


def main():
    spec_path, out_dir = sys.argv[1], sys.argv[2]
    with open(spec_path) as fh:
        spec = json.load(fh)
    os.makedirs(out_dir, exist_ok=True)
    import yade
    version = str(getattr(yade.config, "version", "unknown"))
    O.reset()
    result = collision(spec) if spec["mode"] == "collision" else chute(spec, out_dir)
    result["version"] = version
    tmp = os.path.join(out_dir, "result.json.part")
    with open(tmp, "w") as fh:
        json.dump(result, fh)
    os.replace(tmp, os.path.join(out_dir, "result.json"))


if __name__ == "__main__":
    main()
