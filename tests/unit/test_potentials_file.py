"""The potentials file: exact round trip, refusal of corrupted, truncated and
wrong-schema files, atomic writes; and the polynomial fits behind it."""
import numpy as np
import pytest

from pipeline.calibration.polynomial import DEFAULT_POWERS, fit_polynomial, max_curve_difference
from pipeline.calibration.potentials_file import (Calibration, PotentialsFileError, read_potentials,
                                      write_potentials)
from reduced_model.coefficients import FIXED_FITS


def synthetic_calibration(seed=0):
    """Fits to the fixed-fit curves sampled with a little noise."""
    rng = np.random.default_rng(seed)
    a = np.linspace(-0.1, 0.45, 23)
    fits = {}
    for name in DEFAULT_POWERS:
        y = FIXED_FITS.functions()[name](a) + 1e-4 * rng.standard_normal(a.size)
        fits[name] = fit_polynomial(name, a, y, DEFAULT_POWERS[name])
    eq = {"phi0": {"alpha13": a, "energy_J": rng.random(a.size), "converged": np.ones(a.size, bool)},
          "phi90": {"alpha13": a[:8], "energy_J": rng.random(8)}}
    mesh = {"vertices": rng.random((20, 3)), "faces": rng.integers(0, 20, (36, 3)),
            "r0": rng.random(54), "generator": {"n_vertices": 20, "seed": 0}}
    return Calibration(fits=fits, alpha13_max=0.7, equilibria=eq,
                       equilibria_units={"phi0": {"energy_J": "J"}}, mesh=mesh,
                       parameters={"shear_modulus_pN_per_um": 6.0, "k2": 1.0},
                       provenance={"command": "test"})


def test_fit_recovers_exact_polynomial_and_reports_zero_residual():
    a = np.linspace(0, 0.5, 11)
    fit = fit_polynomial("F1", a, FIXED_FITS.F1(a), DEFAULT_POWERS["F1"])
    np.testing.assert_allclose(fit.coefficients, [5.0, 40 / 3, 57.5], rtol=1e-10)
    assert fit.rms_residual < 1e-12
    assert max_curve_difference(fit, FIXED_FITS.F1, 0, 0.5) < 1e-10


def test_fit_uncertainty_matches_the_scatter():
    """Coefficient errors from the covariance match the spread over noise realisations."""
    a = np.linspace(0, 0.5, 30)
    coefs, errs = [], []
    rng = np.random.default_rng(3)
    for _ in range(300):
        fit = fit_polynomial("F2", a, 0.2 + 0.8 * a + 0.01 * rng.standard_normal(a.size), (0, 1))
        coefs.append(fit.coefficients)
        errs.append(fit.stderr)
    spread = np.std(coefs, axis=0)
    np.testing.assert_allclose(np.mean(errs, axis=0), spread, rtol=0.15)


def test_round_trip_is_exact(tmp_path):
    cal = synthetic_calibration()
    path = write_potentials(tmp_path / "p.h5", cal)
    back = read_potentials(path)
    for name, fit in cal.fits.items():
        np.testing.assert_array_equal(back.fits[name].coefficients, fit.coefficients)
        np.testing.assert_array_equal(back.fits[name].covariance, fit.covariance)
        assert back.fits[name].powers == fit.powers
        assert back.fits[name].x_range == fit.x_range
    for fam in cal.equilibria:
        for key, arr in cal.equilibria[fam].items():
            np.testing.assert_array_equal(back.equilibria[fam][key], arr)
    np.testing.assert_array_equal(back.mesh["vertices"], cal.mesh["vertices"])
    assert back.mesh["generator"] == cal.mesh["generator"]
    assert back.parameters == cal.parameters
    cs = back.coefficient_set()
    assert cs.F1.powers == (2, 3, 4) and cs.alpha13_max == 0.7


def test_wrong_schema_is_refused(tmp_path):
    import h5py
    path = write_potentials(tmp_path / "p.h5", synthetic_calibration())
    with h5py.File(path, "r+") as fh:
        fh.attrs["schema_version"] = 99
    with pytest.raises(PotentialsFileError, match="schema_version 99"):
        read_potentials(path)
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as fh:
        fh.attrs["schema"] = "something.else"
    with pytest.raises(PotentialsFileError, match="schema is"):
        read_potentials(other)


def test_truncated_file_is_refused(tmp_path):
    path = write_potentials(tmp_path / "p.h5", synthetic_calibration())
    data = path.read_bytes()
    cut = tmp_path / "cut.h5"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(PotentialsFileError, match="not a usable potentials file"):
        read_potentials(cut)


def test_edited_coefficient_is_refused_by_the_checksum(tmp_path):
    import h5py
    path = write_potentials(tmp_path / "p.h5", synthetic_calibration())
    with h5py.File(path, "r+") as fh:
        del fh["fits/F2/coefficients"]
        fh["fits/F2"].create_dataset("coefficients", data=np.array([0.2, 0.9]))
    with pytest.raises(PotentialsFileError, match="checksum"):
        read_potentials(path)


def test_flipped_bytes_are_refused(tmp_path):
    path = write_potentials(tmp_path / "p.h5", synthetic_calibration())
    data = bytearray(path.read_bytes())
    fits_bytes = np.asarray(synthetic_calibration().fits["F1"].coefficients).tobytes()
    at = bytes(data).find(fits_bytes)
    assert at > 0
    data[at + 3] ^= 0xFF
    bad = tmp_path / "bad.h5"
    bad.write_bytes(bytes(data))
    with pytest.raises(PotentialsFileError):
        read_potentials(bad)


def test_failed_write_leaves_the_old_file_intact(tmp_path, monkeypatch):
    path = write_potentials(tmp_path / "p.h5", synthetic_calibration(0))
    before = path.read_bytes()
    broken = synthetic_calibration(1)
    broken.parameters = {"unserialisable": object()}
    with pytest.raises(TypeError):
        write_potentials(path, broken)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["p.h5"]
