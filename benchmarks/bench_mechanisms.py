"""Throughput of the deterministic mechanisms: vectorised chunks against a pure-Python loop.

What every Monte Carlo sample runs through: the default mechanisms (both pile-up forms and
run-up) plus the governing maximum, for the A.2 event with the four inputs a study usually
marks uncertain (friction angle, pressure coefficient, velocity, depth) varying per sample.
Both ways are measured side by side in one run, so their ratio is meaningful on a shared,
noisy machine. Peak memory per chunk is measured with tracemalloc.

    python benchmarks/bench_mechanisms.py            # 10^7 samples (about 2 s + the loop)
    python benchmarks/bench_mechanisms.py --quick    # 10^6 samples

Writes benchmarks/results/mechanisms.json.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import time
import tracemalloc
from pathlib import Path

import numpy as np

from flexbarrier import DEFAULT_MECHANISMS, evaluate, governing

G = 9.81
A2 = dict(volume=300.0, density=1800.0, discharge=13.5, deposit_angle=11.0, path_angle=0.0)


def sample(rng, n):
    """The uncertain inputs of the A.2 study, one chunk."""
    return dict(A2,
                velocity=rng.lognormal(math.log(9.0), 0.2, n),
                depth=rng.lognormal(math.log(0.5), 0.2, n),
                basal_friction_angle=rng.uniform(8.0, 35.0, n),
                pressure_coefficient=rng.uniform(0.5, 3.0, n))


def scalar_governing(V, rho, U, h, Q, phi, gamma, theta, alpha):
    """The same formulas, one sample at a time, in plain Python (math module)."""
    mu = math.tan(math.radians(phi))
    vt = V / Q
    lumped = 0.5 * rho * V * U * U
    d = mu * math.cos(math.radians(alpha)) - math.sin(math.radians(alpha))
    best = 0.0
    for inv in (d * G / (gamma * U), d * G**0.4 * U**0.2 / (5.0 * h**0.6)):   # 6.11a, 6.11b
        y = inv * vt
        e = min(lumped * (1 - 0.5 * min(1.0, y)) / max(1.0, y), lumped)         # 6.12, 6.13
        best = max(best, e)
    th = math.radians(theta)
    c = th + math.radians(alpha)
    s = math.sin(th) + mu * math.cos(th)
    ts = U**3 * math.sin(c) * math.cos(c) / (8 * h * G**2 * s * s)              # 6.17
    t = min(ts, vt)
    e = lumped * (t / vt) * (1 - (2 / 3) * math.sqrt(t / ts))                    # 6.16-6.19
    return max(best, e)


def run_vectorised(n, chunk, seed):
    rng = np.random.default_rng(seed)
    done, t_eval, t_sample, total = 0, 0.0, 0.0, 0.0
    while done < n:
        m = min(chunk, n - done)
        t0 = time.perf_counter()
        x = sample(rng, m)
        t1 = time.perf_counter()
        energy, _ = governing(evaluate(x, DEFAULT_MECHANISMS))
        t2 = time.perf_counter()
        total += float(energy.sum())
        t_sample += t1 - t0
        t_eval += t2 - t1
        done += m
    return t_eval, t_sample, total / n


def run_python(n, seed):
    rng = np.random.default_rng(seed)
    x = sample(rng, n)
    cols = [x["velocity"].tolist(), x["depth"].tolist(), x["basal_friction_angle"].tolist(),
            x["pressure_coefficient"].tolist()]
    t0 = time.perf_counter()
    out = [scalar_governing(300.0, 1800.0, U, h, 13.5, phi, g, 11.0, 0.0) for U, h, phi, g in zip(*cols)]
    elapsed = time.perf_counter() - t0
    ref, _ = governing(evaluate(x, DEFAULT_MECHANISMS))
    agree = float(np.max(np.abs(np.asarray(out) / ref - 1.0)))
    return elapsed, agree


def peak_memory(chunk, seed):
    rng = np.random.default_rng(seed)
    x = sample(rng, chunk)
    tracemalloc.start()
    governing(evaluate(x, DEFAULT_MECHANISMS))
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--samples", type=int, default=10**7)
    p.add_argument("--chunk", type=int, default=1 << 15)
    p.add_argument("--python-samples", type=int, default=2 * 10**5)
    p.add_argument("--quick", action="store_true", help="10^6 samples, 5x10^4 in the loop")
    p.add_argument("--seed", type=int, default=20150501)
    p.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "mechanisms.json")
    args = p.parse_args(argv)
    if args.quick:
        args.samples, args.python_samples = 10**6, 5 * 10**4

    run_vectorised(min(args.samples, 10 * args.chunk), args.chunk, args.seed)  # warm up
    t_eval, t_sample, mean = run_vectorised(args.samples, args.chunk, args.seed)
    t_py, agree = run_python(args.python_samples, args.seed)
    vec_rate = args.samples / t_eval
    py_rate = args.python_samples / t_py
    peaks = {c: peak_memory(c, args.seed) for c in (args.chunk // 4, args.chunk, 4 * args.chunk)}
    result = {
        "samples": args.samples, "chunk": args.chunk,
        "vectorised_samples_per_s": vec_rate,
        "sampling_samples_per_s": args.samples / t_sample,
        "python_loop_samples_per_s": py_rate, "python_loop_samples": args.python_samples,
        "speedup_vs_python": vec_rate / py_rate,
        "max_relative_difference_python_vs_vectorised": agree,
        "peak_bytes_per_sample": {str(c): peaks[c] / c for c in peaks},
        "mean_governing_energy_kJ": mean / 1e3,
        "machine": {"python": platform.python_version(), "numpy": np.__version__,
                    "processor": platform.processor() or platform.machine()},
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2))
    print(f"vectorised, chunks of {args.chunk}: {vec_rate / 1e6:.1f} M samples/s "
          f"({args.samples:.0e} samples in {t_eval:.2f} s; sampling {args.samples / t_sample / 1e6:.1f} M/s)")
    print(f"pure-Python loop: {py_rate / 1e6:.3f} M samples/s ({args.python_samples} samples)")
    print(f"speed-up: {vec_rate / py_rate:.0f}x   (results agree to {agree:.1e})")
    for c, b in peaks.items():
        print(f"peak memory, chunk {c}: {b / 1e6:.1f} MB = {b / c:.0f} bytes/sample")
    print(f"written: {args.out}")


if __name__ == "__main__":
    main()
