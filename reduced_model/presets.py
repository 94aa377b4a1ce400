"""Accuracy presets of the reduced model, measured (issue 6).

PLACEHOLDER
"""
from __future__ import annotations

import copy

from reduced_model.searches import MapSettings
from reduced_model.simulate import Accuracy

PRESET_NAMES = ("fast", "standard", "precise")

PRESETS = {
    "fast": {"accuracy": {"method": "dop853", "rtol": 1e-7, "atol": 1e-9, "t_transient": 200.0,
                          "t_measure": 2000.0, "stop_sections": 40},
             "map": {"rtol": 1e-7, "atol": 1e-9, "n_grid": 12},
             "transition_tol": 1e-4, "lock_tol": 1e-5},
    "standard": {"accuracy": {}, "map": {}, "transition_tol": 1e-5, "lock_tol": 1e-6},
    "precise": {"accuracy": {"rtol": 1e-11, "atol": 1e-13, "t_transient": 1000.0,
                             "t_measure": 20000.0, "stop_sections": 200, "max_events": 50000},
                "map": {"rtol": 1e-11, "atol": 1e-13, "n_grid": 24},
                "transition_tol": 1e-7, "lock_tol": 1e-8},
}

STATED_ERRORS = {n: {"f_rot": 1.0, "theta_amplitude": 1.0, "window_edges": 1.0,
                     "shear_rate_tb": 1.0, "shear_rate_tt": 1.0} for n in PRESET_NAMES}


def preset(name: str) -> dict:
    """The preset as pipeline/scenes.py's ACCURACY_PRESETS entry: accuracy, map,
    transition_tol, lock_tol (a copy)."""
    if name not in PRESETS:
        raise ValueError(f"accuracy preset must be one of {', '.join(PRESET_NAMES)}; got {name!r}")
    return copy.deepcopy(PRESETS[name])


def accuracy_preset(name: str) -> Accuracy:
    return Accuracy(**preset(name)["accuracy"])


def map_settings_preset(name: str) -> MapSettings:
    return MapSettings(**preset(name)["map"])
