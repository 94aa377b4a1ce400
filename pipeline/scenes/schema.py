"""What a scene file may say: the TOML checker (typed access that fails with file, line
and key), sweep axes, the accuracy, sweep and output tables.

The model table is read by :mod:`pipeline.scenes.model_choice` and the compute kind's own
table by :mod:`pipeline.scenes.tasks`; :func:`pipeline.scenes.scene.load_scene` puts the
pieces together. Every error is a :class:`SceneError` (a ValueError) such as

    scenes/x.toml: line 7: model.eta_in: must be > 0, got -1
"""
from __future__ import annotations

import difflib
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline.budget import MAX_POINTS
from pipeline.cache import sha256_file
from pipeline.experiments.data import MeasurementsError, read_measurements
from pipeline.scenes.vocabulary import (ACCURACY_KEYS, ACCURACY_PRESETS, CONTINUATIONS, DATA_DIR, FIGURE_FORMATS,
                                        METHODS, PAPER_FIGURES, PLOTS, RESOLUTIONS, SPACINGS,
                                        SWEEP_PARAMETERS)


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


def show_value(value) -> str:
    """A scene value as it would be written in TOML (strings quoted and escaped, booleans
    lower-case, floats in %g), for one-line error messages."""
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


class Checker:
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
                close = difflib.get_close_matches(str(key), [str(a) for a in allowed], n=1)
                hint = f"did you mean {close[0]}? " if close else ""
                self.fail(path, f"unknown key; {hint}accepted keys{' in [' + prefix + ']' if prefix else ''}: "
                                f"{', '.join(allowed)}")

    def table(self, parent: dict, key: str, prefix: str = "") -> dict | None:
        path = f"{prefix}.{key}" if prefix else key
        value = parent.get(key)
        if value is None:
            return None
        if not isinstance(value, dict):
            self.fail(path, f"must be a table ([{path}]), got {show_value(value)}")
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
            self.fail(path, f"must be a number, got {show_value(v)}")
        v = float(v)
        if not math.isfinite(v):
            self.fail(path, f"must be finite, got {show_value(v)}")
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
            self.fail(path, f"must be an integer, got {show_value(v)}")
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
            self.fail(path, f"must be true or false, got {show_value(v)}")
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
            self.fail(path, f"must be a string, got {show_value(v)}" +
                      (f"; accepted values: {', '.join(choices)}" if choices else ""))
        if choices is not None and v not in choices:
            self.fail(path, f"must be one of {', '.join(choices)}, got {show_value(v)}")
        return v

    def numbers(self, table: dict, key: str, prefix: str, default=None, *, length=None,
                min_length=1, gt=None, ge=None):
        path = f"{prefix}.{key}"
        if key not in table:
            return default
        v = table[key]
        if not isinstance(v, list) or any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in v):
            self.fail(path, f"must be a list of numbers, got {show_value(v)}")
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
            self.fail(path, f"must be a list of strings, got {show_value(v)}" +
                      (f"; accepted values: {', '.join(choices)}" if choices else ""))
        for x in v:
            if choices is not None and x not in choices:
                self.fail(path, f"{show_value(x)} is not accepted; accepted values: {', '.join(choices)}")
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


def _grid(c: Checker, axis: dict, prefix: str, resolution: str) -> tuple[list, dict]:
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


def check_axis_range(c: Checker, prefix: str, parameter: str, values: list) -> None:
    """Refuse (through the checker ``c``) any grid value of ``parameter`` outside its accepted
    range, naming the point."""
    rng = _AXIS_RANGES.get(parameter, {})
    for i, v in enumerate(values):
        bad = (("ge" in rng and not v >= rng["ge"]) or ("gt" in rng and not v > rng["gt"])
               or ("lt" in rng and not v < rng["lt"]))
        if bad:
            want = " and ".join(f"{'>=' if k == 'ge' else '>' if k == 'gt' else '<'} {b:g}"
                                for k, b in rng.items())
            c.fail(prefix, f"{parameter} must be {want} at every point, got {v:g}"
                           f" (point {i})")


def parse_axis(c: Checker, sweep: dict, name: str, resolution: str) -> Axis | None:
    """The :class:`Axis` of ``[sweep.<name>]`` (parameter, units, grid at ``resolution``),
    checked; None when the table is absent."""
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


def _default_plots(compute, model, continuation):
    if compute == "staircase":
        return ["frequencies", "branches"] if continuation == "both" else ["frequencies"]
    if compute == "phase_diagram":
        return ["regimes", "rotation_number"]
    if compute == "phase_lag":
        return ["dynamics"]
    return []


def _check_plots(c, compute, model, axes, continuation, plots):
    for p in plots:
        if p in ("swinging", "tumbling", "phase_lag"):
            if model.kind != "deformable" or not axes or axes[0].parameter != "shear_rate":
                c.fail("output.plots", f"{show_value(p)} needs the deformable model swept over "
                                       f"sweep.x.parameter = \"shear_rate\"")
        if p == "branches" and continuation == "none":
            c.fail("output.plots", "\"branches\" compares continuation sweeps: set "
                                   "sweep.continuation = \"up\", \"down\" or \"both\"")


def parse_ratio(c: Checker, table: dict, prefix: str, default="1:1"):
    """The ``ratio = "P:Q"`` of a table as [P, Q], coprime positive integers (default
    ``default``)."""
    text = c.string(table, "ratio", prefix, default)
    m = re.fullmatch(r"\s*(\d+)\s*:\s*(\d+)\s*", text)
    if not m or int(m.group(1)) < 1 or int(m.group(2)) < 1 or \
            math.gcd(int(m.group(1)), int(m.group(2))) != 1:
        c.fail(f"{prefix}.ratio", f"must be \"P:Q\" with coprime positive integers, got {show_value(text)}")
    return [int(m.group(1)), int(m.group(2))]


def parse_bracket(c: Checker, table: dict, key: str, prefix: str, required=False, gt=None):
    """The ``[LO, HI]`` of ``key`` in a table, checked (LO < HI, LO > ``gt`` if given); None
    when absent and not ``required``."""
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


def parse_accuracy(c: Checker, raw: dict, compute: str) -> dict:
    """The ``[accuracy]`` table on top of its preset: {"preset", "accuracy" (Accuracy
    kwargs), "map" (MapSettings kwargs), "extensions", "transition_tol", "lock_tol",
    "settle_tol"} (docs/accuracy.md)."""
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
    return accuracy


def parse_sweep(c: Checker, raw: dict, compute: str, resolution: str | None):
    """The ``[sweep]`` table: (resolution, continuation, options, axes), the grid's size
    checked against ``sweep.max_points`` (pipeline.budget) before any work."""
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
    axes = [a for a in (parse_axis(c, sweep_t, "x", res), parse_axis(c, sweep_t, "y", res)) if a is not None]
    if "y" in sweep_t and "x" not in sweep_t:
        c.fail("sweep.y", "needs sweep.x")
    # bounded work: the grid's points against a limit, before any work (pipeline.budget)
    max_points = c.integer(sweep_t, "max_points", "sweep", MAX_POINTS, ge=1)
    n_points = math.prod(len(a.values) for a in axes) if axes else 0
    if n_points > max_points:
        c.fail("sweep.max_points" if "max_points" in sweep_t else "sweep",
               f"the grid has {n_points:.3g} points, above the limit of {max_points:.3g}; "
               f"raise it with sweep.max_points if that is meant")
    return res, continuation, sweep_options, axes


def parse_output(c: Checker, raw: dict, name: str, compute: str, model, axes: list,
                 continuation: str) -> dict:
    """The ``[output]`` table: {"folder", "formats", "plots", "report"}; the plots are
    checked against what the model and sweep can draw."""
    out_t = c.table(raw, "output") or {}
    c.keys(out_t, "output", ("folder", "formats", "plots", "report"))
    folder = c.string(out_t, "folder", "output", f"rbcshear-out/{name}")
    if not folder.strip():
        c.fail("output.folder", "must not be empty")
    formats = c.strings(out_t, "formats", "output", ["png"], choices=FIGURE_FORMATS)
    if "plots" in out_t and compute not in PLOTS:
        c.fail("output.plots", f"applies to compute = staircase, phase_diagram or phase_lag (this scene "
                               f"computes {show_value(compute)})")
    plots = c.strings(out_t, "plots", "output", None, choices=PLOTS.get(compute))
    if plots is None:
        plots = _default_plots(compute, model, continuation)
    _check_plots(c, compute, model, axes, continuation, plots)
    output = {"folder": folder, "formats": formats, "plots": plots,
              "report": c.boolean(out_t, "report", "output", True)}
    return output


_FIGURE_REF = re.compile(r"Fig\. (\d+)(\([a-z](?:[,–-] ?[a-z])*\))?")


def parse_figure(c: Checker, raw: dict) -> str:
    """The top-level ``figure``: the paper's figures the scene reproduces, "Fig. N" (N from 1
    to :data:`PAPER_FIGURES`, panels in parentheses: "Fig. 11(a)"), several joined by ", ";
    "unidentified" (a figure of the paper's kind whose number the project's sources do not
    give); "none" (a scene of the package's own: a comparison, an experiment); "" when not
    said."""
    text = c.string(raw, "figure", "", "")
    if text in ("", "none", "unidentified"):
        return text
    refs = re.split(r", (?=Fig\. )", text)
    for ref in refs:
        m = _FIGURE_REF.fullmatch(ref)
        if not m or not 1 <= int(m.group(1)) <= PAPER_FIGURES:
            c.fail("figure", f"must be \"Fig. N\" with N from 1 to {PAPER_FIGURES} (panels as \"Fig. 11(a)\"), "
                             f"several joined by \", \", \"unidentified\" or \"none\"; got {show_value(text)}")
    if len(set(refs)) != len(refs):
        c.fail("figure", f"names a figure twice: {show_value(text)}")
    return text


def parse_data(c: Checker, raw: dict) -> list:
    """The ``[data]`` table: measured data files (``files``, each looked up beside the scene,
    then in the shipped ``data/``), read and grouped now, so a bad file stops the scene
    before any work. Returns one record per file: {path, sha256, quantity, units,
    outer_viscosity_source, groups: [Group.as_dict()]}; [] without a [data] table."""
    t = c.table(raw, "data")
    if t is None:
        return []
    c.keys(t, "data", ("files", "outer_viscosity_mpas"))
    names = c.strings(t, "files", "data", None)
    if not names:
        c.fail("data.files", "required: a list of CSV files with measurements")
    eta0 = c.number(t, "outer_viscosity_mpas", "data", None, gt=0.0)
    out = []
    for name in names:
        path = Path(name) if Path(name).is_absolute() else (c.path.parent / name)
        if not path.is_file() and not Path(name).is_absolute():
            path = DATA_DIR / name
        if not path.is_file():
            c.fail("data.files", f"no such data file: {name} (looked beside the scene and in {DATA_DIR})")
        try:
            m = read_measurements(path, eta0)
        except MeasurementsError as exc:
            c.fail("data.files", str(exc))
        out.append({"path": str(path.resolve()), "name": m.name, "sha256": sha256_file(path),
                    "quantity": m.quantity, "column": m.column, "units": m.units, "long_name": m.long_name,
                    "outer_viscosity_source": m.outer_viscosity_source,
                    "groups": [g.as_dict() for g in m.groups()],
                    "points": {"shear_rate_per_s": m.shear_rate_per_s.tolist(),
                               "outer_viscosity_mpas": m.outer_viscosity_mpas.tolist(),
                               "values": m.values.tolist()}})
    return out


__all__ = ["SceneError", "find_line", "show_value", "Checker", "Axis", "check_axis_range",
           "parse_axis", "parse_ratio", "parse_bracket", "parse_accuracy", "parse_sweep",
           "parse_output", "parse_figure", "parse_data"]
