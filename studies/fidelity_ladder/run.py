"""The fidelity ladder on the A.2 study: what each level costs per sample, how far it moves
the governing E_B and the selected barrier, and whether the dynamic level's PCE surrogate can
be trusted (hold-out check against direct runs, importance sampling of a tail).

    python studies/fidelity_ladder/run.py [--quick] [--out DIR]

Levels: closed-form; time-marching at constant inflow; time-marching with a triangular surge of
the same volume (a2_hydrograph.csv); dynamic (Section 7) against a 3000 kJ brake-element barrier,
sampled directly and through its PCE surrogate. The uncertain inputs are those of
studies/a2_probabilistic (velocity, depth, friction angle, pressure coefficient) and the
earth-pressure coefficient K of the retained deposit's static load (issue 16), uniform on
[0.5, 1] (docs/decisions.md: 1 hydrostatic, about 0.6 measured on a flexible barrier), against a
3 m wide barrier (the A.2 flow width) at every level, so that the design force compares like
with like from rung to rung.

Writes ladder.csv, selection.csv, surrogate.csv, tail_check.json, summary.json and the figures
ladder.png (cost per sample, E_B quantiles) and exceedance.png.
"""

from __future__ import annotations

import argparse
import copy
import json
import time
import tomllib
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from flexbarrier import (  # noqa: E402
    RATING_CAVEAT,
    Study,  # noqa: E402
    confirm_tail,
    select_targets,
)
from reliability import monte_carlo  # noqa: E402

HERE = Path(__file__).resolve().parent
A2 = HERE.parent / "a2_probabilistic" / "a2_study.toml"
#: The barrier of the dynamic level: a 3000 kJ (MEL class 6) ring net with brake elements,
#: 6 m maximum deflection; mass and damping are illustrative (docs/decisions.md).
BARRIER = {"curve": "brake", "energy_rating_kJ": 3000.0, "max_deflection": 6.0, "mass": 2000.0, "damping": 2.0e4}
#: The barrier's width at every level (the A.2 flow width, Q0 / (U0 h0) = 3 m): the static load needs it.
WIDTH = 3.0
#: K of the static load: uniform between the flexible-barrier measurement and hydrostatic.
EARTH_PRESSURE = {"distribution": "uniform", "lower": 0.5, "upper": 1.0}
TARGETS = (1e-1, 5e-2, 1e-2, 1e-3)


def study_at(level, *, surrogate=False, quick=False):
    data = tomllib.loads(A2.read_text())
    data = copy.deepcopy(data)
    data["name"] = f"A.2 at {level}"
    if level.startswith("time-marching"):
        data["model"]["fidelity"] = "time-marching"
    if level == "time-marching + surge":
        data["debris"]["hydrograph"] = str(HERE / "a2_hydrograph.csv")
    data["barrier"] = {"width": WIDTH}
    data["uncertain"]["earth_pressure_coefficient"] = dict(EARTH_PRESSURE)
    if level.startswith("dynamic"):
        data["barrier"].update(BARRIER)
    if surrogate:
        data["analysis"].update(surrogate="pce", surrogate_samples=128 if quick else 256,
                                surrogate_validation=64 if quick else 256)
    return Study.from_dict(data)


#: A design-force level to compare the rungs at [kN]: 1.5x the full 5 m x 3 m hydrostatic load.
FORCE_LEVEL_KN = 1000.0


def run_level(name, study, n, seed, with_selection, n_selection=None):
    t0 = time.perf_counter()
    model = study.job_model(seed=seed)
    fit_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    # at the dynamic level the pile-up column is the Section 7 model's barrier work (issue 16:
    # E_B stays the closed form there, and the two are different quantities)
    pile = "barrier_work_kJ:pile-up-lo2000" if study.scene.fidelity == "dynamic" else "energy_kJ:pile-up-lo2000"
    res = monte_carlo(model, study.joint, n, seed=seed, levels={"energy_kJ": [3000.0], pile: [3000.0],
                                                                "design_force_kN": [FORCE_LEVEL_KN]},
                      progress=False, undefined="count")
    mc_s = time.perf_counter() - t0
    q = res.quantiles("energy_kJ", (0.5, 0.99))
    ql = res.quantiles(pile, (0.5, 0.99))
    qf = res.quantiles("design_force_kN", (0.5, 0.99))
    ex = res.exceedance("energy_kJ").iloc[0]
    exf = res.exceedance("design_force_kN").iloc[0]
    row = {"level": name, "samples": res.samples, "cost_per_sample_ms": mc_s / res.samples * 1e3,
           "surrogate_fit_s": fit_s if model.surrogates else 0.0,
           "governing_median_kJ": float(q["quantile"].iloc[0]), "governing_q99_kJ": float(q["quantile"].iloc[1]),
           "governing_q99_ci_kJ": [float(q.ci_low.iloc[1]), float(q.ci_high.iloc[1])],
           "pileup_lo_median_kJ": float(ql["quantile"].iloc[0]), "pileup_lo_q99_kJ": float(ql["quantile"].iloc[1]),
           "P_governing_gt_3000kJ": float(ex.probability), "P_ci": [float(ex.ci_low), float(ex.ci_high)],
           "design_force_median_kN": float(qf["quantile"].iloc[0]),
           "design_force_q99_kN": float(qf["quantile"].iloc[1]),
           "P_design_force_gt_1000kN": float(exf.probability), "P_force_ci": [float(exf.ci_low), float(exf.ci_high)]}
    row["undefined_samples"] = max(res.undefined(k) for k in res.outputs)
    # per output (summary.json only): the ledger's undefined runs against the force's (which adds
    # the runs past capacity)
    row["undefined_by_output"] = {k: res.undefined(k) for k in res.outputs if res.undefined(k)}
    if "capacity_exceeded" in res.outputs:
        m = res.moments("capacity_exceeded")
        row["P_capacity_3000kJ_barrier"] = m["mean"]
        row["P_capacity_se"] = m["mean_se"]
    curve = res.curve("energy_kJ")
    sel = []
    if with_selection:
        t0 = time.perf_counter()
        for s in select_targets(study, list(TARGETS), samples=n_selection or n, seed=seed, progress=False):
            sel.append({"level": name, "target": s["target"], "samples": s["samples"],
                        "selected": s["selected"]["name"] if s["selected"] else "none",
                        "upper_bound_95": s["selected"]["upper_bound_95"] if s["selected"] else None})
        for r in sel:
            r["wall_s"] = time.perf_counter() - t0
    return row, curve, sel, model, res


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="small sample counts (the test suite runs this)")
    p.add_argument("--out", type=Path, default=HERE / "output")
    p.add_argument("--seed", type=int, default=309)
    args = p.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    q = args.quick
    plan = [("closed-form", dict(), 10**5 if q else 10**6),
            ("time-marching", dict(), 2000 if q else 2 * 10**4),
            ("time-marching + surge", dict(), 2000 if q else 2 * 10**4),
            ("dynamic (direct)", dict(), 200 if q else 10**5),
            ("dynamic (PCE)", dict(surrogate=True), 10**4 if q else 10**6)]
    rows, curves, sels, kept = [], {}, [], {}
    for name, kw, n in plan:
        study = study_at(name.split(" (")[0], quick=q, **kw)
        # the direct dynamic selection runs every candidate's own curve: 2 x 10^4 samples
        # (16 Section 7 runs each); the PCE selection fits a surrogate per candidate (full runs only)
        n_sel = (200 if q else 2 * 10**4) if name == "dynamic (direct)" else None
        selection = not (q and name == "dynamic (PCE)")
        try:
            row, curve, sel, model, res = run_level(name, study, n, args.seed, with_selection=selection,
                                                    n_selection=n_sel)
        except ValueError as e:   # a PCE cannot be fitted across samples outside the model's domain
            rows.append({"level": name, "samples": 0, "not_run": str(e),
                         "fidelity_reason": study.scene.fidelity_reason})
            print(f"{name:24s} not run: {e}", flush=True)
            continue
        row["fidelity_reason"] = study.scene.fidelity_reason
        rows.append(row)
        curves[name] = curve
        sels += sel
        kept[name] = (study, model, res)
        print(f"{name:24s} {row['cost_per_sample_ms']:10.4f} ms/sample  q99 = {row['governing_q99_kJ']:8.1f} kJ  "
              f"pile-up q99 = {row['pileup_lo_q99_kJ']:8.1f} kJ  "
              f"design force q99 = {row['design_force_q99_kN']:7.1f} kN",
              flush=True)
    ladder = pd.DataFrame([{k: v for k, v in r.items() if k != "undefined_by_output"} for r in rows])
    base = ladder.cost_per_sample_ms.iloc[0]
    ladder["cost_vs_closed_form"] = ladder.cost_per_sample_ms / base
    ladder.to_csv(args.out / "ladder.csv", index=False)
    pd.DataFrame(sels).to_csv(args.out / "selection.csv", index=False)

    compare, tail = _surrogate_checks(kept, args.out, args.seed, q)

    _figures(ladder, curves, args.out)
    summary = {"seed": args.seed, "quick": q, "barrier": BARRIER, "ladder": rows, "selection": sels,
               "surrogate_vs_direct": compare, "tail_check": tail, "caveat": RATING_CAVEAT}
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
    print(ladder[["level", "samples", "cost_per_sample_ms", "cost_vs_closed_form", "governing_q99_kJ",
                  "pileup_lo_q99_kJ", "P_governing_gt_3000kJ", "design_force_median_kN", "design_force_q99_kN",
                  "P_design_force_gt_1000kN"]].to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    print(pd.DataFrame(sels).to_string(index=False))
    print(json.dumps(tail, indent=1, default=float))
    print(f"written: {args.out}")
    return summary


def _surrogate_checks(kept, out_dir, seed, q):
    """The dynamic PCE against the direct runs (its quantiles, hold-out errors) and in a tail the
    direct check cannot see (importance sampling of the model itself). Returns (compare, tail)."""
    # The surrogate against direct runs: hold-out Q^2 of every PCE, and the direct sample's
    # quantiles of the dynamic pile-up energy against the surrogate's.
    if "dynamic (PCE)" not in kept:
        why = {"not_run": "the dynamic PCE was not fitted (see ladder.csv, not_run)"}
        pd.DataFrame([why]).to_csv(out_dir / "surrogate.csv", index=False)
        (out_dir / "tail_check.json").write_text(json.dumps(why, indent=2))
        return why, why
    study_pce, model_pce, res_pce = kept["dynamic (PCE)"]
    surr = pd.DataFrame([{"output": k, **v.summary()} for k, v in model_pce.surrogates.items()])
    surr.to_csv(out_dir / "surrogate.csv", index=False)
    _, _, res_direct = kept["dynamic (direct)"]
    compare = {}
    for out in ("barrier_work_kJ:pile-up-lo2000", "barrier_work_kJ:pile-up-hubl2009", "max_deflection_m"):
        qd = res_direct.quantiles(out, (0.5, 0.9))
        qs = res_pce.quantiles(out, (0.5, 0.9))
        compare[out] = {"direct": qd["quantile"].tolist(), "direct_ci": [qd.ci_low.tolist(), qd.ci_high.tolist()],
                        "surrogate": qs["quantile"].tolist(), "p": [0.5, 0.9]}

    # A tail the direct check cannot see: the deflection the surrogate exceeds with P = 1e-4,
    # confirmed by importance sampling of the dynamic model around the surrogate's FORM point.
    out = "max_deflection_m:pile-up-lo2000"
    big = monte_carlo(model_pce, study_pce.joint, 10**5 if q else 10**6, seed=seed + 1, progress=False)
    p_tail = 1e-3 if q else 1e-4
    d_star = float(big.quantiles(out, (1 - p_tail,))["quantile"].iloc[0])
    ex = monte_carlo(model_pce, study_pce.joint, 10**5 if q else 10**6, seed=seed + 2,
                     levels={out: [d_star]}, progress=False).exceedance(out).iloc[0]
    p_sur = float(ex.probability)
    tail = confirm_tail(study_pce, out, d_star, surrogate_model=model_pce, samples=100 if q else 400,
                        seed=seed + 3, surrogate_probability=p_sur)
    tail["surrogate_mc_samples"] = 10**5 if q else 10**6
    # and the event that matters for the barrier: its capacity (6 m) exceeded under Lo's force
    ex_cap = monte_carlo(model_pce, study_pce.joint, 10**5 if q else 10**6, seed=seed + 2,
                         levels={out: [BARRIER["max_deflection"]]}, progress=False).exceedance(out).iloc[0]
    cap = confirm_tail(study_pce, out, BARRIER["max_deflection"], surrogate_model=model_pce,
                       samples=100 if q else 400, seed=seed + 4, surrogate_probability=float(ex_cap.probability))
    tail = {"quantile_1_minus_p_tail": tail, "capacity_exceeded": cap}
    (out_dir / "tail_check.json").write_text(json.dumps(tail, indent=2, default=float))
    return compare, tail


def _figures(ladder, curves, out):
    fig, (a, b, c) = plt.subplots(1, 3, figsize=(14, 4), constrained_layout=True)
    a.bar(range(len(ladder)), ladder.cost_per_sample_ms, color="C0")
    a.set_yscale("log")
    a.set_xticks(range(len(ladder)), ladder.level, rotation=20, fontsize=7)
    a.set_ylabel("cost per sample [ms] (log)")
    a.set_title("What each level costs", fontsize=9)
    x = np.arange(len(ladder))
    b.plot(x, ladder.governing_q99_kJ, "o-", label="governing E_B, 99th percentile")
    b.plot(x, ladder.pileup_lo_q99_kJ, "s--", label="pile-up (Lo 2000) E_B, 99th percentile")
    b.plot(x, ladder.governing_median_kJ, "^:", label="governing E_B, median")
    b.set_xticks(x, ladder.level, rotation=20, fontsize=7)
    b.set_yscale("log")
    b.set_ylabel("E_B [kJ] (log)")
    b.set_title("What each level says: energy", fontsize=9)
    b.legend(fontsize=7)
    c.plot(x, ladder.design_force_q99_kN, "o-", color="C3", label="design force, 99th percentile")
    c.plot(x, ladder.design_force_median_kN, "^:", color="C3", label="design force, median")
    c.set_xticks(x, ladder.level, rotation=20, fontsize=7)
    c.set_ylabel("design force [kN]")
    c.set_ylim(bottom=0)
    c.set_title("... and force (static load K ~ U(0.5, 1), 3 m wide barrier)", fontsize=9)
    c.legend(fontsize=7)
    fig.savefig(out / "ladder.png", dpi=120)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6.5, 4.2), constrained_layout=True)
    for name, c in curves.items():
        ax.loglog(c.level, c.probability, label=name)
    ax.axvline(3000, color="k", ls=":", lw=1, label="3000 kJ (MEL class 6)")
    ax.set_xlabel("governing E_B [kJ]")
    ax.set_ylabel("P(E_B > e)")
    ax.set_title("A.2 study: exceedance of the governing E_B at each level", fontsize=9)
    ax.legend(fontsize=7)
    fig.text(0.01, 0.005, RATING_CAVEAT, fontsize=5, color="0.3")
    fig.savefig(out / "exceedance.png", dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
