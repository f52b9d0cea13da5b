"""Memory of `flexbarrier simulate` on each executor as the samples grow (issue 12): the peak
resident memory of every process of the run (the job, its worker processes or Dask's scheduler,
nanny and workers), sampled every 0.1 s with psutil.

    python benchmarks/bench_memory.py                       # 10^6, 10^7, 10^8 samples; local, processes, dask
    python benchmarks/bench_memory.py --samples 1e6 1e7     # a quicker pass

Target: under 300 MiB per process at 10^8 samples with --workers 2 (processes and Dask), and flat
as the samples grow (the chunks in flight are a bounded window, each folded in as it arrives).
Writes benchmarks/results/memory.json.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import psutil

ROOT = Path(__file__).resolve().parents[1]
STUDY = ROOT / "studies" / "a2_probabilistic" / "a2_study.toml"
MIB = 2**20


def peak_rss(cmd) -> dict:
    """Run ``cmd``; the peak RSS of the job's own process and of the largest of its descendants [MiB]."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    top = psutil.Process(proc.pid)
    own, child, n_children = 0, 0, 0
    while proc.poll() is None:
        try:
            own = max(own, top.memory_info().rss)
            kids = top.children(recursive=True)
            n_children = max(n_children, len(kids))
            for k in kids:
                try:
                    child = max(child, k.memory_info().rss)
                except psutil.Error:
                    pass
        except psutil.Error:
            pass
        time.sleep(0.1)
    err = proc.stderr.read().decode()
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(map(str, cmd))} failed: {err[-400:]}")
    return {"job_MiB": own / MIB, "largest_other_process_MiB": child / MIB, "processes_besides_the_job": n_children,
            "wall_s": time.perf_counter() - t0}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--samples", type=float, nargs="+", default=[1e6, 1e7, 1e8])
    p.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "memory.json")
    args = p.parse_args(argv)
    runs = {"local, 1 worker": [], "processes, --workers 2": ["--workers", "2"],
            "dask, --workers 2": ["--workers", "2", "--executor", "dask"]}
    results = []
    for label, extra in runs.items():
        for n in args.samples:
            cmd = [sys.executable, "-m", "flexbarrier", "simulate", str(STUDY), "--samples", f"{n:g}", *extra]
            r = peak_rss(cmd)
            results.append({"executor": label, "samples": int(n), **r})
            print(f"{label:24s} {n:8.0e}  job {r['job_MiB']:6.1f} MiB  largest other process "
                  f"{r['largest_other_process_MiB']:6.1f} MiB ({r['processes_besides_the_job']} besides the job)  "
                  f"{r['wall_s']:6.1f} s", flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"study": str(STUDY.relative_to(ROOT)), "results": results}, indent=2))
    print(f"written: {args.out}")


if __name__ == "__main__":
    main()
