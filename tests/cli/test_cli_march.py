"""`flexbarrier march` through a runner: the B1/B2 tables, JSON keys, CSV, bad input."""

import csv
import json
from pathlib import Path

import pytest

from flexbarrier.cli import main

EX = Path(__file__).resolve().parents[2] / "flexbarrier" / "examples"


def run(argv, capsys):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_table_b1(capsys):
    code, out, _ = run(["march", EX / "a2.toml", "--mechanism", "pile-up-lo2000", "--dt", "0.2",
                        "--t-max", "7", "--scheme", "report"], capsys)
    assert code == 0
    # Table B1 rows 4.80 and 7.00 (energy 2321.81 and 1780.40 kJ, design 2321.81 kJ)
    assert "4.80" in out and "2321.81" in out and "1780.40" in out
    assert "design energy 2,321.81 kJ at t = 4.800 s" in out and "status: complete" in out


def test_json_and_csv(tmp_path, capsys):
    csv_file = tmp_path / "b2.csv"
    code, out, _ = run(["march", EX / "a2_no_ramp_friction.toml", "--mechanism", "run-up", "--dt", "0.5",
                        "--t-max", "15.5", "--scheme", "report", "--json", "--csv", csv_file], capsys)
    doc = json.loads(out)
    assert code == 0
    assert {"mechanism", "dt_s", "rows", "design_energy_kJ", "duration_s", "status"} <= set(doc)
    assert doc["dt_s"] == 0.5 and doc["status"] == "complete"
    assert {"time_s", "energy_kJ"} <= set(doc["rows"][0])
    assert round(doc["design_energy_kJ"]) == 3466          # Table B2 final total
    with open(csv_file) as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 32 and round(float(rows[1]["impact_velocity_m_s"]), 2) == 7.92   # B2 row 0.5 s


def test_hydrograph_and_warning(capsys):
    code, out, err = run(["march", EX / "a2.toml", "--mechanism", "run-up", "--dt", "0.1", "--t-max", "15",
                          "--hydrograph", EX / "surge.csv"], capsys)
    assert code == 0 and "hydrograph" in out
    assert err.startswith("flexbarrier: warning: the scene volume and the hydrograph")


def test_t_max_reached_is_said(capsys):
    code, out, _ = run(["march", EX / "a2.toml", "--mechanism", "pile-up-lo2000", "--dt", "0.2",
                        "--t-max", "3"], capsys)
    assert code == 0 and "status: t_max reached" in out and "increase t_max" in out


@pytest.mark.parametrize("extra, message", [
    (["--dt", "-0.2", "--t-max", "7"], "--dt: must be > 0 s, got -0.2"),
    (["--dt", "0.2", "--t-max", "0"], "--t-max: must be > 0 s, got 0.0"),
    (["--dt", "0.2", "--t-max", "7", "--hydrograph", "missing.csv"], "missing.csv: file not found"),
])
def test_bad_input(tmp_path, capsys, extra, message):
    csv_file = tmp_path / "rows.csv"
    code, out, err = run(["march", EX / "a2.toml", "--mechanism", "run-up", "--csv", csv_file] + extra, capsys)
    assert code == 2 and out == "" and message in err and err.count("\n") == 1
    assert not csv_file.exists()


def test_bad_hydrograph_file(tmp_path, capsys):
    bad = tmp_path / "h.csv"
    bad.write_text("time_s,velocity,depth,discharge\n0,9,0.5,13\n2,9,-1,13\n")
    code, _, err = run(["march", EX / "a2.toml", "--mechanism", "run-up", "--dt", "0.1", "--t-max", "5",
                        "--hydrograph", bad], capsys)
    assert code == 2 and "hydrograph.depth: must be >= 0 (row 2), got -1.0" in err


def test_unknown_mechanism_is_usage_error(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["march", str(EX / "a2.toml"), "--mechanism", "lumped-mass", "--dt", "1", "--t-max", "2"])
    assert exc.value.code == 2
