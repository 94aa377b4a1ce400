"""Mesh generation, quality, checks and IO (spec 2.1, issue 3 item 1)."""

import numpy as np
import pytest

from mesh_sim.mesh import (EVANS_FUNG, biconcave_mesh, check_closed_manifold, quality_report,
                           read_mesh, scaled_to_area, sphere_mesh, write_mesh)


@pytest.mark.parametrize("n", [200, 578, 1001, 2562])
def test_exact_vertex_count_and_closed_sphere_topology(n):
    m = biconcave_mesh(n)
    assert m.n_vertices == n
    # a closed triangulated sphere: F = 2N - 4, E = 3N - 6
    assert len(m.faces) == 2 * n - 4
    assert len(m.edges) == 3 * n - 6
    check_closed_manifold(m.faces, n)  # raises if open, non-manifold or inconsistently oriented
    assert m.volume() > 0  # outward orientation
    q = quality_report(m, None, None)
    assert q["watertight"] and q["winding_consistent"] and q["euler_number"] == 2


def test_deterministic_for_given_n_and_seed():
    a, b = biconcave_mesh(578, seed=0), biconcave_mesh(578, seed=0)
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)
    c = biconcave_mesh(578, seed=7)
    assert not np.allclose(a.vertices, c.vertices)


def test_vertices_lie_on_the_evans_fung_surface():
    """Smoothing moves vertices only along the exact rest surface."""
    m = biconcave_mesh(578)
    D0, a0, a1, a2 = (EVANS_FUNG[k] for k in ("D0", "a0", "a1", "a2"))
    x1, x2, x3 = m.vertices.T
    rho2 = x1 ** 2 + x3 ** 2
    assert rho2.max() <= (D0 / 2) ** 2 * (1 + 1e-12)
    profile = D0 * np.sqrt(np.clip(1 - 4 * rho2 / D0 ** 2, 0, None)) * (
        a0 + a1 * rho2 / D0 ** 2 + a2 * rho2 ** 2 / D0 ** 4)
    assert np.max(np.abs(np.abs(x2) - profile)) < 1e-9


def test_evans_fung_area_and_volume_match_the_spec_values():
    """Spec 2.1: the Evans-Fung shape has S ~ 134.1 um^2 and V ~ 94.1 um^3."""
    m = biconcave_mesh(8000)
    assert m.area() == pytest.approx(134.1, abs=0.2)
    assert m.volume() == pytest.approx(94.1, abs=0.2)


def test_quality_at_default_resolution():
    """Spec 2.1 target: smallest angle near 39 deg and no obtuse triangle at N = 578."""
    q = quality_report(scaled_to_area(biconcave_mesh(578)))
    assert q["min_angle_deg"] >= 39.0
    assert q["n_obtuse"] == 0 and q["max_angle_deg"] < 90.0
    assert q["edge_rel_std"] < 0.15
    assert q["area_um2"] == pytest.approx(135.0, rel=1e-12)
    assert abs(q["alpha13"]) < 1e-3


def test_smoothing_improves_on_the_raw_mapped_hull():
    raw = quality_report(biconcave_mesh(578, smoothing_steps=0), None, None)
    smooth = quality_report(biconcave_mesh(578), None, None)
    assert smooth["min_angle_deg"] > raw["min_angle_deg"] + 5
    assert smooth["edge_rel_std"] < raw["edge_rel_std"]


@pytest.mark.parametrize("bad", [10, 99, 10**7, 578.5])
def test_bad_vertex_count_is_a_one_line_error(bad):
    with pytest.raises(ValueError, match="n_vertices") as exc:
        biconcave_mesh(bad)
    assert "\n" not in str(exc.value)


def test_vtu_and_xdmf_roundtrip_with_point_data(tmp_path):
    m = scaled_to_area(biconcave_mesh(300))
    f = np.random.default_rng(0).standard_normal((300, 3))
    for name in ("cell.vtu", "cell.xdmf"):
        path = tmp_path / name
        write_mesh(path, m.vertices, m.faces, {"force_pN": f, "energy_density": f[:, 0]})
        back = read_mesh(path)
        assert np.allclose(back.vertices, m.vertices)
        assert back.faces.shape == m.faces.shape
        import meshio

        raw = meshio.read(path)
        assert np.allclose(raw.point_data["force_pN"], f)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".tmp-")]  # atomic writes leave nothing


def test_read_mesh_reorients_an_inward_mesh(tmp_path):
    s = sphere_mesh(200, radius=2.0)
    path = tmp_path / "inward.vtu"
    write_mesh(path, s.vertices, s.faces[:, ::-1])
    back = read_mesh(path)
    assert back.volume() == pytest.approx(s.volume(), rel=1e-12)


def _one_line_error(path, pattern):
    with pytest.raises(ValueError, match=pattern) as exc:
        read_mesh(path)
    assert "\n" not in str(exc.value)


def test_read_mesh_rejects_bad_files(tmp_path):
    import meshio

    s = sphere_mesh(200)
    meshio.write(tmp_path / "open.vtu", meshio.Mesh(s.vertices, [("triangle", s.faces[1:])]))
    _one_line_error(tmp_path / "open.vtu", "open surface")
    # an extra triangle on an existing edge: that edge has three triangles
    f = s.faces
    a, b = f[0, 0], f[0, 1]
    far = int(np.argmax(np.linalg.norm(s.vertices - s.vertices[a], axis=1)))
    extra = np.vstack([f, [[a, b, far], [b, a, far]]])
    meshio.write(tmp_path / "nonmanifold.vtu", meshio.Mesh(s.vertices, [("triangle", extra)]))
    _one_line_error(tmp_path / "nonmanifold.vtu", "non-manifold|open surface")
    flipped = f.copy()
    flipped[5] = flipped[5, ::-1]
    meshio.write(tmp_path / "flipped.vtu", meshio.Mesh(s.vertices, [("triangle", flipped)]))
    _one_line_error(tmp_path / "flipped.vtu", "orientation")
    (tmp_path / "junk.stl").write_text("this is not a mesh\n")
    _one_line_error(tmp_path / "junk.stl", "unreadable")
    _one_line_error(tmp_path / "missing.vtu", "no such file")
    meshio.write(tmp_path / "lines.vtu", meshio.Mesh(s.vertices, [("line", np.array([[0, 1], [1, 2]]))]))
    _one_line_error(tmp_path / "lines.vtu", "no triangles")
