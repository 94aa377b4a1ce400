"""The compiled L-BFGS minimizer (issue 14.1): known minima, the strong Wolfe line search,
the residual-force criterion, non-convergence, agreement with scipy's L-BFGS-B on the mesh,
and the --minimizer option of the CLI."""
import json

import numba
import numpy as np
import pytest

from mesh_sim.constraints import CentroidOnAxis, ConstraintSet, PullingForce
from mesh_sim.lbfgs import (BUDGET_EXHAUSTED, CONVERGED, _FG, _line_search_start, _line_search_step,
                            largest_block_norm, lbfgs_for, mesh_objective)
from mesh_sim.minimize import Objective, compiled_objective_data, minimize
from mesh_sim.global_holds import HeldConstraintSet
from mesh_sim.rest_state import build_rest_state
from mesh_sim.stretch import end_patches, stretch_force_control
from pipeline.cli import main


@numba.njit
def quadratic(x, data, grad_out):
    """0.5 (x − c)ᵀ A (x − c): minimum 0 at c."""
    a, c = data
    r = x - c
    g = a @ r
    grad_out[:] = g
    return 0.5 * (r @ g)


@numba.njit
def rosenbrock(x, data, grad_out):
    """Extended Rosenbrock Σ 100 (x_{i+1} − x_i²)² + (1 − x_i)²: minimum 0 at x = 1."""
    f = 0.0
    grad_out[:] = 0.0
    for i in range(x.shape[0] - 1):
        t = x[i + 1] - x[i] * x[i]
        f += 100.0 * t * t + (1.0 - x[i]) ** 2
        grad_out[i] += -400.0 * x[i] * t - 2.0 * (1.0 - x[i])
        grad_out[i + 1] += 200.0 * t
    return f


QUADRATIC_LBFGS = lbfgs_for(quadratic)
ROSENBROCK_LBFGS = lbfgs_for(rosenbrock)


def test_quadratic_minimum_is_found_to_the_gradient_bound():
    """For an SPD quadratic |x − c| ≤ |∇f| / λ_min: the stopping test on the gradient
    bounds the distance to the known minimizer c."""
    rng = np.random.default_rng(3)
    n = 60
    q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    eig = np.logspace(0, 3, n)                       # condition number 1e3
    a = (q * eig) @ q.T
    c = rng.normal(size=n)
    x = np.zeros(n)
    gtol = 1e-8
    status, f, n_eval, n_iter, _ = QUADRATIC_LBFGS(x, (a, c), gtol, 1, 10_000, 20, 4, 40)
    assert status == CONVERGED
    g = a @ (x - c)
    assert np.abs(g).max() <= gtol                    # the criterion it reports is the true one
    assert np.linalg.norm(x - c) <= np.linalg.norm(g) / eig.min() * (1 + 1e-6)
    assert np.linalg.norm(x - c) < 1e-7
    assert f == pytest.approx(0.0, abs=1e-14)
    assert n_iter < 400                               # CG-like in the number of distinct eigenvalues


@pytest.mark.parametrize("n", [2, 10])
def test_rosenbrock_minimum(n):
    x = np.full(n, -1.2)
    x[1::2] = 1.0
    status, f, n_eval, n_iter, _ = ROSENBROCK_LBFGS(x, (0.0,), 1e-9, 1, 20_000, 10, 4, 40)
    assert status == CONVERGED
    np.testing.assert_allclose(x, 1.0, atol=1e-8)
    assert f < 1e-16
    assert n_eval < 500


def test_line_search_step_satisfies_the_strong_wolfe_conditions():
    """Along steepest descent of Rosenbrock at (−1.2, 1), from a much too long first
    trial: the accepted step α has f(α) ≤ f(0) + 1e-3 α f'(0) and |f'(α)| ≤ 0.9 |f'(0)|."""
    x0 = np.array([-1.2, 1.0])
    g0 = np.empty(2)
    f0 = rosenbrock(x0, (0.0,), g0)
    d = -g0
    slope0 = g0 @ d
    st = np.zeros(15)
    stp = 1.0                                           # |d| ≈ 232: far past the minimum
    _line_search_start(stp, f0, slope0, st)
    g = np.empty(2)
    for _ in range(40):
        f = rosenbrock(x0 + stp * d, (0.0,), g)
        nxt, task = _line_search_step(stp, f, g @ d, st)
        if task != _FG:
            break
        stp = nxt
    assert task != _FG
    assert f <= f0 + 1e-3 * stp * slope0
    assert abs(g @ d) <= 0.9 * abs(slope0)


def test_largest_block_norm_is_the_largest_vertex_force():
    g = np.array([3.0, 4.0, 0.0, 1.0, 1.0, 1.0, 0.0, 0.0, -6.0])
    assert largest_block_norm(g, 3) == pytest.approx(6.0)
    assert largest_block_norm(np.array([1.0, np.nan, 0.0]), 3) != largest_block_norm(np.zeros(3), 3)


def test_non_convergence_is_reported_when_the_budget_runs_out():
    x = np.array([-1.2, 1.0])
    status, *_ = ROSENBROCK_LBFGS(x, (0.0,), 1e-12, 1, 8, 10, 4, 40)
    assert status == BUDGET_EXHAUSTED


@pytest.fixture(scope="module")
def rest():
    return build_rest_state(300)


def _pull(rest, force):
    a, b = end_patches(rest.vertices)
    return ConstraintSet([PullingForce(a, b, [1, 0, 0], force), CentroidOnAxis(a, [1, 0, 0]),
                          CentroidOnAxis(b, [1, 0, 0])])


def test_mesh_objective_is_the_objective_bit_for_bit(rest):
    """The compiled objective sums the same kernels in the same order as Objective."""
    cs = _pull(rest, 60.0)
    x = rest.vertices.reshape(-1) + 0.01 * np.sin(np.arange(3 * rest.n_vertices))
    e_ref, g_ref = Objective(rest.model, cs)(x.copy())
    g = np.empty_like(x)
    e = mesh_objective(x, compiled_objective_data(rest.model, cs), g)
    assert e == e_ref
    assert np.array_equal(g, g_ref)


@pytest.mark.parametrize("tol", [1e-3, 1e-5])
def test_residual_force_criterion_is_honoured(rest, tol):
    """The largest residual force per vertex, recomputed independently, is below the tolerance."""
    res = minimize(rest.model, rest.vertices, _pull(rest, 80.0), force_tol_pN=tol, adjacency=rest.adjacency)
    assert res.converged and res.extra["method"] == "lbfgs"
    forces = Objective(rest.model, _pull(rest, 80.0)).residual_forces(res.x)
    assert forces.max() <= tol
    assert res.max_residual_force_pN == pytest.approx(forces.max())


@pytest.mark.parametrize("tol, length_um, relative_F", [(1e-3, 2e-3, 2e-4), (1e-5, 5e-5, 3e-6)])
def test_stretch_curve_matches_scipy(rest, tol, length_um, relative_F):
    """Both minimizers reach the same equilibria of the stretch protocol (spec 2.3), and
    the closer the tighter the force tolerance: the remaining difference is the one the
    soft (bending) modes allow at that residual force. Measured at N = 300, 40 and 80 pN:
    |ΔL| ≤ 6.6e-4 μm, |ΔF|/F ≤ 5e-5 at 1e-3 pN; ≤ 8e-6 μm, ≤ 7e-7 at 1e-5 pN."""
    curves = {m: stretch_force_control(rest, [40.0, 80.0], method=m, force_tol_pN=tol)
              for m in ("lbfgs", "scipy")}
    for a, b in zip(curves["lbfgs"].states, curves["scipy"].states):
        assert a.record["converged"] and b.record["converged"]
        for key in ("L1_um", "L2_um", "L3_um"):
            assert a.record[key] == pytest.approx(b.record[key], abs=length_um), key
        assert a.record["free_energy_pNum"] == pytest.approx(b.record["free_energy_pNum"], rel=relative_F)


def test_rest_state_matches_scipy():
    """The relaxed rest state (two relaxations from the same mesh) by either minimizer:
    the same free energy and extents within what the force tolerance (1e-3 pN) allows
    (measured: ΔF/F = 3.4e-6, |ΔL| ≤ 1.4e-4 μm), far below the mesh's own error
    (docs/accuracy.md)."""
    a = build_rest_state(300, method="lbfgs")
    b = build_rest_state(300, method="scipy")
    fa = a.model.terms(a.vertices)["free_energy"]
    fb = b.model.terms(b.vertices)["free_energy"]
    assert fa == pytest.approx(fb, rel=2e-5)
    np.testing.assert_allclose(np.ptp(a.vertices, axis=0), np.ptp(b.vertices, axis=0), atol=1e-3)


def test_python_terms_fall_back_to_scipy(rest):
    """A constraint set with NumPy terms of its own (the global holds) is minimized by scipy."""
    held = HeldConstraintSet(list(_pull(rest, 20.0)), orientation_stiffness=10.0)
    res = minimize(rest.model, rest.vertices, held, adjacency=rest.adjacency, method="lbfgs")
    assert res.extra["method"] == "scipy"
    plain = HeldConstraintSet(list(_pull(rest, 20.0)))
    assert minimize(rest.model, rest.vertices, plain, adjacency=rest.adjacency,
                    max_evaluations=5).extra["method"] == "lbfgs"


def test_bad_method_is_refused(rest):
    with pytest.raises(ValueError, match="method='newton': accepted lbfgs, scipy"):
        minimize(rest.model, rest.vertices, method="newton")


def test_stretch_with_the_scipy_minimizer(capsys, monkeypatch):
    """--minimizer scipy reaches every minimization (rest state and stretch) and works."""
    import mesh_sim.rest_state
    import mesh_sim.stretch

    ran = []

    def recording(*args, **kwargs):
        res = minimize(*args, **kwargs)
        ran.append(res.extra["method"])
        return res

    monkeypatch.setattr(mesh_sim.stretch, "minimize", recording)
    monkeypatch.setattr(mesh_sim.rest_state, "minimize", recording)
    code = main(["stretch", "--forces", "0,30", "--vertices", "300", "--minimizer", "scipy", "--json"])
    out = capsys.readouterr()
    assert code == 0, out.err
    states = json.loads(out.out)["states"]
    assert [s["converged"] for s in states] == [True, True]
    assert states[1]["L1_um"] > states[0]["L1_um"] + 0.5
    assert len(ran) >= 4 and set(ran) == {"scipy"}


@pytest.mark.parametrize("command", [["stretch", "--forces", "10"], ["calibrate"]])
def test_bad_minimizer_is_one_line_with_status_2(command, capsys):
    assert main(command + ["--minimizer", "newton"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "--minimizer" in err and "newton" in err
    assert "lbfgs" in err and "scipy" in err
