"""The compute kind's own table of a scene (``[trajectory]``, ``[transitions]``,
``[lock_window]``, ``[return_map]``, ``[calibration]``, ``[calibration_sensitivity]``,
``[comparison]``, ``[thresholds]``, ``[tank_treading]``), checked and completed with its
defaults: :func:`parse_task`.
"""
from __future__ import annotations

import numpy as np

from pipeline.budget import MAX_TRAJECTORY_TIME
from pipeline.experiments.population import DISTRIBUTIONS, MAX_NORMAL_SPREAD, parse_spread
from pipeline.scenes.family_scene import family_task
from pipeline.scenes.flow_scenes import FLOW_TASKS
from pipeline.scenes.model_choice import ModelSpec
from pipeline.scenes.schema import Checker, check_axis_range, parse_bracket, parse_ratio, show_value
from pipeline.scenes.vocabulary import (EXPERIMENT_COMPUTES, EXPORT_FORMATS, F2_CONSTRUCTIONS, FLOW_COMPUTES,
                                        MESH_COMPUTES,
                                        MESH_PRESETS, PHI90_BRANCHES, SWEEP_PARAMETERS)


def parse_task(c: Checker, raw, compute, model: ModelSpec, axes, continuation, accuracy, data=()) -> dict:
    """The compute kind's table (``[trajectory]``, ...) checked and completed with its
    defaults; the sweep axes, continuation and measured ``data`` checked against the kind."""
    t = c.table(raw, compute) or {}
    p = compute
    sweeping = compute in ("staircase", "phase_diagram")
    if compute == "staircase" and len(axes) != 1:
        c.fail("sweep.x" if not axes else "sweep.y",
               "compute = \"staircase\" needs exactly one sweep axis, [sweep.x]")
    if compute == "phase_diagram" and len(axes) != 2:
        c.fail("sweep.x" if not axes else "sweep.y",
               "compute = \"phase_diagram\" needs two sweep axes, [sweep.x] and [sweep.y]")
    if compute in ("trajectory", "lock_window", "return_map", "effective_force") + MESH_COMPUTES + FLOW_COMPUTES \
            and axes:
        c.fail("sweep", f"compute = \"{compute}\" takes no [sweep]")
    if continuation != "none":
        if not sweeping:
            c.fail("sweep.continuation", f"applies to staircase and phase_diagram sweeps, not "
                                         f"compute = \"{compute}\"")
        if model.closed_form:
            c.fail("sweep.continuation", "the KS closed form has no state to continue (no "
                                         "barrier); continuation needs a barrier")
    if compute in EXPERIMENT_COMPUTES:
        return _EXPERIMENT_TASKS[compute](c, t, p, model, axes, accuracy, data)
    task = _TASKS.get(compute)
    if task is not None:
        return task(c, t, p, model, axes, accuracy)
    if t:
        c.fail(p, f"compute = \"{compute}\" has no [{p}] table")
    return {}


def _trajectory_task(c: Checker, t: dict, p: str, model: ModelSpec, axes: list, accuracy: dict) -> dict:
    """``[trajectory]`` with its defaults."""
    c.keys(t, p, ("t_end", "samples", "vary", "values", "export", "max_time"))
    vary = c.string(t, "vary", p, None, choices=tuple(SWEEP_PARAMETERS[model.kind]))
    values = c.numbers(t, "values", p, None)
    if (vary is None) != (values is None):
        c.fail(f"{p}.values" if vary else f"{p}.vary", "vary and values go together")
    if vary is not None:
        check_axis_range(c, f"{p}.values", vary, values)
    t_end = c.number(t, "t_end", p, 200.0, gt=0.0)
    max_time = c.number(t, "max_time", p, MAX_TRAJECTORY_TIME, gt=0.0)
    total = t_end * (len(values) if values else 1)
    if total > max_time:
        c.fail(f"{p}.t_end", f"{len(values) if values else 1} run(s) to t̃ = {t_end:g} integrate "
                             f"{total:.3g} units of γ̇t, above the limit of {max_time:.3g}; raise it with "
                             f"trajectory.max_time if that is meant")
    return {"t_end": t_end,
            "samples": c.integer(t, "samples", p, 4001, ge=2, le=10_000_000),
            "vary": vary, "values": values,
            "vary_units": SWEEP_PARAMETERS[model.kind][vary][0] if vary else None,
            "export": c.strings(t, "export", p, ["csv", "hdf5"], choices=EXPORT_FORMATS)}


def _transitions_task(c: Checker, t: dict, p: str, model: ModelSpec, axes: list, accuracy: dict) -> dict:
    """``[transitions]`` with its defaults."""
    c.keys(t, p, ("tol", "bracket_tb", "bracket_tt", "finite_run"))
    for a in axes:
        if a.parameter not in ("eta_in", "outer_viscosity"):
            c.fail(f"sweep.{a.name}.parameter", "transitions are searched in γ̇*; the sweep may "
                                                "vary eta_in or outer_viscosity only")
    if len(axes) > 1:
        c.fail("sweep.y", "transitions take at most one sweep axis (eta_in)")
    return {"tol": c.number(t, "tol", p, accuracy["transition_tol"], gt=0.0),
            "bracket_tb": parse_bracket(c, t, "bracket_tb", p, gt=0.0),
            "bracket_tt": parse_bracket(c, t, "bracket_tt", p, gt=0.0),
            "finite_run": c.boolean(t, "finite_run", p, False)}


def _lock_window_task(c: Checker, t: dict, p: str, model: ModelSpec, axes: list, accuracy: dict) -> dict:
    """``[lock_window]`` with its defaults."""
    c.keys(t, p, ("ratio", "bracket", "tol", "check", "branches", "figure_points"))
    return {"ratio": parse_ratio(c, t, p), "bracket": parse_bracket(c, t, "bracket", p, required=True),
            "tol": c.number(t, "tol", p, accuracy["lock_tol"], gt=0.0),
            "check": c.boolean(t, "check", p, True),
            "branches": c.boolean(t, "branches", p, True),
            "figure_points": c.integer(t, "figure_points", p, 41, ge=0, le=100_000)}


def _return_map_task(c: Checker, t: dict, p: str, model: ModelSpec, axes: list, accuracy: dict) -> dict:
    """``[return_map]`` with its defaults."""
    c.keys(t, p, ("vary", "values", "ratio", "map_points", "crossings"))
    default_vary = "U_e" if model.kind == "fixed" else "shear_rate"
    vary = c.string(t, "vary", p, default_vary, choices=tuple(SWEEP_PARAMETERS[model.kind]))
    values = c.numbers(t, "values", p, None)
    if values is None:
        c.fail(f"{p}.values", f"required: the values of {vary} at which to draw the map")
    check_axis_range(c, f"{p}.values", vary, values)
    if model.kind == "ks":
        c.fail("model.kind", "a return map needs a barrier (fixed shape with U_e > 0 or a deformable cell)")
    return {"vary": vary, "values": values, "vary_units": SWEEP_PARAMETERS[model.kind][vary][0],
            "ratio": parse_ratio(c, t, p),
            "map_points": c.integer(t, "map_points", p, 181, ge=8, le=100_000),
            "crossings": c.integer(t, "crossings", p, 300, ge=10, le=1_000_000)}


def _calibration_task(c: Checker, t: dict, p: str, model: ModelSpec, axes: list, accuracy: dict) -> dict:
    """``[calibration]`` with its defaults."""
    c.keys(t, p, ("n_vertices", "shear_modulus", "bending_rigidity", "area", "volume", "phi90_branch",
                  "F2_construction"))
    out = {"n_vertices": c.integer(t, "n_vertices", p, 578, ge=100, le=200_000),
           "shear_modulus": c.number(t, "shear_modulus", p, 6.0, gt=0.0),
           "bending_rigidity": c.number(t, "bending_rigidity", p, 0.2, gt=0.0),
           "area": c.number(t, "area", p, 135.0, gt=0.0),
           "volume": c.number(t, "volume", p, 94.0, gt=0.0)}
    # the defaults stay out of the stage key, so default scenes keep their cache entries
    for key, choices in (("phi90_branch", PHI90_BRANCHES), ("F2_construction", F2_CONSTRUCTIONS)):
        value = c.string(t, key, p, None, choices=choices)
        if value is not None and value != choices[0]:
            out[key] = value
    return out


def _calibration_sensitivity_task(c: Checker, t: dict, p: str, model: ModelSpec, axes: list, accuracy: dict) -> dict:
    """``[calibration_sensitivity]`` with its defaults."""
    c.keys(t, p, ("preset", "n_vertices", "contact_diameters_um", "local_area", "branches", "constructions",
                  "eta_in", "potential"))
    la = t.get("local_area", [True, False])
    if not isinstance(la, list) or not la or any(not isinstance(v, bool) for v in la) or len(set(la)) != len(la):
        c.fail(f"{p}.local_area", f"must be a list of distinct true/false values, got {show_value(la)}")
    ns = t.get("n_vertices", [300, 578, 1200, 2500])
    if not isinstance(ns, list) or not ns or any(isinstance(v, bool) or not isinstance(v, int)
                                                 or not 100 <= v <= 200_000 for v in ns):
        c.fail(f"{p}.n_vertices", f"must be a list of integers in 100..200000, got {show_value(ns)}")
    return {"preset": c.string(t, "preset", p, "standard", choices=MESH_PRESETS),
            "n_vertices": [int(v) for v in ns],
            "contact_diameters_um": c.numbers(t, "contact_diameters_um", p, [1.2, 2.0, 3.0], gt=0.0),
            "local_area": list(la),
            "branches": c.strings(t, "branches", p, list(PHI90_BRANCHES), choices=PHI90_BRANCHES),
            "constructions": c.strings(t, "constructions", p, list(F2_CONSTRUCTIONS), choices=F2_CONSTRUCTIONS),
            "eta_in": c.number(t, "eta_in", p, 0.5, gt=0.0),
            "potential": c.string(t, "potential", p, "F0", choices=("F0", "Fa"))}


#: the default number of γ̇* a comparison adds in and around its intermittent band
#: (``[comparison] band_points``; :mod:`pipeline.scenes.band`)
DEFAULT_BAND_POINTS = 12


def _comparison_task(c: Checker, t: dict, p: str, model: ModelSpec, axes: list, accuracy: dict) -> dict:
    """``[comparison]`` with its defaults."""
    c.keys(t, p, ("shear_rates", "tol", "band_points"))
    for a in axes:
        if a.parameter != "shear_rate":
            c.fail(f"sweep.{a.name}.parameter", "the comparison's curves run over shear_rate only")
    if len(axes) > 1:
        c.fail("sweep.y", "the comparison takes at most one sweep axis (shear_rate)")
    return {"shear_rates": c.numbers(t, "shear_rates", p, [0.05, 0.1, 0.3, 1.0], gt=0.0),
            "tol": c.number(t, "tol", p, accuracy["transition_tol"], gt=0.0),
            # γ̇* added in and around [γ̇*_tb, γ̇*_tt] once they are known (0: none)
            "band_points": c.integer(t, "band_points", p, DEFAULT_BAND_POINTS, ge=0, le=200)}


def _effective_force_task(c: Checker, t: dict, p: str, model: ModelSpec, axes: list, accuracy: dict) -> dict:
    """``[effective_force]``: the force (pN) at which the snapshot of the stretched cell is
    drawn (the file's rest mesh stretched once at φ = 0; 0: no snapshot, no mesh work)."""
    c.keys(t, p, ("snapshot_force_pN",))
    return {"snapshot_force_pN": c.number(t, "snapshot_force_pN", p, 100.0, ge=0.0, le=200.0)}


def _phase_lag_task(c: Checker, t: dict, p: str, model: ModelSpec, axes: list, accuracy: dict) -> dict:
    """``[phase_lag]``: the shear rates γ̇* of the time series (α13, θ, φ against γ̇t), their
    length and samples, and whether the fixed fits run beside a calibrated set; the sweep
    (the lags t_Δ over γ̇*) is [sweep.x] over shear_rate."""
    c.keys(t, p, ("shear_rates", "t_end", "samples", "with_fixed_fits"))
    if model.kind != "deformable":
        c.fail("model.kind", f"compute = \"{p}\" needs the deformable model (α13 and θ)")
    if len(axes) != 1 or axes[0].parameter != "shear_rate":
        c.fail("sweep.x.parameter" if axes else "sweep.x",
               f"compute = \"{p}\" draws the lags over the shear rate: one [sweep.x] with parameter = \"shear_rate\"")
    with_fixed = c.boolean(t, "with_fixed_fits", p, model.coefficients != "fixed_fits")
    if with_fixed and model.coefficients == "fixed_fits":
        c.fail(f"{p}.with_fixed_fits", "the scene's coefficients are the fixed fits already")
    rates = c.numbers(t, "shear_rates", p, [1.0], gt=0.0)
    t_end = c.number(t, "t_end", p, 400.0, gt=0.0)
    total = t_end * len(rates) * (2 if with_fixed else 1)
    if total > MAX_TRAJECTORY_TIME:
        c.fail(f"{p}.t_end", f"the time series integrate {total:.3g} units of γ̇t, above the limit of "
                             f"{MAX_TRAJECTORY_TIME:.3g}")
    return {"shear_rates": rates, "t_end": t_end,
            "samples": c.integer(t, "samples", p, 8001, ge=2, le=1_000_000), "with_fixed_fits": with_fixed}


_TASKS = {"trajectory": _trajectory_task, "effective_force": _effective_force_task, "phase_lag": _phase_lag_task, "transitions": _transitions_task, "lock_window": _lock_window_task,
          "return_map": _return_map_task, "calibration": _calibration_task,
          "calibration_sensitivity": _calibration_sensitivity_task, "comparison": _comparison_task,
          "family": family_task, **FLOW_TASKS}


#: default outer viscosities of a threshold curve (mPa·s): the range of the experiments
DEFAULT_OUTER_VISCOSITIES = [5.0, 10.0, 25.0, 50.0, 100.0, 200.0]


def _experiment_common(c: Checker, t: dict, p: str, model: ModelSpec, axes: list) -> dict:
    """What both experiment computes take: a deformable cell, no sweep, the membrane
    viscosity ratio η_mb/η_in, and whether to put the fixed fits beside the set."""
    if model.kind != "deformable":
        c.fail("model.kind", f"compute = \"{p}\" needs the deformable model")
    if axes:
        c.fail("sweep", f"compute = \"{p}\" takes no [sweep]: its conditions are in [{p}]")
    with_fixed = c.boolean(t, "with_fixed_fits", p, model.coefficients != "fixed_fits")
    if with_fixed and model.coefficients == "fixed_fits":
        c.fail(f"{p}.with_fixed_fits", "the scene's coefficients are the fixed fits already")
    return {"membrane_viscosity_ratio": c.number(t, "membrane_viscosity_ratio", p, 3.1, ge=0.0),
            "with_fixed_fits": with_fixed}


def _thresholds_task(c: Checker, t: dict, p: str, model: ModelSpec, axes: list, accuracy: dict,
                     data) -> dict:
    """``[thresholds]``: the outer viscosities η0 (mPa·s) and the search tolerance (γ̇*)."""
    c.keys(t, p, ("outer_viscosities", "tol", "membrane_viscosity_ratio", "with_fixed_fits"))
    if data:
        c.fail("data.files", "compute = \"thresholds\" has no measured quantity to compare: the data "
                             "files hold tank-treading frequencies or inclinations (compute = \"tank_treading\")")
    return {**_experiment_common(c, t, p, model, axes),
            "outer_viscosities": c.numbers(t, "outer_viscosities", p, DEFAULT_OUTER_VISCOSITIES, gt=0.0),
            "tol": c.number(t, "tol", p, accuracy["transition_tol"], gt=0.0)}


def _tank_treading_task(c: Checker, t: dict, p: str, model: ModelSpec, axes: list, accuracy: dict,
                        data) -> dict:
    """``[tank_treading]``: the outer viscosities η0 (mPa·s; default those of the data files)
    and the shear rates γ̇ of the curves (s⁻¹: a list, or start/stop/points on a log grid;
    default the data's range ×/÷ 1.5, 25 points), and the measured groups to predict."""
    c.keys(t, p, ("outer_viscosities", "shear_rates", "membrane_viscosity_ratio", "with_fixed_fits"))
    etas = c.numbers(t, "outer_viscosities", p, None, gt=0.0)
    groups = [(g["outer_viscosity_mpas"], g["shear_rate_per_s"]) for d in data for g in d["groups"]]
    if etas is None:
        etas = sorted({e for e, _ in groups})
        if not etas:
            c.fail(f"{p}.outer_viscosities", "required (mPa·s) when the scene names no [data] files")
    rates = _shear_rate_grid(c, t, p, [g for _, g in groups])
    return {**_experiment_common(c, t, p, model, axes), "outer_viscosities": etas,
            "shear_rates": rates, "groups": [list(g) for g in groups]}


def _shear_rate_grid(c: Checker, t: dict, p: str, measured: list) -> list:
    key = f"{p}.shear_rates"
    v = t.get("shear_rates")
    if isinstance(v, list):
        return c.numbers(t, "shear_rates", p, None, gt=0.0)
    if v is not None and not isinstance(v, dict):
        c.fail(key, f"must be a list of shear rates (1/s) or a table {{start, stop, points}}, got {show_value(v)}")
    v = v or {}
    c.keys(v, key, ("start", "stop", "points"))
    lo = c.number(v, "start", key, min(measured) / 1.5 if measured else None, gt=0.0)
    hi = c.number(v, "stop", key, max(measured) * 1.5 if measured else None, gt=0.0)
    if lo is None or hi is None:
        c.fail(key, "required (1/s) when the scene names no [data] files")
    if not hi > lo:
        c.fail(f"{key}.stop", f"must be > start ({lo:g}), got {hi:g}")
    n = c.integer(v, "points", key, 25, ge=2, le=2000)
    return [float(x) for x in np.geomspace(lo, hi, n)]


def _population_task(c: Checker, t: dict, p: str, model: ModelSpec, axes: list, accuracy: dict,
                     data) -> dict:
    """``[population]``: the spread (relative standard deviations of mu, eta_in,
    eta_mb_ratio, v_star, barrier), its distribution, the number of cells and the seed, the
    outer viscosities η0 (mPa·s) and the shear rates γ̇ (s⁻¹) of the tank-treading
    quantities (none: thresholds only)."""
    c.keys(t, p, ("spread", "distribution", "samples", "seed", "outer_viscosities", "shear_rates", "tol",
                  "membrane_viscosity_ratio", "with_fixed_fits"))
    if data:
        c.fail("data.files", "compute = \"population\" takes no data files (compute = \"tank_treading\" does)")
    spread_t = c.table(t, "spread", p)
    if spread_t is None:
        c.fail(f"{p}.spread", "required: a table of relative standard deviations, e.g. {mu = 0.2, eta_in = 0.3}")
    try:
        spread = parse_spread(",".join(f"{k}={v}" for k, v in spread_t.items()))
    except ValueError as exc:
        c.fail(f"{p}.spread", str(exc).replace("--spread ", ""))
    dist = c.string(t, "distribution", p, "lognormal", choices=DISTRIBUTIONS)
    if dist == "normal":
        for k, v in spread.items():
            if v > MAX_NORMAL_SPREAD:
                c.fail(f"{p}.spread.{k}", f"a normal distribution with a relative sd above {MAX_NORMAL_SPREAD:g} "
                                          f"puts more than 2.3 % of the cells at values <= 0; use lognormal")
    return {**_experiment_common(c, t, p, model, axes), "spread": spread, "distribution": dist,
            "samples": c.integer(t, "samples", p, 1000, ge=1, le=100_000),
            "seed": c.integer(t, "seed", p, 0, ge=0),
            "outer_viscosities": c.numbers(t, "outer_viscosities", p, [20.0], gt=0.0),
            "shear_rates": c.numbers(t, "shear_rates", p, [], gt=0.0, min_length=0),
            "tol": c.number(t, "tol", p, 1e-5, gt=0.0)}


_EXPERIMENT_TASKS = {"thresholds": _thresholds_task, "tank_treading": _tank_treading_task,
                     "population": _population_task}


__all__ = ["parse_task", "DEFAULT_OUTER_VISCOSITIES", "DEFAULT_BAND_POINTS"]
