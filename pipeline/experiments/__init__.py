"""Against experiments: the model's predictions in the experiment's own terms (shear
stresses in Pa, shear rates in s⁻¹, frequencies per unit strain, angles in degrees),
measured data beside them, populations of cells, the fit uncertainty of the
transitions, and parameters inferred from measurements (docs/experiments.md).

    cell         one cell in physical units, and how its parameters enter the reduced model
    data         measured data files, grouped by condition, with medians and quartiles
    predictions  threshold stresses over η0; tank-treading frequency and inclination over γ̇
    coefficients the coefficient set a user names: fixed, shipped or a potentials file
    population   sampled cells and the distributions of their thresholds (surrogate, §5)
    surrogate    tensor and sparse-grid Chebyshev interpolants
    runners      where a population's searches and sweeps run: local threads or Dask
    figures      figures of the thresholds over η0 and of a population
    uncertainty  fit uncertainty of γ̇*_tb, γ̇*_tt from the calibration's covariances (§6)
    inference    cell parameters fitted to measured group medians, with errors (§7)

The public names are exported here and imported on first use (:mod:`pipeline.exports`).
"""
from pipeline.exports import lazy_exports

_EXPORTS = {
    "cell": ("CellParameters", "scaled_barrier"),
    "data": ("Measurements", "Group", "MeasurementsError", "read_measurements"),
    "predictions": ("threshold_stresses", "tank_treading", "tank_treading_of_models", "THRESHOLD_KEYS",
                    "search_transitions", "search_one"),
    "coefficients": ("coefficient_set_named", "SHIPPED_CALIBRATION", "COEFFICIENT_CHOICES"),
    "population": ("Population", "parse_spread", "sample_population", "distribution_summary",
                   "population_thresholds", "population_tank_treading"),
    "surrogate": ("TensorChebyshev", "SparseChebyshev"),
    "runners": ("LocalRunner", "DaskRunner", "make_runner"),
    "figures": ("thresholds_figure", "population_figure"),
    "uncertainty": ("transition_uncertainty",),
    "inference": ("infer", "Problem", "parse_fit", "targets", "synthetic_targets"),
}
__all__, __getattr__ = lazy_exports(__name__, _EXPORTS)
