"""Speed against accuracy for P(Y > y) of a lognormal product, each estimator at each budget.

    python benchmarks/speed_accuracy.py [--quick]

Writes benchmarks/results/speed_accuracy.csv and speed_accuracy.png.
"""

import argparse
import math
from pathlib import Path

from scipy.stats import norm

from reliability import Joint
from reliability.speed_accuracy import plot_speed_accuracy, speed_accuracy

SPEC = {"A": (1.0, 0.3), "B": (2.0, 0.4), "C": (3.0, 0.5)}


def model(x):
    return {"y": x["A"] * x["B"] * x["C"]}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true")
    p.add_argument("--probability", type=float, default=1e-3)
    p.add_argument("--out", type=Path, default=Path(__file__).parent / "results")
    args = p.parse_args(argv)
    joint = Joint({k: {"distribution": "lognormal", "mean": m, "std": s} for k, (m, s) in SPEC.items()})
    s2 = [math.log1p((s / m) ** 2) for m, s in SPEC.values()]
    mu = sum(math.log(m) - v / 2 for (m, _), v in zip(SPEC.values(), s2))
    level = math.exp(mu + math.sqrt(sum(s2)) * norm.isf(args.probability))
    budgets = [2**10, 2**12, 2**14] if args.quick else [2**10, 2**12, 2**14, 2**16, 2**18]
    df = speed_accuracy(model, joint, "y", level, args.probability, budgets, seed=1)
    args.out.mkdir(parents=True, exist_ok=True)
    df.to_csv(args.out / "speed_accuracy.csv", index=False)
    plot_speed_accuracy(df, args.out / "speed_accuracy.png", f"P(ABC > {level:.3g}) = {args.probability:g}")
    print(df.to_string(index=False, float_format=lambda v: f"{v:.3g}"))


if __name__ == "__main__":
    main()
