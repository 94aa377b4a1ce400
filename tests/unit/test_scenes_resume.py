"""An interrupted sweep resumes where it stopped, loses nothing finished, and ends with the
same numbers as an uninterrupted run."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from pipeline.scenes import stages as S
from pipeline.cache import Cache, read_tree
from pipeline.commands.scenes import run_scene
from pipeline.scenes import load_scene, make_plan

SCENE = """\
name = "resume"
summary = "resumable sweep"
compute = "{compute}"

[model]
kind = "fixed"
potential = "F0"
axes = [1.0, 0.25, 1.0]

[sweep]
chunk_size = 2
continuation = "{continuation}"

[sweep.x]
parameter = "U_e"
start = 0.74
stop = 0.82
points = 9
{y_axis}
[accuracy]
preset = "fast"

[output]
folder = "out"
formats = ["png"]
"""
Y_AXIS = """
[sweep.y]
parameter = "eta_eff"
values = [0.9, 1.1]
"""

FIELDS = ("regime", "ratio_p", "ratio_q", "f_theta", "f_phi", "rotation_number",
          "section_phi", "y_final", "status")


class Interrupted(Exception):
    pass


def _write(tmp_path, compute="staircase", continuation="none", two_d=False):
    p = tmp_path / "resume.toml"
    p.write_text(textwrap.dedent(SCENE.format(compute=compute, continuation=continuation,
                                              y_axis=Y_AXIS if two_d else "")))
    return p


def _sweep_stage(result):
    return next(s for s in result["stages"] if s["name"].startswith("sweep"))


@pytest.mark.parametrize("continuation, two_d", [("none", False), ("up", False), ("down", True)])
def test_interrupted_sweep_resumes_with_the_same_numbers(tmp_path, monkeypatch, continuation, two_d):
    monkeypatch.chdir(tmp_path)
    compute = "phase_diagram" if two_d else "staircase"
    path = _write(tmp_path, compute, continuation, two_d)
    cache = Cache(tmp_path / "cache")
    reference_cache = Cache(tmp_path / "reference")

    # kill the run after three stored chunks
    calls = []

    def interrupt(indices):
        calls.append(len(indices))
        if len(calls) == 3:
            raise Interrupted()

    monkeypatch.setattr(S, "AFTER_CHUNK", interrupt)
    with pytest.raises(Interrupted):
        run_scene(path, cache=cache, log=None, progress=False)
    plan = make_plan(load_scene(path), cache)
    sweep_key = next(s.key for s in plan.stages if s.kind == "sweep")
    assert not any(s.cached for s in plan.stages)
    assert cache.sweep_path(sweep_key).exists()          # the finished chunks are on disk
    kept = sum(calls)

    # resume: only the missing points are computed
    monkeypatch.setattr(S, "AFTER_CHUNK", None)
    resumed = run_scene(path, cache=cache, log=None, progress=False)
    entry = cache.lookup(sweep_key)
    info = entry.tree()["resume"]
    n = 9 * (2 if two_d else 1)
    assert info["already_done"] == kept and info["computed"] == n - kept
    assert not cache.sweep_path(sweep_key).exists()      # folded into the cache entry

    # an uninterrupted run in another cache gives the same numbers, bit for bit
    run_scene(path, cache=reference_cache, log=None, progress=False)
    a = entry.tree()
    b = reference_cache.lookup(sweep_key).tree()
    for f in FIELDS:
        assert np.array_equal(a[f], b[f], equal_nan=True), f
    assert resumed["summary_numbers"] == run_scene(path, cache=reference_cache, log=None,
                                                   progress=False)["summary_numbers"]


def test_unreadable_sweep_file_is_started_again(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path = _write(tmp_path)
    cache = Cache(tmp_path / "cache")
    key = next(s.key for s in make_plan(load_scene(path), cache).stages if s.kind == "sweep")
    cache.sweep_path(key).parent.mkdir(parents=True)
    cache.sweep_path(key).write_bytes(b"this is not HDF5")
    run_scene(path, cache=cache, log=None, progress=False)
    info = cache.lookup(key).tree()["resume"]
    assert info["file_state"].startswith("restarted") and info["computed"] == 9


@pytest.mark.slow
def test_killed_process_resumes(tmp_path):
    """A real kill -9 of `rbcshear run` in the middle of a sweep, then a rerun."""
    text = SCENE.format(compute="staircase", continuation="none", y_axis="").replace(
        "points = 9", "points = 400").replace('preset = "fast"', 'preset = "standard"')
    (tmp_path / "big.toml").write_text(textwrap.dedent(text))
    env = dict(os.environ, RBCSHEAR_CACHE=str(tmp_path / "cache"))
    cmd = [sys.executable, "-m", "pipeline", "run", "big.toml", "--no-progress", "--json"]
    proc = subprocess.Popen(cmd, cwd=tmp_path, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    cache = Cache(tmp_path / "cache")
    deadline = time.time() + 300
    done = 0
    while time.time() < deadline and proc.poll() is None:
        files = list(cache.sweeps_dir.glob("*.h5")) if cache.sweeps_dir.exists() else []
        if files:
            try:
                import h5py
                with h5py.File(files[0], "r") as fh:
                    done = int(fh["done"][()].sum())
            except OSError:
                done = 0
            if done >= 40:
                break
        time.sleep(0.2)
    if proc.poll() is not None:
        pytest.skip("the sweep finished before it could be killed")
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    out = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, check=True)
    import json
    result = json.loads(out.stdout)
    assert result["stages"][0]["status"] == "computed"
    ref = tmp_path / "ref"
    ref.mkdir()
    (ref / "big.toml").write_text((tmp_path / "big.toml").read_text())
    env2 = dict(os.environ, RBCSHEAR_CACHE=str(ref / "cache"))
    subprocess.run(cmd, cwd=ref, env=env2, capture_output=True, text=True, check=True)
    a = read_tree(tmp_path / "out" / "resume_results.h5")["stages"]["sweep"]
    b = read_tree(ref / "out" / "resume_results.h5")["stages"]["sweep"]
    assert a["resume"]["already_done"] >= 40
    for f in FIELDS:
        assert np.array_equal(a[f], b[f], equal_nan=True), f
