"""ParaView series of membrane states (issue 13): principal stretches against closed forms,
field data that meshio reads back, the collection file."""
import math
import re

import meshio
import numpy as np
import pytest

from pipeline.state_series import (SeriesState, principal_stretches, triangle_areas, triangle_data,
                                   write_state_series, write_state_vtu)

# two triangles in the x1-x2 plane sharing an edge, and a third one tilted out of it
REST = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0], [0.3, 0.2, 0.8]])
FACES = np.array([[0, 1, 2], [1, 3, 2], [0, 1, 4]])


def _rotation(axis, angle):
    """Rodrigues' rotation matrix about a unit axis."""
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


@pytest.mark.parametrize("a, b", [(1.3, 0.8), (0.6, 1.7), (1.0, 1.0)])
def test_principal_stretches_of_an_in_plane_stretch_then_a_rigid_motion(a, b):
    """x = R diag(a, b, ·) X + t on the flat triangles: λ = (max(a, b), min(a, b)) whatever
    the rotation R and translation t (the strain measure is frame-indifferent)."""
    flat = FACES[:2]
    x = (_rotation([0.3, -1.0, 0.5], 1.1) @ (REST * [a, b, 1.0]).T).T + [2.0, -1.0, 0.5]
    lam = principal_stretches(x, REST, flat)
    np.testing.assert_allclose(lam, [[max(a, b), min(a, b)]] * 2, rtol=1e-12)


def test_principal_stretches_of_a_simple_shear():
    """x1 += s x2 on the flat triangles: λ1 λ2 = 1 (area kept) and λ1² + λ2² = 2 + s²
    (the trace of C = FᵀF, F = [[1, s], [0, 1]])."""
    s = 0.4
    x = REST.copy()
    x[:, 0] += s * REST[:, 1]
    lam = principal_stretches(x, REST, FACES[:2])
    np.testing.assert_allclose(lam[:, 0] * lam[:, 1], 1.0, rtol=1e-12)
    np.testing.assert_allclose((lam ** 2).sum(axis=1), 2.0 + s * s, rtol=1e-12)
    # the closed form: λ1 = s/2 + sqrt(1 + s²/4)
    np.testing.assert_allclose(lam[:, 0], s / 2 + math.sqrt(1 + s * s / 4), rtol=1e-12)


def test_area_strain_is_the_product_of_the_stretches_minus_one():
    rng = np.random.default_rng(3)
    x = REST + 0.1 * rng.standard_normal(REST.shape)
    data = triangle_data(x, FACES, REST)
    np.testing.assert_allclose(data["area_strain"], data["area_um2"] / triangle_areas(REST, FACES) - 1, rtol=1e-12)
    np.testing.assert_allclose(data["stretch_major"] * data["stretch_minor"], 1 + data["area_strain"], rtol=1e-10)
    assert np.all(data["stretch_major"] >= data["stretch_minor"]) and np.all(data["stretch_minor"] > 0)
    # the flat unit right triangles: area 1/2 each at rest
    np.testing.assert_allclose(triangle_areas(REST, FACES[:2]), 0.5, rtol=1e-15)


def test_field_data_read_back_and_non_finite_values_left_out(tmp_path):
    path = write_state_vtu(tmp_path / "s.vtu", REST, FACES, {"u": REST[:, 0]}, {"c": np.arange(3.0)},
                           {"force_pN": 12.5, "alpha13": -0.0972118812771, "target_separation_um": math.nan})
    m = meshio.read(path)
    assert float(m.field_data["force_pN"][0]) == 12.5
    assert float(m.field_data["alpha13"][0]) == -0.0972118812771    # repr round-trips exactly
    assert "target_separation_um" not in m.field_data
    np.testing.assert_array_equal(m.cell_data["c"][0], [0.0, 1.0, 2.0])
    np.testing.assert_array_equal(m.points, REST)
    assert not list(tmp_path.glob(".*tmp*"))


class _FlatModel:
    """An energy model with one term, E = Σ |x|²/2 (force −x on every vertex)."""

    def term_gradients(self, x):
        return {"spring": np.array(x)}

    def vertex_energy_densities(self, x):
        return {"spring": 0.5 * (x ** 2).sum(axis=1)}

    def mean_curvature(self, x):
        return np.zeros(len(x))


def test_a_series_lists_every_state_with_its_time(tmp_path):
    states = [SeriesState(t, f"sub/state_{k}.vtu", REST * (1 + t), fields={"state_index": k})
              for k, t in enumerate([0.0, 0.5, 2.0])]
    written = write_state_series(tmp_path / "out", "s.pvd", states, _FlatModel(), FACES, REST, "a label")
    text = (tmp_path / "out" / "s.pvd").read_text()
    listed = re.findall(r'timestep="([^"]+)"[^>]*file="([^"]+)"', text)
    assert listed == [("0", "sub/state_0.vtu"), ("0.5", "sub/state_1.vtu"), ("2", "sub/state_2.vtu")]
    assert "a label" in text and written[-1].name == "s.pvd" and len(written) == 4
    m = meshio.read(tmp_path / "out" / "sub" / "state_2.vtu")
    np.testing.assert_allclose(m.point_data["force_membrane_pN"], -REST * 3.0)
    # every triangle stretched by 3 in every direction
    np.testing.assert_allclose(m.cell_data["stretch_minor"][0], 3.0, rtol=1e-12)
    np.testing.assert_allclose(m.cell_data["area_strain"][0], 8.0, rtol=1e-12)
