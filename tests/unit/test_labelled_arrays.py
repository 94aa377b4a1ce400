"""Labelled arrays and units that parsers read (issue 24 items 1 and 5): a grid group of a
results file (a sweep) carries its axes as HDF5 dimension scales, so xarray (h5netcdf)
opens it with named dimensions and coordinates; ``load(path).to_xarray()`` and
``.to_dataframe()`` give the same; every unit of the vocabulary parses in pint (and in
UDUNITS, where cf-units is installed); descriptions follow where a number sits; files of
schema version 1 are still read."""
from __future__ import annotations

import h5py
import numpy as np
import pytest

from pipeline.quantities import (CONTEXT_QUANTITIES, MODEL_UNITS, QUANTITIES, UNIT_SUFFIXES, canonical_unit,
                                 describe, file_units)
from pipeline.results import SCHEMA_VERSION, grid_of, load, read_tree, write_tree


def sweep_like(n1=4, n2=3):
    """A two-axis grid group as :func:`pipeline.scenes.stages.sweep_tree` makes one, with a
    result named like an axis (``shear_rate``) and a per-point vector (``y_final``)."""
    x, y = np.linspace(0.1, 1.0, n1), np.array([0.5, 1.0, 2.0])[:n2]
    X, Y = np.meshgrid(x, y, indexing="ij")
    return {"regime": np.zeros((n1, n2), dtype=np.int8), "f_phi": X * Y, "shear_rate": X.copy(),
            "y_final": np.ones((n1, n2, 3)),
            "swinging": {"alpha13_amplitude": X + Y, "alpha13_max": X * 2},
            "regime_names": np.full((n1, n2), "TT", dtype=object), "shape": [n1, n2],
            "coords": {"shear_rate": x, "eta_in": y}, "axes": ["shear_rate", "eta_in"],
            "axis_units": ["reduced", "reduced"], "continuation": None, "seconds": 1.5}


def test_a_grid_group_has_dimension_scales_and_comes_back_equal(tmp_path):
    path = tmp_path / "r.h5"
    tree = {"stages": {"sweep": sweep_like()}, "note": "x"}
    write_tree(path, tree)
    back = read_tree(path)
    sw = back["stages"]["sweep"]
    assert list(sw["coords"]) == ["shear_rate", "eta_in"]
    assert np.array_equal(sw["coords"]["eta_in"], [0.5, 1.0, 2.0])
    assert np.array_equal(sw["shear_rate"], tree["stages"]["sweep"]["shear_rate"]) and "shear_rate_value" not in sw
    assert set(sw) == set(tree["stages"]["sweep"])
    with h5py.File(path) as fh:
        assert fh.attrs["schema_version"] == SCHEMA_VERSION == 2
        g = fh["stages/sweep"]
        assert g["shear_rate"].is_scale and g["eta_in"].is_scale and "coords" not in g
        assert [d[0].name for d in g["f_phi"].dims] == ["/stages/sweep/shear_rate", "/stages/sweep/eta_in"]
        assert g["shear_rate_value"].attrs["rbcshear_key"] == "shear_rate"
        assert [d[0].name.rsplit("/", 1)[1] for d in g["swinging/alpha13_amplitude"].dims] == ["shear_rate", "eta_in"]
        assert len(g["y_final"].dims[0]) == 0          # (grid, 3): left unnamed, not half-named
    r = load(path)
    assert r.unit("stages/sweep/coords/shear_rate") == "1" and "reduced shear rate" in \
        r.long_names["stages/sweep/coords/shear_rate"]


def test_xarray_opens_a_sweep_with_named_dimensions(tmp_path):
    xr = pytest.importorskip("xarray")
    pytest.importorskip("h5netcdf")
    path = tmp_path / "r.h5"
    write_tree(path, {"stages": {"sweep": sweep_like()}})
    with xr.open_dataset(path, engine="h5netcdf", group="stages/sweep", phony_dims="access") as ds:
        assert ds["f_phi"].dims == ("shear_rate", "eta_in")
        assert np.allclose(ds["eta_in"].values, [0.5, 1.0, 2.0])
        assert ds["f_phi"].sel(shear_rate=0.1, eta_in=2.0).item() == pytest.approx(0.2)
        assert ds["shear_rate"].attrs["units"] == "1"
    with xr.open_dataset(path, engine="h5netcdf", group="stages/sweep/swinging", phony_dims="access") as ds:
        assert ds["alpha13_amplitude"].dims == ("shear_rate", "eta_in")
        assert "peak-to-peak" in ds["alpha13_amplitude"].attrs["long_name"]
    tree = xr.open_datatree(path, engine="h5netcdf", phony_dims="access")
    assert tree["stages/sweep"]["f_phi"].dims == ("shear_rate", "eta_in")


def test_to_xarray_and_to_dataframe(tmp_path):
    pytest.importorskip("xarray")
    path = tmp_path / "r.h5"
    write_tree(path, {"stages": {"sweep": sweep_like()},
                      "table": {"force_pN": [0.0, 1.0, 2.0], "alpha13": np.array([0.1, 0.2, 0.3]), "n": 3},
                      "rows": [{"shear_rate": 0.05, "regime": "TB"}, {"shear_rate": 0.1, "regime": "TT"}]})
    r = load(path)
    ds = r.to_xarray("stages/sweep")
    assert ds["f_phi"].dims == ("shear_rate", "eta_in") and ds["shear_rate_value"].dims == ("shear_rate", "eta_in")
    assert ds["swinging.alpha13_max"].dims == ("shear_rate", "eta_in")
    assert ds["y_final"].dims == ("shear_rate", "eta_in", "y_final_dim_2")
    assert ds["f_phi"].attrs["units"] == "1" and "half-turns" in ds["f_phi"].attrs["long_name"]
    df = r.to_dataframe("stages/sweep")
    assert list(df.index.names) == ["shear_rate", "eta_in"] and len(df) == 12 and "f_phi" in df
    t = r.to_dataframe("table")
    assert list(t.columns) == ["force_pN", "alpha13"] and t.attrs["units"]["force_pN"] == "pN"
    assert list(r.to_dataframe("rows")["regime"]) == ["TB", "TT"]
    with pytest.raises(ValueError, match="'stages' is not a table"):
        r.to_dataframe("stages")
    with pytest.raises(KeyError, match="no 'nope'"):
        r.to_xarray("stages/nope")


def test_version_1_files_are_still_read(tmp_path):
    """Version 1: the axes in a coords group, no scales, units spelled s-1 and mu R0^2."""
    path = tmp_path / "v1.h5"
    with h5py.File(path, "w") as fh:
        fh.attrs["schema"], fh.attrs["schema_version"] = "rbcshear.results", 1
        g = fh.create_group("sweep")
        g.attrs["continuation"] = h5py.Empty("f8")
        g.create_dataset("f_phi", data=np.arange(3.0)).attrs["units"] = "1"
        g.create_dataset("shear_rate", data=np.arange(3.0)).attrs["units"] = "1"
        g.create_dataset("f_phi_rev_per_s", data=np.arange(3.0)).attrs["units"] = "s-1"
        c = g.create_group("coords")
        c.create_dataset("shear_rate", data=np.arange(3.0)).attrs["units"] = "1"
        ax = g.create_dataset("axes", data=np.array(["shear_rate"], dtype=object), dtype=h5py.string_dtype())
        ax.attrs["rbcshear_kind"] = "list"
    r = load(path)
    assert r.schema_version == 1 and r["sweep"]["axes"] == ["shear_rate"]
    assert list(r["sweep"]["coords"]["shear_rate"]) == [0.0, 1.0, 2.0] and r.unit("sweep/f_phi_rev_per_s") == "s-1"
    assert grid_of(r["sweep"]) is not None


def _all_vocabulary_units():
    units = {u for u, _ in QUANTITIES.values()} | {u for _, u, _ in UNIT_SUFFIXES}
    units |= {u for u, _ in CONTEXT_QUANTITIES.values()}
    return sorted(u for u in units if u)


def test_every_unit_a_file_carries_parses_in_pint():
    """The units attribute of every vocabulary unit, part by part where a dataset's columns
    differ (``mPa s; 1/s``); the model's own units are stored as "1" and named beside."""
    pint = pytest.importorskip("pint")
    ureg = pint.UnitRegistry()
    for unit in _all_vocabulary_units():
        stored, model_unit = file_units(unit)
        for part in stored.split(";"):
            ureg.parse_units(part.strip())      # raises on a unit pint does not know
        assert (model_unit is not None) == any(p.strip() in MODEL_UNITS for p in unit.split(";"))
    assert file_units("mu*R0^2") == ("1", "mu R0^2") and canonical_unit("s-1") == "1/s"
    assert file_units("deg") == ("degree", None)


def test_every_unit_a_file_carries_parses_in_udunits():
    cf_units = pytest.importorskip("cf_units")
    for unit in _all_vocabulary_units():
        for part in file_units(unit)[0].split(";"):
            assert cf_units.Unit(part.strip()).is_unknown() is False, unit


def test_descriptions_follow_where_a_number_sits(tmp_path):
    """Issue 24: an orbit's alpha13_max is the largest alpha13 it visited, a coefficient
    set's is its cap; one leaf name, two meanings, each in its place."""
    assert "visited" in describe("alpha13_max", ("stages", "sweep", "swinging"))[1]
    assert "cap" in describe("alpha13_max", ("stages", "potentials", "coefficient_set"))[1]
    assert "cap" in describe("alpha13_max", ("coefficients", "calibrated"))[1]
    path = tmp_path / "r.h5"
    write_tree(path, {"potentials": {"coefficient_set": {"name": "x", "alpha13_max": 0.7}},
                      "sweep": {"swinging": {"alpha13_max": np.array([0.3, 0.4])}}})
    r = load(path)
    assert "cap" in r.long_names["potentials/coefficient_set/alpha13_max"]
    assert "visited" in r.long_names["sweep/swinging/alpha13_max"]
