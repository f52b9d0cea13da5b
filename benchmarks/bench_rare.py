"""Rare events on the A.2 study at the closed forms (issue 13): model runs and CPU time to reach
P = 1e-6 by subset simulation, its stated CoV against its real scatter over many seeds, the coverage
of its intervals against the 10^9-sample Monte Carlo reference, and the CLI's design factor at
beta = 4.75 by subset simulation, timed as a whole process.

    python benchmarks/bench_rare.py [--seeds 400]

The A.2 study (studies/a2_probabilistic): the level y6 with P(E_B > y6) = 1e-6 is first found by one
long subset run (10^5 a level). Each configuration then runs --seeds independent subset runs and
reads P(E_B > y6) (scatter, stated CoV) and P(E_B > 68,602 kJ), whose 10^9-sample Monte Carlo value
(tests/data/a2_mc_1e9.csv, from studies/rare_events) the intervals should cover. Configurations:
pCN alone (``axes=False``, the sampler of earlier versions) and the default kernels, at 10^4 a
level, and the default at 16,000 and 16,600 a level (96,000 and 99,600 runs). Au & Beck's CoV (the
same runs without their genealogy) is reported beside the stated one. Importance sampling at the
FORM point of P(E_B > 68,602 kJ) (its scatter and coverage at that level), 1,500 and 3,000
samples, the search for other design points counted in each estimate's runs. Writes
benchmarks/results/rare.json.
"""

import argparse
import dataclasses
import json
import math
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
from scipy.stats import beta

from flexbarrier import Study
from reliability import design_points, importance_sampling, subset_tail

ROOT = Path(__file__).resolve().parents[1]
STUDY = ROOT / "studies" / "a2_probabilistic" / "a2_study.toml"
MC_REF = ROOT / "tests" / "data" / "a2_mc_1e9.csv"
CONFIGS = {"pCN alone, 10^4 a level": (10_000, False), "default, 10^4 a level": (10_000, True),
           "default, 16,000 a level": (16_000, True), "default, 16,600 a level": (16_600, True)}


def _config(f, joint, n, axes, seeds, y6, ref):
    est, covs, ab, cover, calls, cpu = [], [], [], [], [], []
    for seed in seeds:
        t0 = time.process_time()
        c = subset_tail(f, joint, n, seed=seed, p_min=1e-6, axes=axes)
        cpu.append(time.process_time() - t0)
        e = c.exceedance(y6)
        est.append(e["probability"])
        covs.append(e["cov"])
        ab.append(dataclasses.replace(c, ancestors=()).exceedance(y6)["cov"])
        r = c.exceedance(ref.level_kJ)
        cover.append(r["ci_low"] <= ref.probability <= r["ci_high"])
        calls.append(c.n_calls)
    est = np.array(est)
    scatter = float(est.std(ddof=1) / est.mean())
    return {"samples_per_level": n, "model_runs_per_estimate": int(np.mean(calls)),
            "cpu_s_per_estimate": float(np.median(cpu)), "mean_estimate_over_1e-6": float(est.mean() / 1e-6),
            "scatter_cov": scatter, "scatter_cov_se": scatter / math.sqrt(2 * (len(est) - 1)),
            "stated_cov_mean": float(np.mean(covs)), "au_beck_cov_mean": float(np.mean(ab)),
            "coverage_of_mc_reference": float(np.mean(cover)),
            "runs_for_10pct_cov": int(np.mean(calls) * (scatter / 0.1) ** 2)}


def _importance(f, joint, ref, seeds, n):
    """Importance sampling at the FORM point of P(E_B > ref level), with the check for other design
    points done once (deterministic: its runs are counted in every estimate's)."""
    def g(x):
        return ref.level_kJ - f(x)
    first = importance_sampling(g, joint, n, seed=0, check=True)
    start = design_points(g, joint)[0]
    est, covs, cover, cpu = [], [], [], []
    for seed in seeds:
        t0 = time.process_time()
        r = importance_sampling(g, joint, n, seed=seed, form_result=start)
        cpu.append(time.process_time() - t0)
        est.append(r.probability)
        covs.append(r.cov)
        cover.append(r.ci_low <= ref.probability <= r.ci_high)
    est = np.array(est)
    scatter = float(est.std(ddof=1) / est.mean())
    runs = first.n_calls
    return {"samples": n, "model_runs_per_estimate": runs, "form_check_runs": runs - n, "trusted": first.trusted,
            "cpu_s_per_estimate_after_form": float(np.median(cpu)),
            "mean_estimate_over_mc": float(est.mean() / ref.probability), "scatter_cov": scatter,
            "scatter_cov_se": scatter / math.sqrt(2 * (len(est) - 1)), "stated_cov_mean": float(np.mean(covs)),
            "coverage_of_mc_reference": float(np.mean(cover)),
            "runs_for_10pct_cov": int(runs - n + n * (scatter / 0.1) ** 2)}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=400)
    args = p.parse_args(argv)
    study = Study.from_toml(STUDY)
    model = study.model()

    def f(x):
        return np.asarray(model(x)["energy_kJ"], dtype=float)

    mc = pd.read_csv(MC_REF, comment="#")
    row = mc[mc.level_kJ.round() == 68602].iloc[0]
    k, n_mc = int(row.exceedances), int(row.samples)
    ref = SimpleNamespace(level_kJ=float(row.level_kJ), probability=k / n_mc, model_runs=n_mc,   # Clopper-Pearson
                          ci_low=float(beta.ppf(0.025, k, n_mc - k + 1)),
                          ci_high=float(beta.ppf(0.975, k + 1, n_mc - k)))
    long = subset_tail(f, study.joint, 100_000, seed=10**6, p_min=1e-6)
    y6 = long.quantile(1e-6)["quantile"]
    out = {"y_1e-6_kJ": y6, "reference_model_runs": long.n_calls, "seeds": args.seeds,
           "mc_reference": {"level_kJ": float(ref.level_kJ), "probability": float(ref.probability),
                            "ci": [float(ref.ci_low), float(ref.ci_high)], "samples": int(ref.model_runs)}}
    for name, (n, axes) in CONFIGS.items():
        out[name] = _config(f, study.joint, n, axes, range(args.seeds), y6, ref)
        print(name, json.dumps(out[name]), flush=True)
    for n in (1500, 3000):
        name = f"importance sampling at the FORM point, {n:,} samples (at the MC level)"
        out[name] = _importance(f, study.joint, ref, range(args.seeds), n)
        print(name, json.dumps(out[name]), flush=True)
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "flexbarrier", "calibrate", str(STUDY), "--beta", "4.75",
                           "--method", "subset", "--json"], capture_output=True, text=True, check=True, cwd=ROOT)
    wall = time.perf_counter() - t0
    doc = json.loads(done.stdout)
    out["cli_calibrate_beta_4.75"] = {"wall_s": wall, "design_factor": doc["design_factor"], "ci": doc["ci"],
                                      "model_runs": doc["samples"]}
    out["plain_mc_runs_for_10pct_cov_at_1e-6"] = int(math.ceil((1 - 1e-6) / (1e-6 * 0.1**2)))
    res = ROOT / "benchmarks" / "results"
    res.mkdir(exist_ok=True)
    (res / "rare.json").write_text(json.dumps(out, indent=2))
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
