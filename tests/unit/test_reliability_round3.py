"""Issue 23 ("Reliability, round 3"): each reproducer of the issue, as a test. The
destructive ones run in a private temporary root (tmp_path)."""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from pipeline.cache import Cache, KeyLock, UnsafePath
from pipeline.cli import main

REPO = Path(__file__).resolve().parents[2]


def _cli(*argv, env=None, cwd=None, timeout=120):
    e = dict(os.environ, PYTHONPATH=str(REPO))
    e.update(env or {})
    return subprocess.run([sys.executable, "-m", "pipeline.cli", *argv], capture_output=True, text=True,
                          env=e, cwd=cwd or REPO, timeout=timeout)


def _one_line(res, status=2):
    assert res.returncode == status, (res.returncode, res.stdout[-2000:], res.stderr[-2000:])
    assert "Traceback" not in res.stderr, res.stderr
    assert len(res.stderr.strip().splitlines()) == 1, res.stderr
    return res.stderr.strip()


# --- 1. data loss and security ---------------------------------------------------------------
def _foreign_tree(root: Path) -> list[Path]:
    """A user's folder that happens to use the cache's names."""
    files = [root / "tmp" / "mine" / "thesis.tex", root / "entries" / "photos" / "a.jpg",
             root / "sweeps" / "data.h5", root / "locks" / "notes.txt", root / "README"]
    for f in files:
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_text("user data")
    return files


def test_cache_clean_refuses_a_folder_that_is_not_a_cache(tmp_path, monkeypatch, capsys):
    root = tmp_path / "h"
    files = _foreign_tree(root)
    monkeypatch.setenv("RBCSHEAR_CACHE", str(root))
    assert main(["cache", "clean"]) == 2
    err = capsys.readouterr().err
    assert "not an rbcshear cache" in err and "--force" in err and len(err.strip().splitlines()) == 1
    assert all(f.read_text() == "user data" for f in files)


def test_cache_clean_removes_only_what_it_wrote(tmp_path, monkeypatch, capsys):
    """A cache root holding foreign files keeps every one of them after `cache clean`
    (--force on an unmarked root too), and loses every entry rbcshear stored there."""
    root = tmp_path / "h"
    files = _foreign_tree(root)
    cache = Cache(root)
    cache.store("a" * 64, {"stage": "sweep", "scene": "s"}, {"v": np.zeros(4)})
    foreign_in_entry = cache.entry_path("a" * 64) / "my_notes.txt"
    (root / "entries" / "bogus").mkdir()
    (root / "entries" / "bogus" / "meta.json").write_text("[1, 2]")    # valid JSON, not an object
    cache.store("c" * 64, {"stage": "outputs", "scene": "s"}, {"v": 1})
    foreign_in_entry.write_text("mine")
    monkeypatch.setenv("RBCSHEAR_CACHE", str(root))
    assert main(["cache", "list", "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    assert {e["key"]: e["ours"] for e in listed["entries"] if e["key"] in ("bogus", "a" * 64)} == \
        {"bogus": False, "a" * 64: True}
    assert main(["cache", "clean", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["removed"] == 2
    assert all(f.read_text() == "user data" for f in files)
    assert foreign_in_entry.read_text() == "mine"                  # a foreign file inside an entry too
    assert (root / "entries" / "bogus" / "meta.json").read_text() == "[1, 2]"
    assert not cache.entry_path("c" * 64).exists()
    assert cache.check("a" * 64)[0] != "hit"
    # an unmarked root with --force: the same, only ours goes
    os.unlink(root / ".rbcshear-cache")
    cache2 = Cache(root)
    cache2.store("d" * 64, {"stage": "sweep"}, {"v": 2})
    os.unlink(root / ".rbcshear-cache")
    assert main(["cache", "clean", "--force"]) == 0
    assert "left alone" in capsys.readouterr().out
    assert all(f.read_text() == "user data" for f in files)
    assert not cache2.entry_path("d" * 64).exists()


def test_wrong_type_meta_json_does_not_crash_a_cache_command(tmp_path, monkeypatch, capsys):
    root = tmp_path / "c"
    for bad in ("[1, 2]", '"text"', "3", '{"key": "' + "e" * 64 + '", "files": [1]}'):
        Cache(root).store("e" * 64, {"stage": "sweep"}, {"v": 1})
        (root / "entries" / ("e" * 64) / "meta.json").write_text(bad)
        monkeypatch.setenv("RBCSHEAR_CACHE", str(root))
        assert main(["cache", "list", "--json"]) == 0
        e = json.loads(capsys.readouterr().out)["entries"][0]
        assert e["valid"] is False
        assert Cache(root).lookup("e" * 64) is None          # invalid: removed, to be recomputed
        assert not (root / "entries" / ("e" * 64)).exists()


@pytest.mark.parametrize("name", ["lock", "use"])
def test_a_symlink_planted_at_a_lock_is_never_written_through(tmp_path, name):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    root = tmp_path / "cache"
    (root / "locks").mkdir(parents=True)
    key = "f" * 64
    os.symlink(victim, root / "locks" / f"{key}.{name}")
    lock = Cache(root).lock(key, stage="s") if name == "lock" else Cache(root).use_lock(key)
    with pytest.raises(UnsafePath, match="symbolic link"):
        lock.acquire(wait=False)
    assert victim.read_text() == "precious"
    # a hard link is refused too
    os.unlink(root / "locks" / f"{key}.{name}")
    os.link(victim, root / "locks" / f"{key}.{name}")
    with pytest.raises(UnsafePath, match="hard link"):
        KeyLock(root / "locks" / f"{key}.{name}", {}).acquire(wait=False)
    assert victim.read_text() == "precious"


def test_a_symlinked_cache_folder_is_refused(tmp_path):
    outside = tmp_path / "outside"
    outside.mkdir()
    root = tmp_path / "cache"
    root.mkdir()
    os.symlink(outside, root / "tmp")
    with pytest.raises(UnsafePath):
        Cache(root).store("1" * 64, {"stage": "s"}, {"v": 1})
    assert list(outside.iterdir()) == []


def test_locks_are_removed_and_a_killed_stores_temporary_is_cleaned(tmp_path):
    root = tmp_path / "cache"
    cache = Cache(root)
    with cache.lock("2" * 64, stage="s"):
        assert (root / "locks" / ("2" * 64 + ".lock")).exists()
    assert not (root / "locks" / ("2" * 64 + ".lock")).exists()          # removed on release
    # a store killed half-way leaves its temporary: listed, then removed by the next store
    code = ("import os, time, numpy as np; import pipeline.cache as c\n"
            "orig = c.write_tree\n"
            "def slow(path, tree):\n    orig(path, tree); print('half', flush=True); time.sleep(60)\n"
            "c.write_tree = slow\n"
            f"c.Cache({str(root)!r}).store('3' * 64, {{'stage': 's'}}, {{'v': np.zeros(3)}})\n")
    child = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True, cwd=REPO)
    try:
        assert child.stdout.readline().strip() == "half"
        temps = cache.temporaries()
        assert len(temps) == 1 and temps[0]["ours"] and not temps[0]["gone"]
        assert cache.clean()["skipped"][0]["why"].startswith("its writer")    # alive: kept
    finally:
        child.kill()
        child.wait()
    temps = cache.temporaries()
    assert len(temps) == 1 and temps[0]["gone"]
    (root / "tmp" / "users_own").mkdir()
    cache.store("4" * 64, {"stage": "s"}, {"v": 1})
    assert [t["name"] for t in cache.temporaries()] == ["users_own"]          # ours gone, foreign kept


def test_stretch_summary_is_written_through_a_fresh_temporary():
    """`stretch --out` wrote stretch.json through the fixed name stretch.json.tmp with
    open(tmp, "w"); it now goes through atomic_path (mkstemp: O_EXCL)."""
    text = (REPO / "pipeline" / "commands" / "mesh.py").read_text()
    assert 'summary + ".tmp"' not in text and "atomic_path(summary)" in text


def test_atomic_path_replaces_a_planted_link_instead_of_writing_through_it(tmp_path):
    from pipeline.outputs import atomic_path

    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    out = tmp_path / "out"
    out.mkdir()
    os.symlink(victim, out / "stretch.json")
    os.symlink(victim, out / "stretch.json.tmp")
    with atomic_path(out / "stretch.json") as tmp:
        Path(tmp).write_text("{}")
    assert victim.read_text() == "precious"
    assert not (out / "stretch.json").is_symlink() and (out / "stretch.json").read_text() == "{}"


# --- 2. no answer without its warrant -------------------------------------------------------------
FISCHER = REPO / "data" / "fischer2015_tank_treading_frequency.csv"
SHIPPED = REPO / "data" / "calibration_N578.h5"


def _csv(tmp_path, body: str, name="d.csv", header="# viscosity 28.9 mPa s\n") -> Path:
    path = tmp_path / name
    path.write_text(header + body)
    return path


def test_the_files_viscosity_wins_over_the_fallback_flag(tmp_path, capsys):
    from pipeline.experiments.data import MeasurementsError, read_measurements

    with pytest.raises(MeasurementsError, match=r"states an outer viscosity of 28\.9 .*the flag 50"):
        read_measurements(FISCHER, 50.0)
    assert np.all(read_measurements(FISCHER, 28.9).outer_viscosity_mpas == 28.9)     # agreeing: fine
    col = _csv(tmp_path, "shear_rate_1_per_s,eta_o_mPas,f_over_shear_rate\n10,20,0.05\n20,20,0.05\n", header="")
    with pytest.raises(MeasurementsError, match="column eta_o_mPas"):
        read_measurements(col, 50.0)
    assert main(["infer", "--data", str(FISCHER), "--outer-viscosity", "50", "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert "28.9" in err and "--data" in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("body, header, why", [
    ("shear_rate_1_per_s,f_over_shear_rate\n10,0.05\n", "# viscosity 0 mPa s\n", "must be > 0"),
    ("shear_rate_1_per_s,f_over_shear_rate,f_over_shear_rate\n10,0.05,0.06\n20,0.05,0.06\n", "# viscosity 20 mPa s\n",
     "appears twice"),
    ("shear_rate_1_per_s,,f_over_shear_rate\n10,1,0.05\n20,1,0.05\n", "# viscosity 20 mPa s\n", "has no name"),
    ("shear_rate_1_per_s,f_over_shear_rate\n10,nan\n20,0.05\n", "# viscosity 20 mPa s\n", "not finite"),
    ("shear_rate_1_per_s,eta_o_mPas,f_over_shear_rate\n10,-3,0.05\n20,1,0.05\n", "", "must be > 0"),
    ("shear_rate_1_per_s,theta_deg\n10,0.05\n", "", "no outer viscosity"),
    ("shear_rate_1_per_s\n10\n20\n", "# viscosity 20 mPa s\n", "needs one of the columns"),
    ("shear_rate_1_per_s,f_over_shear_rate\n10,0.5\n20,7.7\n", "# viscosity 20 mPa s\n", "f in Hz"),
])
def test_hostile_csv_is_one_line_exit_2(tmp_path, capsys, body, header, why):
    path = _csv(tmp_path, body, header=header)
    assert main(["infer", "--data", str(path), "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert why in err and "Traceback" not in err and len(err.strip().splitlines()) == 1, err


def test_a_utf8_bom_is_read_like_the_file_without_it(tmp_path):
    from pipeline.experiments.data import read_measurements

    bom = tmp_path / "excel.csv"
    bom.write_bytes(b"\xef\xbb\xbf" + FISCHER.read_bytes())
    a, b = read_measurements(FISCHER), read_measurements(bom)
    assert a.header == b.header and np.array_equal(a.values, b.values)
    assert np.array_equal(a.outer_viscosity_mpas, b.outer_viscosity_mpas)


def test_a_fit_that_cannot_depend_on_its_parameters_is_undetermined(capsys):
    """`infer --eta-in 1e9`: nothing tank-treads; it reported "converged", standard error 0
    and zero-width intervals. Now: no finite error bar, not converged, exit status 1."""
    assert main(["infer", "--method", "least-squares", "--data", str(FISCHER), "--eta-in", "1e9", "--no-figures", "--json",
                 "--max-evaluations", "2", "--scan-points", "1", "--starts", "1"]) == 1
    captured = capsys.readouterr()
    out = json.loads(captured.out)
    assert out["converged"] is False and "tank-treads in none" in out["undetermined_reason"]
    for p in out["parameters"].values():
        assert p["determined"] is False
        assert p["stderr"] is None and p["stderr_scaled"] is None     # inf: no finite error bar
        assert p["interval_68"][1] is None
    assert "undetermined" in captured.err


def test_a_classification_needs_a_full_rotation(capsys):
    """`classify --model fixed --U-e 0.78 --t-measure 1` said TB (f_θ = 0, exit 0) for a cell
    locked 1:1; no angle completed a rotation in t_measure = 1."""
    argv = ["classify", "--model", "fixed", "--potential", "F0", "--axes", "1", "0.25", "1", "--U-e", "0.78"]
    assert main(argv + ["--t-measure", "1", "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["regime"] == "undetermined" and "no full rotation" in out["undetermined_reason"]
    assert main(argv + ["--json"]) == 0
    assert json.loads(capsys.readouterr().out)["regime"] == "locked"


def test_a_search_that_fails_everywhere_exits_1(monkeypatch, capsys):
    import pipeline.experiments.predictions as predictions

    def nothing(*a, **k):
        raise predictions.TransitionNotFound("no transition in the bracket (test)")

    monkeypatch.setattr(predictions, "transition", nothing)
    assert main(["thresholds", "--outer-viscosity", "10,20", "--no-figures", "--json"]) == 1
    captured = capsys.readouterr()
    assert json.loads(captured.out)["tau_tb_Pa"] == [None, None]
    assert "no transition at any of the 2 outer viscosities" in captured.err


def test_a_surrogate_value_that_misses_its_check_is_replaced_by_a_direct_search():
    """`population --outer-viscosity 20 --samples 1` reported τ_tb 0.03015 Pa for a cell whose
    direct search gives 0.02662 (13 % off): its own check saw it, and the value was kept."""
    from pipeline.experiments.cell import CellParameters
    from pipeline.experiments.coefficients import coefficient_set_named
    from pipeline.experiments.population import (DEFAULT_SPREAD, population_thresholds,
                                                 sample_population)

    cs, _, _ = coefficient_set_named("fixed")
    pop = sample_population(CellParameters(), dict(DEFAULT_SPREAD), 1, "lognormal", 0)
    res = population_thresholds(cs, 20.0, pop, "F0", 1e-5)
    s = res["surrogate"]
    assert s["method"]["TB"] == "direct" and "missed a checked cell" in s["notes"]["TB"]
    tau = res["per_sample"]["tau_tb_Pa"][0]
    assert abs(tau - 0.02662) < 5e-4, tau
    assert s["max_relative_error_checked"] < 1e-3


def _edit_potentials(src: Path, dst: Path, **attrs):
    import shutil

    import h5py

    shutil.copyfile(src, dst)
    with h5py.File(dst, "r+") as fh:
        for k, v in attrs.items():
            if v is None:
                del fh.attrs[k]
            else:
                fh.attrs[k] = v
    return dst


def test_the_potentials_checksum_cannot_be_switched_off(tmp_path):
    """Setting schema_version back to 1 switched the steering checksum off, and an altered
    alpha13_max was then accepted and changed `compare`."""
    from pipeline.calibration.potentials_file import PotentialsFileError, read_potentials

    base = read_potentials(SHIPPED)
    edited = _edit_potentials(SHIPPED, tmp_path / "a.h5", schema_version=1, alpha13_max=0.5)
    with pytest.raises(PotentialsFileError, match="states schema_version 1 but carries the steering_sha256"):
        read_potentials(edited)
    # the checksum is verified whatever the version says
    with pytest.raises(PotentialsFileError, match="do not match its checksum"):
        read_potentials(_edit_potentials(SHIPPED, tmp_path / "b.h5", alpha13_max=0.5))
    assert read_potentials(_edit_potentials(SHIPPED, tmp_path / "c.h5")).alpha13_max == base.alpha13_max


# --- 3. every reader survives hostile input -----------------------------------------------------
def _results_file(path: Path) -> Path:
    from pipeline.results import write_tree
    write_tree(path, {"a": {"v": np.arange(3.0)}, "n": 1})
    return path


def _hostile(kind: str, path: Path, victim: Path) -> None:
    import h5py

    with h5py.File(path, "r+") as fh:
        g = fh["a"] if "a" in fh else fh.require_group("equilibria/phi0")
        if kind == "huge":
            g.create_dataset("huge", shape=(10 ** 11,), dtype="f8")        # lazily allocated: a tiny file
        elif kind == "deep":
            h = g
            for i in range(200):
                h = h.create_group(f"d{i}")
        elif kind == "cycle":
            g.create_group("child")
            g["child"]["loop"] = g                                      # a hard link to its own ancestor
        elif kind == "soft":
            g["up"] = h5py.SoftLink("/")
        elif kind == "external":
            g["ext"] = h5py.ExternalLink(str(victim), "/")


HOSTILE = ["huge", "deep", "cycle", "soft", "external"]


@pytest.mark.parametrize("kind", HOSTILE)
def test_a_hostile_results_file_is_one_line(tmp_path, kind):
    import h5py

    from pipeline.results import load

    victim = tmp_path / "victim.h5"
    with h5py.File(victim, "w") as fh:
        fh["secret"] = np.arange(5)
    path = _results_file(tmp_path / "r.h5")
    _hostile(kind, path, victim)
    assert path.stat().st_size < 1 << 20
    with pytest.raises(ValueError) as info:
        load(path)
    msg = str(info.value)
    assert len(msg.splitlines()) == 1 and str(path) in msg
    assert any(w in msg for w in ("larger than", "deeper than", "link")), msg


@pytest.mark.parametrize("kind", ["huge", "soft", "external", "deep"])
def test_compare_refuses_a_hostile_potentials_file_in_one_line(tmp_path, kind):
    import shutil

    victim = tmp_path / "victim.h5"
    shutil.copyfile(SHIPPED, victim)
    path = tmp_path / "p.h5"
    shutil.copyfile(SHIPPED, path)
    _hostile(kind, path, victim)
    res = _cli("compare", "--potentials", str(path), "--json")
    msg = _one_line(res, 2)
    assert "not a usable potentials file" in msg


# --- 6. quiet pipes and honest tables --------------------------------------------------------------
def test_a_closed_pipe_exits_quietly():
    """Any command piped into `head` raised BrokenPipeError with a traceback."""
    code = ("import sys, subprocess\n"
            f"p = subprocess.Popen([sys.executable, '-m', 'pipeline.cli', 'scenes'], stdout=subprocess.PIPE, "
            "stderr=subprocess.PIPE)\n"
            "p.stdout.close()\n"
            "err = p.stderr.read().decode(); p.wait()\n"
            "print(p.returncode); print(repr(err))\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO,
                         env=dict(os.environ, PYTHONPATH=str(REPO)), timeout=120)
    rc, err = res.stdout.splitlines()
    assert "Traceback" not in err and "BrokenPipe" not in err, err
    assert int(rc) in (0, 141), rc


def test_missing_values_print_as_a_word_and_columns_never_run_together(capsys):
    from pipeline.commands.inference import print_infer
    from pipeline.commands.printing import print_table

    print_table({"D_T_um": math.nan, "chi2": 12.5, "f_theta_per_tau": None})
    out = capsys.readouterr().out
    assert "nan" not in out and "none um" not in out and "none 1/τ" not in out
    assert out.count("none") == 2
    row = {"quantity": "tank_treading_frequency", "outer_viscosity_mpas": 28.9, "groups": 6, "tank_treading": 0,
           "rms_residual": None, "mean_residual": None, "chi2": 12345.6, "inside_quartiles": 0}
    result = {"converged": False, "fit": ["eta_mb_ratio"], "coefficients": "fixed", "potential": "F0",
              "residuals": [], "message": "m", "evaluations": 1, "seconds_per_evaluation": 0.1, "chi2": 1e4,
              "dof": 5, "chi2_per_dof": 2e3, "chi2_initial": 1e4, "error_scale": 44.7,
              "parameters": {"eta_mb_ratio": {"estimate": 3.1, "stderr": math.inf, "stderr_scaled": math.inf,
                                              "interval_68_scaled": [0.0, math.inf], "initial": 3.1,
                                              "units": "1", "at_bound": False, "determined": False}},
              "correlation": {"names": ["eta_mb_ratio"], "matrix": [[math.nan]]},
              "residual_summary": [row], "identifiability": []}
    print_infer(result)
    out = capsys.readouterr().out
    line = next(ln for ln in out.splitlines() if ln.strip().startswith("tank_tread"))
    assert "none 1.235e+04" in line and "-1.235e+04" not in line        # was "       -1.235e+04"
    assert "inf" in out and "[0, inf]" in out        # an unbounded error bar, not 0


# --- 5. the Python API checks its arguments at construction ------------------------------------
@pytest.mark.parametrize("make, why", [
    (lambda: __import__("reduced_model").DeformableModel(1.0, 0.5, coefficients="shipped"),
     "coefficients must be a CoefficientSet"),
    (lambda: __import__("reduced_model").Accuracy(rtol="1e-9"), "rtol must be a number; got '1e-9' (a str)"),
    (lambda: __import__("reduced_model").Accuracy(stop_sections=2.5), "stop_sections must be an integer"),
    (lambda: __import__("reduced_model").Accuracy(max_steps="10"), "max_steps must be an integer"),
    (lambda: __import__("reduced_model").FixedShapeModel((1, 0.25, 1), U_e="0.7"), "U_e must be a number"),
])
def test_api_arguments_are_checked_at_construction(make, why):
    with pytest.raises(ValueError, match=__import__("re").escape(why)):
        make()


def test_compare_refuses_a_string_of_shear_rates():
    from pipeline.calibration.comparison import compare
    from reduced_model.coefficients import FIXED_FITS

    with pytest.raises(ValueError, match=r"shear_rates must be a list of numbers; got '0.1' \(a str\)"):
        compare({"fixed": FIXED_FITS}, shear_rates="0.1")


def test_accuracy_stores_numbers():
    from reduced_model import Accuracy

    a = Accuracy(rtol=1e-8, stop_sections=np.int64(3))
    assert isinstance(a.rtol, float) and type(a.stop_sections) is int


# --- 4. bounded work, output paths checked before work --------------------------------------
@pytest.mark.parametrize("argv, why", [
    (["population", "--outer-viscosity", "20", "--level", "40", "--no-figures"], "--level 40: at most"),
    (["compare", "--uncertainty", "--samples", "1000000000"], "--samples 1000000000"),
    (["thresholds", "--outer-viscosity", ",".join(str(i + 1) for i in range(5000)), "--no-figures"],
     "--max-searches"),
    (["population", "--outer-viscosity", "20", "--seed", "-1", "--no-figures"], "--seed: expected an integer >= 0"),
    (["population", "--outer-viscosity", "20", "--shear-rates", "0.1,,1", "--no-figures"], "--shear-rates"),
    (["compare", "--shear-rates", "0.1,,1"], "--shear-rates: '0.1,,1': an empty value; expected comma-separated numbers"),
    (["compare", "--uncertainty", "--seed", "-1"], "--seed -1"),
])
def test_unbounded_or_badly_named_requests_are_refused_at_once(capsys, argv, why):
    t0 = time.perf_counter()
    try:
        code = main(argv)
    except SystemExit as exc:          # argparse's own refusal (exit 2)
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2 and why in err and len(err.strip().splitlines()) == 1, err
    assert time.perf_counter() - t0 < 10


def test_infer_on_4000_conditions_is_refused_before_work(tmp_path, capsys):
    rows = "\n".join(f"10,{1 + i},{f}" for i in range(4000) for f in (0.05, 0.06, 0.07))
    path = _csv(tmp_path, "shear_rate_1_per_s,eta_o_mPas,f_over_shear_rate\n" + rows + "\n", header="")
    t0 = time.perf_counter()
    assert main(["infer", "--data", str(path), "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert "model runs" in err and "--max-runs" in err
    assert time.perf_counter() - t0 < 10


def test_barrier_out_below_a_file_is_refused_before_work(tmp_path, capsys):
    (tmp_path / "afile").write_text("x")
    t0 = time.perf_counter()
    assert main(["barrier", "--out", str(tmp_path / "afile" / "sub")]) == 2
    assert "is a file" in capsys.readouterr().err and time.perf_counter() - t0 < 5


def test_an_output_folder_below_a_read_only_folder_is_refused_however_deep(tmp_path, monkeypatch):
    from pipeline.outputs import check_output_dir

    ro = tmp_path / "ro"
    ro.mkdir()
    real = os.access
    monkeypatch.setattr(os, "access", lambda p, mode: False if Path(p) == ro else real(p, mode))
    with pytest.raises(ValueError, match="nearest existing folder .* is not writable"):
        check_output_dir(ro / "a" / "b", "--out")


def test_a_dry_run_shows_a_failed_cache_check(tmp_path, capsys, monkeypatch):
    (tmp_path / "notadir").write_text("x")
    monkeypatch.setenv("RBCSHEAR_CACHE", str(tmp_path / "notadir"))
    monkeypatch.chdir(tmp_path)
    assert main(["run", "staircase_F0", "--dry-run"]) == 2
    assert "is not a folder" in capsys.readouterr().err


def test_the_cache_names_the_sweep_schema_it_recognises():
    from pipeline.cache.cleaning import SWEEP_SCHEMA
    from pipeline.sweeps.store import SCHEMA

    assert SWEEP_SCHEMA == SCHEMA


def test_a_symlink_planted_at_a_sweep_file_is_refused(tmp_path):
    from pipeline.sweeps.store import SweepStore

    victim = tmp_path / "victim.h5"
    victim.write_bytes(b"precious")
    cache = Cache(tmp_path / "cache")
    path = cache.prepare_sweep("9" * 64)
    os.symlink(victim, path)
    with pytest.raises(UnsafePath):
        cache.prepare_sweep("9" * 64)
    store = SweepStore(path, "9" * 64, (2,), {"U_e": np.array([0.7, 0.8])})
    store.open()                          # the link is replaced by a fresh file, never written through
    assert victim.read_bytes() == b"precious" and not path.is_symlink()


def test_a_run_writes_no_output_through_a_planted_link(tmp_path):
    """Every name a scene run creates in its output folder — results, scene copy, report,
    figures — with a symbolic link planted at it: the links are replaced, their target kept."""
    scene_text = (REPO / "tests" / "unit" / "test_races.py").read_text().split('SCENE = """\\\n')[1].split('"""')[0]
    scene_text = scene_text.replace("points = 64", "points = 8")
    first = tmp_path / "first.toml"
    first.write_text(scene_text.replace("OUT", str(tmp_path / "out1")))
    res = _cli("run", str(first), "--json", "--no-progress", env={"RBCSHEAR_CACHE": str(tmp_path / "c1")})
    assert res.returncode == 0, res.stderr
    names = [Path(p).name for p in json.loads(res.stdout)["outputs"]]
    assert names
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    out2 = tmp_path / "out2"
    out2.mkdir()
    for n in names:
        os.symlink(victim, out2 / n)
    second = tmp_path / "second.toml"
    second.write_text(scene_text.replace("OUT", str(out2)))
    res = _cli("run", str(second), "--json", "--no-progress", env={"RBCSHEAR_CACHE": str(tmp_path / "c2")})
    assert res.returncode == 0, res.stderr
    assert victim.read_text() == "precious"
    assert all((out2 / n).is_file() and not (out2 / n).is_symlink() for n in names)
