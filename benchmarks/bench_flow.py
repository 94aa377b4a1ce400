"""Speed of the membrane in flow (issue 22.6): prints a Markdown table.

    .venv/bin/python benchmarks/bench_flow.py [--quick] [--big]

1. the Stokeslet direct sum of mesh_sim.stokes (compiled, serial and parallel over targets,
   strict IEEE arithmetic) against the same sum in NumPy, cost per target–source pair, at
   N = 578 and 2562 (and 10 242 with --big, compiled only beyond 2562 unless --big);
2. Heun steps per second of the RBC in flow at N = 578 (two velocity evaluations a step,
   each a force, a Stokeslet sum and the area tension's sum), and the wall time of a run
   over one tank-treading period at τ = 1 Pa (strain ≈ 1/(f/γ̇));
3. (--steps) Heun steps per second of a shell in shear (λ = 1, held area and volume) at
   N = 578, 2562 and 10 242 with the compiled sum against the same step with the NumPy sum,
   in one run (a shell of the RBC's area stands for the RBC: a step's cost depends on N
   only, and the rest state of 10 242 vertices would take minutes to build).

Medians over repeats after compilation; the machine is shared (its load average is printed).
The fast multipole sum (mesh_sim.stokes_fmm, fmm3dpy, optional) and its crossover are
benchmarks/bench_fmm.py's (docs/performance.md §5b).
"""
from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import time  # noqa: E402

import numba  # noqa: E402
import numpy as np  # noqa: E402
from machine import describe, median_time  # benchmarks/machine.py

from mesh_sim.mesh import sphere_mesh  # noqa: E402
from mesh_sim.stokes import (StokesFlow, stokeslet_sum, stokeslet_sum_numpy, stokeslet_sum_serial,  # noqa: E402
                             vertex_areas_normals)


def sum_costs(ns, numpy_up_to, repeats):
    rows = []
    for n in ns:
        m = sphere_mesh(n, 3.28)
        x = m.vertices
        area, normal = np.zeros(n), np.zeros((n, 3))
        vertex_areas_normals(x, m.faces, area, normal)
        f = np.random.default_rng(0).standard_normal((n, 3))
        out = np.empty_like(x)
        stokeslet_sum(x, f, area, normal, 1.0, out)
        stokeslet_sum_serial(x, f, area, normal, 1.0, out)
        tc = median_time(lambda: stokeslet_sum(x, f, area, normal, 1.0, out), repeats)
        ts = median_time(lambda: stokeslet_sum_serial(x, f, area, normal, 1.0, out), repeats)
        tn = (median_time(lambda: stokeslet_sum_numpy(x, f, area, normal, 1.0), max(1, repeats // 3))
              if n <= numpy_up_to else float("nan"))
        rows.append((n, ts, tc, tn))
    return rows


def flow_steps(n=578, strain=2.0):
    from mesh_sim.flow_run import FlowSettings, MembraneDynamics, integrate_flow
    from mesh_sim.rest_state import build_rest_state
    from mesh_sim.stokes import StokesFlow

    rest = build_rest_state(n)
    dyn = MembraneDynamics(rest.model, StokesFlow(rest.faces, 0.01, shear_rate=100.0))
    integrate_flow(dyn, rest.vertices, FlowSettings(strain=0.1))          # compile
    rep = integrate_flow(dyn, rest.vertices, FlowSettings(strain=strain)).report
    return rep


class NumpyStokesFlow(StokesFlow):
    """StokesFlow with the NumPy direct sum (the reference the compiled kernel is timed against)."""

    def disturbance(self, x, force, out=None):
        x = np.ascontiguousarray(x, dtype=np.float64)
        vertex_areas_normals(x, self.faces, self._area, self._normal)
        u = stokeslet_sum_numpy(x, force, self._area, self._normal, self.scale)
        if out is not None:
            out[:] = u
            return out
        return u


def step_rates(ns, numpy_steps=1, max_seconds=3.0):
    """[(N, compiled steps/s, NumPy steps/s)] of fixed Heun steps (Δt = 1e-4 s at γ̇ = 100/s)."""
    from mesh_sim.flow_checks import shell
    from mesh_sim.flow_run import MembraneDynamics

    def rate(dyn, x, most):
        y, k, t0 = x.copy(), 0, time.perf_counter()
        while k < most and (k == 0 or time.perf_counter() - t0 < max_seconds):
            k1 = dyn.velocity(y)
            k2 = dyn.velocity(y + 1e-4 * k1)
            y = y + 0.5e-4 * (k1 + k2)
            k += 1
        return k / (time.perf_counter() - t0)

    rows = []
    for n in ns:
        x, model = shell(n)
        fast = MembraneDynamics(model, StokesFlow(model.faces, 0.01, shear_rate=100.0))
        slow = MembraneDynamics(model, NumpyStokesFlow(model.faces, 0.01, shear_rate=100.0))
        fast.velocity(x)                                   # compile
        rows.append((n, rate(fast, x, 10_000), rate(slow, x, numpy_steps)))
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats")
    ap.add_argument("--big", action="store_true", help="also N = 10242 (NumPy too)")
    ap.add_argument("--steps", action="store_true",
                    help="only the steps-per-second table at N = 578, 2562, 10242 (compiled against NumPy)")
    a = ap.parse_args()
    if a.steps:
        print(f"machine: {describe()}; numba threads {numba.get_num_threads()}; load {os.getloadavg()[0]:.1f}\n")
        print("| N | compiled (steps/s) | NumPy sum (steps/s) | speed-up |\n|---:|---:|---:|---:|")
        for n, fast, slow in step_rates([578, 2562, 10242]):
            print(f"| {n} | {fast:.3g} | {slow:.3g} | {fast / slow:.0f} |", flush=True)
        print(f"\nload after: {os.getloadavg()[0]:.1f}")
        return
    repeats = 3 if a.quick else 9
    print(f"machine: {describe()}; numba threads {numba.get_num_threads()}; load {os.getloadavg()[0]:.1f}\n")
    ns = [578, 2562] + ([10242] if a.big else [])
    rows = sum_costs(ns, 10242 if a.big else 2562, repeats)
    print("| N | compiled, 1 thread (ms) | ns/pair | compiled, parallel (ms) | ns/pair | NumPy (ms) | ns/pair "
          "| NumPy / best compiled |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|")
    for n, ts, tc, tn in rows:
        pair = n * n
        print(f"| {n} | {ts * 1e3:.2f} | {ts / pair * 1e9:.2f} | {tc * 1e3:.2f} | {tc / pair * 1e9:.2f} | "
              f"{tn * 1e3:.1f} | {tn / pair * 1e9:.1f} | {tn / min(ts, tc):.1f} |")
    rep = flow_steps()
    sps = rep["steps"] / rep["wall_s"]
    print(f"\nRBC in flow, N = 578, tau = 1 Pa (gamma = 100/s, eta0 = 10 mPa*s), strain 2: {rep['steps']} steps "
          f"in {rep['wall_s']:.2f} s = {sps:.0f} steps/s ({rep['evaluations']} evaluations), lambda_max = "
          f"{rep['lambda_max_per_strain']:.1f} per strain, mean step {rep['mean_step_strain']:.3f} strain")
    print(f"load after: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
