"""Dynamic interaction model: cost per sample of both integrators, and a 10^4-sample Monte Carlo.

    python benchmarks/bench_interaction.py

Writes benchmarks/results/interaction.json.
"""

import json
import time
from pathlib import Path

import numpy as np

from flexbarrier import BarrierCurve, interaction_fixed_step, interaction_ivp

A2 = dict(volume=300.0, density=1800.0, velocity=9.0, depth=0.5, width=3.0, basal_friction_angle=11.0,
          path_angle=0.0, pressure_coefficient=1.0)


def main():
    curve = BarrierCurve.from_rating("brake", 3000, 6.0)
    t0 = time.perf_counter()
    ivp = interaction_ivp(A2, curve, barrier_mass=2000.0, damping=2e4)
    t_ivp = time.perf_counter() - t0
    rng = np.random.default_rng(0)
    n = 10**4
    x = dict(A2, velocity=rng.lognormal(np.log(9), 0.2, n), basal_friction_angle=rng.uniform(8, 35, n),
             pressure_coefficient=rng.uniform(0.5, 3, n))
    t0 = time.perf_counter()
    fs = interaction_fixed_step(x, curve, barrier_mass=2000.0, damping=2e4, dt=5e-3, t_max=40.0)
    t_fs = time.perf_counter() - t0
    check = []
    for i in range(5):
        xi = {k: (v[i] if np.ndim(v) else v) for k, v in x.items()}
        r = interaction_ivp(xi, curve, barrier_mass=2000.0, damping=2e4, t_max=40.0)
        check.append(abs(fs.barrier_energy[i] / r.barrier_energy - 1))
    doc = {"ivp_one_sample_s": t_ivp, "fixed_step_10k_samples_s": t_fs, "fixed_step_per_sample_ms": t_fs / n * 1e3,
           "fixed_step_dt": 5e-3, "t_max": 40.0, "max_rel_diff_barrier_energy_vs_ivp": max(check),
           "a2_barrier_energy_kJ": ivp.barrier_energy / 1e3, "a2_peak_force_kN": ivp.peak_force / 1e3}
    print(json.dumps(doc, indent=2))
    out = Path(__file__).parent / "results" / "interaction.json"
    out.write_text(json.dumps(doc, indent=2))


if __name__ == "__main__":
    main()
