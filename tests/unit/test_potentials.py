"""Barrier profiles and the deformable free energy: analytic derivatives against
finite differences, and the shape properties spec 1.2 states."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from reduced_model.coefficients import FIXED_FITS, CoefficientSet, Polynomial, poly_value_and_slope
from reduced_model.models import DeformableModel
from reduced_model.potentials import barrier
from reduced_model.rhs import deformable_free_energy

POTENTIALS = ("F0", "F4", "Fa")


def central(f, x, h=1e-6):
    return (f(x + h) - f(x - h)) / (2 * h)


@settings(max_examples=60, deadline=None)
@given(phi=st.floats(-4.0, 4.0), r=st.floats(1.05, 20.0), name=st.sampled_from(POTENTIALS))
def test_barrier_derivatives_match_finite_differences(phi, r, name):
    s, ds_dphi, ds_dr = barrier(name, phi, r)
    fd_phi = central(lambda x: barrier(name, x, r)[0], phi)
    fd_r = central(lambda x: barrier(name, phi, x)[0], r)
    assert ds_dphi == pytest.approx(fd_phi, abs=1e-7)
    assert ds_dr == pytest.approx(fd_r, abs=1e-7)


@settings(max_examples=60, deadline=None)
@given(phi=st.floats(-4.0, 4.0), r=st.floats(1.05, 20.0), name=st.sampled_from(POTENTIALS))
def test_fast_barrier_slope_equals_the_profile_derivative(phi, r, name):
    from reduced_model.potentials import POTENTIAL_CODES, barrier_slope
    assert barrier_slope(POTENTIAL_CODES[name], phi, r) == pytest.approx(barrier(name, phi, r)[1], rel=1e-12, abs=1e-13)


@pytest.mark.parametrize("name", POTENTIALS)
def test_barrier_has_unit_height_minimum_at_rest_and_period_pi(name):
    r = 3.5
    phi = np.linspace(-3, 3, 301)
    s, _, _ = barrier(name, phi, r)
    s_shift, _, _ = barrier(name, phi + math.pi, r)
    np.testing.assert_allclose(s, s_shift, atol=1e-14)
    assert barrier(name, 0.0, r)[0] == 0.0
    assert barrier(name, math.pi / 2, r)[0] == pytest.approx(1.0, abs=1e-15)
    assert np.all(s >= 0) and np.all(s <= 1 + 1e-15)


def test_fa_is_flattest_at_rest_and_sharpest_at_the_top():
    """Spec 1.2: Fa is flat around φ = 0 and has the sharpest peak at ±π/2 of the three."""
    r = 4.0  # a1/a2 of the (1, 0.25, 1) ellipsoid
    small = 0.2
    assert barrier("Fa", small, r)[0] < barrier("F0", small, r)[0]
    # curvature at the top: F0 −2, F4 −4, Fa −2r² (expansion of sin²ϑ about π/2)
    h = 1e-4
    curv = {n: (barrier(n, math.pi / 2 + h, r)[0] - 2 * barrier(n, math.pi / 2, r)[0]
                + barrier(n, math.pi / 2 - h, r)[0]) / h ** 2 for n in POTENTIALS}
    assert curv["F0"] == pytest.approx(-2.0, rel=1e-5)
    assert curv["F4"] == pytest.approx(-4.0, rel=1e-5)
    assert curv["Fa"] == pytest.approx(-2 * r * r, rel=1e-4)


def test_fa_is_the_true_tracer_angle():
    """sin²ϑ with tan ϑ = (a2/a1) tan φ (spec 1.2)."""
    r = 2.7
    phi = np.linspace(-1.5, 1.5, 41)
    theta_true = np.arctan(np.tan(phi) / r)
    np.testing.assert_allclose(barrier("Fa", phi, r)[0], np.sin(theta_true) ** 2, atol=1e-14)


@settings(max_examples=40, deadline=None)
@given(a=st.floats(-0.9, 0.9), coeffs=st.lists(st.floats(-5, 5), min_size=1, max_size=6))
def test_dense_horner_matches_direct_polynomial(a, coeffs):
    poly = Polynomial(tuple(range(len(coeffs))), tuple(coeffs))
    value, slope = poly_value_and_slope(poly.dense(), a)
    assert value == pytest.approx(float(poly(a)), abs=1e-12)
    assert slope == pytest.approx(float(poly.derivative(a)), abs=1e-12)


def test_fixed_fit_table_is_the_spec_table():
    """Spot values of spec 1.3's fixed fits, evaluated by hand."""
    a = 0.3
    assert FIXED_FITS.F1(a) == pytest.approx(5 * a**2 + 40 / 3 * a**3 + 230 / 4 * a**4)
    assert FIXED_FITS.F2(a) == pytest.approx(0.2 + 0.8 * a)
    assert FIXED_FITS.alpha12(0.0) == pytest.approx(0.56)
    assert FIXED_FITS.f2(0.0) == pytest.approx(0.6018)
    assert FIXED_FITS.f3(0.0) == pytest.approx(0.734)
    assert FIXED_FITS.alpha13_max == 0.7


@pytest.mark.parametrize("potential,shape_term", [("F0", False), ("Fa", False), ("Fa", True)])
@pytest.mark.parametrize("alpha,phi", [(0.0, 0.3), (0.25, -1.1), (-0.15, 2.0), (0.5, 0.7)])
def test_deformable_free_energy_partials(potential, shape_term, alpha, phi):
    """∂F*/∂φ and ∂F*/∂α13 against finite differences. Without the shape term, the α13
    derivative is that of F with a1/a2 held fixed (spec 1.3's default reading)."""
    p = DeformableModel(0.1, 0.5, potential=potential, fa_shape_term=shape_term).params()
    F, dF_dphi, dF_dalpha, r = deformable_free_energy(p, alpha, phi)
    fd_phi = central(lambda x: deformable_free_energy(p, alpha, x)[0], phi)
    assert dF_dphi == pytest.approx(fd_phi, rel=1e-7, abs=1e-9)
    if shape_term or potential == "F0":
        fd_alpha = central(lambda x: deformable_free_energy(p, x, phi)[0], alpha)
    else:
        s_frozen = barrier(potential, phi, r)[0]
        fd_alpha = central(lambda x: float(FIXED_FITS.F1(x) + FIXED_FITS.F2(x) * s_frozen), alpha)
    assert dF_dalpha == pytest.approx(fd_alpha, rel=1e-7, abs=1e-9)
    # the two readings differ for Fa away from the minimum and top of the barrier
    if potential == "Fa" and not shape_term and abs(math.sin(2 * phi)) > 0.1:
        full = central(lambda x: deformable_free_energy(p, x, phi)[0], alpha)
        assert abs(full - dF_dalpha) > 1e-4


def test_coefficient_set_rejects_bad_input():
    with pytest.raises(ValueError, match="alpha13_max"):
        CoefficientSet("x", FIXED_FITS.F1, FIXED_FITS.F2, FIXED_FITS.alpha12, FIXED_FITS.f2,
                       FIXED_FITS.f3, alpha13_max=1.5)
    with pytest.raises(ValueError, match="power"):
        Polynomial((12,), (1.0,))
    with pytest.raises(ValueError, match="finite"):
        Polynomial((0,), (float("nan"),))
