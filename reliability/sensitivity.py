"""Sobol sensitivity indices through SALib, with intervals that can be checked.

SALib samples and analyses in its own unit hypercube; this adapter maps those points
through the joint distribution (independent inputs only: Sobol indices of correlated inputs
are not the same object), converts a budget of model evaluations into SALib's base N
(N (d + 2) calls without second-order terms), and offers two intervals: SALib's bootstrap
and the scatter over independent scrambles (``replicates``), which is the honest one where
the bootstrap misleads.
"""

from __future__ import annotations

import math
from contextlib import closing
from dataclasses import dataclass

import numpy as np
from SALib.analyze import sobol as sobol_analyze
from SALib.sample import sobol as sobol_sample
from scipy import special

from .distributions import Joint, SpecError
from .executors import ordered_map, with_progress
from .results import Result, frame

__all__ = ["sobol", "sobol_indices", "SobolResult", "base_samples", "replicate_plan"]


@dataclass(frozen=True, eq=False)
class SobolResult(Result):
    """First-order and total Sobol indices of one output, with their intervals.

    ``S1``, ``ST`` and their half-widths ``S1_conf``, ``ST_conf`` are arrays in the order of
    ``inputs``. ``status``: "complete", or "stopped" (a time budget ended a replicated run:
    ``stopped`` says after how many scrambles; the indices are those of the scrambles done).
    """

    output: str
    inputs: tuple
    S1: np.ndarray
    S1_conf: np.ndarray
    ST: np.ndarray
    ST_conf: np.ndarray
    ci_method: str
    replicates: int          # independent scrambles (0: one design, SALib's bootstrap interval)
    base_N: int
    n_calls: int
    seed: int
    stopped: dict | None = None

    SUCCESS = ("complete", "stopped")

    @property
    def status(self) -> str:
        return "stopped" if self.stopped else "complete"

    @property
    def message(self) -> str:
        top = int(np.argmax(self.ST)) if len(self.inputs) else None
        line = f"{self.n_calls:,} model runs (base N {self.base_N}, {self.ci_method})"
        if top is not None:
            line = f"largest total index: {self.inputs[top]} (ST = {self.ST[top]:.3f}); " + line
        if self.stopped:
            line += f"; stopped after {self.stopped['scrambles']} of {self.stopped['planned']} scrambles"
        return line

    def to_frame(self):
        """One row per input: input, S1, S1_conf, ST, ST_conf, ci_method, replicates, base_N,
        n_calls, seed (the table :func:`sobol_indices` returns; ``attrs["stopped"]`` when stopped)."""
        n = len(self.inputs)
        df = frame({"input": list(self.inputs), "S1": self.S1, "S1_conf": self.S1_conf, "ST": self.ST,
                    "ST_conf": self.ST_conf, "ci_method": [self.ci_method] * n,
                    "replicates": [self.replicates] * n, "base_N": [self.base_N] * n,
                    "n_calls": [self.n_calls] * n, "seed": [self.seed] * n})
        if self.stopped:
            df.attrs["stopped"] = dict(self.stopped)
        return df


def base_samples(budget: int, d: int, second_order: bool = False) -> int:
    """SALib's base N for a budget of model calls: the largest power of two that fits."""
    per = 2 * d + 2 if second_order else d + 2
    n = budget // per
    if n < 2:
        raise ValueError(f"a budget of {budget} calls is too small for {d} inputs (needs >= {2 * per})")
    return 2 ** int(math.floor(math.log2(n)))


def replicate_plan(budget: int, d: int, replicates: int, second_order: bool = False) -> tuple[int, int]:
    """(base N, scrambles) for replicated Sobol designs: N a power of two and at least
    ``replicates`` scrambles, the largest N whose whole number of scrambles spends >= 95 % of the
    budget (else the N that spends the most) -- the rule of randomised QMC in monte_carlo (issue
    13: ``replicates`` scrambles of a power-of-two N spent as little as 62.5 % of the budget)."""
    per = 2 * d + 2 if second_order else d + 2
    n_max = budget // (replicates * per)
    if n_max < 2:
        raise ValueError(f"a budget of {budget} calls is too small for {replicates} scrambles of {d} inputs "
                         f"(needs >= {2 * per * replicates})")
    best = None
    for m in range(int(math.floor(math.log2(n_max))), 0, -1):
        r = budget // (2**m * per)
        spent = r * 2**m * per
        if best is None or spent > best[2]:
            best = (2**m, r, spent)
        if spent >= 0.95 * budget:
            best = (2**m, r, spent)
            break
    return best[0], best[1]


def _one(model, output, joint, n, seed, second_order):
    d = joint.dimension
    problem = {"num_vars": d, "names": joint.uncertain, "bounds": [[0.0, 1.0]] * d}
    u = sobol_sample.sample(problem, n, calc_second_order=second_order, scramble=True, seed=seed)
    u = np.clip(u, 1e-12, 1 - 1e-12)   # SALib's points may touch 0 or 1 after scrambling
    y = np.asarray(model(joint.from_uniform(u))[output], dtype=float)
    if not np.all(np.isfinite(y)):
        raise ValueError(f"model output {output!r} is not finite on the Sobol design")
    return problem, y, u.shape[0]


def _scramble(model, output, joint, n, seed, second_order):
    """S1, ST and the calls spent of one independent scramble (a unit of parallel work)."""
    problem, y, calls = _one(model, output, joint, n, seed, second_order)
    res = sobol_analyze.analyze(problem, y, calc_second_order=second_order, seed=seed, num_resamples=10)
    return np.asarray(res["S1"]), np.asarray(res["ST"]), calls


def sobol_indices(model, output: str, joint: Joint, budget: int, **kw):
    """:func:`sobol` as a DataFrame, one row per input (:meth:`SobolResult.to_frame`): the form the
    jobs write as a table."""
    return sobol(model, output, joint, budget, **kw).to_frame()


def sobol(model, output: str, joint: Joint, budget: int, *, seed: int, replicates: int = 0,
          second_order: bool = False, conf: float = 0.95, workers: int = 1,
          executor: str = "local", scheduler=None, progress: bool | None = None, store=None,
          max_seconds: float | None = None, key: str = "") -> SobolResult:
    """First-order and total Sobol indices of one output, with confidence intervals.

    Parameters
    ----------
    budget : int
        Model evaluations; the base N is derived from it (and echoed as ``base_N``).
    replicates : int
        0: SALib's bootstrap interval. R >= 2: at least R independent scrambles of a power-of-two
        base N, as many as spend >= 95 % of the budget (:func:`replicate_plan`); the estimate is
        their mean and the interval Student t over them (``replicates`` in the result says how many).
    workers, executor, scheduler
        Where the scrambles run (:func:`reliability.executors.ordered_map`); each has its own
        child seed, so the indices do not depend on it.
    progress : bool, optional
        A progress bar over the scrambles (default: when stderr is a terminal).
    store : path, optional
        With R >= 2: each finished scramble is kept there (``scramble-NNNN.npz``), and a rerun with
        the same settings takes them instead of running them again (same numbers as uninterrupted);
        a folder of another run (any other value of the model, joint, design or ``key``) is refused.
    key : str
        What else the run depends on that the engine cannot see (as :func:`monte_carlo`'s).
    max_seconds : float, optional
        With R >= 2: start no scramble after this many seconds once two are done (a Student t
        interval needs two). The result is that of the scrambles done -- the first k, each on its
        own child seed -- and ``stopped`` says how many of how many.
    """
    if joint.correlated:
        raise SpecError("sensitivity", "Sobol indices need independent inputs; this study has correlations")
    if joint.dimension < 1:
        raise SpecError("sensitivity", "no uncertain input")
    d = joint.dimension
    if replicates and replicates >= 2:
        n, replicates = replicate_plan(budget, d, replicates, second_order)
        children = [int(np.random.SeedSequence(seed, spawn_key=(r,)).generate_state(1)[0]) for r in range(replicates)]
        planned = replicates
        s1, st, calls = _scrambles(model, output, joint, n, children, second_order, workers=workers,
                                   executor=executor, scheduler=scheduler, progress=progress, store=store,
                                   max_seconds=max_seconds, key=key)
        replicates = len(s1)
        s1, st = np.array(s1), np.array(st)
        t = float(special.stdtrit(replicates - 1, 0.5 + conf / 2))   # Student t quantile
        half = lambda a: t * a.std(axis=0, ddof=1) / math.sqrt(replicates)  # noqa: E731
        idx = (s1.mean(0), half(s1), st.mean(0), half(st))
        method = f"student-t over {replicates} independent scrambles"
    else:
        n = base_samples(budget, d, second_order)
        problem, y, calls = _one(model, output, joint, n, seed, second_order)
        res = sobol_analyze.analyze(problem, y, calc_second_order=second_order, conf_level=conf, seed=seed)
        idx = tuple(np.asarray(res[k], dtype=float) for k in ("S1", "S1_conf", "ST", "ST_conf"))
        method = "SALib bootstrap"
    stopped = None
    if replicates and replicates >= 2 and replicates < planned:
        stopped = {"reason": "time budget", "scrambles": replicates, "planned": planned}
    return SobolResult(output, tuple(joint.uncertain), *idx, method, replicates if replicates and replicates >= 2
                       else 0, n, calls, seed, stopped)


def _save_scramble(result) -> dict:
    s1, st, calls = result
    return {"s1": np.asarray(s1, dtype=float), "st": np.asarray(st, dtype=float), "calls": np.array(calls)}


def _load_scramble(a: dict):
    return a["s1"], a["st"], int(a["calls"])


def _scrambles(model, output, joint, n, children, second_order, *, workers, executor, scheduler, progress, store,
               max_seconds, key=""):
    """S1, ST of each scramble (from ``store`` where kept there) and the calls they spent."""
    import time

    from .checkpoints import _Checkpoints
    t0 = time.perf_counter()
    from .fingerprint import fingerprint, source_digest
    key = fingerprint((key, output, joint, n, children, second_order, model, source_digest("reliability"))) \
        if store is not None else ""
    kept = _Checkpoints(store, key, name="scramble-{:04d}.npz", encode=_save_scramble, decode=_load_scramble)
    done = kept.load(len(children))
    s1 = [done[r][0] for r in sorted(done)]
    st = [done[r][1] for r in sorted(done)]
    calls = sum(done[r][2] for r in done)
    todo = [(r, c) for r, c in enumerate(children) if r not in done]
    if not todo:
        return s1, st, calls
    # the kept ones come first: ordered_map's order is the scrambles' order among the rest
    with closing(ordered_map(_scramble, [(model, output, joint, n, c, second_order) for _, c in todo],
                             workers=workers, executor=executor, scheduler=scheduler)) as runs:
        for (r, _), (a, b, c) in zip(todo, with_progress(runs, total=len(todo), unit="scramble",
                                                         desc="Sobol indices", show=progress)):
            s1.append(a)
            st.append(b)
            calls += c
            kept.keep(r, (a, b, c))
            if max_seconds is not None and len(s1) >= 2 and time.perf_counter() - t0 > max_seconds:
                break
    return s1, st, calls
