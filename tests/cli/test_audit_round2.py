"""The defective cases of the second trust audit (../shared/audit/round2.md, at ea3111e) that
issue 28's first part fixes at their roots, one row each: what the input holds, the case's id,
and what must come of it -- a refusal in one line naming the key or file, exit 2, no traceback,
nothing written -- or the right answer. (The checkpoint and output-folder cases are in
tests/reliability/test_checkpoints.py and tests/cli/test_output_folder.py.)"""

import json
from pathlib import Path

import pytest

from flexbarrier.cli import main

ROOT = Path(__file__).resolve().parents[2]
STUDY = (ROOT / "studies" / "a2_probabilistic" / "a2_study.toml").read_text()
SCENE = (ROOT / "flexbarrier" / "examples" / "a2.toml").read_text()
BIG = "1" + "0" * 400


def _study(text=STUDY, **replace):
    for a, b in replace.items():
        text = text.replace(a, b, 1)
    return text


#: (case ids, command after the file, file text, what the one error line must name)
REFUSED = [
    ("T12 volume 10^400", ["assess"], SCENE.replace("volume = 300.0", f"volume = {BIG}", 1), "debris.volume"),
    ("T31 mean 10^400", ["simulate", "--samples", "1000"], _study(**{"mean = 9.0": f"mean = {BIG}"}),
     "uncertain.velocity.mean"),
    ("T32 samples 10^400", ["simulate"], _study(**{"samples = 1000000": f"samples = {BIG}"}), "analysis.samples"),
    ("T34 seed 10^400", ["simulate", "--samples", "1000"], _study(**{"seed = 309": f"seed = {BIG}"}),
     "analysis.seed"),
    ("T35 correlation 10^400", ["simulate", "--samples", "1000"],
     STUDY + f"\n[correlation.velocity]\ndepth = {BIG}\n", "correlation.velocity.depth"),
    ("T05 velocity 1e308", ["assess"], SCENE.replace("velocity = 9.0", "velocity = 1e308", 1), "debris.velocity"),
    ("T08 subnormal depth", ["assess"], SCENE.replace("depth = 0.5", "depth = 5e-324", 1), "debris.depth"),
    ("H10 a hydrograph at 1e308 m/s", ["assess"], "HYDROGRAPH", "debris.hydrograph"),
    ("T18 nested arrays", ["assess"], "a = " + "[" * 3000 + "]" * 3000 + "\n", "nested more than"),
    ("P11 time step 1e-9", ["assess"],
     SCENE.replace("[model]", '[model]\nfidelity = "time-marching"\ntime_step = 1e-9', 1), "model.time_step"),
    ("P12 duration 1e9", ["assess"],
     SCENE.replace("[model]", '[model]\nfidelity = "time-marching"\nduration = 1e9', 1), "model.time_step"),
    ("F03 samples 1e20", ["simulate", "--samples", "1e20"], STUDY, "--samples"),
    ("M21 sensitivity samples 1", ["sensitivity", "--samples", "1"], STUDY, "--samples"),
    ("F13 max-time with subset", ["simulate", "--method", "subset", "--max-time", "5", "--samples", "1000"], STUDY,
     "--max-time: is not honoured by subset simulation"),
    ("F17 scheduler without dask", ["simulate", "--scheduler", "tcp://127.0.0.1:1", "--samples", "1000"], STUDY,
     "--scheduler"),
    ("F07 a thousand workers", ["simulate", "--workers", "1000", "--samples", "1000"], STUDY, "--workers"),
    ("M24 --out ''", ["simulate", "--samples", "1000", "--out", ""], STUDY, "--out"),
    ("D19 one pair twice", ["simulate", "--samples", "1000"],
     STUDY + "\n[correlation.velocity]\ndepth = 0.7\n[correlation.depth]\nvelocity = -0.7\n",
     "correlation.depth.velocity: gives the pair again"),
    ("T22 [name] as a table", ["simulate", "--samples", "1000"],
     _study(**{'name = "GEO 309 A.2, probabilistic"': ""}) + "\n[name]\nfirst = 'x'\n", "name: must be a string"),
]


@pytest.mark.parametrize("case, command, text, names", REFUSED, ids=[r[0] for r in REFUSED])
def test_refused_in_one_line(tmp_path, capsys, case, command, text, names):
    if text == "HYDROGRAPH":
        (tmp_path / "h.csv").write_text("time_s,velocity,depth,width\n0,1e308,0.5,3\n10,1e308,0.5,3\n20,0,0,3\n")
        text = SCENE.replace("discharge = 13.5", 'width = 3.0\nhydrograph = "h.csv"', 1)
    f = tmp_path / "input.toml"
    f.write_text(text)
    out = tmp_path / "out"
    argv = [command[0], str(f), *command[1:]]
    if "--out" not in argv and command[0] != "assess":
        argv += ["--out", str(out)]
    code = main(argv)
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert code == 2 and names in err and "\n" not in err and "Traceback" not in err, err
    assert not out.exists(), "a refused run wrote its folder"


def test_s08_sites_with_a_zero_mean_name_the_study(tmp_path, capsys):
    study = tmp_path / "study.toml"
    study.write_text(_study(**{"[uncertain.velocity]          # debris mobility output: CoV 0.2\n"
                               "distribution = \"lognormal\"\nmean = 9.0\nstd = 1.8":
                               "[uncertain.velocity]\ndistribution = \"normal\"\nmean = 0.0\nstd = 1.8"}))
    sites = tmp_path / "sites.csv"
    sites.write_text("site,velocity\nA,9\n")
    code = main(["simulate", str(study), "--sites", str(sites), "--samples", "1000"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and err.startswith("flexbarrier: error: uncertain.velocity") and "\n" not in err


@pytest.mark.slow
def test_s13_sites_read_the_hydrograph_beside_the_study(tmp_path, capsys, monkeypatch):
    """--sites read a relative hydrograph from the working folder: another h.csv there modelled
    another event (exit 0); none there refused a valid study."""
    sub = tmp_path / "sub"
    sub.mkdir()
    (sub / "h.csv").write_text("time_s,velocity,depth,width\n0,9.0,0.5,3\n30,9.0,0.5,3\n60,0.0,0.0,3\n")
    text = _study(**{"discharge = 13.5": 'width = 3.0\nhydrograph = "h.csv"'})
    (sub / "study.toml").write_text(text)
    (tmp_path / "h.csv").write_text("time_s,velocity,depth,width\n0,0.5,0.05,3\n30,0.5,0.05,3\n60,0,0,3\n")
    (tmp_path / "sites.csv").write_text("site,volume\nA,300\n")
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", str(sub / "study.toml"), "--sites", "sites.csv", "--samples", "2000", "--json"]) == 0
    row = json.loads(capsys.readouterr().out)["sites"][0]
    assert main(["simulate", str(sub / "study.toml"), "--samples", "2000", "--json"]) == 0
    alone = json.loads(capsys.readouterr().out)
    assert row["nominal_energy_kJ"] == pytest.approx(alone["nominal_energy_kJ"], rel=1e-12)


def test_m01_a_mathtext_name_is_drawn_as_text(tmp_path, capsys):
    study = tmp_path / "study.toml"
    study.write_text(_study(**{'name = "GEO 309 A.2, probabilistic"': 'name = "$\\\\foo$ site"'}))
    out = tmp_path / "out"
    assert main(["simulate", str(study), "--samples", "2000", "--out", str(out)]) == 0
    assert (out / "exceedance.png").stat().st_size > 10_000 and (out / "MANIFEST.json").exists()


def test_t08b_the_sheet_of_a_flow_that_does_not_arrive(tmp_path, capsys):
    """U0 = 0 with the width held is "no impact" (docs/inputs.md): the sheet said so with a
    ZeroDivisionError (V/Q0); it now shows V/Q0 = inf and E_B = 0."""
    scene = tmp_path / "scene.toml"
    scene.write_text(SCENE.replace("velocity = 9.0", "velocity = 0.0", 1).replace("discharge = 13.5", "width = 3.0", 1))
    sheet = tmp_path / "sheet.md"
    assert main(["assess", str(scene), "--sheet", str(sheet)]) == 0
    text = sheet.read_text()
    assert "V/Q0 = 300 / 0 = inf s" in text and "Traceback" not in capsys.readouterr().err


def test_m08_a_closed_stdout_is_an_error(monkeypatch, capsys):
    import sys
    monkeypatch.setattr(sys, "stdout", None)
    assert main(["assess", str(ROOT / "flexbarrier" / "examples" / "a2.toml")]) == 2
    assert "standard output is closed" in capsys.readouterr().err


#: (case id, the scene text, the key its note names): accepted with a note, refused with --strict
IMPLAUSIBLE = [
    ("P02 velocity 900 m/s", SCENE.replace("velocity = 9.0", "velocity = 900.0", 1), "debris.velocity"),
    ("P03 friction 89.9 deg", SCENE.replace("basal_friction_angle = 11.0", "basal_friction_angle = 89.9", 1),
     "site.basal_friction_angle"),
    ("P04 1 m^3 flowing 50 m deep", SCENE.replace("volume = 300.0", "volume = 1.0", 1)
     .replace("depth = 0.5", "depth = 50.0", 1).replace("discharge = 13.5", "width = 3.0", 1), "debris.depth"),
    ("P05 a 1 mm barrier", SCENE + "\n[barrier]\nheight = 0.001\n", "barrier.height"),
    ("P06 volume 1e-9", SCENE.replace("volume = 300.0", "volume = 1e-9", 1), "debris.volume"),
    ("P07 a 1000 km wide flow", SCENE.replace("discharge = 13.5", "width = 1e6", 1), "debris.width"),
    ("P08 gamma 1000", SCENE.replace("pressure_coefficient = 1.0", "pressure_coefficient = 1000.0", 1),
     "model.pressure_coefficient"),
    ("P09 T_s 1e-9 s", SCENE.replace("pressure_coefficient = 1.0", "pressure_coefficient = 1.0\nwartmann_duration = "
                                     "1e-9", 1).replace('mechanisms = ["pile-up-lo2000"',
                                                        'mechanisms = ["wartmann-salzmann", "pile-up-lo2000"', 1),
     "model.wartmann_duration"),
    ("tan(phi) as degrees", SCENE.replace("basal_friction_angle = 11.0", "basal_friction_angle = 0.19", 1),
     "site.basal_friction_angle"),
]


@pytest.mark.parametrize("case, text, key", IMPLAUSIBLE, ids=[r[0] for r in IMPLAUSIBLE])
def test_an_implausible_value_is_noted_and_refused_with_strict(tmp_path, capsys, case, text, key):
    f = tmp_path / "scene.toml"
    f.write_text(text)
    assert main(["assess", str(f), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert key in [w["key"] for w in doc["warnings"]], doc.get("warnings")
    assert main(["assess", str(f)]) == 0
    assert f"note: {key} = " in capsys.readouterr().out
    assert main(["assess", str(f), "--strict"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"flexbarrier: error: {key}: ") and "--strict" in err and "\n" not in err


@pytest.mark.slow
def test_a_nominal_value_outside_its_distribution_is_noted(tmp_path, capsys):
    """A lognormal given on the log scale (mean 2.2, std 0.2 for a 9 m/s velocity) leaves the
    scene's 9 m/s far outside its own distribution: a note in every document, --strict refuses."""
    f = tmp_path / "study.toml"
    f.write_text(_study(**{"mean = 9.0\nstd = 1.8": "mean = 2.2\nstd = 0.2"}))
    assert main(["simulate", str(f), "--samples", "2000", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert [w["key"] for w in doc["warnings"]] == ["debris.velocity"]
    assert "central 98 %" in doc["warnings"][0]["rule"]
    assert main(["calibrate", str(f), "--samples", "2000", "--target", "0.05", "--json"]) == 0
    cal = json.loads(capsys.readouterr().out)
    assert cal["warning"] == cal["warnings"][0]["message"]
    assert main(["simulate", str(f), "--samples", "2000", "--strict"]) == 2


@pytest.mark.parametrize("path", sorted((ROOT / "flexbarrier" / "examples").glob("*.toml"))
                         + sorted((ROOT / "studies").glob("*/*.toml")), ids=lambda p: p.name)
def test_the_bundled_examples_are_plausible(path):
    """The report's examples, the bundled studies and the DEM scene give no note: the bounds are
    not so tight that a real input trips them."""
    from flexbarrier.plausibility import scene_notes, study_notes
    from flexbarrier.scene import Scene
    from flexbarrier.study import Study
    text = path.read_text()
    if "[uncertain" in text:
        assert study_notes(Study.from_toml(path)) == []
    elif "[debris]" in text:
        assert scene_notes(Scene.from_toml(path)) == []


def test_assess_of_a_study_file_assesses_its_scene_saying_so(capsys):
    """Issue 29, item 5: `assess STUDY.toml` was refused; it assesses the study's scene at the
    values it gives (A.2: pile-up 2,322 kJ governs, Appendix A.2), with a note."""
    assert main(["assess", str(ROOT / "studies" / "a2_probabilistic" / "a2_study.toml"), "--json"]) == 0
    captured = capsys.readouterr()
    doc = json.loads(captured.out)
    assert round(doc["governing"]["energy_kJ"]) == 2322 and "is a study" in captured.err


def test_the_catalogue_lists_force_capacities(tmp_path, capsys):
    cat = tmp_path / "cat.csv"
    cat.write_text("name,energy_rating_kJ,force_capacity_kN\nRX,3000,1200\n")
    assert main(["catalogue", str(cat)]) == 0
    assert "force capacity 1,200 kN" in capsys.readouterr().out


def test_p14_a_run_the_integrator_cannot_carry_is_said_so(tmp_path, capsys):
    """A damping of 1e15 N s/m ended the job with a RuntimeError from LSODA; it is a sample the
    model cannot integrate, said as such -- not "raise model.duration", which would not help. (Since
    issue 26's physics LSODA carries 1e15 to rest, a net that does not move; 1e20 it cannot.)"""
    text = (ROOT / "flexbarrier" / "examples" / "a2_dynamic.toml").read_text()
    import re
    f = tmp_path / "scene.toml"
    f.write_text(re.sub(r"(?m)^damping = .*$", "damping = 1e20", text))
    code = main(["assess", str(f), "--json"])
    captured = capsys.readouterr()
    doc = json.loads(captured.out)
    assert code == 3 and "Traceback" not in captured.err
    assert "could not be integrated on" in doc["message"] and "raise model.duration" not in doc["message"]


def test_a_hydrographs_energy_height_is_of_its_own_peak(tmp_path, capsys):
    """Issue 29, item 5: a surge peaking at 11 m/s was judged on the scene's 9 m/s (energy height
    4.13 m); it is 11^2 / (2 x 9.81) = 6.17 m, with the row it comes from, and the hydrograph's
    157 m^3 against the scene's 300 m^3 is noted (march's 1 % rule)."""
    scene = tmp_path / "s.toml"
    surge = ROOT / "flexbarrier" / "examples" / "surge.csv"
    scene.write_text(SCENE.replace("discharge = 13.5", f'width = 3.0\nhydrograph = "{surge}"', 1))
    assert main(["assess", str(scene), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["energy_height_m"] == pytest.approx(11.0**2 / (2 * 9.81), rel=1e-12)
    assert "11 m/s at t = 3 s" in doc["energy_height_basis"]
    assert [w["key"] for w in doc["warnings"]] == ["debris.hydrograph"]


def test_a_hydrographs_froude_number_and_flow_width_are_of_its_own_peak(tmp_path, capsys):
    """Issue 29: from a hydrograph's own peak, at a stated row, the mechanism map's (and Hübl's)
    Froude number -- the surge's row 2, 11 m/s at 0.9 m: 11 / sqrt(9.81 x 0.9) = 3.70, not the
    scene's 9 / sqrt(9.81 x 0.5) = 4.06 -- and the flow width its held discharge implies there,
    22 / (11 x 0.9) = 2.22 m (the scene's 13.5 / 4.5 = 3 m was used, or none)."""
    from flexbarrier.model import Level, evaluate, plan
    from flexbarrier.scene import Scene
    surge = ROOT / "flexbarrier" / "examples" / "surge.csv"
    text = SCENE.replace("discharge = 13.5", f'discharge = 13.5\nhydrograph = "{surge}"', 1)
    text = text.replace("[model]", '[model]\nfidelity = "time-marching"\nmechanism_rule = "diagnosed"', 1)
    scene = tmp_path / "s.toml"
    scene.write_text(text)
    assert main(["assess", str(scene), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    inputs = doc["mechanism_rule"]["inputs"]
    assert inputs["froude_number"] == pytest.approx(11.0 / (9.81 * 0.9) ** 0.5, rel=1e-12)
    assert inputs["froude_basis"] == "the hydrograph's peak velocity, its data row 2"
    s = Scene.from_toml(scene)
    ev = evaluate(plan(s.inputs(), s.mechanisms, Level.of(s)), {})
    assert float(ev.derived["flow_width_m"]) == pytest.approx(22.0 / (11.0 * 0.9), rel=1e-12)


@pytest.mark.parametrize("where, text", [
    ("model.earth_pressure_coefficient",
     SCENE.replace("pressure_coefficient = 1.0", "pressure_coefficient = 1.0\nearth_pressure_coefficient = 3.0", 1)),
])
def test_a_static_load_coefficient_above_one_is_refused(tmp_path, capsys, where, text):
    """Issue 26, item 3: K up to 5 was accepted; K is the share of the deposit's potential energy
    its load passes to the barrier, so above 1 it creates energy."""
    f = tmp_path / "s.toml"
    f.write_text(text + "\n[barrier]\nwidth = 3.0\n")
    assert main(["assess", str(f)]) == 2
    assert f"{where}: must be within (0, 1]" in capsys.readouterr().err
