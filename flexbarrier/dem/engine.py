"""The DEM engine: Debian's Yade found under its own Python (:func:`engine`), run headless on a
spec by ``yade_engine.py`` through JSON files, and the progress bar of a run."""

from __future__ import annotations

import glob
import json
import os
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from ..errors import EngineMissing


@dataclass(frozen=True)
class Engine:
    python: str
    pythonpath: str
    version: str = "Yade"


def engine() -> Engine:
    """Debian's Yade as a library under its own Python (no prompt or XML-RPC server is opened:
    those are the ``yade`` launcher's), or :class:`EngineMissing`."""
    launcher = shutil.which("yade")
    hint = "install it with: apt-get install -y --no-install-recommends yade"
    if launcher is None:
        raise EngineMissing("dem.engine", "Yade is not installed", None, hint=hint)
    with open(launcher, "rb") as fh:
        first = fh.readline().decode(errors="replace").strip()
    python = first[2:].strip() if first.startswith("#!") else "/usr/bin/python3"
    found = sorted(glob.glob("/usr/lib/*/yade*/py/yade/__init__.py"))
    if not found:
        raise EngineMissing("dem.engine", "Yade's Python package was not found", launcher, hint=hint)
    return Engine(python, str(Path(found[0]).parents[1]))


def _run_engine(eng: Engine, spec: dict, out_dir: Path, timeout: float, progress=None, threads: int = 1) -> dict:
    out_dir = Path(out_dir).resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    spec_path = out_dir / "spec.json"
    spec_path.write_text(json.dumps(spec, indent=1))
    env = dict(os.environ, PYTHONPATH=eng.pythonpath, OMP_NUM_THREADS=str(threads))
    script = Path(__file__).with_name("yade_engine.py")
    log = out_dir / "engine.log"          # the engine's stderr goes to a file: a pipe could fill and stall it
    with open(log, "w") as err_fh, subprocess.Popen([eng.python, str(script), str(spec_path), str(out_dir)],
                                                    stdout=subprocess.PIPE, stderr=err_fh, text=True, env=env,
                                                    cwd=out_dir) as proc:
        try:
            for line in proc.stdout:
                if line.startswith("PROGRESS") and progress is not None:
                    _, now, total = line.split()
                    progress(float(now), float(total))
            proc.wait(timeout=timeout)
        except BaseException:
            proc.kill()
            raise
    err = log.read_text(errors="replace")
    result = out_dir / "result.json"
    if proc.returncode != 0 or not result.exists():
        last = [ln for ln in err.strip().splitlines() if ln.strip()][-1:] or ["no message"]
        raise RuntimeError(f"the DEM engine failed (exit {proc.returncode}): {last[0]}")
    return json.loads(result.read_text())


def main_progress(total_label="simulated s"):
    """A tqdm progress callback for the CLI (stderr)."""
    from tqdm import tqdm
    bar = {"b": None}

    def update(now, total):
        if bar["b"] is None:
            bar["b"] = tqdm(total=round(total, 2), unit=total_label, file=sys.stderr, leave=False,
                            bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} s simulated [{elapsed}<{remaining}]")
        bar["b"].n = min(round(now, 2), bar["b"].total)
        bar["b"].refresh()

    def close():
        if bar["b"] is not None:
            bar["b"].close()
    update.close = close
    return update


def collision_restitution(damping_ratio: float, *, contact_time: float = 0.01, radius: float = 0.135,
                          density: float = 1800.0, steps_per_contact: int = 500) -> dict:
    """Two equal spheres head-on in the engine: measured and nominal restitution."""
    eng = engine()
    with tempfile.TemporaryDirectory() as tmp:
        return _run_engine(eng, {"mode": "collision", "damping_ratio": damping_ratio, "contact_time": contact_time,
                                 "particle_density": density, "radius": radius,
                                 "steps_per_contact": steps_per_contact}, Path(tmp), timeout=120)
