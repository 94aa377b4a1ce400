"""Scene files: validation before any work, with file, line, key path and accepted values."""
from __future__ import annotations

import math
import textwrap

import pytest

from pipeline.scenes import SceneError, find_line, load_scene

GOOD = """\
name = "t"
summary = "a test scene"
compute = "staircase"

[model]
kind = "fixed"
axes = [1.0, 0.25, 1.0]
eta_eff = 1.0

[sweep.x]
parameter = "U_e"
start = 0.7
stop = 0.85
points = 5
"""


def write(tmp_path, text, name="scene.toml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def error_of(tmp_path, text) -> str:
    with pytest.raises(SceneError) as info:
        load_scene(write(tmp_path, text))
    return str(info.value)


def test_good_scene_loads(tmp_path):
    scene = load_scene(write(tmp_path, GOOD))
    assert scene.name == "t" and scene.compute == "staircase"
    assert scene.model.kind == "fixed"
    assert len(scene.axes[0].values) == 5


def test_unknown_key_names_file_line_key_and_accepted(tmp_path):
    text = GOOD.replace("eta_eff = 1.0", "eta_eff = 1.0\nviscosity = 2.0")
    msg = error_of(tmp_path, text)
    assert "scene.toml" in msg
    assert "line 9" in msg
    assert "model.viscosity" in msg
    assert "accepted keys" in msg and "eta_eff" in msg and "axes" in msg


def test_impossible_value_message_format(tmp_path):
    text = """\
    compute = "trajectory"
    [model]
    kind = "deformable"
    shear_rate = 0.1
    eta_in = -1
    """
    msg = error_of(tmp_path, text)
    assert msg.endswith("line 5: model.eta_in: must be > 0, got -1")
    assert "scene.toml" in msg


def test_wrong_type(tmp_path):
    msg = error_of(tmp_path, GOOD.replace("points = 5", 'points = "five"'))
    assert "sweep.x.points" in msg and "must be an integer" in msg and "line 14" in msg


def test_bool_is_not_a_number(tmp_path):
    msg = error_of(tmp_path, GOOD.replace("eta_eff = 1.0", "eta_eff = true"))
    assert "model.eta_eff" in msg and "must be a number" in msg


def test_enum_lists_accepted_values(tmp_path):
    msg = error_of(tmp_path, GOOD.replace('compute = "staircase"', 'compute = "staircases"'))
    assert "compute" in msg and "trajectory" in msg and "phase_diagram" in msg and "line 3" in msg


def test_unknown_table(tmp_path):
    msg = error_of(tmp_path, GOOD + '\n[outputs]\nfolder = "x"\n')
    assert "outputs" in msg and "accepted keys" in msg and "output" in msg


def test_table_for_another_compute_is_refused(tmp_path):
    msg = error_of(tmp_path, GOOD + "\n[trajectory]\nt_end = 10.0\n")
    assert "[trajectory] applies only to compute" in msg


def test_invalid_toml(tmp_path):
    msg = error_of(tmp_path, "compute = \n")
    assert "not valid TOML" in msg and "scene.toml" in msg


def test_missing_file(tmp_path):
    with pytest.raises(SceneError, match="no such scene file"):
        load_scene(tmp_path / "absent.toml")


@pytest.mark.parametrize("change, key", [
    (('axes = [1.0, 0.25, 1.0]', 'axes = [0.25, 1.0, 1.0]'), "model.axes"),
    (('points = 5', 'points = 5\nspacing = "log"\n'), None),       # log from 0.7: fine
    (('start = 0.7', 'start = -0.1'), "sweep.x"),                  # U_e < 0 at a point
    (('parameter = "U_e"', 'parameter = "eta_in"'), "sweep.x.parameter"),
    (('kind = "fixed"', 'kind = "ks"'), "sweep.x.parameter"),      # ks sweeps no U_e
])
def test_cross_checks(tmp_path, change, key):
    text = GOOD.replace(*change)
    if key is None:
        load_scene(write(tmp_path, text))
        return
    assert key in error_of(tmp_path, text)


def test_mixed_model_keys_with_auto(tmp_path):
    msg = error_of(tmp_path, """\
    compute = "trajectory"
    [model]
    axes = [1.0, 0.5, 1.0]
    U_e = 0.3
    eta_in = 0.5
    """)
    assert "model.kind" in msg and "cannot choose" in msg


def test_physical_and_reduced_conflict(tmp_path):
    msg = error_of(tmp_path, """\
    compute = "trajectory"
    [model]
    kind = "deformable"
    eta_in = 0.5
    [physical]
    shear_rate = 30.0
    outer_viscosity = 20.0
    """)
    assert "physical.outer_viscosity" in msg and "model.eta_in" in msg


def test_physical_inputs_converted(tmp_path):
    scene = load_scene(write(tmp_path, """\
    compute = "trajectory"
    [model]
    kind = "deformable"
    [physical]
    shear_rate = 30.0
    outer_viscosity = 20.0
    """))
    r0 = math.sqrt(135.0 / (4.0 * math.pi)) * 1e-6   # R0 = √(S/4π), m (spec 0)
    tau = 20e-3 * r0 / 6e-6                            # τ = η0 R0 / μ, s
    assert scene.model.eta_in == pytest.approx(0.5)
    assert scene.model.shear_rate == pytest.approx(30.0 * tau, rel=1e-6)
    assert "shear_rate" in scene.model.units and "eta_in" in scene.model.units


def test_comparison_needs_a_calibrated_set(tmp_path):
    msg = error_of(tmp_path, """\
    compute = "comparison"
    [model]
    kind = "deformable"
    eta_in = 0.5
    """)
    assert "model.coefficients" in msg and "shipped" in msg


def test_coefficients_file_must_exist(tmp_path):
    msg = error_of(tmp_path, """\
    compute = "transitions"
    [model]
    kind = "deformable"
    eta_in = 0.5
    coefficients = "file"
    coefficients_file = "nope.h5"
    """)
    assert "model.coefficients_file" in msg and "no such file" in msg and "line 6" in msg


def test_plots_checked_against_the_model(tmp_path):
    msg = error_of(tmp_path, GOOD + '\n[output]\nplots = ["swinging"]\n')
    assert "output.plots" in msg and "deformable" in msg


def test_resolution_full_uses_more_points(tmp_path):
    p = write(tmp_path, GOOD.replace("points = 5", "points = 5\nfull_points = 17"))
    assert len(load_scene(p).axes[0].values) == 5
    assert len(load_scene(p, resolution="full").axes[0].values) == 17


def test_find_line_handles_inline_tables_and_headers():
    text = 'a = 1\n[sweep]\nx = { parameter = "U_e", start = 0.1 }\n[model]\neta_in = 2\n'
    assert find_line(text, "sweep.x.start") == 3
    assert find_line(text, "model.eta_in") == 5
    assert find_line(text, "model") == 4


def test_sweep_speed_keys(tmp_path):
    # adaptive refines a phase diagram's boundaries; a staircase needs every point
    msg = error_of(tmp_path, GOOD.replace("[sweep.x]", "[sweep]\nadaptive = true\n\n[sweep.x]"))
    assert "sweep.adaptive" in msg and "phase_diagram" in msg and "line 11" in msg
    msg = error_of(tmp_path, GOOD.replace("[sweep.x]", "[sweep]\nbatch_size = 0\n\n[sweep.x]"))
    assert "sweep.batch_size" in msg and ">= 1" in msg
    msg = error_of(tmp_path, GOOD.replace("[sweep.x]", "[sweep]\nearly_stop = 1\n\n[sweep.x]"))
    assert "sweep.early_stop" in msg
    msg = error_of(tmp_path, GOOD.replace("[sweep.x]", "[accuracy]\nsettle_tol = -1\n\n[sweep.x]"))
    assert "accuracy.settle_tol" in msg
    scene = load_scene(write(tmp_path, GOOD.replace(
        "[sweep.x]", "[sweep]\nearly_stop = false\nscheduler = \"tcp://10.0.0.1:8786\"\n\n[sweep.x]")))
    assert scene.sweep_options["scheduler"] == "tcp://10.0.0.1:8786"
    assert scene.sweep_options["early_stop"] is False


def test_early_stop_and_adaptive_enter_the_stage_key_but_the_scheduler_does_not(tmp_path):
    from pipeline.cache import Cache
    from pipeline.scenes import make_plan
    cache = Cache(tmp_path / "cache")

    def key(text):
        plan = make_plan(load_scene(write(tmp_path, text)), cache)
        return plan.stage("sweep").key

    base = key(GOOD)
    assert key(GOOD.replace("[sweep.x]", "[sweep]\nearly_stop = false\n\n[sweep.x]")) != base
    assert key(GOOD.replace("[sweep.x]", "[sweep]\nscheduler = \"tcp://h:1\"\nbatch_size = 3\n\n[sweep.x]")) == base
    assert key(GOOD.replace("[sweep.x]", "[accuracy]\nsettle_tol = 1e-7\n\n[sweep.x]")) != base
