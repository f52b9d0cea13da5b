"""The records the jobs' documents share: an output's moments, quantiles and exceedance rows, the
fidelity block, the note of undefined samples, the target probability, output names and units,
and the rating caveat."""

from __future__ import annotations

import numpy as np
from scipy import special

from ..errors import SceneError

RATING_CAVEAT = ("Ratings are kJ levels from rockfall (boulder) tests; GEO Report No. 309 "
                 "(Sections 3 and 8) warns that they need not carry over to debris impact.")


QUANTILES = (0.5, 0.9, 0.95, 0.99, 0.999)


def _fidelity(study, model) -> dict:
    """The level of the ladder a job ran at, why, and what stood in for the model."""
    d = {**model.level.describe(), "reason": study.scene.fidelity_reason}
    if model.surrogates:
        d["surrogate"] = {k: p.summary() for k, p in model.surrogates.items()}
        # a corrected leave-one-out error >= 1 (relative to the variance) is no better than the mean
        blind = {k: float(v["corrected_loo_error"]) for k, v in d["surrogate"].items()
                 if float(v.get("corrected_loo_error", 0.0)) >= 1.0}
        if blind:
            d["surrogate_warning"] = (
                "no skill: the PCE of " + ", ".join(f"{k} (corrected leave-one-out error {e:.2g})"
                                                    for k, e in blind.items())
                + " predicts no better than the mean of its design runs; give more runs "
                  "([analysis] surrogate_samples) or use the direct model")
    if getattr(model, "dem", None) is not None:   # what the DEM's design runs cost (issue 15)
        d["dem_cost"] = model.dem.cost()
    return d


def undefined_note(res, outputs, level) -> dict | None:
    """How many samples each output left undefined (NaN), and what that means, or None."""
    counts = {name: res.undefined(name) for name in outputs if name in res.outputs and res.undefined(name)}
    if not counts:
        return None
    worst = max(counts.values())
    created = created_count(res)
    if level.name == "closed-form":
        why = "outside the model's domain"
    elif created and created >= worst:
        why = CREATED
    else:
        why = f"still under way at model.duration = {level.duration:g} s (raise it to finish them)"
        if created:
            why = f"{created:,} {CREATED}; the others {why}"
    return {"counts": counts, "share": worst / res.samples,
            "message": f"{worst:,} of {res.samples:,} samples undefined ({why}): not averaged in; every "
                       "probability's interval and bound holds them on either side of its level"}


CREATED = ("created energy (issue 26's ledger: the flow's kinetic energy cannot pay for the deposit the model "
            "builds, outside the model's domain)")


def created_count(res) -> int:
    """How many samples the dynamic model undefined because they created energy (direct runs: the
    deprecated indicator ``energy_from_nothing`` counts them)."""
    if "energy_from_nothing" not in res.outputs:
        return 0
    return int(res.exceedance_rows("energy_from_nothing")[0]["exceedances"])


def _output_record(res, name):
    m = res.moments(name)
    q = res.quantile_rows(name, QUANTILES)
    rec = {"mean": m["mean"], "mean_se": m["mean_se"], "std": m["std"], "undefined": m["undefined"],
           "quantiles": {f"{r['p']:g}": r["quantile"] for r in q},
           "quantile_ci": {f"{r['p']:g}": [r["ci_low"], r["ci_high"]] for r in q},
           "quantile_interpolation_error": {f"{r['p']:g}": r["interpolation_error"] for r in q}}
    keys = ("level", "probability", "ci_low", "ci_high", "upper_bound", "beta", "ci_method")
    rec["exceedance"] = [{k: r[k] for k in keys} for r in res.exceedance_rows(name)]
    return rec


def _nominal_outputs(study, model) -> dict:
    """The model's outputs at the nominal inputs (one run: which outputs exist, and their values)."""
    x = {k: np.asarray([v], dtype=float) for k, v in study.nominal().items() if k in study.joint.uncertain}
    return {k: float(np.asarray(v).reshape(-1)[0]) for k, v in model(x).items()}


def _check_output(output, available, flag="output"):
    """One line when ``output`` is not a continuous output of this study's model."""
    from ..model.outputs import continuous
    names = continuous(available)
    if output not in names:
        raise SceneError(flag, "must be an output of this study's model: " + ", ".join(names), output)


def _unit(output) -> str:
    return output.rsplit("_", 1)[-1] if output.rsplit("_", 1)[-1] in ("kJ", "kN", "m") else ""


def add_warnings(doc: dict, study, *, first_as_warning: bool = False) -> dict:
    """The document's ``warnings``: the study's implausible values (flexbarrier.plausibility), after
    the job's own ``warning`` where it has one; ``first_as_warning`` (calibrate) keeps the old
    ``warning`` string, deprecated, equal to the list's first entry."""
    from ..plausibility import study_notes
    own = [{"key": "calibrate", "value": None, "rule": doc["warning"], "message": doc["warning"]}] \
        if doc.get("warning") else []
    found = own + [n.to_dict() for n in study_notes(study)]
    if found:
        doc["warnings"] = found
        if first_as_warning:
            doc["warning"] = found[0]["message"]
    return doc


def _target(target, beta, study=None):
    """(P, beta) from --target or --beta, else the study's first target probability."""
    if target is None and beta is None and study is not None:
        targets = list(study.settings.target_probabilities or [])
        target = targets[0] if targets else None
    if target is not None and beta is not None:
        raise SceneError("target/beta", "give a probability or a reliability index, not both")
    if beta is not None:
        target = float(special.ndtr(-beta))
    if target is None or not 0 < target < 1:
        raise SceneError("target", "must lie within (0, 1)", target)
    return float(target), float(-special.ndtri(target))


#: The inputs as the report and the figures name them (issue 29: code names such as
#: basal_friction_angle read as code).
_LABELS = {"volume": "volume V", "density": "density rho", "velocity": "velocity U0", "depth": "depth h0",
           "width": "flow width w", "discharge": "discharge Q0", "basal_friction_angle": "basal friction angle phi",
           "ramp_friction_angle": "ramp friction angle", "deposit_angle": "deposit angle theta_d",
           "path_angle": "path angle", "pressure_coefficient": "pressure coefficient gamma",
           "barrier_height": "barrier height H_B", "barrier_width": "barrier width w_b",
           "earth_pressure_coefficient": "earth pressure coefficient K", "mechanism_draw": "mechanism draw (diagnosed)"}


def input_label(name: str) -> str:
    """An input by the name a reader knows (``velocity`` is "velocity U0"), else its words."""
    return _LABELS.get(name, name.replace("_", " "))
