"""Populations through the classifying surrogate (issue 21 item 4): prints a Markdown table.

    .venv/bin/python benchmarks/bench_population_family.py [--cells 1000] [--eta0 23.9] [--direct 12]

Rows: the family population with the default spread (μ, κ, V*, η_in, η_mb: four search
coordinates), with the stress-free shape spread too (five), and the fixed-set population
with its default spread (η_in, η_mb/η_in, barrier; V* and μ exact) — each at η0, 1000
cells, on all cores, after a warm-up that compiles the kernels. Beside each, the
alternative a user would otherwise pick: a direct search of every cell (both transitions),
estimated from ``--direct`` cells of the same population searched directly on the same
cores (their median time × cells), and the ratio. The machine and its load are printed.
"""
from __future__ import annotations

import argparse
import time

from machine import describe  # benchmarks/machine.py

from pipeline.calibration.family_file import read_family
from pipeline.experiments.cell import CellParameters
from pipeline.experiments.cell_space import FamilyCellModel
from pipeline.experiments.family_population import (DEFAULT_FAMILY_SPREAD, FamilySearches,
                                                    family_population_thresholds, sample_family_population,
                                                    search_coordinates)
from pipeline.experiments.population import DEFAULT_SPREAD, population_thresholds, sample_population
from pipeline.experiments.predictions import search_transitions
from pipeline.experiments.runners import LocalRunner
from pipeline.resources import shipped_family_file
from reduced_model.coefficients import FIXED_FITS
from reduced_model.cycle_functions import MapSettings


def _direct_family(pop, eta0, k):
    """Wall seconds per cell of a direct search of both transitions (k cells in the pool)."""
    s = FamilySearches(pop.model, LocalRunner(), eta0, 1e-5, MapSettings())
    c = search_coordinates(pop, eta0)
    cells = [{n: float(v[i]) for n, v in c.items()} for i in range(len(pop) - k, len(pop))]
    t = time.perf_counter()
    s.run(cells, "TB", also="TT")
    return (time.perf_counter() - t) / k


def _direct_fixed(pop, eta0, k):
    tasks = [(pop.cell(i).model(FIXED_FITS, eta0), kind) for i in range(len(pop) - k, len(pop)) for kind in ("TB", "TT")]
    t = time.perf_counter()
    search_transitions(tasks, 1e-5, MapSettings())
    return (time.perf_counter() - t) / k


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, default=1000)
    ap.add_argument("--eta0", type=float, default=23.9)
    ap.add_argument("--direct", type=int, default=12)
    a = ap.parse_args()
    fam = read_family(shipped_family_file())
    warm = sample_family_population(FamilyCellModel(fam), {}, 2, seed=0)
    family_population_thresholds(warm, a.eta0)                    # compiles the kernels
    print(f"machine: {describe()}\n")
    print(f"| population at η0 = {a.eta0:g} mPa·s, {a.cells} cells | search coordinates | searches | "
          f"wall (s) | largest checked error | direct search of every cell (s, estimated) | ratio |")
    print("|---|---|---|---|---|---|---|")
    rows = [("family, default spread", "family", dict(DEFAULT_FAMILY_SPREAD)),
            ("family, default spread and sfs = 0.3", "family", dict(DEFAULT_FAMILY_SPREAD, sfs=0.3)),
            ("fixed fits, default spread", "fixed", dict(DEFAULT_SPREAD))]
    for name, kind, spread in rows:
        if kind == "family":
            pop = sample_family_population(FamilyCellModel(fam), spread, a.cells, seed=0)
            t = time.perf_counter()
            res = family_population_thresholds(pop, a.eta0)
            wall = time.perf_counter() - t
            s = res["surrogate"]
            per = _direct_family(pop, a.eta0, a.direct)
            dims, err = len(s["dimensions"]), s["max_relative_error_checked"]
        else:
            pop = sample_population(CellParameters(), spread, a.cells, "lognormal", 0)
            t = time.perf_counter()
            res = population_thresholds(FIXED_FITS, a.eta0, pop, "F0", 1e-5)
            wall = time.perf_counter() - t
            s = res["surrogate"]
            per = _direct_fixed(pop, a.eta0, a.direct)
            dims = len(s["dimensions"])
            errs = [v["max_relative_error_checked"] for v in s.get("classified", {}).values()]
            errs += [s["max_relative_error_checked"] or 0.0]
            err = max(errs)
        direct = per * a.cells
        print(f"| {name} | {dims} | {s['searches']} | {wall:.1f} | {err:.2%} | {direct:.0f} | {direct / wall:.1f}× |")
    print(f"\n(load average after: {describe().rsplit('load average', 1)[1].strip()})")


if __name__ == "__main__":
    main()
