"""Synthetic measurements of a population with known parameters, made by the model itself
(direct runs, not the surrogate): the ground truth of the honesty checks of the posterior
(issue 21 item 5; tests/unit/test_posterior.py, docs/experiments.md §8).

A population is :class:`PopulationTruth`: the means x̄ of the fitted parameters (sampling
coordinates), the donor and cell spreads, the noise σ_q per quantity and the donors'
offset τ_q. :func:`synthetic_observations` draws ``donors`` donors (δ_d ~ N(0, diag(s_D²)),
an offset ~ N(0, τ_q²) each), and at every condition of the design ``cells`` cells of each
donor (ε ~ N(0, diag(s_C²))), runs the deformable model of every cell, and adds the noise.
A cell that does not tank-tread is not measured (as in the experiments).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pipeline.experiments.inference import INFERENCE_ACCURACY
from pipeline.experiments.posterior import QUANTITY_OF, QUANTITY_ORDER, Observations
from pipeline.experiments.predictions import tank_treading_of_models

__all__ = ["PopulationTruth", "synthetic_observations"]


@dataclass(frozen=True)
class PopulationTruth:
    """Known parameters (sampling coordinates of ``names``); noise and offsets per quantity."""

    names: tuple
    mean: tuple
    donor_sd: tuple
    cell_sd: tuple
    noise: dict = field(default_factory=dict)
    donor_offset: dict = field(default_factory=dict)


def synthetic_observations(model, truth: PopulationTruth, design, donors: int, cells: int, seed: int = 0,
                           accuracy=None, workers=None) -> Observations:
    """Observations of a synthetic population (see the module doc). ``design``: a list of
    (quantity, η0 mPa·s, γ̇ s⁻¹); every donor is measured at every condition (a quantity
    without donors in the real files can be given donors here too)."""
    rng = np.random.default_rng(seed)
    k = len(truth.names)
    mean = np.asarray(truth.mean, dtype=float)
    conditions = sorted({(float(e), float(g)) for _, e, g in design})
    where = {c: i for i, c in enumerate(conditions)}
    records, models, rates = [], [], []
    for d in range(donors):
        delta = np.asarray(truth.donor_sd) * rng.standard_normal(k)
        offset = {q: truth.donor_offset.get(q, 0.0) * rng.standard_normal() for q in QUANTITY_ORDER}
        for quantity, eta0, rate in design:
            for _ in range(cells):
                x = mean + delta + np.asarray(truth.cell_sd) * rng.standard_normal(k)
                v = model.values(truth.names, x)
                models.append(model.model(v, float(eta0), float(rate)))
                rates.append(float(rate))
                noise = truth.noise.get(quantity, 0.0) * rng.standard_normal()
                records.append((quantity, where[(float(eta0), float(rate))], d, offset[quantity] + noise))
    res = tank_treading_of_models(models, np.array(rates), accuracy or INFERENCE_ACCURACY, workers)
    rows = []
    for (quantity, c, d, extra), regime, f, th in zip(records, res["regime"], res["f_over_shear_rate"],
                                                       res["theta_mean_deg"]):
        if regime != "TT":
            continue
        value = (f if QUANTITY_OF[quantity] == "f_over_shear_rate" else th) + extra
        rows.append((QUANTITY_ORDER.index(quantity), c, float(value), d))
    rows.sort(key=lambda r: r[3])
    groups = []
    gindex = {}
    for q, c, _, _ in rows:
        if (q, c) not in gindex:
            gindex[(q, c)] = len(groups)
            groups.append(dict(file="synthetic", quantity=QUANTITY_ORDER[q], outer_viscosity_mpas=conditions[c][0],
                               shear_rate_per_s=conditions[c][1], condition=c))
    value = np.array([r[2] for r in rows])
    group = np.array([gindex[(r[0], r[1])] for r in rows], dtype=int)
    for gi, g in enumerate(groups):
        v = value[group == gi]
        q25, med, q75 = np.percentile(v, [25, 50, 75])
        g.update(n=int(v.size), median=float(med), q25=float(q25), q75=float(q75))
    return Observations(conditions, np.array([r[0] for r in rows], dtype=int), np.array([r[1] for r in rows], dtype=int),
                        value, np.array([r[3] for r in rows], dtype=int), group,
                        np.ones(len(rows), dtype=bool), groups, ["synthetic"])
