"""Rare events on the A.2 study: the exceedance curve of the governing E_B from 10^-1 to 10^-6 by
plain Monte Carlo, randomised QMC, importance sampling and subset simulation, each with its cost
and interval, and the design factors at beta = 3.09, 3.72, 4.26 and 4.75 from each.

    python studies/rare_events/run.py [--quick] [--out DIR] [--mc 1e9]

The study is studies/a2_probabilistic at the closed forms (velocity and depth lognormal, friction
angle and pressure coefficient triangular; discharge held). Plain Monte Carlo at 10^9 samples is
the reference the closed forms afford (10^-6 is then seen about 1,000 times; 5 minutes of CPU). Writes curve.csv,
design_factors.csv, summary.json and rare_events.png.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from scipy import special  # noqa: E402

from flexbarrier import RATING_CAVEAT, Study  # noqa: E402
from reliability import importance_sampling, monte_carlo, subset_tail  # noqa: E402

HERE = Path(__file__).resolve().parent
A2 = HERE.parent / "a2_probabilistic" / "a2_study.toml"
BETAS = (3.09, 3.72, 4.26, 4.75)


def _cpu(fn):
    t0 = time.process_time()
    out = fn()
    return out, time.process_time() - t0


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="small sample counts (the test suite runs this)")
    p.add_argument("--out", type=Path, default=HERE / "output")
    p.add_argument("--mc", type=float, default=1e9, help="plain Monte Carlo samples (the reference; 1e8 for a "
                   "quicker one)")
    p.add_argument("--seed", type=int, default=309)
    args = p.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    q = args.quick
    study = Study.from_toml(A2)
    model = study.model()
    nominal = study.nominal_energy_kJ()

    def energy(x):
        return {"energy_kJ": np.asarray(model(x)["energy_kJ"], dtype=float)}

    n_mc = int(1e6 if q else args.mc)
    n_qmc = int(2**17 * 10 if q else 2**20 * 10)
    n_level = 2000 if q else 10_000
    n_is = 1000 if q else 4000
    levels = np.geomspace(2e3, 8e4, 7 if q else 25)

    # plain Monte Carlo and randomised QMC, counted exactly at every level
    mc, cpu_mc = _cpu(lambda: monte_carlo(energy, study.joint, n_mc, seed=args.seed, levels={"energy_kJ": levels},
                                          progress=False))
    qmc, cpu_qmc = _cpu(lambda: monte_carlo(energy, study.joint, n_qmc, seed=args.seed, sampler="sobol",
                                            levels={"energy_kJ": levels}, progress=False))
    # subset simulation: one run, the whole tail
    sus, cpu_sus = _cpu(lambda: subset_tail(lambda x: energy(x)["energy_kJ"], study.joint, n_level, seed=args.seed,
                                            p_min=1e-6))
    is_rows = _importance_rows(energy, study, levels, n_is, args.seed)
    curve = pd.DataFrame(_sampling_rows(mc, cpu_mc, qmc, cpu_qmc, sus, cpu_sus, levels) + is_rows)
    curve.to_csv(args.out / "curve.csv", index=False)
    isc = pd.DataFrame(is_rows)
    fac = pd.DataFrame(_design_factors(mc, qmc, sus, isc, nominal))
    fac.to_csv(args.out / "design_factors.csv", index=False)
    summary = {"seed": args.seed, "quick": q, "nominal_energy_kJ": nominal,
               "cost": {"Monte Carlo": {"model_runs": mc.samples, "cpu_s": cpu_mc},
                        "randomised QMC (Sobol)": {"model_runs": qmc.samples, "cpu_s": cpu_qmc},
                        "subset simulation": {"model_runs": sus.n_calls, "cpu_s": cpu_sus},
                        "importance sampling": {"model_runs": int(isc.model_runs.sum()),
                                                "cpu_s": float(isc.cpu_s.sum()),
                                                "untrusted_levels": int((isc.trusted == False).sum())}},  # noqa: E712
               "caveat": RATING_CAVEAT}
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
    _figure(curve, fac, nominal, args.out / "rare_events.png", mc.samples)
    print(fac.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    print(json.dumps(summary["cost"], indent=1))
    print(f"written: {args.out}")
    return summary


def _sampling_rows(mc, cpu_mc, qmc, cpu_qmc, sus, cpu_sus, levels):
    """The exceedance curve's rows of plain MC, randomised QMC (counted exactly at every level) and
    subset simulation (read off its one run)."""
    rows = []
    for name, res, cpu in (("Monte Carlo", mc, cpu_mc), ("randomised QMC (Sobol)", qmc, cpu_qmc)):
        for r in res.exceedance("energy_kJ").itertuples():
            rows.append({"method": name, "level_kJ": r.level, "probability": r.probability, "ci_low": r.ci_low,
                         "ci_high": r.ci_high, "model_runs": res.samples, "cpu_s": cpu})
    for lv in levels:
        e = sus.exceedance(lv)
        rows.append({"method": "subset simulation", "level_kJ": lv, "probability": e["probability"],
                     "ci_low": e["ci_low"], "ci_high": e["ci_high"], "model_runs": sus.n_calls, "cpu_s": cpu_sus})
    return rows


def _importance_rows(energy, study, levels, n_is, seed):
    """Importance sampling at the FORM point of each level, with the check for other design points."""
    is_rows = []
    for k, lv in enumerate(levels):
        def g(x, lv=lv):
            return lv - energy(x)["energy_kJ"]
        r, cpu = _cpu(lambda g=g, k=k: importance_sampling(g, study.joint, n_is, seed=seed + k, check=True))
        is_rows.append({"method": "importance sampling", "level_kJ": lv, "probability": r.probability,
                        "ci_low": r.ci_low, "ci_high": r.ci_high, "model_runs": r.n_calls, "cpu_s": cpu,
                        "trusted": r.trusted, "warning": r.warning})
    return is_rows


def _design_factors(mc, qmc, sus, isc, nominal):
    """Design factors F = E_p / E_nominal at each beta, from each method."""
    factors = []
    ps = [float(special.ndtr(-b)) for b in BETAS]
    for name, res in (("Monte Carlo", mc), ("randomised QMC (Sobol)", qmc)):
        qt = res.quantiles("energy_kJ", [1 - p_ for p_ in ps])
        for b, p_, r in zip(BETAS, ps, qt.itertuples()):
            factors.append({"method": name, "beta": b, "P": p_, "design_energy_kJ": r.quantile,
                            "F": r.quantile / nominal, "F_ci_low": r.ci_low / nominal, "F_ci_high": r.ci_high / nominal,
                            "model_runs": res.samples})
    for b, p_ in zip(BETAS, ps):
        qq = sus.quantile(p_)
        factors.append({"method": "subset simulation", "beta": b, "P": p_, "design_energy_kJ": qq["quantile"],
                        "F": qq["quantile"] / nominal, "F_ci_low": qq["ci_low"] / nominal,
                        "F_ci_high": qq["ci_high"] / nominal, "model_runs": sus.n_calls})
    # IS: the level where its curve crosses P, by log-log interpolation between the levels run
    ok = isc[isc.probability > 0]
    for b, p_ in zip(BETAS, ps):
        lp, ll = np.log(ok.probability.to_numpy()[::-1]), np.log(ok.level_kJ.to_numpy()[::-1])
        inside = lp.min() <= math.log(p_) <= lp.max()
        e = float(np.exp(np.interp(math.log(p_), lp, ll))) if inside else math.nan
        factors.append({"method": "importance sampling", "beta": b, "P": p_, "design_energy_kJ": e, "F": e / nominal,
                        "F_ci_low": math.nan, "F_ci_high": math.nan, "model_runs": int(isc.model_runs.sum())})
    return factors


def _figure(curve, fac, nominal, path, n_mc):
    fig, (a, b) = plt.subplots(1, 2, figsize=(12, 4.6), constrained_layout=True)
    styles = {"Monte Carlo": ("k", "-"), "randomised QMC (Sobol)": ("C0", "--"),
              "subset simulation": ("C2", "-"), "importance sampling": ("C3", ":")}
    for name, g in curve.groupby("method", sort=False):
        g = g[g.probability > 0]
        col, ls = styles[name]
        runs = int(g.model_runs.iloc[0]) if name != "importance sampling" else int(g.model_runs.sum())
        a.loglog(g.level_kJ, g.probability, color=col, ls=ls, label=f"{name} ({runs:,} runs)")
        a.fill_between(g.level_kJ, np.maximum(g.ci_low, 1e-9), g.ci_high, color=col, alpha=0.12)
    a.set_xlabel("governing E_B [kJ]")
    a.set_ylabel("P(E_B > level) [-]")
    a.set_ylim(1e-7, 1)
    ticks = [2000, 5000, 10000, 20000, 50000]
    a.set_xticks(ticks, [f"{t:,}" for t in ticks])
    a.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    a.set_title(f"P(E_B > level) with 95 % intervals: every method follows the {n_mc:,.0e}-sample\n"
                "Monte Carlo reference down to 10⁻⁶".replace("+0", ""), fontsize=10)
    a.legend(fontsize=8)
    for name, g in fac.groupby("method", sort=False):
        col, ls = styles[name]
        err = np.array([g.F - g.F_ci_low, g.F_ci_high - g.F])
        b.errorbar(g.beta, g.F, yerr=np.where(np.isfinite(err), err, 0), color=col, ls=ls, marker="o", ms=4,
                   capsize=3, label=name)
    b.set_xlabel("target reliability index beta [-]")
    b.set_ylabel(f"design factor F on the nominal E_B ({nominal:,.0f} kJ) [-]")
    top = fac[(fac.method == "Monte Carlo") & (fac.beta == max(BETAS))].iloc[0]
    sus = fac[(fac.method == "subset simulation") & (fac.beta == max(BETAS))].iloc[0]
    held = "holds it" if sus.F_ci_low <= top.F <= sus.F_ci_high else "misses it"
    b.set_title(f"Design factor at beta = {top.beta:g}: F = {top.F:.1f} [{top.F_ci_low:.1f}, {top.F_ci_high:.1f}]"
                f" (Monte Carlo);\nsubset simulation's interval ({int(sus.model_runs):,} runs) {held}", fontsize=10)
    b.legend(fontsize=8)
    fig.supxlabel(RATING_CAVEAT, fontsize=7, color="0.3")   # constrained layout keeps room for it
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
