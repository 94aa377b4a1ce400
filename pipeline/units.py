"""Physical ↔ reduced units for users (spec 0).

The reduced model works in t̃ = γ̇ t and reduced viscosities; users think in s⁻¹ and
mPa·s. The conversions (spec 0):

- length unit R0 = √(S/4π) with S = 135 μm² (R0 ≈ 3.278 μm);
- shear modulus μ = 6×10⁻⁶ N/m;
- time unit τ = η0 R0 / μ, with η0 the outer (suspending) viscosity; γ̇* = γ̇ τ;
- internal viscosity η_in = 0.01 Pa·s = 10 mPa·s, so η_in* = η_in / η0 (experiments
  vary η0 with η_in fixed: η_in* = 1 means η0 = 10 mPa·s);
- frequencies: the reduced model counts half-turns: f_θ, f_φ are changes of π of the angle
  per unit γ̇t ("per γ̇", spec 1.4). A physical frequency is given in revolutions (full 2π
  turns) per second, f_rev [s⁻¹] = f [half-turns per γ̇] × γ̇ [s⁻¹] / 2
  (:func:`revolutions_per_second`): f_φ = 0.2 half-turns per unit strain at γ̇ = 30 s⁻¹ is
  6 half-turns, 3 revolutions of the membrane phase, per second.
  No number is labelled Hz unless it counts full cycles of the thing named.

Units in names: ``_per_s`` for s⁻¹, ``_rev_per_s`` for revolutions per second, ``_mpas``
for mPa·s, ``_s`` for seconds. Functions accept scalars or numpy arrays.
"""
from __future__ import annotations

import math

import numpy as np

#: membrane area S (μm², spec 0)
MEMBRANE_AREA_UM2 = 135.0
#: R0 = √(S/4π) in μm and in m
R0_UM = math.sqrt(MEMBRANE_AREA_UM2 / (4.0 * math.pi))
R0_M = R0_UM * 1e-6
#: shear modulus μ in N/m (spec 0)
SHEAR_MODULUS_N_PER_M = 6e-6
#: internal viscosity η_in in mPa·s (spec 0: 0.01 Pa·s)
INNER_VISCOSITY_MPAS = 10.0


def _positive(name: str, value):
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)) or not np.all(arr > 0):
        raise ValueError(f"{name} must be a finite number > 0; got {value!r}")
    return arr if arr.ndim else float(arr)


def time_unit_s(outer_viscosity_mpas):
    """τ = η0 R0 / μ in seconds, for the outer viscosity η0 in mPa·s."""
    eta0 = _positive("outer viscosity (mPa·s)", outer_viscosity_mpas)
    return eta0 * 1e-3 * R0_M / SHEAR_MODULUS_N_PER_M


def reduced_shear_rate(shear_rate_per_s, outer_viscosity_mpas):
    """γ̇* = γ̇ τ from γ̇ in s⁻¹ and η0 in mPa·s."""
    rate = _positive("shear rate (1/s)", shear_rate_per_s)
    return rate * time_unit_s(outer_viscosity_mpas)


def shear_rate_per_s(reduced_rate, outer_viscosity_mpas):
    """γ̇ in s⁻¹ from γ̇* and η0 in mPa·s (inverse of :func:`reduced_shear_rate`)."""
    rate = _positive("reduced shear rate", reduced_rate)
    return rate / time_unit_s(outer_viscosity_mpas)


def reduced_inner_viscosity(outer_viscosity_mpas, inner_viscosity_mpas=INNER_VISCOSITY_MPAS):
    """η_in* = η_in / η0 (both in mPa·s)."""
    return _positive("inner viscosity (mPa·s)", inner_viscosity_mpas) / \
        _positive("outer viscosity (mPa·s)", outer_viscosity_mpas)


def outer_viscosity_mpas(eta_in_star, inner_viscosity_mpas=INNER_VISCOSITY_MPAS):
    """η0 in mPa·s that gives η_in* with η_in (mPa·s): η0 = η_in / η_in*."""
    return _positive("inner viscosity (mPa·s)", inner_viscosity_mpas) / \
        _positive("reduced inner viscosity eta_in*", eta_in_star)


def half_turns_per_second(f_per_shear_rate, shear_rate_per_s_value):
    """Half-turns (changes of π) per second from half-turns per unit γ̇t (the reduced
    model's f_θ, f_φ) and γ̇ in s⁻¹: f × γ̇."""
    return np.asarray(f_per_shear_rate, dtype=float) * np.asarray(shear_rate_per_s_value, dtype=float)


def revolutions_per_second(f_per_shear_rate, shear_rate_per_s_value):
    """Revolutions (full 2π turns of the angle) per second, s⁻¹, from half-turns per unit γ̇t
    (the reduced model's f_θ, f_φ) and γ̇ in s⁻¹: f × γ̇ / 2. For φ this is the
    tank-treading frequency of a material point that experiments report."""
    return 0.5 * half_turns_per_second(f_per_shear_rate, shear_rate_per_s_value)


def frequency_hz(f_per_shear_rate, shear_rate_per_s_value):
    """Deprecated (it counted half-turns per second under the name Hz): the same numbers as
    :func:`half_turns_per_second`; use :func:`revolutions_per_second` for a frequency."""
    import warnings

    warnings.warn("pipeline.units.frequency_hz counts half-turns (changes of pi) per second, not "
                  "cycles; use half_turns_per_second or revolutions_per_second", DeprecationWarning,
                  stacklevel=2)
    return half_turns_per_second(f_per_shear_rate, shear_rate_per_s_value)


def frequency_per_tau(f_per_shear_rate, reduced_rate):
    """Half-turns per τ from half-turns (changes of π) per unit γ̇t: multiply by γ̇*."""
    return np.asarray(f_per_shear_rate, dtype=float) * np.asarray(reduced_rate, dtype=float)


def describe_shear_rate(shear_rate_per_s_value: float, outer_viscosity: float) -> str:
    """One line saying how a physical shear rate was converted."""
    tau = time_unit_s(outer_viscosity)
    return (f"γ̇ = {shear_rate_per_s_value:g} s⁻¹ with η0 = {outer_viscosity:g} mPa·s "
            f"(τ = η0 R0/μ = {tau * 1e3:.4g} ms) → γ̇* = {shear_rate_per_s_value * tau:.6g}")


def describe_inner_viscosity(outer_viscosity: float,
                             inner_viscosity: float = INNER_VISCOSITY_MPAS) -> str:
    """One line stating η_in* = η_in/η0 with the numbers (both in mPa·s), for reports."""
    return (f"η_in* = η_in/η0 = {inner_viscosity:g}/{outer_viscosity:g} = "
            f"{inner_viscosity / outer_viscosity:.6g} (η_in and η0 in mPa·s)")


__all__ = ["R0_UM", "R0_M", "SHEAR_MODULUS_N_PER_M", "INNER_VISCOSITY_MPAS", "time_unit_s",
           "reduced_shear_rate", "shear_rate_per_s", "reduced_inner_viscosity",
           "outer_viscosity_mpas", "half_turns_per_second", "revolutions_per_second", "frequency_hz",
           "frequency_per_tau",
           "describe_shear_rate", "describe_inner_viscosity"]
