"""``rbcshear calibrate --export-shapes DIR`` (issue 13): the calibration's equilibria as
ParaView series, checked against the calibration's own records and against mechanics.

One calibration with the fast preset (N = 300, ≈ 10 s) is exported once for the module.
The checks: one series entry per protocol state in protocol order; field data equal to the
recorded quantities and geometry that reproduces them (α13 from the points' extents, the
total area); per-triangle area change from the coordinates; per-vertex forces that
reproduce the minimizer's residual, sum to zero over the cell (translation invariance of
the membrane energy) and balance the applied bead force on each loaded patch.
"""
import contextlib
import io
import json
import re
from pathlib import Path

import meshio
import numpy as np
import pytest

from pipeline.calibration.options import FAMILIES
from pipeline.calibration.potentials_file import read_potentials
from pipeline.cli import main

E1 = np.array([1.0, 0.0, 0.0])


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """(folder, calibration read back, JSON report) of one export."""
    root = tmp_path_factory.mktemp("shapes")
    folder = root / "new" / "shapes"           # made by the export
    stdout = io.StringIO()
    with contextlib.redirect_stdout(stdout):
        code = main(["calibrate", "--preset", "fast", "--out", str(root / "c.h5"), "--no-transitions",
                     "--export-shapes", str(folder), "--json"])
    assert code == 0
    return folder, read_potentials(root / "c.h5"), json.loads(stdout.getvalue())


def _series(folder: Path):
    out = {}
    for pvd in sorted(folder.glob("*.pvd")):
        listed = re.findall(r'timestep="([^"]+)"[^>]*file="([^"]+)"', pvd.read_text())
        out[pvd.stem] = [(float(t), meshio.read(folder / f)) for t, f in listed]
    return out


@pytest.fixture(scope="module")
def series(exported):
    return _series(exported[0])


def _fields(m):
    return {k: float(v[0]) for k, v in m.field_data.items()}


def test_one_entry_per_protocol_state_in_protocol_order(exported, series):
    _, cal, _ = exported
    summary = cal.parameters["summary"]
    for fam in FAMILIES:
        path_of_row = cal.equilibria[fam]["path"]
        for pid, name in enumerate(summary["paths"][fam]):
            rows = np.flatnonzero(path_of_row == pid)
            if not len(rows):
                assert name not in series
                continue
            entries = series[name]
            # the time axis is the state index along the path; the row is the family's
            assert [t for t, _ in entries] == list(range(len(rows)))
            assert [int(_fields(m)["row_index"]) for _, m in entries] == rows.tolist()
        assert sum(len(series[n]) for n in summary["paths"][fam] if n in series) == len(path_of_row)


def test_field_data_are_the_recorded_quantities_of_each_state(exported, series):
    """Every numeric column of the calibration's equilibria, as recorded; and the points
    are that state: α13 = (L1 − L3)/(L1 + L3) of their extents, their area S(1 + dA/A)."""
    _, cal, _ = exported
    for fam in FAMILIES:
        eq = cal.equilibria[fam]
        names = cal.parameters["summary"]["paths"][fam]
        for name in (n for n in names if n in series):
            for _, m in series[name]:
                f = _fields(m)
                i = int(f["row_index"])
                for key in ("force_pN", "alpha13", "alpha12", "separation_um", "energy_muR0sq", "energy_J",
                            "bond_energy_pNum", "bending_energy_pNum", "local_area_energy_pNum"):
                    assert f[key] == float(eq[key][i]), (name, key)
                assert f["valid"] == float(eq["valid"][i]) and f["fitted"] == float(eq["fitted"][i])
                L = m.points.max(axis=0) - m.points.min(axis=0)
                assert (L[0] - L[2]) / (L[0] + L[2]) == pytest.approx(f["alpha13"], rel=1e-12, abs=1e-14)
                area = m.cell_data["area_um2"][0].sum()
                assert area == pytest.approx(cal.parameters["area_um2"] * (1 + f["area_rel_dev"]), rel=1e-9)


def test_area_change_and_stretches_follow_from_the_coordinates(exported, series):
    _, cal, _ = exported
    rest = np.asarray(cal.mesh["vertices"])
    faces = np.asarray(cal.mesh["faces"])

    def areas(x):
        return 0.5 * np.linalg.norm(np.cross(x[faces[:, 1]] - x[faces[:, 0]], x[faces[:, 2]] - x[faces[:, 0]]),
                                    axis=1)

    for name, entries in series.items():
        for _, m in entries:
            np.testing.assert_array_equal(m.cells_dict["triangle"], faces)
            strain = m.cell_data["area_strain"][0]
            np.testing.assert_allclose(strain, areas(m.points) / areas(rest) - 1.0, rtol=1e-9, atol=1e-12)
            lam1, lam2 = m.cell_data["stretch_major"][0], m.cell_data["stretch_minor"][0]
            np.testing.assert_allclose(lam1 * lam2, 1.0 + strain, rtol=1e-9)
            assert np.all(lam1 >= lam2) and np.all(lam2 > 0)
    # pulled along x1 at φ = 0, the membrane stretches: the largest stretch grows with the force
    top = [m.cell_data["stretch_major"][0].max() for _, m in series["phi0_force"]]
    assert top[-1] > top[0] + 0.2


def test_vertex_forces_balance_the_bead_load(exported, series):
    """At each equilibrium: residual = membrane + external force reproduces the minimizer's
    largest residual; the membrane forces sum to zero (translation invariance); on each
    loaded patch the external force along x1 is the bead force ±f and the membrane force
    balances it to within the residual on the patch's vertices (|Σ r| ≤ n max|r|)."""
    n_checked = n_free = 0
    for name, entries in series.items():
        for _, m in entries:
            f = _fields(m)
            pd = m.point_data
            membrane, external, residual = pd["force_membrane_pN"], pd["force_external_pN"], pd["force_residual_pN"]
            np.testing.assert_allclose(residual, membrane + external, rtol=0, atol=1e-12)
            r_max = np.linalg.norm(residual, axis=1).max()
            assert r_max == pytest.approx(f["max_residual_force_pN"], rel=1e-6)
            if f["converged"]:
                assert r_max <= 1e-3              # the preset's force tolerance (pN per vertex)
            scale = np.abs(membrane).max()
            assert np.abs(membrane.sum(axis=0)).max() < 1e-12 * scale * len(membrane)
            for sign in (1, -1):
                patch = pd["bead_patch"] == sign
                assert patch.sum() >= 3
                assert external[patch].sum(axis=0) @ E1 == pytest.approx(sign * f["force_pN"], abs=1e-9)
                bound = patch.sum() * r_max
                assert abs(membrane[patch].sum(axis=0) @ E1 + sign * f["force_pN"]) <= bound
            n_checked += 1
            n_free += f["force_pN"] == 0.0      # the φ = 0 rest state, the quarter-turn zero-force state
    assert n_checked > 40 and n_free >= 2


def test_the_report_lists_every_series(exported):
    folder, _, report = exported
    listed = {Path(s["pvd"]).name: s["n_states"] for s in report["shapes"]}
    assert listed == {p.name: len(re.findall("<DataSet ", p.read_text())) for p in folder.glob("*.pvd")}
    assert "state index" in (folder / "phi0_force.pvd").read_text()     # the time axis says what it is
