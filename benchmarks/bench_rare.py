"""Rare events on the A.2 study at the closed forms (issue 13): model runs and CPU time to reach
P = 1e-6 with subset simulation, its stated CoV against its scatter over many seeds, and the CLI's
design factor at beta = 4.75 by subset simulation, timed as a whole process.

    python benchmarks/bench_rare.py [--seeds 50] [--per-level 10000]

The A.2 study (studies/a2_probabilistic): the level y6 with P(E_B > y6) = 1e-6 is first found
by one long subset run (10 x the per-level samples); each seed's run then estimates P(E_B > y6).
Writes benchmarks/results/rare.json.
"""

import argparse
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from flexbarrier import Study
from reliability import subset_tail

ROOT = Path(__file__).resolve().parents[1]
STUDY = ROOT / "studies" / "a2_probabilistic" / "a2_study.toml"


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=50)
    p.add_argument("--per-level", type=int, default=10_000)
    args = p.parse_args(argv)
    study = Study.from_toml(STUDY)
    model = study.model()

    def f(x):
        return np.asarray(model(x)["energy_kJ"], dtype=float)

    ref = subset_tail(f, study.joint, 10 * args.per_level, seed=10**6, p_min=1e-6)
    y6 = ref.quantile(1e-6)["quantile"]
    est, covs, calls, cpu = [], [], [], []
    for seed in range(args.seeds):
        t0 = time.process_time()
        c = subset_tail(f, study.joint, args.per_level, seed=seed, p_min=1e-6)
        cpu.append(time.process_time() - t0)
        e = c.exceedance(y6)
        est.append(e["probability"])
        covs.append(e["cov"])
        calls.append(c.n_calls)
    est = np.array(est)
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "flexbarrier", "calibrate", str(STUDY), "--beta", "4.75",
                           "--method", "subset", "--json"], capture_output=True, text=True, check=True, cwd=ROOT)
    wall = time.perf_counter() - t0
    doc = json.loads(done.stdout)
    out = {"y_1e-6_kJ": y6, "reference_model_runs": ref.n_calls, "per_level": args.per_level, "seeds": args.seeds,
           "model_runs_per_estimate": int(np.mean(calls)), "cpu_s_per_estimate": float(np.mean(cpu)),
           "mean_estimate_over_1e-6": float(est.mean() / 1e-6), "scatter_cov": float(est.std(ddof=1) / est.mean()),
           "stated_cov_mean": float(np.mean(covs)),
           "cli_calibrate_beta_4.75": {"wall_s": wall, "design_factor": doc["design_factor"], "ci": doc["ci"],
                                       "model_runs": doc["samples"]},
           "plain_mc_runs_for_10pct_cov_at_1e-6": int(math.ceil((1 - 1e-6) / (1e-6 * 0.1**2)))}
    res = ROOT / "benchmarks" / "results"
    res.mkdir(exist_ok=True)
    (res / "rare.json").write_text(json.dumps(out, indent=2))
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
