"""No function takes more than 8 positional parameters (issue 25), outside the compiled kernels
(numba takes positional arrays only) and the public physics signatures (the report's equations,
argument for argument, as the physics functions document them)."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LIMIT = 8
KERNELS = {"flexbarrier/physics/_kernel.py", "flexbarrier/physics/_march_kernel.py"}


def positional(fn: ast.FunctionDef) -> int:
    names = [a.arg for a in fn.args.posonlyargs + fn.args.args]
    return len([n for n in names if n not in ("self", "cls")])


def too_many(src: str, rel: str) -> list[str]:
    found = []
    for node in ast.walk(ast.parse(src)):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and positional(node) > LIMIT:
            public_physics = rel.startswith("flexbarrier/physics/") and not node.name.startswith("_")
            if not public_physics:
                found.append(f"{rel}:{node.lineno} {node.name} ({positional(node)} positional)")
    return found


def test_no_function_takes_more_than_eight_positional_parameters():
    found = []
    for path in sorted([*ROOT.glob("flexbarrier/**/*.py"), *ROOT.glob("reliability/**/*.py")]):
        rel = str(path.relative_to(ROOT))
        if rel not in KERNELS:
            found += too_many(path.read_text(), rel)
    assert not found, "\n".join(found)


def test_the_check_sees_nine():
    assert too_many("def f(a, b, c, d, e, f, g, h, i):\n    pass\n", "flexbarrier/jobs/x.py")
    assert not too_many("def f(self, a, b, c, d, e, f, g, h, *, i):\n    pass\n", "flexbarrier/jobs/x.py")
    assert not too_many("def f(a, b, c, d, e, f, g, h, i):\n    pass\n", "flexbarrier/physics/pileup.py")
