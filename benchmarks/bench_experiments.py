"""Speed of the experiment-facing predictions (issue 12): the threshold stresses at four
η0 serially and in a thread pool (the section-map kernels release the GIL), a population
of 1000 cells through the surrogate (target: under a minute on two cores), the
surrogate's measured error, and the tank-treading sweep of the population.

    .venv/bin/python benchmarks/bench_experiments.py            # everything (~3 min)
    .venv/bin/python benchmarks/bench_experiments.py --quick    # 200 cells, coarse tol
    .venv/bin/python benchmarks/bench_experiments.py --json results.json

Prints a Markdown table. Times are wall times after compilation (every kernel runs once
first), with the process's CPU time beside them: on a machine other work shares, CPU time
÷ wall time shows how many cores the run actually had. The machine and its load are
printed before and after.

Problems: thresholds of the fixed fits, F0, η_in = 10 mPa·s at η0 = 10, 25, 50, 100 mPa·s,
tol 1e-6 (the `rbcshear thresholds` default); population at η0 = 50 mPa·s with the default
spread (mu=0.2, eta_in=0.3, eta_mb_ratio=0.2, v_star=0.05, barrier=0.3, lognormal, seed 0),
tol 1e-5 (the `rbcshear population` default), 4 random checked cells besides the given one;
its tank-treading quantities at γ̇ = 32 s⁻¹.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from machine import describe  # noqa: E402

from pipeline.experiments.cell import CellParameters  # noqa: E402
from pipeline.experiments.population import (DEFAULT_SPREAD, population_tank_treading,  # noqa: E402
                                             population_thresholds, sample_population)
from pipeline.experiments.predictions import threshold_stresses  # noqa: E402
from reduced_model.coefficients import FIXED_FITS  # noqa: E402

ETAS = (10.0, 25.0, 50.0, 100.0)
ROWS: list = []


def timed(fn):
    t0, c0 = time.perf_counter(), time.process_time()
    value = fn()
    return value, time.perf_counter() - t0, time.process_time() - c0


def row(what, wall, cpu, note=""):
    ROWS.append({"what": what, "wall_s": wall, "cpu_s": cpu, "note": note})


def bench_thresholds(tol):
    threshold_stresses(FIXED_FITS, [50.0], tol=1e-3, workers=1)          # compile
    serial, ws, cs = timed(lambda: threshold_stresses(FIXED_FITS, ETAS, tol=tol, workers=1))
    threaded, wt, ct = timed(lambda: threshold_stresses(FIXED_FITS, ETAS, tol=tol, workers=os.cpu_count()))
    same = all(serial[k] == threaded[k] for k in ("tau_tb_Pa", "tau_tt_Pa", "shear_rate_tb_per_s"))
    row(f"thresholds, 4 η0, serial (tol {tol:g})", ws, cs)
    row(f"thresholds, 4 η0, {os.cpu_count()} threads", wt, ct,
        f"speed-up {ws / wt:.2f}×; numbers identical: {same}")


def bench_population(n, tol, rate):
    pop = sample_population(CellParameters(), DEFAULT_SPREAD, n, "lognormal", 0)
    res, w, c = timed(lambda: population_thresholds(FIXED_FITS, 50.0, pop, tol=tol))
    s = res["surrogate"]
    row(f"population thresholds, {n} cells, η0 = 50 mPa·s", w, c,
        f"{s['node_count']} nodes, {s['searches']} searches; target < 60 s")
    err = s["max_relative_error_checked"]
    abs_err = max(s["max_abs_error_checked"].values()) if s["max_abs_error_checked"] else float("nan")
    row("surrogate error at the checked cells", float("nan"), float("nan"),
        f"{s['checked_samples']} cells: largest relative {err:.2g}, absolute {abs_err:.2g} in γ̇* "
        f"(tol {tol:g}); refinements: {s['refinements'] or 'none'}")
    population_tank_treading(FIXED_FITS, 50.0, sample_population(CellParameters(), DEFAULT_SPREAD, 4), [rate])
    _, w, c = timed(lambda: population_tank_treading(FIXED_FITS, 50.0, pop, [rate]))
    row(f"population tank-treading, {n} cells at γ̇ = {rate:g} s⁻¹", w, c, "one parallel sweep")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="200 cells and tol 1e-4")
    ap.add_argument("--json", default=None, help="also write the rows to this JSON file")
    args = ap.parse_args(argv)
    print(f"machine: {describe()}")
    bench_thresholds(1e-4 if args.quick else 1e-6)
    bench_population(200 if args.quick else 1000, 1e-4 if args.quick else 1e-5, 32.0)
    print()
    print("| what | wall (s) | CPU (s) | note |")
    print("|---|---:|---:|---|")
    for r in ROWS:
        wall = "" if np.isnan(r["wall_s"]) else f"{r['wall_s']:.1f}"
        cpu = "" if np.isnan(r["cpu_s"]) else f"{r['cpu_s']:.1f}"
        print(f"| {r['what']} | {wall} | {cpu} | {r['note']} |")
    print(f"\nmachine after: {describe()}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(ROWS, fh, indent=2, default=float)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
