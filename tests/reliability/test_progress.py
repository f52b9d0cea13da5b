"""The Monte Carlo progress bar counts each chunk once (issue 29: "1/2" then "3chunk")."""

import pytest

from reliability import Joint, monte_carlo

LN = {"a": {"distribution": "lognormal", "mean": 2.0, "std": 0.5}}


class Bar:
    def __init__(self, total, initial):
        self.total, self.n = total, initial

    def update(self, k=1):
        self.n += k

    def close(self):
        pass


@pytest.mark.parametrize("resume", [False, True])
def test_the_bar_ends_at_its_total(monkeypatch, tmp_path, resume):
    import importlib
    mc = importlib.import_module("reliability.montecarlo")
    bars = []
    monkeypatch.setattr(mc, "_bar", lambda progress, total, initial: bars.append(Bar(total, initial)) or bars[-1])
    kw = dict(seed=1, block=1000, store=tmp_path if resume else None)
    monte_carlo(lambda x: {"y": x["a"]}, Joint(LN), 8000, **kw)
    if resume:       # a second run over the same folder: every chunk done already
        monte_carlo(lambda x: {"y": x["a"]}, Joint(LN), 8000, **kw)
    assert bars and all(b.n == b.total for b in bars), [(b.n, b.total) for b in bars]
