"""`rbcshear calibrate` and `rbcshear compare` (issue 4 item 5): JSON keys, files, figures,
one-line errors with exit status 2."""
import json
from pathlib import Path

import numpy as np
import pytest

from pipeline.cli import main
from mesh_sim import presets as MP
from pipeline.calibration.polynomial import DEFAULT_POWERS, fit_polynomial
from pipeline.calibration.potentials_file import Calibration, default_provenance, read_potentials
from reduced_model.coefficients import FIXED_FITS

SHIPPED = Path(__file__).resolve().parents[2] / "data" / "calibration_N578.h5"


def _run(argv, capsys):
    code = main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


def _fake_calibration(*args, **kwargs):
    """A small calibration with the structure calibrate() returns (no mesh work)."""
    a = np.linspace(-0.1, 0.45, 12)
    fits = {n: fit_polynomial(n, a, FIXED_FITS.functions()[n](a), DEFAULT_POWERS[n]) for n in DEFAULT_POWERS}
    eq = {fam: {"alpha13": a, "energy_muR0sq": FIXED_FITS.F1(a), "fitted": np.ones(a.size, bool),
                "valid": np.ones(a.size, bool), "alpha12": FIXED_FITS.alpha12(a),
                "f2_direct": FIXED_FITS.f2(a), "f3_direct": FIXED_FITS.f3(a)} for fam in ("phi0", "phi90")}
    summary = {"quarter_turn_zero_force": {"alpha13": -0.1, "energy_J": 1e-17, "energy_muR0sq": 0.155,
                                           "valid": True},
               "timings_s": {"total": 0.0}, "reach": {}, "vs_fixed_fits": {},
               "preset": {"name": kwargs.get("preset"), "overridden": []}}
    mesh = {"vertices": np.zeros((4, 3)), "faces": np.array([[0, 1, 2]]), "r0": np.ones(3),
            "generator": {"n_vertices": 4}}
    return Calibration(fits=fits, equilibria=eq, mesh=mesh,
                       parameters={"n_vertices": args[0] if args else 578, "summary": summary},
                       provenance=default_provenance(command=kwargs.get("command", "")))


def test_calibrate_json_keys_and_file(capsys, tmp_path, monkeypatch):
    seen = {}

    def fake(*args, **kwargs):
        seen.update(args=args, kwargs=kwargs)
        return _fake_calibration(*args, **kwargs)

    monkeypatch.setattr("pipeline.calibration.protocol.calibrate", fake)
    out = tmp_path / "sub" / "cal.h5"
    code, text, err = _run(["calibrate", "--vertices", "600", "--out", str(out), "--shear-modulus", "5",
                            "--powers", "F2=0,1,2", "--json"], capsys)
    assert code == 0, err
    rep = json.loads(text)
    assert rep["file"] == str(out) and out.exists()
    assert set(rep["quarter_turn_zero_force"]) >= {"alpha13", "energy_J"}
    assert set(rep["fits"]) == {"F1", "F2", "alpha12", "f2", "f3"}
    for name, f in rep["fits"].items():
        assert set(f) >= {"coefficients", "alpha13_range", "rms_residual", "powers"}
        keys = list(f["coefficients"])
        assert keys == [f"a^{k}" for k in f["powers"]] and f["powers"] == sorted(f["powers"])  # lowest first
    assert rep["fits"]["F1"]["powers"] == [2, 3, 4]
    # the arguments reached calibrate(), and the command line is the provenance
    assert seen["args"][:2] == (600, 5.0) and seen["kwargs"]["powers"] == {"F2": (0, 1, 2)}
    back = read_potentials(out)
    assert back.provenance["command"].startswith("rbcshear calibrate --vertices 600")


def test_calibrate_keeps_shapes_only_when_asked(capsys, tmp_path, monkeypatch):
    seen = []

    def fake(*args, **kwargs):
        seen.append(kwargs["keep_shapes"])
        return _fake_calibration(*args, **kwargs)

    monkeypatch.setattr("pipeline.calibration.protocol.calibrate", fake)
    assert _run(["calibrate", "--out", str(tmp_path / "c.h5"), "--no-transitions"], capsys)[0] == 0
    # a calibration without shapes cannot be exported: one line, exit status 2
    code, _, err = _run(["calibrate", "--out", str(tmp_path / "d.h5"), "--no-transitions",
                         "--export-shapes", str(tmp_path / "shapes")], capsys)
    assert seen == [False, True]
    assert code == 2 and "keep_shapes" in err and len(err.strip().splitlines()) == 1


def test_calibrate_table_output(capsys, tmp_path, monkeypatch):
    monkeypatch.setattr("pipeline.calibration.protocol.calibrate", _fake_calibration)
    code, text, err = _run(["calibrate", "--out", str(tmp_path / "c.h5")], capsys)
    assert code == 0, err
    assert "quarter-turn zero-force state" in text and "F1" in text


@pytest.mark.parametrize("argv, flag", [
    (["--vertices", "50"], "--vertices"),
    (["--vertices", "300000"], "--vertices"),
    (["--shear-modulus", "0"], "--shear-modulus"),
    (["--bending-rigidity", "-1"], "--bending-rigidity"),
    (["--area", "-5"], "--area"),
    (["--volume", "300"], "--volume"),
    (["--powers", "F9=1,2"], "--powers"),
    (["--powers", "F2=a,b"], "--powers"),
    (["--powers", "F2=0,9"], "powers"),
])
def test_calibrate_errors_are_one_line_with_exit_2(capsys, tmp_path, argv, flag):
    code, text, err = _run(["calibrate", "--out", str(tmp_path / "x.h5")] + argv, capsys)
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and flag in err
    assert not (tmp_path / "x.h5").exists()


def test_nan_argument_is_refused_by_the_parser(capsys):
    assert main(["calibrate", "--shear-modulus", "nan"]) == 2     # main returns the status
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "--shear-modulus" in err


@pytest.mark.parametrize("argv, flag", [
    (["--potentials", "does-not-exist.h5"], "--potentials"),
    (["--eta-in", "0"], "--eta-in"),
    (["--shear-rates", "0.1,-1"], "--shear-rates"),
    (["--shear-rates", "abc"], "--shear-rates"),
    (["--tol", "0"], "--tol"),
])
def test_compare_errors_are_one_line_with_exit_2(capsys, argv, flag):
    code, text, err = _run(["compare", "--no-figures"] + argv, capsys)
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and flag in err


def test_compare_refuses_a_damaged_file(capsys, tmp_path):
    bad = tmp_path / "bad.h5"
    bad.write_bytes(SHIPPED.read_bytes()[:5000])
    code, text, err = _run(["compare", "--potentials", str(bad), "--no-figures"], capsys)
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and "not a usable potentials file" in err


def test_compare_json_keys_and_figures(capsys, tmp_path):
    """Default --potentials is the shipped file; both sets side by side; figures F1, F2,
    α12, f2, f3 as PNG and PDF with provenance metadata."""
    out = tmp_path / "figs"
    code, text, err = _run(["compare", "--shear-rates", "0.2", "--tol", "1e-3", "--out", str(out), "--json"],
                           capsys)
    assert code == 0, err
    rep = json.loads(text)
    assert rep["potentials"] == str(SHIPPED)
    for name in ("calibrated", "fixed_fits"):
        s = rep[name]
        assert s["shear_rate_tb"] > 0 and s["shear_rate_tt"] > s["shear_rate_tb"]
        assert s["points"][0]["regime"] == "TT"
        assert set(s["coefficients"]) >= {"F1", "F2", "alpha12", "f2", "f3"}
    assert rep["fixed_fits"]["coefficients"]["F2"]["coefficients"] == {"a^0": 0.2, "a^1": 0.8}
    names = sorted(p.name for p in out.iterdir())
    for fn in ("F1", "F2", "alpha12", "f2", "f3"):
        assert f"calibration_{fn}.png" in names and f"calibration_{fn}.pdf" in names
    from PIL import Image

    meta = Image.open(out / "calibration_F2.png").info
    assert "rbcshear" in meta.get("Software", "") and "compare" in meta.get("Title", "")


def test_compare_table_output(capsys, tmp_path):
    code, text, err = _run(["compare", "--shear-rates", "0.2", "--tol", "1e-3", "--no-figures"], capsys)
    assert code == 0, err
    assert "gamma*_tb" in text and "gamma*_tt" in text and "calibrated" in text and "fixed fits" in text


# --- --preset (mesh accuracy presets, issue 6 item 2) -----------------------------------
def test_calibrate_preset_flag_reaches_calibrate(capsys, tmp_path, monkeypatch):
    seen = {}

    def fake(*args, **kwargs):
        seen.update(args=args, kwargs=kwargs)
        return _fake_calibration(*args, **kwargs)

    monkeypatch.setattr("pipeline.calibration.protocol.calibrate", fake)
    monkeypatch.chdir(tmp_path)
    code, text, err = _run(["calibrate", "--preset", "fast", "--json"], capsys)
    assert code == 0, err
    n_fast = MP.PRESETS["fast"]["n_vertices"]
    # no --vertices: calibrate gets None and the preset decides; the file is named by its N
    assert seen["args"][0] is None and seen["kwargs"]["preset"] == "fast"
    rep = json.loads(text)
    assert rep["file"].endswith(f"calibration_N{n_fast}.h5") and rep["preset"] == "fast"
    cmd = read_potentials(rep["file"]).provenance["command"]
    assert f"--vertices {n_fast}" in cmd and cmd.endswith("--preset fast")
    # an explicit --vertices wins over the preset
    code, text, err = _run(["calibrate", "--preset", "precise", "--vertices", "700", "--out",
                            str(tmp_path / "p.h5")], capsys)
    assert code == 0, err
    assert seen["args"][0] == 700 and seen["kwargs"]["preset"] == "precise"
    # without a flag: no preset, calibrate's own default N
    code, text, err = _run(["calibrate", "--out", str(tmp_path / "d.h5")], capsys)
    assert code == 0, err
    assert seen["args"][0] is None and seen["kwargs"]["preset"] is None


def test_calibrate_bad_preset_is_one_line_with_exit_2(capsys):
    assert main(["calibrate", "--preset", "quick"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "--preset" in err and "standard" in err


def test_compare_flags_runs_outside_the_fitted_range(capsys, tmp_path):
    # the shipped calibration was fitted on α13 ∈ [−0.065, 0.266]; at η_in* = 1 and γ̇* = 1
    # the cell's α13 swings beyond it (peak to peak ≈ 0.5), at γ̇* = 0.05 it stays inside
    code, text, err = _run(["compare", "--eta-in", "1.0", "--shear-rates", "0.05,1",
                            "--no-figures", "--out", str(tmp_path), "--json"], capsys)
    assert code == 0, err
    cal = json.loads(text)["calibrated"]
    lo, hi = cal["coefficients"]["alpha13_range"]
    by_rate = {p["shear_rate"]: p for p in cal["points"]}
    for g, p in by_rate.items():
        inside = lo <= p["alpha13_min"] and p["alpha13_max"] <= hi
        assert p["within_fitted_range"] is inside
    assert by_rate[1.0]["within_fitted_range"] is False
    assert cal["extrapolated_shear_rates"] == [g for g, p in by_rate.items() if not p["within_fitted_range"]]


def test_branch_and_F2_flags_reach_calibrate(capsys, tmp_path, monkeypatch):
    """--phi90-branch, --both-branches, --f2 and --f2-window are passed on (interface names of
    issue 10) and recorded in the command line of the provenance."""
    seen = {}

    def fake(*args, **kwargs):
        seen.update(kwargs)
        return _fake_calibration(*args, **kwargs)

    monkeypatch.setattr("pipeline.calibration.protocol.calibrate", fake)
    out = tmp_path / "b.h5"
    code, text, err = _run(["calibrate", "--out", str(out), "--phi90-branch", "free", "--both-branches",
                            "--f2", "window", "--f2-window", "-0.1", "0.04", "--no-transitions", "--json"], capsys)
    assert code == 0, err
    assert seen["phi90_branch"] == "free" and seen["both_branches"] is True
    assert seen["F2_construction"] == "window" and seen["F2_window"] == (-0.1, 0.04)
    cmd = read_potentials(out).provenance["command"]
    assert "--phi90-branch free" in cmd and "--f2 window" in cmd and "--f2-window -0.1,0.04" in cmd
    assert "--both-branches" in cmd
    rep = json.loads(text)
    assert "phi90_branch" in rep and "F2_constructions" in rep and "F2_construction_transitions" not in rep


@pytest.mark.parametrize("argv, flag", [
    (["--f2-window", "0.05", "-0.1"], "--f2-window"),
    (["--f2", "quadratic"], "--f2"),
    (["--phi90-branch", "cup"], "--phi90-branch"),
    (["--powers", "F2=0,1,2", "--f2", "tangent"], "--powers F2"),
])
def test_bad_branch_and_F2_choices_are_one_line_errors(capsys, tmp_path, argv, flag):
    """Refused before any mesh work (the options are checked first), one line naming the flag."""
    try:
        code, text, err = _run(["calibrate", "--out", str(tmp_path / "x.h5"), *argv], capsys)
    except SystemExit as exc:      # argparse's own refusal of a choice
        out = capsys.readouterr()
        code, text, err = exc.code, out.out, out.err
    assert code == 2 and text == ""
    assert len(err.strip().splitlines()) == 1 and flag in err, err


@pytest.mark.parametrize("argv, expected", [([], "lbfgs"), (["--minimizer", "scipy"], "scipy")])
def test_minimizer_flag_reaches_calibrate(capsys, tmp_path, monkeypatch, argv, expected):
    """--minimizer (issue 14.1) is passed on as the calibration option ``minimizer`` and a
    non-default one is recorded in the provenance's command line."""
    seen = {}

    def fake(*args, **kwargs):
        seen.update(kwargs)
        return _fake_calibration(*args, **kwargs)

    monkeypatch.setattr("pipeline.calibration.protocol.calibrate", fake)
    out = tmp_path / "m.h5"
    code, text, err = _run(["calibrate", "--out", str(out), "--no-transitions", "--json", *argv], capsys)
    assert code == 0, err
    assert seen["minimizer"] == expected
    assert ("--minimizer scipy" in read_potentials(out).provenance["command"]) == (expected == "scipy")


def test_minimizer_option_is_checked():
    from pipeline.calibration.options import checked_options

    assert checked_options({})["minimizer"] == "lbfgs"
    with pytest.raises(ValueError, match="minimizer='newton': accepted lbfgs, scipy"):
        checked_options({"minimizer": "newton"})
