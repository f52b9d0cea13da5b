"""The diagnosis of a DEM run (Section 4): the deposit's surface angle fitted behind the barrier,
the mechanism it gives, and the force history's filter."""

from __future__ import annotations

import math

import numpy as np

_CRITERION = ("run-up when the deposit surface (fitted below 85 % of the barrier height) falls toward the "
              "barrier by more than max(3 deg, phi/2) from the horizontal (a wedge at about its friction angle); "
              "pile-up otherwise (a level pool)")


def surface_angle(profile, slope_deg, radius, barrier_height=math.inf):
    """Deposit surface angle from the horizontal [deg], positive rising toward the barrier: a line
    through the occupied bins of a profile given in the channel's frame (x down the bed, height
    normal to it), turned into the horizontal frame. Bins standing above 85 % of the barrier height
    are left out: a full barrier caps the deposit at its crest whatever the mechanism (a level pool
    brimming over a 4 m wall fitted with its crest read -4.4 deg). NaN with fewer than three bins."""
    p = np.array([row for row in profile if 2.5 * radius < row[1] <= 0.85 * barrier_height],
                 dtype=float).reshape(-1, 2)
    if len(p) < 3:
        return math.nan
    a = math.radians(slope_deg)
    x_h = p[:, 0] * math.cos(a) + p[:, 1] * math.sin(a)
    y_h = -p[:, 0] * math.sin(a) + p[:, 1] * math.cos(a)
    return math.degrees(math.atan(np.polyfit(x_h, y_h, 1)[0]))


def diagnose(angle_deg, friction_deg):
    """``"run-up"``, ``"pile-up"`` or None (no deposit to judge) by the criterion of this module."""
    if angle_deg is None or not math.isfinite(angle_deg):
        return None
    return "run-up" if angle_deg < -max(3.0, 0.5 * friction_deg) else "pile-up"


#: A diagnosis this close to the criterion's line [deg] is "marginal" (issue 26).
MARGINAL_DEG = 2.0
#: A deposit shallower than this many particle diameters at the barrier is too thin to tell.
THIN_DIAMETERS = 3.0
#: A surface fitted over fewer 0.5 m bins than this (a heap under 2.5 m long) is too short to tell.
MIN_FITTED_BINS = 5


def diagnosis_margin(angle_deg, friction_deg):
    """How far the surface lies from the criterion's line [deg]: theta_s + max(3 deg, phi/2), > 0 on the
    pile-up side, < 0 on the run-up side; None with no surface to judge."""
    if angle_deg is None or not math.isfinite(angle_deg):
        return None
    return angle_deg + max(3.0, 0.5 * friction_deg)


def depth_at_barrier(profile):
    """The deposit's depth in the bin at the barrier face [m] (the profile's last bin, normal to the bed)."""
    rows = sorted((float(x), float(h)) for x, h in profile)
    return rows[-1][1] if rows else None


def fitted_bins(profile, radius, barrier_height=math.inf) -> int:
    """How many bins of the profile :func:`surface_angle` fits its line through."""
    return sum(1 for _, h in profile if 2.5 * radius < h <= 0.85 * barrier_height)


def diagnosis_status(margin_deg, depth_m, radius, bins=MIN_FITTED_BINS):
    """``"clear"``, or ``"marginal"`` within :data:`MARGINAL_DEG` of the line, where the deposit at the
    barrier is under :data:`THIN_DIAMETERS` particle diameters deep, or where the surface was fitted
    over fewer than :data:`MIN_FITTED_BINS` bins; None with nothing to judge."""
    if margin_deg is None:       # no surface to fit: a deposit too small for one, or none at all
        return "marginal" if depth_m is not None and depth_m > 2.5 * radius else None
    thin = depth_m is None or depth_m < THIN_DIAMETERS * 2.0 * radius
    return "marginal" if abs(margin_deg) < MARGINAL_DEG or thin or bins < MIN_FITTED_BINS else "clear"


def honesty_fields(profile, angle_deg, friction_deg, radius, barrier_height=math.inf) -> dict:
    """The fields that say how much a diagnosis can be trusted (issue 26: a small deposit was called
    pile-up without a word)."""
    margin = diagnosis_margin(angle_deg, friction_deg)
    depth = depth_at_barrier(profile)
    bins = fitted_bins(profile, radius, barrier_height)
    return {"diagnosis_margin_deg": margin, "deposit_depth_at_barrier_m": depth, "fitted_bins": bins,
            "diagnosis_status": diagnosis_status(margin, depth, radius, bins)}


def _lowpass(t, f, window=0.05):
    """Moving mean of f over ``window`` seconds (the force is recorded every 5 ms)."""
    if len(f) == 0:
        return f
    dt = float(np.median(np.diff(t))) if len(t) > 1 else window
    k = max(1, int(round(window / dt)))
    return np.convolve(f, np.ones(k) / k, mode="same") if len(f) >= k else f


def rediagnose(doc: dict) -> dict:
    """The document with its surface angle and mechanism recomputed from its own final profile (for
    documents saved before a change of the criterion's fit)."""
    st = doc["setup"]
    angle = surface_angle(doc["profiles"].get("end", []), st["slope_deg"], st["radius"], st["barrier_height"])
    # a plain dict, not a DemDocument: a document saved by an older version may hold other keys
    return dict(doc, deposit_surface_angle_deg=None if not math.isfinite(angle) else angle,
                diagnosed_mechanism=diagnose(angle, doc["friction_angle_deg"]), criterion=_CRITERION,
                **honesty_fields(doc["profiles"].get("end", []), angle, doc["friction_angle_deg"], st["radius"],
                                 st["barrier_height"]))
