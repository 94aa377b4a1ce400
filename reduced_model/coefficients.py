"""Coefficient sets of the deformable-cell model (spec 1.3).

The deformable model needs five functions of the elongation a = α13:

    F1*(a), F2*(a)   free energy F*(a, φ) = F1*(a) + F2*(a) sin²φ, in units μR0²
    α12(a)           in-plane deformation, a1/a2 = (1 + α12)/(1 − α12)
    f2(a), f3(a)     Keller–Skalak shape factors of the deformed cell

each a polynomial given as (powers, values), plus the elongation limit α13_max.
The fixed-fit set of spec 1.3 is built in (:data:`FIXED_FITS`); a calibration
file supplies another set of the same form. Compiled kernels take the set as one
dense array (:meth:`CoefficientSet.dense`), so any set plugs in the same way.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numba
import numpy as np

#: Order of the five functions in the dense coefficient matrix.
FUNCTION_NAMES = ("F1", "F2", "alpha12", "f2", "f3")
#: Largest polynomial degree a compiled kernel accepts (dense rows of length MAX_DEGREE+1).
MAX_DEGREE = 8


@dataclass(frozen=True)
class Polynomial:
    """p(a) = Σ values[k] a**powers[k]; powers are non-negative integers ≤ MAX_DEGREE."""

    powers: tuple[int, ...]
    values: tuple[float, ...]
    #: per-coefficient standard uncertainties (same order), or None when not known
    uncertainties: tuple[float, ...] | None = None

    def __post_init__(self):
        if len(self.powers) != len(self.values):
            raise ValueError(f"polynomial: {len(self.powers)} powers but {len(self.values)} values")
        for k in self.powers:
            if int(k) != k or not 0 <= k <= MAX_DEGREE:
                raise ValueError(f"polynomial power must be an integer in 0..{MAX_DEGREE}; got {k}")
        if not all(np.isfinite(self.values)):
            raise ValueError(f"polynomial values must be finite; got {self.values}")

    def dense(self) -> np.ndarray:
        """Coefficients by power 0..MAX_DEGREE, shape (MAX_DEGREE+1,)."""
        out = np.zeros(MAX_DEGREE + 1)
        for k, v in zip(self.powers, self.values):
            out[int(k)] += v
        return out

    def __call__(self, a):
        a = np.asarray(a, dtype=float)
        return sum(v * a ** k for k, v in zip(self.powers, self.values))

    def derivative(self, a):
        a = np.asarray(a, dtype=float)
        return sum(k * v * a ** (k - 1) for k, v in zip(self.powers, self.values) if k > 0)


@dataclass(frozen=True)
class CoefficientSet:
    """The five functions of α13 and α13_max that define a deformable cell (spec 1.3).

    F1, F2 are in units μR0² (F* = F/μR0²); α12, f2, f3 are dimensionless.
    ``alpha13_range`` is the range of α13 the set was fitted on (informational).
    """

    name: str
    F1: Polynomial
    F2: Polynomial
    alpha12: Polynomial
    f2: Polynomial
    f3: Polynomial
    alpha13_max: float = 0.7
    alpha13_range: tuple[float, float] | None = None
    meta: dict = field(default_factory=dict, compare=False)

    def __post_init__(self):
        if not (0.0 < self.alpha13_max < 1.0):
            raise ValueError(f"alpha13_max must lie in (0, 1); got {self.alpha13_max}")

    def dense(self) -> np.ndarray:
        """Dense coefficient matrix, shape (5, MAX_DEGREE+1), rows in FUNCTION_NAMES order."""
        return np.stack([getattr(self, n).dense() for n in FUNCTION_NAMES])

    def functions(self) -> dict[str, Polynomial]:
        return {n: getattr(self, n) for n in FUNCTION_NAMES}


#: The reference fixed-fit set of spec 1.3 (the published coefficients).
FIXED_FITS = CoefficientSet(
    name="fixed_fits",
    F1=Polynomial((2, 3, 4), (5.0, 40.0 / 3.0, 230.0 / 4.0)),
    F2=Polynomial((0, 1), (0.2, 0.8)),
    alpha12=Polynomial((0, 1, 2, 3), (0.56, 0.35, -0.23, 0.034)),
    f2=Polynomial((0, 1, 2, 4), (0.6018, 0.064, -0.19, -0.42)),
    f3=Polynomial((0, 1, 2, 4), (0.734, 0.54, 0.91, 3.2)),
    alpha13_max=0.7,
    alpha13_range=None,
    meta={"source": "spec 1.3 fixed-fit table"},
)


@numba.njit(cache=True, inline="always", error_model="numpy")
def poly_value_and_slope(dense_row, a):
    """Horner evaluation of p(a) and p'(a) from a dense row (coefficients by power)."""
    n = dense_row.shape[0]
    value = dense_row[n - 1]
    slope = 0.0
    for k in range(n - 2, -1, -1):
        slope = slope * a + value
        value = value * a + dense_row[k]
    return value, slope


@numba.njit(cache=True, inline="always", error_model="numpy")
def poly_curvature(dense_row, a):
    """p''(a) from a dense row (used for the stiffness estimate of the α13 equation)."""
    n = dense_row.shape[0]
    out = 0.0
    for k in range(n - 1, 1, -1):
        out = out * a + k * (k - 1) * dense_row[k]
    return out


__all__ = ["FUNCTION_NAMES", "MAX_DEGREE", "Polynomial", "CoefficientSet", "FIXED_FITS",
           "poly_value_and_slope", "poly_curvature"]
