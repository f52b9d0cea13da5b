"""Why a barrier fails (issue 29): per candidate the probability of each failure mode and of their
union, from the same samples as its P(fail)."""

from pathlib import Path

import pytest

from flexbarrier.jobs import select
from flexbarrier.study import Study

ROOT = Path(__file__).resolve().parents[2]
STUDY = ROOT / "studies" / "a2_probabilistic" / "a2_study.toml"


def test_by_mode_holds_each_mode_and_their_union(tmp_path):
    cat = tmp_path / "cat.csv"
    cat.write_text("name,energy_rating_kJ,height_m,force_capacity_kN\n"
                   "low,5000,3.0,\ntall,5000,8.0,800\nstrong,20000,8.0,5000\nrated,3000,,\n")
    doc = select(Study.from_toml(STUDY), target=1e-2, catalogue=cat, samples=40_000, seed=3)
    rows = {r["name"]: r for r in doc["candidates"]}
    for r in rows.values():
        bm = r["by_mode"]
        assert bm["union"]["probability"] == r["probability"]          # the union is P(fail), one run
        modes = [v["probability"] for m, v in bm.items() if m != "union" and v is not None]
        # the union is at least the likeliest mode and at most their sum (Boole)
        assert max(modes) <= bm["union"]["probability"] <= sum(modes) + 1e-12
        assert (bm["overtopping"] is None) == (r["height_m"] is None)
        assert (bm["force"] is None) == (r["force_capacity_kN"] is None)
        for v in bm.values():
            if v is not None:
                assert v["ci_low"] <= v["probability"] <= v["ci_high"]
    # a 3 m barrier under a 4.13 m nominal energy height fails mostly by overtopping
    low = rows["low"]["by_mode"]
    assert low["overtopping"]["probability"] > low["energy"]["probability"]
    line = next(t for t in doc.text("A2").splitlines() if t.startswith("low "))
    assert "overtopping" in line
    # the energy mode of a candidate without a height of its own is P(E_B > its rating) itself
    assert rows["rated"]["by_mode"]["energy"]["probability"] == pytest.approx(rows["rated"]["energy_exceedance"])
