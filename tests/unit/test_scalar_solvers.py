"""The vendored Brent routines (reduced_model.scalar_solvers) evaluate the same points and
return the same numbers as SciPy's brentq and bounded minimize_scalar, bit for bit, and
honour their tolerances against known roots and minima."""
import math

import pytest

from reduced_model.scalar_solvers import bounded_minimum, brent_root

optimize = pytest.importorskip("scipy.optimize")

ROOTS = [  # f, a, b, root
    (lambda x: x ** 3 - 2 * x - 5, 2.0, 3.0, 2.0945514815423265),        # Newton's (Wallis's) cubic
    (lambda x: math.cos(x) - x, 0.0, 1.0, 0.7390851332151607),           # the Dottie number
    (lambda x: math.exp(x) - 2.0, -1.0, 3.0, math.log(2.0)),
    (lambda x: (x - 1.0) ** 5, 0.2, 3.7, 1.0),                           # flat, odd multiplicity
    (lambda x: math.atan(50 * (x - 0.3)), -4.0, 9.0, 0.3),               # steep
    (lambda x: x, -1.0, 1.0, 0.0),
]


def recording(f, calls):
    def g(x):
        calls.append(x)
        return f(x)
    return g


@pytest.mark.parametrize("f, a, b, root", ROOTS)
@pytest.mark.parametrize("xtol", [1e-4, 1e-10, 2e-12])
def test_root_same_as_scipy_and_within_tolerance(f, a, b, root, xtol):
    mine, theirs = [], []

    def outcome(solver, calls):
        try:
            return solver(recording(f, calls), a, b, xtol=xtol)
        except RuntimeError:      # (x − 1)⁵ at 2e-12: Brent's steps stall, in both
            return "no convergence"

    x, y = outcome(brent_root, mine), outcome(optimize.brentq, theirs)
    assert x == y and mine == theirs                    # same iterates, same answer
    if x != "no convergence":
        assert abs(x - root) <= 2 * (xtol + 4 * 2.22e-16 * abs(root)) + 1e-15


def test_root_errors_as_scipy():
    with pytest.raises(ValueError, match="different signs"):
        brent_root(lambda x: x * x + 1, -1.0, 1.0)
    with pytest.raises(RuntimeError, match="Failed to converge after 3 iterations"):
        brent_root(lambda x: math.cos(x) - x, 0.0, 1.0, xtol=1e-14, maxiter=3)
    with pytest.raises(ValueError, match="xtol"):
        brent_root(lambda x: x, -1.0, 1.0, xtol=0.0)


MINIMA = [  # f, lo, hi, argmin
    (lambda x: (x - 0.3) ** 2 + 1.0, -2.0, 2.0, 0.3),
    (lambda x: -math.sin(x), 0.0, 3.0, math.pi / 2),
    (lambda x: abs(x - 1.25), 0.0, 4.0, 1.25),                         # a kink: golden steps
    (lambda x: math.cosh(x - 2.0), -1.0, 2.5, 2.0),
    (lambda x: x, 0.0, 1.0, 0.0),                                      # at the bound
]


@pytest.mark.parametrize("f, lo, hi, argmin", MINIMA)
@pytest.mark.parametrize("xatol", [1e-3, 1e-8])
def test_minimum_same_as_scipy_and_within_tolerance(f, lo, hi, argmin, xatol):
    mine, theirs = [], []
    m = bounded_minimum(recording(f, mine), lo, hi, xatol=xatol)
    s = optimize.minimize_scalar(recording(f, theirs), bounds=(lo, hi), method="bounded",
                                 options={"xatol": xatol})
    assert m.x == float(s.x) and m.fun == float(s.fun) and m.nfev == s.nfev and mine == theirs
    assert m.success and abs(m.x - argmin) < 10 * xatol + 1e-7


def test_minimum_reports_exhausted_evaluations():
    m = bounded_minimum(lambda x: (x - 0.3) ** 2, -2.0, 2.0, xatol=1e-12, maxiter=4)
    assert not m.success and m.nfev == 4
