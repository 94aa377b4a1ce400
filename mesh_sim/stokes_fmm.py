"""The single layer of :mod:`mesh_sim.stokes` by the fast multipole method above a measured
crossover (docs/flow.md §2, docs/performance.md §5b). fmm3dpy is an optional dependency
(``pip install rbcshear[fmm]``); without it every call is the direct sum.

Units as :mod:`mesh_sim.stokes`: positions μm, forces pN, scale = 1/(8π η0) in μm²/(pN·s),
velocities μm/s.

The vertex rule of model.md eqs. 3.2–3.3 splits the single layer into the sum over the other
vertices of point Stokeslets and the self patch:

    u_i = scale · [ Σ_{j≠i} G(x_i − x_j)·F_j + (3I − n_i n_iᵀ)·F_i / a_i ],
    G(r) = I/r + r rᵀ/r³,  a_i = (A_i/π)^{1/2}.                               (3.2–3.3)

The rule has no near-singular correction: a neighbour j ≠ i is a point Stokeslet like any
other source, so the whole first sum is the FMM's problem, and only the self patch, where G
is singular, is integrated analytically (the disc of eq. 3.3, added here exactly as the
direct kernel adds it). fmm3dpy.stfmm3d sums (1/8π) Σ_{m≠i} G(x_i − y_m)·σ_m at the sources
(Greengard et al., FMM3D; normalisation 1/(8π) measured against the direct sum,
tests/physics/test_stokes_fmm.py), hence σ = 8π · scale · F. The FMM's tree does not see
the self pair: the difference from :func:`mesh_sim.stokes.stokeslet_sum_serial` is the FMM's
error alone, of the order of its requested relative precision ``eps`` (measured in the test
and the benchmark).
"""
from __future__ import annotations

import math

import numpy as np

from .stokes import stokeslet_sum, stokeslet_sum_serial, PARALLEL_FROM

try:  # the optional dependency (pyproject extra "fmm")
    import fmm3dpy as _fmm3d
except ImportError:  # pragma: no cover - depends on the environment
    _fmm3d = None

__all__ = ["FMM_FROM", "FMM_EPS", "fmm_available", "stokeslet_sum_fmm", "single_layer_sum"]

#: the measured crossover (vertices) at FMM_EPS on one core, fmm3dpy 2.1.0's manylinux wheel:
#: direct / FMM = 0.60 at N = 81 920, 1.46 at 163 842, interpolated 1 at ≈ 1.2·10⁵
#: (benchmarks/bench_fmm.py; docs/performance.md §5b)
FMM_FROM = 120_000
#: the FMM's requested precision (FMM3D's eps is a relative l2 precision: the largest error
#: over max |u| was measured at 0.6–1.5 × eps)
FMM_EPS = 1e-6


def fmm_available():
    """True when fmm3dpy is importable."""
    return _fmm3d is not None


def stokeslet_sum_fmm(x, force, area, normal, scale, out, eps=FMM_EPS):
    """out (N,3) μm/s = scale · [Σ_{j≠i} G(x_i − x_j)·F_j + (3I − n_i n_iᵀ)·F_i/a_i]
    (eqs. 3.2–3.3) with the first sum by fmm3dpy.stfmm3d at relative precision eps and the
    self patch exactly; the arguments of :func:`mesh_sim.stokes.stokeslet_sum`. Raises
    ImportError without fmm3dpy."""
    if _fmm3d is None:
        raise ImportError("fmm3dpy is not installed (pip install rbcshear[fmm])")
    x = np.ascontiguousarray(x, dtype=np.float64)
    force = np.ascontiguousarray(force, dtype=np.float64)
    charges = np.ascontiguousarray((8.0 * math.pi * scale) * force.T)
    res = _fmm3d.stfmm3d(eps=eps, sources=np.ascontiguousarray(x.T), stoklet=charges, ifppreg=1)
    far = np.asarray(res.pot).reshape(3, -1).T
    inv_a = np.sqrt(math.pi / np.asarray(area, dtype=np.float64))
    fn = np.einsum("ik,ik->i", force, normal)
    out[...] = far + scale * (3.0 * force - fn[:, None] * normal) * inv_a[:, None]
    return out


def single_layer_sum(x, force, area, normal, scale, out, fmm_from=FMM_FROM, eps=FMM_EPS):
    """The single layer of eqs. 3.2–3.3 into out (N,3) μm/s: :func:`stokeslet_sum_fmm` when
    fmm3dpy is importable and N ≥ fmm_from, else the direct sum (parallel from
    :data:`mesh_sim.stokes.PARALLEL_FROM` vertices). Returns out."""
    n = len(x)
    if _fmm3d is not None and n >= fmm_from:
        return stokeslet_sum_fmm(x, force, area, normal, scale, out, eps)
    kernel = stokeslet_sum if n >= PARALLEL_FROM else stokeslet_sum_serial
    kernel(x, force, area, normal, scale, out)
    return out
