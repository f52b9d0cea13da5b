"""The DEM engine (issue 15): wall time and particle-steps per second of Section 4's 5,000-sphere
case, per material and thread count.

    python benchmarks/bench_dem.py [--particles 5000] [--threads 1 2]

Needs the optional engine (apt-get install -y --no-install-recommends yade). Each run is the
Section 4 study's set-up (the report's balls, a 30 deg channel 2 m wide onto a rigid 4 m barrier,
25 s simulated at most, stopping when the deposit is at rest), so its wall time is what a user
waits for; particle-steps per second = particles x engine steps / wall time (the engine's own
measure of throughput; start-up and the JSON exchange excluded, they are stated beside it).
Writes benchmarks/results/dem.json.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

from flexbarrier import dem
from flexbarrier.scene import Scene

VELOCITY = {"viscous": 6.0, "frictional": 5.0}     # Section 4.2's mean approach velocities


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--particles", type=int, default=5000)
    p.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    p.add_argument("--materials", nargs="+", default=["frictional", "viscous"])
    p.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "dem.json")
    args = p.parse_args(argv)
    rows = []
    for material in args.materials:
        scene = Scene.from_dict(dict(debris=dict(volume=100.0, density=1080.0, velocity=VELOCITY[material],
                                                 depth=0.6, width=2.0),
                                     site=dict(basal_friction_angle=11.0), barrier=dict(height=4.0, width=2.0)))
        table = {"particles": args.particles, "particle_density": 1800.0, "channel_width": 2.0,
                 "barrier_height": 4.0, "duration": 25.0, "time_limit": 1800.0, "material": material}
        for threads in args.threads:
            t0 = time.perf_counter()
            d = dem.run(scene, table, seed=309, threads=threads)
            total = time.perf_counter() - t0
            pv = d["provenance"]
            rows.append({"material": material, "particles": d["particles"], "threads": threads,
                         "status": d["status"], "simulated_s": pv["simulated_s"], "steps": pv["steps"],
                         "engine_wall_time_s": pv["wall_time_s"], "engine_cpu_s": pv["cpu_s"],
                         "wall_time_with_startup_s": total, "particle_steps_per_s": pv["particle_steps_per_s"],
                         "diagnosed_mechanism": d["diagnosed_mechanism"]})
            print(json.dumps(rows[-1]), flush=True)
    doc = {"engine": rows[0] and d["provenance"]["version"], "host": platform.node(),
           "date": time.strftime("%Y-%m-%d"), "runs": rows}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(doc, indent=1) + "\n")


if __name__ == "__main__":
    main()
