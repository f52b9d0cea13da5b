"""What a surrogate of the dynamic model is made of: one run of the model per design shared by
the PCEs of all its outputs, and PCEs fitted to the logarithm of a positive output."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np


class _Memo:
    """One run of the dynamic model per design, shared by the PCEs of all its outputs."""

    def __init__(self, f):
        self.f, self.cache = f, {}

    def __call__(self, x):
        key = tuple((k, np.asarray(v).tobytes()) for k, v in sorted(x.items()))
        if key not in self.cache:
            self.cache[key] = self.f(x)
        return self.cache[key]


class _Log:
    """The logarithm of a positive output: energies, forces and deflections span decades and
    grow like powers of the velocity, which a polynomial in the log follows far better."""

    def __init__(self, f, name):
        self.f, self.name = f, name

    def __call__(self, x):
        y = np.asarray(self.f(x)[self.name], dtype=float)
        return {self.name: np.log(np.maximum(y, 1e-300))}


@dataclass(frozen=True, eq=False)
class _LogPCE:
    """exp of a PCE of the log; its error statements are of the log (relative errors)."""

    pce: Any

    @property
    def joint(self):
        return self.pce.joint

    @property
    def output(self):
        return self.pce.output

    def __call__(self, x):
        return {self.output: np.exp(self.pce(x)[self.output])}

    def summary(self) -> dict:
        return {**self.pce.summary(), "fitted_to": "log of the output (errors are of the log)"}
