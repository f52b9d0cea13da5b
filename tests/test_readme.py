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


# ---------------------------------------------------------------- the README's numbers, recomputed
# (issue 29: numbers regenerated from the code, so that a change that moves one fails here)
import copy  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

README = (ROOT / "README.md").read_text()


def said(text):
    """The README says ``text``, allowing its line breaks."""
    return " ".join(text.split()) in " ".join(README.split())


def test_the_quick_start_and_python_numbers():
    import flexbarrier as fb
    from flexbarrier import Scene, assess
    df = assess(Scene.from_toml(ROOT / "flexbarrier" / "examples" / "a2.toml")).set_index("mechanism")
    e, h = df.energy_kJ, df.attrs["energy_height_m"]
    assert said(f"pile-up {e['pile-up-lo2000']:,.0f} kJ governs; run-up {e['run-up']:,.0f} kJ; energy height "
                f"{h:.2f} m")
    r = fb.pileup_lo2000(volume=300, density=1800, velocity=np.array([6.0, 9.0, 12.0]), discharge=13.5,
                         basal_friction_angle=11, path_angle=0)
    assert said("array([ " + ", ".join(f"{v:.1f}" for v in r.energy / 1e3) + "])")


def test_the_load_case_numbers_at_a2():
    from flexbarrier import Scene, assess
    from flexbarrier.io import read_toml
    d = read_toml(ROOT / "flexbarrier" / "examples" / "a2.toml")
    d["barrier"] = {"height": 5.0, "width": 3.0}
    rec = assess(Scene.from_dict(d)).set_index("mechanism").loc["pile-up-lo2000"]
    c = rec["load_cases_kN"]
    assert said(f"a full 5 m x 3 m barrier takes {c['full']:,.0f} kN at K = 1 against Lo's F_A of {c['front']:,.0f} "
                f"kN, {c['surge']:,.0f} kN in the surge case and {c['overflow']:,.0f} kN overflowing "
                f"({rec['overtopped_volume_m3']:,.0f} m³ of its 300 m³")


def test_the_time_marching_numbers():
    from flexbarrier import Scene, march, runup
    # Table B2 is A.2's run-up with a frictionless ramp (flexbarrier/examples/a2_no_ramp_friction.toml)
    x = Scene.from_toml(ROOT / "flexbarrier" / "examples" / "a2_no_ramp_friction.toml").inputs()
    m = march(x, "run-up", dt=0.5, t_max=15.5, scheme="report")
    closed = float(runup(300.0, 1800.0, 9.0, 0.5, 13.5, 11.0, 0.0, 0.0).energy) / 1e3
    total = float(m.design_energy) / 1e3
    assert said(f"total, {total:.0f} kJ, is {100 * (total / closed - 1):.1f} % above the closed form {closed:.0f} kJ")


@pytest.mark.slow
def test_the_dynamic_numbers_at_a2():
    from flexbarrier import BarrierCurve, Scene, assess, interaction_ivp
    from flexbarrier.io import read_toml
    d = read_toml(ROOT / "flexbarrier" / "examples" / "a2_dynamic.toml")
    k1 = assess(Scene.from_dict(d)).set_index("mechanism").loc["pile-up-lo2000"]
    d2 = copy.deepcopy(d)
    d2.setdefault("model", {})["earth_pressure_coefficient"] = 0.5
    k05 = assess(Scene.from_dict(d2)).set_index("mechanism").loc["pile-up-lo2000"]
    assert said(f"falls to the 3000 kJ curve's brake plateau ({k1['peak_force_kN']:,.0f} kN) and the net holds at "
                f"{k1['max_deflection_m']:.2f} m; at K = 0.5 it holds at {k05['max_deflection_m']:.2f} m and "
                f"{k05['peak_force_kN']:,.0f} kN, and the overflow case ({k05['load_cases_kN']['overflow']:,.0f} kN)")
    curve = BarrierCurve.from_rating("brake", energy_rating_kJ=3000, max_deflection=6.0)
    a2 = dict(volume=300, density=1800, velocity=9, depth=0.5, width=3, basal_friction_angle=11, path_angle=0)
    r = interaction_ivp(a2, curve, barrier_mass=2000.0, damping=2e4)
    assert said(f"# about {r.barrier_energy / 1e3:.0f} kJ, {r.peak_force / 1e3:.0f} kN, {r.max_deflection:.2f} m")
    r = interaction_ivp(dict(a2, deposit_angle=11, earth_pressure_coefficient=0.5), curve, barrier_mass=2000.0,
                        damping=2e4, barrier_height=5.0)
    assert said(f"# {r.static_force / 1e3:.0f} kN, about {r.peak_force / 1e3:.0f} kN, {r.max_deflection:.2f} m")


def test_the_risk_example_numbers():
    import json
    s = json.loads((ROOT / "studies" / "risk_hk_example" / "summary.json").read_text())
    rate = s["candidates"]["FX-8000"]["failure_rate"]
    assert round(1 / rate, -2) == 500 and said("the 8,000 kJ one fails once in about 500 years")
    assert s["design_event_selected"] is None and said("no product passes the 100-year design event alone")
    assert not s["candidates"]["FX-5000"]["feasible"] and said("rules out the 5,000 kJ one")
