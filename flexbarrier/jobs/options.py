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


def _cores() -> int:
    import os
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:        # not on Linux
        return os.cpu_count() or 1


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

    def __post_init__(self):
        """Each setting checked where it enters (issue 28), in one line naming it."""
        from reliability.errors import finite_number
        from reliability.montecarlo import MAX_SAMPLES

        from ..errors import SceneError
        ok = finite_number(self.samples) is not None and 1 <= self.samples <= MAX_SAMPLES
        if self.samples is not None and not (ok and self.samples == int(self.samples)):
            raise SceneError("samples", f"must be a whole number within [1, {MAX_SAMPLES:.0e}]", self.samples)
        if self.seed is not None and not (isinstance(self.seed, int) and not isinstance(self.seed, bool)
                                          and 0 <= self.seed < 2**128):
            raise SceneError("seed", "must be a whole number >= 0 (below 2^128)", self.seed)
        if isinstance(self.workers, bool) or not isinstance(self.workers, int) or self.workers < 1:
            raise SceneError("workers", "must be >= 1", self.workers)
        if self.max_time is not None and not (finite_number(self.max_time) is not None and self.max_time >= 0):
            raise SceneError("max_time", "must be a finite number of seconds >= 0", self.max_time)
        if self.executor == "processes" and self.workers > _cores():
            raise SceneError("workers", f"must be <= {_cores()} for the process pool (the cores this process may "
                             "use; Dask's workers are the cluster's)", self.workers)
        if self.scheduler is not None and self.executor != "dask":
            raise SceneError("scheduler", "is Dask's: give executor 'dask' with it", self.scheduler)
        if self.resume and self.out is None:
            raise SceneError("resume", "needs out (the checkpoint lives in its folder)")
        if self.out is not None and str(self.out) == "":
            raise SceneError("out", "must name a folder", self.out)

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
