"""Scene outputs against independent physics: closed forms against integration, counts
against root finding, hysteresis only where two cycles coexist, physical units."""
from __future__ import annotations

import math
import textwrap

import numpy as np
import pytest

import sys
from pathlib import Path

from pipeline.cache import Cache, read_tree
from pipeline.commands.scenes import run_scene
from pipeline.scenes import SHIPPED_CALIBRATION, bundled_scenes

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from results_layout import layout_problems  # noqa: E402


def run(tmp_path, name, text):
    path = tmp_path / f"{name}.toml"
    path.write_text(textwrap.dedent(text).replace("NAME", name))
    result = run_scene(path, cache=Cache(tmp_path / "cache"), log=None, progress=False)
    file = tmp_path / "out" / name / f"{name}_results.h5"
    assert layout_problems(file) == []
    return result, read_tree(file)["stages"]


@pytest.fixture
def here(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


KS_MAP = """\
name = "NAME"
compute = "phase_diagram"
[model]
kind = "KIND"
axes = [1.0, 0.3, 0.9]
U_e = 0.0
[sweep.x]
parameter = "eta_eff"
values = [0.5, 2.0, 4.0, 8.0]
[sweep.y]
parameter = "aspect"
values = [0.2, 0.5, 0.8]
[output]
folder = "out/NAME"
formats = ["png"]
"""


def test_closed_form_scene_matches_integration(here):
    """U_e = 0: the plan answers with the KS closed form; the same scene integrated
    (kind = "fixed") must give the same regimes and frequencies (spec 1.2)."""
    closed, a = run(here, "ks_auto", KS_MAP.replace("KIND", "auto"))
    integrated, b = run(here, "ks_fixed", KS_MAP.replace("KIND", "fixed"))
    assert closed["model"] == "ks" and [s["name"] for s in closed["stages"]][0] == "ks_closed_form"
    assert integrated["model"] == "fixed" and integrated["stages"][0]["name"] == "sweep"
    cf, num = a["ks_closed_form"], b["sweep"]
    assert list(cf["regime_names"].ravel()) == list(num["regime_names"].ravel())
    assert {"TT", "TB"} <= set(cf["regime_names"].ravel())       # both sides of η_c*
    np.testing.assert_allclose(num["f_phi"], cf["f_phi"], rtol=1e-6)
    np.testing.assert_allclose(num["f_theta"], cf["f_theta"], rtol=1e-6, atol=1e-12)


def test_staircase_1to1_plateau_lies_inside_the_root_finding_window(here):
    """Counts (a sweep) and saddle-nodes of the return map (lock_window) agree."""
    _, win = run(here, "window", """\
    name = "NAME"
    compute = "lock_window"
    [model]
    kind = "fixed"
    axes = [1.0, 0.25, 1.0]
    [lock_window]
    bracket = [0.775, 0.795]
    check = false
    branches = false
    figure_points = 0
    [output]
    folder = "out/NAME"
    formats = ["png"]
    """)
    w = win["lock_window"]["window"]
    lower, upper = w["lower"], w["upper"]
    assert 0.775 < lower < upper < 0.795
    _, st = run(here, "stair", """\
    name = "NAME"
    compute = "staircase"
    [model]
    kind = "fixed"
    axes = [1.0, 0.25, 1.0]
    [sweep.x]
    parameter = "U_e"
    start = 0.770
    stop = 0.795
    points = 26
    [output]
    folder = "out/NAME"
    formats = ["png"]
    """)
    s = st["sweep"]
    u = s["coords"]["U_e"]
    one = (s["regime"] == 2) & (s["ratio_p"] == 1) & (s["ratio_q"] == 1)
    margin = 0.1 * (upper - lower)
    assert np.all(one[(u > lower + margin) & (u < upper - margin)])
    assert not np.any(one[(u < lower - margin) | (u > upper + margin)])


def test_hysteresis_only_where_two_stable_cycles_coexist(here):
    """Fa (axes 1:0.25:1, η_eff* = 3): increasing and decreasing continuation sweeps sit
    on different 1:1 branches only inside the coexistence interval found by root
    finding (spec 1.4)."""
    _, win = run(here, "fa_window", """\
    name = "NAME"
    compute = "lock_window"
    [model]
    kind = "fixed"
    potential = "Fa"
    axes = [1.0, 0.25, 1.0]
    eta_eff = 3.0
    [lock_window]
    bracket = [0.175, 0.2625]
    check = false
    figure_points = 0
    [output]
    folder = "out/NAME"
    formats = ["png"]
    """)
    coex = win["lock_window"]["window"]["coexistence"]
    intervals = list(coex.values()) if isinstance(coex, dict) else coex
    assert len(intervals) == 1
    lo, hi = intervals[0]["from"], intervals[0]["to"]
    result, st = run(here, "fa_hyst", """\
    name = "NAME"
    compute = "staircase"
    [model]
    kind = "fixed"
    potential = "Fa"
    axes = [1.0, 0.25, 1.0]
    eta_eff = 3.0
    [sweep]
    continuation = "both"
    [sweep.x]
    parameter = "U_e"
    start = 0.205
    stop = 0.232
    points = 15
    [output]
    folder = "out/NAME"
    formats = ["png"]
    """)
    up, down = st["sweep_up"], st["sweep_down"]
    u = up["coords"]["U_e"]
    one = (up["ratio_p"] == 1) & (up["ratio_q"] == 1) & (down["ratio_p"] == 1) & (down["ratio_q"] == 1)
    d = np.abs(((up["section_phi"] - down["section_phi"]) + 0.5 * math.pi) % math.pi - 0.5 * math.pi)
    differ = one & (d > 1e-2)
    spacing = u[1] - u[0]
    assert differ.any()
    assert np.all((u[differ] > lo - spacing) & (u[differ] < hi + spacing))
    assert result["summary_numbers"]["hysteresis"]["points_on_different_1:1_branches"] == int(differ.sum())


def test_deformable_counts_agree_with_the_transition_search(here):
    """TB below γ̇*_tb and TT above γ̇*_tt (root finding on the section maps) in a count
    sweep of the deformable cell; γ̇*_tb < γ̇*_tt with intermittent/locked between."""
    result, st = run(here, "deform", """\
    name = "NAME"
    compute = "staircase"
    [model]
    kind = "deformable"
    eta_in = 0.5
    [sweep.x]
    parameter = "shear_rate"
    start = 0.008
    stop = 0.04
    points = 7
    spacing = "log"
    [accuracy]
    preset = "fast"
    [output]
    folder = "out/NAME"
    formats = ["png"]
    plots = ["swinging", "tumbling"]
    """)
    tr = st["transitions"]
    g_tb, g_tt = float(tr["shear_rate_tb"][0]), float(tr["shear_rate_tt"][0])
    assert 0 < g_tb < g_tt
    s = st["sweep"]
    g = s["coords"]["shear_rate"]
    names = s["regime_names"]
    assert all(n == "TB" for n in names[g < 0.95 * g_tb])
    assert all(n == "TT" for n in names[g > 1.05 * g_tt])
    assert (g < 0.95 * g_tb).any() and (g > 1.05 * g_tt).any()
    # physical shear rates: η0 = η_in/η_in* = 20 mPa·s, τ = η0 R0/μ
    tau = 20e-3 * math.sqrt(135 / (4 * math.pi)) * 1e-6 / 6e-6
    row = result["summary_numbers"]["transitions"]["transitions"][0]
    assert row["shear_rate_tb_per_s"] == pytest.approx(g_tb / tau, rel=1e-9)


def test_physical_inputs_give_revolutions_per_second_and_seconds(here):
    result, st = run(here, "phys", """\
    name = "NAME"
    compute = "trajectory"
    [model]
    kind = "deformable"
    [physical]
    shear_rate = 30.0
    outer_viscosity = 20.0
    [trajectory]
    t_end = 60.0
    samples = 601
    [output]
    folder = "out/NAME"
    formats = ["png"]
    """)
    runv = st["trajectory"]["runs"]["run_0"]
    tau = 20e-3 * math.sqrt(135 / (4 * math.pi)) * 1e-6 / 6e-6
    assert runv["point"]["shear_rate"] == pytest.approx(30.0 * tau, rel=1e-9)
    assert runv["point"]["eta_in"] == pytest.approx(0.5)
    assert runv["classification"]["regime"] == "TT"        # γ̇* ≈ 0.33 ≫ γ̇*_tt
    # revolutions per second: f_φ counts half-turns per unit strain, γ̇ = 30 s⁻¹
    assert runv["f_phi_rev_per_s"] == pytest.approx(runv["classification"]["f_phi"] * 30.0 / 2, rel=1e-12)
    assert "f_phi_hz" not in runv
    np.testing.assert_allclose(runv["t_seconds"], runv["t"] / 30.0, rtol=1e-12)
    assert result["units"]["input"] == "physical"
    csv = here / "out" / "phys" / "phys_trajectory_0.csv"
    data = np.loadtxt(csv, delimiter=",", comments="#", skiprows=2)
    header = csv.read_text().splitlines()[1].split(",")
    assert header == ["t_reduced", "t_s", "theta_rad", "phi_rad", "alpha13"]
    np.testing.assert_allclose(data[:, 1], data[:, 0] / 30.0, rtol=1e-9)


@pytest.mark.slow
def test_main_scene(here):
    """The main job: shipped calibration vs fixed fits (needs data/calibration_N578.h5)."""
    if not SHIPPED_CALIBRATION.exists():
        pytest.skip("data/calibration_N578.h5 is not there yet (written by `rbcshear calibrate`)")
    path = next(p for p in bundled_scenes() if p.stem == "main")
    result = run_scene(path, cache=Cache(here / "cache"), log=None, progress=False)
    numbers = result["summary_numbers"]
    for label in ("calibrated", "fixed_fits"):
        tb, tt = numbers[label]["shear_rate_tb"], numbers[label]["shear_rate_tt"]
        assert tb and tt and 0 < tb < tt
    # issue 4: the calibrated transitions lie within a factor of three of the fixed fits'
    for k in ("shear_rate_tb", "shear_rate_tt"):
        assert 1 / 3 < numbers[f"{k}_ratio_calibrated_over_fixed"] < 3
    assert any(f.endswith("main_report.md") for f in result["outputs"])
    assert any(f.endswith("main_frequencies.png") for f in result["outputs"])
