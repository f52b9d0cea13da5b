"""Shared constants and array helpers for the physics modules.

Nothing here holds state: the constants are the report's (g = 9.81 m/s^2, as used
throughout Appendix A and Tables B1/B2), and the helpers only shape arrays.
"""

from __future__ import annotations

from contextlib import contextmanager
from importlib import import_module
from typing import NamedTuple

import numpy as np

from reliability.results import Result, jsonable

#: Gravitational acceleration used by GEO Report No. 309 (Tables B1, B2) [m/s^2].
G = 9.81

#: The dynamic kernel's state (physics._kernel; here, without numba, for the code that reads it):
#: deflection, velocity, retained volume, largest deflection so far, then the work of
#: the barrier, damping, friction, gravity, the merge budget (the arriving kinetic energy the
#: impact did not pass on), the kinetic energy in, the static load; the volume that has arrived,
#: the volume overtopped and the kinetic energy it took away (issue 26); the potential energy the
#: deposit spilled over the barrier as the net sprang back; the energy created, instant by instant
#: (where lifting the joining debris into the deposit costs more than the impact left of its
#: kinetic energy: a heat already dissipated cannot pay for a later lift)
N_STATE = 16
ARRIVED, OVERTOPPED, OVERTOPPED_KE, SPILLED_PE, CREATED = 11, 12, 13, 14, 15

#: Codes of the limit that bound a result, as stored in ``MechanismResult.limit``.
#: Index 0 means no limit bound. The strings are the ``limited_by`` vocabulary of
#: docs/inputs.md.
LIMITS: tuple[str | None, ...] = (None, "volume", "lumped-mass", "barrier-height")
NO_LIMIT, VOLUME, LUMPED_MASS, BARRIER_HEIGHT = 0, 1, 2, 3


class _MechanismFields(NamedTuple):
    energy: np.ndarray
    duration: np.ndarray
    runup_height: np.ndarray | None
    limit: np.ndarray


class MechanismResult(_MechanismFields, Result):
    """Outcome of one deposition mechanism, element-wise over the samples.

    A NamedTuple (``energy, duration, height, limit = pile_up(...)`` unpacks it) and a member of
    the result family (:class:`reliability.results.Result`): ``status`` is "complete" where the
    energy is a number and "undefined" where it is NaN (an input outside the model's domain),
    ``message`` counts both and the limits that bound the result, ``to_dict()`` / ``to_frame()``.

    Attributes
    ----------
    energy : float or ndarray
        Impact energy to be absorbed by the barrier, E_B [J].
    duration : float or ndarray
        Impact duration actually used (after every limit) [s]. NaN for the
        lumped-mass model, which has none.
    runup_height : float or ndarray or None
        Height of the run-up deposit, eq. 6.18, at the duration actually used [m];
        ``None`` for mechanisms that have no run-up deposit.
    limit : int or ndarray of int8
        Which limit bound the result: an index into :data:`LIMITS`.
    """

    __slots__ = ()

    @property
    def status(self):
        """"complete" or "undefined" (NaN energy), per sample (a str for a scalar result)."""
        energy = np.asarray(self.energy)
        status = np.where(np.isnan(energy), "undefined", "complete")
        return str(status) if status.ndim == 0 else status

    @property
    def message(self) -> str:
        energy = np.asarray(self.energy)
        n, nan = energy.size, int(np.count_nonzero(np.isnan(energy)))
        codes = np.asarray(self.limit).reshape(-1)
        bound = ", ".join(f"{LIMITS[c]} {k:,}" for c, k in enumerate(np.bincount(codes, minlength=len(LIMITS)))
                          if c and k)
        line = f"{n:,} sample{'s' if n != 1 else ''}"
        if nan:
            line += f", {nan:,} undefined (NaN energy: outside the model's domain)"
        return line + (f"; limited by {bound}" if bound else "; no limit bound")

    def to_dict(self) -> dict:
        out = super().to_dict()
        out["limited_by"] = jsonable(limit_names(self.limit))
        return out


#: numpydoc entries of the approaching flow, shared by the physics functions (one text each, in
#: the style of scipy.stats' shared docstrings): ``%(volume density velocity discharge)s`` in a
#: docstring becomes those four parameters' entries, in that order (filled in by :func:`fill_doc`).
_FLOW_ENTRIES = {
    "volume": "Total active volume V [m^3], > 0.",
    "density": "Bulk density rho [kg/m^3].",
    "velocity": "Approach velocity U0 [m/s], >= 0.",
    "depth": "Approach flow depth h0 [m], > 0.",
    "discharge": "Discharge Q0 [m^3/s], > 0 (Q0 = U0 h0 w).",
    "width": "Flow width w [m], > 0.",
}


class _Entries(dict):
    """``%(a b c)s`` -> the entries of parameters a, b and c, one after the other."""

    def __missing__(self, key):
        return "\n    ".join(f"{n} : array_like\n        {_FLOW_ENTRIES[n]}" for n in key.split())


def fill_doc(function):
    """Fill the shared parameter entries (``%(volume density)s``) into ``function``'s docstring."""
    if function.__doc__:          # None under python -OO
        function.__doc__ = function.__doc__ % _Entries()
    return function


def limit_names(limit) -> np.ndarray | str | None:
    """Translate limit codes into the ``limited_by`` strings of :data:`LIMITS`."""
    codes = np.asarray(limit)
    if codes.ndim == 0:
        return LIMITS[int(codes)]
    return np.array(LIMITS, dtype=object)[codes]


def tan_deg(angle):
    """tan of an angle in degrees, exact at 0."""
    return np.tan(np.deg2rad(angle))


def scalar_or_array(x):
    """A 0-d result becomes a Python float (or int, for limit codes); arrays pass through."""
    x = np.asarray(x)
    return x.item() if x.ndim == 0 else x


def floats(*arrays):
    """Each argument as a float ndarray (no copy for float arrays; no broadcasting)."""
    return tuple(np.asarray(a, dtype=float) for a in arrays)


class Flow(NamedTuple):
    """What every mechanism needs of the approaching flow, computed once per evaluation."""

    volume_time: np.ndarray   # V/Q0, the time for the whole volume to arrive [s] (eq. 6.12)
    lumped: np.ndarray        # rho V U0^2 / 2, the lumped-mass bound [J] (eq. 2.1)
    still: np.ndarray | None  # mask of U0 == 0 (no impact), None where U0 > 0 everywhere
    shape: tuple              # broadcast shape of the flow inputs


def outside_flow_domain(volume, density, velocity, discharge=0.0):
    """Mask of the elements outside the flow's domain (V < 0, rho <= 0, U0 < 0, Q0 < 0, or NaN),
    or None where every element is inside (checked by cheap reductions first: the mask is built
    only when one is needed)."""
    checks = ((volume, 0.0, False), (density, 0.0, True), (velocity, 0.0, False), (discharge, 0.0, False))
    if all(np.size(a) and (np.min(a) > lo if strict else np.min(a) >= lo) for a, lo, strict in checks):
        return None
    with np.errstate(invalid="ignore"):
        bad = ~((np.asarray(volume) >= 0) & (np.asarray(density) > 0) & (np.asarray(velocity) >= 0)
                & (np.asarray(discharge) >= 0))
    return bad


def prepare_flow(volume, density, velocity, discharge) -> Flow:
    """Shared flow quantities of V, rho, U0 and Q0 (float arrays, not broadcast). Outside the
    flow's domain (:func:`outside_flow_domain`) both are NaN, and so is every result built on
    them: a negative volume gives no energy at all, not a negative one."""
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        volume_time = volume / discharge
        lumped = 0.5 * density * volume * (velocity * velocity)
    bad = outside_flow_domain(volume, density, velocity, discharge)
    if bad is not None:
        volume_time, lumped = np.where(bad, np.nan, volume_time), np.where(bad, np.nan, lumped)
    still = None
    if np.count_nonzero(velocity) < np.size(velocity):
        still = velocity == 0
    shape = np.broadcast_shapes(*(np.shape(a) for a in (volume, density, velocity, discharge)))
    return Flow(volume_time, lumped, still, shape)


def finish(shape, *arrays):
    """Broadcast each result to ``shape`` (a view) and turn 0-d results into Python scalars."""
    out = []
    for a in arrays:
        if a is None:
            out.append(None)
            continue
        if np.shape(a) != shape:
            a = np.broadcast_to(a, shape)
        out.append(scalar_or_array(a))
    return tuple(out)


def compiled(module: str):
    """A compiled core of this package (``"_kernel"``, ``"_march_kernel"``), importing numba on
    first use (it costs ~0.5 s to import, so nothing imports it before a job needs it).

    Its threads come from a fork-safe layer (tbb or workqueue, never GNU OpenMP, which hangs a
    process forked after it ran): the executors fork worker processes that run the cores too."""
    import os

    import numba
    if "NUMBA_THREADING_LAYER" not in os.environ:
        numba.config.THREADING_LAYER = "forksafe"
    return import_module(f"{__package__}.{module}")


#: The compiled cores already entered in this process (the compile notice is said once).
_ENTERED: set = set()


@contextmanager
def first_call_notice(what: str, after_s: float = 5.0):
    """Around a compiled core's call: if the first call of ``what`` in this process is still running
    after ``after_s`` seconds -- numba compiling it, not loading it from its cache -- say so in one
    Notice (issue 29: the first run compiled silently for about 40 s). Later calls pass through."""
    if what in _ENTERED:
        yield
        return
    _ENTERED.add(what)
    import threading
    import warnings

    from reliability.errors import Notice

    def say():
        # from the timer's thread: no caller's line to point at (the default would print a line of
        # threading.py), and a warnings filter of "error" must not raise in a thread nobody joins
        # (it did, under pytest's filterwarnings = error, on a first compile)
        try:
            warnings.warn_explicit(Notice(f"compiling the {what} (numba, the first run of this install: up to "
                                          "about a minute; cached for the next runs)"), Notice, "flexbarrier", 0,
                                   module="flexbarrier")
        except Warning:
            pass
    timer = threading.Timer(after_s, say)
    timer.daemon = True
    timer.start()
    try:
        yield
    finally:
        timer.cancel()


def in_calls(n: int, size: int) -> list:
    """The slices of at most ``size`` samples that cover ``range(n)``, one compiled call each.

    A numba call cannot be interrupted: Ctrl-C (SIGINT, SIGTERM) raises only once the call under
    way returns, so a batch is split into calls of bounded work (issue 28: Ctrl-C took 12-15 s on a
    dynamic block); between them Python sees the signal."""
    return [slice(i, min(n, i + size)) for i in range(0, n, size)] or [slice(0, 0)]


@contextmanager
def numba_threads(threads=None):
    """Cap numba's threads inside the block: ``threads`` (default: all), one inside a worker
    process, whose pool is the parallelism."""
    import multiprocessing

    import numba
    old = numba.get_num_threads()
    if multiprocessing.parent_process() is not None:
        threads = 1
    if threads:
        numba.set_num_threads(max(1, min(int(threads), old)))
    try:
        yield
    finally:
        numba.set_num_threads(old)
