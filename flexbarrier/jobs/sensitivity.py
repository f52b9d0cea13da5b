"""``sensitivity``: Sobol indices of one output; ``confirm_tail``: a surrogate's tail checked
by importance sampling of the model itself."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from reliability.writers import write_tables

from ..documents import SensitivityDocument
from ..errors import SceneError
from ..study import Study
from .engine import _announce_cost, _provenance, _require_seed, check_long_run, finished, release, run_key
from .options import RunOptions
from .plots import TEXT_PT, _plt, _preload_figures, _save_figure, plain_text
from .records import _check_output, _fidelity, add_warnings, input_label


def sensitivity(study: Study, *, output="energy_kJ", replicates=None, options: RunOptions | None = None,
                **settings) -> SensitivityDocument:
    """First-order and total Sobol indices of one output, with intervals (the independent
    scrambles run on the executor given).

    With ``out`` each finished scramble is kept in ``out/<checkpoint>/`` and removed when the run
    completes; ``resume`` continues from it with the numbers of an uninterrupted run; ``max_time``
    [s] starts no scramble after it once two are done (the result is that of the scrambles done,
    and says so). Both need ``[analysis] replicates`` >= 2 (SALib's bootstrap is one run). How it
    runs: ``options`` (:class:`~flexbarrier.jobs.RunOptions`), or its fields as keywords."""
    opts = RunOptions.of(options, settings)
    out, max_time, workers, executor = opts.out, opts.max_time, opts.workers, opts.executor
    t0 = time.perf_counter()
    seed = _require_seed(study, opts.seed)
    if study.joint.dimension == 0:
        raise SceneError("uncertain", "sensitivity needs at least one uncertain input")
    if output == "runup_height_m" and "run-up" not in study.scene.mechanisms:
        raise SceneError("output", "runup_height_m needs the run-up mechanism", output)
    # Sobol designs need far more runs than a curve: default 2 x 10^6 calls (about 2 s on the
    # closed forms, half-widths below 0.01 on the A.2 study; docs/performance.md)
    budget = int(opts.samples or study.settings.sensitivity_samples)
    reps = int(study.settings.replicates if replicates is None else replicates)
    need = 2 * (study.joint.dimension + 2) * max(reps, 1)     # two base points a scramble, at least
    if budget < need:
        raise SceneError("samples", f"must be >= {need} for Sobol indices of {study.joint.dimension} inputs in "
                         f"{max(reps, 1)} scramble(s)", budget)
    store = _long_run_store(opts, reps)
    _preload_figures(out)
    model = study.job_model(seed=seed)
    t_probe = time.perf_counter()
    probe = model(study.joint.from_uniform(np.random.default_rng(seed).random((256, study.joint.dimension))))
    _check_output(output, probe)
    _announce_cost("sensitivity", budget, (time.perf_counter() - t_probe) / 256,
                   workers if executor != "local" else 1, model, confirm=not opts.yes and max_time is None)
    doc = {"study": study.name, "output": output, "seed": seed, "fidelity": _fidelity(study, model)}
    if np.ptp(probe[output]) == 0:
        doc.update({"indices": [], "variance": 0.0,
                    "summary": f"{output} does not vary with the uncertain inputs: no sensitivity to report"})
        doc["provenance"] = _provenance(t0, "local", 1)    # nothing was run
        return SensitivityDocument(**add_warnings(doc, study))
    from reliability import sobol
    try:
        res = sobol(model, output, study.joint, budget, seed=seed, replicates=reps, workers=workers,
                    executor=executor, scheduler=opts.scheduler, progress=opts.progress, store=store,
                    max_seconds=max_time, key=run_key(study) if store is not None else "")
    except ValueError as exc:
        if store is not None and "holds a run with other settings" in str(exc):
            raise SceneError("resume", f"{store} holds a run with other settings (study, seed, --samples "
                             "or output changed): run without --resume to start afresh") from None
        raise
    df, stopped = res.to_frame(), res.stopped
    if store is not None and stopped is None:
        finished(store, opts)
    doc["indices"] = [{"input": r.input, "S1": r.S1, "S1_conf": r.S1_conf, "ST": r.ST, "ST_conf": r.ST_conf}
                      for r in df.itertuples()]
    doc["ci_method"] = res.ci_method
    doc["n_calls"] = int(res.n_calls)
    doc["base_N"] = int(res.base_N)
    doc["summary"] = _sensitivity_sentence(df, output)
    if stopped:
        doc["stopped"] = {**stopped, "message": f"stopped by --max-time after {stopped['scrambles']} of "
                          f"{stopped['planned']} scrambles ({doc['n_calls']:,} model runs): the indices and "
                          "intervals are those of the scrambles done; --resume (with the same --out) continues"}
    if out is not None:
        out = Path(out)
        write_tables(out, {f"sobol_{output}": df})
        _figure_sobol(df, output, doc["n_calls"], out / f"sobol_{output}.png")
    doc["provenance"] = _provenance(t0, executor, workers)
    release(opts)      # the scrambles outlive the writes of the table and the figure
    return SensitivityDocument(**add_warnings(doc, study))


@plain_text
def _figure_sobol(df, output, n_calls, path):
    """First-order and total indices as bars with their 95 % intervals."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.5, 4.5), constrained_layout=True)
    x = np.arange(len(df))
    ax.bar(x - 0.2, df.S1, 0.4, yerr=df.S1_conf, label="first order S1", capsize=3)
    ax.bar(x + 0.2, df.ST, 0.4, yerr=df.ST_conf, label="total ST", capsize=3)
    ax.set_xticks(x, [input_label(i) for i in df.input], rotation=20, fontsize=TEXT_PT)
    ax.set_ylabel("Sobol index [-]")
    from ..model.outputs import spec
    ax.set_title(f"Sensitivity of the {spec(output).label} [{spec(output).unit}] ({n_calls:,} model runs, 95 % "
                 "intervals)", fontsize=9)
    ax.legend(fontsize=TEXT_PT)
    _save_figure(fig, path)
    plt.close(fig)


def _long_run_store(opts, reps):
    """The checkpoint folder of a Sobol run (None without --out), after the long-run flags' checks."""
    import shutil
    out, resume, max_time = opts.out, opts.resume, opts.max_time
    check_long_run(resume, out, max_time)
    if (resume or max_time is not None) and reps < 2:
        raise SceneError("resume" if resume else "max_time", "needs [analysis] replicates >= 2: it works "
                         "between independent scrambles (SALib's bootstrap interval is one run)", reps)
    if out is None or reps < 2:
        return None
    store = Path(out) / opts.checkpoint
    if not resume and store.exists():
        shutil.rmtree(store)
    return store


def _sensitivity_sentence(df, output, too_wide=0.1) -> str:
    """Which input dominates, in plain words -- said only as far as the intervals allow."""
    ranked = df.sort_values("ST", ascending=False)
    top = ranked.iloc[0]
    wide = float(max(df.S1_conf.max(), df.ST_conf.max()))
    if wide > too_wide:
        return (f"the 95 % intervals (up to +-{wide:.2f}) are too wide to rank the inputs of {output}: "
                f"increase --samples (base N {int(df.base_N.iloc[0])})")
    if len(ranked) > 1:
        second = ranked.iloc[1]
        if top.ST - top.ST_conf <= second.ST + second.ST_conf:
            return (f"{top.input} and {second.input} matter most for {output} and cannot be told apart at "
                    f"this sample size (total indices {top.ST:.3f} +- {top.ST_conf:.3f} and "
                    f"{second.ST:.3f} +- {second.ST_conf:.3f})")
    share = f"{top.ST:.0%}" if top.ST <= 1 else "all"
    return (f"{top.input} dominates {output}: it accounts for {share} of its variance with its "
            f"interactions (total index {top.ST:.3f} +- {top.ST_conf:.3f}) and "
            f"{top.S1:.0%} on its own (first-order {top.S1:.3f} +- {top.S1_conf:.3f}).")


def confirm_tail(study: Study, output: str, level: float, *, surrogate_model, samples: int, seed: int,
                 surrogate_probability: float | None = None) -> dict:
    """Confirm a surrogate's tail probability P(output > level) by importance sampling of the model itself.

    FORM on the surrogate (cheap) finds the design point; ``samples`` runs of the direct
    model, drawn from a unit normal centred there, estimate the probability with its
    coefficient of variation and 95 % interval. ``surrogate_probability`` (e.g. from a Monte
    Carlo run on the surrogate) is compared with that interval.
    """
    from reliability import form, importance_sampling
    direct = study.model(surrogate_model.candidates)
    f = form(lambda x: level - np.asarray(surrogate_model(x)[output]), study.joint)
    t0 = time.perf_counter()
    isr = importance_sampling(lambda x: level - np.asarray(direct(x)[output]), study.joint, samples, seed=seed,
                              center=f.design_point_u, block=samples)
    doc = {"output": output, "level": float(level), "form_beta_on_surrogate": f.beta,
           "form_probability_on_surrogate": f.probability, "is_probability": isr.probability,
           "is_cov": isr.cov, "is_ci": [isr.ci_low, isr.ci_high], "is_model_runs": isr.n_calls,
           "is_wall_time_s": time.perf_counter() - t0}
    if isr.probability == 0:
        doc["note"] = (f"no sample of the direct model went beyond {level:g} around the design point: "
                       "the check can neither confirm nor refute the surrogate here")
    if surrogate_probability is not None:
        doc["surrogate_probability"] = float(surrogate_probability)
        doc["surrogate_within_is_ci"] = (None if isr.probability == 0
                                         else bool(isr.ci_low <= surrogate_probability <= isr.ci_high))
        doc["ratio_surrogate_to_is"] = (float(surrogate_probability) / isr.probability
                                        if isr.probability > 0 else math.inf)
    return doc
