"""Section 4 of GEO Report No. 309 with Yade: the two materials of Table 4.1, the mechanism each
gives (Figure 4.2), the forces on the barrier, convergence in particle number, and the
sensitivity the report claims ("not unduly sensitive" to the rheological parameters and the
barrier stiffness, as long as the barrier is flexible).

    python studies/geo309_section4/run.py [--quick] [--out DIR] [--threads N]

Set-up: the report's balls (Table 4.1: r = 0.135 m, 1,800 kg/m^3, k ~ 1e6 N/m, local damping
0.05, interface friction = internal friction) on a 30 deg channel, 2 m wide, onto a 4 m barrier.
The scene's bulk density is 1,080 kg/m^3, so that at a solid fraction of 0.6 the balls have the
report's 1,800 kg/m^3. The debris is released far enough upstream that a sliding block would reach
the report's mean approach velocities (about 6 m/s viscous, 5 m/s frictional); the measured front
is reported. The engine is optional (apt-get install -y --no-install-recommends yade).

Writes results.csv (one row per run), summary.json, mechanisms.png and cases/*.json (each run's
whole document: a rerun keeps them, unless --fresh).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from flexbarrier import dem
from flexbarrier.scene import Scene

HERE = Path(__file__).resolve().parent
VELOCITY = {"viscous": 6.0, "frictional": 5.0}          # Section 4.2: mean approach velocities


def scene(material, curve=False):
    barrier = {"height": 4.0, "width": 2.0}
    if curve:   # a flexible barrier: a 500 kJ brake-element curve, 2 m maximum deflection
        barrier.update(curve="brake", energy_rating_kJ=500.0, max_deflection=2.0, mass=2000.0, damping=2e4)
    return Scene.from_dict(dict(debris=dict(volume=100.0, density=1080.0, velocity=VELOCITY[material], depth=0.6,
                                            width=2.0), site=dict(basal_friction_angle=11.0), barrier=barrier))


def cases(quick):
    n_main = (300,) if quick else (2000, 5000, 10000)
    n_side = 300 if quick else 2000
    out = [dict(material=m, particles=n, barrier="rigid", label=f"{m}, {n}") for m in ("viscous", "frictional")
           for n in n_main]
    if not quick:
        out += [dict(material="custom", base="viscous", friction_angle=0.1, damping_ratio=d, particles=n_side,
                     barrier="rigid", label=f"viscous, damping {d}") for d in (0.2, 0.6)]
        out += [dict(material="custom", base="frictional", friction_angle=f, damping_ratio=0.2, particles=n_side,
                     barrier="rigid", label=f"frictional, {f} deg") for f in (10.0, 18.0)]
        out += [dict(material=m, particles=n_side, barrier="curve", label=f"{m}, 500 kJ brake curve")
                for m in ("viscous", "frictional")]
        # the report's 40 m approach channel (its slope is not given): on 20 deg a sliding block
        # reaches a mean of about 8 m/s (viscous) and 4.6 m/s (frictional) over 40 m
        out += [dict(material=m, particles=n_side, barrier="rigid", label=f"{m}, 40 m approach at 20 deg",
                     table=dict(approach_length=40.0, slope=20.0, duration=40.0)) for m in ("viscous", "frictional")]
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="300 spheres, short runs (the test suite)")
    ap.add_argument("--out", type=Path, default=HERE / "results")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--fresh", action="store_true", help="rerun the cases already in OUT/cases")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    rows, docs = [], {}
    t0 = time.time()
    for c in cases(args.quick):
        base = c.get("base", c["material"])
        table = {"particle_density": 1800.0, "channel_width": 2.0, "barrier_height": 4.0,
                 "duration": 6.0 if args.quick else 25.0,
                 "time_limit": 120.0 if args.quick else (900.0 if c["particles"] < 10000 else 2400.0)}
        if c["material"] == "custom":
            table.update(friction_angle=c["friction_angle"], damping_ratio=c["damping_ratio"])
        table.update(c.get("table", {}))
        saved = args.out / "cases" / (c["label"].replace(", ", "_").replace(" ", "-") + ".json")
        if saved.exists() and not args.fresh:      # a finished case is kept: the study resumes
            d = dem.rediagnose(json.loads(saved.read_text()))
        else:
            d = dict(dem.run(scene(base, c["barrier"] == "curve"), table, material=c["material"],
                             particles=c["particles"], barrier=c["barrier"], seed=309, threads=args.threads))
            saved.parent.mkdir(exist_ok=True)
            saved.write_text(json.dumps(d, default=float))
        docs[c["label"]] = d
        pr = d["predictions"] or {}
        rows.append({"case": c["label"], "material": base, "friction_deg": d["friction_angle_deg"],
                     "damping_ratio": d["damping_ratio"], "particles": d["particles"], "barrier": c["barrier"],
                     "status": d["status"], "diagnosed_mechanism": d["diagnosed_mechanism"],
                     "deposit_surface_angle_deg": d["deposit_surface_angle_deg"],
                     "front_velocity_m_s": d["front_velocity_m_s"], "front_depth_m": d["front_depth_m"],
                     "peak_force_kN": d["peak_force_kN"], "final_force_kN": d["final_force_kN"],
                     "lo2000_gamma1_kN": pr.get("lo2000_gamma1_kN"), "hubl2009_kN": pr.get("hubl2009_kN"),
                     "dynamic_peak_force_kN": pr.get("dynamic_peak_force_kN"),
                     "max_deflection_m": d["max_deflection_m"], "barrier_work_kJ": d["barrier_work_kJ"],
                     "retained_volume_m3": d["retained_volume_m3"], "overtopped_volume_m3": d["overtopped_volume_m3"],
                     "wall_time_s": d["provenance"]["wall_time_s"],
                     "particle_steps_per_s": d["provenance"]["particle_steps_per_s"]})
        print(f"{c['label']:32s} {d['diagnosed_mechanism']!s:8s} surface {d['deposit_surface_angle_deg']!s:.6} deg, "
              f"peak {d['peak_force_kN']:.0f} kN, {d['provenance']['wall_time_s']:.0f} s", flush=True)
    import pandas as pd
    df = pd.DataFrame(rows)
    df.to_csv(args.out / "results.csv", index=False, float_format="%.4g")
    summary = {"engine": docs[next(iter(docs))]["provenance"]["version"], "wall_time_s": time.time() - t0,
               "criterion": docs[next(iter(docs))]["criterion"],
               "mechanisms": {r["case"]: r["diagnosed_mechanism"] for r in rows}}
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    figure(docs, args.out / "mechanisms.png")
    print(df.to_string(index=False))


def figure(docs, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    main = {k: v for k, v in docs.items() if k.split(", ")[0] in ("viscous", "frictional")
            and v["barrier"] == "rigid" and k.split(", ")[1].isdigit()}
    biggest = {}
    for k, v in main.items():
        m = k.split(", ")[0]
        if m not in biggest or v["particles"] > biggest[m]["particles"]:
            biggest[m] = v
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True, sharey=True)
    verdict = ", ".join(f"{m}: {d['diagnosed_mechanism']}" for m, d in biggest.items())
    fig.suptitle(f"Section 4 with Yade -- {verdict}\ndeposit behind a rigid 4 m barrier on a 30° channel "
                 "(Table 4.1 balls); surfaces from the horizontal", fontsize=10)
    for ax, (m, d) in zip(axes, sorted(biggest.items())):
        a = math.radians(d["setup"]["slope_deg"])
        for label, prof in d["profiles"].items():
            if not prof:
                continue
            x, z = np.array(prof).T
            face = x[-1] + 0.25
            ax.plot((x - face) * math.cos(a) + z * math.sin(a), -(x - face) * math.sin(a) + z * math.cos(a),
                    label=(("at rest" if d["status"] == "finished" else "at the end (not at rest)")
                           if label == "end" else f"{label} s after impact"))
        ax.plot([-12 * math.cos(a), 0], [12 * math.sin(a), 0], color="0.4", lw=2, label="bed")
        # the barrier stands normal to the bed (as in the engine), so it leans downstream by the slope
        ax.plot([0, 4 * math.sin(a)], [0, 4 * math.cos(a)], color="k", lw=3, label="barrier")
        ang = d["deposit_surface_angle_deg"]
        ax.set_title(f"{m} (φ = {d['friction_angle_deg']:g}°): {d['diagnosed_mechanism']}, surface "
                     f"{'n/a' if ang is None else f'{ang:+.1f}°'}", fontsize=9)
        ax.set_xlabel("horizontal distance from the barrier [m]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes[0].set_ylabel("elevation above the barrier's foot [m]")
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
