"""Viscosity ratio λ ≠ 1: the double layer and its second-kind equation, solved by GMRES
(model.md §3.1b, docs/flow.md).

Units as :mod:`mesh_sim.stokes`: μm, pN, Pa·s (= pN·s/μm²), 1/s, μm/s.

For λ = η_in/η0 the membrane velocity solves (Pozrikidis 1992, eq. 5.3.9, n outward)

    u(x_i) − β/(4π) D[u](x_i) = 2/(1+λ) [u∞(x_i) + S[F](x_i)/(8πη0)],  β = (1−λ)/(1+λ),   (3.8)

with S[F] the single layer of :func:`mesh_sim.stokes.stokeslet_sum` and the double layer
D[u](x_i) = PV ∮ u(y)·T(y − x_i)·n(y) dS(y), T_abc(r) = −6 r_a r_b r_c/r⁵. The principal value
is regularised by subtracting u(x_i) (∮ T·n dS = −4π I on the surface):

    D[u](x_i) = Σ_{j≠i} A_j (u_j − u_i)·T(x_j − x_i)·n_j − 4π u_i                         (3.9)

(the vertex rule; the subtracted integrand is bounded, so the self patch adds nothing at
this order). Rigid-body motions are eigenfunctions of D with eigenvalue −4π, so a rigid
particle's velocity is the same for every λ. (3.8) is solved by GMRES
(scipy.sparse.linalg.gmres, relative tolerance ``rtol``), matrix-free, warm-started from the
previous solution.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np
from scipy.sparse.linalg import LinearOperator, gmres

from .kernels import STRICT
from .stokes import BLOCK, StokesFlow, vertex_areas_normals
from .stokes_fmm import single_layer_sum

__all__ = ["double_layer_sum", "ViscousContrastFlow", "make_flow"]


@numba.njit(**STRICT)
def double_layer_sum(x, u, area, normal, out):
    """out (N,3) = D[u] of eq. 3.9 at the vertices x (N,3) μm for the vertex velocities u
    (N,3), vertex areas (N,) μm² and unit normals (N,3); units of u. The loop order of
    :func:`mesh_sim.stokes.stokeslet_sum` (a block of targets innermost for one source, the
    arrays split by coordinate), so that it vectorises without reordering any sum."""
    n = x.shape[0]
    px = np.ascontiguousarray(x[:, 0])
    py = np.ascontiguousarray(x[:, 1])
    pz = np.ascontiguousarray(x[:, 2])
    qx = np.ascontiguousarray(u[:, 0])
    qy = np.ascontiguousarray(u[:, 1])
    qz = np.ascontiguousarray(u[:, 2])
    ox = np.zeros(n)
    oy = np.zeros(n)
    oz = np.zeros(n)
    for b in range((n + BLOCK - 1) // BLOCK):
        lo = b * BLOCK
        hi = min(n, lo + BLOCK)
        for j in range(n):
            xj, yj, zj = px[j], py[j], pz[j]
            uxj, uyj, uzj = qx[j], qy[j], qz[j]
            nxj, nyj, nzj = normal[j, 0], normal[j, 1], normal[j, 2]
            aj = -6.0 * area[j]
            for i in range(lo, hi):
                rx = xj - px[i]
                ry = yj - py[i]
                rz = zj - pz[i]
                r2 = rx * rx + ry * ry + rz * rz
                inv_r = 1.0 / math.sqrt(r2) if r2 > 0.0 else 0.0
                inv_r2 = inv_r * inv_r
                inv_r5 = inv_r2 * inv_r2 * inv_r
                du = (uxj - qx[i]) * rx + (uyj - qy[i]) * ry + (uzj - qz[i]) * rz
                w = aj * du * (rx * nxj + ry * nyj + rz * nzj) * inv_r5
                ox[i] += w * rx
                oy[i] += w * ry
                oz[i] += w * rz
    for i in range(n):
        out[i, 0] = ox[i] - 4.0 * math.pi * qx[i]
        out[i, 1] = oy[i] - 4.0 * math.pi * qy[i]
        out[i, 2] = oz[i] - 4.0 * math.pi * qz[i]


@dataclass
class ViscousContrastFlow:
    """Unbounded simple shear around a closed membrane of viscosity ratio λ ≠ 1 (eq. 3.8):
    the interface of :class:`mesh_sim.stokes.StokesFlow` (``disturbance``, ``velocity``,
    ``shear_rate``, ``eta0``), each call one GMRES solve; ``last_iterations`` and
    ``last_residual`` say how it went (a solve that misses ``rtol`` raises RuntimeError);
    ``summation`` the single layer's kernel, as in StokesFlow (the double layer is the direct
    sum). The solver has no upper limit on λ: the six rigid-body modes have the eigenvalue
    2/(1 + λ) of the operator of eq. 3.8, which GMRES resolves in a few more products (measured
    from a cold start, N = 162 and 642: 10–11 products at λ = 2, 22–26 at λ = 50–400; the
    rigid-particle limit up to λ = 400 is in tests/physics/test_stokes_double_layer.py)."""

    faces: np.ndarray
    eta0: float
    shear_rate: float = 0.0
    viscosity_ratio: float = 2.0
    rtol: float = 1e-8
    summation: object = None
    last_iterations: int = 0
    last_residual: float = 0.0
    _single: StokesFlow = field(default=None, init=False, repr=False)
    _guess: dict = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self):
        lam = float(self.viscosity_ratio)
        if not (math.isfinite(lam) and lam > 0):
            raise ValueError(f"viscosity_ratio={lam}: must be a finite number > 0")
        self._single = StokesFlow(self.faces, self.eta0, self.shear_rate, summation=self.summation)
        self.faces = self._single.faces

    @property
    def beta(self):
        """β = (1 − λ)/(1 + λ)."""
        return (1.0 - self.viscosity_ratio) / (1.0 + self.viscosity_ratio)

    def _solve(self, x, rhs, key):
        n = len(x)
        area, normal = np.zeros(n), np.zeros((n, 3))
        vertex_areas_normals(x, self.faces, area, normal)
        work = np.empty((n, 3))
        c = self.beta / (4.0 * math.pi)
        count = [0]

        def matvec(v):
            count[0] += 1
            u = np.ascontiguousarray(v.reshape(n, 3))
            double_layer_sum(x, u, area, normal, work)
            return (u - c * work).ravel()

        op = LinearOperator((3 * n, 3 * n), matvec=matvec, dtype=np.float64)
        b = rhs.ravel()
        guess = self._guess.get(key)
        x0 = guess if guess is not None and guess.shape == b.shape else b
        sol, info = gmres(op, b, x0=x0, rtol=self.rtol, atol=0.0, restart=60, maxiter=20)
        res = float(np.linalg.norm(matvec(sol) - b) / max(np.linalg.norm(b), 1e-300))
        self.last_iterations, self.last_residual = count[0], res
        if info != 0 and res > 10 * self.rtol:
            raise RuntimeError(f"GMRES did not converge (lambda = {self.viscosity_ratio:g}): relative residual "
                               f"{res:.1e} after {count[0]} products")
        self._guess[key] = sol
        return sol.reshape(n, 3)

    def disturbance(self, x, force, out=None):
        """The velocity (N,3) μm/s the nodal forces drive without u∞ (eq. 3.8, u∞ = 0)."""
        x = np.ascontiguousarray(x, dtype=np.float64)
        rhs = 2.0 / (1.0 + self.viscosity_ratio) * self._single.disturbance(x, force)
        u = self._solve(x, rhs, "disturbance")
        if out is not None:
            out[...] = u
            return out
        return u

    def velocity(self, x, force, out=None):
        """u (N,3) μm/s of eq. 3.8 with the simple shear."""
        x = np.ascontiguousarray(x, dtype=np.float64)
        rhs = self._single.disturbance(x, force)
        rhs[:, 0] += self.shear_rate * x[:, 1]
        u = self._solve(x, 2.0 / (1.0 + self.viscosity_ratio) * rhs, "velocity")
        if out is not None:
            out[...] = u
            return out
        return u


def make_flow(faces, eta0, shear_rate=0.0, viscosity_ratio=1.0):
    """:class:`~mesh_sim.stokes.StokesFlow` at λ = 1 (explicit), else
    :class:`ViscousContrastFlow` (GMRES); the single layer by
    :func:`mesh_sim.stokes_fmm.single_layer_sum` (the FMM from its crossover on, when fmm3dpy
    is installed)."""
    if viscosity_ratio == 1.0:
        return StokesFlow(faces, eta0, shear_rate, summation=single_layer_sum)
    return ViscousContrastFlow(faces, eta0, shear_rate, viscosity_ratio, summation=single_layer_sum)
