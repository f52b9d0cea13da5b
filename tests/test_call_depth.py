"""One call of a study's model walks the layers once, downward (issue 25).

Traced with ``sys.setprofile`` as a maintainer taking the code over would: at ea3111e one
``StudyModel.__call__`` at the dynamic level with 3 candidates made 18 study -> fidelity calls, 7
study -> physics calls, rebuilt the candidates' curves (6 ``BarrierCurve.from_rating``) and ran
``interaction_batch`` 8 times. Now: one descent from ``study.py`` into ``flexbarrier/model/``,
none into ``physics/``, no frame of a higher layer started below a lower one,
``mechanisms.evaluate`` once, no curve built, and one ``interaction_batch`` per pile-up form and
distinct (barrier curve, barrier height) pair.
"""

import sys
from pathlib import Path

import numpy as np
import pytest

import flexbarrier
from flexbarrier.io import Barrier
from flexbarrier.study import Study

PKG = Path(flexbarrier.__file__).resolve().parent
EXAMPLE = PKG / "examples" / "a2_dynamic.toml"


def layer(filename: str):
    """0 physics, 1 model, 2 the study layer's study.py; None for anything else."""
    try:
        rel = Path(filename).resolve().relative_to(PKG)
    except ValueError:
        return None
    if rel.parts[0] == "physics":
        return 0
    if rel.parts[0] == "model":
        return 1
    if rel.parts == ("study.py",):
        return 2
    return None


def trace(model, x):
    """Calls into flexbarrier frames during ``model(x)``: (caller layer, callee layer, callee name)
    for each, and every call that started a higher layer's frame below a lower one's."""
    calls, inversions, stack = [], [], []

    def profile(frame, event, arg):
        if event == "call":
            lay = layer(frame.f_code.co_filename)
            below = min((s for s in stack if s is not None), default=None)
            caller = next((s for s in reversed(stack) if s is not None), None)
            if lay is not None:
                calls.append((caller, lay, frame.f_code.co_qualname))
                if below is not None and lay > below:
                    inversions.append(frame.f_code.co_qualname)
            stack.append(lay)
        elif event == "return" and stack:
            stack.pop()
    sys.setprofile(profile)
    try:
        model(x)
    finally:
        sys.setprofile(None)
    return calls, inversions


# The candidates and, worked by hand, the distinct (curve, height) pairs they ask for. The scene's
# barrier is a 3000 kJ brake curve of 6 m capacity at a 5 m height; each candidate gets a brake
# curve from its own rating (one per distinct rating), at its own height (None: the scene's 5 m).
CASES = {
    0: ([], 1),                                                     # the scene's curve at 5 m
    1: ([Barrier("A", 3000.0, 6.0, force_capacity_kN=800.0)], 2),   # + A's own 3000 kJ curve at 6 m
    3: ([Barrier("A", 3000.0, 6.0, force_capacity_kN=800.0),        # + (A 3000 kJ, 6 m)
         Barrier("B", 5000.0, None),                                # + (5000 kJ, 5 m)
         Barrier("C", 5000.0, 5.0)], 3),                            # the same pair as B: run once
}


@pytest.mark.parametrize("n", sorted(CASES))
def test_one_call_walks_the_layers_once_downward(n):
    candidates, pairs = CASES[n]
    import tomllib
    data = tomllib.loads(EXAMPLE.read_text())
    data["uncertain"] = {"velocity": dict(distribution="lognormal", mean=9.0, std=1.8)}
    model = Study.from_dict(data).model(candidates)
    x = {"velocity": np.array([8.0, 10.0])}
    model(x)   # compile and warm up outside the trace
    calls, inversions = trace(model, x)
    from_study = [(callee, name) for caller, callee, name in calls if caller == 2 and callee != 2]
    assert [c for c, _ in from_study] == [1], from_study          # one descent, into model/
    assert inversions == []
    names = [name for _, _, name in calls]
    assert [(lay, nm) for _, lay, nm in calls].count((0, "evaluate")) == 1   # physics.mechanisms.evaluate
    assert names.count("BarrierCurve.from_rating") == 0
    forms = 2                                                     # both pile-up forms are asked for
    assert names.count("interaction_batch") == forms * pairs
