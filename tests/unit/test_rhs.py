"""Right-hand sides (spec 1.1–1.3): KS reproduction, cross-model consistency, symmetries."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from reduced_model.coefficients import FIXED_FITS
from reduced_model.models import DeformableModel, FixedShapeModel, KSModel
from reduced_model.rhs import MODEL_DEFORMABLE, MODEL_FIXED, MODEL_KS, rhs_numpy
from reduced_model.shape_factors import ellipsoid_factors



@settings(max_examples=80, deadline=None)
@given(a1=st.floats(1.01, 20.0), a3=st.floats(0.05, 5.0), eta=st.floats(0.01, 100.0),
       theta=st.floats(-10, 10), phi=st.floats(-10, 10), name=st.sampled_from(["F0", "F4", "Fa"]))
def test_fixed_shape_without_barrier_is_keller_skalak_to_round_off(a1, a3, eta, theta, phi, name):
    """Spec 1.2: U_e = 0 with a fixed shape reproduces pure KS exactly."""
    axes = (a1, 1.0, a3)
    fixed = FixedShapeModel(axes, 0.0, name, eta)
    ks = KSModel(axes, eta)
    y = np.array([theta, phi, 0.0])
    a = rhs_numpy(MODEL_FIXED, y, fixed.params())
    b = rhs_numpy(MODEL_KS, y, ks.params())
    np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-15)


@settings(max_examples=60, deadline=None)
@given(theta=st.floats(-5, 5), phi=st.floats(-5, 5), alpha=st.floats(-0.5, 0.65),
       shear=st.floats(1e-3, 1e3), eta=st.floats(0.05, 20.0), model=st.sampled_from(["fixed", "deformable"]))
def test_head_tail_and_membrane_period_symmetry(theta, phi, alpha, shear, eta, model):
    """θ → θ + π (head–tail symmetry of the ellipsoid) and φ → φ + π (period of F)
    leave every right-hand side unchanged."""
    if model == "fixed":
        code, p, alpha = MODEL_FIXED, FixedShapeModel((1.0, 0.3, 0.9), 0.5 / shear, "Fa", eta).params(), 0.0
    else:
        code, p = MODEL_DEFORMABLE, DeformableModel(shear, eta, potential="Fa").params()
    base = rhs_numpy(code, [theta, phi, alpha], p)
    for shifted in ([theta + math.pi, phi, alpha], [theta, phi + math.pi, alpha]):
        np.testing.assert_allclose(rhs_numpy(code, shifted, p), base, rtol=1e-9, atol=1e-11)


@pytest.mark.parametrize("alpha", [-0.2, 0.0, 0.15, 0.4])
def test_deformable_equals_fixed_shape_with_coefficients_at_current_alpha(alpha):
    """The θ, φ equations of the deformable cell are the fixed-shape ones with f0, f1 from
    α12(α13), f2, f3 from the fits and U_e = c0 F2(α13)/(γ̇* V*) (spec 1.3, F0)."""
    shear, eta_in = 0.07, 0.8
    model = DeformableModel(shear, eta_in)
    a12 = float(FIXED_FITS.alpha12(alpha))
    r = (1 + a12) / (1 - a12)
    f0, f1 = 2 / (r + 1 / r), (r - 1 / r) / 2
    f2, f3 = float(FIXED_FITS.f2(alpha)), float(FIXED_FITS.f3(alpha))
    D = 1 + f2 * (eta_in - 1) + f2 * f3 * model.eta_mb
    c0 = 3 * f2 / (8 * math.pi * f1)
    u_e = c0 * float(FIXED_FITS.F2(alpha)) / (shear * model.v_star)
    # the fixed-shape parameter vector built by hand from those factors
    p_fixed = FixedShapeModel((r, 1.0, 1.0), u_e).params()
    p_fixed[0], p_fixed[1], p_fixed[2] = f0, f1, D
    for theta, phi in [(0.3, -0.4), (-1.0, 2.2), (0.1, 0.0)]:
        d = rhs_numpy(MODEL_DEFORMABLE, [theta, phi, alpha], model.params())
        f = rhs_numpy(MODEL_FIXED, [theta, phi, 0.0], p_fixed)
        np.testing.assert_allclose(d[:2], f[:2], rtol=1e-12, atol=1e-14)
        # shape equation (spec 1.3) by hand
        den = 32 + 23 * eta_in + 16 * model.eta_mb
        a0, a1 = 45 / (2 * math.pi * den * model.v_star), 60 / den
        dF = float(FIXED_FITS.F1.derivative(alpha) + FIXED_FITS.F2.derivative(alpha) * math.sin(phi) ** 2)
        expected = (1 - (alpha / 0.7) ** 2) * (-(a0 / shear) * dF + a1 * math.sin(2 * theta))
        assert d[2] == pytest.approx(expected, rel=1e-12, abs=1e-14)


@pytest.mark.parametrize("shape_term", [False, True])
@pytest.mark.parametrize("alpha", [-0.1, 0.2, 0.45])
def test_deformable_fa_equals_spec_formulas(alpha, shape_term):
    """Fa barrier (spec 1.3), written out independently with numpy: the φ equation is the
    fixed-shape one with s = sin²φ/(sin²φ + r² cos²φ), r = (1+α12)/(1−α12), and
    ∂F*/∂α13 = F1' + F2' s (+ F2 ∂s/∂r dr/dα13 with the shape term)."""
    shear, eta_in = 0.09, 0.6
    model = DeformableModel(shear, eta_in, potential="Fa", fa_shape_term=shape_term)
    a12 = float(FIXED_FITS.alpha12(alpha))
    da12 = float(FIXED_FITS.alpha12.derivative(alpha))
    r = (1 + a12) / (1 - a12)
    dr = 2 / (1 - a12) ** 2 * da12
    f0, f1 = 2 / (r + 1 / r), (r - 1 / r) / 2
    f2, f3 = float(FIXED_FITS.f2(alpha)), float(FIXED_FITS.f3(alpha))
    D = 1 + f2 * (eta_in - 1) + f2 * f3 * model.eta_mb
    F2, dF1, dF2 = float(FIXED_FITS.F2(alpha)), float(FIXED_FITS.F1.derivative(alpha)), float(FIXED_FITS.F2.derivative(alpha))
    den = 32 + 23 * eta_in + 16 * model.eta_mb
    a0, a1 = 45 / (2 * math.pi * den * model.v_star), 60 / den
    for theta, phi in [(0.3, -0.4), (-1.0, 2.2), (0.7, 1.3)]:
        u, w = math.sin(phi) ** 2, math.cos(phi) ** 2
        s = u / (u + r * r * w)
        ds_dphi = r * r * math.sin(2 * phi) / (u + r * r * w) ** 2
        ds_dr = -2 * r * u * w / (u + r * r * w) ** 2
        c0 = 3 * f2 / (8 * math.pi * f1)
        dphi = -(c0 * F2 * ds_dphi / (shear * model.v_star) + math.cos(2 * theta)) / (2 * f1 * D)
        dtheta = 0.5 * (-1 + f0 * f1 * math.cos(2 * theta)) - f0 * dphi
        dF = dF1 + dF2 * s + (F2 * ds_dr * dr if shape_term else 0.0)
        dalpha = (1 - (alpha / 0.7) ** 2) * (-(a0 / shear) * dF + a1 * math.sin(2 * theta))
        got = rhs_numpy(MODEL_DEFORMABLE, [theta, phi, alpha], model.params())
        np.testing.assert_allclose(got, [dtheta, dphi, dalpha], rtol=1e-12, atol=1e-14)


def test_deformable_params_are_packed_once_and_handed_out_as_copies():
    """params() is the vector packed once per model: equal on every call and to a new model's,
    and a caller that writes into its copy does not change the model's right-hand side."""
    model = DeformableModel(0.2, 0.5, potential="Fa")
    y = [0.4, -0.3, 0.1]
    before = rhs_numpy(MODEL_DEFORMABLE, y, model.params())
    spoiled = model.params()
    spoiled[:] = np.nan
    np.testing.assert_array_equal(model.params(), DeformableModel(0.2, 0.5, potential="Fa").params())
    np.testing.assert_array_equal(rhs_numpy(MODEL_DEFORMABLE, y, model.params()), before)
    assert model.stiffness(0.1) == DeformableModel(0.2, 0.5, potential="Fa").stiffness(0.1)


def test_shape_equation_stops_at_alpha_max():
    p = DeformableModel(5.0, 0.5).params()
    for theta in (0.1, 0.7):
        assert rhs_numpy(MODEL_DEFORMABLE, [theta, 0.2, 0.7], p)[2] == pytest.approx(0.0, abs=1e-15)


def test_fixed_shape_barrier_term_is_u_e_sin_2phi_for_F0():
    """Spec 1.2: with F0 the barrier term of the φ equation is U_e sin 2φ."""
    axes, u_e = (1.0, 0.25, 1.0), 0.6
    m = FixedShapeModel(axes, u_e)
    sf = ellipsoid_factors(*axes)
    theta, phi = 0.2, 0.9
    d = rhs_numpy(MODEL_FIXED, [theta, phi, 0.0], m.params())
    expected = -(u_e * math.sin(2 * phi) + math.cos(2 * theta)) / (2 * float(sf.f1) * float(sf.D))
    assert d[1] == pytest.approx(expected, rel=1e-13)


def test_from_shear_rate_builds_the_reduced_barrier():
    axes = (1.0, 0.4, 0.9)
    sf = ellipsoid_factors(*axes)
    m = FixedShapeModel.from_shear_rate(axes, shear_rate=0.3, E0=0.2)
    assert m.U_e == pytest.approx(0.2 * float(sf.c0) / (0.3 * 0.64), rel=1e-14)


@pytest.mark.parametrize("kwargs,match", [
    (dict(axes=(1.0, 1.0, 1.0), U_e=0.1), "a1 must be > a2"),
    (dict(axes=(1.0, 0.5, -1.0), U_e=0.1), "a3 must be > 0"),
    (dict(axes=(1.0, 0.5, 1.0), U_e=-0.1), "U_e must be >= 0"),
    (dict(axes=(1.0, 0.5, 1.0), U_e=0.1, eta_eff=float("nan")), "eta_eff must be finite"),
    (dict(axes=(1.0, 0.5, 1.0), U_e=0.1, potential="F9"), "potential must be one of"),
])
def test_fixed_shape_model_rejects_bad_parameters(kwargs, match):
    with pytest.raises(ValueError, match=match):
        FixedShapeModel(**kwargs)


@pytest.mark.parametrize("kwargs,match", [
    (dict(shear_rate=0.0, eta_in=1.0), "shear_rate must be > 0"),
    (dict(shear_rate=1.0, eta_in=-1.0), "eta_in must be > 0"),
    (dict(shear_rate=1.0, eta_in=1.0, potential="F4"), "F0 or Fa"),
    (dict(shear_rate=1.0, eta_in=1.0, fa_shape_term=True), "only to potential Fa"),
])
def test_deformable_model_rejects_bad_parameters(kwargs, match):
    with pytest.raises(ValueError, match=match):
        DeformableModel(**kwargs)
