"""`flexbarrier assess` through a runner: table, JSON keys, sheet, and every bad-input class."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from flexbarrier.cli import main

EXAMPLE = Path(__file__).resolve().parents[2] / "flexbarrier" / "examples" / "a2.toml"


def run(argv, capsys):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_table(capsys):
    code, out, err = run(["assess", EXAMPLE], capsys)
    assert code == 0 and err == ""
    assert "pile-up-lo2000" in out and "2,322.5" in out and "run-up" in out
    assert "governing (*): pile-up-lo2000" in out
    assert "energy height U0^2/2g = 4.13 m" in out


def test_json_keys_and_values(capsys):
    code, out, _ = run(["assess", EXAMPLE, "--json"], capsys)
    doc = json.loads(out)
    assert code == 0
    assert {"mechanisms", "governing", "energy_height_m"} <= set(doc)
    for rec in doc["mechanisms"]:
        assert {"mechanism", "energy_kJ", "duration_s", "runup_height_m", "limited_by"} <= set(rec)
    by_id = {r["mechanism"]: r for r in doc["mechanisms"]}
    assert by_id["pile-up-lo2000"]["runup_height_m"] is None
    assert round(by_id["run-up"]["energy_kJ"]) == 799           # A.2, eq. 6.19
    assert doc["governing"] == by_id["pile-up-lo2000"]
    assert round(doc["energy_height_m"], 1) == 4.1               # A.2 "Run-up height"


def test_sheet(tmp_path, capsys):
    sheet = tmp_path / "a2.md"
    code, out, _ = run(["assess", EXAMPLE, "--sheet", sheet], capsys)
    text = sheet.read_text()
    assert code == 0 and "calculation sheet written" in out
    assert "eq. 6.11a" in text and "eq. 6.13a" in text and "eq. 6.17" in text
    assert "T_s = gamma U0 / ((mu cos(theta) - sin(theta)) g)" in text
    assert "= 4.72 s" in text.replace("4.720 s", "4.72 s")
    assert "E_B = 2,322.5 kJ" in text and "Limit: no limit bound the result." in text
    assert "rockfall" in text          # the rating caveat of Sections 3 and 8


def scene_file(tmp_path, body):
    p = tmp_path / "scene.toml"
    p.write_text(body)
    return p


GOOD = """[debris]
volume = {volume}
density = {density}
velocity = 9.0
depth = 0.5
discharge = 13.5
{extra_debris}
[site]
basal_friction_angle = {phi}
deposit_angle = 11.0
{extra}
"""


def make(tmp_path, volume=300.0, density=1800.0, phi=11.0, extra="", extra_debris=""):
    return scene_file(tmp_path, GOOD.format(volume=volume, density=density, phi=phi,
                                            extra=extra, extra_debris=extra_debris))


@pytest.mark.parametrize("kwargs, message", [
    (dict(volume=-300.0), "debris.volume: must be > 0 m^3, got -300.0"),
    (dict(phi=120.0), "site.basal_friction_angle: must be within [0, 90) degrees, got 120.0"),
    (dict(density=1.8), "1.8 Mg/m^3 = 1800 kg/m^3"),
    (dict(extra_debris="width = 10.0"), "debris.discharge: must equal velocity x depth x width within 1 %"),
    (dict(extra="frction = 3"), "site.frction: unknown key"),
    (dict(extra="[model]\nmechanisms = ['pileup']"), "model.mechanisms: unknown mechanism id"),
])
def test_bad_input_one_line_exit_2(tmp_path, capsys, kwargs, message):
    sheet = tmp_path / "sheet.md"
    code, out, err = run(["assess", make(tmp_path, **kwargs), "--sheet", sheet], capsys)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and message in err and err.startswith("flexbarrier: error: ")
    assert not sheet.exists() and not list(tmp_path.glob("*.part"))   # nothing half-written


def test_missing_file_and_bad_toml(tmp_path, capsys):
    code, _, err = run(["assess", tmp_path / "none.toml"], capsys)
    assert code == 2 and "file not found" in err and err.count("\n") == 1
    code, _, err = run(["assess", scene_file(tmp_path, "[debris\n")], capsys)
    assert code == 2 and "invalid TOML" in err


def test_subprocess_no_traceback_and_debug(tmp_path):
    bad = make(tmp_path, volume=-1.0)
    proc = subprocess.run([sys.executable, "-m", "flexbarrier", "assess", str(bad)],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.strip() == "flexbarrier: error: debris.volume: must be > 0 m^3, got -1.0"
    proc = subprocess.run([sys.executable, "-m", "flexbarrier", "--debug", "assess", str(bad)],
                          capture_output=True, text=True)
    assert proc.returncode != 0 and "Traceback" in proc.stderr


def test_usage_error_exit_2(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["assess"])
    assert exc.value.code == 2


@pytest.mark.slow
def test_sheet_at_the_dynamic_level_says_what_each_number_is(tmp_path, capsys):
    """Issue 14, items 6-7: the documented dynamic example crashed the sheet, and a marched or
    dynamic result was printed under the closed form's derivation as if it were its result."""
    sheet = tmp_path / "a2_dynamic.md"
    code, out, err = run(["assess", EXAMPLE.with_name("a2_dynamic.toml"), "--sheet", sheet], capsys)
    assert code == 0, err
    text = sheet.read_text()
    pile = text.split("## ")[2]                      # the first mechanism: pile-up (Lo), dynamic
    # E_B stays the closed form (issue 16: like with like), the barrier work is its own line
    assert "Impact energy: **E_B = 2,322.5 kJ**" in pile and "Barrier work (Section 7 model" in pile
    runup = [s for s in text.split("## ") if "`run-up`" in s][0]   # closed form at this level
    assert "shown for reference" not in runup and "Impact energy: **E_B" in runup and "Barrier work" not in runup


def test_sheet_at_the_time_marching_level(tmp_path, capsys):
    scene = tmp_path / "s.toml"
    scene.write_text(EXAMPLE.read_text().replace("[model]", "[model]\nfidelity = \"time-marching\""))
    sheet = tmp_path / "s.md"
    code, _, err = run(["assess", scene, "--sheet", sheet], capsys)
    assert code == 0, err
    assert sheet.read_text().count("Impact energy (the time-marching solution (Appendix B) with constant inflow") == 3


def test_assess_and_help_import_no_heavy_library():
    """Issue 12: `flexbarrier --help` and `assess` import no pandas, scipy, numba or matplotlib (a CLI
    flag's choices read from [analysis] once pulled the engine, and pandas with it, into assess).
    Checked in a fresh interpreter by what it has loaded, not by a timing."""
    import subprocess
    import sys
    code = ("import sys, contextlib, io\n"
            "import flexbarrier.cli as c\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            "    c.main(['assess', 'flexbarrier/examples/a2.toml'])\n"
            "    try:\n"
            "        c.main(['--help'])\n"
            "    except SystemExit:\n"
            "        pass\n"
            "print(sorted(m for m in ('pandas', 'scipy', 'numba', 'matplotlib', 'sklearn', 'reliability.montecarlo')"
            " if m in sys.modules))\n")
    out = subprocess.run([sys.executable, "-c", code], cwd=Path(__file__).resolve().parents[2], capture_output=True,
                         text=True, check=True).stdout.strip().splitlines()[-1]
    assert out == "[]", out


@pytest.mark.slow
def test_simulate_without_tables_imports_no_pandas(tmp_path):
    """Issue 12: `simulate` that writes no table (no --out) needs no pandas or matplotlib; with --out
    it writes them (and imports both)."""
    code = ("import sys, contextlib, io\n"
            "import flexbarrier.cli as c\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            "    c.main(['simulate', 'studies/a2_probabilistic/a2_study.toml', '--samples', '2000'] + sys.argv[1:])\n"
            "print(sorted(m for m in ('pandas', 'matplotlib') if m in sys.modules))\n")
    root = Path(__file__).resolve().parents[2]
    without = subprocess.run([sys.executable, "-c", code], cwd=root, capture_output=True, text=True, check=True)
    assert without.stdout.strip().splitlines()[-1] == "[]", without.stdout
    with_out = subprocess.run([sys.executable, "-c", code, "--out", str(tmp_path)], cwd=root, capture_output=True,
                              text=True, check=True)
    assert with_out.stdout.strip().splitlines()[-1] == "['matplotlib', 'pandas']", with_out.stdout
    assert (tmp_path / "exceedance.csv").exists()
