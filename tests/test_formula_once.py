"""Each formula once (issue 11): the expressions of eqs. 6.2, 6.3b and 6.14 are written in one
function each, in flexbarrier/physics, and everything else calls it. The check reads the code of
every module (comments and docstrings stripped) with a pattern for each expression."""

import io
import re
import tokenize
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "flexbarrier"

#: equation -> (pattern of its expression in code, the one file allowed to hold it)
FORMULAS = {
    "6.2  mu cos(theta) - sin(theta)": (r"\*\s*(np|math)\.cos\([^)]*\)\s*-\s*(np|math)\.sin\(", "physics/pileup.py"),
    "6.3b (g h)^0.6 of Hübl": (r"\(\s*G\s*\*.*?\)\s*\*\*\s*0\.6|G\s*\*\*\s*(0\.6|HUBL_DEPTH_EXPONENT)",
                               "physics/pileup.py"),
    "6.14 sin(theta) + mu cos(theta)": (r"sin\w*\s*\+\s*\w+\s*\*\s*(np\.cos\(|cos_theta)", "physics/runup.py"),
}


def code_only(path: Path) -> str:
    """The source without comments and string literals (docstrings included)."""
    out = []
    for tok in tokenize.generate_tokens(io.StringIO(path.read_text()).readline):
        if tok.type not in (tokenize.COMMENT, tokenize.STRING):
            out.append(tok.string)
    return "".join(out)


@pytest.mark.parametrize("name", FORMULAS)
def test_each_formula_is_written_once(name):
    pattern, home = FORMULAS[name]
    places = {}
    for path in ROOT.rglob("*.py"):
        n = len(re.findall(pattern, code_only(path)))
        if n:
            places[str(path.relative_to(ROOT))] = n
    assert places == {home: 1}, places


def test_the_check_finds_a_copy(tmp_path):
    copy = tmp_path / "copy.py"
    copy.write_text("d = mu * np.cos(theta) - np.sin(theta)\nk = 5.0 * (G * h) ** 0.6\n"
                    "loss = sin_theta + mu * cos_theta\n")
    text = code_only(copy)
    for pattern, _ in FORMULAS.values():
        assert re.search(pattern, text)
