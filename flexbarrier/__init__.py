"""flexbarrier: landslide debris impact on flexible barriers, after GEO Report No. 309.

Pure, vectorised physics (SI units, angles in degrees): every function takes arrays of
Monte Carlo samples and returns arrays, or floats for scalar input.
"""

from ._common import G, LIMITS, MechanismResult, limit_names
from .assess import assess, assessment_record
from .existing import lumped_mass, lumped_mass_energy, wartmann_salzmann
from .mechanisms import DEFAULT_MECHANISMS, MECHANISMS, evaluate, governing
from .pileup import (
    hubl2009_coefficient,
    impact_force_hubl2009,
    impact_force_lo2000,
    net_resistance_factor,
    pileup_energy_rate,
    pileup_hubl2009,
    pileup_lo2000,
)
from .runup import (
    energy_height,
    runup,
    runup_deposit_height,
    runup_energy_rate,
    runup_impact_velocity,
    runup_loss_factor,
)
from .scene import Scene, SceneError

__version__ = "0.1.0"

__all__ = [
    "G", "LIMITS", "MechanismResult", "limit_names",
    "assess", "assessment_record",
    "lumped_mass", "lumped_mass_energy", "wartmann_salzmann",
    "DEFAULT_MECHANISMS", "MECHANISMS", "evaluate", "governing",
    "hubl2009_coefficient", "impact_force_hubl2009", "impact_force_lo2000",
    "net_resistance_factor", "pileup_energy_rate", "pileup_hubl2009", "pileup_lo2000",
    "energy_height", "runup", "runup_deposit_height", "runup_energy_rate",
    "runup_impact_velocity", "runup_loss_factor",
    "Scene", "SceneError",
    "__version__",
]
