"""Golden outputs: the JSON of every job on the bundled examples, taken before the layout move
of the architecture issue and compared on every run (provenance and wall times aside).

A golden file is regenerated only by a commit that names the fields that changed and why, with a
CHANGELOG line: ``python tests/test_golden.py --regen``.

Numbers compare to 1e-12 relative: the same seed gives the same samples, and a refactoring may
only reassociate floating-point sums (a last-digit change), never move a result.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = Path(__file__).resolve().parent / "golden"
STUDY = "studies/a2_probabilistic/a2_study.toml"

#: name -> CLI arguments (after ``flexbarrier``); each is run with ``--json``.
CASES = {
    "assess_a2": ["assess", "flexbarrier/examples/a2.toml"],
    "assess_a2_dynamic": ["assess", "flexbarrier/examples/a2_dynamic.toml"],
    "march_b1": ["march", "flexbarrier/examples/a2.toml", "--mechanism", "pile-up-lo2000", "--dt", "0.2",
                 "--t-max", "7", "--scheme", "report"],
    "simulate_a2": ["simulate", STUDY, "--samples", "20000"],
    "sensitivity_a2": ["sensitivity", STUDY, "--samples", "4096"],
    "calibrate_a2": ["calibrate", STUDY, "--target", "1e-3", "--samples", "20000"],
    "select_a2": ["select", STUDY, "--target", "1e-3", "--samples", "20000"],
}

def run(args) -> dict:
    cmd = [sys.executable, "-m", "flexbarrier", *args, "--json"]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, check=True)
    return json.loads(done.stdout)


#: the golden cases that take seconds run with the slow tests (the rest in the edit-test loop)
SLOW = {"sensitivity_a2", "assess_a2_dynamic", "select_a2", "simulate_a2", "calibrate_a2"}


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n in SLOW else n for n in sorted(CASES)])
def test_job_json_equals_golden(name, json_differences):
    golden = json.loads((GOLDEN / f"{name}.json").read_text())
    diff = json_differences(golden, run(CASES[name]))
    assert not diff, "\n".join(diff[:20])


def test_differences_sees_a_changed_number(json_differences):
    assert json_differences({"a": [1.0, 2.0]}, {"a": [1.0, 2.0 * (1 + 1e-9)]})
    assert not json_differences({"a": [1.0, 2.0]}, {"a": [1.0, 2.0 * (1 + 1e-15)]})
    assert json_differences({"a": 1}, {"b": 1})
    assert not json_differences({"a": 1, "wall_time_s": 1.0}, {"a": 1, "wall_time_s": 2.0})


if __name__ == "__main__" and "--regen" in sys.argv:
    from conftest import strip  # run as a script, tests/ is on the path
    GOLDEN.mkdir(exist_ok=True)
    for case, argv in CASES.items():
        (GOLDEN / f"{case}.json").write_text(json.dumps(strip(run(argv)), indent=1, sort_keys=True) + "\n")
        print("wrote", case)
