"""The results file (issue 13.1): a tree written and loaded comes back equal, numbers as
numbers with their units; foreign schemas, newer versions and broken files are refused
with the reason; files of the old layout (version 0) are still read."""
from __future__ import annotations

import json

import h5py
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pipeline.results import SCHEMA, SCHEMA_VERSION, load, read_tree, write_tree

keys = st.text(alphabet="abcdefghij_", min_size=1, max_size=6).filter(lambda k: k not in
                                                                      ("schema", "schema_version", "rbcshear_kind"))
scalars = st.one_of(st.none(), st.booleans(), st.integers(-2**40, 2**40),
                    st.floats(allow_nan=False, width=64),
                    st.text(st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"),
                            max_size=8))  # HDF5 strings: UTF-8 without NUL
arrays = st.integers(0, 5).map(lambda n: np.linspace(-1.0, 2.0, n))
trees = st.recursive(st.one_of(scalars, arrays),
                     lambda inner: st.one_of(st.lists(inner, max_size=4),
                                             st.dictionaries(keys, inner, max_size=4)),
                     max_leaves=12)


def same(a, b) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return isinstance(b, np.ndarray) and isinstance(a, np.ndarray) and a.shape == b.shape \
            and np.array_equal(a, b)
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return isinstance(b, list) and len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    numbers = (int, float)
    if isinstance(a, numbers) and isinstance(b, numbers) and not isinstance(a, bool) and not isinstance(b, bool):
        return a == b        # a list of ints and floats is stored as one float array
    return type(a) is type(b) and a == b


@settings(max_examples=60, deadline=None)
@given(tree=st.dictionaries(keys, trees, max_size=5))
def test_any_tree_comes_back_equal(tmp_path_factory, tree):
    path = tmp_path_factory.mktemp("t") / "r.h5"
    write_tree(path, tree)
    assert same(read_tree(path), tree)


def test_numbers_are_numbers_with_units(tmp_path):
    tree = {"regime": "TT", "settled": True, "shear_rate_tb": 0.0061, "n_points": 7, "missing": None,
            "force_pN": np.array([0.0, 2.5]), "theta_mean_deg": [12.0, 13.5],
            "fit": {"units": "mu*R0^2", "coefficients_lowest_power_first": [1.0, 2.0], "n_points": 4},
            "rows": [{"shear_rate": 0.05, "regime": "TB"}, {"shear_rate": 0.1, "regime": "TT"}]}
    path = tmp_path / "r.h5"
    write_tree(path, tree)
    with h5py.File(path) as fh:
        assert fh.attrs["schema"] == SCHEMA and fh.attrs["schema_version"] == SCHEMA_VERSION
        assert fh.attrs["regime"] == "TT" and fh.attrs["settled"] is np.True_   # words and flags
        tb = fh["shear_rate_tb"]                                                # a number: a dataset
        assert tb.shape == () and tb.dtype.kind == "f" and tb.attrs["units"] == "1"
        assert "reduced shear rate" in tb.attrs["long_name"]
        assert fh["force_pN"].attrs["units"] == "pN" and fh["theta_mean_deg"].attrs["units"] == "degree"
        fit = fh["fit/coefficients_lowest_power_first"]                 # the fit's unit, a model unit:
        assert fit.attrs["units"] == "1" and fit.attrs["model_unit"] == "mu R0^2"   # "1" and named beside
        assert fh["rows"].attrs["rbcshear_kind"] == "list" and fh["rows/1"].attrs["regime"] == "TT"
    r = load(path)
    assert r["shear_rate_tb"] == 0.0061 and isinstance(r["n_points"], int) and r["missing"] is None
    assert r["rows"][1] == {"shear_rate": 0.1, "regime": "TT"}
    assert r.unit("force_pN") == "pN" and r.unit("fit/n_points") == "1"
    assert r.unit("fit/coefficients_lowest_power_first") == "mu R0^2" and r.units["fit/coefficients_lowest_power_first"] == "1"


def test_reserved_and_unstorable_keys_are_refused(tmp_path):
    with pytest.raises(ValueError, match="reserved"):
        write_tree(tmp_path / "a.h5", {"schema": "x"})
    with pytest.raises(ValueError, match="HDF5 name"):
        write_tree(tmp_path / "b.h5", {"a/b": 1})


def test_newer_versions_foreign_schemas_and_broken_files_are_refused(tmp_path):
    path = tmp_path / "r.h5"
    write_tree(path, {"x": 1.0})
    with h5py.File(path, "a") as fh:
        fh.attrs["schema_version"] = SCHEMA_VERSION + 1
    with pytest.raises(ValueError, match=f"version {SCHEMA_VERSION + 1}.*upgrade"):
        load(path)
    with h5py.File(path, "a") as fh:
        fh.attrs["schema"] = "rbcshear.potentials"
    with pytest.raises(ValueError, match="potentials file"):
        load(path)
    (tmp_path / "text.h5").write_text("not hdf5")
    with pytest.raises(ValueError, match="not a readable HDF5 file"):
        load(tmp_path / "text.h5")


def test_version_0_files_are_still_read(tmp_path):
    """The layout before issue 13: JSON attributes, arrays as datasets."""
    path = tmp_path / "old.h5"
    with h5py.File(path, "w") as fh:
        fh.attrs["__schema__"] = "rbcshear.tree"
        g = fh.create_group("stages")
        g.attrs["shear_rate_tb"] = json.dumps(0.0061)
        g.attrs["regime"] = json.dumps("TT")
        g.create_dataset("theta", data=np.arange(3.0))
    r = load(path)
    assert r.schema_version == 0 and r["stages"]["shear_rate_tb"] == 0.0061
    assert r["stages"]["regime"] == "TT" and list(r["stages"]["theta"]) == [0.0, 1.0, 2.0]


def test_an_amplitude_is_described_as_the_peak_to_peak_swing_the_code_computes():
    """Issue 24: the swinging amplitudes are max − min of the measured run
    (reduced_model.observables.swinging_statistics), and their description says so."""
    from pipeline.quantities import describe
    from reduced_model.models import DeformableModel
    from reduced_model.observables import classify

    c = classify(DeformableModel(0.05, 0.5))
    sw = c.swinging
    assert sw["alpha13_amplitude"] == pytest.approx(sw["alpha13_max"] - sw["alpha13_min"], rel=1e-12)
    for key in ("theta_amplitude", "phi_amplitude", "alpha13_amplitude"):
        assert "peak-to-peak" in describe(key)[1] and "half" not in describe(key)[1]
