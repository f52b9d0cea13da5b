"""reliability: a generic uncertainty engine for vectorised models.

It evaluates any model ``f(dict[str, ndarray]) -> dict[str, ndarray]`` under uncertain
inputs and says how accurate every answer is and what it cost. It knows nothing about
barriers (DESIGN.md).
"""

from .distributions import PARAMETERS, Distribution, Joint, SpecError, distribution
from .montecarlo import SAMPLERS, MCResult, ModelError, block_uniforms, monte_carlo
from .rare import FORMResult, ISResult, form, importance_sampling
from .sensitivity import base_samples, sobol_indices

__all__ = [
    "PARAMETERS", "Distribution", "Joint", "SpecError", "distribution",
    "SAMPLERS", "MCResult", "ModelError", "block_uniforms", "monte_carlo",
    "FORMResult", "ISResult", "form", "importance_sampling",
    "base_samples", "sobol_indices",
]
