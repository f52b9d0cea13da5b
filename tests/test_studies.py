"""The studies run as scripts and agree with the report wherever no erratum is recorded."""

import runpy
import sys
from pathlib import Path

import pandas as pd
import pytest

#: Every study runs whole scripts: the full suite (CI) runs them, the edit-test loop does not.
pytestmark = pytest.mark.slow

STUDIES = Path(__file__).resolve().parents[1] / "studies"


def run_study(path, argv, monkeypatch):
    monkeypatch.setattr(sys, "argv", [str(path)] + [str(a) for a in argv])
    runpy.run_path(str(path), run_name="__main__")


def test_worked_examples(tmp_path, monkeypatch, capsys):
    run_study(STUDIES / "geo309_worked_examples" / "compare.py", ["--out", tmp_path], monkeypatch)
    table = pd.read_csv(tmp_path / "appendix_a_comparison.csv", keep_default_na=False)
    assert len(table) == 11
    # every disagreement with a printed value is a recorded erratum, and only those
    assert set(table.loc[table.agrees == False, "erratum"]) == {"E1", "E2", "E5", "E6"}  # noqa: E712
    assert "2,322" in capsys.readouterr().out


def test_appendix_b_quick(tmp_path, monkeypatch, capsys):
    run_study(STUDIES / "geo309_appendix_b" / "run.py", ["--out", tmp_path, "--quick"], monkeypatch)
    comp = pd.read_csv(tmp_path / "comparison.csv", dtype=str)
    assert len(comp) == 376 and (comp.agrees == "True").all()     # every printed cell of B1, B2
    conv = pd.read_csv(tmp_path / "convergence.csv")
    assert set(conv.scheme) == {"report", "trapezoid", "product"}
    assert (tmp_path / "convergence.png").stat().st_size > 10_000
    assert "376 of 376" in capsys.readouterr().out


def test_a2_probabilistic_quick(tmp_path, monkeypatch, capsys):
    import json
    run_study(STUDIES / "a2_probabilistic" / "run.py", ["--out", tmp_path, "--quick"], monkeypatch)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["nominal_energy_kJ"] == pytest.approx(2322.48, abs=0.01)   # A.2, eq. 6.13a
    assert summary["sobol"][0]["input"] == "velocity"
    for f in ("exceedance.png", "sobol_energy_kJ.png", "design_factors.png", "design_factors.csv", "selection.csv"):
        assert (tmp_path / f).exists()
    factors = pd.read_csv(tmp_path / "design_factors.csv")
    assert factors.design_factor.is_monotonic_increasing          # rarer target, larger factor


def test_velocity_dominance_quick(tmp_path, monkeypatch, capsys):
    run_study(STUDIES / "velocity_dominance" / "run.py", ["--out", tmp_path, "--quick"], monkeypatch)
    df = pd.read_csv(tmp_path / "sweep.csv")
    v = df[df.input == "velocity"].sort_values("velocity_cov")
    for held, g in v.groupby("held"):
        assert g.ST.is_monotonic_increasing, held            # more velocity scatter, more share
    assert (tmp_path / "velocity_dominance.png").exists()


def test_design_factors_quick(tmp_path, monkeypatch, capsys):
    run_study(STUDIES / "design_factors_hk" / "run.py", ["--out", tmp_path, "--quick"], monkeypatch)
    df = pd.read_csv(tmp_path / "design_factors.csv")
    ch = df[df.event == "channelised"]
    assert ch.nominal_kJ.iloc[0] == pytest.approx(2322.48, abs=0.01)       # A.2, eq. 6.13a
    assert (df.F > 1).all() and (tmp_path / "design_factors.png").exists()


def test_fidelity_ladder_quick(tmp_path, monkeypatch, capsys):
    import json
    run_study(STUDIES / "fidelity_ladder" / "run.py", ["--out", tmp_path, "--quick"], monkeypatch)
    ladder = pd.read_csv(tmp_path / "ladder.csv")
    assert list(ladder.level) == ["closed-form", "time-marching", "time-marching + surge", "dynamic (direct)",
                                  "dynamic (PCE)"]
    # every rung's cost per sample is recorded (compared in the README from the full run, not here:
    # at the quick run's sizes on a shared host the ordering of wall times is noise -- it failed once
    # with the closed forms at 6.4 us against time-marching's 3.2 us; timing is not a test's to judge)
    cost = ladder.set_index("level").cost_per_sample_ms
    assert all(cost[k] > 0 for k in ("closed-form", "time-marching", "dynamic (direct)"))
    # the README's findings, at the quick run's size: the static load (K ~ U(0.5, 1)) sets the
    # closed-form design force far above the impact force's ~300 kN; since issue 26 the static load
    # is paid from the deposit's potential, so the 3000 kJ brake barrier reaches its capacity in a
    # minority of the direct dynamic samples (it was 98.5 % when the load did unpaid work), and the
    # samples whose flow cannot pay for lifting its deposit are undefined, counted, never judged
    lv = ladder.set_index("level")
    assert lv.design_force_median_kN["closed-form"] > 1000.0
    assert 0.0 < lv.P_capacity_3000kJ_barrier["dynamic (direct)"] < 0.5
    assert lv.undefined_samples["dynamic (direct)"] > 0
    # and a PCE cannot be fitted across those undefined samples: the rung says so instead of a number
    assert lv.samples["dynamic (PCE)"] == 0 and "undefined in" in lv.not_run["dynamic (PCE)"]
    tail = json.loads((tmp_path / "tail_check.json").read_text())
    assert "not fitted" in tail["not_run"]
    for f in ("ladder.png", "exceedance.png", "surrogate.csv", "selection.csv", "summary.json"):
        assert (tmp_path / f).exists()


def test_validation_table_is_regenerated(tmp_path, monkeypatch, capsys):
    """studies/validation: the committed table is the script's output, not a hand-written one."""
    run_study(STUDIES / "validation" / "run.py", ["--out", tmp_path, "--quick"], monkeypatch)
    committed = STUDIES / "validation" / "results" / "comparison.md"
    assert (tmp_path / "comparison.md").read_text() == committed.read_text()
    comp = pd.read_csv(tmp_path / "comparison.csv", dtype=str)
    # each comparison states what it divides by; a default calibrated on a case is never "agrees" there
    assert comp["ratio_basis"].str.len().gt(0).all()
    assert comp.loc[comp.case.isin(["V6"]) & comp.comparison.str.contains("hydrostatic"), "verdict"].str.startswith(
        "calibrated on").all()
    # the closed-form share is E_B / (1/2 rho V U0^2) = 2,322.5 / 21,870 kJ at A.2 (eq. 6.13a)
    row = comp[(comp.case == "V3b") & (comp.rung == "closed-form")].iloc[0]
    assert float(row.predicted) == pytest.approx(100 * 2322.48 / 21870.0, abs=0.05)
    assert (tmp_path / "validation.png").stat().st_size > 10_000


def test_section4_quick(tmp_path, monkeypatch, capsys, yade):
    run_study(STUDIES / "geo309_section4" / "run.py", ["--out", tmp_path, "--quick"], monkeypatch)
    res = pd.read_csv(tmp_path / "results.csv")
    assert set(res.material) == {"viscous", "frictional"}
    assert res.peak_force_kN.gt(0).all() and (tmp_path / "mechanisms.png").stat().st_size > 10_000


@pytest.mark.slow
def test_rare_events_quick(tmp_path, monkeypatch, capsys):
    """studies/rare_events at small size: every method gives a design factor at beta = 3.09 that
    agrees with plain Monte Carlo's interval (10^6 samples resolve 10^-3), and subset simulation
    costs two orders of magnitude fewer runs."""
    import json
    run_study(STUDIES / "rare_events" / "run.py", ["--out", tmp_path, "--quick"], monkeypatch)
    fac = pd.read_csv(tmp_path / "design_factors.csv")
    at = fac[fac.beta == 3.09].set_index("method")
    lo, hi = at.loc["Monte Carlo", "F_ci_low"], at.loc["Monte Carlo", "F_ci_high"]
    for m in ("randomised QMC (Sobol)", "subset simulation"):
        assert at.loc[m, "F_ci_low"] <= hi and lo <= at.loc[m, "F_ci_high"], m
    cost = json.loads((tmp_path / "summary.json").read_text())["cost"]
    assert cost["subset simulation"]["model_runs"] * 50 < cost["Monte Carlo"]["model_runs"]
    assert (tmp_path / "rare_events.png").exists() and (tmp_path / "curve.csv").exists()


def test_risk_hk_example_reproduces_its_summary_and_readme(tmp_path, monkeypatch, capsys):
    """studies/risk_hk_example: the committed summary.json is the script's output (same seed, same
    numbers), and its README quotes that summary."""
    import json
    import math
    folder = STUDIES / "risk_hk_example"
    committed = json.loads((folder / "summary.json").read_text())
    run_study(folder / "run.py", ["--out", tmp_path], monkeypatch)
    fresh = json.loads((tmp_path / "summary.json").read_text())
    assert fresh["first_line"] == committed["first_line"]
    assert fresh["risk_selected"] == committed["risk_selected"] and fresh["tail_selected"] == committed["tail_selected"]
    for name, c in committed["candidates"].items():
        assert math.isclose(fresh["candidates"][name]["failure_rate"], c["failure_rate"], rel_tol=1e-9)
    readme = (folder / "README.md").read_text()
    assert committed["first_line"] in readme
    for name, c in committed["candidates"].items():
        lo, hi = c["failure_rate_ci"]
        row = f"| {name} | {c['failure_rate']:.3g} [{lo:.3g}, {hi:.3g}] | {c['p_fail_design_event']:.3f} |"
        assert row in readme, row
    assert committed["design_event_selected"] is None and "finds *no* product" in readme
