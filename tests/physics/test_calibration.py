"""The calibration (spec 2.5, issue 4): free energies of both families, the work theorem,
the fits against the fixed fits, the potentials file, and the dynamics with the
calibrated coefficients against the fixed-fit ones.

One calibration at the default resolution N = 578 (≈ 10–15 s) is shared by the module;
the resolution study runs with --full."""
import math
from pathlib import Path

import numpy as np
import pytest

from pipeline.calibration import calibrate, fixed_fit_barrier
from pipeline.comparison import compare
from pipeline.potentials_file import read_potentials, write_potentials
from reduced_model.coefficients import FIXED_FITS
from reduced_model.shape_factors import ellipsoid_factors_from_alphas

SHIPPED = Path(__file__).resolve().parents[2] / "data" / "calibration_N578.h5"


@pytest.fixture(scope="module")
def cal():
    return calibrate(578, progress=False)


@pytest.fixture(scope="module")
def dynamics(cal):
    sets = {"calibrated": cal.coefficient_set("calibrated"), "fixed_fits": FIXED_FITS}
    return compare(sets, eta_in=0.5, potential="F0", shear_rates=[0.1], tol=1e-3)


def paths(cal, family):
    """{path id: row indices in protocol order} of one family."""
    e = cal.equilibria[family]
    out = {}
    for i, p in enumerate(e["path"]):
        out.setdefault(int(p), []).append(i)
    return out


# --- every equilibrium checked ----------------------------------------------------------
@pytest.mark.parametrize("family, phase", [("phi0", 0.0), ("phi90", math.pi / 2)])
def test_every_fitted_state_passes_the_spec_checks(cal, family, phase):
    """Spec 2.4: thin axis on x2 (or a round x1–x2 section), pulled patches at the x1
    extremes, no folded triangles, converged to 1e-3 pN, area and volume held to 1e-3,
    holding forces at the pN level, material phase intact."""
    e = cal.equilibria[family]
    fitted = e["fitted"]
    assert fitted.sum() >= 8
    assert np.all(e["valid"][fitted]) and np.all(e["converged"][fitted])
    assert np.all(np.isin(e["thin_axis"][fitted], [0, 1]))
    assert np.all(e["n_folded_edges"][fitted] == 0)
    assert np.all(e["min_angle_deg"][fitted] >= 5.0)
    assert np.all(e["max_residual_force_pN"][fitted] <= 1e-3)
    assert np.all(np.abs(e["area_rel_dev"][fitted]) < 1e-3)
    assert np.all(np.abs(e["volume_rel_dev"][fitted]) < 1e-3)
    assert np.all(e["max_holding_force_pN"][fitted] < 5.0)
    assert np.all(e["pulled_gap_plus_um"][fitted] <= 0.1) and np.all(e["pulled_gap_minus_um"][fitted] <= 0.1)
    dphase = np.angle(np.exp(1j * (e["material_phase_rad"][fitted] - phase)))
    assert np.all(np.abs(dphase) < math.pi / 4)


def test_failed_states_are_reported_and_kept_out_of_the_fits(cal):
    """States that flip their thin axis to x1, fold, or push a patch into the body are
    stored with their reasons and never fitted; every protocol that stopped early stopped
    at such a state."""
    for family in ("phi0", "phi90"):
        e = cal.equilibria[family]
        bad = ~e["valid"]
        assert not np.any(e["fitted"] & bad)
        assert np.all([len(r) > 0 for r in e["reasons"][bad]])
        assert not np.any(e["fitted"] & (e["thin_axis"] == 2))
    reach = cal.parameters["summary"]["reach"]["phi90"]["phi90_compression"]
    # compression of the quarter turn below its zero-force α13 ends in a flip (spec 2.4)
    assert "first_invalid_reasons" in reach and "flipped" in reach["first_invalid_reasons"]
    assert reach["first_invalid_alpha13"] < cal.parameters["summary"]["quarter_turn_zero_force"]["alpha13"]


# --- energies ---------------------------------------------------------------------------
def test_zero_force_barrier_within_a_factor_two_of_the_fixed_fits(cal):
    """The primary check of the quarter turn (spec 2.5): its zero-force energy above rest
    against the minimum of F1 + F2 of the fixed fits (≈ 0.16 μR0² at α13 ≈ −0.10)."""
    a = np.linspace(-0.3, 0.3, 60001)
    fixed = FIXED_FITS.F1(a) + FIXED_FITS.F2(a)
    F_fixed, a_fixed = fixed.min(), a[np.argmin(fixed)]
    assert fixed_fit_barrier()[1] == pytest.approx(F_fixed, rel=1e-6)
    z = cal.parameters["summary"]["quarter_turn_zero_force"]
    assert z["valid"]
    assert 0.5 * F_fixed <= z["energy_muR0sq"] <= 2.0 * F_fixed
    assert abs(z["alpha13"] - a_fixed) < 0.1 and z["alpha13"] < 0
    mu_R0sq_J = 6e-6 * 135e-12 / (4 * math.pi)
    assert z["energy_J"] == pytest.approx(z["energy_muR0sq"] * mu_R0sq_J, rel=1e-9)
    assert abs(z["force_pN"]) < 0.2


def test_displacement_control_brackets_the_zero_force_state(cal):
    """Spec 2.4: displacement control approaches the zero-force state from both sides; the
    force of the displacement-controlled states changes sign at the α13 of the
    force-control zero-force state."""
    s = cal.parameters["summary"]
    cross = s["displacement_zero_crossing"]
    assert cross is not None
    lo, hi = cross["bracket_forces_pN"]
    assert lo < 0 < hi or hi < 0 < lo
    assert cross["alpha13"] == pytest.approx(s["quarter_turn_zero_force"]["alpha13"], abs=0.01)
    assert cross["energy_muR0sq"] == pytest.approx(s["quarter_turn_zero_force"]["energy_muR0sq"], rel=0.02)


def test_refit_changes_only_the_fits(cal, tmp_path):
    """Degrees are parameters: refitting the stored equilibria with a quadratic F2 needs no
    mesh work, leaves the equilibria alone and lowers F2's residual (the data are curved)."""
    from pipeline.calibration import refit

    q = refit(cal, powers={"F2": (0, 1, 2)})
    assert q.fits["F2"].powers == (0, 1, 2)
    assert q.fits["F2"].rms_residual < cal.fits["F2"].rms_residual
    for name in ("F1", "alpha12", "f2", "f3"):
        np.testing.assert_allclose(q.fits[name].coefficients, cal.fits[name].coefficients, rtol=1e-12)
    for key in ("alpha13", "energy_muR0sq", "force_pN"):
        np.testing.assert_array_equal(q.equilibria["phi90"][key], cal.equilibria["phi90"][key])
    back = read_potentials(write_potentials(tmp_path / "q.h5", q))
    np.testing.assert_array_equal(back.fits["F2"].coefficients, q.fits["F2"].coefficients)
    assert back.parameters["powers"]["F2"] == [0, 1, 2]


def test_F1_within_20_percent_of_the_fixed_fit(cal):
    a = np.linspace(0.05, 0.3, 251)
    rel = np.abs(cal.fits["F1"](a) / FIXED_FITS.F1(a) - 1.0)
    assert rel.max() < 0.2


def test_energy_equals_the_integrated_force_along_every_path(cal):
    """dE_int = f dd at every equilibrium (work conjugate of the patch separation), so
    along each protocol path F(end) − F(start) = ∫ f dd (trapezoid in the test), up to the
    penalties excluded from F and the O(Δd³) error of the rule."""
    unit = 6.0 * 135.0 / (4 * math.pi)
    for family in ("phi0", "phi90"):
        e = cal.equilibria[family]
        for pid, rows in paths(cal, family).items():
            rows = [i for i in rows if e["valid"][i]]
            if len(rows) < 3:
                continue
            d, f, F = e["separation_um"][rows], e["force_pN"][rows], e["energy_muR0sq"][rows]
            work = np.concatenate([[0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(d))]) / unit
            dF = F - F[0]
            scale = np.max(np.abs(dF))
            assert np.max(np.abs(dF - work)) <= 0.01 * scale + 2e-3, (family, pid)


def test_work_conjugate_force_is_the_slope_of_the_energy(cal):
    """∂F/∂α13 = f dd/dα13 along the φ = 0 force–length curve: the same slope from the
    energies themselves (finite differences) and from the fitted F1."""
    e = cal.equilibria["phi0"]
    rows = [i for i in paths(cal, "phi0")[0] if e["valid"][i]]
    a, d, f, F = (e[k][rows] for k in ("alpha13", "separation_um", "force_pN", "energy_muR0sq"))
    unit = 6.0 * 135.0 / (4 * math.pi)
    g_work = f * np.gradient(d, a, edge_order=2) / unit
    g_energy = np.gradient(F, a, edge_order=2)
    inner = (a > 0.05) & (a < 0.5)
    np.testing.assert_allclose(g_work[inner], g_energy[inner], rtol=0.05)
    np.testing.assert_allclose(g_work[inner], cal.fits["F1"].derivative(a[inner]), rtol=0.1)


def test_F2_has_the_opposite_slope_of_the_fixed_fit_at_larger_alpha13(cal):
    """Finding (docs/calibration.md): F(α13, π/2) − F(α13, 0) of the mesh falls with α13
    above α13 ≈ 0.05 (the quarter-turn cell is thick and softer along x1), while the
    fixed fit F2 = 0.2 + 0.8 α13 rises. The data, not only the fit."""
    e = cal.equilibria["phi90"]
    m = e["fitted"] & (e["alpha13"] > 0.05)
    a = e["alpha13"][m]
    F2_data = e["energy_muR0sq"][m] - cal.fits["F1"](a)
    slope = np.polyfit(a, F2_data, 1)[0]
    assert slope < 0 < FIXED_FITS.F2.derivative(0.2)
    assert cal.fits["F2"].coefficients[1] < 0


def test_shape_factors_are_those_of_the_ellipsoid_of_the_fitted_alpha12(cal):
    """Spec 2.5: the fixed f2, f3 agree within ~1 % with the factors of the ellipsoid with
    a2/a1 from α12(α13) and a3/a1 = (1 − α13)/(1 + α13); the calibrated f2, f3 are made that
    way and the quartic basis holds them to a fraction of a per cent. The direct factors of
    the mesh's L1, L2, L3 scatter about them by the α12 fit's residual."""
    a = np.linspace(-0.1, 0.5, 61)
    s = ellipsoid_factors_from_alphas(FIXED_FITS.alpha12(a), a)
    assert np.max(np.abs(s.f2 / FIXED_FITS.f2(a) - 1)) < 0.01
    assert np.max(np.abs(s.f3 / FIXED_FITS.f3(a) - 1)) < 0.01
    lo, hi = cal.fits["f2"].x_range
    a = np.linspace(lo, hi, 41)
    s = ellipsoid_factors_from_alphas(cal.fits["alpha12"](a), a)
    assert np.max(np.abs(cal.fits["f2"](a) / s.f2 - 1)) < 0.005
    assert np.max(np.abs(cal.fits["f3"](a) / s.f3 - 1)) < 0.005
    e = cal.equilibria["phi0"]
    m = e["fitted"] & np.isfinite(e["f2_direct"])
    assert np.max(np.abs(e["f2_direct"][m] / cal.fits["f2"](e["alpha13"][m]) - 1)) < 0.1
    assert np.max(np.abs(e["f3_direct"][m] / cal.fits["f3"](e["alpha13"][m]) - 1)) < 0.1


# --- the file ---------------------------------------------------------------------------
def test_file_round_trips_exactly(cal, tmp_path):
    path = write_potentials(tmp_path / "cal.h5", cal)
    back = read_potentials(path)
    for name, fit in cal.fits.items():
        b = back.fits[name]
        assert b.powers == fit.powers and b.x_range == fit.x_range and b.units == fit.units
        np.testing.assert_array_equal(b.coefficients, fit.coefficients)
        np.testing.assert_array_equal(b.covariance, fit.covariance)
        assert b.rms_residual == fit.rms_residual and b.n_points == fit.n_points
    for fam, table in cal.equilibria.items():
        assert set(back.equilibria[fam]) == set(table)
        for key, arr in table.items():
            got = back.equilibria[fam][key]
            assert got.dtype == arr.dtype, (fam, key)
            np.testing.assert_array_equal(got, arr)
    for key in ("vertices", "faces", "r0"):
        np.testing.assert_array_equal(back.mesh[key], cal.mesh[key])
    assert back.mesh["generator"] == cal.mesh["generator"]
    assert back.parameters == cal.parameters
    assert back.provenance["command"] == cal.provenance["command"]
    assert back.equilibria_units == cal.equilibria_units
    cs = back.coefficient_set()
    for name in ("F1", "F2", "alpha12", "f2", "f3"):
        assert getattr(cs, name)(0.1) == pytest.approx(float(cal.fits[name](0.1)), rel=1e-14)


def test_stored_mesh_is_the_rest_state(cal):
    """The file's mesh is the relaxed rest shape (S, V within 1e-3) and its r0 its bond
    lengths up to the small rest prestress (spec 2.1: r0 from the relaxed rest shape)."""
    from mesh_sim.energy import edges_of, enclosed_volume
    from mesh_sim.mesh import surface_area

    x, faces, r0 = cal.mesh["vertices"], cal.mesh["faces"], cal.mesh["r0"]
    e = edges_of(faces)
    r = np.linalg.norm(x[e[:, 1]] - x[e[:, 0]], axis=1)
    assert np.max(np.abs(r / r0 - 1)) < 0.01
    assert surface_area(x, faces) == pytest.approx(135.0, rel=1e-3)
    assert enclosed_volume(x, faces) == pytest.approx(94.0, rel=1e-3)
    assert cal.mesh["generator"]["n_vertices"] == 578


def test_shipped_file_is_made_by_the_command_and_matches_a_fresh_run(cal):
    """data/calibration_N578.h5 was made by `rbcshear calibrate`; it is read and
    validated, and its curves are those this code produces now (regenerate it otherwise)."""
    shipped = read_potentials(SHIPPED)
    assert shipped.provenance["command"].startswith("rbcshear calibrate")
    assert shipped.parameters["n_vertices"] == 578
    for name, fit in cal.fits.items():
        lo, hi = fit.x_range
        a = np.linspace(lo, hi, 101)
        scale = np.max(np.abs(fit(a))) + 1e-3
        assert np.max(np.abs(shipped.fits[name](a) - fit(a))) < 1e-3 * scale, name


# --- dynamics ---------------------------------------------------------------------------
def test_calibrated_transitions_within_a_factor_three_of_the_fixed_fits(dynamics):
    """Issue 4: γ̇*_tb and γ̇*_tt with the calibrated coefficients are reported beside the
    fixed-fit ones and lie within a factor of three of them (docs/calibration.md explains
    the difference: the mesh's barrier F2(α13 ≈ 0) is about half the fixed fit's)."""
    c, f = dynamics["calibrated"], dynamics["fixed_fits"]
    for key in ("shear_rate_tb", "shear_rate_tt"):
        assert c[key] is not None and f[key] is not None
        assert 1 / 3 <= c[key] / f[key] <= 3
    for s in (c, f):
        assert s["shear_rate_tb"] < s["shear_rate_tt"]
        p = s["points"][0]
        assert p["regime"] == "TT" and p["f_phi_per_gamma"] > 0
        assert p["f_phi_per_tau"] == pytest.approx(p["f_phi_per_gamma"] * 0.1, rel=1e-12)
        assert p["theta_amplitude"] > 0 and p["alpha13_amplitude"] > 0


# --- longer studies ---------------------------------------------------------------------
@pytest.mark.slow
def test_resolution_study_zero_force_state_and_F1_converge(cal):
    """N = 1200 against N = 578: the zero-force quarter turn within 20 % in energy and 0.03
    in α13, the F1 curve within 20 % over 0.05 ≤ α13 ≤ 0.4 (the φ = 0 energies scatter by
    ~±8 % between meshes: 1.26, 1.08, 1.17 μR0² at α13 = 0.3 for N = 578, 1200, 2500)."""
    fine = calibrate(1200, progress=False)
    z0 = cal.parameters["summary"]["quarter_turn_zero_force"]
    z1 = fine.parameters["summary"]["quarter_turn_zero_force"]
    assert z1["valid"]
    assert z1["energy_muR0sq"] == pytest.approx(z0["energy_muR0sq"], rel=0.2)
    assert abs(z1["alpha13"] - z0["alpha13"]) < 0.03
    a = np.linspace(0.05, 0.4, 101)
    assert np.max(np.abs(fine.fits["F1"](a) / cal.fits["F1"](a) - 1)) < 0.2


@pytest.mark.slow
def test_local_area_term_moves_F1_by_a_few_percent(cal):
    """Spec 2.2: the local-area term moves F1 by only a few per cent."""
    off = calibrate(578, progress=False, local_area=False)
    a = np.linspace(0.1, 0.3, 41)
    assert np.max(np.abs(off.fits["F1"](a) / cal.fits["F1"](a) - 1)) < 0.05
