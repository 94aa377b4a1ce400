"""Brent's root finder and Brent's bounded minimizer for the searches (spec 1.4), step for
step as SciPy computes them, without importing ``scipy.optimize``.

Why vendored: ``import scipy.optimize`` (linprog, linalg, sparse, fft behind it) takes
longer than the rest of a warm ``rbcshear lock-window`` together — 0.3–0.7 s against a
1 s budget (issue 14, docs/performance.md) — and the searches need only these two scalar
routines. They are transcriptions, operation for operation, so that every search gives
bit for bit the numbers it gave with SciPy (``tests/unit/test_scalar_solvers.py`` checks
iterate-by-iterate equality against SciPy where it is installed):

- :func:`brent_root`: ``scipy.optimize.brentq`` — the C routine
  ``scipy/optimize/Zeros/brentq.c`` (Charles Harris's implementation of R. P. Brent,
  *Algorithms for Minimization without Derivatives*, 1973, ch. 4) and its wrapper in
  ``scipy/optimize/_zeros_py.py``;
- :func:`bounded_minimum`: ``scipy.optimize.minimize_scalar(method="bounded")`` —
  ``_minimize_scalar_bounded`` in ``scipy/optimize/_optimize.py`` (Brent's ``fmin``, 1973,
  ch. 5: golden section with parabolic interpolation).

Copied from SciPy 1.17.1. SciPy is distributed under the BSD 3-Clause licence:
Copyright (c) 2001-2002 Enthought, Inc. 2003, SciPy Developers. All rights reserved.
Redistribution and use in source and binary forms, with or without modification, are
permitted provided that the conditions of that licence are met (the notice above, the
conditions and the disclaimer retained; see SciPy's LICENSE.txt).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

#: SciPy's default relative tolerance of brentq, 4 ε
DEFAULT_RTOL = 4.0 * 2.220446049250313e-16


def brent_root(f, a: float, b: float, xtol: float = 2e-12, rtol: float = DEFAULT_RTOL,
               maxiter: int = 100) -> float:
    """A zero of ``f`` in [a, b] (f(a), f(b) of opposite signs) to |x − x*| ≤ xtol +
    rtol·|x*|, as ``scipy.optimize.brentq``. Raises ValueError when the signs agree or a
    tolerance is out of range, RuntimeError when ``maxiter`` iterations do not converge."""
    if xtol <= 0:
        raise ValueError(f"xtol too small ({xtol:g} <= 0)")
    if rtol < DEFAULT_RTOL:
        raise ValueError(f"rtol too small ({rtol:g} < {DEFAULT_RTOL:g})")
    if maxiter < 0:
        raise ValueError("maxiter must be >= 0")
    xpre, xcur = float(a), float(b)
    xblk = fblk = spre = scur = 0.0
    fpre, fcur = float(f(xpre)), float(f(xcur))
    if fpre == 0:
        return xpre
    if fcur == 0:
        return xcur
    if _signbit(fpre) == _signbit(fcur):
        raise ValueError("f(a) and f(b) must have different signs")
    for _ in range(int(maxiter)):
        if fpre != 0 and fcur != 0 and _signbit(fpre) != _signbit(fcur):
            xblk, fblk = xpre, fpre
            spre = scur = xcur - xpre
        if abs(fblk) < abs(fcur):
            xpre, xcur, xblk = xcur, xblk, xcur
            fpre, fcur, fblk = fcur, fblk, fcur
        delta = (xtol + rtol * abs(xcur)) / 2
        sbis = (xblk - xcur) / 2
        if fcur == 0 or abs(sbis) < delta:
            return xcur
        if abs(spre) > delta and abs(fcur) < abs(fpre):
            if xpre == xblk:                                    # interpolate
                stry = -fcur * (xcur - xpre) / (fcur - fpre)
            else:                                               # extrapolate
                dpre = (fpre - fcur) / (xpre - xcur)
                dblk = (fblk - fcur) / (xblk - xcur)
                stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre))
            if 2 * abs(stry) < min(abs(spre), 3 * abs(sbis) - delta):
                spre, scur = scur, stry                         # good short step
            else:
                spre = scur = sbis                              # bisect
        else:
            spre = scur = sbis                                  # bisect
        xpre, fpre = xcur, fcur
        if abs(scur) > delta:
            xcur += scur
        else:
            xcur += delta if sbis > 0 else -delta
        fcur = float(f(xcur))
    raise RuntimeError(f"Failed to converge after {int(maxiter)} iterations, value is {xcur!r}.")


def _signbit(x: float) -> bool:
    return math.copysign(1.0, x) < 0


@dataclass(frozen=True)
class BoundedMinimum:
    """Result of :func:`bounded_minimum`: the minimizer ``x``, ``fun`` = f(x), the number of
    evaluations, and ``success`` (False: ``maxiter`` evaluations reached or a NaN met)."""
    x: float
    fun: float
    nfev: int
    success: bool


def bounded_minimum(f, lo: float, hi: float, xatol: float = 1e-5, maxiter: int = 500) -> BoundedMinimum:
    """The minimum of ``f`` on [lo, hi] to ``xatol``, as
    ``scipy.optimize.minimize_scalar(f, bounds=(lo, hi), method="bounded")``."""
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ValueError("Optimization bounds must be finite scalars.")
    if lo > hi:
        raise ValueError("The lower bound exceeds the upper bound.")
    flag = 0
    sqrt_eps = math.sqrt(2.2e-16)
    golden_mean = 0.5 * (3.0 - math.sqrt(5.0))
    a, b = float(lo), float(hi)
    fulc = a + golden_mean * (b - a)
    nfc, xf = fulc, fulc
    rat = e = 0.0
    x = xf
    fx = f(x)
    num = 1
    fu = math.inf
    ffulc = fnfc = fx
    xm = 0.5 * (a + b)
    tol1 = sqrt_eps * abs(xf) + xatol / 3.0
    tol2 = 2.0 * tol1
    while abs(xf - xm) > (tol2 - 0.5 * (b - a)):
        golden = 1
        if abs(e) > tol1:                                       # try a parabolic fit
            golden = 0
            r = (xf - nfc) * (fx - ffulc)
            q = (xf - fulc) * (fx - fnfc)
            p = (xf - fulc) * q - (xf - nfc) * r
            q = 2.0 * (q - r)
            if q > 0.0:
                p = -p
            q = abs(q)
            r = e
            e = rat
            if abs(p) < abs(0.5 * q * r) and p > q * (a - xf) and p < q * (b - xf):
                rat = (p + 0.0) / q
                x = xf + rat
                if (x - a) < tol2 or (b - x) < tol2:
                    rat = tol1 * (_sign(xm - xf) + ((xm - xf) == 0))
            else:
                golden = 1
        if golden:                                              # a golden-section step
            e = (a - xf) if xf >= xm else (b - xf)
            rat = golden_mean * e
        si = _sign(rat) + (rat == 0)
        x = xf + si * max(abs(rat), tol1)
        fu = f(x)
        num += 1
        if fu <= fx:
            if x >= xf:
                a = xf
            else:
                b = xf
            fulc, ffulc = nfc, fnfc
            nfc, fnfc = xf, fx
            xf, fx = x, fu
        else:
            if x < xf:
                a = x
            else:
                b = x
            if fu <= fnfc or nfc == xf:
                fulc, ffulc = nfc, fnfc
                nfc, fnfc = x, fu
            elif fu <= ffulc or fulc == xf or fulc == nfc:
                fulc, ffulc = x, fu
        xm = 0.5 * (a + b)
        tol1 = sqrt_eps * abs(xf) + xatol / 3.0
        tol2 = 2.0 * tol1
        if num >= maxiter:
            flag = 1
            break
    if math.isnan(xf) or math.isnan(fx) or math.isnan(fu):
        flag = 2
    return BoundedMinimum(float(xf), float(fx), num, flag == 0)


def _sign(x: float) -> float:
    """numpy's sign: −1, 0 or +1 (NaN stays NaN)."""
    return (x > 0) - (x < 0) if x == x else x


__all__ = ["DEFAULT_RTOL", "brent_root", "BoundedMinimum", "bounded_minimum"]
