"""The reduced-model command line: JSON interface keys, valid combinations, one-line
errors with exit status 2 (issue 2)."""
import json
import subprocess
import sys

import pytest

from pipeline.cli import main


def run_cli(capsys, *argv):
    code = main(list(argv))
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_factors_json_keys(capsys):
    code, out, _ = run_cli(capsys, "factors", "--axes", "1", "0.25", "1", "--json")
    data = json.loads(out)
    assert code == 0
    assert {"f0", "f1", "f2", "f3", "c0", "B", "eta_c"} <= data.keys()
    assert data["f0"] == pytest.approx(2 / (4 + 0.25))


def test_classify_ks_is_the_closed_form(capsys):
    code, out, _ = run_cli(capsys, "classify", "--model", "ks", "--axes", "1", "0.25", "1",
                           "--eta-eff", "1", "--json")
    data = json.loads(out)
    assert code == 0 and data["regime"] == "TT" and data["ratio"] is None
    assert data["f_theta"] == 0.0
    assert data["f_phi"] == pytest.approx(1 / (2 * 3.141592653589793 * (17 / 15) * 1.875))


def test_classify_fixed_locked_reports_ratio(capsys):
    code, out, _ = run_cli(capsys, "classify", "--model", "fixed", "--potential", "F0", "--axes",
                           "1", "0.25", "1", "--U-e", "0.78", "--json")
    data = json.loads(out)
    assert code == 0
    assert data["regime"] == "locked" and data["ratio"] == [1, 1]
    assert data["f_theta"] == pytest.approx(data["f_phi"], rel=1e-8)
    for key in ("regime", "ratio", "f_theta", "f_phi", "theta_rotations", "phi_rotations",
                "rotation_number_stderr", "swinging"):
        assert key in data


def test_classify_deformable_with_shear_rate_and_per_tau_frequencies(capsys):
    code, out, _ = run_cli(capsys, "classify", "--model", "deformable", "--potential", "F0",
                           "--shear-rate", "0.3", "--eta-in", "0.5", "--json")
    data = json.loads(out)
    assert code == 0 and data["regime"] == "TT"
    assert data["f_phi_per_tau"] == pytest.approx(0.3 * data["f_phi"])
    assert 0 < data["swinging"]["theta_amplitude"] < 0.1


@pytest.mark.parametrize("argv,fragment", [
    (["classify", "--model", "ks", "--axes", "1", "0.25", "1", "--potential", "F0"], "does not take --potential"),
    (["classify", "--model", "fixed", "--axes", "1", "0.25", "1"], "needs --U-e"),
    (["classify", "--model", "fixed", "--axes", "1", "0.25", "1", "--U-e", "0.5", "--shear-rate", "1"], "not both"),
    (["classify", "--model", "fixed", "--potential", "F9", "--axes", "1", "0.25", "1", "--U-e", "0.5"], "invalid choice"),
    (["classify", "--model", "fixed", "--axes", "0.25", "1", "1", "--U-e", "0.5"], "a1 must be > a2"),
    (["classify", "--model", "fixed", "--axes", "1", "0.25", "1", "--U-e", "nan"], "finite"),
    (["classify", "--model", "deformable", "--shear-rate", "0.3", "--eta-in", "-1"], "eta_in must be > 0"),
    (["classify", "--model", "deformable", "--potential", "F4", "--shear-rate", "0.3", "--eta-in", "1"], "F0 or Fa"),
    (["classify", "--model", "deformable", "--shear-rate", "0.3", "--eta-in", "1", "--axes", "1", "0.5", "1"], "does not take --axes"),
    (["classify", "--model", "deformable", "--shear-rate", "0.3", "--eta-in", "1", "--initial", "0", "0", "0.9"], "initial alpha13"),
    (["factors", "--axes", "1", "1", "1"], "must be > A2"),
])
def test_bad_arguments_exit_2_with_one_line(capsys, argv, fragment):
    with pytest.raises(SystemExit) as exc:
        code = main(argv)
        raise SystemExit(code)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert fragment in err
    assert len(err.strip().splitlines()) == 1
    assert "Traceback" not in err


def test_console_entry_point_runs_as_module():
    proc = subprocess.run([sys.executable, "-m", "pipeline", "classify", "--model", "ks", "--axes",
                           "1", "0.5", "1", "--eta-eff", "0.5", "--json"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["regime"] == "TT"
    bad = subprocess.run([sys.executable, "-m", "pipeline", "classify", "--model", "ks"],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr


def test_classify_and_sweep_take_a_preset(capsys):
    base = ["classify", "--model", "fixed", "--potential", "F0", "--axes", "1", "0.25", "1",
            "--U-e", "0.70", "--json"]
    f = {}
    for preset in ("fast", "precise"):
        code, out, _ = run_cli(capsys, *base, "--preset", preset)
        assert code == 0
        f[preset] = json.loads(out)["f_phi"]
    # TT at U_e = 0.70: fast states f_rot to 1e-6 relative (docs/accuracy.md)
    assert f["fast"] == pytest.approx(f["precise"], rel=1e-6)
    line = ["sweep", "--model", "fixed", "--axes", "1", "0.25", "1", "--U-e", "0.7", "0.9", "6",
            "--json"]
    code, out, _ = run_cli(capsys, *line)
    early = json.loads(out)
    code2, out, _ = run_cli(capsys, *line, "--no-early-stop")
    full = json.loads(out)
    assert code == code2 == 0 and early["regime"] == full["regime"]
    code = main(line + ["--preset", "exact"])
    err = capsys.readouterr().err
    assert code == 2 and "--preset" in err and "standard" in err
    assert len(err.strip().splitlines()) == 1
