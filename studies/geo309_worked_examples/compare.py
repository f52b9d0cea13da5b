"""Print the numbers of GEO Report No. 309, Appendix A, beside the tool's.

Run from anywhere:  python studies/geo309_worked_examples/compare.py [--out DIR]

Each line gives the quantity, the value the report prints, the tool's value at the
same precision, and the erratum of docs/errata.md where they differ. The comparison
table is also written as CSV to the output folder (default: ./output beside this file).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd

from flexbarrier import Scene, assess

HERE = Path(__file__).resolve().parent

# (scene file, mechanism, column, label, printed value as a string, decimals, erratum)
ROWS = [
    ("a1.toml", "lumped-mass", "energy_kJ", "A.1 lumped mass E_B [kJ]", "12,150", 0, "E1"),
    ("a1.toml", "wartmann-salzmann", "energy_kJ", "A.1 Wartmann & Salzmann E_B [kJ]", "3,936", 0, "E2"),
    ("a2.toml", "pile-up-lo2000", "duration_s", "A.2 pile-up T_s [s]", "4.7", 1, ""),
    ("a2.toml", "pile-up-lo2000", "energy_kJ", "A.2 pile-up E_B [kJ]", "2,323", 0, "E5"),
    ("a2.toml", "run-up", "duration_s", "A.2 run-up T_s, ramp 11 deg [s]", "2.4", 1, ""),
    ("a2.toml", "run-up", "energy_kJ", "A.2 run-up E_B, ramp 11 deg [kJ]", "799", 0, ""),
    ("a2.toml", "run-up", "runup_height_m", "A.2 run-up H_D, ramp 11 deg [m]", "2.0", 1, "E6"),
    ("a2_no_ramp_friction.toml", "run-up", "duration_s", "A.2 run-up T_s, ramp 0 [s]", "9.7", 1, ""),
    ("a2_no_ramp_friction.toml", "run-up", "energy_kJ", "A.2 run-up E_B, ramp 0 [kJ]", "3,196", 0, ""),
    ("a2_no_ramp_friction.toml", "run-up", "runup_height_m", "A.2 run-up H_D, ramp 0 [m]", "4.1", 1, ""),
]


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=HERE / "output")
    args = p.parse_args(argv)
    cache = {}
    records = []
    for fname, mech, col, label, printed, dec, erratum in ROWS:
        if fname not in cache:
            cache[fname] = assess(Scene.from_toml(HERE / fname)).set_index("mechanism")
        value = cache[fname].loc[mech, col]
        tool = f"{value:,.{dec}f}"
        records.append({"quantity": label, "report": printed, "flexbarrier": tool,
                        "exact": value, "agrees": tool == printed, "erratum": erratum})
    e_h = assess(Scene.from_toml(HERE / "a2.toml")).attrs["energy_height_m"]
    records.append({"quantity": "A.1/A.2 energy height U0^2/2g [m]", "report": "4.1",
                    "flexbarrier": f"{e_h:.1f}", "exact": e_h, "agrees": f"{e_h:.1f}" == "4.1",
                    "erratum": ""})
    table = pd.DataFrame(records)
    with pd.option_context("display.width", 120, "display.max_colwidth", 40):
        print(table.drop(columns="exact").to_string(index=False))
    args.out.mkdir(parents=True, exist_ok=True)
    table.to_csv(args.out / "appendix_a_comparison.csv", index=False)
    print(f"\nwritten: {args.out / 'appendix_a_comparison.csv'}")
    disagree = table[~table.agrees]
    if (disagree.erratum == "").any():
        raise SystemExit("a value disagrees with the report without a recorded erratum")


if __name__ == "__main__":
    main()
