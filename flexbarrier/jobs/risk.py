"""``risk``: each catalogue barrier's annual failure rate at a site, from the site's hazard curve and
the barrier's fragility P(fail | volume); its costs over its life, and the risk to people below
(issue 27).

The fragility is sampled on a grid of volumes with common random numbers: every volume's block j
draws the same variates (``SeedSequence(seed, spawn_key=(j,))``, as the Monte Carlo engine's block
j does), so one sample j is one draw of the uncertain inputs seen at every volume. Each annual
figure is a smooth function of the per-volume means of per-sample quantities (failure, service
damage, retained volume, fatalities, loss); its interval is the delta method on the covariance
of those means over the samples (docs/risk.md), with a node that saw no failure (or only
failures) carrying its one-sided 95 % bound into the interval's end.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from reliability.hazard import (
    fn_curve,
    hk_phi_verdict,
    interpolate_fragility,
    openquake_occurrences,
    present_value_factor,
)
from reliability.intervals import _cp

from ..documents import plain, prob
from ..errors import SceneError
from ..risk_inputs import SCALED_COLUMNS, RiskSettings, hazard_from_table, read_exposure, read_hazard
from . import engine
from .options import RunOptions
from .select import MODES  # the ways a candidate fails, as select names them (its by_mode shape)

#: A candidate's overtopped volume counts as overtopping above this share of the event's volume
#: (the dynamic kernel's located fill leaves ~1e-12 m^3 of round-off; the closed form is exact 0).
OVERTOPPED_SHARE = 1e-6
#: Two-sided normal quantile of the 95 % intervals.
Z95 = 1.959963984540054

CAVEAT = ("each event meets an empty barrier (cleared between events); the intervals are sampling error only, "
          "not the hazard's (its v_max, b or rows); nothing below the hazard's first volume is counted; "
          "'hk-phi' is the HKPSG Ch. 12 criterion for potentially hazardous installations, against which GEO "
          "Report 75 was benchmarked; costs are the catalogue's (illustrative where it says so)")


@dataclass
class _Node:
    volume: float
    model: object
    joint: object
    blocks: int | None = None      # the blocks this volume runs (None: all; [risk] allocation = "rate")


@dataclass
class _Ctx:
    """What each block needs: the nodes' models and joints, the candidates and the exposure."""

    nodes: list
    candidates: list          # (key, name, has_height, force output or None, shadow key or None)
    exposure: list
    fn_levels: np.ndarray
    quantities: tuple
    seed: int


# ------------------------------------------------------------------------------ set-up

def _refuse_study(base: dict, study):
    if "volume" in (base.get("uncertain") or {}):
        raise SceneError("uncertain.volume", "is refused by risk: the volume is the hazard's intensity measure "
                         "(each grid volume is run in turn); remove [uncertain.volume]")
    if study.scene.hydrograph is not None:
        raise SceneError("debris.hydrograph", "is refused by risk: a hydrograph is one event's, not scaled to each "
                         "volume of the hazard curve (give the flow's velocity and depth, or per-row columns)")
    if study.settings.surrogate == "pce" or study.scene.fidelity == "dem":
        raise SceneError("analysis.surrogate", "is not used by risk: each volume of the grid is its own scene, "
                         "and a PCE fitted per volume is not built yet; run risk at the closed forms or the "
                         "dynamic level directly", study.settings.surrogate)


def _hazard(rs: RiskSettings, hazard_file):
    if hazard_file is not None and rs.hazard is not None:
        raise SceneError("--hazard", "and [risk.hazard] are both given: keep one")
    if hazard_file is None and rs.hazard is None:
        raise SceneError("--hazard", "is required (HAZARD.csv), or give [risk.hazard] in the study")
    return read_hazard(hazard_file, rs.tail) if hazard_file is not None else hazard_from_table(rs.hazard, rs.tail)


def _scaling(rs, hz, study):
    scaling = rs.scaling or ("table" if hz.columns else "held")
    if scaling == "table" and not hz.columns:
        raise SceneError("risk.scaling", "'table' needs per-row columns in the hazard (" + ", ".join(SCALED_COLUMNS)
                         + ")", scaling)
    if scaling == "table":
        for k in ("discharge", "width"):
            if k in hz.columns and getattr(study.scene, k) is None and k not in study.joint.uncertain:
                held = "width" if k == "discharge" else "discharge"
                raise SceneError(f"{hz.source}: column {k!r}", f"the scene holds the {held}, not the {k}: give "
                                 f"the column {held!r}")
    return scaling


def _candidates(study, catalogue):
    """The catalogue's candidates (sorted as select sorts them), those left out, their SEL twins
    (closed forms only) and whether the study is at the dynamic level."""
    from ..io import Barrier, load_catalogue, read_catalogue
    from .select import _rated
    barriers = read_catalogue(catalogue) if catalogue else load_catalogue()
    usable, skipped = _rated(barriers, "mel", None, study)
    usable.sort(key=lambda c: (c.energy_rating_kJ, c.height_m or 0))
    from ..model import Level
    dynamic = Level.of(study.scene).name == "dynamic"
    shadows = []
    if not dynamic:      # the service energy level: a twin of the product rated at its SEL
        shadows = [Barrier(f"{c.name} (SEL)", c.sel_kJ, c.height_m, c.source) if c.sel_kJ else None for c in usable]
    return usable, skipped, shadows, dynamic


def _node_studies(base, folder, nodes, hz, scaling):
    from .batch import _site_study
    data = {k: v for k, v in base.items() if k != "risk"}
    out = []
    for i, v in enumerate(nodes):
        row = {"site": f"volume {v:.6g} m^3", "volume": v, **(hz.scaled(v) if scaling == "table" else {})}
        out.append(_site_study(data, row, i, folder, fixed_ok=True, label="risk")[1])
    return out


# ------------------------------------------------------------------------------ one block

def _quantities(exposure, service) -> tuple:
    q = ["fail", "retained_m3"] + (["service"] if service else [])
    if exposure:
        q += ["deaths", "loss"] + [f"ir:{k}" for k in range(len(exposure))]
    return tuple(q)


def _either(*arrays):
    """1 where any is 1, else NaN where any is NaN, else 0 (a NaN never becomes a yes or a no)."""
    arrays = [np.asarray(a, dtype=float) for a in arrays if a is not None]
    one = np.zeros(np.shape(arrays[0]), bool)
    nan = np.zeros(np.shape(arrays[0]), bool)
    for a in arrays:
        one |= a == 1.0
        nan |= np.isnan(a)
    return np.where(one, 1.0, np.where(nan, np.nan, 0.0))


def _per_sample(y, v, cand, exposure, quantities):
    """The per-sample quantities of one candidate at one volume, and its mode indicators."""
    key, _, has_height, force, shadow = cand
    breach = _either(y[f"fails_by_energy:{key}"], y.get(f"fails_by_capacity:{key}"), y.get(force) if force else None)
    ov = np.asarray(y[f"overtopped_volume_m3:{key}"], dtype=float) if has_height else np.zeros_like(breach)
    over = np.where(np.isnan(ov), np.nan, (ov > OVERTOPPED_SHARE * v).astype(float))
    fail = _either(breach, over)
    passed = np.where(breach == 1.0, v, ov)
    out = {"fail": fail, "retained_m3": np.where(breach == 1.0, 0.0, v - ov)}
    if "service" in quantities:
        s = np.asarray(y[f"fails_by_energy:{shadow}"], dtype=float) if shadow else np.zeros_like(fail)
        out["service"] = np.where(np.isnan(fail), np.nan, np.where(fail == 1.0, 0.0, s))
    if exposure:
        out["deaths"] = sum(e.deaths(passed) for e in exposure)
        out["loss"] = sum(e.loss(passed) for e in exposure)
        for k, e in enumerate(exposure):
            out[f"ir:{k}"] = e.individual(passed)
        for q in ("deaths", "loss", *(f"ir:{k}" for k in range(len(exposure)))):
            out[q] = np.where(np.isnan(passed), np.nan, out[q])
    modes = {"energy": y[f"fails_by_energy:{key}"], "overtopping": over if has_height else None,
             "force": y.get(force) if force else None, "capacity": y.get(f"fails_by_capacity:{key}")}
    return out, modes


def _block(j, size, ctx: _Ctx) -> dict:
    """One block's sums for every candidate: S, M (defined counts), C, D (cross-products), mode hits
    and the counts of fatalities >= each F-N level; arrays only (a checkpoint unit)."""
    nn, nq = len(ctx.nodes), len(ctx.quantities)
    ys = []
    runs = np.array([0.0 if node.blocks is not None and j >= node.blocks else float(size) for node in ctx.nodes])
    for node, ran in zip(ctx.nodes, runs):
        if not ran:          # this volume's share of the runs is spent: its columns stay undefined
            ys.append(None)
            continue
        rng = np.random.default_rng(np.random.SeedSequence(ctx.seed, spawn_key=(j,)))
        x = node.joint.draw(rng, size) if node.joint.dimension else {}
        y = node.model(x)
        ys.append({k: np.broadcast_to(np.asarray(v, dtype=float), (size,)) for k, v in y.items()})
    out = {}
    for c, cand in enumerate(ctx.candidates):
        Y = np.empty((size, nq * nn))
        hits = np.zeros((len(MODES), nn))
        fn = np.zeros((ctx.fn_levels.size, nn))
        for i, node in enumerate(ctx.nodes):
            if ys[i] is None:
                Y[:, i::nn] = np.nan
                continue
            q, modes = _per_sample(ys[i], node.volume, cand, ctx.exposure, ctx.quantities)
            for a, name in enumerate(ctx.quantities):
                Y[:, a * nn + i] = q[name]
            for m, name in enumerate(MODES):
                if modes[name] is not None:
                    hits[m, i] = np.nansum(np.asarray(modes[name]) == 1.0)
                else:
                    hits[m, i] = np.nan
            if "deaths" in q:
                fn[:, i] = (q["deaths"][None, :] >= ctx.fn_levels[:, None]).sum(axis=1)
        out.update({f"{c}:{k}": a for k, a in sums(Y).items()})
        out.update({f"{c}:hits": hits, f"{c}:fn": fn})
    out["size"] = np.array(size)
    out["runs"] = runs
    return out


def sums(Y) -> dict:
    """The sums a block keeps of its per-sample matrix ``Y`` (samples x quantities-at-volumes, NaN
    where a sample is undefined): S (sums), M (defined counts), C and D (their cross-products)."""
    mask = ~np.isnan(Y)
    Y0 = np.where(mask, Y, 0.0)
    mf = mask.astype(float)
    return {"S": Y0.sum(axis=0), "M": mf.sum(axis=0), "C": Y0.T @ Y0, "D": mf.T @ mf}


def annual_rate(curve, nodes, indicators, discretisation="fine") -> dict:
    """lambda of failure with its 95 % interval from per-sample indicators (samples x nodes, common
    random numbers across the nodes): the path :func:`risk` takes for each candidate, open to a
    fragility known in closed form (tests/test_risk.py)."""
    tot = {f"0:{k}": a for k, a in sums(np.asarray(indicators, dtype=float)).items()}
    m, cov, M = _means(tot, 0)
    est = _indicator_est(_Integral(curve, nodes, discretisation), m, M, tot, 0, ("fail",), "fail")[0]
    return est.interval(cov)


def _add(total, part):
    if total is None:
        return {k: np.array(v, dtype=float) for k, v in part.items()}
    for k, v in part.items():
        total[k] = total[k] + v
    return total


#: allocation = "rate": an equal share is this many blocks, and no volume gets under a quarter of it
_SHARES = 16


def _allocate(job, samples):
    """Runs in proportion to each volume's rate mass (the bins between neighbours): the small,
    frequent volumes -- where a failure unseen in few samples widens the interval most through its
    carried bound -- get more, the rare large ones fewer, never under a quarter of an equal share.
    In blocks of samples / 16, each volume running the first ``blocks`` of the common stream (so
    the volumes still share their samples); returns (samples of the longest volume, block)."""
    nodes = job["nodes"]
    block = max(64, -(-samples // _SHARES))
    mass = job["hazard"].curve.coarse(nodes)
    total = _SHARES * nodes.size
    blocks = np.maximum(-(-_SHARES // 4), np.round(total * mass / mass.sum())).astype(int)
    for node, b in zip(job["ctx"].nodes, blocks):
        node.blocks = int(b)
    return int(blocks.max()) * block, block


def _run_blocks(ctx, samples, block, opts, key):
    """The blocks in order (checkpointed under ``out``, stopped by ``max_time`` at a block
    boundary), summed; returns (sums, samples used, stopped record)."""
    from contextlib import closing

    from reliability.checkpoints import _Checkpoints
    from reliability.executors import ordered_map, with_progress
    n_blocks = -(-samples // block)
    sizes = [block] * (n_blocks - 1) + [samples - block * (n_blocks - 1)]
    store = None
    if opts.out is not None:
        import shutil
        store = Path(opts.out) / opts.checkpoint
        if not opts.resume and store.exists():
            shutil.rmtree(store)
    names = [k for c in range(len(ctx.candidates)) for k in (f"{c}:S", f"{c}:M", f"{c}:C", f"{c}:D", f"{c}:hits",
                                                               f"{c}:fn")] + ["size", "runs"]
    try:
        ck = _Checkpoints(store, key, "risk-{:08d}.npz", lambda r: {k: r[k] for k in names},
                          lambda a: {k: a[k] for k in names})
    except ValueError:        # the folder holds another run's checkpoint: one line, as the other jobs say it
        raise SceneError("resume", f"{store} holds a run with other settings (study, a file it reads, seed, "
                         "--samples or the grid changed): run without --resume to start afresh") from None
    done = ck.load(n_blocks) if opts.resume else {}
    todo = [(j, sizes[j], ctx) for j in range(n_blocks) if j not in done]
    total, used, stopped, t0 = None, 0, None, time.perf_counter()
    with closing(ordered_map(_block, todo, workers=opts.workers, executor=opts.executor,
                             scheduler=opts.scheduler)) as runs:
        fresh = iter(with_progress(runs, total=len(todo), unit="block", desc="Risk", show=opts.progress))
        for j in range(n_blocks):    # in block order: a resumed run sums as an uninterrupted one
            part = done[j] if j in done else next(fresh)
            if j not in done:
                ck.keep(j, part)
            total, used = _add(total, part), used + sizes[j]
            if opts.max_time is not None and time.perf_counter() - t0 > opts.max_time and j < n_blocks - 1:
                stopped = {"reason": "time budget", "samples": used,
                           "message": f"stopped by --max-time after {used:,} samples a volume: the result is that "
                                      f"of --samples {used}; --resume (with the same --out) continues it"}
                break
    if store is not None and stopped is None:
        engine.finished(store, opts)
    return total, used, stopped


# ------------------------------------------------------------------------------ the annual figures

class _Integral:
    """The hazard as rate masses at points (fine grid, OpenQuake's bins or the coarse nodes) and the
    fragility's interpolation onto them: indicator means in (ln v, Phi^-1(P)), the rest linear."""

    def __init__(self, curve, nodes, how):
        self.nodes = np.asarray(nodes, dtype=float)
        if how == "openquake":
            self.points, self.masses = self.nodes, openquake_occurrences(curve.rate(self.nodes))
        elif how == "coarse":
            self.points, self.masses = self.nodes, curve.coarse(self.nodes)
        else:
            self.points, self.masses = curve.measure()
        eye = np.eye(self.nodes.size)
        self.linear = self.masses @ interpolate_fragility(self.nodes, eye, self.points,
                                                          np.zeros_like(eye, bool)).T if self.nodes.size > 1 \
            else np.array([self.masses.sum()])

    def indicator(self, p, probit):
        if self.nodes.size == 1:
            return float(self.masses.sum() * p[0])
        return float(self.masses @ interpolate_fragility(self.nodes, p, self.points, probit))

    def indicator_gradient(self, p, probit):
        """d lambda / d p_i: exact on linear segments, central differences on the probit ones."""
        g = np.empty(p.size)
        for i in range(p.size):
            h = 1e-6 * min(p[i], 1 - p[i]) if probit[i] else 1e-3
            up, dn = p.copy(), p.copy()
            up[i] += h
            dn[i] -= h
            g[i] = (self.indicator(up, probit) - self.indicator(dn, probit)) / (2 * h)
        return g


@dataclass
class _Est:
    """An annual figure: its estimate, its gradient over the per-volume means, and the bounds that
    nodes without a failure (or with nothing else) carry into its interval's ends."""

    value: float
    grad: np.ndarray
    carry_hi: float = 0.0
    carry_lo: float = 0.0

    def __add__(self, other):
        if isinstance(other, _Est):
            return _Est(self.value + other.value, self.grad + other.grad, self.carry_hi + other.carry_hi,
                        self.carry_lo + other.carry_lo)
        return _Est(self.value + other, self.grad, self.carry_hi, self.carry_lo)

    def __mul__(self, k):
        hi, lo = (self.carry_hi, self.carry_lo) if k >= 0 else (self.carry_lo, self.carry_hi)
        return _Est(self.value * k, self.grad * k, hi * k, lo * k)

    def interval(self, cov, floor=0.0):
        se = float(math.sqrt(max(self.grad @ cov @ self.grad, 0.0)))
        lo, hi = self.value - Z95 * se + self.carry_lo, self.value + Z95 * se + self.carry_hi
        if floor is not None:
            lo, hi = max(lo, floor), max(hi, floor)
        return {"estimate": self.value, "ci_low": lo, "ci_high": hi}


def _means(tot, c):
    S, M, C, D = (tot[f"{c}:{k}"] for k in ("S", "M", "C", "D"))
    with np.errstate(invalid="ignore", divide="ignore"):
        m = np.where(M > 0, S / M, 0.0)
        inner = np.where(D > 0, C / D, 0.0) - np.outer(m, m)
        cov = np.where(D > 0, D * inner / np.outer(np.maximum(M, 1), np.maximum(M, 1)), 0.0)
    return m, cov, M


def _fragility_rows(tot, c, nodes, quantities, modes_given):
    nn = len(nodes)
    S, M = tot[f"{c}:S"][:nn], tot[f"{c}:M"][:nn]
    hits = tot[f"{c}:hits"]
    rows = []
    for i, v in enumerate(nodes):
        k, n, ran = int(round(S[i])), int(round(M[i])), int(round(tot["runs"][i]))
        lo, hi = _cp(k, n) if n else (math.nan, math.nan)
        by = {}
        for a, mode in enumerate(MODES):
            h = hits[a, i]
            if not modes_given.get(mode) or np.isnan(h) or not n:
                by[mode] = None
                continue
            ml, mh = _cp(int(round(h)), n)
            by[mode] = {"probability": h / n, "ci_low": ml, "ci_high": mh}
        by["union"] = {"probability": k / n if n else math.nan, "ci_low": lo, "ci_high": hi}
        row = {"volume_m3": float(v), "probability": k / n if n else math.nan, "ci_low": lo, "ci_high": hi,
               "runs": ran, "method": "sampling", "undefined": ran - n, "by_mode": by,
               "retained_probability": 1 - k / n if n else math.nan}
        if "service" in quantities:      # P(SEL < E_B <= MEL, no failure | v)
            sv = _block_of(quantities, nn, "service")
            row["serviceability_probability"] = float(tot[f"{c}:S"][sv][i] / tot[f"{c}:M"][sv][i]) if n else math.nan
        rows.append(row)
    return rows


def _block_of(quantities, nn, name):
    a = quantities.index(name)
    return slice(a * nn, (a + 1) * nn)


def _one_sided(n, exact=False):
    """A node's one-sided 95 % bound on P where none of its n samples failed (1 - 0.05^(1/n)); 0 where
    the model is exact (no uncertain input: its one run is the fragility)."""
    if exact:
        return np.zeros(np.shape(n))
    return np.where(n > 0, 1 - 0.05 ** (1 / np.maximum(n, 1)), 1.0)


def _indicator_est(integral, m, M, tot, c, quantities, name, exact=False):
    """lambda of an indicator quantity (fail, service) with its gradient and carried bounds."""
    nn = integral.nodes.size
    sl = _block_of(quantities, nn, name)
    p, n = m[sl], M[sl]
    k = np.round(tot[f"{c}:S"][sl])
    probit = (k > 0) & (k < n)
    g = np.zeros(m.size)
    g[sl] = integral.indicator_gradient(p, probit)
    ub = _one_sided(n, exact)
    up = np.where(k == 0, ub, 0.0)             # a node without a hit may hold up to its one-sided bound
    dn = np.where(k == n, -ub, 0.0)            # ... and one of only hits as little
    gi = g[sl]
    parts = np.concatenate([gi * up, gi * dn])
    return _Est(integral.indicator(p, probit), g, float(parts[parts > 0].sum()), float(parts[parts < 0].sum())), k, n


def _linear_est(integral, m, quantities, name, carry=None):
    nn = integral.nodes.size
    sl = _block_of(quantities, nn, name)
    g = np.zeros(m.size)
    g[sl] = integral.linear
    return _Est(float(integral.linear @ m[sl]), g, 0.0 if carry is None else float(integral.linear @ carry))


def _costs(costs: dict, lam_total, fail, service, retained, pvf):
    """Expected annual cost: maintenance, clearing after every event (fixed + per m^3 retained), a
    repair per serviceability event, a replacement per failure and every life_years; its present
    value over the service life with the construction (None without a construction cost)."""
    if not costs or costs.get("cost_construction") is None:
        return None, None
    repl = costs.get("cost_replacement", costs["cost_construction"])
    eac = (fail * repl + (retained * costs.get("cost_clearing_per_m3", 0.0))
           + lam_total * costs.get("cost_clearing_fixed", 0.0) + costs.get("cost_maintenance_per_year", 0.0))
    if service is not None and costs.get("cost_repair"):
        eac = eac + service * costs["cost_repair"]
    if costs.get("life_years"):
        eac = eac + repl / costs["life_years"]
    return eac, eac * pvf + costs["cost_construction"]


def _transform(rate, f):
    """A monotone function of an annual rate's interval (a probability, a return period)."""
    vals = [f(rate[k]) for k in ("estimate", "ci_low", "ci_high")]
    lo, hi = min(vals[1:]), max(vals[1:])
    return {"estimate": vals[0], "ci_low": lo, "ci_high": hi}


def _period(lam):
    return math.inf if lam <= 0 else 1.0 / lam


def _candidate(c, cand, barrier, tot, ctx_info):
    """Every annual figure of one candidate, from the block sums."""
    nodes, quantities, hz, rs, exposure, fine, coarse = (ctx_info[k] for k in (
        "nodes", "quantities", "hazard", "settings", "exposure", "fine", "coarse"))
    m, cov, M = _means(tot, c)
    exact = ctx_info["exact"]
    fail, k, n = _indicator_est(fine, m, M, tot, c, quantities, "fail", exact)
    coarse_fail = _indicator_est(coarse, m, M, tot, c, quantities, "fail", exact)[0].value
    lam_total = float(fine.masses.sum())
    service = _indicator_est(fine, m, M, tot, c, quantities, "service", exact)[0] if "service" in quantities and \
        cand[4] else None
    retained = _linear_est(fine, m, quantities, "retained_m3")
    rate_fail = fail.interval(cov)
    ub = _one_sided(n, exact)
    hi2 = m[:len(nodes)] if exact else np.array([_cp(int(a), int(b))[1] if b else 1.0 for a, b in zip(k, n)])
    conservative = fine.indicator(np.asarray(hi2), np.zeros(len(nodes), bool))
    rate_fail["conservative_high"] = conservative
    rates = {"failure": rate_fail, "serviceability": None if service is None else service.interval(cov),
             "retained": (fail * -1.0 + lam_total).interval(cov)}
    life = rs.service_life_years
    doc = {"annual_rate": rates,
           "annual_probability_failure": _transform(rate_fail, lambda x: -math.expm1(-x)),
           "lifetime_probability_failure": _transform(rate_fail, lambda x: -math.expm1(-x * life)),
           "return_period_failure_years": _transform(rate_fail, _period)}
    costs = dict(barrier.costs) if getattr(barrier, "costs", None) else {}
    eac, lcc = _costs(costs, lam_total, fail, service, retained, ctx_info["pvf"])
    doc["expected_annual_cost"] = None if eac is None else eac.interval(cov)
    doc["life_cycle_cost"] = None if lcc is None else lcc.interval(cov)
    doc.update(expected_annual_loss=None, potential_loss_of_life_per_year=None, individual_risk_per_year=None,
               bcr=None, fn_curve=None, fn_verdict=None)
    if exposure:
        _consequences(doc, c, tot, m, cov, k, ub, costs=costs, info=ctx_info)
    doc["retained_volume_m3_per_year"] = retained.interval(cov)
    doc["discretisation"] = {"fine": fail.value, "coarse": coarse_fail}
    doc["deaggregation"] = _deaggregation(fine, m[:len(nodes)], (k > 0) & (k < n), nodes, hz.curve)
    return doc


def _consequences(doc, c, tot, m, cov, k, ub, *, costs, info):
    """Expected annual loss, potential loss of life, individual risk, F-N and the benefit/cost ratio."""
    fine, quantities, exposure, nodes, rs = (info[x] for x in ("fine", "quantities", "exposure", "nodes",
                                                               "settings"))
    zero = np.where(k == 0, ub, 0.0)        # what a node without a sampled failure may still pass: all of it

    def worst(f):
        return zero * np.array([f(v) for v in nodes])
    loss = _linear_est(fine, m, quantities, "loss", worst(lambda v: sum(e.loss(v) for e in exposure)))
    deaths = _linear_est(fine, m, quantities, "deaths", worst(lambda v: sum(e.deaths(v) for e in exposure)))
    irs = [_linear_est(fine, m, quantities, f"ir:{j}", worst(e.individual)) for j, e in enumerate(exposure)]
    top = int(np.argmax([e.value for e in irs]))
    doc["expected_annual_loss"] = loss.interval(cov)
    doc["potential_loss_of_life_per_year"] = deaths.interval(cov)
    doc["individual_risk_per_year"] = {**irs[top].interval(cov), "element": exposure[top].name}
    fn = tot[f"{c}:fn"] / np.maximum(tot[f"{c}:M"][:len(nodes)], 1)[None, :]
    f_rates = fn @ fine.linear
    rows = fn_curve(info["fn_levels"], f_rates)
    doc["fn_curve"] = [{"N": float(a), "F": float(b)} for a, b in rows]
    judged = rows[rows[:, 0] >= 1.0] if len(rows) else rows     # the criterion's lines start at N = 1
    verdicts = hk_phi_verdict(judged[:, 0], judged[:, 1], rs.criteria_lines()) if len(judged) else np.array([])
    doc["fn_verdict"] = ("unacceptable" if "unacceptable" in verdicts else "ALARP" if "ALARP" in verdicts
                         else "acceptable")
    if costs.get("cost_construction"):
        doc["bcr"] = ((loss * -1.0 + info["eal_no_barrier"]) * (info["pvf"] / costs["cost_construction"])).interval(
            cov, floor=None)


def _deaggregation(fine, p, probit, nodes, curve):
    """Which volumes drive failure: the failure rate of each node's bin (between geometric midpoints)."""
    if nodes.size == 1:
        lo, hi = curve.support
        return [{"volume_low_m3": lo, "volume_high_m3": hi, "rate_per_year": fine.indicator(p, probit), "share": 1.0}]
    contrib = fine.masses * interpolate_fragility(nodes, p, fine.points, probit)
    edges = np.concatenate([[nodes[0]], np.sqrt(nodes[:-1] * nodes[1:]), [nodes[-1]]])
    which = np.clip(np.searchsorted(edges, fine.points, side="right") - 1, 0, nodes.size - 1)
    per = np.bincount(which, contrib, minlength=nodes.size)
    total = per.sum()
    return [{"volume_low_m3": float(edges[i]), "volume_high_m3": float(edges[i + 1]), "rate_per_year": float(per[i]),
             "share": float(per[i] / total) if total > 0 else 0.0} for i in range(nodes.size)]


def _select(cands, rs, exposure):
    """The candidate of least life-cycle cost (else the smallest rating) among those meeting the target
    rate and the individual-risk limit on their ci_high and not unacceptable on F-N; reasons for the rest."""
    limit = rs.criteria_lines()["individual_risk"]
    for d in cands:
        reasons = []
        hi = d["annual_rate"]["failure"]["ci_high"]
        if rs.target_annual_failure is not None and not hi <= rs.target_annual_failure:
            reasons.append(f"failure rate up to {prob(hi)}/yr (95 % bound) above the target "
                           f"{prob(rs.target_annual_failure)}/yr")
        ir = d["individual_risk_per_year"]
        if ir is not None and not ir["ci_high"] <= limit:
            reasons.append(f"individual risk up to {prob(ir['ci_high'])}/yr above {prob(limit)}/yr")
        if d["fn_verdict"] == "unacceptable":
            reasons.append("societal risk unacceptable on the F-N criterion")
        if any(r["undefined"] for r in d["fragility"]):
            reasons.append("undefined samples at some volume (the model's domain): not judged")
        d["feasible"], d["reasons"] = not reasons, reasons
    ok = [d for d in cands if d["feasible"]]
    if not ok:
        return None, "no candidate meets the criteria"
    if all(d["life_cycle_cost"] is not None for d in ok):
        best = min(ok, key=lambda d: d["life_cycle_cost"]["estimate"])
        basis = "least life-cycle cost among the feasible"
    else:
        best = ok[0]
        basis = ("smallest rating among the feasible (no life-cycle cost for each: it needs cost_construction "
                 "in the catalogue and method sampling)")
    sel = {k: best[k] for k in ("key", "name", "energy_rating_kJ", "height_m")}
    sel["basis"] = basis
    if best["fn_verdict"] == "ALARP":
        better = [d for d in cands if d["annual_rate"]["failure"]["estimate"] <
                  best["annual_rate"]["failure"]["estimate"]]
        if better:
            nxt = min(better, key=lambda d: d["energy_rating_kJ"])
            sel["alarp_next_better"] = {"name": nxt["name"], "bcr": nxt["bcr"],
                                        "life_cycle_cost": nxt["life_cycle_cost"]}
    return sel, basis


# ------------------------------------------------------------------------------ the job

def _fn_levels(exposure):
    most = max(sum(e.people for e in exposure), 1.0)
    grid = np.geomspace(1e-2, max(most, 1.0), 61)
    return np.unique(np.concatenate([grid, [1.0, 10.0, 100.0, 1000.0, 1001.0]]))


def risk(study_file, *, hazard=None, catalogue=None, exposure=None, method=None, options: RunOptions | None = None,
         **settings):
    """Annual failure rate, costs and risk of each catalogue barrier at a site (issue 27).

    ``study_file``: the study (TOML) with its ``[risk]`` settings; ``hazard``: a HAZARD.csv (or
    ``[risk.hazard]``); ``catalogue``: the products (with optional cost columns); ``exposure``: an
    EXPOSURE.toml; ``method``: "sampling" (default: ``[risk] method``) or "subset" (subset simulation of
    each volume's failure: the failure rate only). How it runs: ``options``
    (:class:`~flexbarrier.jobs.RunOptions`), or its fields as keywords; ``samples`` is per volume of the
    grid (per level with "subset"). Returns a :class:`~flexbarrier.documents.RiskDocument`.
    """
    from ..documents import RiskDocument
    opts = RunOptions.of(options, settings)
    t0 = time.perf_counter()
    engine.check_long_run(opts.resume, opts.out, opts.max_time)
    job = _prepare(study_file, hazard, catalogue, exposure, opts)
    opts = opts.with_(seed=job["ctx"].seed)
    fixed = job["study"].joint.dimension == 0
    if (method or job["settings"].method) == "subset":
        doc = _subset_document(job, opts, fixed)
        doc["provenance"] = engine._provenance(t0, opts.executor, opts.workers)
        out = RiskDocument(**doc)
        if opts.out is not None:
            _write(out, Path(opts.out))
        return out
    samples = 1 if fixed else int(opts.samples or job["study"].settings.samples)
    block = min(engine.block_size(job["study"], job["probe"]), samples)
    if job["settings"].allocation == "rate" and not fixed:
        samples, block = _allocate(job, samples)
    key = _run_key(job, (study_file, hazard, catalogue, exposure), block) if opts.out is not None else ""
    tot, used, stopped = _run_blocks(job["ctx"], samples, block, opts, key)
    doc = _document(job, tot, used, fixed)
    doc["stopped"] = stopped
    doc["provenance"] = engine._provenance(t0, opts.executor, opts.workers)
    out = RiskDocument(**doc)
    if opts.out is not None:
        _write(out, Path(opts.out))
    engine.release(opts)
    return out


def _run_key(job, files, block) -> str:
    """What a risk checkpoint depends on (issue 28): the study, the bytes of every file the run
    read (study, hazard, catalogue, exposure), the candidates as judged (ratings, heights, capacities,
    costs), the grid, the quantities and the allocation of each volume."""
    import hashlib
    digests = [None if f is None else hashlib.sha256(Path(f).read_bytes()).hexdigest() for f in files]
    return engine.run_key((job["study"], digests, [repr(c) for c in job["usable"]], job["ctx"].candidates,
                           job["nodes"].tolist(), job["ctx"].quantities, job["scaling"], block,
                           [n.blocks for n in job["ctx"].nodes]))


def _prepare(study_file, hazard, catalogue, exposure, opts) -> dict:
    """Everything refused up front, then the grid of volumes, a study and a model at each."""
    from ..io import read_toml
    from ..study import Study
    from .plots import _preload_figures
    folder = Path(study_file).resolve().parent
    base = read_toml(study_file)
    study = Study.from_dict(base, base=folder, fixed_ok=True)
    rs = RiskSettings.from_dict(base.get("risk"))
    _refuse_study(base, study)
    hz = _hazard(rs, hazard)
    scaling = _scaling(rs, hz, study)
    elements = read_exposure(exposure) if exposure is not None else []
    seed = engine._require_seed(study, opts.seed)
    _preload_figures(opts.out)
    usable, skipped, shadows, dynamic = _candidates(study, catalogue)
    nodes = hz.curve.volumes.copy() if hz.curve.kind == "scenarios" else np.geomspace(*hz.curve.support, rs.volumes)
    studies = _node_studies(base, folder, nodes, hz, scaling)
    models = [replace(st.model(usable + [s for s in shadows if s is not None]), overtopped=True) for st in studies]
    if any(c.height_m is not None for c in usable) and studies[0].scene.barrier_width is None:
        raise SceneError("barrier.width", "is required by risk where a candidate has a height: what overtops is the "
                         "volume beyond the deposit the barrier retains, which needs the barrier's width")
    probe = models[0]
    cand_info, k_shadow = [], len(usable)
    for i, c in enumerate(usable):
        shadow = None
        if shadows and shadows[i] is not None:
            shadow = probe.candidate_key(k_shadow)
            k_shadow += 1
        force = probe.force_output(i) if c.force_capacity_kN is not None else None
        cand_info.append((probe.candidate_key(i), c.name, c.height_m is not None, force, shadow))
    quantities = _quantities(elements, any(s is not None for s in shadows))
    ctx = _Ctx([_Node(float(v), m, st.joint) for v, m, st in zip(nodes, models, studies)], cand_info, elements,
               _fn_levels(elements) if elements else np.zeros(0), quantities, seed)
    return {"study": study, "settings": rs, "hazard": hz, "scaling": scaling, "exposure": elements,
            "usable": usable, "skipped": skipped, "dynamic": dynamic, "nodes": nodes, "probe": probe, "ctx": ctx,
            "node_studies": studies}


def _document(job, tot, used, fixed) -> dict:
    """The document's fields from the blocks' sums (all but ``stopped`` and ``provenance``)."""
    rs, hz, nodes, ctx, probe = job["settings"], job["hazard"], job["nodes"], job["ctx"], job["probe"]
    elements = job["exposure"]
    info = {"nodes": nodes, "quantities": ctx.quantities, "hazard": hz, "settings": rs, "exposure": elements,
            "fine": _Integral(hz.curve, nodes, "openquake" if rs.discretisation == "openquake" else "fine"),
            "coarse": _Integral(hz.curve, nodes, "coarse"), "fn_levels": ctx.fn_levels, "exact": fixed,
            "pvf": present_value_factor(rs.discount_rate, rs.service_life_years, rs.discounting)}
    if elements:
        pts, mass = info["fine"].points, info["fine"].masses
        info["eal_no_barrier"] = float(mass @ sum(e.loss(pts) for e in elements))
    docs = []
    for c, (cand, barrier) in enumerate(zip(ctx.candidates, job["usable"])):
        given = {"energy": True, "overtopping": cand[2], "force": cand[3] is not None,
                 "capacity": job["dynamic"] and probe.parametric is not None}
        d = {"key": cand[0], "name": barrier.name, "energy_rating_kJ": barrier.energy_rating_kJ,
             "height_m": barrier.height_m, "force_capacity_kN": barrier.force_capacity_kN,
             "fragility": _fragility_rows(tot, c, nodes, ctx.quantities, given)}
        d.update(_candidate(c, cand, barrier, tot, info))
        docs.append(d)
    runs = int(tot["runs"].sum())
    return _top_level(job, docs, runs, int(round(runs / len(nodes))), rs.allocation,
                      _warnings(hz, rs, job["scaling"], fixed, job["dynamic"], job["usable"], elements))


def _top_level(job, docs, runs, per_volume, allocation, warnings) -> dict:
    """The document around the candidates' records (both methods): the selection, the risk-targeted
    rating and what the run was (every field but ``stopped`` and ``provenance``)."""
    rs, hz, nodes = job["settings"], job["hazard"], job["nodes"]
    selected, basis = _select(docs, rs, job["exposure"])
    target = rs.target_annual_failure
    targeted = next((d["energy_rating_kJ"] for d in docs if target is not None
                     and d["annual_rate"]["failure"]["ci_high"] <= target), None)
    return {"study": job["study"].name, "hazard": hz.describe(), "tail": rs.tail, "scaling": job["scaling"],
            "volumes_m3": nodes.tolist(), "runs": runs, "samples_per_volume": per_volume, "allocation": allocation,
            "seed": job["ctx"].seed, "fidelity": {"level": job["probe"].level.name},
            "discretisation": {"method": rs.discretisation,
                               **{k: {d["key"]: d["discretisation"][k] for d in docs} for k in ("fine", "coarse")}},
            "target_annual_failure": target, "service_life_years": rs.service_life_years,
            "discounting": rs.discounting, "discount_rate": rs.discount_rate, "candidates": docs,
            "selected": selected, "selection_basis": basis, "risk_targeted_rating_kJ": targeted,
            "criteria": {"name": rs.criteria, **rs.criteria_lines()}, "skipped": job["skipped"],
            "warnings": warnings, "caveat": CAVEAT}


def _warnings(hz, rs, scaling, fixed, dynamic, usable, elements):
    w = []
    lo, hi = hz.curve.support
    lo, hi = plain(lo, 6), plain(hi, 6)
    w.append({"key": "hazard", "message": f"events below {lo} m^3 are not counted (the hazard's first volume); "
              + (f"the rate above {hi} m^3 ({prob(hz.curve.rates[-1])}/yr) is placed at {hi} m^3 (tail = 'last')"
                 if rs.tail == "last" else f"the rate above {hi} m^3 is dropped (tail = 'drop')")})
    if scaling == "held":
        w.append({"key": "scaling", "message": "velocity, depth and discharge are the scene's at every volume "
                  "(scaling = 'held'): only the volume changes from event to event"})
    if fixed:
        w.append({"key": "uncertain", "message": "no uncertain input: each volume is one run, its fragility 0 or 1 "
                  "(no sampling error)"})
    if dynamic:
        w.append({"key": "serviceability", "message": "serviceability is not modelled at the dynamic level (as "
                  "select --rating sel): its rate is null"})
    if rs.target_annual_failure is None:
        w.append({"key": "target", "message": "no [risk] target_annual_failure: no candidate is refused on its "
                  "failure rate, and no risk-targeted rating is given"})
    if not elements:
        w.append({"key": "exposure", "message": "no --exposure: no loss, loss of life, individual risk or F-N"})
    if not any(c.costs for c in usable):
        w.append({"key": "costs", "message": "the catalogue gives no cost columns: no annual or life-cycle cost"})
    return w


def _write(doc, out: Path):
    """The tables (candidates, fragility, deaggregation, F-N) and the figure risk.png."""
    import pandas as pd

    from reliability.writers import write_tables
    cands, frag, deag, fn = [], [], [], []
    for d in doc["candidates"]:
        f = d["annual_rate"]["failure"]
        row = {"key": d["key"], "name": d["name"], "energy_rating_kJ": d["energy_rating_kJ"], "height_m": d["height_m"],
               "failure_rate_per_year": f["estimate"], "failure_rate_ci_low": f["ci_low"],
               "failure_rate_ci_high": f["ci_high"], "failure_rate_conservative_high": f["conservative_high"],
               "return_period_failure_years": d["return_period_failure_years"]["estimate"],
               "lifetime_probability_failure": d["lifetime_probability_failure"]["estimate"],
               "feasible": d["feasible"], "reasons": "; ".join(d["reasons"])}
        for k in ("expected_annual_cost", "life_cycle_cost", "bcr", "expected_annual_loss",
                  "potential_loss_of_life_per_year", "individual_risk_per_year"):
            row[k] = (d[k] or {}).get("estimate")
        cands.append(row)
        for r in d["fragility"]:
            frag.append({"key": d["key"], "name": d["name"], **{k: v for k, v in r.items() if k != "by_mode"},
                         **{f"p_{m}": ((r["by_mode"] or {}).get(m) or {}).get("probability")
                            for m in (*MODES, "union")}})
        deag += [{"key": d["key"], "name": d["name"], **r} for r in d["deaggregation"]]
        fn += [{"key": d["key"], "name": d["name"], **r} for r in d["fn_curve"] or []]
    tables = {"risk_candidates": pd.DataFrame(cands), "fragility": pd.DataFrame(frag),
              "deaggregation": pd.DataFrame(deag)}
    if fn:
        tables["fn_curve"] = pd.DataFrame(fn)
    write_tables(out, tables)
    from .plots import _figure_risk
    _figure_risk(doc, out / "risk.png")


# ------------------------------------------------------------------------------ subset simulation

def _subset_document(job, opts, fixed) -> dict:
    """The failure rate from a subset simulation of each candidate's risk margin at each volume
    (issue 27: small P where plain sampling sees no failure). The volumes are independent runs (their
    own seeds), so lambda's variance is the sum of the nodes' (delta method on their CoV); a volume whose
    deepest level saw no failure carries its bound into ci_high. Costs and consequences need the
    per-sample quantities subset simulation does not keep: null, and a warning says so."""
    from .rare_routes import _subset_run
    if fixed:
        raise SceneError("method", "subset simulation needs at least one uncertain input", "subset")
    if job["probe"].level.name != "closed-form":
        raise SceneError("method", "subset at risk is for the closed forms: at the dynamic level the overtopped "
                         "volume is the run's, not V - V_cap (use sampling)", "subset")
    rs, hz, nodes, ctx = job["settings"], job["hazard"], job["nodes"], job["ctx"]
    fine = _Integral(hz.curve, nodes, "openquake" if rs.discretisation == "openquake" else "fine")
    coarse = _Integral(hz.curve, nodes, "coarse")
    target = rs.target_annual_failure
    p_min = 1e-6 if target is None else min(1e-6, 0.1 * target / float(fine.masses.sum()))
    docs, runs = [], 0
    for c, (cand, barrier) in enumerate(zip(ctx.candidates, job["usable"])):
        rows = []
        for i, node in enumerate(ctx.nodes):
            study = job["node_studies"][i]
            curve = _subset_run(study, node.model, f"risk_margin:{cand[0]}", ctx.seed + 1 + 1000 * c + i,
                                p_min=p_min, level=0.0, opts=opts.with_(progress=False))
            e = curve.exceedance(0.0)
            runs += curve.n_calls
            rows.append({"volume_m3": float(node.volume), "probability": e["probability"], "ci_low": e["ci_low"],
                         "ci_high": e["ci_high"], "cov": None if not math.isfinite(e["cov"]) else e["cov"],
                         "runs": curve.n_calls, "method": "subset", "undefined": 0, "by_mode": None})
        docs.append(_subset_candidate(cand, barrier, rows, fine, coarse, nodes, hz, rs))
    warnings = _warnings(hz, rs, job["scaling"], False, job["dynamic"], job["usable"], job["exposure"])
    warnings.append({"key": "method", "message": "subset simulation gives each volume's failure probability only: "
                     "no serviceability, costs, losses or F-N (run method 'sampling' for them)"})
    doc = _top_level(job, docs, runs, int(round(runs / max(len(docs), 1) / len(nodes))), "subset", warnings)
    doc["stopped"] = None
    return doc


def _subset_candidate(cand, barrier, rows, fine, coarse, nodes, hz, rs) -> dict:
    """A candidate's record from its subset-simulated fragility (independent volumes)."""
    p = np.array([r["probability"] for r in rows])
    probit = (p > 0) & (p < 1)
    lam = fine.indicator(p, probit)
    g = fine.indicator_gradient(p, probit)
    var = sum((g[i] * r["probability"] * r["cov"]) ** 2 for i, r in enumerate(rows) if r["cov"] is not None)
    carry = sum(g[i] * r["ci_high"] for i, r in enumerate(rows) if r["probability"] == 0)
    # lognormal, as each volume's subset interval (a rare rate's estimate is skewed: a normal interval
    # around a low draw misses the truth above it)
    s = math.sqrt(math.log1p(var / lam**2)) if lam > 0 else 0.0
    f = {"estimate": lam, "ci_low": lam * math.exp(-Z95 * s), "ci_high": lam * math.exp(Z95 * s) + carry,
         "conservative_high": fine.indicator(np.array([r["ci_high"] for r in rows]), np.zeros(len(rows), bool))}
    life = rs.service_life_years
    none = dict.fromkeys(("expected_annual_cost", "life_cycle_cost", "bcr", "expected_annual_loss",
                          "potential_loss_of_life_per_year", "individual_risk_per_year", "fn_curve", "fn_verdict",
                          "retained_volume_m3_per_year"))
    return {"key": cand[0], "name": barrier.name, "energy_rating_kJ": barrier.energy_rating_kJ,
            "height_m": barrier.height_m, "force_capacity_kN": barrier.force_capacity_kN, "fragility": rows,
            "annual_rate": {"failure": f, "serviceability": None, "retained": None},
            "annual_probability_failure": _transform(f, lambda x: -math.expm1(-x)),
            "lifetime_probability_failure": _transform(f, lambda x: -math.expm1(-x * life)),
            "return_period_failure_years": _transform(f, _period), **none,
            "discretisation": {"fine": lam, "coarse": coarse.indicator(p, probit)},
            "deaggregation": _deaggregation(fine, p, probit, nodes, hz.curve)}
