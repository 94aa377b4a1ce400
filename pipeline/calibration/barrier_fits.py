"""Which barrier shape does the membrane support: one-parameter fits of F(φ) (spec 2.5).

At fixed α13 (or along the zero-force states) the barrier ΔF(φ) = F(φ) − F(0) (μR0²) of
the membrane-mesh states (:mod:`mesh_sim.phase_grid`) is fitted by least squares to
E0 s(φ) for the three unit-height profiles of :func:`reduced_model.potentials.barrier`:

    F0: s = sin²φ      F4: s = sin⁴φ      Fa: s = sin²ϑ = sin²φ / (sin²φ + r² cos²φ)

one parameter E0 each (closed form E0 = Σ s ΔF / Σ s²), with the residual
rms_residual = √(mean (ΔF − E0 s)²) (μR0², over all points including φ = 0) and
max_abs_residual. ``best`` is the form with the smallest rms residual. For Fa, r = a1/a2
is a number (the reduced model takes a1/a2 at the current α13 from α12(α13) of the φ = 0
family, so the default in :func:`fit_barrier_shapes` callers is L1/L2 of the φ = 0 state)
or an array, one r per point (the L1/L2 of each state). Pure NumPy; φ in radians.
"""
from __future__ import annotations

import math

import numpy as np

from reduced_model.potentials import barrier

__all__ = ["FORMS", "barrier_shape", "fit_one", "fit_barrier_shapes"]

FORMS = ("F0", "F4", "Fa")


def barrier_shape(name, phi, r=1.0):
    """Unit-height profile s(φ) (array like φ, rad) of form ``name`` (F0, F4, Fa); r = a1/a2
    (scalar or array like φ; only Fa uses it)."""
    if name not in FORMS:
        raise ValueError(f"form={name!r}: accepted {', '.join(FORMS)}")
    return barrier(name, np.asarray(phi, dtype=float), r)[0]


def fit_one(phi, dF, name, r=1.0):
    """Least-squares E0 of ΔF ≈ E0 s(φ) for one form. phi (n,) rad, dF (n,) μR0² (the
    barrier, F − F(0)); returns {E0, rms_residual, max_abs_residual, relative_rms (rms/|E0|),
    residuals (n,)} (μR0²)."""
    phi = np.asarray(phi, dtype=float)
    y = np.asarray(dF, dtype=float)
    if phi.shape != y.shape or phi.ndim != 1 or len(phi) == 0:
        raise ValueError(f"phi and dF: equal-length 1-D arrays are required (got {phi.shape}, {y.shape})")
    if not (np.all(np.isfinite(phi)) and np.all(np.isfinite(y))):
        raise ValueError("phi and dF: finite values are required")
    s = barrier_shape(name, phi, r)
    ss = float(s @ s)
    E0 = float(s @ y) / ss if ss > 0 else math.nan
    res = y - E0 * s
    rms = float(np.sqrt(np.mean(res ** 2)))
    return dict(E0=E0, rms_residual=rms, max_abs_residual=float(np.max(np.abs(res))),
                relative_rms=rms / abs(E0) if E0 else math.nan, residuals=res.tolist())


def fit_barrier_shapes(phi, F, r=1.0, subtract_phi0=True):
    """Fits of F0, F4, Fa to a barrier sampled at phases phi (n,) rad.

    F (n,) μR0²: free energies; with subtract_phi0 the value at the φ closest to 0 (mod π)
    is subtracted first (the barrier is F − F(0)); r: a1/a2 for Fa (scalar, or (n,) one per
    point). Returns {F0, F4, Fa: :func:`fit_one` dicts, best: the name with the smallest
    rms_residual, F_ref (the value subtracted), r_Fa (the r used; list if per point),
    n_points}."""
    phi = np.asarray(phi, dtype=float)
    F = np.asarray(F, dtype=float)
    if phi.shape != F.shape or phi.ndim != 1 or len(phi) < 2:
        raise ValueError(f"phi and F: equal-length 1-D arrays of at least 2 points are required "
                         f"(got {phi.shape}, {F.shape})")
    ref = 0.0
    if subtract_phi0:
        k = int(np.argmin(np.abs(np.sin(phi))))
        if abs(math.sin(phi[k])) > 1e-9:
            raise ValueError("phi: a point at phi = 0 (mod pi) is required to subtract F(0)")
        ref = float(F[k])
    dF = F - ref
    out = {name: fit_one(phi, dF, name, r) for name in FORMS}
    out["best"] = min(FORMS, key=lambda n: out[n]["rms_residual"])
    out["F_ref"] = ref
    r_arr = np.asarray(r, dtype=float)
    out["r_Fa"] = float(r_arr) if r_arr.ndim == 0 else r_arr.tolist()
    out["n_points"] = int(len(phi))
    return out
