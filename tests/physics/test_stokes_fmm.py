"""mesh_sim.stokes_fmm: the single layer of eqs. 3.2–3.3 by fmm3dpy's Stokes FMM agrees with the
direct sum to the FMM's requested precision (the self patch is the same exact disc term), it
keeps the direct sum's closed-form error on a translating sphere (u = 2Rf/3η), and without
fmm3dpy every call is the direct sum. Skipped where fmm3dpy (the optional extra "fmm") is
not installed."""
import numpy as np
import pytest

from mesh_sim import stokes_fmm
from mesh_sim.mesh import sphere_mesh
from mesh_sim.stokes import StokesFlow, stokeslet_sum_serial, vertex_areas_normals
from mesh_sim.stokes_double import make_flow

pytest.importorskip("fmm3dpy")

R, ETA = 3.28, 0.01


def _sphere(n):
    m = sphere_mesh(n, R)
    area, normal = np.zeros(n), np.zeros((n, 3))
    vertex_areas_normals(m.vertices, m.faces, area, normal)
    return m, area, normal


@pytest.fixture(scope="module")
def case():
    m, area, normal = _sphere(2562)
    f = np.random.default_rng(1).standard_normal((2562, 3))
    direct = np.empty((2562, 3))
    stokeslet_sum_serial(m.vertices, f, area, normal, 0.7, direct)
    return m, area, normal, f, direct


@pytest.mark.parametrize("eps", [1e-4, 1e-6, 1e-8])
def test_fmm_agrees_with_the_direct_sum_to_its_precision(case, eps):
    """Measured at N = 2562 (random forces): 1.2·10⁻⁶, 6.1·10⁻⁷, 1.5·10⁻¹⁴ of max |u| at
    eps = 10⁻⁴, 10⁻⁶, 10⁻⁸ (at 10⁻⁸ the expansions are long enough that this small tree
    sums nearly everything directly)."""
    m, area, normal, f, direct = case
    out = np.empty_like(direct)
    stokes_fmm.stokeslet_sum_fmm(m.vertices, f, area, normal, 0.7, out, eps)
    err = np.abs(out - direct).max() / np.abs(direct).max()
    assert err < eps


def test_loose_fmm_is_an_approximation_not_the_direct_sum(case):
    """At eps = 10⁻⁴ the FMM differs measurably from the direct sum (it does use expansions),
    and its error is far above that at eps = 10⁻⁸."""
    m, area, normal, f, direct = case
    errs = []
    for eps in (1e-4, 1e-8):
        out = np.empty_like(direct)
        stokes_fmm.stokeslet_sum_fmm(m.vertices, f, area, normal, 0.7, out, eps)
        errs.append(np.abs(out - direct).max() / np.abs(direct).max())
    assert errs[0] > 1e-8 and errs[0] > 100 * errs[1]


def test_fmm_keeps_the_translating_sphere_closed_form():
    """A uniform traction f on a sphere: u = 2Rf/(3η) (the direct sum's first-order error,
    3.45·10⁻³ at N = 2562, docs/flow.md §7.1); the FMM single layer gives the same error
    (measured: the two errors agree to 2·10⁻⁶ relative at the default eps = 10⁻⁶)."""
    n = 2562
    m, area, normal = _sphere(n)
    f = np.array([0.3, -1.0, 0.5])
    exact = 2.0 * R * f / (3.0 * ETA)
    errs = []
    for fmm_from in (n + 1, 0):
        flow = StokesFlow(m.faces, ETA, summation=lambda *a, k=fmm_from: stokes_fmm.single_layer_sum(*a, fmm_from=k))
        u = flow.disturbance(m.vertices, area[:, None] * f)
        errs.append(np.abs(u - exact).max() / np.linalg.norm(exact))
    assert errs[0] < 5e-3
    assert errs[1] == pytest.approx(errs[0], rel=1e-4)


def test_dispatch_by_size_and_without_fmm3dpy(case, monkeypatch):
    """Below FMM_FROM (and without fmm3dpy at any N) single_layer_sum is the direct sum,
    bit for bit; make_flow's flows use it."""
    m, area, normal, f, direct = case
    out = np.empty_like(direct)
    stokes_fmm.single_layer_sum(m.vertices, f, area, normal, 0.7, out)
    assert len(direct) < stokes_fmm.FMM_FROM and np.array_equal(out, direct)
    assert make_flow(m.faces, ETA).summation is stokes_fmm.single_layer_sum
    assert make_flow(m.faces, ETA, 1.0, 3.0)._single.summation is stokes_fmm.single_layer_sum
    monkeypatch.setattr(stokes_fmm, "_fmm3d", None)
    assert not stokes_fmm.fmm_available()
    stokes_fmm.single_layer_sum(m.vertices, f, area, normal, 0.7, out, fmm_from=0)
    assert np.array_equal(out, direct)
    with pytest.raises(ImportError, match="fmm3dpy"):
        stokes_fmm.stokeslet_sum_fmm(m.vertices, f, area, normal, 0.7, out)
