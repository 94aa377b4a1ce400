"""The fits of a calibration: which states are fitted, with which weights, and the F2 lines.

:func:`calibration_fits` fits F1, α12, f2, f3 to the φ = 0 states and F2 to the π/2 states
that the analysis (:mod:`pipeline.calibration.analysis`) kept (:func:`fit_rows`), with the
least squares of :mod:`pipeline.calibration.polynomial`; :func:`fit_summary` compares them
with the fixed fits (spec 1.3).

- F1 (powers 2, 3, 4) to F(α13, 0), with relative residuals (weights 1/(F + 0.05)²,
  ``F1_relative_floor``): F spans 10⁻³ … 7 μR0² and an absolute fit is set by the largest
  energies alone;
- F2: the F2 data are F(α13, π/2) − F(α13, 0), F(α13, 0) a monotone cubic through the
  φ = 0 *data* (:func:`phi0_energy_interpolant`; beyond them the fitted F1, joined
  continuously, at most ``f1_extrapolation`` outside). They are not straight (they rise to
  a peak near α13 ≈ 0.04 and fall beyond), so *which* line is F2 is a choice
  (``F2_construction``, spec 2.5, :func:`F2_lines`): ``tangent`` (default,
  :func:`tangent_F2`) — the line that makes F1 + F2 stationary at the zero-force
  quarter-turn state with its own energy; ``window`` — least squares over ``F2_window``
  (default −0.11 … 0.05, near zero force); ``full`` — least squares over every state. All
  three are stored in the summary (``F2_constructions``);
- α12 (0..3) to the φ = 0 shapes;
- f2, f3 (0, 1, 2, 4) to the ellipsoid factors of the ellipsoid with a2/a1 from the
  fitted α12(α13) and a3/a1 = (1 − α13)/(1 + α13), on a uniform grid over the φ = 0 range
  (spec 2.5); the direct factors of the mesh's L1, L2, L3 are stored and compared.

Every data fit weighs each state by the α13 interval it stands for
(:func:`spacing_weights`), so the protocols' sampling density does not steer it. Degrees
(powers) are options; :func:`~pipeline.calibration.protocol.refit` redoes the fits from
stored equilibria without mesh work. Every fit is compared with the fixed fits (spec 1.3)
as curves over its own α13 range (F1 also over 0.05–0.3).
"""
from __future__ import annotations

import math

import numpy as np
from scipy.interpolate import PchipInterpolator
from scipy.optimize import minimize_scalar

from pipeline.calibration.analysis import direct_factor_comparison, effective_force_comparison
from pipeline.calibration.polynomial import UNITS, PolynomialFit, fit_polynomial, max_curve_difference
from reduced_model.coefficients import FIXED_FITS, CoefficientSet
from reduced_model.shape_factors import ellipsoid_factors, ellipsoid_factors_from_alphas

__all__ = ["fit_rows", "fixed_fit_barrier", "spacing_weights", "phi0_energy_interpolant",
           "tangent_F2", "F2_lines", "calibration_fits", "fit_summary"]


def fit_rows(fam):
    """The rows of a :class:`~pipeline.calibration.analysis.Family` that are fitted: valid,
    not metastable, sorted by α13."""
    rows = []
    seen = set()
    for i, r in enumerate(fam.rows):
        if r["valid"] and not r["metastable"] and i not in seen:
            seen.add(i)
            rows.append(r)
    rows.sort(key=lambda r: r["alpha13"])
    return rows


def _fixed_comparison(fit, fixed, lo, hi, n=401):
    """Curves of a fit and the fixed fit over [lo, hi]: largest absolute difference, where,
    and the largest difference relative to |fixed| where |fixed| is not small."""
    a = np.linspace(lo, hi, n)
    y, z = np.asarray(fit(a), dtype=float), np.asarray(fixed(a), dtype=float)
    diff = y - z
    k = int(np.argmax(np.abs(diff)))
    big = np.abs(z) > 0.05 * np.max(np.abs(z)) if np.any(z != 0) else np.zeros_like(z, bool)
    rel = float(np.max(np.abs(diff[big] / z[big]))) if np.any(big) else math.nan
    return dict(range=[float(lo), float(hi)], max_abs_difference=float(abs(diff[k])),
                at_alpha13=float(a[k]), calibrated_there=float(y[k]), fixed_there=float(z[k]),
                max_rel_difference=rel,
                check=float(max_curve_difference(fit, fixed, lo, hi, n)))


def fixed_fit_barrier(coefficients=FIXED_FITS, lo=-0.3, hi=0.3):
    """(α13, F*) of the minimum of F1 + F2 (the zero-force quarter-turn state a coefficient
    set implies), on [lo, hi] by a fine grid refined with Brent's method."""
    g = lambda a: float(coefficients.F1(a) + coefficients.F2(a))  # noqa: E731
    a = np.linspace(lo, hi, 601)
    k = int(np.argmin([g(v) for v in a]))
    b = (a[max(k - 1, 0)], a[min(k + 1, len(a) - 1)])
    if b[0] == b[1]:
        return float(a[k]), g(a[k])
    res = minimize_scalar(g, bounds=b, method="bounded", options=dict(xatol=1e-10))
    return float(res.x), float(res.fun)


def spacing_weights(x):
    """Least-squares weights that make a fit approximate the continuous L2 fit over the
    α13 range whatever the protocols' sampling density: each point weighs the α13 interval
    it stands for (half the distance to each neighbour in sorted order; the ends their
    half-interval), normalised to mean 1. Points at the same α13 share one interval."""
    x = np.asarray(x, dtype=float)
    order = np.argsort(x, kind="stable")
    xs = x[order]
    if len(xs) < 2 or xs[-1] == xs[0]:
        return np.ones_like(x)
    edges = np.concatenate([[xs[0]], 0.5 * (xs[1:] + xs[:-1]), [xs[-1]]])
    w_sorted = np.diff(edges)
    w = np.empty_like(x)
    w[order] = w_sorted
    floor = 1e-3 * (xs[-1] - xs[0]) / len(xs)
    w = np.maximum(w, floor)
    return w / w.mean()


def phi0_energy_interpolant(a0, F0, F1_fit):
    """F(α13, 0) (μR0²) at any α13 from the φ = 0 equilibria (a0, F0): a monotone cubic
    (PCHIP) through the data inside their α13 range; outside it the fitted F1, shifted to
    join the interpolant continuously. F2's data are F(α13, π/2) minus this, not minus the
    global quartic fit, whose residual (~0.01–0.05 μR0² near α13 = 0) is comparable to F2."""
    a0 = np.asarray(a0, dtype=float)
    F0 = np.asarray(F0, dtype=float)
    order = np.argsort(a0, kind="stable")
    a_s, F_s = a0[order], F0[order]
    keep = np.concatenate([[True], np.diff(a_s) > 1e-9])
    a_s, F_s = a_s[keep], F_s[keep]
    if len(a_s) < 2:
        return lambda a: np.asarray(F1_fit(a), dtype=float)
    inner = PchipInterpolator(a_s, F_s, extrapolate=False)
    lo, hi = a_s[0], a_s[-1]
    shift_lo = float(F_s[0] - F1_fit(lo))
    shift_hi = float(F_s[-1] - F1_fit(hi))

    def F(a):
        a = np.asarray(a, dtype=float)
        out = np.asarray(inner(a), dtype=float)
        out = np.where(a < lo, F1_fit(a) + shift_lo, out)
        out = np.where(a > hi, F1_fit(a) + shift_hi, out)
        return out

    return F


def tangent_F2(F1, a_star, F_star, x_range=None, data=None):
    """The tangent construction of F2 (spec 2.5 (b)) as a fit record: the straight line
    c0 + c1 α13 for which F1 + F2 is stationary at the zero-force quarter-turn state a*
    with the state's own energy, c1 = −F1′(a*), c0 = F(a*, π/2) − F1(a*) − c1 a*.

    F1: the fitted F1 (a PolynomialFit; its covariance is propagated to c0, c1); a_star
    (α13) and F_star (μR0²): the zero-force state; x_range: the α13 range to state (default
    a* alone); data: optional (α13, F2 data) arrays for the RMS residual of the line.
    With the paper's a* = −0.1, F* = 0.138 it gives ≈ 0.17 + 0.76 α13 (its 0.2 + 0.8 α13)."""
    a = float(a_star)
    pw = np.array(F1.powers, dtype=float)
    c1 = -float(F1.derivative(a))
    c0 = float(F_star) - float(F1(a)) - c1 * a
    # dc1/dc_k = −k a^(k−1), dc0/dc_k = (k − 1) a^k
    J = np.stack([(pw - 1.0) * a ** pw, -pw * a ** np.maximum(pw - 1.0, 0.0)])
    cov = J @ np.asarray(F1.covariance) @ J.T
    rms, n = 0.0, 1
    if data is not None and len(data[0]):
        x, y = (np.asarray(v, dtype=float) for v in data)
        rms, n = float(np.sqrt(np.mean((c0 + c1 * x - y) ** 2))), int(len(x))
    rng = (a, a) if x_range is None else (float(x_range[0]), float(x_range[1]))
    return PolynomialFit("F2", (0, 1), np.array([c0, c1]), cov, rms, rng, n, UNITS["F2"])


def F2_lines(rows, F1, zero, opts):
    """All three constructions of F2 (spec 2.5, :data:`~pipeline.calibration.options.F2_CONSTRUCTIONS`) from the π/2 rows
    that carry F2 data (``F2_data_muR0sq``): ``full``, least squares over every row;
    ``window``, over the rows inside ``opts['F2_window']``; ``tangent``
    (:func:`tangent_F2`) at the zero-force state ``zero`` = (α13, F μR0²), its residual
    taken over the window rows. Least squares use ``opts['powers']['F2']``; the tangent is a
    line and refuses other powers. Returns ({name: PolynomialFit}, {name: rows used})."""
    powers = opts["powers"]["F2"]
    if not rows:
        raise ValueError("no valid quarter-turn state lies inside the phi = 0 alpha13 range; F2 cannot be fitted")
    w_lo, w_hi = opts["F2_window"]
    window = [r for r in rows if w_lo <= r["alpha13"] <= w_hi]
    lines, used = {}, {"full": list(rows), "window": window}
    for name, sel in (("full", rows), ("window", window)):
        if len(sel) < len(powers) + 1:
            if name == opts["F2_construction"]:
                raise ValueError(f"only {len(sel)} valid quarter-turn states lie inside the {name} range "
                                 f"(F2 window [{w_lo:g}, {w_hi:g}]); F2 cannot be fitted")
            continue
        a = np.array([r["alpha13"] for r in sel])
        y = np.array([r["F2_data_muR0sq"] for r in sel])
        w = spacing_weights(a) if opts["weighting"] == "spacing" else None
        lines[name] = fit_polynomial("F2", a, y, powers, weights=w, units=UNITS["F2"])
    if tuple(powers) == (0, 1):
        a_all = [r["alpha13"] for r in rows]
        lines["tangent"] = tangent_F2(F1, zero[0], zero[1], (min(a_all), max(a_all)),
                                      ([r["alpha13"] for r in window], [r["F2_data_muR0sq"] for r in window]))
        used["tangent"] = list(rows)
    elif opts["F2_construction"] == "tangent":
        raise ValueError(f"powers[F2]={tuple(powers)}: the tangent construction is a straight line (powers 0, 1); "
                         f"a higher degree needs F2_construction 'full' or 'window'")
    return lines, used


def calibration_fits(phi0_rows, phi90_rows, opts, zero):
    """F1, α12, f2, f3 from the φ = 0 rows; F2 from the π/2 rows by the construction
    ``opts['F2_construction']`` (see the module doc); zero = (α13, F μR0²) of the
    zero-force quarter-turn state (for the tangent construction). Marks the fitted rows
    (``fitted``) and sets their ``F2_data_muR0sq``, ``f2_direct``, ``f3_direct``.
    Returns ({name: PolynomialFit}, the derived-factor grid, {F2 construction: line})."""
    powers = opts["powers"]
    a0 = np.array([r["alpha13"] for r in phi0_rows])
    w0 = spacing_weights(a0) if opts["weighting"] == "spacing" else None
    fits = {}
    F0 = np.array([r["energy_muR0sq"] for r in phi0_rows])
    wF = np.ones_like(F0) if w0 is None else np.array(w0)
    if opts["F1_relative_floor"] is not None:
        # relative residuals (with a floor): F spans 1e-3 … 7 μR0², and an absolute fit is
        # set by the largest energies alone (at N = 1200 it missed the data near α13 = 0,
        # where the dynamics lives, by a factor of three)
        wF = wF / (np.abs(F0) + float(opts["F1_relative_floor"])) ** 2
        wF = wF / wF.mean()
    fits["F1"] = fit_polynomial("F1", a0, F0, powers["F1"], weights=wF, units=UNITS["F1"])
    fits["alpha12"] = fit_polynomial("alpha12", a0, [r["alpha12"] for r in phi0_rows], powers["alpha12"],
                                     weights=w0, units=UNITS["alpha12"])
    lo, hi = float(a0.min()), float(a0.max())
    grid = np.linspace(lo, hi, int(opts["f_grid_points"]))
    a12 = fits["alpha12"](grid)
    keep = (a12 > 1e-3) & (a12 < 1 - 1e-3)
    if keep.sum() < max(len(powers["f2"]), len(powers["f3"])) + 1:
        raise ValueError("the fitted alpha12(alpha13) leaves (0, 1) on most of the phi = 0 range; "
                         "f2, f3 cannot be derived")
    sf = ellipsoid_factors_from_alphas(a12[keep], grid[keep])
    fits["f2"] = fit_polynomial("f2", grid[keep], sf.f2, powers["f2"], units=UNITS["f2"])
    fits["f3"] = fit_polynomial("f3", grid[keep], sf.f3, powers["f3"], units=UNITS["f3"])
    derived = dict(alpha13=grid[keep], f2=np.asarray(sf.f2), f3=np.asarray(sf.f3))
    # direct ellipsoid factors of the mesh's L1, L2, L3 at the φ = 0 states
    for r in phi0_rows:
        if r["L1_um"] > r["L2_um"]:
            d = ellipsoid_factors(0.5 * r["L1_um"], 0.5 * r["L2_um"], 0.5 * r["L3_um"])
            r["f2_direct"], r["f3_direct"] = float(d.f2), float(d.f3)
    # F2 data = F(α13, π/2) − F(α13, 0) on the π/2 states inside the φ = 0 range, extended by
    # f1_extrapolation on each side (F(α13, 0) there from the fitted F1, joined to the data:
    # it lets the zero-force quarter-turn state in when φ = 0 compression stops short of it)
    ext = float(opts["f1_extrapolation"])
    usable = [r for r in phi90_rows if lo - ext <= r["alpha13"] <= hi + ext]
    F_phi0 = phi0_energy_interpolant(a0, F0, fits["F1"])
    for r in usable:
        r["F2_data_muR0sq"] = float(r["energy_muR0sq"] - F_phi0(r["alpha13"]))
    lines, used = F2_lines(usable, fits["F1"], zero, opts)
    fits["F2"] = lines[opts["F2_construction"]]
    for r in phi0_rows:
        r["fitted"] = True
    for r in used[opts["F2_construction"]]:
        r["fitted"] = True
    return {n: fits[n] for n in ("F1", "F2", "alpha12", "f2", "f3")}, derived, lines


def fit_summary(fits, rows0, rows90, lines, construction):
    """Everything in the summary that depends on the fits: the comparison with the fixed
    fits (curves over each fit's range; F1 also over 0.05–0.3), the minimum of F1 + F2
    the calibrated set implies, the direct ellipsoid factors, the effective forces, and
    every F2 construction (``F2_constructions``: each line, and which one the set uses)."""
    vs_fixed = {name: _fixed_comparison(fits[name], FIXED_FITS.functions()[name], *fits[name].x_range)
                for name in fits}
    lo1 = max(0.05, fits["F1"].x_range[0])
    hi1 = min(0.3, fits["F1"].x_range[1])
    vs_fixed["F1_0.05_0.3"] = _fixed_comparison(fits["F1"], FIXED_FITS.F1, lo1, hi1)
    cal_set = CoefficientSet("calibrated", *(fits[k].polynomial() for k in ("F1", "F2", "alpha12", "f2", "f3")))
    cal_a, cal_F = fixed_fit_barrier(cal_set)
    lo, hi = fits["F1"].x_range
    return {
        "fits": {k: v.as_dict() for k, v in fits.items()},
        "vs_fixed_fits": vs_fixed,
        "calibrated_min_F1_plus_F2": dict(alpha13=cal_a, energy_muR0sq=cal_F),
        "direct_ellipsoid_factors": direct_factor_comparison(fits, rows0),
        "effective_forces": effective_force_comparison(fits, rows0, rows90),
        "F2_points_with_extrapolated_F1": int(sum(1 for r in rows90 if r["fitted"] and not lo <= r["alpha13"] <= hi)),
        "n_fitted": {"phi0": int(sum(r["fitted"] for r in rows0)), "phi90": int(sum(r["fitted"] for r in rows90))},
        "F2_construction": construction,
        "F2_constructions": {name: dict(fit.as_dict(), **_min_with_F2(fits, fit)) for name, fit in lines.items()},
    }


def _min_with_F2(fits, F2):
    """The minimum of F1 + F2 (α13, μR0²) for another F2 line with the set's other fits."""
    cs = CoefficientSet("calibrated", fits["F1"].polynomial(), F2.polynomial(),
                        *(fits[k].polynomial() for k in ("alpha12", "f2", "f3")))
    a, F = fixed_fit_barrier(cs)
    return dict(min_F1_plus_F2=dict(alpha13=a, energy_muR0sq=F))
