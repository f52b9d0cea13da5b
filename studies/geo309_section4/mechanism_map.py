"""The mechanism map (issue 15): which mechanism the DEM diagnoses over friction angle, the front's
Froude number and the path angle, and the classifier the other rungs use with
``[model] mechanism_rule = "diagnosed"``.

    python studies/geo309_section4/mechanism_map.py [--runs 64] [--threads 1] [--fit-only]

Offline (about 25 min on one core for 64 runs of 2,000 spheres); each run's document is kept in
``results/map/`` (a rerun resumes from them), ``results/mechanism_map.csv`` has one row per run,
and the fitted classifier is written to ``flexbarrier/data/mechanism_map.json`` (committed: the
tool reads it, it never runs the DEM to classify).

Design: a scrambled Sobol' sequence (seed 309) over
- the friction angle phi (interface = internal, as Table 4.1) in [0.1, 24] deg,
- the path angle theta in [max(20, phi + 10), 40] deg (the debris must run: theta - phi >= 10),
- the approach length in [2, 24] m (release front to barrier): it sets the front's velocity and
  depth at the gauge, so the Froude number U0 / sqrt(g h0) is measured there, not imposed.
The contact damping is fixed per material as Table 4.1 gives it: 0.4 for the viscous material
(phi = 0.1 deg), 0.2 for the frictional one (14 deg), linear in between and 0.2 above 14 deg (the
diagnosis did not move over 0.2-0.6 in run.py's sweep). The rest is run.py's set-up: the
report's balls, a 2 m channel onto a rigid 4 m barrier, 2,000 spheres (fewer are a one-particle
layer and cannot tell a wedge from a pool).

Classifier: p(pile-up) = 1 / (1 + exp(-(b0 + b1 phi + b2 Fr + b3 theta))), fitted by logistic
regression (scikit-learn, a weak ridge penalty so that a separable sweep still has finite
coefficients; the penalty is written beside them); its uncertainty by 400 bootstrap refits of the
runs, kept in the JSON so that the tool can state a 90 % band of p at any point. The region it was
fitted on (the design's box, and the measured Froude range) is written too: outside it the tool
says so and falls back to the maximum.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
TARGET = ROOT / "flexbarrier" / "data" / "mechanism_map.json"
PHI = (0.1, 24.0)
THETA_MAX = 40.0
LENGTH = (2.0, 24.0)
FEATURES = ("friction_angle_deg", "froude_number", "path_angle_deg")
PENALTY_C = 10.0          # inverse ridge strength on standardised features (scikit-learn's C)


def damping(phi):
    """Table 4.1's damping per material: 0.4 at 0.1 deg, 0.2 at 14 deg, linear between, 0.2 above."""
    return 0.4 - 0.2 * min(max((phi - 0.1) / (14.0 - 0.1), 0.0), 1.0)


def design(n, seed=309):
    from scipy.stats import qmc
    u = qmc.Sobol(3, scramble=True, seed=seed).random(n)
    out = []
    for k, (a, b, c) in enumerate(u):
        phi = PHI[0] + a * (PHI[1] - PHI[0])
        lo = max(20.0, phi + 10.0)
        out.append(dict(run=k, friction_angle=round(float(phi), 2), slope=round(float(lo + b * (THETA_MAX - lo)), 2),
                        approach_length=round(float(LENGTH[0] + c * (LENGTH[1] - LENGTH[0])), 2)))
    return out


def run_all(points, out_dir, threads):
    from flexbarrier import dem
    from flexbarrier.scene import Scene
    scene = Scene.from_dict(dict(debris=dict(volume=100.0, density=1080.0, velocity=5.0, depth=0.6, width=2.0),
                                 site=dict(basal_friction_angle=11.0), barrier=dict(height=4.0, width=2.0)))
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = []
    for p in points:
        saved = out_dir / f"run_{p['run']:03d}.json"
        if saved.exists():
            d = json.loads(saved.read_text())
        else:
            t0 = time.time()
            table = dict(material="custom", friction_angle=p["friction_angle"],
                         damping_ratio=round(damping(p["friction_angle"]), 4), slope=p["slope"],
                         approach_length=p["approach_length"], particles=2000, particle_density=1800.0,
                         channel_width=2.0, barrier_height=4.0, duration=25.0, time_limit=600.0)
            d = dict(dem.run(scene, table, seed=309 + p["run"], threads=threads))   # a plain dict to edit
            d.pop("force_history", None)
            saved.write_text(json.dumps(d, default=float))
            print(f"run {p['run']:3d}: phi {p['friction_angle']:5.1f}, theta {p['slope']:4.1f}, "
                  f"L {p['approach_length']:4.1f} m -> {d['diagnosed_mechanism']}, "
                  f"surface {d['deposit_surface_angle_deg']}, {time.time() - t0:.0f} s", flush=True)
        u0, h0 = d["front_velocity_m_s"], d["front_depth_m"]
        rows.append(dict(p, damping_ratio=d["damping_ratio"], status=d["status"],
                         diagnosed_mechanism=d["diagnosed_mechanism"],
                         deposit_surface_angle_deg=d["deposit_surface_angle_deg"],
                         front_velocity_m_s=u0, front_depth_m=h0,
                         froude_number=(u0 / math.sqrt(9.81 * h0)) if u0 and h0 else None,
                         peak_force_kN=d["peak_force_kN"], wall_time_s=d["provenance"]["wall_time_s"]))
    return rows


def fit(df, n_boot=400, seed=309):
    """The logistic classifier, its bootstrap and its region, as the JSON the tool reads."""
    from sklearn.linear_model import LogisticRegression
    ok = df.dropna(subset=["froude_number", "diagnosed_mechanism"])
    X = ok[["friction_angle", "froude_number", "slope"]].to_numpy(float)
    y = (ok["diagnosed_mechanism"] == "pile-up").to_numpy(int)
    mean, scale = X.mean(axis=0), X.std(axis=0)

    def coefficients(Xs, ys):
        m = LogisticRegression(C=PENALTY_C, max_iter=10_000).fit((Xs - mean) / scale, ys)
        b = m.coef_[0] / scale            # back to physical units: b0 + b . x
        return np.r_[m.intercept_[0] - b @ mean, b]

    beta = coefficients(X, y)
    rng = np.random.default_rng(seed)
    boot = []
    while len(boot) < n_boot:
        i = rng.integers(0, len(y), len(y))
        if 0 < y[i].sum() < len(i):       # a resample with one class has no boundary
            boot.append(coefficients(X[i], y[i]))
    p_hat = 1 / (1 + np.exp(-(beta[0] + X @ beta[1:])))
    # leave-one-out (issue 26): each run predicted by the fit of the other 63 -- the error a new run
    # meets, where the in-sample count flatters the map
    loo = 0
    for k in range(len(y)):
        keep = np.arange(len(y)) != k
        b = coefficients(X[keep], y[keep])
        loo += int((1 / (1 + np.exp(-(b[0] + X[k] @ b[1:]))) >= 0.5) != (y[k] == 1))
    return {
        "model": "p(pile-up) = 1 / (1 + exp(-(intercept + sum(coef[k] * feature[k]))))",
        "features": list(FEATURES),
        "intercept": float(beta[0]), "coef": beta[1:].tolist(),
        "bootstrap": np.round(np.array(boot), 8).tolist(),
        "penalty": f"L2, C = {PENALTY_C:g} on features standardised by the sweep's mean and standard deviation",
        "region": {"friction_angle_deg": list(PHI), "path_angle_deg": [20.0, THETA_MAX],
                   "path_minus_friction_deg_min": 10.0,
                   # the runs' measured range, rounded outward to 0.05 (a stated box, not the last digit)
                   "froude_number": [math.floor(X[:, 1].min() * 20) / 20, math.ceil(X[:, 1].max() * 20) / 20]},
        "runs": int(len(y)), "runs_pile_up": int(y.sum()), "runs_dropped": int(len(df) - len(ok)),
        "misclassified_at_0.5": int(((p_hat >= 0.5) != (y == 1)).sum()),
        "misclassified_leave_one_out": loo,
        "source": "studies/geo309_section4/mechanism_map.py (Yade, 2,000 spheres a run, Table 4.1 balls, "
                  "a rigid 4 m barrier on a 2 m channel)",
        "criterion": "the DEM's diagnosis: run-up when the deposit surface falls toward the barrier by more "
                     "than max(3 deg, phi/2) from the horizontal, pile-up otherwise",
        "damping": "0.4 at phi = 0.1 deg, 0.2 at 14 deg (Table 4.1), linear between, 0.2 above",
    }


def figure(df, doc, path):
    """The runs in (phi, Fr), marked by the DEM's diagnosis, and the fitted p = 0.5 boundary at
    three path angles; the answer (how many runs, how many the fit gets right) in the title."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from flexbarrier.physics.diagnosis import MechanismMap
    m = MechanismMap.from_dict(doc)
    ok = df.dropna(subset=["froude_number", "diagnosed_mechanism"])
    fig, ax = plt.subplots(figsize=(8, 5.2), constrained_layout=True)
    for mech, marker, colour in (("pile-up", "o", "C0"), ("run-up", "^", "C3")):
        sel = ok[ok.diagnosed_mechanism == mech]
        sc = ax.scatter(sel.friction_angle, sel.froude_number, c=sel.slope, cmap="viridis", vmin=20, vmax=40,
                        marker=marker, s=46, edgecolors=colour, linewidths=1.4, label=f"DEM: {mech}")
    phi = np.linspace(*doc["region"]["friction_angle_deg"], 200)
    fr = np.linspace(*doc["region"]["froude_number"], 200)
    P, F = np.meshgrid(phi, fr)
    h = 1.0
    for theta, ls in ((25.0, ":"), (30.0, "--"), (35.0, "-")):
        prob = m.probability(P, F * np.sqrt(9.81 * h), h, theta)
        cs = ax.contour(P, F, prob, levels=[0.5], colors="k", linestyles=ls, linewidths=1.2)
        ax.clabel(cs, fmt={0.5: f"p = 0.5 at {theta:g} deg"}, fontsize=9)
    fig.colorbar(sc, ax=ax, label="path angle theta [deg]")
    wrong = doc["misclassified_at_0.5"]
    ax.set_title(f"Mechanism map: {doc['runs']} DEM runs ({doc['runs_pile_up']} pile-up); the fitted boundary "
                 f"misclassifies {wrong}", fontsize=10)
    ax.set_xlabel("friction angle phi [deg]")
    ax.set_ylabel("Froude number of the front U0 / sqrt(g h0) [-]")
    ax.legend(fontsize=9, loc="upper right")
    ax.grid(alpha=0.3)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=64)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--fit-only", action="store_true", help="fit the runs already in results/map")
    args = ap.parse_args(argv)
    import pandas as pd
    points = design(args.runs)
    if args.fit_only:
        points = [p for p in points if (HERE / "results" / "map" / f"run_{p['run']:03d}.json").exists()]
    df = pd.DataFrame(run_all(points, HERE / "results" / "map", args.threads))
    df.to_csv(HERE / "results" / "mechanism_map.csv", index=False, float_format="%.4g")
    doc = fit(df)
    TARGET.write_text(json.dumps(doc, indent=1) + "\n")
    figure(df, doc, HERE / "results" / "mechanism_map.png")
    print(json.dumps({k: v for k, v in doc.items() if k != "bootstrap"}, indent=1))


if __name__ == "__main__":
    main()
