"""Writers of result tables: CSV and Parquet, through temporary files renamed into place."""

from __future__ import annotations

import os
from pathlib import Path

from .errors import Notice


def write_tables(folder, tables: dict, parquet: bool = True) -> list[Path]:
    """Write each DataFrame as CSV (and Parquet where pyarrow is installed), each through a
    temporary file renamed into place, so nothing half-written looks complete."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    written, skipped = [], []
    for name, df in tables.items():
        for ext in ("csv", "parquet") if parquet else ("csv",):
            path = folder / f"{name}.{ext}"
            tmp = folder / f".{name}.{ext}.part"
            try:
                df.to_csv(tmp, index=False) if ext == "csv" else df.to_parquet(tmp, index=False)
            except ImportError:
                skipped.append(path.name)
                tmp.unlink(missing_ok=True)
                continue
            except BaseException:       # a full disk, a signal: no half-written file is left behind
                tmp.unlink(missing_ok=True)
                raise
            os.replace(tmp, path)
            written.append(path)
    if skipped:
        import warnings
        warnings.warn(Notice(f"Parquet not written ({', '.join(skipped)}): pyarrow is not installed; "
                             "the CSV tables are (pip install 'flexbarrier[parquet]' for Parquet)"), stacklevel=2)
    return written
