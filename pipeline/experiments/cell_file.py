"""The cell file ``CELL.json`` that ``rbcshear infer`` writes (issue 21 items 5, 7): the
posterior of a population of cells, with everything needed to predict from it, and the
predictions ``thresholds --cell`` and ``population --cell`` make from it
(docs/experiments.md §8).

**File** (JSON, schema ``rbcshear.cell`` version 1, written atomically): the fitted names,
the base cell (the values of the parameters not fitted), the family file (path and
SHA-256), the data files (paths and SHA-256), the posterior summary (medians, 68 %/95 %
intervals, spreads, noise, correlations, sampler diagnostics, notes), and
``posterior_samples``: up to :data:`KEPT_SAMPLES` rows of θ = (x̄, s, ln σ_q, τ_q)
with their labels, in the sampling coordinates of :mod:`pipeline.experiments.cell_space`.

**Predictions** (:func:`cell_thresholds`): the threshold stresses τ_tb, τ_tt (Pa) at each
η0 of the *median cell* (the posterior medians of the population means) and, over
``draws`` cells of the posterior predictive (a posterior draw of x̄ and the spread s, then a
cell x = x̄ + s z; each cell searched directly with its own family coefficient
set), their 95 % predictive interval; and the inclination ⟨θ⟩ of the median cell just
above τ_tt (γ̇ = :data:`ABOVE_TT` γ̇_tt), where a transition into a cell lying along the
flow shows.
"""
from __future__ import annotations

import datetime as _dt
import json
import math
from pathlib import Path

import numpy as np

from pipeline import __version__
from pipeline.cache.keys import sha256_file
from pipeline.calibration.family_file import read_family
from pipeline.experiments.cell_space import FamilyCellModel
from pipeline.experiments.inference import INFERENCE_ACCURACY
from pipeline.experiments.predictions import tank_treading_of_models, threshold_stresses
from pipeline.outputs import atomic_path
from pipeline.resources import shipped_family_file

__all__ = ["CELL_SCHEMA", "KEPT_SAMPLES", "ABOVE_TT", "CellFileError", "write_cell_file", "read_cell_file",
           "cell_model", "cell_thresholds"]

CELL_SCHEMA = "rbcshear.cell"
CELL_SCHEMA_VERSION = 1
KEPT_SAMPLES = 400
QUANTILE_LEVELS = (2.5, 16.0, 50.0, 84.0, 97.5)
#: the shear rate, relative to γ̇_tt, at which the tank-treading inclination is reported
ABOVE_TT = 1.1


class CellFileError(ValueError):
    """A cell file that cannot be used (the message names the file and why)."""


def _clean(v):
    if isinstance(v, dict):
        return {str(k): _clean(x) for k, x in v.items() if not str(k).startswith("_")}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    if isinstance(v, (np.floating, float)):
        return float(v) if math.isfinite(float(v)) else None
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, np.ndarray):
        return _clean(v.tolist())
    return v


def write_cell_file(path, result: dict, command: str = "") -> Path:
    """Write the cell file of an inference ``result`` (from
    :func:`~pipeline.experiments.population_inference.infer_population`) atomically."""
    objs = result["_objects"]
    post, run = objs["posterior"], objs["run"]
    chain = run["chain"]
    rng = np.random.default_rng(0)
    keep = chain if chain.shape[0] <= KEPT_SAMPLES else chain[rng.choice(chain.shape[0], KEPT_SAMPLES, replace=False)]
    family = Path(result["family"])
    doc = {"schema": CELL_SCHEMA, "schema_version": CELL_SCHEMA_VERSION,
           "created_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
           "rbcshear_version": __version__, "command": command,
           "family": {"path": str(family.resolve()), "sha256": sha256_file(family)},
           "data": [{"path": str(Path(p).resolve()), "sha256": sha256_file(p)} for p in result["data"]],
           "fit": result["fit"], "base_cell": result["base_cell"], "base_coordinates": dict(post.model.base),
           "potential": result["potential"],
           "posterior": {k: result[k] for k in ("parameters", "spreads", "noise", "donor_offsets", "correlation",
                                                "sampler", "notes") if k in result},
           "quantities": post.quantities, "donor_quantities": post.donor_quantities,
           "posterior_samples": {"labels": post.labels(), "values": keep.tolist()},
           "units": {"eta_mb": "N*s/m", "kappa": "pN*um", "mu": "pN/um", "eta_in": "mPa*s", "sfs": "1",
                     "v_star": "1", "spreads": "sd in the sampling coordinate (ln p; sfs: fraction disc->roundest)"}}
    path = Path(path)
    with atomic_path(path) as tmp:
        Path(tmp).write_text(json.dumps(_clean(doc), indent=1), encoding="utf-8")
    return path


def read_cell_file(path) -> dict:
    """The cell file at ``path``; CellFileError (one line) for a missing, unreadable or
    foreign file, or another schema version."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise CellFileError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CellFileError(f"{path}: not a readable JSON cell file ({exc})") from None
    if not isinstance(doc, dict) or doc.get("schema") != CELL_SCHEMA:
        raise CellFileError(f"{path}: not a cell file (schema {doc.get('schema') if isinstance(doc, dict) else None!r}; "
                            f"written by rbcshear infer --out CELL.json)")
    if doc.get("schema_version") != CELL_SCHEMA_VERSION:
        raise CellFileError(f"{path}: cell file version {doc.get('schema_version')!r}; this rbcshear reads "
                            f"{CELL_SCHEMA_VERSION}")
    for key in ("fit", "base_coordinates", "posterior_samples", "family"):
        if key not in doc:
            raise CellFileError(f"{path}: the cell file lacks {key!r}")
    return doc


def _family_of(doc, path):
    fpath = Path(doc["family"]["path"])
    candidates = [fpath, shipped_family_file()]
    for c in candidates:
        if c.is_file() and sha256_file(c) == doc["family"]["sha256"]:
            return read_family(c)
    raise CellFileError(f"{path}: its family file {fpath} is missing or changed (SHA-256 "
                        f"{doc['family']['sha256'][:12]}...), and the shipped family is another")


def cell_model(doc, path="cell file"):
    """(FamilyCellModel, names, samples (n, ndim), layout) of a cell file."""
    model = FamilyCellModel(_family_of(doc, path), doc["base_coordinates"], doc.get("potential", "F0"))
    samples = np.asarray(doc["posterior_samples"]["values"], dtype=float)
    k = len(doc["fit"])
    if samples.ndim != 2 or samples.shape[1] < 2 * k or samples.shape[0] < 2:
        raise CellFileError(f"{path}: posterior_samples has shape {samples.shape}; needs >= 2 rows of >= {2 * k} values")
    return model, tuple(doc["fit"]), samples


def _predictive_cells(samples, k, draws, seed):
    rng = np.random.default_rng(seed)
    pick = samples[rng.integers(0, samples.shape[0], int(draws))]
    xbar, spread = pick[:, :k], pick[:, k:2 * k]
    return xbar + spread * rng.standard_normal(xbar.shape)


def _clip(model, names, X):
    lo = np.array([model.coordinate_bounds(n)[0] for n in names])
    hi = np.array([model.coordinate_bounds(n)[1] for n in names])
    return np.clip(X, lo, hi), int(np.sum(np.any((X < lo) | (X > hi), axis=1)))


def cell_thresholds(doc, outer_viscosities_mpas, draws: int = 24, seed: int = 0, tol: float = 1e-4,
                    workers=None, progress=None, path="cell file") -> dict:
    """Threshold stresses of the cell file's population at each η0 (see the module doc).
    JSON keys per η0 (lists): ``tau_tb_Pa``, ``tau_tt_Pa`` (the median cell),
    ``tau_tb_Pa_interval95``, ``tau_tt_Pa_interval95`` (the predictive draws'
    2.5–97.5 %), ``tau_tb_Pa_quantiles``, ``tau_tt_Pa_quantiles`` (the draws' 2.5, 16,
    50, 84, 97.5 %: the population's distribution), ``theta_above_tt_deg`` (the median cell at ABOVE_TT γ̇_tt),
    ``no_transition_fraction_tb/tt`` (draws without such a transition)."""
    model, names, samples = cell_model(doc, path)
    k = len(names)
    etas = [float(e) for e in outer_viscosities_mpas]
    median_x = np.median(samples[:, :k], axis=0)
    cells = np.vstack([median_x[None, :], _predictive_cells(samples, k, draws, seed)])
    cells, clipped = _clip(model, names, cells)
    res, failures = [], []
    for i, x in enumerate(cells):
        v = model.values(names, x)
        try:
            res.append(threshold_stresses(model.coefficients(v), etas, model.cell(v), model.potential, tol=tol,
                                          workers=workers))
        except (RuntimeError, ValueError, ArithmeticError) as exc:
            # a drawn cell whose integration fails (its coefficients extrapolated where the
            # Keller-Skalak factors are singular) is counted and named, not fatal
            if i == 0:
                raise CellFileError(f"{path}: the median cell's threshold search failed: "
                                    f"{str(exc).splitlines()[0][:300]}") from None
            failures.append({"cell": model.physical(v), "reason": str(exc).splitlines()[0][:300]})
        if progress is not None:
            progress(i + 1, len(cells))
    med = res[0]
    out = {"outer_viscosity_mpas": etas, "tau_tb_Pa": med["tau_tb_Pa"], "tau_tt_Pa": med["tau_tt_Pa"],
           "shear_rate_tb_per_s": med["shear_rate_tb_per_s"], "shear_rate_tt_per_s": med["shear_rate_tt_per_s"]}
    for kind in ("tb", "tt"):
        iv, none, qs = [], [], []
        for j in range(len(etas)):
            vals = np.array([r[f"tau_{kind}_Pa"][j] for r in res[1:] if r[f"tau_{kind}_Pa"][j] is not None], dtype=float)
            none.append(1.0 - vals.size / max(len(res) - 1, 1))     # of the draws whose search ran
            iv.append([float(np.percentile(vals, 2.5)), float(np.percentile(vals, 97.5))] if vals.size >= 2 else None)
            qs.append([float(q) for q in np.percentile(vals, QUANTILE_LEVELS)] if vals.size >= 2 else None)
        out[f"tau_{kind}_Pa_interval95"] = iv
        out[f"tau_{kind}_Pa_quantiles"] = qs
        out[f"no_transition_fraction_{kind}"] = none
    # the median cell's inclination just above tau_tt
    vmed = model.values(names, cells[0])
    theta = []
    for j, e in enumerate(etas):
        g = med["shear_rate_tt_per_s"][j]
        if g is None:
            theta.append(None)
            continue
        r = tank_treading_of_models([model.model(vmed, e, ABOVE_TT * g)], np.array([ABOVE_TT * g]), INFERENCE_ACCURACY)
        t = r["theta_mean_deg"][0]
        theta.append(float(t) if t is not None and math.isfinite(t) else None)
    out["theta_above_tt_deg"] = theta
    out["median_cell"] = model.physical(vmed)
    out["quantile_levels"] = list(QUANTILE_LEVELS)
    out["draws"] = int(draws)
    out["draws_clipped_to_family"] = clipped
    out["draws_failed"] = failures
    out["units"] = {"outer_viscosity_mpas": "mPa*s", "tau_tb_Pa": "Pa", "tau_tt_Pa": "Pa",
                    "tau_tt_Pa_interval95": "Pa", "tau_tb_Pa_interval95": "Pa", "theta_above_tt_deg": "deg",
                    "shear_rate_tt_per_s": "1/s", "shear_rate_tb_per_s": "1/s"}
    out["interval_meaning"] = ("2.5-97.5 % of the thresholds of cells drawn from the posterior predictive "
                               "(parameter uncertainty and the cell-to-cell and donor spreads); the donor "
                               "offset and the noise of the inclination do not enter thresholds")
    return out
