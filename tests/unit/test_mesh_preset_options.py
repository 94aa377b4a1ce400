"""Mesh accuracy presets (issue 6, item 2): the table, its validation, calibrate(preset=...)
and ``rbcshear calibrate --preset`` (no mesh work here; the physics is checked in
tests/physics/test_mesh_presets.py)."""
import json

import numpy as np
import pytest

from mesh_sim import presets as MP
from pipeline.calibration import DEFAULT_OPTIONS, calibrate, preset_arguments
from pipeline.cli import main
from pipeline.commands.calibration import MESH_PRESETS
from pipeline.fits import DEFAULT_POWERS, fit_polynomial
from pipeline.potentials_file import Calibration, default_provenance, read_potentials
from reduced_model.coefficients import FIXED_FITS


def test_standard_is_the_shipped_default():
    """standard = calibrate()'s defaults: N = 578 and DEFAULT_OPTIONS' values."""
    p = MP.preset("standard")
    assert p.pop("n_vertices") == 578
    for key, value in p.items():
        assert DEFAULT_OPTIONS[key] == value, key
    for key, value in MP.DEFAULT_POINTS.items():
        assert DEFAULT_OPTIONS[key] == value, key
    assert tuple(MESH_PRESETS) == MP.PRESET_NAMES


def test_presets_are_complete_and_ordered():
    """Every preset names the same knobs; cost and stated error are ordered fast → precise,
    and every measured error lies within the stated one."""
    keys = set(MP.PRESETS["standard"])
    for name in MP.PRESET_NAMES:
        assert set(MP.PRESETS[name]) == keys
        assert set(MP.STATED_ERRORS[name]) == set(MP.MEASURED_ERRORS[name])
        for k, stated in MP.STATED_ERRORS[name].items():
            assert MP.MEASURED_ERRORS[name][k] <= stated, (name, k)
        assert set(MP.COST[name]) >= {"calibrate", "mills"}
    f, s, p = (MP.PRESETS[n]["n_vertices"] for n in MP.PRESET_NAMES)
    assert f < s < p
    cost = [MP.COST[n]["calibrate"] for n in MP.PRESET_NAMES]
    assert cost == sorted(cost)


def test_preset_returns_a_copy():
    p = MP.preset("fast")
    p["n_vertices"] = 1
    assert MP.preset("fast")["n_vertices"] != 1


@pytest.mark.parametrize("bad", ["quick", "", None, "Standard"])
def test_unknown_preset_is_one_line_naming_parameter_value_and_names(bad):
    with pytest.raises(ValueError) as exc:
        MP.preset(bad)
    msg = str(exc.value)
    assert len(msg.splitlines()) == 1
    assert msg.startswith("preset=") and repr(bad) in msg
    assert all(name in msg for name in MP.PRESET_NAMES)


def test_calibrate_refuses_an_unknown_preset_before_any_mesh_work():
    with pytest.raises(ValueError, match=r"^preset='slow': must be one of fast, standard, precise"):
        calibrate(preset="slow", progress=False)


def test_explicit_arguments_override_the_preset():
    n, opts = preset_arguments("precise")
    assert n == MP.PRESETS["precise"]["n_vertices"] and opts["force_tol_pN"] == MP.PRESETS["precise"]["force_tol_pN"]
    n, opts = preset_arguments("precise", 800, {"force_tol_pN": 5e-3, "seed": 3})
    assert n == 800 and opts["force_tol_pN"] == 5e-3 and opts["seed"] == 3
    assert opts["phi0_forces_pN"] == MP.PRESETS["precise"]["phi0_forces_pN"]
    assert preset_arguments(None) == (578, {})
    assert preset_arguments(None, 900, {"seed": 1}) == (900, {"seed": 1})


# --- the command line -------------------------------------------------------------------
def _run(argv, capsys):
    code = main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


def _fake_calibration(*args, **kwargs):
    """A small calibration with the structure calibrate() returns (no mesh work)."""
    a = np.linspace(-0.1, 0.45, 12)
    fits = {n: fit_polynomial(n, a, FIXED_FITS.functions()[n](a), DEFAULT_POWERS[n]) for n in DEFAULT_POWERS}
    eq = {fam: {"alpha13": a, "energy_muR0sq": FIXED_FITS.F1(a), "fitted": np.ones(a.size, bool),
                "valid": np.ones(a.size, bool)} for fam in ("phi0", "phi90")}
    summary = {"quarter_turn_zero_force": {"alpha13": -0.1, "energy_J": 1e-17, "energy_muR0sq": 0.155,
                                           "valid": True},
               "timings_s": {"total": 0.0}, "reach": {}, "vs_fixed_fits": {},
               "preset": {"name": kwargs.get("preset"), "overridden": []}}
    mesh = {"vertices": np.zeros((4, 3)), "faces": np.array([[0, 1, 2]]), "r0": np.ones(3),
            "generator": {"n_vertices": 4}}
    return Calibration(fits=fits, equilibria=eq, mesh=mesh,
                       parameters={"n_vertices": args[0], "summary": summary},
                       provenance=default_provenance(command=kwargs.get("command", "")))


def test_calibrate_preset_flag_reaches_calibrate(capsys, tmp_path, monkeypatch):
    seen = {}

    def fake(*args, **kwargs):
        seen.update(args=args, kwargs=kwargs)
        return _fake_calibration(*args, **kwargs)

    monkeypatch.setattr("pipeline.calibration.calibrate", fake)
    monkeypatch.chdir(tmp_path)
    code, text, err = _run(["calibrate", "--preset", "fast", "--json"], capsys)
    assert code == 0, err
    n_fast = MP.PRESETS["fast"]["n_vertices"]
    # no --vertices: calibrate gets None and the preset decides; the file is named by its N
    assert seen["args"][0] is None and seen["kwargs"]["preset"] == "fast"
    rep = json.loads(text)
    assert rep["file"].endswith(f"calibration_N{n_fast}.h5") and rep["preset"] == "fast"
    cmd = read_potentials(rep["file"]).provenance["command"]
    assert f"--vertices {n_fast}" in cmd and cmd.endswith("--preset fast")
    # an explicit --vertices wins over the preset
    code, text, err = _run(["calibrate", "--preset", "precise", "--vertices", "700", "--out",
                            str(tmp_path / "p.h5")], capsys)
    assert code == 0, err
    assert seen["args"][0] == 700 and seen["kwargs"]["preset"] == "precise"
    # without a flag: no preset, calibrate's own default N
    code, text, err = _run(["calibrate", "--out", str(tmp_path / "d.h5")], capsys)
    assert code == 0, err
    assert seen["args"][0] is None and seen["kwargs"]["preset"] is None


def test_calibrate_bad_preset_is_one_line_with_exit_2(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["calibrate", "--preset", "quick"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "--preset" in err and "standard" in err


def test_fine_points_are_twice_the_default():
    """FINE_POINTS (the reference's): every default φ = 0 force plus the midpoints, every
    step halved."""
    d, f = MP.DEFAULT_POINTS, MP.FINE_POINTS
    forces = list(d["phi0_forces_pN"])
    assert list(f["phi0_forces_pN"][::2]) == forces
    assert list(f["phi0_forces_pN"][1::2]) == [0.5 * (a + b) for a, b in zip(forces[:-1], forces[1:])]
    for key in d:
        if key != "phi0_forces_pN":
            assert f[key] == 0.5 * d[key], key
