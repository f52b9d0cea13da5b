"""One batch of a study's model, before and after the model pipeline (issue 25).

    python benchmarks/bench_model.py                          # this tree
    python benchmarks/bench_model.py --root /tmp/old          # another checkout (e.g. a worktree at ea3111e)
    python benchmarks/bench_model.py --compare /tmp/old       # both, alternating in fresh processes

Times ``StudyModel.__call__`` (CPU, one thread) on the A.2 flow at the closed forms (2^16
samples, velocity, friction, depth and gamma uncertain) and at the dynamic level (the 3000 kJ
brake curve, 512 samples), each with 0 and 3 catalogue candidates (with heights of 4, 5 and 6 m
and force capacities; and the same 3 without heights, i.e. at the scene's 5 m: the same physics
before and after, since the old code judged every candidate at the scene's height), best of 5
calls after a warm-up. ``--compare`` runs the two trees alternately,
three rounds each, and writes the ratios to benchmarks/results/model.json.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]


def measure():
    import tomllib

    import numpy as np

    from flexbarrier.io import Barrier
    from flexbarrier.study import Study

    cands = [Barrier("RX-100", 1000.0, 4.0, force_capacity_kN=800.0), Barrier("RX-300", 3000.0, 5.0),
             Barrier("RX-500", 5000.0, 6.0, force_capacity_kN=1500.0)]
    out = {}
    for level, path, n in (("closed-form", "a2.toml", 2**16), ("dynamic", "a2_dynamic.toml", 512)):
        data = tomllib.loads((HERE / "flexbarrier" / "examples" / path).read_text())
        data.setdefault("barrier", {}).update(width=3.0, height=5.0)
        data["uncertain"] = {"velocity": dict(distribution="lognormal", mean=9.0, std=1.8),
                             "basal_friction_angle": dict(distribution="uniform", lower=8.0, upper=30.0),
                             "depth": dict(distribution="lognormal", mean=0.5, std=0.1),
                             "pressure_coefficient": dict(distribution="uniform", lower=0.5, upper=3.0)}
        study = Study.from_dict(data)
        x = study.joint.draw(np.random.default_rng(1), n)
        same = [Barrier(c.name, c.energy_rating_kJ, None, force_capacity_kN=c.force_capacity_kN) for c in cands]
        for k, chosen in (("0 candidates", []), ("3 candidates", cands), ("3 candidates at the scene's height", same)):
            model = study.model(chosen)
            model(x)
            times = []
            for _ in range(5):
                t0 = time.process_time()
                model(x)
                times.append(time.process_time() - t0)
            out[f"{level}, {k}"] = {"samples": n, "cpu_s": min(times), "us_per_sample": min(times) / n * 1e6}
    import flexbarrier
    out["_tree"] = str(Path(flexbarrier.__file__).resolve().parents[1])   # which checkout was measured
    return out


def _run(root):
    env = dict(os.environ, PYTHONPATH=str(root), NUMBA_NUM_THREADS="1", OMP_NUM_THREADS="1",
               OPENBLAS_NUM_THREADS="1")
    proc = subprocess.run([sys.executable, __file__, "--root", str(root), "--json"], capture_output=True, text=True,
                          check=True, env=env, cwd=root)
    return json.loads(proc.stdout)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--root", default=None)
    ap.add_argument("--compare", default=None)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    if a.root:
        sys.path.insert(0, a.root)
    if a.compare:
        rounds = {"before": [], "after": []}
        for _ in range(3):
            rounds["before"].append(_run(Path(a.compare).resolve()))
            rounds["after"].append(_run(HERE))
        trees = {r.pop("_tree") for side in rounds.values() for r in side}
        assert len(trees) == 2, f"both sides measured the same tree: {trees}"
        rows = {}
        for key in rounds["after"][0]:
            b = [r[key]["us_per_sample"] for r in rounds["before"]]
            f = [r[key]["us_per_sample"] for r in rounds["after"]]
            rows[key] = {"before_us": statistics.median(b), "after_us": statistics.median(f),
                         "after_over_before": statistics.median(f) / statistics.median(b)}
            print(f"{key:48s} before {rows[key]['before_us']:9.3f} us  after {rows[key]['after_us']:9.3f} us  "
                  f"ratio {rows[key]['after_over_before']:.2f}")
        (HERE / "benchmarks" / "results" / "model.json").write_text(json.dumps(rows, indent=2) + "\n")
        return
    out = measure()
    if not a.json:
        out.pop("_tree")
    print(json.dumps(out) if a.json else "\n".join(f"{k}: {v['us_per_sample']:.3f} us/sample" for k, v in out.items()))


if __name__ == "__main__":
    main()
