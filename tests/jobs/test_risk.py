"""``flexbarrier risk`` (issue 27): hazard x fragility, against select, closed forms and by hand."""

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import integrate, special

from flexbarrier.cli import main
from flexbarrier.jobs import RunOptions, risk, select
from flexbarrier.jobs.risk import annual_rate
from flexbarrier.study import Study
from reliability.hazard import HazardCurve, interpolate_fragility

ROOT = Path(__file__).resolve().parents[2]
A2 = (ROOT / "studies" / "a2_probabilistic" / "a2_study.toml").read_text()

# the lumped mass E = rho V U^2 / 2 (eq. 2.1) with U lognormal: P(E > R | V) = Phi((ln V - ln theta) / beta),
# beta = 2 sigma_U, ln theta = ln R - ln(rho / 2) - 2 mu_U -- a fragility exactly lognormal in the volume
LUMPED = """name = "lumped mass"
[debris]
volume = 100.0
density = 2000.0
velocity = 8.0
depth = 1.0
discharge = 20.0
[site]
basal_friction_angle = 20.0
[model]
mechanisms = ["lumped-mass"]
[uncertain.velocity]
distribution = "lognormal"
mean = 8.0
std = 2.0
[analysis]
seed = 11
samples = 4000
[risk.hazard]
model = "power-law"
rate_at_min = 0.2
v_min = 20.0
v_max = 2000.0
b = 0.7
"""
RATING = 5000.0        # kJ


def lumped_truth(rating=RATING):
    s2 = math.log1p((2.0 / 8.0) ** 2)
    mu, beta = math.log(8.0) - s2 / 2, 2 * math.sqrt(s2)
    ln_theta = math.log(rating * 1e3) - math.log(2000.0 / 2) - 2 * mu

    def frag(v):
        return special.ndtr((math.log(v) - ln_theta) / beta)
    a, v0, v1, b = 0.2, 20.0, 2000.0, 0.7
    body = integrate.quad(lambda t: a * b * math.exp(-b * (t - math.log(v0))) * frag(math.exp(t)), math.log(v0),
                          math.log(v1), epsrel=1e-12, limit=200)[0]
    return body + a * (v1 / v0) ** -b * frag(v1), frag


def write(tmp_path, text, name="study.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def catalogue(tmp_path, text="name,energy_rating_kJ\nR,5000\n"):
    p = tmp_path / "cat.csv"
    p.write_text(text)
    return p


def test_one_scenario_is_its_rate_times_select(tmp_path):
    # a single design event of 300 m^3 at 0.01/yr: lambda_f = 0.01 x select's P(fail) at A.2 and the same seed
    # (a catalogue without heights: both judge energy only, on the same samples)
    study = write(tmp_path, A2 + '\n[risk.hazard]\nmodel = "scenarios"\nvolume_m3 = [300.0]\n'
                  "return_period_years = [100.0]\n")
    opts = RunOptions(samples=30_000, seed=5)
    doc = risk(study, options=opts)
    sel = select(Study.from_toml(study), target=1e-2, options=opts)
    by_name = {r["name"]: r for r in sel["candidates"]}
    for d in doc["candidates"]:
        p = by_name[d["name"]]["probability"]
        assert d["annual_rate"]["failure"]["estimate"] == pytest.approx(0.01 * p, rel=1e-12, abs=1e-18)
        assert d["fragility"][0]["probability"] == p
    assert doc["volumes_m3"] == [300.0] and doc["runs"] == 30_000


def test_lumped_mass_fragility_and_rate_match_the_closed_form(tmp_path):
    truth, frag = lumped_truth()
    doc = risk(write(tmp_path, LUMPED), catalogue=catalogue(tmp_path), options=RunOptions(samples=20_000))
    d = doc["candidates"][0]
    for r in d["fragility"]:
        p, n = frag(r["volume_m3"]), r["runs"]
        assert abs(r["probability"] - p) <= 4.5 * math.sqrt(p * (1 - p) / n) + 1e-12, r    # 16 nodes: 4.5 se
    f = d["annual_rate"]["failure"]
    assert f["ci_low"] <= truth <= f["ci_high"]
    assert doc["discretisation"]["fine"][d["key"]] == f["estimate"]
    # the coarse grid beside it: the discretisation check a user reads
    assert doc["discretisation"]["coarse"][d["key"]] == pytest.approx(f["estimate"], rel=0.05)
    assert sum(r["share"] for r in d["deaggregation"]) == pytest.approx(1.0)


@pytest.mark.slow
def test_rate_interval_covers_the_truth_over_50_seeds(tmp_path):
    # the job's own path (risk -> blocks -> delta method) on the lumped-mass study, 50 seeds
    truth, _ = lumped_truth()
    study, cat = write(tmp_path, LUMPED), catalogue(tmp_path)
    est, half, covered = [], [], 0
    for seed in range(50):
        f = risk(study, catalogue=cat, options=RunOptions(samples=2_000, seed=1000 + seed))["candidates"][0][
            "annual_rate"]["failure"]
        est.append(f["estimate"])
        half.append((f["ci_high"] - f["ci_low"]) / 2)
        covered += f["ci_low"] <= truth <= f["ci_high"]
    assert covered >= 45                       # >= 90 % of 50 seeds
    scatter = np.std(est, ddof=1)
    # the 95 % half-width against the half-width the seeds' scatter implies (1.96 sd): within 2x either way
    assert 0.5 <= np.mean(half) / (1.96 * scatter) <= 2.0
    # the grid's error (16 nodes holding the exact fragility, interpolated) under a tenth of the half-width
    curve = HazardCurve.power_law(0.2, 20.0, 2000.0, 0.7)
    nodes = np.geomspace(20.0, 2000.0, 16)
    _, frag = lumped_truth()
    pts, mass = curve.measure()
    grid = mass @ interpolate_fragility(nodes, np.array([frag(v) for v in nodes]), pts)
    assert abs(grid - truth) < 0.1 * np.mean(half)


def test_annual_rate_of_closed_form_indicators_covers():
    # the delta method on indicators drawn with common random numbers: C ~ lognormal, fail = v > C
    curve = HazardCurve.power_law(0.5, 10.0, 1000.0, 0.8)
    nodes = np.geomspace(10.0, 1000.0, 12)
    theta, beta = 200.0, 0.8
    pts, mass = curve.measure()
    truth = mass @ special.ndtr(np.log(pts / theta) / beta)
    covered = 0
    for seed in range(40):
        cap = theta * np.exp(beta * np.random.default_rng(seed).standard_normal(3000))
        r = annual_rate(curve, nodes, (nodes[None, :] > cap[:, None]).astype(float))
        covered += r["ci_low"] <= truth <= r["ci_high"]
    assert covered >= 36


def test_fixed_study_costs_and_exposure_by_hand(tmp_path):
    # no uncertain input: a 0/1 fragility, every figure exact (no sampling error), checked by hand
    text = LUMPED.split("[uncertain.velocity]")[0] + """[analysis]
seed = 1
[risk]
service_life_years = 10
discount_rate = 0.05
target_annual_failure = 0.05
[risk.hazard]
model = "scenarios"
volume_m3 = [50.0, 500.0]
return_period_years = [10.0, 100.0]
"""
    # E = 1000 x V x 64 J: 3,200 kJ at 50 m^3, 32,000 kJ at 500 m^3
    cat = catalogue(tmp_path, "name,energy_rating_kJ,cost_construction,cost_maintenance_per_year,"
                              "cost_clearing_fixed,cost_clearing_per_m3,cost_replacement\n"
                              "small,1000,100,1,2,0.1,150\nmid,5000,300,1,2,0.1,400\nbig,50000,900,1,2,0.1,1000\n")
    exp = tmp_path / "exposure.toml"
    exp.write_text("""[[element]]
name = "house"
people = 40
presence = 0.5
value = 1000
reach = {passed_volume_m3 = [0, 1000], probability = [1, 1]}
vulnerability = {passed_volume_m3 = [0, 100, 1000], fatality = [0, 0.1, 0.5], loss_ratio = [0, 0.5, 1]}
""")
    doc = risk(write(tmp_path, text), catalogue=cat, exposure=exp)
    by = {d["name"]: d for d in doc["candidates"]}
    lam1, lam2 = 0.1 - 0.01, 0.01          # each scenario's band of events
    # small fails at both, mid only at 500 m^3, big never
    assert by["small"]["annual_rate"]["failure"]["estimate"] == pytest.approx(0.1)
    assert by["mid"]["annual_rate"]["failure"]["estimate"] == pytest.approx(lam2)
    assert by["big"]["annual_rate"]["failure"]["estimate"] == 0.0
    for d in doc["candidates"]:
        f = d["annual_rate"]["failure"]
        assert f["ci_low"] <= f["estimate"] <= f["ci_high"]
    # mid: clearing after every event, 0.1 per m^3 retained (50 m^3 at the band that holds), a replacement a failure
    eac = 1 + 2 * 0.1 + 0.1 * 50 * lam1 + 400 * lam2
    assert by["mid"]["expected_annual_cost"]["estimate"] == pytest.approx(eac, rel=1e-12)
    pvf = sum(1.05 ** -t for t in range(10))
    assert by["mid"]["life_cycle_cost"]["estimate"] == pytest.approx(300 + pvf * eac, rel=1e-12)
    # consequences: a breach passes the whole volume; fatality 0.1 + 0.4 (400/900) at 500 m^3
    fat500 = 0.1 + 0.4 * 400 / 900
    assert by["mid"]["potential_loss_of_life_per_year"]["estimate"] == pytest.approx(lam2 * 40 * 0.5 * fat500)
    assert by["mid"]["individual_risk_per_year"]["estimate"] == pytest.approx(lam2 * 0.5 * fat500)
    loss500, loss50 = 1000 * (0.5 + 0.5 * 400 / 900), 1000 * 0.25
    assert by["mid"]["expected_annual_loss"]["estimate"] == pytest.approx(lam2 * loss500)
    eal_none = lam1 * loss50 + lam2 * loss500
    assert by["mid"]["bcr"]["estimate"] == pytest.approx((eal_none - lam2 * loss500) * pvf / 300)
    # F-N: N = 40 x 0.5 x fatality = 5.6 at 500 m^3 (F = 0.01 for mid: F N = 0.056 > 1e-3), 2.0 at 50 m^3
    # (small: F(N >= 2) = 0.1); big passes nothing
    assert by["mid"]["fn_verdict"] == by["small"]["fn_verdict"] == "unacceptable"
    assert by["big"]["fn_verdict"] == "acceptable" and by["big"]["fn_curve"] == []
    rows = by["mid"]["fn_curve"]
    assert rows and all(r["N"] <= 40 * 0.5 * fat500 and r["F"] == pytest.approx(lam2) for r in rows)
    # selection: least life-cycle cost among those meeting 0.05/yr and the individual risk 1e-5/yr
    assert not by["small"]["feasible"] and any("target" in r for r in by["small"]["reasons"])
    assert not by["mid"]["feasible"] and any("individual risk" in r for r in by["mid"]["reasons"])
    assert any("F-N" in r for r in by["mid"]["reasons"])
    assert doc["selected"]["name"] == "big"
    assert doc["risk_targeted_rating_kJ"] == 5000.0


def test_json_contract_and_outputs(tmp_path, capsys):
    study = write(tmp_path, LUMPED)
    out = tmp_path / "out"
    code = main(["risk", str(study), "--catalogue", str(catalogue(tmp_path)), "--json", "--samples", "3000",
                 "--out", str(out)])
    doc = json.loads(capsys.readouterr().out)
    assert code == 0
    for k in ("hazard", "tail", "scaling", "volumes_m3", "runs", "seed", "fidelity", "discretisation",
              "target_annual_failure", "service_life_years", "discounting", "discount_rate", "candidates",
              "selected", "risk_targeted_rating_kJ", "criteria", "warnings", "stopped", "caveat", "provenance"):
        assert k in doc, k
    c = doc["candidates"][0]
    for k in ("key", "name", "energy_rating_kJ", "height_m", "force_capacity_kN", "fragility", "annual_rate",
              "annual_probability_failure", "lifetime_probability_failure", "return_period_failure_years",
              "expected_annual_cost", "life_cycle_cost", "bcr", "expected_annual_loss",
              "potential_loss_of_life_per_year", "individual_risk_per_year", "deaggregation", "fn_curve",
              "fn_verdict", "feasible", "reasons"):
        assert k in c, k
    assert set(c["fragility"][0]) >= {"volume_m3", "probability", "ci_low", "ci_high", "runs", "method",
                                      "undefined", "by_mode"}
    assert c["key"] == "0:R" and doc["runs"] == 16 * 3000
    for f in ("risk_candidates.csv", "fragility.csv", "deaggregation.csv", "risk.png", "MANIFEST.json"):
        assert (out / f).exists(), f


def test_text_answers_first(tmp_path, capsys):
    code = main(["risk", str(write(tmp_path, LUMPED)), "--catalogue", str(catalogue(tmp_path)), "--samples", "2000"])
    first = capsys.readouterr().out.splitlines()[0]
    assert code == 0 and first.startswith("at this site, R fails once in ") and "years [" in first


@pytest.mark.slow
def test_max_time_then_resume_gives_the_uninterrupted_numbers(tmp_path, capsys):
    cat = catalogue(tmp_path)
    text = LUMPED.replace("samples = 4000", "samples = 2000\nblock = 500")
    study = write(tmp_path, text)
    out = tmp_path / "out"
    assert main(["risk", str(study), "--catalogue", str(cat), "--json", "--out", str(out), "--max-time", "0"]) == 0
    stopped = json.loads(capsys.readouterr().out)
    assert stopped["stopped"]["samples"] == 500
    assert main(["risk", str(study), "--catalogue", str(cat), "--json", "--out", str(out), "--resume",
                 "--overwrite"]) == 0
    resumed = json.loads(capsys.readouterr().out)
    whole = risk(study, catalogue=cat)
    assert resumed["stopped"] is None and resumed["samples_per_volume"] == 2000
    assert resumed["candidates"][0]["annual_rate"] == whole["candidates"][0]["annual_rate"]


@pytest.mark.parametrize("csv, field", [
    ("volume_m3,annual_exceedance_rate\n10,0.1\n100,0.2\n", "annual_exceedance_rate, row 3"),
    ("volume_m3,annual_exceedance_rate\n10,0.1\n-100,0.01\n", "volume_m3, row 3"),
    ("volume_m3,annual_exceedance_rate,return_period_years\n10,0.1,10\n100,0.01,100\n", "exactly one of"),
    ("volume_m3,annual_exceedance_rate,colour\n10,0.1,red\n100,0.01,blue\n", "column 'colour'"),
    ("volume_m3,return_period_years\n10,10\n100,5\n", "return_period_years, row 3"),
])
def test_bad_hazard_refused_in_one_line_nothing_written(tmp_path, capsys, csv, field):
    study = write(tmp_path, LUMPED.split("[risk.hazard]")[0])
    hz = tmp_path / "hazard.csv"
    hz.write_text(csv)
    out = tmp_path / "out"
    code = main(["risk", str(study), "--hazard", str(hz), "--catalogue", str(catalogue(tmp_path)), "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and field in err, err
    assert not any(out.glob("*.csv")) and not (out / "MANIFEST.json").exists()


@pytest.mark.parametrize("element, field", [
    ('reach = {passed_volume_m3 = [0, 100], probability = [1, 0.5]}', "probability[1]"),
    ('reach = {passed_volume_m3 = [100, 10], probability = [1, 1]}', "passed_volume_m3[1]"),
    ('reach = {passed_volume_m3 = [0, 100], probability = [0, 1.5]}', "probability[1]"),
])
def test_bad_exposure_refused_in_one_line(tmp_path, capsys, element, field):
    exp = tmp_path / "exposure.toml"
    exp.write_text(f'[[element]]\nname = "a"\npeople = 1\n{element}\n'
                   'vulnerability = {passed_volume_m3 = [0, 100], fatality = [0, 1], loss_ratio = [0, 1]}\n')
    code = main(["risk", str(write(tmp_path, LUMPED)), "--exposure", str(exp), "--catalogue",
                 str(catalogue(tmp_path))])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and field in err and "element[0]" in err, err


def test_risk_refusals(tmp_path, capsys):
    both = tmp_path / "h.csv"
    both.write_text("volume_m3,annual_exceedance_rate\n10,0.1\n100,0.01\n")
    cases = [(LUMPED, ["--hazard", str(both)], "both given"),
             (LUMPED + '[uncertain.volume]\ndistribution = "lognormal"\nmean = 100\nstd = 10\n', [],
              "uncertain.volume"),
             (LUMPED.replace("[risk.hazard]", "[risk]\ntial = 'drop'\n[risk.hazard]"), [], "did you mean 'tail'"),
             ('risk = "x"\n' + LUMPED.split("[risk.hazard]")[0], [], "risk: must be a table")]
    for text, extra, words in cases:
        code = main(["risk", str(write(tmp_path, text)), "--catalogue", str(catalogue(tmp_path)), *extra])
        err = capsys.readouterr().err
        assert code == 2 and words in err, err
    # [risk] is accepted by the other jobs' study reader, and a bad one refused there too
    assert Study.from_toml(write(tmp_path, LUMPED)).risk["hazard"]["model"] == "power-law"


def test_overtopping_is_the_overtopped_volume(tmp_path):
    # pile-up's deposit behind a 2 m barrier 3 m wide on a flat path: a wedge at phi = 20 deg holding
    # w H^2 / (2 tan phi) = 16.48 m^3 (docs/decisions.md, the deposit polygon); a smaller event overtops
    # nothing, a larger one does -- the energy height (U0^2/2g = 3.3 m > 2 m) would have every event overtop
    text = (LUMPED.replace("[model]", "[barrier]\nwidth = 3.0\n[model]")
            .replace('"lumped-mass"', '"pile-up-lo2000"').replace("v_min = 20.0", "v_min = 5.0"))
    cat = catalogue(tmp_path, "name,energy_rating_kJ,height_m\nR,1e9,2.0\n")
    doc = risk(write(tmp_path, text), catalogue=cat, options=RunOptions(samples=500))
    cap = 3.0 * 2.0**2 / (2 * math.tan(math.radians(20.0)))
    for r in doc["candidates"][0]["fragility"]:
        assert r["probability"] == (1.0 if r["volume_m3"] > cap else 0.0), (r["volume_m3"], cap)
        assert r["by_mode"]["energy"]["probability"] == 0.0
        assert r["by_mode"]["overtopping"]["probability"] == r["probability"]


def test_rate_allocation_gives_the_frequent_volumes_more_runs(tmp_path):
    truth, _ = lumped_truth()
    text = LUMPED.replace("[risk.hazard]", '[risk]\nallocation = "rate"\n[risk.hazard]')
    doc = risk(write(tmp_path, text), catalogue=catalogue(tmp_path), options=RunOptions(samples=4000))
    frag = doc["candidates"][0]["fragility"]
    runs = [r["runs"] for r in frag]
    curve = HazardCurve.power_law(0.2, 20.0, 2000.0, 0.7)
    mass = curve.coarse(np.geomspace(20.0, 2000.0, 16))
    block = 4000 // 16
    # in blocks of samples / 16: round(16 x 16 x mass share), at least 4 blocks (a quarter of an equal share)
    expect = np.maximum(4, np.round(256 * mass / mass.sum())) * block
    assert runs == expect.astype(int).tolist() and doc["runs"] == sum(runs) and doc["allocation"] == "rate"
    assert runs[0] > 4000 > runs[-2]          # the frequent small volumes get more, the rare ones fewer
    f = doc["candidates"][0]["annual_rate"]["failure"]
    assert f["ci_low"] <= truth <= f["ci_high"]


def test_openquake_discretisation_is_its_binning_of_the_nodes(tmp_path):
    # discretisation = "openquake": lambda = sum of OpenQuake's occurrences at the grid volumes x P there
    from reliability.hazard import openquake_occurrences
    text = LUMPED.replace("[risk.hazard]", '[risk]\ndiscretisation = "openquake"\n[risk.hazard]')
    doc = risk(write(tmp_path, text), catalogue=catalogue(tmp_path), options=RunOptions(samples=3000))
    d = doc["candidates"][0]
    nodes = np.array(doc["volumes_m3"])
    occ = openquake_occurrences(HazardCurve.power_law(0.2, 20.0, 2000.0, 0.7).rate(nodes))
    p = np.array([r["probability"] for r in d["fragility"]])
    assert d["annual_rate"]["failure"]["estimate"] == pytest.approx(float(occ @ p), rel=1e-12)
    assert doc["discretisation"]["method"] == "openquake"


@pytest.mark.slow
def test_report_ends_with_the_risk_section(tmp_path, capsys):
    study, cat = write(tmp_path, LUMPED), catalogue(tmp_path)
    out = tmp_path / "rep"
    code = main(["report", str(study), "--catalogue", str(cat), "--samples", "1024", "--out", str(out)])
    printed = capsys.readouterr()
    assert code == 0 and printed.out.startswith("report written to"), printed.err
    page = (out / "report.html").read_text()
    first = risk(study, catalogue=cat, options=RunOptions(samples=1024)).text().splitlines()[0]
    import html
    assert "Risk per year at the site" in page and html.escape(first) in page and 'alt="risk.png"' in page
    assert not (out / ".checkpoint-risk").exists() and (out / "risk_candidates.csv").exists()
    # report --json: the answers and the figures, not only the page's path (issue 29)
    code = main(["report", str(study), "--catalogue", str(cat), "--samples", "1024", "--out", str(out), "--json",
                 "--overwrite"])
    printed = capsys.readouterr()
    assert code == 0, printed.err
    summary = json.loads(printed.out)
    assert code == 0 and summary["risk_answer"] == first and summary["answer"].startswith("At P = ")
    assert summary["report"] == str(out / "report.html") and str(out / "risk.png") in summary["figures"]


@pytest.mark.slow
def test_subset_simulation_reaches_a_rare_failure_rate(tmp_path):
    # an 800,000 kJ "product": E = 1000 V U^2 exceeds it at 2,000 m^3 only above U = 20 m/s, 3.9 sd up U's
    # lognormal (P = 6e-5, far less below), where 2,000 plain samples a volume see nothing; subset
    # simulation of the risk margin at each volume
    truth, frag = lumped_truth(800_000.0)
    study, cat = write(tmp_path, LUMPED), catalogue(tmp_path, "name,energy_rating_kJ\nR,800000\n")
    covered, top_covered = 0, 0
    for seed in range(10):          # 95 % intervals: >= 8 of 10 seeds (P(<= 7 | 0.95) = 1 %)
        c = risk(study, catalogue=cat, method="subset", options=RunOptions(samples=1000, seed=seed))["candidates"][0]
        f, top = c["annual_rate"]["failure"], c["fragility"][-1]
        covered += f["ci_low"] <= truth <= f["ci_high"]
        top_covered += top["ci_low"] <= frag(top["volume_m3"]) <= top["ci_high"]
    assert covered >= 8 and top_covered >= 8
    doc = risk(study, catalogue=cat, method="subset", options=RunOptions(samples=1000))
    d = doc["candidates"][0]
    f = d["annual_rate"]["failure"]
    assert all(r["method"] == "subset" for r in d["fragility"]) and doc["allocation"] == "subset"
    assert d["expected_annual_cost"] is None and any(w["key"] == "method" for w in doc["warnings"])
    plain = risk(study, catalogue=cat, options=RunOptions(samples=2000))["candidates"][0]["annual_rate"]["failure"]
    assert plain["estimate"] == 0.0 and plain["ci_high"] > 10 * f["ci_high"]      # what plain sampling cannot see


@pytest.mark.slow
def test_two_worker_processes_give_the_same_numbers(tmp_path):
    study, cat = write(tmp_path, LUMPED.replace("samples = 4000", "samples = 4000\nblock = 1000")), catalogue(tmp_path)
    one = risk(study, catalogue=cat)
    two = risk(study, catalogue=cat, workers=2, executor="processes")
    assert one["candidates"] == two["candidates"] and one["runs"] == two["runs"]


@pytest.mark.slow
def test_resume_after_editing_a_named_file_is_refused(tmp_path, capsys):
    # issue 28: a checkpoint is keyed by the bytes of every file the run read, the catalogue's included
    text = LUMPED.replace("samples = 4000", "samples = 2000\nblock = 500")
    study, cat = write(tmp_path, text), catalogue(tmp_path)
    out = tmp_path / "out"
    assert main(["risk", str(study), "--catalogue", str(cat), "--out", str(out), "--max-time", "0"]) == 0
    cat.write_text("name,energy_rating_kJ\nR,5001\n")
    capsys.readouterr()
    code = main(["risk", str(study), "--catalogue", str(cat), "--out", str(out), "--resume", "--overwrite"])
    err = capsys.readouterr().err
    assert code == 2 and "other settings" in err and len(err.strip().splitlines()) == 1, err


def test_assess_takes_a_study_with_only_a_risk_table(tmp_path, capsys):
    # [risk] is accepted by every study reader (issue 27), assess's included, with no uncertain input
    study = write(tmp_path, LUMPED.split("[uncertain.velocity]")[0] + "[risk]\nvolumes = 8\n")
    assert main(["assess", str(study)]) == 0
    assert "is a study" in capsys.readouterr().err
