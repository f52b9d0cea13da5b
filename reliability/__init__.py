"""reliability: a generic uncertainty engine for vectorised models.

It evaluates any model ``f(dict[str, ndarray]) -> dict[str, ndarray]`` under uncertain
inputs and knows nothing about barriers (DESIGN.md). Built in issue 4; empty until then.
"""

__all__: list[str] = []
