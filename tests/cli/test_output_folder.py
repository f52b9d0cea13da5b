"""One writer, one run, one manifest (issue 28): the output folder says only what this run wrote,
a second writer is refused, a refused run removes nothing, an input is never written over, and a
completed run's checkpoint stays until its outputs and manifest are written."""

import importlib
import json
import os
import stat
from pathlib import Path

import pytest

from flexbarrier.cli import main
from flexbarrier.io import OutputFolder

ROOT = Path(__file__).resolve().parents[2]
STUDY = ROOT / "studies" / "a2_probabilistic" / "a2_study.toml"
SCENE = ROOT / "flexbarrier" / "examples" / "a2.toml"


#: The job module (``flexbarrier.jobs.simulate`` the attribute is the function of that name).
SIMULATE = importlib.import_module("flexbarrier.jobs.simulate")


def _full_disk(*args, **kwargs):
    """A final write that meets a full disk (the fault, injected: no tmpfs mount needed)."""
    raise OSError(28, "No space left on device")


def run(argv, capsys):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.slow
def test_the_manifest_lists_only_this_runs_files(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("the user's own file")
    assert run(["calibrate", STUDY, "--target", "1e-2", "--samples", "1e4", "--out", out], capsys)[0] == 0
    files = set(json.loads((out / "MANIFEST.json").read_text())["files"])
    assert "notes.txt" not in files and "calibration.csv" in files
    # another job into the folder is refused in one line, the folder as it was ...
    code, _, err = run(["simulate", STUDY, "--samples", "1e4", "--out", out], capsys)
    assert code == 2 and "another job (calibrate)" in err and err.count("\n") == 1
    # ... and with --overwrite it replaces the other job's files, not the user's
    assert run(["simulate", STUDY, "--samples", "1e4", "--out", out, "--overwrite"], capsys)[0] == 0
    files = set(json.loads((out / "MANIFEST.json").read_text())["files"])
    assert "calibration.csv" not in files and not (out / "calibration.csv").exists()
    assert "exceedance.csv" in files and (out / "notes.txt").exists()


def test_a_second_writer_is_refused_and_a_dead_ones_lock_taken_over(tmp_path):
    from flexbarrier.errors import SceneError
    out = tmp_path / "out"
    first = OutputFolder(out, "simulate").open()
    with pytest.raises(SceneError, match="is being written by another run"):
        OutputFolder(out, "simulate").open()
    first.refused()
    assert not (out / ".lock").exists()
    out.mkdir()
    (out / ".lock").write_text("999999999")          # a run killed with SIGKILL left its lock
    OutputFolder(out, "simulate").open().refused()


def test_files_follow_the_umask(tmp_path, capsys):
    old = os.umask(0o022)
    try:
        out = tmp_path / "out"
        assert run(["simulate", STUDY, "--samples", "1e4", "--out", out], capsys)[0] == 0
        sheet = tmp_path / "sheet.md"
        assert run(["assess", SCENE, "--sheet", sheet], capsys)[0] == 0
    finally:
        os.umask(old)
    for p in (out / "MANIFEST.json", out / "exceedance.csv", sheet):
        assert stat.S_IMODE(p.stat().st_mode) == 0o644, p


def test_an_input_is_never_written_over_and_a_link_is_written_through(tmp_path, capsys):
    scene = tmp_path / "scene.toml"
    scene.write_text(SCENE.read_text())
    code, _, err = run(["assess", scene, "--sheet", scene], capsys)
    assert code == 2 and "--sheet: is an input of this command" in err
    assert scene.read_text() == SCENE.read_text()
    target = tmp_path / "real.md"
    target.write_text("old")
    link = tmp_path / "link.md"
    link.symlink_to(target)
    assert run(["assess", scene, "--sheet", link], capsys)[0] == 0
    assert link.is_symlink() and target.read_text().startswith("# Calculation sheet")


@pytest.mark.slow
def test_a_completed_runs_checkpoint_outlives_a_failed_final_write(tmp_path, capsys):
    """The checkpoint was removed before the tables were written: a kill or a full disk in the
    last write lost every sample. Now it stays (marked complete) until the manifest is written, and
    --resume finishes from it without running a sample again."""
    out = tmp_path / "out"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(SIMULATE, "_write", _full_disk)
        code, _, err = run(["simulate", STUDY, "--samples", "2e5", "--out", out], capsys)
    assert code == 2 and not (out / "MANIFEST.json").exists()
    assert err.strip() == f"flexbarrier: error: --out {out}: No space left on device"
    chunks = sorted((out / ".checkpoint").glob("chunk-*.npz"))
    assert chunks and (out / ".checkpoint" / "complete").exists()
    mc = importlib.import_module("reliability.montecarlo")
    ran, run_blocks = [], mc._run_blocks

    def counting(*a, **k):
        ran.append(1)
        return run_blocks(*a, **k)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(mc, "_run_blocks", counting)
        code, stdout, _ = run(["simulate", STUDY, "--samples", "2e5", "--out", out, "--resume", "--json"], capsys)
    doc = json.loads(stdout)
    assert code == 0 and doc["samples"] == 200_000 and ran == []     # every chunk read back, none run
    assert (out / "MANIFEST.json").exists() and not (out / ".checkpoint").exists()


@pytest.mark.slow
def test_the_library_keeps_a_completed_checkpoint_until_its_tables_are_written(tmp_path):
    """The same rule without the command line: ``simulate(..., out=)`` removed its checkpoint
    before writing its tables; it now removes it only after (issue 28, L2)."""
    from flexbarrier.jobs import simulate
    from flexbarrier.study import Study
    study = Study.from_toml(STUDY)
    with pytest.MonkeyPatch.context() as mp, pytest.raises(OSError):
        mp.setattr(SIMULATE, "_write", _full_disk)
        simulate(study, samples=200_000, out=tmp_path)
    assert (tmp_path / ".checkpoint" / "complete").exists()
    doc = simulate(study, samples=200_000, out=tmp_path, resume=True)
    assert doc["samples"] == 200_000 and not (tmp_path / ".checkpoint").exists()
    assert (tmp_path / "exceedance.csv").exists()


def test_the_old_output_functions_warn_and_still_work(tmp_path):
    """start_output / finish_output stay for scripts (CHANGELOG), deprecated."""
    from flexbarrier.io import MANIFEST, finish_output, start_output
    (tmp_path / "a.csv").write_text("x\n1\n")
    with pytest.warns(DeprecationWarning, match="OutputFolder"):
        start_output(tmp_path)
    with pytest.warns(DeprecationWarning, match="OutputFolder"):
        finish_output(tmp_path, {"command": ["x"]})
    assert list(json.loads((tmp_path / MANIFEST).read_text())["files"]) == ["a.csv"]
