"""Right-hand sides of the reduced model (spec 1.1–1.3), one per model.

State vector y = (θ, φ, α13), always of length 3 so that one integrator serves all
models; time is t̃ = γ̇ t (derivatives are d/dt̃). Angles in radians, lifted (never
wrapped). Each model reads a flat float64 parameter vector whose layout is given
by the ``P_*`` index constants below; :mod:`reduced_model.models` builds them.

- KS (pure Keller–Skalak, spec 1.1):   dθ/dt̃ = ½(−1 + B cos 2θ),
  dφ/dt̃ = −cos 2θ / (2 f1 D), α13 fixed.
- fixed shape with barrier (spec 1.2): dφ/dt̃ = −[U_e s'(φ) + cos 2θ]/(2 f1 D),
  dθ/dt̃ = ½(−1 + f0 f1 cos 2θ) − f0 dφ/dt̃, α13 fixed; U_e = E0* c0/(γ̇* V*).
- deformable (spec 1.3): the same two equations with every coefficient taken at
  the current α13, plus
  dα13/dt̃ = [1 − (α13/α13_max)²]·[−(A0/γ̇*) ∂F*/∂α13 + A1 sin 2θ].
"""
from __future__ import annotations

import numba
import numpy as np

from reduced_model.coefficients import MAX_DEGREE, poly_curvature
from reduced_model.potentials import POTENTIAL_FA, barrier_profile, barrier_slope

MODEL_KS = 0
MODEL_FIXED = 1
MODEL_DEFORMABLE = 2
MODEL_NAMES = {MODEL_KS: "ks", MODEL_FIXED: "fixed", MODEL_DEFORMABLE: "deformable"}
#: What the compiled kernels take as ``model``: a tuple whose *length* names the model
#: (1 KS, 2 fixed shape, 3 deformable). numba knows a tuple's length when it compiles, so
#: each kernel is specialised per model — the dispatch costs nothing and the right-hand
#: side is inlined — while the type stays the same in every process, so the kernels are
#: cached on disk (a compiled function passed as an argument would be neither).
MODEL_TAGS = {MODEL_KS: (0,), MODEL_FIXED: (0, 0), MODEL_DEFORMABLE: (0, 0, 0)}


def model_tag(code: int) -> tuple:
    """The compile-time tag of a model code (see MODEL_TAGS)."""
    try:
        return MODEL_TAGS[int(code)]
    except KeyError:
        raise ValueError(f"model code must be one of {sorted(MODEL_TAGS)}; got {code!r}") from None

# --- fixed-shape / KS parameter layout ---------------------------------------
P_F0, P_F1, P_D, P_UE, P_KIND, P_RATIO = range(6)
N_FIXED_PARAMS = 6

# --- deformable parameter layout ---------------------------------------------
(PD_SHEAR, PD_ETA_IN, PD_ETA_MB, PD_VSTAR, PD_ALPHA_MAX, PD_KIND,
 PD_SHAPE_TERM) = range(7)
PD_DEGREE = 7  # 5 entries: the highest power present in each row (Horner starts there)
# constants of the shape and phase equations, computed once by the model (spec 1.3):
# A0/γ̇*, A1, 1/(γ̇* V*), 1/α13_max², η_in* − 1
PD_A0_OVER_SHEAR, PD_A1, PD_INV_SHEAR_VSTAR, PD_INV_ALPHA_MAX2, PD_ETA_IN_MINUS_ONE = range(12, 17)
PD_COEF = 17  # start of the dense (5, MAX_DEGREE+1) coefficient block, row-major
N_COEF_ROW = MAX_DEGREE + 1
N_DEFORMABLE_PARAMS = PD_COEF + 5 * N_COEF_ROW
ROW_F1, ROW_F2, ROW_ALPHA12, ROW_SHAPE_F2, ROW_SHAPE_F3 = range(5)


@numba.njit(cache=True, inline="always", error_model="numpy")
def rhs_ks(theta, phi, alpha, p):
    """Pure Keller–Skalak (spec 1.1): B = f0 (f1 + 1/(f1 D)). Returns (dθ, dφ, dα13)/dt̃."""
    f0 = p[P_F0]
    f1 = p[P_F1]
    d = p[P_D]
    b = f0 * (f1 + 1.0 / (f1 * d))
    c2t = np.cos(2.0 * theta)
    return 0.5 * (-1.0 + b * c2t), -c2t / (2.0 * f1 * d), 0.0


@numba.njit(cache=True, inline="always", error_model="numpy")
def rhs_fixed(theta, phi, alpha, p):
    """Fixed shape with an elastic barrier (spec 1.2, Skotheim–Secomb). Returns the rates."""
    f0 = p[P_F0]
    f1 = p[P_F1]
    d = p[P_D]
    ds_dphi = barrier_slope(int(p[P_KIND]), phi, p[P_RATIO])
    c2t = np.cos(2.0 * theta)
    dphi = -(p[P_UE] * ds_dphi + c2t) / (2.0 * f1 * d)
    return 0.5 * (-1.0 + f0 * f1 * c2t) - f0 * dphi, dphi, 0.0


@numba.njit(cache=True, inline="always", error_model="numpy")
def poly_row(p, row, a):
    """(value, slope) at a of coefficient row ``row`` of the dense block (Horner), read
    in place (no array view: this is on the hot path)."""
    start = PD_COEF + row * N_COEF_ROW
    top = int(p[PD_DEGREE + row])
    value = p[start + top]
    slope = 0.0
    for k in range(top - 1, -1, -1):
        slope = slope * a + value
        value = value * a + p[start + k]
    return value, slope


@numba.njit(cache=True, inline="always", error_model="numpy")
def coef_row(p, row):
    """Row ``row`` (0 F1, 1 F2, 2 α12, 3 f2, 4 f3) of the dense coefficient block in the
    deformable parameter vector ``p``: the MAX_DEGREE + 1 polynomial coefficients, lowest
    power first."""
    start = PD_COEF + row * N_COEF_ROW
    return p[start:start + N_COEF_ROW]


@numba.njit(cache=True, inline="always", error_model="numpy")
def free_energy_terms(kind, shape_term, f1v, f1s, f2v, f2s, a12, a12s, phi):
    """F*(α13, φ) = F1*(α13) + F2*(α13) s(φ, r(α13)) and its partial derivatives (spec 1.3),
    from the polynomial values and slopes at α13 (F1*, F1*', F2*, F2*', α12, α12').

    Returns (F, ∂F/∂φ, ∂F/∂α13) in units μR0². r = a1/a2 = (1+α12)/(1−α12) is formed only
    for the Fa barrier (F0 does not depend on it); for Fa, the dependence of s on α13
    through r enters ∂F/∂α13 only when ``shape_term`` is set (default off; spec 1.3).
    Scalars only: the parameter vector is read once by the caller (see rhs_deformable).
    """
    if kind == POTENTIAL_FA:
        r = (1.0 + a12) / (1.0 - a12)
        s, ds_dphi, ds_dr = barrier_profile(kind, phi, r)
        dF_dalpha = f1s + f2s * s
        if shape_term:
            dr_dalpha = 2.0 / ((1.0 - a12) * (1.0 - a12)) * a12s
            dF_dalpha += f2v * ds_dr * dr_dalpha
    else:
        s, ds_dphi, ds_dr = barrier_profile(kind, phi, 1.0)
        dF_dalpha = f1s + f2s * s
    return f1v + f2v * s, f2v * ds_dphi, dF_dalpha


@numba.njit(cache=True, inline="always", error_model="numpy")
def deformable_free_energy_a12(p, alpha, phi):
    """(F, ∂F/∂φ, ∂F/∂α13, α12) at (α13, φ) of the parameter vector p (spec 1.3; see
    :func:`free_energy_terms`)."""
    f1v, f1s = poly_row(p, ROW_F1, alpha)
    f2v, f2s = poly_row(p, ROW_F2, alpha)
    a12, a12s = poly_row(p, ROW_ALPHA12, alpha)
    F, dF_dphi, dF_dalpha = free_energy_terms(int(p[PD_KIND]), p[PD_SHAPE_TERM] != 0.0,
                                              f1v, f1s, f2v, f2s, a12, a12s, phi)
    return F, dF_dphi, dF_dalpha, a12


@numba.njit(cache=True, inline="always", error_model="numpy")
def deformable_free_energy(p, alpha, phi):
    """(F, ∂F/∂φ, ∂F/∂α13, r = a1/a2) of :func:`deformable_free_energy_a12` (spec 1.3)."""
    F, dF_dphi, dF_dalpha, a12 = deformable_free_energy_a12(p, alpha, phi)
    return F, dF_dphi, dF_dalpha, (1.0 + a12) / (1.0 - a12)


@numba.njit(cache=True, inline="always", error_model="numpy")
def shape_equation_rates(p):
    """(A0, A1) of the shape equation (spec 1.3)."""
    den = 32.0 + 23.0 * p[PD_ETA_IN] + 16.0 * p[PD_ETA_MB]
    return 45.0 / (2.0 * np.pi * den * p[PD_VSTAR]), 60.0 / den


@numba.njit(cache=True, inline="always", error_model="numpy")
def rhs_deformable(theta, phi, alpha, p):
    """Deformable cell (spec 1.3): θ, φ with coefficients at the current α13, and α13.

    All of p is read here, at the top, and the five polynomials evaluated here; what
    follows works on scalars. When p was handed on to nested inlined helpers with branches,
    numba kept reference-count increments and decrements of p (atomic operations) in every
    evaluation that its pruning pass did not remove; this way there are none.
    """
    f1v, f1s = poly_row(p, ROW_F1, alpha)
    f2v, f2s = poly_row(p, ROW_F2, alpha)
    a12, a12s = poly_row(p, ROW_ALPHA12, alpha)
    f2, _ = poly_row(p, ROW_SHAPE_F2, alpha)
    f3, _ = poly_row(p, ROW_SHAPE_F3, alpha)
    kind = int(p[PD_KIND])
    shape_term = p[PD_SHAPE_TERM] != 0.0
    eta_in_minus_one = p[PD_ETA_IN_MINUS_ONE]
    eta_mb = p[PD_ETA_MB]
    inv_shear_vstar = p[PD_INV_SHEAR_VSTAR]
    inv_alpha_max2 = p[PD_INV_ALPHA_MAX2]
    a0_over_shear = p[PD_A0_OVER_SHEAR]
    a1 = p[PD_A1]
    _, dF_dphi, dF_dalpha = free_energy_terms(kind, shape_term, f1v, f1s, f2v, f2s, a12, a12s, phi)
    # with a1/a2 = (1+α12)/(1−α12): f0 = (1 − α12²)/(1 + α12²), f1 = 2α12/(1 − α12²)
    q = a12 * a12
    f0 = (1.0 - q) / (1.0 + q)
    f1 = 2.0 * a12 / (1.0 - q)
    d = 1.0 + f2 * eta_in_minus_one + f2 * f3 * eta_mb
    c2t = np.cos(2.0 * theta)
    # c0/(γ̇* V*) ∂F/∂φ with c0 = 3 f2/(8π f1)
    barrier = 3.0 * f2 / (8.0 * np.pi * f1) * inv_shear_vstar * dF_dphi
    dphi = -(barrier + c2t) / (2.0 * f1 * d)
    dalpha = ((1.0 - alpha * alpha * inv_alpha_max2)
              * (-a0_over_shear * dF_dalpha + a1 * np.sin(2.0 * theta)))
    return 0.5 * (-1.0 + f0 * f1 * c2t) - f0 * dphi, dphi, dalpha


@numba.njit(cache=True, error_model="numpy")
def rhs(model, theta, phi, alpha, p):
    """Rates (dθ, dφ, dα13)/dt̃ of the model tagged ``model`` (see MODEL_TAGS).

    Scalars in and a tuple out: on the hot path no arrays pass between compiled functions
    but the parameter vector (their reference counting costs ~25 ns a call).
    """
    if len(model) == 2:
        return rhs_fixed(theta, phi, alpha, p)
    if len(model) == 3:
        return rhs_deformable(theta, phi, alpha, p)
    return rhs_ks(theta, phi, alpha, p)


@numba.njit(cache=True, inline="always", error_model="numpy")
def rhs_into(model, y, p, dydt):
    """dydt[:] = rhs(model, *y, p) (inlined, for the array-based integrator stages)."""
    d0, d1, d2 = rhs(model, y[0], y[1], y[2], p)
    dydt[0] = d0
    dydt[1] = d1
    dydt[2] = d2


@numba.njit(cache=True, error_model="numpy")
def alpha_relaxation_rate(p, alpha):
    """Stiffness of the α13 equation: |∂(dα13/dt̃)/∂α13| ≈ [1 − (α13/α13_max)²]
    (A0/γ̇*) (|F1*''| + |F2*''|) at α13 (1/t̃ units; the barrier term bounded by its height).

    It grows like 1/γ̇*; explicit steps are stable only for h ≲ 3/rate.
    """
    a0, _ = shape_equation_rates(p)
    curv = abs(poly_curvature(coef_row(p, ROW_F1), alpha)) + abs(poly_curvature(coef_row(p, ROW_F2), alpha))
    ratio = alpha / p[PD_ALPHA_MAX]
    return (1.0 - ratio * ratio) * a0 / p[PD_SHEAR] * curv


def rhs_numpy(model: int, y, p) -> np.ndarray:
    """Convenience: dy/dt̃ as a new array (for tests and scipy comparisons)."""
    y = np.asarray(y, dtype=float)
    return np.array(rhs(model_tag(model), float(y[0]), float(y[1]), float(y[2]),
                        np.asarray(p, dtype=float)))


__all__ = ["MODEL_TAGS", "model_tag", "rhs_ks", "rhs_fixed", "poly_row", "coef_row",
           "deformable_free_energy_a12", "deformable_free_energy", "shape_equation_rates",
           "rhs_deformable", "rhs", "rhs_into", "alpha_relaxation_rate", "rhs_numpy"]
