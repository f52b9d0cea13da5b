"""Where velocity dominates the impact energy, and where it stops: total Sobol indices of E_B
across a sweep of the velocity's coefficient of variation, with the discharge held and with the
width held.

    python studies/velocity_dominance/run.py [--quick] [--out DIR]

The other inputs keep the uncertainties of studies/a2_probabilistic (depth CoV 0.2, friction
triangular 8-11-35 deg, pressure coefficient triangular 0.5-1-3). Writes sweep.csv and
velocity_dominance.png.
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
    read_toml,  # noqa: E402
    sensitivity,  # noqa: E402
)

HERE = Path(__file__).resolve().parent
BASE = HERE.parent / "a2_probabilistic" / "a2_study.toml"


def study(cov, held):
    d = read_toml(BASE)
    d["uncertain"]["velocity"]["std"] = 9.0 * cov
    if held == "width":
        d["debris"].pop("discharge")
        d["debris"]["width"] = 3.0          # 13.5 / (9 x 0.5): the same nominal event
    return Study.from_dict(d)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true")
    p.add_argument("--out", type=Path, default=HERE / "output")
    args = p.parse_args(argv)
    covs = [0.05, 0.2, 0.4] if args.quick else [0.02, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4]
    budget = 10**5 if args.quick else 10**6
    rows = []
    for held in ("discharge", "width"):
        for cov in covs:
            doc = sensitivity(study(cov, held), samples=budget, seed=7)
            for r in doc["indices"]:
                rows.append({"held": held, "velocity_cov": cov, **r})
    df = pd.DataFrame(rows)
    args.out.mkdir(parents=True, exist_ok=True)
    df.to_csv(args.out / "sweep.csv", index=False)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True, constrained_layout=True)
    for ax, (held, g) in zip(axes, df.groupby("held", sort=False)):
        for name, gi in g.groupby("input", sort=False):
            ax.errorbar(gi.velocity_cov, gi.ST, yerr=gi.ST_conf, marker="o", capsize=2, label=name)
        ax.set_title(f"{held} held (E_B ~ U^{3 if held == 'discharge' else 4} for pile-up)", fontsize=9)
        ax.set_xlabel("coefficient of variation of the velocity")
        ax.set_ylabel("total Sobol index of E_B")
        ax.legend(fontsize=7)
    fig.savefig(args.out / "velocity_dominance.png", dpi=120)
    plt.close(fig)
    piv = df.pivot_table(index=["held", "velocity_cov"], columns="input", values="ST")
    piv["velocity dominates"] = piv["velocity"] >= piv.drop(columns="velocity").max(axis=1)
    print(piv.to_string(float_format=lambda v: f"{v:.3f}"))
    print(f"written: {args.out}")


if __name__ == "__main__":
    main()
