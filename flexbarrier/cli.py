"""Command line: a thin layer that parses, calls the library, prints.

A user error (a bad scene, a missing file) prints one line and exits with code 2;
``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
import warnings
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from reliability.executors import EXECUTORS

from .assessment import assessment, assessment_record
from .errors import InputError, Notice, SceneError
from .io import finish_output, start_output, write_text_atomic
from .model.outputs import GOVERNING, OUTPUTS, continuous
from .physics.mechanisms import MARCH_MECHANISMS, SCHEMES
from .scene import Scene
from .sheet import calculation_sheet

EXIT_USER_ERROR = 2
#: The job ran, but a result it owes is missing (a mechanism did not finish): said in its output.
EXIT_INCOMPLETE = 3
#: Stopped by Ctrl-C or SIGTERM (128 + SIGINT, as shells report it).
EXIT_INTERRUPTED = 130


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line and exit 2, as argparse does, without the usage block
        self.exit(EXIT_USER_ERROR, f"{self.prog}: error: {message}\n")


def count(text: str) -> int:
    """A whole number >= 1, also written as 1e6 or 1_000_000 (sample counts)."""
    try:
        value = float(text.replace("_", ""))
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 1, got {text!r}") from None
    if not (math.isfinite(value) and value >= 1 and value == int(value)):
        raise argparse.ArgumentTypeError(f"must be a whole number >= 1, got {text!r}")
    return int(value)


def seed_value(text: str) -> int:
    """A seed for numpy's SeedSequence: a whole number >= 0."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 0, got {text!r}")
    return value


def _number_type(rule: str, ok):
    """An argparse type: a float for which ``ok`` holds, else one line naming the rule."""
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {rule}, got {text!r}") from None
        if not ok(value):
            raise argparse.ArgumentTypeError(f"must be {rule}, got {text!r}")
        return value
    return parse


positive = _number_type("a finite number > 0", lambda v: math.isfinite(v) and v > 0)
finite = _number_type("a finite number", math.isfinite)


def _bound(x, spec=".3f") -> str:
    """An interval's end; an infinite one is open (the samples cannot see that far)."""
    return "open" if x is None or not math.isfinite(x) else format(x, spec)


def _json_default(o):
    if hasattr(o, "item"):
        return o.item()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def _finite(obj):
    """Replace non-finite floats by None so the JSON is standard."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, Mapping):    # a dict, or a job's document (a mapping over its JSON)
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    return obj


def dumps(obj) -> str:
    return json.dumps(_finite(obj), indent=2, default=_json_default, allow_nan=False)


def _text_table(header, rows) -> str:
    """Columns right-justified and joined by one space (as pandas' ``to_string(index=False)``)."""
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(header)]
    return "\n".join(" ".join(c.rjust(w) for c, w in zip(line, widths)) for line in [header, *rows])


def _table(a) -> str:
    """The assessment's table (an :class:`~flexbarrier.assessment.Assessment`), without pandas."""
    extra = [c for c in ("barrier_work_kJ", "peak_force_kN", "max_deflection_m", "capacity_exceeded")
             if c in a.columns]

    def fmt(v, spec):
        return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, spec)
    header = [" ", "mechanism", "energy_kJ", "duration_s", "runup_height_m", "limited_by", "design_force_kN",
              *extra]
    rows = []
    for r in a.rows:
        line = ["*" if r["governing"] else "", r["mechanism"], fmt(r["energy_kJ"], ",.1f"),
                fmt(r["duration_s"], ".2f"), fmt(r["runup_height_m"], ".2f"),
                r["limited_by"] if isinstance(r["limited_by"], str) else "-", fmt(r["design_force_kN"], ",.1f")]
        line += [fmt(r[c], ",.2f") for c in extra[:3]]
        if "capacity_exceeded" in extra:
            v = r["capacity_exceeded"]
            line.append("-" if not isinstance(v, bool) else ("yes" if v else "no"))
        rows.append(line)
    return _text_table(header, rows)


def _assess_exit(a) -> int:
    """0, or EXIT_INCOMPLETE where a mechanism did not finish or the DEM run did not come to rest."""
    dem_done = a.attrs.get("dem", {}).get("status", "finished") == "finished"
    return EXIT_INCOMPLETE if a.attrs.get("unfinished") or not dem_done else 0


def cmd_assess(args) -> int:
    scene = Scene.from_toml(args.scene)
    bar = None
    if scene.fidelity == "dem":   # one DEM run: the engine is needed, and the run shows its progress
        from . import dem
        dem.dem_spec(scene, dict(scene.dem_table or {}))     # bad input refused before the engine is looked for
        dem.engine()
        bar = None if args.json else dem.main_progress()
    try:
        df = assessment(scene, progress=bar)
    finally:
        if bar is not None:
            bar.close()
    if args.sheet:
        write_text_atomic(args.sheet, calculation_sheet(scene, df.frame()))
    if args.json:
        print(dumps(assessment_record(df)))
        return _assess_exit(df)
    title = f"Scene {scene.name!r}" if scene.name else f"Scene {args.scene}"
    print(f"{title}: {scene.held} held, Q0 = {scene.flow_discharge:g} m^3/s")
    print(f"fidelity: {scene.fidelity} ({scene.fidelity_reason})")
    if scene.defaults:
        print("defaults used: " + ", ".join(f"{d} = {scene.echo()[d]}" for d in scene.defaults))
    print()
    print(_table(df))
    print()
    if df.attrs.get("unfinished"):
        print(f"governing: none -- {', '.join(df.attrs['unfinished'])} did not finish within model.duration = "
              f"{scene.duration:g} s (raise model.duration)")
    else:
        gov = next(r for r in df.rows if r["governing"])
        print(f"governing (*): {gov['mechanism']}, E_B = {gov['energy_kJ']:,.1f} kJ")
    forces = np.array([np.nan if r["design_force_kN"] is None else r["design_force_kN"] for r in df.rows],
                      dtype=float)
    if np.isfinite(forces).any():
        g = df.rows[int(np.nanargmax(forces))]
        print(f"governing force: {g['mechanism']}, {g['design_force_kN']:,.1f} kN ({g['design_force_basis']})")
    else:
        print(f"design force: none ({df.rows[0]['design_force_basis']})")
    if "mechanism_rule" in df.attrs:
        d = df.attrs["mechanism_rule"]
        if d["pileup_probability"] is None:
            print(f"diagnosed mechanism: none -- {d['message']}")
        else:
            lo, hi = d["pileup_probability_band_90"] or (math.nan, math.nan)
            print(f"diagnosed (DEM mechanism map): p(pile-up) = {d['pileup_probability']:.2f} [90 %: {lo:.2f}, "
                  f"{hi:.2f}], E_diag = {d['energy_diagnosed_kJ']:,.1f} kJ beside the maximum "
                  f"{d['energy_maximum_kJ']:,.1f} kJ")
    if "dem" in df.attrs:
        d = df.attrs["dem"]
        print(f"DEM (Section 4, {d['particles']:,} particles, {d['provenance']['wall_time_s']:.0f} s): "
              f"{d['diagnosed_mechanism'] or 'no deposit to judge'}; barrier force peak {d['peak_force_kN']:,.1f} kN, "
              f"at the end {d['final_force_kN']:,.1f} kN; status {d['status']}")
    print(f"energy height U0^2/2g = {df.attrs['energy_height_m']:.2f} m")
    if args.sheet:
        print(f"calculation sheet written to {args.sheet}")
    return _assess_exit(df)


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
    from .io import read_hydrograph
    from .physics.timemarch import march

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
        from .documents import MarchDocument
        print(dumps(MarchDocument(
            mechanism=result.mechanism, scheme=result.scheme, dt_s=result.dt, t_max_s=result.t_max, rows=rows,
            design_energy_kJ=result.design_energy / 1e3, duration_s=result.duration,
            runup_height_m=result.runup_height, status=result.status, message=result.message,
            warnings=list(result.warnings), inflow="hydrograph" if hydrograph is not None else "constant",
        ).to_dict()))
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


def _run_options(args):
    """The run settings of the command line (:class:`~flexbarrier.jobs.RunOptions`)."""
    from .jobs import RunOptions
    if args.samples is not None and args.samples < 1:
        raise SceneError("--samples", "must be >= 1", args.samples)
    if args.workers < 1:
        raise SceneError("--workers", "must be >= 1", args.workers)
    # --workers N alone means N processes; --executor processes with one worker runs here
    executor = args.executor or ("processes" if args.workers > 1 else "local")
    if executor == "processes" and args.workers == 1:
        executor = "local"
    long = {k: getattr(args, k) for k in ("resume", "max_time", "yes") if hasattr(args, k)}
    return RunOptions(samples=args.samples, seed=args.seed, workers=args.workers, executor=executor,
                      scheduler=args.scheduler, out=args.out, **long)


def _study_common(args):
    """The study and the run settings."""
    from .study import Study
    opts = _run_options(args)
    study = Study.from_toml(args.study)
    args.seed_used = study.seed if args.seed is None else args.seed    # for the output's manifest
    return study, opts


def _print_doc(args, doc, title, written=None):
    """The document's JSON (--json) or its text, and where its files went."""
    if args.json:
        print(dumps(doc))
        return
    print(doc.text(title))
    if written and args.out:
        print(f"{written} written to {args.out}")


def cmd_simulate(args) -> int:
    from .jobs import batch, simulate
    if args.sites:
        if args.catalogue:
            raise SceneError("--catalogue", "is not used with --sites (a batch reports the governing E_B per site)")
        table = batch(args.study, args.sites, options=_run_options(args))
        print(dumps({"sites": table.to_dict(orient="records")}) if args.json
              else table.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
        return 0
    study, opts = _study_common(args)
    doc = simulate(study, catalogue=args.catalogue, method=args.method, options=opts)
    _print_doc(args, doc, study.name or args.study, "tables and figure")
    return 0


def cmd_sensitivity(args) -> int:
    from .jobs import sensitivity
    study, opts = _study_common(args)
    _print_doc(args, sensitivity(study, output=args.output, options=opts), study.name or args.study)
    return 0


def cmd_calibrate(args) -> int:
    from .jobs import calibrate
    study, opts = _study_common(args)
    doc = calibrate(study, target=args.target, beta=args.beta, output=args.output, method=args.method, options=opts)
    _print_doc(args, doc, study.name or args.study)
    return 0


def cmd_select(args) -> int:
    from .jobs import select
    study, opts = _study_common(args)
    doc = select(study, target=args.target, beta=args.beta, catalogue=args.catalogue,
                 open_rating_kJ=args.open_rating, rating=args.rating, method=args.method, options=opts)
    _print_doc(args, doc, study.name or args.study)
    return 0


def cmd_report(args) -> int:
    from .jobs import report
    if not args.out:
        raise SceneError("--out", "is required: the folder for report.html")
    study, opts = _study_common(args)
    path = report(study, args.out, catalogue=args.catalogue, rating=args.rating, options=opts)
    print(dumps({"report": str(path)}) if args.json else f"report written to {path}")
    return 0


def cmd_dem(args) -> int:
    """Section 4 with the DEM engine: the diagnosed mechanism, forces, volumes (issue 15)."""
    from . import dem
    from .io import read_toml
    raw = read_toml(args.scene)
    table = raw.get("dem", {})
    if not isinstance(table, dict):
        raise SceneError("dem", "must be a table", table)
    scene = Scene.from_toml(args.scene)
    dem.dem_spec(scene, table, material=args.material, particles=args.particles, barrier=args.barrier,
                 seed=args.seed, time_limit=args.time_limit)          # bad input refused before the engine
    dem.engine()
    bar = None if args.json else dem.main_progress()
    try:
        doc = dem.run(scene, table, material=args.material, particles=args.particles, barrier=args.barrier,
                      seed=args.seed, out=args.out, time_limit=args.time_limit, progress=bar,
                      threads=args.threads)
    finally:
        if bar is not None:
            bar.close()
    if args.out:
        from .dem.figure import dem_figure
        write_text_atomic(os.path.join(args.out, "dem.json"), dumps(doc) + "\n")
        dem_figure(doc, os.path.join(args.out, "dem.png"))
    print(dumps(doc) if args.json else doc.text()
          + (f"\nwritten to {args.out}: dem.json, dem.png, engine/" if args.out else ""))
    return 0 if doc["status"] == "finished" else EXIT_INCOMPLETE


def cmd_catalogue(args) -> int:
    from .io import load_catalogue, read_catalogue
    rows = read_catalogue(args.file) if args.file else load_catalogue()
    if args.json:
        print(dumps([r.__dict__ for r in rows]))
        return 0
    for r in rows:
        mel = f"{r.energy_rating_kJ:,.0f} kJ" if r.energy_rating_kJ else "open-ended"
        sel = f", SEL {r.sel_kJ:,.0f} kJ" if r.sel_kJ else ""
        h = f", height {r.height_m:g} m" if r.height_m else ""
        print(f"{r.name:24s} {mel:>12s}{sel}{h}   {r.source}")
    from .jobs import RATING_CAVEAT
    print(RATING_CAVEAT)
    return 0


def _add_long_run(j, stop="the first block boundary after S seconds (the result is that of the samples used)",
                  where="DIR/.checkpoint/"):
    j.add_argument("--resume", action="store_true",
                   help=f"continue the run checkpointed in --out {where} (same numbers as uninterrupted)")
    j.add_argument("--max-time", type=float, metavar="S", help=f"stop at {stop}")
    j.add_argument("--yes", action="store_true", help="run a job projected beyond an hour without --max-time")


def _add_method(j):
    from .analysis import METHODS
    j.add_argument("--method", choices=METHODS,
                   help="sampling (Monte Carlo or QMC, [analysis] sampler), subset (subset simulation of each "
                        "output's tail, to 1e-6; --samples is then per level) or is (importance sampling at the "
                        "FORM design point, checked; calibrate and select); default [analysis] method")


def _add_study_job(sub, name, func, help_):
    j = sub.add_parser(name, help=help_)
    j.add_argument("study", help="study file (TOML): a scene plus [uncertain.NAME] and [analysis]")
    j.add_argument("--json", action="store_true", help="print JSON")
    j.add_argument("--seed", type=seed_value, help="random seed, >= 0 (overrides [analysis] seed)")
    j.add_argument("--samples", type=count, help="model evaluations, e.g. 1e6 (overrides [analysis] samples)")
    j.add_argument("--workers", type=int, default=1, help="worker processes (or Dask workers to use)")
    j.add_argument("--executor", choices=EXECUTORS,
                   help="where the work runs (default: processes when --workers > 1, else here)")
    j.add_argument("--scheduler", metavar="ADDRESS", help="dask scheduler address")
    j.add_argument("--out", metavar="DIR", help="write tables (CSV, Parquet) and figures (PNG)")
    j.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help=argparse.SUPPRESS)
    j.set_defaults(func=func)
    return j


def _package_version() -> str:
    from ._version import __version__
    return __version__


class _Version(argparse.Action):
    """``--version``, reading the package metadata only when asked (it costs ~40 ms to import)."""

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"flexbarrier {_package_version()}")
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="flexbarrier",
                description="Impact energy of landslide debris on flexible barriers (GEO Report No. 309).")
    p.add_argument("--version", action=_Version, nargs=0, help="show the version and exit")
    p.add_argument("--debug", action="store_true", help="show a traceback on errors")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    _add_scene_commands(sub)
    _add_study_commands(sub)
    _add_dem_command(sub)
    c = sub.add_parser("catalogue", help="list the barrier catalogue")
    c.add_argument("file", nargs="?", help="a catalogue CSV (default: the shipped ETAG 027 classes)")
    c.add_argument("--json", action="store_true")
    c.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help=argparse.SUPPRESS)
    c.set_defaults(func=cmd_catalogue)
    return p


def _add_scene_commands(sub):
    """assess and march: one scene, no sampling."""
    a = sub.add_parser("assess", help="deterministic energies of every requested mechanism")
    a.add_argument("scene", help="scene file (TOML)")
    a.add_argument("--json", action="store_true", help="print JSON instead of a table")
    a.add_argument("--sheet", metavar="FILE.md", help="write a calculation sheet (Appendix A style)")
    a.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help=argparse.SUPPRESS)
    a.set_defaults(func=cmd_assess)

    m = sub.add_parser("march", help="time-marching solution of Appendix B (optionally with a hydrograph)")
    m.add_argument("scene", help="scene file (TOML)")
    m.add_argument("--mechanism", required=True, choices=MARCH_MECHANISMS)
    m.add_argument("--dt", type=float, required=True, help="time step [s]")
    m.add_argument("--t-max", type=float, required=True, help="end of the grid [s]")
    m.add_argument("--hydrograph", metavar="FILE.csv",
                   help="inflow: time_s, velocity, depth and width or discharge")
    m.add_argument("--scheme", choices=SCHEMES, default=SCHEMES[0],
                   help="'report' reproduces Tables B1/B2; default 'product' (exact at constant inflow)")
    m.add_argument("--json", action="store_true", help="print JSON instead of a table")
    m.add_argument("--csv", metavar="FILE", help="write the rows as CSV")
    m.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help=argparse.SUPPRESS)
    m.set_defaults(func=cmd_march)


#: The continuous outputs a study's model may give (model.OUTPUTS), for --output's help.
_OUTPUT_HELP = (f"{GOVERNING} (default), " + ", ".join(k for k in continuous(OUTPUTS) if k != GOVERNING)
                + " (as the study's model gives them)")


def _add_study_commands(sub):
    """simulate, sensitivity, calibrate, select and report: a study file."""
    j = _add_study_job(sub, "simulate", cmd_simulate, "exceedance curves of E_B and run-up height")
    j.add_argument("--sites", metavar="SITES.csv",
                   help="batch: one scene per row (columns named as scene inputs), one results row per site")
    j.add_argument("--catalogue", metavar="FILE.csv",
                   help="exceedance at these products' ratings, and at their force_capacity_kN where given")
    _add_method(j)
    _add_long_run(j)
    j = _add_study_job(sub, "sensitivity", cmd_sensitivity, "first-order and total Sobol indices")
    j.add_argument("--output", default=GOVERNING, help=_OUTPUT_HELP)
    _add_long_run(j, "the first scramble boundary after S seconds, two scrambles done (the indices are those "
                     "of the scrambles done)")
    for name, func, help_ in (("calibrate", cmd_calibrate, "design factor for a target probability"),
                              ("select", cmd_select, "smallest catalogue barrier meeting a target")):
        j = _add_study_job(sub, name, func, help_)
        g = j.add_mutually_exclusive_group()
        g.add_argument("--target", type=finite, help="target exceedance probability")
        g.add_argument("--beta", type=finite, help="target reliability index (P = Phi(-beta))")
        _add_method(j)
        _add_long_run(j)
        if name == "calibrate":
            j.add_argument("--output", default=GOVERNING, help="the output to factor: " + _OUTPUT_HELP)
        if name == "select":
            j.add_argument("--catalogue", metavar="FILE.csv",
                           help="name, energy_rating_kJ[, height_m, sel_kJ, force_capacity_kN]")
            j.add_argument("--rating", choices=["mel", "sel"], default="mel",
                           help="compare energies with the maximum (default) or the service energy level "
                                "(needs a catalogue with sel_kJ)")
            j.add_argument("--open-rating", type=positive, metavar="KJ",
                           help="value to use for an open-ended class (> 4500 kJ)")
    r = _add_study_job(sub, "report", cmd_report, "one self-contained HTML report of every job")
    r.add_argument("--catalogue", metavar="FILE.csv")
    r.add_argument("--rating", choices=["mel", "sel"], default="mel", help="as for select")
    _add_long_run(r, "S seconds in all (each part takes what the ones before it left; the report says which "
                     "it stopped)", where="DIR/.checkpoint-<part>/")


def _add_dem_command(sub):
    """dem: Section 4 with the DEM engine."""
    d = sub.add_parser("dem", help="Section 4 with a DEM engine (Yade): which mechanism, and the force")
    d.add_argument("scene", help="scene file (TOML), with an optional [dem] table")
    d.add_argument("--material", choices=["viscous", "frictional", "custom"],
                   help="Table 4.1's materials (default: dem.material, else viscous)")
    d.add_argument("--particles", type=count, help="number of spheres (default: dem.particles, else 8,000)")
    d.add_argument("--barrier", choices=["rigid", "curve"], default="rigid",
                   help="a rigid wall (default) or a wall on the scene's force-deflection curve")
    d.add_argument("--seed", type=seed_value, help="seed of the packing (default: dem.seed, else 309)")
    d.add_argument("--time-limit", type=positive, metavar="S", help="wall time the engine may take [s]")
    d.add_argument("--threads", type=count, default=1, help="engine threads (OpenMP)")
    d.add_argument("--out", metavar="DIR", help="write dem.json, dem.png and the engine's files here")
    d.add_argument("--json", action="store_true", help="print JSON instead of a summary")
    d.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help=argparse.SUPPRESS)
    d.set_defaults(func=cmd_dem)


def _manifest_record(args, argv) -> dict:
    """What run produced an output folder: the command, the input file and its hash, the seed."""
    import hashlib
    import platform
    source = getattr(args, "study", None) or getattr(args, "scene", None)
    record = {"command": ["flexbarrier", *(sys.argv[1:] if argv is None else argv)],
              "flexbarrier": _package_version(), "python": platform.python_version(),
              "seed": getattr(args, "seed_used", getattr(args, "seed", None))}
    if source:
        record["input"] = {"path": os.path.abspath(source),
                           "sha256": hashlib.sha256(Path(source).read_bytes()).hexdigest()}
    return record


#: The jobs name a bad keyword by its name (``method``); the command line says its flag.
FLAGS = {"method": "--method", "max_time": "--max-time", "resume": "--resume", "yes": "--yes",
         "output": "--output", "rating": "--rating", "catalogue": "--catalogue", "target": "--target",
         "target/beta": "--target/--beta", "samples": "--samples", "seed": "--seed", "workers": "--workers"}


def _as_flag(exc: InputError) -> InputError:
    """The error as the command line says it: a job's keyword named by its flag."""
    flag = FLAGS.get(exc.field)
    return exc if flag is None else type(exc)(flag, exc.rule, exc.value, exc.hint)


def _end_children() -> None:
    """End every worker process this one started (the executors end theirs; this is for one an
    interrupt caught between the pool's steps), so that none is left computing."""
    import multiprocessing
    for p in multiprocessing.active_children():
        p.kill()
        p.join(timeout=5)


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)

    shown = warnings.showwarning

    def note(message, category, *rest, **kw):   # a Notice is one line on stderr; others as usual
        if issubclass(category, Notice):
            print(f"flexbarrier: note: {message}", file=sys.stderr)
        else:
            shown(message, category, *rest, **kw)

    def terminated(signum, frame):   # SIGTERM ends the job as Ctrl-C does: workers stopped, one line
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, terminated)
    out = getattr(args, "out", None)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("always", Notice)
            warnings.showwarning = note
            if out:
                start_output(out)
            code = args.func(args)
            if out and code == 0 and os.path.isdir(out):
                finish_output(out, _manifest_record(args, argv))
            return code
    except KeyboardInterrupt:
        if args.debug:
            raise
        print("flexbarrier: interrupted: stopped before the end; no output of this run was completed",
              file=sys.stderr)
        _end_children()
        return EXIT_INTERRUPTED
    except InputError as exc:
        if args.debug:
            raise
        print(f"flexbarrier: error: {_as_flag(exc)}", file=sys.stderr)
        return EXIT_USER_ERROR
    except BrokenPipeError:  # output piped into head & co.: not an error
        sys.stdout = open(os.devnull, "w")
        return 0
    except OSError as exc:
        if args.debug:
            raise
        print(f"flexbarrier: error: {exc.filename or ''}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_USER_ERROR
    finally:
        signal.signal(signal.SIGTERM, previous)


def run() -> None:
    """The console script: :func:`main`, and after an interrupt an exit that does not wait.

    The interpreter's exit joins the process pool's manager thread, which can wait for ever on
    the half-sent result of a worker that the interrupt ended; every worker is ended and every
    output is written atomically by then, so nothing is lost by not waiting.
    """
    code = main()
    if code == EXIT_INTERRUPTED:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)


if __name__ == "__main__":  # pragma: no cover
    run()
