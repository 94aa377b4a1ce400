"""Discrete Helfrich energy of a sphere tends to 8πκ (spec 2.2), at a measured rate."""
import math

import numpy as np
import pytest

from mesh_sim.energy import EnergyModel
from mesh_sim.mesh import sphere_mesh

KAPPA = 0.2  # pN·um


def _bending(n, radius):
    s = sphere_mesh(n, radius=radius)
    return EnergyModel.from_reference(s.vertices, s.faces, kappa=KAPPA).terms(s.vertices)["bending"]


@pytest.mark.parametrize("radius", [1.0, 3.28])
def test_sphere_bending_energy_converges_to_8_pi_kappa(radius):
    ns = np.array([250, 500, 1000, 2000, 4000, 8000])
    exact = 8 * math.pi * KAPPA
    err = np.array([abs(_bending(n, radius) / exact - 1) for n in ns])
    slope = np.polyfit(np.log(ns), np.log(err), 1)[0]
    # errors shrink monotonically, like h^2 ~ 1/N (a slope of -1 on a log-log plot)
    assert np.all(np.diff(err) < 0)
    assert -1.15 < slope < -0.85, f"observed convergence rate N^{slope:.2f}"
    assert err[-1] < 1e-3
    # and the energy of a sphere does not depend on its radius (scale invariance)


def test_sphere_bending_energy_is_scale_invariant():
    assert _bending(1000, 0.5) == pytest.approx(_bending(1000, 7.0), rel=1e-12)
