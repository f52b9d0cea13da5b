"""Golden outputs: the JSON of every job on the bundled examples, taken before the layout move
of the architecture issue and compared on every run (provenance and wall times aside).

A golden file is regenerated only by a commit that names the fields that changed and why, with a
CHANGELOG line: ``python tests/test_golden.py --regen``.

Numbers compare to 1e-12 relative: the same seed gives the same samples, and a refactoring may
only reassociate floating-point sums (a last-digit change), never move a result.
"""

from __future__ import annotations

import json
import math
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

#: Keys whose values depend on the machine or the moment, not on the inputs and the seed.
VOLATILE = {"provenance", "wall_time_s"}


def run(args) -> dict:
    cmd = [sys.executable, "-m", "flexbarrier", *args, "--json"]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, check=True)
    return json.loads(done.stdout)


def strip(obj):
    if isinstance(obj, dict):
        return {k: strip(v) for k, v in obj.items() if k not in VOLATILE}
    if isinstance(obj, list):
        return [strip(v) for v in obj]
    return obj


def differences(a, b, path="$"):
    """Paths at which two JSON values differ (floats to 1e-12 relative)."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = [f"{path}.{k}: only in {'golden' if k in a else 'new'}" for k in sorted(set(a) ^ set(b))]
        for k in sorted(set(a) & set(b)):
            out += differences(a[k], b[k], f"{path}.{k}")
        return out
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{path}: length {len(a)} != {len(b)}"]
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in differences(x, y, f"{path}[{i}]")]
    if isinstance(a, float) or isinstance(b, float):
        if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
            if math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-300) or (a != a and b != b):
                return []
        return [f"{path}: {a!r} != {b!r}"]
    return [] if a == b else [f"{path}: {a!r} != {b!r}"]


#: the golden cases that take seconds run with the slow tests (the rest in the edit-test loop)
SLOW = {"sensitivity_a2", "assess_a2_dynamic", "select_a2", "simulate_a2", "calibrate_a2"}


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n in SLOW else n for n in sorted(CASES)])
def test_job_json_equals_golden(name):
    golden = json.loads((GOLDEN / f"{name}.json").read_text())
    new = strip(run(CASES[name]))
    diff = differences(golden, new)
    assert not diff, "\n".join(diff[:20])


def test_differences_sees_a_changed_number():
    assert differences({"a": [1.0, 2.0]}, {"a": [1.0, 2.0 * (1 + 1e-9)]})
    assert not differences({"a": [1.0, 2.0]}, {"a": [1.0, 2.0 * (1 + 1e-15)]})
    assert differences({"a": 1}, {"b": 1})


if __name__ == "__main__" and "--regen" in sys.argv:
    GOLDEN.mkdir(exist_ok=True)
    for case, argv in CASES.items():
        (GOLDEN / f"{case}.json").write_text(json.dumps(strip(run(argv)), indent=1, sort_keys=True) + "\n")
        print("wrote", case)
