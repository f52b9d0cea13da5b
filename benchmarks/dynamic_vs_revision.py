"""The dynamic rung's CPU per sample against an earlier revision of the whole package (issue 26:
"not slower per sample than at ea3111e"), where the kernel's layout has changed so that the two
kernels cannot share one driver (kernel_events_compare.py's way).

    python benchmarks/dynamic_vs_revision.py [--against ea3111e] [--samples 4000] [--rounds 3] [--repeats 5]

The earlier revision is checked out with ``git worktree`` into a temporary folder; each round runs
the earlier and the current package one after the other, each in its own process (numba's cache
warm, one thread), on the same A.2 draws of bench_interaction.py, times ``--repeats`` calls and keeps
the fastest (timeit's rule: the host's other load only adds), and prints CPU per sample and the
ratio per round. Writes
benchmarks/results/dynamic_vs_revision.json.
"""

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: run inside each package: time interaction_batch on the study's draws, one thread
SNIPPET = r"""
import json, sys, time
sys.path.insert(0, sys.argv[1] + "/benchmarks")
sys.path.insert(0, sys.argv[1])
import numba
from bench_interaction import KW, draws
from flexbarrier import BarrierCurve, interaction_batch
numba.set_num_threads(1)
curve = BarrierCurve.from_rating("brake", 3000, 6.0)
n = int(sys.argv[2])
out = {}
for form in ("lo2000", "hubl2009"):
    interaction_batch(draws(10), curve, **KW, t_max=600.0, until="peak", form=form)      # compile / load
    x = draws(n, seed=1)
    best = float("inf")
    for _ in range(int(sys.argv[3])):    # the fastest of the repeats: the host's other load only adds
        t0 = time.process_time()
        interaction_batch(x, curve, **KW, t_max=600.0, until="peak", form=form)
        best = min(best, time.process_time() - t0)
    out[form] = best / n * 1e6
print(json.dumps(out))
"""


def cpu(root, samples, repeats=1):
    done = subprocess.run([sys.executable, "-c", SNIPPET, str(root), str(samples), str(repeats)], cwd=root,
                          capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against", default="ea3111e")
    ap.add_argument("--samples", type=int, default=4000)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--repeats", type=int, default=5, help="timed calls per round and package; the fastest counts")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        old = Path(tmp) / "earlier"
        subprocess.run(["git", "worktree", "add", "-q", "--detach", str(old), args.against], cwd=ROOT, check=True)
        try:
            cpu(old, 200), cpu(ROOT, 200)      # numba compiles each package once (its disk cache), untimed
            rounds = [(cpu(old, args.samples, args.repeats), cpu(ROOT, args.samples, args.repeats))
                      for _ in range(args.rounds)]
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(old)], cwd=ROOT, check=True)
    doc = {"against": args.against, "samples": args.samples, "repeats": args.repeats, "threads": 1,
           "static_load": "earth, K = 1, w_b = 3 m"}
    for form in ("lo2000", "hubl2009"):
        e, c = [r[0][form] for r in rounds], [r[1][form] for r in rounds]
        doc[form] = {"earlier_us": e, "current_us": c, "current_over_earlier": [b / a for a, b in zip(e, c)]}
        print(f"{form}: CPU per sample [us] earlier {[round(v) for v in e]}, current {[round(v) for v in c]}, "
              f"current / earlier {[round(b / a, 2) for a, b in zip(e, c)]}", flush=True)
    (Path(__file__).parent / "results" / "dynamic_vs_revision.json").write_text(json.dumps(doc, indent=2) + "\n")


if __name__ == "__main__":
    main()
