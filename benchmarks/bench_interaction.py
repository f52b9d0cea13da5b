"""Dynamic interaction model (issue 12): CPU per sample of the compiled core on the A.2 study's
ranges, one thread and all threads, against solve_ivp on the same right-hand side, and their
agreement on 300 samples.

    python benchmarks/bench_interaction.py [--samples 100000]

Writes benchmarks/results/interaction.json. CPU time is process time (all threads), measured
after a warm-up call so that numba's compilation (or its cache load) is not counted; the wall time
of the first call is reported on its own.
"""

import argparse
import json
import time
from pathlib import Path

import numpy as np

from flexbarrier import BarrierCurve, interaction_batch, interaction_ivp

BASE = dict(volume=300.0, density=1800.0, depth=0.5, discharge=13.5, path_angle=0.0, deposit_angle=11.0,
            barrier_width=3.0)
KW = dict(barrier_mass=2000.0, damping=2e4)


def draws(n, seed=0, static=True):
    """The A.2 study's distributions (studies/a2_probabilistic/a2_study.toml), sampled directly."""
    rng = np.random.default_rng(seed)
    s = np.sqrt(np.log(1 + 0.2**2))
    x = dict(BASE, velocity=9.0 * np.exp(rng.normal(-s * s / 2, s, n)),
             depth=0.5 * np.exp(rng.normal(-s * s / 2, s, n)),
             basal_friction_angle=rng.triangular(8.0, 11.0, 35.0, n),
             pressure_coefficient=rng.triangular(0.5, 1.0, 3.0, n))
    x["earth_pressure_coefficient"] = 1.0 if static else 0.0
    return x


def timed(fn):
    c0, w0 = time.process_time(), time.perf_counter()
    out = fn()
    return out, time.process_time() - c0, time.perf_counter() - w0


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, default=100_000)
    n = ap.parse_args(argv).samples
    curve = BarrierCurve.from_rating("brake", 3000, 6.0)
    doc = {"samples": n, "curve": curve.name, "static_load": "earth, K = 1, w_b = 3 m", "until": "peak"}
    x1 = draws(1)
    _, _, doc["first_call_wall_s (compile or cache load)"] = timed(
        lambda: interaction_batch(x1, curve, t_max=600.0, until="peak", **KW))
    for form in ("lo2000", "hubl2009"):
        x = draws(n)
        for threads in (1, None):
            r, cpu, wall = timed(lambda x=x, form=form, threads=threads: interaction_batch(
                x, curve, t_max=600.0, form=form, until="peak", threads=threads, **KW))
            key = f"{form}_{'1_thread' if threads == 1 else 'all_threads'}"
            doc[key] = {"cpu_us_per_sample": cpu / n * 1e6, "wall_us_per_sample": wall / n * 1e6,
                        "steps_mean": float(np.mean(r.history["steps"])),
                        "unfinished": int((~r.history["done"]).sum())}
        # agreement with solve_ivp (DOP853, rtol 1e-8) on 300 samples, and its cost
        m = 300
        xs = draws(m, seed=1)
        b = interaction_batch(xs, curve, t_max=600.0, form=form, **KW)
        worst = {"barrier_energy": 0.0, "peak_force": 0.0, "max_deflection": 0.0}
        c0 = time.process_time()
        for i in range(m):
            xi = {k: (float(v[i]) if np.ndim(v) else v) for k, v in xs.items()}
            r = interaction_ivp(xi, curve, t_max=600.0, form=form, **KW)
            for f in worst:
                ref = float(getattr(r, f))
                worst[f] = max(worst[f], abs(float(getattr(b, f)[i]) / ref - 1) if ref else 0.0)
        doc[f"{form}_vs_solve_ivp_300"] = {"max_rel_diff": worst,
                                            "ivp_cpu_ms_per_sample": (time.process_time() - c0) / m * 1e3}
    print(json.dumps(doc, indent=2))
    out = Path(__file__).parent / "results" / "interaction.json"
    out.write_text(json.dumps(doc, indent=2) + "\n")


if __name__ == "__main__":
    main()
