r"""Section 4 of GEO Report No. 309 with a real DEM engine (issue 15): which mechanism occurs.

The report's PFC3D model released "viscous" debris (0.1 deg friction, viscous damping 0.4) and
"frictional" debris (14 deg, 0.2) down a channel onto a barrier: the first piled up against it,
the second ran up a wedge at about its friction angle. :func:`run` builds that set-up from a
scene and a ``[dem]`` table, runs Yade headless on it (``yade_engine.py``, a self-contained
script under the engine's own Python, talking to this package by JSON files), and reads back the
approach front at a gauge, the force on the barrier over time, the deflection and work of a
barrier on the scene's curve, the retained and overtopped volumes, the deposit's surface angle
and the **diagnosed mechanism**, with the closed-form and dynamic predictions for the same
measured front beside them.

The engine is optional: Debian's ``yade`` package (``apt-get install -y --no-install-recommends
yade``). Without it :func:`engine` raises :class:`~flexbarrier.errors.EngineMissing` with that
line.

Diagnosis (a stated criterion on the deposit's shape): with theta_s the deposit surface angle
from the horizontal, positive rising toward the barrier, fitted over the deposit behind it below
85 % of the barrier height (a full barrier caps the deposit at its crest), the
mechanism is **run-up** when theta_s < -max(3 deg, phi/2) -- the surface falls toward the barrier
as a wedge standing at a good part of its friction angle phi, up which later debris runs -- and
**pile-up** otherwise (a pool, level to within that margin). Where there is no deposit to fit the
diagnosis is null.

The modules (issue 25 split this file by what it held): ``setup`` (Table 4.1, the ``[dem]``
table and its checks), ``engine`` (finding and running Yade), ``document`` (one run and its
document), ``diagnosis`` (the deposit's surface angle and the mechanism), ``rung`` (the DEM as a
model of sampled inputs), ``figure``.
"""

from __future__ import annotations

from .diagnosis import diagnose, rediagnose, surface_angle
from .document import convergence, run
from .engine import collision_restitution, engine, main_progress
from .rung import DEM_OUTPUTS, DEM_SAMPLED, DemRung
from .setup import DEM_DEFAULTS, MATERIALS, dem_spec, no_tension_restitution

__all__ = ["MATERIALS", "DEM_DEFAULTS", "DEM_OUTPUTS", "DEM_SAMPLED", "DemRung", "engine", "dem_spec", "run",
           "convergence",
           "diagnose", "rediagnose", "surface_angle", "collision_restitution", "no_tension_restitution",
           "main_progress"]


