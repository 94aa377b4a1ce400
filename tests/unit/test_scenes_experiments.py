"""The experiment scene kinds (thresholds, tank_treading) and measured data in scenes:
what a scene may say, errors before any work, the plan, and the reading and grouping of
data files."""
from pathlib import Path

import numpy as np
import pytest

from pipeline.experiments.data import GROUP_RATIO, MeasurementsError, read_measurements
from pipeline.scenes import SceneError, load_scene, make_plan

ROOT = Path(__file__).resolve().parents[2]
FREQ = ROOT / "data" / "fischer2015_tank_treading_frequency.csv"
ANGLE = ROOT / "data" / "fischer2015_inclination_angle.csv"

TT = '''compute = "tank_treading"
[model]
kind = "deformable"
coefficients = "fixed_fits"
[tank_treading]
outer_viscosities = [28.9]
shear_rates = [10.0, 100.0]
'''


def scene(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_shipped_data_copies_equal_the_shared_files():
    shared = ROOT.parent / "shared" / "data"
    if not shared.is_dir():
        pytest.skip("../shared/data is not beside this checkout")
    for f in (FREQ, ANGLE):
        assert f.read_bytes() == (shared / f.name).read_bytes()


def test_data_files_are_read_with_units_and_outer_viscosity():
    f = read_measurements(FREQ)
    assert f.quantity == "tank_treading_frequency" and f.units == "1"
    assert np.all(f.outer_viscosity_mpas == 28.9) and f.outer_viscosity_source.startswith("header")
    assert len(f.values) == 225
    a = read_measurements(ANGLE)
    assert a.quantity == "inclination_angle" and a.units == "deg" and a.outer_viscosity_source == "column"
    assert sorted(set(a.outer_viscosity_mpas.tolist())) == [10.7, 23.9, 55.9, 104.0]


def test_groups_follow_the_protocols_shear_rates():
    """The frequency file's header names six shear-rate groups with their row counts; the
    grouping finds exactly those, and every group spans less than GROUP_RATIO per step."""
    groups = read_measurements(FREQ).groups()
    assert [g.n for g in groups] == [53, 59, 44, 28, 22, 19]
    assert [round(g.shear_rate_range[0], 2) for g in groups] == [7.61, 15.65, 30.46, 61.94, 128.96, 254.34]
    for g in groups:
        assert g.q25 <= g.median <= g.q75
    a = read_measurements(ANGLE).groups()
    assert sum(g.n for g in a) == 272
    for g1, g2 in zip(a, a[1:]):
        if g1.outer_viscosity_mpas == g2.outer_viscosity_mpas:
            assert g2.shear_rate_range[0] > GROUP_RATIO * g1.shear_rate_range[1]


@pytest.mark.parametrize("text, message", [
    ("a,b\n1,2\n", "shear_rate_1_per_s"),
    ("shear_rate_1_per_s,theta_deg\n1,x\n", "not numbers"),
    ("shear_rate_1_per_s,theta_deg\n-1,2\n", "> 0"),
    ("shear_rate_1_per_s,theta_deg\n1,2\n", "no outer viscosity"),
    ("# only a header\n", "no data rows"),
])
def test_bad_data_files_are_refused_saying_why(tmp_path, text, message):
    p = tmp_path / "d.csv"
    p.write_text(text)
    with pytest.raises(MeasurementsError, match=message):
        read_measurements(p)


def test_tank_treading_scene_plans_both_sets_and_the_measured_conditions(tmp_path):
    text = TT.replace('coefficients = "fixed_fits"', 'coefficients = "shipped"') + \
        '[data]\nfiles = ["fischer2015_tank_treading_frequency.csv"]\n'
    s = load_scene(scene(tmp_path, text))
    assert s.task["groups"] == [[28.9, g.shear_rate_per_s] for g in read_measurements(FREQ).groups()]
    plan = make_plan(s)
    assert [st.name for st in plan.stages] == ["potentials", "tank_treading_calibrated",
                                                "tank_treading_fixed_fits", "outputs"]
    assert plan.as_dict()["units"]["input"] == "physical"


def test_outer_viscosities_default_to_those_of_the_data(tmp_path):
    text = TT.replace("outer_viscosities = [28.9]\n", "") + '[data]\nfiles = ["fischer2015_inclination_angle.csv"]\n'
    assert load_scene(scene(tmp_path, text)).task["outer_viscosities"] == [10.7, 23.9, 55.9, 104.0]


@pytest.mark.parametrize("edit, where", [
    (('[tank_treading]', '[data]\nfiles = ["nope.csv"]\n[tank_treading]'), "data.files"),
    (('kind = "deformable"', 'kind = "deformable"\neta_in = 0.5'), "model.eta_in"),
    (('[tank_treading]', '[physical]\nouter_viscosity = 20.0\n[tank_treading]'), "physical.outer_viscosity"),
    (("shear_rates = [10.0, 100.0]", "shear_rates = {start = 10.0, stop = 5.0}"), "tank_treading.shear_rates.stop"),
    (("shear_rates = [10.0, 100.0]", "shear_rates = [10.0, -1.0]"), "tank_treading.shear_rates"),
    (('coefficients = "fixed_fits"', 'coefficients = "fixed_fits"\n'), None),
])
def test_tank_treading_scene_errors_name_the_key(tmp_path, edit, where):
    text = TT.replace(*edit)
    if where is None:
        load_scene(scene(tmp_path, text))
        return
    with pytest.raises(SceneError, match=where.replace(".", r"\.")):
        load_scene(scene(tmp_path, text))


def test_data_go_with_a_compute_that_predicts_them(tmp_path):
    text = ('compute = "trajectory"\n[model]\nkind = "fixed"\nU_e = 0.7\n'
            '[data]\nfiles = ["fischer2015_tank_treading_frequency.csv"]\n')
    with pytest.raises(SceneError, match="predicts no measured quantity"):
        load_scene(scene(tmp_path, text))


def test_thresholds_scene_defaults_and_refuses_data(tmp_path):
    text = 'compute = "thresholds"\n[model]\nkind = "deformable"\n'
    s = load_scene(scene(tmp_path, text))
    assert s.task["outer_viscosities"] == [5.0, 10.0, 25.0, 50.0, 100.0, 200.0]
    assert [st.name for st in make_plan(s).stages] == ["thresholds", "outputs"]
    with pytest.raises(SceneError, match="no measured quantity"):
        load_scene(scene(tmp_path, text + '[data]\nfiles = ["fischer2015_inclination_angle.csv"]\n'))


def test_a_tank_treading_run_reports_each_group_against_its_quartiles(tmp_path, monkeypatch):
    """A small run (the frequency file, fixed fits): every group's prediction equals the
    model at the group's own (η0, γ̇), 'inside' is q25 ≤ prediction ≤ q75, and the
    report tabulates every group."""
    from pipeline.cache import Cache
    from pipeline.experiments.predictions import tank_treading
    from pipeline.scenes import execute
    from reduced_model.coefficients import FIXED_FITS

    monkeypatch.chdir(tmp_path)
    text = TT.replace("outer_viscosities = [28.9]\n", "") + \
        '[data]\nfiles = ["fischer2015_tank_treading_frequency.csv"]\n[output]\nformats = ["png"]\n'
    plan = make_plan(load_scene(scene(tmp_path, text)), Cache(tmp_path / "cache"))
    run = execute(plan, Cache(tmp_path / "cache"), progress=False)
    numbers = run["summary"]["fischer2015_tank_treading_frequency"]
    groups = read_measurements(FREQ).groups()
    direct = tank_treading(FIXED_FITS, 28.9, [g.shear_rate_per_s for g in groups])["f_over_shear_rate"]
    assert len(numbers["groups"]) == len(groups) == 6
    for row, p in zip(numbers["groups"], direct):
        assert np.isclose(row["predicted_fixed_fits"], p, rtol=1e-12)
        assert row["inside_fixed_fits"] == (row["q25"] <= p <= row["q75"])
    assert numbers["inside"]["fixed_fits"]["inside_quartiles"] == sum(r["inside_fixed_fits"] for r in numbers["groups"])
    report = next(Path(p) for p in run["outputs"] if str(p).endswith("_report.md")).read_text()
    assert report.count("| 28.9 |") == 6 and "inside the quartiles" in report


POP = '''compute = "population"
[model]
kind = "deformable"
[population]
spread = { mu = 0.2, eta_in = 0.3 }
'''


@pytest.mark.parametrize("edit, message", [
    (("mu = 0.2", "kappa = 0.2"), "through a new calibration"),
    (("mu = 0.2", "gamma = 0.2"), "unknown parameter"),
    (("mu = 0.2", "mu = -0.2"), ">= 0"),
    (("[population]", "[population]\ndistribution = \"normal\""), None),
])
def test_population_scene_errors(tmp_path, edit, message):
    text = POP.replace(*edit)
    if message is None:
        s = load_scene(scene(tmp_path, text))
        assert s.task["distribution"] == "normal"
        with pytest.raises(SceneError, match="use lognormal"):
            load_scene(scene(tmp_path, text.replace("eta_in = 0.3", "eta_in = 0.6")))
        return
    with pytest.raises(SceneError, match=message):
        load_scene(scene(tmp_path, text))


def test_population_scene_plan(tmp_path):
    s = load_scene(scene(tmp_path, POP))
    assert s.task["samples"] == 1000 and s.task["outer_viscosities"] == [20.0] and s.task["shear_rates"] == []
    assert s.task["spread"] == {"mu": 0.2, "eta_in": 0.3}
    assert [st.name for st in make_plan(s).stages] == ["population", "outputs"]
