"""Values that are valid numbers but not what a debris flow has (issue 28).

A scene or study passes its rules (a positive volume, a density of 500-3000 kg/m^3 ...) and may
still hold a value no landslide has: a velocity of 900 m/s, a friction angle of 0.19 deg typed
for tan(phi), a force table in N where kN is asked. Each such value gives a note -- ``note:`` on
the command line and an entry of the document's ``warnings`` list, naming the key -- and
``--strict`` refuses it. The bounds are generous: every example of the report, the bundled
studies and the DEM's Table 4.1 materials (0.1 deg viscous debris: a *ramp* or DEM friction, not
a basal one) pass without a word.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import SceneError
from .scene import Scene, where

__all__ = ["Note", "scene_notes", "study_notes", "refuse"]


@dataclass(frozen=True)
class Note:
    """One implausible value: the key, its value, the bound it passes and why it matters."""

    key: str
    value: float
    rule: str

    @property
    def message(self) -> str:
        return f"{self.key} = {self.value:.4g}: {self.rule}"

    def to_dict(self) -> dict:
        return {"key": self.key, "value": self.value, "rule": self.rule, "message": self.message}


#: (input, test, rule): a value for which ``test`` holds gets the note ``rule``.
_BOUNDS = (
    ("velocity", lambda v: v > 30.0, "above 30 m/s, faster than any debris flow measured (a value in km/h?)"),
    ("basal_friction_angle", lambda v: v < 2.0, "below 2 deg (tan(phi) typed as degrees?)"),
    ("basal_friction_angle", lambda v: v > 50.0, "above 50 deg, steeper than any debris at rest"),
    ("ramp_friction_angle", lambda v: v > 50.0, "above 50 deg, steeper than any debris at rest"),
    ("deposit_angle", lambda v: v > 50.0, "above 50 deg, steeper than any debris at rest"),
    ("volume", lambda v: v < 1.0, "below 1 m^3: a boulder, not a landslide"),
    ("barrier_height", lambda v: v < 0.3, "below 0.3 m, lower than any barrier (a height in mm?)"),
    ("pressure_coefficient", lambda v: v > 6.0, "above 6 (the report: 0.5, and 3 to 6 for rigid barriers)"),
    ("wartmann_duration", lambda v: v < 0.1, "below 0.1 s (Wartmann & Salzmann's impact lasts seconds)"),
)


def scene_notes(scene: Scene) -> list[Note]:
    """The notes of a scene's values (its nominal ones, for a study)."""
    notes = []
    for name, test, rule in _BOUNDS:
        value = getattr(scene, name, None)
        if value is not None and test(float(value)):
            notes.append(Note(where(name), float(value), rule))
    w = scene.flow_width
    if math.isfinite(w) and w > 200.0:
        notes.append(Note(where("width" if scene.held == "width" else "discharge"), float(w if scene.held == "width"
                          else scene.discharge), f"gives a flow {w:.4g} m wide: wider than any channelised flow "
                          "(200 m)"))
    if scene.depth ** 2 * w > scene.volume:
        notes.append(Note(where("depth"), scene.depth, f"deeper than the volume can fill: {scene.volume:.4g} m^3 "
                          f"over a {w:.4g} m wide front is a slug shorter than it is deep"))
    if scene.hydrograph is not None:
        hv = scene.hydrograph.total_volume
        if abs(hv - scene.volume) > 0.01 * max(hv, scene.volume):
            notes.append(Note(where("hydrograph"), hv, f"holds {hv:.4g} m^3, {hv / scene.volume:.3g} x the scene's "
                              f"debris.volume (more than 1 % off: time in ms, or another event?)"))
    if scene.barrier_curve is not None and float(scene.barrier_curve.force.max()) > 5e7:
        notes.append(Note("barrier.curve.force_kN", float(scene.barrier_curve.force.max()) / 1e3,
                          "above 50,000 kN (a force table given in N where kN is asked?)"))
    return notes


def study_notes(study) -> list[Note]:
    """A study's notes: its scene's, and a nominal value outside the central 98 % of its own
    distribution (a lognormal's mean and std given on the log scale?)."""
    notes = scene_notes(study.scene)
    for name, d in study.joint.marginals.items():
        given = getattr(study.scene, name, None)
        if given is None or name in study.scene.defaults or d.fixed:
            continue
        lo, hi = (float(q) for q in d.frozen.ppf([0.01, 0.99]))
        if not lo <= float(given) <= hi:
            notes.append(Note(where(name), float(given), f"outside the central 98 % of uncertain.{name} "
                              f"([{lo:.4g}, {hi:.4g}]: parameters on another scale?)"))
    return notes


def refuse(notes: list[Note]) -> None:
    """``--strict``: the first note is an error, in one line naming its key."""
    if notes:
        n = notes[0]
        raise SceneError(n.key, f"{n.rule} (refused by --strict)", n.value)
