"""Probabilistic jobs on a study whose answers have closed forms.

tests/data/study_product.toml: E_B = C gamma U^3 with C = rho Q0 / (4 tan(phi) g) (eq. 6.13a,
no limit binding), U and gamma lognormal, so ln E_B is normal with mean ln C + mu_g + 3 mu_U and
variance s_g^2 + 9 s_U^2; Sobol indices of a product of lognormals, S_i = c_i^2 /
(prod(1 + c_j^2) - 1), with c^2 = exp(s^2) - 1 of each factor (U^3: exp(9 s_U^2) - 1).
"""

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import norm

from flexbarrier.cli import main
from flexbarrier.study import Study

DATA = Path(__file__).resolve().parents[1] / "data"
STUDY = DATA / "study_product.toml"


def lnparams(mean, std):
    s2 = math.log1p((std / mean) ** 2)
    return math.log(mean) - s2 / 2, s2


MU_U, S2_U = lnparams(9.0, 1.35)
MU_G, S2_G = lnparams(1.0, 0.3)
C = 1800.0 * 13.5 / (4 * math.tan(math.radians(11.0)) * 9.81) / 1e3      # kJ per (m/s)^3
MU_E, S_E = math.log(C) + MU_G + 3 * MU_U, math.sqrt(S2_G + 9 * S2_U)


def run(argv, capsys):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_simulate_exceedance_and_quantiles(capsys, tmp_path):
    code, out, _ = run(["simulate", STUDY, "--json", "--out", tmp_path], capsys)
    doc = json.loads(out)
    assert code == 0 and doc["samples"] == 200_000
    e = doc["outputs"]["energy_kJ"]
    for r in e["exceedance"]:
        exact = norm.sf((math.log(r["level"]) - MU_E) / S_E)
        assert r["ci_low"] <= exact <= r["ci_high"], r
    for p in e["quantiles"]:
        lo, hi = e["quantile_ci"][p]
        err = e["quantile_interpolation_error"][p]
        assert lo - err <= math.exp(MU_E + S_E * norm.ppf(float(p))) <= hi + err
    assert doc["nominal_energy_kJ"] == pytest.approx(C * 9.0**3, rel=1e-12)
    for f in ("exceedance.csv", "quantiles.csv", "exceedance.png"):
        assert (tmp_path / f).exists()
    assert not list(tmp_path.glob(".*part*"))


def test_sensitivity_closed_form(capsys, tmp_path):
    code, out, _ = run(["sensitivity", STUDY, "--json", "--samples", "400000", "--out", tmp_path], capsys)
    doc = json.loads(out)
    c2u, c2g = math.expm1(9 * S2_U), math.expm1(S2_G)
    d = (1 + c2u) * (1 + c2g) - 1
    exact = {"velocity": (c2u / d, 1 - c2g / d), "pressure_coefficient": (c2g / d, 1 - c2u / d)}
    for r in doc["indices"]:
        s1, st = exact[r["input"]]
        assert abs(r["S1"] - s1) <= 3 * r["S1_conf"] + 1e-3 and abs(r["ST"] - st) <= 3 * r["ST_conf"] + 1e-3
    assert doc["summary"].startswith("velocity dominates")
    assert (tmp_path / "sobol_energy_kJ.png").exists()


def test_calibrate_closed_form(capsys, tmp_path):
    code, out, _ = run(["calibrate", STUDY, "--json", "--target", "1e-2", "--out", tmp_path], capsys)
    doc = json.loads(out)
    import pandas as pd
    table = pd.read_csv(tmp_path / "calibration.csv")
    assert table.design_factor.iloc[0] == pytest.approx(doc["design_factor"], rel=1e-12)
    assert (tmp_path / "design_factor.png").exists() and not list(tmp_path.glob(".*part*"))
    design = math.exp(MU_E + S_E * norm.isf(1e-2))
    nominal = C * 9.0**3          # the scene's values are the nominal ones (velocity 9, gamma 1)
    assert doc["nominal_energy_kJ"] == pytest.approx(nominal, rel=1e-12)
    lo, hi = doc["design_energy_ci_kJ"]
    assert lo - doc["interpolation_error_kJ"] <= design <= hi + doc["interpolation_error_kJ"]
    assert doc["design_factor"] == pytest.approx(doc["design_energy_kJ"] / nominal, rel=1e-12)
    assert doc["velocity_factor"] == pytest.approx((doc["design_energy_kJ"] / nominal) ** (1 / 3), rel=1e-9)
    code, out2, _ = run(["calibrate", STUDY, "--json", "--beta", str(-norm.ppf(1e-2))], capsys)
    assert json.loads(out2)["target"] == pytest.approx(1e-2, rel=1e-12)


def test_select_closed_form(capsys, tmp_path):
    cat = tmp_path / "cat.csv"
    cat.write_text("name,energy_rating_kJ\nsmall,3000\nmid,6000\nbig,12000\nhuge,30000\n")
    out_dir = tmp_path / "out"
    code, out, _ = run(["select", STUDY, "--json", "--target", "5e-3", "--catalogue", cat, "--out", out_dir], capsys)
    doc = json.loads(out)
    exact = {r["name"]: norm.sf((math.log(r["energy_rating_kJ"]) - MU_E) / S_E) for r in doc["candidates"]}
    for r in doc["candidates"]:
        # four candidates at once: 4 standard errors each keeps the family-wise false alarm < 0.1 %
        se = math.sqrt(exact[r["name"]] * (1 - exact[r["name"]]) / doc["samples"])
        assert abs(r["probability"] - exact[r["name"]]) <= 4 * se, r
    # the smallest rating whose exact P is below the target, judged on the upper bound
    assert doc["selected"]["name"] == "big" and exact["big"] < 5e-3 < exact["mid"]
    import pandas as pd
    table = pd.read_csv(out_dir / "candidates.csv")
    assert list(table.name) == ["small", "mid", "big", "huge"]
    assert list(table.probability) == [r["probability"] for r in doc["candidates"]]
    assert (out_dir / "selection.png").exists() and (out_dir / "candidates.parquet").exists()


def test_select_on_the_service_energy_level(capsys, tmp_path):
    # the same closed form, judged against each product's SEL instead of its MEL
    cat = tmp_path / "cat.csv"
    cat.write_text("name,energy_rating_kJ,sel_kJ\nA,9000,3000\nB,18000,6000\nC,36000,12000\nD,90000,\n")
    code, out, _ = run(["select", STUDY, "--json", "--target", "5e-3", "--catalogue", cat], capsys)
    mel = json.loads(out)
    assert code == 0 and mel["rating"] == "MEL" and mel["selected"]["name"] == "A"   # exact P(E > 9000) = 3.7e-3
    code, out, _ = run(["select", STUDY, "--json", "--target", "5e-3", "--catalogue", cat, "--rating", "sel"], capsys)
    doc = json.loads(out)
    assert code == 0 and doc["rating"] == "SEL" and doc["skipped"] == ["D"]             # D declares no SEL
    assert [r["energy_rating_kJ"] for r in doc["candidates"]] == [3000, 6000, 12000]
    for r in doc["candidates"]:
        exact = norm.sf((math.log(r["energy_rating_kJ"]) - MU_E) / S_E)
        se = math.sqrt(exact * (1 - exact) / doc["samples"])
        assert abs(r["probability"] - exact) <= 4 * se, r
    # exact P(E > SEL): 0.27, 0.028, 6.6e-4 -> C, the smallest whose SEL is exceeded less than 5e-3
    assert doc["selected"]["name"] == "C" and doc["selected"]["energy_rating_kJ"] == 12000
    code, out, _ = run(["catalogue", cat], capsys)
    assert code == 0 and "9,000 kJ, SEL 3,000 kJ" in out


def test_service_energy_level_needs_a_catalogue_that_declares_it(capsys, tmp_path):
    code, out, err = run(["select", STUDY, "--target", "1e-2", "--rating", "sel"], capsys)
    assert code == 2 and out == "" and err.count("\n") == 1
    assert "--rating: sel needs a catalogue with an sel_kJ column" in err
    bad = tmp_path / "bad.csv"
    bad.write_text("name,energy_rating_kJ,sel_kJ\nA,1000,2000\n")
    code, _, err = run(["select", STUDY, "--target", "1e-2", "--rating", "sel", "--catalogue", bad], capsys)
    assert code == 2 and "bad.csv: sel_kJ, row 2: must not exceed energy_rating_kJ (the MEL), got 2000.0" in err


def test_same_seed_same_json_across_executors(capsys):
    from distributed import Client, LocalCluster
    study = Study.from_toml(STUDY)
    from flexbarrier.jobs import simulate
    a = simulate(study, samples=30_000, workers=1)
    b = simulate(study, samples=30_000, workers=2, executor="processes")
    with (LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None) as cl,
          Client(cl) as c):
        d = simulate(study, samples=30_000, executor="dask", scheduler=c)
    # the documents are read-only mappings: compare their JSON without the provenance block
    a, b, d = ({k: v for k, v in doc.items() if k != "provenance"} for doc in (a, b, d))
    assert a == b == d
    e = {k: v for k, v in simulate(study, samples=30_000, seed=99).items() if k != "provenance"}
    assert e != a
    # the Sobol scrambles fan out the same way: identical indices on every executor
    from flexbarrier.jobs import sensitivity
    s1 = sensitivity(study, samples=40_000)
    s2 = sensitivity(study, samples=40_000, workers=2, executor="processes")
    with (LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None) as cl,
          Client(cl) as c):
        s3 = sensitivity(study, samples=40_000, executor="dask", scheduler=c)
    assert s2["provenance"]["executor"] == "processes" and s3["provenance"]["executor"] == "dask"
    s1, s2, s3 = ({k: v for k, v in doc.items() if k != "provenance"} for doc in (s1, s2, s3))
    assert s1 == s2 == s3


def test_workers_alone_mean_processes(capsys):
    code, out, _ = run(["simulate", STUDY, "--json", "--samples", "20000", "--workers", "2"], capsys)
    assert code == 0 and json.loads(out)["provenance"]["executor"] == "processes"
    code, _, err = run(["sensitivity", STUDY, "--workers", "0"], capsys)
    assert code == 2 and "--workers: must be >= 1, got 0" in err


BAD = [
    ("[uncertain.velocty]\ndistribution = 'lognormal'\nmean = 9.0\nstd = 1.0\n",
     "uncertain.velocty: unknown input (did you mean 'velocity'?)"),
    ("[uncertain.velocity]\ndistribution = 'normal'\nmean = 9.0\nstd = 3.0\n",
     "uncertain.velocity: support must lie within [0, inf]"),
    ("[uncertain.velocity]\ndistribution = 'lognormal'\nmean = 9.0\nstd = -1.0\n",
     "uncertain.velocity.std: must be > 0, got -1.0"),
    ("[uncertain.density]\ndistribution = 'uniform'\nlower = 1.5\nupper = 2.0\n",
     "uncertain.density: support must lie within [500, 3000]"),
]


@pytest.mark.parametrize("extra, message", BAD)
def test_bad_study_files(tmp_path, capsys, extra, message):
    text = STUDY.read_text().split("[uncertain.velocity]")[0].replace("[analysis]", "") + extra
    f = tmp_path / "s.toml"
    f.write_text(text)
    out_dir = tmp_path / "out"
    code, out, err = run(["simulate", f, "--out", out_dir, "--seed", "1"], capsys)
    assert code == 2 and out == "" and message in err and err.count("\n") == 1, err
    assert not out_dir.exists() or not any(out_dir.iterdir())


@pytest.mark.parametrize("job", ["sensitivity", "simulate", "calibrate"])
def test_a_study_needs_an_uncertain_input(tmp_path, capsys, job):
    """docs/inputs.md: a study with no uncertain input is refused; simulate ran it as 10^5
    identical samples and calibrate gave F = 1.000 (issue 29, item 5)."""
    f = tmp_path / "s.toml"
    f.write_text(STUDY.read_text().split("[uncertain.velocity]")[0] + "[analysis]\nseed = 1\n")
    code, _, err = run([job, f, "--target", "1e-2"] if job == "calibrate" else [job, f], capsys)
    assert code == 2 and "uncertain: a study needs at least one uncertain input" in err and err.count("\n") == 1


def test_target_outside_unit_interval(capsys):
    code, _, err = run(["calibrate", STUDY, "--target", "1.5"], capsys)
    assert code == 2 and "--target: must lie within (0, 1), got 1.5" in err


def test_catalogue_lists_etag_classes(capsys):
    code, out, _ = run(["catalogue"], capsys)
    assert code == 0 and "4,500 kJ" in out and "open-ended" in out and "rockfall" in out


@pytest.mark.slow
def test_report_renders(tmp_path, capsys):
    import re
    code, out, _ = run(["report", STUDY, "--samples", "20000", "--out", tmp_path], capsys)
    assert code == 0 and "report written" in out
    text = (tmp_path / "report.html").read_text()
    # every figure embedded: exceedance, Sobol indices, design factors, selection
    assert text.count("<img ") == 4 and text.count("data:image/png;base64,") == 4
    stripped = re.sub(r"data:image/png;base64,[A-Za-z0-9+/=]+", "", text)
    assert not re.search(r"\bnan\b", stripped, re.IGNORECASE)
    assert "seed 4" in text and "rockfall" in text and "flexbarrier 0.1.0" in text
    assert "<h2>Design factors</h2>" in text and "<h2>Barrier selection</h2>" in text
    assert "maximum energy level (MEL)" in text and "MEL [kJ]" in text       # the basis compared
    # issue 29: names a reader knows, units on the inputs, the Sobol half-widths labelled
    assert "velocity U0" in text and "<th>unit</th>" in text and "S1 95 % half-width [-]" in text
    assert "S1_conf" not in stripped and "basal_friction_angle" not in stripped.split("<h2>Inputs</h2>")[1]
    # issue 14, item 8: --samples is the Sobol budget too (it was always 2 x 10^6): 20,000 runs
    # in 10 scrambles of a power-of-two base N over 2 inputs, N (d + 2) each, at most the budget
    sobol = re.search(r"([\d,]+) model runs for the Sobol indices", text)
    assert sobol and 0 < int(sobol.group(1).replace(",", "")) <= 20000
    # issue 14, item 16: the answer first, units in the tables, the scene as a table, no infinite beta
    answer = re.search(r'<p class="answer"><b>(.*?)</b></p>', text)
    assert answer and answer.group(1).startswith("At P = ") and " kJ [" in answer.group(1)
    assert text.index('class="answer"') < text.index("<h2>")
    assert "E_B level [kJ]" in text and "P(E_B &gt; level) [-]" in text and "<pre>" not in text
    assert "-inf" not in stripped          # beta at P = 1 is a dash, not -inf
    # issue 29: no exponent but a probability's (below 1e-3): ".4g" printed 20,689 kJ as "2.069e+04"
    exponents = re.findall(r"\b\d+(?:\.\d+)?e[+-]\d+", stripped)
    assert all(float(x) < 1e-3 for x in exponents), exponents
    # issue 29: every figure at its own size (the PNG's width at 120 dpi in CSS inches of 96 px), in a
    # container wider than the text column, so that its 9 pt text is 9 pt on the page: "max-width:
    # 100%" of the 60em column scaled the exceedance figure to about half
    import base64
    for data, width in re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)" style="width:(\d+)px', text):
        png = base64.b64decode(data)
        assert int(width) == int.from_bytes(png[16:20], "big") * 96 // 120
    assert text.count('<div class="fig"><img ') == 4 and ".fig{width:100vw" in text


def test_a_bad_catalogue_stops_the_report_before_anything_is_written(tmp_path, capsys):
    """Issue 14, item 13: the catalogue was read after three jobs had written their tables."""
    cat = tmp_path / "cat.csv"
    cat.write_text("name,energy_rating_kJ\nx,nan\n")
    out_dir = tmp_path / "out"
    code, _, err = run(["report", STUDY, "--samples", "2000", "--catalogue", cat, "--out", out_dir], capsys)
    assert code == 2 and "energy_rating_kJ, row 2" in err
    assert not out_dir.exists() or not any(out_dir.iterdir())


def test_batch_sites(tmp_path, capsys):
    sites = tmp_path / "sites.csv"
    sites.write_text("site,velocity,discharge\nA,9,13.5\nB,7,6\n")
    code, out, _ = run(["simulate", STUDY, "--sites", sites, "--samples", "20000", "--json", "--out", tmp_path], capsys)
    rows = json.loads(out)["sites"]
    assert code == 0 and [r["site"] for r in rows] == ["A", "B"]
    # eq. 6.13a at each site's nominal values: rho Q0 U0^3 / (4 tan(phi) g)
    for r, (u, q) in zip(rows, [(9.0, 13.5), (7.0, 6.0)]):
        want = 1800 * q * u**3 / (4 * math.tan(math.radians(11)) * 9.81) / 1e3
        assert r["nominal_energy_kJ"] == pytest.approx(want, rel=1e-12)
    assert (tmp_path / "site_results.csv").exists() and sites.read_text().startswith("site,velocity")
    code, out2, _ = run(["simulate", STUDY, "--sites", sites, "--samples", "20000", "--json",
                         "--workers", "2", "--executor", "processes"], capsys)
    assert json.loads(out2)["sites"] == rows                  # same numbers, sites fanned out
    from distributed import Client, LocalCluster

    from flexbarrier.jobs import batch
    with (LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None) as cl,
          Client(cl) as c):
        table = batch(STUDY, sites, samples=20000, executor="dask", scheduler=c)
    assert table.to_dict(orient="records") == rows           # and on a Dask cluster
    bad = tmp_path / "bad.csv"
    bad.write_text("site,speed\nA,9\n")
    code, _, err = run(["simulate", STUDY, "--sites", bad], capsys)
    assert code == 2 and "sites: column 'speed': is not a scene input" in err


def test_sensitivity_sentence_says_only_what_the_intervals_allow():
    import pandas as pd

    from flexbarrier.jobs import _sensitivity_sentence

    def df(rows):
        return pd.DataFrame([dict(zip(("input", "S1", "S1_conf", "ST", "ST_conf"), r), base_N=64) for r in rows])

    clear = df([("velocity", 0.53, 0.01, 0.68, 0.01), ("friction", 0.2, 0.01, 0.45, 0.01)])
    assert _sensitivity_sentence(clear, "energy_kJ").startswith("velocity dominates energy_kJ")
    tied = df([("velocity", 0.4, 0.02, 0.50, 0.03), ("friction", 0.4, 0.02, 0.46, 0.02)])
    assert "cannot be told apart" in _sensitivity_sentence(tied, "energy_kJ")
    noisy = df([("velocity", -8.5, 19.9, 46.1, 77.9), ("friction", -6.0, 14.6, 10.8, 22.9)])
    assert _sensitivity_sentence(noisy, "energy_kJ").startswith("the 95 % intervals (up to +-77.90) are too wide")


def test_select_judges_each_candidate_with_its_own_height(capsys, tmp_path):
    # Run-up alone, overtopping judged on the deposit height (6.18), velocity and friction
    # uncertain, candidates with heights of their own: the barrier-height branch (6.22-6.24)
    # cuts both the energy and the deposit height at each candidate's H_B. Reference: the public
    # run-up function with each H_B on the very samples the job draws (one block: block 0 of the
    # seed), which must give the job's probabilities exactly.
    import numpy as np

    from flexbarrier.physics.runup import runup
    study_file = tmp_path / "s.toml"
    study_file.write_text('''
[debris]
volume = 300.0
density = 1800.0
velocity = 9.0
depth = 0.5
discharge = 13.5
[site]
basal_friction_angle = 11.0
[model]
mechanisms = ["run-up"]
[uncertain.velocity]
distribution = "lognormal"
mean = 9.0
std = 1.8
[uncertain.basal_friction_angle]
distribution = "triangular"
lower = 8.0
mode = 11.0
upper = 35.0
[analysis]
seed = 21
samples = 40000
overtopping_height = "deposit"
''')
    cat = tmp_path / "cat.csv"
    cat.write_text("name,energy_rating_kJ,height_m\nsmall,300,2.0\nlow,600,2.0\ntall,800,4.0\n")
    code, out, _ = run(["select", study_file, "--json", "--target", "0.5", "--catalogue", cat], capsys)
    doc = json.loads(out)
    assert code == 0
    study = Study.from_toml(study_file)
    x = study.joint.draw(np.random.default_rng(np.random.SeedSequence(21, spawn_key=(0,))), 40000)
    u, phi = x["velocity"], x["basal_friction_angle"]

    def p_fail(rating, h, modelled_height=None):
        r = runup(300.0, 1800.0, u, 0.5, 13.5, phi, 0.0, phi,   # theta = mu = phi (A.2)
                  barrier_height=h if modelled_height is None else modelled_height)
        return np.count_nonzero((r.energy / 1e3 > rating) | (r.runup_height > h)) / 40000

    for c in doc["candidates"]:
        assert c["probability"] == p_fail(c["energy_rating_kJ"], c["height_m"]), c
    # the check can fail: with the run-up modelled as if the barrier were taller than any
    # deposit, "low" would fail with P = 0.51 instead of 0.37
    assert abs(p_fail(600, 2.0, modelled_height=np.inf) - p_fail(600, 2.0)) > 0.1
    assert doc["selected"]["name"] == "low"


def test_a_long_monte_carlo_run_is_announced_from_its_first_block():
    # the first block is timed and the whole run projected from it; a run projected beyond the
    # threshold says so (as an error here, so that the run is not spent), a short one does not
    import warnings

    from flexbarrier import jobs
    from flexbarrier.errors import CostNotice
    study = Study.from_toml(STUDY)
    with warnings.catch_warnings():
        warnings.simplefilter("error", CostNotice)
        jobs.simulate(study, samples=20_000)                       # a fraction of a second: no notice
        with pytest.raises(CostNotice, match=r"Monte Carlo: 10,000,000,000 runs of the closed-form model"):
            jobs.simulate(study, samples=10**10)


def test_one_product_at_two_heights_is_judged_twice(capsys, tmp_path):
    """Issue 14, item 1: the same name at two heights collided on one output, and the 3 m barrier
    took the 8 m barrier's probability. Reference: overtopping on the energy height U0^2/2g > H,
    so P = P(U0 > sqrt(2 g H)) of the lognormal velocity (energy never exceeded at 10^9 kJ)."""
    cat = tmp_path / "cat.csv"
    cat.write_text("name,energy_rating_kJ,height_m\nX,1e9,3\nX,1e9,8\n")
    code, out, _ = run(["select", STUDY, "--json", "--target", "1e-2", "--catalogue", cat], capsys)
    doc = json.loads(out)
    assert code == 0 and [r["height_m"] for r in doc["candidates"]] == [3.0, 8.0]
    for r in doc["candidates"]:
        exact = norm.sf((math.log(math.sqrt(2 * 9.81 * r["height_m"])) - MU_U) / math.sqrt(S2_U))
        se = math.sqrt(exact * (1 - exact) / doc["samples"])
        assert abs(r["probability"] - exact) <= 4 * se, (r, exact)
    assert doc["candidates"][0]["probability"] > 0.5 > doc["candidates"][1]["probability"]


def test_select_says_when_overtopping_was_not_checked(capsys, tmp_path):
    """Issue 14, item 9: with no height anywhere, the text said 'energy exceeded or overtopped'."""
    cat = tmp_path / "cat.csv"
    cat.write_text("name,energy_rating_kJ\nbig,1e9\n")
    code, out, _ = run(["select", STUDY, "--json", "--target", "1e-2", "--catalogue", cat], capsys)
    doc = json.loads(out)
    assert "overtopping not checked" in doc["judged_on"] and not doc["candidates"][0]["overtopping_checked"]
    cat.write_text("name,energy_rating_kJ,height_m\nbig,1e9,20\n")
    code, out, _ = run(["select", STUDY, "--json", "--target", "1e-2", "--catalogue", cat], capsys)
    assert json.loads(out)["judged_on"].endswith("P(energy exceeded or overtopped)")


def test_calibrate_beyond_the_samples_leaves_the_upper_end_open(capsys):
    """Issue 14, item 4: at P = 1e-4 with 2,000 samples the upper order statistic of the
    distribution-free interval, rank n (p + 1.96 sqrt(p (1 - p) / n)) > n, does not exist: the
    interval was printed as [9.304, 9.304]."""
    code, out, _ = run(["calibrate", STUDY, "--target", "1e-4", "--samples", "2000"], capsys)
    assert code == 0 and "open]" in out
    code, out, _ = run(["calibrate", STUDY, "--target", "1e-4", "--samples", "2000", "--json"], capsys)
    doc = json.loads(out)
    assert doc["ci"][1] is None and doc["design_energy_ci_kJ"][1] is None and "open" in doc["ci_note"]
    code, out, _ = run(["calibrate", STUDY, "--target", "1e-2", "--samples", "20000", "--json"], capsys)
    doc = json.loads(out)
    assert doc["ci"][0] < doc["design_factor"] < doc["ci"][1] and "ci_note" not in doc


def test_an_output_folder_is_complete_only_with_its_manifest(tmp_path, capsys):
    """Issue 14, item 13: MANIFEST.json (command, input hash, seed, version, every file with its
    SHA-256) is written last; a later run into the folder removes it first, so a run that fails
    leaves a folder that visibly is not complete."""
    import hashlib
    out_dir = tmp_path / "out"
    code, _, _ = run(["simulate", STUDY, "--samples", "1e4", "--out", out_dir], capsys)
    man = json.loads((out_dir / "MANIFEST.json").read_text())
    assert code == 0 and man["seed"] == 4 and man["command"][:2] == ["flexbarrier", "simulate"]
    assert man["input"]["sha256"] == hashlib.sha256(STUDY.read_bytes()).hexdigest()
    assert set(man["files"]) == {p.name for p in out_dir.iterdir() if p.name != "MANIFEST.json"}
    for name, f in man["files"].items():
        assert f["sha256"] == hashlib.sha256((out_dir / name).read_bytes()).hexdigest()
    # issue 28: a refused run leaves a complete folder as it was (it removed the manifest) ...
    before = {p.name: p.read_bytes() for p in out_dir.iterdir()}
    bad = tmp_path / "cat.csv"
    bad.write_text("name,energy_rating_kJ\nx,-1\n")
    for argv in (["select", STUDY, "--target", "1e-2", "--catalogue", bad],       # another job, and a bad file
                 ["simulate", STUDY, "--samples", "1e4", "--max-time", "nan"],   # a bad flag
                 ["simulate", tmp_path / "no-such-study.toml"]):                # a study that is not there
        code, _, err = run([*argv, "--out", out_dir], capsys)
        assert code == 2 and err.count("\n") == 1
        assert {p.name: p.read_bytes() for p in out_dir.iterdir()} == before
    # ... while a run that dies after writing some of its files leaves the folder without one
    import importlib
    sim = importlib.import_module("flexbarrier.jobs.simulate")

    def broken(*a, **k):
        raise RuntimeError("the figure could not be drawn")
    orig, sim._figure_simulate = sim._figure_simulate, broken
    try:
        with pytest.raises(RuntimeError):
            run(["simulate", STUDY, "--samples", "1e4", "--seed", "5", "--out", out_dir], capsys)
    finally:
        sim._figure_simulate = orig
    assert not (out_dir / "MANIFEST.json").exists() and not (out_dir / ".lock").exists()


def test_parquet_left_out_is_said(tmp_path, capsys, monkeypatch):
    """Issue 14, item 12: without pyarrow the Parquet tables were silently not written."""
    import pandas as pd

    def no_pyarrow(self, *a, **k):
        raise ImportError("pyarrow")
    monkeypatch.setattr(pd.DataFrame, "to_parquet", no_pyarrow)
    out_dir = tmp_path / "out"
    code, _, err = run(["simulate", STUDY, "--samples", "1e4", "--out", out_dir], capsys)
    assert code == 0 and "note: Parquet not written" in err and err.count("Parquet not written") == 1
    assert (out_dir / "exceedance.csv").exists() and not list(out_dir.glob("*.parquet"))
    assert not list(out_dir.glob(".*.part"))


def test_unfinished_samples_are_counted_and_bounded(capsys):
    """Issue 14, item 5: samples still under way at model.duration were a ModelError that stopped
    the job. Now they are counted; the interval must hold the answer of a longer run of the same
    samples (the unfinished ones settle either way): k_short <= k_long and k_long + u_long <=
    k_short + u_short, sample by sample, and the long run's share inside the short run's interval."""
    from flexbarrier.io import read_toml
    from flexbarrier.jobs import simulate
    base = read_toml(Path(__file__).resolve().parents[1] / "data" / "knife_edge_dynamic.toml")
    docs = {}
    for duration in (60.0, 1200.0):
        d = json.loads(json.dumps(base))
        d["model"]["duration"] = duration
        docs[duration] = simulate(Study.from_dict(d), samples=400)
    short, long_ = (docs[t]["outputs"]["capacity_exceeded"] for t in (60.0, 1200.0))
    u_s, u_l = short["undefined"], long_["undefined"]
    assert u_s > 20 and u_l < u_s and docs[60.0]["undefined"]["counts"]["capacity_exceeded"] == u_s
    e_s, e_l = short["exceedance"][0], long_["exceedance"][0]
    k_s, k_l = round(e_s["probability"] * (400 - u_s)), round(e_l["probability"] * (400 - u_l))
    assert k_s <= k_l and k_l + u_l <= k_s + u_s
    assert e_s["ci_low"] <= k_l / 400 and (k_l + u_l) / 400 <= e_s["ci_high"]


def test_a_derived_width_of_kilometres_is_reported():
    """Issue 14, item 5: with the discharge held, a slow shallow sample derives a flow width of
    kilometres (27 km at U0 = 1 mm/s in the issue) and nothing said so. The A.2 discharge (13.5 m^3/s)
    with U0 ~ U(0.001, 9) m/s and h0 = 0.5 m: w = 27 / U0 exceeds 100 m where U0 < 0.27 m/s, a share
    (0.27 - 0.001) / 8.999 = 2.99 % (closed form of the uniform)."""
    from flexbarrier.io import read_toml
    from flexbarrier.jobs import simulate
    d = read_toml(Path(__file__).resolve().parents[2] / "flexbarrier" / "examples" / "a2.toml")
    d["uncertain"] = {"velocity": {"distribution": "uniform", "lower": 0.001, "upper": 9.0}}
    d["analysis"] = {"seed": 5}
    doc = simulate(Study.from_dict(d), samples=100_000)
    dom = doc["domain"]
    p = (0.27 - 0.001) / 8.999
    assert abs(dom["share"] - p) < 4 * math.sqrt(p * (1 - p) / 1e5)
    assert dom["flow_width_max_m"] > 10_000 and "outside the channelised flows" in dom["message"]
    d["analysis"]["max_flow_width_m"] = 1e9
    assert "message" not in simulate(Study.from_dict(d), samples=1000)["domain"]


# ------------------------------------------------------------------ long runs (issue 14, item 15)
A2_STUDY = str(Path(__file__).resolve().parents[2] / "studies" / "a2_probabilistic" / "a2_study.toml")


def _json_run(args, capsys):
    code = main(args + ["--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    return json.loads(out)


@pytest.mark.slow
def test_max_time_then_resume_equals_an_uninterrupted_run(tmp_path, capsys, json_differences):
    """A run stopped by --max-time keeps its chunks in DIR/.checkpoint/; --resume continues it to the
    JSON of an uninterrupted run (provenance aside), and the checkpoint is gone once it is complete.
    The stopped run's result is that of --samples of the samples it used."""
    d = tmp_path / "run"
    stopped = _json_run(["simulate", A2_STUDY, "--samples", "300000", "--max-time", "0", "--out", str(d)], capsys)
    assert stopped["stopped"]["reason"] == "time budget spent" and stopped["samples"] == 2**16   # block 0
    assert (d / ".checkpoint").is_dir()
    short = _json_run(["simulate", A2_STUDY, "--samples", str(2**16), "--out", str(tmp_path / "short")], capsys)
    assert json_differences({k: v for k, v in stopped.items() if k != "stopped"}, short) == []
    resumed = _json_run(["simulate", A2_STUDY, "--samples", "300000", "--resume", "--out", str(d)], capsys)
    fresh = _json_run(["simulate", A2_STUDY, "--samples", "300000", "--out", str(tmp_path / "fresh")], capsys)
    assert json_differences(resumed, fresh) == [] and "stopped" not in resumed
    assert not (d / ".checkpoint").exists()


@pytest.mark.parametrize("args, field", [
    (["--resume"], "--resume"),
    (["--max-time", "-1"], "--max-time"),
])
def test_long_run_flags_refuse_bad_use_in_one_line(args, field, capsys):
    code = main(["simulate", A2_STUDY, "--samples", "1000", *args])
    out, err = capsys.readouterr()
    assert code == 2 and field in err and len(err.strip().splitlines()) == 1


def test_resume_after_changing_the_settings_is_one_line(tmp_path, capsys):
    d = tmp_path / "run"
    _json_run(["simulate", A2_STUDY, "--samples", "200000", "--max-time", "0", "--out", str(d)], capsys)
    code = main(["simulate", A2_STUDY, "--samples", "200000", "--seed", "7", "--resume", "--out", str(d)])
    out, err = capsys.readouterr()
    assert code == 2 and "--resume" in err and "other settings" in err and len(err.strip().splitlines()) == 1


def test_a_run_projected_beyond_an_hour_needs_max_time_or_yes(monkeypatch):
    """Issue 14, item 15: projected from its first block, 10^11 closed-form runs take hours; the
    job stops there with one line naming --max-time and --yes, and either lets it go on (caught
    here as the cost notice, made an error so that the hours are not spent)."""
    import importlib
    import warnings

    from flexbarrier import jobs
    from flexbarrier.errors import CostNotice, SceneError
    # the rule, not the machine's speed: at 60 s instead of an hour, 10^11 runs at any speed a
    # core has (>= 10^9 a second would be needed to pass under it) are beyond it
    monkeypatch.setattr(importlib.import_module("flexbarrier.jobs.engine"), "CONFIRM_ABOVE_S", 60.0)
    study = Study.from_toml(STUDY)
    with pytest.raises(SceneError, match=r"yes: .*projected.*"):
        jobs.simulate(study, samples=10**11)
    with warnings.catch_warnings():
        warnings.simplefilter("error", CostNotice)
        for kw in (dict(yes=True), dict(max_time=3600.0)):
            with pytest.raises(CostNotice):
                jobs.simulate(study, samples=10**11, **kw)


@pytest.mark.slow   # the dynamic model at vanishing velocities (LSODA fallbacks)
def test_energy_from_nothing_is_reported():
    """Issue 14, item 5: at U0 = 1 mm/s with the discharge held, the dynamic Hübl model gave the barrier
    25,000x the kinetic energy that arrived. Since issue 26 the impact force is capped at the momentum
    flux joining the deposit, so the same samples create nothing: each sample's (deprecated) flag is 0,
    as solve_ivp's run of the same sample says (its ledger's ``created`` is 0 and the barrier's work
    within the kinetic energy in), and simulate reports no sample taking more than arrived."""
    import numpy as np

    from flexbarrier.io import read_toml
    from flexbarrier.jobs import simulate
    from flexbarrier.physics.interaction import BarrierCurve, interaction_ivp
    d = read_toml(Path(__file__).resolve().parents[2] / "flexbarrier" / "examples" / "a2.toml")
    d["barrier"] = dict(curve="brake", energy_rating_kJ=3000.0, max_deflection=6.0, mass=2000.0, damping=2e4,
                        width=3.0)
    d["model"].update(mechanisms=["pile-up-hubl2009"], static_load="none")
    d["uncertain"] = {"velocity": {"distribution": "uniform", "lower": 0.001, "upper": 9.0}}
    d["analysis"] = {"seed": 2}
    study = Study.from_dict(d)
    u = np.array([0.001, 0.1, 1.0, 9.0])
    flags = study.model()({"velocity": u})["energy_from_nothing"]
    for ui in u[1:]:   # (solve_ivp takes minutes at 1 mm/s: the compiled core's flag there)
        r = interaction_ivp(dict(volume=300.0, density=1800.0, velocity=ui, depth=0.5, discharge=13.5,
                                 basal_friction_angle=11.0, path_angle=0.0),
                            BarrierCurve.from_rating("brake", 3000.0, 6.0), barrier_mass=2000.0, damping=2e4,
                            t_max=600.0, form="hubl2009")
        assert float(r.created) == 0.0 and float(r.barrier_work) <= float(r.kinetic_in + max(r.gravity_work, 0.0))
    assert list(flags) == [0.0, 0.0, 0.0, 0.0]
    doc = simulate(study, samples=64)
    assert doc["domain"]["energy"]["samples_taking_more_than_arrived"] == 0


@pytest.mark.slow
def test_a_time_marching_run_of_a_million_samples_resumes_to_the_uninterrupted_json(tmp_path, capsys,
                                                                                    json_differences):
    """Issue 14's own case: an interrupted 10^6-sample time-marching simulate, resumed with
    --resume, gives the JSON of an uninterrupted run (provenance aside)."""
    text = Path(A2_STUDY).read_text()
    assert "[model]" in text
    f = tmp_path / "tm.toml"
    f.write_text(text.replace("[model]", '[model]\nfidelity = "time-marching"', 1))
    d = tmp_path / "run"
    args = ["simulate", str(f), "--samples", "1e6", "--out", str(d)]
    # --max-time 0: stop at the first block boundary (the march is compiled since issue 12, so a
    # budget of seconds would let a fast machine finish: the stop must not depend on its speed)
    stopped = _json_run(args + ["--max-time", "0"], capsys)
    assert stopped["fidelity"]["level"] == "time-marching"
    assert 0 < stopped["samples"] < 10**6 and stopped["stopped"]["reason"] == "time budget spent"
    resumed = _json_run(args + ["--resume"], capsys)
    fresh = _json_run(["simulate", str(f), "--samples", "1e6", "--out", str(tmp_path / "fresh")], capsys)
    assert resumed["samples"] == 10**6 and json_differences(resumed, fresh) == []


def _sobol_study(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(Path(A2_STUDY).read_text().replace("[analysis]", "[analysis]\nreplicates = 6", 1))
    return str(f)


@pytest.mark.slow
def test_sensitivity_max_time_then_resume_equals_an_uninterrupted_run(tmp_path, capsys, json_differences):
    """--max-time stops between scrambles once two are done; the indices are those of the first
    scrambles of an uninterrupted run (each on its own child seed); --resume continues to the
    uninterrupted JSON and removes the checkpoint."""
    from reliability import sobol_indices
    study_file = _sobol_study(tmp_path)
    d = tmp_path / "run"
    args = ["sensitivity", study_file, "--samples", "60000", "--out", str(d)]
    stopped = _json_run(args + ["--max-time", "0"], capsys)
    assert stopped["stopped"]["scrambles"] == 2 and stopped["stopped"]["planned"] >= 6
    assert (d / ".checkpoint").is_dir()
    # the stopped indices are the mean of the uninterrupted run's first two scrambles
    study = Study.from_toml(study_file)
    full_store = tmp_path / "full_store"
    full = sobol_indices(study.model(), "energy_kJ", study.joint, 60000, seed=study.seed, replicates=6,
                         store=full_store, progress=False)
    first = [np.load(full_store / f"scramble-{r:04d}.npz") for r in (0, 1)]
    np.testing.assert_allclose([r["S1"] for r in stopped["indices"]], np.mean([z["s1"] for z in first], axis=0),
                               rtol=1e-12)
    assert stopped["n_calls"] == sum(int(z["calls"]) for z in first)
    resumed = _json_run(args + ["--resume"], capsys)
    fresh = _json_run(["sensitivity", study_file, "--samples", "60000", "--out", str(tmp_path / "fresh")], capsys)
    assert "stopped" not in resumed and json_differences(resumed, fresh) == []
    assert [r["S1"] for r in resumed["indices"]] == list(full.S1)
    assert not (d / ".checkpoint").exists()


def test_sensitivity_long_run_flags_need_scrambles():
    """SALib's bootstrap interval (replicates = 0, the API's choice; studies need >= 2) is one run:
    there is no boundary to stop or resume at."""
    from flexbarrier.errors import SceneError
    from flexbarrier.jobs import sensitivity
    with pytest.raises(SceneError, match=r"max_time: needs \[analysis\] replicates >= 2"):
        sensitivity(Study.from_toml(A2_STUDY), samples=1000, replicates=0, max_time=5.0)


@pytest.mark.slow
def test_report_max_time_then_resume_equals_an_uninterrupted_report(tmp_path, capsys):
    """The report's --max-time is the budget of all its parts: at 0 every part stops at its first
    boundary and the report says so; --resume finishes each from its checkpoint to the report of an
    uninterrupted run, byte for byte, and removes the checkpoints."""
    study_file = _sobol_study(tmp_path)
    d, fresh = tmp_path / "run", tmp_path / "fresh"
    args = ["report", study_file, "--samples", "200000"]
    assert main(args + ["--out", str(d), "--max-time", "0"]) == 0
    capsys.readouterr()
    html = (d / "report.html").read_text()
    assert html.count("Stopped by --max-time") == 3      # curves, Sobol indices, selection
    assert {p.name for p in d.glob(".checkpoint-*")} == {".checkpoint-simulate", ".checkpoint-sobol",
                                                         ".checkpoint-select"}
    assert main(args + ["--out", str(d), "--resume"]) == 0
    assert main(args + ["--out", str(fresh)]) == 0
    capsys.readouterr()
    assert "Stopped by" not in (d / "report.html").read_text()
    assert (d / "report.html").read_text() == (fresh / "report.html").read_text()
    assert not list(d.glob(".checkpoint-*"))


def test_a_surrogate_without_skill_is_said():
    """A PCE whose corrected leave-one-out error reaches 1 (the variance) predicts no better than
    the mean of its runs: the job's fidelity record says so, naming the output."""
    from types import SimpleNamespace

    from flexbarrier.jobs.records import _fidelity

    class P:
        def __init__(self, e):
            self.e = e

        def summary(self):
            return {"corrected_loo_error": self.e}
    study = Study.from_toml(STUDY)
    model = SimpleNamespace(level=study.model().level, surrogates={"a": P(0.05), "b": P(1.84)})
    d = _fidelity(study, model)
    assert "b (corrected leave-one-out error 1.8)" in d["surrogate_warning"] and "a (" not in d["surrogate_warning"]
    model.surrogates = {"a": P(0.05)}
    assert "surrogate_warning" not in _fidelity(study, model)


@pytest.mark.slow
def test_the_surrogate_tail_check_holds_the_surrogate_to_the_direct_model():
    """Issue 12: where the dynamic level runs on a PCE, simulate checks the surrogate's P(capacity
    exceeded) against direct runs and says when they disagree. Reference: an independent direct
    run of the same study (4,000 samples at another seed), not the surrogate's."""
    from types import SimpleNamespace

    from flexbarrier.io import read_toml
    from flexbarrier.jobs import simulate
    from flexbarrier.jobs.simulate import surrogate_tail_check
    d = read_toml(DATA / "knife_edge_dynamic.toml")
    d["model"]["duration"] = 600.0
    reference = simulate(Study.from_dict(dict(d, analysis={"seed": 11})), samples=4000, progress=False)
    p_ref = reference["outputs"]["capacity_exceeded"]["exceedance"][0]["probability"]
    assert p_ref > 0.01     # (the event happens: a check of a probability of 0 would say nothing)
    d["analysis"]["surrogate"] = "pce"
    study = Study.from_dict(d)
    model = study.surrogate_model(seed=1, samples=16)

    def said(p):
        return SimpleNamespace(exceedance_rows=lambda name: [{"probability": p}])
    right = surrogate_tail_check(study, model, said(p_ref), seed=3)
    lo, hi = right["direct_ci"]
    assert lo <= p_ref <= hi and right["agrees"] and right["direct_model_runs"] == 2000
    wrong = surrogate_tail_check(study, model, said(0.5), seed=3)
    assert not wrong["agrees"] and "outside the direct model's 95 % interval" in wrong["message"]
    assert wrong["direct_probability"] == right["direct_probability"]      # the same direct runs
    # and simulate runs it and puts it in its JSON
    d["analysis"]["surrogate_samples"] = 16
    doc = simulate(Study.from_dict(d), samples=4096)
    check = doc["fidelity"]["surrogate_tail_check"]
    assert check["event"] == "capacity exceeded" and check["direct_model_runs"] == 2000
    assert check["surrogate_probability"] == doc["outputs"]["max_deflection_m"]["exceedance"][0]["probability"]
    if not check["agrees"]:
        assert check["message"] in doc["fidelity"]["surrogate_warning"]


def test_simulate_says_capacity_exceeded_before_any_design_force(capsys):
    """Issue 26: a force from a run past its capacity is never printed as a design force: the text
    says in how many samples the capacity was exceeded first, and those samples' design force is
    undefined (counted: the design force is undefined at least as often as the capacity was passed)."""
    from flexbarrier.cli import main
    assert main(["simulate", str(DATA / "knife_edge_dynamic.toml"), "--samples", "200"]) == 0
    text = capsys.readouterr().out
    cap, force = text.index("capacity exceeded in "), text.index("design force: mean")
    assert cap < force
    assert main(["simulate", str(DATA / "knife_edge_dynamic.toml"), "--samples", "200", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    p = doc["outputs"]["capacity_exceeded"]["exceedance"][0]["probability"]
    defined = 200 - doc["outputs"]["capacity_exceeded"]["undefined"]
    assert doc["outputs"]["design_force_kN"]["undefined"] >= round(p * defined) > 0


def test_the_report_says_why_no_barrier_qualifies():
    """Issue 29: "the report repeats 'no barrier qualifies' three times without a reason". The reason
    is the best candidate's likeliest mode, and what meets the target against it from the same
    report's runs only: the height from the simulate part's quantile of the height that overtops
    (here the golden simulate_a2.json's 0.99 quantile of U0^2/2g, 9.734 m), no height where that run
    has no quantile at the target."""
    import json

    from flexbarrier.jobs.report import _why_none
    golden = Path(__file__).resolve().parents[1] / "golden"
    sim = json.loads((golden / "simulate_a2.json").read_text())
    sel = json.loads((golden / "select_a2.json").read_text())
    modes = {"energy": 4.2e-4, "overtopping": 0.0382, "force": 0.0, "capacity": None, "union": 0.0386}
    cand = dict(sel["candidates"][-1], name="RX-25000", probability=0.0386,
                by_mode={m: (None if v is None else {"probability": v, "ci_low": 0.0, "ci_high": 1.0})
                         for m, v in modes.items()})
    doc = dict(sel, target=0.01, overtopping_height="energy", candidates=[cand])
    assert sim["outputs"]["energy_height_m"]["quantiles"]["0.99"] == 9.734375
    assert _why_none(doc, sim).startswith("RX-25000 fails mostly by overtopping: P = 0.0382; P(overtopping) is the "
                                          "target at a height of 9.73 m (the 0.99 quantile of the energy height")
    assert _why_none(dict(doc, target=1e-5), sim) == "RX-25000 fails mostly by overtopping: P = 0.0382."
