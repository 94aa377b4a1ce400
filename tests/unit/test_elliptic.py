"""Carlson's integrals (reduced_model.elliptic) against Carlson's published test values,
their homogeneity, and scipy.special's implementation over many decades of arguments."""
import numpy as np
import pytest
from scipy import special

from reduced_model.elliptic import carlson_rd, carlson_rf, carlson_rg


@pytest.mark.parametrize("fn, args, value", [
    # Carlson (1995), Table of test values (13 digits given)
    (carlson_rf, (1.0, 2.0, 0.0), 1.3110287771461),
    (carlson_rf, (2.0, 3.0, 4.0), 0.58408284167715),
    (carlson_rd, (0.0, 2.0, 1.0), 1.7972103521034),
    (carlson_rd, (2.0, 3.0, 4.0), 0.16510527294261),
    (carlson_rg, (0.0, 16.0, 16.0), 3.1415926535898),   # = π
    (carlson_rg, (2.0, 3.0, 4.0), 1.7255030280692),
    (carlson_rg, (1.0, 1.0, 1.0), 1.0),                 # a sphere: area 4π
])
def test_published_values(fn, args, value):
    assert fn(*args) == pytest.approx(value, rel=2e-13)


def test_homogeneity():
    """R_F(λ·) = λ^(-1/2) R_F, R_D(λ·) = λ^(-3/2) R_D, R_G(λ·) = λ^(1/2) R_G."""
    x, y, z, lam = 0.3, 1.7, 4.1, 37.0
    assert carlson_rf(lam * x, lam * y, lam * z) == pytest.approx(lam ** -0.5 * carlson_rf(x, y, z), rel=1e-14)
    assert carlson_rd(lam * x, lam * y, lam * z) == pytest.approx(lam ** -1.5 * carlson_rd(x, y, z), rel=1e-14)
    assert carlson_rg(lam * x, lam * y, lam * z) == pytest.approx(lam ** 0.5 * carlson_rg(x, y, z), rel=1e-14)


def test_agrees_with_scipy_over_decades():
    rng = np.random.default_rng(3)
    x, y, z = 10.0 ** rng.uniform(-6, 6, size=(3, 4000))
    np.testing.assert_allclose(carlson_rf(x, y, z), special.elliprf(x, y, z), rtol=4e-15)
    np.testing.assert_allclose(carlson_rd(x, y, z), special.elliprd(x, y, z), rtol=4e-15)
    np.testing.assert_allclose(carlson_rg(x, y, z), special.elliprg(x, y, z), rtol=4e-15)
    # shapes broadcast, scalars stay scalars
    assert carlson_rd(x[:5, None], y[None, :3], 1.0).shape == (5, 3)
    assert isinstance(carlson_rd(1.0, 2.0, 3.0), float)
