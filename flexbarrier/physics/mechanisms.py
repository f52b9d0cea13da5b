"""The mechanism registry: one id per method of the report, and one vectorised entry
point that evaluates only the mechanisms asked for.

``evaluate`` takes the canonical inputs of docs/inputs.md as a mapping of names to scalars
or arrays (one element per Monte Carlo sample) and returns, per mechanism id, a
:class:`~flexbarrier.MechanismResult`. It is what every sample of a probabilistic
study runs through, so it computes nothing that was not asked for.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Mapping

import numpy as np

from ._common import MechanismResult, floats, prepare_flow, scalar_or_array, tan_deg
from .existing import lumped_mass, wartmann_salzmann
from .pileup import _net_resistance, _pileup_hubl2009, _pileup_lo2000
from .runup import _loss
from .runup import _runup as _runup_kernel

__all__ = ["Mechanism", "MECHANISMS", "DEFAULT_MECHANISMS", "evaluate", "governing",
           "flow_discharge", "required_inputs", "MARCH_MECHANISMS", "SCHEMES",
           "PILEUP_FORMS", "FORCE_MECHANISMS"]


@dataclass(frozen=True)
class Mechanism:
    """A method of the report: its id, title, equations, the inputs it reads, and what the model
    layer asks of it (issue 25: one place, not lists and ``startswith("pile-up")`` at each site).

    ``pileup``: a pile-up form (eq. 6.1-6.13), which the Section 7 model follows dynamically
    (its ``form``); ``marchable``: stepped in time by Appendix B's march; ``gives_force``: the
    mechanism has a design force (the pile-up forms an impact force and the static load, the
    run-up the static load); ``reads_height``: its E_B depends on the barrier height (6.19/6.23).
    """

    id: str
    title: str
    equations: str
    inputs: tuple[str, ...]
    function: Callable[[Mapping[str, np.ndarray], "_Shared"], MechanismResult]
    pileup: bool = False
    marchable: bool = False
    gives_force: bool = False
    form: str | None = None

    @property
    def reads_height(self) -> bool:
        return "barrier_height" in self.inputs


class _Shared:
    """Intermediates that several mechanisms of one :func:`evaluate` call share.

    Computed on first use and kept only for that call (no state outlives it): with an
    uncertain friction angle, tan(phi) is computed once for both pile-up forms and the
    run-up ramp instead of three times.
    """

    def __init__(self, x):
        self.x = x
        self._tan = {}
        self.velocity = np.asarray(x["velocity"], dtype=float)
        self.depth = np.asarray(x["depth"], dtype=float) if "depth" in x else None
        self._flow = None

    @property
    def flow(self):
        if self._flow is None:
            self._flow = prepare_flow(*floats(self.x["volume"], self.x["density"]), self.velocity,
                                      np.asarray(self.x["discharge"], dtype=float))
        return self._flow

    def tan(self, name):
        value = self.x[name]
        key = id(value)  # tied inputs (ramp friction = basal friction) are the same object
        if key not in self._tan:
            self._tan[key] = (value, tan_deg(value))  # keep value alive: its id stays unique
        return self._tan[key][1]

    @property
    def resistance(self):  # mu cos(theta) - sin(theta), eq. 6.2, theta = path_angle
        if not hasattr(self, "_resistance"):
            theta = np.deg2rad(self.x.get("path_angle", 0.0))
            self._resistance = _net_resistance(self.tan("basal_friction_angle"), theta)
        return self._resistance


def _lumped(x, shared):
    return lumped_mass(x["volume"], x["density"], x["velocity"])


def _ws(x, shared):
    return wartmann_salzmann(x["volume"], x["density"], x["velocity"], x["discharge"],
                             x.get("wartmann_duration", 4.0))


def _lo(x, shared):
    return _pileup_lo2000(shared.flow, shared.velocity, shared.resistance,
                          np.asarray(x.get("pressure_coefficient", 1.0), float))


def _hubl(x, shared):
    return _pileup_hubl2009(shared.flow, shared.velocity, shared.depth, shared.resistance)


def _runup(x, shared):
    alpha = np.deg2rad(x.get("path_angle", 0.0))
    if np.ndim(x["deposit_angle"]) and not np.ndim(alpha):
        # Sampled deposit angle, fixed path angle. sin and cos of theta from its tangent
        # (theta in [0, 90) deg, so cos = 1/sqrt(1 + tan^2) > 0): one sqrt instead of two trig
        # evaluations, and the tangent itself is shared with the friction angle when the
        # deposit angle follows it (the same array). The ramp theta + alpha by angle addition.
        t_t = shared.tan("deposit_angle")
        c_t = 1.0 / np.sqrt(1.0 + t_t * t_t)
        s_t = t_t * c_t
        if alpha == 0:
            s_c, c_c, tan_c = s_t, c_t, t_t
        else:
            s_a, c_a = np.sin(alpha), np.cos(alpha)
            s_c, c_c = s_t * c_a + c_t * s_a, c_t * c_a - s_t * s_a
            tan_c = s_c / c_c
    else:
        theta = np.deg2rad(x["deposit_angle"])
        s_t, c_t = np.sin(theta), np.cos(theta)
        ramp = theta + alpha
        s_c, c_c, tan_c = np.sin(ramp), np.cos(ramp), np.tan(ramp)
    loss = _loss(shared.tan("ramp_friction_angle"), s_t, c_t)  # eq. 6.14
    return _runup_kernel(shared.flow, shared.velocity, shared.depth, loss, s_c, c_c, tan_c,
                         np.asarray(x.get("barrier_height", np.inf), dtype=float))


_FLOW = ("volume", "density", "velocity")
MECHANISMS: dict[str, Mechanism] = {
    m.id: m
    for m in (
        Mechanism("lumped-mass", "Conventional lumped mass", "2.1", _FLOW, _lumped),
        Mechanism("wartmann-salzmann", "Wartmann & Salzmann (2002)", "2.2, 6.12",
                  _FLOW + ("discharge", "wartmann_duration"), _ws),
        Mechanism("pile-up-lo2000", "Pile-up, impact force of Lo (2000)", "6.4a, 6.11a-6.13a",
                  _FLOW + ("discharge", "basal_friction_angle", "path_angle",
                           "pressure_coefficient"), _lo, pileup=True, marchable=True, gives_force=True,
                  form="lo2000"),
        Mechanism("pile-up-hubl2009", "Pile-up, impact force of Hübl et al. (2009)",
                  "6.3b, 6.11b-6.13b",
                  _FLOW + ("depth", "discharge", "basal_friction_angle", "path_angle"), _hubl,
                  pileup=True, marchable=True, gives_force=True, form="hubl2009"),
        Mechanism("run-up", "Run-up", "6.16-6.24",
                  _FLOW + ("depth", "discharge", "deposit_angle", "path_angle",
                           "ramp_friction_angle", "barrier_height"), _runup, marchable=True, gives_force=True),
    )
}

#: The deposition mechanisms (Section 6): both pile-up forms and run-up. Lumped mass and
#: Wartmann & Salzmann are the report's "existing methods", evaluated only when asked for.
DEFAULT_MECHANISMS: tuple[str, ...] = ("pile-up-lo2000", "pile-up-hubl2009", "run-up")
#: The mechanisms :func:`~flexbarrier.physics.timemarch.march` steps in time (Appendix B), and its
#: integration schemes: registries here, beside MECHANISMS, so that the scene layer and the CLI
#: read them without loading the time-marching module (issue 12: start-up).
MARCH_MECHANISMS: tuple[str, ...] = tuple(m.id for m in MECHANISMS.values() if m.marchable)
#: The pile-up forms (the Section 7 model's two impact laws) and the mechanisms with a design force.
PILEUP_FORMS: tuple[str, ...] = tuple(m.id for m in MECHANISMS.values() if m.pileup)
FORCE_MECHANISMS: tuple[str, ...] = tuple(m.id for m in MECHANISMS.values() if m.gives_force)
SCHEMES: tuple[str, ...] = ("product", "trapezoid", "report")


def required_inputs(mechanisms) -> set[str]:
    """The canonical input names that the given mechanisms read."""
    return set().union(*(MECHANISMS[m].inputs for m in mechanisms))


def flow_discharge(inputs: Mapping[str, np.ndarray]) -> np.ndarray:
    """Q0 of the inputs: the given discharge, or U0 h0 w where the width is held."""
    if "discharge" in inputs:
        return np.asarray(inputs["discharge"], dtype=float)
    return np.asarray(inputs["velocity"]) * np.asarray(inputs["depth"]) * np.asarray(inputs["width"])


def evaluate(inputs: Mapping[str, np.ndarray],
             mechanisms=DEFAULT_MECHANISMS) -> dict[str, MechanismResult]:
    """Evaluate the requested mechanisms on (arrays of) canonical inputs.

    Parameters
    ----------
    inputs : mapping of str to array_like
        Canonical inputs (docs/inputs.md). Give ``discharge`` to hold it fixed, or
        ``width`` to hold the width and derive Q0 = U0 h0 w per sample. A missing
        ``ramp_friction_angle`` or ``deposit_angle`` follows ``basal_friction_angle``
        element-wise (the tied defaults of docs/inputs.md and Appendix A.2).
    mechanisms : sequence of str
        Mechanism ids of :data:`MECHANISMS`.

    Returns
    -------
    dict of str to MechanismResult
        In the order asked for.
    """
    unknown = [m for m in mechanisms if m not in MECHANISMS]
    if unknown:
        raise ValueError(f"mechanisms: unknown id {unknown[0]!r}; known: {', '.join(MECHANISMS)}")
    x = dict(inputs)
    if "discharge" not in x:
        x["discharge"] = flow_discharge(x)
    for tied in ("ramp_friction_angle", "deposit_angle"):
        if tied not in x and "basal_friction_angle" in x:
            x[tied] = x["basal_friction_angle"]
    shared = _Shared(x)
    return {m: MECHANISMS[m].function(x, shared) for m in mechanisms}


def governing(results: Mapping[str, MechanismResult]):
    """Largest energy over the mechanisms, and which one (index into ``results``).

    Returns
    -------
    energy : float or ndarray
        Governing E_B [J].
    index : int or ndarray of int
        Position in ``results`` of the governing mechanism (the first on a tie).
    """
    energies = [np.asarray(r.energy) for r in results.values()]
    energy, index = energies[0], np.zeros(energies[0].shape, dtype=np.intp)
    for k, e in enumerate(energies[1:], start=1):
        index = np.where(e > energy, k, index)
        energy = np.maximum(energy, e)
    return scalar_or_array(energy), scalar_or_array(index)
