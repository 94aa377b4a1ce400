"""Every bundled scene plans and answers as it did before the pipeline's restructuring
(issue 15): its dry-run plan (model, coefficients, stages and why) and its key numbers
match ``tests/data/scene_baseline.json`` (see ``tests/scene_baseline.py``).

The plans of all scenes are compared in the default run; the key numbers of the quick
scenes too, those of every scene with ``--full``. Floats are compared to a relative
1e-6: far above the last-bit differences between numba targets (the bisected
transitions agree to 1e-12 across them), far below any change of behaviour.
"""
import contextlib
import io
import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from results_layout import layout_problems, results_files  # noqa: E402
from scene_baseline import BASELINE, LONG_SCENES, close, plan_fingerprint, scene_path  # noqa: E402

from pipeline.cli import main  # noqa: E402

BASE = json.loads(BASELINE.read_text())
QUICK = ("return_map_1to1", "trajectories_F0", "physical_units", "lock_window_1to1",
         "deformable_phase_lag", "mesh_flow_checks")
RTOL = 1e-6
#: key numbers that hash the source code (as cache keys do): they change with any edit of
#: the code they hash, by design, so they are not behaviour
SOURCE_HASHES = ("calibration.code_sha256",)


def without_source_hashes(numbers: dict) -> dict:
    out = json.loads(json.dumps(numbers))
    for path in SOURCE_HASHES:
        *parents, leaf = path.split(".")
        d = out
        for k in parents:
            d = d.get(k, {}) if isinstance(d, dict) else {}
        if isinstance(d, dict):
            d.pop(leaf, None)
    return out


def run_json(*args) -> dict:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        status = main([*args, "--json"])
    assert status in (0, None), status
    return json.loads(out.getvalue())


@pytest.fixture()
def fresh(tmp_path, monkeypatch):
    monkeypatch.setenv("RBCSHEAR_CACHE", str(tmp_path / "cache"))
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_every_baseline_scene_is_still_bundled(fresh):
    names = {s["name"] for s in run_json("scenes")}
    assert set(BASE) <= names, sorted(set(BASE) - names)


@pytest.mark.parametrize("name", sorted(BASE))
def test_plan_unchanged(fresh, name):
    plan = plan_fingerprint(run_json("run", scene_path(name), "--dry-run"))
    assert close(plan, BASE[name]["plan"], RTOL) == []


@pytest.mark.parametrize("name", [
    n if n in QUICK else pytest.param(n, marks=pytest.mark.slow)
    for n in sorted(BASE) if n not in LONG_SCENES])
def test_key_numbers_unchanged(fresh, name):
    result = run_json("run", scene_path(name), "--no-progress")
    assert close(without_source_hashes(result["summary_numbers"]),
                 without_source_hashes(BASE[name]["summary_numbers"]), RTOL) == []
    # and what it wrote describes itself (issue 13.1): numbers with units, schema version
    files = results_files(fresh)
    assert files
    assert [p for f in files for p in layout_problems(f)] == []
