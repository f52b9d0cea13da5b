"""What every figure of the package keeps to (issues 14 and 29; checked by tests/figure_check.py),
shared by the jobs' figures and the DEM figure."""

from __future__ import annotations

#: The smallest text on a figure [pt]: readable when the figure is pasted at page width (issue 14).
TEXT_PT = 9
#: The resolution the figures are saved at [dots per inch]; a page shows one at its size in inches
#: (jobs.report: 96 CSS pixels an inch) so that TEXT_PT stays TEXT_PT.
FIGURE_DPI = 120


def legend_below(ax, ncol=2, lines=2):
    """The axes' legend below its x label, outside the axes: inside, a legend covers a curve, a band
    or a rating line somewhere (issue 29). ``lines``: how many lines of text the tick labels and
    x label below the axes take."""
    from matplotlib.transforms import ScaledTranslation
    drop = (lines * 1.45 * TEXT_PT + 8) / 72
    where = ax.transAxes + ScaledTranslation(0, -drop, ax.figure.dpi_scale_trans)
    return ax.legend(fontsize=TEXT_PT, loc="upper center", bbox_to_anchor=(0.5, 0.0), bbox_transform=where,
                     ncol=ncol, frameon=False)
