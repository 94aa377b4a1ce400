"""Scenes: what a user wants computed, and with what (architecture "Scenes").

A scene is a TOML file (read with :mod:`tomllib`). :func:`load_scene` validates all of
it before any work: an unknown key, a wrong type or an impossible value raises
:class:`SceneError` (a ValueError) naming the file, the line (found by searching the
key in the text), the key path and the accepted values, e.g.

    scenes/x.toml: line 7: model.eta_in: must be > 0, got -1

:func:`make_plan` turns a scene into the stages it needs, each with its cache key, whether
it is cached, and why it is needed. It picks the smallest model that answers: the
Keller–Skalak closed form where it is exact (a fixed shape without barrier), two
variables (θ, φ) for a fixed shape, three (θ, φ, α13) for a deformable cell; mesh work
only for a calibration that is not cached. The schema is documented in docs/scenes.md.
"""
from __future__ import annotations

import json
import math
import re
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from pipeline import units as U
from pipeline.budget import MAX_POINTS, MAX_TRAJECTORY_TIME

REPO_ROOT = Path(__file__).resolve().parent.parent
#: bundled scenes (the paper's figures, the calibration, the comparison)
BUNDLED_SCENES_DIR = REPO_ROOT / "scenes"
#: the shipped calibration file (coefficients = "shipped"); written by `rbcshear calibrate`
SHIPPED_CALIBRATION = REPO_ROOT / "data" / "calibration_N578.h5"

COMPUTE_KINDS = ("trajectory", "staircase", "phase_diagram", "transitions", "lock_window",
                 "return_map", "calibration", "calibration_sensitivity", "comparison")
#: the computes that run the membrane mesh only (model kind "mesh", no dynamics model)
MESH_COMPUTES = ("calibration", "calibration_sensitivity")
MODEL_KINDS = ("auto", "ks", "fixed", "deformable")
POTENTIALS = ("F0", "F4", "Fa")
#: calibration choices a scene may name (pipeline.calibration.PHI90_BRANCHES,
#: F2_CONSTRUCTIONS, mesh_sim.presets.PRESET_NAMES; copied, so that reading a scene needs no
#: mesh code); the first one is the default
PHI90_BRANCHES = ("symmetric", "free")
F2_CONSTRUCTIONS = ("tangent", "window", "full")
MESH_PRESETS = ("standard", "fast", "precise")
COEFFICIENT_KINDS = ("fixed_fits", "shipped", "file", "calibrate")
CONTINUATIONS = ("none", "up", "down", "both")
SPACINGS = ("linear", "log")
RESOLUTIONS = ("default", "full")
FIGURE_FORMATS = ("png", "pdf", "svg")
EXPORT_FORMATS = ("csv", "hdf5")
#: sweep parameters of each model, with their units (first one the default)
SWEEP_PARAMETERS = {
    "fixed": {"U_e": ("reduced",), "eta_eff": ("reduced",), "aspect": ("reduced",),
              "shear_rate": ("reduced", "1/s")},
    "ks": {"eta_eff": ("reduced",), "aspect": ("reduced",), "shear_rate": ("reduced", "1/s")},
    "deformable": {"shear_rate": ("reduced", "1/s"), "eta_in": ("reduced",),
                   "outer_viscosity": ("mPa·s",)},
}
#: plots each compute kind can draw (first ones are the default)
PLOTS = {
    "staircase": ("frequencies", "rotation_number", "swinging", "tumbling", "phase_lag", "branches"),
    "phase_diagram": ("regimes", "rotation_number", "frequencies"),
}

#: Accuracy presets (integration settings of reduced_model.simulate.Accuracy, the
#: section-map settings of reduced_model.searches.MapSettings and the default search
#: tolerances), measured against converged references: docs/accuracy.md.
from reduced_model.presets import ACCURACY_PRESETS  # noqa: E402

ACCURACY_KEYS = ("preset", "method", "dt", "rtol", "atol", "h_max", "t_transient",
                 "t_measure", "stop_sections", "max_events", "max_steps", "extensions",
                 "n_grid", "settle_tol", "frequency_rtol")
METHODS = ("auto", "rk4", "dopri5", "dop853", "rosenbrock")
DEFAULT_AXES = (1.0, 0.25, 1.0)


class SceneError(ValueError):
    """A scene that cannot be run as written (the message names file, line, key)."""


# --- locating a key in the text -------------------------------------------------------
_HEADER = re.compile(r"^\s*\[\[?\s*([^\]\[]+?)\s*\]\]?\s*(#.*)?$")
_KEYLINE = re.compile(r"^\s*([A-Za-z0-9_\-\"'. ]+?)\s*=")


def _norm_key(text: str) -> str:
    return ".".join(p.strip().strip("\"'") for p in text.split("."))


def find_line(text: str, keypath: str) -> int | None:
    """1-based line of ``keypath`` (e.g. 'sweep.x.start') in TOML ``text``, or None."""
    target = re.sub(r"\[\d+\]", "", keypath)
    table = ""
    fallback = None
    last = target.rsplit(".", 1)[-1]
    for number, line in enumerate(text.splitlines(), start=1):
        m = _HEADER.match(line)
        if m:
            table = _norm_key(m.group(1))
            if table == target:
                return number
            continue
        m = _KEYLINE.match(line)
        if not m:
            continue
        full = _norm_key(m.group(1))
        full = f"{table}.{full}" if table else full
        if full == target:
            return number
        # inline table: the key sits inside `x = { ... }`
        if target.startswith(full + ".") and re.search(rf"[{{,\s]{re.escape(last)}\s*=", line):
            return number
        if fallback is None and (full.endswith("." + last) or full == last) and \
                target.startswith(table):
            fallback = number
    return fallback


def _show(value) -> str:
    if isinstance(value, str):
        # TOML's own quoting (json's escapes match it): a newline or control character in a
        # value must not break the one-line error
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, dict):
        return "a table"
    return repr(value)


class _Checker:
    """Typed access to one scene's tables, raising SceneError with file, line, key."""

    def __init__(self, path: Path, text: str):
        self.path = path
        self.text = text

    def fail(self, keypath: str, message: str):
        line = find_line(self.text, keypath) if keypath else None
        where = f"{self.path}: line {line}: " if line else f"{self.path}: "
        raise SceneError(f"{where}{keypath}: {message}" if keypath else f"{where}{message}")

    def keys(self, table: dict, prefix: str, allowed) -> None:
        for key in table:
            if key not in allowed:
                path = f"{prefix}.{key}" if prefix else key
                self.fail(path, f"unknown key; accepted keys{' in [' + prefix + ']' if prefix else ''}: "
                                f"{', '.join(allowed)}")

    def table(self, parent: dict, key: str, prefix: str = "") -> dict | None:
        path = f"{prefix}.{key}" if prefix else key
        value = parent.get(key)
        if value is None:
            return None
        if not isinstance(value, dict):
            self.fail(path, f"must be a table ([{path}]), got {_show(value)}")
        return value

    def number(self, table: dict, key: str, prefix: str, default=None, *, gt=None, ge=None,
               lt=None, le=None, required=False):
        path = f"{prefix}.{key}"
        if key not in table:
            if required:
                self.fail(path, "required (a number)")
            return default
        v = table[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            self.fail(path, f"must be a number, got {_show(v)}")
        v = float(v)
        if not math.isfinite(v):
            self.fail(path, f"must be finite, got {_show(v)}")
        for bound, ok, text in ((gt, lambda b: v > b, ">"), (ge, lambda b: v >= b, ">="),
                                (lt, lambda b: v < b, "<"), (le, lambda b: v <= b, "<=")):
            if bound is not None and not ok(bound):
                self.fail(path, f"must be {text} {bound:g}, got {v:g}")
        return v

    def integer(self, table: dict, key: str, prefix: str, default=None, *, ge=None, le=None,
                required=False):
        path = f"{prefix}.{key}"
        if key not in table:
            if required:
                self.fail(path, "required (an integer)")
            return default
        v = table[key]
        if isinstance(v, bool) or not isinstance(v, int):
            self.fail(path, f"must be an integer, got {_show(v)}")
        if ge is not None and v < ge:
            self.fail(path, f"must be >= {ge}, got {v}")
        if le is not None and v > le:
            self.fail(path, f"must be <= {le}, got {v}")
        return int(v)

    def boolean(self, table: dict, key: str, prefix: str, default=None):
        path = f"{prefix}.{key}"
        if key not in table:
            return default
        v = table[key]
        if not isinstance(v, bool):
            self.fail(path, f"must be true or false, got {_show(v)}")
        return v

    def string(self, table: dict, key: str, prefix: str, default=None, *, choices=None,
               required=False):
        path = f"{prefix}.{key}" if prefix else key
        if key not in table:
            if required:
                self.fail(path, "required" + (f"; accepted values: {', '.join(choices)}" if choices else ""))
            return default
        v = table[key]
        if not isinstance(v, str):
            self.fail(path, f"must be a string, got {_show(v)}" +
                      (f"; accepted values: {', '.join(choices)}" if choices else ""))
        if choices is not None and v not in choices:
            self.fail(path, f"must be one of {', '.join(choices)}, got {_show(v)}")
        return v

    def numbers(self, table: dict, key: str, prefix: str, default=None, *, length=None,
                min_length=1, gt=None, ge=None):
        path = f"{prefix}.{key}"
        if key not in table:
            return default
        v = table[key]
        if not isinstance(v, list) or any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in v):
            self.fail(path, f"must be a list of numbers, got {_show(v)}")
        if length is not None and len(v) not in (length if isinstance(length, tuple) else (length,)):
            want = " or ".join(str(n) for n in (length if isinstance(length, tuple) else (length,)))
            self.fail(path, f"must hold {want} numbers, got {len(v)}")
        if len(v) < min_length:
            self.fail(path, f"must hold at least {min_length} number(s), got {len(v)}")
        out = [float(x) for x in v]
        for i, x in enumerate(out):
            if not math.isfinite(x):
                self.fail(path, f"element {i} must be finite, got {x:g}")
            if gt is not None and not x > gt:
                self.fail(path, f"element {i} must be > {gt:g}, got {x:g}")
            if ge is not None and not x >= ge:
                self.fail(path, f"element {i} must be >= {ge:g}, got {x:g}")
        return out

    def strings(self, table: dict, key: str, prefix: str, default=None, *, choices=None):
        path = f"{prefix}.{key}"
        if key not in table:
            return default
        v = table[key]
        if not isinstance(v, list) or any(not isinstance(x, str) for x in v):
            self.fail(path, f"must be a list of strings, got {_show(v)}" +
                      (f"; accepted values: {', '.join(choices)}" if choices else ""))
        for x in v:
            if choices is not None and x not in choices:
                self.fail(path, f"{_show(x)} is not accepted; accepted values: {', '.join(choices)}")
        if len(set(v)) != len(v):
            self.fail(path, f"lists a value twice: {v}")
        return list(v)


# --- the scene ------------------------------------------------------------------------
@dataclass
class Axis:
    """One sweep axis: ``parameter`` in ``units``, its grid ``values`` (in those units)."""

    name: str              # x or y
    parameter: str
    units: str
    values: list
    spacing: str
    start: float | None = None
    stop: float | None = None
    points: int | None = None

    def as_dict(self) -> dict:
        return {"parameter": self.parameter, "units": self.units, "values": list(self.values)}

    @property
    def label(self) -> str:
        return self.parameter + ("" if self.units == "reduced" else f" ({self.units})")


@dataclass
class ModelSpec:
    """The model a scene resolved to, with its base parameters in reduced units.

    kind : ks | fixed | deformable | mesh (calibration only); closed_form : the KS closed
    form answers (no integration); shear_rate γ̇* and eta_in η_in* are after conversion
    from physical inputs (outer_viscosity η0 and inner_viscosity η_in in mPa·s,
    physical_shear_rate γ̇ in s⁻¹, when given or derived).
    """

    kind: str
    requested: str = "auto"
    closed_form: bool = False
    potential: str = "F0"
    axes: tuple | None = None
    eta_eff: float | str | None = None
    U_e: float | None = None
    E0: float | None = None
    shear_rate: float | None = None
    eta_in: float | None = None
    eta_mb: float | None = None
    fa_shape_term: bool = False
    initial: tuple | None = None
    coefficients: str = "none"
    coefficients_file: str | None = None
    outer_viscosity: float | None = None
    inner_viscosity: float = U.INNER_VISCOSITY_MPAS
    physical_shear_rate: float | None = None
    why: str = ""
    units: dict = field(default_factory=dict)

    def key_params(self) -> dict:
        d = asdict(self)
        # the coefficient file enters through the potentials stage's key (its SHA-256),
        # so a moved but identical file still hits the cache
        for k in ("why", "units", "requested", "coefficients_file"):
            d.pop(k)
        return d

    @property
    def detail(self) -> str:
        if self.kind == "mesh":
            return "membrane mesh (calibration; no dynamics)"
        if self.closed_form:
            return "Keller–Skalak closed form (fixed shape, no barrier): exact, no integration"
        if self.kind == "ks":
            return "Keller–Skalak, fixed shape without barrier: θ integrated, φ drifts"
        if self.kind == "fixed":
            return "fixed shape with elastic barrier: 2 variables (θ, φ)"
        return "deformable cell: 3 variables (θ, φ, α13)"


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

    @property
    def output_folder(self) -> Path:
        return Path(self.output["folder"])


def _grid(c: _Checker, axis: dict, prefix: str, resolution: str) -> tuple[list, dict]:
    if "values" in axis:
        for k in ("start", "stop", "points", "full_points", "spacing"):
            if k in axis:
                c.fail(f"{prefix}.{k}", "give either values = [...] or start/stop/points, not both")
        values = c.numbers(axis, "values", prefix)
        if len(values) != len(set(values)):
            c.fail(f"{prefix}.values", "lists a value twice")
        return values, {"spacing": "list"}
    start = c.number(axis, "start", prefix, required=True)
    stop = c.number(axis, "stop", prefix, required=True)
    points = c.integer(axis, "points", prefix, required=True, ge=1, le=1_000_000)
    full = c.integer(axis, "full_points", prefix, None, ge=1, le=1_000_000)
    spacing = c.string(axis, "spacing", prefix, "linear", choices=SPACINGS)
    if points > 1 and not stop > start:
        c.fail(f"{prefix}.stop", f"must be > start ({start:g}), got {stop:g}")
    if spacing == "log" and not start > 0:
        c.fail(f"{prefix}.start", f"must be > 0 with spacing = \"log\", got {start:g}")
    n = (full if full is not None else 4 * points) if resolution == "full" else points
    if n == 1:
        values = [start]
    elif spacing == "log":
        values = np.geomspace(start, stop, n).tolist()
    else:
        values = np.linspace(start, stop, n).tolist()
    return values, {"spacing": spacing, "start": start, "stop": stop, "points": n}


_AXIS_RANGES = {"U_e": {"ge": 0.0}, "aspect": {"gt": 0.0, "lt": 1.0}, "eta_eff": {"gt": 0.0},
                "shear_rate": {"gt": 0.0}, "eta_in": {"gt": 0.0}, "outer_viscosity": {"gt": 0.0}}


def _check_range(c: _Checker, prefix: str, parameter: str, values: list) -> None:
    rng = _AXIS_RANGES.get(parameter, {})
    for i, v in enumerate(values):
        bad = (("ge" in rng and not v >= rng["ge"]) or ("gt" in rng and not v > rng["gt"])
               or ("lt" in rng and not v < rng["lt"]))
        if bad:
            want = " and ".join(f"{'>=' if k == 'ge' else '>' if k == 'gt' else '<'} {b:g}"
                                for k, b in rng.items())
            c.fail(prefix, f"{parameter} must be {want} at every point, got {v:g}"
                           f" (point {i})")


def _axis(c: _Checker, sweep: dict, name: str, resolution: str) -> Axis | None:
    prefix = f"sweep.{name}"
    t = c.table(sweep, name, "sweep")
    if t is None:
        return None
    c.keys(t, prefix, ("parameter", "units", "start", "stop", "points", "full_points",
                       "spacing", "values"))
    all_params = sorted({p for d in SWEEP_PARAMETERS.values() for p in d})
    parameter = c.string(t, "parameter", prefix, required=True, choices=all_params)
    units = c.string(t, "units", prefix, None, choices=("reduced", "1/s", "mPa·s"))
    values, grid = _grid(c, t, prefix, resolution)
    return Axis(name, parameter, units or "", values, grid["spacing"], grid.get("start"),
                grid.get("stop"), grid.get("points"))


def load_scene(path, resolution: str | None = None) -> Scene:
    """Read and validate a scene file; SceneError (ValueError) before any work.

    resolution : override of ``sweep.resolution`` ("default" or "full")."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SceneError(f"{path}: no such scene file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneError(f"{path}: cannot read the scene ({exc})") from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(f"{path}: not valid TOML: {exc}") from None
    c = _Checker(path, text)
    top = ("name", "summary", "compute", "model", "physical", "accuracy", "sweep",
           "trajectory", "transitions", "lock_window", "return_map", "calibration",
           "calibration_sensitivity", "comparison", "output")
    c.keys(raw, "", top)
    name = c.string(raw, "name", "", path.stem)
    if not re.fullmatch(r"[A-Za-z0-9_.\-]+", name):
        c.fail("name", f"must use letters, digits, '_', '-' or '.', got {_show(name)}")
    summary = c.string(raw, "summary", "", "")
    compute = c.string(raw, "compute", "", required=True, choices=COMPUTE_KINDS)
    for section in ("trajectory", "transitions", "lock_window", "return_map", "calibration",
                    "calibration_sensitivity", "comparison"):
        if section in raw and section != compute:
            c.fail(section, f"[{section}] applies only to compute = \"{section}\" "
                            f"(this scene computes {_show(compute)})")

    # -- accuracy
    acc_t = c.table(raw, "accuracy") or {}
    c.keys(acc_t, "accuracy", ACCURACY_KEYS)
    preset_name = c.string(acc_t, "preset", "accuracy", "standard", choices=tuple(ACCURACY_PRESETS))
    preset = ACCURACY_PRESETS[preset_name]
    acc = dict(preset["accuracy"])
    mapset = dict(preset["map"])
    method = c.string(acc_t, "method", "accuracy", None, choices=METHODS)
    if method is not None:
        acc["method"] = method
    for key in ("dt", "rtol", "atol", "h_max"):
        v = c.number(acc_t, key, "accuracy", None, gt=0.0)
        if v is not None:
            acc[key] = v
            if key in ("rtol", "atol", "h_max"):
                mapset[key] = v
    for key in ("t_transient", "t_measure", "frequency_rtol"):
        v = c.number(acc_t, key, "accuracy", None, ge=0.0)
        if v is not None:
            acc[key] = v
    if compute == "phase_diagram" and "frequency_rtol" not in acc_t:
        # a regime map needs labels: intermittent points are not re-measured for their
        # frequencies unless the scene asks (reduced_model.presets.sweep_accuracy_preset)
        acc["frequency_rtol"] = 0.0
    for key, lo in (("stop_sections", 0), ("max_events", 100), ("max_steps", 1000)):
        v = c.integer(acc_t, key, "accuracy", None, ge=lo)
        if v is not None:
            acc[key] = v
    n_grid = c.integer(acc_t, "n_grid", "accuracy", None, ge=4, le=4096)
    if n_grid is not None:
        mapset["n_grid"] = n_grid
    extensions = c.integer(acc_t, "extensions", "accuracy", 3, ge=0, le=20)
    settle_tol = c.number(acc_t, "settle_tol", "accuracy", preset["settle_tol"], ge=0.0)
    accuracy = {"preset": preset_name, "accuracy": acc, "map": mapset, "extensions": extensions,
                "transition_tol": preset["transition_tol"], "lock_tol": preset["lock_tol"],
                "settle_tol": settle_tol}

    # -- sweep
    sweep_t = c.table(raw, "sweep") or {}
    c.keys(sweep_t, "sweep", ("x", "y", "continuation", "resolution", "chunk_size", "workers",
                              "early_stop", "adaptive", "coarse_points", "scheduler",
                              "batch_size", "max_points"))
    res = resolution or c.string(sweep_t, "resolution", "sweep", "default", choices=RESOLUTIONS)
    if res not in RESOLUTIONS:
        raise SceneError(f"--resolution must be one of {', '.join(RESOLUTIONS)}; got {res!r}")
    continuation = c.string(sweep_t, "continuation", "sweep", "none", choices=CONTINUATIONS)
    sweep_options = {"chunk_size": c.integer(sweep_t, "chunk_size", "sweep", 0, ge=0),
                     "workers": c.integer(sweep_t, "workers", "sweep", None, ge=1),
                     "early_stop": c.boolean(sweep_t, "early_stop", "sweep", True),
                     "adaptive": c.boolean(sweep_t, "adaptive", "sweep", False),
                     "coarse_points": c.integer(sweep_t, "coarse_points", "sweep", 12, ge=2),
                     "scheduler": c.string(sweep_t, "scheduler", "sweep", None),
                     "batch_size": c.integer(sweep_t, "batch_size", "sweep", 256, ge=1)}
    if sweep_options["adaptive"] and (compute != "phase_diagram" or continuation != "none"):
        c.fail("sweep.adaptive", "adaptive sampling refines regime boundaries of a "
                                 "phase_diagram without continuation (a staircase needs f_rot "
                                 "at every point; continuation needs every point in order)")
    axes = [a for a in (_axis(c, sweep_t, "x", res), _axis(c, sweep_t, "y", res)) if a is not None]
    if "y" in sweep_t and "x" not in sweep_t:
        c.fail("sweep.y", "needs sweep.x")
    # bounded work: the grid's points against a limit, before any work (pipeline.budget)
    max_points = c.integer(sweep_t, "max_points", "sweep", MAX_POINTS, ge=1)
    n_points = math.prod(len(a.values) for a in axes) if axes else 0
    if n_points > max_points:
        c.fail("sweep.max_points" if "max_points" in sweep_t else "sweep",
               f"the grid has {n_points:.3g} points, above the limit of {max_points:.3g}; "
               f"raise it with sweep.max_points if that is meant")

    # -- model (and physical inputs)
    model = _resolve_model(c, raw, compute, axes)
    for ax in axes:
        prefix = f"sweep.{ax.name}"
        if model.kind == "mesh":
            c.fail(prefix, f"compute = \"{compute}\" takes no sweep")
        allowed = SWEEP_PARAMETERS[model.kind]
        if ax.parameter not in allowed:
            c.fail(f"{prefix}.parameter", f"{_show(ax.parameter)} cannot be swept with the "
                                          f"{model.kind} model; accepted: {', '.join(allowed)}")
        if not ax.units:
            ax.units = allowed[ax.parameter][0]
        if ax.units not in allowed[ax.parameter]:
            c.fail(f"{prefix}.units", f"{ax.parameter} takes units {', '.join(allowed[ax.parameter])}, "
                                      f"got {_show(ax.units)}")
        _check_range(c, prefix, ax.parameter, ax.values)
    if len(axes) == 2 and axes[0].parameter == axes[1].parameter:
        c.fail("sweep.y.parameter", f"sweeps the same parameter as sweep.x ({axes[0].parameter})")
    _check_physical_axes(c, model, axes)

    # -- compute-specific
    task = _task(c, raw, compute, model, axes, continuation, accuracy)

    # -- output
    out_t = c.table(raw, "output") or {}
    c.keys(out_t, "output", ("folder", "formats", "plots", "report"))
    folder = c.string(out_t, "folder", "output", f"rbcshear-out/{name}")
    if not folder.strip():
        c.fail("output.folder", "must not be empty")
    formats = c.strings(out_t, "formats", "output", ["png", "pdf"], choices=FIGURE_FORMATS)
    if "plots" in out_t and compute not in PLOTS:
        c.fail("output.plots", f"applies to compute = staircase or phase_diagram (this scene "
                               f"computes {_show(compute)})")
    plots = c.strings(out_t, "plots", "output", None, choices=PLOTS.get(compute))
    if plots is None:
        plots = _default_plots(compute, model, continuation)
    _check_plots(c, compute, model, axes, continuation, plots)
    output = {"folder": folder, "formats": formats, "plots": plots,
              "report": c.boolean(out_t, "report", "output", True)}
    return Scene(path, name, summary, compute, model, accuracy, axes, continuation, res,
                 sweep_options, task, output, text)


def _default_plots(compute, model, continuation):
    if compute == "staircase":
        return ["frequencies", "branches"] if continuation == "both" else ["frequencies"]
    if compute == "phase_diagram":
        return ["regimes", "rotation_number"]
    return []


def _check_plots(c, compute, model, axes, continuation, plots):
    for p in plots:
        if p in ("swinging", "tumbling", "phase_lag"):
            if model.kind != "deformable" or not axes or axes[0].parameter != "shear_rate":
                c.fail("output.plots", f"{_show(p)} needs the deformable model swept over "
                                       f"sweep.x.parameter = \"shear_rate\"")
        if p == "branches" and continuation == "none":
            c.fail("output.plots", "\"branches\" compares continuation sweeps: set "
                                   "sweep.continuation = \"up\", \"down\" or \"both\"")


_FIXED_KEYS = ("axes", "U_e", "eta_eff", "E0")
_DEFORMABLE_KEYS = ("eta_in", "eta_mb", "fa_shape_term", "coefficients", "coefficients_file")
_MODEL_KEYS = ("kind", "potential", "axes", "eta_eff", "U_e", "E0", "shear_rate", "eta_in",
               "eta_mb", "coefficients", "coefficients_file", "fa_shape_term", "initial")


def _resolve_model(c: _Checker, raw: dict, compute: str, axes: list) -> ModelSpec:
    m = c.table(raw, "model") or {}
    ph = c.table(raw, "physical") or {}
    c.keys(m, "model", _MODEL_KEYS)
    c.keys(ph, "physical", ("shear_rate", "outer_viscosity", "inner_viscosity"))
    requested = c.string(m, "kind", "model", "auto", choices=MODEL_KINDS)
    swept = {a.parameter for a in axes}

    if compute in MESH_COMPUTES:
        for key in m:
            if key != "kind":
                c.fail(f"model.{key}", f"compute = \"{compute}\" runs the membrane mesh only; "
                                       f"it takes no model parameters (see [{compute}])")
        if ph:
            c.fail("physical", f"compute = \"{compute}\" takes no [physical] inputs")
        if requested != "auto":
            c.fail("model.kind", f"compute = \"{compute}\" uses the membrane mesh; leave kind = \"auto\"")
        return ModelSpec(kind="mesh", requested=requested,
                         why=f"compute = \"{compute}\": the membrane mesh regenerates the coefficients")

    vary = None
    task_t = raw.get(compute) if isinstance(raw.get(compute), dict) else {}
    if compute in ("trajectory", "return_map") and isinstance(task_t.get("vary"), str):
        vary = task_t["vary"]

    fixed_signals = [k for k in _FIXED_KEYS if k in m] + \
        [f"sweep.{a.name}.parameter = \"{a.parameter}\"" for a in axes if a.parameter in ("U_e", "eta_eff", "aspect")] + \
        ([f"{compute}.vary = \"{vary}\""] if vary in ("U_e", "eta_eff", "aspect") else []) + \
        (["compute = \"lock_window\""] if compute == "lock_window" else [])
    deform_signals = [k for k in _DEFORMABLE_KEYS if k in m] + \
        [f"sweep.{a.name}.parameter = \"{a.parameter}\"" for a in axes if a.parameter in ("eta_in", "outer_viscosity")] + \
        ([f"{compute}.vary = \"{vary}\""] if vary in ("eta_in",) else []) + \
        ([f"compute = \"{compute}\""] if compute in ("transitions", "comparison") else []) + \
        (["physical.outer_viscosity"] if "outer_viscosity" in ph and not [k for k in _FIXED_KEYS if k in m] else [])
    kind = requested
    why = ""
    if requested == "auto":
        if fixed_signals and deform_signals:
            c.fail("model.kind", f"\"auto\" cannot choose: fixed-shape keys ({', '.join(fixed_signals)}) "
                                 f"and deformable keys ({', '.join(deform_signals)}); set kind = "
                                 f"\"fixed\" or \"deformable\"")
        if fixed_signals:
            kind = "fixed"
            why = f"auto: a fixed shape ({', '.join(fixed_signals)})"
        elif deform_signals or "shear_rate" in m or "shear_rate" in swept or "shear_rate" in ph \
                or vary == "shear_rate":
            kind = "deformable"
            why = "auto: a deformable cell (" + ", ".join(deform_signals or ["a shear rate without a fixed shape"]) + ")"
        else:
            c.fail("model.kind", "\"auto\" cannot tell the model: give model.axes or model.U_e "
                                 "(a fixed shape) or model.eta_in / model.shear_rate (a deformable cell), "
                                 "or set kind = \"ks\", \"fixed\" or \"deformable\"")
    else:
        why = f"model.kind = \"{requested}\" (given)"

    for a in axes:  # a swept parameter the model does not have: say so first
        if a.parameter not in SWEEP_PARAMETERS[kind]:
            c.fail(f"sweep.{a.name}.parameter", f"{_show(a.parameter)} cannot be swept with the "
                                                f"{kind} model; accepted: {', '.join(SWEEP_PARAMETERS[kind])}")
    potential = c.string(m, "potential", "model", "F0", choices=POTENTIALS)
    initial = c.numbers(m, "initial", "model", None, length=(2, 3))
    spec = ModelSpec(kind=kind, requested=requested, potential=potential,
                     initial=tuple(initial) if initial is not None else None, why=why)
    inner = c.number(ph, "inner_viscosity", "physical", U.INNER_VISCOSITY_MPAS, gt=0.0)
    outer = c.number(ph, "outer_viscosity", "physical", None, gt=0.0)
    phys_rate = c.number(ph, "shear_rate", "physical", None, gt=0.0)
    spec.inner_viscosity = inner
    spec.outer_viscosity = outer
    spec.physical_shear_rate = phys_rate
    if "inner_viscosity" in ph and outer is None and "outer_viscosity" not in swept:
        c.fail("physical.inner_viscosity", "goes with physical.outer_viscosity (η_in* = η_in/η0)"
                                           " or a sweep over outer_viscosity")
    if phys_rate is not None and "shear_rate" in m:
        c.fail("physical.shear_rate", "given twice: also model.shear_rate (γ̇*); keep one")
    if phys_rate is not None and "shear_rate" in swept:
        c.fail("physical.shear_rate", "shear_rate is swept by [sweep]: remove physical.shear_rate")
    for key in m:
        if key != "kind" and key in swept:
            c.fail(f"model.{key}", f"is also swept by [sweep] ({key}): remove one")
        if vary is not None and key == vary:
            c.fail(f"model.{key}", f"is also varied by {compute}.vary: remove one")

    if kind in ("ks", "fixed"):
        for key in _DEFORMABLE_KEYS:
            if key in m:
                c.fail(f"model.{key}", f"does not apply to the {kind} model (a fixed ellipsoid); "
                                       f"it takes axes, eta_eff, U_e (or shear_rate with E0), potential, initial")
        if "outer_viscosity" in swept:
            c.fail("sweep.x.parameter", "outer_viscosity applies to the deformable model")
        axes_v = c.numbers(m, "axes", "model", None, length=3, gt=0.0)
        if axes_v is not None and not axes_v[0] > axes_v[1]:
            c.fail("model.axes", f"needs a1 > a2 (a1 the long axis in the flow plane), got {axes_v}")
        spec.axes = tuple(axes_v) if axes_v is not None else DEFAULT_AXES
        if axes_v is None:
            spec.units["axes"] = "default 1 : 0.25 : 1"
        if "eta_eff" in m and isinstance(m["eta_eff"], str):
            if m["eta_eff"] != "critical":
                c.fail("model.eta_eff", f"must be a number > 0 or \"critical\" (η_c* of the shape), got {_show(m['eta_eff'])}")
            spec.eta_eff = "critical"
        else:
            spec.eta_eff = c.number(m, "eta_eff", "model", 1.0, gt=0.0)
        spec.U_e = c.number(m, "U_e", "model", None, ge=0.0)
        spec.E0 = c.number(m, "E0", "model", None, ge=0.0)
        rate = c.number(m, "shear_rate", "model", None, gt=0.0)
        if spec.U_e is not None and (rate is not None or phys_rate is not None or "shear_rate" in swept):
            c.fail("model.U_e", "give either U_e or a shear rate (with E0), not both")
        if spec.E0 is not None and rate is None and phys_rate is None and "shear_rate" not in swept \
                and vary != "shear_rate":
            c.fail("model.E0", "goes with a shear rate (model.shear_rate, physical.shear_rate or a "
                               "shear_rate sweep): U_e = E0* c0/(γ̇* V*)")
        if phys_rate is not None:
            if outer is None:
                c.fail("physical.shear_rate", "needs physical.outer_viscosity (mPa·s) to give γ̇* = γ̇ η0 R0/μ")
            rate = float(U.reduced_shear_rate(phys_rate, outer))
            spec.units["shear_rate"] = U.describe_shear_rate(phys_rate, outer)
        elif "outer_viscosity" in ph and not any(a.units == "1/s" for a in axes):
            c.fail("physical.outer_viscosity", f"the {kind} model uses it only to convert a "
                                               f"physical shear rate (physical.shear_rate or a "
                                               f"shear_rate sweep in 1/s)")
        spec.shear_rate = rate
        barrier_from_rate = rate is not None or "shear_rate" in swept or vary == "shear_rate"
        if barrier_from_rate and spec.E0 is None:
            spec.E0 = 0.2
            spec.units["E0"] = "default E0* = 0.2 μR0²"
        no_barrier = compute != "lock_window" and (
                      ("U_e" not in swept and vary != "U_e" and not barrier_from_rate
                       and (spec.U_e is None or spec.U_e == 0.0))
                      or (barrier_from_rate and spec.E0 == 0.0))
        if kind == "ks":
            if not no_barrier:
                c.fail("model.U_e" if spec.U_e else "model.kind",
                       "kind = \"ks\" has no barrier: U_e (or E0) must be 0 or absent")
            spec.U_e = 0.0
        if kind == "fixed" and spec.U_e is None and not barrier_from_rate and "U_e" not in swept \
                and vary != "U_e" and compute != "lock_window":
            if requested == "auto":
                spec.U_e = 0.0
                spec.units["U_e"] = "no U_e given: no barrier"
            else:
                c.fail("model.U_e", "required for the fixed model (or model.shear_rate with E0, "
                                    "or sweep over U_e)")
        if no_barrier and compute in ("staircase", "phase_diagram") and requested in ("auto", "ks"):
            spec.closed_form = True
            spec.kind = "ks"
            spec.why = (spec.why + "; " if spec.why else "") + \
                "no barrier (U_e = 0 or E0 = 0): the KS closed form is exact"
        elif no_barrier and requested == "auto" and compute == "trajectory":
            spec.kind = "ks"
            spec.why += "; no barrier: pure Keller–Skalak"
        elif no_barrier and requested == "fixed" and compute in ("staircase", "phase_diagram"):
            spec.why += " (no barrier: kind = \"auto\" would use the exact KS closed form)"
        if compute == "lock_window" and spec.kind != "fixed":
            c.fail("model.kind", "compute = \"lock_window\" needs the fixed model (locking "
                                 "windows in U_e of a fixed shape)")
        return spec

    # deformable
    for key in _FIXED_KEYS:
        if key in m:
            c.fail(f"model.{key}", "does not apply to the deformable model (its shape follows "
                                   "α13); it takes shear_rate, eta_in, eta_mb, potential, "
                                   "coefficients, fa_shape_term, initial")
    if potential not in ("F0", "Fa"):
        c.fail("model.potential", f"the deformable model takes F0 or Fa, got {_show(potential)}")
    spec.fa_shape_term = c.boolean(m, "fa_shape_term", "model", False)
    if spec.fa_shape_term and potential != "Fa":
        c.fail("model.fa_shape_term", "applies only to potential = \"Fa\"")
    coeff = c.string(m, "coefficients", "model", "fixed_fits", choices=COEFFICIENT_KINDS)
    spec.coefficients = coeff
    if coeff == "file":
        f = c.string(m, "coefficients_file", "model", required=True)
        p = Path(f)
        if not p.is_absolute():
            p = (c.path.parent / p).resolve()
        if not p.is_file():
            c.fail("model.coefficients_file", f"no such file: {p}")
        spec.coefficients_file = str(p)
    elif "coefficients_file" in m:
        c.fail("model.coefficients_file", "goes with coefficients = \"file\"")
    elif coeff == "shipped":
        spec.coefficients_file = str(SHIPPED_CALIBRATION)
    if compute == "comparison" and coeff == "fixed_fits":
        c.fail("model.coefficients", "compute = \"comparison\" compares a calibrated set with the "
                                     "fixed fits: use \"shipped\", \"file\" or \"calibrate\"")
    if spec.initial is not None and len(spec.initial) == 3:
        if not abs(spec.initial[2]) < 0.7:
            c.fail("model.initial", f"alpha13 must lie in (-0.7, 0.7), got {spec.initial[2]:g}")
    eta_in = c.number(m, "eta_in", "model", None, gt=0.0)
    if eta_in is not None and outer is not None:
        c.fail("physical.outer_viscosity", "given with model.eta_in: η_in* = η_in/η0 is "
                                           "either given or derived; keep one")
    if eta_in is None and outer is not None:
        eta_in = float(U.reduced_inner_viscosity(outer, inner))
        spec.units["eta_in"] = U.describe_inner_viscosity(outer, inner)
    if eta_in is None and "eta_in" not in swept and "outer_viscosity" not in swept:
        c.fail("model.eta_in", "required for the deformable model (η_in*), or give "
                               "physical.outer_viscosity in mPa·s, or sweep eta_in")
    spec.eta_in = eta_in
    if eta_in is not None and outer is None:
        spec.outer_viscosity = float(U.outer_viscosity_mpas(eta_in, inner))
        spec.units.setdefault("outer_viscosity", f"η0 = η_in/η_in* = {spec.outer_viscosity:.6g} mPa·s "
                                                 f"(η_in = {inner:g} mPa·s)")
    spec.eta_mb = c.number(m, "eta_mb", "model", None, ge=0.0)
    rate = c.number(m, "shear_rate", "model", None, gt=0.0)
    if phys_rate is not None:
        if spec.outer_viscosity is not None:
            rate = float(U.reduced_shear_rate(phys_rate, spec.outer_viscosity))
            spec.units["shear_rate"] = U.describe_shear_rate(phys_rate, spec.outer_viscosity)
        else:  # the outer viscosity is swept: converted point by point
            spec.units["shear_rate"] = (f"γ̇ = {phys_rate:g} s⁻¹, converted at each swept η0 "
                                        f"with γ̇* = γ̇ η0 R0/μ")
    spec.shear_rate = rate
    if rate is None and phys_rate is None and "shear_rate" not in swept and vary != "shear_rate" and \
            compute not in ("transitions", "comparison"):
        c.fail("model.shear_rate", "required for the deformable model (γ̇*), or give "
                                   "physical.shear_rate in 1/s, or sweep shear_rate")
    if compute == "lock_window":
        c.fail("model.kind", "compute = \"lock_window\" needs the fixed model")
    return spec


def _check_physical_axes(c: _Checker, model: ModelSpec, axes: list) -> None:
    params = {a.parameter for a in axes}
    for a in axes:
        if a.parameter == "shear_rate" and a.units == "1/s":
            has_outer = model.outer_viscosity is not None or "outer_viscosity" in params or \
                (model.kind == "deformable" and "eta_in" in params)
            if not has_outer:
                c.fail(f"sweep.{a.name}.units", "a shear rate in 1/s needs an outer viscosity: "
                                                "physical.outer_viscosity (mPa·s) or model.eta_in")
        if a.parameter == "outer_viscosity" and ("eta_in" in params):
            c.fail(f"sweep.{a.name}.parameter", "outer_viscosity and eta_in both set η_in*: sweep one")


def _ratio(c: _Checker, table: dict, prefix: str, default="1:1"):
    text = c.string(table, "ratio", prefix, default)
    m = re.fullmatch(r"\s*(\d+)\s*:\s*(\d+)\s*", text)
    if not m or int(m.group(1)) < 1 or int(m.group(2)) < 1 or \
            math.gcd(int(m.group(1)), int(m.group(2))) != 1:
        c.fail(f"{prefix}.ratio", f"must be \"P:Q\" with coprime positive integers, got {_show(text)}")
    return [int(m.group(1)), int(m.group(2))]


def _bracket(c: _Checker, table: dict, key: str, prefix: str, required=False, gt=None):
    v = c.numbers(table, key, prefix, None, length=2)
    if v is None:
        if required:
            c.fail(f"{prefix}.{key}", "required: [LO, HI]")
        return None
    if not v[1] > v[0]:
        c.fail(f"{prefix}.{key}", f"must satisfy LO < HI, got {v}")
    if gt is not None and not v[0] > gt:
        c.fail(f"{prefix}.{key}", f"LO must be > {gt:g}, got {v[0]:g}")
    if not v[0] >= 0:
        c.fail(f"{prefix}.{key}", f"LO must be >= 0, got {v[0]:g}")
    return v


def _task(c: _Checker, raw, compute, model: ModelSpec, axes, continuation, accuracy) -> dict:
    t = c.table(raw, compute) or {}
    p = compute
    sweeping = compute in ("staircase", "phase_diagram")
    if compute == "staircase" and len(axes) != 1:
        c.fail("sweep.x" if not axes else "sweep.y",
               "compute = \"staircase\" needs exactly one sweep axis, [sweep.x]")
    if compute == "phase_diagram" and len(axes) != 2:
        c.fail("sweep.x" if not axes else "sweep.y",
               "compute = \"phase_diagram\" needs two sweep axes, [sweep.x] and [sweep.y]")
    if compute in ("trajectory", "lock_window", "return_map") + MESH_COMPUTES and axes:
        c.fail("sweep", f"compute = \"{compute}\" takes no [sweep]")
    if continuation != "none":
        if not sweeping:
            c.fail("sweep.continuation", f"applies to staircase and phase_diagram sweeps, not "
                                         f"compute = \"{compute}\"")
        if model.closed_form:
            c.fail("sweep.continuation", "the KS closed form has no state to continue (no "
                                         "barrier); continuation needs a barrier")
    if compute == "trajectory":
        c.keys(t, p, ("t_end", "samples", "vary", "values", "export", "max_time"))
        vary = c.string(t, "vary", p, None, choices=tuple(SWEEP_PARAMETERS[model.kind]))
        values = c.numbers(t, "values", p, None)
        if (vary is None) != (values is None):
            c.fail(f"{p}.values" if vary else f"{p}.vary", "vary and values go together")
        if vary is not None:
            _check_range(c, f"{p}.values", vary, values)
        t_end = c.number(t, "t_end", p, 200.0, gt=0.0)
        max_time = c.number(t, "max_time", p, MAX_TRAJECTORY_TIME, gt=0.0)
        total = t_end * (len(values) if values else 1)
        if total > max_time:
            c.fail(f"{p}.t_end", f"{len(values) if values else 1} run(s) to t̃ = {t_end:g} integrate "
                                 f"{total:.3g} units of γ̇t, above the limit of {max_time:.3g}; raise it with "
                                 f"trajectory.max_time if that is meant")
        return {"t_end": t_end,
                "samples": c.integer(t, "samples", p, 4001, ge=2, le=10_000_000),
                "vary": vary, "values": values,
                "vary_units": SWEEP_PARAMETERS[model.kind][vary][0] if vary else None,
                "export": c.strings(t, "export", p, ["csv", "hdf5"], choices=EXPORT_FORMATS)}
    if compute == "transitions":
        c.keys(t, p, ("tol", "bracket_tb", "bracket_tt", "finite_run"))
        for a in axes:
            if a.parameter not in ("eta_in", "outer_viscosity"):
                c.fail(f"sweep.{a.name}.parameter", "transitions are searched in γ̇*; the sweep may "
                                                    "vary eta_in or outer_viscosity only")
        if len(axes) > 1:
            c.fail("sweep.y", "transitions take at most one sweep axis (eta_in)")
        return {"tol": c.number(t, "tol", p, accuracy["transition_tol"], gt=0.0),
                "bracket_tb": _bracket(c, t, "bracket_tb", p, gt=0.0),
                "bracket_tt": _bracket(c, t, "bracket_tt", p, gt=0.0),
                "finite_run": c.boolean(t, "finite_run", p, False)}
    if compute == "lock_window":
        c.keys(t, p, ("ratio", "bracket", "tol", "check", "branches", "figure_points"))
        return {"ratio": _ratio(c, t, p), "bracket": _bracket(c, t, "bracket", p, required=True),
                "tol": c.number(t, "tol", p, accuracy["lock_tol"], gt=0.0),
                "check": c.boolean(t, "check", p, True),
                "branches": c.boolean(t, "branches", p, True),
                "figure_points": c.integer(t, "figure_points", p, 41, ge=0, le=100_000)}
    if compute == "return_map":
        c.keys(t, p, ("vary", "values", "ratio", "map_points", "crossings"))
        default_vary = "U_e" if model.kind == "fixed" else "shear_rate"
        vary = c.string(t, "vary", p, default_vary, choices=tuple(SWEEP_PARAMETERS[model.kind]))
        values = c.numbers(t, "values", p, None)
        if values is None:
            c.fail(f"{p}.values", f"required: the values of {vary} at which to draw the map")
        _check_range(c, f"{p}.values", vary, values)
        if model.kind == "ks":
            c.fail("model.kind", "a return map needs a barrier (fixed shape with U_e > 0 or a deformable cell)")
        return {"vary": vary, "values": values, "vary_units": SWEEP_PARAMETERS[model.kind][vary][0],
                "ratio": _ratio(c, t, p),
                "map_points": c.integer(t, "map_points", p, 181, ge=8, le=100_000),
                "crossings": c.integer(t, "crossings", p, 300, ge=10, le=1_000_000)}
    if compute == "calibration":
        c.keys(t, p, ("n_vertices", "shear_modulus", "bending_rigidity", "area", "volume", "phi90_branch",
                      "F2_construction"))
        out = {"n_vertices": c.integer(t, "n_vertices", p, 578, ge=100, le=200_000),
               "shear_modulus": c.number(t, "shear_modulus", p, 6.0, gt=0.0),
               "bending_rigidity": c.number(t, "bending_rigidity", p, 0.2, gt=0.0),
               "area": c.number(t, "area", p, 135.0, gt=0.0),
               "volume": c.number(t, "volume", p, 94.0, gt=0.0)}
        # the defaults stay out of the stage key, so default scenes keep their cache entries
        for key, choices in (("phi90_branch", PHI90_BRANCHES), ("F2_construction", F2_CONSTRUCTIONS)):
            value = c.string(t, key, p, None, choices=choices)
            if value is not None and value != choices[0]:
                out[key] = value
        return out
    if compute == "calibration_sensitivity":
        c.keys(t, p, ("preset", "n_vertices", "contact_diameters_um", "local_area", "branches", "constructions",
                      "eta_in", "potential"))
        la = t.get("local_area", [True, False])
        if not isinstance(la, list) or not la or any(not isinstance(v, bool) for v in la) or len(set(la)) != len(la):
            c.fail(f"{p}.local_area", f"must be a list of distinct true/false values, got {_show(la)}")
        ns = t.get("n_vertices", [300, 578, 1200, 2500])
        if not isinstance(ns, list) or not ns or any(isinstance(v, bool) or not isinstance(v, int)
                                                     or not 100 <= v <= 200_000 for v in ns):
            c.fail(f"{p}.n_vertices", f"must be a list of integers in 100..200000, got {_show(ns)}")
        return {"preset": c.string(t, "preset", p, "standard", choices=MESH_PRESETS),
                "n_vertices": [int(v) for v in ns],
                "contact_diameters_um": c.numbers(t, "contact_diameters_um", p, [1.2, 2.0, 3.0], gt=0.0),
                "local_area": list(la),
                "branches": c.strings(t, "branches", p, list(PHI90_BRANCHES), choices=PHI90_BRANCHES),
                "constructions": c.strings(t, "constructions", p, list(F2_CONSTRUCTIONS), choices=F2_CONSTRUCTIONS),
                "eta_in": c.number(t, "eta_in", p, 0.5, gt=0.0),
                "potential": c.string(t, "potential", p, "F0", choices=("F0", "Fa"))}
    if compute == "comparison":
        c.keys(t, p, ("shear_rates", "tol"))
        for a in axes:
            if a.parameter != "shear_rate":
                c.fail(f"sweep.{a.name}.parameter", "the comparison's curves run over shear_rate only")
        if len(axes) > 1:
            c.fail("sweep.y", "the comparison takes at most one sweep axis (shear_rate)")
        return {"shear_rates": c.numbers(t, "shear_rates", p, [0.05, 0.1, 0.3, 1.0], gt=0.0),
                "tol": c.number(t, "tol", p, accuracy["transition_tol"], gt=0.0)}
    if t:
        c.fail(p, f"compute = \"{compute}\" has no [{p}] table")
    return {}


# --- bundled scenes -------------------------------------------------------------------
def bundled_scenes() -> list[Path]:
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


# --- the plan -------------------------------------------------------------------------
@dataclass
class StageSpec:
    """One stage of a plan. ``kind`` selects its implementation in pipeline.stages;
    ``params`` and the keys of ``inputs`` make its cache key."""

    name: str
    kind: str
    why: str
    params: dict
    inputs: list = field(default_factory=list)
    key: str = ""
    cached: bool = False
    cache_note: str = ""
    forced: bool = False

    def as_dict(self) -> dict:
        return {"name": self.name, "cached": self.cached, "why": self.why, "key": self.key[:16]}


@dataclass
class Plan:
    scene: Scene
    stages: list
    coefficients: str
    coefficients_source: str | None

    @property
    def model(self) -> str:
        return self.scene.model.kind

    def stage(self, name: str) -> StageSpec:
        for s in self.stages:
            if s.name == name:
                return s
        raise KeyError(name)

    def as_dict(self) -> dict:
        m = self.scene.model
        return {"scene": self.scene.name, "path": str(self.scene.path),
                "summary": self.scene.summary, "compute": self.scene.compute,
                "model": m.kind, "model_detail": m.detail, "model_why": m.why,
                "coefficients": self.coefficients,
                "coefficients_source": self.coefficients_source,
                "units": units_used(self.scene),
                "accuracy": self.scene.accuracy["preset"],
                "output_folder": str(self.scene.output_folder),
                "stages": [s.as_dict() for s in self.stages]}


def units_used(scene: Scene) -> dict:
    """What the scene's numbers are in, and every conversion made."""
    m = scene.model
    physical = bool(m.physical_shear_rate is not None or "eta_in" in m.units or
                    any(a.units in ("1/s", "mPa·s") for a in scene.axes))
    out = {"input": "physical" if physical else "reduced",
           "time": "t̃ = γ̇t (durations in units of 1/γ̇)",
           "frequencies": "rotations (changes of π) per unit γ̇t; per τ = f·γ̇*; Hz where γ̇ in s⁻¹ is known"}
    out.update(m.units)
    for a in scene.axes:
        if a.units == "1/s":
            out[f"sweep.{a.name}"] = (f"shear rate in s⁻¹, converted per point with γ̇* = γ̇ η0 R0/μ "
                                      f"(R0 = {U.R0_UM:.4f} μm, μ = {U.SHEAR_MODULUS_N_PER_M:g} N/m)")
        if a.units == "mPa·s":
            out[f"sweep.{a.name}"] = (f"outer viscosity η0 in mPa·s, η_in* = η_in/η0 with "
                                      f"η_in = {m.inner_viscosity:g} mPa·s")
    return out


def _coefficient_stage(scene: Scene) -> tuple[list, str, str | None]:
    """The stage that supplies the coefficient set (none for the fixed fits)."""
    m = scene.model
    if m.kind != "deformable":
        return [], "none", None
    if m.coefficients == "fixed_fits":
        return [], "fixed_fits", "spec 1.3 fixed-fit table (built in)"
    if m.coefficients == "calibrate":
        return [_calibration_stage(scene, {})], "calibrate", "calibrated now from the membrane mesh"
    path = Path(m.coefficients_file)
    from pipeline.cache import sha256_file
    digest = sha256_file(path) if path.is_file() else "missing"
    label = "the shipped calibration" if m.coefficients == "shipped" else "the potentials file"
    why = f"coefficients = \"{m.coefficients}\": read {label} {_rel(path)} (no mesh work)"
    if digest == "missing":
        why += " — the file does not exist yet: the run will stop here"
    return [StageSpec("potentials", "potentials", why, {"sha256": digest})], m.coefficients, str(path)


def _calibration_stage(scene: Scene, task: dict) -> StageSpec:
    params = {"n_vertices": 578, "shear_modulus": 6.0, "bending_rigidity": 0.2,
              "area": 135.0, "volume": 94.0}
    params.update(task)
    return StageSpec("calibration", "calibration",
                     f"regenerate F1, F2, α12, f2, f3 from the {params['n_vertices']}-vertex "
                     f"membrane mesh (mesh work)", params)


def _rel(path) -> str:
    try:
        return str(Path(path).resolve().relative_to(Path.cwd()))
    except ValueError:
        return str(path)


def _sweep_stage_params(scene: Scene, axes, continuation_dir: str | None) -> dict:
    # what changes the numbers is in the key; where they run (scheduler, batch size,
    # workers, chunk size) is not: every executor gives the same result
    opts = scene.sweep_options
    acc = dict(scene.accuracy["accuracy"])
    acc["settle_tol"] = scene.accuracy["settle_tol"] if opts["early_stop"] else 0.0
    return {"model": scene.model.key_params(), "axes": [a.as_dict() for a in axes],
            "accuracy": acc, "extensions": scene.accuracy["extensions"],
            "continuation": None if continuation_dir is None else {"axis": 0, "direction": continuation_dir},
            "adaptive": {"coarse_points": opts["coarse_points"]} if opts["adaptive"] else None}


def build_stages(scene: Scene) -> tuple[list, str, str | None]:
    """The stages of a scene (without keys), the coefficient-set label and its source."""
    m = scene.model
    compute = scene.compute
    stages, coeff, source = _coefficient_stage(scene)
    coeff_inputs = [s.name for s in stages]
    acc = scene.accuracy
    mdesc = m.detail

    def grid_text(axes):
        return " × ".join(f"{len(a.values)} {a.label}" for a in axes)

    if compute == "calibration":
        stages.append(_calibration_stage(scene, scene.task))
        coeff, source = "calibrate", "calibrated now from the membrane mesh"
    elif compute == "calibration_sensitivity":
        t = scene.task
        stages.append(StageSpec("sensitivity", "calibration_sensitivity",
                                f"calibrate the one-at-a-time variants around the {t['preset']} mesh preset "
                                f"(branch, N, local area, patch diameter; mesh work) and the transitions each "
                                f"F2 construction gives (eta_in* = {t['eta_in']:g}, {t['potential']})", dict(t)))
        coeff, source = "calibrate", "calibrated now from the membrane mesh, one calibration per variant"
    elif compute == "trajectory":
        t = scene.task
        n = len(t["values"]) if t["values"] else 1
        stages.append(StageSpec("trajectory", "trajectory",
                                f"integrate {n} trajectory(ies) to t̃ = {t['t_end']:g} with "
                                f"{t['samples']} samples and classify each ({mdesc})",
                                {"model": m.key_params(), "task": t, "accuracy": acc["accuracy"],
                                 "extensions": acc["extensions"]}, coeff_inputs))
    elif compute in ("staircase", "phase_diagram"):
        axes = scene.axes
        what = "frequency staircase" if compute == "staircase" else "regime map"
        if m.closed_form:
            stages.append(StageSpec("ks_closed_form", "ks_closed_form",
                                    f"{what} over {grid_text(axes)}: no barrier, so the "
                                    f"Keller–Skalak closed form gives every point exactly (no integration)",
                                    {"model": m.key_params(), "axes": [a.as_dict() for a in axes]}))
        else:
            dirs = {"none": [None], "up": ["up"], "down": ["down"], "both": ["up", "down"]}[scene.continuation]
            for d in dirs:
                name = "sweep" if len(dirs) == 1 else f"sweep_{d}"
                how = "" if d is None else (f"; continuation {'increasing' if d == 'up' else 'decreasing'} "
                                            f"{axes[0].parameter} (each point starts from the previous "
                                            f"one's final state)")
                opts = scene.sweep_options
                if opts["adaptive"]:
                    how += (f"; adaptive: a coarse grid (≥ {opts['coarse_points']} points per axis), "
                            f"refined only where neighbouring regimes differ")
                if opts["early_stop"] and acc["settle_tol"] > 0:
                    how += f"; a point stops once its return map repeats to {acc['settle_tol']:g} rad"
                stages.append(StageSpec(name, "sweep",
                                        f"{what}: classify {grid_text(axes)} points ({mdesc}){how}; "
                                        f"resumable (finished chunks kept on disk)",
                                        _sweep_stage_params(scene, axes, d), list(coeff_inputs)))
        if any(p in scene.output["plots"] for p in ("swinging", "tumbling")):
            stages.append(StageSpec("transitions", "transitions",
                                    "γ̇*_tb and γ̇*_tt (root finding on the section maps) to put "
                                    "the swinging and tumbling statistics on γ̇*/γ̇*_tt and γ̇*/γ̇*_tb",
                                    {"model": m.key_params(), "axes": [],
                                     "tol": acc["transition_tol"], "map": acc["map"],
                                     "brackets": {}, "finite_run": False}, list(coeff_inputs)))
    elif compute == "transitions":
        t = scene.task
        n = len(scene.axes[0].values) if scene.axes else 1
        stages.append(StageSpec("transitions", "transitions",
                                f"γ̇*_tb and γ̇*_tt at {n} viscosity value(s) by root finding on the "
                                f"section maps (saddle-nodes, to ±{t['tol']:g}; {mdesc})",
                                {"model": m.key_params(), "axes": [a.as_dict() for a in scene.axes],
                                 "tol": t["tol"], "map": acc["map"],
                                 "brackets": {"TB": t["bracket_tb"], "TT": t["bracket_tt"]},
                                 "finite_run": t["finite_run"], "accuracy": acc["accuracy"]},
                                list(coeff_inputs)))
    elif compute == "lock_window":
        t = scene.task
        p, q = t["ratio"]
        stages.append(StageSpec("lock_window", "lock_window",
                                f"edges of the {p}:{q} window in U_e within {t['bracket']} by root "
                                f"finding on the return map (saddle-nodes, to ±{t['tol']:g})"
                                + ("; count checks next to each edge" if t["check"] else "")
                                + ("; coexisting branches" if t["branches"] else ""),
                                {"model": m.key_params(), "task": t, "map": acc["map"]}))
        if t["figure_points"] > 0:
            lo, hi = t["bracket"]
            ax = Axis("x", "U_e", "reduced", np.linspace(lo, hi, t["figure_points"]).tolist(), "linear")
            stages.append(StageSpec("sweep", "sweep",
                                    f"rotation number at {t['figure_points']} U_e across the bracket "
                                    f"(for the figure; set lock_window.figure_points = 0 to skip)",
                                    _sweep_stage_params(scene, [ax], None)))
    elif compute == "return_map":
        t = scene.task
        stages.append(StageSpec("return_map", "return_map",
                                f"the θ-section map φ_n → φ_(n+1) at {len(t['values'])} value(s) of "
                                f"{t['vary']}: the exact map on {t['map_points']} starts and an orbit "
                                f"of {t['crossings']} crossings ({mdesc})",
                                {"model": m.key_params(), "task": t, "accuracy": acc["accuracy"],
                                 "map": acc["map"]}, list(coeff_inputs)))
    elif compute == "comparison":
        t = scene.task
        stages.append(StageSpec("comparison", "comparison",
                                f"γ̇*_tb, γ̇*_tt, TT frequency and swinging amplitude at γ̇* = "
                                f"{', '.join(f'{g:g}' for g in t['shear_rates'])} for the "
                                f"{coeff} set and the fixed fits (deformable model)",
                                {"model": m.key_params(), "task": t, "accuracy": acc["accuracy"],
                                 "map": acc["map"], "extensions": acc["extensions"]},
                                list(coeff_inputs)))
        if scene.axes:
            for label in ("calibrated", "fixed_fits"):
                stages.append(StageSpec(f"sweep_{label}", "sweep",
                                        f"frequency curve over {grid_text(scene.axes)} with the "
                                        f"{'calibrated' if label == 'calibrated' else 'fixed-fit'} "
                                        f"coefficients (for the figures)",
                                        dict(_sweep_stage_params(scene, scene.axes, None), set=label),
                                        list(coeff_inputs) if label == "calibrated" else []))
    outputs = [s.name for s in stages]
    fmt = ", ".join(scene.output["formats"])
    stages.append(StageSpec("outputs", "outputs",
                            f"results HDF5, figures ({fmt})"
                            + (", report.md" if scene.output["report"] else "")
                            + f" in {scene.output['folder']}",
                            {"scene": scene.name, "summary": scene.summary,
                             "compute": compute, "output": {k: v for k, v in scene.output.items()
                                                            if k != "folder"},
                             "units": units_used(scene), "task": scene.task,
                             "model": m.key_params()}, outputs))
    return stages, coeff, source


def make_plan(scene: Scene, cache=None, force=()) -> Plan:
    """The plan of ``scene``: stages with cache keys, cached flags and why.

    force : stage names to recompute; their dependents are recomputed too. ValueError for
    a name that is not in the plan."""
    from pipeline import stages as S
    from pipeline.cache import Cache, code_hash, stage_key

    cache = cache or Cache()
    stages, coeff, source = build_stages(scene)
    names = [s.name for s in stages]
    for f in force:
        if f not in names:
            raise ValueError(f"--force: no stage {f!r} in the plan of {scene.name}; its stages: "
                             f"{', '.join(names)}")
    forced = set(force)
    for s in stages:  # dependents of a forced stage are forced too
        if forced & set(s.inputs):
            forced.add(s.name)
    keys = {}
    for s in stages:
        code = code_hash(S.code_modules(s.kind))
        s.key = stage_key(s.kind, s.params, {i: keys[i] for i in s.inputs}, code)
        keys[s.name] = s.key
        s.forced = s.name in forced
        state, why = cache.check(s.key)
        s.cached = state == "hit" and not s.forced
        if s.forced:
            s.cache_note = f"forced (--force {', '.join(sorted(set(force)))})"
        elif state == "invalid":
            s.cache_note = f"cached entry failed validation ({why}): recomputed"
        elif state == "hit":
            s.cache_note = "cached"
    return Plan(scene, stages, coeff, source)


__all__ = ["Scene", "ModelSpec", "Axis", "StageSpec", "Plan", "SceneError", "load_scene",
           "make_plan", "build_stages", "bundled_scenes", "find_scene", "units_used",
           "find_line", "ACCURACY_PRESETS", "SHIPPED_CALIBRATION", "BUNDLED_SCENES_DIR"]
