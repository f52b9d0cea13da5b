"""The study layer: a scene made probabilistic, and the jobs engineers run on it.

This is the one module that knows both ``flexbarrier`` (the physics, the scene) and
``reliability`` (the engine). A study file is a scene file plus ``[uncertain.NAME]`` tables
(a distribution in physical space for any scene input), an optional ``[correlation]`` table
and ``[analysis]`` settings. The rules of docs/inputs.md hold: whichever of width and discharge the
scene gives is held (both given are refused when velocity or depth is uncertain), tied
defaults follow a sampled friction angle, the governing energy is the largest over the
mechanisms asked for, nominal values are the scene's or the distribution's mean, and
overtopping is judged on the energy height U0^2/2g unless the study asks for the deposit
height of eq. 6.18.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from reliability import Joint, SpecError

from . import model
from .analysis import AnalysisSettings
from .io import Barrier, load_catalogue, load_mechanism_map, read_catalogue, read_csv_rows, read_toml
from .model import Level
from .model.surrogates import _Log, _LogPCE, _Memo
from .scene import Scene, SceneError
from .uncertain import UNCERTAIN_INPUTS, _check_uncertain, _marginal, _pairs, _spec_error

__all__ = ["Study", "StudyModel", "UNCERTAIN_INPUTS"]
# Barrier, load_catalogue, read_catalogue and read_csv_rows moved to flexbarrier.io; the names
# stay importable from here for the scripts that took them from this module.
_MOVED = (Barrier, load_catalogue, read_catalogue, read_csv_rows)


@dataclass(frozen=True, eq=False)
class StudyModel:
    """The vectorised model of a study: sampled inputs in, barrier outputs out (picklable).

    A thin face over the model pipeline (:mod:`flexbarrier.model`, issue 25): its
    :class:`~flexbarrier.model.Plan` is built once, on construction (the candidates' curves
    with it), and each call is one :func:`flexbarrier.model.run` -- Evaluate once, Judge, name.
    The outputs and their units are those of :data:`flexbarrier.model.OUTPUTS`:
    ``energy_kJ`` (governing E_B, the report's at every level), ``energy_height_m``,
    ``runup_height_m``, ``energy_kJ:<mechanism>``, ``design_force_kN`` (and per mechanism), at
    the dynamic level the Section 7 model's ``barrier_work_kJ``, ``peak_force_kN``,
    ``max_deflection_m``, ``capacity_exceeded`` (and ``energy_from_nothing`` on direct runs),
    with a held discharge ``flow_width_m``, with ``[model] mechanism_rule = "diagnosed"``
    ``pileup_probability``, ``outside_mechanism_map`` and ``energy_diagnosed_kJ``; and per
    candidate its failure indicator ``fail:<i>:<name>``, margin ``margin:<i>:<name>`` (> 0
    where it fails) and, with a ``force_capacity_kN``, ``force_exceeded:<i>:<name>``.

    **A candidate is judged as itself**: its own height in every quantity (the run-up's E_B, the
    static load, the dynamic runs), its own curve where the scene's is parametric (same kind and
    capacity, built from its rating: its pile-up then fails by capacity), its rating and force
    capacity. With a table curve the scene's curve is the only one, and candidates are judged by
    E_B against their rating (a barrier work is never compared with a rating).

    ``surrogates`` maps the smooth dynamic outputs (:meth:`dynamic_outputs`) to fitted PCEs that
    stand in for the dynamic model (maxima, limits and capacity indicators are applied to their
    predictions afterwards).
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
    #: the tied defaults that follow a sampled input (:func:`flexbarrier.model.plan.untie`)
    ties: tuple = ()
    #: each candidate's ``overtopped_volume_m3:<key>`` beside its verdict (``risk``, issue 27)
    overtopped: bool = False

    def __post_init__(self):
        object.__setattr__(self, "plan", model.plan(self.fixed, self.mechanisms, self.level, self.candidates,
                                                    overtopping=self.overtopping, mechanism_map=self.mechanism_map,
                                                    dem=self.dem, ties=self.ties))

    def inputs(self, x: Mapping[str, np.ndarray]) -> dict:
        """The full inputs of a batch: the fixed ones, the sampled ``x``, the ties resolved."""
        return model.full_inputs(self.plan, x)

    @property
    def parametric(self) -> tuple | None:
        """(kind, maximum deflection) of the scene's barrier curve at the dynamic level when it
        is parametric (each candidate then gets a curve of its own); None otherwise."""
        return self.plan.parametric

    def candidate_key(self, index: int) -> str:
        """The key of candidate ``index`` in output names (:func:`flexbarrier.model.candidate_key`)."""
        return model.candidate_key(index, self.candidates[index].name)

    def failure_output(self, index: int) -> str:
        """The output that indicates failure of candidate ``index`` (any of its modes)."""
        return model.name("fail", self.candidate_key(index))

    def force_output(self, index: int) -> str:
        """The output that indicates a design force above candidate ``index``'s ``force_capacity_kN``
        (present where the catalogue gives one and the scene gives a force; part of its failure)."""
        return model.name("force_exceeded", self.candidate_key(index))

    def margin_output(self, index: int) -> str:
        """The continuous limit state of candidate ``index``: max(E/E_rating, H/H_B, deflection /
        capacity, F/F_capacity) - 1, > 0 where it fails (what ``select --method subset`` samples)."""
        return model.name("margin", self.candidate_key(index))

    def dynamic_outputs(self) -> list[str]:
        """Names of the smooth outputs of the dynamic model (what a surrogate is fitted to); at
        the DEM rung, the DEM's forces."""
        if self.dem is not None:
            from .dem import DEM_OUTPUTS
            return list(DEM_OUTPUTS)
        return model.raw_names(self.plan)

    def raw(self, x) -> dict:
        """The smooth dynamic outputs at sampled inputs (for fitting surrogates)."""
        if self.dem is not None:
            return self.dem(x)
        return model.DirectDynamic(energy_check=False)(self.plan, self.inputs(x))

    def __call__(self, x):
        return model.run(self.plan, x, model.SurrogateDynamic(self.surrogates) if self.surrogates else None,
                         overtopped=self.overtopped)


#: The hidden uniform input of a study with ``mechanism_rule = "diagnosed"``: which mechanism the
#: sampled event has (``energy_mixture_kJ``; a Sobol input of its own).
MECHANISM_DRAW = "mechanism_draw"


@dataclass(frozen=True, eq=False)
class Study:
    """A scene with uncertain inputs, validated on construction."""

    scene: Scene
    uncertain: dict
    joint: Joint
    analysis: dict = field(default_factory=dict)     # the table as given (echoed in outputs)
    name: str = ""
    settings: AnalysisSettings = field(default_factory=AnalysisSettings)   # the table, validated
    risk: dict = field(default_factory=dict)     # [risk] as given (validated; read by `flexbarrier risk` only)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], base=None, *, fixed_ok: bool = False) -> "Study":
        """``base``: the folder a hydrograph file name is relative to (see Scene.from_dict);
        ``fixed_ok``: accept a study with no uncertain input (``risk``: a 0/1 fragility)."""
        data = dict(data)
        risk = data.pop("risk", {}) or {}
        if risk:      # accepted by every study reader, refused when wrong (issue 27); read only where given
            from .risk_inputs import RiskSettings
            RiskSettings.from_dict(risk)
        unc = data.pop("uncertain", {}) or {}
        corr = data.pop("correlation", {}) or {}
        analysis = data.pop("analysis", {}) or {}
        if not isinstance(unc, Mapping):
            raise SceneError("uncertain", "must be tables [uncertain.NAME]")
        if not isinstance(corr, Mapping):
            raise SceneError("correlation", "must be a table of tables, e.g. [correlation.velocity] depth = 0.5")
        settings = AnalysisSettings.from_dict(analysis)
        scene = Scene.from_dict(data, base=base)
        marginals = {name: _marginal(name, spec) for name, spec in unc.items()}
        _check_uncertain(scene, unc)
        try:
            joint = Joint(marginals, _pairs(corr, marginals), kind=corr.get("kind", "linear"))
        except SpecError as exc:
            raise _spec_error(exc) from None
        if joint.dimension == 0 and not fixed_ok:   # "simulated" as 10^5 identical samples (issue 29); risk: 0/1
            raise SceneError("uncertain", "a study needs at least one uncertain input ([uncertain.NAME] with a "
                             "distribution that is not fixed): a scene without any is `flexbarrier assess`")
        if scene.mechanism_rule == "diagnosed" and joint.dimension:
            # each sampled event's own mechanism, pile-up where its uniform falls below p (issue 26): drawn
            # last, so the other inputs' samples are those of the study without it
            from reliability.distributions import distribution
            draw = distribution({"distribution": "uniform", "lower": 0.0, "upper": 1.0}, MECHANISM_DRAW)
            joint = Joint({**marginals, MECHANISM_DRAW: draw}, _pairs(corr, marginals), kind=corr.get("kind", "linear"))
        if settings.overtopping_height == "deposit" and "run-up" not in scene.mechanisms:
            raise SceneError("analysis.overtopping_height", "'deposit' needs the run-up mechanism")
        return cls(scene, dict(unc), joint, dict(analysis), str(data.get("name", "")), settings, dict(risk))

    @classmethod
    def from_toml(cls, path, *, fixed_ok: bool = False) -> "Study":
        study = cls.from_dict(read_toml(path), base=Path(path).parent, fixed_ok=fixed_ok)
        object.__setattr__(study, "source", str(Path(path)))   # the file (``report`` runs its [risk] from it)
        return study

    # ----------------------------------------------------------------- views
    def nominal(self) -> dict:
        """Nominal inputs (design factors): the scene's value where given, else the mean."""
        x = self.scene.inputs()
        for n, d in self.joint.marginals.items():
            given = getattr(self.scene, n, None)
            x[n] = given if given is not None and n not in self.scene.defaults else d.mean
        return x

    def model(self, candidates=()) -> StudyModel:
        fixed = {k: v for k, v in self.scene.inputs().items() if k not in self.joint.uncertain}
        # a tied default must follow the sampled input, not stay at the scene's copy of it
        fixed, ties = model.untie(fixed, self.scene.defaults, self.joint.uncertain)
        mmap = load_mechanism_map() if self.scene.mechanism_rule == "diagnosed" else None
        rung = None
        if self.scene.fidelity == "dem":
            from .dem import DemRung
            rung = DemRung(self.scene, dict(self.scene.dem_table or {}))
        return StudyModel(fixed, self.scene.mechanisms, self.settings.overtopping_height,
                          tuple(candidates), Level.of(self.scene), mechanism_map=mmap, dem=rung, ties=ties)

    def job_model(self, candidates=(), *, seed: int) -> StudyModel:
        """The model a job runs: :meth:`model`, or its PCE stand-in where the study asks for one."""
        if self.settings.surrogate == "pce":
            return self.surrogate_model(candidates, seed=seed)
        if self.scene.fidelity == "dem":
            raise SceneError("analysis.surrogate", "is required at model.fidelity = 'dem': a DEM run takes a minute "
                             "or more, so the probabilistic jobs use a PCE of its forces fitted on a few runs",
                             None, hint="set [analysis] surrogate = 'pce' (surrogate_samples DEM runs, default 16)")
        return self.model(candidates)

    def surrogate_model(self, candidates=(), *, seed: int, samples=None, validation=None) -> StudyModel:
        """:meth:`model` with PCEs fitted to its smooth dynamic outputs (Section 7 level only).

        One design of ``samples`` dynamic runs (a scrambled Sobol design; default
        ``[analysis] surrogate_samples`` or 256) serves every output, and ``validation``
        independent runs (default 256) give each PCE's hold-out Q^2; the corrected
        leave-one-out error picks the degree. ``[analysis] surrogate_fit = "lars"`` fits a sparse
        PCE instead (hybrid LARS, scikit-learn). Their summaries are in ``model.surrogates``.
        """
        from reliability import fit_pce
        base = self.model(candidates)
        if base.level.name == "dem":
            return self._dem_surrogate(base, seed, samples, validation)
        if base.level.name != "dynamic":
            raise SceneError("analysis.surrogate", "a surrogate pays only at the dynamic level: the closed forms "
                             "and the time-marching solver are cheaper than a PCE (docs/performance.md)",
                             base.level.name)
        if self.joint.dimension == 0:
            raise SceneError("analysis.surrogate", "needs at least one uncertain input")
        samples = int(samples or self.settings.surrogate_samples)
        validation = int(self.settings.surrogate_validation if validation is None else validation)
        memo = _Memo(base.raw)
        sparse = self.settings.surrogate_fit == "lars"     # [analysis] surrogate_fit (issue 13)
        pces = {name: _LogPCE(fit_pce(_Log(memo, name), name, self.joint, seed=seed, samples=samples,
                                      validation=validation, sparse=sparse))
                for name in base.dynamic_outputs()}
        return dataclasses.replace(base, surrogates=pces)

    def _dem_surrogate(self, base, seed, samples, validation) -> StudyModel:
        """PCEs of the DEM's forces over the study's uncertain inputs, fitted on ``samples`` DEM
        runs (default 16) and checked on ``validation`` more (default 0: each costs a run)."""
        from reliability import fit_pce
        if self.joint.dimension == 0:
            raise SceneError("analysis.surrogate", "needs at least one uncertain input")
        given = self.analysis
        samples = int(samples or (self.settings.surrogate_samples if "surrogate_samples" in given else 16))
        validation = int(validation if validation is not None else
                         (self.settings.surrogate_validation if "surrogate_validation" in given else 0))
        # the PCE spans only the inputs a DEM run reads (velocity, density, a custom material's
        # friction): the others leave its forces unchanged, and a design over them would spend
        # the few runs there are on directions without a response
        from .dem import DEM_SAMPLED
        read = [n for n in self.joint.uncertain if n in DEM_SAMPLED]
        if not read:
            raise SceneError("uncertain", "at model.fidelity = 'dem' a probabilistic job needs one of "
                             + ", ".join(DEM_SAMPLED) + " uncertain: the DEM reads no other input")
        sub = Joint({n: self.joint.marginals[n] for n in read},
                    {k: v for k, v in self.joint.correlation.items() if set(k) <= set(read)}, kind=self.joint.kind)
        memo = _Memo(base.raw)
        try:
            pces = {name: _LogPCE(fit_pce(_Log(memo, name), name, sub, seed=seed, samples=samples,
                                          validation=validation, max_order=3))
                    for name in base.dynamic_outputs()}
        except ValueError as exc:
            if "not finite" not in str(exc):
                raise SceneError("analysis.surrogate_samples", str(exc), samples) from None
            # a run that measured no force (nothing reached the barrier)
            raise SceneError("model", f"a DEM run of the PCE design gave no barrier force ({exc}); the DEM "
                             "rung cannot be fitted here", hint="check [dem] (approach, duration) with "
                             "`flexbarrier dem` at the study's extreme inputs") from None
        return dataclasses.replace(base, surrogates=pces)

    @property
    def seed(self):
        return self.settings.seed

    def nominal_energy_kJ(self) -> float:
        m = self.model()
        nominal = {k: np.asarray([v], dtype=float) for k, v in self.nominal().items()
                   if k in self.joint.uncertain}
        return float(m(nominal)["energy_kJ"][0])

    def velocity_factor(self, design_energy_kJ: float) -> float:
        """k such that E_B(k U_nominal, others nominal) = design energy (see :meth:`velocity_factors`)."""
        return float(self.velocity_factors([design_energy_kJ])[0])

    def velocity_factors(self, design_energies_kJ, *, rtol: float = 1e-7, points: int = 65,
                         output: str = "energy_kJ") -> np.ndarray:
        """The partial factor k on velocity alone for each design energy: the smallest k with
        E_B(k U_nominal, others nominal) = E_design (NaN where no k up to 1024 reaches it).
        ``output`` names another output of the model to do the same for (a design force, a deflection).

        Vectorised over k and over the design energies: one model call evaluates a grid of k
        for every target at once (a geometric grid from 1/16 to 1024 to bracket the first
        crossing, then ``points`` evenly spaced points inside each bracket per round until it
        is narrower than ``rtol`` k), and a secant step in the final bracket. At the dynamic
        level one call costs about as much as one sample (its fixed cost per time step
        dominates), so this takes a handful of calls where a scalar root finder took dozens.
        """
        m = self.model()
        nominal = self.nominal()
        base = {k: float(v) for k, v in nominal.items() if k in self.joint.uncertain}
        u0 = nominal["velocity"]
        design = np.atleast_1d(np.asarray(design_energies_kJ, dtype=float))

        def energy(ks):   # ks: (targets, points) -> E_B at each k
            flat = ks.ravel()
            x = {k: np.full(flat.size, v) for k, v in base.items()}
            x["velocity"] = flat * u0
            return np.asarray(m(x)[output], dtype=float).reshape(ks.shape)

        grid = np.concatenate([[0.0], 2.0 ** np.linspace(-4.0, 10.0, 57)])
        e = energy(grid[None, :])[0]
        reached = np.isfinite(e)[None, :] & (e[None, :] >= design[:, None])
        out = np.full(design.size, np.nan)
        ok = reached.any(axis=1) & ~reached[:, 0]          # reached, and not already at k = 0
        if not ok.any():
            return out
        i = np.argmax(reached[ok], axis=1)
        lo, hi = grid[i - 1], grid[i]
        e_lo, e_hi = e[i - 1], e[i]
        d = design[ok]
        while np.any(hi - lo > rtol * hi):
            ks = lo[:, None] + (hi - lo)[:, None] * np.linspace(0.0, 1.0, points)[None, :]
            ek = energy(ks)
            above = np.isfinite(ek) & (ek >= d[:, None])
            above[:, -1] = True
            j = np.maximum(np.argmax(above, axis=1), 1)
            rows = np.arange(d.size)
            lo, hi = ks[rows, j - 1], ks[rows, j]
            e_lo, e_hi = ek[rows, j - 1], ek[rows, j]
        with np.errstate(divide="ignore", invalid="ignore"):
            secant = lo + (d - e_lo) * (hi - lo) / (e_hi - e_lo)
        out[ok] = np.where(np.isfinite(secant) & (secant >= lo) & (secant <= hi), secant, hi)
        return out

    def echo(self) -> dict:
        return {"scene": self.scene.echo(), "uncertain": self.joint.describe(),
                "correlation": {f"{a}~{b}": r for (a, b), r in self.joint.correlation.items()},
                "nominal": self.nominal(), "analysis": self.analysis}

