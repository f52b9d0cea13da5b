"""The jobs' figures as a designer would paste them (issue 14, item 16): every text at least 9 pt
at the saved size, a label with its unit on every axis, nothing drawn outside the figure.

Each job is run with ``--out``; the figures are caught as they are saved and their matplotlib
artists walked.
"""

import importlib
from pathlib import Path

import pytest

from flexbarrier import Study
from flexbarrier.jobs import calibrate, plots, select, sensitivity, simulate

ROOT = Path(__file__).resolve().parents[2]
PRODUCT = ROOT / "tests" / "data" / "study_product.toml"
MIN_PT = 9.0


@pytest.fixture
def saved(monkeypatch):
    figs = []
    real = plots._save_figure

    def keep(fig, path):
        fig.canvas.draw()       # lay the text out as it is saved
        figs.append((Path(path).name, _inspect(fig)))
        real(fig, path)
    monkeypatch.setattr(plots, "_save_figure", keep)
    # (the sensitivity job saves its own figure through the same function, imported by name)
    monkeypatch.setattr(importlib.import_module("flexbarrier.jobs.sensitivity"), "_save_figure", keep)
    return figs


def _inspect(fig):
    """(texts below MIN_PT, axes without a unit on an axis, texts outside the figure)."""
    from matplotlib.text import Text
    small, unitless, outside = [], [], []
    renderer = fig.canvas.get_renderer()
    box = fig.bbox
    # tick labels of ticks beyond the view limits exist as artists but are not drawn
    ticks = {id(t) for ax in fig.axes for minor in (False, True)
             for t in ax.get_xticklabels(minor=minor) + ax.get_yticklabels(minor=minor)}
    for t in fig.findobj(Text):
        if not t.get_visible() or not t.get_text().strip():
            continue
        if t.get_fontsize() < MIN_PT:
            small.append((t.get_text()[:40], t.get_fontsize()))
        ext = t.get_window_extent(renderer)
        beyond = ext.x0 < box.x0 - 1 or ext.x1 > box.x1 + 1 or ext.y0 < box.y0 - 1 or ext.y1 > box.y1 + 1
        if beyond and id(t) not in ticks:
            outside.append(t.get_text()[:40])
    for ax in fig.axes:
        for label in (ax.get_xlabel(), ax.get_ylabel()):
            if label and "[" not in label:
                unitless.append(label)
        if not ax.get_ylabel():
            unitless.append(f"(no y label on {ax.get_title()[:30]!r})")
    return small, unitless, outside, _legend_over_tail(fig, renderer)


def _legend_over_tail(fig, renderer):
    """Legends that cover a curve where it is in the lowest fifth of its axes (the tail)."""
    import numpy as np
    from matplotlib.lines import Line2D
    hits = []
    for ax in fig.axes:
        leg = ax.get_legend()
        if leg is None:
            continue
        box = leg.get_window_extent(renderer)
        y0, y1 = ax.bbox.y0, ax.bbox.y1
        for line in ax.get_lines():
            if not isinstance(line, Line2D) or line.get_linestyle() == "None" or len(line.get_xdata()) < 2:
                continue
            xd, yd = np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)
            if np.ptp(xd) == 0 or np.ptp(yd) == 0:      # a reference line (a target, a rating), not a curve
                continue
            xy = ax.transData.transform(np.column_stack([xd, yd]))
            tail = xy[(xy[:, 1] - y0) < 0.2 * (y1 - y0)]
            inside = ((tail[:, 0] > box.x0) & (tail[:, 0] < box.x1) & (tail[:, 1] > box.y0) & (tail[:, 1] < box.y1))
            if inside.any():
                hits.append(line.get_label())
    return hits


@pytest.mark.slow
def test_every_figure_is_readable_at_page_size(saved, tmp_path):
    study = Study.from_toml(PRODUCT)
    simulate(study, samples=20_000, out=tmp_path / "sim")
    sensitivity(study, samples=4096, out=tmp_path / "sens")
    calibrate(study, target=1e-3, samples=20_000, out=tmp_path / "cal")
    select(study, target=1e-2, samples=20_000, out=tmp_path / "sel")
    simulate(study, samples=1000, out=tmp_path / "sus", method="subset")
    from flexbarrier.jobs import risk
    hk = ROOT / "studies" / "risk_hk_example"
    risk(hk / "study.toml", hazard=hk / "hazard.csv", catalogue=hk / "catalogue.csv", exposure=hk / "exposure.toml",
         samples=2000, out=tmp_path / "risk")
    names = [n for n, _ in saved]
    assert {"exceedance.png", "design_factor.png", "selection.png", "risk.png"} <= set(names) and len(saved) >= 6
    for name, (small, unitless, outside, over) in saved:
        assert not over, (name, "legend over the tail of", over)
        assert not small, (name, small)
        assert not unitless, (name, unitless)
        assert not outside, (name, outside)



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
    assert any(t.startswith(f"capacity exceeded in {r['probability']:.3g} of samples") for t in titles), titles
