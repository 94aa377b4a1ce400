"""Least-squares polynomial fits and their record (:class:`PolynomialFit`, spec 2.5).

The fit record is what a potentials file stores (:mod:`pipeline.calibration.potentials_file`);
which data the calibration fits, and how, is :mod:`pipeline.calibration.fits`. Kept apart
from it so that reading a potentials file imports neither scipy.optimize nor
scipy.interpolate (with them, importing the reader took 0.98 s instead of 0.46 s, measured).

Each fit uses a fixed set of powers (the fixed fits' powers by default: F1 2, 3, 4 — no
constant or linear term —; F2 0, 1; α12 0..3; f2 and f3 0, 1, 2, 4) and reports its
coefficients, covariance, RMS residual and the α13 range it holds on. The quartic basis of
F1 is ill-conditioned over a short α13 range, so fitted *curves* are what should be compared
(:func:`max_curve_difference`), not coefficients.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from reduced_model.coefficients import Polynomial

__all__ = ["DEFAULT_POWERS", "UNITS", "PolynomialFit", "fit_polynomial", "max_curve_difference"]

#: default powers of each calibrated function (spec 1.3's fixed fits)
DEFAULT_POWERS = {
    "F1": (2, 3, 4),
    "F2": (0, 1),
    "alpha12": (0, 1, 2, 3),
    "f2": (0, 1, 2, 4),
    "f3": (0, 1, 2, 4),
}
UNITS = {"F1": "mu*R0^2", "F2": "mu*R0^2", "alpha12": "1", "f2": "1", "f3": "1"}


@dataclass(frozen=True)
class PolynomialFit:
    """y ≈ Σ c_k x^{p_k}: coefficients (lowest power first), covariance, residuals."""

    name: str
    powers: tuple[int, ...]
    coefficients: np.ndarray       # (m,)
    covariance: np.ndarray         # (m, m)
    rms_residual: float
    x_range: tuple[float, float]
    n_points: int
    units: str = "1"

    def __call__(self, x):
        x = np.asarray(x, dtype=float)
        return sum(c * x ** k for k, c in zip(self.powers, self.coefficients))

    def derivative(self, x):
        x = np.asarray(x, dtype=float)
        return sum(k * c * x ** (k - 1) for k, c in zip(self.powers, self.coefficients) if k > 0)

    @property
    def stderr(self) -> np.ndarray:
        return np.sqrt(np.clip(np.diag(self.covariance), 0.0, None))

    def curve_stderr(self, x) -> np.ndarray:
        """Standard error of the fitted curve at x (from the coefficient covariance)."""
        x = np.atleast_1d(np.asarray(x, dtype=float))
        basis = np.stack([x ** k for k in self.powers], axis=1)
        return np.sqrt(np.einsum("ij,jk,ik->i", basis, self.covariance, basis))

    def polynomial(self) -> Polynomial:
        return Polynomial(tuple(int(k) for k in self.powers),
                          tuple(float(c) for c in self.coefficients),
                          tuple(float(s) for s in self.stderr))

    def as_dict(self) -> dict:
        return {
            "powers": list(self.powers),
            "coefficients": {f"a^{k}": float(c) for k, c in zip(self.powers, self.coefficients)},
            "coefficients_lowest_power_first": [float(c) for c in self.coefficients],
            "stderr": [float(s) for s in self.stderr],
            "alpha13_range": [float(self.x_range[0]), float(self.x_range[1])],
            "rms_residual": float(self.rms_residual),
            "n_points": int(self.n_points),
            "units": self.units,
        }


def fit_polynomial(name: str, x, y, powers, weights=None, units: str = "1") -> PolynomialFit:
    """Weighted least squares of y on the monomials x**powers.

    Covariance: s² (AᵀWA)⁻¹ with s² = Σw r²/(n − m) (the residual variance), so the
    uncertainties reflect the scatter of the data about the fit. Raises ValueError when
    there are fewer points than coefficients or the data are not finite.
    """
    x = np.asarray(x, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    powers = tuple(int(k) for k in powers)
    if x.shape != y.shape:
        raise ValueError(f"fit {name}: x and y differ in length ({x.size} vs {y.size})")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise ValueError(f"fit {name}: data must be finite")
    m = len(powers)
    if x.size < m:
        raise ValueError(f"fit {name}: {x.size} points cannot fix {m} coefficients (powers {powers})")
    w = np.ones_like(x) if weights is None else np.asarray(weights, dtype=float).ravel()
    A = np.stack([x ** k for k in powers], axis=1)
    sw = np.sqrt(w)
    coef, *_ = np.linalg.lstsq(A * sw[:, None], y * sw, rcond=None)
    resid = y - A @ coef
    dof = x.size - m
    s2 = float(np.sum(w * resid ** 2) / dof) if dof > 0 else 0.0
    normal = (A * w[:, None]).T @ A
    cov = s2 * np.linalg.pinv(normal)
    rms = float(np.sqrt(np.mean(resid ** 2)))
    return PolynomialFit(name, powers, coef, cov, rms, (float(x.min()), float(x.max())), int(x.size), units)


def max_curve_difference(f, g, lo: float, hi: float, n: int = 401) -> float:
    """Largest |f(x) − g(x)| over [lo, hi] (curves, not coefficients, are compared)."""
    x = np.linspace(lo, hi, n)
    return float(np.max(np.abs(np.asarray(f(x)) - np.asarray(g(x)))))
