"""The A.2 event made probabilistic: exceedance curves, Sobol indices, design factors and
barrier selection across target probabilities.

    python studies/a2_probabilistic/run.py [--quick] [--out DIR]

Writes to the output folder (default ./output beside this file): the simulate tables and
figure, the Sobol bar chart, design_factors.csv/png and selection.csv, and summary.json.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

from flexbarrier import (  # noqa: E402
    RATING_CAVEAT,
    Study,  # noqa: E402
    calibrate_targets,
    select_targets,
    sensitivity,
    simulate,
)

HERE = Path(__file__).resolve().parent


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="10^5 samples, 2 x 10^5 for Sobol")
    p.add_argument("--out", type=Path, default=HERE / "output")
    args = p.parse_args(argv)
    study = Study.from_toml(HERE / "a2_study.toml")
    n = 10**5 if args.quick else None
    n_sobol = 2 * 10**5 if args.quick else None
    sim = simulate(study, samples=n, out=args.out, progress=False)
    sens = sensitivity(study, samples=n_sobol, out=args.out)
    targets = [1e-2, 3e-3, 1e-3] if args.quick else [1e-2, 3e-3, 1e-3, 3e-4, 1e-4]
    n_cal = n or 4 * 10**6
    # one Monte Carlo run serves every target (calibration; selection)
    rows = [{k: c[k] for k in ("target", "beta", "nominal_energy_kJ", "design_energy_kJ", "design_factor",
                               "velocity_factor")} | {"F_ci_low": c["ci"][0], "F_ci_high": c["ci"][1]}
            for c in calibrate_targets(study, targets, samples=n_cal, progress=False)]
    sel_rows = [{"target": s["target"], "selected": s["selected"]["name"] if s["selected"] else "none",
                 "rating_kJ": s["selected"]["energy_rating_kJ"] if s["selected"] else None,
                 "message": s.get("message", "")}
                for s in select_targets(study, targets, samples=n_cal, progress=False)]
    factors = pd.DataFrame(rows)
    factors.to_csv(args.out / "design_factors.csv", index=False)
    pd.DataFrame(sel_rows).to_csv(args.out / "selection.csv", index=False)
    fig, ax = plt.subplots(figsize=(6, 4), constrained_layout=True)
    ax.semilogx(factors.target, factors.design_energy_kJ, "o-", label="design E_B (quantile 1 - P)")
    ax.fill_between(factors.target, factors.F_ci_low * factors.nominal_energy_kJ,
                    factors.F_ci_high * factors.nominal_energy_kJ, alpha=0.25, label="95 % interval")
    ax.axhline(factors.nominal_energy_kJ.iloc[0], color="k", ls=":", label="nominal (A.2: 2,322 kJ)")
    ax.axhline(3000, color="C3", ls="--", label="A.2 practice: rounded up to 3,000 kJ")
    ax.invert_xaxis()
    ax.set_xlabel("target exceedance probability P")
    ax.set_ylabel("E_B [kJ]")
    ax.set_title("A.2 event: design energy against target probability", fontsize=9)
    ax.legend(fontsize=7)
    fig.text(0.01, 0.005, RATING_CAVEAT, fontsize=5, color="0.3")
    fig.savefig(args.out / "design_factors.png", dpi=120)
    plt.close(fig)
    e = sim["outputs"]["energy_kJ"]
    p3000 = next(r for r in e["exceedance"] if r["level"] == 3000.0)
    summary = {"samples": sim["samples"], "seed": sim["seed"], "nominal_energy_kJ": sim["nominal_energy_kJ"],
               "mean_energy_kJ": e["mean"], "quantiles_kJ": e["quantiles"],
               "P_exceed_3000kJ": p3000["probability"], "P_exceed_3000kJ_ci": [p3000["ci_low"], p3000["ci_high"]],
               "sobol": sens["indices"], "sobol_summary": sens["summary"],
               "design_factors": rows, "selection": sel_rows}
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
    print(f"P(E_B > 3000 kJ) = {p3000['probability']:.4f} [{p3000['ci_low']:.4f}, {p3000['ci_high']:.4f}]")
    print(sens["summary"])
    print(factors.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    print(pd.DataFrame(sel_rows).to_string(index=False))
    print(f"written: {args.out}")


if __name__ == "__main__":
    main()
