"""Against experiments: the model's predictions in the experiment's own terms (shear
stresses in Pa, shear rates in s⁻¹, frequencies per unit strain, angles in degrees),
measured data beside them, populations of cells, the fit uncertainty of the
transitions, and parameters inferred from measurements (docs/experiments.md).

    cell         one cell in physical units, and how its parameters enter the reduced model
    data         measured data files, grouped by condition, with medians and quartiles
    predictions  threshold stresses over η0; tank-treading frequency and inclination over γ̇

The public names are exported here and imported on first use (:mod:`pipeline.exports`).
"""
from pipeline.exports import lazy_exports

_EXPORTS = {
    "cell": ("CellParameters", "scaled_barrier"),
    "data": ("Measurements", "Group", "MeasurementsError", "read_measurements", "compare_with_groups"),
    "predictions": ("threshold_stresses", "tank_treading", "tank_treading_of_models", "THRESHOLD_KEYS"),
}
__all__, __getattr__ = lazy_exports(__name__, _EXPORTS)
