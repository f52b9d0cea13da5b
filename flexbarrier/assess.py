"""Deterministic assessment of a scene: one row per requested mechanism, and the governing one."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from .fidelity import Level, evaluate_level
from .physics._common import limit_names
from .physics.mechanisms import MECHANISMS
from .physics.runup import energy_height
from .scene import Scene

__all__ = ["assess", "assessment_record"]

COLUMNS = ["mechanism", "title", "equations", "energy_kJ", "duration_s", "runup_height_m",
           "limited_by", "governing"]
DYNAMIC_COLUMNS = ["peak_force_kN", "max_deflection_m", "capacity_exceeded"]


def _none_if_nan(x):
    x = float(x)
    return None if math.isnan(x) else x


def assess(scene: Scene) -> pd.DataFrame:
    """Evaluate the mechanisms the scene asks for.

    Returns
    -------
    pandas.DataFrame
        One row per mechanism, in the scene's order, with ``energy_kJ``,
        ``duration_s`` (None for the lumped mass), ``runup_height_m`` (the deposit
        height of eq. 6.18 at the duration used; None where not applicable),
        ``limited_by`` (None, "volume", "lumped-mass" or "barrier-height") and a
        boolean ``governing`` (largest energy; the first on a tie). At the dynamic level
        the pile-up rows also carry ``peak_force_kN``, ``max_deflection_m`` and
        ``capacity_exceeded``, and E_B is the work the barrier absorbs (Section 7).
        ``attrs`` holds ``energy_height_m`` (U0^2/2g), ``held``, ``fidelity`` (the level of
        the ladder used, and why) and the scene echo.

    Examples
    --------
    >>> from flexbarrier import Scene, assess
    >>> s = Scene(volume=300, density=1800, velocity=9, depth=0.5, discharge=13.5,
    ...           basal_friction_angle=11, deposit_angle=11, path_angle=0)
    >>> df = assess(s)
    >>> df.loc[df.governing, "mechanism"].item(), round(df.loc[df.governing, "energy_kJ"].item())
    ('pile-up-lo2000', 2322)
    """
    level = Level.of(scene)
    results, extras = evaluate_level(scene.inputs(), scene.mechanisms, level)
    rows = []
    for mech_id, r in results.items():
        dyn = {k: float(np.asarray(v).reshape(-1)[0]) for k, v in extras.get(mech_id, {}).items()}
        if "capacity_exceeded" in dyn:   # NaN (not finished) is neither yes nor no
            v = dyn["capacity_exceeded"]
            dyn["capacity_exceeded"] = None if math.isnan(v) else bool(v)
        rows.append({**dyn,
            "mechanism": mech_id,
            "title": MECHANISMS[mech_id].title,
            "equations": MECHANISMS[mech_id].equations,
            "energy_kJ": float(np.asarray(r.energy).reshape(-1)[0]) / 1e3,
            "duration_s": _none_if_nan(np.asarray(r.duration).reshape(-1)[0]),
            "runup_height_m": None if r.runup_height is None else float(np.asarray(r.runup_height).reshape(-1)[0]),
            "limited_by": limit_names(np.asarray(r.limit).reshape(-1)[0]),
        })
    cols = COLUMNS[:-1] + (DYNAMIC_COLUMNS if extras else [])
    df = pd.DataFrame(rows, columns=cols)
    df["governing"] = False
    energies = df["energy_kJ"].to_numpy(dtype=float)
    unfinished = [m for m, e in zip(df["mechanism"], energies) if math.isnan(e)]
    if not unfinished:   # a NaN is not smaller than anything: no governing mechanism without all
        df.loc[int(np.argmax(energies)), "governing"] = True
    df.attrs["unfinished"] = unfinished
    df.attrs["energy_height_m"] = float(energy_height(scene.velocity))
    df.attrs["held"] = scene.held
    df.attrs["fidelity"] = {**level.describe(), "reason": scene.fidelity_reason}
    df.attrs["scene"] = scene.echo()
    return df


def _record(row) -> dict:
    def clean(v):
        if v is None or (isinstance(v, float) and math.isnan(v)):
            return None
        return v.item() if hasattr(v, "item") else v
    keys = ["mechanism", "title", "equations", "energy_kJ", "duration_s", "runup_height_m", "limited_by"]
    keys += [k for k in DYNAMIC_COLUMNS if k in row.index and not _missing(row[k])]
    return {k: clean(row[k]) for k in keys}


def _missing(v):
    return v is None or (isinstance(v, float) and math.isnan(v))


def assessment_record(df: pd.DataFrame) -> dict:
    """The JSON form of :func:`assess`: mechanisms, governing record, energy height, scene."""
    mechanisms = [_record(row) for _, row in df.iterrows()]
    gov = np.flatnonzero(df["governing"].to_numpy())
    out = {
        "mechanisms": mechanisms,
        "governing": mechanisms[int(gov[0])] if gov.size else None,
        "energy_height_m": df.attrs["energy_height_m"],
        "held": df.attrs["held"],
        "fidelity": df.attrs["fidelity"],
        "scene": df.attrs["scene"],
    }
    if df.attrs.get("unfinished"):
        out["unfinished"] = list(df.attrs["unfinished"])
        out["message"] = (f"{', '.join(df.attrs['unfinished'])} did not finish within model.duration = "
                          f"{df.attrs['scene']['duration']:g} s: no governing mechanism (raise model.duration)")
    return out
