"""``simulate --sites``: one scene per row of a sites table, one results row per site."""

from __future__ import annotations

import math
from contextlib import closing
from pathlib import Path
from typing import TYPE_CHECKING

from reliability.executors import ordered_map, with_progress
from reliability.writers import write_tables

from ..errors import SceneError
from ..io import shown
from .engine import _require_seed
from .options import RunOptions
from .simulate import simulate

if TYPE_CHECKING:
    import pandas as pd


def _site_study(base: dict, row: dict, index: int, folder=None, fixed_ok: bool = False, label: str = "sites"):
    """The study of one site: the base study's tables with the row's scene inputs in them.

    A row value for an input the study marks uncertain moves that distribution so that its
    mean is the site's value with the same coefficient of variation (mean/std families only).
    """
    from ..scene import SCENE_KEYS
    from ..study import Study
    where = {canon: (table, key) for table, keys in SCENE_KEYS.items() for key, canon in keys.items()}
    data = {k: (dict(v) if isinstance(v, dict) else v) for k, v in base.items()}
    data["uncertain"] = {k: dict(v) for k, v in (base.get("uncertain") or {}).items()}
    name = str(row.get("site", f"row {index}"))
    for col, value in row.items():
        if col == "site" or value in ("", None):
            continue
        if col not in where:
            raise SceneError(f"sites: column {shown(col)}", "is not a scene input", hint="e.g. volume, velocity, depth")
        try:
            value = float(value)
        except ValueError:
            raise SceneError(f"sites: {col}, {name}", "must be a number", value) from None
        if not math.isfinite(value):
            raise SceneError(f"sites: {col}, {name}", "must be a finite number", row[col])
        table, key = where[col]
        data.setdefault(table, {})[key] = value
        spec = data["uncertain"].get(col)
        if spec is not None:
            if "mean" not in spec or "std" not in spec or spec.get("distribution") == "truncated-normal":
                raise SceneError(f"sites: {col}, {name}", "a site value can move only a mean/std distribution "
                                 "(normal, lognormal, gumbel) of the shared uncertainty spec")
            if spec["mean"] == 0:
                raise SceneError(f"uncertain.{col}.mean", "must not be 0 where a site moves the distribution "
                                 "(the site keeps its coefficient of variation std / mean)", spec["mean"])
            cov = spec["std"] / spec["mean"]
            spec["mean"], spec["std"] = value, abs(value * cov)
    data["name"] = name
    try:
        return name, Study.from_dict(data, base=folder, fixed_ok=fixed_ok)
    except SceneError as exc:     # the site's values broke a scene rule: say which site
        raise SceneError(f"{label}: {name}: {exc.field}", exc.rule, exc.value, exc.hint) from None


def _site_row(name, study, samples, seed):
    doc = simulate(study, options=RunOptions(samples=samples, seed=seed))
    e = doc["outputs"]["energy_kJ"]
    row = {"site": name, "nominal_energy_kJ": doc["nominal_energy_kJ"], "mean_energy_kJ": e["mean"],
           "mean_se_kJ": e["mean_se"], "std_energy_kJ": e["std"]}
    row.update({f"q{p}_kJ": v for p, v in e["quantiles"].items()})
    for r in e["exceedance"]:
        row[f"P(E>{r['level']:g}kJ)"] = r["probability"]
        row[f"P(E>{r['level']:g}kJ)_upper"] = r["ci_high"] if r["probability"] else r["upper_bound"]
    row["energy_height_q0.95_m"] = doc["outputs"]["energy_height_m"]["quantiles"]["0.95"]
    row["samples"] = doc["samples"]
    row["seed"] = seed
    return row


def batch(study_file, sites_csv, *, options: RunOptions | None = None, **settings) -> pd.DataFrame:
    """One results row per site of a CSV (columns named as scene inputs, optional ``site``),
    all sharing the study's uncertainty spec. Sites fan out over processes or Dask, with a
    progress bar over the sites (default: when stderr is a terminal). How it runs: ``options``
    (:class:`~flexbarrier.jobs.RunOptions`: samples, seed, workers, executor, scheduler, out,
    progress), or its fields as keywords."""
    import pandas as pd  # on use: a job that writes no table does not import it (issue 12)

    opts = RunOptions.of(options, settings)
    samples, out = opts.samples, opts.out

    from ..io import read_csv_rows, read_toml
    base = read_toml(study_file)
    rows = read_csv_rows(sites_csv, "has no sites")
    seen = {}
    for i, r in enumerate(rows, start=2):       # row 1 is the header
        if "site" not in r:
            continue
        name = str(r["site"]).strip()
        if not name:
            raise SceneError(f"sites: site, row {i}", "must not be blank (it names the results row)")
        if name in seen:
            raise SceneError(f"sites: site, row {i}", f"repeats row {seen[name]} (each site once)", name)
        seen[name] = i
    # the base study first (a string or zero mean is its error, not a site's), then every site, each
    # reading a relative file (a hydrograph) from the study's folder, as simulate does
    from ..study import Study
    folder = Path(study_file).resolve().parent
    Study.from_dict(base, base=folder)
    studies = [_site_study(base, r, i + 1, folder) for i, r in enumerate(rows)]
    seed = _require_seed(studies[0][1], opts.seed)
    args = [(name, st, samples, seed) for name, st in studies]
    with closing(ordered_map(_site_row, args, workers=opts.workers, executor=opts.executor,
                             scheduler=opts.scheduler)) as runs:
        result = list(with_progress(runs, total=len(args), unit="site", desc="Sites", show=opts.progress))
    table = pd.DataFrame(result)
    if out is not None:
        write_tables(Path(out), {"site_results": table})
    return table
