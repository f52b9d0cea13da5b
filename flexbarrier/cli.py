"""Command line: a thin layer that parses, calls the library, prints.

A user error (a bad scene, a missing file) prints one line and exits with code 2;
``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import math
import os
import signal
import sys
import warnings
from pathlib import Path

from .assessment import assessment, assessment_record
from .cli_args import EXIT_USER_ERROR, _package_version, build_parser
from .documents import dumps
from .errors import InputError, Notice, SceneError
from .io import OutputFolder, write_text_atomic
from .scene import MAX_STEPS, Scene
from .sheet import calculation_sheet

#: The job ran, but a result it owes is missing (a mechanism did not finish): said in its output.
EXIT_INCOMPLETE = 3
#: Stopped by Ctrl-C or SIGTERM (128 + SIGINT, as shells report it).
EXIT_INTERRUPTED = 130


def _assess_exit(a) -> int:
    """0, or EXIT_INCOMPLETE where a mechanism did not finish or the DEM run did not come to rest."""
    dem_done = a.attrs.get("dem", {}).get("status", "finished") == "finished"
    return EXIT_INCOMPLETE if a.attrs.get("unfinished") or not dem_done else 0


def _scene_of(path) -> Scene:
    """The scene of a scene file, or of a study file its scene at the values it gives, said in a
    note (a study file was refused by `assess`, issue 29)."""
    from .io import read_toml
    if not {"uncertain", "correlation", "analysis", "risk"} & set(read_toml(path)):
        return Scene.from_toml(path)
    from .study import Study
    warnings.warn(Notice(f"{path} is a study: assessing its scene at the values it gives; its [uncertain] "
                         "tables are not sampled (flexbarrier simulate samples them)"), stacklevel=2)
    return Study.from_toml(path, fixed_ok=True).scene


def cmd_assess(args) -> int:
    if args.sheet:
        _output_file(args, "--sheet", args.sheet)
    scene = _scene_of(args.scene)
    if args.strict:
        from .plausibility import refuse, scene_notes
        refuse(scene_notes(scene))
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
    doc = assessment_record(df)
    print(dumps(doc) if args.json else doc.text(None if scene.name else f"Scene {args.scene}"))
    if args.sheet and not args.json:
        print(f"calculation sheet written to {args.sheet}")
    return _assess_exit(df)


def cmd_march(args) -> int:
    from .io import read_hydrograph
    from .physics.timemarch import march

    if args.csv:
        _output_file(args, "--csv", args.csv)
    for name, value in (("--dt", args.dt), ("--t-max", args.t_max)):
        if not (math.isfinite(value) and value > 0):
            raise SceneError(name, "must be > 0 s", value)
    if args.t_max / args.dt > MAX_STEPS:
        raise SceneError("--dt", f"gives more than {MAX_STEPS:.0e} steps to --t-max {args.t_max:g} s", args.dt)
    scene = Scene.from_toml(args.scene)
    hydrograph = read_hydrograph(args.hydrograph) if args.hydrograph else None
    inputs = scene.inputs()
    if scene.basal_friction_angle is None:
        raise SceneError("site.basal_friction_angle", f"required by mechanism {args.mechanism!r}")
    result = march(inputs, args.mechanism, dt=args.dt, t_max=args.t_max, hydrograph=hydrograph,
                   scheme=args.scheme, series=True)
    from .documents import MarchDocument
    doc = MarchDocument.of(result, hydrograph is not None)
    if args.csv:
        write_text_atomic(args.csv, doc.to_frame().to_csv(index=False))
    for w in result.warnings:
        print(f"flexbarrier: warning: {w}", file=sys.stderr)
    if args.json:
        print(dumps(doc))
        return 0
    print(doc.text(scene.name or args.scene, source=f"hydrograph {args.hydrograph}" if hydrograph is not None
                   else None))
    if args.csv:
        print(f"rows written to {args.csv}")
    return 0


def _run_options(args):
    """The run settings of the command line (:class:`~flexbarrier.jobs.RunOptions`)."""
    from .jobs import RunOptions
    # --workers N alone means N processes; --executor processes with one worker runs here
    executor = args.executor or ("processes" if args.workers > 1 else "local")
    if executor == "processes" and args.workers == 1:
        executor = "local"
    long = {k: getattr(args, k) for k in ("resume", "max_time", "yes") if hasattr(args, k)}
    return RunOptions(samples=args.samples, seed=args.seed, workers=args.workers, executor=executor,
                      scheduler=args.scheduler, out=args.out, keep_checkpoint=True, **long)


def _study_common(args):
    """The study and the run settings."""
    from .study import Study
    opts = _run_options(args)
    study = Study.from_toml(args.study)
    if getattr(args, "strict", False):
        from .plausibility import refuse, study_notes
        refuse(study_notes(study))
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
        for flag, given in (("--catalogue", args.catalogue), ("--method", args.method), ("--resume", args.resume),
                            ("--max-time", args.max_time is not None)):
            if given:      # a batch runs each site's plain Monte Carlo to the end, one table of E_B
                raise SceneError(flag, "is not used with --sites (a batch runs each site's sampling to the end "
                                 "and reports the governing E_B per site)")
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


def cmd_risk(args) -> int:
    """Hazard x fragility at a site (issue 27): the study file is read by the job (its [risk] too)."""
    from .jobs import risk
    opts = _run_options(args)
    if getattr(args, "strict", False):
        from .plausibility import refuse, study_notes
        from .study import Study
        refuse(study_notes(Study.from_toml(args.study, fixed_ok=True)))    # risk takes a study with none uncertain
    doc = risk(args.study, hazard=args.hazard, catalogue=args.catalogue, exposure=args.exposure, method=args.method,
               options=opts)
    args.seed_used = doc["seed"]
    _print_doc(args, doc, doc["study"] or args.study, "tables and figure")
    return 0


def cmd_report(args) -> int:
    from .jobs import report
    if not args.out:
        raise SceneError("--out", "is required: the folder for report.html")
    study, opts = _study_common(args)
    path = report(study, args.out, catalogue=args.catalogue, rating=args.rating, hazard=args.hazard,
                  exposure=args.exposure, options=opts)
    if args.json:     # the answer and the figures' paths (report.json), not only the page's path
        print((Path(path).parent / "report.json").read_text().strip())
    else:
        print(f"report written to {path}")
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
        job = dem.convergence if args.convergence else dem.run
        doc = job(scene, table, material=args.material, particles=args.particles, barrier=args.barrier,
                  seed=args.seed, out=args.out, time_limit=args.time_limit, progress=bar, threads=args.threads)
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
        f = f", force capacity {r.force_capacity_kN:,.0f} kN" if r.force_capacity_kN else ""
        print(f"{r.name:24s} {mel:>12s}{sel}{h}{f}   {r.source}")
    from .jobs import RATING_CAVEAT
    print(RATING_CAVEAT)
    return 0


#: What each command of :func:`~flexbarrier.cli_args.build_parser` does.
COMMANDS = {"assess": cmd_assess, "march": cmd_march, "simulate": cmd_simulate, "sensitivity": cmd_sensitivity,
            "calibrate": cmd_calibrate, "select": cmd_select, "report": cmd_report, "dem": cmd_dem, "risk": cmd_risk,
            "catalogue": cmd_catalogue}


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
         "target/beta": "--target/--beta", "samples": "--samples", "seed": "--seed", "workers": "--workers",
         "scheduler": "--scheduler", "out": "--out", "executor": "--executor", "hazard": "--hazard",
         "exposure": "--exposure"}


def _as_flag(exc: InputError) -> InputError:
    """The error as the command line says it: a job's keyword named by its flag."""
    flag = FLAGS.get(exc.field)
    return exc if flag is None else type(exc)(flag, exc.rule, exc.value, exc.hint)


def _inputs(args) -> list[str]:
    """The files a command reads (none may be written over)."""
    return [getattr(args, k, None) for k in ("study", "scene", "catalogue", "sites", "hydrograph", "hazard",
                                             "exposure")]


def _output_file(args, flag: str, path) -> None:
    """One line where an output file is one of the command's inputs (``--sheet scene.toml``
    overwrote the scene, issue 28)."""
    target = Path(path).resolve()
    for given in _inputs(args):
        if given and Path(given).resolve() == target:
            raise SceneError(flag, "is an input of this command: it would be written over", str(path))


def _end_children() -> None:
    """End every worker process this one started (the executors end theirs; this is for one an
    interrupt caught between the pool's steps), so that none is left computing."""
    import multiprocessing
    for p in multiprocessing.active_children():
        p.kill()
        p.join(timeout=5)


def _refused_up_front(args) -> str | None:
    """What no command can run with, said before anything starts."""
    if sys.stdout is None:      # started with stdout closed (>&-): print() would drop every result silently
        return "standard output is closed: there is nowhere to print the result"
    if getattr(args, "out", None) == "":      # taken as no --out before (issue 28)
        return "--out: must name a folder, got ''"
    return None


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    refused = _refused_up_front(args)
    if refused:
        if sys.stderr is not None:
            print(f"flexbarrier: error: {refused}", file=sys.stderr)
        return EXIT_USER_ERROR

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
    folder = None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("always", Notice)
            warnings.showwarning = note
            if out:
                folder = OutputFolder(out, args.command, getattr(args, "overwrite", False)).open()
            code = COMMANDS[args.command](args)
            if folder is not None and code == 0:
                folder.finish(_manifest_record(args, argv))
                folder = None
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
        where = exc.filename or (f"--out {out}" if out else None)      # the path, never an empty ': '
        print(f"flexbarrier: error: {where + ': ' if where else ''}{exc.strerror or exc}", file=sys.stderr)
        return EXIT_USER_ERROR
    finally:
        if folder is not None:     # refused, interrupted or failed: a folder it wrote nothing to keeps its manifest
            folder.refused()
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
