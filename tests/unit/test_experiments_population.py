"""``rbcshear population`` (issue 12): sampled cells, their threshold stresses through the
checked surrogate, and the distributions' summaries.

Physics checked: a spread of μ only rescales the stresses (τ = γ̇* μ/R0, γ̇* independent of
μ), so the τ quantiles are the single cell's τ times the μ quantiles, exactly; V* enters the
reduced model only through γ̇* V* (spec 1.3), so a spread of V* alone is reproduced by the
scaling γ̇*(V*) = γ̇*(V0) V0/V* against direct searches; narrower distributions of η_in give
narrower intervals of τ, centred on the single cell, and for small spreads the width is
proportional to the spread (linear response); tank-treading cells turn slower than the
material of a sphere (f/γ̇ < 1/4π) and incline between 0 and 45°.
"""
import json
import math

import numpy as np
import pytest

from pipeline.cli import main
from pipeline.experiments.cell import CellParameters
from pipeline.experiments.population import (QUANTILE_LEVELS, distribution_summary, parse_spread,
                                             population_thresholds, sample_population)
from reduced_model.coefficients import FIXED_FITS

TOL = 1e-4                      # coarse: comparisons, not converged values
ETA0 = 25.0                     # mPa·s: η_in* = 0.4, TB and TT well apart


def run_cli(capsys, *argv):
    code = main(list(argv))
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def _population(capsys, *argv):
    code, out, err = run_cli(capsys, "population", "--outer-viscosity", str(ETA0), "--tol", str(TOL),
                             "--no-figures", "--json", *argv)
    assert code == 0, err
    return json.loads(out)


@pytest.fixture(scope="module")
def mu_only():
    """500 cells with μ spread by 20 % (lognormal) and nothing else: one search per kind."""
    pop = sample_population(CellParameters(), {"mu": 0.2}, 500, "lognormal", seed=3)
    return pop, population_thresholds(FIXED_FITS, ETA0, pop, tol=TOL)


def test_a_spread_of_mu_only_rescales_the_stresses_exactly(mu_only):
    pop, res = mu_only
    mu0 = CellParameters().shear_modulus_n_per_m
    mu_q = np.percentile(pop.values["mu"], QUANTILE_LEVELS) / mu0
    assert res["surrogate"]["method"] == {"TB": "exact", "TT": "exact"}
    assert res["surrogate"]["searches"] == 2
    for k in ("tb", "tt"):
        single = res["single_cell"][f"tau_{k}_Pa"]
        np.testing.assert_allclose(res[f"tau_{k}_Pa"]["quantiles"], single * mu_q, rtol=1e-12)
        np.testing.assert_allclose(res[f"shear_rate_{k}_per_s"]["quantiles"],
                                   single * mu_q / (ETA0 * 1e-3), rtol=1e-12)
    # the sample is the stated distribution: log μ normal with σ² = ln(1 + 0.2²), median μ0
    logs = np.log(pop.values["mu"] / mu0)
    sigma = math.sqrt(math.log(1.04))
    assert abs(np.mean(logs)) < 4 * sigma / math.sqrt(logs.size)
    assert np.std(logs) == pytest.approx(sigma, rel=0.1)


def test_a_spread_of_v_star_only_is_the_exact_scaling(capsys):
    data = _population(capsys, "--spread", "v_star=0.05", "--samples", "200", "--check-samples", "2")
    s = data["results"][0]["surrogate"]
    assert s["dimensions"] == [] and s["node_count"] == 1 and s["checked_samples"] == 3
    single = data["results"][0]["single_cell"]
    for k in ("TB", "TT"):
        assert s["method"][k] == "surrogate"
        # two searches to TOL each: the scaling reproduces the direct searches to about 2 TOL
        assert s["max_abs_error_checked"][k] <= 2 * TOL, s
        assert single[f"reduced_shear_rate_{k.lower()}"] > 0


def test_narrower_distributions_give_narrower_intervals_around_the_single_cell():
    widths, offsets = [], []
    for rel in (0.3, 0.1, 0.03):
        pop = sample_population(CellParameters(), {"eta_in": rel}, 300, "lognormal", seed=1)
        res = population_thresholds(FIXED_FITS, ETA0, pop, tol=TOL, level=1, check_samples=0)
        q = res["tau_tb_Pa"]["quantiles"]
        widths.append(q[3] - q[1])
        offsets.append(abs(q[2] / res["single_cell"]["tau_tb_Pa"] - 1))
        assert res["surrogate"]["dimensions"] == ["eta_in"]
    assert widths[0] > widths[1] > widths[2] > 0
    assert offsets[2] < 0.01 and offsets[2] <= offsets[0]
    # linear response: for small spreads the 16–84 % width is proportional to the spread
    assert widths[1] / widths[2] == pytest.approx(0.1 / 0.03, rel=0.25)


def test_the_same_seed_gives_the_same_cells_and_another_seed_other_cells():
    spread = parse_spread("mu=0.2,eta_in=0.3,eta_mb_ratio=0.2,v_star=0.05,barrier=0.3")
    a = sample_population(CellParameters(), spread, 100, "lognormal", seed=7)
    b = sample_population(CellParameters(), spread, 100, "lognormal", seed=7)
    c = sample_population(CellParameters(), spread, 100, "lognormal", seed=8)
    for k in spread:
        np.testing.assert_array_equal(a.values[k], b.values[k])
        assert not np.array_equal(a.values[k], c.values[k])
    # a parameter's draws do not depend on which other parameters are spread
    d = sample_population(CellParameters(), {"eta_in": 0.3}, 100, "lognormal", seed=7)
    np.testing.assert_array_equal(d.values["eta_in"], a.values["eta_in"])


def test_the_command_is_reproducible_with_its_seed(capsys):
    runs = [_population(capsys, "--spread", "mu=0.2", "--samples", "50", "--seed", s) for s in ("5", "5", "6")]
    for r in runs:
        r.pop("seconds")
        for e in r["results"]:
            e.pop("surrogate")
            e.pop("tank_treading_seconds")
    assert runs[0] == runs[1]
    assert runs[0]["results"][0]["tau_tb_Pa"] != runs[2]["results"][0]["tau_tb_Pa"]


def test_tank_treading_cells_turn_slower_than_a_sphere_and_incline_below_45_degrees(capsys):
    data = _population(capsys, "--spread", "mu=0.2", "--samples", "40", "--shear-rates", "50,200")
    rows = data["results"][0]["tank_treading"]
    assert [r["shear_rate_per_s"] for r in rows] == [50.0, 200.0]
    for r in rows:
        assert r["regimes"].get("TT", 0) == 40
        q = r["f_over_shear_rate"]["quantiles"]
        assert 0 < q[0] <= q[-1] < 1 / (4 * math.pi)
        t = r["theta_mean_deg"]["quantiles"]
        assert 0 < t[0] <= t[-1] < 45
        assert sum(r["f_over_shear_rate"]["histogram"]["counts"]) == 40


def test_the_summary_counts_missing_values_and_bins_every_finite_one():
    s = distribution_summary([1.0, 2.0, float("nan"), 4.0, 8.0], bins=4, log=True)
    assert s["n"] == 4 and s["missing"] == 1
    assert sum(s["histogram"]["counts"]) == 4
    assert s["histogram"]["bin_edges"][0] == pytest.approx(1.0) and s["histogram"]["bin_edges"][-1] == pytest.approx(8.0)
    np.testing.assert_allclose(np.diff(np.log(s["histogram"]["bin_edges"])), math.log(2) * 3 / 4)


def test_a_normal_distribution_is_truncated_at_zero_and_refused_when_too_wide():
    pop = sample_population(CellParameters(), {"barrier": 0.45}, 5000, "normal", seed=0)
    assert np.all(pop.values["barrier"] > 0)
    assert pop.redrawn["barrier"] > 0          # P(1 + 0.45 Z <= 0) = 1.3 %: some were drawn again
    with pytest.raises(ValueError, match="use --distribution lognormal"):
        sample_population(CellParameters(), {"barrier": 0.6}, 10, "normal", seed=0)


@pytest.mark.parametrize("argv,fragment", [
    (["--spread", "kappa=0.2"], "give --coefficients family"),
    (["--spread", "sfs=0.2"], "give --coefficients family"),
    (["--coefficients", "family", "--spread", "barrier=0.2"], "with a family give kappa and sfs"),
    (["--spread", "mu=0.2,foo=1"], "unknown parameter; accepted: mu, eta_in, eta_mb_ratio, v_star, barrier"),
    (["--spread", "mu=-0.1"], "must be a finite number >= 0"),
    (["--spread", "mu=0.1,mu=0.2"], "given twice"),
    (["--distribution", "normal", "--spread", "eta_in=0.7"], "use --distribution lognormal"),
    (["--potential", "F4"], "F4 is a barrier of the fixed-shape model only"),
    (["--shear-rates", "10,x"], "--shear-rates: '10,x': 'x' is not accepted"),
    (["--coefficients", "/no/such.h5"], "no such file"),
])
def test_bad_population_arguments_are_one_line_and_exit_2(capsys, argv, fragment):
    code, out, err = run_cli(capsys, "population", "--outer-viscosity", "25", "--no-figures", *argv)
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and fragment in err, err
