"""flexbarrier: landslide debris impact on flexible barriers, after GEO Report No. 309.

Pure, vectorised physics (SI units, angles in degrees): every function takes arrays of
Monte Carlo samples and returns arrays, or floats for scalar input. Above the physics: scenes,
the fidelity ladder, studies and the jobs engineers run (docs/architecture.md).

Every name is imported on first use (PEP 562): ``import flexbarrier`` loads nothing heavy, so
the console entry point can set up the process (one BLAS thread, flexbarrier._entry) before
numpy is imported, and a deterministic assessment never loads the uncertainty engine.
"""

from reliability._lazy import lazy_attributes

#: Names imported on first use, and the module that holds each.
_LAZY = {
    "__version__": "_version",
    "assess": "assessment", "assessment_record": "assessment",
    "CostNotice": "errors", "InputError": "errors", "SceneError": "errors",
    "LIMITS": "physics._common", "G": "physics._common", "MechanismResult": "physics._common",
    "limit_names": "physics._common",
    "BarrierCurve": "physics.barrier", "residual_height": "physics.barrier",
    "lumped_mass": "physics.existing", "lumped_mass_energy": "physics.existing",
    "wartmann_salzmann": "physics.existing",
    "Hydrograph": "physics.hydrograph",
    "DEFAULT_MECHANISMS": "physics.mechanisms", "MECHANISMS": "physics.mechanisms",
    "evaluate": "physics.mechanisms", "governing": "physics.mechanisms", "SCHEMES": "physics.mechanisms",
    **{name: "physics.pileup" for name in ("hubl2009_coefficient", "impact_force_hubl2009", "impact_force_lo2000",
                                           "net_resistance_factor", "pileup_energy_rate", "pileup_hubl2009",
                                           "pileup_lo2000")},
    **{name: "physics.runup" for name in ("energy_height", "runup", "runup_deposit_height", "runup_energy_rate",
                                          "runup_impact_velocity", "runup_loss_factor")},
    "MarchResult": "physics.timemarch", "march": "physics.timemarch",
    "Scene": "scene",
    "Study": "study", "StudyModel": "study",
    "Level": "model", "evaluate_level": "model",
    "read_toml": "io", "read_hydrograph": "io", "read_catalogue": "io", "load_catalogue": "io",
    "Barrier": "io", "write_text_atomic": "io",
    "simulate": "jobs", "sensitivity": "jobs", "calibrate": "jobs", "calibrate_targets": "jobs",
    "select": "jobs", "select_targets": "jobs", "report": "jobs", "batch": "jobs", "risk": "jobs",
    "confirm_tail": "jobs", "RATING_CAVEAT": "jobs", "RunOptions": "jobs",
    "calculation_sheet": "sheet",
    "InteractionResult": "physics.interaction", "interaction_batch": "physics.interaction",
    "interaction_ivp": "physics.interaction",
}

__all__ = list(_LAZY)


__getattr__, __dir__ = lazy_attributes(__name__, globals(), _LAZY, __all__)
