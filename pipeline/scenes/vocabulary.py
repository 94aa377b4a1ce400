"""The words a scene file may use: compute kinds, model kinds, potentials, choices and
their defaults, and where the bundled scenes and the shipped calibration live.

The bottom of :mod:`pipeline.scenes`: every other scene module may import it, it imports
none of them. The calibration's choices (branches, F2 constructions, mesh presets) come
from :mod:`pipeline.choices`, so that reading a scene needs no mesh code.
"""
from __future__ import annotations

from pathlib import Path

#: Accuracy presets (integration settings of reduced_model.simulate.Accuracy, the
#: section-map settings of reduced_model.cycle_functions.MapSettings and the default search
#: tolerances), measured against converged references: docs/accuracy.md.
from pipeline.choices import DEFAULT_MESH_PRESET, F2_CONSTRUCTIONS, PHI90_BRANCHES
from pipeline.choices import MESH_PRESETS as ALL_MESH_PRESETS
from pipeline.resources import bundled_scenes_dir, shipped_calibration_file, shipped_data_dir
from reduced_model.presets import ACCURACY_PRESETS


REPO_ROOT = Path(__file__).resolve().parents[2]


#: bundled scenes (the paper's figures, the calibration, the comparison)
BUNDLED_SCENES_DIR = bundled_scenes_dir()


#: the shipped calibration file (coefficients = "shipped"); written by `rbcshear calibrate`
SHIPPED_CALIBRATION = shipped_calibration_file()
#: shipped measured data (a scene's [data] files are looked up here after the scene's folder)
DATA_DIR = shipped_data_dir()


COMPUTE_KINDS = ("trajectory", "staircase", "phase_diagram", "transitions", "lock_window",
                 "return_map", "calibration", "calibration_sensitivity", "comparison",
                 "thresholds", "tank_treading", "population", "effective_force", "phase_lag", "family",
                 "mesh_flow_checks", "mesh_flow_vs_reduced", "mesh_flow_transition")


#: the paper the bundled scenes reproduce has this many figures; a scene's ``figure`` names
#: them as "Fig. N" (with panels "Fig. 11(a)"), or "none"
PAPER_FIGURES = 12


#: the computes that run the membrane mesh only (model kind "mesh", no dynamics model)
MESH_COMPUTES = ("calibration", "calibration_sensitivity", "family")
#: the computes that read the mesh's data from a potentials file (model kind "mesh", no
#: dynamics; the effective force may stretch the file's rest mesh once for its snapshot)
MESH_DATA_COMPUTES = ("effective_force",)
#: the computes that move the membrane mesh in Stokes flow (issue 22, docs/flow.md): the
#: closed-form checks (model kind "mesh", no coefficients), and the mesh beside the reduced
#: model calibrated from the same mesh (model kind "mesh" with a potentials file)
FLOW_COMPUTES = ("mesh_flow_checks", "mesh_flow_vs_reduced", "mesh_flow_transition")
#: the computes a plain ``rbcshear run --all`` leaves out (minutes of mesh work each; they
#: run with ``--include-calibration``)
SLOW_COMPUTES = ("calibration", "calibration_sensitivity", "family", "mesh_flow_vs_reduced",
                 "mesh_flow_transition")
#: the computes in the experiment's terms: they vary η0 (and γ̇) themselves, in physical units
EXPERIMENT_COMPUTES = ("thresholds", "tank_treading", "population")


MODEL_KINDS = ("auto", "ks", "fixed", "deformable")


POTENTIALS = ("F0", "F4", "Fa")


#: calibration choices a scene may name (pipeline.choices, the one cheap home that the
#: calibration checks its options against); the first one is the default
MESH_PRESETS = (DEFAULT_MESH_PRESET,) + tuple(p for p in ALL_MESH_PRESETS if p != DEFAULT_MESH_PRESET)


COEFFICIENT_KINDS = ("fixed_fits", "shipped", "file", "calibrate")


CONTINUATIONS = ("none", "up", "down", "both")


SPACINGS = ("linear", "log")


RESOLUTIONS = ("default", "full")


FIGURE_FORMATS = ("png", "pdf", "svg")


EXPORT_FORMATS = ("csv", "hdf5")


#: sweep parameters of each model, with their units (first one the default)
SWEEP_PARAMETERS = {
    "fixed": {"U_e": ("reduced",), "eta_eff": ("reduced",), "aspect": ("reduced",),
              "shear_rate": ("reduced", "1/s")},
    "ks": {"eta_eff": ("reduced",), "aspect": ("reduced",), "shear_rate": ("reduced", "1/s")},
    "deformable": {"shear_rate": ("reduced", "1/s"), "eta_in": ("reduced",),
                   "outer_viscosity": ("mPa·s",)},
}


#: plots each compute kind can draw (first ones are the default)
PLOTS = {
    "staircase": ("frequencies", "rotation_number", "swinging", "tumbling", "phase_lag", "branches"),
    "phase_diagram": ("regimes", "rotation_number", "frequencies"),
    "phase_lag": ("dynamics", "barriers"),
}


ACCURACY_KEYS = ("preset", "method", "dt", "rtol", "atol", "h_max", "t_transient",
                 "t_measure", "stop_sections", "max_events", "max_steps", "extensions",
                 "n_grid", "settle_tol", "frequency_rtol")


METHODS = ("auto", "rk4", "dopri5", "dop853", "rosenbrock")


DEFAULT_AXES = (1.0, 0.25, 1.0)


__all__ = ["REPO_ROOT", "BUNDLED_SCENES_DIR", "SHIPPED_CALIBRATION", "DATA_DIR", "EXPERIMENT_COMPUTES",
           "COMPUTE_KINDS",
           "MESH_COMPUTES", "MESH_DATA_COMPUTES", "FLOW_COMPUTES", "SLOW_COMPUTES", "PAPER_FIGURES", "MODEL_KINDS", "POTENTIALS", "PHI90_BRANCHES",
           "F2_CONSTRUCTIONS", "MESH_PRESETS", "COEFFICIENT_KINDS", "CONTINUATIONS",
           "SPACINGS", "RESOLUTIONS", "FIGURE_FORMATS", "EXPORT_FORMATS",
           "SWEEP_PARAMETERS", "PLOTS", "ACCURACY_KEYS", "METHODS", "DEFAULT_AXES",
           "ACCURACY_PRESETS"]
