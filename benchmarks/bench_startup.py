"""The fixed cost of the CLI (issue 12): CPU of whole processes, alternating, against what numpy's
import costs on the same machine in the same run.

    python benchmarks/bench_startup.py [--runs 7]      # writes benchmarks/results/startup.json

Each command runs ``--runs`` times after one warm-up, the commands taken in turn (so the host's load
falls on all of them alike), with the bytecode caches an installed package has; CPU is user +
system of the child (``resource.getrusage``). "old entry" is the CLI
started as before this change (``flexbarrier.cli:run``, numpy imported with OpenBLAS's default
thread pool) -- the ratio to the current entry point is the entry point's own effect.
"""

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable
A2 = "flexbarrier/examples/a2.toml"

COMMANDS = {
    "python -c pass": ([PY, "-c", "pass"], {}),
    "import numpy": ([PY, "-c", "import numpy"], {}),
    "import numpy, one BLAS thread": ([PY, "-c", "import numpy"], {"OPENBLAS_NUM_THREADS": "1"}),
    "flexbarrier --help": ([PY, "-m", "flexbarrier", "--help"], {}),
    "flexbarrier assess a2.toml": ([PY, "-m", "flexbarrier", "assess", A2], {}),
    "old entry: --help": ([PY, "-c", "import sys; sys.argv[1:] = ['--help']; from flexbarrier.cli import run; run()"],
                          {}),
    "old entry: assess a2.toml": ([PY, "-c", f"import sys; sys.argv[1:] = ['assess', '{A2}']; "
                                   "from flexbarrier.cli import run; run()"], {}),
}


def cpu_of(cmd, extra_env) -> float:
    # as an installed package runs: with its bytecode caches (pip compiles them at install; a shell
    # with PYTHONDONTWRITEBYTECODE would compile every module of the tool at every start, ~0.1 s)
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "PYTHONDONTWRITEBYTECODE")}
    env.update(extra_env)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run(cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=7)
    args = p.parse_args(argv)
    times = {name: [] for name in COMMANDS}
    for cmd, env in COMMANDS.values():    # warm-up: writes the bytecode caches
        cpu_of(cmd, env)
    for _ in range(args.runs):
        for name, (cmd, env) in COMMANDS.items():
            times[name].append(cpu_of(cmd, env))
    out = {name: {"median_cpu_s": statistics.median(t), "min_cpu_s": min(t), "max_cpu_s": max(t)}
           for name, t in times.items()}
    for new, old in (("flexbarrier --help", "old entry: --help"), ("flexbarrier assess a2.toml",
                                                                   "old entry: assess a2.toml")):
        out[f"ratio {new} / {old}"] = out[new]["median_cpu_s"] / out[old]["median_cpu_s"]
    out["runs"] = args.runs
    path = ROOT / "benchmarks" / "results" / "startup.json"
    path.write_text(json.dumps(out, indent=2) + "\n")
    for name, r in out.items():
        print(f"{name:55s} {r:.3g}" if not isinstance(r, dict) else
              f"{name:40s} {r['median_cpu_s']:.3f} s ({r['min_cpu_s']:.3f}-{r['max_cpu_s']:.3f})")


if __name__ == "__main__":
    main()
