"""The run of the engine on a study's model: the Monte Carlo run with its checkpoint and time
budget, what a stopped run says of itself, the cost notice, the seed a job needs and the
provenance block of every document."""

from __future__ import annotations

import math
import platform
import time
import warnings
from pathlib import Path

from reliability import ModelError, monte_carlo

from .. import __version__
from ..documents import quantity
from ..errors import CostNotice, SceneError
from .options import RunOptions


def _provenance(t0, executor, workers, extra=None):
    import numpy
    import scipy
    d = {"wall_time_s": time.perf_counter() - t0, "flexbarrier": __version__, "numpy": numpy.__version__,
         "scipy": scipy.__version__, "python": platform.python_version(), "executor": executor,
         "workers": workers, "host": platform.node()}
    d.update(extra or {})
    return d


#: A run projected beyond this [s] needs --max-time or --yes (issue 14, item 15).
CONFIRM_ABOVE_S = 3600.0


def _announce_cost(job, runs, seconds_per_run, workers, model, threshold_s=120.0, upper=True, confirm=False):
    """Warn (CostNotice) when ``runs`` model runs are projected to take over ``threshold_s``.

    Monte Carlo jobs time their first block (``upper=False``: the cost per run at the block
    size the run uses). ``sensitivity`` has only its 256-sample probe; the marching and dynamic
    models pay a fixed cost per call (a Python step per time step), so a larger call costs less
    per run and that projection is an upper estimate; the closed forms are not announced from
    it (their probe is all fixed cost, and they run at well under a microsecond a sample).
    """
    if upper and model.level.name == "closed-form" and not model.surrogates:
        return
    projected = runs * seconds_per_run / max(1, workers)
    if projected <= threshold_s:
        return
    span = (f"{projected / 3600:.1f} h" if projected >= 3600 else
            f"{projected / 60:.0f} min" if projected >= 60 else f"{projected:.0f} s")
    hint = "--samples, --workers"
    if model.level.name == "dynamic" and not model.surrogates:
        hint += ' or [analysis] surrogate = "pce"'
    up = "up to " if upper else ""
    if confirm and projected > CONFIRM_ABOVE_S:
        raise SceneError("yes", f"{job}: {runs:,} runs of the {model.level.name} model are projected to take "
                         f"{up}about {span} on {max(1, workers)} worker(s)",
                         hint=f"give --max-time S to cap it, --yes to run it whole, or cut it with {hint}")
    warnings.warn(CostNotice(f"{job}: {runs:,} runs of the {model.level.name} model at {up}"
                             f"{quantity(seconds_per_run * 1e3)} ms each on {max(1, workers)} worker(s): {up}about "
                             f"{span}; {hint} cut it"), stacklevel=3)


class _Only:
    # (repr is the checkpoint's key: it names the model and the outputs, never a memory address)
    """A model that returns only the outputs a job reads (issue 12: the engine keeps moments, a
    histogram and counts of every output it is given; the others are not worth their bookkeeping)."""

    def __init__(self, model, names):
        self.model, self.names = model, tuple(names)
        self.level = model.level

    def __call__(self, x):
        y = self.model(x)
        return {k: y[k] for k in self.names if k in y}

    def __repr__(self):
        return f"_Only({self.model!r}, {self.names!r})"


def check_long_run(resume, out, max_time):
    """--resume needs --out (the checkpoint lives there); --max-time is a finite time >= 0."""
    if resume and out is None:
        raise SceneError("resume", "needs --out DIR: the checkpoint lives in DIR/.checkpoint/")
    if max_time is not None and not (math.isfinite(max_time) and max_time >= 0):
        raise SceneError("max_time", "must be a finite number of seconds >= 0", max_time)


def run_key(study) -> str:
    """What a checkpoint of ``study`` depends on that the engine cannot see (issue 28): every value
    of the study -- its scene with the hydrograph's and barrier curve's rows, the uncertain tables,
    the correlations, [analysis] -- and the code of flexbarrier. The engine adds the model (the
    catalogue's candidates in it), the plan, levels, joint and its own code."""
    from reliability.fingerprint import fingerprint, source_digest
    return fingerprint((study, source_digest("flexbarrier")))


def finished(store: Path, opts: RunOptions) -> None:
    """A completed run's checkpoint is marked complete, and kept until the job's outputs are
    written (:func:`release`) -- or, ``keep_checkpoint`` as the command line asks, until their
    manifest is: a kill or a full disk during those writes then loses no samples (issue 28)."""
    from ..io import COMPLETE
    (Path(store) / COMPLETE).touch()


def release(opts: RunOptions) -> None:
    """A job's last step: its completed checkpoint removed (nothing is left to resume) unless the
    caller keeps it (``keep_checkpoint``: the command line until the manifest, ``report`` until
    the page)."""
    import shutil

    from ..io import COMPLETE
    if opts.out is None or opts.keep_checkpoint:
        return
    store = Path(opts.out) / opts.checkpoint
    if (store / COMPLETE).exists():
        shutil.rmtree(store, ignore_errors=True)


#: Samples a block at the dynamic level where [analysis] gives no block (issue 29): a block is the
#: unit of --max-time, --resume and the progress bar, and at ~0.4 ms a sample 2^16 was one block of
#: 26 s (the whole of a 60,000-sample job). Set by the level, never by a timing: the blocks' seeds
#: define the random stream, so the same seed gives the same numbers on every machine.
DYNAMIC_BLOCK = 2**10


def block_size(study, model) -> int:
    """The Monte Carlo block of a study's run: [analysis] block where the study gives it, else the
    level's (2^16 at the closed forms and the march, :data:`DYNAMIC_BLOCK` at the dynamic level)."""
    if "block" in study.analysis or model.level.name != "dynamic":
        return study.settings.block
    return DYNAMIC_BLOCK


def _run(study, model, levels, opts: RunOptions, keep=None):
    """Monte Carlo of the study's model; ``keep``: the outputs the job reads (default: those with
    levels), the only ones the engine accumulates.

    With ``out`` every finished chunk is kept in ``out/<checkpoint>/`` (issue 14, item 15) and
    removed when the run completes; ``resume`` continues from it with the numbers of an
    uninterrupted run (without ``resume`` a stale checkpoint is cleared first). ``max_time``
    [s] stops at the first block boundary past it; the result records the samples used and
    equals a run of that many samples. ``keep_checkpoint`` leaves a completed run's checkpoint for
    the caller to remove (``report`` resumes its finished parts from theirs)."""
    import shutil
    samples = int(opts.samples or study.settings.samples)
    seed, workers, executor, out, resume, max_time = (opts.seed, opts.workers, opts.executor, opts.out, opts.resume,
                                                      opts.max_time)
    store = None
    check_long_run(resume, out, max_time)
    if max_time is not None and study.settings.sampler not in ("mc", "lhs"):
        raise SceneError("max_time", "needs [analysis] sampler 'mc' or 'lhs' (a QMC estimate needs whole "
                         "scrambles)", study.settings.sampler)
    if out is not None:
        store = Path(out) / opts.checkpoint
        if not resume and store.exists():
            shutil.rmtree(store)
    run_model = _Only(model, list(levels) + [k for k in (keep or ()) if k not in levels])
    sampler = study.settings.sampler
    block = block_size(study, model)
    parallel = workers if executor != "local" else 1

    def announce(seconds, blocks):   # block 0, timed at the run's own block size
        # block 0 is done; the other blocks are shared out, so no more workers help than blocks remain
        busy = max(1, min(parallel, blocks - 1))
        _announce_cost("Monte Carlo", samples, seconds * blocks / samples, busy, model, upper=False,
                       confirm=not opts.yes and max_time is None)

    try:
        # A NaN output is a sample outside the model's domain (at the closed forms), or still under
        # way at model.duration (above them, fidelity.py): counted and reported, never averaged in
        # (issue 14, item 5). An infinite one is a model error.
        res = monte_carlo(run_model, study.joint, samples, seed=seed, sampler=sampler, levels=levels,
                          block=block, workers=workers, executor=executor, scheduler=opts.scheduler,
                          progress=opts.progress, on_first_block=announce, undefined="count", store=store,
                          max_seconds=max_time, key=run_key(study) if store is not None else "")
    except ModelError as exc:
        raise SceneError("model", f"gives a non-finite output: {exc}") from None
    except ValueError as exc:
        if store is not None and "holds a run with other settings" in str(exc):
            raise SceneError("resume", f"{store} holds a run with other settings (study, seed, --samples "
                             "or levels changed): run without --resume to start afresh") from None
        raise
    if store is not None and (res.stopped is None or res.stopped["reason"] == "budget of calls spent"):
        finished(store, opts)
    return res


def stopped_record(res) -> dict | None:
    """What a run stopped by its time budget says of itself (None for a run that completed)."""
    if res.stopped is None or res.stopped["reason"] == "budget of calls spent":
        return None
    return {"reason": res.stopped["reason"], "samples": res.samples,
            "message": f"stopped by --max-time after {res.samples:,} samples: the result is that of "
                       f"--samples {res.samples}; --resume (with the same --out) continues it"}


def _require_seed(study, seed):
    seed = study.seed if seed is None else seed
    if seed is None:
        raise SceneError("analysis.seed", "is required (or give --seed): results depend on it")
    return int(seed)
