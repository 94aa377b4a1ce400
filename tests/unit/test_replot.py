"""``rbcshear plot RESULTS.h5`` and :func:`pipeline.scenes.plot_results` (issue 24, item 4):
a scene's figures redrawn from its results file alone — the same files as the run's, and
no stage computed."""
import numpy as np
import pytest
from matplotlib.image import imread

from pipeline.cache import Cache
from pipeline.cli import main
from pipeline.commands.scenes import run_scene
from pipeline.scenes import plot_results
from pipeline.scenes import stages

#: the main job, small: the comparison at one γ̇*, 8 grid points and 6 in the band
SMALL_MAIN = """
name = "small_main"
compute = "comparison"
[model]
kind = "deformable"
potential = "F0"
coefficients = "shipped"
eta_in = 0.5
[comparison]
shear_rates = [0.1]
band_points = 6
[sweep.x]
parameter = "shear_rate"
start = 0.005
stop = 3.0
points = 8
spacing = "log"
[accuracy]
preset = "fast"
[output]
folder = "{folder}"
"""


@pytest.fixture(scope="module")
def small_main(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("replot")
    scene = tmp / "small_main.toml"
    scene.write_text(SMALL_MAIN.format(folder=tmp / "out"))
    run_scene(scene, progress=False, cache=Cache(tmp / "cache"), log=None)
    return tmp / "out"


def _figures(folder):
    return sorted(p.name for p in folder.iterdir() if p.suffix == ".png")


def test_plot_redraws_the_same_figures_without_computing(small_main, tmp_path, monkeypatch):
    def refuse(ctx, stage):
        raise AssertionError(f"stage {stage.name} was computed by a redraw")

    for kind in list(stages.RUNNERS):
        monkeypatch.setitem(stages.RUNNERS, kind, refuse)
    files = plot_results(small_main / "small_main_results.h5", tmp_path / "again")
    assert sorted(f.name for f in files) == _figures(small_main) == ["small_main_coefficients.png",
                                                                     "small_main_frequencies.png"]
    for f in files:
        assert np.array_equal(imread(f), imread(small_main / f.name)), f.name


def test_band_points_in_the_results(small_main):
    from pipeline.results import load
    tree = load(small_main / "small_main_results.h5")
    for label in ("calibrated", "fixed_fits"):
        band = tree["stages"][f"band_{label}"]
        g = np.asarray(band["coords"]["shear_rate"])
        inside = (g > band["shear_rate_tb"]) & (g < band["shear_rate_tt"])
        assert inside.sum() == 2 and g.size == 6


def test_plot_command(small_main, tmp_path, capsys):
    out = tmp_path / "cli"
    assert main(["plot", str(small_main / "small_main_results.h5"), "--out", str(out),
                 "--formats", "svg", "--json"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["small_main_coefficients.svg", "small_main_frequencies.svg"]


@pytest.mark.parametrize("args, words", [
    (["no_such_results.h5"], "RESULTS 'no_such_results.h5': no such file"),
    (["{results}", "--formats", "gif"], "--formats gif: not a figure format; accepted: png, pdf, svg"),
    (["{scene}"], "small_main_scene.toml': not a readable HDF5 file"),
])
def test_plot_refuses_in_one_line(small_main, capsys, args, words):
    paths = {"results": str(small_main / "small_main_results.h5"), "scene": str(small_main / "small_main_scene.toml")}
    assert main(["plot", *[a.format(**paths) for a in args]]) == 2
    err = capsys.readouterr().err
    assert words in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
