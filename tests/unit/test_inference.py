"""Parameters inferred from measurements (docs/experiments.md §7).

Asserted: the weight of a group is the standard error of its median (the scatter of
medians of groups drawn from one normal distribution matches it); data made by the model at
known parameters with Gaussian noise of known σ give those parameters back within three
standard errors, and errors four times smaller with a quarter of the noise; the issue's
spellings of the parameters work; bad input is one line naming the flag.
"""
import json

import numpy as np
import pytest

from pipeline.cli import main
from pipeline.experiments.cell import CellParameters
from pipeline.experiments.data import read_measurements
from pipeline.experiments.inference import Problem, infer, parse_fit, synthetic_targets, targets
from reduced_model.coefficients import FIXED_FITS

TRUTH = CellParameters(membrane_viscosity_ratio=2.0, barrier_scale=1.3)
CONDITIONS = ([("tank_treading_frequency", 28.9, g) for g in (8.0, 32.0, 130.0)]
              + [("inclination_angle", 23.9, g) for g in (5.6, 25.9, 120.0)]
              + [("inclination_angle", 104.0, g) for g in (1.2, 8.3, 56.3)])
SIGMA = {"tank_treading_frequency": 5e-4, "inclination_angle": 0.2}


def _write(path, rows, header="theta_deg"):
    path.write_text("# synthetic\neta_o_mPas,shear_rate_1_per_s," + header + "\n"
                    + "".join(f"{e},{g},{v}\n" for e, g, v in rows))
    return path


def test_the_weight_of_a_group_is_the_standard_error_of_its_median(tmp_path):
    rng = np.random.default_rng(0)
    n, spread = 25, 0.5
    rates = 2.0 ** np.arange(40)          # 40 groups, a factor 2 apart (separate groups)
    rows = [(20.0, g, 15.0 + spread * z) for g in rates for z in rng.standard_normal(n)]
    rows += [(20.0, 1e14, 15.0)]          # one single cell: takes the pooled spread
    ts = targets([read_measurements(_write(tmp_path / "a.csv", rows))])
    big = [t for t in ts if t.n == n]
    medians = np.array([t.median for t in big])
    assert np.std(medians, ddof=1) == pytest.approx(np.mean([t.sigma for t in big]), rel=0.25)
    assert np.mean([t.sigma for t in big]) == pytest.approx(np.sqrt(np.pi / 2) * spread / np.sqrt(n), rel=0.15)
    single = [t for t in ts if t.n == 1][0]
    assert single.sigma_source == "pooled"
    assert single.sigma == pytest.approx(np.sqrt(np.pi / 2) * spread, rel=0.15)


def test_the_issue_spellings_are_aliases():
    assert parse_fit("eta_mb,E0_scale") == ("eta_mb_ratio", "barrier_scale")
    assert parse_fit(["eta_in", "barrier_scale"]) == ("eta_in", "barrier_scale")
    with pytest.raises(ValueError, match="accepted: eta_mb_ratio"):
        parse_fit("stiffness")
    with pytest.raises(ValueError, match="twice"):
        parse_fit("eta_mb,eta_mb_ratio")


def _fit(scale, seed=4):
    sigma = {k: v * scale for k, v in SIGMA.items()}
    problem = Problem(FIXED_FITS, synthetic_targets(FIXED_FITS, CONDITIONS, TRUTH, sigma, seed=seed),
                      "eta_mb,E0_scale")
    return infer(problem)


def test_known_parameters_are_recovered_within_their_errors():
    """Truth η_mb/η_in = 2, barrier × 1.3, fitted from the default cell (3.1, 1): within 3
    standard errors; a quarter of the noise (the same draws, scaled) gives errors ~4×
    smaller, and χ²/dof ~ 1 (the noise is what σ says)."""
    full, quarter = _fit(1.0), _fit(0.25)
    for r in (full, quarter):
        assert r["converged"], r["message"]
        assert r["not_tank_treading"] == []
        for name, truth in (("eta_mb_ratio", 2.0), ("barrier_scale", 1.3)):
            p = r["parameters"][name]
            assert abs(p["estimate"] - truth) < 3 * p["stderr"], (name, p)
        assert r["chi2_per_dof"] < 4.0
    for name in ("eta_mb_ratio", "barrier_scale"):
        ratio = quarter["parameters"][name]["stderr"] / full["parameters"][name]["stderr"]
        assert ratio == pytest.approx(0.25, rel=0.2), name
    # a more viscous membrane lowers f/gamma and theta, a higher barrier raises them: one compensates
    # the other, so their estimates are positively correlated
    assert full["correlation"]["matrix"][0][1] > 0.5


@pytest.mark.slow
def test_errors_are_the_size_of_the_scatter_over_noise_draws():
    """Over 8 noise draws the standardised errors (estimate − truth)/stderr have a mean
    square of order 1 (χ² with 16 degrees of freedom: < 2.5 at ≥ 99 %)."""
    z2 = []
    for seed in range(8):
        r = _fit(1.0, seed)
        z2 += [((r["parameters"][n]["estimate"] - t) / r["parameters"][n]["stderr"]) ** 2
               for n, t in (("eta_mb_ratio", 2.0), ("barrier_scale", 1.3))]
    assert 0.2 < np.mean(z2) < 2.5


def test_infer_command_json_figures_and_errors(tmp_path, capsys):
    rng = np.random.default_rng(1)
    rows = [(28.9, g, 0.04 - 0.003 * np.log(g / 8.0) + 0.002 * z) for g in (8.0, 32.0, 128.0)
            for z in rng.standard_normal(5)]
    data = _write(tmp_path / "f.csv", rows, header="f_over_shear_rate")
    out = tmp_path / "figs"
    code = main(["infer", "--method", "least-squares", "--data", str(data), "--fit", "eta_mb", "--out", str(out),
                 "--json"])
    res = json.loads(capsys.readouterr().out)
    assert code == 0
    assert set(res) >= {"parameters", "correlation", "chi2", "dof", "chi2_per_dof", "residuals",
                        "residual_summary", "converged", "status", "message", "identifiability", "figures"}
    p = res["parameters"]["eta_mb_ratio"]
    assert p["units"] == "1" and p["stderr"] > 0 and len(res["residuals"]) == 3
    assert res["dof"] == 2
    assert (out / "inference_fit.png").exists() and (out / "inference_correlation.pdf").exists()
    for argv, flag in ((["--fit", "stiffness"], "--fit"), (["--eta-in", "-1"], "--eta-in"),
                       (["--coefficients", str(tmp_path / "none.h5")], "--coefficients")):
        assert main(["infer", "--data", str(data), "--no-figures"] + argv) == 2
        err = capsys.readouterr().err
        assert flag in err and len(err.strip().splitlines()) == 1
    assert main(["infer", "--data", str(tmp_path / "missing.csv"), "--no-figures"]) == 2
    assert "--data" in capsys.readouterr().err
