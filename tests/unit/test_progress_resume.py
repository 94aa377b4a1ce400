"""Progress where a user waits, and a population stage that resumes (issue 24 item 6):
the population stage keeps its finished searches as they finish, so a rerun after an
interrupt repeats none; ``run --all`` says which scene of how many; a run says which stage
of how many it computes."""
from __future__ import annotations

from dataclasses import dataclass

import pytest

import pipeline.scenes.search_store as store_mod
import pipeline.scenes.stages_experiments as stages_exp
from pipeline.cache import Cache
from pipeline.commands import scenes as scenes_cmd
from pipeline.experiments.runners import LocalRunner
from pipeline.scenes import load_scene, make_plan
from pipeline.scenes.context import Context
from pipeline.scenes.search_store import ResumableRunner, SearchStore
from pipeline.scenes.scene import find_scene
from reduced_model.regime_transitions import Transition


class Interrupted(Exception):
    pass


@dataclass(frozen=True)
class FakeModel:
    i: int


def fake_search(calls):
    def search_one(model, kind, tol, settings, hint=None):
        calls.append((model.i, kind))
        if model.i % 5 == 4:
            return f"no {kind} transition for cell {model.i}"
        return Transition(kind=kind, shear_rate=0.1 * (model.i + 1), uncertainty=1e-6, tol=tol, cycle_start=0.5,
                          cycle_alpha13=-0.05, slope=2.0, evaluations=7, seconds=0.01)
    return search_one


TASKS = [(FakeModel(i), k) for i in range(10) for k in ("TB", "TT")]


def _population_stage(tmp_path):
    cache = Cache(tmp_path / "cache")
    plan = make_plan(load_scene(find_scene("population")), cache)
    stage = next(s for s in plan.stages if s.kind == "population")
    return cache, plan, stage


def test_an_interrupted_population_stage_resumes_without_repeating_a_search(tmp_path, monkeypatch):
    calls, seen = [], []
    monkeypatch.setattr(store_mod, "search_one", fake_search(calls))

    def thresholds(cs, eta0, pop, pot, tol, settings, runner=None):
        found = runner.searches(TASKS, tol, settings)
        seen.append(found)
        return {"shear_rates": [None if isinstance(f, str) else f.shear_rate for f in found]}

    monkeypatch.setattr(stages_exp, "population_thresholds", thresholds)
    monkeypatch.setattr(stages_exp, "population_tank_treading", lambda *a, **k: {})
    cache, plan, stage = _population_stage(tmp_path)
    lines = []

    def interrupt(reused):
        if len(calls) == 7:
            raise Interrupted
    monkeypatch.setattr(stages_exp, "on_search", interrupt)
    ctx = Context(plan, cache, progress=False, workers=1, log=lines.append)
    with pytest.raises(Interrupted):
        stages_exp.run_population(ctx, stage)
    assert len(calls) == 7
    kept = SearchStore(cache, stage.key)
    assert kept.loaded == 7 and cache.owns_sweep(kept.path)     # the finished ones, on disk
    assert any(e["key"] == stage.key for e in cache.entries())  # cache list shows it (resumable)

    monkeypatch.setattr(stages_exp, "on_search", None)
    ctx = Context(plan, cache, progress=False, workers=1, log=lines.append)
    tree, files, cleanup = stages_exp.run_population(ctx, stage)
    assert len(calls) == len(TASKS)                              # no search twice
    assert sorted(calls) == sorted((m.i, k) for m, k in TASKS)
    assert any("resuming: 7 searches kept" in line for line in lines)
    assert any(f"{len(TASKS) - 7} searches computed, 7 reused" in line for line in lines)
    direct = [fake_search([])(m, k, stage.params["task"]["tol"], None) for m, k in TASKS]
    assert seen[-1] == direct                                    # the same results as computed
    cleanup()
    assert not kept.path.exists()


def test_a_cluster_runner_keeps_its_searches_chunk_by_chunk(tmp_path, monkeypatch):
    calls, interrupting = [], [True]
    search = fake_search(calls)

    class Cluster:
        def searches(self, tasks, tol, settings, progress=None):
            out = [search(m, k, tol, settings) for m, k in tasks]
            if interrupting[0] and len(calls) > 8:     # the third chunk of 4 is lost
                raise Interrupted
            return out

    cache = Cache(tmp_path / "cache")
    with pytest.raises(Interrupted):
        ResumableRunner(Cluster(), SearchStore(cache, "a" * 64), chunk=4).searches(TASKS, 1e-5, None)
    interrupting[0] = False
    runner = ResumableRunner(Cluster(), SearchStore(cache, "a" * 64), chunk=4)
    calls.clear()
    out = runner.searches(TASKS, 1e-5, None)
    assert runner.reused == 8 and runner.computed == len(TASKS) - 8 and len(calls) == len(TASKS) - 8
    assert out == [search(m, k, 1e-5, None) for m, k in TASKS]


def test_a_store_that_is_not_ours_is_ignored(tmp_path, monkeypatch):
    calls = []
    monkeypatch.setattr(store_mod, "search_one", fake_search(calls))
    cache = Cache(tmp_path / "cache")
    store = SearchStore(cache, "b" * 64)
    store.path.parent.mkdir(parents=True)
    store.path.write_text("not an HDF5 file")
    store = SearchStore(cache, "b" * 64)
    assert store.loaded == 0
    ResumableRunner(LocalRunner(1), store).searches(TASKS[:2], 1e-5, None)
    assert SearchStore(cache, "b" * 64).loaded == 2 and len(calls) == 2


TINY = """\
name = "{name}"
summary = "tiny"
compute = "trajectory"

[model]
kind = "ks"
axes = [1.0, 0.25, 1.0]

[trajectory]
t_end = 5.0
samples = 51
export = ["csv"]

[output]
folder = "{folder}"
formats = ["png"]
"""


def test_run_all_says_which_scene_of_how_many(tmp_path, monkeypatch, capsys):
    paths = []
    for name in ("tiny_a", "tiny_b"):
        p = tmp_path / f"{name}.toml"
        p.write_text(TINY.format(name=name, folder=tmp_path / f"out_{name}"))
        paths.append(p)
    monkeypatch.setenv("RBCSHEAR_CACHE", str(tmp_path / "cache"))
    monkeypatch.delenv("RBCSHEAR_QUIET", raising=False)
    monkeypatch.setattr(scenes_cmd, "all_scenes",
                        lambda include_calibration=False, resolution=None: [(p, load_scene(p)) for p in paths])
    from pipeline.cli import main

    assert main(["run", "--all", "--no-progress"]) == 0
    err = capsys.readouterr().err.splitlines()
    assert "scene 1 of 2: tiny_a" in err and "scene 2 of 2: tiny_b" in err
    assert err.index("scene 1 of 2: tiny_a") < err.index("scene 2 of 2: tiny_b")
    assert any(line.startswith("  stage 1 of 2: trajectory: computing") for line in err)
    assert main(["--quiet", "run", "--all", "--no-progress"]) == 0          # --quiet: no progress lines
    assert not [line for line in capsys.readouterr().err.splitlines() if line.startswith("scene ")]


def test_all_scenes_leaves_the_mesh_work_out_unless_asked():
    names = [s.name for _, s in scenes_cmd.all_scenes()]
    every = [s.name for _, s in scenes_cmd.all_scenes(include_calibration=True)]
    assert "main" in names and "calibration" not in names and "calibration" in every
    assert scenes_cmd.scene_counter(2, 9, "main") == "scene 2 of 9: main"
