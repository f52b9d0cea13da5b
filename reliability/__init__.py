"""reliability: a generic uncertainty engine for vectorised models.

It evaluates any model ``f(dict[str, ndarray]) -> dict[str, ndarray]`` under uncertain
inputs and says how accurate every answer is and what it cost. It knows nothing about
barriers (DESIGN.md).
"""

from .distributions import PARAMETERS, Distribution, Joint, SpecError, distribution
from .montecarlo import SAMPLERS, MCResult, ModelError, Stop, block_uniforms, monte_carlo
from .rare import FORMResult, ISResult, SubsetResult, form, importance_sampling, subset_simulation
from .replication import replicate
from .sensitivity import base_samples, sobol_indices
from .surrogate import PCE, fit_pce

__all__ = [
    "PARAMETERS", "Distribution", "Joint", "SpecError", "distribution",
    "SAMPLERS", "MCResult", "ModelError", "Stop", "block_uniforms", "monte_carlo",
    "FORMResult", "ISResult", "SubsetResult", "form", "importance_sampling", "subset_simulation",
    "replicate", "PCE", "fit_pce",
    "base_samples", "sobol_indices",
]
