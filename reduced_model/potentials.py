"""Elastic energy barriers of the membrane phase φ (spec 1.2, 1.3).

All barrier profiles are normalised to height 1 (they are multiplied by E0, or
by F2*(α13) for the deformable cell), periodic with period π, minimum 0 at φ = 0
and maximum 1 at φ = ±π/2:

    F0:  s(φ) = sin²φ
    F4:  s(φ) = sin⁴φ
    Fa:  s(φ, r) = sin²ϑ = sin²φ / (sin²φ + r² cos²φ),  r = a1/a2,
         ϑ the true tracer angle, tan ϑ = (a2/a1) tan φ.

Each comes with its derivatives ds/dφ and ds/dr (zero for F0 and F4). The
kernels are compiled; :func:`barrier` is the vectorised NumPy-facing wrapper.
"""
from __future__ import annotations

import numba
import numpy as np

POTENTIAL_F0 = 0
POTENTIAL_F4 = 1
POTENTIAL_FA = 2
#: barrier names (spec 1.2) and the integer codes the compiled kernels take
POTENTIAL_CODES = {"F0": POTENTIAL_F0, "F4": POTENTIAL_F4, "Fa": POTENTIAL_FA}


def potential_code(name: str) -> int:
    """Integer code of a potential name; ValueError naming the accepted ones."""
    try:
        return POTENTIAL_CODES[name]
    except KeyError:
        raise ValueError(f"potential must be one of F0, F4, Fa; got {name!r}") from None


@numba.njit(cache=True, inline="always", error_model="numpy")
def barrier_profile(kind, phi, r):
    """(s, ds/dφ, ds/dr) of the unit-height barrier ``kind`` at phase φ (rad), r = a1/a2."""
    sp = np.sin(phi)
    cp = np.cos(phi)
    s2 = sp * sp
    sin2phi = 2.0 * sp * cp
    if kind == POTENTIAL_F0:
        return s2, sin2phi, 0.0
    if kind == POTENTIAL_F4:
        return s2 * s2, 2.0 * s2 * sin2phi, 0.0
    # Fa: s = u / (u + r² w), u = sin²φ, w = cos²φ;
    # ds/dφ = r² sin2φ / den², ds/dr = −2 r u w / den² (derived by the quotient rule).
    c2 = cp * cp
    den = s2 + r * r * c2
    inv_den2 = 1.0 / (den * den)
    return s2 / den, r * r * sin2phi * inv_den2, -2.0 * r * s2 * c2 * inv_den2


@numba.njit(cache=True, inline="always", error_model="numpy")
def barrier_slope(kind, phi, r):
    """ds/dφ alone, with the fewest transcendental calls (the fixed-shape hot path):
    F0: sin 2φ; F4: (1 − cos 2φ) sin 2φ; Fa: r² sin 2φ / den², den = ½(1−c) + ½r²(1+c)."""
    s2p = np.sin(2.0 * phi)
    if kind == POTENTIAL_F0:
        return s2p
    c2p = np.cos(2.0 * phi)
    if kind == POTENTIAL_F4:
        return (1.0 - c2p) * s2p
    den = 0.5 * (1.0 - c2p) + 0.5 * r * r * (1.0 + c2p)
    return r * r * s2p / (den * den)


@numba.njit(cache=True, error_model="numpy")
def _barrier_array(kind, phi, r, s, ds_dphi, ds_dr):
    for i in range(phi.shape[0]):
        s[i], ds_dphi[i], ds_dr[i] = barrier_profile(kind, phi[i], r[i])


def barrier(name: str, phi, r=1.0):
    """Vectorised unit-height barrier: returns (s, ds/dφ, ds/dr) as arrays shaped like φ.

    ``r`` = a1/a2 (only Fa depends on it); φ in radians.
    """
    kind = potential_code(name)
    phi_b, r_b = np.broadcast_arrays(np.asarray(phi, float), np.asarray(r, float))
    flat_phi = np.ascontiguousarray(phi_b, dtype=float).ravel()
    flat_r = np.ascontiguousarray(r_b, dtype=float).ravel()
    s, d_phi, d_r = (np.empty_like(flat_phi) for _ in range(3))
    _barrier_array(kind, flat_phi, flat_r, s, d_phi, d_r)
    shape = phi_b.shape
    return s.reshape(shape), d_phi.reshape(shape), d_r.reshape(shape)


__all__ = ["POTENTIAL_CODES", "potential_code", "barrier_profile", "barrier_slope", "barrier"]
