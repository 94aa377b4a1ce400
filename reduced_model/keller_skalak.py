"""Closed forms of pure Keller–Skalak dynamics (spec ``model.md`` 1.1 and 1.4).

A fixed ellipsoid without an elastic barrier: time in units of 1/γ̇ (t̃ = γ̇ t), so every
rate and frequency here is per unit γ̇t ("per γ̇"; multiply by γ̇* for per 1/τ).

    dθ/dt̃ = ½ (−1 + B cos 2θ)                    (spec 1.1)
    dφ/dt̃ = −cos 2θ / (2 f1 D)                   (spec 1.2 with U_e = 0)

* B > 1, tank-treading (TT): θ relaxes to the stable fixed point θ_tt = ½ arccos(1/B)
  (dθ/dt̃ decreases through zero there: d(rate)/dθ = −B sin 2θ_tt < 0) and the membrane
  rotates at ω = dφ/dt̃ = −cos 2θ_tt/(2 f1 D) = −1/(2 B f1 D) < 0 (clockwise).
* B < 1, tumbling (TB): θ decreases for ever with period T = ∫₀^π dθ/|dθ/dt̃| =
  2π/√(1 − B²), so f_θ = 1/T = √(1 − B²)/(2π) rotations (changes of π) per unit γ̇t.
  φ drifts at the mean rate ⟨dφ/dt̃⟩ = −⟨cos 2θ⟩/(2 f1 D), with the time average over
  the orbit ⟨cos 2θ⟩ = (1/T) ∫ cos 2θ dθ/|dθ/dt̃| = (1 − √(1 − B²))/B
  (from ∫₀^π dθ/(1 − B cos 2θ) = π/√(1 − B²) and cos 2θ/(1 − B cos 2θ) =
  [1/(1 − B cos 2θ) − 1]/B), evaluated as B/(1 + √(1 − B²)) to avoid cancellation.
* f_φ = |⟨dφ/dt̃⟩|/π: 1/(2π B f1 D) in TT, (1 − √(1 − B²))/(2π B f1 D) in TB; it is
  continuous at B = 1.

B == 1 exactly (the marginal case, a saddle-node of the θ equation): reported as regime
"TT" with ``marginal = True``. The double root θ = 0 is reached from θ > 0 and held, so θ
stays bounded and φ rotates as in TT; θ_tt = 0, ω = −1/(2 f1 D), f_θ = 0 and f_φ =
1/(2π f1 D), which are also the limits of both the TT and the TB formulas.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .shape_factors import ShapeFactors, ellipsoid_factors

__all__ = ["KSClosedForm", "ks_closed_form", "ks_closed_form_from_factors",
           "ks_closed_form_from_B", "ks_theta_rate", "ks_phi_rate"]


@dataclass(frozen=True, eq=False)
class KSClosedForm:
    """Pure-KS observables; arrays of the broadcast input shape (0-d for scalars).

    Attributes (time in 1/γ̇; frequencies in rotations, i.e. changes of π, per unit γ̇t)
    ----------
    regime : str array, "TT" (B >= 1) or "TB" (B < 1).
    marginal : bool array, True where B == 1 exactly (reported as "TT").
    B : the KS parameter f0 (f1 + 1/(f1 D)).
    theta_tt : stable TT inclination ½ arccos(1/B) in radians, in [0, π/4); NaN in TB.
    omega : membrane rotation rate dφ/dt̃ at the TT fixed point, −1/(2 B f1 D) (radians
        per unit γ̇t, negative: clockwise); NaN in TB (no fixed point).
    phi_rate_mean : time-averaged dφ/dt̃ (radians per unit γ̇t); ω in TT,
        −⟨cos 2θ⟩/(2 f1 D) in TB.
    f_theta : √(1 − B²)/(2π) in TB, 0 in TT.
    f_phi : |phi_rate_mean|/π.
    tumbling_period : time for θ to decrease by π (one rotation; θ → θ − π is the same
        orientation), 2π/√(1 − B²) = 1/f_theta in units of 1/γ̇, in TB; inf in TT.
    cos2theta_mean : ⟨cos 2θ⟩ over the orbit: 1/B in TT, (1 − √(1 − B²))/B in TB.
    factors : the ShapeFactors used (None when built from B, f1, D directly).
    """

    regime: np.ndarray
    marginal: np.ndarray
    B: np.ndarray
    theta_tt: np.ndarray
    omega: np.ndarray
    phi_rate_mean: np.ndarray
    f_theta: np.ndarray
    f_phi: np.ndarray
    tumbling_period: np.ndarray
    cos2theta_mean: np.ndarray
    factors: ShapeFactors | None = None

    def as_dict(self) -> dict:
        return {name: getattr(self, name) for name in self.__dataclass_fields__
                if name != "factors"}


def ks_theta_rate(theta, B):
    """dθ/dt̃ = ½ (−1 + B cos 2θ) (spec 1.1), per unit γ̇t; theta in radians, broadcast.

    Invariant under θ → θ + π (the ellipsoid's head–tail symmetry).
    """
    return 0.5 * (-1.0 + np.asarray(B, dtype=float) * np.cos(2.0 * np.asarray(theta, dtype=float)))


def ks_phi_rate(theta, f1, D):
    """dφ/dt̃ = −cos 2θ/(2 f1 D) (spec 1.2 with U_e = 0), per unit γ̇t; broadcast."""
    return -np.cos(2.0 * np.asarray(theta, dtype=float)) / (2.0 * np.asarray(f1) * np.asarray(D))


def ks_closed_form_from_B(B, f1, D) -> KSClosedForm:
    """The closed forms for given B > 0, f1 > 0, D > 0 (arrays, broadcast).

    Raises ValueError (naming the argument) for non-finite or non-positive input.
    """
    B, f1, D = (np.array(v, dtype=float) for v in np.broadcast_arrays(
        np.asarray(B, dtype=float), np.asarray(f1, dtype=float), np.asarray(D, dtype=float)))
    for name, value in (("B", B), ("f1", f1), ("D", D)):
        bad = ~np.isfinite(value) | ~(value > 0.0)
        if bad.any():
            raise ValueError(f"{name} must be a finite number > 0; got {name}={value[bad][0]:g}")
    tank_treading = B >= 1.0
    tumbling = ~tank_treading
    f1D = f1 * D
    # clip only guards the argument of sqrt/arccos; each branch is used only where valid
    one_minus_B2 = np.where(tumbling, 1.0 - np.minimum(B, 1.0) ** 2, 0.0)
    root = np.sqrt(one_minus_B2)
    with np.errstate(divide="ignore"):
        theta_tt = np.where(tank_treading, 0.5 * np.arccos(1.0 / np.maximum(B, 1.0)), np.nan)
        cos2theta_mean = np.where(tank_treading, 1.0 / B, B / (1.0 + root))
        phi_rate_mean = -cos2theta_mean / (2.0 * f1D)
        omega = np.where(tank_treading, phi_rate_mean, np.nan)
        f_theta = np.where(tank_treading, 0.0, root / (2.0 * np.pi))
        tumbling_period = np.where(tank_treading, np.inf, 2.0 * np.pi / np.where(
            tumbling, root, 1.0))
    f_phi = np.abs(phi_rate_mean) / np.pi
    regime = np.where(tank_treading, "TT", "TB")
    return KSClosedForm(regime=regime, marginal=(B == 1.0), B=B, theta_tt=theta_tt,
                        omega=omega, phi_rate_mean=phi_rate_mean, f_theta=f_theta,
                        f_phi=f_phi, tumbling_period=tumbling_period,
                        cos2theta_mean=cos2theta_mean)


def ks_closed_form_from_factors(factors: ShapeFactors) -> KSClosedForm:
    """The closed forms for precomputed ShapeFactors (uses their B, f1, D)."""
    result = ks_closed_form_from_B(factors.B, factors.f1, factors.D)
    return KSClosedForm(**{**{name: getattr(result, name)
                              for name in result.__dataclass_fields__}, "factors": factors})


def ks_closed_form(a1, a2, a3, eta_eff=1.0) -> KSClosedForm:
    """Pure-KS regime, angles and frequencies of the ellipsoid (a1 > a2, a3) at η_eff*.

    Arguments as for ``ellipsoid_factors`` (broadcast; ValueError for bad input).
    Time in units of 1/γ̇; see the module docstring for every formula.
    """
    return ks_closed_form_from_factors(ellipsoid_factors(a1, a2, a3, eta_eff))
