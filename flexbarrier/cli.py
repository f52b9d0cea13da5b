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
