"""Constrained energy minimization with physical convergence criteria (spec 2.3).

The objective is the membrane energy (:class:`~mesh_sim.energy.EnergyModel`, five terms)
plus the restraints and work terms of a :class:`~mesh_sim.constraints.ConstraintSet`,
minimized with scipy's L-BFGS-B. Convergence is stated in pN: the largest residual force
on any vertex, |∂E_total/∂x_i|, must be below ``force_tol_pN``. The minimizer's own
flag is never trusted alone: after it stops we recompute the largest residual force,
the smallest triangle angle and the number of folded edges (adjacent triangles whose
normals differ by more than ``fold_angle_deg``, default 120°: a fold or an inverted
triangle), and report ``converged = False`` with a reason when any check fails. Edges
sharper than ``sharp_angle_deg`` (default 90°) but not folded are counted and named in
``status`` as a warning (an under-resolved crease; the state is still an equilibrium).
"""
from __future__ import annotations

import contextlib
import ctypes
import math
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize as _scipy_minimize

from .constraints import ConstraintSet
from .mesh import dihedral_fold_count, edge_face_adjacency, triangle_angles_deg

_BLAS_THREAD_CONTROLS = None


def _blas_thread_controls():
    """(get, set) pairs of the OpenBLAS libraries loaded by numpy/scipy (empty if none)."""
    global _BLAS_THREAD_CONTROLS
    if _BLAS_THREAD_CONTROLS is None:
        controls = []
        try:
            with open("/proc/self/maps") as fh:
                paths = sorted({ln.split()[-1] for ln in fh
                                if "openblas" in ln.lower() and ln.split()[-1].startswith("/")})
        except OSError:
            paths = []
        for path in paths:
            try:
                lib = ctypes.CDLL(path)
            except OSError:
                continue
            for suffix in ("", "64_"):
                for prefix in ("scipy_openblas", "openblas"):
                    get = getattr(lib, f"{prefix}_get_num_threads{suffix}", None)
                    put = getattr(lib, f"{prefix}_set_num_threads{suffix}", None)
                    if get is not None and put is not None:
                        controls.append((get, put))
                        break
        _BLAS_THREAD_CONTROLS = controls
    return _BLAS_THREAD_CONTROLS


@contextlib.contextmanager
def single_threaded_blas():
    """Run L-BFGS-B's many tiny BLAS calls on one thread (threads only spin on a busy
    2-core machine; measured: same wall time, half the CPU time); restores the setting."""
    controls = _blas_thread_controls()
    saved = [get() for get, _ in controls]
    try:
        for _, put in controls:
            put(1)
        yield
    finally:
        for (_, put), n in zip(controls, saved):
            put(int(n))


DEFAULT_FORCE_TOL_PN = 1e-3
DEFAULT_MIN_ANGLE_DEG = 5.0
DEFAULT_FOLD_ANGLE_DEG = 120.0   # adjacent normals further apart: folded / inverted
DEFAULT_SHARP_ANGLE_DEG = 90.0   # further apart than this: a sharp crease, reported as a warning


@dataclass
class MinimizationResult:
    """Outcome of :func:`minimize`. x (N,3) μm is the final configuration (returned even
    when not converged, so the caller can inspect it). Forces in pN, energies pN·μm."""

    x: np.ndarray
    converged: bool
    status: str
    max_residual_force_pN: float
    rms_residual_force_pN: float
    force_tol_pN: float
    energy_total_pNum: float
    n_evaluations: int
    n_iterations: int
    n_restarts: int
    min_angle_deg: float
    n_folded_edges: int
    largest_dihedral_deg: float
    n_sharp_edges: int
    optimizer_message: str
    wall_time_s: float
    folded: bool = False
    extra: dict = field(default_factory=dict)

    def summary(self):
        """JSON-friendly dict without the configuration."""
        return {
            "converged": bool(self.converged),
            "status": self.status,
            "max_residual_force_pN": self.max_residual_force_pN,
            "rms_residual_force_pN": self.rms_residual_force_pN,
            "force_tol_pN": self.force_tol_pN,
            "n_evaluations": self.n_evaluations,
            "n_iterations": self.n_iterations,
            "n_restarts": self.n_restarts,
            "min_angle_deg": self.min_angle_deg,
            "n_folded_edges": self.n_folded_edges,
            "n_sharp_edges": self.n_sharp_edges,
            "largest_dihedral_deg": self.largest_dihedral_deg,
            "folded": bool(self.folded),
            "optimizer_message": self.optimizer_message,
            "wall_time_s": self.wall_time_s,
        }


class Objective:
    """E(x) = membrane energy + restraints, with its gradient; counts evaluations."""

    def __init__(self, model, constraints=None, energy_offset=0.0):
        self.model = model
        self.energy_offset = energy_offset
        self.constraints = constraints if constraints is not None else ConstraintSet()
        n = model.n_vertices
        self.grad = np.empty((n, 3))
        self.constraints.compile(n)
        self.n_evaluations = 0

    def __call__(self, xflat):
        x = xflat.reshape(-1, 3)
        e, g = self.model.energy_gradient(x, self.grad)
        e += self.constraints.energy_gradient(x, g)
        self.n_evaluations += 1
        return e - self.energy_offset, g.reshape(-1)

    def residual_forces(self, x):
        """(N,) norms of the net force on each vertex (pN)."""
        _, g = self(np.ascontiguousarray(x, dtype=np.float64).reshape(-1))
        self.n_evaluations -= 1
        return np.linalg.norm(g.reshape(-1, 3), axis=1)


def mesh_checks(x, faces, adjacency=None, fold_angle_deg=DEFAULT_FOLD_ANGLE_DEG,
                sharp_angle_deg=DEFAULT_SHARP_ANGLE_DEG):
    """Smallest triangle angle (deg), number of folded edges, largest angle between
    adjacent normals (deg) and number of sharp (> sharp_angle_deg) edges."""
    ang = triangle_angles_deg(x, faces)
    n_fold, largest = dihedral_fold_count(x, faces, adjacency, fold_angle_deg)
    n_sharp, _ = dihedral_fold_count(x, faces, adjacency, sharp_angle_deg)
    return float(ang.min()), n_fold, largest, n_sharp


def minimize(model, x0, constraints=None, force_tol_pN=DEFAULT_FORCE_TOL_PN, max_evaluations=20000,
             history=20, max_restarts=4, min_angle_deg=DEFAULT_MIN_ANGLE_DEG,
             fold_angle_deg=DEFAULT_FOLD_ANGLE_DEG, sharp_angle_deg=DEFAULT_SHARP_ANGLE_DEG,
             adjacency=None):
    """Minimize model energy + constraints from x0 (N,3) μm with L-BFGS-B.

    Stops when the largest residual force per vertex is ≤ force_tol_pN (pN), or after
    max_evaluations energy evaluations. When L-BFGS-B stops early (line-search failure,
    stagnation) with the force criterion unmet, it is restarted from its last point with a
    fresh memory, at most max_restarts times. The result is flagged converged only if the
    force criterion holds, no edge is folded (dihedral > fold_angle_deg) and the smallest
    triangle angle is ≥ min_angle_deg; ``status`` says which check failed.
    """
    if not (force_tol_pN > 0 and math.isfinite(force_tol_pN)):
        raise ValueError(f"force_tol_pN={force_tol_pN}: must be a finite number > 0")
    t_start = time.perf_counter()
    objective = Objective(model, constraints)
    x = np.ascontiguousarray(x0, dtype=np.float64).reshape(-1).copy()
    # measure energies from the start value: L-BFGS-B's relative-reduction test and its
    # line search then work on O(change) numbers, not on a large constant (−f·d)
    objective.energy_offset = objective(x)[0]
    objective.n_evaluations = 0
    # L-BFGS-B's pgtol is on the largest gradient component; |g_i| ≤ √3 max component
    pgtol = force_tol_pN / math.sqrt(3.0)
    n_iter = 0
    restarts = 0
    message = ""
    while True:
        budget = max_evaluations - objective.n_evaluations
        if budget <= 0:
            message = "evaluation budget exhausted"
            break
        with single_threaded_blas():
            res = _scipy_minimize(objective, x, jac=True, method="L-BFGS-B",
                                  options=dict(maxcor=history, ftol=0.0, gtol=pgtol, maxiter=budget,
                                               maxfun=budget, maxls=40))
        x = res.x
        n_iter += int(res.nit)
        message = str(res.message)
        fmax = float(objective.residual_forces(x).max())
        if fmax <= force_tol_pN or not np.isfinite(fmax):
            break
        if restarts >= max_restarts:
            break
        restarts += 1
    xr = x.reshape(-1, 3)
    forces = objective.residual_forces(xr)
    fmax = float(forces.max())
    frms = float(np.sqrt(np.mean(forces ** 2)))
    energy, _ = objective(x)
    energy += objective.energy_offset
    objective.n_evaluations -= 1
    if adjacency is None:
        adjacency = edge_face_adjacency(model.faces)
    amin, n_fold, largest, n_sharp = mesh_checks(xr, model.faces, adjacency, fold_angle_deg,
                                                 sharp_angle_deg)
    folded = n_fold > 0 or amin < min_angle_deg or not np.isfinite(energy)
    reasons = []
    if not np.isfinite(fmax) or fmax > force_tol_pN:
        reasons.append(f"largest residual force {fmax:.3g} pN > tolerance {force_tol_pN:.3g} pN")
    if n_fold > 0:
        reasons.append(f"{n_fold} folded edges (dihedral > {fold_angle_deg:g} deg)")
    if amin < min_angle_deg:
        reasons.append(f"smallest angle {amin:.3g} deg < {min_angle_deg:g} deg")
    converged = not reasons
    status = "converged" if converged else "; ".join(reasons)
    if n_sharp > n_fold:
        status += f" (warning: {n_sharp - n_fold} sharp edges, dihedral > {sharp_angle_deg:g} deg)"
    return MinimizationResult(
        x=xr.copy(), converged=converged, status=status, max_residual_force_pN=fmax,
        rms_residual_force_pN=frms, force_tol_pN=force_tol_pN, energy_total_pNum=float(energy),
        n_evaluations=objective.n_evaluations, n_iterations=n_iter, n_restarts=restarts,
        min_angle_deg=amin, n_folded_edges=n_fold, largest_dihedral_deg=largest, n_sharp_edges=n_sharp,
        optimizer_message=message, wall_time_s=time.perf_counter() - t_start, folded=folded)


__all__ = ["single_threaded_blas", "DEFAULT_FOLD_ANGLE_DEG", "DEFAULT_SHARP_ANGLE_DEG",
           "MinimizationResult", "Objective", "mesh_checks", "minimize"]
