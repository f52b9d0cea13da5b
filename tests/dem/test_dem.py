"""Section 4 with the DEM engine (issue 15): the contact law, conservation, the force at rest, the
two mechanisms, and bad input.

References: the restitution of a linear spring-dashpot contact cut at zero force (an independent
integration, :func:`flexbarrier.dem.no_tension_restitution`); the down-slope weight less the base
friction of the retained mass, m g (sin a - tan phi cos a), for a deposit at rest on a rigid wall
(statics); Figure 4.2 of the report for the mechanisms.

The engine is optional (Debian's ``yade``). Its tests skip where it is absent -- and fail when
CI=true, so that CI, which installs it (.ci/run), always runs them.
"""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from flexbarrier import dem
from flexbarrier.scene import Scene


def needs_engine(test):
    """The engine tests: skipped without Yade, failed without it under CI=true (conftest's ``yade``)."""
    return pytest.mark.usefixtures("yade")(test)


SCENE = dict(debris=dict(volume=60.0, density=1800.0, velocity=6.0, depth=0.5, width=2.0),
             site=dict(basal_friction_angle=11.0), barrier=dict(height=4.0, width=2.0))


def scene():
    return Scene.from_dict(SCENE)


# --------------------------------------------------------------------------- without the engine
def test_the_spec_follows_the_scene_and_the_report():
    s = dem.dem_spec(scene(), {"particles": 500})
    assert s["friction_deg"] == 0.1 and s["damping_ratio"] == 0.4          # Table 4.1, viscous
    assert s["radius"] == 0.135 and s["contact_time"] == 0.010 and s["local_damping"] == 0.05
    assert s["particle_density"] == pytest.approx(1800.0 / 0.6)            # bulk / solid fraction
    assert s["channel_width"] == 2.0 and s["barrier_height"] == 4.0        # the scene's barrier
    # approach: a block reaches U0 = 6 m/s after U0^2 / (2 g (sin 30 - tan 0.1 cos 30)) = 3.68 m
    a = math.radians(30.0)
    assert s["approach_length"] == pytest.approx(36 / (2 * 9.81 * (math.sin(a) - math.tan(math.radians(0.1))
                                                                     * math.cos(a))))
    f = dem.dem_spec(scene(), {"material": "frictional"})
    assert (f["friction_deg"], f["damping_ratio"]) == (14.0, 0.2)


@pytest.mark.parametrize("table, message", [
    ({"material": "sand"}, "dem.material: must be 'viscous', 'frictional' or 'custom', got 'sand'"),
    ({"particles": 1}, "dem.particles: must be a whole number from 2 to 200,000, got 1"),
    ({"particles": 2.5}, "dem.particles: must be a whole number"),
    ({"slope": 95.0}, "dem.slope: must be <= 60.0, got 95.0"),
    ({"solid_fraction": 0.9}, "dem.solid_fraction: must be <= 0.74"),
    ({"material": "custom", "friction_angle": 20.0}, "'custom' needs dem.damping_ratio"),
    ({"material": "frictional", "slope": 10.0}, "dem.slope: must exceed the friction angle (14 deg)"),
    ({"particle_radius": -0.1}, "dem.particle_radius: must be > 0.0"),
    ({"partcles": 10}, "dem.partcles: is not a [dem] key"),
])
def test_bad_dem_tables_one_line(table, message):
    with pytest.raises(ValueError) as exc:
        dem.dem_spec(scene(), table)
    assert message in str(exc.value) and "\n" not in str(exc.value)


def test_a_curve_barrier_needs_the_scenes_curve():
    with pytest.raises(ValueError, match="barrier.curve: is required by --barrier curve"):
        dem.dem_spec(scene(), {}, barrier="curve")


def test_the_diagnosis_criterion():
    assert dem.diagnose(-11.2, 14.0) == "run-up"         # the probe's frictional wedge
    assert dem.diagnose(0.8, 0.1) == "pile-up"           # its viscous pool
    assert dem.diagnose(-2.0, 0.1) == "pile-up" and dem.diagnose(-4.0, 0.1) == "run-up"
    assert dem.diagnose(float("nan"), 14.0) is None       # no deposit: no verdict, never a guess


def test_surface_angle_of_known_profiles():
    # profiles in the channel frame (x down a 30 deg bed, height normal to it): a surface parallel
    # to the bed falls toward the barrier at 30 deg; a horizontal one rises in the channel frame
    # at tan 30, and is 0 deg from the horizontal
    r = 0.135
    xs = [float(x) for x in range(10)]
    parallel = [[x, 1.0] for x in xs]
    level = [[x, 1.0 + x * math.tan(math.radians(30))] for x in xs]
    assert dem.surface_angle(parallel, 30.0, r) == pytest.approx(-30.0)
    assert dem.surface_angle(level, 30.0, r) == pytest.approx(0.0, abs=1e-9)
    assert math.isnan(dem.surface_angle([[0.0, 1.0]], 30.0, r))
    # a level pool brimming over a 4 m barrier: its crest bins stand at 4 m whatever the mechanism,
    # and are left out of the fit (with them the level pool read -4.4 deg in the Section 4 study)
    brim = [[x, min(0.5 + x * math.tan(math.radians(30)), 4.0)] for x in xs + [10.0, 11.0, 12.0]]
    assert dem.surface_angle(brim, 30.0, r, barrier_height=4.0) == pytest.approx(0.0, abs=1e-9)
    assert dem.surface_angle(brim, 30.0, r) < -3.0


def test_without_the_engine_the_job_says_how_to_install_it(tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path))             # no yade on the PATH
    path = tmp_path / "s.toml"
    path.write_text('[debris]\nvolume = 60.0\ndensity = 1800.0\nvelocity = 6.0\ndepth = 0.5\nwidth = 2.0\n'
                    '[site]\nbasal_friction_angle = 11.0\n')
    p = subprocess.run([sys.executable, "-m", "flexbarrier", "dem", str(path)], capture_output=True, text=True,
                       env=dict(os.environ, PATH=str(tmp_path)))
    assert p.returncode == 2
    assert p.stderr.strip().splitlines() == [
        "flexbarrier: error: dem.engine: Yade is not installed (install it with: "
        "apt-get install -y --no-install-recommends yade)"]


@pytest.mark.slow   # runs the engine
# --------------------------------------------------------------------------- with the engine
@needs_engine
@pytest.mark.parametrize("beta", [0.4, 0.2])
def test_contact_law_restitution_of_two_spheres(beta):
    """Yade's ViscElMat cuts the contact force at zero (no tension), so the restitution is not the
    nominal exp(-pi beta / sqrt(1 - beta^2)) it is given (0.25 at the report's 0.4) but that of
    the cut oscillator (0.36): the independent integration is the reference."""
    r = dem.collision_restitution(beta)
    assert r["restitution"] == pytest.approx(dem.no_tension_restitution(beta), rel=5e-3)
    assert r["restitution"] > r["expected_restitution"]


@pytest.fixture(scope="module")
def viscous_small(tmp_path_factory, yade):
    """A few hundred viscous spheres in a narrow channel onto a rigid wall, run to rest."""
    out = tmp_path_factory.mktemp("dem")
    table = {"particles": 400, "particle_density": 1800.0, "channel_width": 1.0, "barrier_height": 3.0,
             "approach_length": 3.0, "duration": 30.0, "time_limit": 240.0}
    return dem.run(scene(), table, out=out, seed=1)


@needs_engine
@pytest.mark.slow
def test_mass_is_conserved(viscous_small):
    d = viscous_small
    assert d["lost_volume_m3"] == 0.0
    parts = d["retained_volume_m3"] + d["overtopped_volume_m3"] + d["in_flight_volume_m3"]
    assert parts == pytest.approx(d["released_volume_m3"], rel=1e-12)
    assert d["retained_volume_m3"] > 0.9 * d["released_volume_m3"]


@needs_engine
@pytest.mark.slow
def test_force_at_rest_on_a_rigid_wall_is_the_net_downslope_weight(viscous_small):
    d = viscous_small
    assert d["status"] == "finished", d["status"]
    a, phi = math.radians(30.0), math.radians(0.1)
    expected = d["retained_mass_kg"] * 9.81 * (math.sin(a) - math.tan(phi) * math.cos(a)) / 1e3
    assert d["final_force_kN"] == pytest.approx(expected, rel=0.05)


def test_how_sure_a_diagnosis_is():
    """issue 26: margin = theta_s + max(3 deg, phi/2), > 0 on the pile-up side; "marginal" within 2 deg
    of the line, under three particle diameters deep at the barrier or fitted over under five bins."""
    from flexbarrier.dem.diagnosis import diagnosis_margin, diagnosis_status, honesty_fields
    assert diagnosis_margin(-11.2, 14.0) == pytest.approx(-4.2)            # the probe's frictional wedge: run-up
    assert diagnosis_margin(0.8, 0.1) == pytest.approx(3.8)                # its viscous pool: pile-up
    assert diagnosis_margin(float("nan"), 14.0) is None
    r = 0.135                                                               # 3 diameters = 0.81 m
    assert diagnosis_status(3.8, 2.0, r, bins=8) == "clear"
    assert diagnosis_status(1.9, 2.0, r, bins=8) == "marginal" == diagnosis_status(-1.9, 2.0, r, bins=8)
    assert diagnosis_status(3.8, 0.80, r, bins=8) == "marginal"            # thin at the barrier
    assert diagnosis_status(3.8, 2.0, r, bins=4) == "marginal"             # a heap under 2.5 m long
    assert diagnosis_status(None, 2.0, r) == "marginal"                   # a deposit too small to fit a surface to
    assert diagnosis_status(None, 0.0, r) is None                          # no deposit: nothing to judge
    # a level pool 1 m deep over 10 bins of a 30 deg bed: clear, its depth the last bin's
    level = [[float(x), 1.0 + x * math.tan(math.radians(30))] for x in range(10)]
    f = honesty_fields(level, dem.surface_angle(level, 30.0, r), 0.1, r)
    assert f["diagnosis_status"] == "clear" and f["fitted_bins"] == 10
    assert f["deposit_depth_at_barrier_m"] == pytest.approx(1.0 + 9 * math.tan(math.radians(30)))


@needs_engine
@pytest.mark.slow
def test_a_small_heap_is_marginal_and_its_force_unconverged():
    """250 frictional spheres at A.2's set-up come to rest as a heap three bins long against the wall:
    the criterion reads a rising surface ("pile-up"), which the document must call marginal."""
    from flexbarrier.scene import Scene as _Scene
    a2 = _Scene.from_toml(Path(__file__).resolve().parents[2] / "flexbarrier" / "examples" / "a2.toml")
    doc = dem.run(a2, {}, material="frictional", particles=250, threads=2)
    assert doc["fitted_bins"] < 5 and doc["diagnosis_status"] == "marginal", doc["fitted_bins"]   # 2-3 bins
    assert doc["force_basis"].startswith("not converged") and "MARGINAL" in doc.text()


@needs_engine
@pytest.mark.slow
def test_convergence_runs_three_particle_counts():
    doc = dem.convergence(scene(), dict(RUNG["dem"], particles=240), threads=2)
    c = doc["convergence"]
    assert c["particles"] == [60, 120, 240] and doc["particles"] == 240 and len(c["peak_force_kN"]) == 3
    change = abs(c["peak_force_kN"][2] - c["peak_force_kN"][1]) / c["peak_force_kN"][2]
    assert c["relative_change_top_two"] == pytest.approx(change) and c["converged"] == (change < 0.1)
    assert doc["force_basis"].startswith("converged" if change < 0.1 else "not converged")

@needs_engine
@pytest.mark.slow
def test_the_two_materials_give_the_two_mechanisms(tmp_path):
    """Figure 4.2: viscous debris piles up (a level pool), frictional debris runs up a wedge.
    2,000 spheres: a few hundred are one layer and cannot tell a wedge from a pool."""
    got = {}
    for material in ("viscous", "frictional"):
        table = {"particles": 2000, "particle_density": 1800.0, "channel_width": 2.0, "barrier_height": 4.0,
                 "approach_length": 6.0, "duration": 14.0, "time_limit": 300.0}
        got[material] = dem.run(scene(), table, material=material, seed=2, threads=2)
    assert got["viscous"]["diagnosed_mechanism"] == "pile-up", got["viscous"]["deposit_surface_angle_deg"]
    assert got["frictional"]["diagnosed_mechanism"] == "run-up", got["frictional"]["deposit_surface_angle_deg"]


@needs_engine
@pytest.mark.slow
def test_the_cli_writes_json_and_figure(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('[debris]\nvolume = 60.0\ndensity = 1800.0\nvelocity = 6.0\ndepth = 0.5\nwidth = 2.0\n'
                    '[site]\nbasal_friction_angle = 11.0\n[barrier]\nheight = 3.0\nwidth = 1.0\n'
                    '[dem]\nparticles = 150\nchannel_width = 1.0\napproach_length = 2.0\nduration = 3.0\n')
    out = tmp_path / "out"
    p = subprocess.run([sys.executable, "-m", "flexbarrier", "dem", str(path), "--json", "--out", str(out)],
                       capture_output=True, text=True)
    assert p.returncode in (0, 3), p.stderr
    doc = json.loads(p.stdout)
    for key in ("diagnosed_mechanism", "status", "seed", "peak_force_kN", "final_force_kN", "max_deflection_m",
                "barrier_work_kJ", "retained_volume_m3", "overtopped_volume_m3", "deposit_surface_angle_deg",
                "front_velocity_m_s", "front_depth_m", "particles", "provenance"):
        assert key in doc
    assert doc["max_deflection_m"] is None and doc["barrier_work_kJ"] is None       # a rigid wall
    assert {"engine", "version", "threads", "wall_time_s"} <= set(doc["provenance"])
    assert (out / "dem.png").stat().st_size > 10_000
    # the figure as tests/figure_check.py judges the jobs' (issue 29), redrawn from the document: a
    # 150-sphere deposit is marginal, and the title says so as the text does
    import matplotlib.figure
    from figure_check import problems
    from matplotlib.text import Text

    from flexbarrier.dem.figure import dem_figure
    seen = []
    real = matplotlib.figure.Figure.savefig

    def keep(fig, *args, **kwargs):
        seen.append((problems(fig), fig.get_suptitle()))
        assert all(t.get_fontsize() >= 9 for t in fig.findobj(Text) if t.get_text().strip())
        return real(fig, *args, **kwargs)
    try:
        matplotlib.figure.Figure.savefig = keep
        dem_figure(doc, tmp_path / "again.png")
    finally:
        matplotlib.figure.Figure.savefig = real
    assert seen and not seen[0][0], seen
    assert ("MARGINAL" in seen[0][1]) == (doc["diagnosis_status"] == "marginal"), seen
    # a run that did not come to rest exits 3 and leaves its folder without the manifest of a complete one
    assert (p.returncode == 0) == (doc["status"] == "finished") == (out / "MANIFEST.json").exists()


# --------------------------------------------------------------------------- the dem rung
RUNG = dict(SCENE, model=dict(fidelity="dem"),
            dem=dict(particles=150, channel_width=1.0, approach_length=2.0, duration=4.0, time_limit=120.0))


def test_the_dem_rung_is_refused_with_a_hydrograph_and_a_bad_dem_table():
    from flexbarrier.assessment import assessment
    from flexbarrier.study import Study
    bad = dict(RUNG, dem=dict(RUNG["dem"], particles=1))
    for make in (lambda: assessment(Scene.from_dict(bad)),
                 lambda: Study.from_dict(dict(bad, analysis=dict(seed=1, surrogate="pce"),
                                              uncertain={"velocity": {"distribution": "uniform", "lower": 4.0,
                                                                      "upper": 8.0}}))):
        with pytest.raises(Exception) as e:
            make()
        assert str(e.value).startswith("dem.particles: must be a whole number from 2 to 200,000")
    d = json.loads(json.dumps(RUNG))
    d["debris"]["hydrograph"] = str(Path(__file__).parents[2] / "flexbarrier" / "examples" / "surge.csv")
    with pytest.raises(Exception) as e:
        Scene.from_dict(d)
    assert "model.fidelity: 'dem' releases one block" in str(e.value)


def test_probabilistic_jobs_at_the_dem_rung_need_a_surrogate_and_a_custom_material():
    from flexbarrier.study import Study
    study = Study.from_dict(dict(RUNG, analysis=dict(samples=100, seed=1),
                                 uncertain={"velocity": {"distribution": "uniform", "lower": 4.0, "upper": 8.0}}))
    with pytest.raises(Exception) as e:
        study.job_model(seed=1)
    assert str(e.value).startswith("analysis.surrogate: is required at model.fidelity = 'dem'")
    with pytest.raises(Exception) as e:
        Study.from_dict(dict(RUNG, analysis=dict(samples=100, seed=1, surrogate="pce"),
                             uncertain={"basal_friction_angle": {"distribution": "uniform", "lower": 5, "upper": 15}}))
    assert str(e.value).startswith("uncertain.basal_friction_angle: at model.fidelity = 'dem' a sampled friction")


@needs_engine
@pytest.mark.slow
def test_assess_at_the_dem_rung_gives_the_closed_forms_and_one_dem_run():
    from flexbarrier.assessment import assessment, assessment_record
    rec = assessment_record(assessment(Scene.from_dict(RUNG)))
    closed = json.loads(json.dumps(RUNG))
    closed["model"]["fidelity"] = "closed-form"
    ref = assessment_record(assessment(Scene.from_dict(closed)))
    # the rows are the report's closed forms, number for number
    assert [m["energy_kJ"] for m in rec["mechanisms"]] == [m["energy_kJ"] for m in ref["mechanisms"]]
    d = rec["dem"]
    assert d["particles"] == 150 and d["diagnosed_mechanism"] in ("pile-up", "run-up", None)
    assert d["peak_force_kN"] >= d["final_force_kN"] > 0
    assert rec["fidelity"]["level"] == "dem"


@needs_engine
@pytest.mark.slow
def test_simulate_at_the_dem_rung_fits_a_pce_on_a_few_runs_and_states_their_cost():
    from flexbarrier.jobs import simulate
    from flexbarrier.study import Study
    study = Study.from_dict(dict(RUNG, analysis=dict(samples=4096, seed=1, surrogate="pce", surrogate_samples=4),
                                 uncertain={"velocity": {"distribution": "uniform", "lower": 4.0, "upper": 8.0}}))
    doc = simulate(study)
    cost = doc["fidelity"]["dem_cost"]
    assert cost["runs"] == 4 and cost["particles"] == 150 and cost["wall_time_s"] > 0
    assert sum(cost["diagnosed"].values()) == 4
    pce = doc["fidelity"]["surrogate"]["dem_peak_force_kN"]
    assert pce["n_train"] == 4 and pce["n_calls"] == 4          # the PCE's runs are the DEM runs counted
    out = doc["outputs"]["dem_peak_force_kN"]
    q = out["quantiles"]
    assert q["0.5"] <= q["0.9"] <= q["0.99"]
    # the governing E_B is the closed forms': the same as the closed-form level's for the same seed
    closed = json.loads(json.dumps(RUNG))
    closed["model"]["fidelity"] = "closed-form"
    ref = simulate(Study.from_dict(dict(closed, analysis=dict(samples=4096, seed=1),
                                        uncertain={"velocity": {"distribution": "uniform", "lower": 4.0,
                                                                "upper": 8.0}})))
    assert doc["outputs"]["energy_kJ"]["quantiles"] == ref["outputs"]["energy_kJ"]["quantiles"]


@needs_engine
@pytest.mark.slow
def test_the_dem_pce_spans_only_the_inputs_a_dem_run_reads():
    """Depth and gamma are uncertain too, but a DEM run reads neither: the PCE's design is over the
    velocity alone, so its few runs are not spent on directions without a response."""
    from flexbarrier.study import Study
    study = Study.from_dict(dict(RUNG, analysis=dict(samples=1000, seed=1, surrogate="pce", surrogate_samples=4),
                                 uncertain={"velocity": {"distribution": "uniform", "lower": 4.0, "upper": 8.0},
                                            "depth": {"distribution": "uniform", "lower": 0.3, "upper": 0.7},
                                            "pressure_coefficient": {"distribution": "uniform", "lower": 0.5,
                                                                     "upper": 2.0}}))
    model = study.job_model(seed=1)
    assert {k: p.joint.uncertain for k, p in model.surrogates.items()} == {
        "dem_peak_force_kN": ["velocity"], "dem_final_force_kN": ["velocity"]}
    assert model.dem.cost()["runs"] == 4
    x = study.joint.draw(np.random.default_rng(2), 5)
    y = model(x)
    assert np.isfinite(y["dem_peak_force_kN"]).all() and np.isfinite(y["energy_kJ"]).all()
