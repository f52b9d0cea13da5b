"""The plain numpy reference of issue 12 (``../shared/perf/np_study.py``) plus the design force that
`flexbarrier simulate` has computed and printed since issue 16, so that the ratio of the two divides
by the same work.

    python benchmarks/np_study_force.py N [--np-study ../shared/perf/np_study.py]

np_study's own sampling and model (imported from the file, not copied), then, per block, the
design force of the A.2 study at the closed forms (no static load there: K = 0), the larger of the
two pile-up impact forces [kN]:

    Lo (2000), eq. 6.3a:            F = gamma rho Q U
    Hübl et al. (2009), eq. 6.3b:   F = 5 rho g^0.6 w h^1.6 U^0.8 = 5 rho g^0.6 Q h^0.6 U^-0.2  (w = Q / (U h))

and its exceedance counts at simulate's default force levels (100 ... 5,000 kN). Prints np_study's
counts and the force's.
"""

import argparse
import importlib.util
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
FORCE_LEVELS_KN = np.array([100.0, 200.0, 500.0, 1000.0, 2000.0, 5000.0])   # flexbarrier.jobs.FORCE_LEVELS_KN


def load(path):
    spec = importlib.util.spec_from_file_location("np_study", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def run(ns, n, block, seed):
    ce = np.zeros(ns.E_LEVELS.size, np.int64)
    ch = np.zeros(ns.H_LEVELS.size, np.int64)
    cf = np.zeros(FORCE_LEVELS_KN.size, np.int64)
    for j in range(-(-n // block)):
        m = min(block, n - j * block)
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(j,)))
        u, h, phi, gam = ns.sample(rng, m)
        e, hd, *_ = ns.model_plain(u, h, phi, gam)
        f_lo = gam * ns.RHO * ns.Q * u
        f_hubl = 5.0 * ns.RHO * ns.G ** 0.6 * ns.Q * h ** 0.6 * u ** -0.2
        force = np.maximum(f_lo, f_hubl) / 1e3
        for i, lv in enumerate(ns.E_LEVELS):
            ce[i] += np.count_nonzero(e > lv)
        for i, lv in enumerate(ns.H_LEVELS):
            ch[i] += np.count_nonzero(hd > lv)
        for i, lv in enumerate(FORCE_LEVELS_KN):
            cf[i] += np.count_nonzero(force > lv)
    return ce, ch, cf


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("n", type=float)
    p.add_argument("--block", type=int, default=65536)
    p.add_argument("--seed", type=int, default=309)
    p.add_argument("--np-study", type=Path, default=ROOT.parent / "shared" / "perf" / "np_study.py")
    args = p.parse_args(argv)
    ns = load(args.np_study)
    n = int(args.n)
    ce, ch, cf = run(ns, n, args.block, args.seed)
    for name, levels, counts in (("E_B [kJ]", ns.E_LEVELS, ce), ("H_D [m]", ns.H_LEVELS, ch),
                                 ("design force [kN]", FORCE_LEVELS_KN, cf)):
        print(name, " ".join(f"P(>{lv:g}) = {c / n:.6g}" for lv, c in zip(levels, counts)))


if __name__ == "__main__":
    main()
