"""The jobs' figures as a designer would paste them (issues 14 and 29), checked on their matplotlib
artists at the saved size by tests/figure_check.py: every text at least 9 pt, inside the figure and
not cut by its axes; a unit on every axis; no legend over data; no legend entry without data in
view; three tick labels or more on a numeric axis; labels that name only what is drawn.

Each job is run with ``out``; the figures are caught as they are saved.
"""

from pathlib import Path

import pytest
from figure_check import problems  # tests/figure_check.py

from flexbarrier import Study
from flexbarrier.jobs import calibrate, plots, report, select, sensitivity, simulate

ROOT = Path(__file__).resolve().parents[2]
A2 = ROOT / "studies" / "a2_probabilistic" / "a2_study.toml"


@pytest.fixture
def saved(monkeypatch):
    """Every figure saved while the test runs (by the jobs, sensitivity, the DEM figure: any code
    that calls ``Figure.savefig``): (its file name, :func:`figure_check.problems` as saved, its texts)."""
    import matplotlib.figure
    from matplotlib.text import Text
    figs = []
    real = matplotlib.figure.Figure.savefig

    def keep(fig, path, *args, **kwargs):
        found = problems(fig)
        texts = [t.get_text() for t in fig.findobj(Text) if t.get_visible()]
        figs.append((Path(str(path)).name.replace(".part", "").lstrip("."), found, " | ".join(texts)))
        return real(fig, path, *args, **kwargs)
    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", keep)
    return figs


#: a user's catalogue: two heights, force capacities on two products, one without a height
CATALOGUE = ("name,energy_rating_kJ,height_m,force_capacity_kN\n"
             "low,5000,3.0,\ntall,5000,8.0,800\nstrong,20000,8.0,5000\nrated,3000,,\n")


@pytest.mark.slow
def test_every_figure_the_jobs_write_is_fit_to_paste(saved, tmp_path):
    """Issue 29: every figure of simulate (sampling and subset), sensitivity, calibrate, select,
    report and risk on the A.2 study, with the shipped classes and with a user's catalogue."""
    study = Study.from_toml(A2)
    cat = tmp_path / "catalogue.csv"
    cat.write_text(CATALOGUE)
    docs = [simulate(study, samples=20_000, out=tmp_path / "sim")]
    shipped = saved[-1][2]
    docs.append(simulate(study, samples=20_000, out=tmp_path / "simcat", catalogue=cat))
    own = saved[-1][2]
    docs.append(simulate(study, samples=1000, out=tmp_path / "sus", method="subset", catalogue=cat))
    sensitivity(study, samples=4096, out=tmp_path / "sens")
    docs.append(calibrate(study, target=1e-3, samples=20_000, out=tmp_path / "cal"))
    docs.append(select(study, target=1e-2, samples=20_000, out=tmp_path / "sel", catalogue=cat))
    # issue 29's done-when: the texts have no exponent outside probabilities (below 1e-3)
    import re
    for doc in docs:
        exponents = re.findall(r"\b\d+(?:\.\d+)?e[+-]\d+", doc.text())
        assert all(float(x) < 1e-3 for x in exponents), (type(doc).__name__, exponents)
    report(study, tmp_path / "rep", samples=8192, catalogue=cat)
    from flexbarrier.jobs import risk
    hk = ROOT / "studies" / "risk_hk_example"
    risk(hk / "study.toml", hazard=hk / "hazard.csv", catalogue=hk / "catalogue.csv", exposure=hk / "exposure.toml",
         samples=2000, out=tmp_path / "risk")
    names = [n for n, _, _ in saved]
    assert {"exceedance.png", "design_factor.png", "selection.png", "risk.png"} <= set(names) and len(saved) >= 10
    for name, found, _ in saved:
        assert not found, (name, found)
    # the labels name only what is drawn: the shipped classes by name only over them, catalogue
    # force capacities only where a candidate has one
    assert "ETAG 027 MEL classes" in shipped and "force capacities" not in shipped
    assert "ETAG 027" not in own and "the catalogue's ratings" in own and "catalogue force capacities" in own


def test_the_checker_finds_what_the_issue_names():
    """The checks fail where they should, each on a figure built to break one rule: a legend over a
    curve, a legend entry out of view, a log axis with two tick labels, a text cut by the axes."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.loglog([1, 1000], [1, 1e-3], label="curve")
    ax.set(xlabel="x [-]", ylabel="y [-]")
    ax.legend(loc="center", fontsize=9)                      # the curve runs through the centre
    assert any("legend" in p and "'curve'" in p for p in problems(fig))
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=9)   # outside the axes: passes
    assert not [p for p in problems(fig) if "legend" in p]
    ax.plot([5000, 6000], [1, 1], label="beyond the view")
    ax.set_xlim(1, 1000)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=9)
    assert any("'beyond the view' has no data in view" in p for p in problems(fig))
    from matplotlib.ticker import NullFormatter
    fig2, ax2 = plt.subplots(figsize=(6, 4), layout="constrained")
    ax2.semilogx([300, 3000], [0, 1])
    ax2.set(xlabel="x [-]", ylabel="y [-]", xlim=(300, 3000))
    ax2.xaxis.set_minor_formatter(NullFormatter())           # decades only: 1,000 is the one label
    ax2.text(2500, 0.5, "a long text that runs out of the axes", clip_on=True, fontsize=9)
    found = problems(fig2)
    assert any(p.startswith("x axis") and "1 tick label" in p for p in found), found
    assert any("cut by the axes" in p for p in found), found
    plt.close(fig)
    plt.close(fig2)


@pytest.mark.slow
def test_the_force_panel_says_first_how_often_the_capacity_was_exceeded(monkeypatch, tmp_path):
    """issue 26: a force from a run past its capacity is no design force; the figure says in how many
    samples that happened, above the force curve."""
    titles = []
    real = plots._save_figure

    def keep(fig, path):
        titles.extend(ax.get_title() for ax in fig.axes)
        real(fig, path)
    monkeypatch.setattr(plots, "_save_figure", keep)
    study = Study.from_toml(ROOT / "tests" / "data" / "knife_edge_dynamic.toml")
    doc = simulate(study, samples=256, out=tmp_path)
    r = doc["outputs"]["capacity_exceeded"]["exceedance"][0]
    from flexbarrier.documents import prob_interval
    p_, lo, hi = prob_interval(r["probability"], r["ci_low"], r["ci_high"])
    assert any(t.startswith(f"capacity exceeded in {p_} of samples [{lo}, {hi}]") for t in titles), titles


@pytest.mark.slow
def test_the_preloaded_figures_leave_the_warnings_of_the_job_alone():
    """The background import of matplotlib (plots._preload_figures) stops short of pyplot, whose
    style library is read inside warnings.catch_warnings(record=True): that swaps the process's
    warning handlers, and a cost notice the job raised meanwhile was caught in the other thread and
    reprinted as "In .../seaborn-v0_8-deep.mplstyle: Monte Carlo: ..." (a CI run of 2026-12-25)."""
    import subprocess
    import sys
    code = ("import sys, threading\n"
            "from flexbarrier.jobs.plots import _preload_figures\n"
            "_preload_figures('out')\n"
            "[t.join() for t in threading.enumerate() if t.name == 'preload-matplotlib']\n"
            "print('matplotlib.figure' in sys.modules, 'matplotlib.style' in sys.modules)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.split() == ["True", "False"], done.stdout + done.stderr
