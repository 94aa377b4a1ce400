"""The membrane-in-flow scenes (issue 22): their tables refuse bad values by name before
any work, the fitted orders are those of the closed forms, and a small mesh_flow_vs_reduced
run starts the mesh and the reduced model from one state and writes a self-describing
results file. (The bundled scenes' own numbers: docs/flow.md §7.)"""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from results_layout import layout_problems, results_files  # noqa: E402

from mesh_sim.flow_checks import convergence_order, quadrature_errors  # noqa: E402
from pipeline.cli import main  # noqa: E402
from pipeline.scenes import SceneError, load_scene  # noqa: E402
from pipeline.scenes.flow_scenes import MU_OVER_R0_PA, regime_of_stress  # noqa: E402


def test_convergence_order_reads_the_power_of_h():
    ns = np.array([162, 642, 2562])
    assert convergence_order(ns, 3.0 * ns ** -0.5) == pytest.approx(1.0)      # error ∝ h
    assert convergence_order(ns, 3.0 * ns ** -1.0) == pytest.approx(2.0)      # error ∝ h²
    assert convergence_order(ns, 0.1 * ns ** 0.5) == pytest.approx(-1.0)      # growing: negative
    assert math.isnan(convergence_order([162], [0.1]))


def test_the_sphere_single_layer_converges_at_first_order():
    e = [quadrature_errors(n) for n in (162, 642)]
    order = convergence_order([162, 642], [x["translation"] for x in e])
    assert 1.0 < order < 1.8                       # Stokes drag u = 2Rf/3η, first-order rule
    assert e[1]["translation"] < 0.02 and e[1]["pressure"] < 0.005


def test_shear_stress_maps_to_the_reduced_shear_rate_of_spec_0():
    assert MU_OVER_R0_PA == pytest.approx(6e-6 / 3.2776e-6, rel=1e-4)   # μ/R0 = 1.83 Pa


def test_regime_boundary_along_the_stress():
    pts = [{"shear_stress_Pa": t, "viscosity_ratio": 1.0, "mesh": {"regime": r}}
           for t, r in ((0.05, "TB"), (0.2, "undetermined"), (1.0, "TT"), (2.0, "TT"))]
    assert regime_of_stress(pts, 1.0) == {"last_not_TT_Pa": 0.2, "first_TT_Pa": 1.0}
    assert regime_of_stress(pts, 0.5) == {"last_not_TT_Pa": None, "first_TT_Pa": None}


@pytest.mark.parametrize("table, word", [
    ("[mesh_flow_checks]\nvertices = [162, 162]\n", "must differ"),
    ("[mesh_flow_checks]\nvertices = [162, 5000]\n", "mesh_flow_checks.vertices"),
    ("[mesh_flow_checks]\ncapillary_number = 0.5\n", "capillary_number"),
    ("[model]\neta_in = 1.0\n", "model.eta_in"),
])
def test_checks_table_refuses_bad_values_by_name(tmp_path, table, word):
    p = tmp_path / "s.toml"
    p.write_text('compute = "mesh_flow_checks"\n' + table)
    with pytest.raises(SceneError, match=word) as err:
        load_scene(p)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("table, word", [
    ("viscosity_ratios = [20.0]\n", "viscosity_ratios"),
    ("shear_stresses_Pa = [-1.0]\n", "shear_stresses_Pa"),
    ("strain = 5.0\n", "strain"),
    ("vertices = 50\n", "vertices"),
    ("tol = 0.1\n", "tol"),                     # the comparison has no search
])
def test_runs_table_refuses_bad_values_by_name(tmp_path, table, word):
    p = tmp_path / "s.toml"
    p.write_text('compute = "mesh_flow_vs_reduced"\n[mesh_flow_vs_reduced]\n' + table)
    with pytest.raises(SceneError, match=word):
        load_scene(p)


def test_small_mesh_beside_the_reduced_model(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("RBCSHEAR_CACHE", str(tmp_path / "cache"))
    monkeypatch.chdir(tmp_path)
    scene = tmp_path / "vs.toml"
    scene.write_text('name = "vs"\ncompute = "mesh_flow_vs_reduced"\n[mesh_flow_vs_reduced]\n'
                     'shear_stresses_Pa = [2.0]\nstrain = 10.0\nvertices = 120\n')
    assert main(["run", str(scene), "--no-progress", "--json"]) in (0, None)
    out = json.loads(capsys.readouterr().out)
    assert [s["name"] for s in out["stages"]] == ["potentials", "flow_mesh", "flow_reduced", "outputs"]
    pt = out["summary_numbers"]["points"][0]
    assert pt["reduced_shear_rate"] == pytest.approx(2.0 / MU_OVER_R0_PA)
    # in strong shear the membrane inclines into the extensional quadrant of the flow
    assert 0.0 < pt["mesh"]["theta_mean_deg"] < 45.0
    import h5py
    with h5py.File(tmp_path / "rbcshear-out/vs/vs_results.h5") as fh:
        m = fh["stages/flow_mesh/points/point_0"]
        r = fh["stages/flow_reduced/points/point_0"]
        for key in ("theta_rad", "phi_rad", "alpha13"):     # one start for both
            assert r[key][0] == pytest.approx(m[key][0], abs=1e-9)
        assert r["strain"][-1] == pytest.approx(m["strain"][-1])
    assert (tmp_path / "rbcshear-out/vs/vs_trajectories.png").is_file()
    assert [p for f in results_files(tmp_path) for p in layout_problems(f)] == []


def test_run_all_leaves_the_slow_mesh_scenes_to_include_calibration(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("RBCSHEAR_CACHE", str(tmp_path / "cache"))
    monkeypatch.chdir(tmp_path)
    assert main(["run", "--all", "--dry-run", "--json"]) in (0, None)
    names = {s["scene"] for s in json.loads(capsys.readouterr().out)["scenes"]}
    assert "mesh_flow_checks" in names
    assert not names & {"mesh_flow_vs_reduced", "mesh_flow_transition", "calibration", "family"}
    assert main(["run", "--all", "--dry-run", "--include-calibration", "--json"]) in (0, None)
    names = {s["scene"] for s in json.loads(capsys.readouterr().out)["scenes"]}
    assert {"mesh_flow_vs_reduced", "mesh_flow_transition", "calibration"} <= names


def test_mesh_runs_on_a_dask_scheduler_equal_the_local_ones(tmp_path, monkeypatch):
    """--scheduler: the mesh runs are tasks on the cluster (one in-process worker here, so the
    test takes one core); the trajectories are the same numbers, the stage keys the same."""
    pytest.importorskip("distributed")
    from distributed import Client, LocalCluster

    from pipeline.cache import Cache
    from pipeline.commands.scenes import run_scene
    scene = tmp_path / "vs.toml"
    scene.write_text('name = "vs"\ncompute = "mesh_flow_vs_reduced"\n[mesh_flow_vs_reduced]\n'
                     'shear_stresses_Pa = [1.0, 2.0]\nstrain = 10.0\nvertices = 110\n'
                     '[output]\nfolder = "out"\nformats = []\nreport = false\n')
    monkeypatch.chdir(tmp_path)
    local = run_scene(scene, cache=Cache(tmp_path / "c1"), progress=False, log=None)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None,
                      silence_logs=40) as cluster, Client(cluster) as client:
        remote = run_scene(scene, cache=Cache(tmp_path / "c2"), progress=False, log=None,
                           scheduler=client.scheduler.address)
    assert [s["key"] for s in local["stages"]] == [s["key"] for s in remote["stages"]]
    import h5py
    with h5py.File(tmp_path / "out/vs_results.h5") as fh:       # the second run's: on the cluster
        assert fh["stages/flow_mesh"].attrs["where"].startswith("dask tcp://") or \
            fh["stages/flow_mesh"].attrs["where"].startswith("dask inproc://")
    drop = ("wall_s",)

    def same(a, b):
        return {k: v for k, v in a.items() if k not in drop} == {k: v for k, v in b.items() if k not in drop}
    for p, q in zip(local["summary_numbers"]["points"], remote["summary_numbers"]["points"]):
        assert same(p["mesh"], q["mesh"]) and p["reduced_long_run"] == q["reduced_long_run"]


def test_an_unreachable_scheduler_is_one_clear_error(tmp_path, monkeypatch):
    pytest.importorskip("distributed")
    from pipeline.cache import Cache
    from pipeline.commands.scenes import run_scene
    scene = tmp_path / "vs.toml"
    scene.write_text('name = "vs"\ncompute = "mesh_flow_vs_reduced"\n[mesh_flow_vs_reduced]\n'
                     'shear_stresses_Pa = [1.0]\nstrain = 10.0\nvertices = 110\n')
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ValueError, match="cannot connect"):
        run_scene(scene, cache=Cache(tmp_path / "c"), progress=False, log=None, scheduler="tcp://127.0.0.1:9")
