"""End to end: `flexbarrier simulate` and `flexbarrier sensitivity` on the A.2 study, as a user runs them.

    python benchmarks/bench_study.py    # simulate 10^3, 10^6 and 10^7; sensitivity at its defaults (1 and 2 workers)

Each command runs in a fresh process (file in, JSON and figures out); the wall time includes
the interpreter start and the imports. Writes benchmarks/results/study.json.
"""

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

STUDY = Path(__file__).resolve().parents[1] / "studies" / "a2_probabilistic" / "a2_study.toml"


def timed(args):
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "flexbarrier", *args, "--json", "--out", out],
                              capture_output=True, text=True, check=True)
        return time.perf_counter() - t0, json.loads(proc.stdout)


def main():
    rows = {}
    # the fixed cost: interpreter, imports, study file, tables, the figure, JSON -- and no sampling to speak of
    secs, doc = timed(["simulate", str(STUDY), "--samples", "1000"])
    rows["simulate 1e+03, 1 worker(s)"] = {"seconds": secs, "samples": doc["samples"]}
    print(f"simulate 1e+03 samples (the fixed cost): {secs:.2f} s")
    for n in (10**6, 10**7):
        for workers in (1, 2):
            extra = ["--workers", "2"] if workers == 2 else []
            secs, doc = timed(["simulate", str(STUDY), "--samples", str(n), *extra])
            rows[f"simulate {n:.0e}, {workers} worker(s)"] = {"seconds": secs, "samples": doc["samples"]}
            print(f"simulate {n:.0e} samples, {workers} worker(s): {secs:.2f} s")
    for workers in (1, 2):
        secs, doc = timed(["sensitivity", str(STUDY), "--workers", str(workers)])
        half = {r["input"]: max(r["S1_conf"], r["ST_conf"]) for r in doc["indices"]}
        rows[f"sensitivity default, {workers} worker(s)"] = {"seconds": secs, "n_calls": doc["n_calls"],
                                                              "max_half_width": half}
        print(f"sensitivity at its defaults, {workers} worker(s): {secs:.2f} s, {doc['n_calls']:,} runs, "
              f"largest half-widths {half}")
    out = Path(__file__).parent / "results" / "study.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(rows, indent=2))
    print(f"written: {out}")


if __name__ == "__main__":
    main()
