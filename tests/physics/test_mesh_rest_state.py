"""The relaxed rest state (spec 2.1): an equilibrium with alpha13 = 0, S and V on target."""
import numpy as np
import pytest

from mesh_sim.minimize import Objective
from mesh_sim.rest_state import build_rest_state


@pytest.fixture(scope="module")
def rest():
    return build_rest_state(578)


def test_rest_state_is_an_equilibrium(rest):
    forces = Objective(rest.model).residual_forces(rest.vertices)
    assert forces.max() <= 1e-3  # pN, the default tolerance
    assert rest.relaxation[-1]["converged"]


def test_rest_state_targets_and_symmetry(rest):
    q = rest.quality()
    assert abs(q["area_rel_dev"]) < 1e-3 and abs(q["volume_rel_dev"]) < 1e-3
    assert abs(q["alpha13"]) < 1e-3
    # spec 2.1: the rest shape's alpha12 is about 0.51-0.54 (below the fixed fit's 0.56)
    assert 0.50 < q["alpha12"] < 0.55
    assert q["min_angle_deg"] > 39 and q["n_obtuse"] == 0
    # the reference is the relaxed shape: the prestress left at rest is small
    assert q["rest_max_bond_strain"] < 0.01
    # a biconcave disc with its axis on x2: thin along x2, round in x1-x3
    assert q["L2_um"] < 0.4 * q["L1_um"]


def test_rest_bending_energy_is_that_of_a_discocyte(rest):
    """Bending dominates the rest energy; a discocyte at reduced volume 0.64 costs more
    than a sphere (8 pi kappa) but less than 2x that."""
    t = rest.model.terms(rest.vertices)
    ratio = t["bending"] / (8 * np.pi * rest.model.kappa)
    assert 1.2 < ratio < 2.0
    assert t["bond"] + t["local_area"] < 0.01 * t["bending"]
