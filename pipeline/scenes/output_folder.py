"""A scene's output folder: :func:`write_outputs` writes, for the scene NAME,

- ``NAME_results.h5``: every stage's result tree (group per stage; see
  :func:`pipeline.cache.write_tree`), with the scene, version and units as attributes;
- the figures (:func:`pipeline.scenes.figures.draw_figures`);
- for trajectories, the time series as CSV (one file per run) and HDF5;
- ``NAME_report.md``: a short report with the key numbers
  (:func:`pipeline.scenes.report.report_text`);
- ``NAME_scene.toml``: the scene as it was run;
- for a calibration, the potentials file it wrote.

Frequencies count half-turns (changes of π) per unit γ̇t ("per γ̇") unless named
``_rev_per_s`` (revolutions, full 2π turns, per second, where γ̇ in s⁻¹ is known) or ``_per_tau``.
"""
from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from pipeline import __version__
from pipeline.cache import write_tree
from pipeline.outputs import atomic_path
from pipeline.scenes.family_scene import copy_family_file
from pipeline.scenes.figures import draw_figures
from pipeline.scenes.plan import units_used
from pipeline.scenes.report import report_text


def _export_trajectories(ctx, folder, written):
    tree = ctx.results["trajectory"]
    name = ctx.scene.name
    for i, run in enumerate(tree["runs"].values()):
        cols = {"t_reduced": run["t"], "theta_rad": run["theta"], "phi_rad": run["phi"],
                "alpha13": run["alpha13"]}
        if "t_seconds" in run:
            cols = {"t_reduced": run["t"], "t_s": run["t_seconds"], **{k: v for k, v in cols.items() if k != "t_reduced"}}
        if "csv" in ctx.scene.task["export"]:
            target = folder / f"{name}_trajectory_{i}.csv"
            with atomic_path(target) as tmp:
                header = (f"# rbcshear trajectory; scene {name}; {tree.get('vary') or 'point'}"
                          f" = {run.get('value')}; t_reduced = γ̇t; angles in rad\n")
                arr = np.column_stack([np.asarray(v, dtype=float) for v in cols.values()])
                with open(tmp, "w") as fh:
                    fh.write(header)
                    fh.write(",".join(cols) + "\n")
                    np.savetxt(fh, arr, delimiter=",", fmt="%.12g")
            written.append(target.name)
    if "hdf5" in ctx.scene.task["export"]:
        target = folder / f"{name}_trajectories.h5"
        with atomic_path(target) as tmp:
            write_tree(tmp, {"runs": tree["runs"], "units": {"t": "1/γ̇", "t_seconds": "s",
                                                             "theta": "rad", "phi": "rad"}})
        written.append(target.name)


def _copy_potentials_file(ctx, folder: Path, written: list) -> None:
    """The calibration's potentials file, as ``calibration_N<vertices>.h5``."""
    t = ctx.results["calibration"]
    entry = ctx.entries.get("calibration")
    if entry is not None and entry.file("potentials.h5").is_file():
        target = folder / f"calibration_N{t['parameters']['n_vertices']}.h5"
        with atomic_path(target) as tmp:        # never through a link planted at the name
            shutil.copyfile(entry.file("potentials.h5"), tmp)
        written.append(target.name)


def write_outputs(ctx, folder: Path) -> list[str]:
    """Write every output of the scene into ``folder``; returns the file names."""
    scene = ctx.scene
    name = scene.name
    written: list[str] = []
    r = ctx.results
    c = scene.compute
    draw_figures(ctx, folder, written)
    if c == "trajectory":
        _export_trajectories(ctx, folder, written)
    elif c == "calibration":
        _copy_potentials_file(ctx, folder, written)
    elif c == "family":
        copy_family_file(ctx, folder, written)
    # results, scene, report
    results = {n: t for n, t in r.items() if n != "outputs"}
    target = folder / f"{name}_results.h5"
    with atomic_path(target) as tmp:
        write_tree(tmp, {"scene": name, "summary": scene.summary, "compute": c,
                         "model": scene.model.kind, "rbcshear_version": __version__,
                         "units": units_used(scene), "stages": results,
                         # the scene as run, so that `rbcshear plot` redraws the figures from
                         # this file alone (pipeline.scenes.replot)
                         "scene_toml": scene.text, "scene_path": str(scene.path),
                         "resolution": scene.resolution})
    written.append(target.name)
    target = folder / f"{name}_scene.toml"
    with atomic_path(target) as tmp:
        tmp.write_text(scene.text)
    written.append(target.name)
    if scene.output["report"]:
        target = folder / f"{name}_report.md"
        text = report_text(ctx, written + [target.name])
        with atomic_path(target) as tmp:
            tmp.write_text(text)
        written.append(target.name)
    return written


__all__ = ["write_outputs"]
