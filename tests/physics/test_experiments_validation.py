"""Predictions in physical units: invariances of the unit handling, and validation
against the Fischer & Korzeniewski 2015 measurements (tank-treading frequency at
η0 = 28.9 mPa·s; inclination at four viscosities)."""
from pathlib import Path

import numpy as np

from pipeline.experiments.cell import CellParameters
from pipeline.experiments.data import read_measurements
from pipeline.experiments.predictions import tank_treading
from reduced_model.coefficients import FIXED_FITS
from reduced_model.observables import classify

ROOT = Path(__file__).resolve().parents[2]
R0_M = np.sqrt(135.0 / (4 * np.pi)) * 1e-6      # spec 0
MU = 6e-6


def test_only_the_reduced_groups_matter():
    """Doubling η0 and η_in while halving γ̇ keeps γ̇* = γ̇ η0 R0/μ and η_in* = η_in/η0:
    the revolutions per unit strain and the angle are the same; doubling μ with γ̇ likewise."""
    base = tank_treading(FIXED_FITS, 30.0, [20.0, 80.0], CellParameters(inner_viscosity_mpas=10.0))
    scaled = tank_treading(FIXED_FITS, 60.0, [10.0, 40.0], CellParameters(inner_viscosity_mpas=20.0))
    stiff = tank_treading(FIXED_FITS, 30.0, [40.0, 160.0], CellParameters(shear_modulus_n_per_m=2 * MU))
    for other in (scaled, stiff):
        assert np.allclose(base["f_over_shear_rate"], other["f_over_shear_rate"], rtol=1e-9)
        assert np.allclose(base["theta_mean_deg"], other["theta_mean_deg"], rtol=1e-9)
    # the reduced rate is computed from spec 0 independently
    assert np.allclose(base["reduced_shear_rate"], np.array([20.0, 80.0]) * 30e-3 * R0_M / MU, rtol=1e-12)


def test_frequency_is_revolutions_of_a_material_point():
    """f/γ̇ = f_φ/2: the reduced model counts half-turns (changes of π) of φ."""
    cell = CellParameters()
    g = cell.reduced_shear_rate(50.0, 28.9)
    c = classify(cell.model(FIXED_FITS, 28.9, g))
    p = tank_treading(FIXED_FITS, 28.9, [50.0], cell)
    assert c.regime == "TT"
    assert np.isclose(p["f_over_shear_rate"][0], c.f_phi / 2, rtol=1e-12)
    assert p["f_over_shear_rate"][0] < 1 / (4 * np.pi)    # slower than a sphere's material points


def test_fixed_fits_frequency_lies_in_each_measured_group():
    """Fischer 2015, η0 = 28.9 mPa·s: the fixed fits' f/γ̇ lies inside the measured range
    (minimum to maximum) of every shear-rate group, and like the measured medians it falls
    with the shear rate."""
    m = read_measurements(ROOT / "data" / "fischer2015_tank_treading_frequency.csv")
    groups = m.groups()
    pred = np.array(tank_treading(FIXED_FITS, 28.9, [g.shear_rate_per_s for g in groups])["f_over_shear_rate"])
    for g, p in zip(groups, pred):
        v = m.values[g.rows]
        assert v.min() <= p <= v.max(), (g.shear_rate_per_s, p, v.min(), v.max())
    assert np.all(np.diff(pred) < 0) and np.all(np.diff([g.median for g in groups])[:-1] < 0)


def test_inclination_rises_with_the_medium_viscosity_as_measured():
    """At γ̇ ≈ 8 s⁻¹ the measured median inclination rises with η0 from 23.9 to 55.9 to
    104 mPa·s; so does the fixed fits' ⟨θ⟩, and it lies within 3° of each median."""
    m = read_measurements(ROOT / "data" / "fischer2015_inclination_angle.csv")
    near = {}
    for g in m.groups():
        if 6.0 < g.shear_rate_per_s < 10.0 and g.outer_viscosity_mpas > 20:
            near[g.outer_viscosity_mpas] = g
    etas = sorted(near)
    assert etas == [23.9, 55.9, 104.0]
    pred = [tank_treading(FIXED_FITS, e, [near[e].shear_rate_per_s])["theta_mean_deg"][0] for e in etas]
    meds = [near[e].median for e in etas]
    assert np.all(np.diff(meds) > 0) and np.all(np.diff(pred) > 0)
    assert np.all(np.abs(np.array(pred) - meds) < 3.0), (pred, meds)
