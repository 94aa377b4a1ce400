"""Running scenes against the cache: a rerun reuses every stage and says so; a code
change, a forced stage or a damaged entry is recomputed."""
from __future__ import annotations

import json
import textwrap

import numpy as np
import pytest

from pipeline.scenes import plan as S
from pipeline.cache import Cache
from pipeline.commands.scenes import run_scene
from pipeline.scenes import load_scene, make_plan

SMALL = """\
name = "small"
summary = "a small staircase"
compute = "staircase"

[model]
kind = "fixed"
axes = [1.0, 0.25, 1.0]

[sweep.x]
parameter = "U_e"
start = 0.70
stop = 0.85
points = 6

[accuracy]
preset = "fast"

[output]
folder = "out"
formats = ["png"]
"""


@pytest.fixture
def small(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    p = tmp_path / "small.toml"
    p.write_text(textwrap.dedent(SMALL))
    return p, Cache(tmp_path / "cache")


def statuses(result):
    return {s["name"]: s["status"].split()[0] for s in result["stages"]}


def test_second_run_hits_the_cache_for_every_stage(small, tmp_path):
    path, cache = small
    first = run_scene(path, cache=cache, log=None, progress=False)
    assert statuses(first) == {"sweep": "computed", "outputs": "computed"}
    files = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert "small_frequencies.png" in files and "small_report.md" in files and "small_results.h5" in files
    plan = make_plan(load_scene(path), cache)
    assert all(s.cached for s in plan.stages)
    second = run_scene(path, cache=cache, log=None, progress=False)
    assert statuses(second) == {"sweep": "reused", "outputs": "reused"}
    assert all(s["cached"] for s in second["stages"])
    assert second["summary_numbers"] == first["summary_numbers"]
    # outputs removed by the user are restored from the cache
    (tmp_path / "out" / "small_report.md").unlink()
    third = run_scene(path, cache=cache, log=None, progress=False)
    assert statuses(third)["outputs"] == "reused"
    assert (tmp_path / "out" / "small_report.md").is_file()


def test_dry_run_json_reports_cached_stages(small, tmp_path, capsys, monkeypatch):
    from pipeline.cli import main
    path, cache = small
    monkeypatch.setenv("RBCSHEAR_CACHE", str(cache.root))
    run_scene(path, cache=cache, log=None, progress=False)
    assert main(["run", str(path), "--dry-run", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [(s["name"], s["cached"]) for s in out["stages"]] == [("sweep", True), ("outputs", True)]


def test_a_code_change_misses_the_cache(small, tmp_path, monkeypatch):
    path, cache = small
    probe = tmp_path / "rbcshear_probe_sweep_code.py"
    probe.write_text("VERSION = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setitem(S.CODE_MODULES, "sweep", S.CODE_MODULES["sweep"] + ("rbcshear_probe_sweep_code",))
    run_scene(path, cache=cache, log=None, progress=False)
    assert all(s.cached for s in make_plan(load_scene(path), cache).stages)
    probe.write_text("VERSION = 2  # the code that computes the sweep changed\n")
    plan = make_plan(load_scene(path), cache)
    assert {s.name: s.cached for s in plan.stages} == {"sweep": False, "outputs": False}
    result = run_scene(path, cache=cache, log=None, progress=False)
    assert statuses(result) == {"sweep": "computed", "outputs": "computed"}


def test_force_recomputes_the_stage_and_its_dependents(small):
    path, cache = small
    run_scene(path, cache=cache, log=None, progress=False)
    result = run_scene(path, cache=cache, log=None, progress=False, force=("sweep",))
    assert statuses(result) == {"sweep": "computed", "outputs": "computed"}
    result = run_scene(path, cache=cache, log=None, progress=False, force=("outputs",))
    assert statuses(result) == {"sweep": "reused", "outputs": "computed"}


def test_a_damaged_entry_is_recomputed_not_trusted(small):
    path, cache = small
    first = run_scene(path, cache=cache, log=None, progress=False)
    key = make_plan(load_scene(path), cache).stage("sweep").key
    result_file = cache.entry_path(key) / "result.h5"
    data = bytearray(result_file.read_bytes())
    data[len(data) // 2] ^= 0xFF
    result_file.write_bytes(bytes(data))
    plan = make_plan(load_scene(path), cache)
    sweep = plan.stage("sweep")
    assert not sweep.cached and "failed validation" in sweep.cache_note
    again = run_scene(path, cache=cache, log=None, progress=False)
    assert statuses(again)["sweep"] == "computed"
    assert again["summary_numbers"] == first["summary_numbers"]


def test_results_file_holds_the_stage_results(small, tmp_path):
    from pipeline.cache import read_tree
    path, cache = small
    run_scene(path, cache=cache, log=None, progress=False)
    tree = read_tree(tmp_path / "out" / "small_results.h5")
    assert tree["scene"] == "small" and tree["model"] == "fixed"
    sweep = tree["stages"]["sweep"]
    assert np.allclose(sweep["coords"]["U_e"], np.linspace(0.70, 0.85, 6))
    assert sweep["regime_names"][0] == "TT" and sweep["regime_names"][-1] == "TB"


def test_figure_metadata_names_scene_and_version(small, tmp_path):
    from PIL import Image

    from pipeline import __version__
    path, cache = small
    run_scene(path, cache=cache, log=None, progress=False)
    info = Image.open(tmp_path / "out" / "small_frequencies.png").info
    assert "small" in info.get("Title", "")
    assert __version__ in info.get("Software", "")
