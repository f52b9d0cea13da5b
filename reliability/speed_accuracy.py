"""How a user chooses an estimator: error against a reference, and cost, for each one.

For one question -- the probability that an output exceeds a level -- every estimator is
run at each budget of model calls; the table gives its estimate, its own stated standard
error, the actual error against the reference, the calls and the seconds it cost, and the
figure plots error against calls on log-log axes.
"""

from __future__ import annotations

import time

import numpy as np
import pandas as pd

from .montecarlo import monte_carlo
from .rare import form, importance_sampling, subset_simulation

__all__ = ["speed_accuracy", "plot_speed_accuracy"]


def speed_accuracy(model, joint, output: str, level: float, reference: float, budgets, *, seed: int,
                   estimators=("mc", "lhs", "sobol", "importance", "subset")) -> pd.DataFrame:
    """Run each estimator of P(output > level) at each budget; compare with ``reference``."""
    g = lambda x: level - np.asarray(model(x)[output], dtype=float)  # noqa: E731
    rows = []
    f = None
    for budget in budgets:
        for name in estimators:
            t0 = time.perf_counter()
            if name in ("mc", "lhs", "sobol"):
                r = monte_carlo(model, joint, budget, seed=seed, sampler=name, levels={output: [level]},
                                block=min(2**14, budget), progress=False)
                ex = r.exceedance(output).iloc[0]
                # no exceedance: the stated error is the exact one-sided bound, not 0
                est, se, calls = ex.probability, (ex.se if ex.exceedances else ex.upper_bound), r.samples
            elif name == "importance":
                if f is None:
                    f = form(g, joint)
                res = importance_sampling(g, joint, max(budget - f.n_calls, 100), seed=seed, form_result=f)
                est, se, calls = res.probability, res.se, res.n_calls + f.n_calls
            elif name == "subset":
                n = max(100, budget // 7 // 10 * 10)
                try:
                    res = subset_simulation(g, joint, n, seed=seed)
                except ValueError:
                    continue
                est, se, calls = res.probability, res.cov * res.probability, res.n_calls
            else:
                raise ValueError(f"unknown estimator {name!r}")
            rows.append({"estimator": name, "budget": budget, "n_calls": int(calls), "estimate": est,
                         "stated_se": se, "relative_error": abs(est - reference) / reference,
                         "stated_relative_se": se / reference, "seconds": time.perf_counter() - t0,
                         "seed": seed})
    return pd.DataFrame(rows)


def plot_speed_accuracy(df: pd.DataFrame, path, title: str = "") -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4.5), constrained_layout=True)
    for name, g in df.groupby("estimator"):
        err = np.maximum(g.relative_error.to_numpy(), 1e-6)
        line, = ax.loglog(g.n_calls, err, "o-", label=f"{name}: actual error")
        ax.loglog(g.n_calls, np.maximum(g.stated_relative_se, 1e-6), ":", color=line.get_color(),
                  label=f"{name}: stated s.e.")
    ax.set_xlabel("model evaluations")
    ax.set_ylabel("relative error of P")
    ax.set_title((title or "speed against accuracy") + "\n(one seed: the actual error scatters about the stated one)",
                 fontsize=9)
    ax.legend(fontsize=7, ncol=2)
    fig.savefig(path, dpi=120)
    plt.close(fig)
