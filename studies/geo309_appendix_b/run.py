"""Regenerate Tables B1 and B2 of GEO Report No. 309 and measure the time-step error.

    python studies/geo309_appendix_b/run.py [--out DIR] [--quick]

Writes to the output folder (default ./output beside this file):
  table_b1.csv, table_b2.csv   the tables as the tool computes them with the report's scheme
  comparison.csv               every printed cell beside the tool's value
  convergence.csv, convergence.png
                               error of the design energy against the closed form of the same
                               scene, for dt from 1 s down, each scheme, log-log
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from flexbarrier import SCHEMES, march, pileup_lo2000, runup  # noqa: E402  # noqa: E402

HERE = Path(__file__).resolve().parent
A2 = dict(volume=300.0, density=1800.0, velocity=9.0, depth=0.5, discharge=13.5,
          basal_friction_angle=11.0, deposit_angle=11.0, path_angle=0.0)
CASES = {
    # mechanism, inputs, grid of the report table, closed form of the same scene
    "B1": ("pile-up-lo2000", A2, 0.2, 7.0,
           pileup_lo2000(300.0, 1800.0, 9.0, 13.5, 11.0, 0.0, 1.0).energy),
    "B2": ("run-up", dict(A2, ramp_friction_angle=0.0), 0.5, 15.5,
           runup(300.0, 1800.0, 9.0, 0.5, 13.5, 11.0, 0.0, 0.0).energy),
}


def table(name):
    mech, x, dt, t_max, _ = CASES[name]
    r = march(x, mech, dt=dt, t_max=t_max, scheme="report")
    df = pd.DataFrame({"time_s": r.time, **r.columns})
    return r, df


def compare(name, df):
    with open(HERE / f"report_table_{name.lower()}.csv") as fh:
        rows = list(csv.reader(line for line in fh if not line.startswith("#")))
    header, body = rows[0], rows[1:]
    out = []
    for k, row in enumerate(body):
        for col, printed in zip(header[1:], row[1:]):
            value = df[col].iloc[k]
            decimals = len(printed.split(".")[1]) if "." in printed else 0
            tool = "--" if np.isnan(value) else f"{value:.{decimals}f}"
            out.append({"table": name, "time_s": row[0], "column": col, "report": printed,
                        "flexbarrier": tool, "agrees": tool == printed})
    return out


def convergence(dts):
    records = []
    for name, (mech, x, _, _, exact) in CASES.items():
        for scheme in SCHEMES:
            for dt in dts:
                r = march(x, mech, dt=dt, t_max=30.0, scheme=scheme)
                records.append({"table": name, "mechanism": mech, "scheme": scheme, "dt_s": dt,
                                "design_energy_kJ": r.design_energy / 1e3,
                                "closed_form_kJ": exact / 1e3,
                                "relative_error": abs(r.design_energy - exact) / exact})
    return pd.DataFrame(records)


def figure(conv, path):
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    floor = 1e-16
    for ax, (name, group) in zip(axes, conv.groupby("table")):
        for scheme, g in group.groupby("scheme"):
            err = np.maximum(g.relative_error.to_numpy(), floor)
            ax.loglog(g.dt_s, err, "o-", label=scheme)
        dts = np.sort(group.dt_s.unique())
        for order, style in ((1, ":"), (1.5, "--"), (2, "-.")):
            ax.loglog(dts, 0.05 * (dts / dts[-1]) ** order, "k" + style, lw=0.8, label=f"order {order:g}")
        mech = group.mechanism.iloc[0]
        ax.set_title(f"Table {name} scene ({mech}): design energy"
                     + ("\n(product = trapezoid for pile-up)" if mech.startswith("pile-up") else ""))
        ax.set_xlabel("time step dt [s]")
        ax.set_ylabel("relative error against the closed form")
        ax.axhline(1e-12, color="0.7", lw=0.5)
        ax.text(dts[0], 2e-12, "exact to rounding below this line", fontsize=7, color="0.4")
        ax.legend(fontsize=8)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=HERE / "output")
    p.add_argument("--quick", action="store_true", help="fewer time steps (for the test suite)")
    args = p.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    for name in CASES:
        r, df = table(name)
        df.to_csv(args.out / f"table_{name.lower()}.csv", index=False)
        rows += compare(name, df)
        print(f"Table {name}: design energy {r.design_energy / 1e3:.2f} kJ at {r.duration:g} s ({r.status})")
    comp = pd.DataFrame(rows)
    comp.to_csv(args.out / "comparison.csv", index=False)
    print(f"printed cells reproduced: {int(comp.agrees.sum())} of {len(comp)}")
    dts = [1.0, 0.5, 0.2] if args.quick else [1.0, 0.5, 0.2, 0.1, 0.05, 0.02, 0.01]
    conv = convergence(dts)
    conv.to_csv(args.out / "convergence.csv", index=False)
    figure(conv, args.out / "convergence.png")
    for (name, scheme), g in conv.groupby(["table", "scheme"]):
        e = g.relative_error.to_numpy()
        slope = np.polyfit(np.log(g.dt_s), np.log(np.maximum(e, 1e-300)), 1)[0] if e.min() > 1e-12 else float("nan")
        order = f"observed order {slope:.2f}" if np.isfinite(slope) else "exact to rounding"
        if name == "B1" and scheme == "report":   # B.4 on the grid: the error is where T_s falls
            order = "set by the distance from T_s to the nearest grid point, e_A d^2 / (2 T_s)"
        print(f"  {name} {scheme:9s}: error {e.max():.2e} .. {e.min():.2e}, {order}")
    print(f"written: {args.out}")


if __name__ == "__main__":
    main()
