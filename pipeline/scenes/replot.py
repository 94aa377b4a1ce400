"""Redrawing a scene's figures from its results file, without computing anything:
:func:`plot_results` (``rbcshear plot RESULTS.h5 [--out DIR]``).

A results file (``NAME_results.h5``, :func:`pipeline.scenes.output_folder.write_outputs`)
holds every stage's result tree and the scene as it was run (``scene_toml``; a file
written before it kept the scene is read with the ``NAME_scene.toml`` beside it). The
figures are drawn by the same :func:`pipeline.scenes.figures.draw_figures` a run uses,
from the trees read back, so a redraw gives the run's figure files.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

from pipeline.outputs import check_output_dir
from pipeline.results import load
from pipeline.scenes.figures import draw_figures
from pipeline.scenes.scene import Scene, load_scene
from pipeline.scenes.vocabulary import FIGURE_FORMATS


class _Replot:
    """What the figures read of a run's context: the scene and the stages' results."""

    def __init__(self, scene: Scene, results: dict):
        self.scene, self.results = scene, results
        self.entries: dict = {}


def scene_of_results(path, tree=None) -> Scene:
    """The scene a results file was run from (ValueError when the file does not say and no
    ``NAME_scene.toml`` lies beside it, or when it no longer validates)."""
    path = Path(path)
    tree = load(path) if tree is None else tree
    name = str(tree.get("scene") or path.name.removesuffix("_results.h5"))
    text = tree.get("scene_toml")
    origin = Path(str(tree.get("scene_path") or f"{name}.toml"))
    if not text:
        beside = path.with_name(f"{name}_scene.toml")
        if not beside.is_file():
            raise ValueError(f"{path}: the file does not keep its scene (written before rbcshear kept it) "
                             f"and there is no {beside.name} beside it")
        text, origin = beside.read_text(encoding="utf-8"), beside
    resolution = tree.get("resolution")
    return load_scene(origin, resolution=resolution if resolution in ("default", "full") else None,
                      text=str(text))


def plot_results(path, out=None, formats=None) -> list[Path]:
    """Redraw the figures of the scene whose results file is ``path`` into ``out`` (default:
    the file's folder), in ``formats`` (default: the scene's ``output.formats``); returns
    the files written. Nothing is computed: the figures come from the stored results.

    ValueError for a file that is not a results file of a scene, a format not accepted or
    an output folder that cannot be written."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"RESULTS {str(path)!r}: no such file (a scene's NAME_results.h5)")
    try:
        tree = load(path)
    except (ValueError, OSError) as exc:
        why = str(exc).splitlines()[0].removeprefix(f"{path}: ")
        raise ValueError(f"RESULTS {str(path)!r}: {why}; accepted: a scene's NAME_results.h5") from None
    if "stages" not in tree or "compute" not in tree:
        raise ValueError(f"RESULTS {str(path)!r}: not a scene's results file (no stages; "
                         f"accepted: the NAME_results.h5 that `rbcshear run` writes)")
    scene = scene_of_results(path, tree)
    if formats:
        bad = [f for f in formats if f not in FIGURE_FORMATS]
        if bad:
            raise ValueError(f"--formats {','.join(bad)}: not a figure format; accepted: {', '.join(FIGURE_FORMATS)}")
        scene = dataclasses.replace(scene, output=dict(scene.output, formats=list(formats)))
    folder = check_output_dir(Path(out) if out is not None else path.parent, "--out")
    folder.mkdir(parents=True, exist_ok=True)
    written: list[str] = []
    draw_figures(_Replot(scene, dict(tree["stages"])), folder, written)
    return [folder / n for n in written]


__all__ = ["plot_results", "scene_of_results"]
