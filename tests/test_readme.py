"""The README's quick start is what CI runs: its second command is `.ci/run`'s, word for word."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def quick_start():
    text = (ROOT / "README.md").read_text()
    section = text.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    return [b.strip() for b in re.findall(r"```\n(.*?)```", section, flags=re.S)]


def test_ci_runs_the_readmes_test_command():
    install, tests = quick_start()[:2]
    assert tests.splitlines()[-1] in (ROOT / ".ci" / "run").read_text().splitlines()
    assert "pytest" in tests and '".[test]"' in tests


def test_the_first_command_runs_a_bundled_example():
    install = quick_start()[0]
    example = install.split("flexbarrier assess ", 1)[1].split()[0]
    assert (ROOT / example).exists() and "pip install ." in install
