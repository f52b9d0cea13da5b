"""No function over 60 lines outside the tests, docstrings aside (issue 11): a reader can hold one
on a screen. The check walks the AST of the packages, the studies and the benchmarks."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LIMIT = 60


def long_functions(source: str, limit: int = LIMIT):
    """(name, lines) of every function whose body, its docstring aside, is longer than ``limit``."""
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if (isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant)
                    and isinstance(body[0].value.value, str)):
                body = body[1:]
            if body:
                lines = body[-1].end_lineno - body[0].lineno + 1
                if lines > limit:
                    out.append((node.name, lines))
    return out


def test_no_function_is_over_60_lines():
    found = []
    for folder in ("flexbarrier", "reliability", "studies", "benchmarks"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            if "output" in path.parts:
                continue
            found += [f"{path.relative_to(ROOT)}: {name} ({n} lines)" for name, n in long_functions(path.read_text())]
    assert not found, "\n".join(found)


def test_the_check_finds_a_long_function_and_ignores_its_docstring():
    body = "".join(f"    x{i} = {i}\n" for i in range(LIMIT))
    doc = '    """' + "\n" * 30 + '    """\n'
    assert long_functions("def f():\n" + doc + body) == []
    assert long_functions("def f():\n" + body + "    return x0\n") == [("f", LIMIT + 1)]
