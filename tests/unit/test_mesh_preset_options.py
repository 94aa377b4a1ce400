"""Mesh accuracy presets (issue 6, item 2): the table, its validation, calibrate(preset=...)
and ``rbcshear calibrate --preset`` (no mesh work here; the physics is checked in
tests/physics/test_mesh_presets.py)."""
import pytest

from mesh_sim import presets as MP
from pipeline.calibration.options import DEFAULT_OPTIONS, preset_arguments
from pipeline.calibration.protocol import calibrate
from pipeline.commands.calibration import MESH_PRESETS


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
