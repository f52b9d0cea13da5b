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

__all__ = ["write_text_atomic", "OutputFolder", "start_output", "finish_output", "MANIFEST", "COMPLETE", "read_toml",
           "read_hydrograph", "read_csv_rows", "read_catalogue", "load_catalogue", "Barrier"]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_text_atomic(path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file renamed into place, with the mode the
    umask gives (``mkstemp``'s 0600 is not what a user's folder expects, issue 28).

    A symbolic link is written through (its target replaced, the link kept); a path that is not
    a regular file -- ``/dev/stdout``, a pipe -- is written to directly, never replaced.
    """
    path = Path(path)
    if path.is_symlink():
        path = path.resolve()
    if path.exists() and not path.is_file():
        with open(path, "w", encoding="utf-8") as fh:
            fh.write(text)
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


MANIFEST = "MANIFEST.json"
#: The lock a run holds on its output folder while it writes there.
LOCK = ".lock"
#: Where a run sets the folder's previous manifest aside until it writes its own.
_PREVIOUS = ".MANIFEST.json.previous"


def _listing(folder: Path) -> dict:
    """Every visible file under ``folder`` (hidden files and folders -- checkpoints, the lock,
    temporary files -- are not outputs) with what tells a rewrite: size, mtime, inode."""
    out = {}
    for p in sorted(folder.rglob("*")):
        rel = p.relative_to(folder)
        if any(part.startswith(".") for part in rel.parts) or p.name == MANIFEST or not p.is_file():
            continue
        st = p.stat()
        out[str(rel)] = (st.st_size, st.st_mtime_ns, st.st_ino)
    return out


def _write_manifest(folder: Path, files, record: dict) -> Path:
    """``MANIFEST.json``: ``record`` and each of ``files`` (relative paths) with its size and SHA-256."""
    import hashlib
    import json
    listed = {rel: {"bytes": (folder / rel).stat().st_size,
                    "sha256": hashlib.sha256((folder / rel).read_bytes()).hexdigest()} for rel in files}
    path = folder / MANIFEST
    write_text_atomic(path, json.dumps({**record, "files": listed}, indent=2, default=str) + "\n")
    return path


class OutputFolder:
    """One run's hold on its ``--out`` folder (issue 28): one writer, one run, one manifest.

    :meth:`open` takes the lock (a second writer is refused in one line), refuses a folder that
    holds another command's complete output (``overwrite`` removes it first) and sets the
    folder's manifest aside; :meth:`refused` puts it back when the run wrote nothing (a refused
    run leaves a complete folder as it was); :meth:`finish` writes ``MANIFEST.json`` listing
    exactly the files this run wrote. (That an output file is never one of the run's inputs is
    checked by the command line for the files it names, ``--sheet`` and ``--csv``.)
    """

    def __init__(self, folder, command: str, overwrite: bool = False):
        self.folder, self.command, self.overwrite = Path(folder), command, overwrite
        self.before: dict = {}
        self._locked = False
        self._created: list = []

    def open(self) -> "OutputFolder":
        f = self.folder
        if f.exists() and not f.is_dir():
            raise SceneError("--out", "must be a folder, not a file", str(f))
        self._created = [p for p in (f, *f.parents) if not p.exists()][::-1]    # removed again if refused
        f.mkdir(parents=True, exist_ok=True)
        self._lock()
        try:
            self._check_previous()
        except BaseException:
            self.close()
            raise
        self.before = _listing(f)
        if (f / MANIFEST).exists():
            os.replace(f / MANIFEST, f / _PREVIOUS)
        return self

    def _lock(self):
        lock = self.folder / LOCK
        for _ in range(2):
            try:
                fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                try:
                    pid = int(lock.read_text().strip() or 0)
                    os.kill(pid, 0)          # alive: another run writes here
                except (ValueError, ProcessLookupError, FileNotFoundError):
                    lock.unlink(missing_ok=True)    # a run that died (SIGKILL) left it: take it over
                    continue
                except PermissionError:
                    pass
                raise SceneError("--out", f"is being written by another run (process {pid}): wait for it, or "
                                 "give another folder", str(self.folder)) from None
            with os.fdopen(fd, "w") as fh:
                fh.write(str(os.getpid()))
            self._locked = True
            return

    def _check_previous(self):
        import json
        m = self.folder / MANIFEST
        if not m.exists():
            return
        try:
            previous = json.loads(m.read_text()).get("command", [])
        except (ValueError, OSError):
            previous = []
        other = previous[1] if len(previous) > 1 else None
        if other is not None and other != self.command:
            if not self.overwrite:
                raise SceneError("--out", f"holds the output of another job ({other}): give another folder, or "
                                 "--overwrite to replace it", str(self.folder))
            import shutil
            for rel in json.loads(m.read_text()).get("files", {}):
                (self.folder / rel).unlink(missing_ok=True)
            for d in self.folder.glob(".checkpoint*"):
                shutil.rmtree(d, ignore_errors=True)
            m.unlink()

    def written(self) -> list[str]:
        """The files this run wrote (new or rewritten since :meth:`open`)."""
        now = _listing(self.folder)
        return [k for k, v in now.items() if self.before.get(k) != v]

    def refused(self):
        """The run stopped before its end: a folder it wrote nothing to keeps its manifest."""
        prev = self.folder / _PREVIOUS
        untouched = not self.written()
        if prev.exists() and untouched:
            os.replace(prev, self.folder / MANIFEST)
        self.close()
        for p in reversed(self._created if untouched else []):   # folders this run made, left empty
            try:
                p.rmdir()
            except OSError:
                break

    def finish(self, record: dict) -> Path:
        """Write ``MANIFEST.json`` last: ``record`` and every file this run wrote, with its size
        and SHA-256; then drop a completed run's checkpoint (kept until now, so that a failure in
        the final writes loses no samples)."""
        import shutil
        path = _write_manifest(self.folder, self.written(), record)
        (self.folder / _PREVIOUS).unlink(missing_ok=True)
        for d in self.folder.glob(".checkpoint*"):
            if (d / COMPLETE).exists():
                shutil.rmtree(d, ignore_errors=True)
        self.close()
        return path

    def close(self):
        if self._locked:
            (self.folder / LOCK).unlink(missing_ok=True)
            self._locked = False


#: The marker a completed run leaves in its checkpoint folder: removed with it once the outputs
#: and the manifest are written (:meth:`OutputFolder.finish`).
COMPLETE = "complete"


def _deprecated(name: str) -> None:
    import warnings
    warnings.warn(f"flexbarrier.io.{name} is deprecated: use flexbarrier.io.OutputFolder (a lock, and a "
                  "manifest of the run's own files)", DeprecationWarning, stacklevel=3)


def start_output(folder) -> None:
    """Deprecated (issue 28): :class:`OutputFolder`. Marks a folder as being written (its manifest
    goes first)."""
    _deprecated("start_output")
    Path(folder, MANIFEST).unlink(missing_ok=True)


def finish_output(folder, record: dict) -> Path:
    """Deprecated (issue 28): :meth:`OutputFolder.finish`, which lists only the run's own files.
    Writes ``MANIFEST.json`` of every visible file in ``folder``."""
    _deprecated("finish_output")
    return _write_manifest(Path(folder), list(_listing(Path(folder))), record)


#: Tables and arrays nested deeper than this are not a study (tomllib recursed into a 3,000-line
#: RecursionError at depth ~1,000, issue 28).
MAX_TOML_DEPTH = 16


def _checked(value, where: str, path: Path, depth: int = 0):
    """The TOML value, with every number one a float holds: an integer beyond TOML's 64-bit range
    (tomllib reads 10**400) is refused where it enters, in one line, not as an OverflowError in
    whichever check first meets it."""
    if depth > MAX_TOML_DEPTH:
        raise SceneError(f"{path}: {where or 'the file'}", f"is nested more than {MAX_TOML_DEPTH} levels deep")
    if isinstance(value, bool):
        return value
    if isinstance(value, int) and not -2**63 <= value < 2**63:
        digits = str(abs(value))
        raise SceneError(f"{path}: {where}", "must be a number within TOML's 64-bit integer range",
                         f"{'-' if value < 0 else ''}{digits[:6]}...({len(digits)} digits)")
    if isinstance(value, dict):
        for k, v in value.items():
            _checked(v, f"{where}.{k}" if where else str(k), path, depth + 1)
    elif isinstance(value, list):
        for i, v in enumerate(value):
            _checked(v, f"{where}[{i}]", path, depth + 1)
    return value


def read_toml(path) -> dict:
    """Read a TOML file; a missing file, a syntax error, an integer beyond 64 bits or a nesting
    deeper than :data:`MAX_TOML_DEPTH` is a :class:`SceneError`."""
    path = Path(path)
    try:
        with path.open("rb") as fh:
            return _checked(tomllib.load(fh), "", path)
    except RecursionError:
        raise SceneError(str(path), f"is nested more than {MAX_TOML_DEPTH} levels deep") from None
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
    #: the catalogue's cost columns (``risk``, issue 27) as (column, value) pairs
    costs: tuple = ()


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
        costs = tuple((k, x) for k in COST_COLUMNS if (x := _nonnegative(r, k, path, i)) is not None)
        if dict(costs).get("life_years") == 0:
            raise SceneError(f"{path.name}: life_years, row {i}", "must be > 0 years", 0)
        b = Barrier(r["name"], _positive(r, "energy_rating_kJ", path, i), _positive(r, "height_m", path, i),
                    r.get("source", ""), _positive(r, "sel_kJ", path, i), _positive(r, "force_capacity_kN", path, i),
                    costs)
        if b.sel_kJ is not None and b.energy_rating_kJ is not None and b.sel_kJ > b.energy_rating_kJ:
            raise SceneError(f"{path.name}: sel_kJ, row {i}", "must not exceed energy_rating_kJ (the MEL)", b.sel_kJ)
        key = (b.name, b.height_m)
        if key in seen:
            raise SceneError(f"{path.name}: row {i}", f"repeats row {seen[key]} (same name and height)", b.name)
        seen[key] = i
        out.append(b)
    return out


#: The catalogue's optional cost columns (``risk``: currency units of the user's choice, issue 27).
COST_COLUMNS = ("cost_construction", "cost_maintenance_per_year", "cost_clearing_per_m3", "cost_clearing_fixed",
                "cost_repair", "cost_replacement", "life_years")
#: Columns a catalogue CSV may have.
CATALOGUE_COLUMNS = ("name", "energy_rating_kJ", "height_m", "sel_kJ", "force_capacity_kN", "source", *COST_COLUMNS)


def number_cell(row, key, path, lineno, *, zero_ok=False, required=False):
    """A CSV cell that must be a finite number > 0 (>= 0 with ``zero_ok``); blank is None unless
    ``required``. One line naming the file, the column and the row otherwise."""
    v = row.get(key, "")
    if not v and not required:
        return None
    try:
        x = float(v)
    except ValueError:
        raise SceneError(f"{Path(path).name}: {key}, row {lineno}", "must be a number", v) from None
    if not (math.isfinite(x) and (x >= 0 if zero_ok else x > 0)):
        raise SceneError(f"{Path(path).name}: {key}, row {lineno}",
                         f"must be a finite number {'>=' if zero_ok else '>'} 0", v)
    return x


def _nonnegative(row, key, path, lineno):
    """A cell that must be a finite number >= 0, or blank (None)."""
    return number_cell(row, key, path, lineno, zero_ok=True)


def _positive(row, key, path, lineno):
    """A cell that must be a finite number > 0, or blank (None)."""
    return number_cell(row, key, path, lineno)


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
