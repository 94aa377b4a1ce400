"""Plans: the stages each scene needs, the model picked, and the command-line interface
scripts rely on (`rbcshear scenes --json`, `rbcshear run --dry-run --json`)."""
from __future__ import annotations

import json
import textwrap

import pytest

from pipeline.cache import Cache
from pipeline.cli import main
from pipeline.scenes import bundled_scenes, load_scene, make_plan

#: bundled scene → (model, coefficients, stages)
EXPECTED = {
    "calibration": ("mesh", "calibrate", ["calibration", "outputs"]),
    "calibration_sensitivity": ("mesh", "calibrate", ["sensitivity", "outputs"]),
    "deformable_Fa_dynamics": ("deformable", "shipped", ["potentials", "trajectory_calibrated", "sweep_calibrated",
                                                         "trajectory_fixed_fits", "sweep_fixed_fits", "outputs"]),
    "family": ("mesh", "calibrate", ["family", "outputs"]),
    "mesh_flow_checks": ("mesh", "none", ["flow_checks", "outputs"]),
    "mesh_flow_vs_reduced": ("mesh", "shipped", ["potentials", "flow_mesh", "flow_reduced", "outputs"]),
    "mesh_flow_transition": ("mesh", "shipped", ["potentials", "flow_mesh", "flow_reduced", "outputs"]),
    "deformable_frequencies": ("deformable", "fixed_fits", ["sweep", "outputs"]),
    "effective_force": ("mesh", "shipped", ["potentials", "snapshot", "outputs"]),
    "deformable_phase_lag": ("deformable", "fixed_fits", ["sweep", "outputs"]),
    "deformable_regime_map": ("deformable", "fixed_fits", ["sweep", "outputs"]),
    "deformable_swinging": ("deformable", "fixed_fits", ["sweep", "transitions", "outputs"]),
    "deformable_tumbling": ("deformable", "fixed_fits", ["sweep", "transitions", "outputs"]),
    "hysteresis_F4": ("fixed", "none", ["sweep_up", "sweep_down", "outputs"]),
    "hysteresis_Fa": ("fixed", "none", ["sweep_up", "sweep_down", "outputs"]),
    "ks_regime_map": ("ks", "none", ["ks_closed_form", "outputs"]),
    "lock_window_1to1": ("fixed", "none", ["lock_window", "sweep", "outputs"]),
    "main": ("deformable", "shipped", ["potentials", "comparison", "sweep_calibrated", "band_calibrated",
                                       "sweep_fixed_fits", "band_fixed_fits", "outputs"]),
    "physical_units": ("deformable", "fixed_fits", ["trajectory", "outputs"]),
    "regime_map_aspect": ("fixed", "none", ["sweep", "outputs"]),
    "regime_map_viscosity": ("fixed", "none", ["sweep", "outputs"]),
    "return_map_1to1": ("fixed", "none", ["return_map", "outputs"]),
    "staircase_F0": ("fixed", "none", ["sweep", "outputs"]),
    "trajectories_F0": ("fixed", "none", ["trajectory", "outputs"]),
    "transitions": ("deformable", "fixed_fits", ["transitions", "outputs"]),
    "thresholds": ("deformable", "shipped", ["potentials", "thresholds_calibrated", "thresholds_fixed_fits",
                                             "outputs"]),
    "population": ("deformable", "shipped", ["potentials", "population", "outputs"]),
    "experiments_tank_treading": ("deformable", "shipped", ["potentials", "tank_treading_calibrated",
                                                            "tank_treading_fixed_fits", "outputs"]),
}


def test_every_bundled_scene_has_an_expected_plan():
    assert sorted(p.stem for p in bundled_scenes()) == sorted(EXPECTED)


@pytest.mark.parametrize("path", bundled_scenes(), ids=lambda p: p.stem)
def test_bundled_scene_plan(path, tmp_path):
    scene = load_scene(path)
    plan = make_plan(scene, Cache(tmp_path / "cache"))
    model, coefficients, stages = EXPECTED[scene.name]
    assert plan.model == model
    assert plan.coefficients == coefficients
    assert [s.name for s in plan.stages] == stages
    assert all(not s.cached for s in plan.stages)          # an empty cache
    assert all(s.why for s in plan.stages)
    # mesh work only where the scene asks for a calibration
    assert ("calibration" in stages) == (scene.compute == "calibration" or
                                         scene.model.coefficients == "calibrate")


def test_dependents_of_an_input_share_its_key(tmp_path):
    """Two scenes with the same sweep get the same sweep key (computed once, reused)."""
    cache = Cache(tmp_path)
    a = make_plan(load_scene(next(p for p in bundled_scenes() if p.stem == "deformable_swinging")), cache)
    b = make_plan(load_scene(next(p for p in bundled_scenes() if p.stem == "deformable_phase_lag")), cache)
    assert a.stage("sweep").key == b.stage("sweep").key
    assert a.stage("outputs").key != b.stage("outputs").key


def _scene(tmp_path, text):
    p = tmp_path / "s.toml"
    p.write_text(textwrap.dedent(text))
    return load_scene(p)


def test_no_barrier_uses_the_closed_form(tmp_path):
    scene = _scene(tmp_path, """\
    compute = "staircase"
    [model]
    axes = [1.0, 0.4, 0.8]
    [sweep.x]
    parameter = "eta_eff"
    start = 0.5
    stop = 5.0
    points = 4
    """)
    plan = make_plan(scene, Cache(tmp_path / "c"))
    assert plan.model == "ks"
    assert [s.name for s in plan.stages] == ["ks_closed_form", "outputs"]


def test_zero_E0_uses_the_closed_form(tmp_path):
    scene = _scene(tmp_path, """\
    compute = "staircase"
    [model]
    axes = [1.0, 0.4, 0.8]
    E0 = 0.0
    [sweep.x]
    parameter = "shear_rate"
    start = 0.1
    stop = 1.0
    points = 3
    """)
    assert make_plan(scene, Cache(tmp_path / "c")).model == "ks"


def test_a_barrier_needs_two_variables(tmp_path):
    scene = _scene(tmp_path, """\
    compute = "staircase"
    [model]
    axes = [1.0, 0.4, 0.8]
    [sweep.x]
    parameter = "U_e"
    start = 0.0
    stop = 1.0
    points = 3
    """)
    plan = make_plan(scene, Cache(tmp_path / "c"))
    assert plan.model == "fixed" and [s.name for s in plan.stages] == ["sweep", "outputs"]


def test_deformable_is_picked_from_its_keys(tmp_path):
    scene = _scene(tmp_path, """\
    compute = "trajectory"
    [model]
    eta_in = 0.5
    shear_rate = 0.1
    """)
    plan = make_plan(scene, Cache(tmp_path / "c"))
    assert plan.model == "deformable" and plan.coefficients == "fixed_fits"


def test_calibrate_now_plans_mesh_work(tmp_path):
    scene = _scene(tmp_path, """\
    compute = "transitions"
    [model]
    eta_in = 0.5
    coefficients = "calibrate"
    """)
    plan = make_plan(scene, Cache(tmp_path / "c"))
    assert [s.name for s in plan.stages] == ["calibration", "transitions", "outputs"]
    assert plan.stage("transitions").inputs == ["calibration"]


def test_force_unknown_stage_is_refused(tmp_path):
    scene = load_scene(next(p for p in bundled_scenes() if p.stem == "staircase_F0"))
    with pytest.raises(ValueError, match="no stage 'figures'.*sweep, outputs"):
        make_plan(scene, Cache(tmp_path), force=("figures",))


def test_force_marks_dependents(tmp_path):
    scene = load_scene(next(p for p in bundled_scenes() if p.stem == "main"))
    plan = make_plan(scene, Cache(tmp_path), force=("comparison",))
    forced = {s.name for s in plan.stages if s.forced}
    # the band stages place their points from the comparison's transitions
    assert forced == {"comparison", "band_calibrated", "band_fixed_fits", "outputs"}


# --- command line ---------------------------------------------------------------------
def test_scenes_json(capsys):
    assert main(["scenes", "--json"]) == 0
    items = json.loads(capsys.readouterr().out)
    assert isinstance(items, list) and len(items) == len(EXPECTED)
    for item in items:
        assert set(item) == {"name", "path", "figure", "summary"}
        assert item["summary"]
        assert item["figure"], f"{item['name']}: say which of the paper's figures it reproduces (or \"none\")"


def test_scenes_table_one_line_each(capsys):
    assert main(["scenes"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == len(EXPECTED)


def test_dry_run_json_keys(capsys, tmp_path, monkeypatch):
    monkeypatch.setenv("RBCSHEAR_CACHE", str(tmp_path / "cache"))
    monkeypatch.chdir(tmp_path)
    assert main(["run", "staircase_F0", "--dry-run", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["model"] == "fixed"
    assert out["coefficients"] == "none"
    assert [s["name"] for s in out["stages"]] == ["sweep", "outputs"]
    for s in out["stages"]:
        assert set(s) >= {"name", "cached", "why"} and s["cached"] is False
    assert not (tmp_path / "cache").exists()        # a dry run does nothing
    assert not (tmp_path / "rbcshear-out").exists()


def test_bad_scene_fails_in_one_line_before_any_work(capsys, tmp_path, monkeypatch):
    monkeypatch.setenv("RBCSHEAR_CACHE", str(tmp_path / "cache"))
    monkeypatch.chdir(tmp_path)
    bad = tmp_path / "bad.toml"
    bad.write_text('compute = "staircase"\n[model]\nkind = "fixed"\nU_e = 0.5\nsheer = 1\n')
    assert main(["run", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "bad.toml: line 5: model.sheer: unknown key" in err
    assert not (tmp_path / "cache").exists()
    assert not (tmp_path / "rbcshear-out").exists()


def test_main_scene_without_the_shipped_file_stops_clearly(capsys, tmp_path, monkeypatch):
    """Without data/calibration_N578.h5 the main scene stops before any work, saying why."""
    import pipeline.scenes.model_choice as model_choice
    monkeypatch.setattr(model_choice, "SHIPPED_CALIBRATION", tmp_path / "calibration_N578.h5")
    monkeypatch.setenv("RBCSHEAR_CACHE", str(tmp_path / "cache"))
    monkeypatch.chdir(tmp_path)
    assert main(["run", "main"]) == 2
    err = capsys.readouterr().err
    assert "calibration_N578.h5" in err and "does not exist yet" in err and "rbcshear calibrate" in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "rbcshear-out").exists()
    assert not (tmp_path / "cache" / "entries").exists()
