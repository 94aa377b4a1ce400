"""The Mills comparison machinery: reading by header, RMS deviations, bounds checks."""
import numpy as np
import pytest

from mesh_sim.validation import (COLUMNS, compare_with_mills, mills_datasets, plot_mills_comparison,
                                 read_mills_csv)


def test_both_digitisations_read_by_header():
    ds = mills_datasets()
    assert set(ds) == {"primary", "alt"}
    for d in ds.values():
        assert set(COLUMNS) <= set(d)
        assert len(d["force_pN"]) == 13
        ok = np.isfinite(d["DA_um"])
        assert np.all(d["DA_lo_um"][ok] <= d["DA_um"][ok]) and np.all(d["DA_um"][ok] <= d["DA_hi_um"][ok])
        assert d["DA_um"][-1] > 15 and d["DT_um"][-1] < 5  # axial grows, transverse shrinks
    # the two files order their columns differently; read by header they agree
    assert np.allclose(ds["primary"]["DA_um"], ds["alt"]["DA_um"], atol=1.3)  # readings differ by <= 1.25 um
    assert np.isnan(ds["alt"]["DT_um"][0])  # the alt file has no D_T at 0 pN


def test_rms_and_bounds_of_a_synthetic_model():
    ds = mills_datasets()
    p = ds["primary"]
    f = p["force_pN"]
    rep = compare_with_mills(f, p["DA_um"] + 0.3, p["DT_um"] - 0.2, {"primary": p})["primary"]
    assert rep["DA"]["rms_deviation_um"] == pytest.approx(0.3)
    assert rep["DT"]["rms_deviation_um"] == pytest.approx(0.2)
    assert rep["DA"]["all_inside"] and rep["DT"]["all_inside"]
    far = compare_with_mills(f, p["DA_hi_um"] + 0.5, p["DT_um"], {"primary": p})["primary"]
    assert not far["DA"]["all_inside"] and far["DA"]["n_outside"] == 13
    assert far["DA"]["max_excess_um"] == pytest.approx(0.5)


def test_model_is_interpolated_between_simulated_forces():
    p = mills_datasets()["primary"]
    fm = np.linspace(0, 200, 41)
    rep = compare_with_mills(fm, 8 + 0.04 * fm, 8 - 0.01 * fm, {"primary": p})["primary"]
    assert rep["DA"]["model_um"] == pytest.approx(list(8 + 0.04 * p["force_pN"]), rel=1e-9)


def test_missing_column_is_reported(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("# comment\nforce_pN,DA_um\n0,7.7\n")
    with pytest.raises(ValueError, match="missing columns"):
        read_mills_csv(path)


def test_figure_written_atomically(tmp_path):
    f = np.linspace(0, 200, 11)
    paths = plot_mills_comparison(f, 8 + 0.04 * f, 8 - 0.015 * f, str(tmp_path / "fig"))
    assert sorted(p.split("/")[-1] for p in paths) == ["fig.pdf", "fig.png"]
    assert all((tmp_path / n).stat().st_size > 1000 for n in ("fig.png", "fig.pdf"))
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".tmp")]
