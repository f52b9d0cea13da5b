"""The command line's grammar: every command, flag, choice and argument type of ``flexbarrier``
(:func:`build_parser`). What a command does is in :mod:`flexbarrier.cli` (``COMMANDS``)."""

from __future__ import annotations

import argparse
import math

from reliability.executors import EXECUTORS

from .model.outputs import GOVERNING, OUTPUTS, continuous
from .physics.mechanisms import MARCH_MECHANISMS, SCHEMES

EXIT_USER_ERROR = 2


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


def _add_study_job(sub, name, help_):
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
    j.add_argument("--overwrite", action="store_true",
                   help="replace another job's output in --out (refused without it)")
    j.add_argument("--strict", action="store_true",
                   help="refuse an implausible value (a velocity above 30 m/s, ...) instead of noting it")
    j.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help=argparse.SUPPRESS)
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
    return p


def _add_scene_commands(sub):
    """assess and march: one scene, no sampling."""
    a = sub.add_parser("assess", help="deterministic energies of every requested mechanism")
    a.add_argument("scene", help="scene file (TOML)")
    a.add_argument("--json", action="store_true", help="print JSON instead of a table")
    a.add_argument("--sheet", metavar="FILE.md", help="write a calculation sheet (Appendix A style)")
    a.add_argument("--strict", action="store_true",
                   help="refuse an implausible value (a velocity above 30 m/s, ...) instead of noting it")
    a.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help=argparse.SUPPRESS)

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


#: The continuous outputs a study's model may give (model.OUTPUTS), for --output's help.
_OUTPUT_HELP = (f"{GOVERNING} (default), " + ", ".join(k for k in continuous(OUTPUTS) if k != GOVERNING)
                + " (as the study's model gives them)")


def _add_study_commands(sub):
    """simulate, sensitivity, calibrate, select and report: a study file."""
    j = _add_study_job(sub, "simulate", "exceedance curves of E_B and run-up height")
    j.add_argument("--sites", metavar="SITES.csv",
                   help="batch: one scene per row (columns named as scene inputs), one results row per site")
    j.add_argument("--catalogue", metavar="FILE.csv",
                   help="exceedance at these products' ratings, and at their force_capacity_kN where given")
    _add_method(j)
    _add_long_run(j)
    j = _add_study_job(sub, "sensitivity", "first-order and total Sobol indices")
    j.add_argument("--output", default=GOVERNING, help=_OUTPUT_HELP)
    _add_long_run(j, "the first scramble boundary after S seconds, two scrambles done (the indices are those "
                     "of the scrambles done)")
    for name, help_ in (("calibrate", "design factor for a target probability"),
                        ("select", "smallest catalogue barrier meeting a target")):
        j = _add_study_job(sub, name, help_)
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
    k = _add_study_job(sub, "risk", "annual failure rate, costs and risk of each barrier from a site's hazard curve")
    k.add_argument("--hazard", metavar="HAZARD.csv",
                   help="volume_m3 and annual_exceedance_rate (or return_period_years)[, velocity, depth, "
                        "discharge/width]; or [risk.hazard] in the study")
    k.add_argument("--catalogue", metavar="FILE.csv",
                   help="the products, with optional cost_* and life_years columns")
    k.add_argument("--exposure", metavar="EXPOSURE.toml", help="[[element]] tables: people, presence, value, "
                   "reach and vulnerability against the passed volume")
    k.add_argument("--method", choices=["sampling", "subset"],
                   help="sampling (default, [risk] method) or subset: subset simulation of each volume's failure "
                        "(the closed forms; the failure rate only; --samples is then per level)")
    _add_long_run(k)
    r = _add_study_job(sub, "report", "one self-contained HTML report of every job")
    r.add_argument("--catalogue", metavar="FILE.csv")
    r.add_argument("--rating", choices=["mel", "sel"], default="mel", help="as for select")
    r.add_argument("--hazard", metavar="HAZARD.csv", help="as for risk: the report ends with the risk section "
                   "(also where the study has [risk])")
    r.add_argument("--exposure", metavar="EXPOSURE.toml", help="as for risk")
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
    d.add_argument("--convergence", action="store_true",
                   help="also run at a quarter and half the particles: the force is 'converged in particle "
                        "number' when the top two peak forces agree within 10 %% (three runs: about 1.75x the time)")
    d.add_argument("--out", metavar="DIR", help="write dem.json, dem.png and the engine's files here")
    d.add_argument("--overwrite", action="store_true", help="replace another job's output in --out")
    d.add_argument("--json", action="store_true", help="print JSON instead of a summary")
    d.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help=argparse.SUPPRESS)
