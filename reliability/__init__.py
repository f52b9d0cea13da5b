"""reliability: a generic uncertainty engine for vectorised models.

It evaluates any model ``f(dict[str, ndarray]) -> dict[str, ndarray]`` under uncertain
inputs and says how accurate every answer is and what it cost. It knows nothing about
barriers (docs/architecture.md).

Every part but the errors is imported on first use (PEP 562): the sampler pulls in pandas and
scipy.special, the rare-event, sensitivity and surrogate parts scipy.stats, SALib and chaospy --
start-up that `flexbarrier --help` or a deterministic assessment does not need (issue 12).
"""


from ._lazy import lazy_attributes
from .errors import InputError, SpecError

_LAZY = {
    "PARAMETERS": "distributions", "Distribution": "distributions", "Joint": "distributions",
    "distribution": "distributions",
    "SAMPLERS": "montecarlo", "MCResult": "montecarlo", "ModelError": "montecarlo", "Stop": "montecarlo",
    "block_uniforms": "montecarlo", "monte_carlo": "montecarlo",
    "FORMResult": "rare", "ISResult": "rare", "SubsetResult": "rare", "form": "rare",
    "importance_sampling": "rare", "subset_simulation": "rare", "subset_tail": "rare", "SubsetCurve": "rare",
    "design_points": "rare",
    "replicate": "replication",
    "PCE": "surrogate", "fit_pce": "surrogate",
    "base_samples": "sensitivity", "sobol_indices": "sensitivity", "sobol": "sensitivity",
    "SobolResult": "sensitivity",
    "Result": "results", "ProbabilityEstimate": "results",
}

__all__ = [
    "InputError", "PARAMETERS", "Distribution", "Joint", "SpecError", "distribution",
    "SAMPLERS", "MCResult", "ModelError", "Stop", "block_uniforms", "monte_carlo",
    "FORMResult", "ISResult", "SubsetResult", "form", "importance_sampling", "subset_simulation",
    "subset_tail", "SubsetCurve", "design_points", "replicate", "PCE", "fit_pce",
    "base_samples", "sobol_indices", "sobol", "SobolResult", "Result", "ProbabilityEstimate",
]


__getattr__, __dir__ = lazy_attributes(__name__, globals(), _LAZY, __all__)
