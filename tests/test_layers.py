"""The layers run one way (docs/architecture.md): a module imports only modules of its own
layer or below it. Walks the AST of every module, function-local imports included, so that a
cycle cannot hide inside a function."""

from __future__ import annotations

import ast
import importlib
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: Layer of each module, bottom first; a module may import its own layer and those below.
LAYERS = [
    ("reliability", "reliability"),
    ("errors", ("flexbarrier.errors", "flexbarrier._version", "flexbarrier.documents",    # leaves
                "flexbarrier._figure_rules")),
    ("physics", "flexbarrier.physics"),
    ("io", ("flexbarrier.io", "flexbarrier.risk_inputs")),   # files read: scenes, catalogues, hazard, exposure
    ("scene", ("flexbarrier.scene", "flexbarrier.analysis", "flexbarrier.plausibility")),
    ("dem", "flexbarrier.dem"),          # the DEM job's driver, figure and the engine's own script
    ("model", "flexbarrier.model"),      # the model pipeline: plan, evaluate, judge, outputs (issue 25)
    ("study", ("flexbarrier.study", "flexbarrier.uncertain", "flexbarrier.assessment", "flexbarrier.sheet")),
    ("jobs", ("flexbarrier.jobs", "flexbarrier.plots")),
    ("cli", ("flexbarrier.cli", "flexbarrier.cli_args", "flexbarrier.__main__", "flexbarrier._entry")),
]
#: Third-party packages the physics may use (besides the standard library).
PHYSICS_THIRD_PARTY = {"numpy", "scipy", "numba"}
#: The package facades and the deprecated shims are exempt: they only re-export.
EXEMPT = {"flexbarrier", "reliability"}


def layer_of(module: str) -> int | None:
    for rank, (_, prefixes) in enumerate(LAYERS):
        for p in (prefixes,) if isinstance(prefixes, str) else prefixes:
            if module == p or module.startswith(p + "."):
                return rank
    return None


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def imports(source: str, module: str, is_package: bool):
    """(imported module, line) for every import statement in ``source``."""
    package = module if is_package else module.rpartition(".")[0]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name, node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            names = [f"{target}.{a.name}" for a in node.names]
            # "from . import x" names a module x when x is one
            for full in names:
                yield (full if layer_of(full) is not None and not node.module else target), node.lineno


def violations(source: str, module: str, is_package: bool = False) -> list[str]:
    own = layer_of(module)
    out = []
    if own is None or module in EXEMPT:
        return out
    for target, line in imports(source, module, is_package):
        top = target.split(".")[0]
        rank = layer_of(target)
        if module.startswith("reliability") and top == "flexbarrier":
            out.append(f"{module}:{line} imports {target}: reliability never imports flexbarrier")
        elif rank is not None and rank > own and target not in EXEMPT:
            out.append(f"{module}:{line} imports {target} (layer {LAYERS[rank][0]} above {LAYERS[own][0]})")
        elif LAYERS[own][0] == "physics" and rank is None and top not in sys.stdlib_module_names \
                and top not in PHYSICS_THIRD_PARTY and top != "flexbarrier":
            out.append(f"{module}:{line} imports {target}: physics uses numpy and scipy only")
        elif LAYERS[own][0] in ("errors", "physics") and top == "flexbarrier" and target in EXEMPT:
            out.append(f"{module}:{line} imports the package facade {target}")
    return out


def sources():
    for pkg in ("flexbarrier", "reliability"):
        for path in sorted((ROOT / pkg).rglob("*.py")):
            yield path


def test_every_module_imports_only_its_layer_or_below():
    found = []
    for path in sources():
        found += violations(path.read_text(), module_name(path), path.name == "__init__.py")
    assert not found, "\n".join(found)


def test_every_module_has_a_layer():
    missing = [module_name(p) for p in sources()
               if layer_of(module_name(p)) is None and module_name(p) not in EXEMPT]
    assert missing == []


@pytest.mark.parametrize("line", ["from ..scene import Scene", "from flexbarrier.study import Study",
                                  "def f():\n    from .. import jobs", "import pandas"])
def test_the_check_fails_when_physics_imports_upward(line):
    assert violations(line, "flexbarrier.physics.pileup")


def test_the_check_fails_when_reliability_imports_flexbarrier():
    assert violations("from flexbarrier.physics import pileup", "reliability.montecarlo")
    assert not violations("from .errors import InputError", "reliability.distributions")


def _module_imports(rel: str):
    path = ROOT / rel
    return [t for t, _ in imports(path.read_text(), module_name(path), path.name == "__init__.py")]


def test_the_study_layer_reaches_the_physics_only_through_the_model():
    """Issue 25: study.py, assessment.py and the jobs import nothing from physics/ (the sheet may:
    it shows the equations); they read the mechanism facts through flexbarrier.model."""
    files = ["flexbarrier/study.py", "flexbarrier/assessment.py"] + [
        str(p.relative_to(ROOT)) for p in sorted((ROOT / "flexbarrier" / "jobs").glob("*.py"))]
    found = [(f, t) for f in files for t in _module_imports(f) if t.startswith("flexbarrier.physics")]
    assert found == []


def test_the_judge_imports_numpy_only():
    assert set(_module_imports("flexbarrier/model/judge.py")) <= {"__future__", "numpy"}


def test_the_physics_check_of_the_study_layer_can_fail():
    assert [t for t, _ in imports("from .physics.runup import energy_height", "flexbarrier.study", False)
            if t.startswith("flexbarrier.physics")]


def test_errors_import_nothing_of_flexbarrier():
    src = (ROOT / "flexbarrier" / "errors.py").read_text()
    assert [t for t, _ in imports(src, "flexbarrier.errors", False) if t.startswith("flexbarrier")] == []


def test_user_errors_share_one_base():
    from flexbarrier.errors import BarrierCurveError, HydrographError, SceneError
    from reliability import InputError, SpecError
    for cls in (SceneError, HydrographError, BarrierCurveError, SpecError):
        assert issubclass(cls, InputError) and issubclass(cls, ValueError)
    e = SceneError("debris.volume", "must be > 0 m^3", -3.0)
    assert (e.field, e.rule, e.value, str(e)) == ("debris.volume", "must be > 0 m^3", -3.0,
                                                   "debris.volume: must be > 0 m^3, got -3.0")


@pytest.mark.parametrize("old", ["existing", "pileup", "runup", "mechanisms", "hydrograph", "timemarch",
                                 "interaction", "assess"])
def test_the_removed_module_shims_are_gone_and_the_functions_stay(old):
    """Issue 25 removed the never-released shims of the old module paths (CHANGELOG): importing
    one fails plainly, and the public functions that shared two of their names still compute
    (A.2: run-up 799.0 kJ, Appendix A.2; governed by the pile-up, Lo form, 2,322 kJ, erratum E5)."""
    import flexbarrier
    from flexbarrier import Scene
    with pytest.raises(ModuleNotFoundError):
        importlib.import_module(f"flexbarrier.{old}")
    r = flexbarrier.runup(volume=300, density=1800, velocity=9, depth=0.5, discharge=13.5,
                          ramp_friction_angle=11, deposit_angle=11, path_angle=0)
    assert round(r.energy / 1e3, 1) == 799.0
    df = flexbarrier.assess(Scene(volume=300.0, density=1800.0, velocity=9.0, depth=0.5, discharge=13.5,
                                  basal_friction_angle=11.0, deposit_angle=11.0, path_angle=0.0))
    gov = df[df.governing].iloc[0]
    assert gov.mechanism == "pile-up-lo2000" and round(gov.energy_kJ) == 2322


def _fresh(code: str) -> str:
    import subprocess
    return subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                          check=True).stdout.strip()


def test_importing_the_package_loads_no_numpy():
    """Issue 12: every name of the facade loads on first use, so the console entry point sets up
    the process before numpy is imported."""
    assert _fresh("import sys, flexbarrier; print('numpy' in sys.modules)") == "False"
    assert _fresh("import sys, flexbarrier; flexbarrier.pileup_lo2000; print('numpy' in sys.modules)") == "True"


@pytest.mark.parametrize("preset, expected", [(None, "1"), ("3", "3")])
def test_the_entry_point_asks_one_blas_thread_unless_told(preset, expected):
    import os
    code = ("import os, flexbarrier.cli as c, flexbarrier._entry as e\n"
            "c.run = lambda: print(os.environ.get('OPENBLAS_NUM_THREADS'))\n"
            "e.run()\n")
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    if preset is not None:
        env["OPENBLAS_NUM_THREADS"] = preset
    import subprocess
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True,
                         env=env).stdout.strip()
    assert out == expected


def test_the_code_cites_only_documents_in_the_repository():
    """Issue 11: a docstring's or comment's citation of a Markdown file names one that exists (nine
    once cited a DESIGN.md the repository does not have). ``FILE.md`` is the metavar of the CLI
    flag for a file the user names (``--sheet FILE.md``)."""
    import re
    missing = set()
    for path in sources():
        for name in re.findall(r"[A-Za-z0-9_./-]+\.md\b", path.read_text()):
            if name != "FILE.md" and not (ROOT / name).exists():
                missing.add(f"{path.relative_to(ROOT)}: {name}")
    assert not missing, sorted(missing)
