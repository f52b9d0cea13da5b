"""Bad input gets one line naming the field, the rule and the value, a non-zero exit, no
traceback and nothing written (issue 14): one table of cases, run through the command line."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from flexbarrier.cli import main

DATA = Path(__file__).resolve().parents[1] / "data"
STUDY = DATA / "study_product.toml"


def run(argv, capsys):
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exc:     # argparse's own one-line errors
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


#: (catalogue text or bytes, what the one line must say)
CATALOGUES = [
    ("name,energy_rating_kJ\nbig,inf\n", "energy_rating_kJ, row 2: must be a finite number > 0, got 'inf'"),
    ("name,energy_rating_kJ\nbig,nan\n", "energy_rating_kJ, row 2: must be a finite number > 0, got 'nan'"),
    ("name,energy_rating_kJ\nbig,-5\n", "energy_rating_kJ, row 2: must be a finite number > 0, got '-5'"),
    ("name,energy_rating_kJ\n ,3000\n", "name, row 2: must not be blank"),
    ("name,energy_rating_kJ\nbig,3000,5\n", "row 2: must have 2 cells like the header, got 3"),
    ("name,energy_rating_kJ,height_m\nA,3000,5\nA,3000,5\n", "row 3: repeats row 2 (same name and height)"),
    ("name,energy_rating_kJ,heigth_m\nA,3000,5\n", "column 'heigth_m': unknown column"),
    ("name,energy_rating_kJ,name\nA,3000,B\n", "column 'name': appears twice"),
    ("name,energy_rating_kJ\n".encode() + "Gaspé,3000\n".encode("latin-1"), "is not UTF-8 text"),
]


@pytest.mark.parametrize("text, message", CATALOGUES)
def test_bad_catalogue_one_line(tmp_path, capsys, text, message):
    cat = tmp_path / "cat.csv"
    cat.write_bytes(text if isinstance(text, bytes) else text.encode())
    out_dir = tmp_path / "out"
    code, out, err = run(["select", STUDY, "--target", "1e-2", "--catalogue", cat, "--out", out_dir], capsys)
    assert code == 2 and message in err, err
    assert err.count("\n") == 1 and "Traceback" not in err and out == ""
    assert not out_dir.exists()


@pytest.mark.parametrize("argv, message", [
    (["select", STUDY, "--open-rating", "nan"], "--open-rating: must be a finite number > 0, got 'nan'"),
    (["select", STUDY, "--open-rating", "inf"], "--open-rating: must be a finite number > 0, got 'inf'"),
    (["select", STUDY, "--open-rating", "-5"], "--open-rating: must be a finite number > 0, got '-5'"),
    (["simulate", STUDY, "--samples", "0"], "--samples: must be a whole number >= 1, got '0'"),
    (["simulate", STUDY, "--samples", "many"], "--samples: must be a whole number >= 1, got 'many'"),
    (["simulate", STUDY, "--samples", "1.5e3"], None),
    (["simulate", STUDY, "--samples", "2.5"], "--samples: must be a whole number >= 1, got '2.5'"),
    (["simulate", STUDY, "--seed", "-5"], "--seed: must be a whole number >= 0, got '-5'"),
    (["calibrate", STUDY, "--target", "nan"], "--target: must be a finite number, got 'nan'"),
])
def test_bad_flags_one_line(capsys, argv, message):
    code, out, err = run(argv + ["--json"], capsys)
    if message is None:   # 1e6 notation is a sample count
        assert code == 0 and json.loads(out)["samples"] == 1500
        return
    assert code == 2 and message in err, err
    assert err.count("\n") == 1 and "Traceback" not in err and out == ""


def test_a_byte_order_mark_is_read(tmp_path, capsys):
    """Spreadsheets write a UTF-8 byte-order mark before the header; it is not part of 'name'."""
    cat = tmp_path / "cat.csv"
    cat.write_bytes("\ufeffname,energy_rating_kJ\nhuge,1e9\n".encode("utf-8"))
    code, out, err = run(["select", STUDY, "--json", "--target", "1e-2", "--catalogue", cat], capsys)
    assert code == 0, err
    assert json.loads(out)["selected"]["name"] == "huge"


# ---------------------------------------------------------------- [analysis] and [correlation]
from flexbarrier.analysis import _SCHEMA  # noqa: E402  (the schema the cases are generated from)

#: A value of the wrong kind for each kind of key, and one that breaks each key's range.
_WRONG = {int: ["many", 3.7, -1, True], str: [3, "nonsense"], tuple: [0.5, ["x"], []]}


def _analysis_cases():
    cases = []
    for key in _SCHEMA:
        if key == "max_flow_width_m":
            cases += [(key, 0.0), (key, -1.0), (key, "x"), (key, True)]
            continue
        if key == "subset_p0":
            cases += [(key, 0.0), (key, 1.0), (key, "x"), (key, 0.3)]   # 0.3 x 10^4: 3,000 chains; 10^4 % 3,000
            continue
        kind = tuple if key in ("energy_levels_kJ", "force_levels_kN", "target_probabilities") else (
            str if key in ("sampler", "overtopping_height", "surrogate", "method", "surrogate_fit") else int)
        for bad in _WRONG[kind]:
            cases.append((key, bad))
    cases += [("samples", 0), ("block", 0), ("replicates", 1), ("target_probabilities", [0.0]),
              ("target_probabilities", [1.5]), ("energy_levels_kJ", [-5.0]), ("force_levels_kN", [0.0]),
              ("surrogate", "gp"),
              ("sampler", "quasi")]
    return cases


def _toml(value):
    return json.dumps(value)    # JSON scalars and lists are TOML values too


@pytest.mark.parametrize("key, bad", _analysis_cases())
def test_every_analysis_key_refuses_a_bad_value_in_one_line(tmp_path, capsys, key, bad):
    # the study's own line for the key is dropped, the bad one put first in [analysis]
    lines = [line for line in STUDY.read_text().splitlines() if not line.startswith(f"{key} =")]
    text = "\n".join(lines).replace("[analysis]", f"[analysis]\n{key} = {_toml(bad)}", 1)
    f = tmp_path / "s.toml"
    f.write_text(text)
    out_dir = tmp_path / "out"
    code, out, err = run(["simulate", f, "--out", out_dir], capsys)
    assert code == 2 and f"analysis.{key}:" in err and err.count("\n") == 1 and "Traceback" not in err, err
    assert out == "" and not out_dir.exists()


def test_unknown_analysis_key_names_the_nearest(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text(STUDY.read_text().replace("[analysis]", "[analysis]\nsampels = 10"))
    code, _, err = run(["simulate", f], capsys)
    assert code == 2 and "analysis.sampels: unknown key (did you mean 'samples'?)" in err


def test_a_whole_float_sample_count_is_a_count():
    from flexbarrier.analysis import AnalysisSettings
    assert AnalysisSettings.from_dict({"samples": 1e6}).samples == 1_000_000


@pytest.mark.parametrize("value", ['"high"', "true", "nan"])
def test_a_correlation_must_be_a_number(tmp_path, capsys, value):
    f = tmp_path / "s.toml"
    f.write_text(STUDY.read_text() + f"\n[correlation.velocity]\npressure_coefficient = {value}\n")
    code, _, err = run(["simulate", f], capsys)
    assert code == 2 and "correlation.velocity.pressure_coefficient: must be a number" in err, err


@pytest.mark.parametrize("table, message", [
    ("[correlation.velocity]\npressure_coefficient = 1.5\n", "correlation.velocity.pressure_coefficient: must be "
                                                            "within (-1, 1) between two inputs, got 1.5"),
    ("[correlation.velocity]\npressure_coefficient = -1.0\n", "correlation.velocity.pressure_coefficient: must be "
                                                             "within (-1, 1) between two inputs, got -1.0"),
    ("[correlation.velocity]\ndepth = 0.5\n", "correlation.velocity.depth: 'depth' is not marked uncertain"),
    ("[correlation.volume]\nvelocity = 0.5\n", "correlation.volume.velocity: 'volume' is not marked uncertain"),
    ("[correlation]\nvelocity = 0.5\n", "correlation.velocity: must be a table of correlations"),
    ("[correlation]\nkind = \"pearson\"\n[correlation.velocity]\npressure_coefficient = 0.5\n",
     "correlation.kind"),
])
def test_a_correlation_breaking_a_rule_is_one_line(tmp_path, capsys, table, message):
    """[correlation]: a number within (-1, 1), between inputs marked uncertain, in a table per input,
    of a known kind; one line naming the pair, nothing written."""
    f = tmp_path / "s.toml"
    f.write_text(STUDY.read_text() + "\n" + table)
    out_dir = tmp_path / "out"
    code, out, err = run(["simulate", f, "--out", out_dir], capsys)
    assert code == 2 and message in err and err.count("\n") == 1 and "Traceback" not in err, err
    assert out == "" and not out_dir.exists()


# ---------------------------------------------------------------- interruptions
def _as_at_a_terminal():
    """``preexec_fn`` of a job a test interrupts: SIGINT at its default, as at a terminal. A shell
    starts a background job (``.ci/run &``) with SIGINT ignored, and Python then installs no
    KeyboardInterrupt handler: the job would rightly ignore the test's Ctrl-C."""
    import signal
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _children(pid):
    import subprocess
    out = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout
    return [int(p) for p in out.split()]


@pytest.mark.slow
@pytest.mark.parametrize("sig", ["SIGTERM", "SIGINT"])
def test_a_signal_stops_a_parallel_job_in_one_line_and_leaves_no_worker(tmp_path, sig):
    """Issue 14, item 14: SIGTERM left both workers computing, re-parented to init; Ctrl-C gave a
    30-line KeyboardInterrupt."""
    import signal
    import subprocess
    import sys
    import time
    out_dir = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "flexbarrier", "simulate", str(STUDY), "--samples", "5e7",
                             "--workers", "2", "--out", str(out_dir)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=_as_at_a_terminal)
    workers = []
    for _ in range(200):               # wait until the pool has started its workers
        workers = [w for c in _children(proc.pid) for w in [c, *_children(c)]]
        if len(workers) >= 2:
            break
        time.sleep(0.05)
    assert len(workers) >= 2, "the pool never started"
    time.sleep(0.5)
    proc.send_signal(getattr(signal, sig))
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and err.strip().startswith("flexbarrier: interrupted"), err
    assert err.strip().count("\n") == 0 and "Traceback" not in err
    time.sleep(0.5)
    assert not _running(workers), f"workers still running: {_running(workers)}"
    assert not (out_dir / "exceedance.png").exists()


def _running(pids):
    """The processes among ``pids`` still running (a zombie has ended)."""
    alive = []
    for w in pids:
        try:
            with open(f"/proc/{w}/stat") as fh:
                if fh.read().split()[2] != "Z":
                    alive.append(w)
        except FileNotFoundError:
            pass
    return alive


@pytest.mark.slow
def test_sigkill_of_a_parallel_job_leaves_no_worker(tmp_path):
    """Issue 28 (K02): SIGKILL of a --workers 2 run left both workers alive, sleeping, 30 s later:
    a worker now ends with its parent (Linux PR_SET_PDEATHSIG)."""
    import signal
    import subprocess
    import sys
    import time
    proc = subprocess.Popen([sys.executable, "-m", "flexbarrier", "simulate", str(STUDY), "--samples", "5e7",
                             "--workers", "2", "--yes", "--out", str(tmp_path / "out")],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    workers = []
    for _ in range(300):
        workers = [w for c in _children(proc.pid) for w in [c, *_children(c)]]
        if len(workers) >= 2:
            break
        time.sleep(0.05)
    assert len(workers) >= 2, "the pool never started"
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    for _ in range(50):                # within 5 s
        if not _running(workers):
            break
        time.sleep(0.1)
    assert not _running(workers), f"workers left after SIGKILL: {_running(workers)}"


# ---------------------------------------------------------------- the scene, from its schema
from flexbarrier.scene import _OBJECT_FIELDS, SCENE_KEYS  # noqa: E402  (the schema the cases come from)

#: A scene that reads every numeric key (a parametric barrier curve with its mass and damping, so
#: the dynamic rung's keys are read too), as TOML tables.
_SCENE = {"debris": {"volume": 300.0, "density": 1800.0, "velocity": 9.0, "depth": 0.5, "width": 3.0},
          "site": {"basal_friction_angle": 11.0, "ramp_friction_angle": 11.0, "deposit_angle": 11.0,
                   "path_angle": 0.0},
          "barrier": {"height": 5.0, "width": 3.0, "curve": "brake", "energy_rating_kJ": 3000.0,
                      "max_deflection": 6.0, "mass": 2000.0, "damping": 2.0e4},
          "model": {"pressure_coefficient": 1.0, "wartmann_duration": 4.0, "time_step": 0.05, "duration": 600.0,
                    "earth_pressure_coefficient": 1.0}}
#: The rules every numeric key of a scene has: a number (not a string or a boolean), finite, and
#: within its range (nothing the scene reads may be negative: volumes, densities, speeds, depths,
#: widths and heights, masses and times are positive, the angles are measured from the
#: horizontal within [0, 90) deg, the coefficients are positive).
_SCENE_BAD = [("type", '"abc"'), ("type", "true"), ("finite", "nan"), ("finite", "inf"), ("range", "-1.0")]


def _scene_cases():
    numeric = [(t, k) for t, keys in SCENE_KEYS.items() for k, canon in keys.items()
               if canon not in _OBJECT_FIELDS and canon not in ("hydrograph", "barrier_curve")]
    cases = [(t, k, rule, v) for t, k in numeric for rule, v in _SCENE_BAD]
    cases += [(t, "nonsense_key", "unknown key", "1.0") for t in SCENE_KEYS]
    cases += [("model", "mechanisms", "type", '"pile-up"'), ("model", "mechanisms", "unknown id", '["pileup"]'),
              ("model", "fidelity", "choice", '"exact"'), ("model", "static_load", "choice", '"wet"'),
              ("model", "mechanism_rule", "choice", '"vote"'), ("barrier", "curve", "choice", '"springy"')]
    return cases


def _scene_toml(table, key, value):
    lines = []
    for t, content in _SCENE.items():
        lines.append(f"[{t}]")
        lines += [f"{k} = {json.dumps(v)}" for k, v in content.items() if not (t == table and k == key)]
        if t == table:
            lines.append(f"{key} = {value}")
    if table == "debris" and key == "discharge":
        lines.remove("width = 3.0")          # discharge or width: the bad discharge is then the one read
    return "\n".join(lines) + "\n"


def test_the_scene_cases_cover_every_numeric_key():
    """The table below is generated from SCENE_KEYS: a key added to the schema is tested by it."""
    keys = {(t, k) for t, k, _, _ in _scene_cases()}
    for t, content in SCENE_KEYS.items():
        for k, canon in content.items():
            if canon not in _OBJECT_FIELDS and canon not in ("hydrograph", "barrier_curve"):
                assert (t, k) in keys


@pytest.mark.parametrize("table, key, rule, value", _scene_cases())
def test_every_scene_key_refuses_a_bad_value_in_one_line(tmp_path, capsys, table, key, rule, value):
    f = tmp_path / "scene.toml"
    f.write_text(_scene_toml(table, key, value))
    sheet = tmp_path / "sheet.md"
    code, out, err = run(["assess", f, "--sheet", sheet], capsys)
    assert code == 2 and f"{table}.{key}" in err and err.count("\n") == 1 and "Traceback" not in err, (rule, err)
    assert out == "" and not sheet.exists()


def test_the_scene_the_cases_break_is_itself_good(tmp_path, capsys):
    f = tmp_path / "scene.toml"
    f.write_text(_scene_toml("model", "duration", "600.0"))
    code, out, err = run(["assess", f, "--json"], capsys)
    assert code == 0 and err == "" and json.loads(out)["fidelity"]["level"] == "dynamic"


# ---------------------------------------------------------------- the sites CSV of simulate --sites
SITES = [
    ("site,velocity\nA,abc\n", "sites: velocity, A: must be a number, got 'abc'"),
    ("site,velocity\nA,nan\n", "sites: velocity, A: must be a finite number, got 'nan'"),
    ("site,velocity\nA,inf\n", "sites: velocity, A: must be a finite number, got 'inf'"),
    ("site,velocity\nA,-9\n", "sites: A: debris.velocity: must be >= 0 m/s, got -9.0"),
    ("site,velocity\n ,9\n", "sites: site, row 2: must not be blank"),
    ("site,velocity\nA,9\nA,8\n", "sites: site, row 3: repeats row 2 (each site once), got 'A'"),
    ("site,velocity\nA,9,3\n", "row 2: must have 2 cells like the header, got 3"),
    ("site,speed\nA,9\n", "sites: column 'speed': is not a scene input"),
    ("site,velocity,velocity\nA,9,8\n", "column 'velocity': appears twice"),
    ("site,velocity\n", "has no sites"),
]


@pytest.mark.parametrize("text, message", SITES)
def test_bad_sites_one_line(tmp_path, capsys, text, message):
    sites = tmp_path / "sites.csv"
    sites.write_text(text)
    out_dir = tmp_path / "out"
    code, out, err = run(["simulate", STUDY, "--sites", sites, "--samples", "1000", "--out", out_dir], capsys)
    assert code == 2 and message in err, err
    assert err.count("\n") == 1 and "Traceback" not in err and out == ""
    assert not out_dir.exists()


# ---------------------------------------------------------------- [uncertain.NAME], from its schema
from reliability.distributions import PARAMETERS  # noqa: E402  (the schema the cases come from)

#: A good spec of the velocity [m/s] for every distribution family (within its [0, inf) support).
_GOOD = {"normal": {"mean": 9.0, "std": 1.0}, "lognormal": {"mean": 9.0, "std": 1.35},
         "uniform": {"lower": 6.0, "upper": 12.0}, "triangular": {"lower": 6.0, "mode": 9.0, "upper": 12.0},
         "truncated-normal": {"mean": 9.0, "std": 2.0, "lower": 5.0, "upper": 13.0},
         "gumbel": {"mean": 9.0, "std": 1.0}, "beta": {"alpha": 2.0, "beta": 3.0, "lower": 5.0, "upper": 13.0},
         "fixed": {"value": 9.0}}
#: Each family's range rules, as a parameter set to a value that breaks one.
_RANGE = {"normal": [("std", -1.0)], "lognormal": [("std", 0.0), ("mean", -9.0)], "uniform": [("upper", 5.0)],
          "triangular": [("upper", 5.0), ("mode", 20.0)], "truncated-normal": [("std", -1.0), ("upper", 4.0)],
          "gumbel": [("std", -1.0)], "beta": [("alpha", 0.0), ("beta", -1.0), ("upper", 4.0)], "fixed": []}


def _uncertain_cases():
    assert set(_GOOD) == set(PARAMETERS)           # a family added to the schema needs a good spec here
    cases = []
    for kind, keys in PARAMETERS.items():
        for key in keys:
            cases += [(kind, {key: v}, f"uncertain.velocity.{key}") for v in ('"abc"', "true", "nan", "inf")]
            cases.append((kind, {key: None}, f"uncertain.velocity.{key}: is required for {kind}"))
        cases += [(kind, {k: json.dumps(v)}, f"uncertain.velocity.{k}") for k, v in _RANGE[kind]]
        cases.append((kind, {"shape": "1.0"}, f"uncertain.velocity.shape: not a parameter of {kind}"))
    cases.append(("weibull", {}, "uncertain.velocity.distribution: unknown distribution"))
    return cases


@pytest.mark.parametrize("kind, change, message", _uncertain_cases())
def test_every_distribution_parameter_refuses_a_bad_value_in_one_line(tmp_path, capsys, kind, change, message):
    spec = {k: json.dumps(v) for k, v in _GOOD.get(kind, {}).items()}
    for k, v in change.items():
        if v is None:
            spec.pop(k)
        else:
            spec[k] = v
    block = f'[uncertain.velocity]\ndistribution = "{kind}"\n' + "".join(f"{k} = {v}\n" for k, v in spec.items())
    text = STUDY.read_text()
    start = text.index("[uncertain.velocity]")
    end = text.index("[uncertain.pressure_coefficient]")
    f = tmp_path / "s.toml"
    f.write_text(text[:start] + block + "\n" + text[end:])
    out_dir = tmp_path / "out"
    code, out, err = run(["simulate", f, "--samples", "1000", "--out", out_dir], capsys)
    assert code == 2 and message in err and err.count("\n") == 1 and "Traceback" not in err, err
    assert out == "" and not out_dir.exists()


def test_every_good_distribution_spec_runs(tmp_path, capsys):
    """The good specs above are good: the cases test the rule they break, not a broken base."""
    text = STUDY.read_text()
    start, end = text.index("[uncertain.velocity]"), text.index("[uncertain.pressure_coefficient]")
    for kind, spec in _GOOD.items():
        block = f'[uncertain.velocity]\ndistribution = "{kind}"\n' + "".join(f"{k} = {v}\n" for k, v in spec.items())
        f = tmp_path / f"{kind}.toml"
        f.write_text(text[:start] + block + "\n" + text[end:])
        code, out, err = run(["simulate", f, "--samples", "1000", "--json"], capsys)
        if kind in ("normal", "gumbel"):   # unbounded below: no input of a scene may go negative
            assert code == 2 and "uncertain.velocity: support must lie within [0, inf]" in err, (kind, err)
        else:
            assert code == 0, (kind, err)


A2_STUDY = Path(__file__).resolve().parents[2] / "studies" / "a2_probabilistic" / "a2_study.toml"


def _dynamic_study(tmp_path):
    """A.2's probabilistic study at the dynamic level (the bundled a2_dynamic scene's barrier)."""
    model = '[model]\nfidelity = "dynamic"\nmechanisms = ["pile-up-lo2000"]\n'
    text = A2_STUDY.read_text().replace("[model]", model, 1)
    text += ('\n[barrier]\ncurve = "brake"\nenergy_rating_kJ = 3000.0\nmax_deflection = 6.0\nmass = 2000.0\n'
             'damping = 2.0e4\nwidth = 3.0\n')
    path = tmp_path / "dynamic.toml"
    path.write_text(text)
    return path


@pytest.mark.slow
@pytest.mark.parametrize("level", ["closed-form", "time-marching", "dynamic"])
def test_ctrl_c_after_the_first_progress_tick_stops_the_run_in_one_line(tmp_path, level):
    """Issue 28: Ctrl-C took 12-15 s at the dynamic level (a numba call cannot be interrupted, and
    one call ran a whole block). Each compiled call is now bounded (``_common.in_calls``); here, at
    every level, SIGINT once the progress bar has ticked (stderr a terminal, so the bar shows) ends
    the run with exit 130 and one line. No stopwatch: only a generous timeout, against a hang."""
    import fcntl
    import os
    import pty
    import signal
    import struct
    import subprocess
    import sys
    import termios
    import time
    study = A2_STUDY
    if level == "time-marching":
        study = tmp_path / "tm.toml"
        study.write_text(A2_STUDY.read_text().replace("[model]", '[model]\nfidelity = "time-marching"\n', 1))
    elif level == "dynamic":
        study = _dynamic_study(tmp_path)
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 120, 0, 0))   # a terminal's size: the bar draws
    proc = subprocess.Popen([sys.executable, "-m", "flexbarrier", "simulate", str(study), "--samples", "1e9",
                             "--yes", "--out", str(tmp_path / "out")], stdout=subprocess.DEVNULL, stderr=slave,
                            preexec_fn=_as_at_a_terminal)
    os.close(slave)
    seen, deadline = b"", time.monotonic() + 240
    try:
        while b"chunk" not in seen and proc.poll() is None and time.monotonic() < deadline:
            try:
                seen += os.read(master, 4096)
            except OSError:
                break
        assert b"chunk" in seen, seen.decode(errors="replace")     # the bar has ticked: the run is under way
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=120)
        try:
            while True:
                chunk = os.read(master, 4096)
                if not chunk:
                    break
                seen += chunk
        except OSError:
            pass
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        os.close(master)
    text = seen.decode(errors="replace")
    assert proc.returncode == 130, text
    assert "flexbarrier: interrupted" in text and "Traceback" not in text


@pytest.mark.slow
@pytest.mark.parametrize("chunks", [1, 3], ids=["while-the-cluster-starts", "while-it-runs"])
def test_ctrl_c_to_a_dask_run_is_one_line(tmp_path, chunks):
    """Issue 28: Ctrl-C to a Dask run printed 66 lines and 4 tracebacks; then still two WARNING lines
    of the workers' cancelled tasks (distributed's logger), and, while the cluster started, a
    worker's EOFError or the scheduler's KeyError traceback. Our own local cluster logs at ERROR and
    starts with SIGINT held: the user sees the one line. SIGINT once block 0 (run here, before the
    cluster) or the workers' first chunks have been checkpointed."""
    import signal
    import subprocess
    import sys
    import time
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "flexbarrier", "simulate", str(A2_STUDY), "--samples", "5e7",
                             "--executor", "dask", "--workers", "2", "--yes", "--out", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, preexec_fn=_as_at_a_terminal)
    deadline = time.monotonic() + 180
    def written():
        return len(list((out / ".checkpoint").glob("*.npz")))
    while written() < chunks and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert written() >= chunks, "no chunk was checkpointed"
    proc.send_signal(signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, err
    # the one line, after at most our own notes (a cost notice where the host is slow enough that
    # block 0 projects the run beyond 2 minutes): nothing of Dask's, no traceback, no line that
    # another thread's warnings handler reprinted ("In .../seaborn-v0_8-deep.mplstyle: ...", CI)
    *before, last = err.strip().splitlines()
    assert last == "flexbarrier: interrupted: stopped before the end; no output of this run was completed", err
    assert all(line.startswith("flexbarrier: note: ") for line in before), err
