"""Time-marching solver: 10^5 (or 10^6) samples x 1000 steps, the compiled core (no rows kept).

    python benchmarks/bench_timemarch.py            # 10^5 samples, 1000 steps
    python benchmarks/bench_timemarch.py --quick    # 10^4 samples

For each mechanism, with the default scheme and the report's scheme, at constant inflow and
with a hydrograph scaled per sample: wall time, and the peak memory traced in a second run of
a tenth of the steps (tracemalloc slows numpy's allocations, so it is kept out of the timed
run; the peak must stay O(samples), not O(samples x steps), when the series are not kept). Each
sample stops once it can take no more energy (at constant inflow most do before t_max); with the
hydrograph, whose inflow lasts 30 s > t_max, every sample pays for every one of the 1000 steps.
Writes benchmarks/results/timemarch.json.
"""

from __future__ import annotations

import argparse
import json
import math
import time
import tracemalloc
from pathlib import Path

import numpy as np

from flexbarrier import Hydrograph, march

SURGE = Hydrograph(time=[0.0, 3.0, 8.0, 30.0], velocity=[6.0, 11.0, 8.0, 3.0],
                   depth=[0.3, 0.9, 0.6, 0.3], discharge=[5.0, 22.0, 14.0, 2.0])


def inputs(n, seed):
    rng = np.random.default_rng(seed)
    return dict(volume=1e4, density=1800.0, velocity=rng.lognormal(math.log(9.0), 0.2, n),
                depth=rng.lognormal(math.log(0.5), 0.2, n), discharge=13.5,
                basal_friction_angle=rng.uniform(5.0, 12.0, n), path_angle=0.0, deposit_angle=5.0,
                pressure_coefficient=rng.uniform(0.5, 3.0, n))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--samples", type=int, default=10**5)
    p.add_argument("--steps", type=int, default=1000)
    p.add_argument("--quick", action="store_true")
    p.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "timemarch.json")
    args = p.parse_args(argv)
    if args.quick:
        args.samples = 10**4
    t_max = 10.0
    dt = t_max / args.steps
    x = inputs(args.samples, 1)
    results = []
    for inflow in ("constant", "hydrograph"):
        for mech in ("pile-up-lo2000", "pile-up-hubl2009", "run-up"):
            for scheme in ("product", "report"):
                kw = {}
                if inflow == "hydrograph":
                    kw = dict(hydrograph=SURGE, velocity_scale=x["velocity"] / 9.0, depth_scale=x["depth"] / 0.5)
                t0, c0 = time.perf_counter(), time.process_time()
                r = march(x, mech, dt=dt, t_max=t_max, scheme=scheme, **kw)
                elapsed, cpu = time.perf_counter() - t0, time.process_time() - c0
                # memory in a second, traced run (tracemalloc slows numpy allocation down)
                tracemalloc.start()
                march(x, mech, dt=dt, t_max=t_max / 10, scheme=scheme, **kw)
                _, peak = tracemalloc.get_traced_memory()
                tracemalloc.stop()
                under_way = int(np.count_nonzero(np.asarray(r.status) != "complete"))
                results.append({"inflow": inflow, "mechanism": mech, "scheme": scheme, "seconds": elapsed,
                                "cpu_seconds": cpu,
                                "peak_MB": peak / 1e6, "bytes_per_sample": peak / args.samples,
                                "samples_still_under_way_at_t_max": under_way})
                print(f"{inflow:10s} {mech:16s} {scheme:7s} {elapsed:6.2f} s ({cpu:5.2f} s CPU)  "
                      f"peak {peak / 1e6:6.1f} MB "
                      f"({peak / args.samples:.0f} B/sample), {under_way} under way at t_max")
    doc = {"samples": args.samples, "steps": args.steps, "dt": dt, "results": results}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(doc, indent=2))
    print(f"written: {args.out}")


if __name__ == "__main__":
    main()
