"""The physics of GEO Report No. 309: pure, vectorised functions (SI units, angles in degrees).

The bottom layer of ``flexbarrier``: these modules import numpy and scipy, and of the package
only :mod:`flexbarrier.errors`; no files, no scenes, no randomness (docs/architecture.md).

- :mod:`.existing` -- lumped mass (Section 2.1) and Wartmann & Salzmann (2.2)
- :mod:`.pileup` -- the pile-up mechanism, eqs. 6.1-6.13
- :mod:`.runup` -- the run-up mechanism, eqs. 6.14-6.24
- :mod:`.mechanisms` -- the registry of mechanisms and the vectorised evaluation of a set
- :mod:`.hydrograph` -- an inflow history at the barrier
- :mod:`.timemarch` -- the time-marching checks of Appendix B (compiled core: ``_march_kernel``)
- :mod:`.barrier` -- the barrier's force-deflection curve (eq. 7.1) and residual height
- :mod:`.interaction` -- the dynamic debris-barrier interaction of Section 7 (compiled core: ``_kernel``)
"""
