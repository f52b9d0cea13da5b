"""The jobs' figures (matplotlib, imported in a background thread while a job runs)."""

from __future__ import annotations

import math
import os
import sys
import threading
from pathlib import Path

import numpy as np

from .._figure_rules import FIGURE_DPI, TEXT_PT
from .._figure_rules import legend_below as _legend_below
from ..documents import plain, prob, prob_interval, quantity
from .records import RATING_CAVEAT, _unit


def _wrapped(text, fig, pt=TEXT_PT):
    """``text`` broken into lines that fit the figure's width at ``pt`` (about 0.5 pt a character)."""
    import textwrap
    width = max(40, int(fig.get_figwidth() * 72 / (0.55 * pt)))
    return "\n".join(textwrap.wrap(text, width))


def _save_figure(fig, path: Path):
    tmp = path.with_name(f".{path.stem}.part.png")
    fig.savefig(tmp, dpi=FIGURE_DPI)
    os.replace(tmp, path)


def plain_text(figure):
    """Draw a figure function's text as written: a study's or a catalogue's name "$\\foo$" was
    parsed as mathtext and ended the job after its tables (issue 28). No label of ours uses
    mathtext; the user's own matplotlib settings are left as they were (a context, not rcParams)."""
    import functools

    @functools.wraps(figure)
    def drawn(*args, **kwargs):
        import matplotlib
        with matplotlib.rc_context({"text.parse_math": False}):
            return figure(*args, **kwargs)
    return drawn


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _preload_figures(out) -> None:
    """Import matplotlib in a background thread while a job computes its figure's numbers.

    The import costs about 0.6 s; numpy releases the GIL in its loops, so on a machine with
    a second core (or while worker processes run the model) it is hidden. The import lock
    makes the later ``_plt()`` wait for it if it is not finished; a failure here is left for
    that call to report. Not pyplot (20 ms more, left to ``_plt()`` in the job's own thread): it
    reads matplotlib's style library inside ``warnings.catch_warnings(record=True)``, which swaps
    the process's warning handlers, so a notice the job raised meanwhile in its own thread was
    caught there and printed as "In .../seaborn-v0_8-deep.mplstyle: Monte Carlo: ..." (seen in CI).
    """
    if out is None or "matplotlib.pyplot" in sys.modules:
        return

    def load():
        try:
            import matplotlib
            matplotlib.use("Agg")
            import matplotlib.backends.backend_agg  # noqa: F401
            import matplotlib.figure  # noqa: F401
        except Exception:   # noqa: BLE001 -- reported by the real import in _plt()
            pass

    threading.Thread(target=load, name="preload-matplotlib", daemon=True).start()


def _plain_log_ticks(ax, x=True, y=True):
    """Tick labels as plain numbers (1,000 and 1e-3) rather than mathtext powers of ten:
    easier to read off against ratings, and no mathtext parser to build (0.1 s).
    A log axis with two decades' labels in view when drawn labels its minor ticks at 2 and 5 too,
    with one or none all of them, so that it has at least three labels (issue 29: the subset
    figure's force axis had one). Decided when drawn: the view limits are known only then."""
    from matplotlib import ticker

    def p_tick(v, _=None):    # (a tick's own format: decades as 1e-3; documents.prob is for results)
        return f"{v:g}" if v >= 1e-2 else f"{v:.0e}".replace("e-0", "e-")

    def level(v, _=None):
        return f"{v:,.0f}" if v >= 1 else f"{v:g}"

    def minor(axis, fmt):
        def label(v, _):
            lo, hi = sorted(axis.get_view_interval())
            majors = sum(lo * (1 - 1e-9) <= m <= hi * (1 + 1e-9) for m in axis.get_majorticklocs())
            if not v > 0 or majors >= 3:
                return ""
            mantissa = round(v / 10 ** math.floor(math.log10(v) + 1e-9), 6)
            return fmt(v) if majors < 2 or mantissa in (2.0, 5.0) else ""
        return ticker.FuncFormatter(label)

    for on, axis, fmt in ((x, ax.xaxis, level), (y, ax.yaxis, p_tick)):
        if on:
            axis.set_major_formatter(ticker.FuncFormatter(fmt))
            axis.set_minor_formatter(minor(axis, fmt) if axis.get_scale() == "log" else ticker.NullFormatter())


def _ratings_named(catalogue) -> str:
    """What the grey rating lines are, said only where some are drawn: the shipped classes by their
    name, a user's catalogue as its ratings (issue 29: "ETAG 027 MEL classes" over the user's own)."""
    rated = [b for b in catalogue if b.energy_rating_kJ]
    if not rated:
        return ""
    from ..io import load_catalogue
    return (" (grey: ETAG 027 MEL classes)" if rated == [b for b in load_catalogue() if b.energy_rating_kJ]
            else " (grey: the catalogue's ratings)")


def _seen(c):
    """A curve's rows with P > 0: its last level has P = 0, which a log axis drew as a vertical drop
    to its floor at the largest sample (issue 29); the curve ends at P = 1/N there."""
    return c[c["probability"] > 0]


@plain_text
def _figure_simulate(res, study, catalogue, path):
    """simulate's figure: E_B (with each mechanism and the catalogue's classes), the heights, and
    the design force where a mechanism gives one."""
    plt = _plt()
    force = "design_force_kN" in res.outputs
    fig, axes = plt.subplots(1, 3 if force else 2, figsize=(17 if force else 12.5, 6.4), layout="constrained")
    _energy_panel(axes[0], res, study, catalogue)
    _height_panel(axes[1], res, study)
    if force:
        _force_panel(axes[2], res, catalogue)
    fig.suptitle(_wrapped(RATING_CAVEAT, fig), fontsize=TEXT_PT, color="0.3")
    _save_figure(fig, path)
    plt.close(fig)


def _energy_panel(ax, res, study, catalogue):
    c = res.curve("energy_kJ", points=400)
    eps = math.sqrt(math.log(2 / 0.05) / (2 * res.samples))   # DKW half-width of the whole curve
    ax.loglog(_seen(c).level, _seen(c).probability, color="C0", label="governing E_B")
    ax.fill_between(c.level, np.maximum(c.ci_low, 1e-12), c.ci_high, color="C0", alpha=0.25,
                    label=f"95 % pointwise (Wilson); whole curve +-{prob(eps)} (DKW)")
    for m in study.scene.mechanisms:
        cm = _seen(res.curve(f"energy_kJ:{m}", points=200))
        ax.loglog(cm.level, cm.probability, lw=0.8, ls="--", label=m)
    low = float(c.level.min()) if len(c) else None
    if "energy_mixture_kJ" in res.outputs:   # [model] mechanism_rule = "diagnosed" (issues 15, 26)
        cd = _seen(res.curve("energy_mixture_kJ", points=300))
        ax.loglog(cd.level, cd.probability, color="k", lw=1.4, ls="-.",
                  label="diagnosed mixture: each event pile-up with p (DEM map), else run-up")
        if low is not None and len(cd):   # the mixture reaches below the maximum
            low = min(low, float(cd.level.min()))
    for b in catalogue:
        ax.axvline(b.energy_rating_kJ, color="0.6", lw=0.6)
        # at the foot of the axes (axes-fraction y), below the curves' tails and clear of the legend
        ax.text(b.energy_rating_kJ, 0.02, f" {quantity(b.energy_rating_kJ)}", rotation=90, fontsize=TEXT_PT,
                color="0.4", clip_on=True, transform=ax.get_xaxis_transform(), va="bottom")
    if low is not None:
        ax.set_xlim(max(low, 10.0), float(c.level.max()) * 1.5)
    floor = max(1.0 / res.samples, 1e-7)
    shown = [p for p in study.settings.target_probabilities or [] if p >= floor]   # the study's targets
    for k, p in enumerate(shown):   # (issue 29), named once in the legend: text there would cover the ratings
        ax.axhline(p, color="C3", lw=0.8, ls=":",
                   label=("target P = " + ", ".join(prob(t) for t in shown)) if k == 0 else None)
    ax.set_ylim(floor, 1.0)
    _plain_log_ticks(ax)
    ax.set_xlabel("impact energy E_B [kJ]" + _ratings_named(catalogue))
    ax.set_ylabel("P(E_B > level) [-]")
    _legend_below(ax)
    ax.set_title(f"{study.name or 'study'}: {res.samples:,} samples, seed {res.plan.seed}", fontsize=9)


def _height_panel(ax, res, study):
    for name, col, label in (("energy_height_m", "C1", "energy height U0^2/2g"),
                             ("runup_height_m", "C2", "run-up deposit height (eq. 6.18)")):
        if name in res.outputs:
            ch = res.curve(name, points=300)
            ax.semilogy(_seen(ch).level, _seen(ch).probability, color=col, label=label)
            ax.fill_between(ch.level, np.maximum(ch.ci_low, 1e-12), ch.ci_high, color=col, alpha=0.2)
    if study.scene.barrier_height:
        ax.axvline(study.scene.barrier_height, color="k", lw=1, label="barrier height")
    ax.set_ylim(max(1.0 / res.samples, 1e-7), 1.5)
    _plain_log_ticks(ax, x=False)
    ax.set_xlabel("height [m]")
    ax.set_ylabel("P(height > level) [-]")
    _legend_below(ax)


def _force_panel(ax, res, catalogue):
    cf = res.curve("design_force_kN", points=300)
    if (cf.probability > 0).any():
        ax.semilogy(_seen(cf).level, _seen(cf).probability, color="C3",
                    label="design force (largest over the mechanisms)")
        ax.fill_between(cf.level, np.maximum(cf.ci_low, 1e-12), cf.ci_high, color="C3", alpha=0.25,
                        label="95 % pointwise (Wilson)")
    else:   # one value in every sample (a full barrier's static load): a step, not a curve
        f0 = float(cf.level.iloc[0] if hasattr(cf.level, "iloc") else cf.level[0])
        ax.set_yscale("log")
        ax.semilogy([0.0, f0, f0], [1.0, 1.0, 1e-7], color="C3",
                    label=f"design force: {quantity(f0)} kN in every sample")
    for b in catalogue:
        if b.force_capacity_kN:
            ax.axvline(b.force_capacity_kN, color="0.4", lw=0.8, ls="--")
            ax.text(b.force_capacity_kN, 0.5, f" {b.name}", rotation=90, fontsize=TEXT_PT, color="0.3", va="center",
                    clip_on=True)
    ax.set_ylim(max(1.0 / res.samples, 1e-7), 1.0)
    _plain_log_ticks(ax, x=False)
    ax.set_xlabel("design force [kN]" + (" (dashed: catalogue force capacities)"
                                         if any(b.force_capacity_kN for b in catalogue) else ""))
    ax.set_ylabel("P(design force > level) [-]")
    _legend_below(ax, ncol=1)
    if "capacity_exceeded" in res.outputs:     # said first (issue 26): those samples have no design force
        r = res.exceedance_rows("capacity_exceeded")[0]
        p_, lo, hi = prob_interval(r["probability"], r["ci_low"], r["ci_high"])
        ax.set_title(f"capacity exceeded in {p_} of samples [{lo}, {hi}]:\n"
                     "no design force there (a locked-up net is a failure)",
                     fontsize=TEXT_PT + 1, color="C3")


@plain_text
def _figure_subset(curves, study, catalogue, path):
    """P(E_B > level) and P(design force > level) from subset simulation, with 95 % intervals."""
    plt = _plt()
    force = "design_force_kN" in curves
    fig, axes = plt.subplots(1, 2 if force else 1, figsize=(13 if force else 8, 6.0), squeeze=False,
                             layout="constrained")
    for ax, name, label, unit, lines in ((axes[0][0], "energy_kJ", "governing E_B", "kJ",
                                          [b.energy_rating_kJ for b in catalogue]),
                                         *(((axes[0][1], "design_force_kN", "design force", "kN",
                                             [b.force_capacity_kN for b in catalogue if b.force_capacity_kN]),)
                                           if force else ())):
        c = curves[name].to_frame()
        ax.loglog(c.level, c.probability, color="C0", label=f"{label} (subset simulation)")
        ax.fill_between(c.level, c.ci_low, c.ci_high, color="C0", alpha=0.25, label="95 % interval (genealogical CoV)")
        for v in lines:
            ax.axvline(v, color="0.6", lw=0.6)
        ax.set_xlabel(f"{label} [{unit}]" + (" (grey: catalogue ratings)" if lines else ""))
        ax.set_ylabel(f"P({label} > level) [-]")
        _plain_log_ticks(ax)
        _legend_below(ax)
    runs = sum(c.n_calls for c in curves.values())
    fig.suptitle(f"{study.name or 'study'}: subset simulation, {runs:,} model runs\n" + _wrapped(RATING_CAVEAT, fig),
                 fontsize=TEXT_PT)
    _save_figure(fig, path)
    plt.close(fig)


#: How the calibrated outputs are named in figures.
_SYMBOL = {"energy_kJ": "E_B", "design_force_kN": "design force", "max_deflection_m": "deflection",
           "peak_force_kN": "peak force", "barrier_work_kJ": "barrier work", "runup_height_m": "run-up height",
           "energy_height_m": "energy height"}


@plain_text
def _figure_calibrate(res, study, docs, nominal, path, output="energy_kJ"):
    """P(Y > F Y_nominal) against F, with each target and the factor read off it."""
    plt = _plt()
    y, unit = _SYMBOL.get(output, output), _unit(output)
    fig, ax = plt.subplots(figsize=(8, 5), constrained_layout=True)
    c = res.curve(output, points=400)
    f = c.level / nominal
    seen = c["probability"] > 0         # (no vertical drop at the largest sample: _seen)
    ax.loglog(f[seen], c.probability[seen], color="C0", label=f"P({y} > F x nominal {y})")
    ax.fill_between(f, np.maximum(c.ci_low, 1e-12), c.ci_high, color="C0", alpha=0.25, label="95 % pointwise (Wilson)")
    for d in docs:
        ax.axhline(d["target"], color="0.6", lw=0.6)
        ax.errorbar([d["design_factor"]], [d["target"]], xerr=[[d["design_factor"] - d["ci"][0]],
                    [d["ci"][1] - d["design_factor"]]], fmt="o", color="C3", ms=4, capsize=3)
        ax.annotate(f" F = {d['design_factor']:.2f} at P = {prob(d['target'])}", (d["design_factor"], d["target"]),
                    fontsize=TEXT_PT, va="bottom")
    ax.axvline(1.0, color="k", lw=0.8, ls=":", label=f"nominal {y} = {quantity(nominal)} {unit}")
    if len(c):
        ax.set_xlim(max(float(f.min()), 1e-2), float(f.max()) * 1.5)
    ax.set_ylim(max(1.0 / res.samples, 1e-7), 1.0)
    _plain_log_ticks(ax)
    ax.set_xlabel(f"design factor F on the nominal {y} [-]")
    ax.set_ylabel(f"P({y} > F x nominal) [-]")
    ax.legend(fontsize=TEXT_PT, loc="lower left")
    ax.set_title(f"{study.name or 'study'}: design factors ({res.samples:,} samples, seed {res.plan.seed})", fontsize=9)
    _save_figure(fig, path)
    plt.close(fig)


@plain_text
def _figure_select(rows, docs, rating, samples, study, path):
    """Each candidate's failure probability with its interval and upper bound against the targets,
    and the probability of each failure mode beside it (issue 29: why a barrier fails)."""
    import textwrap
    plt = _plt()
    fig, ax = plt.subplots(figsize=(12, 6), layout="constrained")
    x = np.arange(len(rows))
    p = np.array([r["probability"] for r in rows])
    floor = 0.5 / samples                                  # where P = 0 is drawn on a log axis
    lo = np.array([max(r["ci_low"], floor) for r in rows])
    hi = np.array([max(r["ci_high"], floor) for r in rows])
    shown = np.maximum(p, floor)
    ax.errorbar(x, shown, yerr=[shown - lo, hi - shown], fmt="o", color="C0", capsize=3,
                label=textwrap.fill(f"P({docs[0]['failure_event']}), 95 % interval", 34))
    ax.scatter(x, [max(r["upper_bound_95"], floor) for r in rows], marker="v", color="C3", zorder=3,
               label="one-sided 95 % upper bound\n(judged on)")
    for k, (mode, marker) in enumerate((("energy", "s"), ("overtopping", "^"), ("force", "D"), ("capacity", "X"))):
        at = [(i, ((r.get("by_mode") or {}).get(mode) or {}).get("probability")) for i, r in enumerate(rows)]
        at = [(i, v) for i, v in at if v is not None]
        if at:    # beside each candidate's P(fail), a mode a marker
            ax.scatter([i + 0.12 * (k + 1) for i, _ in at], [max(v, floor) for _, v in at], marker=marker, s=22,
                       facecolors="none", edgecolors=f"C{k + 4}", label=f"P({mode}) of the same samples")
    for d in docs:
        ax.axhline(d["target"], color="0.5", lw=0.8, ls="--")
        label = d["selected"]["name"] if d["selected"] else "none qualifies"
        ax.annotate(f"target {prob(d['target'])}: {label}", (len(rows) - 1, d["target"]), fontsize=TEXT_PT,
                    ha="right", va="bottom")
    ax.set_yscale("log")
    _plain_log_ticks(ax, x=False)
    ax.set_xticks(x, [f"{r['name']}\n{quantity(r['energy_rating_kJ'])} kJ"
                      + (f", {plain(r['height_m'])} m" if r["height_m"] else "")
                      for r in rows], rotation=30, ha="right", fontsize=TEXT_PT)
    ax.set_ylabel(f"failure probability [-] (P = 0 drawn at {prob(floor)})")
    ax.set_title(_wrapped(f"{study.name or 'study'}: candidates against their {rating.upper()} ({samples:,} "
                          "samples)", fig, pt=9), fontsize=9)
    handles, labels = ax.get_legend_handles_labels()     # P(fail) first, then its bound, then the modes
    order = sorted(range(len(labels)), key=lambda i: (not labels[i].startswith("P(" + docs[0]["failure_event"]),
                                                      not labels[i].startswith("one-sided"), i))
    ax.legend([handles[i] for i in order], [labels[i] for i in order], fontsize=TEXT_PT, loc="upper left",
              bbox_to_anchor=(1.01, 1.0), frameon=False)   # outside the axes: it covers no candidate
    fig.suptitle(_wrapped(RATING_CAVEAT, fig), fontsize=TEXT_PT, color="0.3")
    _save_figure(fig, path)
    plt.close(fig)


def _figure_risk(doc, path):
    """Four panels a designer pastes: the hazard curve, each candidate's fragility with its 95 %
    interval, the annual failure rate by volume (deaggregation) and the life-cycle cost (or the F-N
    curves with the criterion's lines where an exposure is given); the answer is the title."""
    from reliability.hazard import HazardCurve
    plt = _plt()
    fig, axes = plt.subplots(2, 3, figsize=(15, 9), constrained_layout=True)
    hz = doc["hazard"]
    c = HazardCurve(*(np.array(x) for x in zip(*[(r["volume_m3"], r["annual_exceedance_rate"])
                                                   for r in hz["rows"]])), hz["model"]) if "rows" in hz else \
        HazardCurve.power_law(**hz["parameters"])
    v = np.geomspace(*c.support, 200) if c.kind != "scenarios" else c.volumes
    ax = axes[0, 0]
    ax.plot(v, c.rate(v), "k-" if c.kind != "scenarios" else "ko-", drawstyle="steps-pre" if c.kind == "scenarios"
            else "default")
    ax.set(xscale="log", yscale="log", xlabel="debris volume reaching the barrier v [m$^3$]",
           ylabel="annual rate of events >= v [1/yr]", title=f"hazard ({hz['model']}, tail '{doc['tail']}')")
    _plain_log_ticks(ax)
    ax = axes[0, 1]
    for k, d in enumerate(doc["candidates"]):
        vol = [r["volume_m3"] for r in d["fragility"]]
        p = np.array([r["probability"] for r in d["fragility"]])
        ax.fill_between(vol, [r["ci_low"] for r in d["fragility"]], [r["ci_high"] for r in d["fragility"]],
                        color=f"C{k % 10}", alpha=0.15, lw=0)
        ax.plot(vol, p, "o-", color=f"C{k % 10}", ms=3, label=f"{d['name']} ({quantity(d['energy_rating_kJ'])} kJ)")
    ax.set(xscale="log", xlabel="debris volume v [m$^3$]", ylabel="P(failure | v) [-]", ylim=(-0.02, 1.02),
           title="fragility, 95 % intervals")
    _plain_log_ticks(ax, y=False)
    ax.legend(fontsize=TEXT_PT, loc="upper left")
    ax = axes[1, 0]
    for k, d in enumerate(doc["candidates"]):
        mids = [math.sqrt(r["volume_low_m3"] * r["volume_high_m3"]) for r in d["deaggregation"]]
        rate = np.array([r["rate_per_year"] for r in d["deaggregation"]])
        ax.plot(np.array(mids)[rate > 0], rate[rate > 0], "o-", color=f"C{k % 10}", ms=3)
    ax.set(xscale="log", yscale="log", xlabel="debris volume v [m$^3$]",
           ylabel="failures a year from the bin [1/yr]", title="deaggregation (the last bin holds the tail)")
    _plain_log_ticks(ax)
    _rate_panel(axes[0, 2], doc)
    _cost_panel(axes[1, 2], doc)
    ax = axes[1, 1]
    fn = [d for d in doc["candidates"] if d["fn_curve"]]
    if fn:
        n = np.geomspace(1, 1000, 50)
        cr = doc["criteria"]
        ax.plot(n, cr["unacceptable"] / n, "r--", label="unacceptable above")
        ax.plot(n, cr["acceptable"] / n, "g--", label="acceptable below")
        ax.axvline(cr["cutoff_N"], color="r", lw=0.8)
        for k, d in enumerate(doc["candidates"]):
            if d["fn_curve"]:
                ax.step([r["N"] for r in d["fn_curve"]], [r["F"] for r in d["fn_curve"]], where="post",
                        color=f"C{k % 10}", label=f"{d['name']}: {d['fn_verdict']}")
        ax.set(xscale="log", yscale="log", xlabel="fatalities N [-]", ylabel="rate of events with >= N [1/yr]",
               title=f"F-N against '{cr['name']}' (judged from N = 1)")
        _plain_log_ticks(ax)
        _legend_below(ax, ncol=2)
    else:
        ax.text(0.5, 0.5, "no exposure (--exposure): no F-N curve", ha="center", va="center",
                transform=ax.transAxes, fontsize=TEXT_PT)
        ax.set_axis_off()
    sel = doc["selected"]
    head = (doc.text().splitlines()[0] if sel else "no candidate meets the criteria")
    fig.suptitle(_wrapped(head, fig, pt=10), fontsize=10)
    _save_figure(fig, path)
    plt.close(fig)


def _rate_panel(ax, doc):
    """Each candidate's annual failure rate with its 95 % interval, against the target."""
    cands = doc["candidates"]
    x = np.arange(len(cands))
    f = [d["annual_rate"]["failure"] for d in cands]
    est = np.array([r["estimate"] for r in f])
    floor = max(min([r["ci_high"] for r in f if r["ci_high"] > 0] or [1e-6]) * 1e-2, 1e-12)
    shown = np.maximum(est, floor)
    lo = np.maximum([r["ci_low"] for r in f], floor)
    hi = np.maximum([r["ci_high"] for r in f], floor)
    ax.errorbar(x, shown, yerr=[shown - lo, hi - shown], fmt="o", capsize=3, color="C0",
                label="failures a year, 95 % interval")
    if doc["target_annual_failure"] is not None:
        ax.axhline(doc["target_annual_failure"], color="0.4", ls="--", lw=0.8,
                   label=f"target {prob(doc['target_annual_failure'])}/yr")
    ax.set_yscale("log")
    _plain_log_ticks(ax, x=False)
    ax.set_xticks(x, [d["name"] for d in cands], rotation=30, ha="right", fontsize=TEXT_PT)
    ax.set(ylabel="annual failure rate [1/yr]", title="how often each fails at the site")
    ax.legend(fontsize=TEXT_PT, loc="upper right")


def _cost_panel(ax, doc):
    """The life-cycle cost of each candidate (green: feasible), or a note where no costs are given."""
    cands = doc["candidates"]
    if not any(d["life_cycle_cost"] for d in cands):
        ax.text(0.5, 0.5, "no cost columns in the catalogue: no life-cycle cost", ha="center", va="center",
                transform=ax.transAxes, fontsize=TEXT_PT)
        ax.set_axis_off()
        return
    lcc = [(d["life_cycle_cost"] or {}).get("estimate") or 0.0 for d in cands]
    ax.bar(range(len(cands)), lcc, color=["C2" if d["feasible"] else "0.7" for d in cands])
    ax.set_xticks(range(len(cands)), [d["name"] for d in cands], rotation=30, ha="right", fontsize=TEXT_PT)
    ax.set(ylabel=f"life-cycle cost over {doc['service_life_years']:g} yr [catalogue currency]",
           title="life-cycle cost (green: feasible)")
    from matplotlib.ticker import FuncFormatter
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:,.0f}"))
