"""The compiled L-BFGS against scipy's L-BFGS-B, same run (issue 14.1): prints a table.

    PYTHONPATH=$PWD .venv/bin/python benchmarks/bench_minimizer.py [--repeats K] [--quick]

(a) one stretch curve 0–200 pN at N = 578 (10 forces 20, 40, …, 200 pN, warm starts,
    ``stretch_force_control``); (b) a whole calibration at N = 578
    (``calibrate``, as ``rbcshear calibrate --no-transitions``). For each minimizer:
    energy evaluations (all minimizations of the run), time per evaluation (wall time
    inside ``minimize`` / evaluations: the energy kernels plus the minimizer's own cost),
    wall time; then the ratio compiled / scipy. Medians over the repeats, after a
    compilation run; the machine and its load average before and after are printed (the
    machine is shared).
"""
from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np
from machine import describe  # benchmarks/machine.py

METHODS = ("lbfgs", "scipy")


class Counter:
    """Wraps mesh_sim.minimize.minimize where the protocols call it; sums evaluations and
    the wall time spent inside it."""

    def __init__(self):
        import mesh_sim.minimize
        import mesh_sim.rest_state
        import mesh_sim.stretch

        self.modules = (mesh_sim.stretch, mesh_sim.rest_state)
        self.original = mesh_sim.minimize.minimize
        self.evaluations = 0
        self.seconds = 0.0

    def __enter__(self):
        def counted(*args, **kwargs):
            res = self.original(*args, **kwargs)
            self.evaluations += res.n_evaluations
            self.seconds += res.wall_time_s
            return res

        for m in self.modules:
            m.minimize = counted
        return self

    def __exit__(self, *exc):
        for m in self.modules:
            m.minimize = self.original


def run_once(task, method):
    """(wall s, evaluations, s per evaluation) of one run of task(method)."""
    with Counter() as c:
        t0 = time.perf_counter()
        task(method)
        wall = time.perf_counter() - t0
    return wall, c.evaluations, c.seconds / max(c.evaluations, 1)


def measure(task, repeats):
    """Median (wall, evaluations, per evaluation) per method; the methods alternate within
    each repeat so that both see the same load."""
    rows = {m: [] for m in METHODS}
    for m in METHODS:
        task(m)   # compile and warm the caches
    for _ in range(repeats):
        for m in METHODS:
            rows[m].append(run_once(task, m))
    return {m: tuple(statistics.median(r[k] for r in rows[m]) for k in range(3)) for m in METHODS}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--quick", action="store_true", help="the stretch curve only")
    args = parser.parse_args()
    from mesh_sim.rest_state import build_rest_state
    from mesh_sim.stretch import stretch_force_control
    from pipeline.calibration.protocol import calibrate

    print(f"machine: {describe()}")
    print(f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', '(unset)')}; "
          f"scipy's L-BFGS-B runs under threadpool_limits(1, 'blas')")
    rest = build_rest_state(578)
    forces = np.linspace(20.0, 200.0, 10)
    tasks = [("(a) stretch 0-200 pN, 10 forces", lambda m: stretch_force_control(rest, forces, method=m))]
    if not args.quick:
        tasks.append(("(b) calibration N = 578", lambda m: calibrate(progress=False, minimizer=m)))
    print(f"\nmedians of {args.repeats} runs after a compilation run\n")
    print("| task | minimizer | evaluations | us / evaluation | wall s | ratio lbfgs/scipy (wall) |")
    print("|---|---|---:|---:|---:|---:|")
    for name, task in tasks:
        res = measure(task, args.repeats)
        ratio = res["lbfgs"][0] / res["scipy"][0]
        for m in METHODS:
            wall, n_eval, per = res[m]
            label = "compiled L-BFGS" if m == "lbfgs" else "scipy L-BFGS-B"
            print(f"| {name} | {label} | {n_eval:.0f} | {per * 1e6:.0f} | {wall:.2f} | "
                  f"{f'{ratio:.2f}' if m == 'lbfgs' else ''} |")
    print(f"\nafter: {describe()}")


if __name__ == "__main__":
    main()
