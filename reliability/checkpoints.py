"""Checkpoints of long runs: a folder of finished units of work, keyed by the run's settings."""

from __future__ import annotations

import os
import pickle
from pathlib import Path


class _Checkpoints:
    """A results folder of finished units of work (``store=``): ``manifest.txt`` holds the run's
    key (a folder of another run is refused), one file a unit (``name`` formatted with its index),
    written atomically by ``dump(result, fh)`` and read by ``load(fh)``. Without a folder it keeps
    nothing. Monte Carlo keeps its chunks here, the Sobol indices their scrambles."""

    def __init__(self, store, key, name="chunk-{:06d}.pkl", dump=pickle.dump, load=pickle.load):
        self.dir = Path(store) if store is not None else None
        self.name, self._dump, self._load = name, dump, load
        if self.dir is None:
            return
        self.dir.mkdir(parents=True, exist_ok=True)
        manifest = self.dir / "manifest.txt"
        if manifest.exists() and manifest.read_text() != key:
            raise ValueError(f"{self.dir}: holds a run with other settings; use another folder")
        manifest.write_text(key)

    def load(self, n) -> dict:
        """The units already finished, by index."""
        done = {}
        for k in range(n if self.dir is not None else 0):
            f = self.dir / self.name.format(k)
            if f.exists():
                with f.open("rb") as fh:
                    done[k] = self._load(fh)
        return done

    def keep(self, k, result):
        """Checkpoint a finished chunk (only with a results folder; never held in memory)."""
        if self.dir is not None:
            tmp = self.dir / f".{self.name.format(k)}.part"
            with tmp.open("wb") as fh:
                self._dump(result, fh)
            os.replace(tmp, self.dir / self.name.format(k))
