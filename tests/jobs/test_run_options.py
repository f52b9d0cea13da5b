"""The jobs' run settings travel as one RunOptions, and their documents read as the JSON (issue 25)."""

import json
from pathlib import Path

import pytest

from flexbarrier.documents import SelectDocument, SimulateDocument
from flexbarrier.jobs import RunOptions, simulate
from flexbarrier.study import Study

ROOT = Path(__file__).resolve().parents[2]
STUDY = ROOT / "studies" / "a2_probabilistic" / "a2_study.toml"
GOLDEN = ROOT / "tests" / "golden"


@pytest.mark.slow
def test_keywords_are_the_options_fields():
    """``simulate(study, samples=..., seed=...)`` is ``simulate(study, options=RunOptions(...))``; a
    keyword beside ``options`` overrides its field; a keyword that is not a setting fails."""
    study = Study.from_toml(STUDY)
    a = simulate(study, samples=4096, seed=5)
    b = simulate(study, options=RunOptions(samples=4096, seed=5))
    c = simulate(study, options=RunOptions(samples=4096, seed=6), seed=5)
    strip = [{k: v for k, v in d.items() if k != "provenance"} for d in (a, b, c)]
    assert strip[0] == strip[1] == strip[2] and a["samples"] == 4096 and a["seed"] == 5
    with pytest.raises(TypeError, match="'sample'"):
        simulate(study, sample=10)
    with pytest.raises(TypeError, match="RunOptions"):
        simulate(study, options={"samples": 10})


def test_a_document_is_a_read_only_mapping_of_its_json():
    golden = json.loads((GOLDEN / "select_a2.json").read_text())
    doc = SelectDocument(**dict(golden, provenance={"wall_time_s": 0.0}))
    assert doc["selected"] == golden["selected"] and dict(doc) == doc.to_dict() == json.loads(json.dumps(dict(doc)))
    assert list(doc) == list(doc.to_dict()) and len(doc) == len(doc.to_dict())
    assert list(SelectDocument.keys())[:3] == ["study", "target", "beta"]      # the schema, on the class
    with pytest.raises(TypeError):
        doc["selected"] = None
    # its table: one row per candidate, as in the JSON
    frame = doc.to_frame()
    assert list(frame["name"]) == [c["name"] for c in golden["candidates"]]
    # its text: the answer in the last lines, the rating caveat after it
    text = doc.text("A2").splitlines()
    assert text[0].startswith("A2: target P = 0.001") and text[-2] == golden["message"]


def test_the_documents_text_has_its_notes():
    golden = json.loads((GOLDEN / "simulate_a2.json").read_text())
    undefined = {"counts": {"energy_kJ": 3}, "share": 1.5e-4, "message": "3 of 20,000 samples undefined"}
    doc = SimulateDocument(**dict(golden, provenance={}, undefined=undefined))
    assert doc.text().splitlines()[-1] == "note: 3 of 20,000 samples undefined"
    assert doc.text().startswith(f"{golden['study']}: 20,000 samples")
    assert set(doc.to_frame()["output"]) == set(golden["outputs"])


def test_the_library_names_a_keyword_and_the_command_line_its_flag(capsys):
    """Issue 25: a job names the keyword it was given (``method``), the CLI the flag (``--method``)."""
    from flexbarrier.cli import main
    from flexbarrier.errors import SceneError
    study = Study.from_toml(STUDY)
    with pytest.raises(SceneError) as info:
        simulate(study, method="is", samples=100)
    assert info.value.field == "method"
    assert main(["simulate", str(STUDY), "--method", "is", "--samples", "100"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("flexbarrier: error: --method: importance sampling gives one probability") and "\n" not in err


@pytest.mark.slow
@pytest.mark.parametrize("edit", ["correlation", "hydrograph row"])
def test_resume_after_editing_the_study_or_its_file_is_refused(tmp_path, capsys, edit):
    """Issue 28: the checkpoint's key held the marginals only, so a correlation edited between the
    stop and --resume mixed two studies' chunks (exit 0). Every value of the study, and every row
    of a file it names, is in the key now: the resume is refused in one line, nothing mixed."""
    from flexbarrier.cli import main
    text = STUDY.read_text() + "\n[correlation.velocity]\ndepth = 0.3\n"
    if edit == "hydrograph row":
        csv = tmp_path / "h.csv"
        csv.write_text("time_s,velocity,depth,width\n0,9.0,0.5,3\n20,9.0,0.5,3\n40,0.0,0.0,3\n")
        text = text.replace("[model]", '[model]\nfidelity = "time-marching"\ntime_step = 0.05\n', 1)
        text = text.replace("discharge = 13.5", f'width = 3.0\nhydrograph = "{csv.name}"', 1)
    study = tmp_path / "study.toml"
    study.write_text(text)
    out = tmp_path / "run"
    argv = ["simulate", str(study), "--samples", "200000", "--out", str(out), "--json"]
    assert main([*argv, "--max-time", "0"]) == 0
    capsys.readouterr()
    assert (out / ".checkpoint").is_dir()
    if edit == "correlation":
        study.write_text(text.replace("depth = 0.3", "depth = 0.31"))
    else:
        csv.write_text("time_s,velocity,depth,width\n0,9.0,0.5,3\n20,9.5,0.5,3\n40,0.0,0.0,3\n")
    code = main([*argv, "--resume"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "--resume" in err and "other settings" in err and "\n" not in err


def test_the_texts_print_numbers_a_designer_can_paste():
    """Issue 29, item 1: "design E_B 2e+04 kJ" (one significant figure of 20,000 kJ); an estimate
    printed outside its own interval (0.9997 in [1, 1]); two zero-hit bounds on one line unlabelled."""
    from flexbarrier.documents import CalibrateDocument, sig
    assert [sig(x) for x in (20000.0, 19150.3, 0.8123, 1.2e-5)] == ["20,000", "19,150", "0.8123", "1.200e-05"]
    golden = json.loads((GOLDEN / "calibrate_a2.json").read_text())
    doc = CalibrateDocument(**dict(golden, provenance={}, design_value=20000.0, design_value_ci=[19150.3, 21180.0]))
    assert "design E_B 20,000 kJ [19,150, 21,180]" in doc.text("A2")
    sim = json.loads((GOLDEN / "simulate_a2.json").read_text())
    rows = sim["outputs"]["energy_kJ"]["exceedance"]
    rows[0] = dict(rows[0], probability=0.99965, ci_low=0.99951, ci_high=0.99978)
    rows[-1] = dict(rows[-1], probability=0.0, ci_low=0.0, ci_high=1.84e-4, upper_bound=1.5e-4)
    text = SimulateDocument(**dict(sim, provenance={})).text("A2")
    assert "0.9997  [0.9995, 0.9998]" in text      # 3 figures would print "1.00 [1.00, 1.00]": 4 here
    # probabilities below 1e-3 in scientific notation, 3 figures; the two zero-hit bounds each named
    assert "[0, 1.84e-04]  (none exceeded: P <= 1.50e-04 one-sided 95 %)" in text
    from flexbarrier.documents import prob, prob_interval, quantity
    assert [prob(x) for x in (0.0, 1.0, 0.2934, 4.795e-5, 1e-3)] == ["0", "1", "0.293", "4.80e-05", "0.001"]
    assert prob_interval(0.5, 0.49999, 0.50002) == ("0.5", "0.49999", "0.50002")
    # quantities: to the unit at 1,000 and above, else 3 significant figures (0.79 kJ is not "1 kJ")
    assert [quantity(x) for x in (20689.4, 1078.2, 994.04, 716.3, 0.79)] == ["20,689", "1,078", "994", "716", "0.790"]


def test_the_sheet_and_the_tables_keep_the_sources_digits_without_exponents(tmp_path):
    """Issue 29, item 1, for the sheet and the assess table: the substitutions printed V = 1.5e+07
    (``.4g``) and a 0.79 kJ energy as "0.8" (``,.1f``). Now the source's decimals (2,322.5 kJ as
    Appendix A.2 prints it), never under 3 significant figures, and no exponent."""
    from flexbarrier.cli import main
    from flexbarrier.documents import fixed, plain
    assert [plain(x) for x in (0.5, 13.5, 1.5e7, 2322.54, float("inf"))] == ["0.5", "13.5", "15,000,000", "2,323",
                                                                             "inf"]
    assert [fixed(x, 1) for x in (2322.54, 799.04, 0.79, 0.0)] == ["2,322.5", "799.0", "0.790", "0.0"]
    a2 = (ROOT / "flexbarrier" / "examples" / "a2.toml").read_text()
    assert "volume = 300.0" in a2
    scene = tmp_path / "big.toml"
    scene.write_text(a2.replace("volume = 300.0", "volume = 1.5e7", 1))
    sheet = tmp_path / "sheet.md"
    assert main(["assess", str(scene), "--sheet", str(sheet)]) == 0
    text = sheet.read_text()
    assert "| volume | 15,000,000 | m^3 |" in text and "V/Q0 = 15,000,000 / 13.5 = 1,111,111 s" in text
    assert "e+" not in text and "e-0" not in text
    scene.write_text(a2)
    assert main(["assess", str(scene), "--sheet", str(sheet)]) == 0
    assert "**E_B = 2,322.5 kJ**" in sheet.read_text()      # Appendix A.2's 2322.5 kJ, its decimals


def test_simulate_answers_at_the_studys_targets():
    """Issue 29: simulate drew none of the study's target probabilities and gave no design value at
    them. ``at_targets`` holds, per target, the E_B (and design force) quantile with its interval:
    at P = 0.01 and 0.001 the same numbers as the 0.99 and 0.999 quantiles of the run."""
    study = Study.from_toml(STUDY)
    doc = simulate(study, samples=20_000, seed=2)
    targets = {(r["target"], r["output"]): r for r in doc["at_targets"]}
    assert sorted({t for t, _ in targets}) == sorted(study.settings.target_probabilities)
    for p, q in ((0.01, "0.99"), (0.001, "0.999")):
        r = targets[(p, "energy_kJ")]
        assert r["value"] == doc["outputs"]["energy_kJ"]["quantiles"][q] and r["unit"] == "kJ"
        assert [r["ci_low"], r["ci_high"]] == doc["outputs"]["energy_kJ"]["quantile_ci"][q]
    assert "P = 0.001: E_B " in doc.text()


@pytest.mark.slow
def test_max_time_stops_the_dynamic_level_at_a_block_of_its_own(tmp_path):
    """Issue 29, item 4: at the dynamic level one 2^16 block was the whole job, so --max-time 5 ran
    a 60,000-sample job to its end. The level's block is 2^10: a budget of 0 stops after block 0,
    with the numbers of --samples 1024."""
    import tomllib

    from flexbarrier.jobs.engine import DYNAMIC_BLOCK
    data = tomllib.loads((ROOT / "flexbarrier" / "examples" / "a2_dynamic.toml").read_text())
    data["uncertain"] = {"velocity": {"distribution": "lognormal", "mean": 9.0, "std": 1.8}}
    data["analysis"] = {"seed": 5}
    study = Study.from_dict(data, base=ROOT / "flexbarrier" / "examples")
    stopped = simulate(study, samples=8 * DYNAMIC_BLOCK, max_time=0.0, out=tmp_path / "a")
    assert stopped["stopped"]["samples"] == DYNAMIC_BLOCK == stopped["samples"]
    whole = simulate(study, samples=DYNAMIC_BLOCK, out=tmp_path / "b")
    strip = ("provenance", "stopped")
    assert {k: v for k, v in stopped.items() if k not in strip} == {k: v for k, v in whole.items() if k not in strip}
