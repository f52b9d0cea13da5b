"""Throughput and memory of the reliability engine, and rare-event cost, measured side by side.

    python benchmarks/bench_engine.py            # 10^7 samples (+ 10^8 for memory)
    python benchmarks/bench_engine.py --quick    # 10^6 samples, 10^7 for memory

1. Sampling + chunking + exceedance of a three-input lognormal product Y = A B C for N
   samples: the engine (``monte_carlo``, which also keeps moments and a quantile
   histogram), the same work written as one plain numpy script (chunked draws and counts),
   and OpenTURNS (its joint-distribution sampling, a SymbolicFunction and the count;
   optional: ``pip install openturns``), one after the other in one run.
2. Peak resident memory of the engine for 10^8 samples (a child process, ru_maxrss).
3. P = 1e-6 of the same product: importance sampling at the FORM design point until the
   coefficient of variation is 10 %, and subset simulation at 10^5 evaluations.

Writes benchmarks/results/engine.json.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from scipy.stats import norm

from reliability import Joint, form, importance_sampling, monte_carlo, subset_simulation

SPEC = {"A": (1.0, 0.3), "B": (2.0, 0.4), "C": (3.0, 0.5)}
LEVELS = [6.0, 20.0, 60.0]


def lognormal_params(mean, std):
    s2 = math.log1p((std / mean) ** 2)
    return math.log(mean) - s2 / 2, math.sqrt(s2)


def model(x):
    return {"y": x["A"] * x["B"] * x["C"]}


def joint():
    return Joint({k: {"distribution": "lognormal", "mean": m, "std": s} for k, (m, s) in SPEC.items()})


def engine(n, block):
    t0 = time.perf_counter()
    r = monte_carlo(model, joint(), n, seed=1, levels={"y": LEVELS}, block=block, progress=False)
    return time.perf_counter() - t0, r.exceedance("y").probability.tolist()


def plain(n, block):
    t0 = time.perf_counter()
    rng = np.random.default_rng(1)
    params = [lognormal_params(*SPEC[k]) for k in SPEC]
    counts = np.zeros(len(LEVELS), dtype=np.int64)
    for start in range(0, n, block):
        m = min(block, n - start)
        y = rng.lognormal(*params[0], m) * rng.lognormal(*params[1], m) * rng.lognormal(*params[2], m)
        counts += [np.count_nonzero(y > level) for level in LEVELS]
    return time.perf_counter() - t0, (counts / n).tolist()


def openturns(n, block):
    import openturns as ot
    ot.RandomGenerator.SetSeed(1)
    marginals = [ot.LogNormal(*lognormal_params(*SPEC[k]), 0.0) for k in SPEC]
    dist = ot.JointDistribution(marginals)
    f = ot.SymbolicFunction(["a", "b", "c"], ["a*b*c"])
    t0 = time.perf_counter()
    counts = np.zeros(len(LEVELS), dtype=np.int64)
    for start in range(0, n, block):
        m = min(block, n - start)
        y = np.asarray(f(dist.getSample(m))).ravel()
        counts += [np.count_nonzero(y > level) for level in LEVELS]
    return time.perf_counter() - t0, (counts / n).tolist()


def peak_memory(n, block):
    code = ("import resource, sys; sys.path.insert(0, %r); import bench_engine as b; "
            "b.monte_carlo(b.model, b.joint(), %d, seed=2, levels={'y': b.LEVELS}, block=%d, progress=False); "
            "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)") % (str(Path(__file__).parent), n, block)
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return int(out.stdout.strip()) * 1024, time.perf_counter() - t0


def rare(budget_sus):
    mus = [lognormal_params(*SPEC[k]) for k in SPEC]
    mu, s = sum(m for m, _ in mus), math.sqrt(sum(v * v for _, v in mus))
    level = math.exp(mu + s * norm.isf(1e-6))
    g = lambda x: level - model(x)["y"]  # noqa: E731
    f = form(g, joint())
    n = 250
    while True:
        r = importance_sampling(g, joint(), n, seed=3, form_result=f)
        if r.cov <= 0.10 or n >= 10**5:
            break
        n *= 2
    per_level = budget_sus // 7 // 10 * 10       # P = 1e-6 at p0 = 0.1: the first level and 6 more
    sus = subset_simulation(g, joint(), per_level, seed=3)
    return {"exact": 1e-6, "form_probability": f.probability, "form_calls": f.n_calls,
            "is_samples": r.n_calls, "is_probability": r.probability, "is_cov": r.cov,
            "sus_calls": sus.n_calls, "sus_probability": sus.probability, "sus_cov": sus.cov}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--samples", type=int, default=10**7)
    p.add_argument("--memory-samples", type=int, default=10**8)
    p.add_argument("--block", type=int, default=2**16)
    p.add_argument("--quick", action="store_true")
    p.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "engine.json")
    args = p.parse_args(argv)
    if args.quick:
        args.samples, args.memory_samples = 10**6, 10**7
    engine(args.block * 4, args.block)       # warm up
    rows = {}
    for name, fn in (("engine", engine), ("plain numpy", plain), ("openturns", openturns)):
        try:
            times = [fn(args.samples, args.block) for _ in range(3)]
        except ImportError:
            print(f"{name}: not installed, skipped")
            continue
        best = min(t for t, _ in times)
        rows[name] = {"seconds": best, "samples_per_s": args.samples / best, "probabilities": times[0][1]}
        print(f"{name:12s} {best:6.2f} s  ({args.samples / best / 1e6:5.1f} M samples/s)  P = {times[0][1]}")
    ratios = {"engine / plain numpy": rows["engine"]["seconds"] / rows["plain numpy"]["seconds"]}
    if "openturns" in rows:
        ratios["openturns / engine"] = rows["openturns"]["seconds"] / rows["engine"]["seconds"]
    for k, v in ratios.items():
        print(f"{k}: {v:.2f}")
    rss, secs = peak_memory(args.memory_samples, args.block)
    print(f"peak resident memory for {args.memory_samples:.0e} samples: {rss / 2**20:.0f} MiB ({secs:.1f} s)")
    rare_row = rare(10**5)
    print("rare event P = 1e-6:", {k: (f"{v:.3g}" if isinstance(v, float) else v) for k, v in rare_row.items()})
    doc = {"samples": args.samples, "block": args.block, "timings": rows, "ratios": ratios,
           "memory": {"samples": args.memory_samples, "peak_rss_bytes": rss, "seconds": secs},
           "rare_event": rare_row}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(doc, indent=2))
    print(f"written: {args.out}")


if __name__ == "__main__":
    main()
