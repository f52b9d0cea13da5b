"""Command line: a thin layer that parses, calls the library, prints.

A user error (a bad scene, a missing file) prints one line and exits with code 2;
``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

from . import __version__
from ._io import write_text_atomic
from .assess import assess, assessment_record
from .scene import Scene, SceneError
from .sheet import calculation_sheet

EXIT_USER_ERROR = 2


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line and exit 2, as argparse does, without the usage block
        self.exit(EXIT_USER_ERROR, f"{self.prog}: error: {message}\n")


def _json_default(o):
    if hasattr(o, "item"):
        return o.item()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def _finite(obj):
    """Replace non-finite floats by None so the JSON is standard."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    return obj


def dumps(obj) -> str:
    return json.dumps(_finite(obj), indent=2, default=_json_default, allow_nan=False)


def _table(df) -> str:
    shown = df[["mechanism", "energy_kJ", "duration_s", "runup_height_m", "limited_by"]].copy()
    shown.insert(0, " ", ["*" if g else "" for g in df["governing"]])

    def fmt(v, spec):
        return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, spec)
    shown["energy_kJ"] = [fmt(v, ",.1f") for v in shown["energy_kJ"]]
    shown["duration_s"] = [fmt(v, ".2f") for v in shown["duration_s"]]
    shown["runup_height_m"] = [fmt(v, ".2f") for v in shown["runup_height_m"]]
    shown["limited_by"] = [v if isinstance(v, str) else "-" for v in shown["limited_by"]]
    return shown.to_string(index=False)


def cmd_assess(args) -> int:
    scene = Scene.from_toml(args.scene)
    df = assess(scene)
    if args.sheet:
        write_text_atomic(args.sheet, calculation_sheet(scene, df))
    if args.json:
        print(dumps(assessment_record(df)))
        return 0
    gov = df[df["governing"]].iloc[0]
    title = f"Scene {scene.name!r}" if scene.name else f"Scene {args.scene}"
    print(f"{title}: {scene.held} held, Q0 = {scene.flow_discharge:g} m^3/s")
    if scene.defaults:
        print("defaults used: " + ", ".join(f"{d} = {scene.echo()[d]}" for d in scene.defaults))
    print()
    print(_table(df))
    print()
    print(f"governing (*): {gov['mechanism']}, E_B = {gov['energy_kJ']:,.1f} kJ")
    print(f"energy height U0^2/2g = {df.attrs['energy_height_m']:.2f} m")
    if args.sheet:
        print(f"calculation sheet written to {args.sheet}")
    return 0


_MARCH_COLUMNS = {
    "pile-up-lo2000": ["deposit_volume_m3", "deposit_mass_kg", "basal_resistance_kN", "impact_force_kN",
                       "energy_kJ", "design_energy_kJ"],
    "run-up": ["deposit_height_m", "deposit_length_m", "impact_velocity_m_s", "energy_step_kJ", "energy_kJ"],
}
_MARCH_COLUMNS["pile-up-hubl2009"] = _MARCH_COLUMNS["pile-up-lo2000"]


def _march_frame(result):
    import pandas as pd
    cols = [c for c in _MARCH_COLUMNS[result.mechanism] if c in result.columns]
    if result.mechanism == "run-up" and "energy_step_kJ" not in result.columns:
        cols.insert(3, "energy_rate_kW")
    df = pd.DataFrame({"time_s": result.time, **{c: result.columns[c] for c in cols}})
    df["after_impact"] = result.after_impact
    return df


def cmd_march(args) -> int:
    from .hydrograph import read_hydrograph
    from .timemarch import march

    for name, value in (("--dt", args.dt), ("--t-max", args.t_max)):
        if not (math.isfinite(value) and value > 0):
            raise SceneError(name, "must be > 0 s", value)
    if args.t_max / args.dt > 10**7:
        raise SceneError("--dt", f"gives more than 10^7 steps to --t-max {args.t_max:g} s", args.dt)
    scene = Scene.from_toml(args.scene)
    hydrograph = read_hydrograph(args.hydrograph) if args.hydrograph else None
    inputs = scene.inputs()
    if scene.basal_friction_angle is None:
        raise SceneError("site.basal_friction_angle", f"required by mechanism {args.mechanism!r}")
    result = march(inputs, args.mechanism, dt=args.dt, t_max=args.t_max, hydrograph=hydrograph,
                   scheme=args.scheme, series=True)
    df = _march_frame(result)
    if args.csv:
        write_text_atomic(args.csv, df.to_csv(index=False))
    for w in result.warnings:
        print(f"flexbarrier: warning: {w}", file=sys.stderr)
    if args.json:
        rows = [{k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in rec.items()}
                for rec in df.to_dict(orient="records")]
        print(dumps({
            "mechanism": result.mechanism, "scheme": result.scheme, "dt_s": result.dt,
            "t_max_s": result.t_max, "rows": rows,
            "design_energy_kJ": result.design_energy / 1e3, "duration_s": result.duration,
            "runup_height_m": result.runup_height, "status": result.status,
            "message": result.message, "warnings": list(result.warnings),
            "inflow": "hydrograph" if hydrograph is not None else "constant",
        }))
        return 0
    shown = df.copy()
    for c in shown.columns:
        if c.endswith("_kg"):
            shown[c] = [f"{v:.0f}" for v in shown[c]]
        elif c not in ("after_impact",):
            shown[c] = ["--" if isinstance(v, float) and math.isnan(v) else f"{v:.2f}" for v in shown[c]]
    shown["after_impact"] = ["after" if v else "" for v in shown["after_impact"]]
    src = f"hydrograph {args.hydrograph}" if hydrograph is not None else "constant inflow"
    print(f"{scene.name or args.scene}: {args.mechanism}, {src}, scheme {args.scheme}, dt = {args.dt:g} s")
    print()
    print(shown.to_string(index=False))
    print()
    print(f"design energy {result.design_energy / 1e3:,.2f} kJ at t = {result.duration:.3f} s"
          + (f", run-up height {result.runup_height:.2f} m" if result.runup_height is not None else ""))
    print(f"status: {result.status} ({result.message})")
    if args.csv:
        print(f"rows written to {args.csv}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="flexbarrier",
                description="Impact energy of landslide debris on flexible barriers (GEO Report No. 309).")
    p.add_argument("--version", action="version", version=f"flexbarrier {__version__}")
    p.add_argument("--debug", action="store_true", help="show a traceback on errors")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    a = sub.add_parser("assess", help="deterministic energies of every requested mechanism")
    a.add_argument("scene", help="scene file (TOML)")
    a.add_argument("--json", action="store_true", help="print JSON instead of a table")
    a.add_argument("--sheet", metavar="FILE.md", help="write a calculation sheet (Appendix A style)")
    a.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help=argparse.SUPPRESS)
    a.set_defaults(func=cmd_assess)

    m = sub.add_parser("march", help="time-marching solution of Appendix B (optionally with a hydrograph)")
    m.add_argument("scene", help="scene file (TOML)")
    m.add_argument("--mechanism", required=True, choices=["pile-up-lo2000", "pile-up-hubl2009", "run-up"])
    m.add_argument("--dt", type=float, required=True, help="time step [s]")
    m.add_argument("--t-max", type=float, required=True, help="end of the grid [s]")
    m.add_argument("--hydrograph", metavar="FILE.csv",
                   help="inflow: time_s, velocity, depth and width or discharge")
    m.add_argument("--scheme", choices=["product", "trapezoid", "report"], default="product",
                   help="'report' reproduces Tables B1/B2; default 'product' (exact at constant inflow)")
    m.add_argument("--json", action="store_true", help="print JSON instead of a table")
    m.add_argument("--csv", metavar="FILE", help="write the rows as CSV")
    m.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help=argparse.SUPPRESS)
    m.set_defaults(func=cmd_march)
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except SceneError as exc:
        if args.debug:
            raise
        print(f"flexbarrier: error: {exc}", file=sys.stderr)
        return EXIT_USER_ERROR
    except OSError as exc:
        if args.debug:
            raise
        print(f"flexbarrier: error: {exc.filename or ''}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_USER_ERROR


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
