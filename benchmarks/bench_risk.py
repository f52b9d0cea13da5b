"""The cost of a risk run (issue 27) against one `select`: model runs, wall and CPU time per candidate.

    python benchmarks/bench_risk.py     # about a minute; writes benchmarks/results/risk.json

On studies/risk_hk_example (closed forms, 5 candidates, 16 volumes, an exposure of two elements) and
on the dynamic knife-edge study of the tests (3 candidates, 6 volumes): `risk` at N samples a volume
against `select` at N samples (the single design event) and at 16 N (the same number of model runs).
Best of three in one process, after a warm-up; ratios are measured in the same run (docs/performance.md).
"""

import json
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from flexbarrier import Study, read_toml, risk, select  # noqa: E402

HK = ROOT / "studies" / "risk_hk_example"


def best(fn, repeat=3):
    out = []
    for _ in range(repeat):
        w, c = time.perf_counter(), time.process_time()
        doc = fn()
        out.append((time.perf_counter() - w, time.process_time() - c, doc))
    return min(out, key=lambda t: t[0])


def case(name, study_file, hazard, catalogue, exposure, n, volumes):
    data = read_toml(study_file)
    data.pop("risk", None)
    study = Study.from_dict(data, base=study_file.parent)
    kw = dict(catalogue=catalogue, seed=1, progress=False)
    risk(study_file, hazard=hazard, exposure=exposure, samples=min(n, 256), **kw)      # warm-up (compiles)
    wr, cr, doc = best(lambda: risk(study_file, hazard=hazard, exposure=exposure, samples=n, **kw))
    ws, cs, sel = best(lambda: select(study, target=1e-2, samples=n, **kw))
    wm, cm, _ = best(lambda: select(study, target=1e-2, samples=n * volumes, **kw))
    k = len(doc["candidates"])
    row = {"samples_per_volume": n, "volumes": volumes, "candidates": k, "risk_runs": doc["runs"],
           "risk_wall_s": wr, "risk_cpu_s": cr, "risk_cpu_per_candidate_s": cr / k,
           "select_runs": n, "select_wall_s": ws, "select_cpu_s": cs,
           "select_same_runs_wall_s": wm, "select_same_runs_cpu_s": cm,
           "risk_over_select": wr / ws, "risk_over_select_same_runs": wr / wm}
    print(f"{name}: risk {doc['runs']:,} runs {wr:.2f} s ({cr / k:.2f} s CPU a candidate); select {n:,} runs "
          f"{ws:.2f} s; select {n * volumes:,} runs {wm:.2f} s; risk / select at equal runs {wr / wm:.2f}")
    return row


def main():
    rows = {"closed forms (risk_hk_example)": case("closed forms", HK / "study.toml", HK / "hazard.csv",
                                                   HK / "catalogue.csv", HK / "exposure.toml", 20_000, 16)}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        text = (ROOT / "tests" / "data" / "knife_edge_dynamic.toml").read_text().replace("duration = 60.0", "")
        (tmp / "s.toml").write_text(text + '[risk]\nvolumes = 6\n[risk.hazard]\nmodel = "power-law"\n'
                                    "rate_at_min = 0.1\nv_min = 30.0\nv_max = 600.0\nb = 1.0\n")
        (tmp / "cat.csv").write_text("name,energy_rating_kJ,height_m\nA,1000,4\nB,3000,5\nC,8000,6\n")
        rows["dynamic (knife edge)"] = case("dynamic", tmp / "s.toml", None, tmp / "cat.csv", None, 1024, 6)
    out = ROOT / "benchmarks" / "results" / "risk.json"
    out.write_text(json.dumps(rows, indent=2) + "\n")
    print(f"written: {out}")


if __name__ == "__main__":
    main()
