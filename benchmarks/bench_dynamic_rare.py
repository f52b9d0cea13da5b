"""Rare events on the dynamic model itself (issue 12): the probability that a 6,000 kJ brake-curve
barrier's capacity (6 m of deflection) is exceeded under the A.2 study's uncertainty, by subset
simulation on the Section 7 model directly, timed, and checked against plain Monte Carlo.

    python benchmarks/bench_dynamic_rare.py [--mc 200000] [--seeds 5]

The A.2 study's distributions (studies/a2_probabilistic), the default static load (K = 1, a
5 m x 3 m barrier, deposit at 11 deg), m_b = 2 t, C = 2e4 N s/m. Limit state g = 1 - max deflection
/ 6 m (failure g <= 0). Writes benchmarks/results/dynamic_rare.json.
"""

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from flexbarrier import BarrierCurve, interaction_batch
from reliability import Joint, subset_simulation

JOINT = Joint({"velocity": {"distribution": "lognormal", "mean": 9.0, "std": 1.8},
               "depth": {"distribution": "lognormal", "mean": 0.5, "std": 0.1},
               "basal_friction_angle": {"distribution": "triangular", "lower": 8.0, "mode": 11.0, "upper": 35.0},
               "pressure_coefficient": {"distribution": "triangular", "lower": 0.5, "mode": 1.0, "upper": 3.0}})
BASE = dict(volume=300.0, density=1800.0, discharge=13.5, path_angle=0.0, deposit_angle=11.0, barrier_width=3.0,
            earth_pressure_coefficient=1.0)
CURVE = BarrierCurve.from_rating("brake", 6000, 6.0)


def g(x):
    r = interaction_batch(dict(BASE, **x), CURVE, barrier_mass=2000.0, damping=2e4, t_max=600.0, until="peak",
                          barrier_height=5.0)
    if not r.history["done"].all():
        raise RuntimeError(r.message)
    return 1.0 - r.max_deflection / CURVE.capacity


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--mc", type=int, default=200_000)
    ap.add_argument("--seeds", type=int, default=5)
    args = ap.parse_args(argv)
    g({k: np.atleast_1d(v) for k, v in JOINT.from_normal(np.zeros((1, 4))).items()})      # compile / cache load
    runs = []
    for seed in range(args.seeds):
        w0, c0 = time.perf_counter(), time.process_time()
        s = subset_simulation(g, JOINT, 2000, seed=seed, p0=0.1)
        runs.append({"seed": seed, "probability": s.probability, "stated_cov": s.cov, "model_runs": s.n_calls,
                     "levels": len(s.levels), "wall_s": time.perf_counter() - w0, "cpu_s": time.process_time() - c0})
        print(runs[-1], flush=True)
    p = np.array([r["probability"] for r in runs])
    w0, c0 = time.perf_counter(), time.process_time()
    rng = np.random.default_rng(12345)
    fails = 0
    for start in range(0, args.mc, 50_000):
        m = min(50_000, args.mc - start)
        fails += int(np.sum(g(JOINT.from_normal(rng.standard_normal((m, 4)))) <= 0))
    from scipy.special import betaincinv
    lo = 0.0 if fails == 0 else float(betaincinv(fails, args.mc - fails + 1, 0.025))
    hi = float(betaincinv(fails + 1, args.mc - fails, 0.975))
    doc = {"barrier": CURVE.name, "capacity_m": CURVE.capacity, "samples_per_level": 2000, "p0": 0.1,
           "subset": runs, "subset_mean_probability": float(p.mean()),
           "subset_scatter_cov": float(p.std(ddof=1) / p.mean()) if len(p) > 1 and p.mean() > 0 else math.nan,
           "subset_stated_cov_mean": float(np.mean([r["stated_cov"] for r in runs])),
           "mc": {"samples": args.mc, "failures": fails, "probability": fails / args.mc, "ci95": [lo, hi],
                  "wall_s": time.perf_counter() - w0, "cpu_s": time.process_time() - c0}}
    print(json.dumps(doc, indent=2))
    (Path(__file__).parent / "results" / "dynamic_rare.json").write_text(json.dumps(doc, indent=2) + "\n")


if __name__ == "__main__":
    main()
