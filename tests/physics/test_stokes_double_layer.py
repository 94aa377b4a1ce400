"""mesh_sim.stokes_double (λ ≠ 1, model.md §3.1b) against closed forms on a sphere of radius R:
the principal value ∮ T·n dS = −4π I (the identity the regularisation subtracts), rigid
translation u = 2Rf/(3η0) and rotation u = Ω × x for every λ (a rigid interior has no
viscous stress), with the first-order convergence fitted over N; and the capsule's Taylor
parameter independent of λ at leading order (Barthès-Biesel & Rallison 1981); and the λ-dependent
rigid-particle limit: a soft spheroid capsule that tank-treads at λ = 1 tumbles with Jeffery's
period as λ → ∞, its departure falling as 1/λ (docs/flow.md §3)."""
import math

import numpy as np
import pytest

from mesh_sim import flow_checks as fc
from mesh_sim.mesh import sphere_mesh
from mesh_sim.stokes import vertex_areas_normals
from mesh_sim.stokes_double import ViscousContrastFlow, make_flow
from mesh_sim.stokes import StokesFlow

R, ETA = 1.5, 0.01
NS = np.array([162, 642, 2562])


def _sphere(n):
    m = sphere_mesh(n, R)
    area, normal = np.zeros(n), np.zeros((n, 3))
    vertex_areas_normals(m.vertices, m.faces, area, normal)
    return m, area, normal


def _order(errs):
    return -2.0 * np.polyfit(np.log(NS), np.log(errs), 1)[0]


def test_the_double_layer_identity_converges():
    """Σ_j A_j T(x_j − x_0)·n_j → −4π I at a vertex (the unsubtracted sum), error O(h)."""
    errs = []
    for n in NS:
        m, area, normal = _sphere(n)
        r = m.vertices - m.vertices[0]
        r2 = np.einsum("ij,ij->i", r, r)
        r2[0] = np.inf
        w = -6.0 * np.einsum("ij,ij->i", r, normal) / r2 ** 2.5 * area
        tensor = np.einsum("j,ja,jb->ab", w, r, r)
        errs.append(np.abs(tensor / (-4 * math.pi) - np.eye(3)).max())
    assert errs[-1] < 0.05 and _order(errs) == pytest.approx(1.0, abs=0.25)


@pytest.mark.parametrize("lam", [0.2, 5.0])
def test_rigid_motions_are_independent_of_lambda(lam):
    e_t, e_r = [], []
    omega = np.array([0.3, 0.0, 1.0])
    for n in NS:
        m, area, _ = _sphere(n)
        flow = ViscousContrastFlow(m.faces, ETA, 0.0, lam)
        f = np.array([1.0, 0.0, 0.0])
        u = flow.disturbance(m.vertices, area[:, None] * f)
        e_t.append(np.abs(u - 2 * R * f / (3 * ETA)).max() / (2 * R / (3 * ETA)))
        assert flow.last_iterations <= 20 and flow.last_residual < 1e-7
        u = flow.disturbance(m.vertices, area[:, None] * 3 * ETA * np.cross(omega, m.vertices) / R)
        e_r.append(np.abs(u - np.cross(omega, m.vertices)).max() / (np.linalg.norm(omega) * R))
    # measured (λ = 0.2 / 5): translation 4.0e-2 … 7.3e-3 / 3.0e-2 … 4.0e-3
    assert e_t[-1] < 0.01 and e_r[-1] < 0.015
    assert _order(e_t) > 1.0 and _order(e_r) > 0.9


def test_make_flow_picks_the_explicit_single_layer_at_lambda_1():
    m, _, _ = _sphere(162)
    assert isinstance(make_flow(m.faces, ETA, 1.0, 1.0), StokesFlow)
    assert isinstance(make_flow(m.faces, ETA, 1.0, 2.0), ViscousContrastFlow)
    with pytest.raises(ValueError, match="viscosity_ratio"):
        ViscousContrastFlow(m.faces, ETA, 1.0, -1.0)


def test_taylor_parameter_does_not_depend_on_lambda():
    """D/Ca = 2.062 (λ = 1), 2.044 (λ = 3), 2.065 (λ = 0.5) at N = 162, Ca = 0.02 (measured);
    the inclination does depend on λ at O(Ca): 42.6°, 40.7°, 43.1°."""
    d1 = fc.taylor_deformation(162, 0.02)
    d3 = fc.taylor_deformation(162, 0.02, viscosity_ratio=3.0)
    assert d3["report"]["status"] == "ok"
    assert d3["taylor"] == pytest.approx(d1["taylor"], rel=0.03)
    assert d3["inclination"] < d1["inclination"]


def _assert_rigid_limit(r, err_last, limit):
    lam1 = r["lambda_one"]
    # λ = 1: the soft capsule (Ca = 1) tank-treads: θ never reaches −π/2, the membrane turns
    assert lam1["report"]["status"] == "ok"
    assert math.isnan(lam1["quarter_period_strain"]) and lam1["theta_min"] > -0.05
    assert lam1["phi_end"] < -1.0
    assert all(run["report"]["status"] == "ok" for run in r["runs"])
    err = r["relative_errors"]
    # large λ: Jeffery's quarter period (π/2)(r + 1/r), approached from above
    assert np.all(err > 0) and np.all(np.diff(err) < 0)
    assert err[1] < 0.04 and err[-1] < err_last                   # λ = 100, 400
    assert r["order"] == pytest.approx(1.0, abs=0.1)               # err(λ) − err(2λ) ∝ 1/λ
    assert abs(r["limit"]) < limit                                 # the residue at λ = ∞


def test_soft_capsule_tumbles_as_a_rigid_spheroid_as_lambda_grows():
    """N = 162, r = 2, Ca = 1, λ = 50, 100, 200, 400 (measured): quarter period +5.55 %,
    +2.97 %, +1.71 %, +1.08 % from Jeffery's 3.927; order of the differences 1.02; the fit
    err = 0.43 % + 2.55/λ. At λ = 1 the same capsule tank-treads: θ stays ≥ 0 and the membrane
    phase φ turns by −1.38 rad within the run (strain 4.2)."""
    _assert_rigid_limit(fc.rigid_limit_jeffery(162), err_last=0.015, limit=0.01)


@pytest.mark.slow
def test_soft_capsule_rigid_limit_at_642_vertices():
    """N = 642 (measured): +5.11 %, +2.58 %, +1.33 %, +0.71 %; order 1.02; err = 0.07 % + 2.51/λ
    (the residue at λ = ∞ falls with N, the 1/λ coefficient does not)."""
    _assert_rigid_limit(fc.rigid_limit_jeffery(642), err_last=0.01, limit=0.003)
