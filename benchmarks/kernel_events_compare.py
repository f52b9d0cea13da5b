"""The dynamic kernel against an earlier version of itself (issue 12): CPU per sample, one thread,
the two kernels alternating in one process on the same A.2 samples, and how far their results
differ. Used for the event location on the continuous extension (session 9).

    python benchmarks/kernel_events_compare.py [--against ec6fbf9] [--samples 4000] [--rounds 4]

The earlier kernel is taken from git (``git show REV:flexbarrier/physics/_kernel.py``) into a
temporary module beside the current one (so that its relative imports resolve and numba caches
it apart), and removed at the end.
"""

import argparse
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against", default="ec6fbf9", help="the git revision of the earlier kernel")
    ap.add_argument("--samples", type=int, default=4000)
    ap.add_argument("--rounds", type=int, default=4)
    args = ap.parse_args(argv)
    old_path = ROOT / "flexbarrier" / "physics" / "_kernel_compared.py"
    old_path.write_text(subprocess.run(["git", "show", f"{args.against}:flexbarrier/physics/_kernel.py"], cwd=ROOT,
                                       capture_output=True, text=True, check=True).stdout)
    try:
        run(args)
    finally:
        old_path.unlink(missing_ok=True)


def run(args):
    import numba
    from bench_interaction import KW, draws

    import flexbarrier.physics.interaction as interaction
    from flexbarrier import BarrierCurve
    from flexbarrier.physics._common import compiled
    numba.set_num_threads(1)
    curve = BarrierCurve.from_rating("brake", 3000, 6.0)
    x = draws(args.samples, seed=1)
    kernels = {"earlier": lambda: compiled("_kernel_compared"), "current": lambda: compiled("_kernel")}
    for k in kernels.values():       # compile (or load numba's cache) before timing
        interaction._kernel = k
        interaction.interaction_batch(draws(10), curve, **KW, t_max=600.0, until="peak")
    for form in ("lo2000", "hubl2009"):
        cpu, res = {n: [] for n in kernels}, {}
        for _ in range(args.rounds):
            for name, k in kernels.items():
                interaction._kernel = k
                t0 = time.process_time()
                r = interaction.interaction_batch(x, curve, **KW, t_max=600.0, until="peak", form=form)
                cpu[name].append((time.process_time() - t0) / args.samples * 1e6)
                res[name] = r
        a, b = res["earlier"], res["current"]
        diff = {f: float(np.max(np.abs(getattr(b, f) - getattr(a, f)) / np.abs(getattr(a, f))))
                for f in ("peak_force", "barrier_energy", "max_deflection")}
        print(f"{form}: CPU per sample [us] earlier {[round(v) for v in cpu['earlier']]}, current "
              f"{[round(v) for v in cpu['current']]}, current / earlier "
              f"{[round(c / e, 2) for c, e in zip(cpu['current'], cpu['earlier'])]}; step evaluations "
              f"{np.mean(a.history['step_evaluations']):.1f} -> {np.mean(b.history['step_evaluations']):.1f}; "
              f"largest relative difference {diff}", flush=True)


if __name__ == "__main__":
    main()
