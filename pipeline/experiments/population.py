"""Populations of cells: cells drawn from stated distributions of their parameters, and the
distributions of their threshold stresses and tank-treading quantities (docs/experiments.md §5).

**Sampling** (:func:`sample_population`). Each parameter of :class:`CellParameters` named
in the spread (mu, eta_in, eta_mb_ratio, v_star, barrier) is drawn around the given cell
with the stated *relative* standard deviation s: ``lognormal`` (default) X = X0 exp(σZ)
with σ² = ln(1 + s²) (median X0, sd/mean = s); ``normal`` X = X0 (1 + sZ), truncated at
zero (non-positive draws are drawn again, and counted), refused for s > 0.5. All five
parameters are drawn from one generator in a fixed order, so a parameter's values depend
only on the seed, not on which other parameters are spread.

**Thresholds through a surrogate** (:func:`population_thresholds`). A search costs about
1.3 CPU-seconds; 1000 cells would take ≈ 20 minutes on two cores. But of a cell's
parameters only η_in* = η_in/η0, η_mb/η_in and the barrier scale need searches:

- μ sets the units only: γ̇* does not depend on it, τ = γ̇* μ/R0 (exact);
- V* enters the reduced model only through γ̇* V* (the barrier term 1/(γ̇* V*) of the
  phase equation and A0/γ̇* ∝ 1/(γ̇* V*) of the shape equation, spec 1.3), so
  γ̇*(V*) = γ̇*(V0) V0/V* (exact; the direct checks confirm it to the search tolerance).

log γ̇*_tb and log γ̇*_tt are interpolated over the box the samples span in the
dimensions that vary (coordinates: :data:`LOG_COORDINATE`) by a Smolyak sparse grid of
Chebyshev–Lobatto nodes (:mod:`pipeline.experiments.surrogate`; level 2: 5 nodes along
each axis, 25 nodes in three dimensions) through direct searches at its nodes.

Its error is **measured**: the given cell and ``check_samples`` random cells are searched
directly. The error at any cell is estimated as ρ |S − S'| (:class:`_Fit`: S' one level
coarser, ρ calibrated at the checked cells); a cell whose estimate exceeds
``refine_factor`` × tol is searched directly, and the grid is refined one level (within
``max_nodes``) while that would cost more searches than the new nodes. Where a node (or a
checked cell) has no such transition — the viscous cell that never tank-treads — a
polynomial cannot represent it, and that transition is searched directly for every cell.
"""
from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np

from pipeline import units as U
from pipeline.experiments.cell import CellParameters
from pipeline.experiments.classified_surrogate import SURROGATE_RTOL, classified_transition, transition_branch
from pipeline.experiments.predictions import search_status
from pipeline.experiments.runners import LocalRunner
from pipeline.experiments.spread_syntax import parse_named_sds
from pipeline.experiments.surrogate import SparseChebyshev
from reduced_model.presets import sweep_accuracy_preset
from reduced_model.cycle_functions import MapSettings

#: spread names → CellParameters fields
SPREAD_PARAMETERS = {"mu": "shear_modulus_n_per_m", "eta_in": "inner_viscosity_mpas",
                     "eta_mb_ratio": "membrane_viscosity_ratio", "v_star": "reduced_volume",
                     "barrier": "barrier_scale"}
DEFAULT_SPREAD = {"mu": 0.2, "eta_in": 0.3, "eta_mb_ratio": 0.2, "v_star": 0.05, "barrier": 0.3}
DISTRIBUTIONS = ("lognormal", "normal")
#: the largest relative spread of a normal distribution (beyond it > 2.3 % of the draws are ≤ 0)
MAX_NORMAL_SPREAD = 0.5
QUANTILE_LEVELS = (2.5, 16.0, 50.0, 84.0, 97.5)
#: the parameters the transition searches depend on (μ and V* enter by exact scalings)
SEARCH_DIMENSIONS = ("eta_in", "eta_mb_ratio", "barrier")
KINDS = ("TB", "TT")


#: what a fixed-set population refuses, and why (they change the calibration)
_NEEDS_FAMILY = {
    "kappa": "--spread kappa: κ changes F1 and F2 only through a new calibration: give --coefficients family "
             "(each cell's coefficients from the calibration family)",
    "sfs": "--spread sfs: the stress-free shape changes the calibration: give --coefficients family"}
_NEEDS_FAMILY["κ"] = _NEEDS_FAMILY["kappa"]


def parse_spread(text) -> dict:
    """'mu=0.2,eta_in=0.3,...' → {name: relative sd}; names not given have no spread.
    ValueError (one line) for an unknown name, ``kappa`` or ``sfs`` (they need a family),
    a repeated name or a value that is not a finite number >= 0."""
    return parse_named_sds(text, SPREAD_PARAMETERS, _NEEDS_FAMILY, "REL, relative standard deviations",
                           "a relative standard deviation")


@dataclass
class Population:
    """Sampled cells: ``values[name]`` (n,) for every spread name (physical units of
    :class:`CellParameters`), around ``base``; ``redrawn[name]``: non-positive normal
    draws drawn again."""

    base: CellParameters
    spread: dict
    distribution: str
    seed: int
    values: dict
    redrawn: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return int(next(iter(self.values.values())).size)

    def cell(self, i: int) -> CellParameters:
        return dataclasses.replace(self.base, **{SPREAD_PARAMETERS[k]: float(v[i]) for k, v in self.values.items()})

    def quantiles(self) -> dict:
        """The sampled parameters' quantiles (QUANTILE_LEVELS), by spread name."""
        return {k: np.percentile(v, QUANTILE_LEVELS).tolist() for k, v in self.values.items()}


def sample_population(base: CellParameters, spread: dict, n: int, distribution: str = "lognormal",
                      seed: int = 0) -> Population:
    """``n`` cells around ``base`` with the relative spreads ``spread`` (see module doc)."""
    if distribution not in DISTRIBUTIONS:
        raise ValueError(f"--distribution {distribution!r}: accepted: {', '.join(DISTRIBUTIONS)}")
    if int(n) != n or n < 1:
        raise ValueError(f"--samples {n}: must be a positive integer")
    n = int(n)
    rng = np.random.default_rng(seed)
    z = rng.standard_normal((len(SPREAD_PARAMETERS), n))
    values, redrawn = {}, {}
    for row, (name, attr) in enumerate(SPREAD_PARAMETERS.items()):
        x0, s = float(getattr(base, attr)), float(spread.get(name, 0.0))
        if distribution == "lognormal":
            values[name] = x0 * np.exp(math.sqrt(math.log1p(s * s)) * z[row])
            continue
        if s > MAX_NORMAL_SPREAD:
            raise ValueError(f"--spread {name}={s:g}: a normal distribution with a relative sd above "
                             f"{MAX_NORMAL_SPREAD:g} puts more than 2.3 % of the cells at values <= 0; "
                             f"use --distribution lognormal")
        x = x0 * (1.0 + s * z[row])
        bad = x <= 0
        redrawn[name] = int(bad.sum())
        while bad.any():   # truncated at zero: draw the non-positive ones again
            x[bad] = x0 * (1.0 + s * rng.standard_normal(int(bad.sum())))
            bad = x <= 0
        values[name] = x
    return Population(base, dict(spread), distribution, seed, values, redrawn)


def distribution_summary(values, bins: int = 30, log: bool = False) -> dict:
    """Quantiles (QUANTILE_LEVELS, %) and a histogram (counts, bin edges; log-spaced edges
    when ``log``) of the finite values; ``missing``: how many are not finite (None)."""
    v = np.asarray(values, dtype=float)
    ok = v[np.isfinite(v)]
    out = {"n": int(ok.size), "missing": int(v.size - ok.size)}
    if ok.size == 0:
        out.update(quantiles=[None] * len(QUANTILE_LEVELS), median=None,
                   histogram={"counts": [], "bin_edges": []})
        return out
    q = np.percentile(ok, QUANTILE_LEVELS)
    lo, hi = float(ok.min()), float(ok.max())
    if hi <= lo:
        edges = np.array([lo, hi]) if hi > 0 else np.array([lo - 0.5, lo + 0.5])
        edges = np.array([lo * (1 - 1e-9), hi * (1 + 1e-9)]) if log and lo > 0 else edges
    elif log and lo > 0:
        edges = np.geomspace(lo, hi, bins + 1)
    else:
        edges = np.linspace(lo, hi, bins + 1)
    counts, edges = np.histogram(ok, bins=edges)
    out.update(quantiles=q.tolist(), median=float(q[2]),
               histogram={"counts": counts.tolist(), "bin_edges": edges.tolist()})
    return out


# --- the surrogate of the searches ----------------------------------------------------
#: the surrogate's coordinate of each search dimension: η_in* and η_mb/η_in linear (γ̇*
#: levels off as η_in* → 0: a logarithm would stretch that plateau), the barrier scale
#: logarithmic (γ̇* ≈ ∝ its power 0.9); the interpolated value is log γ̇*. When both
#: viscosities vary, the first coordinate is the effective viscosity η_in* (1 + w η_mb/η_in)
#: = η_in* + w η_mb*: the cell's dissipation depends on about that sum (w ≈ f3 = 0.73 in the
#: phase equation, 16/23 = 0.70 in the shape equation, spec 1.3), so the two coordinates
#: hardly interact. Any w gives a valid coordinate; this one made the measured error 10×
#: smaller than w = 0 (one-parameter profiles and 12 checked cells at η0 = 50 mPa·s,
#: docs/experiments.md §5).
#: a transition whose sparse grid leaves more than this many cells per node untrusted is
#: classified and interpolated by branch instead (searching them would cost more than nodes)
CLASSIFY_ABOVE = 2
LOG_COORDINATE = {"eta_in": False, "eta_mb_ratio": False, "barrier": True}
EFFECTIVE_VISCOSITY_WEIGHT = 0.73


def _coordinates(values: dict, eta0: float, dims) -> np.ndarray:
    """(n, len(dims)) surrogate coordinates of cells given by their spread values."""
    n = int(next(iter(values.values())).size)
    cols = []
    for d in dims:
        v = values[d] / eta0 if d == "eta_in" else values[d]
        if d == "eta_in" and "eta_mb_ratio" in dims:
            v = v * (1.0 + EFFECTIVE_VISCOSITY_WEIGHT * values["eta_mb_ratio"])
        cols.append(np.log(v) if LOG_COORDINATE[d] else np.asarray(v, dtype=float))
    return np.column_stack(cols) if cols else np.zeros((n, 0))


def _values_of(cell: CellParameters) -> dict:
    return {k: np.array([float(getattr(cell, a))]) for k, a in SPREAD_PARAMETERS.items()}


def _node_cell(base: CellParameters, eta0: float, dims, point) -> CellParameters:
    """The given cell with the search dimensions at a node (μ and V* as given)."""
    value = {d: math.exp(float(u)) if LOG_COORDINATE[d] else float(u) for d, u in zip(dims, point)}
    if "eta_in" in value and "eta_mb_ratio" in value:
        value["eta_in"] /= 1.0 + EFFECTIVE_VISCOSITY_WEIGHT * value["eta_mb_ratio"]
    changes = {SPREAD_PARAMETERS[d]: eta0 * v if d == "eta_in" else v for d, v in value.items()}
    return dataclasses.replace(base, **changes)


def _search_key(cell: CellParameters, eta0: float, kind: str) -> tuple:
    """What a search depends on: η_in*, η_mb/η_in, V*, barrier scale (not μ)."""
    return (cell.inner_viscosity_mpas / eta0, cell.membrane_viscosity_ratio, cell.reduced_volume,
            cell.barrier_scale, kind)


class _Searches:
    """Direct searches of cells at one η0, each computed once (cached by what it depends on)."""

    def __init__(self, runner, coefficients, eta0, potential, tol, settings):
        self.runner, self.coefficients, self.eta0 = runner, coefficients, eta0
        self.potential, self.tol, self.settings = potential, tol, settings
        self.cache, self.branch, self.failed = {}, {}, {}
        self.count = 0

    def run(self, cells_kinds, progress=None, hints=None) -> list:
        """γ̇* (nan where the search found no transition) of each (cell, kind); ``hints``:
        expected γ̇* of each (or None), to bracket the search with."""
        keys = [_search_key(c, self.eta0, k) for c, k in cells_kinds]
        hints = [None] * len(keys) if hints is None else list(hints)
        todo = {}
        for key, (c, k), h in zip(keys, cells_kinds, hints):
            if key not in self.cache and key not in todo:
                todo[key] = (c.model(self.coefficients, self.eta0, potential=self.potential), k, h)
        if todo:
            found = self.runner.searches(list(todo.values()), self.tol, self.settings, progress)
            for key, t in zip(todo, found):
                status = search_status(t)
                self.cache[key] = float(t.shear_rate) if status == "found" else math.nan
                self.branch[key] = transition_branch(t) if status == "found" else -1
                self.failed[key] = status == "failed"
            self.count += len(todo)
        return [self.cache[key] for key in keys]

    def labels(self, cells_kinds) -> tuple[np.ndarray, np.ndarray]:
        """(branch (−1: none), failed?) of searched (cell, kind)s."""
        keys = [_search_key(c, self.eta0, k) for c, k in cells_kinds]
        return np.array([self.branch[k] for k in keys]), np.array([self.failed[k] for k in keys])


def _node_values(searches, grid, base, eta0, dims, extra=(), progress=None):
    """{kind: {node key: log γ̇* (nan: none)}} of every node of ``grid``; the (cell, kind)
    searches ``extra`` run in the same batch (one pool: no core waits for another)."""
    keys = grid.keys()
    cells = [_node_cell(base, eta0, dims, grid.point(k)) for k in keys]
    found = searches.run(list(extra) + [(c, kind) for c in cells for kind in KINDS], progress)[len(extra):]
    return {kind: {key: math.log(found[2 * i + j]) if math.isfinite(found[2 * i + j]) else math.nan
                   for i, key in enumerate(keys)} for j, kind in enumerate(KINDS)}


class _Fit:
    """The surrogate of log γ̇* on a sparse grid, and its error estimate at any cell:
    ρ |S − S'|, with S' the surrogate one level coarser (its nodes are a subset: no new
    search) and ρ the largest ratio, at the checked cells, of the measured error |S −
    direct| beyond 2 tol (what the searches resolve) to |S − S'| (at most 1). Where the
    estimate exceeds ``limit`` (γ̇*) the surrogate is not trusted and the cell is searched
    directly."""

    def __init__(self, grid, logs, limit):
        self.grid, self.logs, self.limit = grid, logs, limit
        self.coarse = grid.coarser()
        self.ratio = {kind: 1.0 for kind in KINDS}

    def values(self, kind, x, scale):
        """(γ̇* of the surrogate, |S − S'| in γ̇*) at the coordinates x, V* scale factors."""
        g = np.exp(self.grid(self.logs[kind], x)) * scale
        return g, np.abs(g - np.exp(self.coarse(self.logs[kind], x)) * scale)

    def calibrate(self, kind, x, scale, direct, tol) -> None:
        """ρ from the checked cells: the measured error beyond what two searches to ``tol``
        resolve (a node's and the check's), over |S − S'| there."""
        g, change = self.values(kind, x, scale)
        ok = np.isfinite(direct) & (change > 0)
        if np.all(np.isfinite(g)) and ok.any():
            excess = np.maximum(np.abs(g[ok] - direct[ok]) - 2.0 * tol, 0.0)
            self.ratio[kind] = float(min(1.0, np.max(excess / change[ok])))

    def predict(self, kind, x, scale):
        """(γ̇* of the surrogate, trusted?) at the coordinates x."""
        g, change = self.values(kind, x, scale)
        return g, self.ratio[kind] * change <= self.limit


def _surrogate(searches, pop, eta0, level, max_nodes, check_samples, refine_factor, progress):
    """Build and check the surrogate (see module doc): (fit, dims, checks, record)."""
    dims = [d for d in SEARCH_DIMENSIONS if pop.spread.get(d, 0.0) > 0]
    x = _coordinates(pop.values, eta0, dims)
    dims = [d for i, d in enumerate(dims) if x[:, i].max() > x[:, i].min()]   # one sample: none vary
    x = _coordinates(pop.values, eta0, dims)
    grid = SparseChebyshev(x.min(axis=0), x.max(axis=0), [int(level)] * len(dims))
    exact = not dims and not pop.spread.get("v_star", 0.0) > 0
    rng = np.random.default_rng([int(pop.seed), 1])
    picks = [] if exact else sorted(rng.choice(len(pop), min(int(check_samples), len(pop)), replace=False).tolist())
    check_cells = [pop.base] + [pop.cell(i) for i in picks]
    x_checks = np.vstack([_coordinates(_values_of(pop.base), eta0, dims)] + [x[i:i + 1] for i in picks])
    scale_checks = np.array([pop.base.reduced_volume / c.reduced_volume for c in check_cells])
    scale = pop.base.reduced_volume / pop.values["v_star"]
    extra = [(c, k) for k in KINDS for c in check_cells]
    limit = refine_factor * searches.tol
    logs = _node_values(searches, grid, pop.base, eta0, dims, extra, progress)
    found = searches.run(extra)
    direct = {k: np.array(found[j * len(check_cells):(j + 1) * len(check_cells)]) for j, k in enumerate(KINDS)}
    refinements = []
    while True:
        fit = _Fit(grid, logs, limit)
        untrusted = 0
        for kind in KINDS:
            fit.calibrate(kind, x_checks, scale_checks, direct[kind], searches.tol)
            count = int(np.count_nonzero(~fit.predict(kind, x, scale)[1]))
            # a transition the polynomial misses at most cells is classified instead
            # (population_thresholds): refining for it would not help
            untrusted += count if count <= CLASSIFY_ABOVE * grid.size else 0
        finer = grid.refined_all() if grid.dims else grid
        # refine while the cells to search directly cost more searches than the new nodes
        if not grid.dims or untrusted <= 2 * (finer.size - grid.size):
            break
        if finer.size > max_nodes:
            refinements.append(f"not refined further: level + 1 would make {finer.size} nodes > max_nodes {max_nodes}")
            break
        refinements.append(f"{untrusted} cell searches untrusted: refined to {finer.size} nodes, "
                           f"{dict(zip(dims, finer.counts))} on the axes")
        grid = finer
        logs = _node_values(searches, grid, pop.base, eta0, dims, progress=progress)
    checks = {k: fit.predict(k, x_checks, scale_checks) + (direct[k],) for k in KINDS}
    # no answer without its warrant: a surrogate that misses a checked cell, where it calls
    # itself trusted, by more than its trust limit is not used for any cell of that kind
    missed = {}
    for kind in KINDS:
        g, trusted, d = checks[kind]
        ok = trusted & np.isfinite(d) & np.isfinite(g)
        if ok.any():
            worst = float(np.max(np.abs(g[ok] - d[ok])))
            if worst > limit:
                missed[kind] = worst
    record = _record(fit, dims, checks, exact, picks, refinements, searches.tol, missed)
    record["checked_cells"] = list(picks)
    return fit, dims, checks, record


def _record(fit, dims, checks, exact, picks, refinements, tol, missed=None) -> dict:
    """The surrogate's JSON record: nodes, bounds, method per kind and its measured error
    (of the values used: the surrogate where trusted, the direct search elsewhere)."""
    grid = fit.grid
    method, notes, rel, raw, err = {}, {}, {}, {}, {}
    for kind in KINDS:
        g, trusted, d = checks[kind]
        node_missing = sum(1 for v in fit.logs[kind].values() if not math.isfinite(v))
        check_missing = int(np.count_nonzero(~np.isfinite(d)))
        if node_missing or check_missing:
            method[kind] = "classified"
            notes[kind] = (f"{node_missing} of {grid.size} nodes and {check_missing} of {len(d)} checked "
                           f"cells have no {kind} transition: classified, then interpolated "
                           f"(pipeline.experiments.classified_surrogate)")
            continue
        if kind in (missed or {}):
            method[kind] = "direct"
            notes[kind] = (f"the surrogate missed a checked cell by {missed[kind]:.3g} in γ̇* > its trust limit "
                           f"{fit.limit:.3g}: every cell searched directly")
            trusted = np.zeros_like(trusted)
        else:
            method[kind] = "exact" if exact else "surrogate"
        used = np.where(trusted, g, d)
        rel[kind] = (np.abs(used - d) / d).tolist()
        raw[kind] = (np.abs(g - d) / d).tolist()
        err[kind] = float(np.max(np.abs(used - d)))
    names = {"eta_in": "η_in* = η_in/η0", "eta_mb_ratio": "η_mb/η_in", "barrier": "barrier scale (× F2)"}
    if "eta_in" in dims and "eta_mb_ratio" in dims:
        names["eta_in"] = f"η_in* (1 + {EFFECTIVE_VISCOSITY_WEIGHT:g} η_mb/η_in)"
    coordinate = {d: ("log " if LOG_COORDINATE[d] else "") + names[d] for d in dims}
    bounds = {d: [float(math.exp(a)), float(math.exp(b))] if LOG_COORDINATE[d] else [float(a), float(b)]
              for d, a, b in zip(dims, grid.lo, grid.hi)}
    return {"kind": "Smolyak sparse grid of Chebyshev–Lobatto nodes, interpolating log γ̇*",
            "dimensions": list(dims), "coordinates": coordinate, "bounds": bounds,
            "nodes": dict(zip(dims, grid.counts)), "node_count": grid.size,
            "method": method, "notes": notes, "checked_samples": 0 if exact else len(checks[KINDS[0]][0]),
            "checked_random_samples": list(picks), "max_relative_error_checked": max(
                (max(v) for v in rel.values()), default=None),
            "max_abs_error_checked": err, "relative_error_checked": rel,
            "surrogate_relative_error_checked": raw, "trust_limit": fit.limit,
            "error_ratio": fit.ratio,
            "trust_rule": "a cell is searched directly where its estimated error error_ratio × |S − S'| "
                          "exceeds trust_limit (γ̇*); S' is the surrogate one level coarser, error_ratio "
                          "the largest (measured error − 2 tol)/|S − S'| at the checked cells",
            "tolerance": tol, "refinements": refinements}


def _classified(searches, grid, pop, eta0, dims, x, kind, checks, max_nodes, progress):
    """γ̇* at V0 of every cell for a transition that some nodes lack: the sparse grid's nodes
    (searched already) seed :func:`~pipeline.experiments.classified_surrogate.classified_transition`
    in the unit cube of the grid's box; (values, its record)."""
    lo, hi = np.asarray(grid.lo, dtype=float), np.asarray(grid.hi, dtype=float)
    span = np.where(hi > lo, hi - lo, 1.0)
    z_cells = (x - lo) / span
    node_z = [(np.asarray(grid.point(k), dtype=float) - lo) / span for k in grid.keys()]

    def search(Z, hints=None):
        tasks = [(_node_cell(pop.base, eta0, dims, lo + np.asarray(r) * span), kind) for r in Z]
        g = np.array(searches.run(tasks, progress, hints), dtype=float)
        label, failed = searches.labels(tasks)
        return g, label, failed

    return classified_transition(z_cells, search, node_z, checks, SURROGATE_RTOL, max_nodes=max(max_nodes, 2 * len(node_z)),
                                 seed=int(pop.seed))


def population_thresholds(coefficients, outer_viscosity_mpas: float, pop: Population, potential: str = "F0",
                          tol: float = 1e-5, settings: MapSettings = MapSettings(), runner=None, level: int = 2,
                          max_nodes: int = 80, check_samples: int = 4, refine_factor: float = 10.0,
                          progress=None) -> dict:
    """τ_tb, τ_tt (Pa) and γ̇_tb, γ̇_tt (s⁻¹) of every cell of ``pop`` in a medium of
    viscosity η0 (mPa·s), through the checked surrogate (module doc): their summaries
    (:func:`distribution_summary`), the given cell's direct values (``single_cell``), the
    surrogate's record, and the values per cell (``per_sample``, arrays; nan: none)."""
    t0 = time.perf_counter()
    eta0 = float(outer_viscosity_mpas)
    searches = _Searches(runner or LocalRunner(), coefficients, eta0, potential, tol, settings)
    fit, dims, checks, record = _surrogate(searches, pop, eta0, level, max_nodes, check_samples,
                                           refine_factor, progress)
    x = _coordinates(pop.values, eta0, dims)
    scale = pop.base.reduced_volume / pop.values["v_star"]      # γ̇*(V*) = γ̇*(V0) V0/V*
    stress = pop.values["mu"] / U.R0_M                           # μ/R0 (Pa) of each cell
    out = {"outer_viscosity_mpas": eta0, "single_cell": {}, "per_sample": {}}
    base_stress = pop.base.stress_unit_pa()
    record["direct_cells"] = {}
    for kind in KINDS:
        k = kind.lower()
        if record["method"][kind] == "direct":
            g, trusted = np.full(len(pop), np.nan), np.zeros(len(pop), dtype=bool)
        elif record["method"][kind] != "classified":
            g, trusted = fit.predict(kind, x, scale)
            g, trusted = np.array(g, dtype=float), np.array(trusted, dtype=bool)
            trusted[record["checked_cells"]] = False     # searched already: the direct value (no new search)
            untrusted = int(np.count_nonzero(~trusted))
            if untrusted > CLASSIFY_ABOVE * fit.grid.size:
                # a polynomial cannot follow this transition over the box (it ends at a pole,
                # or jumps): classify its branches instead of searching every cell
                record["method"][kind] = "classified"
                record["notes"][kind] = (f"{untrusted} cells untrusted by the sparse grid (its error estimate "
                                         f"above the trust limit): classified, then interpolated "
                                         f"(pipeline.experiments.classified_surrogate)")
        if record["method"][kind] == "classified":
            g, rec = _classified(searches, fit.grid, pop, eta0, dims, x, kind, record["checked_cells"], max_nodes,
                                 progress)
            record.setdefault("classified", {})[kind] = rec
            g = g * scale
            trusted = np.ones(len(pop), dtype=bool)
            record["direct_cells"][kind] = rec["direct_cells"]
        todo = np.flatnonzero(~trusted)
        if todo.size:
            g[todo] = searches.run([(pop.cell(int(i)), kind) for i in todo], progress)
        record["direct_cells"].setdefault(kind, int(todo.size))
        tau = g * stress
        out["per_sample"].update({f"reduced_shear_rate_{k}": g, f"tau_{k}_Pa": tau})
        out[f"tau_{k}_Pa"] = distribution_summary(tau, log=True)
        out[f"shear_rate_{k}_per_s"] = distribution_summary(tau / (eta0 * 1e-3), log=True)
        g0 = float(checks[kind][2][0])
        out["single_cell"].update({f"reduced_shear_rate_{k}": g0 if math.isfinite(g0) else None,
                                   f"tau_{k}_Pa": g0 * base_stress if math.isfinite(g0) else None,
                                   f"shear_rate_{k}_per_s": g0 * base_stress / (eta0 * 1e-3)
                                   if math.isfinite(g0) else None})
    record.update(searches=searches.count, seconds=time.perf_counter() - t0)
    out["surrogate"] = record
    return out


def population_tank_treading(coefficients, outer_viscosity_mpas: float, pop: Population, shear_rates_per_s,
                             potential: str = "F0", accuracy=None, runner=None) -> list[dict]:
    """At each shear rate γ̇ (s⁻¹): the summaries of f/γ̇ (revolutions per unit strain),
    ⟨θ⟩ and the swinging amplitude (deg) over the cells that tank-tread, and the count of
    each regime. One parallel sweep of every cell at every rate (μ enters through
    γ̇* = γ̇ η0 R0/μ), by default with the sweep preset "standard" (early stop)."""
    eta0 = float(outer_viscosity_mpas)
    rates = [float(g) for g in shear_rates_per_s]
    if not rates:
        return []
    accuracy = accuracy or sweep_accuracy_preset("standard")
    cells = [pop.cell(i) for i in range(len(pop))]
    models = [c.model(coefficients, eta0, c.reduced_shear_rate(g, eta0), potential) for g in rates for c in cells]
    res = (runner or LocalRunner()).tank_treading(models, np.repeat(rates, len(cells)), accuracy)
    return tank_treading_summaries(res, rates, len(cells))


def tank_treading_summaries(res: dict, rates, n: int) -> list[dict]:
    """Per shear rate, the summaries of a sweep of n cells at each rate (``res``: the
    runner's tank_treading result, rate-major): f/γ̇, ⟨θ⟩, the swing (deg, peak to peak),
    the median γ̇* and the count of each regime."""
    out = []
    for r, g in enumerate(rates):
        part = slice(r * n, (r + 1) * n)
        regimes = res["regime"][part]
        out.append({"shear_rate_per_s": g,
                    "reduced_shear_rate_median": float(np.median(res["reduced_shear_rate"][part])),
                    "f_over_shear_rate": distribution_summary(res["f_over_shear_rate"][part]),
                    "theta_mean_deg": distribution_summary(res["theta_mean_deg"][part]),
                    "theta_amplitude_deg": distribution_summary(res["theta_amplitude_deg"][part]),
                    "regimes": {name: regimes.count(name) for name in sorted(set(regimes))}})
    return out


__all__ = ["Population", "parse_spread", "sample_population", "distribution_summary",
           "population_thresholds", "population_tank_treading", "tank_treading_summaries", "SPREAD_PARAMETERS", "DEFAULT_SPREAD",
           "DISTRIBUTIONS", "QUANTILE_LEVELS", "SEARCH_DIMENSIONS", "MAX_NORMAL_SPREAD", "KINDS",
           "LOG_COORDINATE", "EFFECTIVE_VISCOSITY_WEIGHT"]
