"""Physical ↔ reduced units (spec 0): round trips and the spec's worked numbers."""
from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from pipeline import units as U

positive = st.floats(min_value=1e-3, max_value=1e4, allow_nan=False, allow_infinity=False)


@given(rate=positive, eta0=positive)
def test_shear_rate_round_trip(rate, eta0):
    reduced = U.reduced_shear_rate(rate, eta0)
    assert U.shear_rate_per_s(reduced, eta0) == pytest.approx(rate, rel=1e-12)


@given(eta0=positive, inner=positive)
def test_viscosity_round_trip(eta0, inner):
    star = U.reduced_inner_viscosity(eta0, inner)
    assert U.outer_viscosity_mpas(star, inner) == pytest.approx(eta0, rel=1e-12)


@given(f=st.floats(min_value=0, max_value=10), rate=positive, eta0=positive)
def test_per_second_per_tau_and_per_shear_rate_agree(f, rate, eta0):
    """f per γ̇ × γ̇ = f per τ / τ: the same half-turns per second; a revolution is two of
    them (one frequency convention, issue 24 item 2)."""
    reduced = U.reduced_shear_rate(rate, eta0)
    per_tau = U.frequency_per_tau(f, reduced)
    half_turns = U.half_turns_per_second(f, rate)
    assert half_turns == pytest.approx(per_tau / U.time_unit_s(eta0), rel=1e-12, abs=1e-300)
    assert U.revolutions_per_second(f, rate) == pytest.approx(half_turns / 2, rel=1e-12, abs=1e-300)


def test_frequency_hz_is_deprecated_and_keeps_its_old_numbers():
    with pytest.warns(DeprecationWarning, match="half-turns"):
        assert U.frequency_hz(0.2, 30.0) == pytest.approx(6.0)


def test_no_vocabulary_unit_is_hz():
    """A rate of half-turns is not a cycle rate: no key of the vocabulary carries Hz, and a
    _rev_per_s key is revolutions per second."""
    from pipeline.quantities import QUANTITIES, UNIT_SUFFIXES, describe, display_unit

    assert all(u != "Hz" for _, u, _ in UNIT_SUFFIXES)
    assert all(u != "Hz" for u, _ in QUANTITIES.values())
    assert describe("f_phi_rev_per_s")[0] == "1/s" and display_unit("f_phi_rev_per_s") == "rev/s"
    assert "revolutions" in QUANTITIES["f_phi_rev_per_s"][1]
    assert "half-turns" in QUANTITIES["f_phi"][1]


def test_spec_worked_numbers():
    """Spec 0: R0 ≈ 3.28 μm; γ̇* = 1 is γ̇ ≈ 90 s⁻¹ at η_in* = 0.5 and 180 s⁻¹ at 1."""
    assert U.R0_UM == pytest.approx(math.sqrt(135 / (4 * math.pi)))
    assert U.R0_UM == pytest.approx(3.28, abs=0.005)
    eta0_half = U.outer_viscosity_mpas(0.5)        # 20 mPa·s
    eta0_one = U.outer_viscosity_mpas(1.0)         # 10 mPa·s
    assert eta0_half == pytest.approx(20.0) and eta0_one == pytest.approx(10.0)
    assert U.shear_rate_per_s(1.0, eta0_half) == pytest.approx(90, rel=0.03)
    assert U.shear_rate_per_s(1.0, eta0_one) == pytest.approx(180, rel=0.03)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf")])
def test_bad_inputs_refused(bad):
    with pytest.raises(ValueError, match="must be a finite number > 0"):
        U.reduced_shear_rate(bad, 10.0)
    with pytest.raises(ValueError):
        U.time_unit_s(bad)
