"""The Chebyshev interpolants behind the population surrogate (issue 12): exact on the
polynomials they span, nested under refinement, convergent on smooth functions; and, as a
slow study, the surrogate of the transition searches against direct searches."""
import numpy as np
import pytest

from pipeline.experiments.surrogate import SparseChebyshev, TensorChebyshev

LO, HI = np.array([0.0, -1.0, 0.5]), np.array([1.0, 1.0, 2.0])
POINTS = np.random.default_rng(0).uniform(LO, HI, (300, 3))


def _fit(grid, f):
    return {k: f(grid.point(k)) for k in grid.keys()}


def test_a_tensor_grid_is_exact_for_polynomials_of_its_degree():
    grid = TensorChebyshev(LO, HI, [3, 4, 2])

    def f(p):
        return 1 + p[..., 0] ** 2 - 2 * p[..., 0] * p[..., 1] ** 3 + 0.5 * p[..., 2] * p[..., 1]

    values = grid.grid_values(_fit(grid, f))
    np.testing.assert_allclose(grid(values, POINTS), f(POINTS), atol=1e-12)


def test_a_sparse_grid_is_exact_for_sums_of_one_and_two_dimensional_terms():
    """Level 2: degree 4 along each axis and degree 2 × 2 in each pair."""
    grid = SparseChebyshev(LO, HI, [2, 2, 2])
    assert grid.size == 25

    def f(p):
        x, y, z = p[..., 0], p[..., 1], p[..., 2]
        return x ** 4 - y ** 3 + z ** 4 + x * y + (y * z) ** 2

    np.testing.assert_allclose(grid(_fit(grid, f), POINTS), f(POINTS), atol=1e-11)


def test_refinement_keeps_every_node_and_converges_on_a_smooth_function():
    def f(p):
        return np.exp(0.8 * p[..., 0]) * np.cos(p[..., 1]) / (1 + 0.3 * p[..., 2])

    coarse = SparseChebyshev(LO, HI, [2, 2, 2])
    errors = []
    for grid in (coarse, coarse.refined_all(), coarse.refined_all().refined_all()):
        assert set(coarse.keys()) <= set(grid.keys())
        errors.append(np.max(np.abs(grid(_fit(grid, f), POINTS) - f(POINTS))))
    assert errors[0] > 10 * errors[1] > 100 * errors[2]
    assert coarse.coarser().size == 7 and set(coarse.coarser().keys()) <= set(coarse.keys())


@pytest.mark.slow
def test_the_population_surrogate_agrees_with_direct_searches():
    """The default spread at η0 = 50 mPa·s: the 25-node surrogate against 12 cells searched
    directly, to within 10 tol (≈ 1 min on two cores)."""
    from pipeline.experiments.cell import CellParameters
    from pipeline.experiments.population import DEFAULT_SPREAD, population_thresholds, sample_population
    from reduced_model.coefficients import FIXED_FITS

    pop = sample_population(CellParameters(), DEFAULT_SPREAD, 300, "lognormal", seed=2)
    res = population_thresholds(FIXED_FITS, 50.0, pop, tol=1e-5, check_samples=11)
    s = res["surrogate"]
    assert s["method"] == {"TB": "surrogate", "TT": "surrogate"} and s["checked_samples"] == 12
    for kind in ("TB", "TT"):
        assert s["max_abs_error_checked"][kind] <= 10 * 1e-5
        assert max(s["surrogate_relative_error_checked"][kind]) < 0.01
