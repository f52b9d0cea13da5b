"""Checkpoints of long runs: a folder of finished units of work, keyed by the run's content.

A unit is stored as data -- a NumPy ``.npz`` of plain arrays, read with ``allow_pickle=False`` --
so that a checkpoint folder received from someone else cannot run code when resumed (issue 28;
the chunks were pickles). Each file carries the run's key, its own index and a SHA-256 of its
arrays; a file that fails to load or any of those checks is refused in one line naming it, and
never mixed into the run. ``manifest.txt`` holds the key: the fingerprint of everything the run
depends on (:func:`reliability.fingerprint.fingerprint`), so a folder of another run -- another
study, seed, correlation, input file or version of the code -- is refused as a whole.
"""

from __future__ import annotations

import hashlib
import os
import signal
import zipfile
from pathlib import Path

import numpy as np

from .errors import InputError
from .executors import held_signals

__all__ = ["CheckpointError", "_Checkpoints"]

#: Bumped when the layout of a unit changes: a folder of the old layout is another run's.
FORMAT = "flexbarrier-checkpoint-3"


class CheckpointError(InputError):
    """A checkpoint file that is damaged, truncated, foreign or not data: refused, never used."""


def _digest(arrays: dict) -> str:
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}:{a.dtype.str}{a.shape};".encode())
        h.update(a.tobytes())
    return h.hexdigest()


class _Checkpoints:
    """A results folder of finished units of work (``store=``), keyed by ``key``.

    ``encode(result) -> {name: array}`` and ``decode(arrays) -> result`` turn a unit into plain
    arrays and back; one ``.npz`` a unit (``name`` formatted with its index), written atomically.
    Without a folder it keeps nothing. Monte Carlo keeps its chunks here, the Sobol indices their
    scrambles.
    """

    def __init__(self, store, key: str, name: str, encode, decode):
        self.dir = Path(store) if store is not None else None
        self.key = hashlib.sha256(f"{FORMAT}:{key}".encode()).hexdigest()
        self.name, self._encode, self._decode = name, encode, decode
        if self.dir is None:
            return
        self.dir.mkdir(parents=True, exist_ok=True)
        manifest = self.dir / "manifest.txt"
        if manifest.exists() and manifest.read_text().strip() != self.key:
            raise ValueError(f"{self.dir}: holds a run with other settings; use another folder")
        manifest.write_text(self.key + "\n")

    def load(self, n) -> dict:
        """The units already finished, by index (each checked; one that fails is refused)."""
        done = {}
        for k in range(n if self.dir is not None else 0):
            f = self.dir / self.name.format(k)
            if f.exists():
                arrays = self._read(f, k)
                try:
                    done[k] = self._decode(arrays)
                except (KeyError, IndexError, ValueError, TypeError):    # well-formed, but not this layout
                    raise CheckpointError(str(f), "holds arrays of another layout: not a chunk of this run", None,
                                          hint="remove the checkpoint folder, or run without --resume") from None
        return done

    def _read(self, path: Path, k: int) -> dict:
        def refuse(why):
            return CheckpointError(str(path), f"{why}: not a chunk of this run", None,
                                   hint="remove the checkpoint folder, or run without --resume to start afresh")
        try:
            with path.open("rb") as fh, np.load(fh, allow_pickle=False) as z:
                arrays = {name: z[name] for name in z.files}
        except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as exc:
            raise refuse(f"cannot be read as data ({type(exc).__name__})") from None
        meta = {m: arrays.pop(m, None) for m in ("__key__", "__index__", "__digest__")}
        if any(v is None for v in meta.values()):
            raise refuse("has no key, index or digest")
        if str(meta["__key__"]) != self.key:
            raise refuse("belongs to another run (its key differs)")
        if int(meta["__index__"]) != k:
            raise refuse(f"holds unit {int(meta['__index__'])} under the name of unit {k}")
        if str(meta["__digest__"]) != _digest(arrays):
            raise refuse("is damaged (its digest does not match its arrays)")
        return arrays

    def keep(self, k, result):
        """Checkpoint a finished unit (only with a results folder; never held in memory)."""
        if self.dir is None:
            return
        arrays = {name: np.asarray(a) for name, a in self._encode(result).items()}
        tmp = self.dir / f".{self.name.format(k)}.{os.getpid()}.part"
        # Ctrl-C and SIGTERM wait for the few milliseconds of the write: numpy's zip writer, cut
        # by the KeyboardInterrupt, raised a ValueError over it (a traceback and exit 1, not 130)
        with held_signals() as held:
            try:
                with tmp.open("wb") as fh:
                    # compressed: sparse histograms of small integers take a ninth of their raw bytes
                    np.savez_compressed(fh, **arrays, __key__=np.array(self.key),
                                        __index__=np.array(k, dtype=np.int64), __digest__=np.array(_digest(arrays)))
                os.replace(tmp, self.dir / self.name.format(k))
            except BaseException:           # a full disk: no half-written chunk is left behind
                tmp.unlink(missing_ok=True)
                raise
        for signum in held:
            signal.raise_signal(signum)
