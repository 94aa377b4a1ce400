"""The comparison scene with a potentials file: the file's coefficients reach the dynamics
exactly as the built-in fixed fits do."""
from __future__ import annotations



import numpy as np
import pytest

from pipeline.cache import Cache
from pipeline.commands.scenes import run_scene
from pipeline.calibration.polynomial import UNITS, PolynomialFit
from pipeline.calibration.potentials_file import Calibration, write_potentials
from reduced_model.coefficients import FIXED_FITS


def fixed_fits_file(path):
    fits = {}
    for name, poly in FIXED_FITS.functions().items():
        n = len(poly.powers)
        fits[name] = PolynomialFit(name, tuple(poly.powers), np.asarray(poly.values, dtype=float),
                                   np.zeros((n, n)), 0.0, (-0.2, 0.6), 12, UNITS[name])
    write_potentials(path, Calibration(fits=fits, alpha13_max=FIXED_FITS.alpha13_max))
    return path


SCENE = """\
name = "cmp"
compute = "comparison"
[model]
kind = "deformable"
eta_in = 0.5
EXTRA
coefficients = "file"
coefficients_file = "ff.h5"
[comparison]
shear_rates = [0.1]
[accuracy]
preset = "fast"
[output]
folder = "out"
formats = ["png"]
"""


@pytest.mark.parametrize("extra, source", [
    ("", "pipeline.calibration.comparison.compare"),
    # an explicit η_mb* (here the default 3.1 η_in*) is outside compare()'s arguments: the
    # stage then computes the same quantities itself from reduced_model
    ("eta_mb = 1.55", "compare_fallback"),
])
def test_comparison_with_a_file_of_the_fixed_fits(tmp_path, monkeypatch, extra, source):
    monkeypatch.chdir(tmp_path)
    fixed_fits_file(tmp_path / "ff.h5")
    (tmp_path / "cmp.toml").write_text(SCENE.replace("EXTRA", extra))
    cache = Cache(tmp_path / "cache")
    result = run_scene(tmp_path / "cmp.toml", cache=cache, log=None, progress=False)
    assert [s["name"] for s in result["stages"]] == ["potentials", "comparison", "outputs"]
    assert result["coefficients"] == "file"
    n = result["summary_numbers"]
    assert source in n["source"]
    for label in ("calibrated", "fixed_fits"):
        assert 0 < n[label]["shear_rate_tb"] < n[label]["shear_rate_tt"]
        assert n[label]["shear_rate_tb_per_s"] > 0
        assert n[label]["points"][0]["regime"] == "TT"          # γ̇* = 0.1 ≫ γ̇*_tt
    # the same functions through the file give the same transitions
    assert n["calibrated"]["shear_rate_tb"] == pytest.approx(n["fixed_fits"]["shear_rate_tb"], rel=1e-12)
    assert n["calibrated"]["shear_rate_tt"] == pytest.approx(n["fixed_fits"]["shear_rate_tt"], rel=1e-12)
    assert (tmp_path / "out" / "cmp_coefficients.png").is_file()
    assert (tmp_path / "out" / "cmp_report.md").is_file()
    # a changed file is a changed input: the potentials key and everything after it miss
    from pipeline.scenes import load_scene, make_plan
    assert all(s.cached for s in make_plan(load_scene(tmp_path / "cmp.toml"), cache).stages)
    with open(tmp_path / "ff.h5", "ab") as fh:
        fh.write(b"\0")
    plan = make_plan(load_scene(tmp_path / "cmp.toml"), cache)
    assert not any(s.cached for s in plan.stages)


def test_report_states_the_branch_and_F2_construction_of_the_file(tmp_path, monkeypatch):
    """Issue 10: the report of a comparison says which quarter-turn branch and which F2
    construction the calibrated coefficients come from (a cup named as such); a file
    without those records gets no such entry (nothing invented)."""
    monkeypatch.chdir(tmp_path)
    fixed_fits_file(tmp_path / "ff.h5")
    (tmp_path / "cmp.toml").write_text(SCENE.replace("EXTRA", ""))
    n = run_scene(tmp_path / "cmp.toml", cache=Cache(tmp_path / "c0"), log=None, progress=False)["summary_numbers"]
    assert "calibration" not in n
    from pipeline.calibration.potentials_file import read_potentials
    cal = read_potentials(tmp_path / "ff.h5")
    cal.parameters = {"summary": {"phi90_branch": "free", "F2_construction": "full",
                                  "quarter_turn_zero_force": {"alpha13": -0.108, "energy_muR0sq": 0.089,
                                                              "asymmetry": 0.267, "cup": True}}}
    cal.provenance = {"code_sha256": "ab" * 32}
    write_potentials(tmp_path / "ff.h5", cal)
    n = run_scene(tmp_path / "cmp.toml", cache=Cache(tmp_path / "c1"), log=None, progress=False)["summary_numbers"]
    assert n["calibration"] == {"phi90_branch": "free", "F2_construction": "full", "zero_force_alpha13": -0.108,
                                "zero_force_energy_muR0sq": 0.089, "zero_force_asymmetry": 0.267, "cup": True,
                                "code_sha256": "ab" * 8}
    report = (tmp_path / "out" / "cmp_report.md").read_text()
    assert "phi90_branch: free" in report and "F2_construction: full" in report and "cup: True" in report
