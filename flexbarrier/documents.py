"""The JSON of every command, in one place (issue 11): one frozen document class per command.

Each job builds its document and returns its ``to_dict()``; the CLI prints that (``--json``) and
writes it. The fields below are the top-level keys of the JSON, in the order they are written;
a field left at :data:`ABSENT` is not written (a key that only some runs have -- ``stopped``,
``undefined``, ``warning``...), while ``None`` is written as ``null`` (a value that is not
known, e.g. no barrier selected). Nested records are described where they are made (the
``flexbarrier.jobs`` helpers named in each field's comment).

The documents are members of the result family (:class:`reliability.results.Result`): each has a
``status`` ("complete"; "stopped" where a time budget or a stopping target ended the run) and a
``message``, read from its own fields -- the JSON carries them already (``stopped``,
``warning``, ``message``), so ``to_dict()`` does not repeat them.

A key added to a job's JSON without being declared here fails that job (the constructor
refuses unknown keys): the schema cannot drift from this file. Contract: keys are added, never
renamed or dropped without a deprecation (CONTRIBUTING.md, CHANGELOG.md).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from reliability.results import Result, jsonable

__all__ = ["ABSENT", "Document", "AssessDocument", "MarchDocument", "SimulateDocument", "SensitivityDocument",
           "CalibrateDocument", "SelectDocument", "DemDocument", "DOCUMENTS"]


class _Absent:
    """The value of a key a document leaves out (distinct from None, which is written as null)."""

    __slots__ = ()

    def __repr__(self):
        return "ABSENT"

    def __bool__(self):
        return False


ABSENT = _Absent()


class Document(Result):
    """Base of the command documents: ``to_dict()`` is the command's JSON, key for key."""

    __slots__ = ()
    SUCCESS = ("complete", "stopped")

    @classmethod
    def keys(cls) -> list[str]:
        """Every top-level key the command's JSON may have, in order."""
        return [f.name for f in fields(cls)]

    def to_dict(self) -> dict:
        return {f.name: jsonable(v) for f in fields(self) if (v := getattr(self, f.name)) is not ABSENT}


class _Stated:
    """``status`` and ``message`` of a document read off its ``stopped`` and ``warning`` fields."""

    __slots__ = ()

    @property
    def status(self) -> str:
        return "stopped" if getattr(self, "stopped", ABSENT) else "complete"

    @property
    def message(self) -> str:
        stopped = getattr(self, "stopped", ABSENT)
        return (stopped or {}).get("message", "") or getattr(self, "warning", None) or ""


@dataclass(frozen=True, kw_only=True)
class AssessDocument(Document):
    """``flexbarrier assess --json``: the deterministic assessment of one scene."""

    SUCCESS = ("complete",)

    mechanisms: list           # one record per mechanism (flexbarrier.assessment._record): energy_kJ, duration_s, ...
    governing: dict | None     # the mechanism record with the largest E_B (null where one is NaN)
    governing_force: dict | None  # the mechanism record with the largest design force (null: none known)
    energy_height_m: float     # U0^2 / 2g [m]
    held: list                 # the flow quantities the scene holds (the others are derived)
    fidelity: dict             # the level run and why (Level.describe)
    scene: dict                # the scene's inputs as read
    mechanism_rule: dict = ABSENT   # [model] mechanism_rule = "diagnosed" (flexbarrier.assessment.diagnosed)
    dem: dict = ABSENT              # fidelity = "dem": one DEM run's record (flexbarrier.assessment.DEM_FIELDS)
    unfinished: list = ABSENT       # mechanisms whose dynamic run did not finish within model.duration
    message: str = ABSENT           # why there is no governing mechanism

    @property
    def status(self) -> str:
        return "unfinished" if self.unfinished else "complete"


@dataclass(frozen=True, kw_only=True)
class MarchDocument(Document):
    """``flexbarrier march --json``: the time-marching solution of Appendix B, row by row."""

    SUCCESS = ("complete",)

    mechanism: str
    scheme: str
    dt_s: float
    t_max_s: float
    rows: list                 # one record per time step (the columns of the report's Tables B1/B2)
    design_energy_kJ: float
    duration_s: float
    runup_height_m: float | None
    status: str                # "complete" or "t_max reached"
    message: str
    warnings: list
    inflow: str                # "constant" or "hydrograph"


@dataclass(frozen=True, kw_only=True)
class SimulateDocument(_Stated, Document):
    """``flexbarrier simulate --json``: exceedance curves of E_B, the heights and the design force."""

    study: str
    method: str                # "sampling" or "subset"
    samples: int               # model runs
    samples_per_level: int = ABSENT   # method "subset"
    seed: int
    sampler: str
    held: list
    fidelity: dict             # flexbarrier.jobs.records._fidelity (+ surrogate_tail_check)
    outputs: dict              # per output: flexbarrier.jobs.records._output_record / rare_routes._subset_record
    mechanisms: dict           # per mechanism: the record of its E_B
    nominal_energy_kJ: float
    caveat: str
    inputs: dict               # the study's uncertain inputs, echoed
    seeds: str = ABSENT        # method "subset": which seed each output ran on
    undefined: dict = ABSENT   # samples with a NaN output (flexbarrier.jobs.undefined_note)
    stopped: dict = ABSENT     # the run ended early (flexbarrier.jobs.engine.stopped_record)
    domain: dict = ABSENT      # samples outside the model's domain (flexbarrier.jobs.simulate._domain)
    mechanism_rule: dict = ABSENT   # [model] mechanism_rule = "diagnosed"
    force_capacity: list = ABSENT   # P(design force > each catalogue force capacity)
    provenance: dict


@dataclass(frozen=True, kw_only=True)
class SensitivityDocument(_Stated, Document):
    """``flexbarrier sensitivity --json``: Sobol indices of one output."""

    study: str
    output: str
    seed: int
    fidelity: dict
    indices: list              # one record per input: input, S1, S1_conf, ST, ST_conf
    variance: float = ABSENT   # 0.0 where the output does not vary (then nothing else was run)
    ci_method: str = ABSENT
    n_calls: int = ABSENT
    base_N: int = ABSENT
    summary: str
    stopped: dict = ABSENT
    provenance: dict


@dataclass(frozen=True, kw_only=True)
class CalibrateDocument(_Stated, Document):
    """``flexbarrier calibrate --json``: the design factor at one target probability."""

    study: str
    target: float              # P(Y > design value)
    beta: float | None         # the reliability index asked for (null: a probability was given)
    method: str                # "sampling", "subset" or "is"
    samples: int               # model runs
    samples_per_level: int = ABSENT
    seed: int
    nominal_energy_kJ: float = ABSENT     # output energy_kJ only
    design_energy_kJ: float = ABSENT
    design_energy_ci_kJ: list = ABSENT
    output: str
    unit: str
    nominal_value: float
    design_value: float
    design_value_ci: list
    design_factor: float       # design value / nominal value
    ci: list                   # the design factor's interval
    ci_method: str
    probability_cov: float = ABSENT       # methods subset and is
    interpolation_error_kJ: float | None
    inverse_form_level: float = ABSENT    # method is
    is_probability_there: float = ABSENT  # method is
    trusted: bool | None = ABSENT         # method is
    velocity_factor: float     # the partial factor on velocity that gives the design value
    nominal: dict
    fidelity: dict
    ci_note: str = ABSENT
    warning: str = ABSENT
    undefined: dict = ABSENT
    stopped: dict = ABSENT
    provenance: dict


@dataclass(frozen=True, kw_only=True)
class SelectDocument(Document):
    """``flexbarrier select --json``: the smallest catalogue barrier that meets one target."""

    SUCCESS = ("complete", "stopped", "none qualifies")   # "none qualifies" is an answer found

    study: str
    target: float
    beta: float | None
    samples: int
    seed: int
    method: str
    selected: dict | None      # null: no barrier qualifies (``message`` says which came closest)
    candidates: list           # one record per candidate (flexbarrier.jobs.select._row)
    judged_on: str | dict
    failure_event: str
    rating: str
    skipped: list
    undefined: dict = ABSENT
    overtopping_height: str
    fidelity: dict
    caveat: str
    message: str = ABSENT
    curve_basis: dict = ABSENT      # the dynamic level: which barrier curve each candidate was judged with
    stopped: dict = ABSENT
    mechanism_rule: dict = ABSENT   # [model] mechanism_rule = "diagnosed"
    provenance: dict

    @property
    def status(self) -> str:
        if self.selected is None:
            return "none qualifies"
        return "stopped" if self.stopped else "complete"


@dataclass(frozen=True, kw_only=True)
class DemDocument(Document):
    """``flexbarrier dem --json`` (and ``dem.json``): one DEM run of the Section 4 set-up."""

    SUCCESS = ("finished",)

    status: str                # the engine's: "finished", "wall-time budget spent", "t_end reached before rest"
    seed: int
    material: str
    friction_angle_deg: float
    damping_ratio: float
    particles: int
    diagnosed_mechanism: str | None   # "pile-up" / "run-up" (flexbarrier.dem.diagnose); null: no deposit
    criterion: str
    deposit_surface_angle_deg: float | None
    peak_force_kN: float | None
    final_force_kN: float | None
    force_filter: str
    max_deflection_m: float | None    # a barrier curve only
    final_deflection_m: float | None
    barrier_work_kJ: float | None
    released_volume_m3: float         # bulk volumes (volume_basis)
    retained_volume_m3: float
    overtopped_volume_m3: float
    in_flight_volume_m3: float
    lost_volume_m3: float
    volume_basis: str
    retained_mass_kg: float
    front_velocity_m_s: float | None
    front_depth_m: float | None
    front_window: str
    setup: dict
    barrier: str
    provenance: dict
    profiles: dict
    force_history: dict
    predictions: dict | None = ABSENT   # the closed forms' and the dynamic model's forces for the measured front

    @property
    def message(self) -> str:
        mech = self.diagnosed_mechanism or "no deposit to judge"
        return f"{self.status}: {mech}, {self.particles} particles, seed {self.seed}"


#: The document class of each command that prints JSON.
DOCUMENTS = {"assess": AssessDocument, "march": MarchDocument, "simulate": SimulateDocument,
             "sensitivity": SensitivityDocument, "calibrate": CalibrateDocument, "select": SelectDocument,
             "dem": DemDocument}
