"""reliability: a generic uncertainty engine for vectorised models.

It evaluates any model ``f(dict[str, ndarray]) -> dict[str, ndarray]`` under uncertain
inputs and says how accurate every answer is and what it cost. It knows nothing about
barriers (docs/architecture.md).

The rare-event, sensitivity, surrogate and replication parts are imported on first use
(PEP 562): they pull in scipy.stats, SALib and chaospy, about a second of start-up that a
plain Monte Carlo job does not need.
"""


from ._lazy import lazy_attributes
from .distributions import PARAMETERS, Distribution, Joint, distribution
from .errors import InputError, SpecError
from .montecarlo import SAMPLERS, MCResult, ModelError, Stop, block_uniforms, monte_carlo

_LAZY = {
    "FORMResult": "rare", "ISResult": "rare", "SubsetResult": "rare", "form": "rare",
    "importance_sampling": "rare", "subset_simulation": "rare",
    "replicate": "replication",
    "PCE": "surrogate", "fit_pce": "surrogate",
    "base_samples": "sensitivity", "sobol_indices": "sensitivity",
}

__all__ = [
    "InputError", "PARAMETERS", "Distribution", "Joint", "SpecError", "distribution",
    "SAMPLERS", "MCResult", "ModelError", "Stop", "block_uniforms", "monte_carlo",
    "FORMResult", "ISResult", "SubsetResult", "form", "importance_sampling", "subset_simulation",
    "replicate", "PCE", "fit_pce",
    "base_samples", "sobol_indices",
]


__getattr__, __dir__ = lazy_attributes(__name__, globals(), _LAZY, __all__)
