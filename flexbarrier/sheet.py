"""Calculation sheet in the manner of Appendix A: equation, substituted values, result, limit.

The sheet is built from the same results as :func:`flexbarrier.assess`; the substituted
expressions are re-evaluated here only to print their intermediate values.
"""

from __future__ import annotations

import math

import numpy as np

from .documents import fixed, plain
from .model import Level
from .physics._common import G
from .physics.mechanisms import required_inputs
from .physics.pileup import hubl2009_coefficient, net_resistance_factor
from .physics.runup import runup_loss_factor
from .scene import Scene

__all__ = ["calculation_sheet"]


def _nan(x):
    return isinstance(x, float) and math.isnan(x)


def _f(x, digits=4):
    """A substitution's number (documents.plain: no exponent between 1e-3 and 1e9)."""
    return plain(x, digits)


def _limit_text(limited_by):
    if not (limited_by is None or isinstance(limited_by, str)):    # NaN: the energy is undefined
        return "no result: the energy is undefined at these inputs (outside the model's domain)."
    return {
        None: "no limit bound the result.",
        "volume": "the duration was limited by the debris volume, T <= V/Q0 (eq. 6.12); "
                  "the energy is the integral of the rate equation up to V/Q0.",
        "lumped-mass": "the energy was limited by the kinetic energy of the whole mass, "
                       "E_B <= rho V U0^2 / 2 (Section 6.1).",
        "barrier-height": "the barrier is lower than the run-up: the impact ends when the "
                          "deposit reaches H_B (eqs. 6.22-6.23).",
    }[limited_by]


def _basis(scene: Scene, mech: str) -> str | None:
    """What the row's result is, where it is not the closed form written out above it."""
    level = Level.of(scene)
    if level.marched(mech):
        inflow = "the scene's hydrograph" if scene.hydrograph is not None else "constant inflow"
        return f"the time-marching solution (Appendix B) with {inflow}, time step {_f(level.time_step, 6)} s"
    return None


def _section(scene: Scene, row) -> list[str]:
    rho, V, U = (np.float64(v) for v in (scene.density, scene.volume, scene.velocity))
    Q = np.float64(scene.flow_discharge)
    mech = row["mechanism"]
    basis = _basis(scene, mech)
    lines = [f"## {row['title']} (`{mech}`, eq. {row['equations']})", ""]
    if basis:
        lines += [f"The closed form below is shown for reference (constant inflow, the scene's nominal "
                  f"values); the result of this section is from {basis}.", ""]
    lines += ["```"]
    if mech == "lumped-mass":
        lines += ["E_B = rho V U0^2 / 2  (eq. 2.1)",
                  f"    = {_f(rho)} kg/m^3 x {_f(V)} m^3 x ({_f(U)} m/s)^2 / 2"]
    elif mech == "wartmann-salzmann":
        lines += [f"T = min(T_s, V/Q0) = min({_f(scene.wartmann_duration)} s, {_f(V)} / {_f(Q)} s)"
                  f" = {_f(row['duration_s'])} s  (eq. 6.12)",
                  "E_B = rho Q0 T U0^2 / 2  (eq. 2.2)",
                  f"    = {_f(rho)} x {_f(Q)} x {_f(row['duration_s'])} x {_f(U)}^2 / 2"]
    elif mech.startswith("pile-up"):
        lines += _pileup_lines(scene, mech)
    elif mech == "run-up":
        lines += _runup_lines(scene, row)
    lines += ["```", ""]
    return lines + _result_lines(scene, row, basis)


def _pileup_lines(scene: Scene, mech) -> list[str]:
    """The pile-up forms' closed forms with the scene's numbers (eqs. 6.2, 6.3b, 6.11, 6.13)."""
    # numpy floats: a term that overflows or a zero inflow prints inf, as the physics gives it
    # (Python floats raised OverflowError and ZeroDivisionError in the sheet, issue 28)
    rho, V, U, h = (np.float64(v) for v in (scene.density, scene.volume, scene.velocity, scene.depth))
    Q = np.float64(scene.flow_discharge)
    lines = []
    d = float(net_resistance_factor(scene.basal_friction_angle, scene.path_angle))   # eq. 6.2
    lines += [f"mu cos(theta) - sin(theta) = tan({_f(scene.basal_friction_angle)} deg) x "
              f"cos({_f(scene.path_angle)} deg) - sin({_f(scene.path_angle)} deg) = {_f(d)}"]
    if mech == "pile-up-lo2000":
        gam = scene.pressure_coefficient
        lines += [f"gamma = {_f(gam)} (pressure coefficient, Lo 2000)"]
        if d > 0:
            ts = gam * U / (d * G)
            lines += ["T_s = gamma U0 / ((mu cos(theta) - sin(theta)) g)  (eq. 6.11a)",
                      f"    = {_f(gam)} x {_f(U)} / ({_f(d)} x {G}) = {_f(ts)} s",
                      "E_B = gamma rho Q0 U0^3 / (4 (mu cos(theta) - sin(theta)) g)  (eq. 6.13a)",
                      f"    = {_f(gam)} x {_f(rho)} x {_f(Q)} x {_f(U)}^3 / (4 x {_f(d)} x {G})"
                      f" = {_f(gam * rho * Q * U**3 / (4 * d * G) / 1e3, 6)} kJ (before limits)"]
    else:
        gh = float(hubl2009_coefficient(U, h)) if U > 0 else math.inf   # eq. 6.3b
        lines += [f"gamma_H = 5 (g h0)^0.6 U0^-1.2 = 5 x ({G} x {_f(h)})^0.6 x {_f(U)}^-1.2"
                  f" = {_f(gh)}  (eq. 6.3b)"]
        if d > 0 and U > 0:
            ts = 5 * h**0.6 / (d * G**0.4 * U**0.2)
            lines += ["T_s = 5 h0^0.6 / ((mu cos(theta) - sin(theta)) g^0.4 U0^0.2)  (eq. 6.11b)",
                      f"    = 5 x {_f(h)}^0.6 / ({_f(d)} x {G}^0.4 x {_f(U)}^0.2) = {_f(ts)} s",
                      "E_B = 5 rho Q0 h0^0.6 U0^1.8 / (4 (mu cos(theta) - sin(theta)) g^0.4)  (eq. 6.13b)",
                      f"    = 5 x {_f(rho)} x {_f(Q)} x {_f(h)}^0.6 x {_f(U)}^1.8 / (4 x {_f(d)} x {G}^0.4)"
                      f" = {_f(5 * rho * Q * h**0.6 * U**1.8 / (4 * d * G**0.4) / 1e3, 6)} kJ (before limits)"]
    if d <= 0:
        lines += ["mu cos(theta) - sin(theta) <= 0: the deposit gives no net resistance, the impact "
                  "lasts until the debris is spent (V/Q0)."]
    lines += [f"V/Q0 = {_f(V)} / {_f(Q)} = {_f(V / Q)} s  (eq. 6.12)"]
    return lines


def _runup_lines(scene: Scene, row) -> list[str]:
    """The run-up's closed forms with the scene's numbers (eqs. 6.14, 6.17-6.19, 6.22)."""
    # numpy floats: a term that overflows or a zero inflow prints inf, as the physics gives it
    # (Python floats raised OverflowError and ZeroDivisionError in the sheet, issue 28)
    rho, V, U, h = (np.float64(v) for v in (scene.density, scene.volume, scene.velocity, scene.depth))
    Q = np.float64(scene.flow_discharge)
    lines = []
    th, al = scene.deposit_angle, scene.path_angle
    phr = scene.ramp_friction_angle
    s = float(runup_loss_factor(th, phr))   # eq. 6.14
    c = math.radians(th + al)
    lines += [f"sin(theta) + mu cos(theta) = sin({_f(th)} deg) + tan({_f(phr)} deg) x cos({_f(th)} deg)"
              f" = {_f(s)}  (ramp friction {_f(phr)} deg)"]
    if s > 0 and math.sin(c) > 0 and U > 0:
        ts = U**3 * math.sin(c) * math.cos(c) / (8 * h * G**2 * s**2)
        lines += ["T_s = U0^3 sin(theta+alpha) cos(theta+alpha) / (8 h0 g^2 (sin(theta) + mu cos(theta))^2)"
                  "  (eq. 6.17)",
                  f"    = {_f(U)}^3 x sin({_f(th + al)} deg) x cos({_f(th + al)} deg) / "
                  f"(8 x {_f(h)} x {G}^2 x {_f(s)}^2) = {_f(ts)} s",
                  "E_B = rho Q0 U0^5 cos(theta+alpha) sin(theta+alpha) / (48 h0 g^2 (mu cos(theta) + sin(theta))^2)"
                  "  (eq. 6.19)",
                  f"    = {_f(rho)} x {_f(Q)} x {_f(U)}^5 x cos({_f(th + al)} deg) x sin({_f(th + al)} deg) / "
                  f"(48 x {_f(h)} x {G}^2 x {_f(s)}^2) = "
                  f"{_f(rho * Q * U**5 * math.cos(c) * math.sin(c) / (48 * h * G**2 * s**2) / 1e3, 6)} kJ"
                  " (before limits)"]
    lines += [f"V/Q0 = {_f(V)} / {_f(Q)} = {_f(V / Q)} s"]
    if scene.barrier_height is not None:
        hb = scene.barrier_height
        lines += [f"T_f = H_B^2 / (2 U0 h0 tan(theta+alpha)) = {_f(hb)}^2 / (2 x {_f(U)} x {_f(h)} x "
                  f"tan({_f(th + al)} deg))  (eq. 6.22)"]
    lines += ["E_B = integral of e_B (eq. 6.16) from 0 to T = e0 T (1 - (2/3) sqrt(T/T_s)), "
              "e0 = rho Q0 U0^2 / 2",
              f"H_D = sqrt(2 U0 h0 T tan(theta+alpha)) = {_f(row['runup_height_m'])} m  (eq. 6.18)"]
    return lines


def _result_lines(scene: Scene, row, basis) -> list[str]:
    """The section's results: duration, E_B and its limit, the static load, the barrier work, the force."""
    lines = []
    if row["duration_s"] is not None and not (isinstance(row["duration_s"], float)
                                              and math.isnan(row["duration_s"])):
        lines += [f"Impact duration used: **T = {fixed(row['duration_s'], 2)} s**  "]
    label = "Impact energy" if basis is None else f"Impact energy ({basis.split(':')[0]})"
    lines += [f"{label}: **E_B = {fixed(row['energy_kJ'], 1)} kJ**  ",
              f"Limit: {_limit_text(row['limited_by'])}  "]
    if row["static_force_kN"] is not None and not _nan(row["static_force_kN"]):
        lines += [f"Static load: deposit height h = min(sqrt(2 (V/w_b) (tan beta + tan alpha)), H_B) = "
                  f"{fixed(row['deposit_height_m'], 2)} m against a {_f(row['barrier_width_m'], 6)} m wide barrier "
                  "(beta the deposit's rear slope: the friction angle for pile-up, the deposit angle for run-up), "
                  f"F_s = 1/2 K rho g h^2 w_b = {fixed(row['static_force_kN'], 1)} kN (K = "
                  f"{_f(row['earth_pressure_coefficient'])})  "]
    if row.get("overtopped_volume_m3") is not None and not _nan(row["overtopped_volume_m3"]):
        lines += [f"Overtopped: {fixed(row['overtopped_volume_m3'], 1)} m^3 the barrier cannot retain  "]
    work = row.get("barrier_work_kJ")
    if work is not None and not _nan(work):
        level = Level.of(scene)
        lines += [f"Barrier work (Section 7 model against {level.curve.name!r}, time step {_f(level.time_step, 6)} s; "
                  f"a different quantity from E_B, not compared with it): **{fixed(work, 1)} kJ**, "
                  f"{fixed(100 * row['barrier_work_share_of_flow_energy'], 2)} % of the flow's kinetic energy "
                  f"rho V U0^2 / 2 (what measured shares divide by); peak force {fixed(row['peak_force_kN'], 1)} kN, "
                  f"largest deflection {fixed(row['max_deflection_m'], 2)} m, capacity "
                  f"{'exceeded' if row['capacity_exceeded'] else 'not exceeded'}  "]
    cases = row.get("load_cases_kN")
    if isinstance(cases, dict) and any(v is not None for v in cases.values()):   # issue 26's load cases
        lines += ["Load cases [kN]: " + ", ".join(f"{c} {'-' if v is None else fixed(v, 1)}"
                                                  for c, v in cases.items()) + "  "]
    force = row["design_force_kN"]
    lines += [("Design force: none" if force is None or _nan(force) else f"Design force: **{fixed(force, 1)} kN**")
              + f" ({row['design_force_basis']})", ""]
    return lines


def calculation_sheet(scene: Scene, df) -> str:
    """Markdown calculation sheet for a scene and its :func:`~flexbarrier.assess` result."""
    with np.errstate(all="ignore"):
        return _sheet(scene, df)


def _sheet(scene: Scene, df) -> str:
    e = scene.echo()
    lines = [f"# Calculation sheet{': ' + scene.name if scene.name else ''}", "",
             "Method: GEO Report No. 309 (Sun & Law, 2015). Energies in kJ, g = 9.81 m/s^2.", "",
             "## Design data", "", "| input | value | unit |", "|---|---|---|"]
    units = {"volume": "m^3", "density": "kg/m^3", "velocity": "m/s", "depth": "m", "width": "m",
             "discharge": "m^3/s", "basal_friction_angle": "deg", "ramp_friction_angle": "deg",
             "deposit_angle": "deg", "path_angle": "deg", "barrier_height": "m",
             "pressure_coefficient": "-", "wartmann_duration": "s"}
    used = required_inputs(scene.mechanisms) | {"volume", "density", "velocity", "depth",
                                                "width", "discharge"}
    for name, unit in units.items():
        value = e.get(name)
        if value is None or name not in used:
            continue
        note = " (default)" if name in scene.defaults else ""
        note += " (derived)" if name in ("width", "discharge") and name != scene.held else ""
        lines.append(f"| {name} | {_f(value, 6)}{note} | {unit} |")
    lines += ["", f"Held fixed: {scene.held}.", ""]
    for _, row in df.iterrows():
        lines += _section(scene, row)
    lines += ["## Governing mechanism", ""]
    if df["governing"].any():
        gov = df[df["governing"]].iloc[0]
        lines += [f"The largest impact energy is **{fixed(gov['energy_kJ'], 1)} kJ** from {gov['title']} "
                  f"(`{gov['mechanism']}`).", ""]
    else:
        lines += [f"None: {', '.join(df.attrs.get('unfinished', []))} did not finish within model.duration "
                  f"= {_f(scene.duration, 6)} s.", ""]
    u_peak = float(np.max(scene.hydrograph.velocity)) if scene.hydrograph is not None else scene.velocity
    basis = f" ({df.attrs['energy_height_basis']})" if df.attrs.get("energy_height_basis") else ""
    lines += [
              f"Energy height for sizing the barrier (Appendix A): H = U0^2 / 2g = "
              f"{_f(u_peak)}^2 / (2 x {G}) = {fixed(df.attrs['energy_height_m'], 2)} m{basis}.", "",
              "These energies are compared by practice with kJ ratings from rockfall (boulder) tests; "
              "the report (Sections 3 and 8) warns that a boulder rating need not carry over to debris.", ""]
    return "\n".join(lines)
