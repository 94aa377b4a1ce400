"""The population posterior of issue 21 (pipeline.experiments.posterior, tt_surrogate,
population_inference, cell_file): the interpolant's exactness, the
likelihood against a dense Gaussian, the surrogate against direct runs, and the honesty of
the intervals on synthetic populations made by the model (coverage of the truth)."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from pipeline.calibration.family_file import read_family
from pipeline.experiments.cell_space import CELL_PARAMETERS, FamilyCellModel, parse_cell_fit
from pipeline.experiments.posterior import (PopulationPosterior, maximum_a_posteriori, observations,
                                            sample_posterior)
from pipeline.experiments.synthetic_population import PopulationTruth, synthetic_observations
from pipeline.experiments.tt_surrogate import TankTreadingSurrogate, build_surrogate, local_lagrange_weights
from pipeline.resources import shipped_family_file

NAMES = ("eta_mb", "sfs")
DESIGN = ([("inclination_angle", e, g) for e in (23.9, 104.0) for g in (10.0, 40.0, 160.0)]
          + [("tank_treading_frequency", 28.9, g) for g in (16.0, 64.0)])
#: the synthetic box: ln eta_mb about 1.5e-7 N s/m (x/÷ e^0.6), the stress-free fraction 0.1 ... 0.7
BOX = ([math.log(1.5e-7) - 0.6, 0.1], [math.log(1.5e-7) + 0.6, 0.7])


@pytest.fixture(scope="module")
def model():
    return FamilyCellModel(read_family(shipped_family_file()))


@pytest.fixture(scope="module")
def surrogate(model):
    conds = sorted({(e, g) for _, e, g in DESIGN})
    return build_surrogate(model, NAMES, conds, points=5, box=BOX, check_samples=6, cache=False)


@pytest.mark.parametrize("order", [1, 3])
def test_local_lagrange_weights_are_exact_for_polynomials_of_their_order(order):
    rng = np.random.default_rng(0)
    lo, hi, n = -1.3, 2.1, 7
    nodes = np.linspace(lo, hi, n)
    c = rng.standard_normal(order + 1)
    f = lambda x: sum(ci * x ** i for i, ci in enumerate(c))
    x = rng.uniform(lo, hi, 50)
    idx, w = local_lagrange_weights(x, lo, hi, n, order)
    np.testing.assert_allclose(w.sum(axis=1), 1.0, atol=1e-13)
    np.testing.assert_allclose((w * f(nodes)[idx]).sum(axis=1), f(x), atol=1e-11)


def test_surrogate_is_close_to_direct_runs_in_a_narrow_box(surrogate):
    """Measured at 6 random cells (the surrogate's own check): ⟨θ⟩ within 0.3°, f/γ̇ within
    1e-3 (observed 0.09° and 2e-4; the data's cell scatter is ≈ 1.5° and 4e-3)."""
    chk = surrogate.meta["check"]
    assert chk["classification_disagreements"] == 0
    assert chk["theta_mean_deg"]["max_abs"] < 0.3
    assert chk["f_over_shear_rate"]["max_abs"] < 1e-3


def test_surrogate_file_round_trip(surrogate, tmp_path):
    p = surrogate.save(tmp_path / "s.npz")
    s2 = TankTreadingSurrogate.load(p)
    X = surrogate.lo + 0.37 * (surrogate.hi - surrogate.lo)
    for q in ("f_over_shear_rate", "theta_mean_deg", "tt"):
        assert np.array_equal(surrogate.evaluate(X[None])[q], s2.evaluate(X[None])[q])


def _dense_log_likelihood(post, theta):
    """log N(y; m, Σ) with Σ built densely per donor (the check of the Sherman–Morrison form)."""
    t = theta[None]
    xbar, spread, lnsig = post.split(t)
    tau = post.offsets(t)
    mo = post.moments(xbar, spread)
    obs = post.obs
    ll = 0.0
    for u in np.unique(obs.unit):
        sel = np.flatnonzero(obs.unit == u)
        mu = np.array([mo[post.sur_q[post.q_of_obs[o]]][0][0, obs.condition[o]] for o in sel])
        G = np.array([mo[post.sur_q[post.q_of_obs[o]]][1][0, :, obs.condition[o]] for o in sel])
        var = np.exp(2 * lnsig[0])[post.q_of_obs[sel]] + (G ** 2) @ (spread[0] ** 2)
        C = np.diag(var)
        dq = post.dq_of_obs[sel]
        t_obs = np.where(dq >= 0, tau[0, np.maximum(dq, 0)], 0.0) if tau.shape[1] else np.zeros(len(sel))
        C = C + np.outer(t_obs, t_obs)
        r = obs.value[sel] - mu
        ll += -0.5 * (len(sel) * math.log(2 * math.pi) + np.linalg.slogdet(C)[1] + r @ np.linalg.solve(C, r))
    return ll


def test_likelihood_equals_the_dense_gaussian(model, surrogate):
    truth = PopulationTruth(NAMES, (math.log(1.5e-7), 0.4), (0.0, 0.0), (0.1, 0.05),
                            {"inclination_angle": 0.5, "tank_treading_frequency": 1e-3}, {"inclination_angle": 0.7})
    obs = synthetic_observations(model, truth, DESIGN, donors=3, cells=2, seed=1)
    post = PopulationPosterior(surrogate, obs, model)
    assert post.donor_quantities == ["tank_treading_frequency", "inclination_angle"]
    rng = np.random.default_rng(3)
    lo, hi = post.bounds()
    for _ in range(3):
        th = lo + (hi - lo) * (0.05 + 0.9 * rng.random(post.ndim))
        assert post.log_likelihood(th[None])[0] == pytest.approx(_dense_log_likelihood(post, th), rel=1e-10, abs=1e-8)


def _coverage(model, surrogate, reps, seed0):
    """Truth drawn from the prior box of the means (uniform, the posterior's prior there) per
    repetition; fraction of repetitions whose 68 % and 95 % intervals of each mean hold it."""
    rng = np.random.default_rng(seed0)
    hits68 = np.zeros(2)
    hits95 = np.zeros(2)
    for r in range(reps):
        mean = surrogate.lo + (surrogate.hi - surrogate.lo) * rng.random(2)
        truth = PopulationTruth(NAMES, tuple(mean), (0.0, 0.0), (0.1, 0.05),
                                {"inclination_angle": 0.5, "tank_treading_frequency": 1e-3}, {"inclination_angle": 0.5})
        obs = synthetic_observations(model, truth, DESIGN, donors=5, cells=4, seed=seed0 + r)
        post = PopulationPosterior(surrogate, obs, model)
        run = sample_posterior(post, 24, 300, 150, seed=r, start=maximum_a_posteriori(post)["theta"])
        x = post.split(run["chain"])[0]
        lo68, hi68 = np.percentile(x, [16, 84], axis=0)
        lo95, hi95 = np.percentile(x, [2.5, 97.5], axis=0)
        hits68 += (lo68 <= mean) & (mean <= hi68)
        hits95 += (lo95 <= mean) & (mean <= hi95)
    return hits68 / reps, hits95 / reps


def test_68_percent_intervals_cover_the_truth_about_68_percent_of_the_time(model, surrogate):
    """10 synthetic populations (5 donors x 4 cells x 8 conditions, made by direct runs of the
    model), the truth drawn from the prior: of the 20 intervals of the two means, 8 ... 18 hold
    the truth (the binomial 99 % range at 0.68; intervals 2x too narrow would hold ~8 of 20,
    a failure about half the time, 3x too narrow ~5). Measured: see docs/experiments.md §8."""
    c68, c95 = _coverage(model, surrogate, 10, 500)
    n68 = int(round(20 * c68.mean()))
    assert 8 <= n68 <= 18, (c68, c95)
    assert c95.mean() >= 0.75, (c68, c95)


@pytest.mark.slow
def test_coverage_over_40_populations(model, surrogate):
    """The same over 40 populations: 80 intervals, 68 % coverage in 0.55 ... 0.81 and 95 % in
    0.88 ... 1 (binomial 99 % ranges)."""
    c68, c95 = _coverage(model, surrogate, 40, 900)
    assert 0.55 <= c68.mean() <= 0.81, (c68, c95)
    assert c95.mean() >= 0.88, (c68, c95)


def test_fit_names_are_checked():
    assert parse_cell_fit("eta_mb, sfs,kappa") == ("eta_mb", "sfs", "kappa")
    assert parse_cell_fit("stress_free,bending_rigidity") == ("sfs", "kappa")
    for bad in ("stiffness", "eta_mb,eta_mb", ""):
        with pytest.raises(ValueError, match="--fit"):
            parse_cell_fit(bad)
    assert set(CELL_PARAMETERS) == {"eta_mb", "sfs", "kappa", "mu", "v_star", "eta_in"}
    for p in CELL_PARAMETERS.values():
        assert p.source and p.units and p.bounds[0] < p.bounds[1]


def test_observations_group_donors_into_units(tmp_path):
    from pipeline.experiments.data import read_measurements
    path = tmp_path / "a.csv"
    path.write_text("eta_o_mPas,donor,shear_rate_1_per_s,theta_deg\n" +
                    "\n".join(f"23.9,{d},{g},{10 + d}" for d in (1, 2) for g in (10.0, 10.5, 40.0)) + "\n")
    obs = observations([read_measurements(path)])
    assert len(obs) == 6 and len(obs.groups) == 2 and obs.unit.max() == 1
    assert obs.donor_unit.all()
    assert np.all(np.diff(obs.unit) >= 0)            # units contiguous
    sub = obs.subset(obs.unit == 1)
    assert len(sub) == 3 and sub.unit.max() == 0 and len(sub.groups) == 2
