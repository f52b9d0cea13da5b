"""The DEM row of the fidelity ladder (issue 15): the A.2 study at ``fidelity = "dem"``.

    python studies/fidelity_ladder/dem_rung.py [--runs 12] [--out DIR]

Needs the optional engine (apt-get install -y --no-install-recommends yade); about 20 minutes on
one core. The DEM runs at the design points of a PCE (``[analysis] surrogate = "pce"``), and the
Monte Carlo of 10^6 samples goes through the PCE of its forces (log, degree <= 3): the DEM's cost
is stated per run and for the design. Writes ``output/ladder_dem.csv`` (the row, as
``ladder.csv``'s columns) and ``output/dem_rung.json`` (the PCE summaries, each design run's
inputs, diagnosis and wall time).

Set-up of the DEM (``[dem]``; the A.2 study has no DEM of its own, so these are stated choices):
- a custom material with the sampled friction angle (the study's triangular 8-11-35 deg) and the
  frictional material's damping 0.2 (Table 4.1): A.2's debris is frictional;
- a 45 deg chute: A.2's path is flat (0 deg) and the DEM's debris must run down to the barrier,
  also at phi = 35 deg; the release point is where a sliding block reaches the sample's velocity;
- 2,200 spheres of r = 0.27 m (twice Table 4.1's, so that they hold A.2's 300 m^3 at a solid
  fraction of 0.6: 2,200 x 0.0824 m^3 / 0.6 = 302 m^3), a 3 m channel and barrier (the A.2 flow
  width), a rigid barrier 6 m tall.
The DEM's forces then answer for velocity and friction; depth, gamma and K do not enter a DEM run
(the front's depth is what the release gives; gamma and K are closed-form coefficients).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import pandas as pd

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from run import FORCE_LEVEL_KN, study_at  # noqa: E402

from flexbarrier import Study  # noqa: E402
from reliability import monte_carlo  # noqa: E402

DEM = {"material": "custom", "damping_ratio": 0.2, "slope": 45.0, "particles": 2200, "particle_radius": 0.27,
       "channel_width": 3.0, "barrier_height": 6.0, "duration": 30.0, "time_limit": 400.0, "seed": 309}


def dem_study(runs):
    base = study_at("closed-form")
    data = json.loads(json.dumps({"name": "A.2 at dem", **_as_dict(base)}))
    data["model"]["fidelity"] = "dem"
    data["dem"] = dict(DEM)
    data["analysis"].update(surrogate="pce", surrogate_samples=runs, surrogate_validation=0)
    return Study.from_dict(data)


def _as_dict(study):
    """The study file of :func:`run.study_at` again (it builds a Study; the DEM row needs its tables)."""
    import copy
    import tomllib

    from run import A2, EARTH_PRESSURE, WIDTH
    data = copy.deepcopy(tomllib.loads(A2.read_text()))
    data["barrier"] = {"width": WIDTH}
    data["uncertain"]["earth_pressure_coefficient"] = dict(EARTH_PRESSURE)
    return data


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=12)
    p.add_argument("--samples", type=int, default=10**6)
    p.add_argument("--out", type=Path, default=HERE / "output")
    p.add_argument("--seed", type=int, default=309)
    args = p.parse_args(argv)
    study = dem_study(args.runs)
    t0 = time.perf_counter()
    model = study.job_model(seed=args.seed)
    fit_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    levels = {"energy_kJ": [3000.0], "design_force_kN": [FORCE_LEVEL_KN], "dem_peak_force_kN": [FORCE_LEVEL_KN],
              "dem_final_force_kN": [FORCE_LEVEL_KN]}
    res = monte_carlo(model, study.joint, args.samples, seed=args.seed, levels=levels, progress=False,
                      undefined="count")
    mc_s = time.perf_counter() - t0
    row = {"level": "dem (PCE)", "samples": res.samples, "cost_per_sample_ms": mc_s / res.samples * 1e3,
           "surrogate_fit_s": fit_s}
    for name, key in (("energy_kJ", "governing"), ("design_force_kN", "design_force"),
                      ("dem_peak_force_kN", "dem_peak_force"), ("dem_final_force_kN", "dem_final_force")):
        q = res.quantiles(name, (0.5, 0.99))
        unit = "kJ" if name == "energy_kJ" else "kN"
        row[f"{key}_median_{unit}"] = float(q["quantile"].iloc[0])
        row[f"{key}_q99_{unit}"] = float(q["quantile"].iloc[1])
        ex = res.exceedance(name).iloc[0]
        row[f"P_{key}_gt_{'3000kJ' if name == 'energy_kJ' else '1000kN'}"] = float(ex.probability)
    cost = model.dem.cost()
    row.update(dem_runs=cost["runs"], dem_wall_time_s=cost["wall_time_s"],
               dem_wall_time_per_run_s=cost["wall_time_per_run_s"], dem_pileup_runs=cost["diagnosed"]["pile-up"],
               dem_runup_runs=cost["diagnosed"]["run-up"], dem_unfinished_runs=cost["unfinished"])
    args.out.mkdir(parents=True, exist_ok=True)
    pd.DataFrame([row]).to_csv(args.out / "ladder_dem.csv", index=False)
    doc = {"row": row, "dem": DEM, "cost": cost, "runs": model.dem.runs,
           "surrogates": {k: v.summary() for k, v in model.surrogates.items()}}
    (args.out / "dem_rung.json").write_text(json.dumps(doc, indent=1, default=float) + "\n")
    print(json.dumps(row, indent=1, default=float))


if __name__ == "__main__":
    main()
