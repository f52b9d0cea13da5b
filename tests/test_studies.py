"""The studies run as scripts and agree with the report wherever no erratum is recorded."""

import runpy
import sys
from pathlib import Path

import pandas as pd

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
