"""The progress bar at the dynamic level (issue 29: "the progress bar moves during the run; its wall
time in benchmarks/, not in a test"): when each tick of `simulate`'s bar arrives, against the run's
wall time, on a dynamic study (tests/data/knife_edge_dynamic.toml, two workers).

    python benchmarks/bench_progress.py [--samples 20000] [--workers 2]

Writes benchmarks/results/progress.json: the time of the first tick, the largest and median gap
between ticks, the ticks and the wall time. The bar is tqdm's; its ``update`` is wrapped to note the
time, so nothing of the run changes.
"""

import argparse
import io
import json
import statistics
import time
from contextlib import redirect_stderr
from pathlib import Path

import tqdm.std

from flexbarrier import Study
from flexbarrier.jobs import simulate

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=20_000)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    study = Study.from_toml(ROOT / "tests" / "data" / "knife_edge_dynamic.toml")
    simulate(study, samples=1024, workers=1, progress=False)       # numba's cache loaded, untimed
    ticks = []
    real = tqdm.std.tqdm.update

    def update(self, n=1):
        ticks.append((time.perf_counter(), self.n + n))
        return real(self, n)
    tqdm.std.tqdm.update = update
    try:
        t0 = time.perf_counter()
        with redirect_stderr(io.StringIO()):
            simulate(study, samples=args.samples, workers=args.workers, progress=True, yes=True)
        wall = time.perf_counter() - t0
    finally:
        tqdm.std.tqdm.update = real
    times = [t - t0 for t, _ in ticks]
    gaps = [b - a for a, b in zip([0.0] + times, times)]
    doc = {"study": "tests/data/knife_edge_dynamic.toml", "samples": args.samples, "workers": args.workers,
           "wall_s": wall, "ticks": len(ticks), "first_tick_s": times[0] if times else None,
           "largest_gap_s": max(gaps) if gaps else None, "median_gap_s": statistics.median(gaps) if gaps else None,
           "tick_times_s": [round(t, 3) for t in times]}
    print(f"{args.samples:,} dynamic samples on {args.workers} worker(s): {wall:.1f} s, {len(ticks)} ticks, "
          f"first at {doc['first_tick_s']:.2f} s, gaps median {doc['median_gap_s']:.2f} s, "
          f"largest {doc['largest_gap_s']:.2f} s")
    (Path(__file__).parent / "results" / "progress.json").write_text(json.dumps(doc, indent=1) + "\n")


if __name__ == "__main__":
    main()
