"""`rbcshear mesh` and `rbcshear stretch` (issue 3 item 5): JSON keys, files, errors."""
import json
import subprocess
import sys

import meshio
import numpy as np
import pytest

from pipeline.cli import main


def _run(argv, capsys):
    code = main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_mesh_json_keys(capsys, tmp_path):
    path = tmp_path / "rest.vtu"
    code, out, err = _run(["mesh", "--vertices", "400", "--out", str(path), "--json"], capsys)
    assert code == 0
    rep = json.loads(out)
    for key in ("n_vertices", "n_faces", "area_um2", "volume_um3", "min_angle_deg"):
        assert key in rep
    assert rep["n_vertices"] == 400 and rep["n_faces"] == 796
    assert rep["area_um2"] == pytest.approx(135.0, rel=1e-3)
    assert rep["volume_um3"] == pytest.approx(94.0, rel=1e-3)
    import meshio

    m = meshio.read(path)
    assert len(m.points) == 400
    assert "force_bending_pN" in m.point_data and "energy_density_bond_pN_per_um" in m.point_data


def test_stretch_json_and_files(capsys, tmp_path):
    out_dir = tmp_path / "run"
    code, out, err = _run(["stretch", "--forces", "0,40", "--vertices", "400", "--out", str(out_dir),
                           "--json"], capsys)
    assert code == 0, err
    rep = json.loads(out)
    assert len(rep["states"]) == 2
    for s in rep["states"]:
        for key in ("force_pN", "L1_um", "L2_um", "L3_um", "alpha13", "energy_J", "converged"):
            assert key in s
        assert s["converged"] is True
    assert rep["states"][0]["force_pN"] == 0 and rep["states"][1]["force_pN"] == 40
    assert rep["states"][1]["L1_um"] > rep["states"][0]["L1_um"] + 1.0
    assert rep["states"][1]["energy_J"] > rep["states"][0]["energy_J"] > 0
    names = sorted(p.name for p in out_dir.iterdir())
    assert sum(n.endswith(".vtu") for n in names) == 2
    assert "mills_comparison.png" in names and "mills_comparison.pdf" in names
    assert not [n for n in names if n.startswith(".tmp")]
    assert err == ""  # no progress bar when stderr is not a terminal
    # a ParaView series: the collection lists every state with its force as the time
    import re
    pvd = (out_dir / "stretch.pvd").read_text()
    listed = re.findall(r'timestep="([^"]+)"[^>]*file="([^"]+)"', pvd)
    assert [float(t) for t, _ in listed] == [0.0, 40.0]
    assert sorted(f for _, f in listed) == sorted(n for n in names if n.endswith(".vtu"))
    # cell data: the area strain is ~0 at rest and positive somewhere when stretched
    rest, pulled = (meshio.read(out_dir / f) for _, f in listed)
    assert np.abs(rest.cell_data["area_strain"][0]).max() < 1e-3
    assert np.isclose(rest.cell_data["area_um2"][0].sum(), 135.0, rtol=1e-3)
    assert pulled.cell_data["area_strain"][0].max() > 1e-3
    np.testing.assert_allclose(pulled.cell_data["stretch_major"][0] * pulled.cell_data["stretch_minor"][0],
                               1 + pulled.cell_data["area_strain"][0], rtol=1e-9)
    # field data: the state's recorded numbers; point data: the bead force ±f on the patches,
    # balanced by the membrane to within the residual of the patch's vertices
    for mesh, state in zip((rest, pulled), rep["states"]):
        assert float(mesh.field_data["force_pN"][0]) == state["force_pN"]
        assert float(mesh.field_data["alpha13"][0]) == state["alpha13"]
        pd = mesh.point_data
        r_max = np.linalg.norm(pd["force_residual_pN"], axis=1).max()
        assert r_max == pytest.approx(state["max_residual_force_pN"], rel=1e-6)
        for sign in (1, -1):
            patch = pd["bead_patch"] == sign
            assert pd["force_external_pN"][patch, 0].sum() == pytest.approx(sign * state["force_pN"], abs=1e-9)
            assert abs(pd["force_membrane_pN"][patch, 0].sum() + sign * state["force_pN"]) <= patch.sum() * r_max


def test_stretch_displacement_control_and_patch_fraction(capsys):
    code, out, err = _run(["stretch", "--separations", "6.5,9", "--vertices", "300",
                           "--patch-fraction", "0.04", "--json"], capsys)
    assert code == 0, err
    rep = json.loads(out)
    assert rep["patch_sizes"] == [12, 12]
    f = [s["force_pN"] for s in rep["states"]]
    assert f[0] < 0 < f[1]  # compression, then tension


def test_stretch_table_output(capsys):
    code, out, err = _run(["stretch", "--forces", "10", "--vertices", "300"], capsys)
    assert code == 0
    assert "L1_um" in out and "converged" in out


@pytest.mark.parametrize("argv, fragment", [
    (["mesh", "--vertices", "20"], "--vertices 20"),
    (["stretch", "--forces", "1,x"], "--forces"),
    (["stretch", "--forces", "10", "--shear-modulus", "-6"], "--shear-modulus"),
    (["stretch", "--forces", "10", "--bending-modulus", "-0.2"], "--bending-modulus"),
    (["stretch", "--forces", "10", "--local-area-modulus", "-1"], "--local-area-modulus"),
    (["stretch", "--forces", "10", "--patch-fraction", "0.7"], "--patch-fraction"),
    (["stretch", "--separations", "-3"], "--separations"),
    (["mesh", "--mesh-file", "/nonexistent/cell.vtu"], "--mesh-file"),
])
def test_bad_input_is_one_line_with_status_2(argv, fragment, capsys):
    code, out, err = _run(argv, capsys)
    assert code == 2
    assert err.count("\n") == 1 and fragment in err
    assert out == ""


def test_open_mesh_file_is_rejected(tmp_path, capsys):
    import meshio

    from mesh_sim.mesh import sphere_mesh

    s = sphere_mesh(200)
    path = tmp_path / "open.vtu"
    meshio.write(path, meshio.Mesh(s.vertices, [("triangle", s.faces[2:])]))
    code, out, err = _run(["stretch", "--forces", "10", "--mesh-file", str(path)], capsys)
    assert code == 2 and "open surface" in err and err.count("\n") == 1


def test_user_mesh_is_used_as_rest_shape(tmp_path, capsys):
    from mesh_sim.mesh import sphere_mesh, write_mesh

    s = sphere_mesh(300, radius=3.0)
    path = tmp_path / "sphere.vtu"
    write_mesh(path, s.vertices, s.faces)
    code, out, err = _run(["mesh", "--mesh-file", str(path), "--json"], capsys)
    assert code == 0
    rep = json.loads(out)
    assert rep["n_vertices"] == 300
    assert rep["area_um2"] == pytest.approx(4 * np.pi * 9, rel=0.02)  # inscribed polyhedron
    assert abs(rep["alpha13"]) < 0.01


def test_console_script_exit_status():
    res = subprocess.run([sys.executable, "-m", "pipeline", "mesh", "--vertices", "5"],
                         capture_output=True, text=True)
    assert res.returncode == 2 and "--vertices" in res.stderr
