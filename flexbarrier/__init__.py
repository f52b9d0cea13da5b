"""flexbarrier: landslide debris impact on flexible barriers, after GEO Report No. 309.

Pure, vectorised physics (SI units, angles in degrees): every function takes arrays of
Monte Carlo samples and returns arrays, or floats for scalar input. Above the physics: scenes,
the fidelity ladder, studies and the jobs engineers run (docs/architecture.md).

The study layer and the jobs are imported on first use (PEP 562): they pull in the
uncertainty engine, which a deterministic assessment does not need.
"""

from reliability._lazy import lazy_attributes

from .assess import assess, assessment_record
from .errors import CostNotice, InputError, SceneError
from .physics._common import LIMITS, G, MechanismResult, limit_names
from .physics.barrier import BarrierCurve, residual_height
from .physics.existing import lumped_mass, lumped_mass_energy, wartmann_salzmann
from .physics.hydrograph import Hydrograph
from .physics.mechanisms import DEFAULT_MECHANISMS, MECHANISMS, evaluate, governing
from .physics.pileup import (
    hubl2009_coefficient,
    impact_force_hubl2009,
    impact_force_lo2000,
    net_resistance_factor,
    pileup_energy_rate,
    pileup_hubl2009,
    pileup_lo2000,
)
from .physics.runup import (
    energy_height,
    runup,
    runup_deposit_height,
    runup_energy_rate,
    runup_impact_velocity,
    runup_loss_factor,
)
from .physics.timemarch import SCHEMES, MarchResult, march
from .scene import Scene

#: Names imported on first use, and the module that holds each.
_LAZY = {
    "__version__": "_version",
    "Study": "study", "StudyModel": "study",
    "Level": "fidelity", "evaluate_level": "fidelity",
    "read_toml": "io", "read_hydrograph": "io", "read_catalogue": "io", "load_catalogue": "io",
    "Barrier": "io", "write_text_atomic": "io",
    "simulate": "jobs", "sensitivity": "jobs", "calibrate": "jobs", "calibrate_targets": "jobs",
    "select": "jobs", "select_targets": "jobs", "report": "jobs", "batch": "jobs",
    "confirm_tail": "jobs", "RATING_CAVEAT": "jobs",
    "calculation_sheet": "sheet",
    # the dynamic model (Section 7): loaded when first used, not by `flexbarrier assess` at the closed forms
    "InteractionResult": "physics.interaction", "interaction_batch": "physics.interaction",
    "interaction_fixed_step": "physics.interaction", "interaction_ivp": "physics.interaction",
}

__all__ = [
    "G", "LIMITS", "MechanismResult", "limit_names",
    "assess", "assessment_record",
    "lumped_mass", "lumped_mass_energy", "wartmann_salzmann",
    "DEFAULT_MECHANISMS", "MECHANISMS", "evaluate", "governing",
    "hubl2009_coefficient", "impact_force_hubl2009", "impact_force_lo2000",
    "net_resistance_factor", "pileup_energy_rate", "pileup_hubl2009", "pileup_lo2000",
    "energy_height", "runup", "runup_deposit_height", "runup_energy_rate",
    "runup_impact_velocity", "runup_loss_factor",
    "Hydrograph", "SCHEMES", "MarchResult", "march",
    "BarrierCurve", "residual_height",
    "Scene", "SceneError", "InputError", "CostNotice",
    *_LAZY,
    "__version__",
]


__getattr__, __dir__ = lazy_attributes(__name__, globals(), _LAZY, __all__)
