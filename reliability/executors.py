"""Where independent pieces of work run: in this process, in a pool of processes, or on Dask.

:func:`ordered_map` is the one place that knows the three executors; the Monte Carlo chunks,
the sensitivity scrambles and the sites of a batch all go through it. Results come back in the
order of the work items whatever order they finish in, so a caller that combines them in that
order gets the same numbers on every executor.
"""

from __future__ import annotations

import os
import signal
import sys
from collections import deque
from contextlib import contextmanager
from itertools import islice
from typing import Callable, Iterable, Iterator

__all__ = ["EXECUTORS", "ordered_map", "with_progress"]

EXECUTORS = ("local", "processes", "dask")


def ordered_map(fn: Callable, items: Iterable[tuple], *, workers: int = 1, executor: str = "local",
                scheduler=None) -> Iterator:
    """``fn(*item)`` for each item, yielded in item order.

    ``executor="local"`` (or ``"processes"`` with one worker) runs them here, one after the
    other, as they are asked for; ``"processes"`` submits them all to a pool of ``workers``;
    ``"dask"`` maps them on ``scheduler`` (a ``distributed.Client`` or an address). ``fn`` and
    the items must be picklable for the last two. At most ``2 x workers`` items are in flight at
    once (results wait only for those before them), so memory stays flat however many items
    there are. Closing the iterator early, an error or an interrupt cancels what has not
    started and ends the worker processes: none is left computing.
    """
    if executor not in EXECUTORS:
        raise ValueError(f"executor must be 'local', 'processes' or 'dask', {executor!r} was given")
    items = list(items)
    if executor == "local" or (executor == "processes" and workers <= 1):
        for item in items:
            yield fn(*item)
    elif executor == "processes":
        yield from _pool_map(fn, items, workers)
    else:
        if not items:
            return
        yield from _dask_ordered(fn, items, workers, scheduler)


#: multiprocessing's resource tracker (a process of its own, on the user's terminal) warns of the
#: semaphores of a cluster interrupted while it started, which it then cleans up itself
_TRACKER_WARNING = "ignore:resource_tracker:UserWarning"


@contextmanager
def held_signals():
    """SIGINT and SIGTERM held (recorded, not acted on) inside the block: a local cluster starting
    (an interrupt in the middle of spawning a worker left it printing an EOFError traceback on the
    user's terminal, issue 28), a checkpoint being written (numpy's zip writer, cut by the
    interrupt, raised a ValueError over it). Yields the list of the signals that came; the caller
    raises them again (``signal.raise_signal``) once that work is done. Outside the main thread,
    nothing is held."""
    import threading
    if threading.current_thread() is not threading.main_thread():
        yield []
        return
    got = []
    old = {s: signal.getsignal(s) for s in _STOP_SIGNALS}
    for s in _STOP_SIGNALS:
        signal.signal(s, lambda signum, frame: got.append(signum))
    try:
        yield got
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)


def _quiet_resource_tracker():
    """Pass the tracker a warnings filter for that one warning: it is started with the
    interpreter's ``-W`` options (``sys.warnoptions``), so the filter goes in there, once."""
    if _TRACKER_WARNING not in sys.warnoptions:
        sys.warnoptions.append(_TRACKER_WARNING)


def _dask_ordered(fn, items, workers, scheduler):
    """:func:`ordered_map` on Dask: the client (a cluster of our own where ``scheduler`` is None),
    the function scattered to the workers, then :func:`_dask_map`; the client closed at the end.

    A cluster of our own keeps Dask's log lines off the user's terminal (issue 28: on Ctrl-C, a
    cancelled task's CancelledError warnings from the workers, and tracebacks that distributed and
    tornado log in this process while a wait is cut short); a task's error still reaches the job
    as the future's exception. SIGINT and SIGTERM are held while distributed is imported, the
    cluster starts and takes the function (an interrupt in the middle of the import, of spawning a
    worker or of the scatter gave a TypeError from ``_ssl``, a worker's EOFError or the scheduler's
    KeyError traceback): they act once that is done, inside the block that closes the cluster."""
    import logging
    quiet = scheduler is None
    if quiet:
        _quiet_resource_tracker()
    with _quiet_logs(quiet):
        with held_signals() as held:
            from distributed import Client  # (its import takes a second)
            own = not isinstance(scheduler, Client)
            if not own:
                client = scheduler
            else:
                client = Client(silence_logs=logging.CRITICAL) if scheduler is None else Client(scheduler)
            # The function (for a Monte Carlo run: the model and the plan of all blocks) goes to the
            # workers once; each task names it. Sent with every task, it was unpickled and kept by the
            # scheduler once per task: the job process, which hosts a local cluster's scheduler, grew
            # by ~50 MiB from 10^7 to 10^8 samples (issue 12; traced with tracemalloc).
            shared = client.scatter(fn, broadcast=True, hash=False)
        try:
            for signum in held:
                signal.raise_signal(signum)
            yield from _dask_map(shared, items, workers, client)
        finally:
            shared.release()
            if own:
                client.close()


@contextmanager
def _quiet_logs(quiet):
    """Dask's and tornado's loggers in this process at CRITICAL inside the block (``quiet``), as
    they were after it."""
    import logging
    names = ("distributed", "tornado", "asyncio") if quiet else ()
    old = {n: logging.getLogger(n).level for n in names}
    for n in names:
        logging.getLogger(n).setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        for n, level in old.items():
            logging.getLogger(n).setLevel(level)


def _dask_map(shared, items, workers, client):
    """``shared(*item)`` on Dask (``shared`` the scattered function), a bounded window in flight
    (twice the cluster's threads, or ``workers`` if more), yielded in order; each result is let go
    on the cluster once it is here, so neither the workers nor the scheduler hold finished chunks
    (issue 12: submitting every chunk at once kept every result on the workers to the end, 320 MiB
    at 10^8 samples)."""
    window = 2 * max(int(workers), sum(client.nthreads().values()), 1)
    pending, it = deque(), iter(items)
    try:
        pending.extend(client.submit(_call, shared, *item, pure=False) for item in islice(it, window))
        while pending:
            future = pending.popleft()
            result = future.result()
            future.release()
            pending.extend(client.submit(_call, shared, *item, pure=False) for item in islice(it, 1))
            yield result
    finally:
        if pending:
            client.cancel(list(pending))


def _call(fn, *args):
    """``fn(*args)``: a Dask task whose function was scattered (:func:`_dask_map`)."""
    return fn(*args)


_STOP_SIGNALS = {signal.SIGINT, signal.SIGTERM}


def _ignore_interrupts():
    """In a worker: Ctrl-C is the parent's to handle (one line, not a traceback per process), and
    SIGTERM ends the worker outright, whatever handler the parent had when it forked. The worker
    was forked with both signals blocked (see :func:`_submit`): a SIGTERM sent before this ran
    was held, and is delivered, with its default action, on the unblock."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, _STOP_SIGNALS)


#: In a worker process of :func:`_pool_map`: the function of its map (set once, at its start).
_INSTALLED = None


def _end_with_parent(parent: int) -> None:
    """Ask Linux to end this worker when its parent dies (``PR_SET_PDEATHSIG``): a SIGKILL of the
    job left its pool's workers alive, sleeping, for ever (issue 28). Elsewhere a no-op."""
    if not sys.platform.startswith("linux"):
        return
    try:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL, 0, 0, 0)          # 1 = PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return
    if os.getppid() != parent:       # the parent died before the request was made
        os._exit(1)


def _start_worker(fn, parent=None):
    global _INSTALLED
    _ignore_interrupts()
    if parent is not None:
        _end_with_parent(parent)
    _INSTALLED = fn


def _call_installed(*args):
    return _INSTALLED(*args)


def _submit(pool, fn, item):
    """``pool.submit`` with Ctrl-C and SIGTERM held until it returns: an interrupt in the middle
    of it (a worker half-forked, not yet registered with the pool) would leave a worker that
    nothing ends."""
    old = signal.pthread_sigmask(signal.SIG_BLOCK, _STOP_SIGNALS)
    try:
        return pool.submit(fn, *item)
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _pool_map(fn, items, workers):
    """``fn(*item)`` on a pool, a bounded window in flight, yielded in order."""
    from concurrent.futures import ProcessPoolExecutor  # here: the CLI reads EXECUTORS without loading it
    # the function goes to each worker once, at its start; a task carries only its item (sent with
    # every task, a Monte Carlo run's plan of all blocks was pickled and unpickled per chunk: ~5 ms
    # a chunk at 10^8 samples, growing with the samples)
    pool = ProcessPoolExecutor(max_workers=workers, initializer=_start_worker, initargs=(fn, os.getpid()))
    pending, it, finished = deque(), iter(items), False
    try:
        pending.extend(_submit(pool, _call_installed, item) for item in islice(it, 2 * workers))
        while pending:
            result = pending.popleft().result()
            pending.extend(_submit(pool, _call_installed, item) for item in islice(it, 1))   # keep the window full
            yield result
        finished = True
    finally:
        if not finished:                        # an error, an interrupt or an early close
            for f in pending:
                f.cancel()
            for p in list(getattr(pool, "_processes", {}).values()):
                p.terminate()
            # Work still in the pipe to the (now ended) workers would block the queue's feeder
            # thread, and the interpreter's exit with it: let the queue drop it.
            queue = getattr(pool, "_call_queue", None)
            if queue is not None:
                queue.cancel_join_thread()
        pool.shutdown(wait=finished, cancel_futures=not finished)


def with_progress(iterable: Iterable, *, total: int, unit: str, desc: str, show: bool | None = None) -> Iterable:
    """``iterable`` behind a progress bar when ``show`` (default: when stderr is a terminal)."""
    if not (sys.stderr.isatty() if show is None else show):
        return iterable
    from tqdm.auto import tqdm
    return tqdm(iterable, total=total, unit=unit, desc=desc)
