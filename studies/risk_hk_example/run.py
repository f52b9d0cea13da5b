"""Risk-based choice of a flexible barrier at a Hong Kong-style channelised debris-flow site
(issue 27; every input ILLUSTRATIVE, see README.md).

    python studies/risk_hk_example/run.py [--quick] [--out DIR]

1. Fits a power law lambda(>= v) = a (v / v_min)^-b to the NTHS's three design events
   (design_events.csv) and writes the site's hazard curve, hazard.csv, with the mobility analysis'
   velocity and depth at each volume (linear in ln v between the design events, held beyond them).
2. Runs ``flexbarrier risk`` on it (output/risk.json, its tables and risk.png).
3. Runs ``select`` on the 100-year design event alone (target P(fail) <= 0.01), the practice the
   risk-based choice is compared with.
4. Moves the hazard's tail -- v_max and b -- and reruns the risk (output/tail_sensitivity.csv).

Writes output/summary.json, and without --quick summary.json beside this file: the numbers README.md
quotes (tests/test_studies.py reruns the script and compares).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
V_MIN, V_MAX = 10.0, 1000.0     # m^3: the smallest event counted, the largest credible (ILLUSTRATIVE)


def fit_power_law(events):
    """Least squares of ln lambda on ln v through the design events: (rate at V_MIN, b)."""
    v = np.array([e["volume_m3"] for e in events])
    lam = 1.0 / np.array([e["return_period_years"] for e in events])
    slope, icpt = np.polyfit(np.log(v / V_MIN), np.log(lam), 1)
    return float(math.exp(icpt)), float(-slope)


def write_hazard(path, events, a, b, v_max=V_MAX, rows=9):
    v = np.geomspace(V_MIN, v_max, rows)
    ev = np.array([e["volume_m3"] for e in events])
    cols = {k: np.interp(np.log(v), np.log(ev), [e[k] for e in events]) for k in ("velocity", "depth")}
    lines = ["volume_m3,annual_exceedance_rate,velocity,depth"]
    lines += [f"{x:.6g},{a * (x / V_MIN) ** -b:.8g},{u:.4g},{h:.4g}" for x, u, h in zip(v, cols["velocity"],
                                                                                         cols["depth"])]
    path.write_text("\n".join(lines) + "\n")


def read_events():
    from flexbarrier.io import read_csv_rows
    return [{k: float(x) for k, x in r.items()} for r in read_csv_rows(HERE / "design_events.csv", "no events")]


def design_event_select(samples, out):
    """select on the 100-year event (150 m^3 at 5.5 m/s, 0.5 m): the single-design-event practice."""
    from flexbarrier import Study, read_toml, select
    data = read_toml(HERE / "study.toml")
    data.pop("risk")
    doc = select(Study.from_dict(data, base=HERE), target=0.01, catalogue=HERE / "catalogue.csv",
                 samples=samples, seed=2015, progress=False)
    return doc


def tail_runs(events, a, b, samples, out):
    from flexbarrier import risk
    rows = []
    for label, v_max, bb in (("fitted", V_MAX, b), ("v_max 700", 700.0, b), ("v_max 2,000", 2000.0, b),
                             ("b - 0.2", V_MAX, b - 0.2), ("b + 0.2", V_MAX, b + 0.2)):
        hz = out / f"hazard_{label.replace(' ', '_').replace(',', '')}.csv"
        # the same a: the rate of events >= 20 m^3 is the one the design events fix best
        write_hazard(hz, events, a, bb, v_max)
        doc = risk(HERE / "study.toml", hazard=hz, catalogue=HERE / "catalogue.csv", exposure=HERE / "exposure.toml",
                   samples=samples, progress=False)
        for d in doc["candidates"]:
            rows.append({"hazard": label, "v_max_m3": v_max, "b": bb, "name": d["name"],
                         "failure_rate_per_year": d["annual_rate"]["failure"]["estimate"],
                         "failure_rate_ci_high": d["annual_rate"]["failure"]["ci_high"],
                         "life_cycle_cost": (d["life_cycle_cost"] or {}).get("estimate"),
                         "individual_risk_per_year": (d["individual_risk_per_year"] or {}).get("estimate"),
                         "feasible": d["feasible"],
                         "selected": bool(doc["selected"] and doc["selected"]["key"] == d["key"])})
        hz.unlink()
    return rows


def main(argv=None):
    import pandas as pd

    from flexbarrier import risk
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="2,000 samples a volume (the test's)")
    p.add_argument("--out", type=Path, default=HERE / "output")
    args = p.parse_args(argv)
    samples = 2000 if args.quick else 20000
    args.out.mkdir(parents=True, exist_ok=True)
    events = read_events()
    a, b = fit_power_law(events)
    write_hazard(HERE / "hazard.csv", events, a, b)
    doc = risk(HERE / "study.toml", hazard=HERE / "hazard.csv", catalogue=HERE / "catalogue.csv",
               exposure=HERE / "exposure.toml", samples=samples, out=args.out, progress=False)
    (args.out / "risk.json").write_text(json.dumps(doc.to_dict(), indent=1, default=float))
    text = doc.text()
    print(text)
    sel = design_event_select(samples * 5, args.out)
    tails = pd.DataFrame(tail_runs(events, a, b, samples, args.out))
    tails.to_csv(args.out / "tail_sensitivity.csv", index=False)
    by = {d["name"]: d for d in doc["candidates"]}
    summary = {"rate_at_min": a, "b": b, "v_min": V_MIN, "v_max": V_MAX, "samples_per_volume": samples,
               "risk_selected": doc["selected"]["name"] if doc["selected"] else None,
               "design_event_selected": sel["selected"]["name"] if sel["selected"] else None,
               "candidates": {n: {"failure_rate": d["annual_rate"]["failure"]["estimate"],
                                  "failure_rate_ci": [d["annual_rate"]["failure"]["ci_low"],
                                                      d["annual_rate"]["failure"]["ci_high"]],
                                  "p_fail_design_event": next(r["probability"] for r in sel["candidates"]
                                                              if r["name"] == n),
                                  "life_cycle_cost": (d["life_cycle_cost"] or {}).get("estimate"),
                                  "individual_risk": (d["individual_risk_per_year"] or {}).get("estimate"),
                                  "fn_verdict": d["fn_verdict"], "feasible": d["feasible"], "reasons": d["reasons"],
                                  "top_bin": max(d["deaggregation"], key=lambda r: r["rate_per_year"])}
                              for n, d in by.items()},
               "tail_selected": {h: g.loc[g.selected, "name"].tolist() for h, g in tails.groupby("hazard",
                                                                                                 sort=False)},
               "first_line": text.splitlines()[0]}
    (args.out / "summary.json").write_text(json.dumps(summary, indent=1))
    if not args.quick and args.out == HERE / "output":       # the numbers README.md quotes, committed beside it
        (HERE / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    print(tails.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    return summary


if __name__ == "__main__":
    main()
