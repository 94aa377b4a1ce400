"""The crossover of the fast multipole single layer (issue 22.6): prints a Markdown table.

    .venv/bin/python benchmarks/bench_fmm.py [--quick] [--big] [--eps 1e-6] [--sizes N ...]

Time per single-layer velocity evaluation (model.md eqs. 3.2–3.3, the self patch included)
on a sphere of N vertices: the direct sum of mesh_sim.stokes (compiled, serial: one core)
against mesh_sim.stokes_fmm.stokeslet_sum_fmm (fmm3dpy, OMP_NUM_THREADS=1) at the requested
precision eps, N = 578, 2562, 10 242, 20 000 (and 40 962, 81 920 with --big; --quick stops at
2562; --sizes gives the list),
median of several repeats after a warm-up, and the FMM's largest error relative to the
direct sum's largest |u|. The crossover FMM_FROM of mesh_sim.stokes_fmm is read from this
table (docs/performance.md §5b). The machine is shared: its load average is printed.
"""
from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402

import numpy as np  # noqa: E402
from machine import describe, median_time  # benchmarks/machine.py

from mesh_sim.mesh import sphere_mesh  # noqa: E402
from mesh_sim.stokes import stokeslet_sum_serial, vertex_areas_normals  # noqa: E402
from mesh_sim.stokes_fmm import FMM_EPS, FMM_FROM, fmm_available, stokeslet_sum_fmm  # noqa: E402


def row(n, eps, repeats):
    m = sphere_mesh(n, 3.28)
    x = m.vertices
    area, normal = np.zeros(n), np.zeros((n, 3))
    vertex_areas_normals(x, m.faces, area, normal)
    f = np.random.default_rng(0).standard_normal((n, 3))
    direct, fast = np.empty_like(x), np.empty_like(x)
    stokeslet_sum_serial(x, f, area, normal, 1.0, direct)
    stokeslet_sum_fmm(x, f, area, normal, 1.0, fast, eps)
    reps = max(3, repeats if n <= 10242 else repeats // 2)
    td = median_time(lambda: stokeslet_sum_serial(x, f, area, normal, 1.0, direct), reps)
    tf = median_time(lambda: stokeslet_sum_fmm(x, f, area, normal, 1.0, fast, eps), reps)
    err = float(np.abs(fast - direct).max() / np.abs(direct).max())
    return n, td, tf, err, reps


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true")
    p.add_argument("--big", action="store_true")
    p.add_argument("--eps", type=float, default=FMM_EPS)
    p.add_argument("--sizes", type=int, nargs="+")
    p.add_argument("--repeats", type=int, default=7)
    a = p.parse_args()
    if not fmm_available():
        raise SystemExit("fmm3dpy is not installed (pip install rbcshear[fmm])")
    ns = a.sizes or [578, 2562] + ([] if a.quick else [10242, 20000]) + ([40962, 81920] if a.big else [])
    print(describe())
    print(f"eps = {a.eps:g}; FMM_FROM = {FMM_FROM}\n")
    print("| N | direct (ms) | FMM (ms) | direct / FMM | FMM error / max\\|u\\| | repeats |")
    print("|---:|---:|---:|---:|---:|---:|")
    for n in ns:
        n, td, tf, err, reps = row(n, a.eps, a.repeats)
        print(f"| {n} | {1e3 * td:.2f} | {1e3 * tf:.2f} | {td / tf:.2f} | {err:.1e} | {reps} |", flush=True)
    print(f"\nload average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
