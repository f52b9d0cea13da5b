"""The output registry drives the jobs' outputs and levels (issue 25)."""

from pathlib import Path

from flexbarrier.jobs.records import _nominal_outputs
from flexbarrier.jobs.simulate import _level_sources, _levels
from flexbarrier.model import outputs
from flexbarrier.study import Study

ROOT = Path(__file__).resolve().parents[1]


def _old_levels(study, model, probe, e, f, h):
    """ea3111e's jobs/simulate._simulate, written out: its outputs and levels (the reference)."""
    outs = ["energy_kJ", "energy_height_m"] + (["runup_height_m"] if "run-up" in study.scene.mechanisms else [])
    lv = {"energy_kJ": e, "energy_height_m": h, "runup_height_m": h}
    if model.level.name == "dynamic":
        outs += ["barrier_work_kJ", "peak_force_kN", "max_deflection_m", "capacity_exceeded"]
        lv.update(barrier_work_kJ=e, max_deflection_m=[model.level.curve.capacity], capacity_exceeded=[0.5])
    if "design_force_kN" in probe:
        outs.append("design_force_kN")
        lv["design_force_kN"] = f
    lv.update({f"energy_kJ:{m}": e for m in study.scene.mechanisms})
    if "flow_width_m" in probe:
        lv["flow_width_m"] = [study.settings.max_flow_width_m]
    if "energy_from_nothing" in probe:
        lv["energy_from_nothing"] = [0.5]
    if "energy_diagnosed_kJ" in probe:
        lv.update(energy_diagnosed_kJ=e, outside_mechanism_map=[0.5], pileup_probability=[0.5])
    if "energy_mixture_kJ" in probe:      # issue 26's mixture, amended in: levelled at the ratings as the blend
        lv["energy_mixture_kJ"] = e
    return outs, {k: v for k, v in lv.items() if k in probe}


def _studies():
    from tests.test_model_equivalence import study
    yield "a2", Study.from_toml(ROOT / "studies/a2_probabilistic/a2_study.toml")
    yield "dynamic", study("dynamic-parametric", ["pile-up-lo2000", "run-up"], True, "maximum", 5.0)
    yield "diagnosed", study("closed-form", ["pile-up-lo2000", "run-up"], True, "diagnosed", None)
    yield "marched", study("time-marching", ["pile-up-hubl2009", "run-up"], False, "maximum", 5.0)


def test_the_registry_gives_the_levels_the_jobs_wrote_out_by_hand():
    for path, study in _studies():
        model = study.job_model(seed=1)
        probe = _nominal_outputs(study, model)
        _, _, e, f, h = _levels(study, None)
        outs, old = _old_levels(study, model, probe, e, f, h)
        new = outputs.levels(probe, _level_sources(study, model, e, f, h))
        assert new == old, path
        assert [k for k, o in outputs.OUTPUTS.items() if o.curve and k in probe] == outs, path


def test_continuous_outputs_leave_out_indicators_and_candidates():
    names = ["energy_kJ", "energy_kJ:run-up", "capacity_exceeded", "fail:0:A", "margin:0:A", "max_deflection_m",
             "energy_from_nothing"]
    assert outputs.continuous(names) == ["energy_kJ", "max_deflection_m"]
    assert outputs.levels(names, {"ratings": [1.0], "capacity": [6.0]}) == {
        "energy_kJ": [1.0], "energy_kJ:run-up": [1.0], "capacity_exceeded": [0.5],
        "max_deflection_m": [6.0], "energy_from_nothing": [0.5]}


def test_the_ledger_outputs_are_the_ledgers_terms():
    # outputs.py lists the terms itself (the registry imports no physics): they must be stages.LEDGER's
    from flexbarrier.model.stages import LEDGER
    assert tuple(k[len("ledger_"):-len("_kJ")] for k in outputs.OUTPUTS if k.startswith("ledger_")) == LEDGER
