"""Carlson's symmetric elliptic integrals R_F, R_D and R_G for the ellipsoid's shape
factors (:mod:`reduced_model.shape_factors`), vectorised over numpy arrays.

Why not ``scipy.special.elliprd``: importing ``scipy.special`` costs about twice the whole
``import numpy`` (its array-API back ends), which alone put ``rbcshear factors`` over its
start-up budget (issue 14, docs/performance.md); these three integrals are a few lines
each by Carlson's duplication theorem and agree with scipy's to a few ulp
(``tests/unit/test_elliptic.py``).

Algorithms: B. C. Carlson, "Numerical computation of real or complex elliptic integrals",
Numer. Algorithms 10 (1995) 13–26, §2 (R_F: eq. 2.2–2.4; R_D: §2, Algorithm 4), and
DLMF 19.21.10 for R_G. Each duplication step x ← (x + λ)/4 shrinks the spread of the
arguments fourfold; iteration stops when the truncated Taylor series (order 5, error
≲ r = 1e-16 relative) is exact to double precision.

Arguments are non-negative (R_F: at most one zero; R_D: x, y at most one zero, z > 0);
any shape broadcasts.
"""
from __future__ import annotations

import numpy as np

#: relative error target of the truncated series (Carlson 1995, eq. 2.3 with r)
_R = 1e-16
_MAX_STEPS = 60


def carlson_rf(x, y, z):
    """R_F(x, y, z) = ½ ∫₀^∞ dt / √((t+x)(t+y)(t+z)) (DLMF 19.16.1)."""
    x, y, z = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (x, y, z)))
    x, y, z = x.copy(), y.copy(), z.copy()
    a0 = (x + y + z) / 3.0
    q = (3.0 * _R) ** (-1.0 / 6.0) * np.maximum.reduce([np.abs(a0 - x), np.abs(a0 - y), np.abs(a0 - z)])
    a, x0, y0 = a0.copy(), x.copy(), y.copy()
    scale = np.ones_like(a)
    for _ in range(_MAX_STEPS):
        if np.all(q * scale < np.abs(a)):
            break
        sx, sy, sz = np.sqrt(x), np.sqrt(y), np.sqrt(z)
        lam = sx * sy + sy * sz + sz * sx
        a, x, y, z = (a + lam) / 4.0, (x + lam) / 4.0, (y + lam) / 4.0, (z + lam) / 4.0
        scale = scale / 4.0
    X = (a0 - x0) * scale / a
    Y = (a0 - y0) * scale / a
    Z = -(X + Y)
    e2 = X * Y - Z * Z
    e3 = X * Y * Z
    out = (1.0 - e2 / 10.0 + e3 / 14.0 + e2 * e2 / 24.0 - 3.0 * e2 * e3 / 44.0) / np.sqrt(a)
    return out if out.ndim else float(out)


def carlson_rd(x, y, z):
    """R_D(x, y, z) = (3/2) ∫₀^∞ dt / (√((t+x)(t+y)) (t+z)^{3/2}) (DLMF 19.16.5)."""
    x, y, z = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (x, y, z)))
    x, y, z = x.copy(), y.copy(), z.copy()
    a0 = (x + y + 3.0 * z) / 5.0
    q = (_R / 4.0) ** (-1.0 / 6.0) * np.maximum.reduce([np.abs(a0 - x), np.abs(a0 - y), np.abs(a0 - z)])
    a, x0, y0 = a0.copy(), x.copy(), y.copy()
    scale = np.ones_like(a)
    total = np.zeros_like(a)
    for _ in range(_MAX_STEPS):
        if np.all(q * scale < np.abs(a)):
            break
        sx, sy, sz = np.sqrt(x), np.sqrt(y), np.sqrt(z)
        lam = sx * sy + sy * sz + sz * sx
        total = total + scale / (sz * (z + lam))
        a, x, y, z = (a + lam) / 4.0, (x + lam) / 4.0, (y + lam) / 4.0, (z + lam) / 4.0
        scale = scale / 4.0
    X = (a0 - x0) * scale / a
    Y = (a0 - y0) * scale / a
    Z = -(X + Y) / 3.0
    xy, zz = X * Y, Z * Z
    e2 = xy - 6.0 * zz
    e3 = (3.0 * xy - 8.0 * zz) * Z
    e4 = 3.0 * (xy - zz) * zz
    e5 = xy * zz * Z
    series = (1.0 - 3.0 * e2 / 14.0 + e3 / 6.0 + 9.0 * e2 * e2 / 88.0 - 3.0 * e4 / 22.0
              - 9.0 * e2 * e3 / 52.0 + 3.0 * e5 / 26.0)
    out = scale * a ** -1.5 * series + 3.0 * total
    return out if out.ndim else float(out)


def carlson_rg(x, y, z):
    """R_G(x, y, z) = (1/4π) ∫∫ √(x sin²θcos²φ + y sin²θ sin²φ + z cos²θ) sinθ dθ dφ:
    the surface area of an ellipsoid is 4π a1 a2 a3 R_G(a1⁻², a2⁻², a3⁻²). By DLMF
    19.21.10 with the middle argument as z, so that (x − z)(y − z) ≤ 0 (no cancellation)."""
    s = np.sort(np.stack(np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (x, y, z)))), axis=0)
    lo, mid, hi = s[0], s[1], s[2]
    with np.errstate(divide="ignore", invalid="ignore"):
        tail = np.where(mid > 0, np.sqrt(lo * hi / np.where(mid > 0, mid, 1.0)), 0.0)
    out = 0.5 * (mid * carlson_rf(lo, hi, mid) - (lo - mid) * (hi - mid) * carlson_rd(lo, hi, mid) / 3.0 + tail)
    out = np.asarray(out)
    return out if out.ndim else float(out)


__all__ = ["carlson_rf", "carlson_rd", "carlson_rg"]
