"""Stokes flow around the membrane mesh: the boundary-integral velocity at viscosity ratio
λ = 1 (spec 3.1, docs/flow.md).

Units: positions μm, forces pN, viscosity pN·s/μm² (= Pa·s), shear rate 1/s, velocities
μm/s.

At λ = η_in/η0 = 1 the double layer drops out of the boundary-integral equation
(Pozrikidis 1992, eq. 5.3.9) and the membrane velocity is explicit:

    u(x_i) = u∞(x_i) + 1/(8π η0) ∮ G(x_i, y) · Δf(y) dS(y),
    G(x, y) = I/r + r̂ r̂ᵀ/r,  r = x − y,                      (model.md eq. 3.1)

with Δf the traction jump the membrane exerts on the fluid, u∞ = (γ̇ x2, 0, 0). The
quadrature is the vertex rule: the nodal force F_j = −∂E/∂x_j (pN; already the integral of
Δf over the vertex's patch) is a point force at x_j (model.md eq. 3.2),

    u_i = u∞(x_i) + 1/(8π η0) [ Σ_{j≠i} G(x_i − x_j) · F_j + S_i · F_i ],

and the self patch (j = i), where G is singular, is integrated analytically over a flat disc
of the vertex's own area A_i (a third of its triangles' areas), radius a_i = (A_i/π)^{1/2},
normal n_i (the area-weighted vertex normal), carrying the uniform traction F_i/A_i:

    S_i = ∫_disc G dA / A_i = (3 I − n_i n_iᵀ) / a_i.          (model.md eq. 3.3)

The error of this rule is O(h) (h the edge length, h ∝ N^(−1/2)): measured against the
closed forms of a translating and a rotating sphere in tests/physics/test_stokes_flow.py and
docs/flow.md (fitted orders 1.0–1.1).

Kernels: :func:`stokeslet_sum` (compiled, parallel over targets with ``prange``) and
:func:`stokeslet_sum_serial` (the same body, one thread; used below PARALLEL_FROM vertices), :func:`stokeslet_sum_numpy` (the NumPy
reference of the same sum), :func:`vertex_areas_normals`. :class:`StokesFlow` holds η0, γ̇
and the faces and adds u∞.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np

from .kernels import STRICT, cross

__all__ = ["vertex_areas_normals", "stokeslet_sum", "stokeslet_sum_serial", "stokeslet_sum_numpy",
           "PARALLEL_FROM", "BLOCK", "shear_velocity",
           "StokesFlow", "PA_S_TO_PN_S_PER_UM2"]

#: 1 Pa·s = 1 N·s/m² = 1 pN·s/μm²: viscosities in Pa·s need no conversion in mesh units
PA_S_TO_PN_S_PER_UM2 = 1.0


@numba.njit(**STRICT)
def vertex_areas_normals(x, faces, area_out, normal_out):
    """Barycentric vertex areas (N,) μm² (a third of each adjacent triangle) into area_out and
    unit area-weighted vertex normals (N,3) into normal_out (outward for an outward mesh)."""
    for i in range(x.shape[0]):
        area_out[i] = 0.0
        normal_out[i, 0] = 0.0
        normal_out[i, 1] = 0.0
        normal_out[i, 2] = 0.0
    for t in range(faces.shape[0]):
        v0, v1, v2 = faces[t, 0], faces[t, 1], faces[t, 2]
        nx, ny, nz = cross(x[v1, 0] - x[v0, 0], x[v1, 1] - x[v0, 1], x[v1, 2] - x[v0, 2],
                            x[v2, 0] - x[v0, 0], x[v2, 1] - x[v0, 1], x[v2, 2] - x[v0, 2])
        a3 = math.sqrt(nx * nx + ny * ny + nz * nz) / 6.0
        for v in (v0, v1, v2):
            area_out[v] += a3
            normal_out[v, 0] += nx
            normal_out[v, 1] += ny
            normal_out[v, 2] += nz
    for i in range(x.shape[0]):
        s = math.sqrt(normal_out[i, 0] ** 2 + normal_out[i, 1] ** 2 + normal_out[i, 2] ** 2)
        if s > 0.0:
            normal_out[i, 0] /= s
            normal_out[i, 1] /= s
            normal_out[i, 2] /= s


#: targets per block of the summation (a block's outputs stay in the L1 cache)
BLOCK = 256


def _stokeslet_sum(x, force, area, normal, scale, out):
    """out (N,3) μm/s = scale · [Σ_{j≠i} G(x_i − x_j)·F_j + (3I − n_i n_i)·F_i / a_i]
    (eqs. 3.2–3.3), a_i = (area_i/π)^{1/2}; x (N,3) μm, force (N,3) pN, area (N,) μm²,
    normal (N,3), scale = 1/(8π η0) with η0 in pN·s/μm². Compiled twice: parallel over
    blocks of targets (:func:`stokeslet_sum`) and serial (:func:`stokeslet_sum_serial`).

    Layout: the coordinates are copied into separate arrays (structure of arrays) and the
    innermost loop runs over the targets i of a block for one source j, so that it is an
    elementwise loop the compiler vectorizes without reordering any sum (each u_i still adds
    its sources in the order j = 0, 1, …; the pair j = i adds an exact 0): 3.1 ns per pair
    against 9.5 for the loop over sources, bit-identical (docs/performance.md)."""
    n = x.shape[0]
    px = np.ascontiguousarray(x[:, 0])
    py = np.ascontiguousarray(x[:, 1])
    pz = np.ascontiguousarray(x[:, 2])
    ux = np.zeros(n)
    uy = np.zeros(n)
    uz = np.zeros(n)
    n_blocks = (n + BLOCK - 1) // BLOCK
    for b in numba.prange(n_blocks):
        lo = b * BLOCK
        hi = min(n, lo + BLOCK)
        for j in range(n):
            xj, yj, zj = px[j], py[j], pz[j]
            fx, fy, fz = force[j, 0], force[j, 1], force[j, 2]
            for i in range(lo, hi):
                dx = px[i] - xj
                dy = py[i] - yj
                dz = pz[i] - zj
                r2 = dx * dx + dy * dy + dz * dz
                inv_r = 1.0 / math.sqrt(r2) if r2 > 0.0 else 0.0
                proj = (dx * fx + dy * fy + dz * fz) * inv_r * inv_r
                ux[i] += (fx + dx * proj) * inv_r
                uy[i] += (fy + dy * proj) * inv_r
                uz[i] += (fz + dz * proj) * inv_r
    for i in range(n):
        inv_a = math.sqrt(math.pi / area[i])
        fx, fy, fz = force[i, 0], force[i, 1], force[i, 2]
        fn = fx * normal[i, 0] + fy * normal[i, 1] + fz * normal[i, 2]
        out[i, 0] = scale * (ux[i] + (3.0 * fx - fn * normal[i, 0]) * inv_a)
        out[i, 1] = scale * (uy[i] + (3.0 * fy - fn * normal[i, 1]) * inv_a)
        out[i, 2] = scale * (uz[i] + (3.0 * fz - fn * normal[i, 2]) * inv_a)


stokeslet_sum = numba.njit(parallel=True, **STRICT)(_stokeslet_sum)
stokeslet_sum_serial = numba.njit(**STRICT)(_stokeslet_sum)
#: below this many vertices StokesFlow uses the serial sum: on a shared machine numba's
#: threads wait for each other (measured N = 289: 1.1 ms serial, 8.0 ms on two threads at a
#: load of 3; docs/performance.md)
PARALLEL_FROM = 4000


def stokeslet_sum_numpy(x, force, area, normal, scale, block=512):
    """The sum of :func:`stokeslet_sum` in NumPy (vectorized over blocks of targets): the
    reference for tests and the benchmark. Returns (N,3) μm/s."""
    x = np.asarray(x, dtype=np.float64)
    force = np.asarray(force, dtype=np.float64)
    n = len(x)
    out = np.empty((n, 3))
    for start in range(0, n, block):
        idx = np.arange(start, min(n, start + block))
        d = x[idx, None, :] - x[None, :, :]                      # (b, N, 3)
        r2 = np.einsum("bjk,bjk->bj", d, d)
        r2[np.arange(len(idx)), idx] = np.inf                    # no self pair
        inv_r = 1.0 / np.sqrt(r2)
        proj = np.einsum("bjk,jk->bj", d, force) * inv_r ** 2
        out[idx] = (np.einsum("bj,jk->bk", inv_r, force)
                    + np.einsum("bj,bjk->bk", proj * inv_r, d))
    fn = np.einsum("ik,ik->i", force, normal)
    out += (3.0 * force - fn[:, None] * normal) * np.sqrt(math.pi / np.asarray(area))[:, None]
    return scale * out


def shear_velocity(x, shear_rate):
    """u∞ = (γ̇ x2, 0, 0) (μm/s) at the points x (N,3) μm, γ̇ in 1/s (spec 3)."""
    u = np.zeros_like(np.asarray(x, dtype=np.float64))
    u[:, 0] = shear_rate * x[:, 1]
    return u


@dataclass
class StokesFlow:
    """Unbounded simple shear around a closed membrane at viscosity ratio λ = 1.

    faces (F,3) of the outward-oriented mesh; eta0 the outer (= inner) viscosity in Pa·s
    (= pN·s/μm²); shear_rate γ̇ in 1/s. :meth:`velocity` gives u_i (μm/s) of eq. 3.2.
    λ ≠ 1 is :class:`mesh_sim.stokes_double.ViscousContrastFlow` (``make_flow`` picks).
    summation: the kernel of the sum, called as ``summation(x, force, area, normal, scale,
    out)`` like :func:`stokeslet_sum`; None is the direct sum (``make_flow`` passes
    :func:`mesh_sim.stokes_fmm.single_layer_sum`, the FMM beyond its crossover)."""

    faces: np.ndarray
    eta0: float
    shear_rate: float = 0.0
    viscosity_ratio: float = 1.0
    summation: object = None
    _area: np.ndarray = field(default=None, init=False, repr=False)
    _normal: np.ndarray = field(default=None, init=False, repr=False)

    def __post_init__(self):
        if not (math.isfinite(self.eta0) and self.eta0 > 0):
            raise ValueError(f"eta0={self.eta0}: the viscosity must be a finite number > 0 Pa*s")
        if not math.isfinite(self.shear_rate):
            raise ValueError(f"shear_rate={self.shear_rate}: must be a finite number (1/s)")
        if self.viscosity_ratio != 1.0:
            raise ValueError(f"viscosity_ratio={self.viscosity_ratio}: the single layer alone is lambda = 1; "
                             f"use mesh_sim.stokes_double.make_flow for lambda != 1")
        self.faces = np.ascontiguousarray(self.faces, dtype=np.int64)
        n = int(self.faces.max()) + 1
        self._area = np.zeros(n)
        self._normal = np.zeros((n, 3))

    @property
    def scale(self):
        """1/(8π η0) in μm²/(pN·s)."""
        return 1.0 / (8.0 * math.pi * self.eta0)

    def disturbance(self, x, force, out=None):
        """The single-layer part of eq. 3.2 alone (μm/s): the velocity the nodal forces
        ``force`` (N,3) pN drive at the vertices x (N,3) μm, without u∞."""
        x = np.ascontiguousarray(x, dtype=np.float64)
        force = np.ascontiguousarray(force, dtype=np.float64)
        if out is None:
            out = np.empty_like(x)
        vertex_areas_normals(x, self.faces, self._area, self._normal)
        kernel = self.summation or (stokeslet_sum if len(x) >= PARALLEL_FROM else stokeslet_sum_serial)
        kernel(x, force, self._area, self._normal, self.scale, out)
        return out

    def velocity(self, x, force, out=None):
        """u_i = u∞(x_i) + the single layer of the nodal forces (eq. 3.2), (N,3) μm/s."""
        out = self.disturbance(x, force, out)
        out[:, 0] += self.shear_rate * x[:, 1]
        return out
