"""Optical-tweezers stretching at phi = 0 (spec 2.3), validated against Mills et al. 2004."""
import numpy as np
import pytest

from mesh_sim.constraints import centroid
from mesh_sim.rest_state import build_rest_state
from mesh_sim.stretch import (end_patches, shape_measures, stretch_displacement_control,
                              stretch_force_control)
from mesh_sim.validation import run_mills_validation


@pytest.fixture(scope="module")
def rest():
    return build_rest_state(578)


@pytest.fixture(scope="module")
def mills(rest):
    return run_mills_validation(rest)


def test_default_patches_are_bead_contacts(rest):
    a, b = end_patches(rest.vertices)
    n = rest.n_vertices
    assert 0.01 * n < len(a) < 0.05 * n and 0.01 * n < len(b) < 0.05 * n  # "a few percent"
    assert rest.vertices[a, 0].min() > 0.8 * rest.vertices[:, 0].max()
    assert rest.vertices[b, 0].max() < 0.8 * rest.vertices[:, 0].min()


def test_mills_axial_diameter_within_bounds(mills):
    curve, report = mills
    assert report["all_converged"]
    for name in ("primary", "alt"):
        da = report[name]["DA"]
        assert da["all_inside"], f"{name}: D_A outside bounds: {da['inside']}"
        assert da["rms_deviation_um"] < 0.8
    print({n: (report[n]["DA"]["rms_deviation_um"], report[n]["DT"]["rms_deviation_um"])
           for n in ("primary", "alt")})


def test_mills_transverse_diameter_trend_and_ends(mills):
    """D_T = L3 falls monotonically and lies inside the primary bounds at rest, at 16 pN
    and from 130 pN on; in between it runs along the upper bound (next test)."""
    curve, report = mills
    dt = report["primary"]["DT"]
    for f, inside in zip(report["primary"]["forces_pN"], dt["inside"]):
        if f <= 16.0 or f >= 130.0:
            assert inside, f"D_T outside the primary bounds at {f} pN"
    L3 = curve.column("L3_um")
    assert np.all(np.diff(L3) < 1e-3)  # the cell narrows as it is pulled (1e-3: forces 0.013 pN apart)
    assert L3[-1] < 0.65 * L3[0]


@pytest.mark.xfail(strict=True, reason="D_T = L3 of the default model lies up to ~0.2 um above the "
                                       "primary upper bound between 19 and 110 pN (docs/mesh.md)")
def test_mills_transverse_diameter_within_bounds(mills):
    curve, report = mills
    assert report["primary"]["DT"]["all_inside"]


def test_stretched_states_are_valid(mills):
    curve, report = mills
    for rec in curve.records():
        assert rec["converged"]
        assert abs(rec["area_rel_dev"]) < 1e-3 and abs(rec["volume_rel_dev"]) < 1e-3
        assert rec["convergence"]["n_folded_edges"] == 0
    L1 = curve.column("L1_um")
    assert np.all(np.diff(L1) > 0)
    # the force acts on the separation of the patch centroids, not on L1: they differ
    diff = curve.column("L1_um") - curve.column("separation_um")
    assert np.all(diff > 0) and diff.max() < 1.5


def test_zero_force_state_is_the_rest_state(rest, mills):
    curve, _ = mills
    rec = curve.records()[0]
    assert rec["force_pN"] == 0.0
    ref = shape_measures(rest.vertices)
    # holding the patch centroids on the x1 axis only tilts the rest state (by < 1 deg:
    # the discrete patches' centroids are not exactly level), which shows in L2 alone
    for k in ("L1_um", "L3_um"):
        assert rec[k] == pytest.approx(ref[k], abs=0.01)
    assert rec["L2_um"] == pytest.approx(ref["L2_um"], abs=0.1)
    assert abs(rec["alpha13"]) < 1e-3
    assert rec["max_holding_force_pN"] < 0.1


def test_elastic_energy_equals_work_of_the_force(rest):
    """At equilibrium dE_stored/dd = f: the stored energy (free energy plus penalties and
    holding restraints) grows by the work W = ∫ f dd of the force on the patch separation,
    computed as f d − ∫ d df (Simpson on the force grid)."""
    from scipy.integrate import cumulative_simpson

    forces = np.linspace(0.0, 100.0, 21)
    curve = stretch_force_control(rest, forces)
    d = curve.column("separation_um")
    stored = np.array([r["free_energy_pNum"] + r["global_area_energy_pNum"] + r["volume_energy_pNum"]
                       + r["constraint_energy_pNum"] + r["force_pN"] * r["separation_um"]
                       for r in curve.records()])  # constraint energy includes the work term −f d
    work = forces * d - forces[0] * d[0] - cumulative_simpson(d, x=forces, initial=0.0)
    assert stored[-1] - stored[0] == pytest.approx(work[-1], rel=0.005)
    assert np.allclose(stored - stored[0], work, rtol=0.02, atol=0.05)


def test_force_and_displacement_control_agree(rest):
    fc = stretch_force_control(rest, [60.0]).states[0].record
    dc = stretch_displacement_control(rest, [fc["separation_um"]]).states[0].record
    assert dc["converged"]
    assert dc["force_pN"] == pytest.approx(60.0, rel=0.01)
    for k in ("L1_um", "L2_um", "L3_um"):
        assert dc[k] == pytest.approx(fc[k], abs=0.01)


def test_compression_in_displacement_control_stays_on_axis(rest):
    a, b = end_patches(rest.vertices)
    d_rest = (centroid(rest.vertices, a) - centroid(rest.vertices, b))[0]
    curve = stretch_displacement_control(rest, [d_rest - 1.5, d_rest - 3.0, d_rest - 3.5])
    forces = curve.column("force_pN")
    assert np.all(forces < 0)  # compressive
    for k, rec in enumerate(curve.records()):
        assert abs(rec["area_rel_dev"]) < 1e-3 and abs(rec["volume_rel_dev"]) < 1e-3
        on_axis = [c for c in rec["constraints"] if c["name"].startswith("on_axis")]
        assert all(c["residual_um"] < 1e-4 for c in on_axis)
        assert abs(rec["separation_residual_um"]) < 1e-2
        conv = rec["convergence"]
        if k < 2:  # down to 3 um below the rest separation the mesh stays valid
            assert rec["converged"], conv["status"]
        else:  # beyond, it may crease: then it must say so
            assert rec["converged"] or (conv["folded"] and "fold" in conv["status"])
    L1 = curve.column("L1_um")
    assert np.all(np.diff(L1) < 0)
    # a compressed disc bulges out of its plane: it does not just tilt
    assert curve.records()[1]["L2_um"] > rest.quality()["L2_um"] + 1.0


def test_extreme_forces_are_valid_or_reported_as_folded(rest):
    curve = stretch_force_control(rest, [200.0, 300.0, 400.0, 500.0])
    for rec in curve.records():
        conv = rec["convergence"]
        assert abs(rec["area_rel_dev"]) < 1e-3 and abs(rec["volume_rel_dev"]) < 1e-3
        bad_geometry = conv["n_folded_edges"] > 0 or conv["min_angle_deg"] < 5.0
        assert conv["folded"] == bad_geometry
        if bad_geometry:
            assert not rec["converged"]
            assert "fold" in conv["status"] or "angle" in conv["status"]
        else:
            assert rec["converged"], conv["status"]
    assert curve.records()[0]["converged"]  # 200 pN is a valid state


def test_without_local_area_term_the_network_collapses_and_is_flagged(rest):
    """Spec 2.2: with bonds, bending and the global penalties alone a triangle collapses
    at roughly 90-100 pN; the local term keeps it valid to 200 pN."""
    off = rest.with_model(local_area=False)
    curve = stretch_force_control(off, [60.0, 80.0, 100.0, 120.0])
    ok = [r["converged"] for r in curve.records()]
    assert ok[0] and not ok[-1]
    assert any("angle" in r["convergence"]["status"] or "fold" in r["convergence"]["status"]
               for r in curve.records())
    on = stretch_force_control(rest, [120.0]).records()[0]
    assert on["converged"] and on["convergence"]["min_angle_deg"] > 15


def test_local_area_term_changes_the_stretch_response_little(rest):
    on = stretch_force_control(rest, [30.0, 60.0]).records()
    off = stretch_force_control(rest.with_model(local_area=False), [30.0, 60.0]).records()
    for a, b in zip(on, off):
        assert b["L1_um"] == pytest.approx(a["L1_um"], rel=0.02)
        assert b["L3_um"] == pytest.approx(a["L3_um"], rel=0.02)
        assert b["free_energy_pNum"] == pytest.approx(a["free_energy_pNum"], rel=0.10)


@pytest.mark.slow
def test_stretch_response_is_resolution_independent():
    """N = 578 ... 5000: the stretched shape at 20, 100, 200 pN does not depend on the
    resolution beyond the discreteness of the bead-contact patches (measured: L1 within
    0.7 %, L3 within 5 %)."""
    L1, L3, a12 = [], [], []
    for n in (578, 1200, 2400, 5000):
        rest = build_rest_state(n)
        q = rest.quality()
        assert q["n_obtuse"] == 0 and q["min_angle_deg"] > 40
        recs = stretch_force_control(rest, [20.0, 100.0, 200.0]).records()
        assert all(r["converged"] for r in recs)
        L1.append([r["L1_um"] for r in recs])
        L3.append([r["L3_um"] for r in recs])
        a12.append(q["alpha12"])
    L1, L3 = np.array(L1), np.array(L3)
    assert np.all(L1.max(axis=0) / L1.min(axis=0) - 1 < 0.015)
    assert np.all(L3.max(axis=0) / L3.min(axis=0) - 1 < 0.07)
    assert max(a12) - min(a12) < 0.01


@pytest.mark.slow
def test_large_meshes_keep_their_quality():
    from mesh_sim.mesh import biconcave_mesh, quality_report

    q = quality_report(biconcave_mesh(10000), None, None)
    assert q["n_vertices"] == 10000 and q["watertight"]
    assert q["min_angle_deg"] > 40 and q["max_angle_deg"] < 95
