"""What a figure must be to be pasted into a submission, checked on its matplotlib artists at the
saved size (issues 14 and 29), not eyeballed. :func:`problems` lists every fault it finds:

- a text under ``MIN_PT``, outside the figure, or cut by the axes that clip it;
- an axis label without a unit (``[...]``), an axes without a y label;
- a legend whose box lies inside an axes and overlaps any drawn data there: a segment of a line
  (a curve, a reference line, an error bar), a marker, or a filled band (a legend outside the axes
  passes);
- a legend entry whose artist has no data in view;
- a numeric axis with fewer than three tick labels in view.

Used by tests/jobs/test_figures.py (every figure the jobs write) and tests/dem/test_dem.py.
"""

from __future__ import annotations

import numpy as np

MIN_PT = 9.0


def problems(fig) -> list[str]:
    """Every fault of ``fig`` as drawn (it is drawn here), one line each."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    out = _texts(fig, renderer) + _labels(fig)
    for ax in fig.axes:
        out += _legend_over_data(ax, renderer) + _entries_out_of_view(ax) + _few_ticks(ax)
    return out


def _tick_labels(fig):
    """(every tick label's id, the ids of those drawn: their tick within the view limits)."""
    every, drawn = set(), set()
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            lo, hi = sorted(axis.get_view_interval())
            pad = 1e-9 * (hi - lo)
            for tick in axis.get_major_ticks() + axis.get_minor_ticks():
                for label in (tick.label1, tick.label2):
                    every.add(id(label))
                    if lo - pad <= tick.get_loc() <= hi + pad and label.get_visible():
                        drawn.add(id(label))
    return every, drawn


def _texts(fig, renderer) -> list[str]:
    from matplotlib.text import Text
    out = []
    box = fig.bbox
    every, drawn = _tick_labels(fig)
    for t in fig.findobj(Text):
        if not t.get_visible() or not t.get_text().strip():
            continue
        if id(t) in every and id(t) not in drawn:
            continue                     # tick labels beyond the view limits exist but are not drawn
        name = repr(t.get_text()[:40])
        ext = t.get_window_extent(renderer)
        if t.get_fontsize() < MIN_PT:
            out.append(f"text {name} at {t.get_fontsize():g} pt (under {MIN_PT:g})")
        if ext.x0 < box.x0 - 1 or ext.x1 > box.x1 + 1 or ext.y0 < box.y0 - 1 or ext.y1 > box.y1 + 1:
            out.append(f"text {name} outside the figure")
        clip = t.get_clip_box() if t.get_clip_on() and id(t) not in every else None
        if clip is not None and ext.overlaps(clip) and not _contains(clip, ext):
            out.append(f"text {name} cut by the axes")
    return out


def _contains(outer, inner, tol=1.0) -> bool:
    return (inner.x0 >= outer.x0 - tol and inner.x1 <= outer.x1 + tol and inner.y0 >= outer.y0 - tol
            and inner.y1 <= outer.y1 + tol)


def _labels(fig) -> list[str]:
    out = []
    for ax in fig.axes:
        if not ax.get_visible() or not ax.axison:
            continue
        for label in (ax.get_xlabel(), ax.get_ylabel()):
            if label and "[" not in label:
                out.append(f"axis label {label[:40]!r} without a unit")
        if not ax.get_ylabel():
            out.append(f"no y label on {ax.get_title()[:30]!r}")
    return out


# ------------------------------------------------------------------------------------ legends
def _segments_hit(xy, box) -> bool:
    """Whether any segment of the polyline ``xy`` (display coordinates, NaN breaks it) meets
    ``box`` (Liang-Barsky, vectorised)."""
    p0, p1 = xy[:-1], xy[1:]
    ok = np.isfinite(p0).all(axis=1) & np.isfinite(p1).all(axis=1)
    p0, p1 = p0[ok], p1[ok]
    if not len(p0):
        return False
    d = p1 - p0
    t0, t1 = np.zeros(len(p0)), np.ones(len(p0))
    keep = np.ones(len(p0), bool)
    for p, q in ((-d[:, 0], p0[:, 0] - box.x0), (d[:, 0], box.x1 - p0[:, 0]),
                 (-d[:, 1], p0[:, 1] - box.y0), (d[:, 1], box.y1 - p0[:, 1])):
        par = p == 0
        keep &= ~(par & (q < 0))
        with np.errstate(divide="ignore", invalid="ignore"):
            r = q / p
        t0 = np.where(~par & (p < 0), np.maximum(t0, r), t0)
        t1 = np.where(~par & (p > 0), np.minimum(t1, r), t1)
    return bool((keep & (t0 <= t1)).any())


def _points_hit(xy, box) -> bool:
    xy = xy[np.isfinite(xy).all(axis=1)]
    return bool(((xy[:, 0] >= box.x0) & (xy[:, 0] <= box.x1) & (xy[:, 1] >= box.y0) & (xy[:, 1] <= box.y1)).any())


def _drawn_over(ax, box) -> list[str]:
    """The names of the data artists of ``ax`` drawn inside ``box`` (display coordinates)."""
    from matplotlib.collections import LineCollection, PathCollection, PolyCollection
    hits = []
    for line in ax.get_lines():
        if not line.get_visible():
            continue
        xy = line.get_transform().transform(np.column_stack([line.get_xdata(), line.get_ydata()]).astype(float))
        drawn = line.get_linestyle() not in ("None", "none", "", " ")
        if (drawn and _segments_hit(xy, box)) or (line.get_marker() not in (None, "None", "none", "", " ")
                                                   and _points_hit(xy, box)):
            hits.append(f"line {line.get_label()!r}")
    for c in ax.collections:
        if not c.get_visible():
            continue
        if isinstance(c, PolyCollection):
            for path in c.get_paths():
                if path.transformed(c.get_transform()).intersects_bbox(box, filled=True):
                    hits.append(f"band {c.get_label()!r}")
                    break
        elif isinstance(c, LineCollection):
            if any(_segments_hit(c.get_transform().transform(np.asarray(s, float)), box) for s in c.get_segments()):
                hits.append(f"segments {c.get_label()!r}")
        elif isinstance(c, PathCollection):
            if _points_hit(c.get_offset_transform().transform(np.asarray(c.get_offsets(), float)), box):
                hits.append(f"points {c.get_label()!r}")
    return hits


def _legend_over_data(ax, renderer) -> list[str]:
    leg = ax.get_legend()
    if leg is None or not leg.get_visible():
        return []
    box = leg.get_window_extent(renderer)
    if not box.overlaps(ax.bbox):
        return []                         # a legend outside the axes covers nothing of them
    return [f"legend of {ax.get_title()[:30] or ax.get_ylabel()[:30]!r} over {h}" for h in _drawn_over(ax, box)]


def _in_view(ax, x, y) -> bool:
    x, y = np.asarray(x, float).ravel(), np.asarray(y, float).ravel()
    (x0, x1), (y0, y1) = sorted(ax.get_xlim()), sorted(ax.get_ylim())
    return bool(((x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)).any())


def _entries_out_of_view(ax) -> list[str]:
    """Legend entries whose artist has no data inside the view limits."""
    from matplotlib.collections import Collection
    from matplotlib.container import ErrorbarContainer
    from matplotlib.lines import Line2D
    if ax.get_legend() is None:
        return []
    out = []
    handles, labels = ax.get_legend_handles_labels()
    for h, label in zip(handles, labels):
        if isinstance(h, ErrorbarContainer):
            h = h.lines[0]
        if isinstance(h, Line2D):
            seen = _in_view(ax, h.get_xdata(), h.get_ydata())
            if not seen and h.get_transform() != ax.transData:     # an axhline/axvline: one coordinate in view
                xy = h.get_transform().transform(np.column_stack([h.get_xdata(), h.get_ydata()]).astype(float))
                seen = _points_hit(xy, ax.bbox)
        elif isinstance(h, Collection) and h.get_transform() == ax.transData:     # a band: its vertices
            seen = any(_in_view(ax, p.vertices[:, 0], p.vertices[:, 1]) for p in h.get_paths() if len(p.vertices))
        elif isinstance(h, Collection):                                         # markers: their offsets
            seen = _points_hit(h.get_offset_transform().transform(np.asarray(h.get_offsets(), float)), ax.bbox)
        else:
            continue
        if not seen:
            out.append(f"legend entry {label!r} has no data in view")
    return out


def _few_ticks(ax) -> list[str]:
    """A numeric axis with fewer than three tick labels drawn in view (a categorical axis, whose
    ticks are the categories, is left alone)."""
    from matplotlib.ticker import FixedFormatter
    out = []
    if not ax.get_visible() or not ax.axison:
        return out
    for name, axis in (("x", ax.xaxis), ("y", ax.yaxis)):
        if not axis.get_visible() or isinstance(axis.get_major_formatter(), FixedFormatter):
            continue
        lo, hi = sorted(axis.get_view_interval())
        pad = 1e-9 * (hi - lo)
        shown = [t.label1.get_text() for t in axis.get_major_ticks() + axis.get_minor_ticks()
                 if lo - pad <= t.get_loc() <= hi + pad and t.label1.get_visible() and t.label1.get_text().strip()]
        if len(shown) < 3:
            out.append(f"{name} axis of {ax.get_title()[:30] or ax.get_ylabel()[:30]!r} has "
                       f"{len(shown)} tick label(s): {shown}")
    return out
