"""The five energy terms of the membrane network (spec 2.2), each with its analytic gradient.

Units: positions in μm, energies in pN·μm (= 1e-18 J), gradients in pN (= -force).

Every term is a module-level ``numba.njit(cache=True)`` kernel with the signature
``term(x, ..., grad_out) -> energy``: ``x`` is the (N, 3) array of vertex positions and
the kernel *adds* ∂E/∂x into the preallocated (N, 3) array ``grad_out`` (so the terms can
share one array; zero it first to get one term alone). :class:`EnergyModel` holds the
parameters and reference state, sums the terms and gives the per-term breakdown.

Terms (spec 2.2):

1. bonds        U = Σ_b (k1/2)(r − r0)² [1 + (k2/2)(r/r0 − 1)²],  k1 = 4μ/√3, k2 = 1
2. bending      U = (κ/2) Σ_i (2H_i)² A_i, cotangent mean curvature, mixed Voronoi areas
                (Meyer et al. 2003), zero spontaneous curvature
3. local area   U = (k_d/2) Σ_t (A_t − A_t0)² / A_t0
4. global area  U = (k_A/2) (A − S)² / S
5. volume       U = (k_V/2) (V − V0)² / V0

The free energy F of spec 2.5 is bonds + bending + local area; the global penalties are
constraints and are reported separately.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np

#: the five energy terms, in the order of EnergyModel's per-term breakdown (spec 2.1)
TERM_NAMES = ("bond", "bending", "local_area", "global_area", "volume")
FREE_ENERGY_TERMS = ("bond", "bending", "local_area")
PN_UM_TO_J = 1e-18
# Strict IEEE arithmetic, no fast-math flags: with ``reassoc``/``contract`` LLVM reorders
# sums and fuses multiply-adds differently for every CPU target, and the calibration's
# fold points and fits then moved with the host (issue 10: F2 0.0796 - 0.755 a on one
# host, 0.0821 - 0.895 a on another). Measured cost of strict arithmetic: 172 -> 180 us
# per energy + gradient at N = 578 (+5 %).
_STRICT = dict(cache=True, error_model="numpy")


# ----------------------------------------------------------------------------------
# kernels
# ----------------------------------------------------------------------------------
@numba.njit(**_STRICT)
def bond_energy_gradient(x, edges, r0, k1, k2, grad_out):
    """Bond energy Σ (k1/2)(r − r0)²[1 + (k2/2)(r/r0 − 1)²] (spec 2.2) in pN·μm.

    x (N,3) μm; edges (E,2) int; r0 (E,) μm; k1 pN/μm; k2 dimensionless.
    Adds the gradient (pN) into grad_out (N,3).
    With s = r/r0 − 1: U = (k1 r0²/2)(s² + k2 s⁴/2), dU/dr = k1 r0 (s + k2 s³).
    """
    energy = 0.0
    for b in range(edges.shape[0]):
        i = edges[b, 0]
        j = edges[b, 1]
        dx = x[j, 0] - x[i, 0]
        dy = x[j, 1] - x[i, 1]
        dz = x[j, 2] - x[i, 2]
        r = math.sqrt(dx * dx + dy * dy + dz * dz)
        rr = r0[b]
        s = r / rr - 1.0
        s2 = s * s
        energy += 0.5 * k1 * rr * rr * (s2 + 0.5 * k2 * s2 * s2)
        coef = k1 * rr * (s + k2 * s2 * s) / r
        grad_out[j, 0] += coef * dx
        grad_out[j, 1] += coef * dy
        grad_out[j, 2] += coef * dz
        grad_out[i, 0] -= coef * dx
        grad_out[i, 1] -= coef * dy
        grad_out[i, 2] -= coef * dz
    return energy


@numba.njit(**_STRICT)
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@numba.njit(**_STRICT)
def _obtuse_weight(d0, d1, d2, l01, l02, l12, band):
    """Weight w of the obtuse rule in the mixed area, the obtuse corner k (−1 if none)
    and dw/dc with c = −cos θ_k: w = smoothstep(c/band) (w = 1 for band = 0)."""
    if d0 < 0.0:
        c = -d0 / math.sqrt(l01 * l02)
        k = 0
    elif d1 < 0.0:
        c = -d1 / math.sqrt(l01 * l12)
        k = 1
    elif d2 < 0.0:
        c = -d2 / math.sqrt(l02 * l12)
        k = 2
    else:
        return 0.0, -1, 0.0
    if band <= 0.0:
        return 1.0, k, 0.0
    t = c / band
    if t >= 1.0:
        return 1.0, k, 0.0
    return t * t * (3.0 - 2.0 * t), k, 6.0 * t * (1.0 - t) / band


@numba.njit(**_STRICT)
def _add_cos_gradient(x, vk, va, vb, coef, grad_out):
    """Adds coef ∂cos θ_k/∂x, θ_k the angle at vk between u = x_a − x_k and v = x_b − x_k."""
    ux = x[va, 0] - x[vk, 0]
    uy = x[va, 1] - x[vk, 1]
    uz = x[va, 2] - x[vk, 2]
    vx = x[vb, 0] - x[vk, 0]
    vy = x[vb, 1] - x[vk, 1]
    vz = x[vb, 2] - x[vk, 2]
    d = ux * vx + uy * vy + uz * vz
    pp = ux * ux + uy * uy + uz * uz
    qq = vx * vx + vy * vy + vz * vz
    pq = math.sqrt(pp * qq)
    a = coef / pq
    bu = coef * d / (pq * pp)
    bv = coef * d / (pq * qq)
    gux = a * vx - bu * ux
    guy = a * vy - bu * uy
    guz = a * vz - bu * uz
    gvx = a * ux - bv * vx
    gvy = a * uy - bv * vy
    gvz = a * uz - bv * vz
    grad_out[va, 0] += gux
    grad_out[va, 1] += guy
    grad_out[va, 2] += guz
    grad_out[vb, 0] += gvx
    grad_out[vb, 1] += gvy
    grad_out[vb, 2] += gvz
    grad_out[vk, 0] -= gux + gvx
    grad_out[vk, 1] -= guy + gvy
    grad_out[vk, 2] -= guz + gvz


@numba.njit(**_STRICT)
def bending_energy_gradient(x, faces, kappa, grad_out, curv_work, area_work, adj_work, obtuse_band):
    """Discrete Helfrich energy (κ/2) Σ_i (2H_i)² A_i (spec 2.2) in pN·μm.

    With the cotangent formula c_i = Σ_j (cot α_ij + cot β_ij)(x_i − x_j) = 2 A_i (2H_i n_i)
    and the mixed Voronoi area A_i of Meyer et al. (2003), the energy is
    Σ_i κ |c_i|² / (8 A_i) (zero spontaneous curvature, so the sign of H does not enter).

    x (N,3) μm; faces (F,3) int, outward oriented; kappa pN·μm.
    Adds the gradient (pN) into grad_out (N,3). curv_work (N,3), area_work (N,) and
    adj_work (N,4) are scratch arrays; on return they hold c_i (μm) and the mixed areas A_i (μm²), so that
    2|H_i| = |c_i| / (2 A_i) and the bending energy of vertex i is κ|c_i|²/(8A_i).
    Mixed area (Meyer et al.): Voronoi (circumcentric) areas in a non-obtuse triangle;
    in an obtuse one area/2 to the obtuse corner and area/4 to the others. Both rules
    agree at a right angle, but their derivatives do not, so the exact rule makes the
    energy only C⁰-smooth in the gradient: a minimum can sit on the kink, where no
    minimizer can bring the residual force below the jump (~1e-2 pN here). With
    obtuse_band = ε > 0 the switch is blended, A = (1 − w) A_Voronoi + w A_obtuse with
    w = smoothstep(−cos θ_max / ε), which makes the energy C¹; ε = 0 is Meyer's rule
    exactly. The blend only acts on triangles with 90° < θ_max < 90° + asin(ε).
    """
    n = x.shape[0]
    for i in range(n):
        curv_work[i, 0] = 0.0
        curv_work[i, 1] = 0.0
        curv_work[i, 2] = 0.0
        area_work[i] = 0.0
    nf = faces.shape[0]
    # pass 1: curvature vectors and mixed areas
    for t in range(nf):
        v0 = faces[t, 0]
        v1 = faces[t, 1]
        v2 = faces[t, 2]
        # edge vectors
        e01x = x[v1, 0] - x[v0, 0]
        e01y = x[v1, 1] - x[v0, 1]
        e01z = x[v1, 2] - x[v0, 2]
        e02x = x[v2, 0] - x[v0, 0]
        e02y = x[v2, 1] - x[v0, 1]
        e02z = x[v2, 2] - x[v0, 2]
        e12x = x[v2, 0] - x[v1, 0]
        e12y = x[v2, 1] - x[v1, 1]
        e12z = x[v2, 2] - x[v1, 2]
        nx, ny, nz = _cross(e01x, e01y, e01z, e02x, e02y, e02z)
        s = math.sqrt(nx * nx + ny * ny + nz * nz)  # twice the triangle area
        d0 = e01x * e02x + e01y * e02y + e01z * e02z  # corner 0
        d1 = -(e01x * e12x + e01y * e12y + e01z * e12z)  # corner 1: (v0-v1).(v2-v1)
        d2 = e02x * e12x + e02y * e12y + e02z * e12z  # corner 2: (v0-v2).(v1-v2)
        cot0 = d0 / s
        cot1 = d1 / s
        cot2 = d2 / s
        # cot0 weights edge (v1,v2), cot1 edge (v2,v0), cot2 edge (v0,v1)
        curv_work[v1, 0] -= cot0 * e12x
        curv_work[v1, 1] -= cot0 * e12y
        curv_work[v1, 2] -= cot0 * e12z
        curv_work[v2, 0] += cot0 * e12x
        curv_work[v2, 1] += cot0 * e12y
        curv_work[v2, 2] += cot0 * e12z
        curv_work[v2, 0] += cot1 * e02x
        curv_work[v2, 1] += cot1 * e02y
        curv_work[v2, 2] += cot1 * e02z
        curv_work[v0, 0] -= cot1 * e02x
        curv_work[v0, 1] -= cot1 * e02y
        curv_work[v0, 2] -= cot1 * e02z
        curv_work[v0, 0] -= cot2 * e01x
        curv_work[v0, 1] -= cot2 * e01y
        curv_work[v0, 2] -= cot2 * e01z
        curv_work[v1, 0] += cot2 * e01x
        curv_work[v1, 1] += cot2 * e01y
        curv_work[v1, 2] += cot2 * e01z
        area = 0.5 * s
        l01 = e01x * e01x + e01y * e01y + e01z * e01z
        l02 = e02x * e02x + e02y * e02y + e02z * e02z
        l12 = e12x * e12x + e12y * e12y + e12z * e12z
        a0v = 0.125 * (cot1 * l02 + cot2 * l01)  # Voronoi (circumcentric) parts
        a1v = 0.125 * (cot0 * l12 + cot2 * l01)
        a2v = 0.125 * (cot0 * l12 + cot1 * l02)
        w, k, dwdc = _obtuse_weight(d0, d1, d2, l01, l02, l12, obtuse_band)
        if w > 0.0:
            o0 = 0.5 * area if k == 0 else 0.25 * area
            o1 = 0.5 * area if k == 1 else 0.25 * area
            o2 = 0.5 * area if k == 2 else 0.25 * area
            area_work[v0] += (1.0 - w) * a0v + w * o0
            area_work[v1] += (1.0 - w) * a1v + w * o1
            area_work[v2] += (1.0 - w) * a2v + w * o2
        else:
            area_work[v0] += a0v
            area_work[v1] += a1v
            area_work[v2] += a2v
    # pass 2: energy; store dE/dc_i in curv_work and dE/dA_i in area_work
    energy = 0.0
    for i in range(n):
        c2 = curv_work[i, 0] ** 2 + curv_work[i, 1] ** 2 + curv_work[i, 2] ** 2
        a = area_work[i]
        energy += kappa * c2 / (8.0 * a)
    return energy + _bending_backward(x, faces, kappa, grad_out, curv_work, area_work, adj_work,
                                      obtuse_band)


@numba.njit(**_STRICT)
def _bending_backward(x, faces, kappa, grad_out, curv_work, area_work, adj_work, obtuse_band):
    """Adjoint pass of :func:`bending_energy_gradient`; returns 0.0 (energy already summed).

    adj_work (N,4) receives g_i = ∂E/∂c_i = κ c_i/(4A_i) (columns 0-2) and
    h_i = ∂E/∂A_i = −κ|c_i|²/(8A_i²) (column 3). Each triangle's contributions to c and A
    are then differentiated with the obtuse/Voronoi choice held fixed, using
    cot_k = d_k / s (d_k the dot product of the two edges at corner k, s = twice the
    area, common to the three corners): Σ_k Q_k ∂cot_k = (Σ_k Q_k ∂d_k)/s − (Σ_k Q_k d_k) ∂s/s².
    """
    n = x.shape[0]
    g = adj_work  # columns 0-2: g_i, column 3: h_i
    for i in range(n):
        a = area_work[i]
        c0 = curv_work[i, 0]
        c1 = curv_work[i, 1]
        c2 = curv_work[i, 2]
        f = kappa / (4.0 * a)
        g[i, 0] = f * c0
        g[i, 1] = f * c1
        g[i, 2] = f * c2
        g[i, 3] = -kappa * (c0 * c0 + c1 * c1 + c2 * c2) / (8.0 * a * a)
    for t in range(faces.shape[0]):
        v0 = faces[t, 0]
        v1 = faces[t, 1]
        v2 = faces[t, 2]
        e01x = x[v1, 0] - x[v0, 0]
        e01y = x[v1, 1] - x[v0, 1]
        e01z = x[v1, 2] - x[v0, 2]
        e02x = x[v2, 0] - x[v0, 0]
        e02y = x[v2, 1] - x[v0, 1]
        e02z = x[v2, 2] - x[v0, 2]
        e12x = e02x - e01x
        e12y = e02y - e01y
        e12z = e02z - e01z
        nx, ny, nz = _cross(e01x, e01y, e01z, e02x, e02y, e02z)
        s = math.sqrt(nx * nx + ny * ny + nz * nz)
        inv_s = 1.0 / s
        nx *= inv_s
        ny *= inv_s
        nz *= inv_s
        d0 = e01x * e02x + e01y * e02y + e01z * e02z
        d1 = -(e01x * e12x + e01y * e12y + e01z * e12z)
        d2 = e02x * e12x + e02y * e12y + e02z * e12z
        cot0 = d0 * inv_s
        cot1 = d1 * inv_s
        cot2 = d2 * inv_s
        l01 = e01x * e01x + e01y * e01y + e01z * e01z
        l02 = e02x * e02x + e02y * e02y + e02z * e02z
        l12 = e12x * e12x + e12y * e12y + e12z * e12z
        w, k, dwdc = _obtuse_weight(d0, d1, d2, l01, l02, l12, obtuse_band)
        wv = 1.0 - w
        g0x = g[v0, 0]
        g0y = g[v0, 1]
        g0z = g[v0, 2]
        g1x = g[v1, 0]
        g1y = g[v1, 1]
        g1z = g[v1, 2]
        g2x = g[v2, 0]
        g2y = g[v2, 1]
        g2z = g[v2, 2]
        h0 = g[v0, 3]
        h1 = g[v1, 3]
        h2 = g[v2, 3]
        # Q_k: coefficient of cot_k in the adjoint (edge opposite corner k)
        q0 = -((g1x - g2x) * e12x + (g1y - g2y) * e12y + (g1z - g2z) * e12z)
        q1 = (g2x - g0x) * e02x + (g2y - g0y) * e02y + (g2z - g0z) * e02z
        q2 = -((g0x - g1x) * e01x + (g0y - g1y) * e01y + (g0z - g1z) * e01z)
        # linear parts: cot_k (g_a - g_b) [+ cot_k (h_a + h_b)/4 (x_a - x_b)]
        f0x = cot0 * (g1x - g2x)
        f0y = cot0 * (g1y - g2y)
        f0z = cot0 * (g1z - g2z)
        f1x = cot1 * (g2x - g0x)
        f1y = cot1 * (g2y - g0y)
        f1z = cot1 * (g2z - g0z)
        f2x = cot2 * (g0x - g1x)
        f2y = cot2 * (g0y - g1y)
        f2z = cot2 * (g0z - g1z)
        cs = 0.0
        if wv > 0.0:
            h12 = wv * (h1 + h2)
            h20 = wv * (h2 + h0)
            h01 = wv * (h0 + h1)
            q0 += 0.125 * h12 * l12
            q1 += 0.125 * h20 * l02
            q2 += 0.125 * h01 * l01
            l0 = -0.25 * cot0 * h12  # times e12 = -(x1 - x2)
            l1 = 0.25 * cot1 * h20   # times e02 = x2 - x0
            l2 = -0.25 * cot2 * h01  # times e01 = -(x0 - x1)
            f0x += l0 * e12x
            f0y += l0 * e12y
            f0z += l0 * e12z
            f1x += l1 * e02x
            f1y += l1 * e02y
            f1z += l1 * e02z
            f2x += l2 * e01x
            f2y += l2 * e01y
            f2z += l2 * e01z
        if w > 0.0:
            if k == 0:
                wo = 0.5 * h0 + 0.25 * (h1 + h2)
            elif k == 1:
                wo = 0.5 * h1 + 0.25 * (h0 + h2)
            else:
                wo = 0.5 * h2 + 0.25 * (h0 + h1)
            cs = 0.5 * w * wo  # w W ∂A = (w W/2) ∂s
            if dwdc != 0.0:
                area = 0.5 * s
                z = (wo * area
                     - h0 * 0.125 * (cot1 * l02 + cot2 * l01)
                     - h1 * 0.125 * (cot0 * l12 + cot2 * l01)
                     - h2 * 0.125 * (cot0 * l12 + cot1 * l02))
                if k == 0:
                    _add_cos_gradient(x, v0, v1, v2, -z * dwdc, grad_out)
                elif k == 1:
                    _add_cos_gradient(x, v1, v2, v0, -z * dwdc, grad_out)
                else:
                    _add_cos_gradient(x, v2, v0, v1, -z * dwdc, grad_out)
        cs -= (q0 * d0 + q1 * d1 + q2 * d2) * inv_s * inv_s
        q0 *= inv_s
        q1 *= inv_s
        q2 *= inv_s
        # ∂s/∂x0 = n × e12, ∂s/∂x1 = -n × e02, ∂s/∂x2 = n × e01
        s0x, s0y, s0z = _cross(nx, ny, nz, e12x, e12y, e12z)
        s1x, s1y, s1z = _cross(nx, ny, nz, e02x, e02y, e02z)
        s2x, s2y, s2z = _cross(nx, ny, nz, e01x, e01y, e01z)
        grad_out[v0, 0] += -q0 * (e01x + e02x) + (q1 - q2) * e12x + cs * s0x + f2x - f1x
        grad_out[v0, 1] += -q0 * (e01y + e02y) + (q1 - q2) * e12y + cs * s0y + f2y - f1y
        grad_out[v0, 2] += -q0 * (e01z + e02z) + (q1 - q2) * e12z + cs * s0z + f2z - f1z
        grad_out[v1, 0] += (q0 - q2) * e02x + q1 * (e01x - e12x) - cs * s1x + f0x - f2x
        grad_out[v1, 1] += (q0 - q2) * e02y + q1 * (e01y - e12y) - cs * s1y + f0y - f2y
        grad_out[v1, 2] += (q0 - q2) * e02z + q1 * (e01z - e12z) - cs * s1z + f0z - f2z
        grad_out[v2, 0] += (q0 - q1) * e01x + q2 * (e02x + e12x) + cs * s2x + f1x - f0x
        grad_out[v2, 1] += (q0 - q1) * e01y + q2 * (e02y + e12y) + cs * s2y + f1y - f0y
        grad_out[v2, 2] += (q0 - q1) * e01z + q2 * (e02z + e12z) + cs * s2z + f1z - f0z
    return 0.0


@numba.njit(**_STRICT)
def _add_area_gradient(x, v0, v1, v2, nx, ny, nz, w, grad_out):
    """Adds w ∂A_t/∂x for triangle (v0, v1, v2) with unit normal n:
    ∂A/∂x0 = ½ n × (x2 − x1), ∂A/∂x1 = ½ n × (x0 − x2), ∂A/∂x2 = ½ n × (x1 − x0)."""
    hw = 0.5 * w
    e01x = x[v1, 0] - x[v0, 0]
    e01y = x[v1, 1] - x[v0, 1]
    e01z = x[v1, 2] - x[v0, 2]
    e02x = x[v2, 0] - x[v0, 0]
    e02y = x[v2, 1] - x[v0, 1]
    e02z = x[v2, 2] - x[v0, 2]
    e12x = e02x - e01x
    e12y = e02y - e01y
    e12z = e02z - e01z
    cx, cy, cz = _cross(nx, ny, nz, e12x, e12y, e12z)
    grad_out[v0, 0] += hw * cx
    grad_out[v0, 1] += hw * cy
    grad_out[v0, 2] += hw * cz
    cx, cy, cz = _cross(nx, ny, nz, e02x, e02y, e02z)
    grad_out[v1, 0] -= hw * cx
    grad_out[v1, 1] -= hw * cy
    grad_out[v1, 2] -= hw * cz
    cx, cy, cz = _cross(nx, ny, nz, e01x, e01y, e01z)
    grad_out[v2, 0] += hw * cx
    grad_out[v2, 1] += hw * cy
    grad_out[v2, 2] += hw * cz


@numba.njit(**_STRICT)
def triangle_areas(x, faces, out):
    """Triangle areas (μm²) into out (F,); returns their sum."""
    total = 0.0
    for t in range(faces.shape[0]):
        v0 = faces[t, 0]
        v1 = faces[t, 1]
        v2 = faces[t, 2]
        nx, ny, nz = _cross(x[v1, 0] - x[v0, 0], x[v1, 1] - x[v0, 1], x[v1, 2] - x[v0, 2],
                            x[v2, 0] - x[v0, 0], x[v2, 1] - x[v0, 1], x[v2, 2] - x[v0, 2])
        a = 0.5 * math.sqrt(nx * nx + ny * ny + nz * nz)
        out[t] = a
        total += a
    return total


@numba.njit(**_STRICT)
def enclosed_volume(x, faces):
    """Volume (μm³) enclosed by the outward-oriented closed surface: Σ_t x0·(x1 × x2)/6."""
    vol = 0.0
    for t in range(faces.shape[0]):
        v0 = faces[t, 0]
        v1 = faces[t, 1]
        v2 = faces[t, 2]
        cx, cy, cz = _cross(x[v1, 0], x[v1, 1], x[v1, 2], x[v2, 0], x[v2, 1], x[v2, 2])
        vol += x[v0, 0] * cx + x[v0, 1] * cy + x[v0, 2] * cz
    return vol / 6.0


@numba.njit(**_STRICT)
def local_area_energy_gradient(x, faces, area0, k_local, grad_out):
    """Local area penalty (k_d/2) Σ_t (A_t − A_t0)²/A_t0 (spec 2.2) in pN·μm.

    area0 (F,) μm² reference areas; k_local pN/μm. Adds the gradient (pN) into grad_out.
    """
    energy = 0.0
    for t in range(faces.shape[0]):
        v0 = faces[t, 0]
        v1 = faces[t, 1]
        v2 = faces[t, 2]
        nx, ny, nz = _cross(x[v1, 0] - x[v0, 0], x[v1, 1] - x[v0, 1], x[v1, 2] - x[v0, 2],
                            x[v2, 0] - x[v0, 0], x[v2, 1] - x[v0, 1], x[v2, 2] - x[v0, 2])
        s = math.sqrt(nx * nx + ny * ny + nz * nz)
        a = 0.5 * s
        da = a - area0[t]
        energy += 0.5 * k_local * da * da / area0[t]
        w = k_local * da / area0[t]
        _add_area_gradient(x, v0, v1, v2, nx / s, ny / s, nz / s, w, grad_out)
    return energy


@numba.njit(**_STRICT)
def global_area_energy_gradient(x, faces, area_target, k_area, grad_out, work):
    """Global area penalty (k_A/2)(A − S)²/S (spec 2.2) in pN·μm.

    area_target S μm²; k_area pN/μm. Adds the gradient (pN) into grad_out (N,3); work
    (N,3) is scratch (on return it holds ∂A/∂x, μm).
    """
    n = x.shape[0]
    for i in range(n):
        work[i, 0] = 0.0
        work[i, 1] = 0.0
        work[i, 2] = 0.0
    total = 0.0
    for t in range(faces.shape[0]):
        v0 = faces[t, 0]
        v1 = faces[t, 1]
        v2 = faces[t, 2]
        nx, ny, nz = _cross(x[v1, 0] - x[v0, 0], x[v1, 1] - x[v0, 1], x[v1, 2] - x[v0, 2],
                            x[v2, 0] - x[v0, 0], x[v2, 1] - x[v0, 1], x[v2, 2] - x[v0, 2])
        s = math.sqrt(nx * nx + ny * ny + nz * nz)
        total += 0.5 * s
        _add_area_gradient(x, v0, v1, v2, nx / s, ny / s, nz / s, 1.0, work)
    da = total - area_target
    w = k_area * da / area_target
    for i in range(n):
        grad_out[i, 0] += w * work[i, 0]
        grad_out[i, 1] += w * work[i, 1]
        grad_out[i, 2] += w * work[i, 2]
    return 0.5 * k_area * da * da / area_target


@numba.njit(**_STRICT)
def volume_energy_gradient(x, faces, volume_target, k_volume, grad_out, work):
    """Global volume penalty (k_V/2)(V − V0)²/V0 (spec 2.2) in pN·μm.

    volume_target V0 μm³; k_volume pN/μm². V = Σ_t x0·(x1 × x2)/6 and
    ∂V/∂x0 = (x1 × x2)/6, cyclic. Adds the gradient (pN) into grad_out (N,3); work (N,3)
    is scratch (on return it holds ∂V/∂x, μm²).
    """
    n = x.shape[0]
    for i in range(n):
        work[i, 0] = 0.0
        work[i, 1] = 0.0
        work[i, 2] = 0.0
    vol = 0.0
    for t in range(faces.shape[0]):
        v0 = faces[t, 0]
        v1 = faces[t, 1]
        v2 = faces[t, 2]
        cx, cy, cz = _cross(x[v1, 0], x[v1, 1], x[v1, 2], x[v2, 0], x[v2, 1], x[v2, 2])
        vol += x[v0, 0] * cx + x[v0, 1] * cy + x[v0, 2] * cz
        work[v0, 0] += cx
        work[v0, 1] += cy
        work[v0, 2] += cz
        cx, cy, cz = _cross(x[v2, 0], x[v2, 1], x[v2, 2], x[v0, 0], x[v0, 1], x[v0, 2])
        work[v1, 0] += cx
        work[v1, 1] += cy
        work[v1, 2] += cz
        cx, cy, cz = _cross(x[v0, 0], x[v0, 1], x[v0, 2], x[v1, 0], x[v1, 1], x[v1, 2])
        work[v2, 0] += cx
        work[v2, 1] += cy
        work[v2, 2] += cz
    vol /= 6.0
    dv = vol - volume_target
    w = k_volume * dv / volume_target / 6.0
    for i in range(n):
        grad_out[i, 0] += w * work[i, 0]
        grad_out[i, 1] += w * work[i, 1]
        grad_out[i, 2] += w * work[i, 2]
    return 0.5 * k_volume * dv * dv / volume_target


@numba.njit(**_STRICT)
def total_energy_gradient(x, faces, edges, r0, area0, k1, k2, kappa, k_local,
                          area_target, k_area, volume_target, k_volume,
                          grad_out, terms_out, curv_work, area_work, adj_work, obtuse_band):
    """All five terms: overwrites grad_out (N,3) with the total gradient (pN), writes the
    term energies (pN·μm) into terms_out (5,) in the order of TERM_NAMES, returns the sum.
    A term with a zero modulus is skipped (its entry is 0). curv_work (N,3), area_work (N,)
    and adj_work (N,4) are scratch arrays (curv_work is reused by the global area and
    volume terms, so it does not hold the curvature vectors on return). Spec 2.2.

    Positional arguments: x (N,3) μm; faces (F,3); edges (E,2); r0 (E,) μm; area0 (F,) μm²;
    k1 pN/μm; k2; kappa pN·μm; k_local pN/μm; area_target μm²; k_area pN/μm;
    volume_target μm³; k_volume pN/μm²; then the outputs and scratch arrays, obtuse_band."""
    for i in range(x.shape[0]):
        grad_out[i, 0] = 0.0
        grad_out[i, 1] = 0.0
        grad_out[i, 2] = 0.0
    terms_out[0] = bond_energy_gradient(x, edges, r0, k1, k2, grad_out) if k1 != 0.0 else 0.0
    terms_out[1] = (bending_energy_gradient(x, faces, kappa, grad_out, curv_work, area_work, adj_work,
                                            obtuse_band)
                    if kappa != 0.0 else 0.0)
    terms_out[2] = (local_area_energy_gradient(x, faces, area0, k_local, grad_out)
                    if k_local != 0.0 else 0.0)
    terms_out[3] = (global_area_energy_gradient(x, faces, area_target, k_area, grad_out, curv_work)
                    if k_area != 0.0 else 0.0)
    terms_out[4] = (volume_energy_gradient(x, faces, volume_target, k_volume, grad_out, curv_work)
                    if k_volume != 0.0 else 0.0)
    return terms_out[0] + terms_out[1] + terms_out[2] + terms_out[3] + terms_out[4]


# ----------------------------------------------------------------------------------
# model
# ----------------------------------------------------------------------------------
def bond_stiffness_from_shear_modulus(mu):
    """k1 = 4μ/√3 (pN/μm) of a triangular network with 2D shear modulus μ (spec 2.2)."""
    return 4.0 * mu / math.sqrt(3.0)


def edges_of(faces):
    """Unique undirected edges (E,2), each sorted, of a triangulation (F,3)."""
    e = np.vstack([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    e.sort(axis=1)
    return np.unique(e, axis=0).astype(np.int64)


@dataclass
class EnergyModel:
    """Parameters and reference state of the membrane energy (spec 2.2).

    faces (F,3) outward oriented; edges (E,2); r0 (E,) μm rest bond lengths; area0 (F,) μm²
    rest triangle areas; moduli in pN/μm (mu, k_local, k_area), pN·μm (kappa), pN/μm²
    (k_volume); targets area_target (μm²), volume_target (μm³).
    ``local_area=False`` switches the local-area term off (k_d is then not used).
    obtuse_band: width ε of the blended obtuse switch of the mixed areas (see
    :func:`bending_energy_gradient`; 0 = Meyer's rule exactly). Defaults: k_d = μ,
    k_A = 3e4 pN/μm, k_V = 3e4 pN/μm² (area and volume stay within 1e-4 at 200 pN and 5e-4 at 500 pN).
    """

    faces: np.ndarray
    edges: np.ndarray
    r0: np.ndarray
    area0: np.ndarray
    area_target: float
    volume_target: float
    mu: float = 6.0
    kappa: float = 0.2
    k2: float = 1.0
    k_local: float | None = None  # default: = mu
    local_area: bool = True
    k_area: float = 3.0e4
    k_volume: float = 3.0e4
    obtuse_band: float = 0.05
    _grad: np.ndarray = field(default=None, init=False, repr=False)
    _terms: np.ndarray = field(default=None, init=False, repr=False)
    _curv: np.ndarray = field(default=None, init=False, repr=False)
    _area: np.ndarray = field(default=None, init=False, repr=False)
    _adj: np.ndarray = field(default=None, init=False, repr=False)

    def __post_init__(self):
        for name in ("mu", "kappa", "k_area", "k_volume", "k2"):
            value = float(getattr(self, name))
            if not math.isfinite(value) or value < 0.0:
                raise ValueError(f"{name}={value}: a modulus must be a finite number >= 0")
        if not (0.0 <= float(self.obtuse_band) < 1.0):
            raise ValueError(f"obtuse_band={self.obtuse_band}: must be in [0, 1)")
        if self.k_local is None:
            self.k_local = float(self.mu)
        if not math.isfinite(self.k_local) or self.k_local < 0:
            raise ValueError(f"k_local={self.k_local}: a modulus must be a finite number >= 0")
        self.faces = np.ascontiguousarray(self.faces, dtype=np.int64)
        self.edges = np.ascontiguousarray(self.edges, dtype=np.int64)
        self.r0 = np.ascontiguousarray(self.r0, dtype=np.float64)
        self.area0 = np.ascontiguousarray(self.area0, dtype=np.float64)
        n = int(self.faces.max()) + 1
        self._grad = np.zeros((n, 3))
        self._terms = np.zeros(5)
        self._curv = np.zeros((n, 3))
        self._area = np.zeros(n)
        self._adj = np.zeros((n, 4))

    # ---------------------------------------------------------------- construction
    @classmethod
    def from_reference(cls, x_ref, faces, area_target=None, volume_target=None, **params):
        """Model whose stress-free reference (r0, A_t0) is the shape x_ref (N,3) μm.

        area_target/volume_target default to the area and volume of x_ref."""
        x_ref = np.ascontiguousarray(x_ref, dtype=np.float64)
        faces = np.ascontiguousarray(faces, dtype=np.int64)
        edges = edges_of(faces)
        r0 = np.linalg.norm(x_ref[edges[:, 1]] - x_ref[edges[:, 0]], axis=1)
        area0 = np.empty(len(faces))
        total_area = triangle_areas(x_ref, faces, area0)
        if area_target is None:
            area_target = total_area
        if volume_target is None:
            volume_target = enclosed_volume(x_ref, faces)
        return cls(faces=faces, edges=edges, r0=r0, area0=area0, area_target=float(area_target),
                   volume_target=float(volume_target), **params)

    def with_reference(self, x_ref):
        """A copy of this model with r0 and A_t0 taken from x_ref (same parameters/targets)."""
        return EnergyModel.from_reference(
            x_ref, self.faces, self.area_target, self.volume_target, **self.parameters())

    def parameters(self):
        """The scalar parameters (keyword arguments of the constructor)."""
        return dict(mu=self.mu, kappa=self.kappa, k2=self.k2, k_local=self.k_local,
                    local_area=self.local_area, k_area=self.k_area, k_volume=self.k_volume,
                    obtuse_band=self.obtuse_band)

    @property
    def k1(self):
        """Bond stiffness k1 = 4μ/√3 in pN/μm."""
        return bond_stiffness_from_shear_modulus(self.mu)

    @property
    def n_vertices(self):
        return self._grad.shape[0]

    # ---------------------------------------------------------------- evaluation
    def _kernel_args(self, moduli):
        k1, kappa, k_local, k_area, k_volume = moduli
        return (self.faces, self.edges, self.r0, self.area0, k1, self.k2, kappa, k_local,
                self.area_target, k_area, self.volume_target, k_volume)

    def _moduli(self):
        return (self.k1, self.kappa, self.k_local if self.local_area else 0.0,
                self.k_area, self.k_volume)

    def energy_gradient(self, x, grad_out=None):
        """Total energy (pN·μm) of the five terms; writes the gradient (pN) into grad_out
        (N,3) (a new array if None). Returns (energy, grad_out)."""
        x = np.ascontiguousarray(x, dtype=np.float64).reshape(-1, 3)
        if grad_out is None:
            grad_out = np.empty_like(x)
        e = total_energy_gradient(x, *self._kernel_args(self._moduli()), grad_out,
                                  self._terms, self._curv, self._area, self._adj, self.obtuse_band)
        return e, grad_out

    def terms(self, x):
        """Per-term energies (pN·μm) as a dict over TERM_NAMES, plus 'free_energy' (F =
        bond + bending + local area) and 'total'."""
        e, _ = self.energy_gradient(x, self._grad)
        out = {name: float(v) for name, v in zip(TERM_NAMES, self._terms)}
        out["free_energy"] = sum(out[k] for k in FREE_ENERGY_TERMS)
        out["total"] = float(e)
        return out

    def term_gradients(self, x):
        """dict term name → (N,3) gradient (pN) of that term alone."""
        x = np.ascontiguousarray(x, dtype=np.float64).reshape(-1, 3)
        full = self._moduli()
        out = {}
        for k, name in enumerate(TERM_NAMES):
            moduli = [0.0] * 5
            moduli[k] = full[k]
            g = np.empty_like(x)
            total_energy_gradient(x, *self._kernel_args(tuple(moduli)), g,
                                  np.zeros(5), self._curv, self._area, self._adj, self.obtuse_band)
            out[name] = g
        return out

    def vertex_energy_densities(self, x):
        """dict term name → (N,) energy per unit area (pN/μm) around each vertex, for output.

        Bond energy is shared half to each end, triangle terms a third to each corner,
        the bending term is the vertex's own; each is divided by the vertex's barycentric
        area (a third of its triangles' areas). The global penalties are spread in
        proportion to area."""
        x = np.ascontiguousarray(x, dtype=np.float64).reshape(-1, 3)
        n = x.shape[0]
        at = np.empty(len(self.faces))
        triangle_areas(x, self.faces, at)
        vertex_area = np.bincount(self.faces.ravel(), np.repeat(at / 3.0, 3), minlength=n)
        r = np.linalg.norm(x[self.edges[:, 1]] - x[self.edges[:, 0]], axis=1)
        s = r / self.r0 - 1.0
        eb = 0.5 * self.k1 * self.r0 ** 2 * (s ** 2 + 0.5 * self.k2 * s ** 4)
        bond = np.bincount(self.edges.ravel(), np.repeat(eb / 2.0, 2), minlength=n)
        g = np.zeros_like(x)
        bending_energy_gradient(x, self.faces, self.kappa, g, self._curv, self._area, self._adj, self.obtuse_band)
        bend = self.kappa * np.sum(self._curv ** 2, axis=1) / (8.0 * self._area)
        el = 0.5 * (self.k_local if self.local_area else 0.0) * (at - self.area0) ** 2 / self.area0
        local = np.bincount(self.faces.ravel(), np.repeat(el / 3.0, 3), minlength=n)
        terms = self.terms(x)
        out = {
            "bond": bond / vertex_area,
            "bending": bend / vertex_area,
            "local_area": local / vertex_area,
            "global_area": np.full(n, terms["global_area"] / at.sum()),
            "volume": np.full(n, terms["volume"] / at.sum()),
        }
        return out

    def mean_curvature(self, x):
        """|H_i| (1/μm) at each vertex from the cotangent formula, |c_i|/(4 A_i)."""
        x = np.ascontiguousarray(x, dtype=np.float64).reshape(-1, 3)
        g = np.zeros_like(x)
        bending_energy_gradient(x, self.faces, 1.0, g, self._curv, self._area, self._adj, self.obtuse_band)
        return np.linalg.norm(self._curv, axis=1) / (4.0 * self._area)


__all__ = ["TERM_NAMES", "bond_energy_gradient", "bending_energy_gradient", "triangle_areas",
           "enclosed_volume", "local_area_energy_gradient", "global_area_energy_gradient",
           "volume_energy_gradient", "total_energy_gradient",
           "bond_stiffness_from_shear_modulus", "edges_of", "EnergyModel"]
