"""A scene: what a user wants computed, and with what (architecture "Scenes").

:func:`load_scene` reads a TOML file (with :mod:`tomllib`) and validates all of it before
any work, through :mod:`~pipeline.scenes.schema` (the tables and their types),
:mod:`~pipeline.scenes.model_choice` (the smallest model) and
:mod:`~pipeline.scenes.tasks` (the compute kind's table); the result is a :class:`Scene`.
The bundled scenes are found with :func:`bundled_scenes` and :func:`find_scene`. The
schema is documented in docs/scenes.md.
"""
from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from pipeline.scenes.model_choice import ModelSpec, check_swept_axes, choose_model
from pipeline.scenes.schema import (Checker, SceneError, parse_accuracy, parse_data, parse_figure,
                                    parse_output, parse_sweep, show_value)
from pipeline.scenes.tasks import parse_task
from pipeline.scenes.vocabulary import BUNDLED_SCENES_DIR, COMPUTE_KINDS


@dataclass
class Scene:
    """A validated scene (see docs/scenes.md for every key)."""

    path: Path
    name: str
    summary: str
    compute: str
    model: ModelSpec
    accuracy: dict            # {"preset", "accuracy": Accuracy kwargs, "map": MapSettings kwargs, "extensions", "transition_tol", "lock_tol"}
    axes: list                # [Axis] (sweep.x, sweep.y)
    continuation: str         # none | up | down | both
    resolution: str
    sweep_options: dict       # chunk_size, workers
    task: dict                # the compute kind's own table, with defaults
    output: dict              # folder, formats, plots, report
    text: str = ""
    data: list = field(default_factory=list)   # measured data (pipeline.scenes.schema.parse_data)
    figure: str = ""          # the paper's figure(s) it reproduces ("Fig. 5"), "none", or "" (not said)

    @property
    def output_folder(self) -> Path:
        return Path(self.output["folder"])


def load_scene(path, resolution: str | None = None, text: str | None = None) -> Scene:
    """Read and validate a scene file; SceneError (ValueError) before any work.

    resolution : override of ``sweep.resolution`` ("default" or "full").
    text : the scene's TOML when it is not read from ``path`` (a results file keeps the
    scene it was run from; ``path`` is then the file it came from, for the messages)."""
    path = Path(path)
    try:
        if text is None:
            text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SceneError(f"{path}: no such scene file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneError(f"{path}: cannot read the scene ({exc})") from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(f"{path}: not valid TOML: {exc}") from None
    c = Checker(path, text)
    top = ("name", "summary", "figure", "compute", "model", "physical", "accuracy", "sweep",
           "trajectory", "transitions", "lock_window", "return_map", "calibration",
           "calibration_sensitivity", "comparison", "thresholds", "tank_treading", "population",
           "effective_force", "phase_lag", "family", "mesh_flow_checks", "mesh_flow_vs_reduced",
           "mesh_flow_transition", "data", "output")
    c.keys(raw, "", top)
    name = c.string(raw, "name", "", path.stem)
    if not re.fullmatch(r"[A-Za-z0-9_.\-]+", name):
        c.fail("name", f"must use letters, digits, '_', '-' or '.', got {show_value(name)}")
    summary = c.string(raw, "summary", "", "")
    figure = parse_figure(c, raw)
    compute = c.string(raw, "compute", "", required=True, choices=COMPUTE_KINDS)
    for section in ("trajectory", "transitions", "lock_window", "return_map", "calibration",
                    "calibration_sensitivity", "comparison", "thresholds", "tank_treading", "population",
                    "effective_force", "phase_lag", "family", "mesh_flow_checks", "mesh_flow_vs_reduced",
                    "mesh_flow_transition"):
        if section in raw and section != compute:
            c.fail(section, f"[{section}] applies only to compute = \"{section}\" "
                            f"(this scene computes {show_value(compute)})")

    accuracy = parse_accuracy(c, raw, compute)
    res, continuation, sweep_options, axes = parse_sweep(c, raw, compute, resolution)
    model = choose_model(c, raw, compute, axes)
    check_swept_axes(c, compute, model, axes)
    data = parse_data(c, raw)
    if data and compute not in ("tank_treading", "thresholds"):
        c.fail("data", "measured data are set beside the predictions of compute = \"tank_treading\" "
                       "(f/γ̇ and ⟨θ⟩ in the data's own units); compute = "
                       f"{show_value(compute)} predicts no measured quantity in those terms")
    task = parse_task(c, raw, compute, model, axes, continuation, accuracy, data)
    output = parse_output(c, raw, name, compute, model, axes, continuation)
    return Scene(path, name, summary, compute, model, accuracy, axes, continuation, res,
                 sweep_options, task, output, text, data, figure)


# --- bundled scenes -------------------------------------------------------------------
def bundled_scenes() -> list[Path]:
    """The bundled scene files (``*.toml`` of :data:`BUNDLED_SCENES_DIR`), sorted."""
    return sorted(BUNDLED_SCENES_DIR.glob("*.toml"))


def find_scene(text: str) -> Path:
    """A scene path, or the name of a bundled scene (``main`` → scenes/main.toml)."""
    p = Path(text)
    if p.exists():
        return p
    candidate = BUNDLED_SCENES_DIR / (text if text.endswith(".toml") else text + ".toml")
    if candidate.exists() and "/" not in text:
        return candidate
    names = ", ".join(s.stem for s in bundled_scenes())
    raise SceneError(f"{text}: no such scene file (bundled scenes: {names})")


__all__ = ["Scene", "load_scene", "bundled_scenes", "find_scene"]
