"""The studies run as scripts and agree with the report wherever no erratum is recorded."""

import runpy
import sys
from pathlib import Path

import pandas as pd
import pytest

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
