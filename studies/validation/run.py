"""Validation against measured debris impacts (issue 16): every case of cases.csv that the tool can
represent, at every rung, predicted against measured, with what each comparison divides by.

    python studies/validation/run.py [--quick] [--out DIR]

cases.csv holds published measurements (abstract-level numbers, with sources; copied from the
project's shared reference folder). The cases give coefficients, shares, the static-load rule and
the mechanism -- not absolute forces -- so each comparison is of one of those. Where a case lacks an
input, the A.2 event of the report (Appendix A.2: 300 m^3, 9 m/s, 0.5 m, Q0 = 13.5 m^3/s, phi = 11
deg) stands in, and the row says so. A default calibrated on a case (K = 1 on V6, gamma = 1 on V3)
is marked "calibrated on", never "agrees".

Rungs: closed form (eqs. 6.3-6.18), time-marching (Appendix B), dynamic (Section 7 with the static
load) and DEM (Yade, from studies/geo309_section4/results when that study has been run).

Writes comparison.csv, comparison.md (the table the README quotes) and validation.png.
"""

from __future__ import annotations

import argparse
import copy
import math
from pathlib import Path

import numpy as np

from flexbarrier import assess
from flexbarrier.physics.pileup import hubl2009_coefficient
from flexbarrier.scene import Scene

HERE = Path(__file__).resolve().parent
A2 = dict(debris=dict(volume=300.0, density=1800.0, velocity=9.0, depth=0.5, discharge=13.5),
          site=dict(basal_friction_angle=11.0, deposit_angle=11.0, path_angle=0.0),
          barrier=dict(height=5.0, width=3.0),
          model=dict(pressure_coefficient=1.0, mechanisms=["pile-up-lo2000", "pile-up-hubl2009", "run-up"]))
CURVE = dict(curve="brake", energy_rating_kJ=3000.0, max_deflection=6.0, mass=2000.0, damping=2e4)
A2_NOTE = "A.2 event assumed (the case gives no flow)"


def rungs(static_load="earth", k=1.0):
    """The A.2 event at the closed-form, time-marching and dynamic rungs."""
    out = {}
    for level in ("closed-form", "time-marching", "dynamic"):
        d = copy.deepcopy(A2)
        d["model"].update(fidelity=level, static_load=static_load)
        if static_load != "none":
            d["model"]["earth_pressure_coefficient"] = k
        if level == "dynamic":
            d["barrier"].update(CURVE)
        out[level] = assess(Scene.from_dict(d)).set_index("mechanism")
    return out


def dem_rows():
    path = HERE.parent / "geo309_section4" / "results" / "results.csv"
    if not path.exists():
        return None
    import pandas as pd
    return pd.read_csv(path)


def share_verdict(percent):
    """Against the measured shares: 2.5 % (V3, centrifuge flexible barrier) to < 10 % (V4)."""
    if percent < 2.5:
        return "below the measured 2.5-10 %"
    return "within the measured 2.5-10 %" if percent < 10.0 else "above the measured 2.5-10 %"


def comparisons():
    """Every comparison of the tool's rungs with the published measurements, one row each."""
    rows = []

    def add(case, comparison, rung, predicted, measured, unit, divides_by, verdict, note=""):
        rows.append(dict(case=case, comparison=comparison, rung=rung, predicted=predicted, measured=measured,
                         unit=unit, ratio_basis=divides_by, verdict=verdict, note=note))

    with_static, dem = rungs("earth", 1.0), dem_rows()
    _pressure(add)
    _energy_share(add, with_static, dem)
    _forces(add, with_static)
    _mechanism(add, dem)
    _informative(add)
    import pandas as pd
    return pd.DataFrame(rows)


def _pressure(add):
    """V2, V3: the impact law's coefficient against the measured ones."""
    # V2: p = C rho v^2 with C 0.4-0.8, constant over U 2-13 m/s, h 0.3-1.0 m (Fr 0.6-7.6)
    u = np.linspace(2.0, 13.0, 111)
    h = np.linspace(0.3, 1.0, 71)
    uu, hh = np.meshgrid(u, h)
    fr = uu / np.sqrt(9.81 * hh)
    c_hubl = hubl2009_coefficient(uu, hh)
    for rung in ("closed-form", "time-marching", "dynamic"):
        add("V2", "pressure coefficient, Lo (6.3a), gamma = 1 default", rung, "1.0", "0.4-0.8", "-",
            "gamma / measured C", f"conservative {1 / 0.8:.2f}-{1 / 0.4:.1f}x", "the same impact law at every rung")
        add("V2", "pressure coefficient, Hübl (6.3b), 5 Fr^-1.2", rung,
            f"{c_hubl.min():.2f}-{c_hubl.max():.2f}", "0.4-0.8", "-", "5 Fr^-1.2 / measured C",
            f"{c_hubl.min() / 0.8:.2f}-{c_hubl.max() / 0.4:.1f}x; varies with Fr where C did not",
            f"over the case's U and h: Fr {fr.min():.1f}-{fr.max():.1f}")
    add("V3", "frontal dynamic coefficient", "closed-form", "1.0 (default gamma)", "about 1", "-",
        "gamma / measured", "calibrated on (the default gamma = 1 rests on V3)")


def _energy_share(add, with_static, dem):
    """V3b, V4: the share of the flow's kinetic energy that reaches the barrier, at every rung."""
    # V3/V3b/V4: share of the flow's kinetic energy 1/2 rho V U0^2 that reaches the barrier
    without, flexible = rungs("none"), rungs("earth", 0.6)
    ke = 0.5 * 1800.0 * 300.0 * 81.0 / 1e3
    for rung, frames in (("closed-form", with_static), ("time-marching", with_static)):
        e = float(frames[rung]["energy_kJ"].max())
        add("V3b", "barrier energy / flow kinetic energy", rung, f"{100 * e / ke:.1f}", "2.5", "%",
            "E_B / (1/2 rho V U0^2); V3's 10 MJ denominator unconfirmed", "conservative (E_B is a budget, not work)",
            A2_NOTE)
    for label, frames in (("static load K = 1", with_static), ("static load K = 0.6 (V3's flexible barrier)", flexible),
                          ("no static load (eq. 7.5 as printed)", without)):
        w = float(frames["dynamic"].loc["pile-up-lo2000", "barrier_work_kJ"])
        cap = bool(frames["dynamic"].loc["pile-up-lo2000", "capacity_exceeded"])
        add("V3b", "barrier work / flow kinetic energy", f"dynamic, {label}", f"{100 * w / ke:.2f}", "2.5", "%",
            "int F_B v dt / (1/2 rho V U0^2); V3's 10 MJ denominator unconfirmed",
            "capacity exceeded: the share is the lock-up's" if cap else share_verdict(100 * w / ke),
            A2_NOTE + "; a parametric 3000 kJ brake curve")
        add("V4", "barrier work / flow kinetic energy", f"dynamic, {label}", f"{100 * w / ke:.2f}", "<10", "%",
            "int F_B v dt / (1/2 rho V U0^2)", "capacity exceeded" if cap else "consistent", A2_NOTE)
    if dem is not None:
        for _, r in dem[dem["barrier"] == "curve"].iterrows():
            # the DEM front's kinetic energy: the released mass at the measured front velocity
            mass = r["retained_volume_m3"] + r["overtopped_volume_m3"]
            kin = 0.5 * 1080.0 * mass * r["front_velocity_m_s"] ** 2 / 1e3
            add("V3b", "barrier work / flow kinetic energy", f"DEM ({r['case']})",
                f"{100 * r['barrier_work_kJ'] / kin:.1f}", "2.5", "%",
                "barrier work / (1/2 m U_front^2) of the DEM's released bulk volume at 1,080 kg/m^3",
                share_verdict(100 * r["barrier_work_kJ"] / kin), "studies/geo309_section4 set-up, not the centrifuge's")


def _flexible_over_rigid() -> float:
    """The A.2 deposit's static load at the end of the Section 7 run on the 3000 kJ brake curve,
    over the load of the same retained volume against the undeflected face."""
    from flexbarrier import BarrierCurve, interaction_ivp
    from flexbarrier.physics.static import static_load
    x = dict(A2["debris"], **A2["site"], barrier_width=3.0, earth_pressure_coefficient=1.0)
    r = interaction_ivp(x, BarrierCurve.from_rating("brake", CURVE["energy_rating_kJ"], CURVE["max_deflection"]),
                        barrier_mass=CURVE["mass"], damping=CURVE["damping"], barrier_height=5.0)
    retained = float(r.history["deposit_volume_m3"][-1])
    return float(r.static_force) / float(static_load(retained, 1800.0, 3.0, 11.0, 0.0, 5.0, 1.0))


def _overflow_at_froude(fr, depth=1.0):
    """The overflow / full load cases of A.2's volume in its 5 m x 3 m barrier for a flow of Froude
    number ``fr`` and depth ``depth`` (Huo et al.'s flume ran at Fr 0.9-2)."""
    d = copy.deepcopy(A2)
    u = fr * math.sqrt(9.81 * depth)
    d["debris"].update(velocity=u, depth=depth, discharge=u * depth * 3.0)
    d["model"].update(static_load="earth", earth_pressure_coefficient=1.0)
    cases = assess(Scene.from_dict(d)).set_index("mechanism").loc["pile-up-lo2000", "load_cases_kN"]
    return cases["overflow"] / cases["full"]


def _forces(add, with_static):
    """V3, V4, V6: the static load of a full barrier."""
    # V3: static load 39 % lower on a flexible barrier than on a rigid one; since issue 26 F_s is the
    # deposit's potential released as the net deflects, so the dynamic rung's final load is lower
    ratio = _flexible_over_rigid()
    add("V3", "static load, flexible / rigid", "dynamic", f"{ratio:.2f}", "0.61", "-",
        "final static force on the 3000 kJ brake curve / the undeflected (rigid) deposit's, K = 1",
        "lower, as measured" + (", by less" if ratio > 0.61 else ""), A2_NOTE + " in a 5 m x 3 m barrier")
    # V6: a full barrier's total force is hydrostatic; it doubles under overflow
    fs = float(with_static["dynamic"].loc["run-up", "static_force_kN"])
    hydro = 0.5 * 1800.0 * 9.81 * 25.0 * 3.0 / 1e3
    add("V6", "total force on a full barrier / hydrostatic", "all rungs (design force of run-up)", f"{fs / hydro:.2f}",
        "1.00", "-", "static force / (1/2 rho g H^2 w_b), H = 5 m, w_b = 3 m",
        "calibrated on (the default K = 1 rests on V6)", A2_NOTE + " in a 5 m x 3 m barrier")
    # since issue 26 the 'overflow' load case adds the overflowing layer's weight and momentum
    # (DEBFLOW, Volkwein et al. 2011): K rho g w_b H_B h0 + rho w_b h0 U0^2, beside the full case
    cases = with_static["closed-form"].loc["pile-up-lo2000", "load_cases_kN"]
    add("V6", "force under overflow / full", "closed forms, A.2 (Fr 4.1)", f"{cases['overflow'] / cases['full']:.2f}",
        "about 2", "-", "'overflow' load case / 'full' load case",
        "lower: the layer's weight and momentum add about half the measured doubling",
        A2_NOTE + "; h_ov = h0, stated, not fitted to the case")
    slow = _overflow_at_froude(1.5)
    add("V6", "force under overflow / full", "closed forms, Fr 1.5 (h0 = 1 m)", f"{slow:.2f}", "about 2", "-",
        "'overflow' load case / 'full' load case", "lower, as at A.2",
        "the case's Froude range 0.9-2: A.2's volume and barrier, U0 = 1.5 sqrt(g h0)")
    add("V4", "static load builds up during the impact", "dynamic", "yes (F_s grows with the retained volume)",
        "yes", "-", "qualitative", "agrees (by construction of F_s(V_d(t)))", "")


def _mechanism(add, dem):
    """V9: which deposition mechanism, by the closed forms, the mechanism map and the DEM."""
    # V9: the mechanism
    for rung in ("closed-form", "time-marching", "dynamic"):
        add("V9", "deposition mechanism", rung, "both computed, the larger taken", "pile-up / run-up", "-",
            "diagnosed / reported", "no prediction", "")
    # the mechanism map (mechanism_rule = "diagnosed") at the Section 4 study's fronts, 30 deg
    from flexbarrier.io import load_mechanism_map
    mmap = load_mechanism_map()
    if dem is not None:
        for _, r in dem[dem["case"].isin(["viscous, 2000", "frictional, 2000"])].iterrows():
            expected = "pile-up" if r["material"] == "viscous" else "run-up"
            p = float(mmap.probability(r["friction_deg"], r["front_velocity_m_s"], r["front_depth_m"], 30.0))
            lo, hi = (float(v) for v in mmap.band(r["friction_deg"], r["front_velocity_m_s"], r["front_depth_m"], 30.0))
            said = "pile-up" if p >= 0.5 else "run-up"
            add("V9", "deposition mechanism", f"mechanism map ({r['material']})", f"p(pile-up) = {p:.3f}", expected,
                "-", "p >= 0.5: pile-up / reported (Figure 4.2)", "agrees" if said == expected else "disagrees",
                f"90 % band {lo:.3f}-{hi:.3f}; fitted on the tool's own 64-run DEM sweep, at this study's front "
                f"(U {r['front_velocity_m_s']:.2f} m/s, h {r['front_depth_m']:.2f} m, 30 deg)")
    if dem is not None:
        for _, r in dem[(dem["barrier"] == "rigid") & dem["case"].str.match(r"^(viscous|frictional), \d+$")].iterrows():
            expected = "pile-up" if r["material"] == "viscous" else "run-up"
            add("V9", "deposition mechanism", f"DEM ({r['case']})", str(r["diagnosed_mechanism"]), expected, "-",
                "diagnosed / reported (Figure 4.2)",
                "agrees" if r["diagnosed_mechanism"] == expected else "disagrees",
                f"surface {r['deposit_surface_angle_deg']:.1f} deg from the horizontal")
    else:
        add("V9", "deposition mechanism", "DEM", "not run", "pile-up / run-up", "-", "-",
            "run studies/geo309_section4 first (needs Yade)", "")


def _informative(add):
    """V1, V8: no measured number the tool can be held against."""
    v1 = copy.deepcopy(A2)
    v1["debris"] = dict(volume=10.0, density=2000.0, velocity=7.0, depth=0.3, width=2.0)
    v1["site"]["path_angle"] = 0.0
    e1 = assess(Scene.from_dict(v1))
    add("V1", "E_B of a USGS flume flow (informative)", "closed-form", f"{e1['energy_kJ'].max():.0f}", "not retrieved",
        "kJ", "-", "no comparison: loads are in the OFR, not the abstract",
        "U0 = 7 m/s (mid-range), h0 = 0.3 m assumed (not in the abstract), 2 m flume")
    add("V8", "Illgraben rope forces", "-", "-", "not retrieved", "-", "-", "no comparison: numbers not found", "")


def figure(df, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    share = df[df["comparison"].str.contains("kinetic energy")].copy()
    share["value"] = pd_numeric(share["predicted"])
    share = share.drop_duplicates(subset=["rung", "value"])
    fig, ax = plt.subplots(figsize=(8, 4.2), constrained_layout=True)
    ax.barh(share["rung"], share["value"], color="C0")
    ax.axvspan(2.5, 10.0, color="C2", alpha=0.2, label="measured: 2.5 % (V3) to < 10 % (V4)")
    ax.set_xscale("log")
    ax.set_xlabel("share of the flow's kinetic energy 1/2 ρ V U0² reaching the barrier [%]")
    ax.set_title("Energy share at each rung against the centrifuge measurements\n(A.2 event; closed form: "
                 "E_B; dynamic and DEM: work done on the barrier)", fontsize=10)
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(alpha=0.3, axis="x")
    fig.savefig(path, dpi=120)
    plt.close(fig)


def pd_numeric(s):
    import pandas as pd
    return pd.to_numeric(s, errors="coerce")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help="accepted for the test suite like the other studies; the table is cheap, so it is the same")
    ap.add_argument("--out", type=Path, default=HERE / "results")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    df = comparisons()
    df.to_csv(args.out / "comparison.csv", index=False)
    cols = ["case", "comparison", "rung", "predicted", "measured", "unit", "ratio_basis", "verdict"]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(str(r[c]) for c in cols) + " |" for _, r in df.iterrows()]
    (args.out / "comparison.md").write_text("\n".join(lines) + "\n")
    figure(df, args.out / "validation.png")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
