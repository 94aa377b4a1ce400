"""Pure Keller–Skalak dynamics (spec 1.1, 1.4): the closed forms against direct
integration and quadrature of the θ and φ equations (time in units of 1/γ̇)."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad, solve_ivp

from reduced_model.keller_skalak import (
    ks_closed_form,
    ks_closed_form_from_B,
    ks_phi_rate,
    ks_theta_rate,
)
from reduced_model.shape_factors import ellipsoid_factors

def approx(expected, rel=0.0, abs=0.0):  # noqa: A002 - mirrors pytest.approx
    """pytest.approx without its hidden default abs=1e-12 (which would make every
    comparison of small quantities, such as E_s of a near-sphere, vacuous)."""
    return pytest.approx(expected, rel=rel, abs=abs)


# (axes, η_eff*) in tank-treading and in tumbling; η_c* of (1, 0.25, 1) is ≈ 2.80
TT_CASES = [((1.0, 0.25, 1.0), 1.0), ((1.0, 0.5, 0.8), 2.0), ((1.0, 0.9, 0.5), 0.1)]
TB_CASES = [((1.0, 0.25, 1.0), 3.5), ((1.0, 0.25, 1.0), 30.0), ((1.0, 0.4, 0.3), 20.0)]


def phase_space_rhs(f1, D, B):
    """(θ, φ, ∫cos 2θ dt̃) of the pure KS equations."""
    def rhs(_t, y):
        theta = y[0]
        return [0.5 * (-1 + B * math.cos(2 * theta)), -math.cos(2 * theta) / (2 * f1 * D),
                math.cos(2 * theta)]
    return rhs


@pytest.mark.parametrize("axes, eta", TT_CASES)
def test_tt_angle_is_a_stable_zero_of_the_theta_rate(axes, eta):
    ks = ks_closed_form(*axes, eta)
    assert ks.regime == "TT" and not ks.marginal
    theta, B = float(ks.theta_tt), float(ks.B)
    assert 0 < theta < math.pi / 4
    assert abs(ks_theta_rate(theta, B)) < 1e-15
    # stable: the rate is positive just below the fixed point and negative just above
    h = 1e-6
    assert ks_theta_rate(theta - h, B) > 0 > ks_theta_rate(theta + h, B)


@pytest.mark.parametrize("axes, eta", TT_CASES)
def test_tt_trajectories_relax_to_theta_tt_and_phi_turns_at_omega(axes, eta):
    ks = ks_closed_form(*axes, eta)
    f = ks.factors
    rhs = phase_space_rhs(float(f.f1), float(f.D), float(f.B))
    for theta0 in (-1.2, 0.0, 0.7, 1.5):
        sol = solve_ivp(rhs, (0, 400), [theta0, 0.0, 0.0], method="DOP853",
                        rtol=1e-12, atol=1e-12, dense_output=True)
        theta_end = sol.y[0, -1]
        # θ relaxes to the stable branch θ_tt (mod π: the head–tail symmetry)
        assert math.remainder(theta_end - float(ks.theta_tt), math.pi) == approx(0, abs=1e-9)
        # late-time membrane rotation rate is ω
        late = sol.sol(np.array([300.0, 400.0]))
        assert (late[1, 1] - late[1, 0]) / 100.0 == approx(float(ks.omega), rel=1e-9)
    assert ks.omega < 0  # the membrane turns clockwise
    assert ks.f_phi == approx(abs(float(ks.omega)) / math.pi, rel=1e-15)
    assert ks.f_theta == 0


@pytest.mark.parametrize("axes, eta", TB_CASES)
def test_tb_frequency_matches_the_period_by_quadrature(axes, eta):
    ks = ks_closed_form(*axes, eta)
    assert ks.regime == "TB"
    B = float(ks.B)
    # a rotation is a change of π of θ; the period is ∫₀^π dθ/|dθ/dt̃|
    period = quad(lambda th: 1.0 / abs(ks_theta_rate(th, B)), 0.0, math.pi,
                  epsabs=0, epsrel=1e-13, limit=200)[0]
    assert float(ks.tumbling_period) == approx(period, rel=1e-12)
    assert float(ks.f_theta) == approx(1.0 / period, rel=1e-12)
    assert np.isnan(ks.theta_tt) and np.isnan(ks.omega)


@pytest.mark.parametrize("axes, eta", TB_CASES)
def test_tb_phi_drift_and_mean_cos2theta_by_direct_integration(axes, eta):
    # Integrate one tumbling orbit θ: 0 → −π exactly (terminal event at tight tolerance)
    # and compare the measured ⟨cos 2θ⟩, period and φ drift with the closed forms.
    ks = ks_closed_form(*axes, eta)
    f = ks.factors
    B = float(f.B)

    def half_turn(_t, y):
        return y[0] + math.pi
    half_turn.terminal, half_turn.direction = True, -1
    sol = solve_ivp(phase_space_rhs(float(f.f1), float(f.D), B), (0, 1e4), [0.0, 0.0, 0.0],
                    method="DOP853", rtol=1e-13, atol=1e-13, events=half_turn)
    period = sol.t_events[0][0]
    _, phi_end, cos_integral = sol.y_events[0][0]
    assert period == approx(float(ks.tumbling_period), rel=1e-10)
    assert cos_integral / period == approx((1 - math.sqrt(1 - B * B)) / B, rel=1e-9)
    assert float(ks.cos2theta_mean) == approx(cos_integral / period, rel=1e-9)
    assert float(ks.phi_rate_mean) == approx(phi_end / period, rel=1e-9)
    assert float(ks.f_phi) == approx(abs(phi_end) / (math.pi * period), rel=1e-9)


@pytest.mark.parametrize("axes", [(1.0, 0.25, 1.0), (1.0, 0.5, 0.8), (1.0, 1e-3, 1.0)])
def test_B_is_one_at_eta_c_and_the_regime_changes_there(axes):
    f = ellipsoid_factors(*axes)
    eta_c = float(f.eta_c)
    assert float(ellipsoid_factors(*axes, eta_eff=eta_c).B) == approx(1.0, rel=1e-13)
    assert ks_closed_form(*axes, 0.999 * eta_c).regime == "TT"
    assert ks_closed_form(*axes, 1.001 * eta_c).regime == "TB"


def test_marginal_case_and_continuity_across_B_equal_one():
    f1, D = 0.8, 1.3
    marginal = ks_closed_form_from_B(1.0, f1, D)
    assert marginal.regime == "TT" and marginal.marginal
    assert marginal.theta_tt == 0 and marginal.f_theta == 0
    assert marginal.f_phi == approx(1 / (2 * math.pi * f1 * D), rel=1e-15)
    # both sides tend to the marginal values: linearly from TT, like √(1 − B²) from TB
    delta = 1e-10
    tt = ks_closed_form_from_B(1 + delta, f1, D)
    assert tt.f_phi == approx(float(marginal.f_phi), rel=2 * delta)
    near_tb = ks_closed_form_from_B(1 - delta, f1, D)
    deficit = 1 - near_tb.f_phi / marginal.f_phi
    assert deficit == approx(math.sqrt(2 * delta), rel=1e-4)
    tb = ks_closed_form_from_B(1 - 1e-8, f1, D)
    assert tb.f_theta == approx(math.sqrt(2e-8) / (2 * math.pi), rel=1e-6)


def test_weak_shape_anisotropy_limit_of_tb_phi_drift():
    # small B: ⟨cos 2θ⟩ = B/(1 + √(1 − B²)) → B/2 without cancellation
    ks = ks_closed_form_from_B(1e-12, 1.0, 1.0)
    assert ks.cos2theta_mean == approx(0.5e-12, rel=1e-12)


@settings(max_examples=50, deadline=None)
@given(st.floats(-10.0, 10.0), st.floats(0.01, 5.0), st.integers(-3, 3))
def test_rates_are_invariant_under_theta_plus_pi(theta, B, turns):
    shifted = theta + turns * math.pi
    assert ks_theta_rate(shifted, B) == approx(float(ks_theta_rate(theta, B)), abs=1e-13)
    assert ks_phi_rate(shifted, 0.7, 1.2) == approx(float(ks_phi_rate(theta, 0.7, 1.2)),
                                                            abs=1e-13)


def test_higher_viscosity_tumbles_lower_tank_treads():
    # Spec 1.1: B decreases with η_eff*; TT below η_c*, TB above
    etas = np.linspace(0.0, 10.0, 41)
    ks = ks_closed_form(1.0, 0.25, 1.0, etas)
    assert np.all(np.diff(ks.B) < 0)
    eta_c = float(ks.factors.eta_c[0])
    assert np.all((ks.regime == "TT") == (etas <= eta_c))


@pytest.mark.parametrize("bad", [dict(B=0.0), dict(B=np.nan), dict(f1=-1.0), dict(D=0.0)])
def test_closed_form_from_B_rejects_bad_input(bad):
    args = dict(B=0.5, f1=1.0, D=1.0) | bad
    name = next(iter(bad))
    with pytest.raises(ValueError, match=f"^{name} must be"):
        ks_closed_form_from_B(**args)
