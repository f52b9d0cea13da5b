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
                diagnosed_mechanism=diagnose(angle, doc["friction_angle_deg"]), criterion=_CRITERION)
