"""Every file the tool reads or writes, in one place: scene and study TOML, hydrograph and
catalogue CSVs, and writes that never leave a half-written file looking complete.

Each reader turns a defect of the file into one :class:`~flexbarrier.errors.SceneError` line
(file, column, row, rule, value); the physics never sees a file.
"""

from __future__ import annotations

import csv
import functools
import math
import os
import tempfile
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from .errors import HydrographError, SceneError
from .physics.hydrograph import Hydrograph

__all__ = ["write_text_atomic", "start_output", "finish_output", "MANIFEST", "read_toml", "read_hydrograph",
           "read_csv_rows", "read_catalogue", "load_catalogue", "Barrier"]


def write_text_atomic(path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file renamed into place."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


MANIFEST = "MANIFEST.json"


def start_output(folder) -> None:
    """Mark an output folder as being written: its manifest (if any, from an earlier run) goes
    first, so a folder without one is visibly incomplete until :func:`finish_output`."""
    Path(folder, MANIFEST).unlink(missing_ok=True)


def finish_output(folder, record: dict) -> Path:
    """Write ``MANIFEST.json`` last: ``record`` (what run produced the folder) and every file in
    it with its size and SHA-256. Its presence says the folder is complete."""
    import hashlib
    import json
    folder = Path(folder)
    files = {}
    for p in sorted(folder.rglob("*")):
        if p.is_file() and p.name != MANIFEST and not p.name.startswith("."):
            files[str(p.relative_to(folder))] = {"bytes": p.stat().st_size,
                                                 "sha256": hashlib.sha256(p.read_bytes()).hexdigest()}
    path = folder / MANIFEST
    write_text_atomic(path, json.dumps({**record, "files": files}, indent=2, default=str) + "\n")
    return path


def read_toml(path) -> dict:
    """Read a TOML file; a missing file or a syntax error is a :class:`SceneError`."""
    path = Path(path)
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise SceneError(str(path), "file not found") from None
    except IsADirectoryError:
        raise SceneError(str(path), "is a directory, not a TOML file") from None
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(str(path), f"invalid TOML: {exc}") from None
    except UnicodeDecodeError:
        raise SceneError(str(path), "is not a UTF-8 text file") from None


_COLUMNS = ("time_s", "velocity", "depth", "width", "discharge")

_NAME = __import__("re").compile(r"[A-Za-z_][A-Za-z0-9_ .()/^-]{0,39}")


def shown(cell: str) -> str:
    """A header cell as an error may quote it: its repr where it looks like a column name (a typo
    worth showing), else only its length -- an error never echoes a line of a file that is not a
    table (``hydrograph = "/etc/passwd"`` quoted a password-file line, issue 28)."""
    return repr(cell) if _NAME.fullmatch(cell) else f"<{len(cell)} characters, not a name>"


def read_hydrograph(path) -> Hydrograph:
    """Read a hydrograph CSV (header ``time_s, velocity, depth`` and ``width`` or ``discharge``).

    Every defect -- missing file, empty file, missing or unknown column, a value that is
    not a number, non-monotonic time, a negative depth -- raises :class:`HydrographError`
    with one line.
    """
    path = Path(path)
    text = _read_text(path, HydrographError)
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise HydrographError(str(path), "is empty (expected a header time_s, velocity, depth, "
                                         "width or discharge)")
    reader = csv.reader(lines)
    header = [h.strip() for h in next(reader)]
    for h in header:
        if h not in _COLUMNS:
            raise HydrographError(f"{path.name}: column {shown(h)}", "unknown column",
                                  hint="expected time_s, velocity, depth and width or discharge")
    for need in ("time_s", "velocity", "depth"):
        if need not in header:
            raise HydrographError(f"{path.name}", f"missing column {need!r}")
    if ("width" in header) == ("discharge" in header):
        raise HydrographError(f"{path.name}", "needs exactly one of the columns 'width' and 'discharge'")
    data = {h: [] for h in header}
    for lineno, row in enumerate(reader, start=2):
        if len(row) != len(header):
            raise HydrographError(f"{path.name}: row {lineno}", f"must have {len(header)} values", len(row))
        for h, cell in zip(header, row):
            try:
                value = float(cell)
            except ValueError:
                raise HydrographError(f"{path.name}: {h}, row {lineno}", "must be a number",
                                      cell.strip()) from None
            if not math.isfinite(value):
                raise HydrographError(f"{path.name}: {h}, row {lineno}", "must be finite", cell.strip())
            data[h].append(value)
    if not data["time_s"]:
        raise HydrographError(str(path), "has a header but no rows")
    return Hydrograph(time=data["time_s"], velocity=data["velocity"], depth=data["depth"],
                      width=data.get("width"), discharge=data.get("discharge"))


@dataclass(frozen=True)
class Barrier:
    """A catalogue product: its maximum energy level (MEL) ``energy_rating_kJ``, its height,
    its service energy level ``sel_kJ`` and the force it is designed to carry
    ``force_capacity_kN`` (posts, ropes and anchors: the manufacturer's, issue 16) where the
    catalogue declares them."""

    name: str
    energy_rating_kJ: float | None
    height_m: float | None
    source: str = ""
    sel_kJ: float | None = None
    force_capacity_kN: float | None = None


def _read_text(path: Path, error=SceneError) -> str:
    """A text file as UTF-8, a byte-order mark (as spreadsheets write) removed; one-line errors."""
    try:
        return path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise error(str(path), "file not found") from None
    except IsADirectoryError:
        raise error(str(path), "is a directory, not a CSV file") from None
    except UnicodeDecodeError as exc:
        raise error(str(path), f"is not UTF-8 text (byte {exc.start + 1})",
                    hint="save it as UTF-8 ('CSV UTF-8' in a spreadsheet)") from None


def read_csv_rows(path, empty: str) -> list[dict]:
    """The rows of a CSV with a header (blank and '#' lines skipped), each a dict of stripped
    cells; one-line errors for a missing or non-UTF-8 file, a repeated or blank column name and a
    row with more or fewer cells than the header."""
    path = Path(path)
    lines = [line for line in _read_text(path).splitlines() if line.strip() and not line.lstrip().startswith("#")]
    if not lines:
        raise SceneError(str(path), empty)
    reader = csv.reader(lines)
    header = [h.strip() for h in next(reader)]
    for k, h in enumerate(header):
        if not h:
            raise SceneError(f"{path.name}: column {k + 1}", "has no name")
        if h in header[:k]:
            raise SceneError(f"{path.name}: column {shown(h)}", "appears twice")
    rows = []
    for lineno, cells in enumerate(reader, start=2):
        if len(cells) != len(header):
            raise SceneError(f"{path.name}: row {lineno}", f"must have {len(header)} cells like the header",
                             len(cells))
        rows.append({h: c.strip() for h, c in zip(header, cells)})
    if not rows:
        raise SceneError(str(path), empty)
    return rows


def read_catalogue(path) -> list[Barrier]:
    """A barrier CSV with ``name, energy_rating_kJ`` (MEL) and optional ``height_m``, ``sel_kJ``
    (the service energy level, for ``select --rating sel``), ``force_capacity_kN`` (the force the
    product carries: ``select`` and ``simulate`` then give P(design force > it)) and ``source``."""
    path = Path(path)
    rows = read_csv_rows(path, "has no barriers (expected columns name, energy_rating_kJ, height_m)")
    for need in ("name", "energy_rating_kJ"):
        if need not in rows[0]:
            raise SceneError(f"{path.name}", f"missing column {need!r}")
    unknown = sorted(set(rows[0]) - set(CATALOGUE_COLUMNS))
    if unknown:
        raise SceneError(f"{path.name}: column {shown(unknown[0])}", "unknown column",
                         hint="known: " + ", ".join(CATALOGUE_COLUMNS))
    out, seen = [], {}
    for i, r in enumerate(rows, start=2):
        if not r["name"]:
            raise SceneError(f"{path.name}: name, row {i}", "must not be blank")
        b = Barrier(r["name"], _positive(r, "energy_rating_kJ", path, i), _positive(r, "height_m", path, i),
                    r.get("source", ""), _positive(r, "sel_kJ", path, i), _positive(r, "force_capacity_kN", path, i))
        if b.sel_kJ is not None and b.energy_rating_kJ is not None and b.sel_kJ > b.energy_rating_kJ:
            raise SceneError(f"{path.name}: sel_kJ, row {i}", "must not exceed energy_rating_kJ (the MEL)", b.sel_kJ)
        key = (b.name, b.height_m)
        if key in seen:
            raise SceneError(f"{path.name}: row {i}", f"repeats row {seen[key]} (same name and height)", b.name)
        seen[key] = i
        out.append(b)
    return out


#: Columns a catalogue CSV may have.
CATALOGUE_COLUMNS = ("name", "energy_rating_kJ", "height_m", "sel_kJ", "force_capacity_kN", "source")


def _positive(row, key, path, lineno):
    """A cell that must be a finite number > 0, or blank (None)."""
    v = row.get(key, "")
    if not v:
        return None
    try:
        x = float(v)
    except ValueError:
        raise SceneError(f"{path.name}: {key}, row {lineno}", "must be a number", v) from None
    if not (math.isfinite(x) and x > 0):
        raise SceneError(f"{path.name}: {key}, row {lineno}", "must be a finite number > 0", v)
    return x


@functools.lru_cache(maxsize=1)
def load_mechanism_map():
    """The DEM's mechanism map (issue 15): the classifier p(pile-up | phi, Fr, theta) fitted by
    ``studies/geo309_section4/mechanism_map.py``, shipped as ``flexbarrier/data/mechanism_map.json``
    (read once a process: every Study.model() of a job asks for it; the map is frozen)."""
    import json

    from .physics.diagnosis import MechanismMap
    ref = resources.files("flexbarrier") / "data" / "mechanism_map.json"
    return MechanismMap.from_dict(json.loads(ref.read_text(encoding="utf-8")))


def load_catalogue() -> list[Barrier]:
    """The shipped ETAG 027 energy classes (MEL)."""
    ref = resources.files("flexbarrier") / "data" / "etag027_classes.csv"
    with resources.as_file(ref) as p:
        return read_catalogue(p)
