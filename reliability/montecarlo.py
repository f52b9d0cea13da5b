"""Chunked, reproducible Monte Carlo of a vectorised model, with honest error statements.

The model is any ``f(inputs: dict[str, ndarray]) -> dict[str, ndarray]``. Samples are cut
into fixed logical blocks; block j draws its uniforms from its own child seed
``SeedSequence(seed, spawn_key=(j,))`` (what ``SeedSequence(seed).spawn`` gives as child j),
so a block's numbers do not depend on how blocks are grouped into chunks, which process
runs them, or in what order they finish. Per-block partial results (counts, Chan's running
moments, a fixed histogram) are combined in block order, so the same seed gives the same
numbers in one process, in many, and on Dask.

Samplers: ``"mc"`` (plain), ``"lhs"`` (a Latin hypercube per block: stratified within each
block, so chunk-invariant, but its variance depends on the block size -- LHS designs depend
on N, and are exempt from the invariance across block sizes), ``"sobol"`` and ``"halton"``
(scrambled, from ``scipy.stats.qmc``; chaospy's own QMC ignores the seed). Randomised QMC
runs R >= 10 independent scrambles of 2^m points each and states its error from the scatter
between them (Student t).

Memory does not grow with the number of samples: quantiles come from a fixed fine histogram
laid on the first block (its interpolation error, one bin, is stated with every quantile).
"""

from __future__ import annotations

import math
import platform
import sys
import time
from contextlib import closing
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Mapping

import numpy as np
from scipy import special

from .checkpoints import _Checkpoints
from .distributions import Joint
from .executors import EXECUTORS, ordered_map
from .fingerprint import fingerprint, source_digest
from .intervals import _cp, _wilson, _wilson_p
from .results import ProbabilityEstimate, Result, reliability_index
from .writers import write_tables

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["monte_carlo", "MCResult", "ModelError", "SAMPLERS", "Stop", "block_uniforms", "write_tables"]

SAMPLERS = ("mc", "lhs", "sobol", "halton")

#: The most samples one run plans (10^11: about 3 h a core at the closed forms' 10^7 a second, a
#: plan of 1.5 million blocks at 2^16; 10^20 asked for a list of 10^15 blocks, issue 28). More is
#: several runs on their own seeds.
MAX_SAMPLES = 10**11


class ModelError(RuntimeError):
    """The model returned NaN or inf: the message names the output and the inputs."""


def block_uniforms(sampler: str, d: int, seed: int, block: int, size: int, replicate: int = 0,
                   offset: int = 0) -> np.ndarray:
    """Uniforms (size, d) of one logical block.

    mc/lhs: block ``block`` has child seed spawn_key (block,). sobol/halton: replicate
    ``replicate`` is one scramble (child seed (replicate,)), and the block is its points
    [offset, offset + size).
    """
    from scipy.stats import qmc  # imported here: scipy.stats costs ~0.7 s to import
    if sampler in ("mc", "lhs"):
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(block,)))
        if sampler == "mc":
            return open_unit(rng.random((size, d)))
        return open_unit(qmc.LatinHypercube(d, rng=rng).random(size))
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(replicate,)))
    engine = qmc.Sobol(d, scramble=True, rng=rng) if sampler == "sobol" else qmc.Halton(d, scramble=True, rng=rng)
    if offset:
        engine.fast_forward(offset)
    return open_unit(engine.random(size))


#: the open unit interval's ends as floats: 2^-54 and 1 - 2^-53
_U_LO, _U_HI = 2.0 ** -54, 1.0 - 2.0 ** -53


def open_unit(u: np.ndarray) -> np.ndarray:
    """Uniforms strictly inside (0, 1): an exact 0 (a scrambled Sobol coordinate in high dimension,
    or ``Generator.random``'s closed end) becomes 2^-54 and an exact 1 becomes 1 - 2^-53, so an
    inverse CDF stays finite (issue 13: -inf was blamed on the model). In place; other values unchanged."""
    if u.size and (u.min() <= 0.0 or u.max() >= 1.0):
        u[u <= 0.0] = _U_LO
        u[u >= 1.0] = _U_HI
    return u


class _Grid:
    """Histogram bins of an output by the bits of its floats: 2^K bins per octave of |y|.

    Bin keys are the top exponent and mantissa bits of |y| (``bits >> (52 - K)``), which are
    monotone in |y|: relative bin width 2^-K (0.2 % at K = 9) whatever the scale, found with
    a shift instead of a search. The window of octaves is laid on the first block with 12
    octaves (a factor of 4096) of margin either side; values beyond it fall in two overflow bins and one bin
    around zero (their quantiles are then bounded by the observed min and max). Bins are in
    value order: overflow below, negatives by decreasing magnitude, near zero, positives,
    overflow above.
    """

    K = 9

    def __init__(self, y):
        a = np.abs(np.asarray(y, dtype=float))
        pos = a[(a > 0) & np.isfinite(a)]
        if pos.size:
            e_lo, e_hi = int(np.floor(np.log2(pos.min()))) - 12, int(np.floor(np.log2(pos.max()))) + 13
        else:
            e_lo, e_hi = -30, 30
        e_lo, e_hi = max(e_lo, -1022), min(e_hi, 1023)
        self.kmin = (e_lo + 1023) << self.K
        self.kmax = (e_hi + 1023) << self.K
        self.width = self.kmax - self.kmin
        self.size = 2 * self.width + 3

    def key(self, v: float) -> int:
        """Window-relative key of a positive scalar."""
        return (int(np.float64(v).view(np.int64)) >> (52 - self.K)) - self.kmin

    def index(self, y, lo=None, hi=None):
        """Bin of every value. Fast path (a shift and a subtraction) when all of y is positive
        and inside the window, which the 12-octave margins make the usual case."""
        lo = float(y.min()) if lo is None else lo
        hi = float(y.max()) if hi is None else hi
        if lo > 0 and self.key(lo) >= 0 and self.key(hi) < self.width:
            return (y.view(np.int64) >> (52 - self.K)) - (self.kmin - self.width - 2)
        key = (np.abs(y).view(np.int64) >> (52 - self.K)) - self.kmin
        c = np.minimum(np.maximum(key, -1), self.width)
        return np.where(y > 0, self.width + 2 + c, self.width - c)

    def _value(self, k):
        """Lower end of the |y| range of key k (kmin-relative)."""
        k = np.asarray(k) + self.kmin
        return np.ldexp(1.0 + (k & ((1 << self.K) - 1)) / (1 << self.K), (k >> self.K) - 1023)

    def bounds(self):
        """(lower, upper) value of every bin, in value order (computed once per grid)."""
        if getattr(self, "_bounds", None) is None:
            self._bounds = self._make_bounds()
        return self._bounds

    def _make_bounds(self):
        w = self.width
        keys = np.arange(w)
        v_lo, v_hi = self._value(keys), self._value(keys + 1)
        edge = self._value(0)
        top = self._value(w)
        lower = np.concatenate([[-np.inf], -v_hi[::-1], [-edge], v_lo, [top]])
        upper = np.concatenate([[-top], -v_lo[::-1], [edge], v_hi, [np.inf]])
        return lower, upper


@dataclass
class _Acc:
    """Partial results of one output over some samples (combinable in block order)."""

    n: int
    mean: float
    m2: float
    lo: float
    hi: float
    counts: np.ndarray       # exceedances of the requested levels
    hist: np.ndarray         # counts per bin of the output's _Grid
    undefined: int = 0       # samples whose output was NaN (outside the model's domain), not in n

    @classmethod
    def of(cls, y, total, levels, grid, undefined=0):
        n = y.size
        counts = np.array([np.count_nonzero(y > level) for level in levels], dtype=np.int64)
        if n == 0:    # every sample of the block undefined
            return cls(0, 0.0, 0.0, math.inf, -math.inf, counts, np.zeros(grid.size, np.int64), undefined)
        mean = total / n
        d = y - mean
        lo, hi = float(y.min()), float(y.max())
        hist = np.bincount(grid.index(y, lo, hi), minlength=grid.size)
        # np.sum(d * d), not d @ d: BLAS thread pools behave badly in forked workers
        return cls(n, mean, float(np.sum(d * d)), lo, hi, counts, hist, undefined)

    def combine(self, other: "_Acc") -> "_Acc":
        n = self.n + other.n
        delta = other.mean - self.mean
        mean = self.mean + delta * other.n / n if n else 0.0
        m2 = self.m2 + other.m2 + (delta * delta * self.n * other.n / n if n else 0.0)   # Chan et al.
        if self.hist is None or other.hist is None:
            hist = other.hist if self.hist is None else self.hist
        else:
            hist = self.hist + other.hist
        return _Acc(n, mean, m2, min(self.lo, other.lo), max(self.hi, other.hi),
                    self.counts + other.counts, hist, self.undefined + other.undefined)


def _chunk_store(store, key, run) -> _Checkpoints:
    """The checkpoint folder of a run, keyed by everything its numbers depend on, by content: the
    ``run`` (plan, levels, joint, model, chunk layout), the engine's code, and the caller's
    ``key`` for what the engine cannot see (the study's tables, its input files, their code)."""
    digest = fingerprint((key, run, source_digest("reliability"))) if store is not None else ""
    return _Checkpoints(store, digest, name="chunk-{:06d}.npz", encode=_encode_chunk, decode=_decode_chunk)


def _encode_chunk(result) -> dict:
    """A chunk's accumulators as plain arrays (a checkpoint holds data, never a pickle): per
    output its per-block moments and counts, and its histograms per replicate as sparse counts."""
    blocks, hists = result
    names = sorted(blocks[0][2]) if blocks else []
    out = {"names": np.array(names, dtype=str), "block": np.array([b[0] for b in blocks], dtype=np.int64),
           "replicate": np.array([b[1] for b in blocks], dtype=np.int64)}
    for i, name in enumerate(names):
        accs = [b[2][name] for b in blocks]
        out[f"n{i}"] = np.array([a.n for a in accs], dtype=np.int64)
        out[f"undefined{i}"] = np.array([a.undefined for a in accs], dtype=np.int64)
        for field_ in ("mean", "m2", "lo", "hi"):
            out[f"{field_}{i}"] = np.array([getattr(a, field_) for a in accs], dtype=float)
        out[f"counts{i}"] = np.array([np.asarray(a.counts, dtype=np.int64) for a in accs],
                                     dtype=np.int64).reshape(len(accs), np.size(accs[0].counts))
    keys = sorted(hists, key=lambda rn: (rn[0], names.index(rn[1])))
    out["hist_replicate"] = np.array([r for r, _ in keys], dtype=np.int64)
    out["hist_output"] = np.array([names.index(n) for _, n in keys], dtype=np.int64)
    for k, rn in enumerate(keys):
        h = np.asarray(hists[rn], dtype=np.int64)
        nz = np.flatnonzero(h)
        # compact (issue 28: a 10^8-sample checkpoint took 0.5 GB): the bins as gaps from the last,
        # the counts in the narrowest unsigned type that holds them; read back as int64, bit for bit
        gaps = np.diff(nz, prepend=0)
        out[f"hist{k}_at"] = gaps.astype(_narrow(int(gaps.max()) if gaps.size else 0))
        out[f"hist{k}_count"] = h[nz].astype(_narrow(int(h.max()) if h.size else 0))
        out[f"hist{k}_size"] = np.array(h.size)
    return out


def _narrow(largest: int):
    """The narrowest unsigned integer type that holds 0..largest."""
    for t in (np.uint8, np.uint16, np.uint32):
        if largest <= np.iinfo(t).max:
            return t
    return np.int64


def _decode_chunk(a: dict):
    """:func:`_encode_chunk` undone (the same accumulators, bit for bit)."""
    names = [str(n) for n in a["names"]]
    blocks = []
    for b, (j, r) in enumerate(zip(a["block"].tolist(), a["replicate"].tolist())):
        accs = {name: _Acc(int(a[f"n{i}"][b]), float(a[f"mean{i}"][b]), float(a[f"m2{i}"][b]),
                           float(a[f"lo{i}"][b]), float(a[f"hi{i}"][b]), a[f"counts{i}"][b].copy(), None,
                           int(a[f"undefined{i}"][b]))
                for i, name in enumerate(names)}
        blocks.append((j, r, accs))
    hists = {}
    for k, (r, i) in enumerate(zip(a["hist_replicate"].tolist(), a["hist_output"].tolist())):
        h = np.zeros(int(a[f"hist{k}_size"]), dtype=np.int64)
        h[np.cumsum(a[f"hist{k}_at"], dtype=np.int64)] = a[f"hist{k}_count"].astype(np.int64)
        hists[(r, names[i])] = h
    return blocks, hists


def _cdf(acc: _Acc, grid: _Grid):
    """Bin bounds and the cumulative share of samples up to each bin's upper end."""
    lower, upper = grid.bounds()
    lower = np.maximum(lower, acc.lo)
    upper = np.minimum(upper, acc.hi)
    return lower, upper, np.cumsum(acc.hist) / acc.n


def _quantile(acc, grid, p, cdf=None):
    """(value, bin width) of the p-quantile by interpolation inside its bin (``cdf``: the
    output of :func:`_cdf`, when several quantiles of one output are read)."""
    lower, upper, cdf = _cdf(acc, grid) if cdf is None else cdf
    p = min(max(p, 0.0), 1.0)
    k = int(np.searchsorted(cdf, p, side="left"))
    k = min(k, cdf.size - 1)
    c0 = cdf[k - 1] if k else 0.0
    frac = (p - c0) / (cdf[k] - c0) if cdf[k] > c0 else 0.5
    a, b = lower[k], max(upper[k], lower[k])
    return float(min(max(a + frac * (b - a), acc.lo), acc.hi)), float(b - a)


@dataclass(frozen=True)
class Stop:
    """Adaptive stopping target for :func:`monte_carlo`.

    ``level`` names an exceedance level of ``levels[output]`` (its probability's relative
    standard error sqrt((1 - p)/(N p)) is checked), or ``quantile`` a probability p (the
    relative half-width of its distribution-free 95 % interval, over 2 x 1.96, is checked).
    """

    output: str
    rel_se: float
    level: float | None = None
    quantile: float | None = None
    max_seconds: float | None = None
    min_samples: int = 1000

    def __post_init__(self):
        if (self.level is None) == (self.quantile is None):
            raise ValueError("Stop needs exactly one of level and quantile")
        if not 0 < self.rel_se < 1:
            raise ValueError(f"rel_se must be within (0, 1), {self.rel_se!r} was given")

    def reached(self, accs, levels, edges) -> bool:
        acc = accs.get(self.output)
        if acc is None or acc.n < self.min_samples:
            return False
        if self.level is not None:
            i = int(np.flatnonzero(levels[self.output] == self.level)[0])
            k = acc.counts[i]
            return k > 0 and math.sqrt((1 - k / acc.n) / k) <= self.rel_se
        grid = edges[self.output]
        h = 1.96 * math.sqrt(self.quantile * (1 - self.quantile) / acc.n)
        cdf = _cdf(acc, grid)
        lo, mid, hi = (_quantile(acc, grid, p, cdf)[0] for p in (self.quantile - h, self.quantile, self.quantile + h))
        return mid != 0 and (hi - lo) / (2 * 1.96 * abs(mid)) <= self.rel_se


@dataclass(frozen=True)
class _Plan:
    sampler: str
    seed: int
    d: int
    block: int
    blocks: tuple           # (block index, replicate, offset, size)
    replicates: int
    samples: int


def _plan(sampler, samples, seed, d, block, replicates):
    if sampler not in SAMPLERS:
        raise ValueError(f"sampler must be one of {', '.join(SAMPLERS)}, {sampler!r} was given")
    if samples < 1:
        raise ValueError(f"samples must be >= 1, {samples!r} was given")
    if samples > MAX_SAMPLES:
        raise ValueError(f"samples must be <= {MAX_SAMPLES:.0e} (its plan of blocks is held in memory), "
                         f"{samples!r} was given")
    if sampler in ("mc", "lhs"):
        n_blocks = -(-samples // block)
        sizes = [block] * (n_blocks - 1) + [samples - block * (n_blocks - 1)]
        blocks = tuple((j, 0, 0, s) for j, s in enumerate(sizes))
        return _Plan(sampler, seed, d, block, blocks, 1, samples)
    if replicates < 10:
        raise ValueError(f"randomised QMC needs at least 10 scrambles, {replicates} was given")
    per = samples // replicates
    if per < 2:
        raise ValueError(f"{samples} samples give fewer than 2 points per scramble")
    # N = 2^m points per scramble, and at least ``replicates`` scrambles: the largest m whose
    # whole number of scrambles spends >= 95 % of the budget (issue 13: 10 scrambles of a power of
    # two spent as little as 62.5 %), else the m that spends the most
    best = None
    for m in range(int(math.floor(math.log2(per))), 0, -1):
        spent = (samples // 2**m) * 2**m
        if best is None or spent > best[1]:
            best = (m, spent)
        if spent >= 0.95 * samples:
            best = (m, spent)
            break
    m = best[0]
    per = 2**m
    replicates = samples // per
    size = min(2 ** int(math.floor(math.log2(block))), per)
    blocks, j = [], 0
    for r in range(replicates):
        for off in range(0, per, size):
            blocks.append((j, r, off, size))
            j += 1
    return _Plan(sampler, seed, d, size, tuple(blocks), replicates, per * replicates)


def _block_inputs(joint, plan, j, r, off, size):
    """The physical inputs of one block: plain MC draws each input's cheapest variate
    (``Joint.draw``), the other samplers map their uniforms."""
    if plan.sampler == "mc":
        rng = np.random.default_rng(np.random.SeedSequence(plan.seed, spawn_key=(j,)))
        return joint.draw(rng, size)
    return joint.from_uniform(block_uniforms(plan.sampler, plan.d, plan.seed, j, size, r, off))


def _accumulate(j, size, x, y, levels, grids, undefined="stop") -> dict:
    """The accumulators of one evaluated block: {output: _Acc}. A NaN output stops the run with
    a ModelError naming the inputs, or -- ``undefined="count"`` -- is counted apart (never averaged
    in, never an exceedance or its absence). An infinite output always stops it."""
    accs = {}
    for name, values in y.items():
        values = np.asarray(values, dtype=float)
        if values.shape != (size,):
            values = np.broadcast_to(values, (size,))
        total = float(values.sum())
        n_nan = 0
        if not math.isfinite(total):
            bad = np.isinf(values) if undefined == "count" else ~np.isfinite(values)
            if bad.any():
                k = int(np.argmax(bad))
                at = {n: float(np.broadcast_to(v, (size,))[k]) for n, v in x.items()}
                raise ModelError(f"model output {name!r} is {values[k]} at {at} (block {j}, sample {k})")
            nan = np.isnan(values)
            n_nan = int(np.count_nonzero(nan))
            if n_nan:
                values = values[~nan]
            total = float(values.sum())
            if not math.isfinite(total):
                total = float(np.sum(values / size)) * size      # the sum overflowed, not the values
        accs[name] = _Acc.of(values, total, levels.get(name, ()), grids[name], n_nan)
    return accs


def _run_blocks(model, joint, plan, items, levels, grids, evaluated=None, undefined="stop"):
    """Evaluate some blocks; return ([(block index, replicate, {output: _Acc})], histograms).

    ``evaluated`` is ``(x, y)`` of the first item where the caller has already evaluated it
    (block 0, which lays the histogram grid): it is not evaluated again.
    """
    out = []
    for i, (j, r, off, size) in enumerate(items):
        if i == 0 and evaluated is not None:
            x, y = evaluated
        else:
            x = _block_inputs(joint, plan, j, r, off, size)
            y = model(x)
        out.append((j, r, _accumulate(j, size, x, y, levels, grids, undefined)))
    # Histograms are integers: summing them per chunk is exact in any order, and keeps what a
    # worker sends back small; the floating-point moments stay per block (combined in order).
    hists = {}
    for _j, r, accs in out:
        for name, acc in accs.items():
            key = (r, name)
            hists[key] = acc.hist if key not in hists else hists[key] + acc.hist
            acc.hist = None
    return out, hists


def monte_carlo(model: Callable[[Mapping[str, np.ndarray]], Mapping[str, np.ndarray]], joint: Joint,
                samples: int, *, seed: int, sampler: str = "mc", levels: Mapping | None = None,
                block: int = 2**14, chunk_blocks: int = 8, replicates: int = 10, workers: int = 1,
                executor: str = "local", scheduler=None, store=None, progress: bool | None = None,
                stop: "Stop | None" = None, on_first_block: Callable | None = None,
                undefined: str = "stop", max_seconds: float | None = None, key: str = "") -> "MCResult":
    """Monte Carlo (or randomised QMC) of ``model`` under ``joint``.

    Parameters
    ----------
    model : callable
        ``model(inputs) -> {output: array}``, vectorised over samples; must be picklable
        (a module-level function) for the process and Dask executors.
    joint : Joint
    samples : int
        Budget of model evaluations. QMC rounds it down to R x 2^m (echoed in the result).
    seed : int
        The only source of randomness.
    sampler : {"mc", "lhs", "sobol", "halton"}
    levels : mapping of output to levels, optional
        Exceedance levels counted exactly; the curve between them comes from the histogram.
    block : int
        Samples per logical block (the unit of seeding and of combination).
    chunk_blocks : int
        Blocks per task for the parallel executors; one with ``store`` (a checkpoint per block,
        so that a resumed run's chunks are the interrupted one's), ``stop`` or ``max_seconds``.
    replicates : int
        Independent scrambles for randomised QMC: at least this many (>= 10), more where that
        spends >= 95 % of ``samples`` at a power-of-two number of points per scramble.
    workers, executor, scheduler
        ``executor="local"`` (default), ``"processes"`` (a pool of ``workers``) or ``"dask"``
        (``scheduler`` a ``distributed.Client`` or a scheduler address).
    store : path, optional
        A results folder: each finished chunk is kept there (as data, :mod:`reliability.checkpoints`),
        and a rerun with the same settings resumes where an interrupted run stopped (same numbers
        as uninterrupted). A folder of another run -- any other value of the model, plan, levels,
        joint (its correlations included), ``key`` or engine code -- is refused.
    key : str
        What else the run depends on that the engine cannot see (a study's tables and input
        files, the caller's code), as an opaque string: it joins the checkpoint's key.
    progress : bool, optional
        Progress bar (default: when stderr is a terminal).
    stop : Stop, optional
        Adaptive stopping: run until the relative standard error of a named exceedance
        probability or quantile reaches a target, checked at every block boundary (so the
        result does not depend on chunking), or until ``samples`` calls or
        ``stop.max_seconds`` are spent; the result's ``stopped`` says which.
    on_first_block : callable, optional
        Called as ``on_first_block(seconds, blocks)`` once block 0 (which lays the histogram
        grid) has been evaluated, before the others: its wall time and the number of blocks
        planned, from which a caller can say what the whole run will cost.
    max_seconds : float, optional
        A time budget without an accuracy target: the run stops at the first block boundary past
        it (sampler "mc" or "lhs"; one block per chunk), and ``result.stopped`` records the samples
        used -- the same numbers as a run of that many samples.
    undefined : {"stop", "count"}
        What a NaN output does: stop the run with a :class:`ModelError` naming the inputs
        (default), or be counted apart per output (``MCResult.undefined``). Counted samples are
        never averaged in: moments and quantiles are of the defined samples, and every
        probability's interval holds whichever side of a level the undefined ones would fall
        (see :meth:`MCResult.exceedance`).
    """
    _check_arguments(undefined, seed, executor)
    t_start = time.perf_counter()
    plan = _plan(sampler, int(samples), int(seed), joint.dimension, int(block), int(replicates))
    levels = {k: np.sort(np.atleast_1d(np.asarray(v, dtype=float))) for k, v in (levels or {}).items()}
    # The histogram grid is laid on block 0 and fixed for every block (and every run).
    # Block 0 is evaluated once, here: it lays the grid and is the first chunk by itself.
    j0 = plan.blocks[0]
    t_first = time.perf_counter()
    x0 = _block_inputs(joint, plan, *j0)
    y0 = model(x0)
    if on_first_block is not None:
        on_first_block(time.perf_counter() - t_first, len(plan.blocks))
    edges = {name: _Grid(np.broadcast_to(np.asarray(v, float), (j0[3],))) for name, v in y0.items()}
    one = stop is not None or max_seconds is not None or store is not None
    chunks = _chunks(plan, 1 if one else chunk_blocks, workers if executor != "local" else 1)
    checkpoints = _chunk_store(store, key, (plan, levels, joint, model, [len(c) for c in chunks]))
    done = checkpoints.load(len(chunks))
    keep = checkpoints.keep
    resumed = len(done)
    if 0 not in done:      # block 0 was just evaluated: fold it in without running it again
        done[0] = _run_blocks(model, joint, plan, chunks[0], levels, edges, evaluated=(x0, y0), undefined=undefined)
        keep(0, done[0])
    todo = [k for k in range(len(chunks)) if k not in done]
    if (stop is not None or max_seconds is not None) and plan.sampler not in ("mc", "lhs"):
        raise ValueError("adaptive stopping and a time budget need sampler 'mc' or 'lhs' (QMC estimates need "
                         "whole scrambles)")
    bar = _bar(progress, len(chunks), len(chunks) - len(todo))

    def results_in_order():
        """(chunk index, blocks) for every chunk, in chunk order, from the chosen executor."""
        # what every chunk shares (the model, the plan of all blocks, the grids) is bound once into
        # the function, which Dask sends to its workers once; a task carries only its chunk
        run = partial(_run_blocks, model, joint, plan, levels=levels, grids=edges, undefined=undefined)
        fresh = ordered_map(run, [(chunks[k],) for k in todo], workers=workers, executor=executor,
                            scheduler=scheduler)
        try:
            for k in range(len(chunks)):
                yield k, done[k] if k in done else next(fresh)
        finally:
            fresh.close()

    budget = max_seconds if stop is None or stop.max_seconds is None else stop.max_seconds
    # closing(): an error or an interrupt here ends the workers now, not when the generator is
    # collected (which may be never before the interpreter waits for them at exit)
    try:
        with closing(results_in_order()) as ordered:
            per_rep, stopped = _combine(ordered, plan, len(chunks), done, keep, bar, stop=stop, levels=levels,
                                        edges=edges, budget=budget)
    finally:
        if bar:
            bar.close()
    provenance = {
        "wall_time_s": time.perf_counter() - t_start, "executor": executor, "workers": workers,
        "host": platform.node(), "python": platform.python_version(), "numpy": np.__version__,
        "scipy": __import__("scipy").__version__, "resumed_chunks": resumed,
    }
    return MCResult(plan=plan, per_replicate=per_rep, levels=levels, edges=edges,
                    stopped=stopped if stop is not None or max_seconds is not None else None,
                    provenance=provenance)


def _check_arguments(undefined, seed, executor):
    if undefined not in ("stop", "count"):
        raise ValueError(f"undefined must be 'stop' or 'count', {undefined!r} was given")
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, {seed!r} was given")
    if executor not in EXECUTORS:
        raise ValueError(f"executor must be 'local', 'processes' or 'dask', {executor!r} was given")


def _chunks(plan, chunk_blocks, parallel):
    """The blocks in chunks: block 0 alone (it was run to lay the histogram grid), then chunks of
    at most ``chunk_blocks`` blocks, small enough that every worker gets some. One block a chunk
    where a stop, a time budget or a checkpoint looks at every block boundary (so that a run
    resumed with or without a time budget, on any number of workers, finds the chunks it would
    have made itself: a chunk of 8 blocks read as one lost 7)."""
    items = list(plan.blocks)
    per = max(1, min(int(chunk_blocks), -(-(len(items) - 1) // max(1, parallel))))
    return [items[:1]] + [items[i:i + per] for i in range(1, len(items), per)]


def _bar(progress, total, initial):
    """A progress bar over the chunks (default: when stderr is a terminal), or None."""
    if not (sys.stderr.isatty() if progress is None else progress):
        return None
    from tqdm.auto import tqdm
    return tqdm(total=total, initial=initial, unit="chunk", desc="Monte Carlo")


def _combine(ordered, plan, n_chunks, done, keep, bar, *, stop, levels, edges, budget):
    """Fold the chunks, in block order, into one accumulator per output and replicate (the
    replicates side by side). Adaptive stopping and the time budget are checked after every chunk
    -- a block, where either is set -- so where a run stops does not depend on chunking."""
    per_rep: list[dict[str, _Acc]] = [dict() for _ in range(plan.replicates)]
    stopped = {"reason": "budget of calls spent", "samples": plan.samples}
    t_loop = time.perf_counter()
    for k, result in ordered:
        if k not in done:
            keep(k, result)
            if bar:              # the chunks already done (block 0, a resume's) are the bar's start
                bar.update()
        blocks, hists = result
        for _j, r, accs in blocks:
            for name, acc in accs.items():
                per_rep[r][name] = per_rep[r][name].combine(acc) if name in per_rep[r] else acc
        for (r, name), hist in hists.items():
            acc = per_rep[r][name]
            acc.hist = hist if acc.hist is None else acc.hist + hist
        if stop is not None and stop.reached(per_rep[0], levels, edges):
            acc0 = per_rep[0][stop.output]
            return per_rep, {"reason": "target reached", "samples": acc0.n + acc0.undefined}
        if budget is not None and time.perf_counter() - t_loop > budget and k < n_chunks - 1:
            acc0 = per_rep[0][next(iter(per_rep[0]))]
            return per_rep, {"reason": "time budget spent", "samples": acc0.n + acc0.undefined}
    return per_rep, stopped


@dataclass(frozen=True, eq=False)
class MCResult(Result):
    """Partial sums of a Monte Carlo run, and the estimates they give with their errors.

    A :class:`~reliability.results.Result`: ``status`` is "complete" (the whole budget run) or
    "stopped" (a :class:`Stop` target or a time budget ended it: ``stopped`` says which); a
    stopped run's estimates are sound, only made of fewer samples, so both count as ``success``.
    """

    SUCCESS = ("complete", "stopped")

    plan: _Plan
    per_replicate: list
    levels: dict
    edges: dict
    stopped: dict | None = None
    provenance: dict = field(default_factory=dict)

    @property
    def samples(self) -> int:
        """Model evaluations actually made (fewer than the budget if a Stop target was met)."""
        return sum(next(iter(rep.values())).n + next(iter(rep.values())).undefined for rep in self.per_replicate)

    @property
    def status(self) -> str:
        return "stopped" if self.stopped else "complete"

    @property
    def message(self) -> str:
        line = f"{self.samples:,} samples ({self.plan.sampler}, seed {self.plan.seed})"
        if self.stopped:
            line += f", stopped: {self.stopped.get('reason', 'target met')}"
        undefined = {n: self.undefined(n) for n in self.outputs if self.undefined(n)}
        if undefined:
            line += "; undefined (NaN) samples: " + ", ".join(f"{n} {k:,}" for n, k in undefined.items())
        return line

    def estimate(self, name, level, conf=0.95) -> ProbabilityEstimate:
        """P(``name`` > ``level``) as a :class:`~reliability.results.ProbabilityEstimate` (the row of
        :meth:`exceedance_rows` at that level, which must be one of the run's levels)."""
        rows = [r for r in self.exceedance_rows(name, conf) if r["level"] == float(level)]
        if not rows:
            raise ValueError(f"{level!r} is not one of the levels of {name!r} in this run")
        r = rows[0]
        p = r["probability"]
        cov = r["se"] / p if p > 0 else (math.inf if p == 0 else math.nan)
        return ProbabilityEstimate(probability=p, cov=cov, ci_low=r["ci_low"], ci_high=r["ci_high"],
                                   n_calls=r["n_calls"], seed=self.plan.seed, ci_method=r["ci_method"],
                                   status=self.status, message=f"{r['exceedances']:,} exceedances in {self.message}",
                                   bound=r["upper_bound"])

    def undefined(self, name) -> int:
        """Samples whose ``name`` was NaN (outside the model's domain; with ``undefined="count"``)."""
        return int(sum(rep[name].undefined for rep in self.per_replicate))

    @property
    def outputs(self) -> list[str]:
        return list(self.per_replicate[0])

    @property
    def qmc(self) -> bool:
        return self.plan.sampler in ("sobol", "halton")

    def _total(self, name) -> _Acc:
        acc = self.per_replicate[0][name]
        for rep in self.per_replicate[1:]:
            acc = acc.combine(rep[name])
        return acc

    def moments(self, name, conf=0.95) -> dict:
        """Mean (with its standard error and interval) and standard deviation."""
        acc = self._total(name)
        std = math.sqrt(acc.m2 / (acc.n - 1)) if acc.n > 1 else 0.0
        if self.qmc:
            means = np.array([rep[name].mean for rep in self.per_replicate])
            se = float(means.std(ddof=1) / math.sqrt(means.size))
            t = float(special.stdtrit(means.size - 1, 0.5 + conf / 2))
            method = f"student-t over {means.size} scrambles"
        else:
            se = std / math.sqrt(acc.n)
            t = float(special.ndtri(0.5 + conf / 2))
            method = "normal (CLT)"
        return {"output": name, "mean": acc.mean, "mean_se": se, "mean_ci_low": acc.mean - t * se,
                "mean_ci_high": acc.mean + t * se, "std": std, "min": acc.lo, "max": acc.hi,
                "n_calls": acc.n + acc.undefined, "undefined": acc.undefined,
                "ci_method": method + (f" of the {acc.n} defined samples" if acc.undefined else ""),
                "seed": self.plan.seed, "sampler": self.plan.sampler}

    def exceedance(self, name, conf=0.95) -> pd.DataFrame:
        """P(Y > level) at the requested levels, counted exactly, with intervals: the rows of
        :meth:`exceedance_rows` as a DataFrame."""
        import pandas as pd  # on use: a job that writes no table does not import it (issue 12)
        return pd.DataFrame(self.exceedance_rows(name, conf))

    def exceedance_rows(self, name, conf=0.95) -> list[dict]:
        """P(Y > level) at the requested levels, counted exactly, with intervals (one dict a level).

        Plain MC/LHS: Clopper-Pearson (exact, conservative) and Wilson intervals, and the
        half-width of the simultaneous DKW band for the whole curve. With no exceedance the
        estimate is 0 but ``upper_bound`` is the exact one-sided bound 1 - (1 - conf)^(1/N)
        (about 3/N at 95 %) and the reliability index is +inf with a finite lower bound.
        QMC: Student t over the scrambles.

        Undefined samples (NaN, counted with ``undefined="count"``) are neither exceedances nor
        their absence: ``probability`` is the share among the defined samples, ``ci_low`` the
        lower Clopper-Pearson end with every undefined one below the level, ``ci_high`` and
        ``upper_bound`` the upper ends with every one above it (so a selection on the bound
        counts them as failures), and ``undefined`` says how many there were.
        """
        levels = self.levels.get(name, np.zeros(0))
        n = self.samples
        u = self.undefined(name) if name in self.outputs else 0
        rows = []
        dkw = math.sqrt(math.log(2 / (1 - conf)) / (2 * n))
        for i, level in enumerate(levels):
            k = int(sum(rep[name].counts[i] for rep in self.per_replicate))
            if u:   # undefined samples: the share among the defined ones, bounds that hold either way
                p = k / (n - u) if n > u else math.nan
                se = math.sqrt(p * (1 - p) / (n - u)) if n > u else math.nan
                lo, hi = _cp(k, n, conf)[0], _cp(k + u, n, conf)[1]
                wl, wh = lo, hi
                method = f"clopper-pearson, the {u} undefined samples on either side of the level"
                upper = _cp(k + u, n, 2 * conf - 1)[1]
            else:
                p = k / n
                if self.qmc:
                    ps = np.array([rep[name].counts[i] / rep[name].n for rep in self.per_replicate])
                    se = float(ps.std(ddof=1) / math.sqrt(ps.size))
                    t = float(special.stdtrit(ps.size - 1, 0.5 + conf / 2))
                    lo, hi, method = max(0.0, p - t * se), min(1.0, p + t * se), f"student-t over {ps.size} scrambles"
                    if k == 0:   # no scramble saw one: [0, 0] would claim P = 0 for certain (issue 13)
                        lo, hi = _cp(0, n, conf)
                        method = ("no exceedance in any scramble: the Clopper-Pearson interval of 0 in N, as for N "
                                  "independent points (each scrambled point is uniform)")
                    wl, wh = lo, hi
                else:
                    se = math.sqrt(p * (1 - p) / n)
                    lo, hi = _cp(k, n, conf)
                    wl, wh = _wilson(k, n, conf)
                    method = "clopper-pearson"
                upper = 1 - (1 - conf) ** (1 / n) if k == 0 else _cp(k, n, 2 * conf - 1)[1]
            rows.append({"output": name, "level": float(level), "probability": p, "se": se,
                         "ci_low": lo, "ci_high": hi, "ci_method": method, "wilson_low": wl,
                         "wilson_high": wh, "upper_bound": upper, "exceedances": k,
                         "beta": reliability_index(p) if not math.isnan(p) else math.nan,
                         "beta_lower_bound": reliability_index(upper),
                         "dkw_half_width": dkw, "n_calls": n, "undefined": u, "seed": self.plan.seed})
        return rows

    def curve(self, name, points: int = 200) -> pd.DataFrame:
        """The whole exceedance curve from the histogram, with the DKW simultaneous band."""
        import pandas as pd  # on use: a job that writes no table does not import it (issue 12)
        acc = self._total(name)
        lower, upper, cdf = _cdf(acc, self.edges[name])
        keep = acc.hist > 0
        lv, p = upper[keep], 1.0 - cdf[keep]
        if lv.size > points:
            pick = np.unique(np.linspace(0, lv.size - 1, points).astype(int))
            lv, p = lv[pick], p[pick]
        n = self.samples
        eps = math.sqrt(math.log(2 / 0.05) / (2 * n))
        ci_low, ci_high = _wilson_p(p, n)
        return pd.DataFrame({"level": lv, "probability": p, "ci_low": ci_low, "ci_high": ci_high,
                             "ci_method": "Wilson 95 % pointwise",
                             "band_low": np.maximum(p - eps, 0.0), "band_high": np.minimum(p + eps, 1.0),
                             "band": "DKW 95 % simultaneous"})

    def quantiles(self, name, ps=(0.05, 0.5, 0.95), conf=0.95) -> pd.DataFrame:
        """Quantiles from the histogram (error: one bin, stated) with distribution-free CIs: the rows
        of :meth:`quantile_rows` as a DataFrame."""
        import pandas as pd  # on use: a job that writes no table does not import it (issue 12)
        return pd.DataFrame(self.quantile_rows(name, ps, conf))

    def quantile_rows(self, name, ps=(0.05, 0.5, 0.95), conf=0.95) -> list[dict]:
        """Quantiles from the histogram (error: one bin, stated) with distribution-free CIs (one dict
        a probability)."""
        acc = self._total(name)
        grid = self.edges[name]
        n = self.samples
        u = acc.undefined
        z = float(special.ndtri(0.5 + conf / 2))
        cdf = _cdf(acc, grid)
        rows = []
        for p in ps:
            x, width = _quantile(acc, grid, p, cdf) if acc.n else (math.nan, math.nan)
            h = z * math.sqrt(p * (1 - p) / n)
            # the bounds are the order statistics of ranks n (p -/+ h); a rank beyond the sample
            # (above its largest value or below its smallest) leaves that end of the interval open.
            # Undefined samples (u) may sit anywhere: the lower end puts them all below (its rank
            # among the defined ones falls by u), the upper end all above.
            r_lo, r_hi = n * (p - h) - u, n * (p + h)
            lo = -math.inf if r_lo < 1 else _quantile(acc, grid, r_lo / acc.n, cdf)[0]
            hi = math.inf if r_hi > acc.n - 1 else _quantile(acc, grid, r_hi / acc.n, cdf)[0]
            rows.append({"output": name, "p": p, "quantile": x, "ci_low": lo, "ci_high": hi,
                         "ci_method": "distribution-free (binomial order statistics)"
                         + (f", the {u} undefined samples on either side" if u else ""),
                         "interpolation_error": width, "n_calls": n, "undefined": u, "seed": self.plan.seed})
        return rows

    def to_dict(self) -> dict:
        """Everything but the provenance: equal across runs with the same seed."""
        return {"samples": self.samples, "sampler": self.plan.sampler, "seed": self.plan.seed,
                "stopped": self.stopped,
                "outputs": {n: {"moments": self.moments(n), "exceedance": self.exceedance_rows(n),
                                "quantiles": self.quantile_rows(n)}
                            for n in self.outputs},
                "status": self.status, "message": self.message, "success": self.success}

    def to_frame(self):
        """The exceedance rows of every output, one DataFrame (pandas imported on the call)."""
        import pandas as pd  # on use: a job that writes no table does not import it (issue 12)
        return pd.DataFrame([r for n in self.outputs for r in self.exceedance_rows(n)])

    def save(self, folder, parquet: bool = True) -> list[Path]:
        """Write moments, exceedance and quantile tables (CSV, and Parquet if pyarrow is there)."""
        import pandas as pd  # on use: a job that writes no table does not import it (issue 12)
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        tables = {
            "moments": pd.DataFrame([self.moments(n) for n in self.outputs]),
            "exceedance": pd.concat([self.exceedance(n) for n in self.outputs], ignore_index=True),
            "quantiles": pd.concat([self.quantiles(n) for n in self.outputs], ignore_index=True),
        }
        return write_tables(folder, tables, parquet=parquet)


