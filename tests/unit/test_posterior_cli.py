"""`rbcshear infer` (posterior), `infer --validate`, `thresholds --cell` and `population
--cell` as a user runs them, on small data files (a fast preset, one fitted parameter)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from pipeline.cli import main


def _files(tmp_path):
    rng = np.random.default_rng(0)
    theta = tmp_path / "theta.csv"
    rows = [f"{e},{d},{g * (1 + 0.02 * rng.standard_normal()):.4f},{base - 1.5 * np.log10(g) + 0.8 * rng.standard_normal():.3f}"
            for e, base in ((23.9, 15.0), (104.0, 21.0)) for d in (1, 2, 3) for g in (10.0, 40.0, 160.0)
            for _ in range(2)]
    theta.write_text("# synthetic inclinations\neta_o_mPas,donor,shear_rate_1_per_s,theta_deg\n" + "\n".join(rows) + "\n")
    freq = tmp_path / "freq.csv"
    rows = [f"{g * (1 + 0.02 * rng.standard_normal()):.4f},{0.035 - 0.004 * np.log10(g / 16) + 0.002 * rng.standard_normal():.5f}"
            for g in (16.0, 64.0) for _ in range(5)]
    freq.write_text("# synthetic frequencies, suspending medium viscosity 28.9 mPa s\n"
                    "shear_rate_1_per_s,f_over_shear_rate\n" + "\n".join(rows) + "\n")
    return theta, freq


FAST = ["--fit", "eta_mb", "--preset", "fast", "--steps", "300", "--burn", "150", "--no-figures", "--json"]


def test_infer_writes_a_cell_file_and_thresholds_predict_from_it(tmp_path, capsys):
    theta, freq = _files(tmp_path)
    cell = tmp_path / "cell.json"
    code = main(["infer", "--data", str(freq), "--data", str(theta), "--out", str(cell)] + FAST)
    res = json.loads(capsys.readouterr().out)
    assert code == 0
    assert res["method"] == "posterior" and res["fit"] == ["eta_mb"]
    p = res["parameters"]["eta_mb"]
    assert p["units"] == "N*s/m" and p["interval95"][0] <= p["interval68"][0] <= p["median"] <= p["interval68"][1]
    assert p["prior_source"] and set(res["spreads"]) == {"eta_mb"}
    assert "inclination_angle" in res["donor_offsets"]
    assert len(res["predictive"]) == res["groups"] == 8
    assert {"chi2", "inside_quartiles", "coverage68", "coverage95"} <= set(res["scores"])
    doc = json.loads(cell.read_text())
    assert doc["schema"] == "rbcshear.cell" and doc["fit"] == ["eta_mb"]
    assert len(doc["posterior_samples"]["values"]) >= 2
    code = main(["thresholds", "--cell", str(cell), "--outer-viscosity", "50", "--draws", "2", "--tol", "1e-4",
                 "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0
    assert out["outer_viscosity_mpas"] == [50.0]
    assert out["tau_tt_Pa"][0] > 0 and out["tau_tb_Pa"][0] > 0
    lo, hi = out["tau_tt_Pa_interval95"][0]
    assert 0 < lo <= hi
    assert out["theta_above_tt_deg"][0] is not None
    assert out["units"]["tau_tt_Pa"] == "Pa"


def test_validate_scores_each_held_out_viscosity_against_the_defaults(tmp_path, capsys):
    theta, freq = _files(tmp_path)
    code = main(["infer", "--data", str(freq), "--data", str(theta), "--validate", "leave-one-viscosity-out",
                 "--out", str(tmp_path / "v")] + FAST)
    res = json.loads(capsys.readouterr().out)
    assert code == 0
    assert res["mode"] == "leave-one-viscosity-out" and len(res["folds"]) == 3
    for fold in res["folds"]:
        assert fold["held_out_groups"] > 0
        assert {"chi2", "inside_quartiles"} <= set(fold["scores"]) and "chi2" in fold["defaults_scores"]
        assert fold["beats_defaults"] == (fold["scores"]["chi2"] < fold["defaults_scores"]["chi2"])
        assert ("NOT" in fold["verdict"]) != fold["beats_defaults"]
    assert "folds predict" in res["summary"]


@pytest.mark.parametrize("argv, flag", [
    (["--fit", "stiffness"], "--fit"),
    (["--fit", "eta_mb", "--method", "posterior", "--coefficients", "fixed"], "--coefficients"),
    (["--fit", "eta_mb", "--validate", "leave-one-day-out"], "--validate"),
    (["--fit", "eta_mb", "--shear-modulus", "40"], "--shear-modulus"),
    (["--fit", "eta_mb", "--stress-free-volume", "0.99"], "--stress-free-volume"),
    (["--fit", "eta_mb,barrier_scale", "--method", "posterior"], "--fit"),
])
def test_bad_posterior_input_is_one_line_exit_2(tmp_path, capsys, argv, flag):
    theta, _ = _files(tmp_path)
    assert main(["infer", "--data", str(theta), "--no-figures"] + argv) == 2
    err = capsys.readouterr().err
    assert flag in err and len(err.strip().splitlines()) == 1


def test_a_cell_file_that_is_not_one_is_refused(tmp_path, capsys):
    bad = tmp_path / "cell.json"
    bad.write_text(json.dumps({"schema": "something else"}))
    assert main(["thresholds", "--cell", str(bad), "--outer-viscosity", "50", "--json"]) == 2
    err = capsys.readouterr().err
    assert "--cell" in err and "not a cell file" in err
    assert main(["thresholds", "--cell", str(tmp_path / "none.json"), "--outer-viscosity", "50"]) == 2
    assert "no such file" in capsys.readouterr().err
