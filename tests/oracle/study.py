"""ORACLE (issue 25): a frozen copy of ``StudyModel`` of ``flexbarrier/study.py`` at ea3111e (and
its helpers), importing only ``flexbarrier.physics`` and the oracle's own fidelity copy. The
model pipeline is checked against it by tests/test_model_equivalence.py. Do not edit it to
follow the new code.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from flexbarrier.physics.barrier import BarrierCurve
from flexbarrier.physics.diagnosis import diagnosed_energy
from flexbarrier.physics.runup import energy_height

from .fidelity import Level, design_forces, evaluate_level

PILEUP_FORMS = ("pile-up-lo2000", "pile-up-hubl2009")


@dataclass(frozen=True, eq=False)
class StudyModel:
    """The vectorised model of a study: sampled inputs in, barrier outputs out (picklable).

    Outputs: ``energy_kJ`` (governing E_B), ``energy_height_m`` (U0^2/2g), ``runup_height_m``
    (deposit height of eq. 6.18, where run-up is asked for), ``energy_kJ:<mechanism>`` for each
    mechanism, and for each candidate barrier of ``candidates`` the failure indicator
    ``fail:<i>:<name>`` (energy above the rating or overtopped, as one event; see
    :meth:`failure_output`).

    ``energy_kJ`` is the report's E_B at every level. At the dynamic level
    (:mod:`flexbarrier.fidelity`) also ``barrier_work_kJ``, ``peak_force_kN``,
    ``max_deflection_m`` and ``capacity_exceeded`` (largest over the pile-up mechanisms, and
    per mechanism with ``:<mechanism>``), never maximised with an E_B. A candidate is judged
    with its own barrier curve where the scene's curve is parametric (same kind and maximum
    deflection, its own rating): its pile-up fails when its capacity is exceeded, its other
    mechanisms when their E_B exceeds its rating. With a table curve the scene's barrier is
    the only one modelled, and candidates are judged as at the closed-form level (E_B against
    rating): the scene barrier's work says nothing about another product.

    Also (issues 14, 16): ``design_force_kN`` (largest over the mechanisms that give a force) and
    ``design_force_kN:<mechanism>`` (:func:`flexbarrier.fidelity.design_forces`, as ``assess``);
    per candidate with a ``force_capacity_kN`` the indicator ``force_exceeded:<i>:<name>`` (part of
    its failure), and for every candidate its margin ``margin:<i>:<name>`` (> 0 where it fails; the
    limit state of the rare-event routes); with the discharge held, ``flow_width_m`` = Q0/(U0 h0),
    the width it implies (reported where it leaves the channelised flows).

    With ``mechanism_map`` (``[model] mechanism_rule = "diagnosed"``; issue 15), also
    ``pileup_probability`` (the DEM's p(pile-up | phi, Fr, theta); NaN outside the map's region),
    ``energy_diagnosed_kJ`` = p E_pile-up + (1 - p) E_run-up (E_pile-up the larger pile-up form
    asked for; the maximum where p is NaN) and ``outside_mechanism_map`` (1 where it fell back).
    No random draw is added: the seeds and dimensions of a study do not change.

    ``surrogates`` maps the smooth dynamic outputs (see :meth:`dynamic_outputs`) to fitted
    PCEs that stand in for the dynamic model; maxima, limits and capacity indicators are
    applied to their predictions afterwards.
    """

    fixed: dict
    mechanisms: tuple
    overtopping: str = "energy"
    candidates: tuple = ()
    level: Level = field(default_factory=Level)
    surrogates: dict | None = None
    mechanism_map: Any = None
    #: the DEM rung (:class:`flexbarrier.dem.DemRung`) at ``fidelity = "dem"``: its forces come
    #: from ``surrogates`` fitted on a few of its runs (issue 15)
    dem: Any = None

    def inputs(self, x: Mapping[str, np.ndarray]) -> dict:
        full = dict(self.fixed)
        full.update(x)
        return full

    # ----------------------------------------------------------------- dynamic parts
    @property
    def parametric(self) -> tuple | None:
        """(kind, maximum deflection) of the scene's barrier curve at the dynamic level when it
        is parametric (each candidate then gets a curve of its own); None otherwise."""
        curve = self.level.curve
        if self.level.name != "dynamic" or curve is None or curve.kind == "table":
            return None
        return curve.kind, curve.capacity

    def _own_curves(self):
        if self.parametric is None:
            return {}
        kind, dmax = self.parametric
        return {self.candidate_key(i): BarrierCurve.from_rating(kind, c.energy_rating_kJ, dmax)
                for i, c in enumerate(self.candidates) if c.energy_rating_kJ}

    def candidate_key(self, index: int) -> str:
        """The key of candidate ``index`` in output names: its position and its name, so that one
        product listed at two heights (the same name twice) gives two outputs, not one."""
        return f"{index}:{self.candidates[index].name}"

    def failure_output(self, index: int) -> str:
        """The output that indicates failure of candidate ``index`` (energy or overtopping)."""
        return f"fail:{self.candidate_key(index)}"

    def force_output(self, index: int) -> str:
        """The output that indicates a design force above candidate ``index``'s ``force_capacity_kN``
        (present where the catalogue gives one and the scene gives a force; part of its failure)."""
        return f"force_exceeded:{self.candidate_key(index)}"

    def dynamic_outputs(self) -> list[str]:
        """Names of the smooth outputs of the dynamic model (what a surrogate is fitted to); at
        the DEM rung, the DEM's forces."""
        if self.dem is not None:
            raise ValueError("the oracle is not run at the DEM rung (its outputs are the DEM engine's)")
        dyn = [m for m in self.mechanisms if self.level.dynamic(m)]
        names = [f"{q}:{m}" for m in dyn for q in ("barrier_work_kJ", "peak_force_kN", "max_deflection_m")]
        names += [f"{q}:{m}@{c}" for c in self._own_curves() for m in dyn
                  for q in ("max_deflection_m", "peak_force_kN")]
        return names

    def _dynamic_raw(self, full, energy_check=False) -> dict:
        """The dynamic model itself: the smooth outputs of :meth:`dynamic_outputs` (and, with
        ``energy_check``, the energy that was available to the barrier, ``available_energy_kJ:<m>``)."""
        out = {}
        dyn = tuple(m for m in self.mechanisms if self.level.dynamic(m))
        _, extras = evaluate_level(full, dyn, self.level, only_dynamic=True)
        for m in dyn:
            for q in ("barrier_work_kJ", "peak_force_kN", "max_deflection_m", "static_force_kN",
                      "overtopped_volume_m3") + (("available_energy_kJ", "created_share") if energy_check else ()):
                out[f"{q}:{m}"] = extras[m][q]
        for name, curve in self._own_curves().items():
            _, ex = evaluate_level(full, dyn, self.level, curve=curve, only_dynamic=True)
            for m in dyn:
                for q in ("max_deflection_m", "peak_force_kN", "static_force_kN", "overtopped_volume_m3"):
                    out[f"{q}:{m}@{name}"] = ex[m][q]
        return out

    def raw(self, x) -> dict:
        """The smooth dynamic outputs at sampled inputs (for fitting surrogates)."""
        if self.dem is not None:
            return self.dem(x)
        return self._dynamic_raw(self.inputs(x))

    def _dynamic(self, full):
        if self.surrogates:
            x = {k: np.asarray(full[k], dtype=float) for k in next(iter(self.surrogates.values())).joint.uncertain}
            return {k: np.asarray(p(x)[p.output]) for k, p in self.surrogates.items()}
        return self._dynamic_raw(full, energy_check=True)

    # ----------------------------------------------------------------- the model
    def __call__(self, x):
        full = self.inputs(x)
        # E_B of every mechanism, at every level the report's (closed form, or marched)
        results = evaluate_level(full, self.mechanisms, self.level, dynamic=False)[0]
        dyn = [m for m in self.mechanisms if self.level.dynamic(m)]
        raw = self._dynamic(full) if dyn else {}
        energies = {m: np.asarray(results[m].energy) / 1e3 for m in self.mechanisms}
        out = {"energy_kJ": np.asarray(np.max([energies[m] for m in self.mechanisms], axis=0)),
               "energy_height_m": np.asarray(energy_height(full["velocity"]))}
        for m in self.mechanisms:
            out[f"energy_kJ:{m}"] = energies[m]
        if "run-up" in results:
            out["runup_height_m"] = np.asarray(results["run-up"].runup_height)
        if self.mechanism_map is not None:
            out.update(_diagnosed(self.mechanism_map, full, energies, out["energy_kJ"]))
        if self.dem is not None and self.surrogates:   # the DEM's forces, beside the closed forms'
            out.update(self._dynamic(full))
        if "discharge" in full and "width" not in full and self.level.hydrograph is None:
            out["flow_width_m"] = _flow_width(full)
        if dyn:   # the Section 7 model's own quantities, beside E_B (never maximised with it)
            out.update(self._dynamic_quantities(dyn, raw))
        durations = {m: np.asarray(results[m].duration) for m in results}   # (amended for issue 26)
        forces = self._design_forces(full, dyn, raw, durations)
        for m, f in forces.items():
            out[f"design_force_kN:{m}"] = f
        if forces:
            out["design_force_kN"] = np.max(np.broadcast_arrays(*forces.values()), axis=0)
        n = max(np.size(v) for v in out.values())
        out = {k: np.broadcast_to(v, (n,)) for k, v in out.items()}
        own = self._own_curves()
        for i, c in enumerate(self.candidates):
            out.update(self._judge(i, c, full, out, raw, dyn, forces, own, n))
        return out

    def _dynamic_quantities(self, dyn, raw) -> dict:
        """The Section 7 model's work, peak force, deflection and capacity check, per mechanism and
        largest over them, and (direct runs) whether the barrier took more than was available."""
        out = {}
        cap = self.level.curve.capacity
        for q in ("barrier_work_kJ", "peak_force_kN", "max_deflection_m"):
            for m in dyn:
                out[f"{q}:{m}"] = raw[f"{q}:{m}"]
            out[q] = np.max([raw[f"{q}:{m}"] for m in dyn], axis=0)
        for m in dyn:
            out[f"capacity_exceeded:{m}"] = _exceeded(raw[f"max_deflection_m:{m}"], cap)
        out["capacity_exceeded"] = _exceeded(out["max_deflection_m"], cap)
        if not self.surrogates:   # 1 where the barrier took more than was available (NaN: unfinished)
            # amended for issue 26: the indicator is the ledger's created energy (> 1e-3 of the energy in)
            over = [np.where(np.isnan(raw[f"created_share:{m}"]), np.nan,
                             (raw[f"created_share:{m}"] > 1e-3).astype(float)) for m in dyn]
            out["energy_from_nothing"] = np.max(over, axis=0)
        return out

    def _judge(self, i, c, full, out, raw, dyn, forces, own, n) -> dict:
        """Candidate ``i``'s failure indicator, margin and (with a force capacity) force indicator.

        With its own curve a candidate's pile-up is judged by the dynamic model (capacity
        exceeded), its other mechanisms by E_B against its rating; without one (a table curve is
        the scene's barrier alone) every mechanism by E_B against the rating, as at the
        closed-form level: a barrier work is never compared with a rating."""
        key = self.candidate_key(i)
        judged = [m for m in self.mechanisms if not (key in own and m in dyn)]
        if c.height_m is not None and "run-up" in judged:
            # only the run-up reads the barrier height (6.19/6.22-6.24): it alone is evaluated
            # again, with this candidate's height
            ru = evaluate_level(dict(full, barrier_height=c.height_m), ("run-up",), self.level)[0]["run-up"]
            h_deposit = np.asarray(ru.runup_height)
            others = [np.asarray(ru.energy) / 1e3] + [out[f"energy_kJ:{m}"] for m in judged if m != "run-up"]
        else:
            h_deposit = out.get("runup_height_m")
            others = [out[f"energy_kJ:{m}"] for m in judged]
        if key in own:
            dmax = self.parametric[1]
            dyn_fail = np.max([_exceeded(raw[f"max_deflection_m:{m}@{key}"], dmax) for m in dyn], axis=0)
        else:
            dyn_fail = np.zeros(n)
        energy = np.max(others, axis=0) if others else np.zeros(n)
        height = out["energy_height_m"] if self.overtopping == "energy" or h_deposit is None else h_deposit
        over = (height > c.height_m) if c.height_m is not None else np.zeros(n, bool)
        fail = ((energy > c.energy_rating_kJ) | over | (np.asarray(dyn_fail) > 0)).astype(float)
        # the margin: the largest demand over capacity, less 1 -- > 0 exactly where the candidate
        # fails (a continuous limit state for subset simulation; NaN where the sample is)
        ratios = [np.asarray(energy, dtype=float) / c.energy_rating_kJ]
        if c.height_m is not None:
            ratios.append(np.asarray(height, dtype=float) / c.height_m)
        if key in own:   # a sample the dynamic model could not finish stays NaN
            fail = np.where(np.isnan(dyn_fail), np.nan, fail)
            dmax = self.parametric[1] * (1 - 2e-9)     # _exceeded's d >= capacity (1 - 1e-9)
            ratios += [np.asarray(raw[f"max_deflection_m:{m}@{key}"], dtype=float) / dmax for m in dyn]
        res = {}
        if c.force_capacity_kN is not None and forces:
            own_forces = self._design_forces(full, dyn, raw, None, at=key) if key in own else forces
            force = np.max(np.broadcast_arrays(*own_forces.values()), axis=0)
            over_force = np.where(np.isnan(force), np.nan, (force > c.force_capacity_kN).astype(float))
            res[self.force_output(i)] = np.broadcast_to(over_force, (n,))
            # amended for issue 26: with no force to judge, a failure by another mode stands
            fail = np.where(np.isnan(over_force), np.where(fail == 1.0, 1.0, np.nan), np.fmax(fail, over_force))
            ratios.append(force / c.force_capacity_kN)
        res[self.failure_output(i)] = np.broadcast_to(np.asarray(fail, dtype=float), (n,))
        res[self.margin_output(i)] = np.broadcast_to(np.max(np.broadcast_arrays(*ratios), axis=0) - 1.0, (n,))
        return res

    def margin_output(self, index: int) -> str:
        """The continuous limit state of candidate ``index``: max(E/E_rating, H/H_B, deflection /
        capacity, F/F_capacity) - 1, > 0 where it fails (what ``select --method subset`` samples)."""
        return f"margin:{self.candidate_key(index)}"

    def _design_forces(self, full, dyn, raw, durations, at=None) -> dict:
        """``design_force_kN`` of each force-giving mechanism (:func:`flexbarrier.fidelity.design_forces`);
        at the dynamic level the peak of the scene's curve, or of candidate ``at``'s own."""
        tail = "" if at is None else f"@{at}"
        peaks = {m: np.asarray(raw[f"peak_force_kN:{m}{tail}"]) * 1e3 for m in dyn}
        runs = {}
        if dyn:
            cap = self.level.curve.capacity if at is None else self.parametric[1]
            runs = {m: (peaks[m], np.asarray(raw[f"static_force_kN:{m}{tail}"]) * 1e3,
                        raw[f"overtopped_volume_m3:{m}{tail}"], _exceeded(raw[f"max_deflection_m:{m}{tail}"], cap))
                    for m in dyn}
        return {m: np.asarray(r["design_force"]) / 1e3
                for m, r in design_forces(full, self.mechanisms, self.level, peaks, durations=durations,
                                          runs=runs).items()}


def _diagnosed(mmap, full, energies, maximum) -> dict:
    """The outputs of the diagnosed mechanism rule (see :class:`StudyModel`)."""
    p = mmap.probability(full["basal_friction_angle"], full["velocity"], full["depth"], full.get("path_angle", 0.0))
    pile = np.max([energies[m] for m in PILEUP_FORMS if m in energies], axis=0)
    return {"pileup_probability": p, "outside_mechanism_map": np.isnan(p).astype(float),
            "energy_diagnosed_kJ": diagnosed_energy(p, pile, energies["run-up"], maximum)}


def _flow_width(full):
    """The flow width the held discharge implies, Q0 / (U0 h0): a sample whose width runs to
    kilometres has left the channelised flows the report treats (issue 14, item 5). Kept finite
    (at most the largest float; 0 without a flow) so that the engine can count it."""
    uh = np.asarray(full["velocity"], dtype=float) * np.asarray(full["depth"], dtype=float)
    q = np.asarray(full["discharge"], dtype=float)
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        w = np.where(uh > 0, q / uh, np.where(q > 0, np.inf, 0.0))
    return np.minimum(w, np.finfo(float).max)


def _exceeded(deflection, capacity):
    d = np.asarray(deflection, dtype=float)
    return np.where(np.isnan(d), np.nan, (d >= capacity * (1 - 1e-9)).astype(float))
