"""Predictions in the experiment's own terms: threshold shear stresses over the medium's
viscosity, and tank-treading frequency and inclination over the shear rate.

- :func:`threshold_stresses`: for each outer viscosity η0 (mPa·s) the transitions γ̇*_tb
  (the largest γ̇* of tumbling) and γ̇*_tt (the smallest of tank-treading) of the cell at
  η_in* = η_in/η0, as shear rates γ̇ = γ̇*/τ (s⁻¹) and threshold stresses τ = η0 γ̇ = γ̇* μ/R0
  (Pa).
- :func:`tank_treading`: at η0 and each shear rate γ̇ (s⁻¹) the settled state's tank-treading
  frequency f/γ̇ in **revolutions of a material point per unit strain** and the mean
  inclination ⟨θ⟩ with its swinging amplitude (degrees). The reduced model counts
  rotations as changes of π of the membrane phase φ (spec 1.4, "half-turns"), so a full
  revolution of a material point is two of them: f/γ̇ = f_φ/2. A sphere's material points
  turn at γ̇/2 rad per second: f/γ̇ = 1/(4π) ≈ 0.0796.
"""
from __future__ import annotations

import math

import numpy as np

from pipeline.concurrency import run_jobs
from pipeline.experiments.cell import CellParameters
from reduced_model.coefficients import CoefficientSet
from reduced_model.cycle_functions import MapSettings
from reduced_model.regime_transitions import TransitionNotFound, transition
from reduced_model.simulate import Accuracy
from reduced_model.sweep_results import REGIME_NAMES
from reduced_model.sweeps import sweep

#: JSON keys of :func:`threshold_stresses` (an interface: scripts read them)
THRESHOLD_KEYS = ("outer_viscosity_mpas", "tau_tb_Pa", "tau_tt_Pa", "shear_rate_tb_per_s",
                  "shear_rate_tt_per_s")


def _finite(v):
    return float(v) if v is not None and math.isfinite(v) else None


#: the half-width (relative) of the bracket a hint opens around its γ̇*: a surrogate's
#: prediction is good to ~1 %, and a ±2 % bracket saves 35–55 % of a search's evaluations
#: (measured at the default cell: TB 338 → 196, TT 540 → 245)
HINT_WIDTH = 0.02


def search_one(model, kind: str, tol: float = 1e-5, settings: MapSettings = MapSettings(), hint=None):
    """The transition ``kind`` ('TB' or 'TT') of ``model``: the Transition, or the reason
    (a str) when the search finds none, or — when an integration inside the search fails
    (the cell's state leaves where its coefficients hold) — the reason beginning "search
    failed:", so that a population's other cells go on. ``hint``: a γ̇* expected near the
    transition (a surrogate's): the search brackets it ±HINT_WIDTH first and, when that
    bracket does not hold the boundary, searches from scratch. Module-level, so that a Dask
    task can name it."""
    try:
        if hint is not None and math.isfinite(hint) and hint > 0:
            try:
                return transition(model, kind, tol, (hint * (1 - HINT_WIDTH), hint * (1 + HINT_WIDTH)), settings)
            except ValueError:
                pass            # the boundary is not inside the hint's bracket
        return transition(model, kind, tol, None, settings)
    except TransitionNotFound as exc:
        return str(exc)
    except RuntimeError as exc:
        # the message names the model in full: keep the cause, not the repr
        text = str(exc).split(" (model DeformableModel(")[0].splitlines()[0] if str(exc) else type(exc).__name__
        return f"search failed: {text}"


def search_status(result) -> str:
    """What a :func:`search_one` result says: 'found' (a Transition), 'none' (the search
    range holds no such transition) or 'failed' (an integration failed inside the search:
    nothing is known)."""
    if not isinstance(result, str):
        return "found"
    return "failed" if result.startswith("search failed") else "none"


def search_transitions(tasks, tol: float = 1e-5, settings: MapSettings = MapSettings(),
                       workers: int | None = None, progress=None, finished=None) -> list:
    """The transition search of every (model, kind) or (model, kind, hint) of ``tasks`` (kind
    'TB' or 'TT'; hint: see :func:`search_one`), in a
    pool of ``workers`` threads (:func:`pipeline.concurrency.run_jobs`). The section-map kernels release
    the GIL (nogil), so the searches run in parallel; each is the same computation as
    alone, so the numbers do not depend on the number of threads. Returns, in the order of
    ``tasks``, the :class:`~reduced_model.regime_transitions.Transition` or, where the search found no
    such transition, the reason (a str). ``progress(done, total)`` after each search, and
    ``finished(i)`` with the index of the task that finished."""
    tasks = list(tasks)
    return run_jobs([lambda m=t[0], k=t[1], h=(t[2] if len(t) > 2 else None): search_one(m, k, tol, settings, h)
                     for t in tasks], workers, progress, finished)


def threshold_stresses(coefficients: CoefficientSet, outer_viscosities_mpas, cell: CellParameters = CellParameters(),
                       potential: str = "F0", tol: float = 1e-5, settings: MapSettings = MapSettings(),
                       progress=None, workers: int | None = None) -> dict:
    """τ_tb, τ_tt (Pa) and γ̇_tb, γ̇_tt (s⁻¹) at each η0 (mPa·s), with γ̇*_tb, γ̇*_tt, η_in*
    and, where a search found no transition, its reason (``missing``: {index: {kind: why}}).

    Lists, one entry per η0, None where not found. The 2 × len(η0) searches run in a pool
    of ``workers`` threads (:func:`search_transitions`); ``progress(i, n)`` each time both
    searches of one more η0 are done (in the order they finish)."""
    etas = [float(e) for e in outer_viscosities_mpas]
    out = {k: [] for k in THRESHOLD_KEYS}
    out.update(reduced_shear_rate_tb=[], reduced_shear_rate_tt=[], reduced_inner_viscosity=[],
               uncertainty_tb=[], uncertainty_tt=[])
    missing = {}
    stress = cell.stress_unit_pa()
    models = [cell.model(coefficients, eta0, potential=potential) for eta0 in etas]
    pending, done = [2] * len(etas), []

    def finished(task):
        pending[task // 2] -= 1
        if pending[task // 2] == 0:
            done.append(task // 2)
            if progress is not None:
                progress(len(done), len(etas))

    found = search_transitions([(m, kind) for m in models for kind in ("TB", "TT")], tol, settings,
                               workers, finished=finished)
    for i, (eta0, model) in enumerate(zip(etas, models)):
        out["outer_viscosity_mpas"].append(eta0)
        out["reduced_inner_viscosity"].append(model.eta_in)
        tau_unit = cell.time_unit_s(eta0)
        for j, kind in enumerate(("tb", "tt")):
            t = found[2 * i + j]
            if isinstance(t, str):
                missing.setdefault(i, {})[kind.upper()] = t
                t = None
            g = t.shear_rate if t is not None else None
            out[f"reduced_shear_rate_{kind}"].append(_finite(g))
            out[f"shear_rate_{kind}_per_s"].append(_finite(g / tau_unit) if g is not None else None)
            out[f"tau_{kind}_Pa"].append(_finite(g * stress) if g is not None else None)
            out[f"uncertainty_{kind}"].append(_finite(t.uncertainty) if t is not None else None)
    out["missing"] = missing
    out["units"] = {"outer_viscosity_mpas": "mPa·s", "tau_tb_Pa": "Pa", "tau_tt_Pa": "Pa",
                    "shear_rate_tb_per_s": "1/s", "shear_rate_tt_per_s": "1/s",
                    "reduced_shear_rate_tb": "γ̇* (reduced)", "uncertainty_tb": "γ̇* (reduced)"}
    out["cell"] = cell.__dict__.copy()
    out["stress_unit_Pa"] = stress
    return out


def tank_treading(coefficients: CoefficientSet, outer_viscosity_mpas: float, shear_rates_per_s,
                  cell: CellParameters = CellParameters(), potential: str = "F0",
                  accuracy: Accuracy = Accuracy(), workers: int | None = None, extensions: int = 3) -> dict:
    """The settled state at each shear rate γ̇ (s⁻¹) in a medium of viscosity η0 (mPa·s):
    regime, f/γ̇ (revolutions of a material point per unit strain = f_φ/2), ⟨θ⟩ and the
    peak-to-peak swinging amplitude of θ (degrees). Values are NaN where the cell does not
    tank-tread (regime other than TT). Runs the points in parallel (numba threads)."""
    rates = np.asarray(shear_rates_per_s, dtype=float).ravel()
    models = [cell.model(coefficients, outer_viscosity_mpas, cell.reduced_shear_rate(g, outer_viscosity_mpas),
                         potential) for g in rates]
    return tank_treading_of_models(models, rates, accuracy, workers, extensions)


def tank_treading_of_models(models: list, rates: np.ndarray, accuracy: Accuracy = Accuracy(),
                            workers: int | None = None, extensions: int = 3) -> dict:
    """:func:`tank_treading` for given models (one per shear rate ``rates``, s⁻¹)."""
    res = sweep(models, accuracy, workers=workers, extensions=extensions)
    regime = [REGIME_NAMES.get(int(c), "failed") for c in res.regime]
    tt = np.array([r == "TT" for r in regime])
    f = np.where(tt, 0.5 * np.abs(res.f_phi), np.nan)
    theta = np.where(tt, np.degrees(res.swinging["theta_mean"]), np.nan)
    amp = np.where(tt, np.degrees(res.swinging["theta_amplitude"]), np.nan)
    return {"shear_rate_per_s": rates.tolist(), "reduced_shear_rate": [m.shear_rate for m in models],
            "regime": regime, "f_over_shear_rate": f.tolist(), "theta_mean_deg": theta.tolist(),
            "theta_amplitude_deg": amp.tolist(),
            "units": {"shear_rate_per_s": "1/s", "f_over_shear_rate": "revolutions per unit strain",
                      "theta_mean_deg": "deg", "theta_amplitude_deg": "deg (peak to peak)"}}


__all__ = ["threshold_stresses", "search_transitions", "search_one", "search_status", "HINT_WIDTH", "tank_treading", "tank_treading_of_models", "THRESHOLD_KEYS"]
