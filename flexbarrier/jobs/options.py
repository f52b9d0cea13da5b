"""How a job runs, apart from what it computes: :class:`RunOptions` (issue 25).

The ten settings that used to be threaded one by one from the CLI through each job to the
engine (``select`` took 17 parameters) travel as one frozen object. A job takes it as
``options=``; the settings may also be given as keywords of the job (``simulate(study,
samples=10_000, seed=1)``), which is the same as ``options=RunOptions(samples=10_000,
seed=1)`` -- the keywords override the fields of an ``options`` given beside them. None of the
settings changes a number of the result except ``samples`` and ``seed`` (and ``max_time``,
which stops at a block boundary: the result is that of the samples used).
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from pathlib import Path

__all__ = ["RunOptions"]


@dataclass(frozen=True)
class RunOptions:
    """The run settings of a job.

    Attributes
    ----------
    samples : int, optional
        Model runs (Monte Carlo samples, Sobol base samples, samples per subset level); None:
        the study's ``[analysis]`` value.
    seed : int, optional
        The seed of every random draw; None: the study's ``analysis.seed`` (a job without either
        refuses to run: results depend on it).
    workers : int
        Processes (or Dask workers) to share the blocks over.
    executor : str
        ``"local"``, ``"processes"`` or ``"dask"``.
    scheduler : str, optional
        A Dask scheduler's address (``executor="dask"``).
    progress : bool, optional
        Show a progress bar; None: when stderr is a terminal.
    out : str or Path, optional
        The folder for tables, figures and the checkpoint.
    resume : bool
        Continue the checkpoint in ``out`` (with the numbers of an uninterrupted run).
    max_time : float, optional
        Seconds after which the run stops at the next block boundary.
    yes : bool
        Run a job projected to take over an hour without asking for ``max_time``.
    checkpoint : str
        The checkpoint's folder under ``out`` (``report`` gives each of its parts its own).
    keep_checkpoint : bool
        Leave a completed run's checkpoint for the caller to remove (``report`` resumes its
        finished parts from theirs).
    """

    samples: int | None = None
    seed: int | None = None
    workers: int = 1
    executor: str = "local"
    scheduler: str | None = None
    progress: bool | None = None
    out: str | Path | None = None
    resume: bool = False
    max_time: float | None = None
    yes: bool = False
    checkpoint: str = ".checkpoint"
    keep_checkpoint: bool = False

    @classmethod
    def of(cls, options: "RunOptions | None" = None, settings: dict | None = None) -> "RunOptions":
        """``options`` (default: all defaults) with the keyword ``settings`` of a job call over it;
        a keyword that is not a run setting fails as Python's own would (TypeError)."""
        base = cls() if options is None else options
        if not isinstance(base, cls):
            raise TypeError(f"options must be a RunOptions, not {type(options).__name__}")
        settings = settings or {}
        unknown = sorted(set(settings) - {f.name for f in fields(cls)})
        if unknown:
            raise TypeError(f"unexpected keyword argument(s) {', '.join(map(repr, unknown))}: "
                            f"the run settings are {', '.join(f.name for f in fields(cls))}")
        return replace(base, **settings) if settings else base

    def with_(self, **changes) -> "RunOptions":
        """A copy with ``changes``."""
        return replace(self, **changes)
