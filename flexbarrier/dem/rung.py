"""The DEM as a model of sampled inputs: the ``dem`` rung of the fidelity ladder (issue 15)."""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field, replace

import numpy as np

from .document import run
from .setup import dem_spec

#: The smooth outputs of the DEM rung (what the probabilistic jobs fit a PCE to), and the
#: diagnosis (1 pile-up, 0 run-up, NaN none) that is counted over the design, never fitted.
DEM_OUTPUTS = ("dem_peak_force_kN", "dem_final_force_kN")


#: The scene inputs a DEM run reads from a sample: the front's velocity (the release point is
#: where a sliding block reaches it), the bulk density (the particle density is it / the solid
#: fraction) and, with ``[dem] material = "custom"``, the friction angle of the material.
DEM_SAMPLED = ("velocity", "density", "basal_friction_angle")


@dataclass(frozen=True, eq=False)
class DemRung:
    """The DEM as a model of sampled inputs (the ``dem`` rung, issue 15): one engine run per
    sample, every run on the same seed (common random numbers: the response to an input is not
    buried under the packing's noise). ``runs`` keeps each run's wall time, so that a job can
    state what the DEM cost. Made for a design of tens of runs, never for a Monte Carlo."""

    scene: object
    table: dict
    threads: int = 1
    progress: bool = True
    runs: list = field(default_factory=list, metadata={"fingerprint": False})   # a log of what ran

    def __call__(self, x) -> dict:
        sampled = {k: np.asarray(v, dtype=float).reshape(-1) for k, v in x.items() if k in DEM_SAMPLED}
        n = max([len(v) for v in sampled.values()] + [1])
        out = {k: np.full(n, np.nan) for k in (*DEM_OUTPUTS, "dem_pileup")}
        bar = None
        if self.progress:
            from tqdm import tqdm
            bar = tqdm(total=n, unit="DEM run", file=sys.stderr, leave=False)
        try:
            for i in range(n):
                row = {k: float(v[i]) for k, v in sampled.items()}
                table = dict(self.table)
                if "basal_friction_angle" in row:
                    table["friction_angle"] = row.pop("basal_friction_angle")
                t0 = time.perf_counter()
                doc = run(replace(self.scene, **row) if row else self.scene, table, threads=self.threads)
                self.runs.append({"inputs": {k: float(v[i]) for k, v in sampled.items()}, "status": doc["status"],
                                  "diagnosed_mechanism": doc["diagnosed_mechanism"],
                                  "wall_time_s": time.perf_counter() - t0})
                out["dem_peak_force_kN"][i] = doc["peak_force_kN"]
                out["dem_final_force_kN"][i] = doc["final_force_kN"]
                mech = doc["diagnosed_mechanism"]
                out["dem_pileup"][i] = np.nan if mech is None else float(mech == "pile-up")
                if bar is not None:
                    bar.update()
        finally:
            if bar is not None:
                bar.close()
        return out

    def cost(self) -> dict:
        """What the DEM runs made so far cost, and what they diagnosed."""
        wall = [r["wall_time_s"] for r in self.runs]
        mech = [r["diagnosed_mechanism"] for r in self.runs]
        return {"runs": len(wall), "wall_time_s": float(sum(wall)), "basis": "engine start-up included",
                "wall_time_per_run_s": float(np.mean(wall)) if wall else None,
                "threads": self.threads, "particles": int(dem_spec(self.scene, self.table)["particles"]),
                "diagnosed": {"pile-up": mech.count("pile-up"), "run-up": mech.count("run-up"),
                              "none": mech.count(None)},
                "unfinished": sum(r["status"] != "finished" for r in self.runs)}
