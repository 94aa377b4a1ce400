"""rbcshear pipeline: the only package that knows both the membrane mesh and the
reduced model: scenes, calibration fits, the HDF5 store, figures, the command line.

The names most users need are exported here and imported from their module on first use
(:mod:`pipeline.exports`), so ``import pipeline`` and ``rbcshear --help`` stay cheap
(issue 14: no numba, SciPy or matplotlib at import). Tutorial: docs/tutorial.md; every
name with its signature: docs/api.md.

- scenes:       load_scene, find_scene, bundled_scenes, make_plan, execute, Scene, Plan,
                SceneError (docs/scenes.md)
- cache:        Cache (the content-keyed stage cache)
- results:      load (a results file: numbers with their units, docs/files.md)
- calibration:  calibrate, refit, Calibration, read_potentials, write_potentials,
                coefficient_set_from_file (docs/calibration.md)
- experiments:  CellParameters, threshold_stresses, tank_treading, read_measurements,
                sample_population, infer (docs/experiments.md)
- units:        reduced_shear_rate, shear_rate_per_s, reduced_inner_viscosity,
                outer_viscosity_mpas, revolutions_per_second, half_turns_per_second,
                time_unit_s (spec 0; frequency_hz is deprecated: it counted half-turns)
- resources:    shipped_calibration_file, bundled_scenes_dir
- cli:          main (the ``rbcshear`` command)
"""

from pipeline._version import __version__
from pipeline.exports import lazy_exports

_EXPORTS = {
    "scenes.scene": ("load_scene", "find_scene", "bundled_scenes", "Scene"),
    "scenes.plan": ("make_plan", "Plan"),
    "scenes.run": ("execute",),
    "scenes.schema": ("SceneError",),
    "cache": ("Cache",),
    "results": ("load",),
    "calibration.protocol": ("calibrate", "refit"),
    "calibration.potentials_file": ("Calibration", "read_potentials", "write_potentials",
                                    "coefficient_set_from_file"),
    "experiments.cell": ("CellParameters",),
    "experiments.predictions": ("threshold_stresses", "tank_treading"),
    "experiments.data": ("read_measurements",),
    "experiments.population": ("sample_population",),
    "experiments.inference": ("infer",),
    "units": ("reduced_shear_rate", "shear_rate_per_s", "reduced_inner_viscosity",
              "outer_viscosity_mpas", "revolutions_per_second", "half_turns_per_second",
              "frequency_hz", "time_unit_s"),
    "resources": ("shipped_calibration_file", "bundled_scenes_dir"),
    "cli": ("main",),
}
__all__, __getattr__ = lazy_exports(__name__, _EXPORTS)
