"""The figure of ``flexbarrier dem --out``: the deposit behind the barrier at a few instants, and
the force on the barrier against time with the closed-form and dynamic predictions for the same
front. The answer (the diagnosed mechanism) is its title's first line. Texts at 9 pt or more and the
legends below the axes, so that none covers a profile or a force (tests/figure_check.py)."""

from __future__ import annotations

import math
import os
from pathlib import Path


def dem_figure(doc: dict, path) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    path = Path(path)
    setup = doc["setup"]
    a = math.radians(setup["slope_deg"])
    from .._figure_rules import FIGURE_DPI
    from .._figure_rules import legend_below as _legend_below
    from ..documents import quantity
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 5.6), constrained_layout=True)
    angle = doc["deposit_surface_angle_deg"]
    mech = doc["diagnosed_mechanism"] or "no deposit to judge"
    if doc.get("diagnosis_status") == "marginal":     # as the text says it (issue 26)
        mech += " -- MARGINAL: too thin or too close to the criterion to tell"
    fig.suptitle(f"DEM diagnosis: {mech}"
                 + ("" if angle is None else f" (deposit surface {angle:+.1f}° from the horizontal)")
                 + f"\n{doc['material']} debris, φ = {doc['friction_angle_deg']:g}°, {doc['particles']:,} spheres, "
                   f"{setup['slope_deg']:g}° channel, {doc['barrier']} barrier", fontsize=10)
    for label, prof in doc["profiles"].items():
        if not prof:
            continue
        x = [p[0] for p in prof]
        z = [p[1] for p in prof]
        face = x[-1] + 0.25
        xh = [(xi - face) * math.cos(a) + zi * math.sin(a) for xi, zi in zip(x, z)]
        yh = [-(xi - face) * math.sin(a) + zi * math.cos(a) for xi, zi in zip(x, z)]
        ax1.plot(xh, yh, label="at rest (end)" if label == "end" else f"{label} s after impact")
    xs = [-15 * math.cos(a), 0.0]
    ax1.plot(xs, [15 * math.sin(a), 0.0], color="0.4", lw=2, label="channel bed")
    hb = setup["barrier_height"]   # normal to the bed, as in the engine: it leans downstream by the slope
    ax1.plot([0, hb * math.sin(a)], [0, hb * math.cos(a)], color="k", lw=3, label="barrier")
    ax1.set_xlabel("horizontal distance from the barrier [m]")
    ax1.set_ylabel("elevation above the barrier's foot [m]")
    ax1.set_aspect("equal", adjustable="datalim")
    _legend_below(ax1)
    ax1.grid(alpha=0.3)
    fh = doc["force_history"]
    ax2.plot(fh["time_s"], fh["force_kN"], color="C0", label=f"DEM ({doc['force_filter']})")
    pr = doc.get("predictions") or {}
    for key, text, style in (("lo2000_gamma1_kN", "Lo, γ = 1 (6.3a)", "--"), ("hubl2009_kN", "Hübl (6.3b)", ":"),
                             ("dynamic_peak_force_kN", "Section 7 model, peak", "-.")):
        if pr.get(key) is not None:
            ax2.axhline(pr[key], ls=style, color="0.3", label=f"{text}: {quantity(pr[key])} kN")
    ax2.set_xlabel("time [s]")
    ax2.set_ylabel("force on the barrier [kN]")
    _legend_below(ax2, ncol=1)
    ax2.grid(alpha=0.3)
    tmp = path.with_name(f".{path.stem}.part.png")
    fig.savefig(tmp, dpi=FIGURE_DPI)
    plt.close(fig)
    os.replace(tmp, path)
    return path

