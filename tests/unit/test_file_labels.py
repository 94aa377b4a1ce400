"""Every number in every file rbcshear writes says what it is (issue 24 item 1): the files
of cheap bundled scenes (results, cache entries), a resumable sweep file, the shipped
potentials file and the shipped family file are walked; every numeric dataset must carry
a ``units`` that pint parses (``1`` with ``model_unit`` for the model's own units) and a
``long_name``, and every amplitude must be
described as the peak-to-peak swing — checked against the numbers the code computed (the
swing max − min of the same orbit, in the same file)."""
from __future__ import annotations

import contextlib
import io
from pathlib import Path

import h5py
import numpy as np
import pytest

from pipeline.cli import main

REPO = Path(__file__).resolve().parents[2]
SHIPPED = (REPO / "data" / "calibration_N578.h5", REPO / "data" / "family_N578.h5")
#: cheap bundled scenes: a sweep with swinging orbits, a closed-form 2-D map, a trajectory
SCENES = ("deformable_phase_lag", "ks_regime_map", "physical_units")


def label_problems(path, long_names: bool) -> list[str]:
    """What is missing or wrong in the labels of the file at ``path`` (empty when nothing)."""
    pint = pytest.importorskip("pint")
    ureg = pint.UnitRegistry()
    problems = []

    def visit(name, item):
        if not isinstance(item, h5py.Dataset) or item.dtype.kind not in "iuf":
            return
        units = item.attrs.get("units")
        if not units:
            problems.append(f"{path.name}:{name}: no units")
            return
        for part in str(units).split(";"):
            try:
                ureg.parse_units(part.strip())
            except Exception as exc:        # pint raises several kinds; any is a unit it cannot read
                problems.append(f"{path.name}:{name}: units {units!r} do not parse ({type(exc).__name__})")
        if str(units) == "1" and "model_unit" in item.attrs and not item.attrs["model_unit"]:
            problems.append(f"{path.name}:{name}: an empty model_unit")
        long_name = str(item.attrs.get("long_name", ""))
        if long_names and not long_name:
            problems.append(f"{path.name}:{name}: no long_name")
        if name.endswith("_amplitude") and ("peak-to-peak" not in long_name or "half" in long_name):
            problems.append(f"{path.name}:{name}: an amplitude described as {long_name!r}")
    with h5py.File(path, "r") as fh:
        fh.visititems(visit)
    return problems


@pytest.fixture(scope="module")
def scene_files(tmp_path_factory):
    root = tmp_path_factory.mktemp("labels")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("RBCSHEAR_CACHE", str(root / "cache"))
        mp.chdir(root)
        for name in SCENES:
            with contextlib.redirect_stdout(io.StringIO()):
                assert main(["run", str(REPO / "scenes" / f"{name}.toml"), "--no-progress"]) in (0, None)
    return sorted(root.rglob("*.h5"))


def test_every_number_a_cheap_scene_writes_has_a_unit_a_long_name_and_amplitudes_are_peak_to_peak(scene_files):
    assert any(f.name.endswith("_results.h5") for f in scene_files) and any(f.name == "result.h5" for f in scene_files)
    assert [p for f in scene_files for p in label_problems(f, long_names=True)] == []


def test_the_amplitudes_written_are_the_peak_to_peak_swings_the_code_computed(scene_files):
    """The description is checked against the numbers: alpha13_amplitude = alpha13_max −
    alpha13_min of the same orbits (reduced_model.observables.swinging_statistics)."""
    from pipeline.results import load

    path = next(f for f in scene_files if f.name == "deformable_phase_lag_results.h5")
    r = load(path)
    sw = r["stages"]["sweep"]["swinging"]
    amp, hi, lo = (np.asarray(sw[k], dtype=float) for k in ("alpha13_amplitude", "alpha13_max", "alpha13_min"))
    ok = np.isfinite(amp)
    assert ok.any() and np.allclose(amp[ok], hi[ok] - lo[ok], rtol=1e-12, atol=1e-15)
    assert "peak-to-peak" in r.long_names["stages/sweep/swinging/alpha13_amplitude"]
    assert "visited" in r.long_names["stages/sweep/swinging/alpha13_max"]


def test_a_sweep_opens_in_xarray_with_named_dimensions(scene_files):
    xr = pytest.importorskip("xarray")
    pytest.importorskip("h5netcdf")
    path = next(f for f in scene_files if f.name == "ks_regime_map_results.h5")
    with xr.open_dataset(path, engine="h5netcdf", group="stages/ks_closed_form", phony_dims="access") as ds:
        assert ds["f_phi"].dims == ("eta_eff", "aspect") and ds["eta_eff"].size == 120
        assert ds["eta_eff_value"].attrs["rbcshear_key"] == "eta_eff"     # the result named like the axis
    path = next(f for f in scene_files if f.name == "deformable_phase_lag_results.h5")
    tree = xr.open_datatree(path, engine="h5netcdf", phony_dims="access")
    assert tree["stages/sweep"]["f_phi"].dims == ("shear_rate",)


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_the_shipped_files_label_every_number(path):
    assert label_problems(path, long_names=True) == []


def test_a_sweep_file_labels_every_number(tmp_path):
    from pipeline.sweeps.store import SweepStore

    store = SweepStore(tmp_path / "sweep.h5", "k", (3,), {"shear_rate": [0.1, 0.2, 0.3]})
    store.open()
    assert label_problems(tmp_path / "sweep.h5", long_names=True) == []
    with h5py.File(tmp_path / "sweep.h5") as fh:
        assert "peak-to-peak" in fh["swinging/alpha13_amplitude"].attrs["long_name"]


def test_a_family_file_of_version_1_is_read_and_relabelled_without_its_numbers(tmp_path):
    from pipeline.calibration.family_file import family_payload_sha256, read_family, relabel_family

    old = tmp_path / "family.h5"
    old.write_bytes(SHIPPED[1].read_bytes())
    with h5py.File(old, "r+") as fh:           # back to version 1's labels
        fh["nodes/barrier_muR0sq"].attrs["units"] = "mu*R0^2"
        del fh["nodes/barrier_muR0sq"].attrs["model_unit"]
        del fh["nodes/barrier_muR0sq"].attrs["long_name"]
        fh.attrs["schema_version"] = 1
        fh.attrs["payload_sha256"] = family_payload_sha256(fh)
    before = read_family(old)
    relabel_family(old)
    after = read_family(old)
    assert after.attrs["schema_version"] == 2 and before.attrs["schema_version"] == 1
    assert all(np.array_equal(before.nodes[k], after.nodes[k], equal_nan=True) for k in before.nodes)
    with h5py.File(old) as fh:
        d = fh["nodes/barrier_muR0sq"]
        assert (d.attrs["units"], d.attrs["model_unit"]) == ("1", "mu R0^2") and "barrier" in d.attrs["long_name"]
