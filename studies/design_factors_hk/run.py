"""Design factors on the nominal impact energy across target probabilities 1e-2 to 1e-4, for a
channelised debris flow and an open-hillslope landslide, against the report's practice of
rounding 2,322 kJ up to 3,000 kJ (a factor of 1.29).

    python studies/design_factors_hk/run.py [--quick] [--out DIR]

Writes design_factors.csv and design_factors.png.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

from flexbarrier import (
    Study,  # noqa: E402
    calibrate_targets,  # noqa: E402
    read_toml,  # noqa: E402
)

HERE = Path(__file__).resolve().parent
PRACTICE = 3000.0 / 2322.48   # A.2: 2,322 kJ rounded up to 3,000 kJ


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true")
    p.add_argument("--out", type=Path, default=HERE / "output")
    args = p.parse_args(argv)
    events = read_toml(HERE / "events.toml")
    targets = [1e-2, 1e-3] if args.quick else [1e-2, 3e-3, 1e-3, 3e-4, 1e-4]
    samples = 10**5 if args.quick else 4 * 10**6
    rows = []
    for name, tables in events.items():
        study = Study.from_dict(dict(tables, name=name))
        for c in calibrate_targets(study, targets, samples=samples, seed=182, progress=False):   # one run
            rows.append({"event": name, "target": c["target"], "beta": c["beta"], "nominal_kJ": c["nominal_energy_kJ"],
                         "design_kJ": c["design_energy_kJ"], "F": c["design_factor"], "F_low": c["ci"][0],
                         "F_high": c["ci"][1], "velocity_factor": c["velocity_factor"]})
    df = pd.DataFrame(rows)
    args.out.mkdir(parents=True, exist_ok=True)
    df.to_csv(args.out / "design_factors.csv", index=False)
    fig, ax = plt.subplots(figsize=(6.5, 4), constrained_layout=True)
    for name, g in df.groupby("event", sort=False):
        ax.semilogx(g.target, g.F, "o-", label=f"{name} (nominal {g.nominal_kJ.iloc[0]:,.0f} kJ)")
        ax.fill_between(g.target, g.F_low, g.F_high, alpha=0.25)
    ax.axhline(PRACTICE, color="k", ls="--", label="A.2 practice: 3,000 / 2,322 = 1.29")
    ax.invert_xaxis()
    ax.set_xlabel("target probability of exceeding F x nominal E_B")
    ax.set_ylabel("design factor F")
    ax.legend(fontsize=7)
    fig.savefig(args.out / "design_factors.png", dpi=120)
    plt.close(fig)
    print(df.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    print(f"written: {args.out}")


if __name__ == "__main__":
    main()
